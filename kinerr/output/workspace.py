"""Saving and loading a kinerr workspace (symbolic results, inputs, numbers).

A workspace is a JSON object::

    {"kinerr_workspace": 1, "robot": NAME, "robot_source": SOURCE, "gravity": bool,
     "frame0": {quantity: nested lists of expression strings},
     "analysis": {...} or null}

The expression strings are in the symbol names of :mod:`kinerr.symbolic.symbols`, read
by ``sympy.sympify`` as they are; :func:`load_workspace` reads them back with
kinerr's own safe parser, never with ``eval``. Files are written atomically
(:func:`kinerr.output.files.write_atomically`), so a failed or killed run
leaves no partial file.

Reading is defensive: only a regular file of at most :data:`MAX_WORKSPACE_BYTES` is read,
and its content, whether JSON or a ``.mat`` file (which
:func:`kinerr.output.matfile.read_mat` turns into the same structure first), goes
through one checker, :func:`workspace_from_dict`. A file of the wrong shape is
refused with one message naming the field: ``'ws.json' is not a valid kinerr
workspace: analysis.nominal.position: expected 3 numbers, got 2``.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import symengine as se

from kinerr.errors import KinerrError, one_line
from kinerr.limits import MAX_NAME_CHARS, MAX_TEXT_CHARS, MAX_WORKSPACE_BYTES, json_int, require_finite
from kinerr.numeric import Analysis, Inputs
from kinerr.robot import parse_printed_expression, read_bounded, to_sympy
from kinerr.symbolic import QUANTITIES, KinematicModel
from kinerr.units import STANDARD_GRAVITY

if TYPE_CHECKING:  # SymPy is imported where a workspace's expressions are asked for
    import sympy

from .files import check_destination, write_atomically
from .matfile import mat_bytes, read_mat

FORMAT_VERSION = 1
#: Longest saved expression read back (characters): as large as a file may be, since
#: kinerr itself writes expressions of tens of millions of characters (the Panda's
#: full error model: 38 million in one v_dot component, 160 MB in all).
MAX_EXPRESSION_CHARS = MAX_WORKSPACE_BYTES


def frame0_strings(model: KinematicModel) -> dict:
    """Each base-frame quantity as expression strings: a list of 3, or 3x3 for rotation.

    Refused (:class:`kinerr.errors.KinerrError`) when they would be more than
    :data:`kinerr.display.MAX_PRINTED_TREE_SIZE` nodes written out (a long
    chain's: printing them would not finish), before anything is printed."""
    from kinerr.display import require_printable  # the display layer (SymPy) only to save

    require_printable(model.flat_outputs(), f"the closed expressions of {model.robot.name}")
    out = {}
    for name in QUANTITIES:
        rows = [[str(e) for e in row] for row in model.frame0[name].tolist()]
        out[name] = rows if name == "rotation" else [row[0] for row in rows]
    return out


def workspace_dict(model: KinematicModel, analysis: Analysis | None = None) -> dict:
    return {
        "kinerr_workspace": FORMAT_VERSION,
        "robot": model.robot.name,
        "robot_source": model.robot.source,
        "gravity": model.gravity,
        "frame0": frame0_strings(model),
        "analysis": analysis.to_dict() if analysis is not None else None,
    }


WORKSPACE_SUFFIXES = (".json", ".mat")


def check_workspace_path(path: str | Path) -> None:
    """Refuse, before any work is done, a file name that is empty or not ``.json`` or
    ``.mat``, or a place that cannot be written (:func:`kinerr.output.files.check_destination`)."""
    if str(path) == "":
        raise KinerrError("cannot save a workspace as '': the file name is empty; use a .json or .mat file name")
    if Path(path).suffix.lower() not in WORKSPACE_SUFFIXES:
        raise KinerrError(f"cannot save a workspace as {str(path)!r}: use a .json or .mat file name")
    check_destination(path)


def save_workspace(path: str | Path, model: KinematicModel, analysis: Analysis | None = None) -> None:
    """Save the model's symbolic results (and an analysis, if given), atomically.

    Parameters
    ----------
    path : str or Path
        The file: JSON for ``.json``, a MATLAB data file for ``.mat``
        (:mod:`kinerr.output.matfile`), in an existing writable folder.
    model : KinematicModel
        The derived model: each base-frame quantity (position mm, rotation,
        v mm/s, omega rad/s, v_dot mm/s^2, omega_dot rad/s^2, all in frame
        ``{0}``) is saved as expression strings of the model's symbols
        (angles in rad, lengths in mm).
    analysis : Analysis or None
        The numbers of :func:`kinerr.analyze` to save with it (its inputs in
        deg and mm, nominal, real and delta in frame ``{0}``), or None.

    Returns
    -------
    None
        The file is written through a temporary file and a rename: a failed
        or killed run leaves no partial file (:func:`~kinerr.output.files.write_atomically`).

    Raises
    ------
    KinerrError
        ``path`` is not a ``.json`` or ``.mat`` file name, or cannot be
        written (:func:`~kinerr.output.files.check_destination`); the analysis
        holds a number that is not finite; for ``.mat``, the expressions are too
        large to write out whole (:func:`kinerr.display.require_printable`);
        writing fails (the message names the file).
    """
    check_workspace_path(path)
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        data = workspace_dict(model, analysis)
        require_finite(data, "the workspace")
        write_atomically(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
    elif suffix == ".mat":
        from kinerr.display import require_printable  # the display layer (SymPy) only to save

        require_printable(model.flat_outputs(), f"the closed expressions of {model.robot.name}")
        write_atomically(path, mat_bytes(model, analysis))


class SympyMatrices(Mapping):
    """Quantity -> SymPy matrix, each converted from its SymEngine matrix when
    first looked up (then kept): reading a workspace checks every expression
    in SymEngine, and only what is used is converted (the Panda's full error
    model: 160 MB of expressions; ``kinerr show`` converts none)."""

    def __init__(self, matrices: Mapping[str, se.DenseMatrix] | None):
        self._kept = matrices is not None
        self._symengine = dict(matrices) if matrices is not None else dict.fromkeys(QUANTITIES)
        self._sympy: dict[str, sympy.Matrix] = {}

    def __getitem__(self, name: str) -> sympy.Matrix:
        if not self._kept:
            raise KinerrError("the workspace was loaded without its expressions (keep_expressions=False)")
        if name not in self._sympy:
            import sympy  # only here: reading and checking a workspace needs SymEngine only

            self._sympy[name] = sympy.Matrix(to_sympy(self._symengine[name]))
        return self._sympy[name]

    def __iter__(self):
        return iter(self._symengine)

    def __len__(self) -> int:
        return len(self._symengine)

    def __repr__(self) -> str:
        if not self._kept:
            return "SympyMatrices(not kept)"
        shapes = ", ".join(f"{name!r}: {m.rows}x{m.cols}" for name, m in self._symengine.items())
        return f"SympyMatrices({{{shapes}}})"


@dataclass(frozen=True)
class Workspace:
    """A loaded workspace: ``frame0`` maps each quantity to a SymPy matrix
    (3x1, or 3x3 for rotation; converted when first looked up: :class:`SympyMatrices`);
    ``analysis`` is the saved numbers or None.

    ``frame0_symengine`` holds the same matrices in SymEngine (as read and
    checked), ``frame0_text`` each quantity's expressions as the file holds them
    (row by row, MATLAB's ``^`` read as ``**``), for printing without converting.
    """

    robot: str
    robot_source: str
    gravity: bool
    frame0: Mapping
    analysis: dict | None
    frame0_symengine: Mapping = dataclass_field(default_factory=dict, compare=False, repr=False)
    frame0_text: Mapping = dataclass_field(default_factory=dict, compare=False, repr=False)


# ------------------------------------------------------------------ checking


class WorkspaceError(KinerrError):
    """A workspace field of the wrong type, shape or value: ``field`` is its path
    (``analysis.delta.v[1]``), ``problem`` what is wrong with it."""

    def __init__(self, field: str, problem: str):
        self.field = field
        self.problem = _one_line(problem)
        super().__init__(f"not a valid kinerr workspace: {field}: {self.problem}")


def _one_line(text: str, limit: int = 300) -> str:
    """``text`` without control characters (escaped), at most ``limit`` characters."""
    text = one_line(text[: 2 * limit])
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _short(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37]) + "..."


def _child(field: str, key) -> str:
    """The path of ``key`` inside ``field``: ``a.b``, ``a[1]``, ``a['x y']``."""
    if isinstance(key, int):
        return f"{field}[{key}]"
    if isinstance(key, str) and key.isidentifier() and len(key) <= MAX_NAME_CHARS:
        return f"{field}.{key}" if field else key
    return f"{field}[{_short(str(key))}]"


def _is_array(value) -> bool:
    """A list, tuple or (at least 1-D) NumPy array; never converts the value."""
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim > 0)


def _describe(value) -> str:
    """What a value read from a file is, for a message."""
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"the text {_short(value)}"
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return _describe(value.item())
    if _is_array(value):
        size = len(value)
        return "an empty array" if size == 0 else f"an array of {size} element{'s' if size > 1 else ''}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, numbers.Integral):
        value = int(value)
        if abs(value) < 10**20:
            return repr(value)
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, numbers.Complex):
        return f"the complex number {complex(value)}"
    return f"a {type(value).__name__}"


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _number(value, field: str) -> float:
    """A finite float, or a :class:`WorkspaceError` naming ``field``."""
    if not _is_number(value):
        raise WorkspaceError(field, f"expected a number, got {_describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        shown = repr(x) if isinstance(value, float) else _describe(value)
        raise WorkspaceError(field, f"{shown} is not a finite number")
    return x


def _sequence(value, field: str, length: int | None, what: str) -> list:
    if not _is_array(value):
        expected = f"{length} {what}" if length is not None else what
        raise WorkspaceError(field, f"expected {expected}, got {_describe(value)}")
    if length is not None and len(value) != length:
        raise WorkspaceError(field, f"expected {length} {what}, got {len(value)}")
    return list(value)


def _vector(value, field: str, length: int | None = 3) -> list[float]:
    """A list of finite floats, of ``length`` if given (else at least one)."""
    items = _sequence(value, field, length, "numbers" if length != 1 else "number")
    if length is None and not items:
        raise WorkspaceError(field, "expected at least one number, got an empty array")
    return [_number(v, _child(field, k)) for k, v in enumerate(items)]


def _matrix3(value, field: str) -> list[list[float]]:
    """A 3x3 matrix of finite floats, as 3 lists of 3."""
    rows = _sequence(value, field, 3, "rows of 3 numbers (3x3)")
    return [_vector(row, _child(field, k)) for k, row in enumerate(rows)]


def _mapping(value, field: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise WorkspaceError(field, f"expected a mapping, got {_describe(value)}")
    return value


def _get(data: Mapping, key: str, field: str):
    if key not in data:
        raise WorkspaceError(_child(field, key), "missing")
    return data[key]


def _text(value, field: str, limit: int = MAX_TEXT_CHARS) -> str:
    if not isinstance(value, str):
        raise WorkspaceError(field, f"expected text, got {_describe(value)}")
    if len(value) > limit:
        raise WorkspaceError(field, f"has {len(value)} characters, more than the {limit} kinerr reads")
    return value


def _flag(value, field: str) -> bool:
    """``true``/``false`` (or 0/1, as a ``.mat`` file stores it)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if _is_number(value) and value in (0, 1):
        return bool(value)
    raise WorkspaceError(field, f"expected true or false (or 0 or 1), got {_describe(value)}")


def _named_numbers(value, field: str) -> dict[str, float]:
    """A mapping of parameter (or error) names to finite numbers."""
    out = {}
    for name, number in _mapping(value, field).items():
        if not (isinstance(name, str) and name.isidentifier() and name.isascii() and len(name) <= MAX_NAME_CHARS):
            shown = _short(name) if isinstance(name, str) else _describe(name)
            raise WorkspaceError(field, f"{shown} is not a parameter name (letters, digits and _)")
        out[name] = _number(number, _child(field, name))
    return out


#: Names that the printed-expression parser would read as symbols but that are
#: not finite values (SymPy prints NaN as ``nan``, infinities as ``oo``, ``zoo``).
_NON_FINITE_NAMES = frozenset({"nan", "inf", "infinity", "oo", "zoo"})


def _expression(value, field: str) -> se.Basic:
    """A saved expression string read back with kinerr's safe parser, checked
    (in SymEngine: converting to SymPy is left to :class:`SympyMatrices`)."""
    text = _text(value, field, MAX_EXPRESSION_CHARS)
    try:
        parsed = parse_printed_expression(text)
        bad = sorted(str(s) for s in parsed.free_symbols if str(s).lower() in _NON_FINITE_NAMES)
        if bad:
            raise WorkspaceError(field, f"{bad[0]!r} is not a finite number")
        if parsed.has(se.nan, se.zoo, se.oo, -se.oo):
            raise WorkspaceError(field, "the expression is not finite")
        return parsed
    except WorkspaceError:
        raise
    except KinerrError as exc:
        raise WorkspaceError(field, str(exc)) from None
    except (RecursionError, RuntimeError, OverflowError, ValueError, TypeError, ZeroDivisionError) as exc:
        # A bound the parser does not (yet) enforce, or SymEngine refusing a
        # value: still an unreadable field, not a crash.
        raise WorkspaceError(field, f"cannot read the expression {_short(text)} ({type(exc).__name__})") from None


def _frame0(value, field: str = "frame0", keep: bool = True) -> tuple[dict, dict]:
    """Each quantity's checked expressions as a SymEngine matrix (none if not
    ``keep``: each is read, checked and dropped), and its texts (row by row)."""
    frame0, texts = {}, {}
    data = _mapping(value, field)
    for name in QUANTITIES:
        where = _child(field, name)
        entries = _get(data, name, field)
        if name == "rotation":
            rows = _sequence(entries, where, 3, "rows of 3 expressions (3x3)")
            rows = [_sequence(row, _child(where, a), 3, "expressions") for a, row in enumerate(rows)]
            places = [[_child(_child(where, a), b) for b in range(3)] for a in range(3)]
        else:
            rows = [[e] for e in _sequence(entries, where, 3, "expressions")]
            places = [[_child(where, a)] for a in range(3)]
        if keep:
            frame0[name] = se.DenseMatrix(
                [[_expression(e, place) for e, place in zip(row, row_places)] for row, row_places in zip(rows, places)]
            )
        else:  # one at a time, each dropped when checked: the Panda's largest entries parse to gigabytes
            for row, row_places in zip(rows, places):
                for e, place in zip(row, row_places):
                    _expression(e, place)
        texts[name] = [e for row in rows for e in row]  # checked text: _expression read each
    return frame0, texts


def _quantities(value, field: str, delta: bool) -> dict:
    """The numbers of one result (nominal, real or delta), checked by shape."""
    data = _mapping(value, field)
    out = {}
    for name in QUANTITIES:
        if name == "rotation":
            if delta:
                out["rotation_angle"] = _number(_get(data, "rotation_angle", field), _child(field, "rotation_angle"))
            else:
                out[name] = _matrix3(_get(data, name, field), _child(field, name))
        else:
            out[name] = _vector(_get(data, name, field), _child(field, name))
    return out


def _inputs(value, field: str) -> dict:
    data = _mapping(value, field)
    q = _vector(_get(data, "q", field), _child(field, "q"), None)
    out = {"q": q}
    for key in ("qd", "qdd", "dq"):
        where = _child(field, key)
        items = _get(data, key, field)
        if _is_array(items) and len(items) != len(q):
            raise WorkspaceError(where, f"expected {len(q)} numbers (as many as q), got {len(items)}")
        out[key] = _vector(items, where, len(q))
    out["parameters"] = _named_numbers(_get(data, "parameters", field), _child(field, "parameters"))
    out["errors"] = _named_numbers(_get(data, "errors", field), _child(field, "errors"))
    out["g"] = _number(data["g"], _child(field, "g")) if "g" in data else STANDARD_GRAVITY
    return out


def check_analysis(data, field: str = "analysis") -> dict:
    """A saved analysis (``Analysis.to_dict()`` form) with every field that
    :func:`analysis_from_dict` uses checked; the numbers as plain floats.

    Other keys (``units``) are kept as they are. Raises :class:`WorkspaceError`.
    """
    data = _mapping(data, field)
    out = dict(data)
    if "robot" in data:
        out["robot"] = _text(data["robot"], _child(field, "robot"))
    if "gravity" in data:
        out["gravity"] = _flag(data["gravity"], _child(field, "gravity"))
    out["inputs"] = _inputs(_get(data, "inputs", field), _child(field, "inputs"))
    for result in ("nominal", "real", "delta"):
        out[result] = _quantities(_get(data, result, field), _child(field, result), delta=result == "delta")
    return out


def workspace_from_dict(data, *, keep_expressions: bool = True) -> Workspace:
    """The :class:`Workspace` of a workspace's content (parsed JSON, or a ``.mat``
    file in the same structure), every field checked: types, shapes, finite
    numbers, expressions. Raises :class:`WorkspaceError` naming the field.

    ``keep_expressions=False``: every expression is read and checked, then
    dropped; the workspace has only their texts (``frame0_text``), and looking
    up ``frame0`` raises :class:`KinerrError` (``kinerr show`` needs no more)."""
    data = _mapping(data, "(the file)")
    version = _get(data, "kinerr_workspace", "")
    if not _is_number(version) or version != FORMAT_VERSION:
        raise WorkspaceError("kinerr_workspace", f"expected {FORMAT_VERSION}, got {_describe(version)}")
    analysis = data.get("analysis")
    robot = _text(_get(data, "robot", ""), "robot")
    robot_source = _text(data.get("robot_source", ""), "robot_source")
    gravity = _flag(data.get("gravity", False), "gravity")
    frame0, texts = _frame0(_get(data, "frame0", ""), keep=keep_expressions)
    return Workspace(
        robot=robot,
        robot_source=robot_source,
        gravity=gravity,
        frame0=SympyMatrices(frame0 if keep_expressions else None),
        analysis=None if analysis is None else check_analysis(analysis),
        frame0_symengine=frame0,
        frame0_text=texts,
    )


def analysis_from_dict(data: dict) -> Analysis:
    """The :class:`~kinerr.numeric.Analysis` of a saved workspace's numbers
    (checked first: :func:`check_analysis`)."""
    data = check_analysis(data)
    inp = data["inputs"]
    inputs = Inputs(
        q=tuple(inp["q"]),
        qd=tuple(inp["qd"]),
        qdd=tuple(inp["qdd"]),
        dq=tuple(inp["dq"]),
        parameters=tuple(inp["parameters"].items()),
        errors=tuple(inp["errors"].items()),
        g=inp["g"],
    )

    def arrays(d):
        return {k: (v if k == "rotation_angle" else np.asarray(v, dtype=float)) for k, v in d.items()}

    return Analysis(
        robot=data.get("robot", ""),
        inputs=inputs,
        gravity=data.get("gravity", False),
        nominal=arrays(data["nominal"]),
        real=arrays(data["real"]),
        delta=arrays(data["delta"]),
    )


# ------------------------------------------------------------------ reading


def read_workspace_bytes(path: str | Path) -> bytes:
    """The bytes of the workspace file at ``path``: a regular file (not
    ``/dev/zero``, a FIFO, a directory) of at most :data:`MAX_WORKSPACE_BYTES`, both
    checked before reading (:func:`kinerr.robot.read_bounded`)."""
    return read_bounded(path, "workspace", MAX_WORKSPACE_BYTES)


def _field_with_variable(field: str, variables: Mapping[str, str]) -> str:
    """``field`` with the ``.mat`` variable that holds it, if known."""
    best = ""
    for key in variables:
        if (field == key or field.startswith((key + ".", key + "["))) and len(key) > len(best):
            best = key
    return f"{field} ({variables[best]})" if best else field


def load_workspace(path: str | Path, *, keep_expressions: bool = True) -> Workspace:
    """Load a workspace written by :func:`save_workspace` (``.json`` or ``.mat``).

    Parameters
    ----------
    path : str or Path
        The file: a ``.mat`` name is read as a MATLAB data file, any other as
        JSON; a regular file of at most :data:`~kinerr.limits.MAX_WORKSPACE_BYTES`.
    keep_expressions : bool
        Keep the expressions (checked either way); False keeps only their
        texts (:func:`workspace_from_dict`), for printing a large workspace.

    Returns
    -------
    Workspace
        The robot's name and source, whether the model has gravity, ``frame0``
        (each base-frame quantity as a SymPy matrix in the model's symbols:
        angles in rad, lengths in mm; position mm, v mm/s, omega rad/s, v_dot
        mm/s^2, omega_dot rad/s^2, all in frame ``{0}``) and the saved
        analysis (inputs in deg and mm), or None.

    Raises
    ------
    KinerrError
        The file is missing, not a regular file or too large; it is not a
        kinerr workspace (not JSON or MATLAB data, no ``kinerr_workspace``
        key); or a field has the wrong type, shape or value (every field is
        checked before use, :func:`workspace_from_dict`): the message names the
        field, e.g. ``analysis.nominal.position``.
    """
    content = read_workspace_bytes(path)
    name = repr(str(path))
    variables: dict = {}
    if Path(path).suffix.lower() == ".mat":
        data, variables = read_mat(path, content, MAX_WORKSPACE_BYTES)
    else:
        try:
            data = json.loads(content.decode("utf-8-sig"), parse_int=json_int)
        except RecursionError:
            raise KinerrError(f"{name} is not a kinerr workspace: nested too deeply") from None
        except (UnicodeDecodeError, ValueError) as exc:
            raise KinerrError(f"{name} is not a kinerr workspace: {_one_line(str(exc))}") from None
        if not isinstance(data, dict) or "kinerr_workspace" not in data:
            raise KinerrError(f"{name} is not a kinerr workspace (no 'kinerr_workspace': {FORMAT_VERSION})")
    try:
        return workspace_from_dict(data, keep_expressions=keep_expressions)
    except WorkspaceError as exc:
        field = _field_with_variable(exc.field, variables)
        raise KinerrError(f"{name} is not a valid kinerr workspace: {field}: {exc.problem}") from None
