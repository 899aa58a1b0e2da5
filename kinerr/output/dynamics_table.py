"""The text table of ``kinerr dynamics``: joint torques nominal, real and delta.

One layout for the command and for ``kinerr show`` of a saved result: both
print :func:`dynamics_text` of the result's JSON object
(:func:`kinerr.output.dynamics_workspace.dynamics_dict`, or the checked
content of a saved file).
"""

from __future__ import annotations

from kinerr.numeric import TORQUE_TERMS, DynamicsAnalysis
from kinerr.robot import Robot

from .dynamics_workspace import dynamics_dict
from .tables import _cell, _vector_text

_LABELS = {
    "tau": "tau",
    "inertial": "  inertial M(q) qdd",
    "coriolis": "  Coriolis, centrifugal",
    "gravity": "  gravity",
    "friction": "  friction",
}


def _payload_line(inputs: dict, tool: str) -> str:
    if "payload" not in inputs:
        return "  payload: none"
    mass, *com = inputs["payload"]
    line = f"  payload: {mass:g} kg at {_vector_text(com)} mm in {tool}"
    inertia = inputs.get("payload_inertia", [0.0] * 6)
    if any(inertia):
        line += f", inertia {_vector_text(inertia)} kg m^2 (ixx, iyy, izz, ixy, ixz, iyz) about its centre of mass"
    return line


def _wrench_line(inputs: dict, tool: str) -> str:
    wrench = inputs.get("wrench", [0.0] * 6)
    if not any(wrench):
        return "  tool wrench: none"
    return (
        f"  tool wrench on its surroundings, in {tool}: force {_vector_text(wrench[:3])} N, "
        f"moment {_vector_text(wrench[3:])} N m about the origin of {tool}"
    )


def dynamics_text(data: dict, label: str) -> str:
    """The table of a result's JSON object (``inputs.g`` in m/s^2): per joint
    ``tau`` (and its parts, when the result has them), N m or N (``units.tau_joints``)."""
    inputs = data["inputs"]
    units = data["units"]["tau_joints"]
    tool = f"{{{len(units) + 1}}}"
    errors = inputs["errors"].items()
    lines = [
        f"{label}: joint torques, gravity {inputs['g']:g} m/s^2 along -z of {{0}}",
        f"  q   = {_vector_text(inputs['q'])}  (deg | mm)",
        f"  qd  = {_vector_text(inputs['qd'])}  (deg/s | mm/s)",
        f"  qdd = {_vector_text(inputs['qdd'])}  (deg/s^2 | mm/s^2)",
        f"  dq  = {_vector_text(inputs['dq'])}  (deg | mm)",
        "  errors: " + (", ".join(f"{k} = {v:g}" for k, v in errors) or "none") + "  (mm; deg for angle errors)",
        _payload_line(inputs, tool),
        _wrench_line(inputs, tool),
        "",
    ]
    header = f"{'joint':<8}{'part':<24}{'unit':<6}{'nominal':>18}{'real':>18}{'delta':>18}"
    lines += [header, "-" * len(header)]
    keys = [k for k in ("tau", *TORQUE_TERMS) if k in data["nominal"]]
    for i, unit in enumerate(units):
        for key in keys:
            joint = f"{i + 1}" if key == "tau" else ""
            lines.append(
                f"{joint:<8}{_LABELS[key]:<24}{unit:<6}{_cell(data['nominal'][key][i])}"
                f"{_cell(data['real'][key][i])}{_cell(data['delta'][key][i])}"
            )
    lines.append("-" * len(header))
    lines.append("delta = nominal - real; N m for revolute joints, N for prismatic ones")
    return "\n".join(lines)


def dynamics_table(analysis: DynamicsAnalysis, robot: Robot, wrench=None) -> str:
    """Per joint ``tau`` (and its parts, when the analysis has them), N m or N,
    with the inputs, gravity, payload and tool ``wrench`` (6 numbers, N and N m
    in ``{n+1}``; none if None) used."""
    return dynamics_text(dynamics_dict(analysis, robot, wrench), f"{robot.title} ({robot.name})")
