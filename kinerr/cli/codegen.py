"""``kinerr codegen``: the full model as a Python, C or MATLAB function."""

from __future__ import annotations

import sys
from pathlib import Path

from kinerr.output import LANGUAGES, function_name, generate, generate_c_header, program, write_atomically
from kinerr.symbolic import derive_model

from ._common import add_robot_argument, robot_from_args


def register(sub) -> None:
    parser = sub.add_parser(
        "codegen",
        help="generate the full model as Python, C or MATLAB code",
        description="One function computing position, rotation, v, omega, v_dot and "
        "omega_dot in frame {0} from q, qd, qdd, params and errors (rad, mm), with the "
        "common subexpressions of all outputs shared. For C, -o FILE.c also writes "
        "FILE.h beside it; for MATLAB the function is named after FILE.",
    )
    add_robot_argument(parser)
    parser.add_argument("--lang", choices=LANGUAGES, required=True)
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of printing")
    parser.add_argument("--gravity", action="store_true", help="seed vd_0 = [0, 0, g] (adds the argument g)")
    parser.set_defaults(func=run)


def run(args) -> int:
    model = derive_model(robot_from_args(args), gravity=args.gravity)
    if args.lang != "c":
        # MATLAB finds a function by its file's name: name it after the file
        name = Path(args.output).stem if args.output and args.lang == "matlab" else None
        text = generate(model, args.lang, name=name)
        if args.output:
            write_atomically(args.output, text)
        else:
            sys.stdout.write(text)
        return 0
    header = generate_c_header(program(model))
    if not args.output:
        name = function_name(model)
        sys.stdout.write(f"/* ---- {name}.h ---- */\n{header}\n/* ---- {name}.c ---- */\n")
        sys.stdout.write(generate(model, "c"))
        return 0
    source_path = Path(args.output)
    header_path = source_path.with_suffix(".h")
    source = generate(model, "c", header_name=header_path.name)
    write_atomically(header_path, header)
    try:
        write_atomically(source_path, source)
    except BaseException:
        header_path.unlink(missing_ok=True)
        raise
    return 0
