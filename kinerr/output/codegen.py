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

The joint torques (:func:`generate_dynamics`, docs/concepts.md#the-inverse-dynamic-model-newton-euler) are one
function of their own: from ``q, qd, qdd, params, errors`` and ``g`` in
interface units (deg, deg/s, deg/s^2 for revolute joints; mm, mm/s, mm/s^2
for prismatic ones and lengths; angle parameters and errors in deg; gravity
in m/s^2 along ``-z`` of ``{0}``, 9.80665 by default), it returns
``tau_nominal`` (every error 0), ``tau_real`` and ``tau_delta = tau_nominal -
tau_real``, N m (N for prismatic joints), the common subexpressions of the
nominal and real torques shared. Rotor inertia and friction are included:
``Ia qdd + fv qd + fc sign(qd)`` with ``sign(0) = 0`` in every language.

Generated code never holds a number that is not finite (``numpy.nan``, ``NAN``,
``Inf``, a literal beyond 1.8e308): such a model is refused with a
:class:`~kinerr.errors.KinerrError` naming the output component
(:func:`check_finite_program`).
"""

from __future__ import annotations

import math
import re
import textwrap
from dataclasses import dataclass, field

import symengine as se
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.octave import OctaveCodePrinter

from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols
from kinerr.robot import to_sympy
from kinerr.symbolic import QUANTITIES, DynamicModel, KinematicModel
from kinerr.symbolic.cse import common_subexpressions, substitute_together
from kinerr.units import DEG, MM_PER_M, STANDARD_GRAVITY_SI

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
    "sign",
    "nargin",
    "tau_nominal",
    "tau_real",
    "tau_delta",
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


def _eliminated(inputs: dict, expressions: list, linear: bool = False) -> tuple[dict, tuple, list]:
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
    renaming = {x: se.Symbol(f"{x}_") for group in inputs.values() for x in group if str(x) in _RESERVED}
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
    inputs, temporaries, reduced = _eliminated(inputs, model.flat_outputs())
    outputs, k = {}, 0
    for name in QUANTITIES:
        outputs[name] = tuple(reduced[k : k + _SIZES[name]])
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


def _c_preamble(prog, header_name: str | None, elimination: str) -> list[str]:
    """The lines of a C source before its function: what it is, the includes, ``M_PI``."""
    return [
        f"/* Generated by kinerr: {operation_count(prog)} operations after common-subexpression",
        f" * {elimination} C99, needs only libm. */",
        "#include <math.h>",
        f'#include "{header_name or prog.name + ".h"}"',
        "",
        "#ifndef M_PI /* not in C99 itself */",
        "#define M_PI 3.14159265358979323846",
        "#endif",
        "",
    ]


def _c(prog: Program, header_name: str | None = None) -> str:
    printer = C99CodePrinter()
    lines = [*_c_preamble(prog, header_name, "elimination."), _c_signature(prog), "{"]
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


def _check_language(lang: str) -> None:
    if lang not in LANGUAGES:
        raise KinerrError(f"unknown language {lang!r} (use python, c or matlab)")


def _check_name(name: str) -> None:
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise KinerrError(f"{name!r} is not a valid function name (letters, digits and _, starting with a letter)")


def generate(model: KinematicModel, lang: str, header_name: str | None = None, name: str | None = None) -> str:
    """Source code of the full model in ``lang`` (``python``, ``c`` or ``matlab``).

    ``name`` is the function's name (default :func:`function_name`). For C
    this is the source file, which includes ``header_name`` (default
    ``<name>.h``); the header is :func:`generate_c_header`.
    """
    _check_language(lang)
    if name is not None:
        _check_name(name)
    prog = program(model)
    if name is not None:
        prog = Program(name=name, inputs=prog.inputs, temporaries=prog.temporaries, outputs=prog.outputs)
    if lang == "c":
        return _c(prog, header_name)
    return {"python": _python, "matlab": _matlab}[lang](prog)


# ---------------------------------------------------------------- dynamics
#
# The joint torques of a DynamicModel (docs/concepts.md#the-inverse-dynamic-model-newton-euler) as one function:
# nominal (every error 0) and real, their common subexpressions shared, and
# tau_delta = tau_nominal - tau_real. Unlike the kinematic function above,
# it takes interface units and converts them itself (the factors of
# DynamicsProgram.scales, the same as kinerr.numeric.Evaluator's).

#: What the generated dynamics returns, each of n values (N m; N for prismatic joints).
DYNAMICS_OUTPUTS = ("tau_nominal", "tau_real", "tau_delta")
#: Longer chains are eliminated in linear time (kinerr.symbolic.cse.common_subexpressions):
#: SymEngine's cse can take time exponential in the depth of a long chain's
#: graph (see kinerr.symbolic.cse); up to 40 joints it takes well under a second.
MAX_SYMENGINE_CSE_JOINTS = 60


@dataclass(frozen=True)
class DynamicsProgram(Program):
    """The joint torques of a :class:`~kinerr.symbolic.DynamicModel`, nominal
    and real, after common-subexpression elimination over both.

    ``outputs`` holds ``tau_nominal`` and ``tau_real`` (n expressions each, N m
    or N, in the model's internal units: rad, mm, mm/s^2); ``scales[group]``
    the factor of each input from the unit the generated code takes (deg,
    deg/s, deg/s^2, mm, m/s^2) to the internal one; ``units[group]`` each
    input's ``(name, unit)`` for the generated documentation.
    """

    scales: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)


def dynamics_function_name(model: DynamicModel) -> str:
    """``kinerr_<robot name>_dynamics``: ``kinerr_puma_560_dynamics``."""
    return function_name(model) + "_dynamics"


def dynamics_program(model: DynamicModel, name: str | None = None) -> DynamicsProgram:
    """The torques of ``model`` ready to print: ``tau_real`` is ``model.tau``
    (Newton-Euler plus ``Ia qdd + fv qd + fc sign(qd)``) with the errors as
    symbols, ``tau_nominal`` the same with every error set to zero; one
    common-subexpression elimination over both. Refused if a number is not
    finite (:func:`check_finite_program`)."""
    if name is not None:
        _check_name(name)
    s, robot = model.symbols, model.robot
    errors = error_symbols(model.kinematic)
    revolute = robot.joint_is_revolute()
    angles = robot.angle_parameters
    joint_scale = tuple(DEG if r else 1.0 for r in revolute)
    inputs = {
        "q": s.q,
        "qd": s.qd,
        "qdd": s.qdd,
        "params": s.params,
        "errors": tuple(e.symbol for e in errors),
        "g": (s.g,),
    }
    scales = {
        "q": joint_scale,
        "qd": joint_scale,
        "qdd": joint_scale,
        "params": tuple(DEG if p in angles else 1.0 for p in robot.parameter_names),
        "errors": tuple(e.to_internal for e in errors),
        "g": (float(MM_PER_M),),
    }
    joint_units = [("deg", "deg/s", "deg/s^2") if r else ("mm", "mm/s", "mm/s^2") for r in revolute]
    units = {
        "q": tuple((str(x), u[0]) for x, u in zip(s.q, joint_units)),
        "qd": tuple((str(x), u[1]) for x, u in zip(s.qd, joint_units)),
        "qdd": tuple((str(x), u[2]) for x, u in zip(s.qdd, joint_units)),
        "params": tuple((p, "deg" if p in angles else "mm") for p in robot.parameter_names),
        "errors": tuple((e.name, e.unit) for e in errors),
        "g": (("g", "m/s^2"),),
    }
    real = list(model.tau)
    # in one call, so that the torques keep sharing their subexpressions
    nominal = substitute_together(real, {e.symbol: se.Integer(0) for e in errors})
    inputs, temporaries, reduced = _eliminated(inputs, nominal + real, linear=robot.n > MAX_SYMENGINE_CSE_JOINTS)
    n = robot.n
    prog = DynamicsProgram(
        name=name or dynamics_function_name(model),
        inputs=inputs,
        temporaries=temporaries,
        outputs={"tau_nominal": tuple(reduced[:n]), "tau_real": tuple(reduced[n:])},
        scales=scales,
        units=units,
    )
    check_finite_program(prog, robot.name)
    return prog


def _used_symbols(prog: Program) -> set:
    used = set()
    for _, expr in prog.temporaries:
        used |= expr.free_symbols
    for exprs in prog.outputs.values():
        for expr in exprs:
            used |= expr.free_symbols
    return used


def _times(scale: float) -> str:
    return "" if scale == 1.0 else f" * {scale!r}"


def _listing(pairs) -> str:
    return ", ".join(f"{name} {unit}" for name, unit in pairs) or "none"


def _dynamics_doc(prog: DynamicsProgram) -> list[str]:
    """The generated function's documentation, as plain lines."""
    n = len(prog.inputs["q"])
    kinds = " ".join("R" if unit == "deg" else "P" for _, unit in prog.units["q"])
    text = [
        "Joint torques tau of the nominal robot (every error 0) and of the real one, N m "
        "(N for a prismatic joint), by Newton-Euler with gravity, rotor inertia and friction "
        "(Ia qdd + fv qd + fc sign(qd), sign(0) = 0) and the robot file's payload, if any, "
        "without a tool wrench; tau_delta = tau_nominal - tau_real.",
        f"q, qd, qdd: {n} values each (joints {kinds}), deg, deg/s, deg/s^2 for a revolute "
        "joint, mm, mm/s, mm/s^2 for a prismatic one.",
        f"params ({len(prog.units['params'])}, the nominal parameters): {_listing(prog.units['params'])}.",
        f"errors ({len(prog.units['errors'])}, joint errors first): {_listing(prog.units['errors'])}.",
        f"g: gravity along -z of frame {{0}}, m/s^2 ({STANDARD_GRAVITY_SI!r} when not given).",
    ]
    lines = ["Joint torques, nominal and real, of one robot (generated by kinerr).", ""]
    for paragraph in text:
        lines += textwrap.wrap(paragraph, 80, subsequent_indent="  ", break_on_hyphens=False)
    return lines


def _input_lines(prog: DynamicsProgram, read, assign) -> list[str]:
    """One line per used input: ``assign(symbol, read(group, k) + factor)``."""
    used = _used_symbols(prog)
    lines = []
    for group, symbols in prog.inputs.items():
        for k, (symbol, scale) in enumerate(zip(symbols, prog.scales[group])):
            if symbol in used:
                lines.append(assign(symbol, read(group, k) + _times(scale)))
    return lines


def _python_dynamics(prog: DynamicsProgram) -> str:
    printer = NumPyPrinter({"fully_qualified_modules": True})
    groups = [group for group in prog.inputs if group != "g"]
    doc = _dynamics_doc(prog)
    lines = [
        '"""Generated by kinerr: the joint torques of one robot, nominal and real."""',
        "",
        "import numpy",
        "",
        "",
        f"def {prog.name}({', '.join(groups)}, g={STANDARD_GRAVITY_SI!r}):",
        f'    """{doc[0]}',
        *(f"    {line}".rstrip() for line in doc[1:]),
        "",
        "    Each argument's last axis holds its values; the leading axes are",
        "    broadcast (g may be a number or an array of them), so arrays of",
        "    configurations evaluate at once. Returns a dict of arrays of shape",
        "    (..., n): tau_nominal, tau_real, tau_delta.",
        '    """',
    ]
    lines += [f"    {group} = numpy.asarray({group}, dtype=float)" for group in groups]
    lines.append("    g = numpy.asarray(g, dtype=float)")
    lines += _input_lines(
        prog,
        lambda group, k: "g" if group == "g" else f"{group}[..., {k}]",
        lambda symbol, value: f"    {symbol} = {value}",
    )
    lines += [f"    {symbol} = {printer.doprint(_sympy(expr))}" for symbol, expr in prog.temporaries]
    broadcast = [f"0 * {group}[..., 0]" for group in groups if prog.inputs[group]]
    lines.append(f"    zero = {' + '.join([*broadcast, '0 * g'])}")
    for name in DYNAMICS_OUTPUTS[:2]:
        items = ", ".join(f"zero + ({printer.doprint(_sympy(e))})" for e in prog.outputs[name])
        lines.append(f"    {name} = numpy.stack([{items}], axis=-1)")
    lines.append('    return {"tau_nominal": tau_nominal, "tau_real": tau_real, "tau_delta": tau_nominal - tau_real}')
    return "\n".join(lines) + "\n"


def _c_dynamics_signature(prog: DynamicsProgram) -> str:
    n = len(prog.inputs["q"])
    args = [f"const double {group}[{max(len(s), 1)}]" for group, s in prog.inputs.items() if group != "g"]
    args.append("double g")
    args += [f"double {name}[{n}]" for name in DYNAMICS_OUTPUTS]
    return f"void {prog.name}(" + ", ".join(args) + ")"


def generate_dynamics_c_header(prog: DynamicsProgram) -> str:
    """The C header of :func:`generate_dynamics`: the declaration, its
    documentation and ``<NAME>_STANDARD_GRAVITY`` (9.80665, m/s^2)."""
    guard = prog.name.upper() + "_H"
    doc = _dynamics_doc(prog)
    return "\n".join(
        [
            f"#ifndef {guard}",
            f"#define {guard}",
            "",
            f"/* {doc[0]}",
            *(f" * {line}".rstrip() for line in doc[1:]),
            " * Arrays are in the order listed; each output holds one value per joint. */",
            f"#define {prog.name.upper()}_STANDARD_GRAVITY {STANDARD_GRAVITY_SI!r} /* m/s^2 */",
            "",
            _c_dynamics_signature(prog) + ";",
            "",
            f"#endif /* {guard} */",
            "",
        ]
    )


def _c_dynamics(prog: DynamicsProgram, header_name: str | None = None) -> str:
    printer = C99CodePrinter()
    n = len(prog.inputs["q"])
    lines = [
        *_c_preamble(prog, header_name, "elimination (nominal and real torques together)."),
        _c_dynamics_signature(prog),
        "{",
    ]
    lines += _input_lines(
        prog,
        lambda group, k: "g" if group == "g" else f"{group}[{k}]",
        lambda symbol, value: f"    const double {symbol} = {value};",
    )
    lines += [f"    const double {symbol} = {printer.doprint(_sympy(expr))};" for symbol, expr in prog.temporaries]
    for name in DYNAMICS_OUTPUTS[:2]:
        lines += [f"    {name}[{k}] = {printer.doprint(_sympy(e))};" for k, e in enumerate(prog.outputs[name])]
    lines += [f"    tau_delta[{k}] = tau_nominal[{k}] - tau_real[{k}];" for k in range(n)]
    used = _used_symbols(prog)
    for group, symbols in prog.inputs.items():
        if not any(symbol in used for symbol in symbols):
            lines.append(f"    (void){group};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _matlab_dynamics(prog: DynamicsProgram) -> str:
    printer = OctaveCodePrinter({"inline": True})
    doc = _dynamics_doc(prog)
    lines = [
        f"function [{', '.join(DYNAMICS_OUTPUTS)}] = {prog.name}({', '.join(prog.inputs)})",
        f"% {prog.name.upper()} joint torques, nominal and real, generated by kinerr.",
        *(f"%   {line}".rstrip() for line in doc[2:]),
        "%   The outputs are n x 1; g may be left out.",
        "  if nargin < 6",
        f"    g = {STANDARD_GRAVITY_SI!r};",
        "  end",
    ]
    lines += _input_lines(
        prog,
        lambda group, k: "g" if group == "g" else f"{group}({k + 1})",
        lambda symbol, value: f"  {symbol} = {value};",
    )
    lines += [f"  {symbol} = {printer.doprint(_sympy(expr))};" for symbol, expr in prog.temporaries]
    for name in DYNAMICS_OUTPUTS[:2]:
        lines.append(f"  {name} = [{'; '.join(printer.doprint(_sympy(e)) for e in prog.outputs[name])}];")
    lines.append("  tau_delta = tau_nominal - tau_real;")
    lines.append("end")
    return "\n".join(lines) + "\n"


def render_dynamics(prog: DynamicsProgram, lang: str, header_name: str | None = None) -> str:
    """The source of ``prog`` in ``lang``; for C the source file, which
    includes ``header_name`` (default ``<name>.h``, :func:`generate_dynamics_c_header`)."""
    _check_language(lang)
    if lang == "c":
        return _c_dynamics(prog, header_name)
    return {"python": _python_dynamics, "matlab": _matlab_dynamics}[lang](prog)


def generate_dynamics(model: DynamicModel, lang: str, header_name: str | None = None, name: str | None = None) -> str:
    """Source code of the joint torques of ``model`` in ``lang`` (``python``,
    ``c`` or ``matlab``): one function of ``q, qd, qdd, params, errors`` and
    ``g`` (interface units: deg, deg/s, deg/s^2, mm, m/s^2) returning
    ``tau_nominal, tau_real, tau_delta`` (N m; N for prismatic joints).

    ``name`` is the function's name (default :func:`dynamics_function_name`).
    """
    _check_language(lang)
    return render_dynamics(dynamics_program(model, name), lang, header_name)
