"""Tolerance analysis: how large the end-effector error gets for given tolerances.

Each error ``e_j`` of the model (:func:`kinerr.numeric.evaluate.error_symbols`: joint
errors in deg or mm, dimensional errors in mm) may carry a tolerance, either a
symmetric bound ``+-t`` (sampled uniformly in ``[-t, t]``) or a normal
distribution of standard deviation ``sigma`` (mean 0). Errors without a
tolerance are 0. Tolerances come from the robot file's ``[tolerances]`` table
and may be overridden on the command line::

    [tolerances]
    dq1 = 0.05                # +-0.05 deg (joint 1 is revolute)
    dl1 = { bound = 0.1 }     # +-0.1 mm, the same as dl1 = 0.1
    dl2 = { sigma = 0.03 }    # normal, sigma 0.03 mm

The Monte Carlo analysis draws ``N`` error vectors (seeded NumPy generators,
one per batch of :data:`CHUNK` samples, so the numbers depend on the seed only,
not on the thread count), evaluates the exact model for all of them in
batches, and gives statistics of ``|delta|`` (:mod:`kinerr.numeric.deltas`: delta = nominal -
real, frame ``{0}``) for position (mm), orientation (deg), v (mm/s), w
(deg/s), vd (mm/s^2) and wd (deg/s^2).

The worst-case bound comes from the first-order model
(:mod:`kinerr.analysis.sensitivity`), component by component:

.. math::

    |\\Delta f_i| \\le b_i = \\sum_j |S_{ij}|\\, h_j, \\qquad |\\Delta f| \\le \\|b\\|_2

with ``h_j = t_j`` for a bound and ``h_j = 3 sigma_j`` for a normal
tolerance (then the "bound" covers 99.7 % of each error only, and samples may
exceed it). For a model linear in its errors the bound with only ``+-t``
tolerances is never below any sample.
"""

from __future__ import annotations

import enum
import math
import threading
import weakref
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.limits import MAX_MONTE_CARLO_SAMPLES, check_seed
from kinerr.numeric import (
    DELTA_QUANTITIES,
    DELTA_UNITS,
    LABELS,
    ErrorSymbol,
    Evaluator,
    Inputs,
    compiled,
    deltas,
    error_symbols,
    norms,
    outputs_from_rows,
)
from kinerr.symbolic import KinematicModel

from .sensitivity import SensitivityEvaluator, first_order_model

#: Half-width of a normal tolerance in the worst-case bound, in sigmas.
NORMAL_BOUND_SIGMAS = 3.0

#: Samples evaluated per batch (fixed, so a seed gives the same numbers always).
CHUNK = 65536


class Distribution(enum.Enum):
    """How an error is distributed within its tolerance."""

    UNIFORM = "uniform"  # +-bound
    NORMAL = "normal"  # sigma


@dataclass(frozen=True)
class Tolerance:
    """The tolerance of one error, in its interface unit (deg or mm).

    ``value`` is the bound ``t`` (uniform in ``[-t, t]``) or ``sigma``.
    ``origin`` says where it came from: ``"robot file"``, ``"command line"`` or ``"none"``.
    """

    name: str
    distribution: Distribution
    value: float
    origin: str = "none"

    def half_width(self, sigmas: float = NORMAL_BOUND_SIGMAS) -> float:
        """``h`` of the worst-case bound: ``t``, or ``sigmas * sigma``."""
        return self.value if self.distribution is Distribution.UNIFORM else sigmas * self.value

    def describe(self, unit: str) -> str:
        """``+-0.05 deg`` or ``sigma 0.03 mm``."""
        if self.distribution is Distribution.UNIFORM:
            return f"+-{self.value:g} {unit}"
        return f"sigma {self.value:g} {unit}"


def _tolerance_number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KinerrError(f"{where}: {value!r} is not a number")
    if not math.isfinite(value):
        raise KinerrError(f"{where}: {value!r} is not a finite number")
    if value < 0:
        raise KinerrError(f"{where}: a tolerance cannot be negative (got {value:g})")
    return float(value)


def tolerance_from_entry(name: str, value, where: str, origin: str = "robot file") -> Tolerance:
    """Read one ``[tolerances]`` entry: a number (``+-t``), ``{bound = t}`` or ``{sigma = s}``."""
    if isinstance(value, Mapping):
        keys = sorted(value)
        if keys not in (["bound"], ["sigma"]):
            raise KinerrError(f"{where}: expected {{ bound = T }} or {{ sigma = S }}, got keys {keys}")
        key = keys[0]
        distribution = Distribution.UNIFORM if key == "bound" else Distribution.NORMAL
        return Tolerance(name, distribution, _tolerance_number(value[key], f"{where}.{key}"), origin)
    return Tolerance(name, Distribution.UNIFORM, _tolerance_number(value, where), origin)


def _unknown_error(name: str, errors, parameters, where: str) -> KinerrError:
    known = ", ".join(e.name for e in errors)
    hint = f"; {name!r} is a parameter, its error is {'d' + name!r}" if name in parameters else ""
    return KinerrError(f"{where}: tolerance for unknown error {name!r}{hint} (errors: {known})")


@dataclass(frozen=True)
class Tolerances:
    """One :class:`Tolerance` for every error of a model, in the order of ``errors``."""

    errors: tuple
    entries: tuple

    def half_widths(self, sigmas: float = NORMAL_BOUND_SIGMAS) -> np.ndarray:
        return np.array([t.half_width(sigmas) for t in self.entries])

    @property
    def any(self) -> bool:
        """True when at least one error has a tolerance above zero."""
        return any(t.value > 0 for t in self.entries)

    @property
    def strict(self) -> bool:
        """True when every tolerance is a bound (the worst case is then a true bound)."""
        return all(t.distribution is Distribution.UNIFORM or t.value == 0 for t in self.entries)

    def given(self) -> list[tuple[str, str, str]]:
        """``(error, tolerance in words with its unit, origin)`` of every error
        whose tolerance is above zero, as the tables show them."""
        return [(e.name, t.describe(e.unit), t.origin) for e, t in zip(self.errors, self.entries) if t.value > 0]

    def to_dict(self) -> list:
        return [
            {
                "error": e.name,
                "unit": e.unit,
                "distribution": t.distribution.value,
                "value": t.value,
                "origin": t.origin,
            }
            for e, t in zip(self.errors, self.entries)
        ]


def model_tolerances(
    model: KinematicModel,
    errors: tuple[ErrorSymbol, ...] | None = None,
    bounds: Mapping[str, float] | None = None,
    sigmas: Mapping[str, float] | None = None,
    strict_file: bool = True,
) -> Tolerances:
    """The tolerances of every error: the robot file's ``[tolerances]``, then
    the overrides ``bounds`` (``+-t``) and ``sigmas`` (normal) by error name.

    Raises :class:`KinerrError` for an unknown error name, a negative or
    non-numeric tolerance, or one error given both a bound and a sigma. With
    ``strict_file`` False (the robot loaded with another error model than its
    file's), file entries for errors the model does not have are dropped.
    """
    errors = errors if errors is not None else error_symbols(model)
    robot = model.robot
    names = {e.name for e in errors}
    parameters = set(robot.parameter_names)
    chosen: dict[str, Tolerance] = {}
    for name, value in robot.tolerances:
        where = f"{robot.source}: tolerances.{name}"
        if name not in names:
            if not strict_file:
                continue
            raise _unknown_error(name, errors, parameters, f"{robot.source}: tolerances")
        chosen[name] = tolerance_from_entry(name, value, where)
    bounds, sigmas = dict(bounds or {}), dict(sigmas or {})
    both = sorted(set(bounds) & set(sigmas))
    if both:
        raise KinerrError(f"--tol and --sigma both given for {both[0]!r}; give one")
    for option, table, distribution in (
        ("--tol", bounds, Distribution.UNIFORM),
        ("--sigma", sigmas, Distribution.NORMAL),
    ):
        for name, value in table.items():
            if name not in names:
                raise _unknown_error(name, errors, parameters, option)
            chosen[name] = Tolerance(name, distribution, _tolerance_number(value, f"{option} {name}"), "command line")
    entries = tuple(chosen.get(e.name, Tolerance(e.name, Distribution.UNIFORM, 0.0)) for e in errors)
    return Tolerances(errors=tuple(errors), entries=entries)


def sample_errors(tolerances: Tolerances, size: int, rng: np.random.Generator) -> np.ndarray:
    """``size`` error vectors, shape (size, m), interface units: ``t (2u - 1)``
    with ``u`` uniform in [0, 1) for a bound, ``sigma z`` with ``z`` standard normal."""
    entries = tolerances.entries
    uniform = np.array([t.distribution is Distribution.UNIFORM for t in entries])
    values = np.array([t.value for t in entries])
    out = np.zeros((size, len(entries)))
    if uniform.any():
        out[:, uniform] = rng.uniform(-1.0, 1.0, (size, int(uniform.sum()))) * values[uniform]
    if (~uniform).any():
        out[:, ~uniform] = rng.standard_normal((size, int((~uniform).sum()))) * values[~uniform]
    return out


def chunk_generator(seed: int, chunk: int) -> np.random.Generator:
    """The generator of the Monte Carlo's batch number ``chunk`` (samples
    ``chunk * CHUNK`` onwards): its own stream of ``SeedSequence(seed)``, so
    that batches can be drawn in any order, on any thread. The bit generator is
    NumPy's SFC64 (measured here 1.7 ns a uniform number against 2.2 for the
    default PCG64, and 7.6 against 9.6 ns a normal one)."""
    return np.random.Generator(np.random.SFC64(np.random.SeedSequence(seed, spawn_key=(chunk,))))


def sample_columns(tolerances: Tolerances, size: int, rng: np.random.Generator) -> list:
    """The Monte Carlo's errors as columns (interface units): for each error a
    float64 array of ``size`` samples, uniform in ``[-t, t]`` for a bound (as
    ``rng.uniform(-t, t)``) or normal ``sigma z`` (as ``rng.normal(0, sigma)``),
    drawn column after column in the order of the errors; ``0.0`` for an
    error without a tolerance (not drawn). The raw numbers of :func:`draw_raw`
    made samples as the Monte Carlo kernel makes them (:func:`raw_to_sample`)."""
    raw = draw_raw(tolerances, size, rng, [np.empty(size) for _ in tolerances.entries])
    A, B = raw_to_sample(tolerances)
    return [u if np.ndim(u) == 0 else u * a + b for u, a, b in zip(raw, A, B)]


def norms_kernel_outputs(n_outputs: int = 24) -> tuple[list, list]:
    """The nominal outputs as symbols (kernel arguments, internal units) and
    the six ``|delta|`` of :data:`DELTA_QUANTITIES` in interface units, as
    expressions in them and the kernel's real outputs
    (:func:`kinerr.numeric.compiled.real_output`): what the Monte Carlo kernel
    computes for each sample, as :func:`kinerr.numeric.deltas` and ``norms``
    do with NumPy. The orientation is the angle of ``R_nominal R_real^T``."""
    nominal = [se.Symbol(f"kinerr_nominal{j}") for j in range(n_outputs)]
    real = [compiled.real_output(j) for j in range(n_outputs)]
    degrees = se.RealDouble(180.0 / math.pi)
    half = se.RealDouble(0.5)

    def norm(first: int, factor=None):
        value = se.sqrt(sum((nominal[first + i] - real[first + i]) ** 2 for i in range(3)))
        return value if factor is None else factor * value

    N, R = nominal[3:12], real[3:12]

    def a(i, k):  # (R_nominal R_real^T)_ik
        return N[3 * i] * R[3 * k] + N[3 * i + 1] * R[3 * k + 1] + N[3 * i + 2] * R[3 * k + 2]

    s = [half * (a(2, 1) - a(1, 2)), half * (a(0, 2) - a(2, 0)), half * (a(1, 0) - a(0, 1))]
    trace = a(0, 0) + a(1, 1) + a(2, 2)
    angle = degrees * se.atan2(se.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2), half * (trace - 1))
    return nominal, [norm(0), angle, norm(12), norm(15, degrees), norm(18), norm(21, degrees)]


def draw_raw(tolerances: Tolerances, size: int, rng: np.random.Generator, buffers: list) -> list:
    """The random numbers of :func:`sample_columns`, not yet scaled: for each
    error with a tolerance, ``size`` numbers ``u`` uniform in [0, 1)
    (``rng.random``) or ``z`` standard normal (``rng.standard_normal``), drawn
    in the same order from the same stream (NumPy's ``uniform(-t, t)`` is
    ``-t + 2t u`` and ``normal(0, sigma)`` is ``0 + sigma z`` of these very
    numbers), into ``buffers`` (reused, one per error); ``0.0`` for an error
    without a tolerance."""
    out = []
    for t, buffer in zip(tolerances.entries, buffers):
        if t.value == 0:
            out.append(0.0)
            continue
        column = buffer[:size]
        if t.distribution is Distribution.UNIFORM:
            rng.random(out=column)
        else:
            rng.standard_normal(out=column)
        out.append(column)
    return out


def raw_to_sample(tolerances: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` per error: the sample is ``u A + B`` of :func:`draw_raw`'s ``u``
    (``A = 2t, B = -t`` for a bound, ``A = sigma, B = 0`` for a normal tolerance)."""
    A = np.array([2.0 * t.value if t.distribution is Distribution.UNIFORM else t.value for t in tolerances.entries])
    B = np.array([-t.value if t.distribution is Distribution.UNIFORM else 0.0 for t in tolerances.entries])
    return A, B


class MonteCarloKernel:
    """The model and the six ``|delta|`` of one sample in one compiled pass
    (:mod:`kinerr.numeric.compiled`): arguments those of the
    :class:`~kinerr.numeric.Evaluator` (interface units, converted in the
    kernel; each error entering as ``u A + B`` of its raw random number ``u``,
    :func:`draw_raw`) followed by the nominal outputs (internal units, one
    value for every row) and the ``A``, ``B`` of every error; output columns
    the 24 real outputs (not kept) and the six norms."""

    def __init__(self, evaluator: Evaluator):
        self.evaluator = evaluator
        nominal, norm_outputs = norms_kernel_outputs(evaluator.n_outputs)
        m = len(evaluator.errors)
        coefficients = [se.Symbol(f"kinerr_sample_{kind}{j}") for kind in "AB" for j in range(m)]
        args = evaluator.args + nominal + coefficients
        scales = np.concatenate(
            [*evaluator.block_scales, [1.0] * int(evaluator.model.gravity), np.ones(len(nominal) + 2 * m)]
        )
        first = len(evaluator.args) + len(nominal)
        start = evaluator.error_columns.start
        affine = {start + j: (first + j, first + m + j) for j in range(m)}
        #: compiled (or found in the disk cache) on first need
        self.lazy = compiled.LazyKernel(
            args, evaluator.model.flat_outputs(), scales=scales, extra=norm_outputs, affine=affine
        )

    @property
    def kernel(self):
        """The compiled kernel if it was found or compiled, else None."""
        return self.lazy._kernel

    def norms(
        self, inputs: Inputs, nominal_row: np.ndarray, raw: list, coefficients: tuple, out: list, size: int
    ) -> None:
        """The six ``|delta|`` of ``size`` samples into the arrays ``out``
        (one per quantity of :data:`DELTA_QUANTITIES`), one thread; ``raw``
        and ``coefficients`` from :func:`draw_raw` and :func:`raw_to_sample`."""
        columns = [*inputs.q, *inputs.qd, *inputs.qdd, *raw, *(v for _, v in inputs.parameters)]
        if self.evaluator.model.gravity:
            columns.append(inputs.g)
        columns += [*nominal_row, *coefficients[0], *coefficients[1]]
        outputs = [None] * self.evaluator.n_outputs + list(out)
        self.kernel.columns(size, columns, outputs, threads=1)


#: Below this many values :func:`upper_percentiles` is ``np.percentile`` itself.
_PREFILTER_MIN = 1 << 15


def upper_percentiles(values: np.ndarray, percentiles, overwrite: bool = False) -> list[float]:
    """``np.percentile(values, percentiles)`` (method "linear"), the same
    numbers, for high percentiles of a large array: the order statistics are
    selected among the values above a threshold taken from a sample of every
    64th value (the 90th percentile of the sample), a tenth of the array, not
    among all of them; the interpolation is NumPy's, operation for operation.
    Falls back to ``np.percentile`` for small arrays, NaN, or a threshold that
    leaves too few values."""
    values = np.asarray(values, dtype=float).reshape(-1)
    n = values.size
    q = np.true_divide(np.asarray(percentiles, dtype=float), 100)
    if n < _PREFILTER_MIN or q.min() < 0.9 or np.isnan(values.max()):  # a NaN is NaN's percentile
        return list(np.percentile(values, percentiles, overwrite_input=overwrite))
    virtual = (n - 1) * q  # numpy's virtual index of the linear method
    previous = np.floor(virtual).astype(np.intp)
    following = np.minimum(previous + 1, n - 1)
    sample = values[::64].copy()
    threshold = np.partition(sample, int(0.9 * (sample.size - 1)))[int(0.9 * (sample.size - 1))]
    upper = values[values > threshold]
    below = n - upper.size
    if below > int(previous.min()):
        return list(np.percentile(values, percentiles, overwrite_input=overwrite))
    ranks = np.unique(np.concatenate([previous, following])) - below
    upper.partition(ranks)
    a, b = upper[previous - below], upper[following - below]
    gamma = virtual - previous
    out = []
    for x, y, g in zip(a, b, gamma):  # numpy's _lerp
        diff = y - x
        out.append(float(y - diff * (1 - g)) if g >= 0.5 else float(x + diff * g))
    return out


@dataclass(frozen=True)
class Statistics:
    """Statistics of ``|delta|`` over the samples, in the quantity's unit."""

    mean: float
    std: float
    p95: float
    p99: float
    max: float

    @classmethod
    def of(cls, values: np.ndarray, overwrite: bool = False) -> Statistics:
        """The statistics of ``values``; with ``overwrite`` the percentiles
        reorder ``values`` in place (no copy of a large array)."""
        mean, std, largest = float(values.mean()), float(values.std()), float(values.max())
        p95, p99 = upper_percentiles(values, (95.0, 99.0), overwrite)
        return cls(mean=mean, std=std, p95=float(p95), p99=float(p99), max=largest)

    def to_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std, "p95": self.p95, "p99": self.p99, "max": self.max}


@dataclass(frozen=True)
class ToleranceAnalysis:
    """Monte Carlo statistics and the first-order worst case at one configuration.

    Attributes
    ----------
    statistics : dict of str to Statistics
        ``|delta|`` of each quantity of :data:`kinerr.numeric.deltas.DELTA_QUANTITIES`.
    worst_case : dict of str to float
        ``||b||_2`` of each quantity (see the module docstring).
    """

    robot: str
    inputs: Inputs
    tolerances: Tolerances
    samples: int
    seed: int
    statistics: dict
    worst_case: dict

    def to_dict(self) -> dict:
        quantities = {}
        for name in DELTA_QUANTITIES:
            stats, bound = self.statistics[name], self.worst_case[name]
            quantities[name] = dict(
                stats.to_dict(),
                unit=DELTA_UNITS[name],
                worst_case=bound,
                worst_case_over_max=(bound / stats.max) if stats.max > 0 else None,
            )
        inputs = self.inputs.to_dict()
        for key in ("dq", "errors"):
            inputs.pop(key)  # the errors are sampled, not taken from the inputs
        return {
            "robot": self.robot,
            "samples": self.samples,
            "seed": self.seed,
            "inputs": inputs,
            "tolerances": self.tolerances.to_dict(),
            "normal_bound_sigmas": NORMAL_BOUND_SIGMAS,
            "worst_case_is_strict": self.tolerances.strict,
            "quantities": quantities,
        }

    def _repr_html_(self) -> str:
        """Jupyter: the tolerances, then per delta quantity the statistics of
        ``|delta|`` over the samples beside the first-order worst case, in the
        quantity's unit (the table of ``kinerr tolerance``)."""
        given = [list(entry) for entry in self.tolerances.given()]
        rows = []
        for name in DELTA_QUANTITIES:
            s, bound = self.statistics[name], self.worst_case[name]
            ratio = bound / s.max if s.max > 0 else None
            rows.append([LABELS[name], DELTA_UNITS[name], s.mean, s.std, s.p95, s.p99, s.max, bound, ratio])
        header = ["|delta|", "unit", "mean", "std", "p95", "p99", "max", "worst case", "wc/max"]
        normal = "" if self.tolerances.strict else f" or {NORMAL_BOUND_SIGMAS:g} sigma_j (not a strict bound)"
        return _html.block(
            f"{self.robot}: Monte Carlo tolerance analysis, end effector in frame {{0}}, "
            f"{self.samples} samples, seed {self.seed}",
            _html.configuration(self.inputs.q, self.inputs.qd, self.inputs.qdd),
            _html.table(["error", "tolerance", "origin"], given),
            _html.table(header, rows, number=_html.general),
            notes=[
                f"worst case: || sum_j |S_j| h_j ||, first-order model, h_j = the bound t_j{normal}",
                "delta = nominal - real; orientation: rotation angle of R_nominal^T R_real",
            ],
        )


def worst_case_bounds(sensitivity: dict, half_widths: np.ndarray) -> dict:
    """``||sum_j |S_j| h_j||_2`` for each quantity; ``sensitivity[name]`` has shape (3, m)."""
    return {name: float(np.linalg.norm(np.abs(S) @ half_widths)) for name, S in sensitivity.items()}


def check_sampling(robot: str, tolerances: Tolerances, samples: int, seed: int) -> int:
    """Check a Monte Carlo run's ``samples`` (1 to :data:`MAX_MONTE_CARLO_SAMPLES`), ``seed``
    and that some tolerance is above zero; returns the seed."""
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= MAX_MONTE_CARLO_SAMPLES:
        raise KinerrError(
            f"the number of samples must be an integer from 1 to {MAX_MONTE_CARLO_SAMPLES}, got {samples!r}"
        )
    seed = check_seed(seed, "seed")
    if not tolerances.any:
        raise KinerrError(
            f"{robot}: every tolerance is zero, nothing to sample (add a [tolerances] "
            "table to the robot file, or give --tol ERROR=T or --sigma ERROR=S)"
        )
    return seed


def _statistics_in_place(values: np.ndarray) -> Statistics:
    return Statistics.of(values, overwrite=True)


#: The Monte Carlo kernel of each evaluator (built once: its source is the
#: model's whole program).
_KERNELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: From this many samples on, :func:`monte_carlo` compiles its kernel when it is
#: not yet in the disk cache (about 0.3 to 2 s once per model, which the kernel
#: repays on this many samples); below, it takes the kernel only if it is
#: already compiled.
KERNEL_MIN_SAMPLES = compiled.KERNEL_COMPILE_ROWS


def _monte_carlo_kernel(evaluator: Evaluator, compile: bool = True) -> MonteCarloKernel | None:
    """The evaluator's Monte Carlo kernel, compiled if need be (``compile``) or
    only if it is in the disk cache; None where it cannot be had."""
    if evaluator not in _KERNELS:
        _KERNELS[evaluator] = MonteCarloKernel(evaluator)
    fast = _KERNELS[evaluator]
    return fast if fast.lazy.get(compile) is not None else None


def monte_carlo(
    model: KinematicModel,
    inputs: Inputs,
    tolerances: Tolerances,
    samples: int,
    seed: int = 0,
    evaluator: Evaluator | None = None,
    sensitivity_evaluator: SensitivityEvaluator | None = None,
    progress: Callable[[int], None] | None = None,
    threads: int | None = None,
    kernel: bool | None = None,
) -> ToleranceAnalysis:
    """Monte Carlo tolerance analysis at the configuration of ``inputs``.

    The errors of ``inputs`` are not used: each sample draws every error from
    ``tolerances`` (:func:`sample_columns`, batch ``c`` of :data:`CHUNK`
    samples from :func:`chunk_generator` ``(seed, c)``). ``progress``, if
    given, is called with the number of samples done after each batch.

    With the compiled kernel (:class:`MonteCarloKernel`; ``kernel`` True, or
    by default for :data:`KERNEL_MIN_SAMPLES` samples or more, or whenever it
    is already in the disk cache) each batch is evaluated and reduced to its
    six ``|delta|`` in one compiled pass, batches drawn and evaluated on
    ``threads`` threads (default ``$KINERR_THREADS``, else every core); the
    numbers do not depend on the thread count. Otherwise (``kernel`` False,
    or where the kernel cannot be had, said once) the Evaluator and NumPy
    compute the same numbers from the same samples, to rounding.
    """
    seed = check_sampling(model.robot.name, tolerances, samples, seed)
    evaluator = evaluator or Evaluator(model)
    sensitivity_evaluator = sensitivity_evaluator or SensitivityEvaluator(first_order_model(model), evaluator)
    nominal_row = evaluator.argument_vector(inputs, with_errors=False)
    nominal_raw = evaluator.raw(nominal_row[None, :])
    nominal = outputs_from_rows(nominal_raw)
    parameters = [v for _, v in inputs.parameters]
    sizes = {name: np.empty(samples) for name in DELTA_QUANTITIES}
    if kernel is None:
        fast = _monte_carlo_kernel(evaluator, compile=samples >= KERNEL_MIN_SAMPLES)
    else:
        fast = _monte_carlo_kernel(evaluator) if kernel else None

    coefficients = raw_to_sample(tolerances)
    local = threading.local()  # each thread's buffers for the raw random numbers

    def batch(start: int) -> int:
        count = min(CHUNK, samples - start)
        rng = chunk_generator(seed, start // CHUNK)
        if fast is not None:
            if not hasattr(local, "buffers"):
                local.buffers = [np.empty(CHUNK) for _ in tolerances.entries]
            raw = draw_raw(tolerances, count, rng, local.buffers)
            out = [sizes[name][start : start + count] for name in DELTA_QUANTITIES]
            fast.norms(inputs, nominal_raw[0], raw, coefficients, out, count)
            return count
        errors = sample_columns(tolerances, count, rng)
        matrix = np.column_stack([np.broadcast_to(e, (count,)) for e in errors])
        rows = evaluator.arguments(inputs.q, inputs.qd, inputs.qdd, matrix, parameters, inputs.g)
        real = outputs_from_rows(evaluator.raw(rows))
        for name, value in norms(deltas(nominal, real)).items():
            sizes[name][start : start + count] = value
        return count

    starts = range(0, samples, CHUNK)
    workers = min(compiled.resolve_threads(threads), len(starts)) if fast is not None else 1
    if workers > 1:
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="kinerr-monte-carlo") as pool:
            for count in pool.map(batch, starts):
                if progress is not None:
                    progress(count)
            statistics = dict(zip(DELTA_QUANTITIES, pool.map(_statistics_in_place, sizes.values())))
    else:
        for start in starts:
            count = batch(start)
            if progress is not None:
                progress(count)
        statistics = {name: _statistics_in_place(v) for name, v in sizes.items()}
    S = sensitivity_evaluator.sensitivities(nominal_row)
    bounds = worst_case_bounds({name: S[name][0] for name in DELTA_QUANTITIES}, tolerances.half_widths())
    return ToleranceAnalysis(
        robot=model.robot.name,
        inputs=inputs,
        tolerances=tolerances,
        samples=samples,
        seed=seed,
        statistics=statistics,
        worst_case=bounds,
    )
