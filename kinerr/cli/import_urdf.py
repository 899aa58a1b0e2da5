"""``kinerr import-urdf``: a URDF serial chain as a kinerr robot file."""

from __future__ import annotations

import sys

from kinerr.output import check_destination, write_atomically
from kinerr.robot import robot_from_toml_text
from kinerr.robot.urdf import import_urdf

from ._common import add_quiet_argument, wrote


def register(sub) -> None:
    parser = sub.add_parser(
        "import-urdf",
        help="read the serial chain of a URDF into a robot file",
        description="Read the chain from link --base to link --tip of a URDF "
        "(revolute, continuous, prismatic joints; fixed joints folded into the next "
        "origin), metres to mm, every origin coordinate a parameter with an error. "
        "Each link's <inertial> becomes its [joints.inertial] in kinerr's frame {i}; links "
        "joined by fixed joints are merged into their parent's body, links behind moving "
        "joints outside the chain are folded in at joint value 0 (a note says which).",
    )
    parser.add_argument("urdf", metavar="FILE.urdf", help="the URDF file")
    parser.add_argument("--base", metavar="LINK", help="first link of the chain (default: the root link)")
    parser.add_argument(
        "--tip", metavar="LINK", help="last link of the chain (default: follow the chain while it does not branch)"
    )
    parser.add_argument("-o", "--output", metavar="robot.toml", help="write the file here (default: stdout)")
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    if args.output is not None:
        check_destination(args.output)  # before any work
    text, notes = import_urdf(args.urdf, args.base, args.tip)
    robot_from_toml_text(text, f"{args.urdf} (imported)")  # it must read back
    for note in notes:
        print(f"kinerr: note: {note}", file=sys.stderr)
    if args.output is not None:
        write_atomically(args.output, text)
        wrote(args, args.output, "robot file")
    else:
        sys.stdout.write(text)
    return 0
