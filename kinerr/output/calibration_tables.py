"""Plain-text tables and JSON of the calibration commands (presentation only, no computing)."""

from __future__ import annotations

import numpy as np

from kinerr.analysis.calibration import CalibrationRun, Identifiability
from kinerr.errors import one_line

from .distance_tables import distance_frame_lines, distance_identifiability_line, distance_lines, saved_distance_rows


def _combination(combination) -> str:
    return " + ".join(f"{coef:.6g}·{name}" for name, coef in combination) or "0"


def identifiability_dict(
    result: Identifiability, robot: str, error_model: str, poses: int, pose: bool, distance: bool = False
) -> dict:
    """``kinerr identifiability --format json`` (distance data: also ``postures_needed``, one row each)."""
    return {
        "robot": robot,
        "error_model": error_model,
        "measurement": "distance" if distance else "pose" if pose else "position",
        **({"postures_needed": int(result.rank)} if distance else {}),
        "poses": int(poses),
        "parameters": len(result.names),
        "rank": int(result.rank),
        "condition_number": float(result.condition_number),
        "O1": float(result.O1),
        "O3": float(result.O3),
        "identifiable": list(result.identifiable),
        "unidentifiable": [
            {"name": d.name, "reason": d.reason, "combination": dict(d.combination)} for d in result.unidentifiable
        ],
    }


def identifiability_table(
    result: Identifiability, title: str, poses: int, pose: bool, target=None, distance: bool = False
) -> str:
    """Rank, observability and every unknown that the data cannot identify, with why."""
    kind = "pose (position and orientation)" if pose else "position"
    kind = "distance (one length per posture)" if distance else kind
    frames = "anchor a_*, zero offset d0" if distance else "instrument frame B_*"
    if target is not None and np.ndim(target) == 2:  # several markers (docs/concepts.md#several-targets)
        points = "; ".join(", ".join(f"{v:g}" for v in point) for point in target)
        where = f", {len(target)} markers at [{points}] mm in {{n+1}}"
    else:
        where = "" if target is None else f", target at [{', '.join(f'{v:g}' for v in target)}] mm in {{n+1}}"
    lines = [
        f"{title}: identifiability from {poses} poses, {kind} data{where}",
        f"  unknowns {len(result.names)} (errors, {frames}, target t_*), rank {result.rank} "
        "of the column-scaled Jacobian",
        f"  condition number (O3) {result.condition_number:.6g}, O1 (Borm and Menq) {result.O1:.6g}",
        *([distance_identifiability_line(result.rank)] if distance else []),
        "",
        "identifiable: " + ", ".join(result.identifiable),
    ]
    if result.unidentifiable:
        lines += ["", "not identifiable (fixed at 0 by kinerr calibrate):"]
        for d in result.unidentifiable:
            if d.reason == "zero":
                lines.append(f"  {d.name:<10} its column is zero: it does not move the measured point")
            else:
                lines.append(f"  {d.name:<10} depends on others: column = {_combination(d.combination)}")
    return "\n".join(lines)


def _mm(value) -> str:
    return "-" if value is None else f"{value:.6f}"


_deg = _mm  # angles (deg) to the same digits


def _error_lines(rows, unit_width: int) -> list[str]:
    """The header and one line per error of ``rows`` (dicts with ``name``, ``value``, ``std`` (or None),
    ``unit``, ``status`` and ``reason``), the columns as wide as their widest value (an error of
    1e11 mm does not run into the next); joint compliances (deg/(N m)) and scale errors (1) are
    small numbers, written with 4 significant digits."""
    cells = []
    for row in rows:
        form = ".6f" if row["unit"] in ("deg", "mm") else ".4e"
        std = "" if row["std"] is None else f"{row['std']:{form}}"
        status = row["status"] if not row["reason"] else f"{row['status']}: {one_line(row['reason'])}"
        cells.append((one_line(row["name"]), f"{row['value']:{form}}", std, row["unit"], status))
    value_width = max([14] + [len(cell[1]) + 2 for cell in cells])
    std_width = max([12] + [len(cell[2]) + 2 for cell in cells])
    lines = [f"{'error':<10}{'value':>{value_width}}{'std':>{std_width}}  {'unit':<{unit_width}}status", "-" * 60]
    for name, value, std, unit, status in cells:
        lines.append(f"{name:<10}{value:>{value_width}}{std:>{std_width}}  {unit:<{unit_width}}{status}")
    return lines


def saved_calibration_table(c: dict, label: str) -> str:
    """A saved calibration result (checked by
    :func:`~kinerr.output.calibration_report.calibration_result_from_dict`) as the text ``kinerr show``
    prints: its warnings, the errors with standard errors and statuses, the instrument frame and the
    target (or targets, or the anchor, zero offset and target of distance data) and the residuals."""

    lines = [f"warning: {one_line(w['message'])}" for w in c["warnings"]]
    rank = "-" if c["rank"] is None else c["rank"]
    condition = "-" if c["condition_number"] is None else f"{c['condition_number']:.6g}"
    lines += [
        f"{label}: calibration of {one_line(c['robot'])} (error model {one_line(c['error_model'])}, "
        f"{c['measurement']} data) from "
        f"{c['poses']['fit']} poses ({c['poses']['holdout']} held out), loss {c['loss']}",
        f"  unknowns {c['parameters']}, rank {rank}, condition number {condition}",
        "",
    ]
    rows = [{"name": n, **e, "unit": c["units"][n]} for n, e in c["errors"].items()]
    lines += _error_lines(rows, max([5] + [len(row["unit"]) + 1 for row in rows]))
    if c["measurement"] == "distance":
        lines += distance_lines(saved_distance_rows(c["distance"]))
    else:
        lines += ["", "instrument frame B (instrument coordinates from {0}, mm):"]
        lines += ["  [" + ", ".join(f"{v:12.6f}" for v in row) + "]" for row in c["base_frame"]]
        if len(c.get("targets") or []) > 1:
            lines += _marker_lines(c["targets"])
        else:
            lines.append(f"target t in {{n+1}} (mm): [{', '.join(f'{v:.6f}' for v in c['target'])}]")
    lines.append("")
    residual = "distance residual (mm)" if c["measurement"] == "distance" else "position residual (mm)"
    lines += _residual_block(residual, c["rms_mm"], c["max_mm"])
    if "rms_deg" in c:
        lines += _residual_block("orientation residual (deg)", c["rms_deg"], c["max_deg"])
    if c["outliers"]:
        lines.append("outliers (data rows): " + ", ".join(str(r) for r in c["outliers"]))
    return "\n".join(lines)


def _residual_block(title: str, rms: dict, largest: dict) -> list[str]:
    """The before/after RMS and max lines of the fit and held-out sets, the columns as wide as their
    widest value (at least 12)."""
    rows = {
        part: [_mm(table[f"{part}_{when}"]) for table in (rms, largest) for when in ("before", "after")]
        for part in ("fit", "holdout")
    }
    width = max([12] + [len(cell) + 2 for cells in rows.values() for cell in cells])
    header = "".join(f"{h:>{width}}" for h in ("RMS before", "RMS after", "max before", "max after"))
    return [f"{title:<26}{header}"] + [
        f"{part + ' set':<26}" + "".join(f"{cell:>{width}}" for cell in cells) for part, cells in rows.items()
    ]


def _solution_lines(run: CalibrationRun) -> list[str]:
    """The rank at the solution when it differs from the start's, the model selection when made."""
    out = []
    start, solution = run.calibration.identifiability, run.solution
    if solution is not None and (solution.rank, solution.identifiable) != (start.rank, start.identifiable):
        fitted = len(run.calibration.fitted)
        out.append(
            f"  at the solution: rank {solution.rank} of the {fitted} fitted unknowns, "
            f"condition number {solution.condition_number:.6g}"
        )
    if run.selection is not None:
        sel = run.selection
        out.append(f"  errors chosen by {sel['folds']}-fold cross-validation: {sel['chosen']}")
        for cand in sel["candidates"]:
            rms = "-" if cand["cv_rms_mm"] is None else f"{cand['cv_rms_mm']:.6g} mm"
            out.append(f"    {cand['name']:<28}{len(cand['errors']):>4} errors, cross-validated RMS {rms}")
    return out


def _marker_lines(rows) -> list[str]:
    """Several markers: each marker's position in ``{n+1}`` with its standard errors and status, from
    ``rows`` of :meth:`CalibrationRun.marker_rows` (or a saved result's ``targets``: the same fields)."""
    lines = [f"markers in {{n+1}} (mm; {len(rows)} targets, docs/concepts.md#several-targets):"]
    for row in rows:
        value = ", ".join(f"{v:.6f}" for v in row["value"])
        std = ", ".join("-" if v is None else f"{v:.6f}" for v in row["std"])
        status = row["status"] if not row["reason"] else f"{row['status']}: {one_line(row['reason'])}"
        lines.append(f"  {one_line(row['name']):<4}[{value}]  std [{std}]  {status}")
    return lines


def calibration_table(run: CalibrationRun, title: str) -> str:
    """The identified errors with standard errors, the frames, and the residuals before and after."""
    c = run.calibration
    analysis = c.identifiability
    lines = [f"warning: {w.message}" for w in run.warnings]
    rows = run.error_rows()
    width = max([5] + [len(row["unit"]) + 1 for row in rows])  # 5: deg and mm; wider for deg/(N m)
    lines += [
        f"{title}: calibration from {len(run.fit)} poses ({len(run.holdout)} held out), "
        f"error model {run.error_model}, loss {run.loss}",
        f"  unknowns {len(c.names)}, rank {analysis.rank}, condition number {analysis.condition_number:.6g}",
        *_solution_lines(run),
        "",
    ]
    lines += _error_lines(rows, width)
    distance = run.fit.distance is not None  # distance data: the anchor, d0 and t instead of B and t
    if distance:
        lines += distance_frame_lines(run)
    else:
        B = np.asarray(c.base_frame)
        lines += ["", "instrument frame B (instrument coordinates from {0}, mm):"]
        lines += ["  [" + ", ".join(f"{v:12.6f}" for v in row) + "]" for row in B]
        if c.markers == 1:
            lines += [f"target t in {{n+1}} (mm): [{', '.join(f'{v:.6f}' for v in c.target)}]", ""]
        else:
            lines += [*_marker_lines(run.marker_rows()), ""]
    residual = "distance residual (mm)" if distance else "position residual (mm)"
    lines += _residual_block(residual, run.rms_mm, run.max_mm)
    if run.rms_deg is not None:
        lines += _residual_block("orientation residual (deg)", run.rms_deg, run.max_deg)
    fitted = "a, d0 and t" if distance else "B and t"
    lines.append(f"  before = registration only (nominal geometry, {fitted} fitted); after = calibrated")
    if c.markers > 1:
        lines.append("  a row's residual is the RMS of the distances of the markers it sees")
    if run.outliers:
        lines.append("outliers (data rows): " + ", ".join(str(r) for r in run.outliers))
    return "\n".join(lines)


def _vector(values) -> str:
    return "[" + ", ".join(f"{v:.6f}" for v in values) + "]"


def compensation_dict(result, robot: str, single: bool) -> dict:
    """``kinerr compensate --format json``: one row gives lists and numbers, a CSV lists of them."""
    q = np.atleast_2d(result.q)
    q_c = np.atleast_2d(result.q_command)
    rows = [
        {
            "row": k + 1,
            "q": q[k].tolist(),
            "q_command": q_c[k].tolist(),
            "position_error_mm": {
                "before": float(result.position_error_mm_before[k]),
                "after": float(result.position_error_mm_after[k]),
            },
            "orientation_error_deg": {
                "before": float(result.orientation_error_deg_before[k]),
                "after": float(result.orientation_error_deg_after[k]),
            },
            "iterations": int(result.iterations[k]),
        }
        for k in range(len(q))
    ]

    def pick(values):
        values = [float(v) for v in values]
        return values[0] if single else values

    return {
        "robot": robot,
        "full_pose": bool(result.full_pose),
        "rows": rows,
        "q_command": q_c[0].tolist() if single else q_c.tolist(),
        "position_error_mm": {
            "before": pick(result.position_error_mm_before),
            "after": pick(result.position_error_mm_after),
        },
        "orientation_error_deg": {
            "before": pick(result.orientation_error_deg_before),
            "after": pick(result.orientation_error_deg_after),
        },
    }


def compensation_table(result, title: str) -> str:
    """Per row: the command, the position and orientation errors before and after, the
    iterations and the status (ok, residual, limit, unreachable)."""
    q_c = np.atleast_2d(result.q_command)
    status = np.atleast_1d(getattr(result, "status", np.full(len(q_c), "")))
    goal = "the whole pose" if result.full_pose else "the position exactly, the orientation in least squares"
    lines = [
        f"{title}: compensated joint commands ({goal})",
        f"{'row':>5}  {'position error mm before':>24}{'after':>12}  {'orientation deg before':>22}{'after':>12}"
        f"{'iter':>6}  {'status':<11}  q_command",
    ]
    for k in range(len(q_c)):
        lines.append(
            f"{k + 1:>5}  {result.position_error_mm_before[k]:>24.6g}{result.position_error_mm_after[k]:>12.3g}  "
            f"{result.orientation_error_deg_before[k]:>22.6g}{result.orientation_error_deg_after[k]:>12.3g}"
            f"{int(result.iterations[k]):>6}  {status[k]!s:<11}  {_vector(q_c[k])}"
        )
    return "\n".join(lines)
