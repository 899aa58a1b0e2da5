"""``kinerr compensate``: joint commands with which the real robot reaches the nominal pose
(``--q``, ``--csv``) or given Cartesian targets (``--targets``); exit 3 when a row is not ``ok``."""

from __future__ import annotations

import csv
import io
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from kinerr.analysis import joint_trajectory_csv
from kinerr.analysis.calibration import compensate
from kinerr.analysis.calibration.cartesian import compensate_targets
from kinerr.analysis.calibration.compensate import compensation_summary, row_steps, step_warnings
from kinerr.analysis.calibration.compliance import compliance_joints_of, compliant_compensation_model
from kinerr.analysis.csvdata import read_numeric_table
from kinerr.analysis.trajectory import csv_io
from kinerr.errors import KinerrError, KinerrNote
from kinerr.limits import MAX_COORDINATE_MM, require_finite
from kinerr.numeric import example_inputs, with_overrides
from kinerr.output import check_destination, write_atomically
from kinerr.output.calibration_tables import compensation_dict, compensation_table
from kinerr.symbolic import derive_model

from ._calibration_args import add_unit_arguments, file_units
from ._common import add_quiet_argument, add_robot_argument, assignments, print_json, robot_from_args, vector, wrote

#: Exit status when the file is written but some rows are not ``ok``.
EXIT_NOT_ALL_OK = 3
#: Default of ``--max-step``: deg (revolute) or mm (prismatic) between consecutive rows.
DEFAULT_MAX_STEP = 10.0
#: Columns of a ``--targets`` file.
TARGET_COLUMNS = ("t", "x", "y", "z", "rx", "ry", "rz")


def register(sub) -> None:
    parser = sub.add_parser(
        "compensate",
        help="joint commands that put the real tool where the nominal one would be, or on Cartesian targets",
        description="For each joint command q (--q, --csv), the command q_c with which the real robot (its "
        "errors from the robot file, e.g. a calibrated one, or --dq and --param) puts its tool frame "
        "where the nominal robot puts it at q; for each Cartesian target (--targets: x,y,z[,rx,ry,rz] "
        "in {0}, mm and a rotation vector in deg), the command with which the real robot reaches it "
        "(each row started from the previous row's solution, the first from --seed-q), or with "
        "--as-nominal-targets the pre-distorted targets for a controller that runs its nominal inverse "
        "kinematics. Newton steps on the real model's exact Jacobian, damped least squares near a "
        "singularity, within the joint limits. Every row gets a status: ok, residual (not reached, "
        "the residual in mm and deg), limit (a joint limit blocks it) or unreachable. Exit status: 0 "
        "when every row is ok, 3 when some are not (the file is written in both cases), 2 on bad input "
        "(nothing written).",
    )
    add_robot_argument(parser)
    source = parser.add_mutually_exclusive_group()  # one of them is required: checked in run
    source.add_argument("--q", help="one joint command, comma-separated (deg or mm)")
    source.add_argument(
        "--csv",
        metavar="FILE",
        help="a joint trajectory CSV (t, q1..qn; kinerr trajectory's own trajectory.csv too: its other "
        "columns are ignored)",
    )
    source.add_argument(
        "--targets",
        metavar="FILE",
        help="Cartesian targets CSV: x,y,z (mm, or --units m) and optionally rx,ry,rz (rotation vector, "
        "deg or --joint-units rad) of the tool frame in {0}, optionally t",
    )
    parser.add_argument(
        "--as-nominal-targets",
        action="store_true",
        help="with --targets: write the pre-distorted targets T' = FK_nominal(q_real) for a controller that "
        "runs its nominal inverse kinematics (as RoboDK's program filtering), instead of joint commands",
    )
    parser.add_argument(
        "--seed-q",
        metavar="Q",
        help="with --targets: the joint values the first row starts from (deg or mm; default the robot "
        "file's [example] q); later rows start from the previous row's solution",
    )
    parser.add_argument(
        "--max-step",
        metavar="DEG",
        default=str(DEFAULT_MAX_STEP),
        help="warn (per row and once on stderr) where a joint moves more than this between consecutive rows, "
        f"deg or mm (default {DEFAULT_MAX_STEP:g})",
    )
    parser.add_argument("--dq", help="joint errors, comma-separated (deg or mm); default: the robot file's")
    parser.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="set a parameter or an error (mm or deg); repeatable"
    )
    add_unit_arguments(parser, "the prismatic joint columns of --csv, of x, y, z of --targets and of -o")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE.csv",
        help="write the result (with --csv: the compensated trajectory t, q1..qn; with --targets: the joint "
        "commands or the nominal targets, with each row's status, residual and step warning)",
    )
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def _max_step(text: str) -> float:
    values = vector(text, "--max-step")
    if len(values) != 1 or not values[0] > 0.0:
        raise KinerrError(f"--max-step: expected one positive number (deg or mm), got {text!r}")
    return values[0]


class _Everything:
    """Every column name is allowed (the reader's check); the caller keeps the ones it knows."""

    def __contains__(self, name) -> bool:
        return True


def read_trajectory(path: str, n: int):
    """``t``, ``q`` (N, n) and the file's line numbers of a trajectory CSV: kinerr's own
    ``trajectory.csv`` too (columns other than ``t``, ``q*``, ``qd*``, ``qdd*`` are ignored,
    said once as a note). The checks and messages are the trajectory reader's."""
    groups, allowed, columns_help = csv_io._columns(n)
    names, data, lines = read_numeric_table(path, "trajectory file", _Everything(), columns_help, csv_io.MAX_CSV_ROWS)
    kept = [k for k, name in enumerate(names) if name in allowed]
    ignored = [name for name in names if name not in allowed]
    column, groups = csv_io._samples(([names[k] for k in kept], data[:, kept], lines), n, str(path))
    if ignored:
        listed = ", ".join(ignored[:4]) + (f" and {len(ignored) - 4} more" if len(ignored) > 4 else "")
        message = f"{path}: {len(ignored)} columns ignored ({listed}): only t, q1..q{n} are read"
        warnings.warn(message, KinerrNote, stacklevel=2)
    return column["t"].copy(), np.column_stack([column[c] for c in groups["q"]]), lines


def read_targets(path: str, units):
    """Targets of a ``--targets`` file: ``t`` (N,) or None, positions (N, 3) mm, rotations
    (N, 3, 3) or None, the file's line numbers."""
    help_text = "x, y, z, optional rx, ry, rz and t"
    names, data, lines = read_numeric_table(path, "targets file", TARGET_COLUMNS, help_text)
    column = {name: data[:, k] for k, name in enumerate(names)}
    missing = [c for c in ("x", "y", "z") if c not in column]
    rotation = [c for c in ("rx", "ry", "rz") if c in column]
    if rotation and len(rotation) < 3:
        missing += [c for c in ("rx", "ry", "rz") if c not in column]
    if missing:
        raise KinerrError(f"{path}: missing columns {', '.join(missing)} (need x, y, z; rx, ry, rz all or none)")
    if len(data) == 0:
        raise KinerrError(f"{path}: the file has a header but no targets")
    position = np.column_stack([column[c] for c in ("x", "y", "z")]) * units.length_factor
    far = np.argwhere(np.abs(position) > MAX_COORDINATE_MM)
    if far.size:
        k, i = (int(v) for v in far[0])
        raise KinerrError(
            f"{path}, line {lines[k]}, column {'xyz'[i]}: {position[k, i]:g} mm is beyond the "
            f"{MAX_COORDINATE_MM:g} mm kinerr accepts"
        )
    R = None
    if rotation:
        rotvec = units.angles_to_interface(np.column_stack([column[c] for c in ("rx", "ry", "rz")]))
        R = Rotation.from_rotvec(rotvec, degrees=True).as_matrix().reshape(-1, 3, 3)
    return column.get("t"), position, R, lines


def _cell(value: float) -> str:
    return repr(float(value))


def _rows_csv(header: list[str], rows: list[list]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return out.getvalue()


def _summary_table(title: str, what: str, summary: dict) -> str:
    counts = ", ".join(f"{name} {count}" for name, count in summary["status"].items())
    step = summary["worst_step"]
    return "\n".join(
        [
            f"{title}: {what}",
            f"  rows                {summary['rows']}",
            f"  status              {counts}",
            f"  worst residual      {summary['worst_residual_mm']:.3g} mm, {summary['worst_residual_deg']:.3g} deg",
            f"  worst step          {step['value']:.6g} {step['unit']} ({step['joint']}, row {step['row']})",
            f"  rows over max step  {summary['rows_over_max_step']} (--max-step {summary['max_step']:g})",
        ]
    )


def _note_steps(warned, steps, max_step: float) -> None:
    rows = [k for k, w in enumerate(warned) if w]
    if not rows:
        return
    first = rows[0]
    j = int(np.argmax(steps[first]))
    warnings.warn(
        f"{len(rows)} row(s) move a joint more than --max-step {max_step:g} (deg or mm) from the previous row "
        f"(first: row {first + 1}, q{j + 1} by {steps[first, j]:.4g}); see the step_warning column",
        KinerrNote,
        stacklevel=2,
    )


def _exit_status(status) -> int:
    return 0 if all(str(s) == "ok" for s in status) else EXIT_NOT_ALL_OK


def _model_and_errors(robot, args):
    inputs = with_overrides(
        robot, example_inputs(robot), dq=vector(args.dq, "--dq"), values=assignments(args.param, "--param")
    )
    errors = {f"dq{i}": v for i, v in enumerate(inputs.dq, start=1)} | dict(inputs.errors)
    parameters = np.array([value for _, value in inputs.parameters])  # interface units, robot order
    model = derive_model(robot)
    if robot.compliance:  # the file's [compliance]: the real joints at q_c + dq + c tau(q_c) + s q_c
        model = compliant_compensation_model(model, *compliance_joints_of(robot.compliance))
        errors |= dict(robot.compliance)
    return inputs, model, errors, parameters


def _check_output(args) -> Path | None:
    if args.q is None and args.csv is None and args.targets is None:
        raise KinerrError("one of the arguments --q --csv is required (or --targets FILE for Cartesian targets)")
    out = Path(args.output) if args.output is not None else None
    if out is not None:
        check_destination(out)  # before any work (a folder, a link, a long name, an input: refused there)
        if out.suffix.lower() != ".csv":
            raise KinerrError(f"-o: {args.output!r}: give the path of a .csv file")
        if args.q is not None:
            raise KinerrError("-o: the compensated trajectory is written for --csv input (or --targets)")
        source = args.targets if args.targets is not None else args.csv
        if Path(source).exists() and out.exists() and out.resolve() == Path(source).resolve():
            raise KinerrError(f"-o: {args.output!r} is the input file of this run")
    if args.targets is None:
        if args.as_nominal_targets:
            raise KinerrError("--as-nominal-targets: give Cartesian targets with --targets FILE")
        if args.seed_q is not None:
            raise KinerrError("--seed-q: the seed is for --targets (--q and --csv start at the command itself)")
    return out


def run(args) -> int:
    robot = robot_from_args(args)
    units = file_units(args)  # --units, --joint-units: of the --csv / --targets file and of -o
    max_step = _max_step(args.max_step)
    out = _check_output(args)
    if args.targets is not None:
        return _run_targets(args, robot, units, out, max_step)
    inputs, model, errors, parameters = _model_and_errors(robot, args)
    if args.csv is not None:
        t, q, lines = read_trajectory(args.csv, robot.n)
        q = units.joints_to_interface(q, robot)  # the file's units to deg and mm, once
        limits = robot.joint_limits
        outside = np.argwhere((q < limits[:, 0]) | (q > limits[:, 1]))
        if outside.size:
            k, i = (int(v) for v in outside[0])
            raise KinerrError(
                f"{args.csv}, line {lines[k]}: q{i + 1} = {q[k, i]:g} is outside the joint's limits "
                f"[{limits[i, 0]:g}, {limits[i, 1]:g}]"
            )
    else:
        q = np.array(with_overrides(robot, inputs, q=vector(args.q, "--q")).q)
        limits = robot.joint_limits
        outside = np.flatnonzero((q < limits[:, 0]) | (q > limits[:, 1]))
        if outside.size:
            i = int(outside[0])
            raise KinerrError(
                f"--q: q{i + 1} = {q[i]:g} is outside the joint's limits [{limits[i, 0]:g}, {limits[i, 1]:g}]"
            )
    result = compensate(model, q, errors, robot.joint_limits, parameters=parameters)
    single = args.csv is None
    steps = row_steps(result.q_command)
    warned = step_warnings(steps, max_step)
    data = compensation_dict(result, robot.name, single=single)
    status = np.atleast_1d(result.status)
    for row, s, w, st in zip(data["rows"], status, warned, steps):
        row["status"] = str(s)
        row["max_step"] = float(st.max()) if st.size else 0.0
        row["step_warning"] = w
    summary = compensation_summary(
        status,
        result.position_error_mm_after,
        result.orientation_error_deg_after,
        steps,
        warned,
        max_step,
        robot.joint_is_revolute(),
    )
    data["status"] = str(status[0]) if single else [str(s) for s in status]
    data["summary"] = summary
    require_finite(data, "the compensation")
    if out is not None:
        write_atomically(out, joint_trajectory_csv(t, units.joints_from_interface(result.q_command, robot)))
    title = f"{robot.title} ({robot.name})"
    if args.format == "json":
        print_json(data)
    elif single or out is None:
        print(compensation_table(result, title))
        if not single:
            print(_summary_table(title, "summary", summary))
    else:
        print(_summary_table(title, "compensated joint commands", summary))
    if not single:
        _note_steps(warned, steps, max_step)
    if out is not None:
        wrote(args, out, "the compensated joint trajectory t, q1..qn")
    return _exit_status(status)


def _run_targets(args, robot, units, out, max_step: float) -> int:
    _, model, errors, parameters = _model_and_errors(robot, args)
    seed = vector(args.seed_q, "--seed-q")
    if seed is not None:
        if len(seed) != robot.n:
            raise KinerrError(f"--seed-q: expected {robot.n} values (one per joint), got {len(seed)}")
        seed, limits = np.array(seed), robot.joint_limits
        outside = np.flatnonzero((seed < limits[:, 0]) | (seed > limits[:, 1]))
        if outside.size:
            i = int(outside[0])
            raise KinerrError(
                f"--seed-q: q{i + 1} = {seed[i]:g} is outside the joint's limits [{limits[i, 0]:g}, {limits[i, 1]:g}]"
            )
    t, position, rotation, _lines = read_targets(args.targets, units)
    result = compensate_targets(model, position, rotation, errors, robot.joint_limits, seed=seed, parameters=parameters)
    steps = result.steps
    warned = step_warnings(steps, max_step)
    has_rotation = rotation is not None
    pos, ori = result.position_error_mm, result.orientation_error_deg
    summary = compensation_summary(result.status, pos, ori, steps, warned, max_step, robot.joint_is_revolute())
    q_file = units.joints_from_interface(result.q_command, robot)
    nominal_rotvec = Rotation.from_matrix(result.nominal_rotation).as_rotvec(degrees=True).reshape(-1, 3)
    nominal_p = result.nominal_position / units.length_factor
    nominal_r = units.angles_from_interface(nominal_rotvec)
    n = robot.n
    qs = [f"q{i}" for i in range(1, n + 1)]
    header = (["t"] if t is not None else []) + (["x", "y", "z", "rx", "ry", "rz"] if args.as_nominal_targets else [])
    header += qs + ["status", "residual_mm"] + (["residual_deg"] if has_rotation else []) + ["max_step", "step_warning"]
    rows = []
    json_rows = []
    for k in range(len(position)):
        cells = [_cell(t[k])] if t is not None else []
        if args.as_nominal_targets:
            cells += [_cell(v) for v in nominal_p[k]] + [_cell(v) for v in nominal_r[k]]
        cells += [_cell(v) for v in q_file[k]]
        cells += [str(result.status[k]), f"{pos[k]:.3g}"] + ([f"{ori[k]:.3g}"] if has_rotation else [])
        cells += [f"{steps[k].max():.6g}", warned[k]]
        rows.append(cells)
        entry = {
            "row": k + 1,
            "target": {"position_mm": result.position[k].tolist()},
            "q_command": result.q_command[k].tolist(),
            "status": str(result.status[k]),
            "residual_mm": float(pos[k]),
            "iterations": int(result.iterations[k]),
            "max_step": float(steps[k].max()),
            "step_warning": warned[k],
        }
        if has_rotation:
            entry["target"]["rotation_vector_deg"] = Rotation.from_matrix(rotation[k]).as_rotvec(degrees=True).tolist()
            entry["residual_deg"] = float(ori[k])
        if args.as_nominal_targets:
            entry["nominal_target"] = {
                "position_mm": result.nominal_position[k].tolist(),
                "rotation_vector_deg": nominal_rotvec[k].tolist(),
            }
        json_rows.append(entry)
    if args.as_nominal_targets:
        what = "nominal targets for a controller's nominal inverse kinematics"
    else:
        what = "joint commands of the real robot"
    data = {
        "robot": robot.name,
        "output": "nominal_targets" if args.as_nominal_targets else "joint_commands",
        "orientation": has_rotation,
        "seed": result.seed.tolist(),
        "rows": json_rows,
        "summary": summary,
    }
    require_finite(data, "the compensation")
    if out is not None:
        write_atomically(out, _rows_csv(header, rows))
    title = f"{robot.title} ({robot.name})"
    if args.format == "json":
        print_json(data)
    else:
        print(_summary_table(title, what, summary))
        if out is None:
            print(_rows_csv(header, rows), end="")
    _note_steps(warned, steps, max_step)
    if out is not None:
        wrote(args, out, what + ", with each row's status")
    return _exit_status(result.status)
