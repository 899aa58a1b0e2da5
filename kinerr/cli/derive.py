"""``kinerr derive``: the symbolic results, compact or full, as text, LaTeX, Markdown or JSON."""

from __future__ import annotations

import sys

from kinerr.display import derivation, parse_quantities
from kinerr.errors import KinerrError
from kinerr.output import check_workspace_path, frame0_strings, save_workspace
from kinerr.symbolic import derive_model

from ._common import add_robot_argument, print_json, robot_from_args

FORMATS = ("text", "latex", "markdown", "json")


def register(sub) -> None:
    parser = sub.add_parser(
        "derive",
        help="symbolic model with the errors built in (compact σ-form)",
        description="Derive position, rotation, v, w, vd, wd and print them in the "
        "compact σ-form of the seed study (angles in rad inside the expressions).",
    )
    add_robot_argument(parser)
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default="text",
        help="text (Unicode, terminal), latex (complete document), markdown ($$ blocks) "
        "or json (full expressions in 'frame0', compact forms in 'compact')",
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
    parser.set_defaults(func=run)


def _frame(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise KinerrError(f"--frame: {text!r} is not a frame index (0, or 1..n+1)") from None


def run(args) -> int:
    if args.save is not None:
        check_workspace_path(args.save)  # before any work
    if args.latex_fragment and args.format != "latex":
        raise KinerrError("--latex-fragment needs --format latex")
    if args.full and args.format != "text":
        raise KinerrError("--full needs --format text (JSON always has the full expressions)")
    quantities = parse_quantities(args.quantity)
    frame = _frame(args.frame)
    robot = robot_from_args(args)
    model = derive_model(robot, gravity=args.gravity)
    result = derivation(model, frame, quantities)
    note = result.fallback_note()
    if note is not None:
        print(f"kinerr: note: {note}", file=sys.stderr)
    if args.save is not None:
        save_workspace(args.save, model)
    if args.format == "json":
        out = {
            "robot": robot.name,
            "frame0": frame0_strings(model),
            "frame": frame,
            "compact": result.compact_strings(),
        }
        if frame != 0:
            out["expressions"] = result.full_strings()
        print_json(out)
    elif args.format == "latex":
        print(result.to_latex(fragment=args.latex_fragment), end="")
    elif args.format == "markdown":
        print(result.to_markdown(), end="")
    else:
        print(result.to_text(full=args.full), end="")
    return 0
