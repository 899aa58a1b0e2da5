"""``kinerr trajectory``: nominal, real and delta along a joint trajectory."""

from __future__ import annotations

import contextlib
from pathlib import Path

from kinerr.analysis import (
    SensitivityEvaluator,
    contributions_csv_blocks,
    evaluate_trajectory,
    first_order_model,
    results_csv_blocks,
)
from kinerr.analysis.trajectory import torques_csv_blocks, trajectory_torques
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.numeric.compiled import expect_rows
from kinerr.numeric.dynamics import dynamics_evaluator_of
from kinerr.numeric.evaluate import evaluator_of
from kinerr.output import check_destinations, trajectory_table, write_files_atomically
from kinerr.output.files import check_path_length
from kinerr.symbolic import derive_dynamics, derive_model

from ._analysis_args import (
    add_configuration_arguments,
    add_trajectory_arguments,
    inputs_from_args,
    integer,
    trajectory_from_args,
)
from ._common import add_quiet_argument, add_robot_argument, print_json, robot_from_args, wrote
from ._dynamics_args import NO_INERTIAL_DATA, missing_data_message

#: Files written to the output folder.
FILES = ("trajectory.csv", "contributions.csv", "delta_norms.png", "contributions.png")
#: Files written besides, with --dynamics.
DYNAMICS_FILES = ("torques.csv", "torques.png")
#: What each of them holds, for the lines that say what was written.
FILE_CONTENTS = (
    "nominal, real and delta at every sample",
    "each error's contribution to each delta",
    "plot of the deltas' norms",
    "plot of the largest contributions",
)
DYNAMICS_FILE_CONTENTS = ("nominal, real and delta torques", "plot of the delta torques")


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
    add_quiet_argument(parser)
    parser.add_argument("--top", default="3", help="error sources per plot panel (default 3)")
    parser.add_argument(
        "--dynamics",
        action="store_true",
        help="also the joint torques nominal, real and delta (Newton-Euler, the robot's inertial data), "
        "gravity --g (mm/s^2, default 9806.65): " + ", ".join(DYNAMICS_FILES),
    )
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def check_out_dir(path: str, names: tuple = FILES) -> list[str]:
    """The output files ``names`` in the folder ``path``, checked before any work: the folder
    name is not empty and is not a file; if the folder exists, each file can be written."""
    if path == "":
        raise KinerrError("--out-dir: the folder name is empty (use . for the current folder)")
    folder = check_path_length(path)
    if folder.exists() and not folder.is_dir():
        raise KinerrError(f"--out-dir: {path!r} exists and is not a folder")
    if folder.is_symlink() and not folder.exists():
        raise KinerrError(f"--out-dir: {path!r} exists and is not a folder (a link to nothing)")
    paths = [str(folder / name) for name in names]
    if folder.is_dir():
        check_destinations(paths)  # checked again when writing
    return paths


def prepare_out_dir(path: str, names: tuple = FILES) -> tuple[Path, list[Path]]:
    """The output folder, created if needed; and the folders created here, deepest first."""
    check_out_dir(path, names)
    folder = Path(path)
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KinerrError(f"--out-dir: cannot create {path!r}: {exc.strerror or exc}") from None
    return folder, created


def run(args) -> int:
    # matplotlib: imported only when plotting
    from kinerr.output.plots import contributions_png, delta_norms_png, torques_png

    robot = robot_from_args(args)
    if args.dynamics and not robot.has_inertial_data:
        problem = missing_data_message(robot, args.robot) or NO_INERTIAL_DATA.format(robot=args.robot)
        raise KinerrError("--dynamics: " + problem)
    inputs = inputs_from_args(robot, args)
    top = integer(args.top, "--top")
    if top < 1:
        raise KinerrError(f"--top: expected a positive number, got {top}")
    names = FILES + DYNAMICS_FILES if args.dynamics else FILES
    paths = check_out_dir(args.out_dir, names)  # before any work
    trajectory = trajectory_from_args(robot, args)
    model = derive_model(robot, gravity=args.gravity)
    # the size is known before the work: announced, so that a long trajectory compiles its kernels at
    # once (kinerr.numeric.compiled.expect_rows) and a shorter one takes them from the disk cache
    evaluator = evaluator_of(model)
    sensitivity = SensitivityEvaluator(first_order_model(model), evaluator)
    expect_rows(evaluator, 2 * len(trajectory))  # nominal and real
    expect_rows(sensitivity, len(trajectory))
    result = evaluate_trajectory(model, trajectory, inputs, evaluator, sensitivity)
    # Everything is computed (and checked) before anything is written: the files,
    # and what is printed once they are written.
    summary = result.summary(top)
    require_finite(summary, "the trajectory's result")
    # the CSV files as pieces, written a block of rows at a time (never one text)
    contents = [
        results_csv_blocks(result),
        contributions_csv_blocks(result),
        delta_norms_png(result),
        contributions_png(result, top),
    ]
    torques = None
    if args.dynamics:
        dynamic_model = derive_dynamics(robot, model if model.gravity else None)
        dynamics = dynamics_evaluator_of(dynamic_model)
        expect_rows(dynamics, 2 * len(trajectory))
        torques = trajectory_torques(dynamic_model, trajectory, inputs, dynamics)
        require_finite(
            {"tau_nominal": torques.nominal, "tau_real": torques.real, "delta_tau": torques.delta}, "the joint torques"
        )
        contents += [torques_csv_blocks(torques), torques_png(torques)]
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
        if torques is not None:
            printed["dynamics"] = torques.to_dict()
        require_finite(printed, "the trajectory's result")
    else:
        printed = trajectory_table(result, top)
    _, created = prepare_out_dir(args.out_dir, names)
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
    for path, what in zip(paths, FILE_CONTENTS + DYNAMICS_FILE_CONTENTS):
        wrote(args, path, what)
    return 0
