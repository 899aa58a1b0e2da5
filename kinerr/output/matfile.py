"""MATLAB workspace files: the saved model and numbers as a ``.mat`` file.

The study saved its whole workspace to a MATLAB data file; kinerr writes one
with SciPy's ``savemat`` so that a user can go on in MATLAB (or Octave):

* numbers as arrays, named after the quantity and its frames, the tool frame
  ``{n+1}`` in ``{0}`` (``60`` for the FANUC's ``{6}``): ``p_60`` position (mm),
  ``R_60`` rotation, ``v_60`` (mm/s), ``w_60`` (deg/s), ``vd_60`` (mm/s^2),
  ``wd_60`` (deg/s^2), each with ``_nominal``, ``_real`` and ``_delta``
  (``R_60_delta`` is the rotation angle of ``R_nominal^T R_real``, deg);
* the inputs: ``q``, ``qd``, ``qdd``, ``dq`` (row vectors, deg or mm),
  ``parameters`` and ``errors`` (structs by name, mm or deg), ``g``;
* every symbolic result as text that MATLAB's ``str2sym`` reads
  (``p_60_sym``, ``R_60_sym``, ... as cell arrays of char; angles in rad);
* ``kinerr_workspace`` (the format version), ``robot``, ``robot_source``,
  ``gravity``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import sympy

from kinerr.errors import KinerrError
from kinerr.robot import parse_printed_expression, to_sympy
from kinerr.symbolic import QUANTITIES

FORMAT_VERSION = 1
#: The study's short names of the six quantities.
SHORT = {"position": "p", "rotation": "R", "v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}


def matlab_text(expr) -> str:
    """An expression as MATLAB text (``^`` for powers), for ``str2sym``.

    >>> matlab_text(parse_printed_expression("l1**2*sin(q1 + dq1)"))
    'l1^2*sin(dq1 + q1)'
    """
    return sympy.sstr(to_sympy(expr), order="none").replace("**", "^")


def variable_names(n_joints: int) -> dict:
    """``{quantity: "v_60"...}`` for a robot of ``n_joints`` joints."""
    return {name: f"{SHORT[name]}_{n_joints + 1}0" for name in QUANTITIES}


def _cell(strings, shape):
    cell = np.empty(shape, dtype=object)
    for index, text in np.ndenumerate(np.array(strings, dtype=object).reshape(shape)):
        cell[index] = text
    return cell


def mat_bytes(model, analysis=None) -> bytes:
    """The ``.mat`` file's content for a model and an optional analysis."""
    from scipy.io import savemat

    names = variable_names(model.robot.n)
    data = {
        "kinerr_workspace": FORMAT_VERSION,
        "robot": model.robot.name,
        "robot_source": model.robot.source,
        "gravity": int(model.gravity),
    }
    for name in QUANTITIES:
        matrix = model.frame0[name]
        data[names[name] + "_sym"] = _cell([matlab_text(e) for e in matrix], matrix.shape)
    if analysis is not None:
        inputs = analysis.inputs
        data.update(
            {
                "q": np.array(inputs.q),
                "qd": np.array(inputs.qd),
                "qdd": np.array(inputs.qdd),
                "dq": np.array(inputs.dq),
                "g": inputs.g,
                "parameters": dict(inputs.parameters),
                "errors": dict(inputs.errors),
            }
        )
        for name in QUANTITIES:
            data[names[name] + "_nominal"] = np.asarray(analysis.nominal[name])
            data[names[name] + "_real"] = np.asarray(analysis.real[name])
            key = "rotation_angle" if name == "rotation" else name
            data[names[name] + "_delta"] = np.asarray(analysis.delta[key])
    buffer = io.BytesIO()
    savemat(buffer, data, oned_as="column")
    return buffer.getvalue()


def _text(value) -> str:
    return str(np.asarray(value).reshape(-1)[0]) if np.size(value) else ""


def _struct(value) -> dict:
    if value is None or np.size(value) == 0:
        return {}
    record = np.asarray(value).reshape(-1)[0]
    return {field: float(np.asarray(record[field]).reshape(-1)[0]) for field in record.dtype.names or ()}


def read_mat(path: str | Path) -> dict:
    """A ``.mat`` workspace as the fields of :class:`kinerr.output.workspace.Workspace`."""
    from scipy.io import loadmat

    try:
        data = loadmat(str(path))
    except FileNotFoundError:
        raise KinerrError(f"workspace {str(path)!r} not found") from None
    except Exception as exc:  # SciPy raises several kinds for files that are not .mat
        raise KinerrError(f"{str(path)!r} is not a MATLAB data file: {exc}") from None
    if "kinerr_workspace" not in data or int(np.asarray(data["kinerr_workspace"]).reshape(-1)[0]) != FORMAT_VERSION:
        raise KinerrError(f"{str(path)!r} is not a kinerr workspace (no kinerr_workspace = {FORMAT_VERSION})")
    try:
        frame0, numbers = {}, {"nominal": {}, "real": {}, "delta": {}}
        sym = [k for k in data if k.endswith("_sym")]
        suffix = sym[0].split("_")[1]
        for name in QUANTITIES:
            base = f"{SHORT[name]}_{suffix}"
            cell = data[base + "_sym"]
            shape = (3, 3) if name == "rotation" else (3, 1)
            frame0[name] = sympy.Matrix(
                shape[0],
                shape[1],
                [to_sympy(parse_printed_expression(_text(c).replace("^", "**"))) for c in cell.reshape(-1)],
            )
            if base + "_nominal" in data:
                for result in numbers:
                    value = np.asarray(data[f"{base}_{result}"], dtype=float)
                    key = "rotation_angle" if (name == "rotation" and result == "delta") else name
                    numbers[result][key] = (
                        value.reshape(3, 3)
                        if value.size == 9
                        else float(value.reshape(-1)[0])
                        if value.size == 1
                        else value.reshape(-1)
                    )
        analysis = None
        if numbers["nominal"]:
            analysis = {
                "robot": _text(data["robot"]),
                "inputs": {
                    "q": data["q"].reshape(-1).tolist(),
                    "qd": data["qd"].reshape(-1).tolist(),
                    "qdd": data["qdd"].reshape(-1).tolist(),
                    "dq": data["dq"].reshape(-1).tolist(),
                    "parameters": _struct(data.get("parameters")),
                    "errors": _struct(data.get("errors")),
                    "g": float(np.asarray(data["g"]).reshape(-1)[0]),
                },
                **{
                    k: {q: (v.tolist() if isinstance(v, np.ndarray) else v) for q, v in d.items()}
                    for k, d in numbers.items()
                },
            }
        return {
            "robot": _text(data["robot"]),
            "robot_source": _text(data.get("robot_source", "")),
            "gravity": bool(int(np.asarray(data["gravity"]).reshape(-1)[0])),
            "frame0": frame0,
            "analysis": analysis,
        }
    except (KeyError, IndexError, ValueError, TypeError, KinerrError) as exc:
        raise KinerrError(f"{str(path)!r} is not a valid kinerr workspace: {exc}") from None
