"""The C99 source of the column kernel: the model's program in a fixed driver.

:func:`c_source` prints the common-subexpression program of a model's outputs
(:func:`kinerr.symbolic.cse.common_subexpressions`, each definition by
:func:`kinerr.numeric.cprint.c_expression`) as the body of a loop over
**columns** (structure of arrays): rows are taken :data:`BLOCK_ROWS` at a
time, and in loops ``for (i = 0; i < VECTOR_ROWS; ++i)`` marked ``#pragma omp
simd`` (over the block, :data:`VECTOR_ROWS` rows at a time) every temporary is
a local ``double`` computed from the input columns ``x[k * xc + i]``, every
output written to its group's ``o[j * oc + i]``. The compiler turns the loops
into SIMD code; ``sin``, ``cos`` (and ``atan2`` from glibc 2.35) are declared
``#pragma omp declare simd`` so that it calls glibc's vector versions
(libmvec, accurate to a few ulp). The kernel reads the caller's columns by
pointer and stride (a stride of 0: one value for every row) and can, in the
same pass, evaluate the nominal model (the outputs with some arguments, the
errors, substituted by 0 before the common subexpressions: a smaller program
of its own) and further expressions of both (deltas, norms).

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
from kinerr.symbolic.cse import common_subexpressions, substitute_together

from .cprint import c_expression, c_number

#: Rows computed by one pass of a vector loop: a multiple of every SIMD
#: width (2 with SSE2, 4 with AVX2, 8 with AVX-512); a partial block is padded
#: to a multiple of it.
VECTOR_ROWS = 64
#: Rows of one block (one call of the block function, each of its loops over
#: all of them, :data:`VECTOR_ROWS` at a time): long runs of every column, which
#: the processor's prefetchers follow (measured on the PUMA's batch kernel,
#: 1e5 configurations, one core: 109 ns a configuration with blocks of 64 rows,
#: 94 with 256, 84 to 99 with 1024).
BLOCK_ROWS = 1024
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


def _vector_loop(lines: list[str], n_groups: int) -> str:
    """One loop over the block's ``count`` rows around ``lines``: ``omp simd``
    loops of :data:`VECTOR_ROWS` rows, ``x`` and the groups' ``o<g>`` pointing
    at their first row."""
    pointers = [f"{_INDENT}const double *restrict x = x_block + c;"]
    pointers += [f"{_INDENT}double *restrict o{g} = o{g}_block + c;" for g in range(n_groups)]
    unused = "".join(f" (void)o{g};" for g in range(n_groups))
    inner = [line.replace(_INDENT, _INDENT + "    ", 1) for line in lines]
    return "\n".join(
        [
            f"    for (long c = 0; c < count; c += {VECTOR_ROWS}) {{",
            *pointers,
            f"{_INDENT}(void)x;{unused}",
            "#pragma omp simd",
            f"{_INDENT}for (long i = 0; i < {VECTOR_ROWS}; ++i) {{",
            *inner,
            f"{_INDENT}}}",
            "    }",
        ]
    )


def _assign(results: list[str], name: str, declare: bool) -> list[str]:
    """Output ``j`` assigned to ``<name>j`` (declared ``const double`` there if ``declare``)."""
    kind = "const double " if declare else ""
    return [f"{_INDENT}{kind}{name}{j} = {e};" for j, e in enumerate(results)]


def _input(k: int) -> str:
    """Argument ``k`` of row ``i`` in the block: one base pointer for all the
    columns (a pointer per column would not fit the registers of the vector loop)."""
    return f"x[{k} * xc + i]"


def _loads(used, scales, affine: dict) -> list[str]:
    """The arguments ``kinerr_a<k>`` the programs read, units converted
    (``scales``), raw numbers made samples (``affine``)."""
    return [f"{_INDENT}const double kinerr_a{k} = {_value(k, scales, affine)};" for k in sorted(used)]


def _value(k: int, scales, affine: dict) -> str:
    """Argument ``k`` of row ``i`` as the programs read it (a C expression)."""
    scale = "" if scales[k] == 1.0 else f" * {c_number(se.RealDouble(scales[k]))}"
    value = _input(k)
    if k in affine:
        a, b = affine[k]
        value = f"({_input(k)} * {_input(a)} + {_input(b)})"
    return f"{value}{scale}"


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
    """The whole source: :data:`TEMPLATE` around the block's ``body`` (its
    loops), with the lines of each output group."""
    b = BLOCK_ROWS
    # the buffers' columns: 64 bytes more than a block, so that they do not
    # fall on the same cache sets (columns 8 KB apart thrash the first-level cache)
    stride = b + 8
    n_out = sum(size for _, size in groups)
    stores = [
        line
        for g, (first, size) in enumerate(groups)
        for line in (
            f"        if (!direct{g}) {{",
            f"            for (long k = {first}; k < {first + size}; ++k) {{",
            "                if (o[k] == NULL) continue;",
            "                double *to = o[k] + s * os[k];",
            f"                for (long i = 0; i < m; ++i) to[i * os[k]] = ob[k * {stride} + i];",
            "            }",
            "        }",
        )
    ]
    values = {
        "name": KERNEL_NAME,
        "rows": b,
        "n_args": n_args,
        "n_args_1": max(n_args, 1),
        "stride": stride,
        "input_buffer": max(n_args, 1) * stride,
        "output_buffer": max(n_out, 1) * stride,
        "vector_rows": VECTOR_ROWS,
        "block_outputs": ", ".join(f"double *restrict o{g}_block, long oc{g}" for g in range(len(groups))),
        "extra_wanted": f"kinerr_wanted({groups[-1][1]}, o + {groups[-1][0]})" if groups else "0",
        "block_call": ",\n".join(
            f"                     direct{g} ? o[{first}] + s : ob + {first * stride}, direct{g} ? step{g} : {stride}"
            for g, (first, _) in enumerate(groups)
        ),
    }
    blocks = {
        "declarations": _declarations(vector_math),
        "body": body,
        "group_steps": [
            f"    const long step{g} = kinerr_step({size}, (const double *const *)(o + {first}), os + {first});"
            for g, (first, size) in enumerate(groups)
        ],
        "group_direct": [f"        const int direct{g} = step{g} != 0 && m == count;" for g in range(len(groups))],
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
    substituted by 0 before the common subexpressions (the **nominal**
    program, specialised: columns ``m + j``, ``m = len(outputs)``; a row whose
    ``zero`` arguments are all 0, or -0.0, takes its nominal outputs as its
    real ones, bit for bit: the two programs may differ there in the last
    bits, and zero errors must give exactly zero delta);
    then the ``extra`` expressions, in the arguments and the symbols
    :func:`real_output` ``(j)`` and :func:`nominal_output` ``(j)`` (deltas,
    norms, angles computed in the same pass). Argument ``k`` enters the
    programs as ``scales[k] * x_k`` (units converted in the kernel: the same
    double product as NumPy's), or, if ``affine[k] = (a, b)``, as
    ``scales[k] * (x_k * x_a + x_b)`` (raw random numbers turned into samples
    in the kernel: ``low + (high - low) u`` as NumPy's ``uniform``, the
    same operations and roundings).

    ``int kinerr_columns(long start, long stop, const double *const *x, const
    long *xs, double *const *o, const long *os, double *work)`` evaluates rows
    ``start..stop-1``: argument ``k`` of row ``i`` is ``x[k][i * xs[k]]``
    (``xs[k] == 0``: one value for every row), output ``k`` of row ``i`` goes
    to ``o[k][i * os[k]]``, or nowhere if ``o[k]`` is NULL (strides in
    doubles); ``work`` is ``kinerr_columns_work()`` doubles of the caller's
    for the block buffers (reused from call to call), or NULL (allocated for
    the call). It returns 0, or -1 if it could not allocate its block buffers.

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
    zero = sorted({int(k) for k in zero}) if outputs else []
    affine = {int(k): (int(a), int(b)) for k, (a, b) in (affine or {}).items()}
    m = len(outputs)
    program_symbols = {real_output(j) for j in range(m)}
    if zero:
        program_symbols |= {nominal_output(j) for j in range(m)}
    used = set()  # the arguments read by the program being written

    def leaf(x, in_extra=False):
        if isinstance(x, se.Symbol):
            if in_extra and x in program_symbols:
                return x
            if x not in index:
                raise KinerrError(f"cannot evaluate the model: {x} is not among its arguments")
            used.add(index[x])
            return se.Symbol(f"kinerr_a{index[x]}")
        return x

    def loads() -> list[str]:
        """The loads of the arguments ``used`` (and of the raw numbers of affine ones); ``used`` emptied."""
        for k in list(used):
            if k in affine:
                used.update(affine[k])
        lines = _loads(used, scales, affine)
        used.clear()
        return lines

    groups = _groups(m, bool(zero), len(extra))
    temporaries, results = _program(outputs, "kinerr_t", leaf)
    real_used = set(used)
    if not zero:
        # one loop: the program, the extra expressions of its outputs, every store
        lines = [*temporaries, *_assign(results, "kinerr_r", True)]
        if extra:
            extra_temporaries, extra_results = _program(extra, "kinerr_v", lambda x: leaf(x, in_extra=True))
            lines += [*extra_temporaries, *_assign(extra_results, "kinerr_e", True)]
        columns = [f"kinerr_r{j}" for j in range(m)] + [f"kinerr_e{j}" for j in range(len(extra))]
        lines = loads() + lines
        for g, (first, size) in enumerate(groups):
            lines += [f"{_INDENT}o{g}[{j} * oc{g} + i] = {columns[first + j]};" for j in range(size)]
        return _driver([_vector_loop(lines, len(groups))], groups, len(args), vector_math)
    # The nominal program: the outputs with the zero arguments substituted by 0
    # before the common subexpressions (about half the temporaries of the real
    # program for the dh models). It may differ from the real program at those
    # arguments 0.0 in the last bits (SymEngine folds what the real program
    # rounds, and orders the terms of the sums it rebuilds anew), so a row
    # whose zero arguments are all 0 takes the nominal outputs as its real ones
    # (a select per output, by bit masks): zero errors give exactly zero delta,
    # and nominal == real bit for bit there. Separate vector loops over the
    # block: the real program (into the real group's columns), the nominal
    # program (into the nominal group's), the select (only in a block that has
    # such rows) and the extra expressions (only where they are kept), the
    # last two reading the outputs back from the cache. A select in the loop of
    # the programs cost about 10 % (one mask and one blend per output, every
    # row), and the extra expressions are computed for nothing where only
    # nominal and real are asked for.
    real_loop = loads() + temporaries
    real_loop += [f"{_INDENT}o0[{j} * oc0 + i] = {e};" for j, e in enumerate(results)]
    tested = sorted(real_used & set(zero))
    specialised = substitute_together(outputs, {args[k]: se.Integer(0) for k in zero})
    nominal_temporaries, nominal_results = _program(specialised, "kinerr_u", leaf)
    nominal_loop = loads() + nominal_temporaries
    nominal_loop += [f"{_INDENT}o1[{j} * oc1 + i] = {e};" for j, e in enumerate(nominal_results)]
    body = [_vector_loop(real_loop, len(groups)), _vector_loop(nominal_loop, len(groups))]
    if tested:
        # Rows whose zero arguments are all 0 are rare (a batch at zero
        # errors): found by a scalar pass whose test of a row stops at its
        # first nonzero argument (one load and one comparison a row with
        # errors; a test of all of them in every row cost about 13 % of the
        # PUMA's kernel, 1e4 rows, one core), and only a block that has such
        # rows runs the select.
        all_zero = " & ".join(f"(kinerr_a{k} == 0.0)" for k in tested)
        body += [
            "    int kinerr_zero_rows = 0;",
            "    for (long i = 0; i < count; ++i) {",
            f"{_INDENT}const double *restrict x = x_block;",
            *(f"{_INDENT}if (!({_value(k, scales, affine)} == 0.0)) continue;" for k in tested),
            f"{_INDENT}kinerr_zero_rows = 1;",
            f"{_INDENT}break;",
            "    }",
            "    if (kinerr_zero_rows) {",
        ]
        used.update(tested)
        pick = loads()
        pick.append(f"{_INDENT}const uint64_t kinerr_zero = -(uint64_t)({all_zero});")
        pick += [
            f"{_INDENT}o0[{j} * oc0 + i] = kinerr_pick(kinerr_zero, o1[{j} * oc1 + i], o0[{j} * oc0 + i]);"
            for j in range(m)
        ]
        body += [_vector_loop(pick, len(groups)), "    }"]
    if extra:
        extra_temporaries, extra_results = _program(extra, "kinerr_v", lambda x: leaf(x, in_extra=True))
        last = loads()
        last += [f"{_INDENT}const double kinerr_r{j} = o0[{j} * oc0 + i];" for j in range(m)]
        last += [f"{_INDENT}const double kinerr_n{j} = o1[{j} * oc1 + i];" for j in range(m)]
        last += [*extra_temporaries, *_assign(extra_results, "kinerr_e", True)]
        last += [f"{_INDENT}o2[{j} * oc2 + i] = kinerr_e{j};" for j in range(len(extra))]
        body += ["    if (kinerr_extra) {", _vector_loop(last, len(groups)), "    }"]
    return _driver(body, groups, len(args), vector_math)
