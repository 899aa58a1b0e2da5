"""The report's first screen: one paragraph and one small table of what the
report is about (the robot, its error model, what was calibrated) and its
headline numbers (a calibration's residuals before and after, the example's
``|delta position|`` and orientation error, the tolerance analysis' largest)."""

from __future__ import annotations

import numpy as np

from kinerr.robot import JointType

from .calibration_chain import is_dh
from .content import Report
from .markup import escape, number, table

_MEASUREMENTS = {"position": "positions of a target", "pose": "poses of a target", "distance": "distances"}


def _identified(errors: dict) -> str:
    counts: dict = {}
    for e in errors.values():
        counts[e["status"]] = counts.get(e["status"], 0) + 1
    parts = [f"{counts.get('identified', 0)} of {len(errors)} errors identified"]
    parts += [f"{k} {s}" for s, k in counts.items() if s != "identified"]
    return ", ".join(parts)


def summary_section(report: Report) -> str:
    """The summary (``id="summary"``): a few lines that fit one screen."""
    robot = report.model.robot
    types = "".join("R" if j.type is JointType.REVOLUTE else "P" for j in robot.joints)
    chain = "DH table" if is_dh(robot) else "joints table"
    lines = [
        f"<p><strong>{escape(robot.title)}</strong> (<code>{escape(robot.name)}</code>): {robot.n} joints "
        f"({types}), given by a {chain}; error model <code>{escape(robot.error_model)}</code> with "
        f"{len(report.sensitivity.errors)} errors.</p>"
    ]
    rows = []
    c = report.calibration
    if c is not None:
        poses = c["poses"]
        measured = _MEASUREMENTS.get(c["measurement"], c["measurement"])
        lines.append(
            f"<p>Calibrated from {poses['fit']} measured {escape(measured)}"
            + (f" ({poses['holdout']} more held out)" if poses["holdout"] else "")
            + f": {escape(_identified(c['errors']))}."
            + (f" <strong>{len(c['warnings'])} warning(s)</strong>, below." if c.get("warnings") else "")
            + " The real robot of this report is the calibrated one: its errors are the identified ones.</p>"
        )
        unit = "mm"
        for part, label in (("fit", "fitted poses"), ("holdout", "held-out poses")):
            if poses[part] == 0:
                continue
            rows.append(
                [
                    f"residual RMS, {label} ({unit})",
                    number(c["rms_mm"][f"{part}_before"], 4),
                    number(c["rms_mm"][f"{part}_after"], 4),
                ]
            )
            rows.append(
                [
                    f"residual max, {label} ({unit})",
                    number(c["max_mm"][f"{part}_before"], 4),
                    number(c["max_mm"][f"{part}_after"], 4),
                ]
            )
        headline = table(["calibration", "before", "after"], rows)
    else:
        headline = ""
    a = report.analysis
    example = [
        ["|delta position| at the example (mm)", number(float(np.linalg.norm(a.delta["position"])), 4)],
        ["orientation error at the example (deg)", number(float(a.delta["rotation_angle"]), 4)],
    ]
    if report.tolerance is not None:
        s = report.tolerance.statistics["position"]
        example.append(
            [f"|delta position| over {report.tolerance.samples:,} samples: p99, max (mm)", f"{s.p99:.4g}, {s.max:.4g}"]
        )
    if report.error_map is not None:
        m = report.error_map
        example.append([f"largest |delta position| over q{m.joints[0]} and q{m.joints[1]} (mm)", number(m.worst[2], 4)])
    q = ", ".join(number(v) for v in a.inputs.q)
    lines.append(f"<p>Example configuration q = [{escape(q)}] (deg | mm).</p>")
    return "".join(
        [
            '<section id="summary"><h2>Summary</h2>',
            *lines,
            '<div class="row">',
            headline,
            table(["at the example", "value"], example),
            "</div>",
            "</section>",
        ]
    )
