"""Joint trajectories through waypoints: the quintic and trapezoidal profiles.

Profiles between consecutive waypoints ``q_a -> q_b`` (rest to rest, every
joint synchronized over the segment's duration ``T``; ``s = tau / T``):

.. math::

    \\text{quintic: } q = q_a + (q_b - q_a)(10 s^3 - 15 s^4 + 6 s^5)

    \\text{trapezoidal: } \\ddot q = \\pm a \\text{ for } \\tau < t_a, \\tau > T - t_a,
    \\text{ else } 0;\\quad t_a = f T,\\; V = \\frac{q_b - q_a}{T - t_a},\\; a = V / t_a

(quintic: zero velocity and acceleration at both ends; trapezoidal: zero
velocity at both ends, ``f = 1/3`` by default so the peak velocity is
``1.5 (q_b - q_a) / T``). A waypoint trajectory has at most
:data:`kinerr.limits.MAX_TRAJECTORY_SAMPLES` (10 million) samples, counted
before they are made.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from kinerr.errors import KinerrError
from kinerr.limits import MAX_TRAJECTORY_SAMPLES
from kinerr.robot import number_from_text

from .samples import JointTrajectory


class Profile(enum.Enum):
    """Motion profile between two waypoints (module docstring: the formulas).

    Attributes
    ----------
    QUINTIC, TRAPEZOIDAL
        ``"quintic"``: zero velocity and acceleration at both ends;
        ``"trapezoidal"``: constant acceleration, cruise, constant deceleration.
    """

    QUINTIC = "quintic"
    TRAPEZOIDAL = "trapezoidal"


def _profile_segment(
    profile: Profile, q_a: np.ndarray, q_b: np.ndarray, T: float, tau: np.ndarray, accel_fraction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, qd, qdd at times ``tau`` (0..T) of one rest-to-rest segment, shape (len(tau), n)."""
    delta = (q_b - q_a)[None, :]
    s = (tau / T)[:, None]
    if profile is Profile.QUINTIC:
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        curve = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        return q_a + delta * shape, delta * rate, delta * curve
    ta = accel_fraction * T
    V = delta / (T - ta)
    a = V / ta
    tau = tau[:, None]
    accel, decel = tau < ta, tau > T - ta
    q = np.where(
        accel,
        q_a + 0.5 * a * tau**2,
        np.where(decel, q_b - 0.5 * a * (T - tau) ** 2, q_a + 0.5 * a * ta**2 + V * (tau - ta)),
    )
    qd = np.where(accel, a * tau, np.where(decel, a * (T - tau), V))
    qdd = np.where(accel, a, np.where(decel, -a, 0.0 * a))
    return q, qd, qdd


def waypoint_trajectory(
    waypoints, profile: Profile, segment_times, dt: float, accel_fraction: float = 1.0 / 3.0
) -> JointTrajectory:
    """A stop-at-every-waypoint motion through joint-space ``waypoints``.

    Parameters
    ----------
    waypoints : array-like, shape (K, n), K >= 2
        Joint coordinates (deg or mm) to pass through, at rest.
    profile : Profile
    segment_times : float or sequence of K-1 floats
        Duration of each segment, s.
    dt : float
        Sample spacing, s; each segment gets ``ceil(T / dt)`` equal steps, so the
        waypoints are sampled exactly.
    accel_fraction : float
        Trapezoidal profile only: acceleration time over segment time, in (0, 1/2].

    Returns
    -------
    JointTrajectory
        ``t`` from 0 (s), ``q`` (deg or mm), ``qd`` (per s) and ``qdd`` (per
        s^2) of the profile, exact at every sample (no spline).

    Raises
    ------
    kinerr.errors.KinerrError
        Fewer than 2 waypoints, waypoints of unequal length or not finite,
        a wrong number of segment times or one not positive, ``dt`` not
        positive, ``accel_fraction`` outside (0, 1/2], or more than
        :data:`kinerr.limits.MAX_TRAJECTORY_SAMPLES` samples (checked before
        any is made).
    """
    points = np.asarray(waypoints, dtype=float)
    if points.ndim != 2:
        raise KinerrError("waypoints: expected a list of joint vectors of equal length")
    if len(points) < 2:
        raise KinerrError(f"too few waypoints: need at least 2, got {len(points)}")
    if not np.all(np.isfinite(points)):
        raise KinerrError("waypoints: every value must be a finite number")
    times = np.atleast_1d(np.asarray(segment_times, dtype=float))
    if len(times) == 1:
        times = np.repeat(times, len(points) - 1)
    if len(times) != len(points) - 1:
        raise KinerrError(f"segment times: expected 1 or {len(points) - 1} values (one per segment), got {len(times)}")
    if not np.all(np.isfinite(times)) or np.any(times <= 0):
        raise KinerrError(f"segment times must be positive, got {', '.join(f'{x:g}' for x in times)}")
    if not (math.isfinite(dt) and dt > 0):
        raise KinerrError(f"the time step must be positive, got {dt:g}")
    if not 0 < accel_fraction <= 0.5:
        raise KinerrError(f"the acceleration fraction must be in (0, 0.5], got {accel_fraction:g}")
    with np.errstate(over="ignore"):  # the number of steps of each segment, checked before any allocation
        ratios = times / dt
    if not np.all(np.isfinite(ratios)) or float(np.sum(np.ceil(ratios))) > MAX_TRAJECTORY_SAMPLES:
        total = float(np.sum(times))
        raise KinerrError(
            f"{total:g} s of motion sampled every {dt:g} s would be more than {MAX_TRAJECTORY_SAMPLES:,} samples; "
            "give a larger time step (--dt) or shorter segments"
        )
    t_parts, q_parts, qd_parts, qdd_parts = [], [], [], []
    start = 0.0
    for k, T in enumerate(times):
        steps = max(1, math.ceil(T / dt - 1e-9))
        tau = np.linspace(0.0, T, steps + 1)
        if k > 0:
            tau = tau[1:]  # the waypoint was the previous segment's last sample
        q, qd, qdd = _profile_segment(profile, points[k], points[k + 1], T, tau, accel_fraction)
        t_parts.append(start + tau)
        q_parts.append(q)
        qd_parts.append(qd)
        qdd_parts.append(qdd)
        start += T
    return JointTrajectory(
        t=np.concatenate(t_parts),
        q=np.vstack(q_parts),
        qd=np.vstack(qd_parts),
        qdd=np.vstack(qdd_parts),
        source=f"{profile.value} profile through {len(points)} waypoints",
    )


def waypoints_from_text(text: str, n: int) -> list[list[float]]:
    """``"0,0,0; 45,12,22.5"`` -> ``[[0, 0, 0], [45, 12, 22.5]]``: joint vectors
    separated by ``;``, values by ``,``; each must have ``n`` values."""
    points = []
    for k, part in enumerate(text.split(";"), start=1):
        if not part.strip():
            continue
        point = []
        for item in part.split(","):
            point.append(number_from_text(item, f"--waypoints, waypoint {k}"))
        if len(point) != n:
            raise KinerrError(f"--waypoints, waypoint {k}: expected {n} values (one per joint), got {len(point)}")
        points.append(point)
    if len(points) < 2:
        raise KinerrError(f"too few waypoints: need at least 2, got {len(points)} (separate joint vectors with ';')")
    return points
