"""A joint-space motion: sample times and the joint coordinates, velocities and accelerations.

A :class:`JointTrajectory` comes from a CSV file
(:func:`kinerr.analysis.trajectory.csv_io.read_trajectory_csv`) or from joint-space
waypoints with a motion profile
(:func:`kinerr.analysis.trajectory.waypoints.waypoint_trajectory`); it is what
:func:`kinerr.analysis.trajectory.evaluation.evaluate_trajectory` and
:func:`kinerr.analysis.trajectory.torques.trajectory_torques` evaluate along.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointTrajectory:
    """Sample times (s) and joint values, interface units, arrays of shape (N,) and (N, n).

    ``source`` says where the derivatives came from, for display.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times, s, strictly increasing.
    q : ndarray, shape (N, n)
        Joint coordinates at each sample: deg for a revolute joint, mm for a
        prismatic one.
    qd : ndarray, shape (N, n)
        Joint velocities, deg/s or mm/s.
    qdd : ndarray, shape (N, n)
        Joint accelerations, deg/s^2 or mm/s^2.
    source : str, optional
        Where the samples and their derivatives came from, for display.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return len(self.t)
