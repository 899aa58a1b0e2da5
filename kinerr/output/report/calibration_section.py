"""The calibration section: a saved calibration result (checked by
:func:`kinerr.output.calibration_report.calibration_result_from_dict`), its
identified errors, instrument frame, target and position residuals."""

from __future__ import annotations

from kinerr.analysis.calibration.workflow import OUTLIER_FACTOR

from .content import Report
from .markup import escape, image, number, optional, table

_SET_LABELS = {"fit": "fit", "holdout": "held out"}


def calibration_section(report: Report) -> str:
    c = report.calibration
    if c is None:
        return ""
    poses = c["poses"]
    errors = [
        [name, c["units"][name], number(e["value"]), optional(e["std"]), e["status"], e["reason"]]
        for name, e in c["errors"].items()
    ]
    identified = sum(e["status"] == "identified" for e in c["errors"].values())
    residuals = []
    for part in ("fit", "holdout"):
        if poses[part] == 0:
            residuals.append([_SET_LABELS[part], "0", "–", "–", "–", "–"])
            continue
        residuals.append(
            [
                _SET_LABELS[part],
                str(poses[part]),
                *(
                    optional(c[table][f"{part}_{when}"])
                    for table in ("rms_mm", "max_mm")
                    for when in ("before", "after")
                ),
            ]
        )
    frame = [[f"{v:.6f}" for v in row] for row in c["base_frame"]]
    rank = "–" if c["rank"] is None else str(c["rank"])
    condition = optional(c["condition_number"])
    outliers = (
        f"Outliers (residual after calibration above {OUTLIER_FACTOR:g} times the median): data rows "
        + ", ".join(str(r) for r in c["outliers"])
        + "."
        if c["outliers"]
        else "No outliers."
    )
    return "".join(
        [
            '<section id="calibration"><h2>Calibration</h2>',
            f"<p>Robot <code>{escape(c['robot'])}</code>, error model <code>{escape(c['error_model'])}</code>, "
            f"{escape(c['measurement'])} measurements: {poses['fit']} poses fitted, {poses['holdout']} held out; "
            f"loss {escape(c['loss'])}. {c['parameters']} unknowns (errors, instrument frame B, target t), "
            f"rank {rank}, condition number {condition}; {identified} of {len(c['errors'])} errors "
            "identified, the others fixed at 0.</p>",
            "<h3>Identified errors</h3>",
            table(["error", "unit", "value", "standard error", "status", "reason"], errors, (0, 1, 4, 5)),
            '<p class="note">Standard error: from the residuals and the Jacobian at the solution; '
            "fixed errors have none.</p>",
            "<h3>Instrument frame and target</h3>",
            "<p>Instrument frame B (instrument coordinates of frame {0}, mm):</p>",
            table(["", "1", "2", "3", "4"], [[f"row {i + 1}", *row] for i, row in enumerate(frame)]),
            f"<p>Target t in frame {{n+1}} (mm): [{escape(', '.join(f'{v:.6f}' for v in c['target']))}].</p>",
            (
                "<p>Target rotation R<sub>t</sub> in frame {n+1}:</p>"
                + table(
                    ["", "1", "2", "3"],
                    [[f"row {i + 1}", *(f"{v:.6f}" for v in row)] for i, row in enumerate(c["target_rotation"])],
                )
                if "target_rotation" in c
                else ""
            ),
            "<h3>Position residuals</h3>",
            table(
                ["set", "poses", "RMS before (mm)", "RMS after (mm)", "max before (mm)", "max after (mm)"], residuals
            ),
            f'<p class="note">Residual distance |measured − predicted| of each pose; before: the nominal '
            f"geometry with B and t fitted (registration only); after: with the identified errors. "
            f"{escape(outliers)}</p>",
            image(
                "calibration_residuals",
                report.plots["calibration_residuals"],
                "residual distance per pose, before and after calibration",
            ),
            image(
                "calibration_histogram",
                report.plots["calibration_histogram"],
                "histogram of the residual distances after calibration",
            ),
            "</section>",
        ]
    )
