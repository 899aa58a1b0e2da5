"""The saved calibration result as a MATLAB data file (``kinerr calibrate --save RESULT.mat``).

The same record as the JSON result (:mod:`kinerr.output.calibration_report`), for a
user who goes on in MATLAB or Octave:

* ``kinerr_calibration``: the whole JSON result as text (``jsondecode(kinerr_calibration)``
  in MATLAB gives every field); this is what kinerr reads back, exactly;
* ``robot``, ``error_model``, ``measurement``, ``loss`` (char);
* ``error_names``, ``error_status``, ``error_units`` (cell arrays of char) and
  ``error_values``, ``error_std`` (row vectors, in ``error_units``; NaN where an
  error has no standard error, e.g. one fixed or held at 0);
* ``errors``: a struct ``name -> value``;
* ``rms_mm`` and ``max_mm``: structs ``fit_before, fit_after, holdout_before,
  holdout_after`` (mm; NaN without held-out poses);
* ``residuals_<set>`` (column vectors, mm) and ``rows_fit``, ``rows_holdout``
  (1-based data rows);
* ``base_frame`` (4x4, mm) and ``target`` (1x3, mm, in ``{n+1}``).

Reading (:func:`calibration_mat_data`) takes only ``kinerr_calibration`` and checks that
``error_names`` and ``error_values`` agree with it, so that a file whose variables were
changed in MATLAB and saved again is refused rather than read with stale numbers.
"""

from __future__ import annotations

import io
import json

import numpy as np

from kinerr.errors import KinerrError
from kinerr.limits import json_int

from .matfile import _check_expanded_size, _isolated

#: The variable that holds the whole result as JSON text.
RECORD = "kinerr_calibration"
_SETS = ("fit_before", "fit_after", "holdout_before", "holdout_after")


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


def calibration_mat_bytes(data: dict) -> bytes:
    """The ``.mat`` file (module docstring) of a checked calibration result ``data``
    (:func:`kinerr.output.calibration_report.calibration_result_dict`)."""
    from scipy.io import savemat

    errors = data["errors"]
    names = list(errors)
    units = data.get("units", {})
    variables = {
        RECORD: json.dumps(data, allow_nan=False),
        "robot": str(data["robot"]),
        "error_model": str(data["error_model"]),
        "measurement": str(data["measurement"]),
        "loss": str(data.get("loss", "linear")),
        "error_names": np.array(names, dtype=object).reshape(1, -1),
        "error_status": np.array([errors[k]["status"] for k in names], dtype=object).reshape(1, -1),
        "error_units": np.array([units.get(k, "") for k in names], dtype=object).reshape(1, -1),
        "error_values": np.array([[float(errors[k]["value"]) for k in names]]),
        "error_std": np.array([[_nan(errors[k]["std"]) for k in names]]),
        "errors": {k: float(errors[k]["value"]) for k in names},
        "rms_mm": {k: _nan(data["rms_mm"].get(k)) for k in _SETS},
        "max_mm": {k: _nan(data["max_mm"].get(k)) for k in _SETS},
        "base_frame": np.array(data["base_frame"], dtype=float),
        "target": np.array([data["target"]], dtype=float),
    }
    for key in _SETS:
        variables[f"residuals_{key}"] = np.array(data.get("residuals", {}).get(key, []), dtype=float).reshape(-1, 1)
    rows = data.get("rows", {})
    for key in ("fit", "holdout"):
        variables[f"rows_{key}"] = np.array(rows.get(key, []), dtype=float).reshape(-1, 1)
    buffer = io.BytesIO()
    savemat(buffer, variables, do_compression=True, oned_as="row")
    return buffer.getvalue()


def calibration_mat_data(content: bytes, name: str, max_bytes: int):
    """The calibration result (plain JSON data, not yet checked) in the ``.mat`` file
    ``content``; ``None`` if it is a MATLAB file without ``kinerr_calibration`` (e.g. a
    workspace); :class:`KinerrError` for a damaged file or variables that disagree with the
    record."""
    _check_expanded_size(content, repr(name), max_bytes)
    text, names, values = _isolated(_read, repr(name), content, repr(name))
    if text is None:
        return None
    try:
        data = json.loads(text, parse_int=json_int)
    except (ValueError, RecursionError):
        raise KinerrError(f"{name}: not a kinerr calibration result: variable {RECORD} is not JSON") from None
    if not isinstance(data, dict) or not isinstance(data.get("errors"), dict):
        raise KinerrError(f"{name}: not a kinerr calibration result: variable {RECORD} holds no errors")
    if names is not None:
        saved = list(data["errors"])
        try:
            recorded = [float(data["errors"][k]["value"]) for k in saved]
        except (TypeError, KeyError, ValueError):
            recorded = None  # the checks of the record name the field
        if names != saved or (recorded is not None and (values is None or values != recorded)):
            raise KinerrError(
                f"{name}: not a kinerr calibration result: variables error_names and error_values disagree "
                f"with {RECORD} (changed after kinerr wrote the file?)"
            )
    return data


def _read(content: bytes, name: str):
    """``(record text or None, error names or None, error values or None)``, in a child process
    (:func:`kinerr.output.matfile._isolated`): plain Python data only."""
    from scipy.io import loadmat

    try:
        data = loadmat(io.BytesIO(content))
    except Exception as exc:  # SciPy raises several kinds for files that are not .mat
        text = " ".join(str(exc).split())[:300]
        raise KinerrError(f"{name} is not a MATLAB data file: {text}") from None
    if RECORD not in data:
        return None, None, None
    record = data[RECORD]
    if not (isinstance(record, np.ndarray) and record.dtype.kind == "U" and record.size == 1):
        raise KinerrError(f"{name}: not a kinerr calibration result: variable {RECORD} is not text")
    names = values = None
    if "error_names" in data:
        try:
            names = [str(np.asarray(c).reshape(-1)[0]) for c in np.asarray(data["error_names"]).reshape(-1)]
        except (IndexError, TypeError, ValueError):
            names = []
    if "error_values" in data:
        array = np.asarray(data["error_values"])
        values = [float(v) for v in array.reshape(-1)] if array.dtype.kind in "fiu" else None
    return str(record.reshape(-1)[0]), names, values
