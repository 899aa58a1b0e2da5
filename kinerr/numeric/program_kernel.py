"""A straight-line program on the column kernel: compiled once it has paid, then kept in the disk cache.

The large models' derivatives (the calibration Jacobian of a chain of about
10 joints and more, its sensitivities and torque sensitivities) are
:class:`kinerr.numeric.program.Program` objects, built in time linear in the
model, and evaluated on NumPy columns (:meth:`~kinerr.numeric.program.Program.numpy_function`:
one NumPy operation per operation, so a cost per call that grows with the
program: 2.6 to 3 ms a call of 1 to 50 rows for the calibration Jacobian of a
12-joint DH chain, 5,251 operations). :func:`program_source` writes the same
program as the C column kernel of :mod:`kinerr.numeric.kernel_source` (each
statement one ``const double`` of the vector loop, in SymEngine's order of its
arguments, as :func:`kinerr.numeric.cprint.c_expression`), compiled by
:mod:`kinerr.numeric.ccache` into the same disk cache (keyed by the source:
the names of a program are deterministic, :class:`~kinerr.numeric.program.Program`),
loaded as a :class:`kinerr.numeric.compiled.ColumnKernel` (0.04 ms a call of
1 to 50 rows for that Jacobian).

Two builds (:data:`TIERS`), measured as CPU time of ``cc`` on the calibration
Jacobians of random DH chains (dh errors) and of the 8-joint URDF chain of
``benchmarks/calibration_speed.py`` (full errors), on this project's 2-core
machine, loaded:

* ``"optimised"``, ``-O2`` (:data:`FLAGS`): 0.51 s for 2,257 operations,
  1.66 s for 5,251, 4.01 s for 11,765, 9.95 s for the 8-joint chain's 14,015
  (growing faster than the program); the fastest kernel.
* ``"quick"``, ``-O0`` (:data:`QUICK_FLAGS`): 0.18 s for 5,251 operations,
  0.76 s for 24,309, 3.42 s for 99,715 (linear, about 35 us an operation);
  every temporary in memory, about as fast as NumPy per row (271 rows of the
  200-joint chain's Jacobian: 214 ms against 299 ms, one call each), so it
  pays only where the calls are small and NumPy's cost is its per-call
  overhead (the 8-joint chain's Jacobian: 6.6 us a row on 2,000 rows, one core;
  NumPy took 11 ms a call of 50 rows in ``kinerr calibrate``).

When it is compiled, the rule of renting skis: the CPU time this thread
spends evaluating the program on NumPy (and on the quick kernel) is added up,
in this process and across processes (a small file in the cache folder, keyed
by the source), and a build is compiled once that time reaches its estimated
compilation (:func:`compile_estimate`); the quick build counts only calls of
fewer than :data:`QUICK_ROWS` rows. From then on every process loads the
build from the cache in milliseconds. So no program costs much more than
twice (three times, with both builds) what the best choice made in advance
would have. The choice is made when the function is made
(:func:`program_function`), never in the middle of its use, so one command's
numbers come from one route; programs of more than :data:`MAX_OPERATIONS`
(optimised) or :data:`MAX_QUICK_OPERATIONS` (quick) operations are not
compiled.

Numbers: the C and NumPy routes perform the same operations in the same order
(``-ffp-contract=off``: no fused multiply-adds); only the optimised build's
vector ``sin`` and ``cos`` (glibc's libmvec) differ from the scalar ones, by a
few units in the last place (the quick build gave NumPy's numbers bit for bit
on the chains above). Tested to 1e-13 relative. Arguments and outputs are the
program's (internal units: rad, mm, s).
"""

from __future__ import annotations

import hashlib
import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError, KinerrNote

from . import ccache
from .compiled import ColumnKernel
from .cprint import NotCompilable, c_expression
from .kernel_source import _INDENT, _driver, _input, _vector_loop, vector_math_available
from .program import Program

#: The optimised build's flags: the kernels' (:data:`kinerr.numeric.ccache.FLAGS`) with GCC's register
#: allocation over the whole function at once, not region by region: on the 8-joint chain's Jacobian
#: (14,015 operations) 9.95 s of compilation against 15 to 17 s, and a faster kernel (0.89 against 1.28
#: us a row, one core), with the same numbers bit for bit. A compiler that refuses it gets the kernels' flags.
FLAGS = (*ccache.FLAGS, "-fira-region=one")
#: The quick build's flags: no optimisation (``-O0``): compiled in time linear in the program.
QUICK_FLAGS = tuple("-O0" if f == "-O2" else f for f in ccache.FLAGS)
#: Programs with more operations than this get no optimised build (about 20 s of ``cc -O2``; the
#: calibration Jacobian of a 50-joint DH chain has 24,309), nor a quick one above the second bound
#: (about 10 s of ``cc -O0``; a 200-joint chain's Jacobian has 99,715).
MAX_OPERATIONS = 30_000
MAX_QUICK_OPERATIONS = 300_000
#: Only calls of fewer rows count towards the quick build (above, NumPy is about as fast per row).
QUICK_ROWS = 256
#: The builds, best first: name, flags, seconds of compilation per operation of a small program, the
#: operations at which that doubles (:func:`compile_estimate`, fitted to the module's measurements),
#: the largest program.
TIERS = (
    ("optimised", FLAGS, 3e-4, 20_000, MAX_OPERATIONS),
    ("quick", QUICK_FLAGS, 3.5e-5, 10**9, MAX_QUICK_OPERATIONS),
)
#: The time spent is written to the cache once this many seconds have been added up.
SAVE_EVERY_S = 0.05
#: What :func:`program_function` may do: ``"auto"`` (the rule above), ``"now"`` (compile the best build
#: at once), ``"never"`` (NumPy only); the environment variable ``KINERR_PROGRAM_KERNEL`` gives the default.
POLICIES = ("auto", "now", "never")
POLICY_ENV = "KINERR_PROGRAM_KERNEL"

_state = {"warned": False}
_lock = threading.Lock()


def compile_estimate(operations: int, tier: str = "optimised") -> float:
    """The estimated CPU time of compiling a program of ``operations`` operations as the build ``tier``
    (:data:`TIERS`), in seconds: ``per_operation * operations * (1 + operations / doubling)``."""
    for name, _, per_operation, doubling, _ in TIERS:
        if name == tier:
            return per_operation * operations * (1.0 + operations / doubling)
    raise KinerrError(f"unknown build {tier!r} (known: {', '.join(t[0] for t in TIERS)})")


def program_source(program: Program, vector_math: bool | None = None) -> str:
    """The C99 source of the column kernel of ``program`` (its inputs the argument columns in order,
    its outputs the output columns): the entry point of :func:`kinerr.numeric.kernel_source.c_source`.

    Raises
    ------
    kinerr.numeric.cprint.NotCompilable
        A definition with no C form.
    """
    if vector_math is None:
        vector_math = vector_math_available()
    index = {s: k for k, s in enumerate(program.inputs)}
    used: set = set()
    lines = []
    for symbol, definition in program.statements:
        used.update(index[s] for s in program._symbols(symbol, definition) if s in index)
        lines.append(f"{_INDENT}const double {symbol} = {c_expression(definition)};")
    stores = []
    for j, output in enumerate(program.outputs):
        used.update(index[s] for s in output.free_symbols if s in index)
        stores.append(f"{_INDENT}o0[{j} * oc0 + i] = {c_expression(output)};")
    loads = [f"{_INDENT}const double {program.inputs[k]} = {_input(k)};" for k in sorted(used)]
    groups = [(0, len(program.outputs))] if program.outputs else []
    body = [_vector_loop(loads + lines + stores, len(groups))]
    return _driver(body, groups, len(program.inputs), vector_math)


def resolved_policy(policy: str | None = None) -> str:
    """``policy``, else ``$KINERR_PROGRAM_KERNEL``, else ``"auto"`` (checked: :data:`POLICIES`)."""
    chosen = policy or os.environ.get(POLICY_ENV, "").strip() or "auto"
    if chosen not in POLICIES:
        raise KinerrError(f"{POLICY_ENV} must be one of {', '.join(POLICIES)}, not {chosen!r}")
    return chosen


def spent_path(source: str) -> Path:
    """The file of the time spent on the program of C ``source`` (total and in small calls, seconds)."""
    digest = hashlib.sha256(source.encode("utf-8")).hexdigest()[:40]
    return ccache.cache_folder() / f"kinerr-program-{digest}.spent"


def read_spent(path: Path) -> tuple[float, float]:
    """``(total, small)`` from the file at ``path`` (zeros if it is missing or unreadable)."""
    try:
        values = [float(v) for v in path.read_text(encoding="ascii").split()]
    except (OSError, ValueError):
        return 0.0, 0.0
    if len(values) != 2 or not all(np.isfinite(v) and v >= 0 for v in values):
        return 0.0, 0.0
    return values[0], values[1]


def _add_spent(path: Path, total: float, small: float) -> None:
    """Add the seconds to the file at ``path`` (written atomically; a lost update costs only time)."""
    try:
        old_total, old_small = read_spent(path)
        temporary = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
        temporary.write_text(f"{old_total + total!r} {old_small + small!r}\n", encoding="ascii")
        os.replace(temporary, path)
    except OSError:
        pass


def _warn_once(reason: str) -> None:
    with _lock:
        if _state["warned"]:
            return
        _state["warned"] = True
    warnings.warn(
        f"a large model's derivatives are not compiled ({reason}); evaluating them with NumPy", KinerrNote, stacklevel=4
    )


class ProgramFunction:
    """A program called like a SymEngine ``Lambdify`` on rows of arguments (shape ``(len(inputs),)``
    or ``(N, len(inputs))``, an optional ``out`` of shape ``(N, len(outputs))``), on a compiled build
    (:attr:`route` ``"optimised"`` or ``"quick"``) or on NumPy columns (``"numpy"``). Made by
    :func:`program_function`."""

    def __init__(self, program, policy: str | None = None, numpy=None):  # program: kinerr.numeric.program.Program
        self.program = program
        self._numpy_of = numpy or program.numpy_function
        self.policy = resolved_policy(policy)
        self.operations = None if self.policy == "never" else program.operations()
        self._numpy = None  # the NumPy function, made on first need (0.56 s for 99,715 operations)
        self._kernel: ColumnKernel | None = None
        self.route = "numpy"
        self._spent_file: Path | None = None
        self._unsaved = [0.0, 0.0]
        if self.policy != "never":
            self._choose()

    def _choose(self) -> None:
        """Load the best build in the cache, or compile the best that has paid (or, with ``"now"``, can be had)."""
        tiers = [t for t in TIERS if self.operations <= t[4]]
        if not tiers:
            return
        try:
            vector_math = vector_math_available()
            source = program_source(self.program, vector_math)
            plans = {name: ccache.plan_source(source, flags, vector_math) for name, flags, *_ in tiers}
        except NotCompilable as exc:
            if self.policy == "now":
                _warn_once(str(exc))
            return
        loaded = len(tiers)  # the place in ``tiers`` of the build loaded from the cache
        for k, (name, *_) in enumerate(tiers):
            target = plans[name]["target"]
            if target.is_file():
                if self._load(name, plans[name]):
                    loaded = k
                    break
                target.unlink(missing_ok=True)  # a damaged file: compiled again when it pays
        spent = None
        if self.policy == "auto" and all(p["private"] is None for p in plans.values()):
            self._spent_file = spent_path(source)  # a cache that lasts: the time spent is kept there
            spent = read_spent(self._spent_file)
        for name, flags, *_ in tiers[:loaded]:  # the builds better than the one loaded
            if self.policy != "now":
                if spent is None:
                    break
                total, small = spent
                if (small if name == "quick" else total) < compile_estimate(self.operations, name):
                    continue
            if self._compile(name, flags, plans[name], source, vector_math):
                break
        if self.route == "optimised":
            self._spent_file = None  # nothing better to pay for

    def _compile(self, name: str, flags, planned: dict, source: str, vector_math: bool) -> bool:
        try:
            ccache.compile_library(source, planned["compiler"], flags, planned["libraries"], planned["target"])
        except NotCompilable as exc:
            if flags is not FLAGS:
                _warn_once(str(exc))
                return False
            try:  # a compiler that refuses FLAGS: the kernels' own
                planned = ccache.plan_source(source, ccache.FLAGS, vector_math)
                if not planned["target"].is_file():
                    ccache.compile_library(
                        source, planned["compiler"], ccache.FLAGS, planned["libraries"], planned["target"]
                    )
            except NotCompilable as exc:
                _warn_once(str(exc))
                return False
        return self._load(name, planned)

    def _load(self, name: str, planned: dict) -> bool:
        try:
            kernel = ColumnKernel(
                planned["target"], len(self.program.inputs), len(self.program.outputs), planned["digest"]
            )
        except OSError as exc:
            _warn_once(f"the compiled kernel does not load: {exc}")
            return False
        kernel._private_folder = planned["private"]  # kept as long as the kernel
        self._kernel, self.route = kernel, name
        return True

    def __call__(self, arguments, out: np.ndarray | None = None):
        start = time.thread_time()
        if self._kernel is not None:
            result = self._kernel(arguments, out=out)
        else:
            if self._numpy is None:
                self._numpy = self._numpy_of()
            result = self._numpy(arguments, out)
        if self._spent_file is not None:
            spent = time.thread_time() - start
            self._unsaved[0] += spent
            if self._kernel is None and (np.ndim(arguments) < 2 or len(arguments) < QUICK_ROWS):
                self._unsaved[1] += spent
            if self._unsaved[0] >= SAVE_EVERY_S:
                _add_spent(self._spent_file, *self._unsaved)
                self._unsaved = [0.0, 0.0]
        return result


def program_function(program, policy: str | None = None, numpy=None) -> ProgramFunction:
    """``program`` as a function of argument rows (:class:`ProgramFunction`): its best compiled build
    in the disk cache, or the best build whose estimated compilation the time spent on the program
    has paid for (in all processes that kept it in the cache), compiled now, or with ``policy``
    ``"now"`` the best build there is; else NumPy columns (the time they take added up).
    ``policy``: see :data:`POLICIES`. ``numpy``: a function giving the NumPy route's function of the
    same outputs (made on first need; default the program's,
    :meth:`~kinerr.numeric.program.Program.numpy_function`).
    """
    return ProgramFunction(program, policy, numpy)


__all__ = [
    "FLAGS",
    "MAX_OPERATIONS",
    "MAX_QUICK_OPERATIONS",
    "POLICIES",
    "QUICK_FLAGS",
    "TIERS",
    "ProgramFunction",
    "compile_estimate",
    "program_function",
    "program_source",
    "read_spent",
    "resolved_policy",
    "spent_path",
]
