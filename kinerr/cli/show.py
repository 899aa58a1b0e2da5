"""``kinerr show``: print a saved workspace (.json or .mat)."""

from __future__ import annotations

from kinerr.output import analysis_from_dict, analysis_table, load_workspace
from kinerr.symbolic import QUANTITIES


def register(sub) -> None:
    parser = sub.add_parser(
        "show",
        help="print a saved workspace (.json or .mat)",
        description="Print what `--save` wrote: the robot, the numbers (nominal, "
        "real, delta) if an analysis was saved, and the symbolic results.",
    )
    parser.add_argument("file", help="a workspace written by --save (.json or .mat)")
    parser.add_argument("--equations", action="store_true", help="print every symbolic expression in full")
    parser.set_defaults(func=run)


def run(args) -> int:
    ws = load_workspace(args.file)
    print(
        f"kinerr workspace {args.file}: robot {ws.robot} ({ws.robot_source})"
        + (", vd_0 = [0, 0, g]" if ws.gravity else "")
    )
    if ws.analysis:
        print()
        print(analysis_table(analysis_from_dict({**ws.analysis, "gravity": ws.gravity}), ws.robot))
    print()
    print("symbolic results in frame {0} (angles in rad inside the expressions):")
    for name in QUANTITIES:
        matrix = ws.frame0[name]
        size = sum(len(str(e)) for e in matrix)
        print(f"  {name}: {matrix.rows}x{matrix.cols}, {size} characters")
        if args.equations:
            for index, expr in enumerate(matrix):
                print(f"    {name}[{index}] = {expr}")
    return 0
