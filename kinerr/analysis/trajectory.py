"""Trajectories: nominal, real and delta along a joint-space motion.

A :class:`JointTrajectory` holds sample times ``t`` (s) and, at each, the
joint coordinates ``q`` (deg for revolute joints, mm for prismatic ones), the
velocities ``qd`` (per s) and the accelerations ``qdd`` (per s^2). It comes
from a CSV file (:func:`read_trajectory_csv`) or from joint-space waypoints
with a motion profile (:func:`waypoint_trajectory`). Either way it has at most
:data:`MAX_TRAJECTORY_SAMPLES` (10 million) samples: a CSV file's rows are counted while it
is read (streamed, :mod:`kinerr.analysis.csvdata`), a waypoint trajectory's
samples before they are made. CSV times increase by at least
:data:`kinerr.limits.MIN_TIME` (1 ns) from row to row and every cell is a
finite number within :data:`kinerr.limits.MAX_MAGNITUDE` (1e12), so that the
spline derivatives stay finite.

Derivatives not given in a CSV file come from the interpolating cubic spline
of each joint's ``q(t)`` with not-a-knot ends (the same spline as SciPy's
``CubicSpline`` default): ``qd = s'(t_k)``, ``qdd = s''(t_k)``. It is exact for
motions that are polynomials of degree 3 or less in ``t``; it needs at least 4
samples.

Profiles between consecutive waypoints ``q_a -> q_b`` (rest to rest, every
joint synchronized over the segment's duration ``T``; ``s = tau / T``):

.. math::

    \\text{quintic: } q = q_a + (q_b - q_a)(10 s^3 - 15 s^4 + 6 s^5)

    \\text{trapezoidal: } \\ddot q = \\pm a \\text{ for } \\tau < t_a, \\tau > T - t_a,
    \\text{ else } 0;\\quad t_a = f T,\\; V = \\frac{q_b - q_a}{T - t_a},\\; a = V / t_a

(quintic: zero velocity and acceleration at both ends; trapezoidal: zero
velocity at both ends, ``f = 1/3`` by default so the peak velocity is
``1.5 (q_b - q_a) / T``).

:func:`evaluate_trajectory` evaluates the exact model for every sample in
batches (the same numbers as :func:`kinerr.numeric.evaluate.analyze` at each sample),
and the contribution ``|S_j e_j|`` of every error (:mod:`kinerr.analysis.sensitivity`)
along the motion. Units of the results as in :mod:`kinerr.numeric.deltas`.
The CSV output (:func:`results_csv`, :func:`contributions_csv`) is also
available in pieces (:func:`results_csv_blocks`, :func:`contributions_csv_blocks`),
a block of rows at a time, to write a long trajectory without its whole text.

:func:`trajectory_torques` gives the joint torques (docs/concepts.md#the-inverse-dynamic-model-newton-euler)
nominal, real and delta along the motion, from the trajectory's own ``q, qd,
qdd`` (:func:`kinerr.numeric.batch_torques`), N m for revolute joints and N
for prismatic ones; :func:`torques_csv` writes them.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError
from kinerr.limits import MAX_CSV_ROWS, MAX_TRAJECTORY_SAMPLES, MIN_TIME
from kinerr.numeric import (
    DELTA_QUANTITIES,
    DynamicsEvaluator,
    Evaluator,
    Inputs,
    batch_torques,
    deltas,
    norms,
    outputs_from_rows,
)
from kinerr.robot import number_from_text
from kinerr.symbolic import DynamicModel, KinematicModel
from kinerr.units import MM_PER_M

from .csvdata import csv_blocks, csv_text, numeric_table, read_numeric_table
from .sensitivity import SensitivityEvaluator, error_values, first_order_model

#: Fewest samples for the spline derivatives.
SPLINE_MIN_SAMPLES = 4

#: Rows evaluated per batch.
CHUNK = 8192


_VECTOR_QUANTITIES = ("position", "v", "omega", "v_dot", "omega_dot")


class Profile(enum.Enum):
    """Motion profile between two waypoints."""

    QUINTIC = "quintic"
    TRAPEZOIDAL = "trapezoidal"


@dataclass(frozen=True)
class JointTrajectory:
    """Sample times (s) and joint values, interface units, arrays of shape (N,) and (N, n).

    ``source`` says where the derivatives came from, for display.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return len(self.t)


# ------------------------------------------------------------------ spline


def _thomas(sub: np.ndarray, diag: np.ndarray, sup: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a diagonally dominant tridiagonal system for every column of ``rhs`` (K, k).

    ``sub[i]``, ``diag[i]``, ``sup[i]``: the coefficients of unknowns ``i-1``, ``i``,
    ``i+1`` in row ``i``. The Thomas algorithm on Python floats (one list per column):
    the same operations in the same order as on NumPy rows, so the same numbers, without
    NumPy's cost per scalar operation (a million rows: about 3 s instead of 10 s).
    """
    size = len(diag)
    sub_, diag_, sup_ = sub.tolist(), diag.tolist(), sup.tolist()
    c = [0.0] * size
    denominators = [0.0] * size
    c[0] = sup_[0] / diag_[0]
    denominators[0] = diag_[0]
    for i in range(1, size):
        denominator = diag_[i] - sub_[i] * c[i - 1]
        denominators[i] = denominator
        c[i] = sup_[i] / denominator if i < size - 1 else 0.0
    x = np.empty_like(rhs)
    for j in range(rhs.shape[1]):
        r = rhs[:, j].tolist()
        d = [0.0] * size
        d[0] = r[0] / denominators[0]
        for i in range(1, size):
            d[i] = (r[i] - sub_[i] * d[i - 1]) / denominators[i]
        for i in range(size - 2, -1, -1):
            d[i] = d[i] - c[i] * d[i + 1]
        x[:, j] = d
    return x


def spline_derivatives(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives at the knots of the not-a-knot cubic spline.

    With ``h_i = t_{i+1} - t_i`` and secant slopes ``m_i``, the knot slopes
    ``s_i`` solve ``h_i s_{i-1} + 2 (h_{i-1} + h_i) s_i + h_{i-1} s_{i+1} =
    3 (h_i m_{i-1} + h_{i-1} m_i)`` inside, with the not-a-knot conditions at
    both ends (third derivative continuous at the second and last-but-one
    knots). The end rows are combined with their neighbours so that the
    remaining system is diagonally dominant, then solved by the Thomas
    algorithm.

    Parameters
    ----------
    t : array, shape (N,), strictly increasing, N >= 4
    y : array, shape (N, k)
        One column per interpolated function.

    Examples
    --------
    >>> t = np.array([0.0, 0.5, 1.5, 2.0, 3.0])
    >>> qd, qdd = spline_derivatives(t, (t**3 - 2 * t)[:, None])
    >>> bool(np.allclose(qd[:, 0], 3 * t**2 - 2)), bool(np.allclose(qdd[:, 0], 6 * t))
    (True, True)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    N = len(t)
    if N < SPLINE_MIN_SAMPLES:
        raise KinerrError(
            f"need at least {SPLINE_MIN_SAMPLES} samples to compute qd and qdd from a spline, "
            f"got {N} (give qd and qdd columns)"
        )
    h = np.diff(t)
    m = np.diff(y, axis=0) / h[:, None]
    # the not-a-knot end rows: a0 s0 + b0 s1 = r0, and a_end s_{N-1} + b_end s_{N-2} = r_end
    d0, d1 = h[0] + h[1], h[-1] + h[-2]
    r0 = ((h[0] + 2 * d0) * h[1] * m[0] + h[0] ** 2 * m[1]) / d0
    r_end = (h[-1] ** 2 * m[-2] + (2 * d1 + h[-1]) * h[-2] * m[-1]) / d1
    # interior rows i = 1..N-2 for the unknowns s_1..s_{N-2}
    sub = h[1:].copy()  # coefficient of s_{i-1}
    diag = 2 * (h[:-1] + h[1:])  # coefficient of s_i
    sup = h[:-1].copy()  # coefficient of s_{i+1}
    rhs = 3 * (h[1:, None] * m[:-1] + h[:-1, None] * m[1:])
    # row 1 minus row 0 removes s_0 (both have the coefficient h_1 for it)
    diag[0] -= d0
    rhs[0] -= r0
    # row N-2 minus row N-1 removes s_{N-1} (coefficient h_{N-3} in both)
    diag[-1] -= d1
    rhs[-1] -= r_end
    sub[0] = 0.0
    sup[-1] = 0.0
    inner = _thomas(sub, diag, sup, rhs)
    s = np.empty_like(y)
    s[1:-1] = inner
    s[0] = (r0 - d0 * s[1]) / h[1]
    s[-1] = (r_end - d1 * s[-2]) / h[-2]
    second = np.empty_like(y)
    second[:-1] = (6 * m - 4 * s[:-1] - 2 * s[1:]) / h[:, None]
    second[-1] = (-6 * m[-1] + 2 * s[-2] + 4 * s[-1]) / h[-1]
    return s, second


# ------------------------------------------------------------------ CSV input


def _columns(n: int) -> tuple[dict, set, str]:
    groups = {
        "q": [f"q{i}" for i in range(1, n + 1)],
        "qd": [f"qd{i}" for i in range(1, n + 1)],
        "qdd": [f"qdd{i}" for i in range(1, n + 1)],
    }
    allowed = {"t", *groups["q"], *groups["qd"], *groups["qdd"]}
    return groups, allowed, f"t, q1..q{n}, optional qd1..qd{n} and qdd1..qdd{n}"


def _samples(table, n: int, source: str) -> tuple[dict, dict]:
    """The columns of a trajectory CSV (checked: names, groups, increasing t) and the groups' names.

    ``table`` is what :func:`kinerr.analysis.csvdata.numeric_table` returns.
    """
    groups, _, _ = _columns(n)
    names, data, lines = table
    missing = [c for c in ["t"] + groups["q"] if c not in names]
    for key in ("qd", "qdd"):
        present = [c for c in groups[key] if c in names]
        if present:
            missing += [c for c in groups[key] if c not in names]
    if missing:
        raise KinerrError(
            f"{source}: missing columns {', '.join(missing)} (need t, q1..q{n}; "
            f"qd and qdd columns are optional, but all or none of each)"
        )
    times = data[:, names.index("t")]
    if len(times) > 1:
        # t must increase strictly, by at least MIN_TIME: spline derivatives divide by the steps
        steps = np.diff(times)
        bad = np.flatnonzero(~(steps >= MIN_TIME))
        if bad.size:
            k = int(bad[0]) + 1
            if not times[k] > times[k - 1]:
                raise KinerrError(
                    f"{source}, line {lines[k]}: time {times[k]:g} s is not after the previous row's "
                    f"{times[k - 1]:g} s (t must increase strictly)"
                )
            raise KinerrError(
                f"{source}, line {lines[k]}: time {float(times[k])!r} s is only {steps[k - 1]:g} s after the "
                f"previous row's {float(times[k - 1])!r} s (column t: the time step must be at least {MIN_TIME:g} s)"
            )
    if len(data) < 1:
        raise KinerrError(f"{source}: the file has a header but no samples")
    return {name: data[:, k] for k, name in enumerate(names)}, groups


def _table_of_text(text: str, n: int, source: str):
    _, allowed, columns_help = _columns(n)
    return numeric_table(text, source, allowed, columns_help, MAX_CSV_ROWS)


def _table_of_file(path: str | Path, n: int):
    _, allowed, columns_help = _columns(n)
    return read_numeric_table(path, "trajectory file", allowed, columns_help, MAX_CSV_ROWS)


def _joint_samples(column: dict, groups: dict) -> tuple[np.ndarray, np.ndarray]:
    return column["t"].copy(), np.column_stack([column[c] for c in groups["q"]])


def joint_samples_from_csv_text(text: str, n: int, source: str = "<csv>") -> tuple[np.ndarray, np.ndarray]:
    """The times ``t`` (N,) and joint values ``q`` (N, n) of a trajectory CSV
    (:func:`trajectory_from_csv_text`'s format), without the derivatives: any
    number of rows from one."""
    return _joint_samples(*_samples(_table_of_text(text, n, source), n, source))


def _trajectory(column: dict, groups: dict, source: str) -> JointTrajectory:
    if len(column["t"]) < 2:
        raise KinerrError(f"{source}: a trajectory needs at least 2 rows of samples, got {len(column['t'])}")
    t, q = _joint_samples(column, groups)
    given = {
        key: np.column_stack([column[c] for c in groups[key]]) for key in ("qd", "qdd") if groups[key][0] in column
    }
    column.clear()  # the table's columns: not needed beyond here
    if len(given) < 2:
        qd_fit, qdd_fit = spline_derivatives(t, q)
    qd = given["qd"] if "qd" in given else qd_fit
    qdd = given["qdd"] if "qdd" in given else qdd_fit
    fitted = [key for key in ("qd", "qdd") if key not in given]
    how = f"{', '.join(fitted)} from a cubic spline of q" if fitted else "qd and qdd given"
    return JointTrajectory(t=t, q=q, qd=qd, qdd=qdd, source=f"{source} ({how})")


def trajectory_from_csv_text(text: str, n: int, source: str = "<csv>") -> JointTrajectory:
    """Read a joint trajectory: a header row, then one row per sample.

    Columns: ``t`` (s, strictly increasing, by at least
    :data:`kinerr.limits.MIN_TIME` from row to row), ``q1..qn`` (deg or mm),
    and optionally all of ``qd1..qdn`` (per s) and all of ``qdd1..qddn`` (per
    s^2), in any order. A missing group is computed from the spline (module
    docstring). Every cell is a finite number within
    :data:`kinerr.limits.MAX_MAGNITUDE`; at most :data:`MAX_CSV_ROWS` rows
    (10 million, the limit of waypoint trajectories). Error messages name the
    line (and column) of the file.
    """
    return _trajectory(*_samples(_table_of_text(text, n, source), n, source), source)


def read_joint_samples(path: str | Path, n: int, lines: bool = False) -> tuple:
    """Read ``t`` and ``q`` of a trajectory CSV file (:func:`joint_samples_from_csv_text`),
    streamed (:func:`kinerr.analysis.csvdata.read_numeric_table`); with ``lines``,
    also the file's line number of each sample (an integer array), for messages."""
    table = _table_of_file(path, n)
    t, q = _joint_samples(*_samples(table, n, str(path)))
    return (t, q, table[2]) if lines else (t, q)


def read_trajectory_csv(path: str | Path, n: int) -> JointTrajectory:
    """Read a trajectory CSV file (see :func:`trajectory_from_csv_text`), streamed
    (:func:`kinerr.analysis.csvdata.read_numeric_table`): at most :data:`MAX_CSV_ROWS` rows."""
    return _trajectory(*_samples(_table_of_file(path, n), n, str(path)), str(path))


# ------------------------------------------------------------------ waypoints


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


# ------------------------------------------------------------------ evaluation


@dataclass(frozen=True)
class TrajectoryResult:
    """Nominal, real and delta at every sample, and the contribution of every error.

    Attributes
    ----------
    trajectory : JointTrajectory
    errors : tuple of ErrorSymbol
    values : array, shape (m,)
        The (constant) errors, interface units.
    nominal, real : dict
        ``position, v, omega, v_dot, omega_dot`` (N, 3) and ``rotation`` (N, 3, 3).
    delta : dict
        Each name of :data:`kinerr.numeric.deltas.DELTA_QUANTITIES`, (N, 3).
    contributions : dict
        ``|S_j e_j|`` of each quantity, (N, m).
    """

    robot: str
    title: str
    trajectory: JointTrajectory
    errors: tuple
    values: np.ndarray
    nominal: dict
    real: dict
    delta: dict
    contributions: dict

    @property
    def delta_norms(self) -> dict:
        return norms(self.delta)

    def top_sources(self, name: str, count: int = 3) -> list[int]:
        """Indices of the errors with the largest ``max_t |S_j e_j|`` of ``name``."""
        peak = self.contributions[name].max(axis=0)
        return [int(j) for j in np.argsort(-peak, kind="stable")[:count]]

    def summary(self, count: int = 3) -> dict:
        """Per quantity: max and RMS of ``|delta|``, time of the max, top error sources."""
        t = self.trajectory.t
        out = {}
        for name, size in self.delta_norms.items():
            k = int(np.argmax(size))
            out[name] = {
                "max": float(size[k]),
                "t_at_max": float(t[k]),
                "rms": float(np.sqrt(np.mean(size**2))),
                "top_sources": [
                    {"error": self.errors[j].name, "max_contribution": float(self.contributions[name][:, j].max())}
                    for j in self.top_sources(name, count)
                ],
            }
        return out


def evaluate_trajectory(
    model: KinematicModel,
    trajectory: JointTrajectory,
    inputs: Inputs,
    evaluator: Evaluator | None = None,
    sensitivity_evaluator: SensitivityEvaluator | None = None,
) -> TrajectoryResult:
    """Evaluate the model along ``trajectory`` with the parameters and errors of ``inputs``
    (its q, qd, qdd are not used)."""
    evaluator = evaluator or Evaluator(model)
    sensitivity_evaluator = sensitivity_evaluator or SensitivityEvaluator(first_order_model(model), evaluator)
    values = error_values(evaluator, inputs)
    parameters = [v for _, v in inputs.parameters]
    nominal, real, contributions = {}, {}, {}
    tr = trajectory

    def store(into: dict, part: slice, values: dict) -> None:
        """Each chunk's results go into arrays of the trajectory's length, made
        at the first chunk (no list of chunks to join: half the peak memory)."""
        for name, value in values.items():
            if name not in into:
                into[name] = np.empty((len(tr), *value.shape[1:]), dtype=value.dtype)
            into[name][part] = value

    for start in range(0, len(tr), CHUNK):
        part = slice(start, start + CHUNK)
        nominal_rows = evaluator.arguments(
            tr.q[part], tr.qd[part], tr.qdd[part], np.zeros(len(values)), parameters, inputs.g
        )
        real_rows = evaluator.arguments(tr.q[part], tr.qd[part], tr.qdd[part], values, parameters, inputs.g)
        store(nominal, part, outputs_from_rows(evaluator.raw(nominal_rows)))
        store(real, part, outputs_from_rows(evaluator.raw(real_rows)))
        S = sensitivity_evaluator.sensitivities(nominal_rows)
        store(contributions, part, {name: np.linalg.norm(S[name] * values, axis=1) for name in S})
    return TrajectoryResult(
        robot=model.robot.name,
        title=model.robot.title,
        trajectory=trajectory,
        errors=evaluator.errors,
        values=values,
        nominal=nominal,
        real=real,
        delta=deltas(nominal, real),
        contributions=contributions,
    )


# ------------------------------------------------------------------ CSV output


def _joint_columns(trajectory: JointTrajectory) -> tuple[list[str], list[np.ndarray]]:
    n = trajectory.q.shape[1]
    header = ["t"] + [f"{key}{i}" for key in ("q", "qd", "qdd") for i in range(1, n + 1)]
    columns = [trajectory.t] + [getattr(trajectory, key)[:, i] for key in ("q", "qd", "qdd") for i in range(n)]
    return header, columns


def joint_trajectory_csv(t, q) -> str:
    """A joint trajectory in the format :func:`trajectory_from_csv_text` reads:
    ``t`` (s) and ``q1..qn`` (deg or mm), numbers that read back exactly (the
    velocities and accelerations follow from the spline when it is read)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return csv_text(["t"] + [f"q{i}" for i in range(1, q.shape[1] + 1)], [np.asarray(t, dtype=float), *q.T])


def _results_table(result: TrajectoryResult) -> tuple[list[str], list[np.ndarray]]:
    header, columns = _joint_columns(result.trajectory)
    for prefix, table in (("nominal", result.nominal), ("real", result.real)):
        for name in _VECTOR_QUANTITIES:
            for k, axis in enumerate("xyz"):
                header.append(f"{prefix}_{name}_{axis}")
                columns.append(table[name][:, k])
    for name in DELTA_QUANTITIES:
        for k, axis in enumerate("xyz"):
            header.append(f"delta_{name}_{axis}")
            columns.append(result.delta[name][:, k])
    for name, size in result.delta_norms.items():
        header.append(f"abs_delta_{name}")
        columns.append(size)
    return header, columns


def _contributions_table(result: TrajectoryResult) -> tuple[list[str], list[np.ndarray]]:
    header, columns = ["t"], [result.trajectory.t]
    for name in DELTA_QUANTITIES:
        for j, e in enumerate(result.errors):
            header.append(f"{name}_{e.name}")
            columns.append(result.contributions[name][:, j])
    return header, columns


#: Significant digits of the numbers in trajectory.csv and contributions.csv.
RESULT_DIGITS = 12


def results_csv(result: TrajectoryResult) -> str:
    """One row per sample: ``t, q.., qd.., qdd..``, then ``nominal_<quantity>_<x|y|z>``,
    ``real_...`` (position, v, omega, v_dot, omega_dot), ``delta_...`` (also
    orientation, the rotation vector) and ``abs_delta_<quantity>``.

    The same text as :func:`results_csv_blocks` joined; for a long trajectory,
    write those pieces to the file one by one instead of building this text."""
    return csv_text(*_results_table(result), digits=RESULT_DIGITS)


def results_csv_blocks(result: TrajectoryResult) -> Iterator[str]:
    """:func:`results_csv` in pieces (the header, then a block of rows at a time:
    :func:`kinerr.analysis.csvdata.csv_blocks`), for writing a file without the whole text."""
    return csv_blocks(*_results_table(result), digits=RESULT_DIGITS)


def contributions_csv(result: TrajectoryResult) -> str:
    """One row per sample: ``t``, then ``<quantity>_<error>`` = ``|S_j e_j|``
    (:func:`contributions_csv_blocks` joined)."""
    return csv_text(*_contributions_table(result), digits=RESULT_DIGITS)


def contributions_csv_blocks(result: TrajectoryResult) -> Iterator[str]:
    """:func:`contributions_csv` in pieces, a block of rows at a time."""
    return csv_blocks(*_contributions_table(result), digits=RESULT_DIGITS)


# ------------------------------------------------------------------ joint torques


@dataclass(frozen=True)
class TrajectoryTorques:
    """Joint torques at every sample of a trajectory (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Attributes
    ----------
    trajectory : JointTrajectory
    revolute : tuple of bool
        Per joint: True for revolute (torque in N m), False for prismatic (force in N).
    g : float
        Gravity along ``-z`` of ``{0}``, mm/s^2.
    nominal, real, delta : arrays, shape (N, n)
        ``tau`` with the errors at 0, as given, and ``nominal - real``.
    """

    robot: str
    title: str
    trajectory: JointTrajectory
    revolute: tuple
    g: float
    nominal: np.ndarray
    real: np.ndarray
    delta: np.ndarray

    def units(self) -> list[str]:
        return ["N m" if r else "N" for r in self.revolute]

    def summary(self) -> dict:
        """Per joint (``"1"``, ``"2"``, ...): its unit, the largest ``|tau|`` of the
        nominal robot and when, the largest ``|delta tau|`` and when, and its RMS."""
        t = self.trajectory.t
        out = {}
        for i, unit in enumerate(self.units()):
            tau, delta = np.abs(self.nominal[:, i]), np.abs(self.delta[:, i])
            k, j = int(np.argmax(tau)), int(np.argmax(delta))
            out[str(i + 1)] = {
                "unit": unit,
                "max_abs_tau_nominal": float(tau[k]),
                "t_at_max_tau": float(t[k]),
                "max_abs_delta_tau": float(delta[j]),
                "t_at_max_delta_tau": float(t[j]),
                "rms_delta_tau": float(np.sqrt(np.mean(delta**2))),
            }
        return out

    def to_dict(self) -> dict:
        """The summary with the gravity (m/s^2), JSON-ready."""
        return {"g": self.g / MM_PER_M, "joints": self.summary()}


def trajectory_torques(
    model: DynamicModel, trajectory: JointTrajectory, inputs: Inputs, evaluator: DynamicsEvaluator | None = None
) -> TrajectoryTorques:
    """``tau`` nominal, real and ``delta = nominal - real`` at every sample, with the
    parameters, errors and gravity (``inputs.g``, mm/s^2) of ``inputs`` and the
    trajectory's ``q, qd, qdd`` (``inputs``' own are not used): one batched
    evaluation (:func:`kinerr.numeric.batch_torques`), linear in the samples."""
    evaluator = evaluator or DynamicsEvaluator(model)
    tr = trajectory
    batch = batch_torques(
        evaluator,
        tr.q,
        tr.qd,
        tr.qdd,
        evaluator.error_values(inputs),
        [v for _, v in inputs.parameters],
        g=inputs.g,
        chunk_size=CHUNK,
    )
    robot = model.robot
    return TrajectoryTorques(
        robot=robot.name,
        title=robot.title,
        trajectory=trajectory,
        revolute=tuple(robot.joint_is_revolute()),
        g=float(inputs.g),
        nominal=batch.nominal,
        real=batch.real,
        delta=batch.delta,
    )


def _torques_table(result: TrajectoryTorques) -> tuple[list[str], list[np.ndarray]]:
    n = result.real.shape[1]
    header, columns = ["t"], [result.trajectory.t]
    for prefix, table in (("nominal", result.nominal), ("real", result.real), ("delta", result.delta)):
        for i in range(n):
            header.append(f"{prefix}_tau{i + 1}")
            columns.append(table[:, i])
    return header, columns


def torques_csv(result: TrajectoryTorques) -> str:
    """One row per sample: ``t`` (s), then ``nominal_tau1..n``, ``real_tau1..n`` and
    ``delta_tau1..n`` (N m for revolute joints, N for prismatic ones;
    delta = nominal - real), :data:`RESULT_DIGITS` significant digits."""
    return csv_text(*_torques_table(result), digits=RESULT_DIGITS)


def torques_csv_blocks(result: TrajectoryTorques) -> Iterator[str]:
    """:func:`torques_csv` in pieces, a block of rows at a time."""
    return csv_blocks(*_torques_table(result), digits=RESULT_DIGITS)
