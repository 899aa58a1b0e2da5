"""``kinerr sensitivity``: the first-order error model at one configuration
(of the end effector, or with ``--dynamics`` of the joint torques)."""

from __future__ import annotations

from kinerr.analysis import sensitivity_analysis, torque_sensitivity
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.output import sensitivity_table, torque_sensitivity_table
from kinerr.symbolic import derive_dynamics, derive_model

from ._analysis_args import add_configuration_arguments, integer
from ._common import add_robot_argument, print_json, robot_from_args
from ._dynamics_args import add_gravity_and_payload_arguments, dynamics_inputs


def register(sub) -> None:
    parser = sub.add_parser(
        "sensitivity",
        help="contribution of each error to each delta (first order)",
        description="Rank the errors by their first-order contribution S_j e_j to each "
        "delta (position, orientation, v, w, vd, wd in frame {0}), or with --dynamics to each "
        "joint torque delta (S_ij = d(tau_nominal - tau_real)_i / d e_j), and compare the linear "
        "prediction with the exact delta. Defaults: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser, gravity=False)
    add_gravity_and_payload_arguments(parser, "sensitivities")
    parser.add_argument("--top", default=None, help="show only the TOP largest contributions per quantity")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    top = integer(args.top, "--top") if args.top is not None else None
    if top is not None and top < 1:
        raise KinerrError(f"--top: expected a positive number, got {top}")
    robot, inputs, payload = dynamics_inputs(args, robot)
    if args.dynamics:
        result = torque_sensitivity(derive_dynamics(robot), inputs, payload=payload)
    else:
        result = sensitivity_analysis(derive_model(robot, gravity=args.gravity), inputs)
    require_finite(result.to_dict(), "the sensitivity analysis")
    if args.format == "json":
        print_json(result.to_dict())
    elif args.dynamics:
        print(torque_sensitivity_table(result, robot, top))
    else:
        print(sensitivity_table(result, f"{robot.title} ({robot.name})", top))
    return 0
