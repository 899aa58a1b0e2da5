"""``kinerr sensitivity``: the first-order error model at one configuration."""

from __future__ import annotations

from kinerr.analysis import sensitivity_analysis
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.output import sensitivity_table
from kinerr.symbolic import derive_model

from ._analysis_args import add_configuration_arguments, inputs_from_args, integer
from ._common import add_robot_argument, print_json, robot_from_args


def register(sub) -> None:
    parser = sub.add_parser(
        "sensitivity",
        help="contribution of each error to each delta (first order)",
        description="Rank the errors by their first-order contribution S_j e_j to each "
        "delta (position, orientation, v, w, vd, wd in frame {0}) and compare the linear "
        "prediction with the exact delta. Defaults: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser)
    parser.add_argument("--top", default=None, help="show only the TOP largest contributions per quantity")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    inputs = inputs_from_args(robot, args)
    top = integer(args.top, "--top") if args.top is not None else None
    if top is not None and top < 1:
        raise KinerrError(f"--top: expected a positive number, got {top}")
    result = sensitivity_analysis(derive_model(robot, gravity=args.gravity), inputs)
    require_finite(result.to_dict(), "the sensitivity analysis")
    if args.format == "json":
        print_json(result.to_dict())
    else:
        print(sensitivity_table(result, f"{robot.title} ({robot.name})", top))
    return 0
