"""The C99 source of the column kernel: the model's program in a fixed driver.

:func:`c_source` prints the common-subexpression program of a model's outputs
(:func:`kinerr.symbolic.cse.common_subexpressions`, each definition by
:func:`kinerr.numeric.cprint.c_expression`) as the body of a loop over
**columns** (structure of arrays): rows are taken :data:`BLOCK_ROWS` at a
time, and in a loop ``for (i = 0; i < BLOCK_ROWS; ++i)`` marked ``#pragma omp
simd`` every temporary is a local ``double`` computed from the input columns
``x[k * xc + i]``, every output written to its group's ``o[j * oc + i]``. The
compiler turns the loop into SIMD code; ``sin``, ``cos`` (and ``atan2`` from
glibc 2.35) are declared ``#pragma omp declare simd`` so that it calls glibc's
vector versions (libmvec, accurate to a few ulp). The kernel reads the
caller's columns by pointer and stride (a stride of 0: one value for every
row) and can, in the same pass, evaluate the outputs a second time with some
arguments at 0 (the nominal model) and further expressions of both (deltas,
norms).

The fixed part of the source (the block loop, the reading of pointers and
strides, the entry point ``kinerr_columns``) is the template
``kinerr/numeric/kernel.c.in`` (:data:`TEMPLATE`, read with
:mod:`importlib.resources`); only the lines generated from the model fill it
(:func:`fill_template`).

Numbers. Every row is computed by the same vector code, whatever the number
of rows, the thread count or the layout: the last, partial block is padded
(copies of its last row), so a row's result never depends on where it falls,
and a NaN stays in its row. Equation, frames, units: the kernel computes
exactly the model's expressions (docs/concepts.md#the-direct-kinematic-model
for the kinematics, docs/concepts.md#the-inverse-dynamic-model-newton-euler
for the torques), frame ``{0}``, the internal units of
:class:`kinerr.numeric.Evaluator` (rad, mm, s).
"""

from __future__ import annotations

import functools
import platform
import re
import sys
from collections.abc import Sequence
from importlib import resources
from string import Template

import symengine as se

from kinerr.errors import KinerrError
from kinerr.robot import to_symengine
from kinerr.symbolic.cse import common_subexpressions

from .cprint import c_expression, c_number

#: Rows computed by one pass of the vector loop: a multiple of every SIMD
#: width (2 with SSE2, 4 with AVX2, 8 with AVX-512), small enough that a
#: block's columns stay in the first-level cache.
BLOCK_ROWS = 64
#: The kernel's entry point.
KERNEL_NAME = "kinerr_columns"
#: The fixed C text of the kernel, a file of this package: ``${name}``
#: placeholders (:class:`string.Template`); a line that is only ``${name}``
#: takes a list of generated lines (none or more).
TEMPLATE = "kernel.c.in"
#: Functions declared ``#pragma omp declare simd`` where glibc's libmvec has them.
_VECTOR_MATH = ("sin", "cos")
_INDENT = " " * 8  # the statements of the vector loop
_BLOCK_LINE = re.compile(r"^\$\{(\w+)\}$")


@functools.cache
def template_text() -> str:
    """The text of :data:`TEMPLATE`, read from the installed package."""
    return resources.files(__package__).joinpath(TEMPLATE).read_text(encoding="utf-8")


def fill_template(values: dict, blocks: dict) -> str:
    """:data:`TEMPLATE` with its placeholders filled: a line that is only
    ``${name}`` with the lines ``blocks[name]`` (a list, maybe empty), any
    other ``${name}`` with the text ``values[name]``. Generated text is never
    read as a template. Raises :class:`KeyError` for a placeholder without a
    value."""
    out = []
    for line in template_text().split("\n"):
        block = _BLOCK_LINE.match(line)
        if block:
            out.extend(blocks[block.group(1)])
        else:
            out.append(Template(line).substitute(values))
    return "\n".join(out)


def _glibc_version() -> tuple[int, int] | None:
    """glibc's version on x86-64 Linux (where libmvec exists), else None."""
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return None
    library, version = platform.libc_ver()
    try:
        major, minor = (int(p) for p in version.split(".")[:2])
    except ValueError:
        return None
    return (major, minor) if library == "glibc" else None


def vector_math_available() -> bool:
    """glibc's libmvec: x86-64 Linux with glibc 2.22 or later."""
    version = _glibc_version()
    return version is not None and version >= (2, 22)


def _vector_functions() -> list[tuple[str, int]]:
    """The functions declared ``#pragma omp declare simd`` (name, number of
    arguments): sin and cos from glibc 2.22, atan2 from 2.35 (libmvec's)."""
    version = _glibc_version() or (0, 0)
    out = [(name, 1) for name in _VECTOR_MATH]
    if version >= (2, 35):
        out.append(("atan2", 2))
    return out


def real_output(j: int) -> se.Symbol:
    """The symbol standing for output ``j`` of the program (errors as given) in
    the ``extra`` expressions of :func:`c_source`."""
    return se.Symbol(f"kinerr_r{j}")


def nominal_output(j: int) -> se.Symbol:
    """The symbol standing for output ``j`` of the nominal program (the
    ``zero`` arguments at 0) in the ``extra`` expressions of :func:`c_source`."""
    return se.Symbol(f"kinerr_n{j}")


def _program(outputs, prefix: str, leaf) -> tuple[list[str], list[str]]:
    """The common-subexpression program of ``outputs``: its C lines (each
    temporary ``<prefix>k`` a ``const double``) and each output as a C expression."""
    replacements, reduced = common_subexpressions(outputs, prefix=prefix, leaf=leaf)
    lines = [f"{_INDENT}const double {symbol} = {c_expression(e)};" for symbol, e in replacements]
    return lines, [c_expression(e) for e in reduced]


def _assign(results: list[str], name: str, declare: bool) -> list[str]:
    """Output ``j`` assigned to ``<name>j`` (declared ``const double`` there if ``declare``)."""
    kind = "const double " if declare else ""
    return [f"{_INDENT}{kind}{name}{j} = {e};" for j, e in enumerate(results)]


def _input(k: int) -> str:
    """Argument ``k`` of row ``i`` in the block: one base pointer for all the
    columns (a pointer per column would not fit the registers of the vector loop)."""
    return f"x[{k} * xc + i]"


def _loads(used, scales, affine: dict, zero: Sequence[int] = ()) -> list[str]:
    """The arguments ``kinerr_a<k>`` the program reads, units converted
    (``scales``), raw numbers made samples (``affine``), those of ``zero`` at 0."""
    out = []
    for k in sorted(used):
        if k in zero:
            out.append(f"{_INDENT}const double kinerr_a{k} = 0.0;")
            continue
        scale = "" if scales[k] == 1.0 else f" * {c_number(se.RealDouble(scales[k]))}"
        value = _input(k)
        if k in affine:
            a, b = affine[k]
            value = f"({_input(k)} * {_input(a)} + {_input(b)})"
        out.append(f"{_INDENT}const double kinerr_a{k} = {value}{scale};")
    return out


def _groups(m: int, nominal: bool, n_extra: int) -> list[tuple[int, int]]:
    """The output groups (real, nominal, extra) that are not empty, as
    ``(first column, size)``: each written from one base pointer (output
    ``j`` of group ``g`` of row ``i`` at ``o<g>[j * oc<g> + i]``)."""
    groups, first = [], 0
    for size in (m, m if nominal else 0, n_extra):
        if size:
            groups.append((first, size))
        first += size
    return groups


def _declarations(vector_math: bool) -> list[str]:
    out = []
    if vector_math:
        for function, arity in _vector_functions():
            parameters = ", ".join(["double"] * arity)
            out += ["#pragma omp declare simd notinbranch", f"extern double {function}({parameters});"]
    return out


def _driver(body: list[str], groups: list[tuple[int, int]], n_args: int, vector_math: bool) -> str:
    """The whole source: :data:`TEMPLATE` around the loop's ``body``, with the
    lines of each output group."""
    b = BLOCK_ROWS
    n_out = sum(size for _, size in groups)
    stores = [
        line
        for g, (first, size) in enumerate(groups)
        for line in (
            f"        if (!direct{g}) {{",
            f"            for (long k = {first}; k < {first + size}; ++k) {{",
            "                if (o[k] == NULL) continue;",
            "                double *to = o[k] + s * os[k];",
            f"                for (long i = 0; i < m; ++i) to[i * os[k]] = ob[k * {b} + i];",
            "            }",
            "        }",
        )
    ]
    values = {
        "name": KERNEL_NAME,
        "rows": b,
        "n_args": n_args,
        "input_buffer": max(n_args, 1) * b,
        "output_buffer": max(n_out, 1) * b,
        "block_outputs": ", ".join(f"double *restrict o{g}, long oc{g}" for g in range(len(groups))),
        "block_call": ",\n".join(
            f"                     direct{g} ? o[{first}] + s : ob + {first * b}, direct{g} ? step{g} : {b}"
            for g, (first, _) in enumerate(groups)
        ),
    }
    blocks = {
        "declarations": _declarations(vector_math),
        "body": body,
        "group_steps": [
            f"    const long step{g} = kinerr_step({size}, o + {first}, os + {first});"
            for g, (first, size) in enumerate(groups)
        ],
        "group_direct": [f"        const int direct{g} = step{g} != 0 && m == {b};" for g in range(len(groups))],
        "group_stores": stores,
    }
    return fill_template(values, blocks)


def c_source(
    args: Sequence,
    outputs: Sequence,
    vector_math: bool | None = None,
    *,
    scales: Sequence[float] | None = None,
    zero: Sequence[int] = (),
    extra: Sequence = (),
    affine: dict | None = None,
) -> str:
    """The C99 source of the column kernel of ``outputs`` in ``args``.

    The kernel's output columns are ``outputs`` (column ``j``); if ``zero``
    (indices of ``args``) is given, then the same outputs with those arguments
    at 0 (the **nominal** program: columns ``m + j``, ``m = len(outputs)``);
    then the ``extra`` expressions, in the arguments and the symbols
    :func:`real_output` ``(j)`` and :func:`nominal_output` ``(j)`` (deltas,
    norms, angles computed in the same pass). Argument ``k`` enters the
    programs as ``scales[k] * x_k`` (units converted in the kernel: the same
    double product as NumPy's), or, if ``affine[k] = (a, b)``, as
    ``scales[k] * (x_k * x_a + x_b)`` (raw random numbers turned into samples
    in the kernel: ``low + (high - low) u`` as NumPy's ``uniform``, the
    same operations and roundings).

    ``int kinerr_columns(long start, long stop, const double *const *x, const
    long *xs, double *const *o, const long *os)`` evaluates rows
    ``start..stop-1``: argument ``k`` of row ``i`` is ``x[k][i * xs[k]]``
    (``xs[k] == 0``: one value for every row), output ``k`` of row ``i`` goes
    to ``o[k][i * os[k]]``, or nowhere if ``o[k]`` is NULL (strides in
    doubles). It returns 0, or -1 if it could not allocate its block buffers.

    Parameters
    ----------
    args : sequence of symengine.Symbol
        The arguments, in the order of the input columns.
    outputs, extra : sequence of expressions
        SymEngine (or SymPy) expressions; ``extra`` may also use
        :func:`real_output` and :func:`nominal_output`.
    vector_math : bool, optional
        Declare libmvec's vector functions (default: where glibc has them).
    scales, zero, affine :
        See above.

    Returns
    -------
    str
        The source, ending with a newline.

    Raises
    ------
    kinerr.numeric.cprint.NotCompilable
        An expression that has no C form.
    KinerrError
        A symbol that is not among ``args``, or ``len(scales) != len(args)``.

    >>> x, y = se.symbols("x y")
    >>> [line.strip() for line in c_source([x, y], [se.sin(x) * y]).splitlines() if "o0[0 * oc0" in line]
    ['o0[0 * oc0 + i] = kinerr_r0;']
    """
    args, outputs = list(args), [to_symengine(e) for e in outputs]
    extra = [to_symengine(e) for e in extra]
    if vector_math is None:
        vector_math = vector_math_available()
    scales = [1.0] * len(args) if scales is None else [float(s) for s in scales]
    if len(scales) != len(args):
        raise KinerrError(f"{len(scales)} scales for {len(args)} arguments")
    index = {a: k for k, a in enumerate(args)}
    zero = sorted({int(k) for k in zero})
    affine = {int(k): (int(a), int(b)) for k, (a, b) in (affine or {}).items()}
    used = set()
    m = len(outputs)
    program_symbols = {real_output(j) for j in range(m)}
    if zero:
        program_symbols |= {nominal_output(j) for j in range(m)}

    def leaf(x, in_extra=False):
        if isinstance(x, se.Symbol):
            if in_extra and x in program_symbols:
                return x
            if x not in index:
                raise KinerrError(f"cannot evaluate the model: {x} is not among its arguments")
            used.add(index[x])
            return se.Symbol(f"kinerr_a{index[x]}")
        return x

    temporaries, results = _program(outputs, "kinerr_t", leaf)
    extra_lines = []
    if extra:
        extra_temporaries, extra_results = _program(extra, "kinerr_v", lambda x: leaf(x, in_extra=True))
        extra_lines = extra_temporaries + _assign(extra_results, "kinerr_e", declare=True)
    for k in list(used):
        if k in affine:
            used.update(affine[k])
    if zero:
        # The nominal program is the same program with the zero arguments at
        # 0.0, in a C scope of its own, not a simplified one: the compiler
        # folds only what IEEE arithmetic allows, so that a real row with those
        # arguments at 0 gives the nominal row bit for bit (delta exactly 0).
        body = [f"{_INDENT}double kinerr_r{j}, kinerr_n{j};" for j in range(m)]
        body += [f"{_INDENT}{{", *_loads(used, scales, affine), *temporaries, *_assign(results, "kinerr_r", False)]
        body += [f"{_INDENT}}}", f"{_INDENT}{{", *_loads(used, scales, affine, zero), *temporaries]
        body += [*_assign(results, "kinerr_n", False), f"{_INDENT}}}"]
        body += _loads(used, scales, affine) if extra else []
    else:
        body = _loads(used, scales, affine) + temporaries + _assign(results, "kinerr_r", True)
    columns = [f"kinerr_r{j}" for j in range(m)]
    columns += [f"kinerr_n{j}" for j in range(m)] if zero else []
    columns += [f"kinerr_e{j}" for j in range(len(extra))]
    groups = _groups(m, bool(zero), len(extra))
    body += extra_lines
    for g, (first, size) in enumerate(groups):
        body += [f"{_INDENT}o{g}[{j} * oc{g} + i] = {columns[first + j]};" for j in range(size)]
    return _driver(body, groups, len(args), vector_math)
