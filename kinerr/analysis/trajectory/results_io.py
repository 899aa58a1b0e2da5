"""The CSV output of a trajectory's evaluation: results and contributions.

:func:`results_csv` and :func:`contributions_csv` are also available in pieces
(:func:`results_csv_blocks`, :func:`contributions_csv_blocks`), a block of rows
at a time, to write a long trajectory without its whole text.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from kinerr.numeric import DELTA_QUANTITIES

from ..csvdata import csv_blocks, csv_text
from .evaluation import TrajectoryResult
from .samples import JointTrajectory

_VECTOR_QUANTITIES = ("position", "v", "omega", "v_dot", "omega_dot")


def _joint_columns(trajectory: JointTrajectory) -> tuple[list[str], list[np.ndarray]]:
    n = trajectory.q.shape[1]
    header = ["t"] + [f"{key}{i}" for key in ("q", "qd", "qdd") for i in range(1, n + 1)]
    columns = [trajectory.t] + [getattr(trajectory, key)[:, i] for key in ("q", "qd", "qdd") for i in range(n)]
    return header, columns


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
