"""Cartesian compensation: the joint commands with which the real robot reaches given tool poses.

A robot program is a list of tool poses ``T_k`` in the base frame ``{0}`` (positions
mm, orientations; docs/concepts.md#calibration-the-measurement-model). The real
(calibrated) robot reaches ``T_k`` at ``q_k = IK_real(T_k)``: the inverse kinematics on
the real model (its errors ``e``), found by the Newton iteration of :mod:`.compensate`
(the exact joint Jacobian of the real model, damped least squares near a singularity,
the joint limits by projection) **row after row**: row ``k`` starts from the solution
of the last row reached (``ok`` or ``residual``), the first from ``seed``, so a path
stays on one branch (elbow, wrist, shoulder configuration). With seven or more joints
(the Franka Panda) the steps are minimum-norm: each row's solution is, to first order,
the smallest joint change from the previous row's.

A controller that runs its nominal inverse kinematics is sent instead the
pre-distorted targets ``T'_k = FK_nominal(q_k)`` (what RoboDK's program filtering
does): its nominal inverse kinematics of ``T'_k``, on the branch of ``q_k``, gives ``q_k``
back, and the real robot at ``q_k`` is at ``T_k``.

Targets without an orientation (``rotation`` None) fix the position only (the
minimum-norm steps move the orientation as little as they can from the previous row's).
With fewer than six joints the position is reached and the orientation as well as the
joints allow (:mod:`.compensate`): the status says whether the position is reached,
``orientation_error_deg`` what is left of the orientation.
Every row gets a status (:data:`~kinerr.analysis.calibration.compensate.ROW_STATUSES`);
none aborts the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinerr.errors import KinerrError

from .compensate import CompensationOptions, _limits, _Newton, compensation_model, error_values, row_steps

#: Starts tried for the first row when it is not reached from the seed: the seed, then the
#: middle of the limits, then this many random starts within them (a fixed random seed).
FIRST_ROW_STARTS = 16


@dataclass(frozen=True)
class TargetCompensation:
    """The result of :func:`compensate_targets`.

    Attributes
    ----------
    position : array (N, 3)
        The targets' positions, mm, in ``{0}``.
    rotation : array (N, 3, 3) or None
        The targets' orientations (None: the position only).
    q_command : array (N, n)
        The joint commands of the real robot, deg or mm.
    position_error_mm, orientation_error_deg : array (N,)
        What is left at ``q_command``: ``|p_target - p_real(q_c)|`` (mm) and the angle
        between the target and real tool frames (deg; 0 without target orientations).
    iterations : array (N,) of int
    converged : array (N,) of bool
    at_limit : array (N, n) of bool
    status : array (N,) of str
        ``ok``, ``residual``, ``limit`` or ``unreachable`` per row.
    nominal_position : array (N, 3), mm
    nominal_rotation : array (N, 3, 3)
        ``T' = FK_nominal(q_command)``: the pre-distorted targets for a controller that
        runs its nominal inverse kinematics.
    seed : array (n,)
        The start of the first row, deg or mm.
    """

    position: np.ndarray
    rotation: np.ndarray | None
    q_command: np.ndarray
    position_error_mm: np.ndarray
    orientation_error_deg: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    at_limit: np.ndarray
    status: np.ndarray
    nominal_position: np.ndarray
    nominal_rotation: np.ndarray
    seed: np.ndarray

    @property
    def steps(self) -> np.ndarray:
        """``|q_k - q_(k-1)|`` (N, n), deg or mm (the first row: 0)."""
        return row_steps(self.q_command)


def _targets(position, rotation):
    P = np.asarray(position, dtype=float)
    P = P.reshape(1, 3) if P.shape == (3,) else P
    if P.ndim != 2 or P.shape[1] != 3:
        raise KinerrError(f"position: expected (N, 3) values (mm), got shape {np.shape(position)}")
    if rotation is None:
        return P, None
    R = np.asarray(rotation, dtype=float)
    R = R.reshape(1, 3, 3) if R.shape == (3, 3) else R
    if R.shape != (len(P), 3, 3):
        raise KinerrError(f"rotation: expected ({len(P)}, 3, 3) rotation matrices, got shape {np.shape(rotation)}")
    return P, R


def _solve_row(cm, start, e, lo, hi, parameters, p, R, mode, options) -> _Newton:
    newton = _Newton(cm, start[None, :], e, lo, hi, parameters, p[None, :], None if R is None else R[None], mode)
    return newton.run(options)


def _better(a: _Newton, b: _Newton) -> bool:
    """``a`` before ``b``: converged first, then the smaller residual."""
    if a.converged[0] != b.converged[0]:
        return bool(a.converged[0])
    return float(a.pos_after[0] ** 2 + a.ori_after[0] ** 2) < float(b.pos_after[0] ** 2 + b.ori_after[0] ** 2)


def compensate_targets(
    model,
    position,
    rotation=None,
    errors=None,
    limits=None,
    *,
    seed=None,
    parameters=None,
    options: CompensationOptions | None = None,
) -> TargetCompensation:
    """Joint commands ``q_k`` with ``T_real(0,n+1)(q_k) = T_k``, row after row (module docstring).

    Parameters
    ----------
    model : KinematicModel or CompensationModel
    position : array (N, 3) or (3,)
        Target positions of the tool frame ``{n+1}``, mm, in ``{0}``.
    rotation : array (N, 3, 3) or (3, 3), optional
        Target orientations; None: the position only.
    errors : mapping, optional
        The robot's errors, name -> value (deg, mm), or an array of all of them in order;
        default (None) the robot file's example errors (:func:`.compensate.default_errors`).
    limits : array (n, 2), optional
        Joint limits, deg or mm; default the robot's.
    seed : array (n,), optional
        The first row's start, deg or mm; default the robot file's ``[example] q``.
        If the first row is not reached from it, the middle of the limits and
        :data:`FIRST_ROW_STARTS` random starts within them are tried, and the best kept.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    options : CompensationOptions, optional

    Returns
    -------
    TargetCompensation

    >>> import numpy as np
    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> model = derive_model(load_robot("puma-560"))
    >>> c = compensate_targets(model, [[400.0, 100.0, 300.0]])
    >>> str(c.status[0]), bool(c.position_error_mm[0] < 1e-9)
    ('ok', True)
    """
    options = CompensationOptions() if options is None else options
    cm = compensation_model(model)
    robot, n = cm.model.robot, cm.n
    P, R = _targets(position, rotation)
    e = error_values(cm, errors)
    lo, hi = _limits(robot.joint_limits if limits is None else limits, n)
    start = np.asarray(robot.example.q if seed is None else seed, dtype=float).reshape(-1)
    if start.shape != (n,) or not np.all(np.isfinite(start)):
        raise KinerrError(f"seed: expected {n} finite joint values (deg or mm), got {np.size(seed)}")
    mode = "position" if R is None else ("pose" if n >= 6 else "position_ls")
    N = len(P)
    q_command = np.empty((N, n))
    pos, ori = np.empty(N), np.empty(N)
    iterations, converged = np.zeros(N, dtype=int), np.zeros(N, dtype=bool)
    status = np.empty(N, dtype=object)
    current = np.clip(start, lo, hi)
    for k in range(N):
        Rk = None if R is None else R[k]
        newton = _solve_row(cm, current, e, lo, hi, parameters, P[k], Rk, mode, options)
        if k == 0 and not newton.converged[0]:
            middle = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
            finite_lo = np.where(np.isfinite(lo), lo, -180.0)
            finite_hi = np.where(np.isfinite(hi), hi, 180.0)
            rng = np.random.default_rng(0)
            for other in [middle, *rng.uniform(finite_lo, finite_hi, (FIRST_ROW_STARTS, n))]:
                trial = _solve_row(cm, other, e, lo, hi, parameters, P[k], Rk, mode, options)
                if _better(trial, newton):
                    newton = trial
                if newton.converged[0]:
                    break
        qc = newton.q_accepted[0]
        at_limit = ((qc <= lo) | (qc >= hi))[None, :]
        q_command[k] = qc
        pos[k], ori[k] = newton.pos_after[0], newton.ori_after[0]
        iterations[k], converged[k] = newton.iterations[0], newton.converged[0]
        status[k] = newton.statuses(at_limit, options)[0]
        if status[k] in ("ok", "residual"):
            current = qc
    at_limit = (q_command <= lo) | (q_command >= hi)
    p_nominal, R_nominal, _, _ = cm.terms(q_command, None, parameters) if N else (np.zeros((0, 3)),) * 2 + (0, 0)
    return TargetCompensation(
        position=P,
        rotation=R,
        q_command=q_command,
        position_error_mm=pos,
        orientation_error_deg=ori if R is not None else np.zeros(N),
        iterations=iterations,
        converged=converged,
        at_limit=at_limit,
        status=status,
        nominal_position=p_nominal,
        nominal_rotation=np.asarray(R_nominal).reshape(-1, 3, 3),
        seed=start,
    )


__all__ = ["FIRST_ROW_STARTS", "TargetCompensation", "compensate_targets"]
