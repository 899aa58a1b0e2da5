"""``kinerr dynamics``: joint torques nominal, real and delta at one configuration."""

from __future__ import annotations

import sys
from dataclasses import replace

import symengine as se

from kinerr.errors import KinerrError
from kinerr.limits import check_positive, require_finite
from kinerr.numeric import MM_PER_M, STANDARD_GRAVITY, analyze_dynamics
from kinerr.output import check_dynamics_path, dynamics_dict, dynamics_json, dynamics_text, save_dynamics
from kinerr.robot import Inertial, exact_number
from kinerr.symbolic import derive_dynamics

from ._analysis_args import add_configuration_arguments, inputs_from_args
from ._common import add_robot_argument, number, robot_from_args, vector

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
        "Defaults: the robot's example, no tool wrench.",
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
    parser.add_argument(
        "--wrench",
        metavar="FX,FY,FZ,MX,MY,MZ",
        help="the wrench the tool exerts on its surroundings, in the tool frame {n+1}: force N, "
        "moment N m about the origin of {n+1} (default 0)",
    )
    parser.add_argument("--terms", action="store_true", help="split tau into inertial, Coriolis, gravity, friction")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument("--save", metavar="FILE", help="also save the result to FILE (.json or .mat; see kinerr show)")
    parser.set_defaults(func=run)


def _payload(text: str | None) -> tuple | None:
    values = vector(text, "--payload")
    if values is None:
        return None
    if len(values) != 4:
        raise KinerrError(f"--payload: expected MASS,CX,CY,CZ (4 values), got {len(values)}")
    check_positive(values[0], "--payload mass (kg)")
    return tuple(values)


def _wrench(text: str | None) -> tuple | None:
    values = vector(text, "--wrench")
    if values is None:
        return None
    if len(values) != 6:
        raise KinerrError(f"--wrench: expected FX,FY,FZ,MX,MY,MZ (6 values: N, N m), got {len(values)}")
    return tuple(values)


def run(args) -> int:
    if args.save is not None:
        check_dynamics_path(args.save)  # before any work
    payload = _payload(args.payload)
    wrench = _wrench(args.wrench)
    robot = robot_from_args(args)
    if not robot.has_inertial_data:
        raise KinerrError(NO_INERTIAL_DATA.format(robot=args.robot))
    if payload is not None:
        mass, *com = (exact_number(v) for v in payload)
        robot = replace(robot, payload=Inertial(mass=mass, com=tuple(com), inertia=(se.Integer(0),) * 6))
    args.g = None  # --g is this command's own, in m/s^2
    inputs = inputs_from_args(robot, args)
    if args.g_si is not None:
        inputs = replace(inputs, g=number(args.g_si, "--g") * MM_PER_M)
    exact = [exact_number(v) for v in wrench or (0,) * 6]  # N, N m in {n+1}
    model = derive_dynamics(robot, tool_force=exact[:3], tool_moment=exact[3:])
    result = analyze_dynamics(model, inputs, terms=args.terms, payload=payload)
    data = dynamics_dict(result, robot, wrench)
    require_finite(data, "the torques")  # before anything is printed or saved
    if args.save is not None:
        save_dynamics(args.save, data)
    if args.format == "json":
        sys.stdout.write(dynamics_json(data))
    else:
        print(dynamics_text(data, f"{robot.title} ({robot.name})"))
    return 0
