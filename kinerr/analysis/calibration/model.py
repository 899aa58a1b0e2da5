"""Calibration: the measurement model, identifiability and the identification of the errors.

The model of one position measurement (SPEC.md section 6) is

.. math::

    p_{meas} = B \\, T(0,n+1)(q + dq,\\ l + dl)\\, t

with ``T(0,n+1)`` the robot's geometric model (its errors ``e``, every error of
:func:`kinerr.numeric.error_symbols`), ``t`` the target point in the tool frame
``{n+1}`` (mm, homogeneous ``[t, 1]``) and ``B`` the 4x4 location of frame
``{0}`` in the instrument's frame (it maps ``{0}`` coordinates to instrument
coordinates; mm). ``p_meas`` is in the instrument's frame, mm.

Unknowns, in this order everywhere (:func:`unknown_names`):

* the errors ``e_1 .. e_m`` in their interface units (deg for angles, mm for lengths);
* six parameters ``b = (B_tx, B_ty, B_tz, B_rx, B_ry, B_rz)`` of a correction of
  ``B`` around a current estimate ``B0``,
  ``B = B0 · Trans(b_t) · exp([b_r]x)``, ``b_t`` in mm, ``b_r`` the rotation
  vector in deg, both expressed in ``{0}`` (so ``b = 0`` is ``B = B0``);
* the target ``t = (t_x, t_y, t_z)`` itself, mm, in ``{n+1}``.

The identification Jacobian (rows: the three coordinates of each measurement,
pose after pose; columns: the unknowns) is exact. Its error columns come from
the symbolic model, ``R_B (dR/de_j t + dp/de_j)`` with ``dp/de_j`` and
``dR/de_j`` the SymEngine derivatives of ``model.frame0["position"]`` and
``["rotation"]``, compiled once and evaluated at any errors; its ``B`` and
``t`` columns are closed forms (with the right Jacobian of SO(3) for ``b_r``).
Columns are per deg or per mm, the rows in mm.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols
from kinerr.symbolic import KinematicModel

#: Names of the instrument-frame correction ``b`` and of the target ``t``.
FRAME_UNKNOWNS = ("B_tx", "B_ty", "B_tz", "B_rx", "B_ry", "B_rz", "t_x", "t_y", "t_z")
_FRAME_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg", "mm", "mm", "mm")
_DEG = math.pi / 180.0


def _skew(w) -> np.ndarray:
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_exp(theta) -> np.ndarray:
    """``exp([theta]x)``, the rotation of the rotation vector ``theta`` (rad), Rodrigues' formula."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    K = _skew(theta)
    if angle < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(angle) / angle * K + (1.0 - math.cos(angle)) / angle**2 * K @ K


def _right_jacobian(theta) -> np.ndarray:
    """``J_r(theta)`` with ``exp([theta + d]x) = exp([theta]x) exp([J_r d]x)`` to first order in ``d``."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    K = _skew(theta)
    if angle < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 6.0
    return np.eye(3) - (1.0 - math.cos(angle)) / angle**2 * K + (angle - math.sin(angle)) / angle**3 * K @ K


def corrected_base_frame(base_frame, correction) -> np.ndarray:
    """``B = B0 · Trans(b_t) · exp([b_r]x)`` for ``correction = (b_t (mm), b_r (deg))``, shape (4, 4)."""
    B0 = np.asarray(base_frame, dtype=float)
    b = np.asarray(correction, dtype=float)
    step = np.eye(4)
    step[:3, :3] = rotation_exp(b[3:6] * _DEG)
    step[:3, 3] = b[:3]
    return B0 @ step


def unknown_names(model) -> tuple[str, ...]:
    """Names of all unknowns: the errors (model order), then :data:`FRAME_UNKNOWNS`."""
    return tuple(e.name for e in _errors(model)) + FRAME_UNKNOWNS


def unknown_units(model) -> tuple[str, ...]:
    """Interface unit of each unknown of :func:`unknown_names` (deg or mm)."""
    return tuple(e.unit for e in _errors(model)) + _FRAME_UNITS


def _errors(model):
    return model.errors if isinstance(model, MeasurementModel) else error_symbols(model)


class MeasurementModel:
    """The robot part of the measurement model, compiled once.

    One SymEngine ``Lambdify`` (common subexpressions shared, LLVM backend
    where available) of the position ``p`` (3) and rotation ``R`` (9, row by
    row) of ``T(0,n+1)`` and of their exact derivatives ``dp/de_j``,
    ``dR/de_j`` with respect to every error, as functions of ``q``, the errors
    and the nominal parameters (internal units, rad and mm). The derivatives
    are not taken at zero errors: they are evaluated at the errors given.

    Parameters
    ----------
    model : KinematicModel
    backend : str, optional
        ``"llvm"`` (default where available) or ``"lambda"``.
    """

    def __init__(self, model: KinematicModel, backend: str | None = None):
        s = model.symbols
        self.model = model
        self.errors = error_symbols(model)
        self.names = unknown_names(self)
        self.units = unknown_units(self)
        self.args = list(s.q) + [e.symbol for e in self.errors] + list(s.params)
        p = list(model.frame0["position"])
        R = list(model.frame0["rotation"])
        outputs = p + R
        outputs += [se.diff(f, e.symbol) for f in p for e in self.errors]
        outputs += [se.diff(f, e.symbol) for f in R for e in self.errors]
        if backend is None:
            backend = "llvm" if getattr(se, "have_llvm", False) else "lambda"
        self._function = se.Lambdify(self.args, outputs, backend=backend, cse=True)
        robot = model.robot
        self._joint_scale = np.where(np.array(robot.joint_is_revolute(), dtype=bool), _DEG, 1.0)
        self._error_scale = np.array([e.to_internal for e in self.errors])
        angles = robot.angle_parameters
        self._parameter_scale = np.array([_DEG if p in angles else 1.0 for p in robot.parameter_names])
        self.parameters = np.array([v for _, v in robot.parameters], dtype=float)

    @property
    def n_errors(self) -> int:
        return len(self.errors)

    def error_vector(self, errors) -> np.ndarray:
        """Errors as an array of shape (m,), interface units, from an array or a
        mapping of error names (missing names are 0)."""
        m = self.n_errors
        if errors is None:
            return np.zeros(m)
        if isinstance(errors, dict):
            known = {e.name: j for j, e in enumerate(self.errors)}
            out = np.zeros(m)
            for name, value in errors.items():
                if name not in known:
                    raise KinerrError(f"unknown error {name!r} (known: {', '.join(known)})")
                out[known[name]] = float(value)
            return out
        out = np.asarray(errors, dtype=float).reshape(-1)
        if out.shape != (m,):
            raise KinerrError(f"expected {m} error values, got {out.size}")
        return out

    def robot_terms(self, q_poses, errors=None, parameters=None):
        """``p``, ``R`` of ``T(0,n+1)`` and their error derivatives at every pose.

        Parameters
        ----------
        q_poses : array, shape (N, n)
            Joint coordinates, deg (revolute) or mm (prismatic).
        errors : array (m,) or dict, optional
            The errors, interface units (deg, mm); default 0.
        parameters : array (p,), optional
            Nominal parameters in the robot's order; default the robot's.

        Returns
        -------
        p : array (N, 3), mm, in ``{0}``
        R : array (N, 3, 3)
        dp : array (N, 3, m), mm per error unit (deg or mm)
        dR : array (N, 3, 3, m), per error unit
        """
        q = np.atleast_2d(np.asarray(q_poses, dtype=float))
        n, m = self.model.robot.n, self.n_errors
        if q.shape[1] != n:
            raise KinerrError(f"expected {n} joint values per pose, got {q.shape[1]}")
        e = self.error_vector(errors)
        params = self.parameters if parameters is None else np.asarray(parameters, dtype=float)
        rows = np.hstack(
            [
                q * self._joint_scale,
                np.broadcast_to(e * self._error_scale, (q.shape[0], m)),
                np.broadcast_to(params * self._parameter_scale, (q.shape[0], params.size)),
            ]
        )
        flat = np.atleast_2d(np.asarray(self._function(rows)))
        p = flat[:, 0:3]
        R = flat[:, 3:12].reshape(-1, 3, 3)
        dp = flat[:, 12 : 12 + 3 * m].reshape(-1, 3, m) * self._error_scale
        dR = flat[:, 12 + 3 * m : 12 + 12 * m].reshape(-1, 3, 3, m) * self._error_scale
        return p, R, dp, dR


def measurement_model(model) -> MeasurementModel:
    """``model`` compiled for calibration (a :class:`MeasurementModel` is returned as is)."""
    return model if isinstance(model, MeasurementModel) else MeasurementModel(model)


def _frame(base_frame, target):
    B = np.eye(4) if base_frame is None else np.asarray(base_frame, dtype=float)
    t = np.zeros(3) if target is None else np.asarray(target, dtype=float).reshape(3)
    if B.shape != (4, 4):
        raise KinerrError(f"base_frame: expected a 4x4 matrix, got shape {B.shape}")
    return B, t


def predict(model, q_poses, errors=None, base_frame=None, target=None, parameters=None) -> np.ndarray:
    """``p_meas = B · T(0,n+1)(q + dq, l + dl) · t`` at every pose, shape (N, 3), mm.

    ``base_frame`` is ``B`` (4x4, instrument from ``{0}``, default identity),
    ``target`` is ``t`` in ``{n+1}`` (mm, default 0), ``errors`` in deg and mm.
    """
    mm = measurement_model(model)
    B, t = _frame(base_frame, target)
    p, R, _, _ = mm.robot_terms(q_poses, errors, parameters)
    y = p + R @ t
    return y @ B[:3, :3].T + B[:3, 3]


def measurement_jacobian(
    model, q_poses, errors=None, base_frame=None, target=None, correction=None, parameters=None
) -> np.ndarray:
    """The identification Jacobian ``d p_meas / d x``, shape (3N, m + 9).

    ``x`` = (errors (deg, mm), ``b`` (mm, deg), ``t`` (mm)), columns in the order of
    :func:`unknown_names`; rows ``x, y, z`` of pose 1, then pose 2, ... (mm).
    The measurement is ``p_meas = B0 Trans(b_t) exp([b_r]x) T(0,n+1) t``, with
    ``B0 = base_frame`` and ``b = correction`` (default 0: the Jacobian at ``B = B0``).
    With ``y = T(0,n+1) t`` (in ``{0}``), ``R_B = R0 exp([b_r]x)``:

    .. math::

        \\frac{\\partial p}{\\partial e_j} = R_B\\Big(\\frac{\\partial R}{\\partial e_j} t
            + \\frac{\\partial p}{\\partial e_j}\\Big),\\quad
        \\frac{\\partial p}{\\partial b_t} = R_0,\\quad
        \\frac{\\partial p}{\\partial b_r} = -R_B [y]_\\times J_r(b_r),\\quad
        \\frac{\\partial p}{\\partial t} = R_B R

    (``b_r`` and angle errors per deg, i.e. the radian derivatives times pi/180).
    """
    mm = measurement_model(model)
    B0, t = _frame(base_frame, target)
    b = np.zeros(6) if correction is None else np.asarray(correction, dtype=float)
    terms = mm.robot_terms(q_poses, errors, parameters)
    return _jacobian(terms, B0, b, t)


def _jacobian(terms, B0, b, t) -> np.ndarray:
    p, R, dp, dR = terms
    N, m = dp.shape[0], dp.shape[2]
    R0 = B0[:3, :3]
    E = rotation_exp(b[3:6] * _DEG)
    RB = R0 @ E
    y = p + R @ t
    de = np.einsum("ab,nbj->naj", RB, dp + np.einsum("nbcj,c->nbj", dR, t))
    J = np.empty((N, 3, m + 9))
    J[:, :, :m] = de
    J[:, :, m : m + 3] = R0
    Jr = _right_jacobian(b[3:6] * _DEG)
    for k in range(3):
        J[:, :, m + 3 + k] = np.cross(Jr[:, k], y) @ RB.T * _DEG
    J[:, :, m + 6 : m + 9] = np.einsum("ab,nbc->nac", RB, R)
    return J.reshape(3 * N, m + 9)


__all__ = [
    "FRAME_UNKNOWNS",
    "MeasurementModel",
    "corrected_base_frame",
    "measurement_jacobian",
    "measurement_model",
    "predict",
    "rotation_exp",
    "unknown_names",
    "unknown_units",
]
