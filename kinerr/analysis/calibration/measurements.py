"""Measurement files: the joint values of each pose and what the instrument measured.

A CSV file with a header row, one row per pose, columns in any order:

* ``q1..qn``: the joint coordinates the controller reported, deg (revolute)
  or mm (prismatic), as everywhere in kinerr;
* ``x, y, z``: the measured position of the target, mm, in the instrument's frame;
* optionally ``rx, ry, rz`` (all three): the measured orientation of the
  target frame in the instrument's frame as a rotation vector, deg (pose data);
* optionally ``sigma``: the standard deviation of this row's position
  coordinates, mm (a per-row weight; > 0).

Every cell must be a finite number within :data:`kinerr.limits.MAX_MAGNITUDE`
(1e12) and every ``q`` within the robot's joint limits; messages name the file,
the line and the column. Files are read with the streamed CSV reader of
:mod:`kinerr.analysis.csvdata` (a byte-order mark ignored, at most
:data:`kinerr.limits.MAX_CSV_ROWS` rows).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError
from kinerr.robot import Robot

from ..csvdata import csv_text, numeric_table, read_numeric_table

POSITION_COLUMNS = ("x", "y", "z")
ROTATION_COLUMNS = ("rx", "ry", "rz")


@dataclass(frozen=True)
class Measurements:
    """The rows of a measurement file.

    Attributes
    ----------
    q : array (N, n)
        Joint coordinates, deg or mm.
    position : array (N, 3)
        Measured target positions, mm, instrument frame.
    rotation : array (N, 3) or None
        Measured target orientations (rotation vectors, deg), or None for position data.
    sigma : array (N,) or None
        Per-row standard deviation of the position coordinates, mm, or None.
    lines : tuple of int
        The file line of each row, for messages.
    source : str
    rows : tuple of int
        The data row number of each row in its file (1-based, header not counted).
    """

    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray | None
    sigma: np.ndarray | None
    lines: tuple
    source: str
    rows: tuple = ()

    @property
    def pose(self) -> bool:
        """Whether the rows carry orientations (pose data)."""
        return self.rotation is not None

    def __len__(self) -> int:
        return len(self.q)

    def subset(self, rows) -> Measurements:
        """The rows ``rows`` (an index array) of these measurements."""
        rows = np.asarray(rows, dtype=int)
        return Measurements(
            q=self.q[rows],
            position=self.position[rows],
            rotation=None if self.rotation is None else self.rotation[rows],
            sigma=None if self.sigma is None else self.sigma[rows],
            lines=tuple(self.lines[k] for k in rows),
            source=self.source,
            rows=tuple(self.rows[k] for k in rows),
        )


def _unit(revolute: bool) -> str:
    return "deg" if revolute else "mm"


def _measurement_columns(robot: Robot) -> tuple[set, str]:
    n = robot.n
    allowed = {*(f"q{i}" for i in range(1, n + 1)), *POSITION_COLUMNS, *ROTATION_COLUMNS, "sigma"}
    return allowed, f"q1..q{n}, x, y, z, optional rx, ry, rz and sigma"


def _poses_columns(robot: Robot) -> tuple[set, str]:
    allowed, _ = _measurement_columns(robot)
    return allowed, f"q1..q{robot.n} (other measurement columns are ignored)"


def measurements_from_csv_text(text: str, robot: Robot, source: str = "<csv>") -> Measurements:
    """Read measurement rows (module docstring) for ``robot``.

    Parameters
    ----------
    text : str
        The CSV text: ``q1..qn`` (deg or mm), ``x, y, z`` (mm, instrument frame), optionally
        ``rx, ry, rz`` (deg) and ``sigma`` (mm).
    robot : Robot
        The robot (its number of joints and joint limits).
    source : str
        The name of the text in messages.

    Returns
    -------
    Measurements

    Raises
    ------
    KinerrError
        Missing columns, no rows, cells that are not finite numbers, joint values outside
        the limits, a sigma that is not positive (naming the line and the column).
    """
    return _measurements(numeric_table(text, source, *_measurement_columns(robot)), robot, source)


def _measurements(table, robot: Robot, source: str) -> Measurements:
    names, data, lines = table
    lines = np.asarray(lines).tolist()  # Python ints: Measurements.lines is a tuple of int
    n = robot.n
    joints = [f"q{i}" for i in range(1, n + 1)]
    missing = [c for c in [*joints, *POSITION_COLUMNS] if c not in names]
    rotation_given = [c for c in ROTATION_COLUMNS if c in names]
    if rotation_given:
        missing += [c for c in ROTATION_COLUMNS if c not in names]
    if missing:
        raise KinerrError(
            f"{source}: missing columns {', '.join(missing)} (need q1..q{n}, x, y, z; "
            "rx, ry, rz are optional, but all or none)"
        )
    if len(data) == 0:
        raise KinerrError(f"{source}: the file has a header but no measurements")
    column = {name: data[:, k] for k, name in enumerate(names)}
    q = np.column_stack([column[c] for c in joints])
    _check_limits(q, robot, source, lines)
    sigma = column.get("sigma")
    if sigma is not None and np.any(sigma <= 0):
        k = int(np.flatnonzero(sigma <= 0)[0])
        raise KinerrError(f"{source}, line {lines[k]}, column sigma: {sigma[k]:g} mm is not positive")
    return Measurements(
        q=q,
        position=np.column_stack([column[c] for c in POSITION_COLUMNS]),
        rotation=np.column_stack([column[c] for c in ROTATION_COLUMNS]) if rotation_given else None,
        sigma=sigma,
        lines=tuple(lines),
        source=source,
        rows=tuple(range(1, len(lines) + 1)),
    )


def _check_limits(q: np.ndarray, robot: Robot, source: str, lines) -> None:
    limits = robot.joint_limits
    revolute = robot.joint_is_revolute()
    for i in range(robot.n):
        outside = np.flatnonzero((q[:, i] < limits[i, 0]) | (q[:, i] > limits[i, 1]))
        if outside.size:
            k = int(outside[0])
            unit = _unit(revolute[i])
            raise KinerrError(
                f"{source}, line {lines[k]}, column q{i + 1}: {q[k, i]:g} {unit} is outside the joint's "
                f"limits [{limits[i, 0]:g}, {limits[i, 1]:g}] {unit}"
            )


def poses_from_csv_text(text: str, robot: Robot, source: str = "<csv>") -> np.ndarray:
    """The joint coordinates ``q1..qn`` (deg or mm) of a poses file, shape (N, n).

    A measurement file is a poses file too: its other columns are not read.
    """
    return _poses(numeric_table(text, source, *_poses_columns(robot)), robot, source)


def _poses(table, robot: Robot, source: str) -> np.ndarray:
    names, data, lines = table
    n = robot.n
    joints = [f"q{i}" for i in range(1, n + 1)]
    missing = [c for c in joints if c not in names]
    if missing:
        raise KinerrError(f"{source}: missing columns {', '.join(missing)} (need q1..q{n})")
    if len(data) == 0:
        raise KinerrError(f"{source}: the file has a header but no poses")
    q = np.column_stack([data[:, names.index(c)] for c in joints])
    _check_limits(q, robot, source, lines)
    return q


def read_poses(path: str | Path, robot: Robot) -> np.ndarray:
    """Read a poses file (:func:`poses_from_csv_text`), streamed
    (:func:`kinerr.analysis.csvdata.read_numeric_table`).

    Parameters
    ----------
    path : str or Path
        A CSV file with the columns ``q1..qn`` (deg or mm); a measurement file will do.
    robot : Robot

    Returns
    -------
    array (N, n)
        The joint coordinates, deg (revolute) or mm (prismatic).

    Raises
    ------
    KinerrError
        An unreadable or too large file, missing columns, no rows, bad cells, joint values
        outside the limits.
    """
    return _poses(read_numeric_table(path, "poses file", *_poses_columns(robot)), robot, str(path))


def poses_csv(q) -> str:
    """The CSV text of poses (columns ``q1..qn``)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return csv_text([f"q{i}" for i in range(1, q.shape[1] + 1)], list(q.T))


def read_measurements(path: str | Path, robot: Robot) -> Measurements:
    """Read a measurement file (module docstring), streamed
    (:func:`kinerr.analysis.csvdata.read_numeric_table`).

    Parameters
    ----------
    path : str or Path
        The CSV file (:func:`measurements_from_csv_text`).
    robot : Robot

    Returns
    -------
    Measurements

    Raises
    ------
    KinerrError
        As :func:`measurements_from_csv_text`, and an unreadable or too large file.
    """
    return _measurements(read_numeric_table(path, "measurement file", *_measurement_columns(robot)), robot, str(path))


def measurements_csv(q, position, rotation=None, sigma=None) -> str:
    """The CSV text of measurements, numbers written so that they read back exactly.

    Parameters
    ----------
    q : array (N, n)
        Joint coordinates, deg or mm (columns ``q1..qn``).
    position : array (N, 3)
        Measured positions, mm, instrument frame (``x, y, z``).
    rotation : array (N, 3), optional
        Measured orientations as rotation vectors, deg (``rx, ry, rz``).
    sigma : float or array (N,), optional
        Per-row standard deviation of the position, mm (``sigma``).

    Returns
    -------
    str
        The CSV text, with its header row.

    Raises
    ------
    ValueError
        Arrays whose shapes do not fit together.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    header = [f"q{i}" for i in range(1, q.shape[1] + 1)] + list(POSITION_COLUMNS)
    columns = [*q.T, *np.asarray(position, dtype=float).reshape(-1, 3).T]
    if rotation is not None:
        header += list(ROTATION_COLUMNS)
        columns += list(np.asarray(rotation, dtype=float).reshape(-1, 3).T)
    if sigma is not None:
        header.append("sigma")
        columns.append(np.broadcast_to(np.asarray(sigma, dtype=float), (q.shape[0],)))
    return csv_text(header, columns)
