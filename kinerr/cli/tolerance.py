"""``kinerr tolerance``: Monte Carlo tolerance analysis at one configuration."""

from __future__ import annotations

from kinerr.analysis import model_tolerances, monte_carlo
from kinerr.limits import require_finite
from kinerr.output import tolerance_table
from kinerr.symbolic import derive_model

from ._analysis_args import (
    add_configuration_arguments,
    add_tolerance_arguments,
    inputs_from_args,
    progress_bar,
    samples_and_seed,
    tolerance_overrides,
)
from ._common import add_robot_argument, print_json, robot_from_args


def register(sub) -> None:
    parser = sub.add_parser(
        "tolerance",
        help="Monte Carlo statistics of |delta| for the error tolerances",
        description="Draw every error from its tolerance (robot file [tolerances], "
        "--tol, --sigma), evaluate the exact model, and give statistics of |delta| beside "
        "the first-order worst-case bound. Configuration: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser)
    add_tolerance_arguments(parser, default_samples=100_000)
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    inputs = inputs_from_args(robot, args)
    samples, seed = samples_and_seed(args)
    model = derive_model(robot, gravity=args.gravity)
    bounds, sigmas = tolerance_overrides(args)
    tolerances = model_tolerances(
        model, bounds=bounds, sigmas=sigmas, strict_file=getattr(args, "errors", None) is None
    )
    with progress_bar(samples, args.quiet) as bar:
        result = monte_carlo(model, inputs, tolerances, samples, seed, progress=bar.update)
    require_finite(result.to_dict(), "the tolerance analysis")
    if args.format == "json":
        print_json(result.to_dict())
    else:
        print(tolerance_table(result, f"{robot.title} ({robot.name})"))
    return 0
