"""``kinerr dynamics``: joint torques nominal, real and delta at one configuration."""

from __future__ import annotations

import sys

from kinerr.limits import require_finite
from kinerr.numeric import analyze_dynamics
from kinerr.output import check_dynamics_path, dynamics_dict, dynamics_json, dynamics_text, save_dynamics
from kinerr.robot import exact_number
from kinerr.symbolic import derive_dynamics
from kinerr.units import MM_PER_M, STANDARD_GRAVITY

from ._analysis_args import add_configuration_arguments
from ._common import add_quiet_argument, add_robot_argument, robot_from_args, wrote
from ._dynamics_args import (
    inputs_with_gravity_in_si,
    payload_from_text,
    require_inertial_data,
    with_payload,
    wrench_from_text,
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
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    if args.save is not None:
        check_dynamics_path(args.save)  # before any work
    payload = payload_from_text(args.payload)
    wrench = wrench_from_text(args.wrench)
    robot = robot_from_args(args)
    require_inertial_data(robot, args.robot)
    robot = with_payload(robot, payload)
    inputs = inputs_with_gravity_in_si(robot, args, args.g_si)  # --g is this command's own, in m/s^2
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
    if args.save is not None:
        wrote(args, args.save, "the torques")
    return 0
