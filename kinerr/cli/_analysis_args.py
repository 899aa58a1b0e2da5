"""Argument groups shared by ``sensitivity``, ``tolerance``, ``trajectory`` and
``report`` (parsing only: they turn strings into library inputs)."""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import TYPE_CHECKING

from kinerr.limits import MAX_MAGNITUDE, check_time
from kinerr.numeric import Inputs, example_inputs, with_overrides
from kinerr.robot import Robot

if TYPE_CHECKING:
    from kinerr.analysis import JointTrajectory

from ._common import assignments, number, seed, vector, whole_number


def add_configuration_arguments(parser, joint_values: bool = True, gravity: bool = True) -> None:
    """``--q --qd --qdd`` (if ``joint_values``), ``--dq``, ``--param``, and
    ``--gravity``, ``--g`` (mm/s^2) if ``gravity`` (else the command sets ``g``)."""
    if joint_values:
        parser.add_argument("--q", help="joint coordinates, comma-separated (deg or mm)")
        parser.add_argument("--qd", help="joint velocities (deg/s or mm/s)")
        parser.add_argument("--qdd", help="joint accelerations (deg/s^2 or mm/s^2)")
    parser.add_argument("--dq", help="joint errors (deg or mm)")
    parser.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="set a parameter (l1=151) or an error (dl1=0.2), mm; repeatable",
    )
    if gravity:
        parser.add_argument("--gravity", action="store_true", help="seed vd_0 = [0, 0, g] (Newton-Euler)")
        parser.add_argument("--g", default=None, help="gravity in mm/s^2 (default 9806.65)")


def inputs_from_args(robot: Robot, args, base: Inputs | None = None) -> Inputs:
    """``base`` (default: the robot's example) with the command line's changes."""
    inputs = with_overrides(
        robot,
        example_inputs(robot) if base is None else base,
        q=vector(getattr(args, "q", None), "--q"),
        qd=vector(getattr(args, "qd", None), "--qd"),
        qdd=vector(getattr(args, "qdd", None), "--qdd"),
        dq=vector(args.dq, "--dq"),
        values=assignments(args.param, "--param"),
    )
    if getattr(args, "g", None) is not None:
        inputs = replace(inputs, g=number(args.g, "--g"))
    return inputs


def add_tolerance_arguments(parser, default_samples: int) -> None:
    parser.add_argument(
        "--tol",
        action="append",
        metavar="ERROR=T",
        help="symmetric tolerance +-T of an error (deg or mm), sampled uniformly; overrides the robot file; repeatable",
    )
    parser.add_argument(
        "--sigma",
        action="append",
        metavar="ERROR=S",
        help="normal distribution of an error, standard deviation S; repeatable",
    )
    parser.add_argument(
        "--samples", default=str(default_samples), help=f"Monte Carlo samples (default {default_samples})"
    )
    parser.add_argument("--seed", default="0", help="random seed (default 0)")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bar or progress lines, and no 'wrote PATH' line"
    )


def integer(text: str, label: str) -> int:
    """A whole-number option such as ``--top`` (the command checks its range)."""
    return whole_number(text, label, -1_000_000_000, 1_000_000_000)


def samples_and_seed(args) -> tuple[int, int]:
    """``--samples`` (a whole number; its range, 1 to :data:`kinerr.limits.MAX_MONTE_CARLO_SAMPLES`,
    is checked, and said, by :func:`kinerr.analysis.check_sampling`) and ``--seed``."""
    bound = int(MAX_MAGNITUDE)  # any number the option may hold: the range is the library's to say
    return whole_number(args.samples, "--samples", -bound, bound), seed(args.seed)


def tolerance_overrides(args) -> tuple[dict, dict]:
    return assignments(args.tol, "--tol"), assignments(args.sigma, "--sigma")


def progress_bar(total: int, quiet: bool):
    """A tqdm bar on stderr, shown only on a terminal, without ``--quiet``, on runs over half a second."""
    from tqdm import tqdm

    return tqdm(
        total=total,
        unit=" samples",
        unit_scale=True,
        file=sys.stderr,
        delay=0.5,
        disable=quiet or not sys.stderr.isatty(),
    )


def add_trajectory_arguments(parser, required: bool) -> None:
    from kinerr.analysis.trajectory.waypoints import Profile  # only for the commands that take a trajectory

    group = parser.add_mutually_exclusive_group(required=required)
    group.add_argument("--csv", metavar="FILE", help="joint trajectory: columns t, q1..qn, optional qd1.., qdd1..")
    group.add_argument(
        "--waypoints",
        metavar="Q;Q;...",
        help="joint-space waypoints, ';' between vectors: '0,0,0,0,0; 45,12,22.5,-15,30'",
    )
    parser.add_argument(
        "--profile",
        choices=[p.value for p in Profile],
        default=Profile.QUINTIC.value,
        help="motion profile between waypoints (default quintic)",
    )
    parser.add_argument(
        "--segment-time",
        default="1",
        metavar="T[,T..]",
        help="duration of each segment between waypoints, s (default 1)",
    )
    parser.add_argument("--dt", default="0.01", help="sample spacing along waypoint segments, s (default 0.01)")
    parser.add_argument(
        "--accel-fraction",
        default=str(1 / 3),
        metavar="F",
        help="trapezoidal profile: acceleration time over segment time, (0, 0.5] (default 1/3)",
    )


def trajectory_from_args(robot: Robot, args, default_waypoints=None) -> JointTrajectory:
    """The trajectory of ``--csv`` or ``--waypoints`` (or ``default_waypoints``)."""
    from kinerr.analysis import Profile, read_trajectory_csv, waypoint_trajectory, waypoints_from_text

    if args.csv:
        return read_trajectory_csv(args.csv, robot.n)
    if args.waypoints is not None:
        points = waypoints_from_text(args.waypoints, robot.n)
    else:
        points = default_waypoints
    # a segment of less than kinerr.limits.MIN_TIME would overflow its accelerations; times <= 0,
    # and time steps that make too many samples, are refused by waypoint_trajectory
    segment_times = [
        t if t <= 0 else check_time(t, "--segment-time") for t in vector(args.segment_time, "--segment-time")
    ]
    return waypoint_trajectory(
        points,
        Profile(args.profile),
        segment_times,
        number(args.dt, "--dt"),
        number(args.accel_fraction, "--accel-fraction"),
    )
