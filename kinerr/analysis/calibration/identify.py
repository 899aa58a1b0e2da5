"""Identification of the errors, B and t from position measurements (least squares)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from kinerr.errors import KinerrError

from .identifiability import Identifiability, _analyse, identifiability
from .model import _frame, _jacobian, corrected_base_frame, measurement_jacobian, measurement_model

#: The losses of :func:`identify` (those of ``scipy.optimize.least_squares``).
LOSSES = ("linear", "huber", "soft_l1", "cauchy")


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`identify` or :func:`register`.

    Attributes
    ----------
    names, units : tuple of str
        All unknowns (:func:`unknown_names`).
    fitted : tuple of str
        The unknowns fitted; all others are fixed (errors at 0, ``b`` at 0,
        ``t`` at its start value).
    errors : array (m,)
        The identified errors, deg and mm (0 where not fitted).
    standard_errors : array (m + 9,)
        Standard error of each unknown, ``sqrt(diag((J^T J)^-1) s^2)``,
        ``s^2 = |r|^2 / (3N - fitted)``, J the Jacobian of the fitted columns at
        the solution; 0 for unknowns not fitted.
    values : array (m + 9,)
        Every unknown at the solution: errors, ``b`` (mm, deg), ``t`` (mm).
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

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def standard_error(self, name: str) -> float:
        return float(self.standard_errors[self.names.index(name)])


def _fit(mm, q, measured, B0, t0, mask, identifiability_result, loss, f_scale, method, parameters, max_nfev):
    if loss not in LOSSES:
        raise KinerrError(f"unknown loss {loss!r} (use {', '.join(LOSSES)})")
    if method == "lm" and loss != "linear":
        raise KinerrError("method 'lm' supports only the linear loss (use method 'trf')")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    measured = np.asarray(measured, dtype=float).reshape(-1, 3)
    m = mm.n_errors
    start = np.concatenate([np.zeros(m + 6), t0])
    index = np.flatnonzero(mask)

    def full(x):
        values = start.copy()
        values[index] = x
        return values

    def terms_of(values):
        return mm.robot_terms(q, values[:m], parameters)

    def residual(x):
        values = full(x)
        p, R, _, _ = terms_of(values)
        B = corrected_base_frame(B0, values[m : m + 6])
        predicted = (p + R @ values[m + 6 :]) @ B[:3, :3].T + B[:3, 3]
        return (predicted - measured).reshape(-1)

    def jacobian(x):
        values = full(x)
        return _jacobian(terms_of(values), B0, values[m : m + 6], values[m + 6 :])[:, index]

    tol = 1e-15 if loss == "linear" else 1e-12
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
    values = full(result.x)
    r = residual(result.x)
    J = jacobian(result.x)
    dof = max(r.size - index.size, 1)
    s2 = float(r @ r) / dof
    standard = np.zeros(values.size)
    covariance = np.linalg.pinv(J.T @ J) * s2
    standard[index] = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    distances = np.linalg.norm(r.reshape(-1, 3), axis=1)
    return Calibration(
        names=mm.names,
        units=mm.units,
        fitted=tuple(mm.names[i] for i in index),
        errors=values[:m],
        standard_errors=standard,
        values=values,
        base_frame=corrected_base_frame(B0, values[m : m + 6]),
        target=values[m + 6 :],
        residuals=-r.reshape(-1, 3),
        rms=float(np.sqrt(np.mean(distances**2))),
        max_residual=float(distances.max()),
        identifiability=identifiability_result,
        success=bool(result.success),
        nfev=int(result.nfev),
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
) -> Calibration:
    """Fit the identifiable errors, ``B`` and ``t`` to position measurements.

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
        Measured target positions, mm, instrument frame.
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

    The standard errors are those of the linearised problem at the solution,
    ``(J^T J)^-1 s^2``, whatever the loss.
    """
    mm = measurement_model(model)
    B0, t0 = _frame(base_frame, target)
    analysis = identifiability(mm, q_poses, None, B0, t0, tolerance=tolerance, parameters=parameters)
    mask = analysis.identifiable_mask()
    return _fit(mm, q_poses, measured, B0, t0, mask, analysis, loss, f_scale, method, parameters, max_nfev)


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
) -> Calibration:
    """Registration only, the before-calibration baseline: every error 0
    (nominal geometry), the identifiable ones of ``b`` and ``t`` fitted as in
    :func:`identify`."""
    mm = measurement_model(model)
    B0, t0 = _frame(base_frame, target)
    J = measurement_jacobian(mm, q_poses, None, B0, t0, parameters=parameters)
    m = mm.n_errors
    analysis = _analyse(J[:, m:], mm.names[m:], mm.units[m:], 0, tolerance, 1e-12, 1e-6)
    mask = np.concatenate([np.zeros(m, dtype=bool), analysis.identifiable_mask()])
    return _fit(mm, q_poses, measured, B0, t0, mask, analysis, loss, f_scale, method, parameters, max_nfev)


__all__ = ["LOSSES", "Calibration", "identify", "register"]
