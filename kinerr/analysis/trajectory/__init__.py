"""Trajectories: nominal, real and delta along a joint-space motion.

A :class:`JointTrajectory` holds sample times ``t`` (s) and, at each, the
joint coordinates ``q`` (deg for revolute joints, mm for prismatic ones), the
velocities ``qd`` (per s) and the accelerations ``qdd`` (per s^2). It comes
from a CSV file (:func:`read_trajectory_csv`) or from joint-space waypoints
with a motion profile (:func:`waypoint_trajectory`). Either way it has at most
:data:`kinerr.limits.MAX_TRAJECTORY_SAMPLES` (10 million) samples: a CSV file's rows are counted while it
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

This module gathers the names of the modules that hold them, one concept each:
:mod:`kinerr.analysis.trajectory.samples` (the samples),
:mod:`kinerr.analysis.trajectory.spline` (the derivatives),
:mod:`kinerr.analysis.trajectory.csv_io` (the CSV reader and writer),
:mod:`kinerr.analysis.trajectory.waypoints` (the profiles),
:mod:`kinerr.analysis.trajectory.evaluation` (nominal, real and delta),
:mod:`kinerr.analysis.trajectory.results_io` (their CSV output) and
:mod:`kinerr.analysis.trajectory.torques` (the joint torques).
"""

from __future__ import annotations

from .csv_io import joint_samples_from_csv_text as joint_samples_from_csv_text
from .csv_io import joint_trajectory_csv as joint_trajectory_csv
from .csv_io import read_joint_samples as read_joint_samples
from .csv_io import read_trajectory_csv as read_trajectory_csv
from .csv_io import trajectory_from_csv_text as trajectory_from_csv_text
from .evaluation import CHUNK as CHUNK
from .evaluation import TrajectoryResult as TrajectoryResult
from .evaluation import evaluate_trajectory as evaluate_trajectory
from .results_io import RESULT_DIGITS as RESULT_DIGITS
from .results_io import contributions_csv as contributions_csv
from .results_io import contributions_csv_blocks as contributions_csv_blocks
from .results_io import results_csv as results_csv
from .results_io import results_csv_blocks as results_csv_blocks
from .samples import JointTrajectory as JointTrajectory
from .spline import SPLINE_MIN_SAMPLES as SPLINE_MIN_SAMPLES
from .spline import spline_derivatives as spline_derivatives
from .torques import TrajectoryTorques as TrajectoryTorques
from .torques import torques_csv as torques_csv
from .torques import torques_csv_blocks as torques_csv_blocks
from .torques import trajectory_torques as trajectory_torques
from .waypoints import Profile as Profile
from .waypoints import waypoint_trajectory as waypoint_trajectory
from .waypoints import waypoints_from_text as waypoints_from_text
