"""Denavit-Hartenberg tables: reading them and converting them to the core's chain.

Two conventions, each a product of four elementary transforms per row
(``Rot``/``Trans`` about/along the named axis of the current frame, applied
left to right):

* **standard** (Denavit-Hartenberg as in Spong, Paul, Corke's toolbox; the
  TOML key ``[[dh]]``), row ``i`` = the location of DH frame ``i`` in ``i-1``::

      A_i = Rot(z, theta_i) Trans(z, d_i) Trans(x, a_i) Rot(x, alpha_i)

* **modified** (Craig's and Khalil-Kleinfinger's; the key ``[[modified_dh]]``),
  row ``i`` holds Craig's ``alpha_{i-1}, a_{i-1}, theta_i, d_i``::

      A_i = Rot(x, alpha_{i-1}) Trans(x, a_{i-1}) Rot(z, theta_i) Trans(z, d_i)

  with, in the ``"dh"`` error model, Hayati's extra rotation in front of rows
  whose axis is nearly parallel to the previous one (``|sin alpha_{i-1}| <=
  sin 1 deg``): ``Rot(y, beta_i)`` with nominal ``beta_i = 0`` (Khalil's form
  ``Rot(y, beta) Rot(x, alpha) Trans(x, a) Rot(z, theta) Trans(z, d)``).

The joint variable ``q_i + dq_i`` is added to ``theta_i`` (revolute) or
``d_i`` (prismatic). Angles in the file are degrees, lengths mm.

Conversion to the core's location matrices ``T(i-1,i) = Fixed_i Motion_i``
(motion about or along ``z``, last): rotations about and translations along
the same axis commute, so ``Rot(z, theta + q) Trans(z, d) = Rot(z, theta)
Trans(z, d) Rot(z, q)``. Hence

* modified: ``Fixed_i = [Rot(y, beta_i)] Rot(x, alpha_{i-1}) Trans(x, a_{i-1})
  Rot(z, theta_i) Trans(z, d_i)``, and the tool is the ``[tool]`` transform;
* standard: ``Fixed_i = Trans(x, a_{i-1}) Rot(x, alpha_{i-1}) Rot(z, theta_i)
  Trans(z, d_i)`` (the ``a, alpha`` of row ``i-1``, none for ``i = 1``), and
  the tool is ``Trans(x, a_n) Rot(x, alpha_n)`` followed by the ``[tool]``
  transform.

So frame ``{i}`` of kinerr is the DH frame in which joint ``i``'s axis is
``z``: DH frame ``i-1`` of the standard convention turned by ``q_i``, and
Craig's frame ``i`` of the modified one. ``T(0,n+1)`` equals the product of
the DH matrices times the tool transform.

Both are fixed to link ``i``. The standard DH link frame ``i`` (in which
published inertial data of a standard DH table are given, Corke's toolbox
for one) sits in kinerr's ``{i}`` at ``Trans(x, a_i) Rot(x, alpha_i)``
(:func:`link_frame`, at the nominal ``a_i``, ``alpha_i``: the link's mass
moves with ``{i}``); in the modified convention the two frames are the same.

Errors of the cells (used only by the ``"dh"`` error model), by row ``i``:
``dtheta<i>`` (prismatic joints), ``dd<i>`` (revolute joints), ``da<i>``,
``dalpha<i>`` and, modified only, ``dbeta<i>``. The cell that carries the
joint variable has no error of its own: its error is the joint error ``dq<i>``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass

import symengine as se

from kinerr.errors import KinerrError

from .description import Step, StepKind
from .expr import cell_value, exact_number, is_finite_number, nominal_value, parse_expression, to_symengine

#: Columns of a DH row, in the order the convention applies them.
COLUMNS = {"standard": ("theta", "d", "a", "alpha"), "modified": ("alpha", "a", "theta", "d")}
#: The TOML key of each convention's table.
TABLE_KEYS = {"dh": "standard", "modified_dh": "modified"}
_ROW_KEYS = {"type", "name", "theta", "d", "a", "alpha", "limits", "inertial"}  # read by kinerr.robot.schema
_ANGLE_COLUMNS = ("theta", "alpha")
#: Consecutive axes closer to parallel than this get Hayati's beta (modified DH).
NEARLY_PARALLEL_DEG = 1.0
#: An angle cell is expanded (to convert degrees to radians): at most this many terms.
MAX_EXPANDED_TERMS = 10_000

_X, _Y, _Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


class Convention(enum.Enum):
    STANDARD = "standard"
    MODIFIED = "modified"


@dataclass(frozen=True)
class DHRow:
    """One row, values internal: lengths mm, angles rad, in the parameter symbols."""

    revolute: bool
    theta: se.Basic
    d: se.Basic
    a: se.Basic
    alpha: se.Basic
    name: str | None = None


@dataclass(frozen=True)
class DHTable:
    convention: Convention
    rows: tuple


def table_in(data: Mapping, source: str) -> tuple[str, list] | None:
    """The (key, rows) of the DH table in the robot file data, or None.

    Raises when both a DH table and ``[[joints]]`` (or both DH forms) are given."""
    present = [key for key in TABLE_KEYS if key in data]
    if len(present) > 1:
        raise KinerrError(f"{source}: give one chain: both [[dh]] and [[modified_dh]] are present")
    if not present:
        return None
    if "joints" in data:
        raise KinerrError(f"{source}: give one chain: both [[{present[0]}]] and [[joints]] are present")
    rows = data[present[0]]
    if not isinstance(rows, list) or not rows or not all(isinstance(r, Mapping) for r in rows):
        raise KinerrError(f"{source}: {present[0]}: expected at least one [[{present[0]}]] row table")
    return present[0], rows


def _expanded_terms(expr: se.Basic, cap: int = 10 * MAX_EXPANDED_TERMS) -> int:
    """An upper bound (at most ``cap``) on the number of terms of ``se.expand(expr)``."""
    if isinstance(expr, se.Add):
        return min(cap, sum(_expanded_terms(a, cap) for a in expr.args))
    if isinstance(expr, se.Mul):
        return min(cap, math.prod(_expanded_terms(a, cap) for a in expr.args))
    if isinstance(expr, se.Pow) and isinstance(expr.args[1], se.Integer):
        terms, n = _expanded_terms(expr.args[0], cap), abs(int(expr.args[1]))
        return min(cap, math.comb(terms + n - 1, n))  # monomials of degree n in `terms` terms
    return 1


def _cell(row: Mapping, column: str, symbols: Mapping, where: str, values: Mapping | None = None) -> se.Basic:
    if column not in row:
        raise KinerrError(f"{where}: column {column!r} is missing (a row needs theta, d, a, alpha)")
    value = row[column]
    angle = column in _ANGLE_COLUMNS
    if isinstance(value, str):
        try:
            expr = parse_expression(value, symbols)
            if values is not None:
                nominal_value(expr, values, value)  # file units (deg, mm), as the text
        except KinerrError as exc:
            raise KinerrError(f"{where}: {column}: {exc}") from None
        if angle:
            # the text is in degrees and so are its parameters; inside, a symbol p
            # stands for radians: deg = p*180/pi, and rad = deg*pi/180
            degrees = expr.subs({s: s * 180 / se.pi for s in expr.free_symbols})
            if _expanded_terms(degrees) > MAX_EXPANDED_TERMS:
                raise KinerrError(
                    f"{where}: {column}: {value[:60]!r}: too large once expanded "
                    f"(more than {MAX_EXPANDED_TERMS:,} terms)"
                )
        if values is not None:
            try:
                cell_value(expr, values, value)  # and within the range of every cell
            except KinerrError as exc:
                raise KinerrError(f"{where}: {column}: {exc}") from None
        return se.expand(degrees * se.pi / 180) if angle else expr
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KinerrError(f"{where}: {column}: {value!r} is not a number or an expression")
    if not is_finite_number(value):
        shown = repr(value) if isinstance(value, float) else "the integer"
        raise KinerrError(f"{where}: {column}: {shown} is not a finite number")
    number = exact_number(value)
    return number * se.pi / 180 if angle else number


def read_table(
    key: str, rows: list, symbols: Mapping, source: str, values: Mapping[str, float] | None = None
) -> tuple[DHTable, set, set]:
    """Read the rows; returns the table and the parameter names used in angle
    cells and in length cells. With the nominal parameter ``values`` (file
    units), every expression cell must be finite and real there."""
    convention = Convention(TABLE_KEYS[key])
    out, angle_names, length_names = [], set(), set()
    for i, row in enumerate(rows, start=1):
        where = f"{source}: {key} row {i}"
        unknown = sorted(set(row) - _ROW_KEYS)
        if unknown:
            raise KinerrError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(_ROW_KEYS))})")
        jtype = row.get("type", "revolute")
        if jtype not in ("revolute", "prismatic"):
            raise KinerrError(f"{where}: unknown joint type {jtype!r} (use revolute or prismatic)")
        cells = {c: _cell(row, c, symbols, where, values) for c in COLUMNS[convention.value]}
        for column, value in cells.items():
            names = {str(s) for s in value.free_symbols}
            (angle_names if column in _ANGLE_COLUMNS else length_names).update(names)
        name = row.get("name")
        if name is not None and not isinstance(name, str):
            raise KinerrError(f"{where}: name: expected a string")
        out.append(DHRow(revolute=jtype == "revolute", name=name, **cells))
    return DHTable(convention, tuple(out)), angle_names, length_names


def _nominal(value: se.Basic, nominal: Mapping) -> float:
    return float(to_symengine(value).subs(nominal))


def nearly_parallel(alpha: se.Basic, nominal: Mapping) -> bool:
    """Whether a row's ``alpha`` (rad) makes its axis nearly parallel to the previous one."""
    return abs(math.sin(_nominal(alpha, nominal))) <= math.sin(math.radians(NEARLY_PARALLEL_DEG))


def fixed_steps(table: DHTable, i: int, nominal: Mapping) -> tuple:
    """The elementary steps of ``Fixed_i`` (1-based ``i``), see the module docstring.

    ``nominal`` maps parameter symbols to nominal values (for the beta test)."""
    rot, trans = StepKind.ROTATION, StepKind.TRANSLATION
    row = table.rows[i - 1]
    z_steps = (
        Step(rot, _Z, row.theta, None if row.revolute else f"dtheta{i}"),
        Step(trans, _Z, row.d, f"dd{i}" if row.revolute else None),
    )
    if table.convention is Convention.MODIFIED:
        beta = (Step(rot, _Y, se.Integer(0), f"dbeta{i}"),) if nearly_parallel(row.alpha, nominal) else ()
        return (*beta, Step(rot, _X, row.alpha, f"dalpha{i}"), Step(trans, _X, row.a, f"da{i}"), *z_steps)
    if i == 1:
        return z_steps
    return x_steps(table, i - 1) + z_steps


def x_steps(table: DHTable, i: int) -> tuple:
    """``Trans(x, a_i) Rot(x, alpha_i)`` of standard row ``i``."""
    row = table.rows[i - 1]
    return (Step(StepKind.TRANSLATION, _X, row.a, f"da{i}"), Step(StepKind.ROTATION, _X, row.alpha, f"dalpha{i}"))


def link_frame(table: DHTable, i: int) -> tuple[se.Matrix, se.Matrix]:
    """``(R, p)``: the convention's link frame ``i`` (1-based) in kinerr's frame
    ``{i}``, nominal and exact; ``R = Rot(x, alpha_i)`` and ``p = (a_i, 0, 0)``
    (mm) for a standard row, the identity for a modified one (module docstring)."""
    if table.convention is Convention.MODIFIED:
        return se.eye(3), se.zeros(3, 1)
    row = table.rows[i - 1]
    c, s = se.cos(row.alpha), se.sin(row.alpha)
    return se.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]]), se.Matrix([row.a, 0, 0])


def tool_steps(table: DHTable) -> tuple:
    """Steps in front of the ``[tool]`` transform: the last row's ``a, alpha``
    (standard), none (modified)."""
    if table.convention is Convention.MODIFIED:
        return ()
    return x_steps(table, len(table.rows))


def error_units(table: DHTable, nominal: Mapping) -> tuple[tuple[str, str], ...]:
    """(name, unit) of every DH error, by row, in the order theta, d, a, alpha, beta."""
    out = []
    for i, row in enumerate(table.rows, start=1):
        out.append((f"dd{i}", "mm") if row.revolute else (f"dtheta{i}", "deg"))
        out += [(f"da{i}", "mm"), (f"dalpha{i}", "deg")]
        if table.convention is Convention.MODIFIED and nearly_parallel(row.alpha, nominal):
            out.append((f"dbeta{i}", "deg"))
    return tuple(out)
