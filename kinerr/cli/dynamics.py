"""``kinerr dynamics``: joint torques nominal, real and delta at one configuration."""

from __future__ import annotations

from dataclasses import replace

import symengine as se

from kinerr.errors import KinerrError
from kinerr.limits import check_positive, require_finite
from kinerr.numeric import MM_PER_M, STANDARD_GRAVITY, analyze_dynamics
from kinerr.output import dynamics_table
from kinerr.robot import Inertial, exact_number
from kinerr.symbolic import derive_dynamics

from ._analysis_args import add_configuration_arguments, inputs_from_args
from ._common import add_robot_argument, number, print_json, robot_from_args, vector

NO_INERTIAL_DATA = (
    "{robot} has no inertial data (add [joints.inertial] tables with mass, com and inertia, "
    "or [dh.inertial] / [modified_dh.inertial] after DH rows; see kinerr.robot.inertial)"
)


def register(sub) -> None:
    parser = sub.add_parser(
        "dynamics",
        help="joint torques (Newton-Euler) nominal, real and delta",
        description="Joint torques of the nominal robot (errors 0) and the real one, by Newton-Euler "
        "with gravity, rotor inertia and friction; delta = nominal - real, N m (N for prismatic joints). "
        "Defaults: the robot's example.",
    )
    add_robot_argument(parser)
    add_configuration_arguments(parser, gravity=False)
    parser.add_argument(
        "--g",
        dest="g_si",
        default=None,
        help=f"gravity along -z of {{0}}, m/s^2 (default {STANDARD_GRAVITY / MM_PER_M:g}; 0 for none)",
    )
    parser.add_argument(
        "--payload",
        metavar="MASS,CX,CY,CZ",
        help="a point mass (kg) at (CX, CY, CZ) mm in the tool frame {n+1}, instead of the file's [payload]",
    )
    parser.add_argument("--terms", action="store_true", help="split tau into inertial, Coriolis, gravity, friction")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.set_defaults(func=run)


def _payload(text: str | None) -> tuple | None:
    values = vector(text, "--payload")
    if values is None:
        return None
    if len(values) != 4:
        raise KinerrError(f"--payload: expected MASS,CX,CY,CZ (4 values), got {len(values)}")
    check_positive(values[0], "--payload mass (kg)")
    return tuple(values)


def run(args) -> int:
    robot = robot_from_args(args)
    if not robot.has_inertial_data:
        raise KinerrError(NO_INERTIAL_DATA.format(robot=args.robot))
    payload = _payload(args.payload)
    if payload is not None:
        mass, *com = (exact_number(v) for v in payload)
        robot = replace(robot, payload=Inertial(mass=mass, com=tuple(com), inertia=(se.Integer(0),) * 6))
    args.g = None  # --g is this command's own, in m/s^2
    inputs = inputs_from_args(robot, args)
    if args.g_si is not None:
        inputs = replace(inputs, g=number(args.g_si, "--g") * MM_PER_M)
    result = analyze_dynamics(derive_dynamics(robot), inputs, terms=args.terms, payload=payload)
    require_finite(result.to_dict(), "the torques")  # before anything is printed
    if args.format == "json":
        print_json(result.to_dict())
    else:
        print(dynamics_table(result, robot))
    return 0
