"""The numbers put into a model: one configuration with its errors.

An :class:`Inputs` holds the joint coordinates, velocities and accelerations,
the joint errors, the nominal parameters and the geometric errors, all in
interface units: lengths mm; revolute joint values deg, deg/s, deg/s^2;
prismatic joint values mm, mm/s, mm/s^2; gravity mm/s^2.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

from kinerr.errors import KinerrError
from kinerr.limits import check_number
from kinerr.robot import Robot, error_name
from kinerr.units import STANDARD_GRAVITY


@dataclass(frozen=True)
class Inputs:
    """One configuration with its errors, in interface units.

    A frozen dataclass: its constructor takes the attributes below, in this
    order, unchecked (:func:`example_inputs` and :func:`with_overrides` make
    checked ones).

    Parameters
    ----------
    q, qd, qdd, dq, parameters, errors, g
        As the attributes.

    Attributes
    ----------
    q, qd, qdd, dq : tuple of float, length n
        Joint coordinates, velocities, accelerations and errors (deg for
        revolute joints, mm for prismatic ones; per s, per s^2).
    parameters : tuple of (str, float)
        Nominal geometric parameters, mm (deg for angle parameters).
    errors : tuple of (str, float)
        Every geometric (non-joint) error of the robot's error model, in model
        order: ``d<p>`` in the ``"parameters"`` model; mm for lengths, deg for angles.
    g : float
        Gravity, mm/s^2 (used only by models derived with gravity).
    """

    q: tuple
    qd: tuple
    qdd: tuple
    dq: tuple
    parameters: tuple
    errors: tuple
    g: float = STANDARD_GRAVITY

    def to_dict(self) -> dict:
        return {
            "q": list(self.q),
            "qd": list(self.qd),
            "qdd": list(self.qdd),
            "dq": list(self.dq),
            "parameters": dict(self.parameters),
            "errors": dict(self.errors),
            "g": self.g,
        }


def example_inputs(robot: Robot) -> Inputs:
    """The robot file's ``[example]``, with the nominal parameters.

    Parameters
    ----------
    robot : Robot
        The robot (:func:`kinerr.load_robot`).

    Returns
    -------
    Inputs
        Its example configuration and errors (deg or mm; deg/s, mm/s;
        deg/s^2, mm/s^2), its nominal parameters (mm, deg for angles) and
        standard gravity (mm/s^2).

    >>> from kinerr.robot import load_robot
    >>> inputs = example_inputs(load_robot("puma-560"))
    >>> len(inputs.q), inputs.g
    (6, 9806.65)
    """
    ex = robot.example
    return Inputs(q=ex.q, qd=ex.qd, qdd=ex.qdd, dq=ex.dq, parameters=robot.parameters, errors=ex.errors)


def _checked_vector(values, n: int, label: str) -> tuple:
    """``values`` as floats: ``n`` finite numbers within :data:`kinerr.limits.MAX_MAGNITUDE`."""
    values = tuple(values)
    if len(values) != n:
        raise KinerrError(f"{label}: expected {n} values (one per joint), got {len(values)}")
    return tuple(check_number(v, label) for v in values)


def check_geometry(robot: Robot, inputs: Inputs, at: str = "the parameter values") -> None:
    """Every cell of ``robot`` finite, real and in range with the parameters of
    ``inputs``, and (``"parameters"`` error model) at the real values ``p + dp``.
    """
    params = dict(inputs.parameters)
    robot.check_cells(params, at)
    if robot.error_model == "parameters":
        errors = dict(inputs.errors)
        real = {p: v + errors.get(error_name(p), 0.0) for p, v in params.items()}
        robot.check_cells(real, f"{at} plus their errors (the real geometry)")


def with_overrides(
    robot: Robot, inputs: Inputs, q=None, qd=None, qdd=None, dq=None, values: Mapping[str, float] | None = None
) -> Inputs:
    """``inputs`` with joint vectors replaced and parameters or errors set by name,
    its cells checked at those values (:func:`check_geometry`).

    Parameters
    ----------
    robot : Robot
        The robot ``inputs`` is for.
    inputs : Inputs
        The inputs to start from (interface units).
    q, qd, qdd, dq : sequence of float, length n, optional
        New joint coordinates (deg or mm), velocities (deg/s or mm/s),
        accelerations (deg/s^2 or mm/s^2), joint errors (deg or mm).
    values : mapping of str to float, optional
        A parameter name (``l1``) or an error name (``dl1``) to its value: mm
        for lengths, deg for angles.

    Returns
    -------
    Inputs
        A new, checked ``Inputs`` (``inputs`` is not changed).

    Raises
    ------
    KinerrError
        A joint vector of the wrong length, a value that is not a finite number
        within :data:`kinerr.limits.MAX_MAGNITUDE`, an unknown parameter or
        error name, or a robot cell that is not finite and real at the new values.

    >>> from kinerr.robot import load_robot
    >>> robot = load_robot("puma-560")
    >>> with_overrides(robot, example_inputs(robot), q=[0, 10, 20, 0, 0, 0]).q
    (0.0, 10.0, 20.0, 0.0, 0.0, 0.0)
    """
    n = robot.n
    changes = {}
    for label, vector in (("q", q), ("qd", qd), ("qdd", qdd), ("dq", dq)):
        if vector is not None:
            changes[label] = _checked_vector(vector, n, label)
    if values:
        params, errors = dict(inputs.parameters), dict(inputs.errors)
        for name, value in values.items():
            (value,) = _checked_vector([value], 1, name)
            if name in params:
                params[name] = value
            elif name in errors:
                errors[name] = value
            else:
                known = ", ".join(list(params) + list(errors)) or "none"
                raise KinerrError(f"unknown parameter or error {name!r} (known: {known})")
        changes["parameters"] = tuple(params.items())
        changes["errors"] = tuple(errors.items())
    out = replace(inputs, **changes)
    check_geometry(robot, out)
    return out
