"""The model as a vectorized C kernel over columns, compiled once and cached: the kernel in this process.

:func:`compile_columns` gives the column kernel of a model's outputs, a
:class:`ColumnKernel` (the library loaded with :mod:`ctypes`);
:class:`LazyKernel` compiles a kernel only where it pays
(:data:`KERNEL_MIN_ROWS`, :data:`KERNEL_COMPILE_ROWS`; where this choice sits
among the routes of evaluation: the table of :class:`kinerr.numeric.Evaluator`).
The parts, lowest first: :mod:`kinerr.numeric.cprint` (expressions as C),
:mod:`kinerr.numeric.kernel_source` (the kernel's C source, :func:`c_source`,
around the template ``kernel.c.in``), :mod:`kinerr.numeric.ccache` (the
compiler, its flags, the disk cache), this module (loading, threads, the
fallback). The names of those modules that callers use are importable from
here too.

Numbers. The arguments and outputs are those of
:class:`kinerr.numeric.Evaluator` (its ``args`` and the model's
``flat_outputs()``, internal units: rad, mm, s); the results agree with its
LLVM route to about 1e-14 relative (measured on 20,000 random rows of the
built-in robots, each output vector against its largest component; tested
to 1e-13), and do not depend on the number of rows, the thread count or the
layout (:mod:`kinerr.numeric.kernel_source`).

Threads, not processes, and not OpenMP's. Rows are split into chunks (whole
blocks) that Python threads pass to the kernel; :mod:`ctypes` releases the
GIL during the call, so the chunks run on all cores at once. The kernel is
compiled with ``-fopenmp-simd`` (the SIMD pragmas only), not ``-fopenmp``: no
OpenMP runtime is loaded into the process (libgomp's thread pool does not
survive a ``fork``, which the CLI's tests and users' code may do), the thread
count is chosen per call (``threads=``, else the environment variable
``KINERR_THREADS``, else the cores this process may run on), and no second
thread pool competes with NumPy's.

Never required. No compiler, a failed compilation, a platform without one, or
a model larger than :data:`kinerr.numeric.ccache.MAX_DAG_SIZE` distinct subexpressions (so that the
compilation stays within seconds) makes :func:`compile_columns` return
``None`` and the caller fall back to the :class:`~kinerr.numeric.Evaluator`'s
route, with one warning per process.
"""

from __future__ import annotations

import ctypes
import os
import threading
import warnings
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError, KinerrNote
from kinerr.robot import to_symengine

# Some are re-exported: the names of the lower modules that callers import from here.
from .ccache import CACHE_ENV, COMPILE_TIMEOUT_S, FLAGS, MAX_DAG_SIZE, cache_folder, compilations, compile_library, plan  # noqa: F401
from .cprint import NotCompilable
from .kernel_source import BLOCK_ROWS, KERNEL_NAME, c_source, nominal_output, real_output  # noqa: F401

#: Below this many rows per thread, fewer threads are used.
MIN_ROWS_PER_THREAD = 2048
#: The environment variable giving the thread count.
THREADS_ENV = "KINERR_THREADS"
#: Bytes past a 64-byte boundary where each thread's work space (the kernel's
#: block buffers) starts. Measured (the FANUC's batch kernel, 1e6 configurations,
#: nominal and real, one core, every offset 0 to 56 in steps of 8): 25 % slower at
#: 0 than at any other with output columns 16 bytes past a boundary (NumPy's), 6 to
#: 9 % with output columns on one.
WORK_OFFSET = 32

_state = {"warned": False}
_lock = threading.Lock()
_pools: dict = {}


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


class ColumnKernel:
    """A compiled kernel: ``kernel(arguments, out=None, threads=None)`` or
    ``kernel.columns(n, inputs, outputs, threads=None)``.

    Called like the Evaluator's compiled function: ``arguments`` of shape
    ``(len(args),)`` gives ``(n_outputs,)``, ``(N, len(args))`` gives ``(N,
    n_outputs)`` (column-major unless ``out`` is given; any float64 layout of
    ``arguments`` and ``out`` is accepted: the kernel copies each block of
    argument rows into its buffer, row-major or column-major alike, and
    output columns laid out contiguously (``out`` in Fortran order), starting
    on 64-byte boundaries, are written the fastest).
    """

    def __init__(self, library_path: Path, n_args: int, n_outputs: int, source_hash: str):
        self.path = Path(library_path)
        self.n_args, self.n_outputs = n_args, n_outputs
        self.source_hash = source_hash
        self._library = ctypes.CDLL(str(self.path))
        function = getattr(self._library, KERNEL_NAME)
        function.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        function.argtypes += [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        function.restype = ctypes.c_int
        self._function = function
        work = getattr(self._library, f"{KERNEL_NAME}_work")
        work.argtypes, work.restype = [], ctypes.c_long
        #: doubles of the work space of one call (its block buffers)
        self.work_size = int(work())
        self._work = threading.local()  # each thread's work space, reused from call to call

    def _work_space(self) -> np.ndarray:
        """This thread's work space: allocated (and first touched) by the thread
        on its first call, then reused (a buffer allocated per call, half a
        megabyte with blocks of 1,024 rows, came back to the system and page
        faulted again on every call). It starts half a cache line past a
        64-byte boundary (:data:`WORK_OFFSET`)."""
        work = getattr(self._work, "array", None)
        if work is None:
            space = np.zeros(self.work_size + 8)
            first = (WORK_OFFSET - space.ctypes.data) % 64 // 8
            work = self._work.array = space[first : first + self.work_size]
        return work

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
            if self._function(start, stop, *addresses, self._work_space().ctypes.data) != 0:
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
            out = aligned_columns(n, self.n_outputs)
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


def aligned_columns(n_rows: int, width: int) -> np.ndarray:
    """An uninitialised (n_rows, width) Fortran-ordered float64 array that
    starts on a 64-byte boundary (every column does where n_rows is a multiple
    of 8), for the kernel's stores: NumPy aligns to 16 bytes, and the kernel's
    vector stores into columns off a cache-line boundary cost it about a fifth
    more (measured, the FANUC's batch kernel, 1e6 configurations, nominal and
    real, one core). Its pages are first touched by whoever writes them first
    (the kernel's threads, each its own rows)."""
    space = np.empty(n_rows * width + 8)
    first = (-space.ctypes.data) % 64 // 8
    return space[first : first + n_rows * width].reshape(width, n_rows).T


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


def _build(
    args: Sequence, outputs: Sequence, flags: Sequence[str], options: dict, compile: bool = True
) -> ColumnKernel | None:
    planned = plan(args, outputs, flags, options)
    target = planned["target"]
    n_outputs = len(outputs) * (2 if options.get("zero") else 1) + len(options.get("extra", ()))
    if not compile and not target.is_file():
        return None

    def compile_it():
        compile_library(planned["source"], planned["compiler"], flags, planned["libraries"], target)

    if not target.is_file():
        try:
            compile_it()
        except NotCompilable:
            if "-march=native" not in flags:
                raise
            # a compiler that does not know -march=native: the portable flags
            return _build(args, outputs, tuple(f for f in flags if f != "-march=native"), options)
    try:
        kernel = ColumnKernel(target, len(args), n_outputs, planned["digest"])
    except OSError:  # a damaged file in the cache: compile it again, once
        compile_it()
        try:
            kernel = ColumnKernel(target, len(args), n_outputs, planned["digest"])
        except OSError as exc:
            raise NotCompilable(f"the compiled kernel does not load: {exc}") from None
    kernel._private_folder = planned["private"]  # kept as long as the kernel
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
    :data:`~kinerr.numeric.ccache.MAX_DAG_SIZE`, an expression with no C form). ``scales``,
    ``zero``, ``extra``, ``affine``: see :func:`c_source` (the kernel's output
    columns are ``outputs``, then the nominal ones if ``zero``, then
    ``extra``). With ``compile`` False, only a kernel already in the disk
    cache is returned (else None, silently): for callers that take the kernel
    only where it costs nothing.

    Example (after ``x, y = se.symbols("x y")``)::

        kernel = compile_columns([x, y], [se.sin(x) * y, x + y])
        kernel([[0.5, 2.0], [1.0, 3.0]])  # array([[0.9589..., 2.5], [2.5244..., 4.0]])
    """
    options = {"scales": scales, "zero": tuple(zero), "extra": tuple(to_symengine(e) for e in extra)}
    if affine:
        options["affine"] = dict(affine)
    return _kernel_or_none(args, outputs, flags, stacklevel=3, options=options, compile=compile)


#: Calls of at least this many rows take a kernel that is already compiled
#: (found in the disk cache once per :class:`LazyKernel`: 5 to 12 ms for the
#: built-in robots' batch kernels, to write its source and load it; less than
#: the LLVM compilation it spares). Measured (``benchmarks/vectorized.py
#: --break-even``, docs/topics/speed.md#when-the-kernel-pays): one
#: ``evaluate_batch`` call of 64 rows took 50 to 55 us by the kernel against
#: 68 to 100 by the LLVM route, of 256 rows 59 to 70 against 103 to 182.
KERNEL_MIN_ROWS = 256
#: The kernel is compiled (if need be) once a :class:`LazyKernel` has been
#: asked for this many rows in all (calls of any size, and the rows announced
#: by :func:`expect_rows`): about the break-even of its compilation, measured
#: at 1.0e6 (the Panda) to 1.6e6 (the FANUC) configurations with every result
#: on 2 cores (compiled in 0.34 to 0.49 s, the kernel saving 0.22 to 0.48 us a
#: configuration against the LLVM route); once compiled it is in the disk
#: cache for every later process.
KERNEL_COMPILE_ROWS = 1_000_000


class LazyKernel:
    """The kernel of :func:`compile_columns` ``(args, outputs, **options)``,
    looked up or compiled on first need: :meth:`for_rows` gives it for a call
    of ``rows`` rows where that pays, else None: calls of
    :data:`KERNEL_MIN_ROWS` rows or more take it if it is compiled (in the
    disk cache, searched once), and it is compiled once calls have asked for
    :data:`KERNEL_COMPILE_ROWS` rows in all (one large call, a caller's many
    chunks, or rows announced by :meth:`expect`). This is the column
    kernel's place among the routes of evaluation: see the table of
    :class:`kinerr.numeric.Evaluator`."""

    def __init__(self, args: Sequence, outputs, **options):
        # ``outputs``: the expressions, or a function giving them (made on first need)
        self.args, self.options = list(args), options
        self._outputs = outputs if callable(outputs) else list(outputs)
        self._kernel = None
        self._looked_up = False  # the disk cache was searched
        self._compiled = False  # a compilation was attempted
        self._rows = 0  # rows asked for (calls and announcements)
        #: calls that took the kernel (for tests and benchmarks)
        self.kernel_calls = 0

    @property
    def outputs(self) -> list:
        """The output expressions (made now if they were given as a function)."""
        if callable(self._outputs):
            self._outputs = list(self._outputs())
        return self._outputs

    def get(self, compile: bool = True) -> ColumnKernel | None:
        """The kernel, compiled if need be (``compile``) or only if in the cache."""
        if self._kernel is None and not self._compiled and (compile or not self._looked_up):
            self._kernel = compile_columns(self.args, self.outputs, **self.options, compile=compile)
            self._looked_up = True
            self._compiled = compile
        return self._kernel

    def for_rows(self, rows: int) -> ColumnKernel | None:
        """The kernel for a call of ``rows`` rows, or None (the caller's own route)."""
        self._rows += rows
        if rows < KERNEL_MIN_ROWS:
            return None
        kernel = self.get(compile=self._rows >= KERNEL_COMPILE_ROWS)
        if kernel is not None:
            self.kernel_calls += 1
        return kernel

    def expect(self, rows: int) -> ColumnKernel | None:
        """Announce ``rows`` rows to come (a command that knows its size): they
        count towards :data:`KERNEL_COMPILE_ROWS` now, so that the kernel is
        compiled at once (before the first call) where they reach it, else
        looked up in the disk cache. Returns the kernel, or None."""
        self._rows += int(rows)
        if self._rows < KERNEL_MIN_ROWS:
            return None
        return self.get(compile=self._rows >= KERNEL_COMPILE_ROWS)


def lazy_kernels_of(target) -> list[LazyKernel]:
    """The :class:`LazyKernel` of ``target``, as a list (empty where it has
    none): a LazyKernel, or the first one found as ``target.lazy``
    (:class:`kinerr.numeric.BatchEvaluator`; the torque kernel of a
    :class:`kinerr.numeric.DynamicsEvaluator`, which
    :func:`kinerr.numeric.batch_torques` uses), as the ``lazy`` of its compiled
    function ``_function`` (an :class:`kinerr.numeric.Evaluator` of the
    default route, a sensitivity evaluator), or in its ``evaluator`` (a
    DynamicsEvaluator off the default route). Nothing is compiled."""
    x = target
    for _ in range(4):
        if isinstance(x, LazyKernel):
            return [x]
        if isinstance(getattr(x, "lazy", None), LazyKernel):
            return [x.lazy]
        following = getattr(x, "_function", None)
        x = following if following is not None and hasattr(following, "lazy") else getattr(x, "evaluator", None)
        if x is None:
            break
    return []


def expect_rows(target, rows: int) -> list[ColumnKernel | None]:
    """Announce ``rows`` rows (configurations, samples, poses) that a command
    is about to evaluate with ``target`` (see :func:`lazy_kernels_of`):
    :meth:`LazyKernel.expect` of each of its kernels, so that a kernel is
    compiled at once where the rows reach :data:`KERNEL_COMPILE_ROWS` (else
    looked up in the disk cache, from :data:`KERNEL_MIN_ROWS` rows). Returns
    the kernels (None where not had). For the CLI commands that know their
    size before they start (a trajectory's samples, a grid, a Monte Carlo)."""
    return [lazy.expect(rows) for lazy in lazy_kernels_of(target)]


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
