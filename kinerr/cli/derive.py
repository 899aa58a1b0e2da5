"""``kinerr derive``: the symbolic results, closed (compact or full) or recursive,
as text, LaTeX, Markdown or JSON; the kinematic model or, with ``--dynamics``,
the joint torques."""

from __future__ import annotations

import sys

from kinerr.display import (
    derivation,
    parse_quantities,
    printed_size_note,
    recursive_dynamics,
    recursive_form,
    require_printable,
    torque_derivation,
)
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.output import check_workspace_path, frame0_strings, save_workspace
from kinerr.robot import exact_number
from kinerr.symbolic import derive_dynamics, derive_model
from kinerr.units import MM_PER_M

from ._common import add_quiet_argument, add_robot_argument, number, print_json, robot_from_args, wrote
from ._dynamics_args import require_inertial_data

FORMATS = ("text", "latex", "markdown", "json")
FORMS = ("closed", "recursive")


def register(sub) -> None:
    parser = sub.add_parser(
        "derive",
        help="symbolic model with the errors built in (compact σ-form, or the recursion)",
        description="Derive position, rotation, v, w, vd, wd (or, with --dynamics, the joint torques) and "
        "print them in the compact σ-form of the seed study or as the recursion itself, link by link "
        "(angles in rad inside the expressions).",
    )
    add_robot_argument(parser)
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default="text",
        help="text (Unicode, terminal), latex (complete document), markdown ($$ blocks) "
        "or json (closed: full expressions in 'frame0', compact forms in 'compact'; "
        "recursive: the assignments and operation counts in 'recursive')",
    )
    parser.add_argument(
        "--form",
        choices=FORMS,
        default=None,
        help="closed: the compact σ-form (default for the kinematic model); recursive: the recursion, "
        "link by link, with named intermediate variables and its operation counts (default with --dynamics)",
    )
    parser.add_argument(
        "--dynamics",
        action="store_true",
        help="the joint torques tau (Newton-Euler with gravity; needs inertial data), N m (N prismatic)",
    )
    parser.add_argument(
        "--g",
        dest="g_si",
        default=None,
        help="with --dynamics: gravity along -z of {0}, m/s^2, put in for the symbol g (default: the symbol)",
    )
    parser.add_argument(
        "--latex-fragment",
        action="store_true",
        help="with --format latex: only the equations, to paste into a paper (amsmath)",
    )
    parser.add_argument(
        "--frame",
        default="0",
        metavar="0|i",
        help="0: the tool in the base frame {0} (default); i = 1..n+1: frame {i}'s own "
        "w, v, wd, vd in {i} and its location in {0}",
    )
    parser.add_argument(
        "--quantity",
        metavar="LIST",
        default=None,
        help="comma-separated: v, omega, v_dot, omega_dot, position, rotation (default: all)",
    )
    parser.add_argument("--full", action="store_true", help="with --format text: the full expressions")
    parser.add_argument("--gravity", action="store_true", help="seed vd_0 = [0, 0, g] (Newton-Euler)")
    parser.add_argument("--save", metavar="FILE", help="also save the workspace (FILE.json or FILE.mat)")
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def _frame(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise KinerrError(f"--frame: {text!r} is not a frame index (0, or 1..n+1)") from None


def _check_options(args) -> None:
    if args.latex_fragment and args.format != "latex":
        raise KinerrError("--latex-fragment needs --format latex")
    if args.full and args.format != "text":
        raise KinerrError("--full needs --format text (JSON always has the full expressions)")
    if args.g_si is not None and not args.dynamics:
        raise KinerrError("--g needs --dynamics (for the kinematic model, --gravity seeds vd_0 = [0, 0, g])")
    if args.dynamics:
        for given, option in ((args.save, "--save"), (args.quantity, "--quantity"), (args.frame != "0", "--frame")):
            if given:
                raise KinerrError(f"{option} does not apply to --dynamics (the joint torques)")
        if args.full:
            raise KinerrError("--full does not apply to --dynamics (the closed torques are printed compact)")
    if args.full and args.form == "recursive":
        raise KinerrError("--full needs the closed form (--form closed)")


def run(args) -> int:
    _check_options(args)
    if args.save is not None:
        check_workspace_path(args.save)  # before any work
    if args.dynamics:
        return _run_dynamics(args)
    quantities = parse_quantities(args.quantity)
    frame = _frame(args.frame)
    robot = robot_from_args(args)
    model = derive_model(robot, gravity=args.gravity)
    if args.save is not None:
        require_printable(model.flat_outputs(), f"the closed expressions of {robot.name}")  # before any output
    if args.form == "recursive":
        form = recursive_form(model, frame, quantities)
        if args.save is not None:
            save_workspace(args.save, model)
            wrote(args, args.save, "workspace: the model", stream=sys.stderr)  # stdout: the equations
        _print_recursive(args, robot.name, form, frame)
        return 0
    result = derivation(model, frame, quantities)
    notes = [result.fallback_note()]
    if args.full:
        notes.append(result.full_note())
    out = None
    if args.format == "json":
        out = {"robot": robot.name}
        if printed_size_note(model.flat_outputs()) is None:
            out["frame0"] = frame0_strings(model)
        else:
            notes.append(
                "the full expressions in {0} are too large to write out whole; "
                "JSON 'frame0' is null and 'frame0_recursive' holds them as the recursion"
            )
            out["frame0"] = None
            out["frame0_recursive"] = recursive_form(model).to_dict()
        out["frame"] = frame
        out["compact"] = result.compact_strings()
        if frame != 0:
            if result.full_note() is None:
                out["expressions"] = result.full_strings()
            else:
                notes.append(
                    f"frame {frame}: the full expressions are too large to write out; JSON 'expressions' is null"
                )
                out["expressions"] = None
    for note in notes:
        if note is not None:
            print(f"kinerr: note: {note}", file=sys.stderr)
    if args.save is not None:
        save_workspace(args.save, model)
        wrote(args, args.save, "workspace: the model", stream=sys.stderr)  # stdout: the equations
    if out is not None:
        print_json(out)
    elif args.format == "latex":
        print(result.to_latex(fragment=args.latex_fragment), end="")
    elif args.format == "markdown":
        print(result.to_markdown(), end="")
    else:
        print(result.to_text(full=args.full), end="")
    return 0


def _run_dynamics(args) -> int:
    robot = robot_from_args(args)
    require_inertial_data(robot, args.robot)
    g = None if args.g_si is None else exact_number(number(args.g_si, "--g")) * MM_PER_M  # mm/s^2
    model = derive_dynamics(robot)
    if args.form == "closed":
        result = torque_derivation(model, g=g)
        note = result.fallback_note()
        if note is not None:
            print(f"kinerr: note: {note}", file=sys.stderr)
        if args.format == "json":
            print_json({"robot": robot.name, "form": "closed", "compact": result.compact_strings()})
        elif args.format == "latex":
            print(result.to_latex(fragment=args.latex_fragment), end="")
        elif args.format == "markdown":
            print(result.to_markdown(), end="")
        else:
            print(result.to_text(), end="")
        return 0
    _print_recursive(args, robot.name, recursive_dynamics(model, g=g), 0)
    return 0


def _print_recursive(args, robot_name: str, form, frame: int) -> None:
    if args.format == "json":
        out = {"robot": robot_name, "form": "recursive", "frame": frame, "recursive": form.to_dict()}
        require_finite(out, "the recursive form")
        print_json(out)
    elif args.format == "latex":
        print(form.to_latex(fragment=args.latex_fragment), end="")
    elif args.format == "markdown":
        print(form.to_markdown(), end="")
    else:
        print(form.to_text(), end="")
