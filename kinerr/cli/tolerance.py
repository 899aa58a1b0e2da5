"""``kinerr tolerance``: Monte Carlo tolerance analysis at one configuration
(of the end effector, or with ``--dynamics`` of the joint torques)."""

from __future__ import annotations

from kinerr.analysis import model_tolerances, monte_carlo, torque_monte_carlo
from kinerr.limits import require_finite
from kinerr.output import tolerance_table, torque_tolerance_table
from kinerr.symbolic import derive_dynamics, derive_model

from ._analysis_args import (
    add_configuration_arguments,
    add_tolerance_arguments,
    progress_bar,
    samples_and_seed,
    tolerance_overrides,
)
from ._common import add_robot_argument, print_json, robot_from_args
from ._dynamics_args import add_gravity_and_payload_arguments, dynamics_inputs


def register(sub) -> None:
    parser = sub.add_parser(
        "tolerance",
        help="Monte Carlo statistics of |delta| for the error tolerances",
        description="Draw every error from its tolerance (robot file [tolerances], "
        "--tol, --sigma), evaluate the exact model, and give statistics of |delta| (or with "
        "--dynamics of |delta tau_i| per joint) beside the first-order worst-case bound. "
        "Configuration: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser, gravity=False)
    add_gravity_and_payload_arguments(parser, "Monte Carlo statistics")
    add_tolerance_arguments(parser, default_samples=100_000)
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    robot, inputs, payload = dynamics_inputs(args, robot)
    samples, seed = samples_and_seed(args)
    if args.dynamics:
        dynamic = derive_dynamics(robot)
        model = dynamic.kinematic
    else:
        model = derive_model(robot, gravity=args.gravity)
    bounds, sigmas = tolerance_overrides(args)
    tolerances = model_tolerances(
        model, bounds=bounds, sigmas=sigmas, strict_file=getattr(args, "errors", None) is None
    )
    with progress_bar(samples, args.quiet) as bar:
        if args.dynamics:
            result = torque_monte_carlo(
                dynamic, inputs, tolerances, samples, seed, progress=bar.update, payload=payload
            )
        else:
            result = monte_carlo(model, inputs, tolerances, samples, seed, progress=bar.update)
    require_finite(result.to_dict(), "the tolerance analysis")
    if args.format == "json":
        print_json(result.to_dict())
    elif args.dynamics:
        print(torque_tolerance_table(result, robot))
    else:
        print(tolerance_table(result, f"{robot.title} ({robot.name})"))
    return 0
