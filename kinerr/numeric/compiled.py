"""The model as a vectorized C kernel over columns, compiled once and cached.

:func:`compile_columns` prints the common-subexpression program of a model's
outputs (:func:`kinerr.symbolic.cse.common_subexpressions`) as a C99 kernel
over **columns** (structure of arrays): rows are taken ``BLOCK_ROWS`` at a
time, and in a loop ``for (i = 0; i < BLOCK_ROWS; ++i)`` marked ``#pragma omp
simd`` every temporary is a local ``double`` computed from the input columns
``x[k * xc + i]``, every output written to its group's ``o[j * oc + i]``. The
compiler turns the loop into SIMD code; ``sin``, ``cos`` (and ``atan2`` from
glibc 2.35) are declared ``#pragma omp declare simd`` so that it calls glibc's
vector versions (libmvec, accurate to a few ulp: ``-fno-builtin-sin
-fno-builtin-cos``, no ``-ffast-math``). It is compiled by the system compiler
(``cc``) into a shared library, loaded with :mod:`ctypes`. The kernel reads
the caller's columns by pointer and stride (a stride of 0: one value for every
row) and can, in the same pass, evaluate the outputs a second time with some
arguments at 0 (the nominal model) and further expressions of both (deltas,
norms): see :func:`c_source`. :class:`LazyKernel` compiles a kernel only where
it pays (:data:`KERNEL_MIN_ROWS`, :data:`KERNEL_COMPILE_ROWS`).

Numbers. The arguments and outputs are those of
:class:`kinerr.numeric.Evaluator` (its ``args`` and the model's
``flat_outputs()``, internal units: rad, mm, s); the results agree with its
LLVM route to about 1e-14 relative (measured on 20,000 random rows of the
built-in robots, each output vector against its largest component; tested
to 1e-13). Every row is computed by
the same vector code, whatever the number of rows, the thread count or the
layout: the last, partial block is padded (copies of its last row), so a row's
result never depends on where it falls, and a NaN stays in its row.

Threads, not processes, and not OpenMP's. Rows are split into chunks (whole
blocks) that Python threads pass to the kernel; :mod:`ctypes` releases the
GIL during the call, so the chunks run on all cores at once. The kernel is
compiled with ``-fopenmp-simd`` (the SIMD pragmas only), not ``-fopenmp``: no
OpenMP runtime is loaded into the process (libgomp's thread pool does not
survive a ``fork``, which the CLI's tests and users' code may do), the thread
count is chosen per call (``threads=``, else the environment variable
``KINERR_THREADS``, else the cores this process may run on), and no second
thread pool competes with NumPy's.

The cache. The library is kept in ``$KINERR_CACHE_DIR``, else
``$XDG_CACHE_HOME/kinerr/kernels``, else ``~/.cache/kinerr/kernels``, named by
the SHA-256 of the C source, the compiler (its path and ``--version``) and the
flags (with ``-march=native``, the processor's flags too); it is compiled into
a temporary file of that folder and moved into place with :func:`os.replace`,
so processes compiling the same model at once are safe. A folder that others
may write into is not used (the kernel is then compiled into a private
temporary folder).

Never required. No compiler, a failed compilation, a platform without one, or
a model larger than :data:`MAX_DAG_SIZE` distinct subexpressions (so that the
compilation stays within seconds) makes :func:`compile_columns` return
``None`` and :class:`kinerr.numeric.evaluate.CompiledEvaluator` fall back to the
:class:`~kinerr.numeric.Evaluator` (LLVM), with one warning per process.

Equation, frames, units: the kernel computes exactly the model's expressions
(docs/concepts.md#the-direct-kinematic-model for the kinematics,
docs/concepts.md#the-inverse-dynamic-model-newton-euler for the torques), frame
``{0}``, internal units as in :class:`kinerr.numeric.Evaluator`.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from fractions import Fraction
from pathlib import Path

import numpy as np
import symengine as se

from kinerr.errors import KinerrError, KinerrNote
from kinerr.robot import to_symengine
from kinerr.symbolic.cse import common_subexpressions, dag_size

#: Rows computed by one pass of the vector loop: a multiple of every SIMD
#: width (2 with SSE2, 4 with AVX2, 8 with AVX-512), small enough that a
#: block's columns stay in the first-level cache.
BLOCK_ROWS = 64
#: Models with more distinct subexpressions than this (nodes of the expression
#: graph, :func:`kinerr.symbolic.cse.dag_size`) are not compiled. The built-in
#: robots have 286 (FANUC) to 1,113 (the Panda's torques) and compile in
#: 0.4 to 0.8 s; ``cc -O2`` grows faster than the model (measured on the
#: chains of ``benchmarks/long_chains.py``, on a loaded machine: 786 nodes
#: 0.8 s, 2,046 3.1 s, 4,147 7.1 s, 8,346 23 s): this bound, a chain of about
#: 70 joints, keeps a compilation under about 15 s, once per model.
MAX_DAG_SIZE = 6000
#: A compilation that takes longer than this (s) is abandoned (fallback).
COMPILE_TIMEOUT_S = 300.0
#: Below this many rows per thread, fewer threads are used.
MIN_ROWS_PER_THREAD = 4 * BLOCK_ROWS
#: The compiler's flags. ``-march=native``: the widest vectors of this
#: processor (measured on an AVX-512 machine, the FANUC's kernel on one core:
#: 23 ns a row against 65 with the default SSE2; the processor's flags are part
#: of the cache key, and a compiler that refuses the flag is asked again
#: without it); ``-fopenmp-simd``: the SIMD pragmas without the OpenMP runtime;
#: ``-fno-builtin-sin -fno-builtin-cos`` so that the ``declare simd`` of
#: :data:`_VECTOR_MATH` is used; ``-fno-math-errno`` so that
#: ``sqrt`` is one instruction (it sets no ``errno``; the values are the same);
#: ``-ffp-contract=off``: no fused multiply-add, each operation rounded as in
#: the LLVM route. No ``-ffast-math``.
FLAGS = (
    "-std=c99",
    "-O2",
    "-march=native",
    "-fopenmp-simd",
    "-fno-builtin-sin",
    "-fno-builtin-cos",
    "-fno-math-errno",
    "-ffp-contract=off",
    "-fPIC",
    "-shared",
)
#: The environment variables this module reads.
CACHE_ENV = "KINERR_CACHE_DIR"
THREADS_ENV = "KINERR_THREADS"

#: C function for each SymEngine function (by class name); the same set as
#: the Evaluator's NumPy route.
_C_FUNCTIONS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "asin": "asin",
    "acos": "acos",
    "atan": "atan",
    "atan2": "atan2",
    "sinh": "sinh",
    "cosh": "cosh",
    "tanh": "tanh",
    "log": "log",
    "Abs": "fabs",
}
#: Functions declared ``#pragma omp declare simd`` where glibc's libmvec has them.
_VECTOR_MATH = ("sin", "cos")
_NAME = "kinerr_columns"

_state = {"warned": False, "compilations": 0}
_lock = threading.Lock()
_compiler_ids: dict = {}
_pools: dict = {}


class NotCompilable(Exception):
    """The model or the platform cannot take the compiled route (a reason in words)."""


def compilations() -> int:
    """How many kernels this process has compiled (not found in the cache)."""
    return _state["compilations"]


def _warn_once(reason: str, stacklevel: int) -> None:
    with _lock:
        if _state["warned"]:
            return
        _state["warned"] = True
    warnings.warn(
        f"the compiled column kernel is not used ({reason}); evaluating with the Evaluator instead",
        KinerrNote,
        stacklevel=stacklevel + 1,
    )


# ---------------------------------------------------------------- C source


def _number(x) -> str:
    """A SymEngine number as a C double literal, correctly rounded."""
    if isinstance(x, se.Integer):
        value = float(int(x))
    elif isinstance(x, se.Rational):
        numerator, denominator = x.get_num_den()
        value = float(Fraction(int(numerator), int(denominator)))
    else:  # a float or a constant (pi, E); complex numbers do not convert
        try:
            value = float(x)
        except (TypeError, ValueError, RuntimeError, OverflowError):
            raise NotCompilable(f"{x} is not a real number") from None
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    text = repr(value)
    return f"({text})" if value < 0 else text


def _c_expression(x) -> str:
    """One definition of the program as C (its depth is bounded by the
    elimination, so the recursion is shallow)."""
    args = x.args
    if not args:
        if isinstance(x, se.Symbol):
            return str(x)
        return _number(x)
    if isinstance(x, se.Add):
        return "(" + " + ".join(_c_expression(a) for a in args) + ")"
    if isinstance(x, se.Mul):
        return "(" + "*".join(_c_expression(a) for a in args) + ")"
    if isinstance(x, se.Pow):
        base, exponent = args
        if base == se.E:
            return f"exp({_c_expression(exponent)})"
        b = _c_expression(base)
        if isinstance(exponent, se.Integer):
            k = int(exponent)
            power = {1: b, 2: f"kinerr_sq({b})", 3: f"kinerr_cube({b})"}.get(abs(k), f"pow({b}, {float(abs(k))!r})")
            return f"(1.0/{power})" if k < 0 else power
        if exponent == se.Rational(1, 2):
            return f"sqrt({b})"
        if exponent == se.Rational(-1, 2):
            return f"(1.0/sqrt({b}))"
        return f"pow({b}, {_c_expression(exponent)})"
    function = _C_FUNCTIONS.get(type(x).__name__)
    if function is None:
        raise NotCompilable(f"no C function for {type(x).__name__}")
    return f"{function}(" + ", ".join(_c_expression(a) for a in args) + ")"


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


def _vector_math_available() -> bool:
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


def _lines(outputs, prefix: str, leaf, result: str, declare: bool = True) -> list[str]:
    """C lines of the common-subexpression program of ``outputs``, each
    output ``j`` assigned to ``<result>j`` (declared ``const double`` there,
    unless ``declare`` is False)."""
    replacements, reduced = common_subexpressions(outputs, prefix=prefix, leaf=leaf)
    lines = [f"        const double {symbol} = {_c_expression(e)};" for symbol, e in replacements]
    kind = "const double " if declare else ""
    lines += [f"        {kind}{result}{j} = {_c_expression(e)};" for j, e in enumerate(reduced)]
    return lines


_INPUT = re.compile(r"\bx(\d+)\[i\]")


def _column_access(line: str) -> str:
    """A line of the vector loop with ``x<k>[i]`` as ``x[k * xc + i]``."""
    if line.startswith("        const double kinerr_a"):
        return _INPUT.sub(lambda m: f"x[{m.group(1)} * xc + i]", line)
    return line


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
    Raises :class:`NotCompilable` for an expression that has no C form,
    :class:`KinerrError` for a symbol that is not among ``args``.

    >>> x, y = se.symbols("x y")
    >>> [line.strip() for line in c_source([x, y], [se.sin(x) * y]).splitlines() if "o0[0 * oc0" in line]
    ['o0[0 * oc0 + i] = kinerr_r0;']
    """
    args, outputs = list(args), [to_symengine(e) for e in outputs]
    extra = [to_symengine(e) for e in extra]
    if vector_math is None:
        vector_math = _vector_math_available()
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

    program = _lines(outputs, "kinerr_t", leaf, "kinerr_r", declare=not zero)
    extra_lines = _lines(extra, "kinerr_v", lambda x: leaf(x, in_extra=True), "kinerr_e") if extra else []

    for k in list(used):
        if k in affine:
            used.update(affine[k])

    def loads(nominal: bool = False) -> list[str]:
        out = []
        for k in sorted(used):
            if nominal and k in zero:
                out.append(f"        const double kinerr_a{k} = 0.0;")
                continue
            scale = "" if scales[k] == 1.0 else f" * {_number(se.RealDouble(scales[k]))}"
            value = f"x{k}[i]"
            if k in affine:
                a, b = affine[k]
                value = f"(x{k}[i] * x{a}[i] + x{b}[i])"
            out.append(f"        const double kinerr_a{k} = {value}{scale};")
        return out

    if zero:
        # The nominal program is the same program with the zero arguments at
        # 0.0, in a C scope of its own, not a simplified one: the compiler
        # folds only what IEEE arithmetic allows, so that a real row with those
        # arguments at 0 gives the nominal row bit for bit (delta exactly 0).
        nominal = [
            f"        kinerr_n{line[len('        kinerr_r') :]}" if line.startswith("        kinerr_r") else line
            for line in program
        ]
        body = [f"        double kinerr_r{j}, kinerr_n{j};" for j in range(m)]
        body += ["        {", *loads(), *program, "        }", "        {", *loads(True), *nominal, "        }"]
        body += loads() if extra else []
    else:
        body = loads() + program
    columns = [f"kinerr_r{j}" for j in range(m)]
    columns += [f"kinerr_n{j}" for j in range(m)] if zero else []
    columns += [f"kinerr_e{j}" for j in range(len(extra))]
    n_args, n_out = len(args), len(columns)
    # the output columns in groups (real, nominal, extra), each written from one
    # base pointer: output j of group g of row i at o<g>[j * oc<g> + i]
    sizes = [m, m if zero else 0, len(extra)]
    groups, first = [], 0
    for size in sizes:
        if size:
            groups.append((first, size))
        first += size
    body += extra_lines
    for g, (first, size) in enumerate(groups):
        body += [f"        o{g}[{j} * oc{g} + i] = {columns[first + j]};" for j in range(size)]
    declarations = []
    if vector_math:
        for function, arity in _vector_functions():
            parameters = ", ".join(["double"] * arity)
            declarations += ["#pragma omp declare simd notinbranch", f"extern double {function}({parameters});"]
    b = BLOCK_ROWS
    na, no = max(n_args, 1), max(n_out, 1)
    # in the block, argument k of row i is x[k * xc + i]: one base pointer (a
    # pointer per column would not fit the registers of the vector loop)
    body = [_column_access(line) for line in body]
    block_outputs = ", ".join(f"double *restrict o{g}, long oc{g}" for g in range(len(groups)))
    block_call = ",\n".join(
        f"                     direct{g} ? o[{first}] + s : ob + {first * b}, direct{g} ? step{g} : {b}"
        for g, (first, _) in enumerate(groups)
    )
    lines = [
        "/* Generated by kinerr (kinerr.numeric.compiled): the model over columns. */",
        "#include <math.h>",
        "#include <stdlib.h>",
        *declarations,
        "",
        "static inline double kinerr_sq(double v) { return v * v; }",
        "static inline double kinerr_cube(double v) { return v * v * v; }",
        "",
        f"/* {b} rows: argument k of row i at x[k*xc + i], output j of group g at o<g>[j*oc<g> + i]. */",
        f"static void kinerr_block(const double *restrict x, long xc, {block_outputs})",
        "{",
        "    (void)x; (void)xc;",
        "#pragma omp simd",
        f"    for (long i = 0; i < {b}; ++i) {{",
        *body,
        "    }",
        "}",
        "",
        "/* The columns are one array, column k at base + k * step (stride 1)? Then step, else 0. */",
        "static long kinerr_step(long count, const double *const *p, const long *s)",
        "{",
        "    if (count == 0 || p[0] == NULL) return 0;",
        "    const long step = count > 1 ? (long)(p[1] - p[0]) : 0;",
        "    for (long k = 0; k < count; ++k)",
        "        if (p[k] == NULL || s[k] != 1 || p[k] != p[0] + k * step) return 0;",
        "    return count > 1 ? step : 1;",
        "}",
        "",
        f"int {_NAME}(long start, long stop, const double *const *x, const long *xs, double *const *o, const long *os)",
        "{",
        f"    double *xb = malloc(sizeof(double) * {na * b});",
        f"    double *ob = malloc(sizeof(double) * {no * b});",
        "    if (xb == NULL || ob == NULL) { free(xb); free(ob); return -1; }",
        f"    const long x_step = kinerr_step({n_args}, x, xs);",
        *[
            f"    const long step{g} = kinerr_step({size}, o + {first}, os + {first});"
            for g, (first, size) in enumerate(groups)
        ],
        f"    for (long k = 0; k < {n_args}; ++k)",
        "        if (xs[k] == 0)",
        f"            for (long i = 0; i < {b}; ++i) xb[k * {b} + i] = x[k][0];",
        f"    for (long s = start; s < stop; s += {b}) {{",
        f"        const long m = stop - s < {b} ? stop - s : {b};",
        f"        const int direct_in = x_step != 0 && m == {b};",
        *[f"        const int direct{g} = step{g} != 0 && m == {b};" for g in range(len(groups))],
        "        if (!direct_in) {",
        f"            for (long k = 0; k < {n_args}; ++k) {{",
        "                if (xs[k] == 0) continue;",
        f"                double *column = xb + k * {b};",
        "                const double *from = x[k] + s * xs[k];",
        "                for (long i = 0; i < m; ++i) column[i] = from[i * xs[k]];",
        f"                for (long i = m; i < {b}; ++i) column[i] = from[(m - 1) * xs[k]];",
        "            }",
        "        }",
        f"        kinerr_block(direct_in ? x[0] + s : xb, direct_in ? x_step : {b},",
        block_call + ");",
        *[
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
        ],
        "    }",
        "    free(xb);",
        "    free(ob);",
        "    return 0;",
        "}",
        "",
    ]
    return "\n".join(lines)


# ---------------------------------------------------------------- compiling and the cache


def cache_folder() -> Path:
    """Where compiled kernels are kept (see the module's documentation)."""
    explicit = os.environ.get(CACHE_ENV)
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "kinerr" / "kernels"


def _private_folder(folder: Path) -> bool:
    """``folder`` exists (created if need be, mode 0700), is a directory of this
    user that no one else may write into."""
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = folder.stat()
    except OSError:
        return False
    if not stat.S_ISDIR(info.st_mode):
        return False
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return False
    return not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _compiler_identity(compiler: str) -> str:
    """The compiler's real path and first line of ``--version`` (once per process)."""
    if compiler not in _compiler_ids:
        try:
            proc = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=30)
            version = proc.stdout.splitlines()[0] if proc.stdout else ""
        except (OSError, subprocess.SubprocessError):
            version = ""
        _compiler_ids[compiler] = f"{os.path.realpath(compiler)}\n{version}"
    return _compiler_ids[compiler]


def _processor_identity() -> str:
    """The processor's feature flags (for ``-march=native``)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.startswith(("flags", "Features")):
                    return line.strip()
    except OSError:
        pass
    return platform.machine() + " " + platform.processor()


def _library_suffix() -> str:
    return ".dll" if sys.platform.startswith(("win", "cygwin")) else ".so"


def _compile(source: str, compiler: str, flags: Sequence[str], libraries: Sequence[str], target: Path) -> None:
    """``compiler flags -o target source libraries``, written atomically into ``target``."""
    folder = target.parent
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=".kinerr-", suffix=_library_suffix())
    os.close(handle)
    source_handle, source_path = tempfile.mkstemp(dir=folder, prefix=".kinerr-", suffix=".c")
    try:
        with os.fdopen(source_handle, "w", encoding="utf-8") as f:
            f.write(source)
        try:
            proc = subprocess.run(
                [compiler, *flags, "-o", temporary, source_path, *libraries],
                capture_output=True,
                text=True,
                timeout=COMPILE_TIMEOUT_S,
            )
        except subprocess.TimeoutExpired:
            raise NotCompilable(f"{compiler} took more than {COMPILE_TIMEOUT_S:g} s") from None
        except OSError as exc:
            raise NotCompilable(f"{compiler} did not run: {exc.strerror or exc}") from None
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["no message"])[0]
            raise NotCompilable(f"{compiler} failed: {first[:200]}")
        with _lock:
            _state["compilations"] += 1
        os.replace(temporary, target)
    finally:
        for path in (temporary, source_path):
            try:
                os.unlink(path)
            except OSError:
                pass


class ColumnKernel:
    """A compiled kernel: ``kernel(arguments, out=None, threads=None)`` or
    ``kernel.columns(n, inputs, outputs, threads=None)``.

    Called like the Evaluator's compiled function: ``arguments`` of shape
    ``(len(args),)`` gives ``(n_outputs,)``, ``(N, len(args))`` gives ``(N,
    n_outputs)`` (column-major unless ``out`` is given; any float64 layout of
    ``arguments`` and ``out`` is accepted, columns laid out contiguously, as
    ``array.T`` of a C-ordered ``(len(args), N)`` array, being the fastest).
    """

    def __init__(self, library_path: Path, n_args: int, n_outputs: int, source_hash: str):
        self.path = Path(library_path)
        self.n_args, self.n_outputs = n_args, n_outputs
        self.source_hash = source_hash
        self._library = ctypes.CDLL(str(self.path))
        function = getattr(self._library, _NAME)
        function.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        function.argtypes += [ctypes.c_void_p, ctypes.c_void_p]
        function.restype = ctypes.c_int
        self._function = function

    @staticmethod
    def _column(value, n: int, what: str, writable: bool) -> np.ndarray | None:
        """A float64 column of ``n`` rows whose stride is a whole number of doubles."""
        if value is None:
            if writable:
                return None
            raise KinerrError(f"{what} is missing")
        if writable:
            if (
                not isinstance(value, np.ndarray)
                or value.dtype != np.float64
                or value.shape != (n,)
                or not value.flags.writeable
                or value.strides[0] % 8
            ):
                raise KinerrError(f"{what} must be a writable float64 array of {n} rows")
            return value
        column = np.asarray(value, dtype=np.float64)
        if column.ndim == 0:
            column = np.broadcast_to(column.reshape(1), (n,))
        if column.shape != (n,):
            raise KinerrError(f"{what} has shape {column.shape}, not ({n},)")
        if column.strides[0] % 8:
            column = column.copy()
        return column

    def columns(self, n: int, inputs: Sequence, outputs: Sequence, threads: int | None = None) -> None:
        """Evaluate ``n`` rows: ``inputs[k]`` is argument column ``k`` (an array
        of ``n`` rows, any stride, a stride of 0 (``np.broadcast_to``) or a
        number for one value shared by every row); ``outputs[k]`` a writable
        float64 array of ``n`` rows for output column ``k``, or None (not kept)."""
        if len(inputs) != self.n_args or len(outputs) != self.n_outputs:
            raise KinerrError(
                f"the compiled kernel takes {self.n_args} input and {self.n_outputs} output columns, "
                f"not {len(inputs)} and {len(outputs)}"
            )
        if n <= 0:
            return
        xs = [self._column(v, n, f"input column {k}", False) for k, v in enumerate(inputs)]
        os_ = [self._column(v, n, f"output column {k}", True) for k, v in enumerate(outputs)]
        x_pointers = np.array([x.ctypes.data for x in xs], dtype=np.int64)
        x_strides = np.array([x.strides[0] // 8 for x in xs], dtype=np.int64)
        o_pointers = np.array([0 if o is None else o.ctypes.data for o in os_], dtype=np.int64)
        o_strides = np.array([0 if o is None else o.strides[0] // 8 for o in os_], dtype=np.int64)
        written = o_pointers != 0
        if written.any() and xs:
            x_low, x_high = _extents(x_pointers, x_strides, n)
            o_low, o_high = _extents(o_pointers[written], o_strides[written], n)
            if ((x_low[:, None] < o_high[None, :]) & (o_low[None, :] < x_high[:, None])).any():
                xs = [x.copy() for x in xs]  # an output overlaps an input
                x_pointers = np.array([x.ctypes.data for x in xs], dtype=np.int64)
                x_strides = np.array([x.strides[0] // 8 for x in xs], dtype=np.int64)
        pointers = (x_pointers, x_strides, o_pointers, o_strides)
        self._run(n, pointers, threads, keep=(xs, os_))

    def _run(self, n: int, pointers: tuple, threads: int | None, keep) -> None:
        """Rows ``0..n-1`` with the pointer and stride arrays ``pointers``
        (``keep``: the arrays they point into, alive until the kernel returns)."""
        addresses = [array.ctypes.data if array.size else None for array in pointers]

        def run(start: int, stop: int) -> None:
            if self._function(start, stop, *addresses) != 0:
                raise MemoryError("kinerr: the compiled kernel could not allocate its buffers")

        workers = min(resolve_threads(threads), max(1, n // MIN_ROWS_PER_THREAD))
        if workers <= 1:
            run(0, n)
            return
        blocks = -(-n // BLOCK_ROWS)
        per = -(-blocks // workers) * BLOCK_ROWS
        bounds = [(a, min(a + per, n)) for a in range(0, n, per)]
        pool = _pool(len(bounds) - 1)
        futures = [pool.submit(run, a, b) for a, b in bounds[1:]]
        try:
            run(*bounds[0])
        finally:
            for future in futures:
                future.result()
        del keep

    def __call__(self, arguments, out: np.ndarray | None = None, threads: int | None = None) -> np.ndarray:
        one = np.ndim(arguments) == 1
        x = np.asarray(arguments, dtype=np.float64)
        x = x.reshape(1, -1) if one else x
        if x.ndim != 2 or x.shape[1] != self.n_args:
            raise KinerrError(f"the compiled kernel takes rows of {self.n_args} arguments, not shape {x.shape}")
        n = x.shape[0]
        if out is None:
            out = np.empty((n, self.n_outputs), order="F")
        elif (
            not isinstance(out, np.ndarray)
            or out.dtype != np.float64
            or out.shape != (n, self.n_outputs)
            or not out.flags.writeable
            or any(s % 8 for s in out.strides)
        ):
            raise KinerrError(f"out must be a writable float64 array of shape {(n, self.n_outputs)}")
        if any(s % 8 for s in x.strides):
            x = np.array(x, order="F")
        if np.may_share_memory(x, out):
            x = x.copy(order="F")
        if n > 0:
            pointers = (
                x.ctypes.data + np.arange(self.n_args, dtype=np.int64) * x.strides[1],
                np.full(self.n_args, x.strides[0] // 8, dtype=np.int64),
                out.ctypes.data + np.arange(self.n_outputs, dtype=np.int64) * out.strides[1],
                np.full(self.n_outputs, out.strides[0] // 8, dtype=np.int64),
            )
            self._run(n, pointers, threads, keep=(x, out))
        return out[0] if one else out


def _extents(pointers: np.ndarray, strides: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The bytes ``[low, high)`` that columns of ``n`` doubles at ``pointers``
    with ``strides`` (in doubles) span."""
    reach = (n - 1) * strides * 8
    low = pointers + np.minimum(0, reach)
    return low, low + np.abs(reach) + 8


def resolve_threads(threads: int | None = None) -> int:
    """The thread count: ``threads``, else ``$KINERR_THREADS``, else the cores
    this process may run on."""
    if threads is None:
        text = os.environ.get(THREADS_ENV, "").strip()
        if text:
            try:
                threads = int(text)
            except ValueError:
                raise KinerrError(f"{THREADS_ENV} must be a whole number of at least 1, not {text!r}") from None
        else:
            try:
                threads = len(os.sched_getaffinity(0))
            except (AttributeError, OSError):
                threads = os.cpu_count() or 1
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise KinerrError(f"the thread count must be a whole number of at least 1, not {threads!r}")
    return threads


def _pool(workers: int) -> ThreadPoolExecutor:
    with _lock:
        if workers not in _pools:
            _pools[workers] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="kinerr-kernel")
        return _pools[workers]


def _plan(args: Sequence, outputs: Sequence, flags: Sequence[str], options: dict) -> dict:
    """What :func:`_build` compiles: the source, the compiler, the libraries,
    the key and the library's path in the cache (``private``: a temporary
    folder used instead of a cache folder others may write into)."""
    if sys.platform.startswith(("win", "cygwin")):
        raise NotCompilable("no supported C compiler setup on Windows")
    compiler = shutil.which("cc")
    if compiler is None:
        raise NotCompilable("no C compiler: cc is not on PATH")
    size = dag_size([*outputs, *options.get("extra", ())], cap=MAX_DAG_SIZE + 1)
    if size > MAX_DAG_SIZE:
        raise NotCompilable(f"the model has more than {MAX_DAG_SIZE} distinct subexpressions")
    vector_math = _vector_math_available()
    source = c_source(args, outputs, vector_math=vector_math, **options)
    libraries = ["-lmvec", "-lm"] if vector_math else ["-lm"]
    key = hashlib.sha256()
    for part in (source, _compiler_identity(compiler), "\0".join(flags), "\0".join(libraries)):
        key.update(part.encode("utf-8"))
        key.update(b"\0\0")
    if "-march=native" in flags:
        key.update(_processor_identity().encode("utf-8"))
    digest = key.hexdigest()
    folder, private = cache_folder(), None
    if not _private_folder(folder):
        private = tempfile.TemporaryDirectory(prefix="kinerr-kernel-")
        folder = Path(private.name)
    target = folder / f"kinerr-{digest[:40]}{_library_suffix()}"
    return {
        "source": source,
        "compiler": compiler,
        "libraries": libraries,
        "digest": digest,
        "target": target,
        "private": private,
    }


def _build(
    args: Sequence, outputs: Sequence, flags: Sequence[str], options: dict, compile: bool = True
) -> ColumnKernel | None:
    plan = _plan(args, outputs, flags, options)
    target = plan["target"]
    n_outputs = len(outputs) * (2 if options.get("zero") else 1) + len(options.get("extra", ()))
    if not compile and not target.is_file():
        return None

    def compile_it():
        _compile(plan["source"], plan["compiler"], flags, plan["libraries"], target)

    if not target.is_file():
        try:
            compile_it()
        except NotCompilable:
            if "-march=native" not in flags:
                raise
            # a compiler that does not know -march=native: the portable flags
            return _build(args, outputs, tuple(f for f in flags if f != "-march=native"), options)
    try:
        kernel = ColumnKernel(target, len(args), n_outputs, plan["digest"])
    except OSError:  # a damaged file in the cache: compile it again, once
        compile_it()
        try:
            kernel = ColumnKernel(target, len(args), n_outputs, plan["digest"])
        except OSError as exc:
            raise NotCompilable(f"the compiled kernel does not load: {exc}") from None
    kernel._private_folder = plan["private"]  # kept as long as the kernel
    return kernel


def compile_columns(
    args: Sequence,
    outputs: Sequence,
    flags: Sequence[str] = FLAGS,
    *,
    scales: Sequence[float] | None = None,
    zero: Sequence[int] = (),
    extra: Sequence = (),
    affine: dict | None = None,
    compile: bool = True,
) -> ColumnKernel | None:
    """The column kernel of ``outputs`` (SymEngine expressions) in ``args``
    (their symbols, in the order of the argument columns), compiled or found
    in the cache; ``None``, with one warning per process, where it cannot be
    had (no compiler, a failed compilation, a model larger than
    :data:`MAX_DAG_SIZE`, an expression with no C form). ``scales``,
    ``zero``, ``extra``, ``affine``: see :func:`c_source`. With ``compile``
    False, only a kernel already in the disk cache is returned (else None,
    silently): for callers that take the kernel only where it costs nothing. (the kernel's output columns
    are ``outputs``, then the nominal ones if ``zero``, then ``extra``).

    Example (after ``x, y = se.symbols("x y")``)::

        kernel = compile_columns([x, y], [se.sin(x) * y, x + y])
        kernel([[0.5, 2.0], [1.0, 3.0]])  # array([[0.9589..., 2.5], [2.5244..., 4.0]])
    """
    options = {"scales": scales, "zero": tuple(zero), "extra": tuple(to_symengine(e) for e in extra)}
    if affine:
        options["affine"] = dict(affine)
    return _kernel_or_none(args, outputs, flags, stacklevel=3, options=options, compile=compile)


#: Calls of at least this many rows take a kernel that is already compiled
#: (found in the disk cache, about 10 to 50 ms to look up and load).
KERNEL_MIN_ROWS = 50_000
#: The kernel is compiled (if need be) once calls of at least
#: :data:`KERNEL_MIN_ROWS` rows have asked for this many rows in all: about
#: 0.3 to 2 s once per model, which the kernel's speed (2 to 5 times the LLVM
#: function's, on every core) repays on this many rows (the LLVM route takes
#: about 0.3 to 0.7 s for 1e6 rows of the built-in robots).
KERNEL_COMPILE_ROWS = 1_000_000


class LazyKernel:
    """The kernel of :func:`compile_columns` ``(args, outputs, **options)``,
    looked up or compiled on first need: :meth:`for_rows` gives it for a call
    of ``rows`` rows where that pays, else None: calls of
    :data:`KERNEL_MIN_ROWS` rows or more take it if it is compiled, and it is
    compiled once such calls have asked for :data:`KERNEL_COMPILE_ROWS` rows
    in all (one large call, or a caller's many chunks)."""

    def __init__(self, args: Sequence, outputs: Sequence, **options):
        self.args, self.outputs, self.options = list(args), list(outputs), options
        self._kernel = None
        self._looked_up = False  # the disk cache was searched
        self._compiled = False  # a compilation was attempted
        self._rows = 0  # rows asked for by calls of KERNEL_MIN_ROWS or more

    def get(self, compile: bool = True) -> ColumnKernel | None:
        """The kernel, compiled if need be (``compile``) or only if in the cache."""
        if self._kernel is None and not self._compiled and (compile or not self._looked_up):
            self._kernel = compile_columns(self.args, self.outputs, **self.options, compile=compile)
            self._looked_up = True
            self._compiled = compile
        return self._kernel

    def for_rows(self, rows: int) -> ColumnKernel | None:
        if rows < KERNEL_MIN_ROWS:
            return None
        self._rows += rows
        return self.get(compile=self._rows >= KERNEL_COMPILE_ROWS)


def _kernel_or_none(
    args: Sequence,
    outputs: Sequence,
    flags: Sequence[str],
    stacklevel: int,
    options: dict | None = None,
    compile: bool = True,
) -> ColumnKernel | None:
    """:func:`compile_columns`, the warning pointing ``stacklevel`` frames up (to the user's call)."""
    outputs = [to_symengine(e) for e in outputs]
    try:
        return _build(list(args), outputs, tuple(flags), options or {}, compile)
    except NotCompilable as exc:
        if compile:
            _warn_once(str(exc), stacklevel)
        return None
