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

:func:`read_mat` turns such a file back into the structure of a JSON workspace
(without judging it); :func:`kinerr.output.workspace.load_workspace` then checks
both formats with the same code, and names the MATLAB variable of a bad field.

SciPy's reader is compiled code that can crash the process on some damaged
files (a segmentation fault, not an exception; e.g. zeros written over a
variable's header). Where the system can ``fork`` (Linux, macOS), the file is
therefore read in a child process that hands back plain Python data, and a
crash becomes a one-line error; elsewhere it is read in the process itself.
"""

from __future__ import annotations

import faulthandler
import io
import os
import pickle
import re
import signal
import struct
import zlib
from pathlib import Path

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.robot import parse_printed_expression, to_sympy  # noqa: F401 (matlab_text's doctest)
from kinerr.symbolic import QUANTITIES

FORMAT_VERSION = 1
#: The study's short names of the six quantities.
SHORT = {"position": "p", "rotation": "R", "v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}


def matlab_text(expr) -> str:
    """An expression as MATLAB text (``^`` for powers), for ``str2sym``.

    A SymEngine expression (the model's) is printed by SymEngine, the text that
    a JSON workspace holds with ``**`` as ``^``: SymEngine's printer is C++,
    where SymPy's (used for SymPy expressions) took 99% of the time of saving
    the Panda's full error model (its 24 entries, 160 MB of text: minutes).
    Both print the same operators with the same precedence rules: powers of
    powers in parentheses, unary minus below ``^`` (``-x^2`` is ``-(x^2)`` in
    MATLAB as in Python), functions ``sin``, ``cos``, ``sqrt`` and ``pi`` by name.

    >>> matlab_text(parse_printed_expression("l1**2*sin(q1 + dq1)"))
    'l1^2*sin(dq1 + q1)'
    >>> matlab_text(parse_printed_expression("-(l1 + l2)**2/2 - (l1**2)**3"))
    '-l1^6 + (-1/2)*(l1 + l2)^2'
    """
    if isinstance(expr, se.Basic):
        return str(expr).replace("**", "^")
    import sympy  # only for a SymPy expression (SymEngine's are printed by SymEngine, above)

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


def _plain(value, scalar: bool = False):
    """A value of ``loadmat`` as plain Python, as the JSON workspace holds it:
    text as ``str``, numbers as ``float``/``int`` (``scalar``: a 1x1 array as one
    number), vectors (and 3x1 cells) as flat lists, matrices as lists of rows,
    structs as dicts. Nothing is checked here: :func:`kinerr.output.workspace.workspace_from_dict`
    checks the result, so both formats are checked the same way."""
    if isinstance(value, np.ndarray):
        if value.dtype.names:  # a struct: a dict if 1x1
            if value.size == 1:
                record = value.reshape(-1)[0]
                return {name: _plain(record[name], scalar=True) for name in value.dtype.names}
            return [_plain(v, scalar=True) for v in value.reshape(-1)]
        if value.dtype.kind in "US":  # a char array: one string per row
            strings = [str(s) for s in value.reshape(-1)]
            return "" if not strings else strings[0] if len(strings) == 1 else strings
        if scalar and value.size == 1:
            return _plain(value.reshape(-1)[0], scalar=True)
        if value.ndim <= 1 or (value.ndim == 2 and min(value.shape) <= 1):
            return [_plain(v, scalar=True) for v in value.reshape(-1)]
        return [_plain(row) for row in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _mapping(value):
    """A struct of numbers by name as a dict; ``savemat`` writes an empty dict as a 1x1 cell of nothing."""
    if isinstance(value, np.ndarray) and not value.dtype.names:
        if value.size == 0 or (value.dtype == object and value.size == 1 and value.reshape(-1)[0] is None):
            return {}
    return _plain(value, scalar=True)


def _check_expanded_size(content: bytes, name: str, max_bytes: int) -> None:
    """Refuse a MATLAB 5 file whose compressed variables expand to more than
    ``max_bytes`` (a zip bomb), before SciPy allocates them. Only counts: the
    expanded bytes are dropped as they come."""
    if len(content) < 128 or content[126:128] not in (b"IM", b"MI"):
        return  # not a MATLAB 5 file: loadmat says what it is
    order = "<" if content[126:128] == b"IM" else ">"
    position, total = 128, 0
    while position + 8 <= len(content):
        kind, size = struct.unpack(order + "II", content[position : position + 8])
        if kind >> 16:  # a small data element: tag and data in 8 bytes
            position += 8
            continue
        start, position = position + 8, position + 8 + size
        if kind != 15:  # miCOMPRESSED
            continue
        stream, data = zlib.decompressobj(), content[start:position]
        try:
            while True:
                total += len(stream.decompress(data, 1 << 20))
                if total > max_bytes:
                    raise KinerrError(f"{name} expands to more than the {max_bytes} bytes kinerr reads")
                data = stream.unconsumed_tail
                if stream.eof or not data:
                    total += len(stream.flush())
                    break
        except zlib.error:
            return  # loadmat reports the damage


def read_mat(path: str | Path, content: bytes, max_bytes: int) -> tuple[dict, dict]:
    """A ``.mat`` workspace (the file's ``content``) in the structure of a JSON
    workspace, and the MATLAB variable that holds each field (``{"analysis.inputs.q": "variable q"}``),
    for messages. :func:`kinerr.output.workspace.load_workspace` checks the result."""
    from scipy.io import loadmat

    name = repr(str(path))
    _check_expanded_size(content, name, max_bytes)
    return _isolated(_read_checked, name, loadmat, content, name)


def _read_checked(loadmat, content: bytes, name: str) -> tuple[dict, dict]:
    try:
        return _workspace(loadmat, content, name)
    except RecursionError:  # cells in cells in cells ...
        raise KinerrError(f"{name} is not a valid kinerr workspace: nested too deeply") from None


def _isolated(function, name: str, *args):
    """``function(*args)`` run in a forked child, its result (plain Python data)
    or its :class:`KinerrError` handed back through a pipe; a child that dies
    (a crash in compiled code) is a KinerrError naming the file. Without
    ``os.fork`` (Windows), ``function(*args)`` in this process."""
    if not hasattr(os, "fork"):
        return function(*args)
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's code
        status = 1
        try:
            os.close(read_end)
            faulthandler.disable()  # a crash is reported by the parent, in one line
            quiet = os.open(os.devnull, os.O_WRONLY)
            os.dup2(quiet, 1)
            os.dup2(quiet, 2)
            try:
                outcome = ("result", function(*args))
            except KinerrError as exc:
                outcome = ("error", str(exc))
            except MemoryError:
                outcome = ("error", f"{name} is not a MATLAB data file kinerr can read: out of memory reading it")
            with os.fdopen(write_end, "wb") as pipe:
                pickle.dump(outcome, pipe, protocol=pickle.HIGHEST_PROTOCOL)
            status = 0
        finally:
            os._exit(status)
    os.close(write_end)
    with os.fdopen(read_end, "rb") as pipe:
        data = pipe.read()
    _, status = os.waitpid(pid, 0)
    if not data or os.waitstatus_to_exitcode(status) != 0:
        code = os.waitstatus_to_exitcode(status)
        how = f"exit status {code}"
        if code < 0:
            how = f"signal {signal.Signals(-code).name}" if -code in signal.valid_signals() else f"signal {-code}"
        raise KinerrError(f"{name} is not a MATLAB data file kinerr can read: SciPy's reader crashed on it ({how})")
    kind, value = pickle.loads(data)  # our own child's data, not the file's
    if kind == "error":
        raise KinerrError(value)
    return value


def _workspace(loadmat, content: bytes, name: str) -> tuple[dict, dict]:
    try:
        data = loadmat(io.BytesIO(content))
    except Exception as exc:  # SciPy raises several kinds for files that are not .mat
        text = " ".join(str(exc).split())[:300]
        raise KinerrError(f"{name} is not a MATLAB data file: {text}") from None
    if "kinerr_workspace" not in data:
        raise KinerrError(f"{name} is not a kinerr workspace (no kinerr_workspace = {FORMAT_VERSION})")
    pattern = re.compile(r"(?:p|R|v|w|vd|wd)_(\d+)_sym")
    suffixes = sorted({m.group(1) for key in data if (m := pattern.fullmatch(key))}, key=lambda s: (len(s), s))
    if len(suffixes) > 1:
        found = ", ".join(f"p_{s}_sym" for s in suffixes)
        raise KinerrError(f"{name} is not a valid kinerr workspace: frame0: variables of several robots ({found})")
    suffix = suffixes[0] if suffixes else "<n+1>0"
    variables = {key: f"variable {key}" for key in ("kinerr_workspace", "robot", "robot_source", "gravity")}
    workspace = {"kinerr_workspace": _plain(data["kinerr_workspace"], scalar=True), "frame0": {}}
    for key in ("robot", "robot_source", "gravity"):
        if key in data:
            workspace[key] = _plain(data[key], scalar=True)
    numbers = {"nominal": {}, "real": {}, "delta": {}}
    for quantity in QUANTITIES:
        base = f"{SHORT[quantity]}_{suffix}"
        variables[f"frame0.{quantity}"] = f"variable {base}_sym"
        if base + "_sym" in data:
            workspace["frame0"][quantity] = _powers(_plain(data[base + "_sym"]))
        for result, found in numbers.items():
            key = "rotation_angle" if (quantity == "rotation" and result == "delta") else quantity
            variables[f"analysis.{result}.{key}"] = f"variable {base}_{result}"
            if f"{base}_{result}" in data:
                found[key] = _plain(data[f"{base}_{result}"], scalar=key == "rotation_angle")
    inputs = {}
    for key in ("q", "qd", "qdd", "dq", "g", "parameters", "errors"):
        variables[f"analysis.inputs.{key}"] = f"variable {key}"
        if key in data:
            value = data[key]
            inputs[key] = _mapping(value) if key in ("parameters", "errors") else _plain(value, scalar=key == "g")
    workspace["analysis"] = None
    if inputs or any(numbers.values()):
        variables["analysis.inputs"] = "variables q, qd, qdd, dq, parameters, errors"
        analysis = {**({"robot": workspace["robot"]} if "robot" in workspace else {}), **numbers}
        if inputs:
            analysis["inputs"] = inputs
        workspace["analysis"] = analysis
    return workspace, variables


def _powers(cells):
    """MATLAB's ``^`` as ``**`` in every string of nested lists."""
    if isinstance(cells, str):
        return cells.replace("^", "**")
    if isinstance(cells, list):
        return [_powers(c) for c in cells]
    return cells
