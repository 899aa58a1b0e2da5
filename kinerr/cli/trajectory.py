"""``kinerr trajectory``: nominal, real and delta along a joint trajectory."""

from __future__ import annotations

from pathlib import Path

from kinerr.analysis import contributions_csv, evaluate_trajectory, results_csv
from kinerr.errors import KinerrError
from kinerr.output import trajectory_table, write_atomically
from kinerr.symbolic import derive_model

from ._analysis_args import (
    add_configuration_arguments,
    add_trajectory_arguments,
    inputs_from_args,
    integer,
    trajectory_from_args,
)
from ._common import add_robot_argument, print_json, robot_from_args

#: Files written to the output folder.
FILES = ("trajectory.csv", "contributions.csv", "delta_norms.png", "contributions.png")


def register(sub) -> None:
    parser = sub.add_parser(
        "trajectory",
        help="nominal, real and delta along a trajectory, CSV and plots",
        description="Evaluate the model along a joint trajectory (--csv FILE, or "
        "--waypoints with a quintic or trapezoidal profile) with the robot's example "
        "errors (or --dq, --param); write " + ", ".join(FILES) + " to the output folder.",
    )
    add_robot_argument(parser)
    add_trajectory_arguments(parser, required=True)
    add_configuration_arguments(parser, joint_values=False)
    parser.add_argument("-o", "--out-dir", default=".", help="folder for the CSV files and plots (default .)")
    parser.add_argument("--top", default="3", help="error sources per plot panel (default 3)")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def prepare_out_dir(path: str) -> Path:
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise KinerrError(f"--out-dir: {path!r} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KinerrError(f"--out-dir: cannot create {path!r}: {exc.strerror or exc}") from None
    return folder


def run(args) -> int:
    from kinerr.output.plots import contributions_png, delta_norms_png  # matplotlib: imported only when plotting

    robot = robot_from_args(args)
    inputs = inputs_from_args(robot, args)
    top = integer(args.top, "--top")
    if top < 1:
        raise KinerrError(f"--top: expected a positive number, got {top}")
    trajectory = trajectory_from_args(robot, args)
    result = evaluate_trajectory(derive_model(robot, gravity=args.gravity), trajectory, inputs)
    contents = [results_csv(result), contributions_csv(result), delta_norms_png(result), contributions_png(result, top)]
    folder = prepare_out_dir(args.out_dir)
    paths = [str(folder / name) for name in FILES]
    for path, content in zip(paths, contents):
        write_atomically(path, content)
    if args.format == "json":
        print_json(
            {
                "robot": robot.name,
                "samples": len(trajectory),
                "t_start": float(trajectory.t[0]),
                "t_end": float(trajectory.t[-1]),
                "source": trajectory.source,
                "errors": {e.name: float(v) for e, v in zip(result.errors, result.values)},
                "quantities": result.summary(top),
                "files": paths,
            }
        )
    else:
        print(trajectory_table(result, paths, top))
    return 0
