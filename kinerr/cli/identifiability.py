"""``kinerr identifiability``: what the identification Jacobian can tell apart."""

from __future__ import annotations

from kinerr.analysis.calibration import MeasurementSetup, identifiability, pose_limits, random_poses, read_poses
from kinerr.limits import MAX_IDENTIFIABILITY_POSES, require_finite
from kinerr.output.calibration_tables import identifiability_dict, identifiability_table
from kinerr.symbolic import derive_model

from ._calibration_args import point_from_text, positive_integer
from ._common import add_robot_argument, print_json, robot_from_args, seed


def register(sub) -> None:
    parser = sub.add_parser(
        "identifiability",
        help="rank, observability and the errors that measurements cannot identify",
        description="For the identification Jacobian over the poses of POSES.csv (q1..qn; a "
        "measurement file will do), or over random poses within the joint limits, column-scaled: "
        "its numeric rank, condition number, observability index O1, and every unknown that cannot "
        "be identified, with why (its column is zero, or the combination of others it equals).",
    )
    add_robot_argument(parser)
    parser.add_argument("poses", nargs="?", metavar="POSES.csv", help="the poses (default: random poses)")
    parser.add_argument("--poses", dest="count", default="50", help="number of random poses (default 50)")
    parser.add_argument("--seed", default="0", help="seed of the random poses (default 0)")
    parser.add_argument(
        "--target", metavar="X,Y,Z", default="0,0,0", help="the measured point in the tool frame {n+1}, mm (default 0)"
    )
    parser.add_argument("--pose", action="store_true", help="pose data (position and orientation), not position only")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    model = derive_model(robot)
    if args.poses:
        q = read_poses(args.poses, robot)
    else:
        q = random_poses(
            model,
            positive_integer(args.count, "--poses", MAX_IDENTIFIABILITY_POSES),
            pose_limits(robot),
            seed(args.seed),
        )
    target = point_from_text(args.target, "--target")
    result = identifiability(model, q, MeasurementSetup(pose=args.pose, target=target))
    require_finite(identifiability_dict(result, robot.name, robot.error_model, len(q), pose=args.pose), "the result")
    if args.format == "json":
        data = identifiability_dict(result, robot.name, robot.error_model, len(q), pose=args.pose)
        print_json(data | {"target": [float(v) for v in target]})
    else:
        print(identifiability_table(result, f"{robot.title} ({robot.name})", len(q), pose=args.pose, target=target))
    return 0
