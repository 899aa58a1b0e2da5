"""The robot section: the chain (a DH robot's DH table: nominal and, with a
calibration, identified error and calibrated value of every cell; else the
joints' origins and rpy as written), its parameters, and its errors (the
example's, or a calibration's identified ones) with their tolerances."""

from __future__ import annotations

import numpy as np

from kinerr.robot import JointType

from .calibration_chain import DH_COLUMNS, dh_table, is_dh
from .content import Report
from .markup import escape, number, optional, table

#: Significant digits of the DH table's nominal and calibrated values.
DH_DIGITS = 10


def _status(cell, errors: dict) -> str:
    """The status of a cell's identified error: its error's, ``combined`` or ``exact``."""
    if not cell.errors:
        return "exact"
    if len(cell.errors) == 1 and cell.errors[0] in errors:
        return errors[cell.errors[0]]["status"]
    return "combined"


def _identified(cell, errors: dict) -> str:
    status = _status(cell, errors)
    return number(cell.error) + ("" if status == "identified" else f" ({status})")


def dh_block(report: Report) -> str:
    """The DH table: per row its nominal cells and, with a calibration, the identified
    error and the calibrated value (nominal + identified error) of each cell."""
    robot = report.model.robot
    c = report.calibration
    columns, rows = dh_table(robot, c)
    headers = dict(DH_COLUMNS)
    body = []
    for where, cells in rows:
        i = int(where.split()[1])
        kind = "R" if robot.joints[i - 1].type is JointType.REVOLUTE else "P"
        if c is None:
            body.append(
                [
                    str(i),
                    kind,
                    *(number(cells[k].nominal, DH_DIGITS) if k in cells else "" for k in columns),
                    ", ".join(e for k in columns if k in cells for e in cells[k].errors),
                ]
            )
            continue
        body.append(
            [str(i), kind, "nominal", *(number(cells[k].nominal, DH_DIGITS) if k in cells else "" for k in columns)]
        )
        errors = c["errors"]
        shown = [_identified(cells[k], errors) if k in cells else "" for k in columns]
        body.append(["", "", "identified error", *shown])
        body.append(
            ["", "", "calibrated", *(number(cells[k].calibrated, DH_DIGITS) if k in cells else "" for k in columns)]
        )
    variable = (
        "The joint variable q<sub>i</sub> adds to θ<sub>i</sub> (revolute) or d<sub>i</sub> (prismatic); "
        "the offsets are shown, and the joint error dq<sub>i</sub> is that cell's error."
    )
    if c is None:
        header = ["DH row", "joint", *(headers[k] for k in columns), "errors"]
        note = f'<p class="note">{variable}</p>'
        return '<table id="dh-table" class="dh">' + table(header, body, (0, 1, len(header) - 1))[7:] + note
    header = ["DH row", "joint", "", *(headers[k] for k in columns)]
    note = (
        f'<p class="note">{variable} Calibrated = nominal + identified error, the calibration\'s '
        "result; <em>fixed</em>: kept at 0 (not identifiable from the data), <em>exact</em>: the cell has no "
        "error, <em>combined</em>: several errors act on the cell (their effect shown).</p>"
    )
    return '<table id="dh-table" class="dh dh-calibrated">' + table(header, body, (0, 1, 2))[7:] + note


def _chain_block(report: Report) -> str:
    robot = report.model.robot
    if is_dh(robot):
        convention = "calibrated DH table" if report.calibration is not None else "DH table"
        return f"<h3>Kinematic chain: the {convention}</h3>" + dh_block(report)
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
    return "<h3>Kinematic chain</h3>" + table(
        ["link", "joint", "axis k_i in {i}", "origin of {i} in {i-1} (mm)", "rpy (deg)"], rows, 5
    )


def robot_section(report: Report) -> str:
    robot = report.model.robot
    tolerances = (
        dict(zip([e.name for e in report.tolerance.tolerances.errors], report.tolerance.tolerances.entries))
        if report.tolerance
        else {}
    )

    def tolerance(e) -> str:
        return tolerances[e.name].describe(e.unit) if e.name in tolerances and tolerances[e.name].value > 0 else "none"

    c = report.calibration
    if c is None:
        header = ["error", "unit", "example value", "tolerance"]
        errors = [
            [e.name, e.unit, number(v), tolerance(e)]
            for e, v in zip(report.sensitivity.errors, report.sensitivity.values)
        ]
        text = 2
    else:
        header = ["error", "unit", "identified", "standard error", "status", "tolerance"]
        identified = c["errors"]
        errors = [
            [
                e.name,
                e.unit,
                number(identified[e.name]["value"]),
                optional(identified[e.name]["std"]),
                identified[e.name]["status"],
                tolerance(e),
            ]
            for e in report.sensitivity.errors
        ]
        text = (0, 1, 4, 5)
    types = "".join("R" if j.type is JointType.REVOLUTE else "P" for j in robot.joints)
    return "".join(
        [
            '<section id="robot"><h2>Robot</h2>',
            f"<p>{escape(robot.title)} (<code>{escape(robot.name)}</code>, from <code>{escape(robot.source)}</code>): "
            f"{robot.n} joints ({types}), error model <code>{escape(robot.error_model)}</code>.</p>",
            _chain_block(report),
            "<h3>Parameters</h3>",
            table(["parameter", "nominal (mm or deg)"], [[k, number(v)] for k, v in robot.parameters]),
            "<h3>Errors</h3>" if c is None else "<h3>Errors: identified by the calibration</h3>",
            table(header, errors, text),
            "</section>",
        ]
    )
