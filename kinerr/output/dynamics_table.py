"""The text table of ``kinerr dynamics``: joint torques nominal, real and delta."""

from __future__ import annotations

from kinerr.numeric import MM_PER_M, TORQUE_TERMS, DynamicsAnalysis
from kinerr.robot import Robot

from .tables import _cell, _vector_text

_LABELS = {
    "tau": "tau",
    "inertial": "  inertial M(q) qdd",
    "coriolis": "  Coriolis, centrifugal",
    "gravity": "  gravity",
    "friction": "  friction",
}


def dynamics_table(analysis: DynamicsAnalysis, robot: Robot) -> str:
    """Per joint ``tau`` (and its parts, when the analysis has them), N m or N."""
    inp = analysis.inputs
    g = inp.g / MM_PER_M
    lines = [
        f"{robot.title} ({robot.name}): joint torques, gravity {g:g} m/s^2 along -z of {{0}}",
        f"  q   = {_vector_text(inp.q)}  (deg | mm)",
        f"  qd  = {_vector_text(inp.qd)}  (deg/s | mm/s)",
        f"  qdd = {_vector_text(inp.qdd)}  (deg/s^2 | mm/s^2)",
        f"  dq  = {_vector_text(inp.dq)}  (deg | mm)",
        "  errors: " + (", ".join(f"{k} = {v:g}" for k, v in inp.errors) or "none") + "  (mm; deg for angle errors)",
    ]
    if analysis.payload is not None:
        mass, *com = analysis.payload
        lines.append(f"  payload: {mass:g} kg at {_vector_text(com)} mm in {{{robot.n + 1}}}")
    lines.append("")
    header = f"{'joint':<8}{'part':<24}{'unit':<6}{'nominal':>18}{'real':>18}{'delta':>18}"
    lines += [header, "-" * len(header)]
    keys = [k for k in ("tau", *TORQUE_TERMS) if k in analysis.nominal]
    for i, revolute in enumerate(robot.joint_is_revolute()):
        unit = "N m" if revolute else "N"
        for key in keys:
            joint = f"{i + 1}" if key == "tau" else ""
            lines.append(
                f"{joint:<8}{_LABELS[key]:<24}{unit:<6}{_cell(analysis.nominal[key][i])}"
                f"{_cell(analysis.real[key][i])}{_cell(analysis.delta[key][i])}"
            )
    lines.append("-" * len(header))
    lines.append("delta = nominal - real; N m for revolute joints, N for prismatic ones")
    return "\n".join(lines)
