"""``kinerr trajectory``: nominal, real and delta along a joint trajectory."""

from __future__ import annotations

import contextlib
from pathlib import Path

from kinerr.analysis import contributions_csv, evaluate_trajectory, results_csv
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.output import check_destinations, trajectory_table, write_files_atomically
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


def check_out_dir(path: str) -> list[str]:
    """The output files in the folder ``path``, checked before any work: the folder
    name is not empty and is not a file; if the folder exists, each file can be written."""
    if path == "":
        raise KinerrError("--out-dir: the folder name is empty (use . for the current folder)")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise KinerrError(f"--out-dir: {path!r} exists and is not a folder")
    paths = [str(folder / name) for name in FILES]
    if folder.is_dir():
        check_destinations(paths)  # checked again when writing
    return paths


def prepare_out_dir(path: str) -> tuple[Path, list[Path]]:
    """The output folder, created if needed; and the folders created here, deepest first."""
    check_out_dir(path)
    folder = Path(path)
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KinerrError(f"--out-dir: cannot create {path!r}: {exc.strerror or exc}") from None
    return folder, created


def run(args) -> int:
    from kinerr.output.plots import contributions_png, delta_norms_png  # matplotlib: imported only when plotting

    robot = robot_from_args(args)
    inputs = inputs_from_args(robot, args)
    top = integer(args.top, "--top")
    if top < 1:
        raise KinerrError(f"--top: expected a positive number, got {top}")
    paths = check_out_dir(args.out_dir)  # before any work
    trajectory = trajectory_from_args(robot, args)
    result = evaluate_trajectory(derive_model(robot, gravity=args.gravity), trajectory, inputs)
    # Everything is computed (and checked) before anything is written: the files,
    # and what is printed once they are written.
    summary = result.summary(top)
    require_finite(summary, "the trajectory's result")
    contents = [results_csv(result), contributions_csv(result), delta_norms_png(result), contributions_png(result, top)]
    if args.format == "json":
        printed = {
            "robot": robot.name,
            "samples": len(trajectory),
            "t_start": float(trajectory.t[0]),
            "t_end": float(trajectory.t[-1]),
            "source": trajectory.source,
            "errors": {e.name: float(v) for e, v in zip(result.errors, result.values)},
            "quantities": summary,
            "files": paths,
        }
        require_finite(printed, "the trajectory's result")
    else:
        printed = trajectory_table(result, paths, top)
    _, created = prepare_out_dir(args.out_dir)
    try:
        write_files_atomically(dict(zip(paths, contents)))  # all or none
    except BaseException:
        for made in created:  # the folders made above, if still empty
            with contextlib.suppress(OSError):
                made.rmdir()
        raise
    if args.format == "json":
        print_json(printed)
    else:
        print(printed)
    return 0
