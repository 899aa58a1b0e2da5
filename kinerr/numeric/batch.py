"""Batched evaluation: nominal, real and delta over many configurations.

:func:`evaluate_batch` takes arrays of joint values (shape ``(N, n)``) and
errors (shared, shape ``(m,)``, or one set per row, ``(N, m)``) and returns every
requested output for the nominal geometry (errors 0), the real one, and delta
= nominal - real, as arrays. It runs the model compiled once
(:class:`kinerr.numeric.evaluate.Evaluator`: SymEngine's LLVM JIT with the common
subexpressions of all outputs shared) over chunks of rows, so the work space
stays bounded whatever N is, or, from a few hundred rows where it is compiled,
the compiled column kernel (:mod:`kinerr.numeric.compiled`), which splits the
rows between the machine's cores by threads (no processes, no shared memory);
the LLVM route runs on one thread. Which route, when: the table of
:class:`kinerr.numeric.Evaluator` and :class:`kinerr.numeric.compiled.LazyKernel`.

Units as in :mod:`kinerr.numeric.evaluate`: deg and mm in; mm, mm/s, mm/s^2, deg/s,
deg/s^2 out; every vector in frame ``{0}``.

Memory: the outputs asked for are allocated in full, 8 bytes per number
(``N x 24`` for nominal or real with all quantities, ``N x 25`` for delta),
plus ``chunk_size`` rows of work space. For N = 10 million ask only for what
you need (``quantities``, ``results``), or stream with :func:`iter_batches`.
Pass ``out=`` a previous result of the same shape to reuse its memory.

Non-finite input (NaN or inf) is not rejected: it propagates to NaN in the
outputs of its own row only, and :attr:`BatchResult.invalid` marks those rows.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.symbolic import QUANTITIES, KinematicModel
from kinerr.units import STANDARD_GRAVITY

from . import compiled as _compiled
from .evaluate import Evaluator, evaluator_of, shared
from .lambdify import lambdify
from .numpy_route import numpy_function

RESULTS = ("nominal", "real", "delta")
_SIZES = {"position": 3, "rotation": 9, "v": 3, "omega": 3, "v_dot": 3, "omega_dot": 3}
_ANGULAR = ("omega", "omega_dot")
#: Rows per chunk: small enough for the work space to stay in cache.
DEFAULT_CHUNK = 4096


def _raw_columns() -> dict:
    """Columns of each quantity in the compiled function's 24 outputs."""
    columns, k = {}, 0
    for name in QUANTITIES:
        columns[name] = (k, k + _SIZES[name])
        k += _SIZES[name]
    return columns


_RAW_COLUMNS = _raw_columns()
_RAW_WIDTH = 24
_ROTATION = slice(*_RAW_COLUMNS["rotation"])


def _layout(quantities, results) -> dict:
    """Columns of each (result, name) in its result's block, and the block widths.

    With every quantity selected the nominal and real blocks are the compiled
    function's 24 outputs as they come, and the delta block is the 24
    differences (the rotation's 9 are not shown) followed by the rotation angle;
    otherwise each block holds only the selected columns."""
    full = quantities == QUANTITIES
    columns, widths = {}, {}
    for result in results:
        k = 0
        names = [q for q in quantities if not (result == "delta" and q == "rotation")]
        for name in QUANTITIES if full else names:
            width = _SIZES[name]
            if name in names:
                columns[result, name] = (k, k + width)
            k += width
        if result == "delta" and "rotation" in quantities:
            columns[result, "rotation_angle"] = (k, k + 1)
            k += 1
        widths[result] = k
    return {"columns": columns, "widths": widths, "full": full}


class BatchEvaluator:
    """The model compiled for batches, outputs in interface units.

    Built from an :class:`~kinerr.numeric.evaluate.Evaluator` (same arguments:
    internal units, errors in one block), it is one SymEngine LLVM function
    (NumPy where the Evaluator takes the NumPy route) with the common
    subexpressions of all outputs shared (``cse=True``): position (mm),
    rotation (row by row), v (mm/s), omega (deg/s), v_dot (mm/s^2), omega_dot
    (deg/s^2) of the end effector in frame ``{0}``, 24 numbers per row. A
    chunk of rows is evaluated with its errors (real), then by the same
    function with the errors set to 0 (nominal), so that the nominal model is
    exactly the real one with zero errors; then ``delta = nominal - real`` and
    the rotation angle

    .. math:: \\theta = \\operatorname{atan2}\\left(\\tfrac12 \\lVert \\operatorname{vee}(M - M^T) \\rVert,
              \\tfrac12 (\\operatorname{tr} M - 1)\\right), \\quad M = R_{nom}^T R_{real}

    (degrees) follow with NumPy. Batches from a few hundred rows take its
    column kernel instead where it is compiled, which computes all of it in
    one pass (:func:`kernel_extra_outputs`; when: the table of routes of
    :class:`kinerr.numeric.Evaluator`), its nominal outputs by a program of
    their own: the outputs with the errors substituted by 0 before the common
    subexpressions (about half the real program's temporaries for the dh
    error models: the PUMA's 91 against 186), equal to the real program at
    zero errors to a few 1e-15 relative, and a row whose errors are all 0
    takes them as its real outputs too, so that zero errors give exactly zero
    delta on both routes (:func:`kinerr.numeric.kernel_source.c_source`).
    Nothing is compiled before the first call.

    Parameters
    ----------
    evaluator : Evaluator
        The model's evaluator (``Evaluator(model)``), whose argument layout
        and route are taken.

    Attributes
    ----------
    evaluator : Evaluator
        ``evaluator``.
    args : list of symengine.Symbol
        The arguments (``evaluator.args``), internal units (rad, mm).
    lazy : kinerr.numeric.compiled.LazyKernel
        The column kernel, looked up or compiled on first need.
    """

    def __init__(self, evaluator: Evaluator):
        self.evaluator = evaluator
        self.args = evaluator.args
        model = evaluator.model
        degrees = 180 / se.pi
        outputs = []
        for name in QUANTITIES:
            factor = degrees if name in _ANGULAR else 1
            outputs.extend(factor * e for e in model.frame0[name])
        self._outputs = outputs
        self._function = None
        scales = np.concatenate([*evaluator.block_scales, [1.0] * int(evaluator.model.gravity)])
        self.lazy = _compiled.LazyKernel(
            self.args,
            outputs,
            scales=scales,
            zero=range(evaluator.error_columns.start, evaluator.error_columns.stop),
            extra=kernel_extra_outputs(),
        )

    def __call__(self, args: np.ndarray, out: np.ndarray) -> None:
        """Evaluate argument rows (rows, n_args) into ``out`` (rows, 24)."""
        self.prepare()
        self._function(args, out=out)

    def prepare(self) -> None:
        """Compile the LLVM (or NumPy) function, if not yet done."""
        if self._function is None:
            if self.evaluator.backend == "numpy":
                self._function = numpy_function(self.args, self._outputs)
            else:
                backend = "llvm" if self.evaluator.backend == "columns" else self.evaluator.backend
                self._function = lambdify(self.args, self._outputs, backend=backend)

    @property
    def kernel(self):
        """The compiled column kernel of the batch (:func:`kernel_extra_outputs`),
        compiled if need be, or None where it cannot be had (said once,
        :mod:`kinerr.numeric.compiled`)."""
        return self.lazy.get(compile=True)

    @property
    def _kernel(self):
        """The kernel if it was found or compiled (for tests), else None."""
        return self.lazy._kernel


@dataclass(frozen=True)
class BatchResult:
    """Outputs of :func:`evaluate_batch` and :func:`iter_batches`, every vector
    in frame ``{0}``, interface units.

    ``nominal[name]`` and ``real[name]`` are arrays of shape ``(N, 3)``
    (``(N, 3, 3)`` for rotation); ``delta[name]`` is nominal - real for the
    vector quantities and ``delta["rotation_angle"]`` the angle (deg) of
    ``R_nominal^T R_real``, shape ``(N,)``. All are views of the dense blocks
    ``blocks[result]`` (one per result, shape ``(N, width)``).

    Parameters
    ----------
    quantities : tuple of str
        The quantities computed, in the order of
        :data:`kinerr.symbolic.QUANTITIES` (``position`` mm, ``rotation``,
        ``v`` mm/s, ``omega`` deg/s, ``v_dot`` mm/s^2, ``omega_dot`` deg/s^2).
    results : tuple of str
        The results kept, among ``"nominal"``, ``"real"``, ``"delta"``.
    blocks : dict of str to numpy.ndarray
        One dense ``(N, width)`` float64 block per result.
    columns : dict of (str, str) to (int, int)
        The columns ``[a, b)`` of each ``(result, quantity)`` in its block.

    Attributes
    ----------
    quantities, results, blocks, columns
        As given (a frozen dataclass).
    nominal, real, delta : dict of str to numpy.ndarray
        Views of the blocks by quantity (above).
    n_rows : int
        N.

    :attr:`invalid` marks the rows whose outputs are not finite.
    """

    quantities: tuple
    results: tuple
    blocks: dict
    columns: dict

    @property
    def n_rows(self) -> int:
        return next(iter(self.blocks.values())).shape[0]

    @property
    def invalid(self) -> np.ndarray:
        """True on rows whose outputs are not finite (NaN or inf in that row's input)."""
        bad = np.zeros(self.n_rows, dtype=bool)
        for block in self.blocks.values():
            bad |= ~np.isfinite(block).all(axis=1)
        return bad

    def _views(self, result: str) -> dict:
        views = {}
        for (res, name), (a, b) in self.columns.items():
            if res == result:
                block = self.blocks[res]
                view = block[:, a] if name == "rotation_angle" else block[:, a:b]
                views[name] = view.reshape(-1, 3, 3) if name == "rotation" else view
        return views

    @property
    def nominal(self) -> dict:
        return self._views("nominal")

    @property
    def real(self) -> dict:
        return self._views("real")

    @property
    def delta(self) -> dict:
        return self._views("delta")


def _as_rows(value, name: str, n_columns: int) -> np.ndarray:
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise KinerrError(f"{name}: not an array of numbers ({exc})") from None
    if array.dtype == bool or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise KinerrError(f"{name}: expected real numbers, got dtype {array.dtype}")
    if array.ndim == 1:
        array = array[np.newaxis, :]
    if array.ndim != 2 or array.shape[1] != n_columns:
        raise KinerrError(f"{name}: expected shape (N, {n_columns}) or ({n_columns},), got {np.shape(value)}")
    return array.astype(float, copy=False)


@dataclass(frozen=True)
class _Batch:
    """Validated inputs: each a (1, k) row shared by all, or (N, k)."""

    blocks: tuple  # q, qd, qdd, errors, parameters
    g: float
    n_rows: int

    def fill_arguments(self, evaluator: Evaluator, start: int, stop: int, args: np.ndarray) -> None:
        """Write rows ``start:stop`` of the argument matrix into ``args`` (internal units).

        Column by column: NumPy copies one long strided column far faster than
        many short rows."""
        k = 0
        for block, scale in zip(self.blocks, evaluator.block_scales):
            shared = block.shape[0] == 1
            for c in range(block.shape[1]):
                if shared:
                    args[:, k] = block[0, c] * scale[c]
                else:
                    np.multiply(block[start:stop, c], scale[c], out=args[:, k])
                k += 1
        if evaluator.model.gravity:
            args[:, k] = self.g


def _validate(evaluator: Evaluator, q, qd, qdd, errors, parameters, g) -> _Batch:
    robot = evaluator.model.robot
    n, m = robot.n, len(evaluator.errors)
    if parameters is None:
        parameters = [value for _, value in robot.parameters]
    blocks = (
        _as_rows(q, "q", n),
        _as_rows(np.zeros(n) if qd is None else qd, "qd", n),
        _as_rows(np.zeros(n) if qdd is None else qdd, "qdd", n),
        _as_rows(np.zeros(m) if errors is None else errors, "errors", m),
        _as_rows(parameters, "parameters", len(robot.parameters)),
    )
    names = ("q", "qd", "qdd", "errors", "parameters")
    n_rows = blocks[0].shape[0] if np.ndim(q) == 2 else max(b.shape[0] for b in blocks)
    for name, block in zip(names, blocks):
        if block.shape[0] not in (1, n_rows):
            raise KinerrError(f"{name}: has {block.shape[0]} rows where the batch has {n_rows}")
    if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g):
        raise KinerrError(f"g: {g!r} is not a finite number")
    return _Batch(blocks, float(g), n_rows)


def _check_selection(quantities, results):
    quantities, results = tuple(quantities), tuple(results)
    for name in quantities:
        if name not in QUANTITIES:
            raise KinerrError(f"unknown quantity {name!r} (use {', '.join(QUANTITIES)})")
    for name in results:
        if name not in RESULTS:
            raise KinerrError(f"unknown result {name!r} (use nominal, real, delta)")
    if not quantities or not results:
        raise KinerrError("ask for at least one quantity and one result")
    return tuple(q for q in QUANTITIES if q in quantities), tuple(r for r in RESULTS if r in results)


class _Worker:
    """Evaluates chunks of one batch into a result's blocks."""

    def __init__(self, compiled: BatchEvaluator, batch: _Batch, result: BatchResult, chunk_size: int):
        self.compiled, self.batch, self.result, self.chunk = compiled, batch, result, chunk_size
        rows = min(chunk_size, max(batch.n_rows, 1))
        self.args = np.empty((rows, len(compiled.args)))
        self.scratch = {"real": np.empty((rows, _RAW_WIDTH)), "nominal": np.empty((rows, _RAW_WIDTH))}
        self.error_columns = compiled.evaluator.error_columns
        wanted = set(result.results)
        self.need_real = bool(wanted & {"real", "delta"})
        self.need_nominal = bool(wanted & {"nominal", "delta"})
        self.full = result.quantities == QUANTITIES

    def run(self, start: int, stop: int) -> None:
        for a in range(start, stop, self.chunk):
            self._chunk(a, min(a + self.chunk, stop))

    def _target(self, result: str, a: int, b: int) -> np.ndarray:
        """Where the compiled function writes: straight into the result's block
        when it holds all 24 outputs, else into scratch space."""
        block = self.result.blocks.get(result)
        if self.full and block is not None:
            return block[a:b]
        return self.scratch[result][: b - a]

    def _chunk(self, a: int, b: int) -> None:
        args = self.args[: b - a]
        self.batch.fill_arguments(self.compiled.evaluator, a, b, args)
        real = nominal = None
        if self.need_real:
            real = self._target("real", a, b)
            self.compiled(args, real)
        if self.need_nominal:
            args[:, self.error_columns] = 0.0
            nominal = self._target("nominal", a, b)
            self.compiled(args, nominal)
        blocks = self.result.blocks
        if "delta" in blocks:
            delta = blocks["delta"][a:b]
            if self.full:
                np.subtract(nominal, real, out=delta[:, :_RAW_WIDTH])
        for (result, name), (c0, c1) in self.result.columns.items():
            if name == "rotation_angle":
                _rotation_angles(nominal[:, _ROTATION], real[:, _ROTATION], blocks[result][a:b, c0])
            elif not self.full:
                o0, o1 = _RAW_COLUMNS[name]
                if result == "delta":
                    np.subtract(nominal[:, o0:o1], real[:, o0:o1], out=blocks[result][a:b, c0:c1])
                else:
                    blocks[result][a:b, c0:c1] = (nominal if result == "nominal" else real)[:, o0:o1]


def kernel_extra_outputs() -> list:
    """The batch kernel's columns after the real (0-23) and the nominal (24-47)
    outputs: ``delta = nominal - real`` of the 24 (48-71), then the rotation
    angle (72, deg) of :func:`_rotation_angles`, as expressions in the
    kernel's output symbols."""
    real = [_compiled.real_output(j) for j in range(_RAW_WIDTH)]
    nominal = [_compiled.nominal_output(j) for j in range(_RAW_WIDTH)]
    a, b = nominal[_ROTATION], real[_ROTATION]

    def m(i, k):  # (a^T b)_ik
        return a[i] * b[k] + a[3 + i] * b[3 + k] + a[6 + i] * b[6 + k]

    sx, sy, sz = m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)
    trace = sum(x * y for x, y in zip(a, b))
    half = se.RealDouble(0.5)
    angle = se.RealDouble(180.0 / math.pi) * se.atan2(half * se.sqrt(sx * sx + sy * sy + sz * sz), half * (trace - 1))
    return [n - r for n, r in zip(nominal, real)] + [angle]


_KERNEL_BASE = {"real": 0, "nominal": _RAW_WIDTH, "delta": 2 * _RAW_WIDTH}
_KERNEL_ANGLE = 3 * _RAW_WIDTH


def _run_kernel(kernel, batch: _Batch, result: BatchResult, start: int, stop: int, threads: int) -> None:
    """Rows ``start:stop`` of ``batch`` through the column kernel, straight
    into the result's blocks (no argument matrix, no scratch space: the kernel
    reads the input columns, converts their units and writes every output
    column where it belongs). The columns' addresses are computed from each
    block's address (one look-up a block, not a checked NumPy column a column:
    about 140 us a call that way, more than the kernel takes for a few
    thousand rows)."""
    pointers = _kernel_pointers(kernel, batch, result, start)
    if pointers is None:  # an unusual layout or an output over an input: the checked way
        _run_kernel_columns(kernel, batch, result, start, stop, threads)
        return
    kernel._run(stop - start, pointers[0], threads, keep=pointers[1])


def _kernel_pointers(kernel, batch: _Batch, result: BatchResult, start: int):
    """The kernel's pointer and stride arrays for rows from ``start`` (and the
    arrays to keep alive), or None where the blocks are not float64 columns
    of whole doubles or an output block may share memory with an input.
    Plain Python integers, one NumPy array each at the end: a NumPy operation
    a block cost more than the kernel on a few hundred rows."""
    inputs = [block for block in batch.blocks if block.shape[1]]
    outputs = list(result.blocks.values())
    address = {}
    for block in inputs + outputs:
        if block.dtype != np.float64 or block.strides[0] % 8 or block.strides[1] % 8:
            return None
        address[id(block)] = block.ctypes.data
        if address[id(block)] % 8:
            return None
    if not all(block.flags.writeable for block in outputs):
        return None
    if any(np.may_share_memory(a, b) for a in inputs for b in outputs):
        return None
    x_pointers, x_strides = [], []
    for block in inputs:
        shared = block.shape[0] == 1
        base = address[id(block)] + (0 if shared else start * block.strides[0])
        column = block.strides[1]
        x_pointers += [base + c * column for c in range(block.shape[1])]
        x_strides += [0 if shared else block.strides[0] // 8] * block.shape[1]
    keep = [batch, result]
    if len(x_pointers) < kernel.n_args:  # gravity
        g = np.array([batch.g])
        keep.append(g)
        x_pointers.append(g.ctypes.data)
        x_strides.append(0)
    o_pointers = [0] * kernel.n_outputs
    o_strides = [0] * kernel.n_outputs
    full = result.quantities == QUANTITIES
    spans = []  # (result, first kernel column, first block column, columns)
    if full:  # all 24 columns as they come, those of quantities not shown (delta's rotation) too
        spans += [(res, _KERNEL_BASE[res], 0, _RAW_WIDTH) for res in result.blocks]
    for (res, name), (c0, c1) in result.columns.items():
        if name == "rotation_angle":
            spans.append((res, _KERNEL_ANGLE, c0, 1))
        elif not full:
            spans.append((res, _KERNEL_BASE[res] + _RAW_COLUMNS[name][0], c0, c1 - c0))
    for res, first, c0, width in spans:
        block = result.blocks[res]
        base, (row, column) = address[id(block)] + start * block.strides[0], block.strides
        o_pointers[first : first + width] = [base + (c0 + j) * column for j in range(width)]
        o_strides[first : first + width] = [row // 8] * width
    pointers = tuple(np.array(v, dtype=np.int64) for v in (x_pointers, x_strides, o_pointers, o_strides))
    return pointers, keep


def _run_kernel_columns(kernel, batch: _Batch, result: BatchResult, start: int, stop: int, threads: int) -> None:
    """:func:`_run_kernel` column by column, through :meth:`ColumnKernel.columns`
    (which checks every column and copies inputs that an output overlaps)."""
    n = stop - start
    inputs = []
    for block in batch.blocks:
        for c in range(block.shape[1]):
            column = block[:, c]
            inputs.append(np.broadcast_to(column[:1], (n,)) if block.shape[0] == 1 else column[start:stop])
    if len(inputs) < kernel.n_args:  # gravity
        inputs.append(batch.g)
    outputs = [None] * kernel.n_outputs
    full = result.quantities == QUANTITIES
    for res, block in result.blocks.items():
        if full:
            for c in range(_RAW_WIDTH):
                outputs[_KERNEL_BASE[res] + c] = block[start:stop, c]
    for (res, name), (c0, c1) in result.columns.items():
        block = result.blocks[res]
        if name == "rotation_angle":
            outputs[_KERNEL_ANGLE] = block[start:stop, c0]
            continue
        if full:  # mapped above, column for column
            continue
        o0 = _KERNEL_BASE[res] + _RAW_COLUMNS[name][0]
        for j in range(c1 - c0):
            outputs[o0 + j] = block[start:stop, c0 + j]
    kernel.columns(n, inputs, outputs, threads=threads)


def _rotation_angles(R_nom: np.ndarray, R_real: np.ndarray, out: np.ndarray) -> None:
    """Angle (deg) of ``R_nom^T R_real`` per row, robust near 0 and 180 deg.
    ``R_nom``, ``R_real``: (rows, 9), row-major 3x3 blocks."""
    a, b = R_nom, R_real

    def m(i, k):  # (a^T b)_ik = sum_j a_ji b_jk
        return a[:, i] * b[:, k] + a[:, 3 + i] * b[:, 3 + k] + a[:, 6 + i] * b[:, 6 + k]

    sx, sy, sz = m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)
    trace = np.einsum("ij,ij->i", a, b)
    np.degrees(np.arctan2(0.5 * np.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (trace - 1.0)), out=out)


def _new_result(quantities, results, n_rows: int, order: str = "C") -> BatchResult:
    layout = _layout(quantities, results)
    if order == "F":
        blocks = {r: _compiled.aligned_columns(n_rows, layout["widths"][r]) for r in results}
    else:
        blocks = {r: np.empty((n_rows, layout["widths"][r])) for r in results}
    return BatchResult(quantities=quantities, results=results, blocks=blocks, columns=layout["columns"])


def batch_evaluator_of(model: KinematicModel) -> BatchEvaluator:
    """The model's :class:`BatchEvaluator`, made once per model (kinerr.numeric.evaluate.shared): every
    call of :func:`evaluate_batch` without ``evaluator=`` shares it, its compiled functions and the
    kernel's count of the rows asked for."""
    return shared(model, "BatchEvaluator", lambda: BatchEvaluator(evaluator_of(model)))


def evaluate_batch(
    model: KinematicModel,
    q,
    qd=None,
    qdd=None,
    errors=None,
    parameters=None,
    *,
    g: float = STANDARD_GRAVITY,
    quantities: Sequence[str] = QUANTITIES,
    results: Sequence[str] = RESULTS,
    chunk_size: int = DEFAULT_CHUNK,
    workers: int | None = None,
    evaluator: BatchEvaluator | None = None,
    out: BatchResult | None = None,
    kernel: bool | None = None,
) -> BatchResult:
    """Nominal, real and delta of the end effector for a batch of configurations.

    Parameters
    ----------
    model : KinematicModel
    q, qd, qdd : array-like, shape (N, n) or (n,)
        Joint coordinates (deg or mm), velocities (per s), accelerations
        (per s^2); a single row is shared by all rows. ``qd``, ``qdd`` default 0.
    errors : array-like, shape (N, m) or (m,), optional
        Every error of :func:`kinerr.numeric.evaluate.error_symbols` (``dq`` first),
        in deg or mm; default zero. Shared, or one set per row.
    parameters : array-like, shape (N, p) or (p,), optional
        Nominal parameters (mm), in the robot's order; default the robot's.
    g : float
        Gravity (mm/s^2), for models derived with gravity.
    quantities, results :
        Outputs to compute and keep (default all).
    chunk_size : int
        Rows evaluated at once.
    workers : int, optional
        Threads of the column kernel (default ``$KINERR_THREADS``, else the
        cores this process may use); the LLVM route runs on one thread.
    evaluator : BatchEvaluator, optional
        The compiled model (``BatchEvaluator(Evaluator(model))``), to reuse
        between calls.
    out : BatchResult, optional
        A previous result with the same rows and selection, overwritten.
    kernel : bool, optional
        True: evaluate with the compiled column kernel (:mod:`kinerr.numeric.compiled`:
        nominal, real, delta and the rotation angle in one pass over the rows,
        on ``workers`` threads), or, where it cannot be had (said once), the
        LLVM function; False: the LLVM function. Default (None): the rule of
        the table of routes of :class:`kinerr.numeric.Evaluator` (large
        batches take the kernel).

    Returns
    -------
    BatchResult
        Nominal, real and delta of the end effector in frame ``{0}``, mm,
        mm/s, mm/s^2, deg/s, deg/s^2 (the angle in deg). Its blocks are
        column-major (Fortran order) when the kernel computed them: each
        output column is contiguous, and a new block starts on a 64-byte
        boundary.

    Raises
    ------
    KinerrError
        An unknown quantity or result, an empty selection, an array of the
        wrong shape or type, rows that do not match, a ``g`` that is not a
        finite number, a ``chunk_size`` or ``workers`` that is not a whole
        number of at least 1, an ``evaluator`` of another model, or an
        ``out`` of another selection or number of rows.

    >>> import kinerr
    >>> model = kinerr.derive_model(kinerr.load_robot("puma-560"))
    >>> result = evaluate_batch(model, np.zeros((4, 6)), errors=np.full(24, 0.01))
    >>> result.real["position"].shape, result.delta["rotation_angle"].shape
    ((4, 3), (4,))
    """
    quantities, results = _check_selection(quantities, results)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise KinerrError("chunk_size must be a whole number of at least 1")
    compiled = evaluator or batch_evaluator_of(model)
    if compiled.evaluator.model is not model:
        raise KinerrError("the evaluator was built for another model")
    batch = _validate(compiled.evaluator, q, qd, qdd, errors, parameters, g)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise KinerrError("workers must be a whole number of at least 1")
    if out is not None and (out.quantities, out.results, out.n_rows) != (quantities, results, batch.n_rows):
        raise KinerrError("out= holds another selection or number of rows")
    if kernel is None:
        column_kernel = compiled.lazy.for_rows(batch.n_rows)
    else:
        column_kernel = compiled.kernel if kernel else None
    if column_kernel is not None:
        result = out if out is not None else _new_result(quantities, results, batch.n_rows, order="F")
        _run_kernel(column_kernel, batch, result, 0, batch.n_rows, _compiled.resolve_threads(workers))
        return result
    # The LLVM route runs on one thread. Measured on 2 cores (1e6 configurations of the
    # Panda, nominal + real): the forked worker processes of earlier versions won 1.13x
    # (0.92 s against 0.82 s) and chunks on two threads 0.81x to 1.10x, so neither is kept.
    result = out if out is not None else _new_result(quantities, results, batch.n_rows)
    _Worker(compiled, batch, result, chunk_size).run(0, batch.n_rows)
    return result


def iter_batches(
    model: KinematicModel,
    q,
    qd=None,
    qdd=None,
    errors=None,
    parameters=None,
    *,
    g: float = STANDARD_GRAVITY,
    quantities: Sequence[str] = QUANTITIES,
    results: Sequence[str] = RESULTS,
    chunk_size: int = 65536,
    evaluator: BatchEvaluator | None = None,
) -> Iterator[tuple[slice, BatchResult]]:
    """Stream the outputs: yields ``(rows, result)`` for consecutive row slices,
    ``result`` a :class:`BatchResult` of those rows only. Memory stays bounded
    by ``chunk_size`` rows, so any N fits.

    Parameters
    ----------
    model, q, qd, qdd, errors, parameters, g, quantities, results, evaluator :
        As for :func:`evaluate_batch` (deg or mm; per s, per s^2; gravity
        mm/s^2).
    chunk_size : int
        Rows per yielded result.

    Yields
    ------
    rows : slice
        The rows of the batch in ``result``.
    result : BatchResult
        Their nominal, real and delta, frame ``{0}``, interface units
        (every chunk by the route :func:`evaluate_batch` takes for all the
        rows: the column kernel where it is compiled and the rows are many,
        else the LLVM or NumPy function, on one thread).

    Raises
    ------
    KinerrError
        As :func:`evaluate_batch`, when the first result is asked for.
    """
    quantities, results = _check_selection(quantities, results)
    compiled = evaluator or batch_evaluator_of(model)
    batch = _validate(compiled.evaluator, q, qd, qdd, errors, parameters, g)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise KinerrError("chunk_size must be a whole number of at least 1")
    # one route for the whole stream (the rule of evaluate_batch for all its rows), so that
    # every chunk, the last short one too, has the numbers of one evaluate_batch call
    column_kernel = compiled.lazy.for_rows(batch.n_rows)
    threads = _compiled.resolve_threads()
    for start in range(0, batch.n_rows, chunk_size):
        stop = min(start + chunk_size, batch.n_rows)
        part = _Batch(tuple(b if b.shape[0] == 1 else b[start:stop] for b in batch.blocks), batch.g, stop - start)
        if column_kernel is not None:
            result = _new_result(quantities, results, stop - start, order="F")
            _run_kernel(column_kernel, part, result, 0, stop - start, threads)
        else:
            result = _new_result(quantities, results, stop - start)
            _Worker(compiled, part, result, min(chunk_size, DEFAULT_CHUNK)).run(0, stop - start)
        yield slice(start, stop), result
