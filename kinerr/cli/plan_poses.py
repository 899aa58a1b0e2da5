"""``kinerr plan-poses``: measurement poses that make the errors best identifiable."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kinerr.analysis.calibration import (
    PLAN_CRITERIA,
    MeasurementSetup,
    PlanOptions,
    measurement_model,
    plan_poses,
    pose_limits,
    poses_csv,
)
from kinerr.analysis.calibration.cell import CellConstraints, pose_frames, range_limits
from kinerr.errors import KinerrError
from kinerr.limits import MAX_CANDIDATE_POSES, MAX_PLANNED_POSES, require_finite
from kinerr.output import check_destinations, write_files_atomically
from kinerr.symbolic import derive_model

from ._calibration_args import point_from_text, positive_integer, targets_from_text
from ._common import add_quiet_argument, add_robot_argument, number, print_json, robot_from_args, seed, wrote
from ._compliance_args import add_compliance_arguments, model_from_args
from ._distance_args import add_distance_arguments, anchor_from_args, check_distance_options

#: Decimals of the planned joint values (deg, mm): the candidate poses are rounded to 0.001 deg
#: (mm) before anything is computed, so the poses written are the planned ones and the criterion
#: printed is theirs.
POSE_DECIMALS = 3


def register(sub) -> None:
    parser = sub.add_parser(
        "plan-poses",
        help="choose measurement poses for calibration",
        description="Choose COUNT poses within the joint limits that maximise the observability "
        "criterion (O1 of Borm and Menq, or D: log det of the information matrix) of the "
        "column-scaled identification Jacobian over a pool of random candidate poses, by a "
        "Fedorov exchange; prints the criterion beside that of COUNT random poses of the same pool.",
    )
    add_robot_argument(parser)
    parser.add_argument("--count", required=True, help="number of poses to choose")
    parser.add_argument("--candidates", default="2000", help="size of the random candidate pool (default 2000)")
    parser.add_argument("--criterion", choices=PLAN_CRITERIA, default="O1")
    parser.add_argument("--seed", default="0", help="seed of the candidate pool (default 0)")
    parser.add_argument(
        "--target",
        action="append",
        metavar="X,Y,Z",
        help="the measured point in the tool frame {n+1}, mm (default 0); once per marker for several markers",
    )
    parser.add_argument("--pose", action="store_true", help="plan for pose data (position and orientation)")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument("-o", "--output", metavar="POSES.csv", help="write the poses (q1..qn) as CSV")
    cell = parser.add_argument_group(
        "the cell",
        "Constraints of the real cell, applied to the candidate pool before the exchange (coordinates in "
        "the base frame {0}, mm; a value that starts with '-' is given as --box=-800:800,...)",
    )
    cell.add_argument(
        "--range",
        action="append",
        metavar="QI=LO:HI",
        help="a joint sub-range, deg (mm for a prismatic joint), within the joint's limits, e.g. q2=-30:60; "
        "repeat for several joints",
    )
    cell.add_argument(
        "--floor", metavar="Z", help="every joint origin, the tool origin and the target at z >= Z (mm in {0})"
    )
    cell.add_argument(
        "--box",
        metavar="XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX",
        help="every joint origin, the tool origin and the target within this box (mm in {0})",
    )
    cell.add_argument(
        "--instrument",
        metavar="X,Y,Z",
        help="the instrument's position (mm in {0}): each target must face it within --acceptance",
    )
    cell.add_argument(
        "--acceptance",
        metavar="DEG",
        help="the target's acceptance half-angle: the angle between the tool z axis and the direction "
        "from the target to the instrument at most DEG (with --instrument)",
    )
    cell.add_argument(
        "--link-radius",
        metavar="MM",
        help="also refuse a pose where a link (a capsule of this radius around the segment between "
        "consecutive frame origins) blocks the line of sight from the target to the instrument",
    )
    parser.add_argument("--plot", metavar="FILE.png", help="draw the chosen poses over one another (PNG)")
    add_quiet_argument(parser)
    add_compliance_arguments(parser)
    add_distance_arguments(parser)
    parser.set_defaults(func=run)


def _ranges(texts) -> dict:
    """``["q2=-30:60"]`` -> ``{"q2": (-30.0, 60.0)}`` (checked: a joint name, two numbers, lower <= upper)."""
    out = {}
    for text in texts or []:
        name, sep, bounds = text.partition("=")
        name = name.strip()
        lo, colon, hi = bounds.partition(":")
        if not sep or not colon or not name:
            raise KinerrError(f"--range: expected QI=LO:HI (e.g. q2=-30:60), got {text!r}")
        if len(name) < 2 or name[0] != "q" or not name[1:].isdigit() or int(name[1:]) < 1:
            raise KinerrError(f"--range {text}: {name!r} is not a joint (q1, q2, ...)")
        low, high = number(lo.strip(), f"--range {name}"), number(hi.strip(), f"--range {name}")
        if low > high:
            raise KinerrError(f"--range {text}: the lower value {low:g} is above the upper value {high:g}")
        if name in out:
            raise KinerrError(f"--range: {name} is given twice")
        out[name] = (low, high)
    return out


def _box(text: str | None):
    """``"XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX"`` -> ``((xmin, xmax), (ymin, ymax), (zmin, zmax))``, mm."""
    if text is None:
        return None
    sides = text.split(",")
    if len(sides) != 3 or any(side.count(":") != 1 for side in sides):
        raise KinerrError(f"--box: expected XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX (mm), got {text!r}")
    box = []
    for axis, side in zip("xyz", sides):
        lo, hi = (number(v.strip(), f"--box {axis}") for v in side.split(":"))
        if lo >= hi:
            raise KinerrError(f"--box: {axis} from {lo:g} to {hi:g} mm: the minimum must be below the maximum")
        box.append((lo, hi))
    return tuple(box)


def cell_from_args(args, robot) -> CellConstraints:
    """The cell constraints of the command line, checked before any work (the ranges within the
    robot's limits)."""
    if (args.instrument is None) != (args.acceptance is None):
        raise KinerrError("--instrument and --acceptance go together: give the instrument's position and the cone")
    if args.link_radius is not None and args.instrument is None:
        raise KinerrError("--link-radius: give --instrument and --acceptance too (the links block its sight)")
    acceptance = None if args.acceptance is None else number(args.acceptance, "--acceptance")
    if acceptance is not None and not 0.0 < acceptance <= 180.0:
        raise KinerrError(f"--acceptance: expected a half-angle above 0 and at most 180 deg, got {acceptance:g}")
    radius = None if args.link_radius is None else number(args.link_radius, "--link-radius")
    if radius is not None and radius <= 0.0:
        raise KinerrError(f"--link-radius: expected a radius above 0 mm, got {radius:g}")
    cell = CellConstraints(
        ranges=_ranges(args.range),
        floor=None if args.floor is None else number(args.floor, "--floor"),
        box=_box(args.box),
        instrument=point_from_text(args.instrument, "--instrument"),
        acceptance=acceptance,
        link_radius=radius,
    )
    units = ["deg" if revolute else "mm" for revolute in robot.joint_is_revolute()]
    range_limits(cell, pose_limits(robot), units, "--range")
    return cell


def run(args) -> int:
    robot = robot_from_args(args)
    check_distance_options(args, (("--pose", args.pose),))
    count = positive_integer(args.count, "--count", MAX_PLANNED_POSES)
    candidates = positive_integer(args.candidates, "--candidates", MAX_CANDIDATE_POSES)
    if candidates < count:
        raise KinerrError(f"--candidates: the pool of {candidates} is smaller than --count {count}")
    cell = cell_from_args(args, robot)
    out = Path(args.output) if args.output is not None else None
    plot = Path(args.plot) if args.plot is not None else None
    check_destinations([p for p in (out, plot) if p is not None])  # before any work (folders, links, inputs)
    if out is not None and out.suffix.lower() != ".csv":
        raise KinerrError(f"-o: {args.output!r}: give the path of a .csv file")
    if plot is not None and plot.suffix.lower() != ".png":
        raise KinerrError(f"--plot: {args.plot!r}: give the path of a .png file")
    mm = measurement_model(model_from_args(args, robot, derive_model(robot)))  # with --compliance / --scale-errors
    setup = MeasurementSetup(
        pose=args.pose,
        target=targets_from_text(args.target or ["0,0,0"], "--target"),
        distance=args.distance,  # one row per posture (docs/concepts.md#distance-data)
        anchor=anchor_from_args(args) if args.distance else None,
    )
    plan = plan_poses(
        mm,
        count,
        candidates,
        setup,
        limits=pose_limits(robot),
        seed=seed(args.seed),
        options=PlanOptions(criterion=args.criterion, decimals=POSE_DECIMALS),
        cell=cell,
    )
    require_finite([plan.value, plan.random_value, plan.poses], "the plan")
    files = {}
    if out is not None:
        files[out] = (poses_csv(np.round(plan.poses, POSE_DECIMALS)), f"{count} poses, q1..q{robot.n}")
    if plot is not None:
        from kinerr.output.pose_plot import poses_png  # matplotlib: only when a picture is asked for

        frames = pose_frames(mm, plan.poses, setup.target)
        title = f"{robot.title}: {count} planned poses"
        files[plot] = (poses_png(frames, title, cell), f"{count} poses drawn over one another")
    if files:
        write_files_atomically({path: content for path, (content, _) in files.items()})
    report = plan.cell
    if args.format == "json":
        print_json(
            {
                "robot": robot.name,
                "criterion": args.criterion,
                "measurement": "distance" if args.distance else "pose" if args.pose else "position",
                "count": count,
                "candidates": candidates,
                "planned": float(plan.value),
                "random": float(plan.random_value),
                "identifiable": list(plan.identifiable),
                "rounding": 10.0**-POSE_DECIMALS,
                "constraints": {**cell.to_dict(), **(report.to_dict() if report is not None else {"applied": []})},
                "poses": plan.poses.tolist(),
            }
        )
    else:
        print(f"{robot.title} ({robot.name}): {count} poses from {candidates} candidates, criterion {args.criterion}")
        if report is not None:
            print("\n".join(f"  {line}" for line in report.lines()))
        print(f"  planned {plan.value:.6g}   {count} random poses of the same pool {plan.random_value:.6g}")
        print(f"  {plan.iterations} exchanges; identifiable unknowns: {len(plan.identifiable)}")
        if out is None:
            print(poses_csv(plan.poses), end="")
    for path, (_, what) in files.items():
        wrote(args, path, what)
    return 0
