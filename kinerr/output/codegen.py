"""Generated code: the full model as one function in Python, C or MATLAB.

:func:`generate` writes one function that computes, from the joint values,
the parameters and the errors, the end effector in frame ``{0}``: position,
rotation, v, omega, v_dot, omega_dot. The common subexpressions of all
outputs are eliminated together (SymEngine ``cse``) and shared.

Units of the generated code are the model's internal ones: revolute joint
values in rad, rad/s, rad/s^2; prismatic ones and every length in mm; angle
errors in rad. Outputs: position mm, rotation (3x3), v mm/s, omega rad/s,
v_dot mm/s^2, omega_dot rad/s^2. Argument order: ``q, qd, qdd`` (n each),
``params`` (the robot's parameters in file order), ``errors`` (every error of
:func:`kinerr.numeric.evaluate.error_symbols`, joint errors first), and ``g`` (mm/s^2)
for a model derived with gravity.

* ``python``: needs only NumPy; each argument may be an array whose last axis
  holds the values, so one call evaluates many configurations.
* ``c``: C99 and libm only, a header (:func:`generate_c_header`) and a source.
* ``matlab``: a plain ``.m`` function (runs in MATLAB and GNU Octave).

Generated code never holds a number that is not finite (``numpy.nan``, ``NAN``,
``Inf``, a literal beyond 1.8e308): such a model is refused with a
:class:`~kinerr.errors.KinerrError` naming the output component
(:func:`check_finite_program`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import symengine as se
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.octave import OctaveCodePrinter

from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols
from kinerr.robot import to_sympy
from kinerr.symbolic import QUANTITIES, KinematicModel

LANGUAGES = ("python", "c", "matlab")
#: Names the generated code uses itself, and words of Python, C and MATLAB.
_RESERVED = set(QUANTITIES) | {
    "q",
    "qd",
    "qdd",
    "params",
    "errors",
    "g",
    "out",
    "zero",
    "numpy",
    "and",
    "as",
    "assert",
    "break",
    "class",
    "continue",
    "def",
    "del",
    "elif",
    "else",
    "except",
    "finally",
    "for",
    "from",
    "global",
    "if",
    "import",
    "in",
    "is",
    "lambda",
    "nonlocal",
    "not",
    "or",
    "pass",
    "raise",
    "return",
    "try",
    "while",
    "with",
    "yield",
    "None",
    "True",
    "False",
    "auto",
    "case",
    "char",
    "const",
    "default",
    "do",
    "double",
    "enum",
    "extern",
    "float",
    "goto",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "end",
    "function",
    "otherwise",
    "parfor",
    "persistent",
    "spmd",
    "endfunction",
    "sin",
    "cos",
    "tan",
    "sqrt",
    "pow",
    "exp",
    "log",
    "abs",
    "fabs",
    "atan2",
    "pi",
    "M_PI",
    "i",
    "j",
    "e",
    "y0",
    "y1",
    "yn",
    "j0",
    "j1",
    "jn",
    "gamma",
    "erf",
    "round",
    "floor",
    "ceil",
    "rem",
    "mod",
}
_SIZES = {"position": 3, "rotation": 9, "v": 3, "omega": 3, "v_dot": 3, "omega_dot": 3}


@dataclass(frozen=True)
class Program:
    """The model's outputs after common-subexpression elimination.

    ``inputs`` maps each argument group (``q, qd, qdd, params, errors`` and
    ``g``) to its symbols; ``temporaries`` are the shared subexpressions in
    evaluation order; ``outputs[name]`` the expressions of each quantity
    (row by row for rotation).
    """

    name: str
    inputs: dict
    temporaries: tuple
    outputs: dict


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
    replacements, reduced = se.cse(model.flat_outputs())
    # input names that are words of one of the three languages get a trailing "_"
    renaming = {x: se.Symbol(f"{x}_") for group in inputs.values() for x in group if str(x) in _RESERVED}
    inputs = {group: tuple(renaming.get(x, x) for x in symbols) for group, symbols in inputs.items()}
    taken = {str(x) for group in inputs.values() for x in group}
    prefix = "t"
    while any(n.startswith(prefix) and n[len(prefix) :].isdigit() for n in taken):
        prefix += "t"
    renaming.update({old: se.Symbol(f"{prefix}{k}") for k, (old, _) in enumerate(replacements)})
    temporaries = tuple((renaming[old], expr.subs(renaming)) for old, expr in replacements)
    outputs, k = {}, 0
    for name in QUANTITIES:
        outputs[name] = tuple(e.subs(renaming) for e in reduced[k : k + _SIZES[name]])
        k += _SIZES[name]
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


def _sympy(expr):
    return to_sympy(expr)


# ---------------------------------------------------------------- Python


def _python(prog: Program) -> str:
    printer = NumPyPrinter({"fully_qualified_modules": True})
    groups = list(prog.inputs)
    lines = [
        '"""Generated by kinerr: the end effector of one robot in frame {0}.',
        "",
        "Units: rad (revolute joints, angle errors), mm; outputs mm, rad/s.",
        '"""',
        "",
        "import numpy",
        "",
        "",
        f"def {prog.name}({', '.join(groups)}):",
        f'    """position, rotation, v, omega, v_dot, omega_dot from {", ".join(groups)}.',
        "",
        "    Each argument's last axis holds its values (q: n joints, ...); the",
        "    leading axes are broadcast, so arrays of configurations evaluate at once.",
        "    Returns a dict of arrays of shape (..., 3), rotation (..., 3, 3).",
        '    """',
    ]
    for group, symbols in prog.inputs.items():
        lines.append(f"    {group} = numpy.asarray({group}, dtype=float)")
        for k, symbol in enumerate(symbols):
            lines.append(f"    {symbol} = {group}[..., {k}]")
    for symbol, expr in prog.temporaries:
        lines.append(f"    {symbol} = {printer.doprint(_sympy(expr))}")
    everything = " + ".join(f"0 * {group}[..., 0]" for group in prog.inputs if prog.inputs[group])
    lines.append(f"    zero = {everything or '0.0'}")
    lines.append("    out = {}")
    for name, exprs in prog.outputs.items():
        items = ", ".join(f"zero + ({printer.doprint(_sympy(e))})" for e in exprs)
        shape = "(3, 3)" if name == "rotation" else "(3,)"
        lines.append(f"    out[{name!r}] = numpy.stack([{items}], axis=-1).reshape(zero.shape + {shape})")
    lines.append("    return out")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- C


def _c_signature(prog: Program) -> str:
    args = [f"const double {group}[{max(len(symbols), 1)}]" for group, symbols in prog.inputs.items()]
    args += [f"double {name}[{_SIZES[name]}]" for name in QUANTITIES]
    return f"void {prog.name}(" + ", ".join(args) + ")"


def generate_c_header(prog: Program) -> str:
    guard = prog.name.upper() + "_H"
    groups = ", ".join(f"{g} ({len(s)})" for g, s in prog.inputs.items())
    return "\n".join(
        [
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            "/* Generated by kinerr. The end effector in frame {0} from " + groups + ".",
            " * Units: rad (revolute joints, angle errors), mm; outputs mm, mm/s, mm/s^2,",
            " * rad/s, rad/s^2; rotation row by row. */",
            _c_signature(prog) + ";",
            "",
            f"#endif /* {guard} */",
            "",
        ]
    )


def _c(prog: Program, header_name: str | None = None) -> str:
    printer = C99CodePrinter()
    lines = [
        f"/* Generated by kinerr: {operation_count(prog)} operations after common-subexpression",
        " * elimination. C99, needs only libm. */",
        "#include <math.h>",
        f'#include "{header_name or prog.name + ".h"}"',
        "",
        "#ifndef M_PI /* not in C99 itself */",
        "#define M_PI 3.14159265358979323846",
        "#endif",
        "",
        _c_signature(prog),
        "{",
    ]
    for group, symbols in prog.inputs.items():
        lines += [f"    const double {symbol} = {group}[{k}];" for k, symbol in enumerate(symbols)]
    lines += [f"    const double {symbol} = {printer.doprint(_sympy(expr))};" for symbol, expr in prog.temporaries]
    for name, exprs in prog.outputs.items():
        lines += [f"    {name}[{k}] = {printer.doprint(_sympy(e))};" for k, e in enumerate(exprs)]
    for group, symbols in prog.inputs.items():
        if not symbols:
            lines.append(f"    (void){group};")
    lines.append("}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- MATLAB


def _matlab(prog: Program) -> str:
    printer = OctaveCodePrinter({"inline": True})
    outs = ", ".join(QUANTITIES)
    groups = ", ".join(prog.inputs)
    lines = [
        f"function [{outs}] = {prog.name}({groups})",
        f"% {prog.name.upper()} end effector in frame {{0}}, generated by kinerr.",
        "%   Units: rad (revolute joints, angle errors), mm; outputs mm, mm/s, mm/s^2,",
        "%   rad/s, rad/s^2. Vectors are returned as 3x1, rotation as 3x3.",
    ]
    for group, symbols in prog.inputs.items():
        lines += [f"  {symbol} = {group}({k + 1});" for k, symbol in enumerate(symbols)]
    lines += [f"  {symbol} = {printer.doprint(_sympy(expr))};" for symbol, expr in prog.temporaries]
    for name, exprs in prog.outputs.items():
        values = [printer.doprint(_sympy(e)) for e in exprs]
        if name == "rotation":
            rows = ["; ".join(", ".join(values[3 * r : 3 * r + 3]) for r in range(3))]
            lines.append(f"  {name} = [{rows[0]}];")
        else:
            lines.append(f"  {name} = [{'; '.join(values)}];")
    lines.append("end")
    return "\n".join(lines) + "\n"


def generate(model: KinematicModel, lang: str, header_name: str | None = None, name: str | None = None) -> str:
    """Source code of the full model in ``lang`` (``python``, ``c`` or ``matlab``).

    ``name`` is the function's name (default :func:`function_name`). For C
    this is the source file, which includes ``header_name`` (default
    ``<name>.h``); the header is :func:`generate_c_header`.
    """
    if lang not in LANGUAGES:
        raise KinerrError(f"unknown language {lang!r} (use python, c or matlab)")
    if name is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise KinerrError(f"{name!r} is not a valid function name (letters, digits and _, starting with a letter)")
    prog = program(model)
    if name is not None:
        prog = Program(name=name, inputs=prog.inputs, temporaries=prog.temporaries, outputs=prog.outputs)
    if lang == "c":
        return _c(prog, header_name)
    return {"python": _python, "matlab": _matlab}[lang](prog)
