"""``kinerr export-urdf``: a robot's nominal or real chain as URDF."""

from __future__ import annotations

import warnings
from pathlib import Path

from kinerr.errors import KinerrError, KinerrNote
from kinerr.numeric import example_inputs, with_overrides
from kinerr.output import check_destination, urdf_from_robot, write_atomically
from kinerr.output.urdf import urdf_extension_notes

from ._common import add_quiet_argument, add_robot_argument, assignments, robot_from_args, vector, wrote


def register(sub) -> None:
    parser = sub.add_parser(
        "export-urdf",
        help="write the nominal or real chain as URDF",
        description="Write the robot's chain as URDF (metres, radians). With --real, "
        "every error (the example's, or as given) is applied and the joint errors dq "
        "are folded into the joint origins. Each link with mass data gets its <inertial> "
        "(the payload the tool link's).",
    )
    add_robot_argument(parser)
    parser.add_argument("--real", action="store_true", help="apply the errors (default: nominal)")
    parser.add_argument("--dq", help="joint errors for --real, comma-separated (deg or mm)")
    parser.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="set a parameter or an error (mm or deg); repeatable"
    )
    parser.add_argument("-o", "--output", metavar="FILE.urdf", required=True, help="the URDF file to write")
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    check_destination(args.output)  # before any work
    if Path(args.output).suffix.lower() not in (".urdf", ".xml"):  # not a data file of the user's, overwritten
        raise KinerrError(f"-o: {args.output!r}: give the path of a .urdf (or .xml) file")
    robot = robot_from_args(args)
    inputs = with_overrides(
        robot, example_inputs(robot), dq=vector(args.dq, "--dq"), values=assignments(args.param, "--param")
    )
    text = urdf_from_robot(robot, inputs, real=args.real)  # refuses values that are not finite
    write_atomically(args.output, text)
    kept = urdf_extension_notes(robot, inputs)
    if kept:  # a dynamics library reading the file without the extension gives other torques
        warnings.warn(
            "URDF cannot hold " + "; and ".join(kept) + ": written in the file's <kinerr> element, which kinerr "
            "import-urdf reads back (other URDF readers ignore it)",
            KinerrNote,
            stacklevel=1,
        )
    wrote(args, args.output, f"{'real' if args.real else 'nominal'} chain, {robot.n} joints")
    return 0
