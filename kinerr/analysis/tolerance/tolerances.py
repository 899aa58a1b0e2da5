"""The tolerances of a model's errors: the robot file's table and the overrides.

Each error ``e_j`` of the model (:func:`kinerr.numeric.evaluate.error_symbols`: joint
errors in deg or mm, dimensional errors in mm) may carry a tolerance, either a
symmetric bound ``+-t`` (sampled uniformly in ``[-t, t]``) or a normal
distribution of standard deviation ``sigma`` (mean 0). Errors without a
tolerance are 0. Tolerances come from the robot file's ``[tolerances]`` table
and may be overridden on the command line (:func:`model_tolerances`)::

    [tolerances]
    dq1 = 0.05                # +-0.05 deg (joint 1 is revolute)
    dl1 = { bound = 0.1 }     # +-0.1 mm, the same as dl1 = 0.1
    dl2 = { sigma = 0.03 }    # normal, sigma 0.03 mm

In the worst-case bound (:mod:`kinerr.analysis.tolerance`) a normal tolerance
counts as ``+-`` :data:`NORMAL_BOUND_SIGMAS` ``sigma``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from kinerr.errors import KinerrError
from kinerr.numeric import ErrorSymbol, error_symbols
from kinerr.symbolic import KinematicModel

#: Half-width of a normal tolerance in the worst-case bound, in sigmas.
NORMAL_BOUND_SIGMAS = 3.0


class Distribution(enum.Enum):
    """How an error is distributed within its tolerance."""

    UNIFORM = "uniform"  # +-bound
    NORMAL = "normal"  # sigma


@dataclass(frozen=True)
class Tolerance:
    """The tolerance of one error, in its interface unit (deg or mm).

    ``value`` is the bound ``t`` (uniform in ``[-t, t]``) or ``sigma``.
    ``origin`` says where it came from: ``"robot file"``, ``"command line"`` or ``"none"``.
    """

    name: str
    distribution: Distribution
    value: float
    origin: str = "none"

    def half_width(self, sigmas: float = NORMAL_BOUND_SIGMAS) -> float:
        """``h`` of the worst-case bound: ``t``, or ``sigmas * sigma``."""
        return self.value if self.distribution is Distribution.UNIFORM else sigmas * self.value

    def describe(self, unit: str) -> str:
        """``+-0.05 deg`` or ``sigma 0.03 mm``."""
        if self.distribution is Distribution.UNIFORM:
            return f"+-{self.value:g} {unit}"
        return f"sigma {self.value:g} {unit}"


def _tolerance_number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KinerrError(f"{where}: {value!r} is not a number")
    if not math.isfinite(value):
        raise KinerrError(f"{where}: {value!r} is not a finite number")
    if value < 0:
        raise KinerrError(f"{where}: a tolerance cannot be negative (got {value:g})")
    return float(value)


def tolerance_from_entry(name: str, value, where: str, origin: str = "robot file") -> Tolerance:
    """Read one ``[tolerances]`` entry: a number (``+-t``), ``{bound = t}`` or ``{sigma = s}``."""
    if isinstance(value, Mapping):
        keys = sorted(value)
        if keys not in (["bound"], ["sigma"]):
            raise KinerrError(f"{where}: expected {{ bound = T }} or {{ sigma = S }}, got keys {keys}")
        key = keys[0]
        distribution = Distribution.UNIFORM if key == "bound" else Distribution.NORMAL
        return Tolerance(name, distribution, _tolerance_number(value[key], f"{where}.{key}"), origin)
    return Tolerance(name, Distribution.UNIFORM, _tolerance_number(value, where), origin)


def _unknown_error(name: str, errors, parameters, where: str) -> KinerrError:
    known = ", ".join(e.name for e in errors)
    hint = f"; {name!r} is a parameter, its error is {'d' + name!r}" if name in parameters else ""
    return KinerrError(f"{where}: tolerance for unknown error {name!r}{hint} (errors: {known})")


@dataclass(frozen=True)
class Tolerances:
    """One :class:`Tolerance` for every error of a model, in the order of ``errors``."""

    errors: tuple
    entries: tuple

    def half_widths(self, sigmas: float = NORMAL_BOUND_SIGMAS) -> np.ndarray:
        return np.array([t.half_width(sigmas) for t in self.entries])

    @property
    def any(self) -> bool:
        """True when at least one error has a tolerance above zero."""
        return any(t.value > 0 for t in self.entries)

    @property
    def strict(self) -> bool:
        """True when every tolerance is a bound (the worst case is then a true bound)."""
        return all(t.distribution is Distribution.UNIFORM or t.value == 0 for t in self.entries)

    def given(self) -> list[tuple[str, str, str]]:
        """``(error, tolerance in words with its unit, origin)`` of every error
        whose tolerance is above zero, as the tables show them."""
        return [(e.name, t.describe(e.unit), t.origin) for e, t in zip(self.errors, self.entries) if t.value > 0]

    def to_dict(self) -> list:
        return [
            {
                "error": e.name,
                "unit": e.unit,
                "distribution": t.distribution.value,
                "value": t.value,
                "origin": t.origin,
            }
            for e, t in zip(self.errors, self.entries)
        ]


def model_tolerances(
    model: KinematicModel,
    errors: tuple[ErrorSymbol, ...] | None = None,
    bounds: Mapping[str, float] | None = None,
    sigmas: Mapping[str, float] | None = None,
    strict_file: bool = True,
) -> Tolerances:
    """The tolerances of every error: the robot file's ``[tolerances]``, then
    the overrides ``bounds`` (``+-t``) and ``sigmas`` (normal) by error name.

    Parameters
    ----------
    model : KinematicModel
        Its robot's ``[tolerances]`` table is read.
    errors : tuple of ErrorSymbol, optional
        The model's errors (:func:`kinerr.numeric.error_symbols` by default).
    bounds, sigmas : mapping of str to float, optional
        Overrides by error name (``--tol``, ``--sigma``): a bound ``t`` or a
        standard deviation, in the error's unit (deg for a revolute joint's
        error, else mm).
    strict_file : bool
        With False (the robot loaded with another error model than its
        file's), file entries for errors the model does not have are dropped.

    Returns
    -------
    Tolerances
        One :class:`Tolerance` per error, in the order of ``errors``; an error
        without a tolerance gets a bound of 0.

    Raises
    ------
    kinerr.errors.KinerrError
        An unknown error name, a negative or non-numeric tolerance, or one
        error given both a bound and a sigma.
    """
    errors = errors if errors is not None else error_symbols(model)
    robot = model.robot
    names = {e.name for e in errors}
    parameters = set(robot.parameter_names)
    chosen: dict[str, Tolerance] = {}
    for name, value in robot.tolerances:
        where = f"{robot.source}: tolerances.{name}"
        if name not in names:
            if not strict_file:
                continue
            raise _unknown_error(name, errors, parameters, f"{robot.source}: tolerances")
        chosen[name] = tolerance_from_entry(name, value, where)
    bounds, sigmas = dict(bounds or {}), dict(sigmas or {})
    both = sorted(set(bounds) & set(sigmas))
    if both:
        raise KinerrError(f"--tol and --sigma both given for {both[0]!r}; give one")
    for option, table, distribution in (
        ("--tol", bounds, Distribution.UNIFORM),
        ("--sigma", sigmas, Distribution.NORMAL),
    ):
        for name, value in table.items():
            if name not in names:
                raise _unknown_error(name, errors, parameters, option)
            chosen[name] = Tolerance(name, distribution, _tolerance_number(value, f"{option} {name}"), "command line")
    entries = tuple(chosen.get(e.name, Tolerance(e.name, Distribution.UNIFORM, 0.0)) for e in errors)
    return Tolerances(errors=tuple(errors), entries=entries)
