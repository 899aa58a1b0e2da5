"""Compensation: joint commands with which the real robot reaches the nominal pose.

Given nominal joint commands ``q`` and the (identified) errors ``e`` of the
robot, find ``q_c`` with (docs/concepts.md#calibration-the-measurement-model)

.. math::

    T_{real}(0,n+1)(q_c) = T_{nominal}(0,n+1)(q),

``T_real`` the geometric model with the errors ``e`` (``q_c + dq``, ``l + dl``),
``T_nominal`` the same model with every error 0. Both are the tool frame
``{n+1}`` in the base frame ``{0}``; positions in mm, joint values in deg
(revolute) or mm (prismatic).

Residuals at ``q_c``: the position error ``e_p = p_nom(q) - p_real(q_c)`` (mm,
in ``{0}``) and the orientation error
``e_w = log(R_nom(q) R_real(q_c)^T)``, the rotation vector (deg, in ``{0}``)
that turns the real tool frame onto the nominal one; its norm is the angle
between the two. The joint Jacobian of the real model is exact: the SymEngine
derivatives of ``model.frame0["position"]`` and ``["rotation"]`` with respect to
the joint symbols, compiled once (:class:`CompensationModel`) and evaluated at
the errors given, ``J_p = dp/dq`` (mm per deg or mm) and
``J_w = vee(dR/dq R^T)`` (deg per deg or mm, the spatial angular velocity).

Newton steps, batched over all rows (one call of the compiled function and
stacked SVD pseudo-inverses per iteration, rows that have converged are left
out):

* ``n >= 6`` joints, the whole pose: ``[J_p; J_w] s = [e_p; e_w]``, solved with
  the pseudo-inverse. Six joints: the Newton step. Seven or more (redundancy):
  the minimum-norm step ``s = J^+ e`` (interface units, deg and mm), the
  smallest joint change that solves the linearised equations; from ``q``, the
  sum of these steps is, to first order, the smallest change ``|q_c - q|``
  (its component along the self-motion is second order).
* ``n < 6``: the position exactly and the orientation in least squares as well
  as the joints allow: ``s = J_p^+ e_p + A^+ (e_w - J_w J_p^+ e_p)`` with
  ``A = J_w (I - J_p^+ J_p)`` (Gauss-Newton for the angle ``|e_w|`` within the
  joint motions that keep the position; orientation components weighted
  equally, in deg). The remaining angle is reported in
  :attr:`Compensation.orientation_error_deg_after`.

A step is scaled down so that no joint moves more than ``max_step`` (deg or mm)
per iteration, and a step after which the merit ``|e_p|^2 + |e_w|^2`` (mm^2 +
deg^2; ``10^6 |e_p|^2 + |e_w|^2`` with fewer than six joints) has grown is
halved (backtracking from the last accepted iterate; each halving counts as an
iteration). Joint limits (``(n, 2)``, deg or mm) are respected by
projection: the start is clipped into the limits, a joint at a limit that a
step would push outwards is held there (its column removed from that step) and
every iterate is clipped. A row has converged when ``|e_p| <= tol_mm`` and, with
six or more joints, ``|e_w| <= tol_deg``; with fewer, when ``|e_p| <= tol_mm``
and the step is at most ``step_tol`` (the orientation is stationary). Rows that
have not converged after ``max_iterations`` (out of reach, blocked by a limit,
singular) raise :class:`~kinerr.errors.KinerrError` naming the rows (1-based)
and their remaining errors, or, with ``strict=False``, are returned with
``converged`` False.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.symbolic import KinematicModel
from kinerr.units import DEG

from .model import ToolPoseDerivatives, rotation_log, vee

#: With fewer than six joints, the weight of the position in the merit of the backtracking (per mm^2, deg^2 = 1).
_POSITION_WEIGHT = 1e6


class CompensationModel(ToolPoseDerivatives):
    """The real model's tool pose and its joint Jacobian, compiled once
    (:class:`~kinerr.analysis.calibration.model.ToolPoseDerivatives` with
    ``wrt="joints"``: ``dp/dq_k``, ``dR/dq_k`` for every joint).

    Parameters
    ----------
    model : KinematicModel
    backend : str, optional
        ``"llvm"`` (default where available) or ``"lambda"``.
    """

    def __init__(self, model: KinematicModel, backend: str | None = None):
        super().__init__(model, "joints", backend)

    @property
    def n(self) -> int:
        return self.model.robot.n

    def terms(self, q, errors=None, parameters=None):
        """``p``, ``R`` of ``T(0,n+1)`` and their joint derivatives at every row of ``q``.

        Parameters
        ----------
        q : array (N, n)
            Joint coordinates, deg (revolute) or mm (prismatic).
        errors : array (m,) or dict, optional
            The errors, deg and mm (:meth:`error_vector`); default 0.
        parameters : array (p,), optional
            Nominal parameters in the robot's order; default the robot's.

        Returns
        -------
        p : array (N, 3), mm, in ``{0}``
        R : array (N, 3, 3)
        dp : array (N, 3, n), mm per deg or per mm
        dR : array (N, 3, 3, n), per deg or per mm
        """
        return self.evaluate(q, errors, parameters)


def compensation_model(model) -> CompensationModel:
    """``model`` compiled for compensation (a :class:`CompensationModel` is returned as is).

    Parameters
    ----------
    model : KinematicModel or CompensationModel

    Returns
    -------
    CompensationModel

    Raises
    ------
    KinerrError
        Never for a derived model.
    """
    return model if isinstance(model, CompensationModel) else CompensationModel(model)


@dataclass(frozen=True)
class Compensation:
    """The result of :func:`compensate`.

    Attributes
    ----------
    q : array (N, n) or (n,)
        The nominal commands, deg or mm (shape as given).
    q_command : array (N, n) or (n,)
        The compensated commands ``q_c``, deg or mm (shape as given).
    position_error_mm_before, position_error_mm_after : array (N,)
        ``|p_nom(q) - p_real(q)|`` and ``|p_nom(q) - p_real(q_c)|``, mm.
    orientation_error_deg_before, orientation_error_deg_after : array (N,)
        The angle between the nominal tool frame at ``q`` and the real one at
        ``q`` and at ``q_c``, deg (after: what remains; with fewer than six
        joints, the least-squares remainder).
    iterations : array (N,) of int
        Newton steps taken per row (0: ``q`` already reached the pose).
    converged : array (N,) of bool
    at_limit : array (N, n) of bool
        Joints of ``q_c`` at a joint limit.
    full_pose : bool
        Six or more joints: the whole pose was matched (else the position, and
        the orientation in least squares).
    """

    q: np.ndarray
    q_command: np.ndarray
    position_error_mm_before: np.ndarray
    position_error_mm_after: np.ndarray
    orientation_error_deg_before: np.ndarray
    orientation_error_deg_after: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    at_limit: np.ndarray
    full_pose: bool

    def _repr_html_(self) -> str:
        """Jupyter: per row, the position (mm) and orientation (deg) errors before and
        after, the Newton steps, and the compensated commands ``q_c`` (deg or mm)."""
        q_command = np.atleast_2d(self.q_command)
        rows = [
            [
                k + 1,
                float(np.atleast_1d(self.position_error_mm_before)[k]),
                float(np.atleast_1d(self.position_error_mm_after)[k]),
                float(np.atleast_1d(self.orientation_error_deg_before)[k]),
                float(np.atleast_1d(self.orientation_error_deg_after)[k]),
                int(np.atleast_1d(self.iterations)[k]),
                "yes" if np.atleast_1d(self.converged)[k] else "no",
                "[" + ", ".join(_html.fixed(v) for v in q_command[k]) + "]",
            ]
            for k in range(q_command.shape[0])
        ]
        header = ["row", "position before", "after", "orientation before", "after", "iterations", "converged", "q_c"]
        what = "the whole pose" if self.full_pose else "the position exactly, the orientation in least squares"
        return _html.block(
            f"compensated joint commands ({what})",
            _html.table(header, rows, units=["", "mm", "mm", "deg", "deg", "", "", "deg | mm"], number=_html.general),
        )

    @property
    def correction(self) -> np.ndarray:
        """``q_c - q``, deg or mm."""
        return self.q_command - self.q


def _limits(limits, n: int):
    if limits is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    L = np.asarray(limits, dtype=float)
    if L.shape != (n, 2) or np.any(np.isnan(L)) or np.any(L[:, 1] < L[:, 0]):
        raise KinerrError(f"limits: expected an ({n}, 2) array of (lower, upper), deg or mm")
    return L[:, 0], L[:, 1]


def _residuals(p_target, R_target, p, R):
    """``e_p`` (mm) and ``e_w = log(R_target R^T)`` (deg), (N, 3) each."""
    e_w = rotation_log(R_target @ np.transpose(R, (0, 2, 1))) / DEG
    return p_target - p, e_w


def _steps(Jp, Jw, e_p, e_w, d, free, full: bool, rcond: float) -> np.ndarray:
    """Batched Newton steps (N, n); joints not ``free`` do not move."""
    n = Jp.shape[2]
    mask = free[:, None, :].astype(float)
    Jp, Jw, d = Jp * mask, Jw * mask, d * free
    eye = np.eye(n)
    if full:
        J = np.concatenate([Jp, Jw], axis=1)
        Jplus = np.linalg.pinv(J, rcond=rcond)
        step = (Jplus @ np.hstack([e_p, e_w])[:, :, None])[:, :, 0]
        null = eye - Jplus @ J
    else:
        Pplus = np.linalg.pinv(Jp, rcond=rcond)
        step = (Pplus @ e_p[:, :, None])[:, :, 0]
        P = eye - Pplus @ Jp
        A = Jw @ P
        Aplus = np.linalg.pinv(A, rcond=rcond)
        step = step + (Aplus @ (e_w - (Jw @ step[:, :, None])[:, :, 0])[:, :, None])[:, :, 0]
        null = P - Aplus @ A
    return step - (null @ d[:, :, None])[:, :, 0]


@dataclass(frozen=True)
class CompensationOptions:
    """Tolerances and step control of the Newton iteration of :func:`compensate`.

    Parameters
    ----------
    tol_mm, tol_deg : float
        Convergence tolerances of the position (mm, in ``{0}``) and orientation
        (deg) errors.
    step_tol : float
        With fewer than six joints, the largest joint step (deg or mm) at
        convergence (the orientation least squares is stationary).
    max_iterations : int
        Newton steps per row at most.
    max_step : float
        Largest joint change per step, deg or mm.
    rcond : float
        Relative cut-off of the singular values of the pseudo-inverses.
    """

    tol_mm: float = 1e-9
    tol_deg: float = 1e-9
    step_tol: float = 1e-9
    max_iterations: int = 50
    max_step: float = 5.0
    rcond: float = 1e-10


class _Newton:
    """The state of the batched Newton iteration of :func:`compensate` (every row)."""

    def __init__(self, cm, Q, e, lo, hi, parameters):
        N, n = Q.shape
        self.cm, self.e, self.lo, self.hi, self.parameters = cm, e, lo, hi, parameters
        self.n, self.full = n, n >= 6
        self.p_target, self.R_target, _, _ = cm.terms(Q, None, parameters)
        p0, R0, _, _ = cm.terms(Q, e, parameters)
        self.e_p0, self.e_w0 = _residuals(self.p_target, self.R_target, p0, R0)
        self.qc = np.clip(Q, lo, hi)
        self.iterations = np.zeros(N, dtype=int)
        self.converged = np.zeros(N, dtype=bool)
        self.pos_after = np.empty(N)
        self.ori_after = np.empty(N)
        self.q_accepted = self.qc.copy()  # the last accepted iterate of every row
        self.merit_accepted = np.full(N, np.inf)
        self.last_step = np.zeros((N, n))

    def step(self, active, k: int, options: CompensationOptions) -> np.ndarray | None:
        """Iteration ``k`` on the rows ``active``: the rows still active after it (None: the last one)."""
        lo, hi, n, full, rcond = self.lo, self.hi, self.n, self.full, options.rcond
        qc, last_step, max_iterations = self.qc, self.last_step, options.max_iterations
        p, R, dp, dR = self.cm.terms(qc[active], self.e, self.parameters)
        e_p, e_w = _residuals(self.p_target[active], self.R_target[active], p, R)
        pos = np.linalg.norm(e_p, axis=1)
        ori = np.linalg.norm(e_w, axis=1)
        merit = (pos**2 + ori**2) if full else (_POSITION_WEIGHT * pos**2 + ori**2)
        # backtracking: a step that made the merit grow is halved (from the last accepted iterate)
        worse = merit > self.merit_accepted[active] * (1.0 + 1e-12) + 1e-24
        if k == max_iterations:
            worse[:] = False
        if np.any(worse):
            rows = active[worse]
            last_step[rows] *= 0.5
            qc[rows] = np.clip(self.q_accepted[rows] + last_step[rows], lo, hi)
            self.iterations[rows] += 1
        good = ~worse
        rows = active[good]
        self.pos_after[rows], self.ori_after[rows] = pos[good], ori[good]
        self.q_accepted[rows] = qc[rows]
        self.merit_accepted[rows] = merit[good]
        e_p, e_w, dp, dR, R = e_p[good], e_w[good], dp[good], dR[good], R[good]
        Jw = vee(np.einsum("nabk,ncb->nkac", dR, R)) / DEG  # (N, n, 3): spatial, deg per unit
        Jw = np.transpose(Jw, (0, 2, 1))
        d = np.zeros((rows.size, n))  # (a pull towards q, s -= (I - J^+ J) d, is not used)
        free = np.ones((rows.size, n), dtype=bool)
        step = _steps(dp, Jw, e_p, e_w, d, free, full, rcond)
        blocked = ((qc[rows] <= lo) & (step < 0.0)) | ((qc[rows] >= hi) & (step > 0.0))
        held = np.flatnonzero(blocked.any(axis=1))
        if held.size:
            step[held] = (
                _steps(dp[held], Jw[held], e_p[held], e_w[held], d[held], ~blocked[held], full, rcond) * ~blocked[held]
            )
        done = pos[good] <= options.tol_mm
        if full:
            done &= ori[good] <= options.tol_deg
            if n > 6:
                done &= np.abs(step).max(axis=1) <= max(options.step_tol, 1e-3 * float(options.tol_deg))
        else:
            done &= np.abs(step).max(axis=1) <= options.step_tol
        self.converged[rows[done]] = True
        if k == max_iterations:
            return None
        go = rows[~done]
        step = step[~done]
        largest = np.abs(step).max(axis=1) if go.size else np.zeros(0)
        scale = np.where(largest > options.max_step, options.max_step / np.maximum(largest, 1e-300), 1.0)
        last_step[go] = step * scale[:, None]
        qc[go] = np.clip(qc[go] + last_step[go], lo, hi)
        self.iterations[go] += 1
        return np.union1d(go, active[worse])

    def raise_unconverged(self, at_limit: np.ndarray) -> None:
        """:class:`~kinerr.errors.KinerrError` naming the first rows that did not converge, if any."""
        failed = np.flatnonzero(~self.converged)
        if not failed.size:
            return
        parts = []
        for r in failed[:5]:
            joints = [str(j + 1) for j in np.flatnonzero(at_limit[r])]
            where = f"; joint(s) {', '.join(joints)} at a limit" if joints else ""
            parts.append(
                f"row {r + 1}: position error {self.pos_after[r]:.3g} mm, orientation error "
                f"{self.ori_after[r]:.3g} deg after {self.iterations[r]} iterations{where}"
            )
        more = f" (and {failed.size - 5} more rows)" if failed.size > 5 else ""
        raise KinerrError(
            "compensation did not converge (target out of reach within the joint limits, or singular): "
            + "; ".join(parts)
            + more
        )


def compensate(
    model, q, errors, limits=None, *, parameters=None, strict: bool = True, options: CompensationOptions | None = None
) -> Compensation:
    """Joint commands ``q_c`` with ``T_real(0,n+1)(q_c) = T_nominal(0,n+1)(q)``.

    The real robot (``errors``) commanded to ``q_c`` puts its tool frame
    ``{n+1}`` where the nominal robot (every error 0) puts it at ``q``: the
    whole pose with six or more joints (the smallest change ``|q_c - q|`` with
    seven or more), the position exactly and the orientation in least squares
    with fewer. Method, residuals and convergence: see :mod:`.compensate`.

    Parameters
    ----------
    model : KinematicModel or CompensationModel
        The robot's model (compile it once with :func:`compensation_model`
        when calling repeatedly).
    q : array (N, n) or (n,)
        Nominal joint commands, deg (revolute) or mm (prismatic).
    errors : array (m,) or dict
        The robot's errors, deg and mm, in the order of
        :func:`kinerr.numeric.error_symbols` (``dq`` first) or by name.
    limits : array (n, 2), optional
        Lower and upper joint limits, deg or mm; default none.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    strict : bool
        True (default): a row that does not converge raises
        :class:`~kinerr.errors.KinerrError` naming the row (1-based), its
        remaining position (mm) and orientation (deg) errors and the joints at
        a limit. False: such rows are returned with ``converged`` False and
        their last iterate as ``q_command``.
    options : CompensationOptions, optional
        Tolerances (mm, deg), the iteration cap and the step control; default
        ``CompensationOptions()``.

    Returns
    -------
    Compensation

    Raises
    ------
    KinerrError
        ``q`` of the wrong shape, limits that are not (n, 2) lower and upper
        values, unknown error names, and with ``strict`` rows that did not
        converge.

    >>> import numpy as np
    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> model = derive_model(load_robot("puma-560", error_model="dh"))
    >>> errors = {"dq2": 0.2, "da2": 0.3}
    >>> c = compensate(model, [10, -30, 40, 20, 50, 30], errors)
    >>> bool(c.converged[0]), bool(c.position_error_mm_after[0] < 1e-9)
    (True, True)
    """
    options = CompensationOptions() if options is None else options
    cm = compensation_model(model)
    n = cm.n
    Q = np.asarray(q, dtype=float)
    single = Q.ndim == 1
    Q = np.atleast_2d(Q)
    if Q.ndim != 2 or Q.shape[1] != n:
        raise KinerrError(f"q: expected {n} joint values per row, got shape {np.shape(q)}")
    e = cm.error_vector(errors)
    lo, hi = _limits(limits, n)
    newton = _Newton(cm, Q, e, lo, hi, parameters)
    active = np.arange(Q.shape[0])
    for k in range(int(options.max_iterations) + 1):
        if active.size == 0:
            break
        active = newton.step(active, k, options)
        if active is None:
            break
    qc = newton.q_accepted
    at_limit = (qc <= lo) | (qc >= hi)
    if strict:
        newton.raise_unconverged(at_limit)
    return Compensation(
        q=Q[0].copy() if single else Q.copy(),
        q_command=qc[0] if single else qc,
        position_error_mm_before=np.linalg.norm(newton.e_p0, axis=1),
        position_error_mm_after=newton.pos_after,
        orientation_error_deg_before=np.linalg.norm(newton.e_w0, axis=1),
        orientation_error_deg_after=newton.ori_after,
        iterations=newton.iterations,
        converged=newton.converged,
        at_limit=at_limit,
        full_pose=newton.full,
    )


__all__ = ["Compensation", "CompensationModel", "CompensationOptions", "compensate", "compensation_model"]
