"""The program of generated code: the outputs after common-subexpression
elimination, their inputs and temporaries, named safely and checked finite.

:func:`program` makes the one of a :class:`~kinerr.symbolic.KinematicModel`,
:mod:`kinerr.output.codegen.torque_program` the one of the joint torques;
the printers (:mod:`kinerr.output.codegen.kinematic`,
:mod:`kinerr.output.codegen.torque_printers`) write a program in a language.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import symengine as se

from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols
from kinerr.symbolic import QUANTITIES, KinematicModel
from kinerr.symbolic.cse import common_subexpressions

from .reserved import RESERVED

LANGUAGES = ("python", "c", "matlab")
#: Values of each output quantity of the kinematic program (rotation row by row).
SIZES = {"position": 3, "rotation": 9, "v": 3, "omega": 3, "v_dot": 3, "omega_dot": 3}


@dataclass(frozen=True)
class Program:
    """The model's outputs after common-subexpression elimination.

    ``inputs`` maps each argument group (``q, qd, qdd, params, errors`` and
    ``g``) to its symbols; ``temporaries`` are the shared subexpressions in
    evaluation order; ``outputs[name]`` the expressions of each quantity
    (row by row for rotation), in the model's internal units. The generated
    code multiplies input ``k`` of ``group`` by ``scales[group][k]`` as it
    reads it (from the code's units to the internal ones) and each value of
    output ``name`` by ``output_scales[name]`` (back); a group or output not
    listed is taken as it is. ``angle_unit`` (``"deg"`` or ``"rad"``) is the
    unit of the code's angles, for its documentation.
    """

    name: str
    inputs: dict
    temporaries: tuple
    outputs: dict
    scales: dict = field(default_factory=dict)
    output_scales: dict = field(default_factory=dict)
    angle_unit: str = "rad"


#: The units of angles the generated code may take: the interface's (default) or radians.
ANGLE_UNITS = ("deg", "rad")


def check_angle_unit(angles: str) -> None:
    """Refuse an angle unit other than :data:`ANGLE_UNITS`."""
    if angles not in ANGLE_UNITS:
        raise KinerrError(f"unknown angle unit {angles!r} for generated code (use deg or rad)")


def function_name(model: KinematicModel) -> str:
    """``kinerr_<robot name>`` as an identifier: ``kinerr_fanuc_lr_mate_100ib``."""
    return "kinerr_" + re.sub(r"\W", "_", model.robot.name).strip("_").lower()


_NOT_FINITE = (se.nan, se.oo, -se.oo, se.zoo)


def _non_finite_number(expr):
    """A number in ``expr`` that no double holds (NaN, an infinity, a magnitude
    beyond 1.8e308, a complex number), or None."""
    for number in expr.atoms(se.Number):
        if number in _NOT_FINITE:
            return number
        try:
            value = float(number)
        except (OverflowError, RuntimeError, TypeError, ValueError):
            return number
        if not math.isfinite(value):
            return number
    return None


def _component(name: str, j: int) -> str:
    return f"{name}[{j // 3}][{j % 3}]" if name == "rotation" else f"{name}[{j}]"


def check_finite_program(prog: Program, robot_name: str) -> None:
    """Refuse a program that holds a number that is not finite: generated code
    never holds a ``nan`` or ``inf`` literal (Python ``numpy.nan``, C ``NAN``,
    MATLAB ``NaN``) nor a number no double holds. Raises :class:`KinerrError`
    naming the first output component that uses it.

    Checked after common-subexpression elimination, where each shared part is
    looked at once (on the full expressions this would take longer than the
    elimination itself)."""
    bad_temporaries = {}
    for symbol, expr in prog.temporaries:
        bad = _non_finite_number(expr)
        if bad is not None:
            bad_temporaries[symbol] = bad
    defined = dict(prog.temporaries)
    for name, exprs in prog.outputs.items():
        for j, expr in enumerate(exprs):
            bad = _non_finite_number(expr)
            if bad is None and bad_temporaries:
                # the temporaries this component uses, directly or through others
                seen, stack = set(), list(expr.free_symbols)
                while stack and bad is None:
                    symbol = stack.pop()
                    if symbol in seen or symbol not in defined:
                        continue
                    seen.add(symbol)
                    bad = bad_temporaries.get(symbol)
                    stack.extend(defined[symbol].free_symbols)
            if bad is not None:
                shown = str(bad) if len(str(bad)) <= 40 else f"a number of {len(str(bad))} digits"
                raise KinerrError(
                    f"cannot generate code for {robot_name}: {_component(name, j)} holds {shown}, not a finite "
                    "number (a robot value too large for double precision, or a cell that divides by zero)"
                )
    if bad_temporaries:  # used by no output (cannot happen after elimination, but never written)
        bad = next(iter(bad_temporaries.values()))
        raise KinerrError(f"cannot generate code for {robot_name}: a subexpression holds {bad}, not a finite number")


def eliminated(inputs: dict, expressions: list, linear: bool = False) -> tuple[dict, tuple, list]:
    """Common-subexpression elimination (SymEngine ``cse``, or with ``linear``
    :func:`kinerr.symbolic.cse.common_subexpressions`, linear in the size of the
    graph) over ``expressions``, names made safe: input symbols that are words
    of one of the three languages get a trailing ``_``; the temporaries are
    ``t0, t1, ...`` (``tt0, ...`` if an input is already named so). Returns the
    renamed inputs, the temporaries ``(symbol, expression)`` in evaluation order
    and the reduced expressions."""
    if linear:
        replacements, reduced = common_subexpressions(expressions, prefix="_kinerr_codegen_t", max_depth=10**9)
    else:
        replacements, reduced = se.cse(expressions)
    renaming = {x: se.Symbol(f"{x}_") for group in inputs.values() for x in group if str(x) in RESERVED}
    inputs = {group: tuple(renaming.get(x, x) for x in symbols) for group, symbols in inputs.items()}
    taken = {str(x) for group in inputs.values() for x in group}
    prefix = "t"
    while any(n.startswith(prefix) and n[len(prefix) :].isdigit() for n in taken):
        prefix += "t"
    renaming.update({old: se.Symbol(f"{prefix}{k}") for k, (old, _) in enumerate(replacements)})
    temporaries = tuple((renaming[old], expr.subs(renaming)) for old, expr in replacements)
    return inputs, temporaries, [e.subs(renaming) for e in reduced]


def program(model: KinematicModel) -> Program:
    """Common-subexpression elimination over all outputs of ``model``; refused
    if they hold a number that is not finite (:func:`check_finite_program`)."""
    s = model.symbols
    inputs = {
        "q": s.q,
        "qd": s.qd,
        "qdd": s.qdd,
        "params": s.params,
        "errors": tuple(e.symbol for e in error_symbols(model)),
    }
    if model.gravity:
        inputs["g"] = (s.g,)
    inputs, temporaries, reduced = eliminated(inputs, model.flat_outputs())
    outputs, k = {}, 0
    for name in QUANTITIES:
        outputs[name] = tuple(reduced[k : k + SIZES[name]])
        k += SIZES[name]
    prog = Program(name=function_name(model), inputs=inputs, temporaries=temporaries, outputs=outputs)
    check_finite_program(prog, model.robot.name)
    return prog


def operation_count(prog: Program) -> int:
    """Arithmetic operations of the program: ``k - 1`` for a sum or product of
    ``k`` terms, one for each power or function call."""
    total = 0
    stack = [e for _, e in prog.temporaries] + [e for exprs in prog.outputs.values() for e in exprs]
    while stack:
        e = stack.pop()
        args = e.args
        if not args:
            continue
        total += len(args) - 1 if isinstance(e, (se.Add, se.Mul)) else 1
        stack.extend(args)
    return total


def check_language(lang: str) -> None:
    if lang not in LANGUAGES:
        raise KinerrError(f"unknown language {lang!r} (use python, c or matlab)")


def check_name(name: str) -> None:
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise KinerrError(f"{name!r} is not a valid function name (letters, digits and _, starting with a letter)")
