"""``kinerr codegen``: the full model, or with ``--dynamics`` the joint torques,
as a Python, C or MATLAB function."""

from __future__ import annotations

import sys
from pathlib import Path

from kinerr.errors import KinerrError
from kinerr.output import (
    LANGUAGES,
    check_destination,
    check_destinations,
    dynamics_program,
    function_name,
    generate,
    generate_c_header,
    generate_dynamics_c_header,
    kinematic_program,
    render_dynamics,
    write_atomically,
    write_files_atomically,
)
from kinerr.symbolic import derive_dynamics, derive_model

from ._common import add_quiet_argument, add_robot_argument, robot_from_args, wrote
from ._dynamics_args import require_inertial_data


def register(sub) -> None:
    parser = sub.add_parser(
        "codegen",
        help="generate the full model as Python, C or MATLAB code",
        description="One function computing position, rotation, v, omega, v_dot and "
        "omega_dot in frame {0} from q, qd, qdd, params and errors, with the "
        "common subexpressions of all outputs shared. For C, -o FILE.c also writes "
        "FILE.h beside it; for MATLAB the function is named after FILE. With --dynamics: "
        "the joint torques instead, tau_nominal, tau_real and tau_delta = nominal - real "
        "(N m, N for prismatic joints), g in m/s^2 (default 9.80665, along -z of {0}). "
        "Both take the interface's units: deg, deg/s, deg/s^2 for revolute joints and "
        "angles (omega in deg/s), mm for lengths; --radians for rad instead. The "
        "generated code's documentation says its units.",
    )
    add_robot_argument(parser)
    parser.add_argument("--lang", choices=LANGUAGES, required=True)
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of printing")
    add_quiet_argument(parser)
    parser.add_argument(
        "--radians",
        action="store_true",
        help="angles (joints, angle parameters and errors, omega) in rad, rad/s, rad/s^2 instead of deg",
    )
    parser.add_argument("--gravity", action="store_true", help="seed vd_0 = [0, 0, g] (adds the argument g)")
    parser.add_argument(
        "--dynamics",
        action="store_true",
        help="generate the joint torques (Newton-Euler, nominal and real; needs inertial data; always with gravity)",
    )
    parser.set_defaults(func=run)


def _c_paths(output: str) -> tuple[Path, Path]:
    """The source and header files of ``-o FILE`` for C, checked before any work:
    the header is FILE with the suffix ``.h``, so FILE itself must not be one."""
    source_path = Path(check_destination(output))
    header_path = source_path.with_suffix(".h")
    if source_path.suffix.lower() == ".h":
        raise KinerrError(
            f"-o {output!r}: that is the header's name; give the C source file (FILE.c), "
            f"the header FILE.h is written beside it"
        )
    check_destinations([source_path, header_path])  # both, and not the same file
    return source_path, header_path


def run(args) -> int:
    if args.output is not None:
        # before any work: where the files go
        if args.lang == "c":
            source_path, header_path = _c_paths(args.output)
        else:
            check_destination(args.output)
    if args.dynamics:
        return _dynamics(args, source_path if args.output and args.lang == "c" else None)
    model = derive_model(robot_from_args(args), gravity=args.gravity)
    angles = "rad" if args.radians else "deg"
    if args.lang != "c":
        # MATLAB finds a function by its file's name: name it after the file
        name = Path(args.output).stem if args.output and args.lang == "matlab" else None
        text = generate(model, args.lang, name=name, angles=angles)
        if args.output is not None:
            write_atomically(args.output, text)
            wrote(args, args.output, f"{args.lang} code of the model")
        else:
            sys.stdout.write(text)
        return 0
    header = generate_c_header(kinematic_program(model, angles=angles))
    if args.output is None:
        name = function_name(model)
        source = generate(model, "c", angles=angles)
        sys.stdout.write(f"/* ---- {name}.h ---- */\n{header}\n/* ---- {name}.c ---- */\n{source}")
        return 0
    source = generate(model, "c", header_name=header_path.name, angles=angles)
    write_files_atomically({header_path: header, source_path: source})  # both or neither
    wrote(args, source_path, "C source of the model")
    wrote(args, header_path, "its header")
    return 0


def _dynamics(args, source_path: Path | None) -> int:
    """``--dynamics``: everything generated before anything is written or printed."""
    robot = robot_from_args(args)
    require_inertial_data(robot, args.robot)
    name = Path(args.output).stem if args.output and args.lang == "matlab" else None
    prog = dynamics_program(derive_dynamics(robot), name=name, angles="rad" if args.radians else "deg")
    if args.lang != "c":
        text = render_dynamics(prog, args.lang)
        if args.output is not None:
            write_atomically(args.output, text)
            wrote(args, args.output, f"{args.lang} code of the torques")
        else:
            sys.stdout.write(text)
        return 0
    header = generate_dynamics_c_header(prog)
    if source_path is None:
        source = render_dynamics(prog, "c")
        sys.stdout.write(f"/* ---- {prog.name}.h ---- */\n{header}\n/* ---- {prog.name}.c ---- */\n{source}")
        return 0
    header_path = source_path.with_suffix(".h")
    source = render_dynamics(prog, "c", header_name=header_path.name)
    write_files_atomically({header_path: header, source_path: source})  # both or neither
    wrote(args, source_path, "C source of the torques")
    wrote(args, header_path, "its header")
    return 0
