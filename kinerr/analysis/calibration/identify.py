"""Identification of the errors, B and t (and the target's rotation) from position or pose
measurements (weighted least squares)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.units import DEG

from .identifiability import Identifiability, _analyse, identifiability, row_weights
from .model import (
    _frame,
    _jacobian,
    _pose_jacobian,
    _pose_target,
    _right_jacobian_inverse_rows,
    corrected_base_frame,
    frame_matrix,
    measurement_jacobian,
    measurement_model,
    pose_data,
    rotation_exp,
    rotation_log,
)

#: The losses of :func:`identify` (those of ``scipy.optimize.least_squares``).
LOSSES = ("linear", "huber", "soft_l1", "cauchy")


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`identify` or :func:`register`.

    Attributes
    ----------
    names, units : tuple of str
        All unknowns (:func:`unknown_names`, with ``pose`` the ``t_r*`` too).
    fitted : tuple of str
        The unknowns fitted; all others are fixed (errors at 0, ``b`` at 0,
        ``t`` at its start value, ``c`` at 0).
    errors : array (m,)
        The identified errors, deg and mm (0 where not fitted).
    standard_errors : array (m + 9,) or (m + 12,)
        Standard error of each unknown, ``sqrt(diag((J^T W^2 J)^-1) s^2)``,
        ``s^2 = |W r|^2 / (rows - fitted)``, J the Jacobian of the fitted
        columns at the solution, ``W`` the row weights ``1 / sigma``; with a
        robust loss the M-estimate's sandwich form (see :func:`identify`); 0 for
        unknowns not fitted.
    values : array (m + 9,) or (m + 12,)
        Every unknown at the solution: errors, ``b`` (mm, deg), ``t`` (mm) and,
        with pose data, ``c`` (deg).
    base_frame : array (4, 4)
        ``B = B0 Trans(b_t) exp([b_r]x)``.
    target : array (3,)
        ``t``, mm, in ``{n+1}``.
    residuals : array (N, 3)
        ``measured - predicted``, mm.
    rms, max_residual : float
        RMS of the residual distances (per point, mm) and the largest distance.
    identifiability : Identifiability or None
        The analysis that chose the fitted errors (at the start values).
    success : bool
    nfev : int
    pose : bool
        Fitted to pose data.
    target_rotation : array (3, 3) or None
        With pose data, ``R_t = R_t0 exp([c]x)``, the target's rotation in ``{n+1}``.
    orientation_residuals : array (N, 3) or None
        With pose data, ``log(R_pred^T R_meas)``, deg, in the target frame.
    rms_deg, max_residual_deg : float
        RMS and largest orientation residual angle (deg); NaN without pose data.
    """

    names: tuple
    units: tuple
    fitted: tuple
    errors: np.ndarray
    standard_errors: np.ndarray
    values: np.ndarray
    base_frame: np.ndarray
    target: np.ndarray
    residuals: np.ndarray
    rms: float
    max_residual: float
    identifiability: Identifiability | None
    success: bool
    nfev: int
    pose: bool = False
    target_rotation: np.ndarray | None = None
    orientation_residuals: np.ndarray | None = None
    rms_deg: float = math.nan
    max_residual_deg: float = math.nan

    def _repr_html_(self) -> str:
        """Jupyter: every unknown (errors, ``B``'s ``b``, ``t``) with its value,
        standard error and unit, fitted or fixed, and the residuals (mm; deg for pose data)."""
        fitted = set(self.fitted)
        rows = [
            [name, float(v), float(se) if name in fitted else None, unit, "fitted" if name in fitted else "fixed"]
            for name, v, se, unit in zip(self.names, self.values, self.standard_errors, self.units)
        ]
        residual = f"RMS residual {self.rms:g} mm, largest {self.max_residual:g} mm"
        if self.pose:
            residual += f"; orientation RMS {self.rms_deg:g} deg, largest {self.max_residual_deg:g} deg"
        return _html.block(
            f"identification from {self.residuals.shape[0]} poses: {len(self.fitted)} of {len(self.names)} "
            f"unknowns fitted, {'converged' if self.success else 'not converged'} ({self.nfev} evaluations)",
            _html.table(["unknown", "value", "standard error", "unit", ""], rows),
            _html.paragraph(residual),
        )

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def standard_error(self, name: str) -> float:
        return float(self.standard_errors[self.names.index(name)])

    @property
    def target_frame(self) -> np.ndarray:
        """``[R_t, t]`` (4, 4), the target frame in ``{n+1}`` (``R_t = I`` without pose data)."""
        return frame_matrix(self.target_rotation, self.target)


def _psi(loss: str, r: np.ndarray, f_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """``psi(r)`` and ``psi'(r)`` of SciPy's losses: the cost is ``sum c^2 rho((r/c)^2) / 2``,
    so ``psi = rho'(z) r`` and ``psi' = rho'(z) + 2 z rho''(z)``, ``z = (r/c)^2``, ``c = f_scale``
    (``psi = r``, ``psi' = 1`` for the linear loss; a negative ``psi'`` of the Cauchy loss is taken as 0)."""
    if loss == "linear":
        return r, np.ones(r.size)
    z = (r / f_scale) ** 2
    if loss == "huber":
        inside = z <= 1.0
        return np.where(inside, r, f_scale * np.sign(r)), inside.astype(float)
    if loss == "soft_l1":
        return r / np.sqrt(1.0 + z), (1.0 + z) ** -1.5
    return r / (1.0 + z), np.maximum((1.0 - z) / (1.0 + z) ** 2, 0.0)  # cauchy


def _fit(
    mm,
    q,
    measured,
    B0,
    t0,
    mask,
    identifiability_result,
    loss,
    f_scale,
    method,
    parameters,
    max_nfev,
    pose=False,
    Rt0=None,
    sigma_mm=None,
    sigma_deg=None,
    prior_sigma=None,
):
    if loss not in LOSSES:
        raise KinerrError(f"unknown loss {loss!r} (use {', '.join(LOSSES)})")
    if method == "lm" and loss != "linear":
        raise KinerrError("method 'lm' supports only the linear loss (use method 'trf')")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    if pose:
        measured, measured_rotation = pose_data(measured, N)
    else:
        measured = np.asarray(measured, dtype=float).reshape(-1, 3)
    weights = row_weights(N, pose, sigma_mm, sigma_deg)
    m = mm.n_errors
    start = np.concatenate([np.zeros(m + 6), t0] + ([np.zeros(3)] if pose else []))
    index = np.flatnonzero(mask)
    # MAP prior rows e_j / sigma_j (dimensionless, as the weighted measurement rows) for fitted errors
    prior_columns, prior_scale = np.zeros(0, dtype=int), np.zeros(0)
    if prior_sigma is not None:
        prior_sigma = np.asarray(prior_sigma, dtype=float)
        with_prior = np.isfinite(prior_sigma) & (prior_sigma > 0)
        prior_columns = np.array([k for k, c in enumerate(index) if c < m and with_prior[c]], dtype=int)
        prior_scale = 1.0 / prior_sigma[index[prior_columns]] if prior_columns.size else np.zeros(0)

    def full(x):
        values = start.copy()
        values[index] = x
        return values

    def terms_of(values):
        return mm.robot_terms(q, values[:m], parameters)

    def position_residual(values, terms):
        p, R, _, _ = terms
        B = corrected_base_frame(B0, values[m : m + 6])
        predicted = (p + R @ values[m + 6 : m + 9]) @ B[:3, :3].T + B[:3, 3]
        return predicted - measured

    def rotation_residual(values, terms):
        # log(R_meas^T R_pred), rad: the negative of the documented residual log(R_pred^T R_meas)
        _, R, _, _ = terms
        B = corrected_base_frame(B0, values[m : m + 6])
        Rt = Rt0 @ rotation_exp(values[m + 9 : m + 12] * DEG)
        R_pred = B[:3, :3] @ R @ Rt
        return rotation_log(np.transpose(measured_rotation, (0, 2, 1)) @ R_pred)

    def residual(x):
        values = full(x)
        terms = terms_of(values)
        r = position_residual(values, terms)
        if pose:
            r = np.hstack([r, rotation_residual(values, terms) / DEG])
        r = r.reshape(-1)
        r = r if weights is None else r * weights
        if prior_columns.size:
            r = np.concatenate([r, x[prior_columns] * prior_scale])
        return r

    def jacobian(x):
        values = full(x)
        terms = terms_of(values)
        if not pose:
            J = _jacobian(terms, B0, values[m : m + 6], values[m + 6 :])
        else:
            J = _pose_jacobian(terms, B0, values[m : m + 6], values[m + 6 : m + 9], Rt0, values[m + 9 :])
            J = J.reshape(N, 6, -1)
            # exact: d log(exp([f]x) exp([w]x)) = J_r(f)^-1 w
            J[:, 3:, :] = _right_jacobian_inverse_rows(rotation_residual(values, terms)) @ J[:, 3:, :]
            J = J.reshape(6 * N, -1)
        J = J[:, index]
        J = J if weights is None else J * weights[:, None]
        if prior_columns.size:
            rows = np.zeros((prior_columns.size, index.size))
            rows[np.arange(prior_columns.size), prior_columns] = prior_scale
            J = np.vstack([J, rows])
        return J

    tol = 1e-15 if loss == "linear" else 1e-12
    if index.size:  # nothing to fit when every unknown is known or fixed
        result = scipy.optimize.least_squares(
            residual,
            start[index],
            jac=jacobian,
            method=method,
            loss=loss,
            f_scale=float(f_scale),
            x_scale="jac",
            ftol=tol,
            xtol=tol,
            gtol=tol,
            max_nfev=max_nfev,
        )
        x, success, nfev = result.x, bool(result.success), int(result.nfev)
    else:
        x, success, nfev = np.zeros(0), True, 0
    values = full(x)
    r = residual(x)
    J = jacobian(x)
    # The covariance of an M-estimate (Huber's sandwich form, homoscedastic): with psi the loss's
    # influence function, A = J^T diag(psi') J, Cov = sum(psi^2) / dof * A^-1 (J^T J) A^-1; for the
    # linear loss (psi = r) it is s^2 (J^T J)^-1. Down-weighted outliers thus do not inflate it.
    # Prior rows count as linear rows; the residual variance is that of the measurement rows.
    measured_rows = r.size - prior_columns.size
    psi, dpsi = _psi(loss, r[:measured_rows], float(f_scale))
    psi = np.concatenate([psi, r[measured_rows:]])
    dpsi = np.concatenate([dpsi, np.ones(prior_columns.size)])
    dof = max(measured_rows - index.size + prior_columns.size, 1)
    s2 = float(psi[:measured_rows] @ psi[:measured_rows]) / dof
    standard = np.zeros(values.size)
    A_inverse = np.linalg.pinv(J.T @ (J * dpsi[:, None]))
    covariance = A_inverse @ (J.T @ J) @ A_inverse * s2
    standard[index] = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    terms = terms_of(values)
    position = position_residual(values, terms)
    distances = np.linalg.norm(position, axis=1)
    extra = {}
    if pose:
        rotation = -rotation_residual(values, terms) / DEG
        angles = np.linalg.norm(rotation, axis=1)
        extra = {
            "pose": True,
            "target_rotation": Rt0 @ rotation_exp(values[m + 9 :] * DEG),
            "orientation_residuals": rotation,
            "rms_deg": float(np.sqrt(np.mean(angles**2))),
            "max_residual_deg": float(angles.max()),
        }
    names, units = (mm.pose_names, mm.pose_units) if pose else (mm.names, mm.units)
    return Calibration(
        names=names,
        units=units,
        fitted=tuple(names[i] for i in index),
        errors=values[:m],
        standard_errors=standard,
        values=values,
        base_frame=corrected_base_frame(B0, values[m : m + 6]),
        target=values[m + 6 : m + 9],
        residuals=-position,
        rms=float(np.sqrt(np.mean(distances**2))),
        max_residual=float(distances.max()),
        identifiability=identifiability_result,
        success=success,
        nfev=nfev,
        **extra,
    )


def identify(
    model,
    q_poses,
    measured,
    base_frame=None,
    target=None,
    loss: str = "linear",
    f_scale: float = 1.0,
    method: str = "trf",
    tolerance: float = 1e-9,
    parameters=None,
    max_nfev: int | None = None,
    pose: bool = False,
    sigma_mm=None,
    sigma_deg=None,
    prior_sigma=None,
    known=(),
) -> Calibration:
    """Fit the identifiable errors, ``B`` and ``t`` to position (or pose) measurements.

    Least squares (``scipy.optimize.least_squares``, ``method`` ``"trf"`` or
    ``"lm"``, ``loss`` one of :data:`LOSSES`) of the residuals
    ``B0 Trans(b_t) exp([b_r]x) T(0,n+1)(q + dq, l + dl) t - p_meas`` (mm) over
    the identifiable errors (:func:`identifiability` at the start values:
    errors 0, ``B = base_frame``, ``t = target``) and the identifiable ``b``
    and ``t``; the dependent and zero-column unknowns stay fixed at their start
    values (errors 0). The Jacobian is the exact one of
    :func:`measurement_jacobian`, evaluated at each iterate.

    Parameters
    ----------
    q_poses : array (N, n)
        Joint coordinates, deg or mm.
    measured : array (N, 3)
        Measured target positions, mm, instrument frame (pose data: see ``pose``).
    base_frame : array (4, 4)
        Estimate ``B0`` of ``B``; default identity.
    target : array (3,)
        Estimate of ``t``, mm; default 0.
    loss : str
        ``"linear"`` (plain least squares) or a robust loss of
        ``least_squares``: ``"huber"``, ``"soft_l1"``, ``"cauchy"``.
    f_scale : float
        Residual coordinate (mm) beyond which a robust loss down-weights.
    method : str
        ``"trf"`` or ``"lm"`` (linear loss only).
    tolerance : float
        Rank tolerance of :func:`identifiability`.

    pose : bool
        Pose data: ``measured`` is (N, 4, 4) measured locations of the target
        frame in the instrument's frame (mm) or a pair ``(positions (N, 3),
        rotations (N, 3, 3))``; ``target`` may be a 4x4 frame ``[R_t0, t]``
        in ``{n+1}``, the estimate of the target frame; the unknowns include
        ``c = (t_rx, t_ry, t_rz)`` (deg), ``R_t = R_t0 exp([c]x)``. Six
        residuals per pose: ``x, y, z`` (mm) and the rotation vector
        ``log(R_pred^T R_meas)`` (deg, target frame), with its exact Jacobian
        ``J_r^-1 w`` (:func:`measurement_jacobian`).
    sigma_mm, sigma_deg : float or array (N,), optional
        Standard deviations of the measured coordinates (mm) and of the measured
        orientation components (deg), one number or one per pose: each residual
        row is divided by its sigma (weighted least squares; the fitted sum is
        ``sum (r_mm / sigma_mm)^2 + sum (r_deg / sigma_deg)^2``). Default 1 for
        both: plain least squares of mm and deg residuals, so 1 deg of
        orientation counts as much as 1 mm; give both for a statistically
        weighted fit.
    prior_sigma : array (m,), optional
        A Gaussian prior (MAP estimate) on the errors: error ``j`` adds the
        residual row ``e_j / prior_sigma_j`` (beside the weighted measurement
        rows, so give ``sigma_mm`` the measurement noise for a true MAP fit);
        0 or inf means no prior on that error. Only fitted errors get prior rows.
    known : sequence of str
        Unknowns that are given and held at their start values, not fitted:
        ``B_tx .. B_rz`` (a known instrument frame ``base_frame``), ``t_x ..``
        (a known target), or errors (held at 0).

    Notes
    -----
    The standard errors are those of the linearised problem at the solution,
    ``(J^T W^2 J)^-1 s^2`` for the linear loss; for a robust one the covariance of
    an M-estimate, ``sum(psi^2) / dof · A^-1 (J^T J) A^-1`` with ``A = J^T diag(psi') J``
    and ``psi`` the loss's influence function on the weighted residuals, so that
    down-weighted outliers do not inflate them (``f_scale`` applies to the
    weighted residuals).
    """
    mm = measurement_model(model)
    B0, t0, Rt0 = _start_frames(base_frame, target, pose)
    target_start = _target_start(t0, Rt0, pose)
    analysis = identifiability(
        mm,
        q_poses,
        None,
        B0,
        target_start,
        tolerance=tolerance,
        parameters=parameters,
        pose=pose,
        sigma_mm=sigma_mm,
        sigma_deg=sigma_deg,
        known=known,
    )
    mask = analysis.identifiable_mask()
    return _fit(
        mm,
        q_poses,
        measured,
        B0,
        t0,
        mask,
        analysis,
        loss,
        f_scale,
        method,
        parameters,
        max_nfev,
        pose,
        Rt0,
        sigma_mm,
        sigma_deg,
        prior_sigma,
    )


def _start_frames(base_frame, target, pose):
    if not pose:
        B0, t0 = _frame(base_frame, target)
        return B0, t0, None
    B0, _ = _frame(base_frame, None)
    t0, Rt0 = _pose_target(target)
    return B0, t0, Rt0


def _target_start(t0, Rt0, pose):
    if not pose:
        return t0
    return frame_matrix(Rt0, t0)


def register(
    model,
    q_poses,
    measured,
    base_frame=None,
    target=None,
    loss: str = "linear",
    f_scale: float = 1.0,
    method: str = "trf",
    tolerance: float = 1e-9,
    parameters=None,
    max_nfev: int | None = None,
    pose: bool = False,
    sigma_mm=None,
    sigma_deg=None,
    known=(),
) -> Calibration:
    """Registration only, the before-calibration baseline: every error 0
    (nominal geometry), the identifiable ones of ``b`` and ``t`` (and, with
    ``pose``, ``c``) fitted as in :func:`identify` (same ``pose``, ``sigma_mm``
    and ``sigma_deg``)."""
    mm = measurement_model(model)
    B0, t0, Rt0 = _start_frames(base_frame, target, pose)
    J = measurement_jacobian(mm, q_poses, None, B0, _target_start(t0, Rt0, pose), parameters=parameters, pose=pose)
    weights = row_weights(J.shape[0] // (6 if pose else 3), pose, sigma_mm, sigma_deg)
    if weights is not None:
        J = J * weights[:, None]
    m = mm.n_errors
    names, units = (mm.pose_names, mm.pose_units) if pose else (mm.names, mm.units)
    analysis = _analyse(J[:, m:], names[m:], units[m:], 0, tolerance, 1e-12, 1e-6, [k for k in known if k in names[m:]])
    mask = np.concatenate([np.zeros(m, dtype=bool), analysis.identifiable_mask()])
    return _fit(
        mm,
        q_poses,
        measured,
        B0,
        t0,
        mask,
        analysis,
        loss,
        f_scale,
        method,
        parameters,
        max_nfev,
        pose,
        Rt0,
        sigma_mm,
        sigma_deg,
    )


__all__ = ["LOSSES", "Calibration", "identify", "register"]
