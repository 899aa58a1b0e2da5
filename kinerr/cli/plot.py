"""``kinerr plot``: a picture of the robot (PNG, SVG or interactive HTML)."""

from __future__ import annotations

from pathlib import Path

from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.numeric.frames import chain_frames, check_exaggeration
from kinerr.output import check_destination, write_atomically
from kinerr.output.files import safe_file_name
from kinerr.symbolic import derive_model

from ._analysis_args import add_configuration_arguments, inputs_from_args
from ._common import add_quiet_argument, add_robot_argument, number, print_json, robot_from_args, wrote

#: The file types ``-o`` may name, by suffix.
SUFFIXES = (".png", ".svg", ".html")


def register(sub) -> None:
    parser = sub.add_parser(
        "plot",
        help="a picture of the robot: its frames, links and joint axes (PNG, SVG, HTML)",
        description="Draw the chain as a 3D stick figure at a configuration (default: the robot's "
        "example): the origins of the frames {0}..{n+1} (mm, in {0}) joined by links, the joint axes "
        "as arrows, each frame's x, y, z (red, green, blue) and its label. With --real, the real "
        "chain (the robot's errors) overlaid, its deviations from the nominal one times K. "
        "-o FILE.png or FILE.svg (matplotlib) or FILE.html (Plotly, interactive, viewable offline).",
    )
    add_robot_argument(parser)
    parser.add_argument("--q", help="joint coordinates, comma-separated (deg or mm)")
    add_configuration_arguments(parser, joint_values=False, gravity=False)
    parser.add_argument("--real", action="store_true", help="overlay the real chain (the robot's errors)")
    parser.add_argument(
        "--exaggerate",
        metavar="K",
        default=None,
        help="draw the real chain's deviations times K (implies --real; default: a round K that makes the "
        "largest deviation about 5%% of the robot's size)",
    )
    parser.add_argument(
        "-o", "--out", default=None, help="the file to write, .png, .svg or .html (default ROBOT.png, ROBOT its name)"
    )
    parser.add_argument(
        "--format",
        choices=("table", "json"),
        default="table",
        help="what to print once the file is written: one line, or the frames drawn as JSON",
    )
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    exaggeration = None
    if args.exaggerate is not None:
        exaggeration = check_exaggeration(number(args.exaggerate, "--exaggerate", bounded=False), "--exaggerate")
    real = args.real or exaggeration is not None
    robot = robot_from_args(args)
    # the default is a plain name in the working folder, whatever the robot file calls the robot
    out = Path(args.out if args.out is not None else safe_file_name(robot.name, ".png"))
    check_destination(out)  # before any work
    if out.suffix.lower() not in SUFFIXES:
        raise KinerrError(f"-o: {str(out)!r} is not a .png, .svg or .html file")
    inputs = inputs_from_args(robot, args)
    from kinerr.output import robot_figure as drawing  # matplotlib and Plotly, imported only to draw

    frames = chain_frames(derive_model(robot), inputs, exaggeration)
    require_finite(frames.to_dict(), "the frames")  # before anything is drawn or written
    unit = "deg" if all(robot.joint_is_revolute()) else "deg or mm"
    q = ", ".join(f"{v:g}" for v in inputs.q)
    picture = drawing.robot_figure(frames, f"{robot.title} ({robot.name}) at q = {q} ({unit})", real=real)
    writer = {".png": drawing.figure_png, ".svg": drawing.figure_svg, ".html": drawing.figure_html}
    write_atomically(out, writer[out.suffix.lower()](picture))
    if args.format == "json":
        print_json({"file": str(out), "real": real, **frames.to_dict()})
    else:
        wrote(args, out, picture.caption if real else "the nominal chain")
    return 0
