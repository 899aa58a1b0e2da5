"""Joint-torque errors: how the geometric errors change the joint torques.

For the errors ``e = (e_1 .. e_m)`` of :func:`kinerr.numeric.evaluate.error_symbols`
and the joint torques ``tau(e)`` of the dynamic model
(:class:`kinerr.symbolic.DynamicModel`, docs/concepts.md#the-inverse-dynamic-model-newton-euler), the torque delta
``delta tau = tau(0) - tau(e)`` (nominal - real) is, to first order,

.. math::

    \\Delta\\tau_i \\approx \\sum_j S_{ij}\\, e_j, \\qquad
    S_{ij} = \\frac{\\partial (\\tau_i(0) - \\tau_i(e))}{\\partial e_j}\\Big|_{e = 0}
           = -\\frac{\\partial \\tau_i}{\\partial e_j}\\Big|_{e = 0}

The derivatives are symbolic and exact, of the Newton-Euler torques
``tau_rigid`` at ``e = 0`` (:func:`kinerr.analysis.sensitivity.derivatives_at_zero`,
forward on the model's expression graph), compiled once. The drive terms ``Ia qdd + fv
qd + fc sign(qd)`` do not depend on the errors (the drive coefficients are
error-free and the Coulomb term's sign is that of ``qd``), so they add nothing
to ``S`` and cancel in ``delta tau``. ``S_ij e_j`` is the *contribution* of
error ``j`` to ``delta tau_i``.

The Monte Carlo analysis (:func:`torque_monte_carlo`) draws error vectors
from their tolerances (:mod:`kinerr.analysis.tolerance`), evaluates the exact
real model for each, and gives per joint statistics of ``|delta tau_i|``
beside the first-order worst case ``b_i = sum_j |S_ij| h_j``.

Units: torques in N m (revolute joints) or N (prismatic joints); ``S_ij`` in
that unit per the error's interface unit (deg for a revolute joint error or
an angle parameter's error, mm otherwise); inside, the derivatives are taken
in radians and mm, the torques in SI. Gravity ``Inputs.g`` is in mm/s^2 and
shown in m/s^2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import symengine as se

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.numeric import (
    DynamicsEvaluator,
    Inputs,
    analyze_dynamics,
    batch_torques,
    dynamics_evaluator_of,
    dynamics_inputs_dict,
    error_symbols,
)
from kinerr.numeric.program_kernel import program_function
from kinerr.symbolic import DynamicModel
from kinerr.units import MM_PER_M

from .sensitivity import (
    compile_derivatives,
    derivative_program,
    derivatives_at_zero,
    error_values,
    range_of,
    uses_program,
)
from .tolerance import CHUNK, NORMAL_BOUND_SIGMAS, Statistics, Tolerances, check_sampling, sample_errors

#: Largest ``samples x joints`` of a torque Monte Carlo (every ``|delta tau_i|`` is kept for the
#: percentiles: 8 bytes each, the memory of the kinematic analysis's largest run).
MAX_TORQUE_NUMBERS = 600_000_000


def torque_unit(revolute: bool) -> str:
    """``"N m"`` for a revolute joint, ``"N"`` for a prismatic one."""
    return "N m" if revolute else "N"


@dataclass(frozen=True)
class TorqueFirstOrder:
    """Symbolic derivatives of the joint torques at zero errors.

    Attributes
    ----------
    model : DynamicModel
    errors : tuple of ErrorSymbol
        The errors, in the order of ``model.symbols.errors``.
    jacobian : symengine.Matrix, shape (n, m)
        ``d tau_i / d e_j`` at ``e = 0`` in internal units (N m or N per rad or mm), computed on
        first use (:func:`kinerr.analysis.sensitivity.derivatives_at_zero`): the numbers of
        :class:`TorqueSensitivityEvaluator` for a large model do not need it (they come from the
        model's program, :func:`kinerr.analysis.sensitivity.derivative_program`).
    """

    model: DynamicModel
    errors: tuple

    @cached_property
    def jacobian(self) -> se.Matrix:
        rows = derivatives_at_zero(list(self.model.tau_rigid), [e.symbol for e in self.errors])
        return se.Matrix(len(rows), len(self.errors), [d for row in rows for d in row])


def torque_first_order(model: DynamicModel) -> TorqueFirstOrder:
    """Differentiate every Newton-Euler torque ``tau_rigid_i`` of ``model`` by every error, at zero errors.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_dynamics
    >>> torque_first_order(derive_dynamics(load_robot("puma-560"))).jacobian.shape
    (6, 24)
    """
    return TorqueFirstOrder(model=model, errors=error_symbols(model))


class TorqueSensitivityEvaluator:
    """Numbers from a :class:`TorqueFirstOrder`, for batches of configurations.

    Compiled once over the argument rows of ``evaluator``
    (:func:`kinerr.analysis.sensitivity.compile_derivatives`); the error
    columns of the rows are ignored (the derivatives are taken at ``e = 0``).
    """

    def __init__(self, first_order: TorqueFirstOrder, evaluator: DynamicsEvaluator):
        self.first_order = first_order
        self.evaluator = evaluator
        self.errors = first_order.errors
        inner = evaluator.evaluator
        torques = list(first_order.model.tau_rigid)
        if uses_program(torques):  # a large model: derivatives of its program (kernel or NumPy columns)
            self._function = program_function(derivative_program(inner.args, torques, range_of(inner.error_columns)))
        else:
            self._function = compile_derivatives(inner, list(first_order.jacobian))  # row by row
        self._to_internal = np.array([e.to_internal for e in self.errors])

    def sensitivities(self, arguments: np.ndarray) -> np.ndarray:
        """``S`` for each row of ``arguments``, interface units.

        Parameters
        ----------
        arguments : numpy.ndarray
            Argument rows of the dynamics evaluator, shape ``(N, len(args))``,
            or one row (the error columns are not used).

        Returns
        -------
        array, shape (N, n, m)
            ``S[:, i, j]``: the change of ``delta tau_i`` per unit of error ``j``
            (N m or N per deg or mm).
        """
        inner = self.evaluator.evaluator
        rows = np.array(np.atleast_2d(arguments), dtype=float)
        rows[:, inner.error_columns] = 0.0
        n, m = self.evaluator.n, len(self.errors)
        flat = np.atleast_2d(np.asarray(self._function(rows), dtype=float))
        return 0.0 - flat.reshape(-1, n, m) * self._to_internal  # 0.0 - x: no -0.0 for a zero derivative


@dataclass(frozen=True)
class TorqueSensitivity:
    """The first-order model of the joint torques at one configuration, beside the exact delta.

    Attributes
    ----------
    robot : str
    inputs : Inputs
    errors : tuple of ErrorSymbol
    values : array, shape (m,)
        The error values of ``inputs`` (deg or mm).
    units : tuple of str, length n
        The torque unit of each joint (N m or N).
    sensitivity : array, shape (n, m)
        ``S_ij``, per unit of each error.
    nominal, real, exact : array, shape (n,)
        ``tau`` of the nominal and the real robot and ``exact = nominal - real``.
    payload : tuple or None
        ``(mass, cx, cy, cz)`` (kg, mm in ``{n+1}``) when given beside the robot file.
    """

    robot: str
    inputs: Inputs
    errors: tuple
    values: np.ndarray
    units: tuple
    sensitivity: np.ndarray
    nominal: np.ndarray
    real: np.ndarray
    exact: np.ndarray
    payload: tuple | None = None

    @property
    def contributions(self) -> np.ndarray:
        """``S_ij e_j``, shape (n, m) (``+ 0.0``: no -0.0 for a zero error)."""
        return self.sensitivity * self.values + 0.0

    @property
    def linear(self) -> np.ndarray:
        """The linear prediction ``sum_j S_ij e_j``, shape (n,)."""
        return self.contributions.sum(axis=1)

    @property
    def difference(self) -> np.ndarray:
        """``exact - linear``: what the first-order model leaves out, shape (n,)."""
        return self.exact - self.linear

    def ranking(self, joint: int) -> list[int]:
        """Error indices for ``tau_{joint+1}`` (0-based ``joint``), largest ``|S_ij e_j|``
        first; errors of equal contribution (those at zero) by ``|S_ij|``."""
        size, per_unit = np.abs(self.contributions[joint]), np.abs(self.sensitivity[joint])
        return [int(j) for j in np.lexsort((-per_unit, -size))]

    def _repr_html_(self) -> str:
        """Jupyter: per joint torque, the errors ranked by ``|S_ij e_j|`` with ``S_ij``
        (N m or N per deg or mm) and ``S_ij e_j`` (N m or N), then the linear
        prediction, the exact delta = nominal - real and their difference."""
        contributions = self.contributions
        tables = []
        for i, unit in enumerate(self.units):
            rows = []
            for rank, j in enumerate(self.ranking(i), start=1):
                e = self.errors[j]
                per = f"{unit} per {e.unit}"
                rows.append([rank, e.name, float(self.values[j]), e.unit, float(self.sensitivity[i, j]), per])
                rows[-1].append(float(contributions[i, j]))
            for label, value in (
                ("linear prediction", self.linear[i]),
                ("exact delta", self.exact[i]),
                ("exact - linear", self.difference[i]),
            ):
                rows.append([None, label, None, "", None, "", float(value)])
            header = ["rank", "error", "value", "unit", "S_ij", "unit of S_ij", "S_ij e_j"]
            caption = f"tau{i + 1} ({unit}): nominal {_html.general(self.nominal[i])}, contributions, largest first"
            units = ["", "", "", "", "", "", unit]
            tables.append(_html.table(header, rows, units=units, caption=caption, number=_html.general))
        return _html.block(
            f"{self.robot}: first-order error model of the joint torques, "
            f"gravity {self.inputs.g / MM_PER_M:g} m/s^2 along -z of {{0}}",
            _html.configuration(self.inputs.q, self.inputs.qd, self.inputs.qdd),
            *tables,
            notes=["delta tau = tau_nominal - tau_real ~ sum_j S_ij e_j, S_ij = d(delta tau_i)/d(e_j) at e = 0"],
        )

    def to_dict(self) -> dict:
        """JSON-ready form: per joint torque, the ranked errors with their
        sensitivities and contributions, the linear prediction and the exact delta."""
        contributions, linear, difference = self.contributions, self.linear, self.difference
        torques = []
        for i, unit in enumerate(self.units):
            ranked = []
            for j in self.ranking(i):
                e = self.errors[j]
                ranked.append(
                    {
                        "error": e.name,
                        "unit": e.unit,
                        "value": float(self.values[j]),
                        "sensitivity": float(self.sensitivity[i, j]),
                        "sensitivity_unit": f"{unit} per {e.unit}",
                        "contribution": float(contributions[i, j]),
                    }
                )
            torques.append(
                {
                    "joint": i + 1,
                    "unit": unit,
                    "nominal": float(self.nominal[i]),
                    "real": float(self.real[i]),
                    "ranking": ranked,
                    "linear": float(linear[i]),
                    "exact": float(self.exact[i]),
                    "difference": float(difference[i]),
                }
            )
        return {
            "robot": self.robot,
            "quantity": "tau",
            "units": {"tau": "N m (revolute) or N (prismatic)", "errors": "mm or deg", "g": "m/s^2"},
            "inputs": dynamics_inputs_dict(self.inputs, self.payload),
            "errors": [{"name": e.name, "unit": e.unit, "value": float(v)} for e, v in zip(self.errors, self.values)],
            "torques": torques,
        }


def torque_sensitivity(
    model: DynamicModel,
    inputs: Inputs,
    evaluator: DynamicsEvaluator | None = None,
    sensitivity_evaluator: TorqueSensitivityEvaluator | None = None,
    payload: tuple | None = None,
) -> TorqueSensitivity:
    """Torque sensitivities at the configuration of ``inputs``, the contributions
    of its errors, and the exact ``delta tau`` (:func:`kinerr.numeric.analyze_dynamics`).

    ``payload`` is only recorded (the model already carries it)."""
    evaluator = evaluator or dynamics_evaluator_of(model)
    sensitivity_evaluator = sensitivity_evaluator or TorqueSensitivityEvaluator(torque_first_order(model), evaluator)
    exact = analyze_dynamics(model, inputs, evaluator)
    S = sensitivity_evaluator.sensitivities(evaluator.rows(inputs, with_errors=False))[0]
    return TorqueSensitivity(
        robot=model.robot.name,
        inputs=inputs,
        errors=evaluator.evaluator.errors,
        values=error_values(evaluator.evaluator, inputs),
        units=tuple(torque_unit(r) for r in model.robot.joint_is_revolute()),
        sensitivity=S,
        nominal=exact.nominal["tau"],
        real=exact.real["tau"],
        exact=exact.delta["tau"],
        payload=payload,
    )


def torque_deltas(evaluator: DynamicsEvaluator, inputs: Inputs, errors: np.ndarray) -> np.ndarray:
    """Exact ``delta tau = tau_nominal - tau_real`` (N, n), N m or N, at the
    configuration of ``inputs`` for each row of ``errors`` (N, m), interface units.

    :func:`kinerr.numeric.batch_torques` of the configuration shared by every row (large
    batches: the torque kernel, nominal, real and delta in one pass). The drive terms,
    error-free, cancel (to rounding): the difference is that of the Newton-Euler torques,
    nominal (every error 0) minus real."""
    parameters = [v for _, v in inputs.parameters]
    rows = np.atleast_2d(errors)
    return batch_torques(evaluator, inputs.q, inputs.qd, inputs.qdd, rows, parameters, g=inputs.g).delta


@dataclass(frozen=True)
class TorqueToleranceAnalysis:
    """Monte Carlo statistics of ``|delta tau_i|`` and the first-order worst case, per joint.

    Attributes
    ----------
    statistics : tuple of Statistics
        One per joint, N m or N.
    worst_case : array, shape (n,)
        ``b_i = sum_j |S_ij| h_j`` (see :mod:`kinerr.analysis.tolerance`).
    nominal : array, shape (n,)
        ``tau`` of the nominal robot, for scale.
    """

    robot: str
    inputs: Inputs
    tolerances: Tolerances
    samples: int
    seed: int
    units: tuple
    statistics: tuple
    worst_case: np.ndarray
    nominal: np.ndarray
    payload: tuple | None = None

    def _repr_html_(self) -> str:
        """Jupyter: the tolerances, then per joint the statistics of ``|delta tau_i|``
        over the samples beside the first-order worst case (N m or N)."""
        given = [list(entry) for entry in self.tolerances.given()]
        rows = []
        for i, (unit, s) in enumerate(zip(self.units, self.statistics)):
            bound = float(self.worst_case[i])
            ratio = bound / s.max if s.max > 0 else None
            rows.append([f"tau{i + 1}", unit, float(self.nominal[i]), s.mean, s.std, s.p95, s.p99, s.max, bound, ratio])
        header = ["|delta tau|", "unit", "nominal", "mean", "std", "p95", "p99", "max", "worst case", "wc/max"]
        normal = "" if self.tolerances.strict else f" or {NORMAL_BOUND_SIGMAS:g} sigma_j (not a strict bound)"
        return _html.block(
            f"{self.robot}: Monte Carlo tolerance analysis of the joint torques, "
            f"{self.samples} samples, seed {self.seed}",
            _html.configuration(self.inputs.q, self.inputs.qd, self.inputs.qdd),
            _html.table(["error", "tolerance", "origin"], given),
            _html.table(header, rows, number=_html.general),
            notes=[
                f"worst case: sum_j |S_ij| h_j, first-order model, h_j = the bound t_j{normal}",
                "delta tau = tau_nominal - tau_real; N m for revolute joints, N for prismatic ones",
            ],
        )

    def to_dict(self) -> dict:
        torques = []
        for i, (unit, stats) in enumerate(zip(self.units, self.statistics)):
            bound = float(self.worst_case[i])
            torques.append(
                dict(
                    stats.to_dict(),
                    joint=i + 1,
                    unit=unit,
                    nominal=float(self.nominal[i]),
                    worst_case=bound,
                    worst_case_over_max=(bound / stats.max) if stats.max > 0 else None,
                )
            )
        inputs = dynamics_inputs_dict(self.inputs, self.payload)
        for key in ("dq", "errors"):
            inputs.pop(key)  # the errors are sampled, not taken from the inputs
        return {
            "robot": self.robot,
            "quantity": "tau",
            "samples": self.samples,
            "seed": self.seed,
            "inputs": inputs,
            "tolerances": self.tolerances.to_dict(),
            "normal_bound_sigmas": NORMAL_BOUND_SIGMAS,
            "worst_case_is_strict": self.tolerances.strict,
            "torques": torques,
        }


def torque_monte_carlo(
    model: DynamicModel,
    inputs: Inputs,
    tolerances: Tolerances,
    samples: int,
    seed: int = 0,
    evaluator: DynamicsEvaluator | None = None,
    sensitivity_evaluator: TorqueSensitivityEvaluator | None = None,
    progress: Callable[[int], None] | None = None,
    payload: tuple | None = None,
) -> TorqueToleranceAnalysis:
    """Monte Carlo tolerance analysis of the joint torques at the configuration of ``inputs``.

    As :func:`kinerr.analysis.monte_carlo`: the errors of ``inputs`` are not
    used; each sample draws every error from ``tolerances``
    (``np.random.default_rng(seed)``, batches of :data:`kinerr.analysis.tolerance.CHUNK`,
    so a seed gives the same numbers always) and the exact ``delta tau`` is
    computed for it (:func:`torque_deltas`). ``progress``, if given, is called
    with the number of samples done after each batch.
    """
    seed = check_sampling(model.robot.name, tolerances, samples, seed)
    n = model.robot.n
    if samples * n > MAX_TORQUE_NUMBERS:
        raise KinerrError(
            f"{samples} samples of {n} torques are too many to keep: at most {MAX_TORQUE_NUMBERS // n} for this robot"
        )
    evaluator = evaluator or dynamics_evaluator_of(model)
    sensitivity_evaluator = sensitivity_evaluator or TorqueSensitivityEvaluator(torque_first_order(model), evaluator)
    rng = np.random.default_rng(seed)
    sizes = np.empty((samples, n))
    for start in range(0, samples, CHUNK):
        count = min(CHUNK, samples - start)
        sizes[start : start + count] = np.abs(torque_deltas(evaluator, inputs, sample_errors(tolerances, count, rng)))
        if progress is not None:
            progress(count)
    S = sensitivity_evaluator.sensitivities(evaluator.rows(inputs, with_errors=False))[0]
    nominal = analyze_dynamics(model, inputs, evaluator).nominal["tau"]
    return TorqueToleranceAnalysis(
        robot=model.robot.name,
        inputs=inputs,
        tolerances=tolerances,
        samples=samples,
        seed=seed,
        units=tuple(torque_unit(r) for r in model.robot.joint_is_revolute()),
        statistics=tuple(Statistics.of(sizes[:, i]) for i in range(n)),
        worst_case=np.abs(S) @ tolerances.half_widths(),
        nominal=nominal,
        payload=payload,
    )


__all__ = [
    "MAX_TORQUE_NUMBERS",
    "TorqueFirstOrder",
    "TorqueSensitivity",
    "TorqueSensitivityEvaluator",
    "TorqueToleranceAnalysis",
    "torque_deltas",
    "torque_first_order",
    "torque_monte_carlo",
    "torque_sensitivity",
    "torque_unit",
]
