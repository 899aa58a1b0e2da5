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
stacked SVDs per iteration, rows that have converged are left out):

* ``n >= 6`` joints, the whole pose: ``[J_p; J_w] s = [e_p; e_w]`` (mm and deg
  weighted alike), solved by damped least squares on the SVD
  ``J = sum_i sigma_i u_i v_i^T``: ``s = sum_i sigma_i / (sigma_i^2 + lambda^2)
  (u_i . e) v_i`` with ``lambda = 0`` (the minimum-norm Newton step) while the
  smallest singular value is at least ``damping_threshold`` and
  ``lambda^2 = (1 - (sigma_min / damping_threshold)^2) damping^2`` below it
  (the singularity-robust inverse of Nakamura and Hanafusa): near a singularity
  (the PUMA's wrist at ``q5 = 0``) the joints move little for what they gain,
  and what is left after ``max_iterations`` is the row's residual instead of a
  swing of the wrist. Seven or more joints (redundancy): the minimum-norm step
  ``s = J^+ e`` (interface units, deg and mm), the smallest joint change that
  solves the linearised equations; from the start, the sum of these steps is,
  to first order, the smallest change ``|q_c - q|`` (its component along the
  self-motion is second order).
* the position only (Cartesian targets without an orientation,
  :mod:`.cartesian`): ``J_p s = e_p``, damped the same way.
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
and the step is at most ``step_tol`` (the orientation is stationary).

Every row gets a status (:data:`ROW_STATUSES`): ``ok`` (converged), ``limit``
(not converged with a joint at a limit), ``unreachable`` (not converged and
farther than ``unreachable_mm`` or ``unreachable_deg`` from the target) or
``residual`` (not converged, nearer: :attr:`Compensation.position_error_mm_after`
and :attr:`Compensation.orientation_error_deg_after` say how near). No row aborts
the others; ``strict=True`` raises :class:`~kinerr.errors.KinerrError` naming the
rows (1-based) that did not converge and their remaining errors.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.numeric import example_inputs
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
    status : array (N,) of str
        Per row (:data:`ROW_STATUSES`): ``ok`` (reached within the tolerances),
        ``residual`` (not reached, left within ``unreachable_mm`` / ``unreachable_deg``
        of the pose: near a singularity, damped), ``limit`` (not reached, a joint at a
        limit) or ``unreachable``.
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
    status: np.ndarray

    def _repr_html_(self) -> str:
        """Jupyter: per row, the position (mm) and orientation (deg) errors before and
        after, the Newton steps, the status and the compensated commands ``q_c`` (deg or mm)."""
        q_command = np.atleast_2d(self.q_command)
        rows = [
            [
                k + 1,
                float(np.atleast_1d(self.position_error_mm_before)[k]),
                float(np.atleast_1d(self.position_error_mm_after)[k]),
                float(np.atleast_1d(self.orientation_error_deg_before)[k]),
                float(np.atleast_1d(self.orientation_error_deg_after)[k]),
                int(np.atleast_1d(self.iterations)[k]),
                str(np.atleast_1d(self.status)[k]),
                "[" + ", ".join(_html.fixed(v) for v in q_command[k]) + "]",
            ]
            for k in range(q_command.shape[0])
        ]
        header = ["row", "position before", "after", "orientation before", "after", "iterations", "status", "q_c"]
        what = "the whole pose" if self.full_pose else "the position exactly, the orientation in least squares"
        return _html.block(
            f"compensated joint commands ({what})",
            _html.table(header, rows, units=["", "mm", "mm", "deg", "deg", "", "", "deg | mm"], number=_html.general),
        )

    @property
    def correction(self) -> np.ndarray:
        """``q_c - q``, deg or mm."""
        return self.q_command - self.q

    @property
    def steps(self) -> np.ndarray:
        """``|q_c(k) - q_c(k-1)|`` (N, n), deg or mm: how far each joint moves from the previous
        row (the first row: 0)."""
        return row_steps(self.q_command)


def _limits(limits, n: int):
    if limits is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    L = np.asarray(limits, dtype=float)
    if L.shape != (n, 2) or np.any(np.isnan(L)) or np.any(L[:, 1] < L[:, 0]):
        raise KinerrError(f"limits: expected an ({n}, 2) array of (lower, upper), deg or mm")
    return L[:, 0], L[:, 1]


def _residuals(p_target, R_target, p, R):
    """``e_p`` (mm) and ``e_w = log(R_target R^T)`` (deg), (N, 3) each (``e_w`` 0 without ``R_target``)."""
    if R_target is None:
        return p_target - p, np.zeros_like(p)
    e_w = rotation_log(R_target @ np.transpose(R, (0, 2, 1))) / DEG
    return p_target - p, e_w


def _damped(J, e, rcond: float, threshold: float, damping: float):
    """Batched damped least squares ``s = sum_i sigma_i / (sigma_i^2 + lambda^2) (u_i . e) v_i``
    of ``J s = e`` (``J`` (N, k, n), ``e`` (N, k)): the minimum-norm step (singular values below
    ``rcond`` times the largest cut) where the smallest singular value is at least ``threshold``,
    else ``lambda^2 = (1 - (sigma_min / threshold)^2) damping^2``. Returns the step and sigma_min."""
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    smallest = S[:, -1]
    lam2 = np.where(smallest < threshold, (1.0 - (smallest / threshold) ** 2) * damping**2, 0.0)[:, None]
    keep = (S > rcond * S[:, :1]) | (lam2 > 0.0)
    denominator = S**2 + lam2
    factor = np.divide(S, denominator, out=np.zeros_like(S), where=keep & (denominator > 0.0))
    coefficients = factor * np.einsum("nkr,nk->nr", U, e)
    return np.einsum("nri,nr->ni", Vt, coefficients), smallest


def _steps(Jp, Jw, e_p, e_w, free, mode: str, options) -> tuple[np.ndarray, np.ndarray]:
    """Batched steps (N, n) and the smallest singular value (N,); joints not ``free`` do not move."""
    mask = free[:, None, :].astype(float)
    Jp, Jw = Jp * mask, Jw * mask
    rcond = options.rcond
    if mode == "pose":
        J = np.concatenate([Jp, Jw], axis=1)
        return _damped(J, np.hstack([e_p, e_w]), rcond, options.damping_threshold, options.damping)
    if mode == "position":
        return _damped(Jp, e_p, rcond, options.damping_threshold, options.damping)
    # fewer than six joints: the position exactly, the orientation in least squares
    n = Jp.shape[2]
    Pplus = np.linalg.pinv(Jp, rcond=rcond)
    step = (Pplus @ e_p[:, :, None])[:, :, 0]
    A = Jw @ (np.eye(n) - Pplus @ Jp)
    Aplus = np.linalg.pinv(A, rcond=rcond)
    step = step + (Aplus @ (e_w - (Jw @ step[:, :, None])[:, :, 0])[:, :, None])[:, :, 0]
    return step, np.linalg.svd(Jp, compute_uv=False)[:, -1]


@dataclass(frozen=True)
class CompensationOptions:
    """Tolerances and step control of the Newton iteration of :func:`compensate`
    (and of :func:`~kinerr.analysis.calibration.cartesian.compensate_targets`).

    Parameters
    ----------
    tol_mm, tol_deg : float
        Convergence tolerances of the position (mm, in ``{0}``) and orientation
        (deg) errors: a row within both is ``ok``.
    step_tol : float
        With fewer than six joints, the largest joint step (deg or mm) at
        convergence (the orientation least squares is stationary).
    max_iterations : int
        Newton steps per row at most.
    max_step : float
        Largest joint change per step, deg or mm.
    rcond : float
        Relative cut-off of the singular values of the pseudo-inverses.
    damping_threshold, damping : float
        Damped least squares near a singularity: where the smallest singular
        value of the Jacobian ``[J_p; J_w]`` (mm and deg per deg or mm) is
        below ``damping_threshold``, the step is damped with
        ``lambda^2 = (1 - (sigma_min / damping_threshold)^2) damping^2``
        (0.01 and 0.01: the PUMA's wrist within about 0.6 deg of ``q5 = 0``).
    unreachable_mm, unreachable_deg : float
        A row not reached that is left farther than this from its target
        (mm, deg) is ``unreachable``, nearer ``residual``.
    """

    tol_mm: float = 1e-9
    tol_deg: float = 1e-9
    step_tol: float = 1e-9
    max_iterations: int = 50
    max_step: float = 5.0
    rcond: float = 1e-10
    damping_threshold: float = 0.01
    damping: float = 0.01
    unreachable_mm: float = 1.0
    unreachable_deg: float = 1.0


#: The status of a row: reached (within the tolerances), left with a small residual (near a
#: singularity, damped), blocked by a joint limit, or out of reach.
ROW_STATUSES = ("ok", "residual", "limit", "unreachable")


class _Newton:
    """The state of the batched Newton iteration (every row): from ``start`` towards the
    targets ``p_target`` (N, 3) mm and ``R_target`` (N, 3, 3) (None: the position only).

    ``mode``: ``"pose"`` (six or more joints, the whole pose), ``"position"`` (the position
    only) or ``"position_ls"`` (fewer than six joints: the position, the orientation in least
    squares)."""

    def __init__(self, cm, start, e, lo, hi, parameters, p_target, R_target, mode: str):
        N, n = start.shape
        self.cm, self.e, self.lo, self.hi, self.parameters = cm, e, lo, hi, parameters
        self.n, self.mode = n, mode
        self.p_target, self.R_target = p_target, R_target
        self.qc = np.clip(start, lo, hi)
        self.iterations = np.zeros(N, dtype=int)
        self.converged = np.zeros(N, dtype=bool)
        self.pos_after = np.full(N, np.inf)
        self.ori_after = np.full(N, np.inf)
        self.smallest = np.full(N, np.inf)
        self.q_accepted = self.qc.copy()  # the last accepted iterate of every row
        self.merit_accepted = np.full(N, np.inf)
        self.last_step = np.zeros((N, n))

    def step(self, active, k: int, options: CompensationOptions) -> np.ndarray | None:
        """Iteration ``k`` on the rows ``active``: the rows still active after it (None: the last one)."""
        lo, hi, n, mode = self.lo, self.hi, self.n, self.mode
        qc, last_step, max_iterations = self.qc, self.last_step, options.max_iterations
        p, R, dp, dR = self.cm.terms(qc[active], self.e, self.parameters)
        R_target = None if self.R_target is None else self.R_target[active]
        e_p, e_w = _residuals(self.p_target[active], R_target, p, R)
        pos = np.linalg.norm(e_p, axis=1)
        ori = np.linalg.norm(e_w, axis=1)
        merit = (_POSITION_WEIGHT * pos**2 + ori**2) if mode == "position_ls" else (pos**2 + ori**2)
        merit = np.where(np.isfinite(merit), merit, np.inf)
        # backtracking: a step that made the merit grow is halved (from the last accepted iterate)
        worse = merit > self.merit_accepted[active] * (1.0 + 1e-12) + 1e-24
        if k == max_iterations:
            worse[:] = False
        if np.any(worse):
            rows = active[worse]
            last_step[rows] *= 0.5
            qc[rows] = np.clip(self.q_accepted[rows] + last_step[rows], lo, hi)
            self.iterations[rows] += 1
        good = ~worse & np.isfinite(merit)
        rows = active[good]
        self.pos_after[rows], self.ori_after[rows] = pos[good], ori[good]
        self.q_accepted[rows] = qc[rows]
        self.merit_accepted[rows] = merit[good]
        e_p, e_w, dp, dR, R = e_p[good], e_w[good], dp[good], dR[good], R[good]
        Jw = vee(np.einsum("nabk,ncb->nkac", dR, R)) / DEG  # (N, n, 3): spatial, deg per unit
        Jw = np.transpose(Jw, (0, 2, 1))
        free = np.ones((rows.size, n), dtype=bool)
        step, smallest = _steps(dp, Jw, e_p, e_w, free, mode, options)
        self.smallest[rows] = smallest
        blocked = ((qc[rows] <= lo) & (step < 0.0)) | ((qc[rows] >= hi) & (step > 0.0))
        held = np.flatnonzero(blocked.any(axis=1))
        if held.size:
            step[held] = _steps(dp[held], Jw[held], e_p[held], e_w[held], ~blocked[held], mode, options)[0]
            step[held] *= ~blocked[held]
        done = pos[good] <= options.tol_mm
        if mode == "pose":
            done &= ori[good] <= options.tol_deg
            if n > 6:
                done &= np.abs(step).max(axis=1) <= max(options.step_tol, 1e-3 * float(options.tol_deg))
        elif mode == "position":
            if n > 3:
                done &= np.abs(step).max(axis=1) <= max(options.step_tol, 1e-3 * float(options.tol_mm))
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

    def run(self, options: CompensationOptions) -> _Newton:
        active = np.arange(self.qc.shape[0])
        for k in range(int(options.max_iterations) + 1):
            if active.size == 0:
                break
            active = self.step(active, k, options)
            if active is None:
                break
        return self

    def statuses(self, at_limit: np.ndarray, options: CompensationOptions) -> np.ndarray:
        """Every row's status (:data:`ROW_STATUSES`)."""
        far = ~np.isfinite(self.pos_after) | (self.pos_after > options.unreachable_mm)
        if self.mode == "pose":
            far |= ~np.isfinite(self.ori_after) | (self.ori_after > options.unreachable_deg)
        status = np.where(far, "unreachable", "residual").astype(object)
        status[~self.converged & at_limit.any(axis=1)] = "limit"
        status[self.converged] = "ok"
        return status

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


def default_errors(cm) -> dict:
    """The errors the robot file gives (``[example] dq``, ``[example.errors]`` and, for a model
    that has them, ``[compliance]``): what ``kinerr compensate`` uses without ``--dq``/``--param``."""
    robot = cm.model.robot
    ex = example_inputs(robot)
    known = {e.name for e in cm.errors}
    values = {f"dq{i}": v for i, v in enumerate(ex.dq, start=1)} | dict(ex.errors) | dict(robot.compliance or ())
    return {name: float(v) for name, v in values.items() if name in known}


def error_values(cm, errors) -> np.ndarray:
    """The errors as an array in the order of ``cm.errors`` (deg, mm): None gives
    :func:`default_errors`; a mapping name -> value (missing names 0; a sequence of
    ``(name, value)`` pairs, as :class:`kinerr.numeric.Inputs` holds them, is read as one);
    or an array of every error in order."""
    if errors is None:
        return cm.error_vector(default_errors(cm))
    if isinstance(errors, Mapping):
        return cm.error_vector(dict(errors))
    if (
        isinstance(errors, (tuple, list))
        and errors
        and all(isinstance(pair, (tuple, list)) and len(pair) == 2 and isinstance(pair[0], str) for pair in errors)
    ):
        return cm.error_vector(dict(errors))
    return cm.error_vector(errors)


def row_steps(q_command, start=None) -> np.ndarray:
    """``|q_k - q_(k-1)|`` (N, n) of consecutive rows of ``q_command`` (deg or mm): the
    first row's against ``start`` (n,) if given, else 0."""
    Q = np.atleast_2d(np.asarray(q_command, dtype=float))
    first = np.zeros((1, Q.shape[1])) if start is None else np.abs(Q[:1] - np.asarray(start, dtype=float))
    return np.vstack([first, np.abs(np.diff(Q, axis=0))]) if len(Q) else np.zeros((0, Q.shape[1]))


def step_warnings(steps, max_step: float) -> list[str]:
    """Per row, the joints that moved more than ``max_step`` (deg or mm) from the previous
    row (``"q4 q6"``), ``""`` for none."""
    over = np.asarray(steps) > max_step
    return [" ".join(f"q{j + 1}" for j in np.flatnonzero(row)) for row in over]


def compensation_summary(status, position_mm, orientation_deg, steps, warned, max_step: float, revolute) -> dict:
    """The summary of a compensated path: rows, the count of each status (:data:`ROW_STATUSES`), the
    worst position (mm) and orientation (deg) residuals, the largest step between consecutive rows
    (its value in deg or mm as ``revolute`` says of its joint, 1-based row and joint), ``max_step``
    and the rows over it (``warned``: :func:`step_warnings`). ``steps``: :func:`row_steps`, (N, n)."""
    counts = Counter(str(s) for s in status)
    steps = np.asarray(steps, dtype=float)
    worst = np.unravel_index(int(np.argmax(steps)), steps.shape) if steps.size else (0, 0)
    return {
        "rows": len(status),
        "status": {name: counts.get(name, 0) for name in ROW_STATUSES},
        "worst_residual_mm": float(np.max(position_mm)) if len(position_mm) else 0.0,
        "worst_residual_deg": float(np.max(orientation_deg)) if len(orientation_deg) else 0.0,
        "worst_step": {
            "value": float(steps[worst]) if steps.size else 0.0,
            "row": int(worst[0]) + 1,
            "joint": f"q{int(worst[1]) + 1}",
            "unit": "deg" if revolute[int(worst[1])] else "mm",
        },
        "max_step": max_step,
        "rows_over_max_step": sum(1 for w in warned if w),
    }


def compensate(
    model,
    q,
    errors=None,
    limits=None,
    *,
    parameters=None,
    strict: bool = False,
    options: CompensationOptions | None = None,
) -> Compensation:
    """Joint commands ``q_c`` with ``T_real(0,n+1)(q_c) = T_nominal(0,n+1)(q)``.

    The real robot (``errors``) commanded to ``q_c`` puts its tool frame
    ``{n+1}`` where the nominal robot (every error 0) puts it at ``q``: the
    whole pose with six or more joints (the smallest change ``|q_c - q|`` with
    seven or more), the position exactly and the orientation in least squares
    with fewer. Method, residuals and convergence: see :mod:`.compensate`.
    Every row gets a status (:data:`ROW_STATUSES`); none aborts the others.

    Parameters
    ----------
    model : KinematicModel or CompensationModel
        The robot's model (compile it once with :func:`compensation_model`
        when calling repeatedly).
    q : array (N, n) or (n,)
        Nominal joint commands, deg (revolute) or mm (prismatic).
    errors : mapping, optional
        The robot's errors by name -> value (deg and mm, missing names 0), or an
        array of all of them in the order of :func:`kinerr.numeric.error_symbols`
        (``dq`` first). Default (None): the robot file's example errors
        (``[example] dq`` and ``[example.errors]``, and ``[compliance]`` for a
        compliant model), as ``kinerr compensate`` uses; ``{}`` for none.
    limits : array (n, 2), optional
        Lower and upper joint limits, deg or mm; default none.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    strict : bool
        False (default): rows that are not reached are returned with their
        status (``residual``, ``limit``, ``unreachable``), ``converged`` False and
        their last iterate as ``q_command``. True: such a row raises
        :class:`~kinerr.errors.KinerrError` naming the row (1-based), its
        remaining position (mm) and orientation (deg) errors and the joints at
        a limit.
    options : CompensationOptions, optional
        Tolerances (mm, deg), the iteration cap, the step control and the
        damping; default ``CompensationOptions()``.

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
    >>> c = compensate(model, [10, -30, 40, 20, 50, 30], {"dq2": 0.2, "da2": 0.3})
    >>> str(c.status[0]), bool(c.position_error_mm_after[0] < 1e-9)
    ('ok', True)
    """
    options = CompensationOptions() if options is None else options
    cm = compensation_model(model)
    n = cm.n
    Q = np.asarray(q, dtype=float)
    single = Q.ndim == 1
    Q = np.atleast_2d(Q)
    if Q.ndim != 2 or Q.shape[1] != n:
        raise KinerrError(f"q: expected {n} joint values per row, got shape {np.shape(q)}")
    e = error_values(cm, errors)
    lo, hi = _limits(limits, n)
    p_target, R_target, _, _ = cm.terms(Q, None, parameters)
    p0, R0, _, _ = cm.terms(Q, e, parameters)
    e_p0, e_w0 = _residuals(p_target, R_target, p0, R0)
    newton = _Newton(cm, Q, e, lo, hi, parameters, p_target, R_target, "pose" if n >= 6 else "position_ls")
    newton.run(options)
    qc = newton.q_accepted
    at_limit = (qc <= lo) | (qc >= hi)
    if strict:
        newton.raise_unconverged(at_limit)
    return Compensation(
        q=Q[0].copy() if single else Q.copy(),
        q_command=qc[0] if single else qc,
        position_error_mm_before=np.linalg.norm(e_p0, axis=1),
        position_error_mm_after=newton.pos_after,
        orientation_error_deg_before=np.linalg.norm(e_w0, axis=1),
        orientation_error_deg_after=newton.ori_after,
        iterations=newton.iterations,
        converged=newton.converged,
        at_limit=at_limit,
        full_pose=n >= 6,
        status=newton.statuses(at_limit, options),
    )


__all__ = [
    "ROW_STATUSES",
    "Compensation",
    "CompensationModel",
    "CompensationOptions",
    "compensate",
    "compensation_model",
    "compensation_summary",
    "default_errors",
    "error_values",
    "row_steps",
    "step_warnings",
]
