"""Joint trajectories in CSV files: the reader (checked, streamed) and the writer.

A header row, then one row per sample: ``t`` (s), ``q1..qn`` (deg or mm) and,
optionally, all of ``qd1..qdn`` and all of ``qdd1..qddn``. At most
:data:`kinerr.limits.MAX_CSV_ROWS` (10 million) rows, counted while the file is
read (streamed, :mod:`kinerr.analysis.csvdata`). Times increase by at least
:data:`kinerr.limits.MIN_TIME` (1 ns) from row to row and every cell is a
finite number within :data:`kinerr.limits.MAX_MAGNITUDE` (1e12), so that the
spline derivatives (:mod:`kinerr.analysis.trajectory.spline`) stay finite.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError
from kinerr.limits import MAX_CSV_ROWS, MIN_TIME

from ..csvdata import csv_text, numeric_table, read_numeric_table
from .samples import JointTrajectory
from .spline import spline_derivatives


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
    (:func:`kinerr.analysis.csvdata.read_numeric_table`): at most :data:`MAX_CSV_ROWS` rows.

    Parameters
    ----------
    path : str or Path
        The file: a header row, then ``t`` (s), ``q1..qn`` (deg or mm) and
        optionally all of ``qd1..qdn`` (per s) and all of ``qdd1..qddn`` (per s^2).
    n : int
        The robot's number of joints.

    Returns
    -------
    JointTrajectory
        The samples; a derivative group not in the file comes from the
        not-a-knot cubic spline of ``q(t)`` (:func:`spline_derivatives`), and
        ``source`` says which.

    Raises
    ------
    kinerr.errors.KinerrError
        The file cannot be read or is too large; a cell that is not a finite
        number within :data:`kinerr.limits.MAX_MAGNITUDE`; an unknown, repeated
        or missing column; times not increasing by at least
        :data:`kinerr.limits.MIN_TIME`; fewer than 2 rows (4 for the spline);
        more than :data:`MAX_CSV_ROWS` rows. The message names the line (and
        column) of the file.
    """
    return _trajectory(*_samples(_table_of_file(path, n), n, str(path)), str(path))


def joint_trajectory_csv(t, q) -> str:
    """A joint trajectory in the format :func:`trajectory_from_csv_text` reads:
    ``t`` (s) and ``q1..qn`` (deg or mm), numbers that read back exactly (the
    velocities and accelerations follow from the spline when it is read)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return csv_text(["t"] + [f"q{i}" for i in range(1, q.shape[1] + 1)], [np.asarray(t, dtype=float), *q.T])
