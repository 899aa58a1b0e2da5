"""The robot section: the chain, its parameters, and its errors at the example
with their tolerances."""

from __future__ import annotations

import numpy as np

from kinerr.robot import JointType

from .content import Report
from .markup import escape, number, table


def robot_section(report: Report) -> str:
    robot = report.model.robot
    rows = []
    for i, joint in enumerate(robot.joints, start=1):
        rows.append(
            [
                f"{i}",
                joint.type.value,
                ", ".join(str(c) for c in joint.axis),
                ", ".join(str(c) for c in joint.fixed.origin),
                ", ".join(f"{float(a) * 180 / np.pi:g}" for a in joint.fixed.rpy),
            ]
        )
    rows.append(
        [
            "tool",
            "fixed",
            "",
            ", ".join(str(c) for c in robot.tool.origin),
            ", ".join(f"{float(a) * 180 / np.pi:g}" for a in robot.tool.rpy),
        ]
    )
    tolerances = (
        dict(zip([e.name for e in report.tolerance.tolerances.errors], report.tolerance.tolerances.entries))
        if report.tolerance
        else {}
    )
    errors = [
        [
            e.name,
            e.unit,
            number(v),
            tolerances[e.name].describe(e.unit) if e.name in tolerances and tolerances[e.name].value > 0 else "none",
        ]
        for e, v in zip(report.sensitivity.errors, report.sensitivity.values)
    ]
    types = "".join("R" if j.type is JointType.REVOLUTE else "P" for j in robot.joints)
    return "".join(
        [
            '<section id="robot"><h2>Robot</h2>',
            f"<p>{escape(robot.title)} (<code>{escape(robot.name)}</code>, from <code>{escape(robot.source)}</code>): "
            f"{robot.n} joints ({types}), error model <code>{escape(robot.error_model)}</code>.</p>",
            "<h3>Kinematic chain</h3>",
            table(["link", "joint", "axis k_i in {i}", "origin of {i} in {i-1} (mm)", "rpy (deg)"], rows, 5),
            "<h3>Parameters</h3>",
            table(["parameter", "nominal (mm or deg)"], [[k, number(v)] for k, v in robot.parameters]),
            "<h3>Errors</h3>",
            table(["error", "unit", "example value", "tolerance"], errors, 2),
            "</section>",
        ]
    )
