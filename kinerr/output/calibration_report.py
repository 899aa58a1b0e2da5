"""The saved result of a calibration (``kinerr calibrate --save RESULT.json``),
which ``kinerr report --calibration RESULT.json`` shows.

The file is one JSON object: every entry of ``kinerr calibrate --format json``
(:meth:`~kinerr.analysis.calibration.CalibrationRun.to_dict`, unchanged)

(with pose data, ``"measurement": "pose"``, also ``"target_rotation"``, the
target's 3x3 rotation in ``{n+1}``, and ``"rms_deg"`` and ``"max_deg"``, the RMS
and largest orientation residual angles in deg with the keys of ``"rms_mm"``), and

* ``"units"``: ``{error name: "deg" | "mm"}``, the unit of each error (``"deg/(N m)"`` for a
  joint compliance ``c<i>``, ``"1"`` for a joint scale error ``s<i>``, with ``--compliance`` /
  ``--scale-errors``);
* ``"loss"``: the loss of the fit (``linear``, ``huber``, ``soft_l1``, ``cauchy``);
* ``"residuals"``: ``{"fit_before", "fit_after", "holdout_before",
  "holdout_after"}``, each the list of the residual distances
  ``|measured - predicted|`` (mm) of every pose of the set, in the order of
  ``"rows"``; ``before`` is the registration only (nominal geometry), ``after``
  the calibration; the held-out lists are empty without held-out poses (with
  pose data too, these are the position residuals);
* ``"rows"``: ``{"fit": [...], "holdout": [...]}``, the data row number of each
  pose in its measurement file (1-based, header not counted);
* ``"residual_vectors"``: the same four sets, each the list of the residuals
  ``measured - predicted`` ``[x, y, z]`` (mm, instrument frame) of every pose
  (their lengths are ``"residuals"``);
* with pose data, ``"orientation_residuals"``: the same four sets, each the list
  of the orientation residuals ``log(R_pred^T R_meas)`` ``[x, y, z]`` (deg,
  target frame) of every pose.

``"warnings"`` (``[{"code": ..., "message": ...}, ...]``, what the checks of the
result found) is read where present. Files written before
``"residual_vectors"``, ``"orientation_residuals"``, ``"rms_deg"`` and ``"max_deg"`` or ``"warnings"`` existed
still load (without them). Top-level fields this reader does not know (written
by a newer ``to_dict``) are kept as they are, unchecked but finite.

:func:`calibration_result_dict` builds it from a
:class:`~kinerr.analysis.calibration.CalibrationRun`, :func:`calibration_result_json`
writes it as text, and :func:`read_calibration_result` reads one back, checking
every field (type, finiteness, sizes, and that the RMS and largest residuals are
those of the lists): a wrong file gives a :class:`~kinerr.errors.KinerrError`
``"<file>: not a kinerr calibration result: <field>: <what is wrong>"``.
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np

from kinerr.analysis.calibration import (
    LOSSES,
    CalibrationRun,
    measurement_model,
    predict,
    rotation_exp_rows,
    rotation_log,
    row_distances,
)
from kinerr.errors import KinerrError
from kinerr.limits import (
    MAX_CALIBRATION_RESULT_BYTES,
    MAX_CSV_ROWS,
    MAX_MAGNITUDE,
    MAX_MARKERS,
    json_int,
    require_finite,
)
from kinerr.robot import read_bounded, read_bounded_text
from kinerr.units import DEG

from .calibration_mat import calibration_mat_bytes, calibration_mat_data

#: The residual sets, in the order of the report's tables.
SETS = ("fit_before", "fit_after", "holdout_before", "holdout_after")
#: The entries of the saved file (those of ``kinerr calibrate --format json`` first).
FIELDS = (
    "robot",
    "error_model",
    "measurement",
    "poses",
    "errors",
    "base_frame",
    "target",
    "rank",
    "parameters",
    "condition_number",
    "rms_mm",
    "max_mm",
    "outliers",
    "units",
    "loss",
    "residuals",
    "rows",
)
#: Entries present with pose data only (``rms_deg`` and ``max_deg``: the orientation
#: residual angles of :meth:`~kinerr.analysis.calibration.CalibrationRun.to_dict`,
#: read where present).
POSE_FIELDS = ("target_rotation", "orientation_residuals", "rms_deg", "max_deg")
#: The per-axis residuals, left out of a file that would be too large with them.
PER_AXIS_FIELDS = ("residual_vectors", "orientation_residuals")
#: Entries that older files lack (read where present).
OPTIONAL_FIELDS = ("warnings", "residual_vectors")
_ERROR_FIELDS = ("value", "std", "status", "reason")
#: The statuses of an error; ``identified`` ones have a standard error, ``fixed`` ones none.
STATUSES = ("identified", "poorly identified", "fixed", "not observed")
_STATUSES = STATUSES
#: ... and those of joint compliances and scale errors (kinerr.analysis.calibration.compliance).
_UNITS = ("deg", "mm", "deg/(N m)", "1")
#: How closely the saved RMS and largest residuals must match the saved lists (relative).
_CONSISTENCY = 1e-9


def residual_distances(run: CalibrationRun, model) -> dict:
    """The residual distance (mm) of every pose of ``run``'s fit and held-out sets,
    before (registration only, nominal geometry) and after calibration: a dict of
    the four :data:`SETS` to arrays, the held-out ones empty without held-out poses.

    ``model`` is the robot's kinematic model (or its measurement model) that
    ``run`` was calibrated with.
    """
    if run.fit.distance is not None:  # distance data: |d_meas - d_pred| (docs/concepts.md#distance-data)
        from kinerr.analysis.calibration.distance_fit import residual_sets

        return residual_sets(run, model)
    mm = measurement_model(model)
    zero = np.zeros(len(run.calibration.errors))
    out = {}
    for part in ("fit", "holdout"):
        data = getattr(run, part)
        for when, fit, errors in (
            ("before", run.registration, zero),
            ("after", run.calibration, run.calibration.errors),
        ):
            if len(data) == 0:
                out[f"{part}_{when}"] = np.zeros(0)
                continue
            predicted = predict(mm, data.q, errors, fit.base_frame, fit.target)
            if data.markers > 1:  # several markers: a row's distance is the RMS of its seen markers'
                out[f"{part}_{when}"] = row_distances(np.asarray(data.position) - predicted)
                continue
            out[f"{part}_{when}"] = np.linalg.norm(np.asarray(data.position) - predicted, axis=1)
    return out


def residual_vectors(run: CalibrationRun, model) -> tuple[dict, dict | None]:
    """The residuals ``measured - predicted`` of every pose of ``run``'s fit and
    held-out sets, before (registration only) and after calibration: a dict of the
    four :data:`SETS` to arrays (N, 3), mm, instrument frame; and, with pose data,
    the orientation residuals ``log(R_pred^T R_meas)`` (N, 3), deg, target frame
    (else None). Their lengths are :func:`residual_distances`."""
    mm = measurement_model(model)
    zero = np.zeros(len(run.calibration.errors))
    pose = run.fit.pose
    positions, orientations = {}, {} if pose else None
    for part in ("fit", "holdout"):
        data = getattr(run, part)
        for when, fit, errors in (
            ("before", run.registration, zero),
            ("after", run.calibration, run.calibration.errors),
        ):
            key = f"{part}_{when}"
            if len(data) == 0:
                positions[key] = np.zeros((0, 3))
                if pose:
                    orientations[key] = np.zeros((0, 3))
                continue
            if not pose:
                positions[key] = np.asarray(data.position) - predict(mm, data.q, errors, fit.base_frame, fit.target)
                continue
            predicted = predict(mm, data.q, errors, fit.base_frame, fit.target_frame, pose=True)
            positions[key] = np.asarray(data.position) - predicted[:, :3, 3]
            measured = rotation_exp_rows(np.asarray(data.rotation) * DEG)
            relative = np.transpose(predicted[:, :3, :3], (0, 2, 1)) @ measured
            orientations[key] = rotation_log(relative) / DEG
    return positions, orientations


def _lists(arrays: dict) -> dict:
    return {k: [[float(v) for v in row] for row in np.asarray(arrays[k])] for k in SETS}


def calibration_result_dict(run: CalibrationRun, model) -> dict:
    """The saved calibration result (module docstring): ``run.to_dict()`` plus
    ``units``, ``loss``, ``residuals``, ``rows``, ``residual_vectors`` and (pose
    data) ``orientation_residuals``; checked as :func:`read_calibration_result`
    checks a file."""
    result = dict(run.to_dict())
    rows = run.error_rows()
    result["units"] = {row["name"]: row["unit"] for row in rows}
    result["loss"] = run.loss
    distances = residual_distances(run, model)
    result["residuals"] = {k: [float(v) for v in distances[k]] for k in SETS}
    result["rows"] = {"fit": [int(r) for r in run.fit.rows], "holdout": [int(r) for r in run.holdout.rows]}
    vectors = run.fit.distance is None and run.fit.markers == 1  # several markers: a vector per marker seen
    positions, orientations = residual_vectors(run, model) if vectors else ({}, None)
    if vectors:  # distance data have one residual per posture, no vector
        result["residual_vectors"] = _lists(positions)
    if orientations is not None:
        result["orientation_residuals"] = _lists(orientations)
    calibration_result_from_dict(result, "the calibration result")
    return result


def calibration_result_json(run: CalibrationRun, model) -> str:
    """The text of the saved calibration result file (JSON, one indent, finite numbers only).

    A result of so many poses that the file would exceed
    :data:`MAX_CALIBRATION_RESULT_BYTES` (what :func:`read_calibration_result`
    reads) with the per-axis residuals is written without them
    (``residual_vectors``, ``orientation_residuals``)."""
    data = calibration_result_dict(run, model)
    require_finite(data, "the calibration result")
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    if len(text.encode("utf-8")) > MAX_CALIBRATION_RESULT_BYTES:
        for key in PER_AXIS_FIELDS:
            data.pop(key, None)
        text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    return text


def calibration_result_mat(run: CalibrationRun, model) -> bytes:
    """The saved calibration result as a MATLAB data file (:mod:`kinerr.output.calibration_mat`):
    the record of :func:`calibration_result_dict`, whole, and its numbers as MATLAB variables."""
    data = calibration_result_dict(run, model)
    require_finite(data, "the calibration result")
    return calibration_mat_bytes(data)


# ------------------------------------------------------------------ reading


class _Invalid(Exception):
    def __init__(self, field: str, problem: str):
        super().__init__(f"{field}: {problem}")


def _kind(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def _object(value, field: str, keys=None, optional=()) -> dict:
    if not isinstance(value, dict):
        raise _Invalid(field or "top level", f"expected an object, got {_kind(value)}")
    if keys is not None:
        for key in keys:
            if key not in value:
                raise _Invalid(f"{field}.{key}" if field else key, "missing")
        for key in value:
            if key not in keys and key not in optional:
                raise _Invalid(f"{field}.{key}" if field else key, f"unknown field (expected {', '.join(keys)})")
    return value


def _list(value, field: str, length: int | None = None) -> list:
    if not isinstance(value, list):
        raise _Invalid(field, f"expected a list, got {_kind(value)}")
    if length is not None and len(value) != length:
        raise _Invalid(field, f"expected {length} entries, got {len(value)}")
    return value


def _string(value, field: str, choices=None, empty: bool = False) -> str:
    if not isinstance(value, str):
        raise _Invalid(field, f"expected a string, got {_kind(value)}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise _Invalid(field, "is not valid Unicode text (a lone surrogate)") from None
    if not empty and not value.strip():
        raise _Invalid(field, "is empty")
    if choices is not None and value not in choices:
        raise _Invalid(field, f"{value!r} is not one of {', '.join(choices)}")
    return value


def _number(
    value, field: str, minimum: float | None = None, nullable: bool = False, maximum: float = MAX_MAGNITUDE
) -> float | None:
    """A finite number within ``|value| <= maximum`` (default :data:`~kinerr.limits.MAX_MAGNITUDE`,
    the bound of every number kinerr takes from a user: an error of -1e300 mm is no result)."""
    if value is None and nullable:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(field, f"expected a number{' or null' if nullable else ''}, got {_kind(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer too large for a float
        raise _Invalid(field, "is not a finite number") from None
    if not math.isfinite(value):
        raise _Invalid(field, f"{value} is not a finite number")
    if abs(value) > maximum:
        raise _Invalid(field, f"{value:g} is beyond {maximum:g}")
    if minimum is not None and value < minimum:
        raise _Invalid(field, f"{value:g} is below {minimum:g}")
    return value


def _integer(value, field: str, minimum: int, nullable: bool = False) -> int | None:
    if value is None and nullable:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Invalid(field, f"expected an integer{' or null' if nullable else ''}, got {_kind(value)}")
    if value < minimum:
        raise _Invalid(field, f"{value} is below {minimum}")
    if value > MAX_CSV_ROWS + 1:  # counts and row numbers of a data file (its header is row 1)
        raise _Invalid(field, f"{value} is beyond {MAX_CSV_ROWS + 1:,} (the most rows a data file may have)")
    return int(value)


def _numbers(value, field: str, length: int | None = None, minimum: float | None = None) -> list[float]:
    return [_number(v, f"{field}[{k}]", minimum) for k, v in enumerate(_list(value, field, length))]


def _agrees(saved: float, computed: float) -> bool:
    return abs(saved - computed) <= _CONSISTENCY * max(abs(computed), 1e-9)


def _rotation(matrix: np.ndarray) -> bool:
    return bool(np.allclose(matrix.T @ matrix, np.eye(3), atol=1e-6) and np.linalg.det(matrix) > 0)


def _warnings(value) -> list[dict]:
    out = []
    for k, entry in enumerate(_list(value, "warnings")):
        field = f"warnings[{k}]"
        entry = _object(entry, field, ("code", "message"))
        code, message = _string(entry["code"], f"{field}.code"), _string(entry["message"], f"{field}.message")
        out.append({"code": code, "message": message})
    return out


def _vectors(value, field: str, counts: dict, lengths: dict | None) -> dict:
    """Per set, the lists of ``[x, y, z]`` of every pose; with ``lengths``, their norms must be those."""
    entries = _object(value, field, SETS)
    out = {}
    for k in SETS:
        rows = _list(entries[k], f"{field}.{k}", counts[k.split("_")[0]])
        out[k] = [_numbers(row, f"{field}.{k}[{i}]", 3) for i, row in enumerate(rows)]
        if lengths is None:
            continue
        for i, (row, length) in enumerate(zip(out[k], lengths[k])):
            norm = math.sqrt(sum(v * v for v in row))
            if abs(norm - length) > 1e-6 * max(length, 1e-6):
                raise _Invalid(f"{field}.{k}[{i}]", f"its length {norm:.9g} is not residuals.{k}[{i}] ({length:.9g})")
    return out


def _orientation_summaries(data: dict, out: dict, counts: dict) -> None:
    """Pose data: ``rms_deg`` and ``max_deg`` where present (both or neither), each of the
    :data:`SETS`, and those of ``orientation_residuals`` where that is present."""
    present = [table for table in ("rms_deg", "max_deg") if table in data]
    if not present:
        return
    if len(present) == 1:
        raise _Invalid("max_deg" if present == ["rms_deg"] else "rms_deg", "missing (rms_deg and max_deg go together)")
    vectors = out.get("orientation_residuals")
    angles = {k: [math.sqrt(sum(v * v for v in row)) for row in vectors[k]] for k in SETS} if vectors else None
    for table, summary in (("rms_deg", lambda a: math.sqrt(np.mean(np.square(a)))), ("max_deg", max)):
        entries = _object(data[table], table, SETS)
        out[table] = {}
        for k in SETS:
            field = f"{table}.{k}"
            held = counts[k.split("_")[0]] > 0
            value = _number(entries[k], field, 0.0, nullable=not held)
            if value is not None and not held:
                raise _Invalid(field, "expected null: there are no held-out poses")
            if value is not None and angles is not None and not _agrees(value, float(summary(angles[k]))):
                raise _Invalid(
                    field, f"{value:.9g} deg is not that of orientation_residuals.{k} ({summary(angles[k]):.9g})"
                )
            out[table][k] = value


def _coordinates(entry, field: str, count: int) -> dict:
    """``{value, std, status}`` of ``count`` coordinates (one number each when ``count`` is 0):
    numbers within the limits, standard errors >= 0 or null, statuses of :data:`STATUSES` or known."""
    entry = _object(entry, field, ("value", "std", "status"), ("unit", "reason", "name"))
    if count == 0:
        return {
            "value": _number(entry["value"], f"{field}.value"),
            "std": _number(entry["std"], f"{field}.std", 0.0, nullable=True),
            "status": _string(entry["status"], f"{field}.status", (*STATUSES, "known")),
        }
    stds = _list(entry["std"], f"{field}.std", count)
    statuses = entry["status"]
    statuses = [statuses] * count if isinstance(statuses, str) else _list(statuses, f"{field}.status", count)
    return {
        "value": _numbers(entry["value"], f"{field}.value", count),
        "std": [_number(v, f"{field}.std[{k}]", 0.0, nullable=True) for k, v in enumerate(stds)],
        "status": [_string(v, f"{field}.status[{k}]", (*STATUSES, "known")) for k, v in enumerate(statuses)],
        **({"unit": _string(entry["unit"], f"{field}.unit")} if "unit" in entry else {}),
    }


def _markers(data: dict, out: dict) -> None:
    """``markers`` (2 .. :data:`~kinerr.limits.MAX_MARKERS`) and ``targets``, one entry per marker."""
    if "markers" not in data or "targets" not in data:
        raise _Invalid("targets" if "markers" in data else "markers", "missing (markers and targets go together)")
    count = _integer(data["markers"], "markers", 1)
    if count > MAX_MARKERS:
        raise _Invalid("markers", f"{count} is more than {MAX_MARKERS}")
    targets = _list(data["targets"], "targets", count)
    out["markers"] = count
    out["targets"] = []
    for k, entry in enumerate(targets):
        field = f"targets[{k}]"
        checked = _coordinates(entry, field, 3)
        name = _string(entry.get("name"), f"{field}.name")
        reason = _string(entry.get("reason", ""), f"{field}.reason", empty=True)
        out["targets"].append({"name": name, **checked, "status": checked["status"][0], "reason": reason})


def _distance(value) -> dict:
    """The anchor, zero offset and target of distance data."""
    entries = _object(value, "distance", ("anchor", "zero_offset", "target"))
    return {
        "anchor": _coordinates(entries["anchor"], "distance.anchor", 3),
        "zero_offset": _coordinates(entries["zero_offset"], "distance.zero_offset", 0),
        "target": _coordinates(entries["target"], "distance.target", 3),
    }


def _check(data) -> dict:
    data = _object(data, "", FIELDS, tuple(data) if isinstance(data, dict) else ())
    out = {
        "robot": _string(data["robot"], "robot"),
        "error_model": _string(data["error_model"], "error_model"),
        "measurement": _string(data["measurement"], "measurement", ("position", "pose", "distance")),
        "loss": _string(data["loss"], "loss", LOSSES),
    }
    if out["measurement"] == "pose":
        if "target_rotation" not in data:
            raise _Invalid("target_rotation", "missing (pose data)")
        rows = _list(data["target_rotation"], "target_rotation", 3)
        R = np.array([_numbers(row, f"target_rotation[{i}]", 3) for i, row in enumerate(rows)])
        if not _rotation(R):
            raise _Invalid("target_rotation", "is not a rotation")
        out["target_rotation"] = R.tolist()
    else:
        for field in POSE_FIELDS:
            if field in data:
                raise _Invalid(field, "unknown field for position data")
    poses = _object(data["poses"], "poses", ("fit", "holdout"))
    counts = {"fit": _integer(poses["fit"], "poses.fit", 1), "holdout": _integer(poses["holdout"], "poses.holdout", 0)}
    out["poses"] = counts

    errors = _object(data["errors"], "errors")
    if not errors:
        raise _Invalid("errors", "has no error")
    out["errors"] = {}
    for name, entry in errors.items():
        field = f"errors.{name}"
        entry = _object(entry, field, _ERROR_FIELDS)
        status = _string(entry["status"], f"{field}.status", _STATUSES)
        std = _number(entry["std"], f"{field}.std", 0.0, nullable=status != "identified")
        if status == "fixed" and std is not None:
            raise _Invalid(f"{field}.std", "a fixed error has no standard error (expected null)")
        out["errors"][name] = {
            "value": _number(entry["value"], f"{field}.value"),
            "std": std,
            "status": status,
            "reason": _string(entry["reason"], f"{field}.reason", empty=True),
        }
    units = _object(data["units"], "units", tuple(errors))
    out["units"] = {name: _string(units[name], f"units.{name}", _UNITS) for name in errors}

    frame = _list(data["base_frame"], "base_frame", 4)
    B = np.array([_numbers(row, f"base_frame[{i}]", 4) for i, row in enumerate(frame)])
    if not np.array_equal(B[3], [0.0, 0.0, 0.0, 1.0]):
        raise _Invalid("base_frame[3]", f"expected [0, 0, 0, 1], got {B[3].tolist()}")
    if not _rotation(B[:3, :3]):
        raise _Invalid("base_frame", "its 3x3 block is not a rotation")
    out["base_frame"] = B.tolist()
    out["target"] = _numbers(data["target"], "target", 3)

    parameters = _integer(data["parameters"], "parameters", len(errors))
    rank = _integer(data["rank"], "rank", 0, nullable=True)
    if rank is not None and rank > parameters:
        raise _Invalid("rank", f"{rank} exceeds the {parameters} parameters")
    out["parameters"], out["rank"] = parameters, rank
    out["condition_number"] = _number(
        data["condition_number"], "condition_number", 1.0 - 1e-9, nullable=True, maximum=math.inf
    )

    rows = _object(data["rows"], "rows", ("fit", "holdout"))
    out["rows"] = {}
    for part in ("fit", "holdout"):
        values = _list(rows[part], f"rows.{part}", counts[part])
        out["rows"][part] = [_integer(v, f"rows.{part}[{k}]", 1) for k, v in enumerate(values)]
    if len(set(out["rows"]["fit"])) != counts["fit"]:
        raise _Invalid("rows.fit", "a row appears twice")

    residuals = _object(data["residuals"], "residuals", SETS)
    out["residuals"] = {k: _numbers(residuals[k], f"residuals.{k}", counts[k.split("_")[0]], minimum=0.0) for k in SETS}
    for table, summary in (("rms_mm", lambda d: math.sqrt(np.mean(np.square(d)))), ("max_mm", max)):
        entries = _object(data[table], table, SETS)
        out[table] = {}
        for k in SETS:
            field = f"{table}.{k}"
            present = counts[k.split("_")[0]] > 0
            value = _number(entries[k], field, 0.0, nullable=not present)
            if value is not None and not present:
                raise _Invalid(field, "expected null: there are no held-out poses")
            if value is not None and not _agrees(value, float(summary(out["residuals"][k]))):
                raise _Invalid(
                    field, f"{value:.9g} mm is not that of residuals.{k} ({summary(out['residuals'][k]):.9g})"
                )
            out[table][k] = value

    out["warnings"] = _warnings(data["warnings"]) if "warnings" in data else []
    if "residual_vectors" in data:
        out["residual_vectors"] = _vectors(data["residual_vectors"], "residual_vectors", counts, out["residuals"])
    if out["measurement"] == "pose" and "orientation_residuals" in data:
        out["orientation_residuals"] = _vectors(data["orientation_residuals"], "orientation_residuals", counts, None)
    if out["measurement"] == "pose":
        _orientation_summaries(data, out, counts)

    if "markers" in data or "targets" in data:  # several markers (docs/concepts.md#several-targets)
        _markers(data, out)
    if out["measurement"] == "distance":  # docs/concepts.md#distance-data
        if "distance" not in data:
            raise _Invalid("distance", "missing (distance data)")
        out["distance"] = _distance(data["distance"])
    elif "distance" in data:
        raise _Invalid("distance", f"unknown field for {out['measurement']} data")

    outliers = _list(data["outliers"], "outliers")
    out["outliers"] = [_integer(v, f"outliers[{k}]", 1) for k, v in enumerate(outliers)]
    fit_rows = set(out["rows"]["fit"])
    for k, row in enumerate(out["outliers"]):
        if row not in fit_rows:
            raise _Invalid(f"outliers[{k}]", f"row {row} is not a row of the fit set (rows.fit)")
    for key, value in data.items():  # written by a newer to_dict: kept as it is
        if key not in FIELDS and key not in POSE_FIELDS and key not in OPTIONAL_FIELDS and key not in out:
            try:
                require_finite(value, key)
            except KinerrError:
                raise _Invalid(key, "holds a number that is not finite") from None
            out[key] = value
    return out


def calibration_result_from_dict(data, source: str = "<calibration result>") -> dict:
    """The checked calibration result (module docstring): numbers as floats and ints,
    ``base_frame`` a 4x4 list; raises :class:`KinerrError` naming the wrong field."""
    try:
        json.dumps(data, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:  # a name or text anywhere (names are keys too) that no file or terminal can hold
        raise KinerrError(
            f"{source}: not a kinerr calibration result: it holds text that is not valid Unicode"
        ) from None
    except (TypeError, ValueError, RecursionError):
        pass  # not JSON data (a dict of arrays from the API): the checks below name it
    try:
        return _check(data)
    except _Invalid as exc:
        raise KinerrError(f"{source}: not a kinerr calibration result: {exc}") from None
    except RecursionError:
        raise KinerrError(f"{source}: not a kinerr calibration result: nested too deeply") from None


def calibration_result_or_none(path: str | Path) -> dict | None:
    """The checked calibration result (:func:`calibration_result_from_dict`) if ``path`` is a file
    that ``kinerr calibrate --save`` could have written: a regular file within
    :data:`MAX_CALIBRATION_RESULT_BYTES` holding one JSON object with a ``"measurement"`` and no
    ``"kinerr_workspace"``, or a ``.mat`` file with the variable ``kinerr_calibration``
    (:mod:`kinerr.output.calibration_mat`); else None (anything else is left to the workspace
    readers). The file is read once."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_CALIBRATION_RESULT_BYTES:
            return None
        with open(path, "rb") as handle:
            content = handle.read()
    except OSError:
        return None
    if Path(path).suffix.lower() == ".mat":
        data = calibration_mat_data(content, str(path), MAX_CALIBRATION_RESULT_BYTES)
        return None if data is None else calibration_result_from_dict(data, str(path))
    try:
        data = json.loads(content.decode("utf-8-sig"), parse_int=json_int)
    except (ValueError, RecursionError):
        return None
    if not (isinstance(data, dict) and "measurement" in data and "kinerr_workspace" not in data):
        return None
    return calibration_result_from_dict(data, str(path))


def read_calibration_result(path: str | Path) -> dict:
    """Read and check a saved calibration result file (:func:`calibration_result_from_dict`):
    a regular file of at most :data:`MAX_CALIBRATION_RESULT_BYTES`, JSON or ``.mat``
    (:mod:`kinerr.output.calibration_mat`)."""
    if Path(path).is_dir():
        raise KinerrError(f"calibration result {str(path)!r} is a folder; give the path of a .json or .mat file")
    if Path(path).suffix.lower() == ".mat":
        content = read_bounded(path, "calibration result", MAX_CALIBRATION_RESULT_BYTES)
        data = calibration_mat_data(content, str(path), MAX_CALIBRATION_RESULT_BYTES)
        if data is None:
            raise KinerrError(f"{path}: not a kinerr calibration result: no variable kinerr_calibration")
        return calibration_result_from_dict(data, str(path))
    text = read_bounded_text(path, "calibration result", MAX_CALIBRATION_RESULT_BYTES, encoding="utf-8-sig")
    try:
        data = json.loads(text, parse_int=json_int)
    except json.JSONDecodeError as exc:
        raise KinerrError(
            f"{path}: not a kinerr calibration result: not JSON ({exc.msg}, line {exc.lineno} column {exc.colno})"
        ) from None
    except RecursionError:
        raise KinerrError(f"{path}: not a kinerr calibration result: nested too deeply") from None
    return calibration_result_from_dict(data, str(path))
