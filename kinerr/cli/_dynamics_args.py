"""Options shared by the commands that give joint torques: the inertial data
check, ``--payload``, ``--wrench``, and ``--g`` read in m/s^2."""

from __future__ import annotations

from dataclasses import replace

import symengine as se

from kinerr.errors import KinerrError
from kinerr.limits import check_positive
from kinerr.numeric import Inputs
from kinerr.robot import Inertial, Robot, exact_number
from kinerr.robot.inertial import missing_data_message
from kinerr.units import MM_PER_M, STANDARD_GRAVITY

from ._analysis_args import inputs_from_args
from ._common import number, vector

NO_INERTIAL_DATA = (
    "{robot} has no inertial data (add [joints.inertial] tables with mass, com and inertia, "
    "or [dh.inertial] / [modified_dh.inertial] after DH rows; see kinerr.robot.inertial)"
)


def require_inertial_data(robot: Robot, name: str) -> None:
    """One line naming the robot as the user gave it, when it has no mass properties,
    or the first link whose mass properties its file marks missing."""
    message = missing_data_message(robot, name)
    if message is not None:
        raise KinerrError(message)
    if not robot.has_inertial_data:
        raise KinerrError(NO_INERTIAL_DATA.format(robot=name))


def payload_from_text(text: str | None) -> tuple | None:
    """``--payload MASS,CX,CY,CZ``: kg, and mm in the tool frame ``{n+1}``; None if not given."""
    values = vector(text, "--payload")
    if values is None:
        return None
    if len(values) != 4:
        raise KinerrError(f"--payload: expected MASS,CX,CY,CZ (4 values), got {len(values)}")
    check_positive(values[0], "--payload mass (kg)")
    return tuple(values)


def wrench_from_text(text: str | None) -> tuple | None:
    """``--wrench FX,FY,FZ,MX,MY,MZ``: N and N m in ``{n+1}``; None if not given."""
    values = vector(text, "--wrench")
    if values is None:
        return None
    if len(values) != 6:
        raise KinerrError(f"--wrench: expected FX,FY,FZ,MX,MY,MZ (6 values: N, N m), got {len(values)}")
    return tuple(values)


def with_payload(robot: Robot, payload: tuple | None) -> Robot:
    """``robot`` carrying a point mass ``payload = (mass, cx, cy, cz)`` (kg, mm in
    ``{n+1}``) instead of its file's ``[payload]``; unchanged for None."""
    if payload is None:
        return robot
    mass, *com = (exact_number(v) for v in payload)
    return replace(robot, payload=Inertial(mass=mass, com=tuple(com), inertia=(se.Integer(0),) * 6))


def add_gravity_and_payload_arguments(parser, what: str) -> None:
    """``--gravity``, ``--g`` (mm/s^2, or m/s^2 with ``--dynamics``), ``--dynamics``
    and ``--payload``, for a command that gives ``what`` of the end effector or,
    with ``--dynamics``, of the joint torques."""
    parser.add_argument("--gravity", action="store_true", help="seed vd_0 = [0, 0, g] (Newton-Euler)")
    parser.add_argument(
        "--g",
        default=None,
        help=f"gravity: mm/s^2 with --gravity (default {STANDARD_GRAVITY:g}); with --dynamics in m/s^2 "
        f"along -z of {{0}}, as kinerr dynamics (default {STANDARD_GRAVITY / MM_PER_M:g}; 0 for none)",
    )
    parser.add_argument(
        "--dynamics",
        action="store_true",
        help=f"{what} of the joint torques (Newton-Euler, N m or N) instead of the end effector's deltas",
    )
    parser.add_argument(
        "--payload",
        metavar="MASS,CX,CY,CZ",
        help="with --dynamics: a point mass (kg) at (CX, CY, CZ) mm in the tool frame {n+1}, "
        "instead of the file's [payload]",
    )


def inputs_with_gravity_in_si(robot: Robot, args, g_si: str | None) -> Inputs:
    """The inputs of the options, gravity from ``g_si`` (m/s^2; None: the default)."""
    args.g = None
    inputs = inputs_from_args(robot, args)
    if g_si is not None:
        inputs = replace(inputs, g=number(g_si, "--g") * MM_PER_M)
    return inputs


def dynamics_inputs(args, robot: Robot) -> tuple[Robot, Inputs, tuple | None]:
    """For a command with :func:`add_gravity_and_payload_arguments`: the robot
    (with the ``--payload``), the inputs and the payload tuple or None. With
    ``--dynamics``, ``--g`` is read in m/s^2, and a robot without inertial data or
    ``--gravity`` (the torques always include gravity) is refused; without it,
    ``--payload`` is."""
    if not args.dynamics:
        if args.payload is not None:
            raise KinerrError("--payload: only with --dynamics (the joint torques)")
        return robot, inputs_from_args(robot, args), None
    require_inertial_data(robot, args.robot)
    if args.gravity:
        raise KinerrError("--gravity: the joint torques always include gravity; give --g in m/s^2 (0 for none)")
    payload = payload_from_text(args.payload)
    robot = with_payload(robot, payload)
    return robot, inputs_with_gravity_in_si(robot, args, args.g), payload
