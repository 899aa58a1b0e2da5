"""Joint torques in numbers: nominal, real and delta (SPEC.md section 7).

The dynamic model (:class:`kinerr.symbolic.DynamicModel`) is compiled by the
same :class:`kinerr.numeric.Evaluator` as the kinematic one: its outputs are
the Newton-Euler torques ``tau_rigid`` and the drive coefficients ``Ia, fv,
fc`` (:meth:`kinerr.symbolic.DynamicModel.flat_outputs`), evaluated with the
errors as given (**real**) and at zero (**nominal**); ``delta = nominal -
real``. The drive terms ``Ia qdd + fv qd + fc sign(qd)`` are put together
here, in SI (the ``sign`` is not compiled: the evaluator's NumPy route has no
``sign``).

Units: inputs as everywhere in kinerr (deg, deg/s, deg/s^2; mm, mm/s, mm/s^2
for prismatic joints; ``Inputs.g`` in mm/s^2); torques in N m (revolute) and
N (prismatic); ``M(q)`` in SI (per rad/s^2 or m/s^2); gravity shown in m/s^2.

The torque splits into (:func:`torque_terms`)
``tau = M(q) qdd + c(q, qd) + g(q) + friction``: ``inertial`` (``M(q) qdd``,
rotor inertias included), ``coriolis`` (Coriolis and centrifugal), ``gravity``
(with the tool wrench of the model, if any) and ``friction`` (``fv qd + fc sign(qd)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinerr.symbolic import DynamicModel

from .evaluate import Evaluator
from .inputs import Inputs

#: Millimetres per metre, for gravity shown in m/s^2 and prismatic rates in m/s.
MM_PER_M = 1000.0
#: The parts of the torque, in the order :func:`torque_terms` returns them.
TORQUE_TERMS = ("inertial", "coriolis", "gravity", "friction")
DYNAMICS_UNITS = {
    "tau": "N m (revolute) or N (prismatic)",
    "q": "deg (revolute) or mm (prismatic)",
    "qd": "deg/s or mm/s",
    "qdd": "deg/s^2 or mm/s^2",
    "dq": "deg or mm",
    "parameters": "mm (deg for angle parameters)",
    "errors": "mm or deg",
    "g": "m/s^2",
}


class DynamicsEvaluator:
    """The dynamic model compiled once (:class:`kinerr.numeric.Evaluator` on
    :meth:`kinerr.symbolic.DynamicModel.flat_outputs`)."""

    def __init__(self, model: DynamicModel, backend: str | None = None):
        self.model = model
        self.evaluator = Evaluator(model, backend)
        revolute = np.array(model.robot.joint_is_revolute(), dtype=bool)
        #: interface rates (deg/s, mm/s) to SI (rad/s, m/s), per joint
        self.si_scale = np.where(revolute, math.pi / 180.0, 1.0 / MM_PER_M)
        #: an SI unit rate (1 rad/s^2, 1 m/s^2) in the model's internal units (rad/s^2, mm/s^2)
        self.internal_unit = np.where(revolute, 1.0, MM_PER_M)

    @property
    def n(self) -> int:
        return self.model.robot.n

    def rows(self, inputs: Inputs, with_errors: bool) -> np.ndarray:
        """The argument vector at ``inputs`` (internal units), errors as given or zero."""
        return self.evaluator.argument_vector(inputs, with_errors)

    def evaluate(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``tau_rigid, Ia, fv, fc``, each (N, n), at argument rows (N, len(args))."""
        raw = np.atleast_2d(self.evaluator.raw(np.atleast_2d(rows)))
        n = self.n
        return raw[:, :n], raw[:, n : 2 * n], raw[:, 2 * n : 3 * n], raw[:, 3 * n : 4 * n]

    def with_zeros(self, row: np.ndarray, qd: bool, qdd: bool, g: bool) -> np.ndarray:
        """``row`` with ``qd``, ``qdd`` or ``g`` set to zero where False."""
        out = row.copy()
        n = self.n
        if not qd:
            out[n : 2 * n] = 0.0
        if not qdd:
            out[2 * n : 3 * n] = 0.0
        if not g:
            out[-1] = 0.0
        return out


def _drive(Ia, fv, fc, qd_si, qdd_si) -> tuple[np.ndarray, np.ndarray]:
    """``Ia qdd`` and ``fv qd + fc sign(qd)`` (SI)."""
    return Ia * qdd_si, fv * qd_si + fc * np.sign(qd_si)


def joint_torques(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``tau`` (n,), N m or N, at ``inputs``: the real robot, or the nominal one
    without ``with_errors``."""
    return torque_terms(evaluator, inputs, with_errors)["tau"]


def torque_terms(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> dict:
    """``tau`` and its parts :data:`TORQUE_TERMS` (each (n,), N m or N); they sum to ``tau``.

    ``inertial = tau_NE(q, 0, qdd, g=0) + Ia qdd``, ``coriolis = tau_NE(q, qd, 0, g=0)``,
    ``gravity = tau_NE(q, 0, 0, g)``, ``friction = fv qd + fc sign(qd)``, and
    ``tau = tau_NE(q, qd, qdd, g) + Ia qdd + friction`` (one evaluation each).
    """
    row = evaluator.rows(inputs, with_errors)
    v = evaluator.with_zeros
    rows = np.stack([row, v(row, False, True, False), v(row, True, False, False), v(row, False, False, True)])
    rigid, Ia, fv, fc = evaluator.evaluate(rows)
    qd_si = np.asarray(inputs.qd, float) * evaluator.si_scale
    qdd_si = np.asarray(inputs.qdd, float) * evaluator.si_scale
    rotor, friction = _drive(Ia[0], fv[0], fc[0], qd_si, qdd_si)
    return {
        "tau": rigid[0] + rotor + friction,
        "inertial": rigid[1] + rotor,
        "coriolis": rigid[2],
        "gravity": rigid[3],
        "friction": friction,
    }


def mass_matrix_at(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``M(q)`` (n, n) at ``inputs.q`` in SI (kg m^2, kg m, kg): column ``k`` is
    ``tau_NE(q, 0, e_k, g=0)`` for a unit SI acceleration of joint ``k``, plus ``Ia_k``."""
    row = evaluator.with_zeros(evaluator.rows(inputs, with_errors), False, False, False)
    n = evaluator.n
    rows = np.repeat(row[None, :], n, axis=0)
    rows[np.arange(n), 2 * n + np.arange(n)] = evaluator.internal_unit
    rigid, Ia, _, _ = evaluator.evaluate(rows)
    return rigid.T + np.diag(Ia[0])


def gravity_torques(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``g(q)`` (n,), N m or N: the torques holding the robot still at ``inputs.q``."""
    return torque_terms(evaluator, inputs, with_errors)["gravity"]


@dataclass(frozen=True)
class DynamicsAnalysis:
    """Nominal, real and delta joint torques at one configuration.

    ``nominal`` and ``real`` map ``tau`` (and, with terms, each name of
    :data:`TORQUE_TERMS`) to an (n,) array, N m or N; ``delta`` is ``nominal - real``
    of each. ``payload`` is ``(mass, cx, cy, cz)`` (kg, mm) when one was given
    on top of the robot file, else None.
    """

    robot: str
    inputs: Inputs
    nominal: dict
    real: dict
    delta: dict
    payload: tuple | None = None

    def to_dict(self) -> dict:
        """``{"robot", "units", "inputs", "nominal", "real", "delta"}``, JSON-ready
        (gravity in ``inputs`` in m/s^2)."""
        inputs = dict(self.inputs.to_dict(), g=self.inputs.g / MM_PER_M)
        if self.payload is not None:
            inputs["payload"] = list(self.payload)

        def plain(d):
            return {k: np.asarray(v, float).tolist() for k, v in d.items()}

        return {
            "robot": self.robot,
            "units": dict(DYNAMICS_UNITS),
            "inputs": inputs,
            "nominal": plain(self.nominal),
            "real": plain(self.real),
            "delta": plain(self.delta),
        }


def analyze_dynamics(
    model: DynamicModel,
    inputs: Inputs,
    evaluator: DynamicsEvaluator | None = None,
    terms: bool = False,
    payload: tuple | None = None,
) -> DynamicsAnalysis:
    """``tau`` nominal (errors 0), real, and delta = nominal - real at ``inputs``;
    with ``terms``, its parts too (:func:`torque_terms`)."""
    evaluator = evaluator or DynamicsEvaluator(model)
    keys = ("tau", *TORQUE_TERMS) if terms else ("tau",)
    nominal_all = torque_terms(evaluator, inputs, with_errors=False)
    real_all = torque_terms(evaluator, inputs, with_errors=True)
    nominal = {k: nominal_all[k] for k in keys}
    real = {k: real_all[k] for k in keys}
    delta = {k: nominal[k] - real[k] for k in keys}
    return DynamicsAnalysis(
        robot=model.robot.name, inputs=inputs, nominal=nominal, real=real, delta=delta, payload=payload
    )
