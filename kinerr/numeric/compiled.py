"""The model as a vectorized C kernel over columns, compiled once and cached.

:func:`compile_columns` prints the common-subexpression program of a model's
outputs (:func:`kinerr.symbolic.cse.common_subexpressions`) as a C99 kernel
over **columns** (structure of arrays): rows are taken ``BLOCK_ROWS`` at a
time, and in a loop ``for (i = 0; i < BLOCK_ROWS; ++i)`` marked ``#pragma omp
simd`` every temporary is a local ``double`` computed from the input columns
``x[k][i]``, every output written to ``out[k][i]``. The compiler turns the loop
into SIMD code; ``sin`` and ``cos`` are declared ``#pragma omp declare simd``
so that it calls glibc's vector versions (libmvec, accurate to a few ulp:
``-fno-builtin-sin -fno-builtin-cos``, no ``-ffast-math``). It is compiled by
the system compiler (``cc``) into a shared library, loaded with :mod:`ctypes`.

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
OpenMP runtime is loaded into the process, so nothing breaks when kinerr's
batch code forks worker processes (libgomp's thread pool does not survive a
``fork``), the thread count is chosen per call (``threads=``, else the
environment variable ``KINERR_THREADS``, else the cores this process may run
on), and no second thread pool competes with NumPy's.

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
``None`` and :class:`CompiledEvaluator` fall back to the
:class:`~kinerr.numeric.Evaluator` (LLVM), with one warning per process.

Equation, frames, units: the kernel computes exactly the model's expressions
(SPEC.md sections 2 to 4 for the kinematics, 7 for the torques), frame
``{0}``, internal units as in :class:`kinerr.numeric.Evaluator`.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform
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
from kinerr.symbolic import KinematicModel
from kinerr.symbolic.cse import common_subexpressions, dag_size

from .evaluate import Evaluator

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


def _vector_math_available() -> bool:
    """glibc's libmvec: x86-64 Linux with glibc 2.22 or later."""
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return False
    library, version = platform.libc_ver()
    try:
        major, minor = (int(p) for p in version.split(".")[:2])
    except ValueError:
        return False
    return library == "glibc" and (major, minor) >= (2, 22)


def c_source(args: Sequence, outputs: Sequence, vector_math: bool | None = None) -> str:
    """The C99 source of the column kernel of ``outputs`` in ``args``.

    ``int kinerr_columns(long n, const double *x, long xr, long xc, double *o,
    long orow, long oc)`` evaluates rows ``0..n-1``: argument ``k`` of row
    ``i`` is ``x[i*xr + k*xc]``, output ``k`` of row ``i`` goes to
    ``o[i*orow + k*oc]`` (strides in doubles). It returns 0, or -1 if it could
    not allocate its block buffers. Raises :class:`NotCompilable` for an
    expression that has no C form, :class:`KinerrError` for a symbol that is
    not among ``args``.

    >>> x, y = se.symbols("x y")
    >>> [line.strip() for line in c_source([x, y], [se.sin(x) * y]).splitlines() if "o[0" in line]
    ['o[0 * oc + i] = (kinerr_a1*sin(kinerr_a0));']
    """
    args, outputs = list(args), [to_symengine(e) for e in outputs]
    if vector_math is None:
        vector_math = _vector_math_available()
    index = {a: k for k, a in enumerate(args)}
    used = set()

    def leaf(x):
        if isinstance(x, se.Symbol):
            if x not in index:
                raise KinerrError(f"cannot evaluate the model: {x} is not among its arguments")
            used.add(index[x])
            return se.Symbol(f"kinerr_a{index[x]}")
        return x

    replacements, reduced = common_subexpressions(outputs, prefix="kinerr_t", leaf=leaf)
    n_args, n_out = len(args), len(outputs)
    body = [f"        const double kinerr_a{k} = x[{k} * xc + i];" for k in sorted(used)]
    body += [f"        const double {symbol} = {_c_expression(e)};" for symbol, e in replacements]
    body += [f"        o[{k} * oc + i] = {_c_expression(e)};" for k, e in enumerate(reduced)]
    declarations = []
    if vector_math:
        for function in _VECTOR_MATH:
            declarations += ["#pragma omp declare simd notinbranch", f"extern double {function}(double);"]
    b = BLOCK_ROWS
    lines = [
        "/* Generated by kinerr (kinerr.numeric.compiled): the model over columns. */",
        "#include <math.h>",
        "#include <stdlib.h>",
        *declarations,
        "",
        "static inline double kinerr_sq(double v) { return v * v; }",
        "static inline double kinerr_cube(double v) { return v * v * v; }",
        "",
        f"/* {b} rows: argument k of row i at x[k*xc + i], output k at o[k*oc + i]. */",
        "static void kinerr_block(const double *restrict x, long xc, double *restrict o, long oc)",
        "{",
        "    (void)x; (void)xc;",
        "#pragma omp simd",
        f"    for (long i = 0; i < {b}; ++i) {{",
        *body,
        "    }",
        "}",
        "",
        f"int {_NAME}(long n, const double *x, long xr, long xc, double *o, long orow, long oc)",
        "{",
        "    double *xb = NULL, *ob = NULL;",
        "    for (long s = 0; s < n; s += " + str(b) + ") {",
        f"        const long m = n - s < {b} ? n - s : {b};",
        "        const double *xs = x + s * xr;",
        "        double *os = o + s * orow;",
        f"        const int direct_in = xr == 1 && m == {b};",
        f"        const int direct_out = orow == 1 && m == {b};",
        "        if ((!direct_in && xb == NULL) || (!direct_out && ob == NULL)) {",
        f"            if (xb == NULL) xb = malloc(sizeof(double) * {max(n_args, 1) * b});",
        f"            if (ob == NULL) ob = malloc(sizeof(double) * {max(n_out, 1) * b});",
        "            if (xb == NULL || ob == NULL) { free(xb); free(ob); return -1; }",
        "        }",
        "        if (!direct_in) {",
        f"            for (long k = 0; k < {n_args}; ++k) {{",
        f"                for (long i = 0; i < m; ++i) xb[k * {b} + i] = xs[i * xr + k * xc];",
        f"                for (long i = m; i < {b}; ++i) xb[k * {b} + i] = xs[(m - 1) * xr + k * xc];",
        "            }",
        "        }",
        f"        kinerr_block(direct_in ? xs : xb, direct_in ? xc : {b},",
        f"                     direct_out ? os : ob, direct_out ? oc : {b});",
        "        if (!direct_out) {",
        f"            for (long k = 0; k < {n_out}; ++k)",
        f"                for (long i = 0; i < m; ++i) os[i * orow + k * oc] = ob[k * {b} + i];",
        "        }",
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
    """A compiled kernel: ``kernel(arguments, out=None, threads=None)``.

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
        strided = [ctypes.c_void_p, ctypes.c_long, ctypes.c_long]  # pointer, row stride, column stride
        function.argtypes = [ctypes.c_long, *strided, *strided]
        function.restype = ctypes.c_int
        self._function = function

    def _run(self, start: int, stop: int, x: np.ndarray, out: np.ndarray) -> None:
        xr, xc = (s // 8 for s in x.strides)
        orow, oc = (s // 8 for s in out.strides)
        status = self._function(
            stop - start, x.ctypes.data + 8 * start * xr, xr, xc, out.ctypes.data + 8 * start * orow, orow, oc
        )
        if status != 0:
            raise MemoryError("kinerr: the compiled kernel could not allocate its buffers")

    def __call__(self, arguments, out: np.ndarray | None = None, threads: int | None = None) -> np.ndarray:
        one = np.ndim(arguments) == 1
        x = np.asarray(arguments, dtype=np.float64)
        x = x.reshape(1, -1) if one else x
        if x.ndim != 2 or x.shape[1] != self.n_args:
            raise KinerrError(f"the compiled kernel takes rows of {self.n_args} arguments, not shape {x.shape}")
        if any(s % 8 for s in x.strides):
            x = np.array(x, order="F")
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
        if np.shares_memory(x, out):
            x = x.copy(order="F")
        workers = min(resolve_threads(threads), max(1, n // MIN_ROWS_PER_THREAD))
        if workers <= 1:
            self._run(0, n, x, out)
        else:
            blocks = -(-n // BLOCK_ROWS)
            per = -(-blocks // workers) * BLOCK_ROWS
            bounds = [(a, min(a + per, n)) for a in range(0, n, per)]
            pool = _pool(len(bounds) - 1)
            futures = [pool.submit(self._run, a, b, x, out) for a, b in bounds[1:]]
            self._run(*bounds[0], x, out)
            for future in futures:
                future.result()
        return out[0] if one else out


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


def _plan(args: Sequence, outputs: Sequence, flags: Sequence[str]) -> dict:
    """What :func:`_build` compiles: the source, the compiler, the libraries,
    the key and the library's path in the cache (``private``: a temporary
    folder used instead of a cache folder others may write into)."""
    if sys.platform.startswith(("win", "cygwin")):
        raise NotCompilable("no supported C compiler setup on Windows")
    compiler = shutil.which("cc")
    if compiler is None:
        raise NotCompilable("no C compiler: cc is not on PATH")
    size = dag_size(outputs, cap=MAX_DAG_SIZE + 1)
    if size > MAX_DAG_SIZE:
        raise NotCompilable(f"the model has more than {MAX_DAG_SIZE} distinct subexpressions")
    vector_math = _vector_math_available()
    source = c_source(args, outputs, vector_math=vector_math)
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


def _build(args: Sequence, outputs: Sequence, flags: Sequence[str]) -> ColumnKernel:
    plan = _plan(args, outputs, flags)
    target = plan["target"]

    def compile_it():
        _compile(plan["source"], plan["compiler"], flags, plan["libraries"], target)

    if not target.is_file():
        try:
            compile_it()
        except NotCompilable:
            if "-march=native" not in flags:
                raise
            # a compiler that does not know -march=native: the portable flags
            return _build(args, outputs, tuple(f for f in flags if f != "-march=native"))
    try:
        kernel = ColumnKernel(target, len(args), len(outputs), plan["digest"])
    except OSError:  # a damaged file in the cache: compile it again, once
        compile_it()
        try:
            kernel = ColumnKernel(target, len(args), len(outputs), plan["digest"])
        except OSError as exc:
            raise NotCompilable(f"the compiled kernel does not load: {exc}") from None
    kernel._private_folder = plan["private"]  # kept as long as the kernel
    return kernel


def compile_columns(args: Sequence, outputs: Sequence, flags: Sequence[str] = FLAGS) -> ColumnKernel | None:
    """The column kernel of ``outputs`` (SymEngine expressions) in ``args``
    (their symbols, in the order of the argument columns), compiled or found
    in the cache; ``None``, with one warning per process, where it cannot be
    had (no compiler, a failed compilation, a model larger than
    :data:`MAX_DAG_SIZE`, an expression with no C form).

    Example (after ``x, y = se.symbols("x y")``)::

        kernel = compile_columns([x, y], [se.sin(x) * y, x + y])
        kernel([[0.5, 2.0], [1.0, 3.0]])  # array([[0.9589..., 2.5], [2.5244..., 4.0]])
    """
    return _kernel_or_none(args, outputs, flags, stacklevel=3)


def _kernel_or_none(args: Sequence, outputs: Sequence, flags: Sequence[str], stacklevel: int) -> ColumnKernel | None:
    """:func:`compile_columns`, the warning pointing ``stacklevel`` frames up (to the user's call)."""
    outputs = [to_symengine(e) for e in outputs]
    try:
        return _build(list(args), outputs, tuple(flags))
    except NotCompilable as exc:
        _warn_once(str(exc), stacklevel)
        return None


class CompiledEvaluator(Evaluator):
    """:class:`kinerr.numeric.Evaluator` with the column kernel as its compiled
    function (``backend == "columns"``), or, where the kernel cannot be had,
    the Evaluator's own default route (one warning per process).

    Same arguments, outputs, units and methods (``arguments``,
    ``argument_vector``, ``raw``) as the Evaluator; ``raw`` of ``N`` rows
    returns a column-major ``(N, n_outputs)`` array. ``threads``: see
    :func:`resolve_threads`.
    """

    def __init__(self, model: KinematicModel, threads: int | None = None, flags: Sequence[str] = FLAGS):
        super().__init__(model, backend="numpy")  # the argument layout; a graph walk, nothing compiled
        self.threads = resolve_threads(threads)
        self.kernel = _kernel_or_none(self.args, model.flat_outputs(), flags, stacklevel=3)
        if self.kernel is None:
            super().__init__(model)
        else:
            self.backend = "columns"
            kernel, count = self.kernel, self.threads
            self._function = lambda arguments, out=None: kernel(arguments, out=out, threads=count)
