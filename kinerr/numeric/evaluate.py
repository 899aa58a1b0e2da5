"""Numbers from the symbolic model: nominal, real and delta (docs/concepts.md#nominal-real-and-delta).

The derived model is compiled once into a single function of every symbol
(:class:`Evaluator`, whose docstring holds the table of the routes of
evaluation: LLVM, NumPy, lambda, the column kernel) and then called twice:
with the errors as given (**real**) and with every error at zero
(**nominal**), so the nominal model is exactly the real model with zero
errors. ``delta = nominal - real``.

Units at this interface: lengths mm; revolute joint values in deg, deg/s,
deg/s^2; prismatic joint values in mm, mm/s, mm/s^2; results in mm, mm/s,
mm/s^2 for linear quantities and deg/s, deg/s^2 for angular ones. Inside, angles
are radians.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr import _html
from kinerr.errors import KinerrError, KinerrNote
from kinerr.symbolic import QUANTITIES, KinematicModel
from kinerr.symbolic.cse import dag_size
from kinerr.units import DEG, STANDARD_GRAVITY

from . import compiled
from .deltas import LABELS
from .inputs import Inputs
from .lambdify import lambdify
from .numpy_route import numpy_function
from .program import program_of
from .program_kernel import program_function, resolved_policy

_SHAPES = {"position": (3,), "rotation": (3, 3), "v": (3,), "omega": (3,), "v_dot": (3,), "omega_dot": (3,)}
_ANGULAR = ("omega", "omega_dot")
UNITS = {
    "length": "mm",
    "angle": "deg",
    "position": "mm",
    "rotation": "1",
    "v": "mm/s",
    "omega": "deg/s",
    "v_dot": "mm/s^2",
    "omega_dot": "deg/s^2",
    "rotation_angle": "deg",
    "q": "deg (revolute) or mm (prismatic)",
    "qd": "deg/s or mm/s",
    "qdd": "deg/s^2 or mm/s^2",
}


@dataclass(frozen=True)
class ErrorSymbol:
    """One error of the model: its symbol, its interface unit and the factor
    that turns a value in that unit into the model's internal unit."""

    symbol: se.Symbol
    unit: str
    to_internal: float

    @property
    def name(self) -> str:
        return str(self.symbol)


def error_symbols(model: KinematicModel) -> tuple[ErrorSymbol, ...]:
    """Every error of ``model`` in the order of ``model.symbols.errors``.

    Parameters
    ----------
    model : KinematicModel or DynamicModel
        The derived model.

    Returns
    -------
    tuple of ErrorSymbol
        The joint errors ``dq_i`` (deg for revolute joints, mm for prismatic
        ones), then the geometric errors of the robot's error model (mm for
        lengths, deg for angles; radians inside the model), each with its
        interface unit and its factor to the internal unit.

    >>> import kinerr
    >>> errors = error_symbols(kinerr.derive_model(kinerr.load_robot("puma-560")))
    >>> errors[0].name, errors[0].unit
    ('dq1', 'deg')
    """
    out = []
    for symbol, revolute in zip(model.symbols.dq, model.robot.joint_is_revolute()):
        out.append(ErrorSymbol(symbol, "deg" if revolute else "mm", DEG if revolute else 1.0))
    for symbol, (_, unit) in zip(model.symbols.dparams, model.robot.error_units):
        out.append(ErrorSymbol(symbol, unit, DEG if unit == "deg" else 1.0))
    return tuple(out)


#: Models with more distinct subexpressions than this (nodes of the expression
#: graph, :func:`kinerr.symbolic.cse.dag_size`) are evaluated by the NumPy
#: route by default (see :class:`Evaluator`): a chain of about 50 joints. The
#: built-in robots have about 700 to 1,100 (the Franka Panda's torques 1,113;
#: written out as trees they have 1.4e9 nodes, which is not what compilation costs).
MAX_LLVM_DAG_SIZE = 4000


class Vectorized:
    """A compiled function of argument rows (``f(rows, out=None)``, as a
    SymEngine ``Lambdify``): large calls take the column kernel of ``outputs``
    (the expressions, or a function giving them, called on first need)
    in ``args`` (:class:`kinerr.numeric.compiled.LazyKernel`), the others
    ``small`` (the LLVM or NumPy function), as do all calls where the kernel
    cannot be had (said once): the rule is the table of routes of
    :class:`Evaluator`. Both give the same numbers to about 1e-14."""

    def __init__(self, args, outputs, small):
        self.small = small
        self.lazy = compiled.LazyKernel(args, outputs)

    @property
    def _kernel(self):
        """The kernel if it was found or compiled (for tests), else None."""
        return self.lazy._kernel

    def __call__(self, arguments, out=None):
        kernel = self.lazy.for_rows(np.shape(arguments)[0]) if np.ndim(arguments) == 2 else None
        if kernel is not None:
            return kernel(arguments, out=out)
        return self.small(arguments) if out is None else self.small(arguments, out=out)


#: The notes already given in this process (each is given once).
_NOTES_GIVEN: set = set()

#: Said once when SymEngine has no LLVM backend (a build from source, not a PyPI wheel).
NO_LLVM_NOTE = (
    "this SymEngine has no LLVM backend (symengine.have_llvm is False), so models are evaluated "
    "by the NumPy route, about 3-4x slower; SymEngine's PyPI wheels (symengine>=0.14.1) have it"
)


def note_once(message: str, stacklevel: int = 2) -> None:
    """Warn :class:`kinerr.errors.KinerrNote` ``message``, once per process."""
    if message in _NOTES_GIVEN:
        return
    _NOTES_GIVEN.add(message)
    warnings.warn(message, KinerrNote, stacklevel=stacklevel + 1)


class Evaluator:
    """The model compiled to one function of all its symbols.

    Its argument vector is ``q, qd, qdd`` (n each), every error of
    :func:`error_symbols` (``dq`` first), the parameters, and ``g`` with
    gravity, in internal units (rad, mm; rad/s, mm/s; rad/s^2, mm/s^2); its
    output is the flattened ``position (3), rotation (9, row by row), v,
    omega, v_dot, omega_dot (3 each)`` of the end effector in frame ``{0}``,
    internal units (mm, rad/s, mm/s, mm/s^2, rad/s^2;
    docs/concepts.md#the-direct-kinematic-model). A
    :class:`kinerr.symbolic.DynamicModel` gives its torques instead
    (:class:`kinerr.numeric.DynamicsEvaluator`).

    Parameters
    ----------
    model : KinematicModel or DynamicModel
        The derived model (:func:`kinerr.derive_model`).
    backend : {None, "llvm", "numpy", "lambda"}, optional
        The route of evaluation (see the table below); None (the default)
        chooses it, and lets calls of many rows take the column kernel.

    Attributes
    ----------
    model : KinematicModel
        ``model``.
    errors : tuple of ErrorSymbol
        The errors, in the order of their argument columns (:func:`error_symbols`).
    args : list of symengine.Symbol
        The arguments, in the order of the argument columns.
    error_columns : slice
        The columns of the errors in the argument vector.
    n_outputs : int
        The length of the output vector (24 for a kinematic model).
    backend : str
        The route taken: ``"llvm"``, ``"numpy"`` or ``"lambda"``
        (``"columns"`` for a :class:`CompiledEvaluator` that has its kernel).
    vectorized : bool
        Whether calls of many rows may take the column kernel (``backend`` None).

    Raises
    ------
    KinerrError
        An unknown ``backend``.

    Notes
    -----
    **The routes of evaluation** (the one description; the other docstrings
    point here). Every route computes the same expressions, with the common
    subexpressions of all outputs shared; they agree to about 1e-14 relative.

    .. list-table::
       :header-rows: 1

       * - route
         - chosen where, and when
         - for
       * - LLVM (``"llvm"``): SymEngine's ``Lambdify`` with its LLVM JIT
         - here, with ``backend`` None, where SymEngine has LLVM
           (``symengine.have_llvm``; else a note, once) and the outputs have at
           most :data:`MAX_LLVM_DAG_SIZE` (4,000) distinct subexpressions,
           counted on the expression graph before anything is compiled
         - the default: one configuration, and batches below the kernel's
           threshold; compiled in memory in about 0.1 to 1 s, one thread
       * - NumPy (``"numpy"``): :func:`numpy_function`, one NumPy operation on
           whole columns per distinct subexpression, no code generated
         - here, with ``backend`` None, for a model over
           :data:`MAX_LLVM_DAG_SIZE` (a chain of about 50 joints or more; no
           built-in robot in any error model) or without LLVM
         - very large models: SymEngine's ``cse`` (which ``Lambdify`` runs)
           can take time exponential in their depth
           (:mod:`kinerr.symbolic.cse`) and LLVM's compilation grows faster
           than the model (the chain of ``benchmarks/long_chains.py``: 0.4 s
           at 20 joints, 1.7 s at 60, 6.2 s at 149); this route is linear in
           its size, about 3-4x slower per row than LLVM. With ``backend``
           None the model's program then goes to
           :func:`kinerr.numeric.program_kernel.program_function`: compiled
           into the disk cache (a quick ``-O0`` build, then an optimised one)
           once the time spent on NumPy has paid for it, NumPy until then
       * - lambda (``"lambda"``): SymEngine's interpreter
         - only when asked (``backend="lambda"``)
         - checks: nothing compiled, the slowest
       * - column kernel (``"columns"``): the model as a C kernel over
           columns, SIMD, on every core (:mod:`kinerr.numeric.compiled`)
         - per call, with ``backend`` None (:class:`Vectorized`,
           :func:`kinerr.numeric.evaluate_batch`;
           :class:`kinerr.numeric.compiled.LazyKernel`): a call of at least
           :data:`kinerr.numeric.compiled.KERNEL_MIN_ROWS` (256) rows takes
           it if it is compiled (in the disk cache), and it is compiled once
           the calls have asked for
           :data:`kinerr.numeric.compiled.KERNEL_COMPILE_ROWS` (1e6) rows in
           all, or rows announced by
           :func:`kinerr.numeric.compiled.expect_rows` (``kinerr
           trajectory``; the Monte Carlo of :func:`kinerr.analysis.monte_carlo`:
           compiled from as many samples in one call); always with
           ``evaluate_batch(kernel=True)`` or :class:`CompiledEvaluator`.
           Not to be had, then the LLVM or NumPy
           route with one warning per process: on Windows, without ``cc`` on
           ``PATH``, a model over
           :data:`kinerr.numeric.ccache.MAX_DAG_SIZE` (6,000) distinct
           subexpressions, an expression with no C form, a failed compilation
           (:mod:`kinerr.numeric.ccache`)
         - large batches: 2 to 5 times the LLVM function's speed, on every
           core (threads: ``$KINERR_THREADS``); compiled by the system
           compiler in about 0.3 to 2 s once per model, then kept in the disk
           cache
    """

    def __init__(self, model: KinematicModel, backend: str | None = None):
        s = model.symbols
        self.model = model
        self.errors = error_symbols(model)
        self.args = list(s.q + s.qd + s.qdd) + [e.symbol for e in self.errors] + list(s.params)
        if model.gravity:
            self.args.append(s.g)
        n = model.robot.n
        self.error_columns = slice(3 * n, 3 * n + len(self.errors))
        outputs = model.flat_outputs()
        self.n_outputs = len(outputs)
        # calls of many rows take the column kernel (:class:`Vectorized`): the default route only
        self.vectorized = backend is None
        large = False
        if backend is None:
            large = dag_size(outputs, cap=MAX_LLVM_DAG_SIZE + 1) > MAX_LLVM_DAG_SIZE
            have_llvm = getattr(se, "have_llvm", False)
            if not have_llvm:
                note_once(NO_LLVM_NOTE)
            backend = "llvm" if have_llvm and not large else "numpy"
        if backend not in ("llvm", "numpy", "lambda"):
            raise KinerrError(f"unknown evaluation backend {backend!r} (use llvm, numpy or lambda)")
        self.backend = backend
        if large and resolved_policy() != "never":  # its program's C kernel once that has paid
            # until then the NumPy route of the graph (its blocks of rows larger than the program's
            # registers allow: 0.97 against 1.13 s for 20,000 rows of a 200-joint chain)
            args = self.args
            self._function = program_function(program_of(args, outputs), numpy=lambda: numpy_function(args, outputs))
        elif backend == "numpy":
            self._function = numpy_function(self.args, outputs)
        else:
            self._function = lambdify(self.args, outputs, backend)  # renamed: no clash with the cse names
        if self.vectorized:
            self._function = Vectorized(self.args, outputs, self._function)
        revolute = np.array(model.robot.joint_is_revolute(), dtype=bool)
        self._joint_scale = np.where(revolute, DEG, 1.0)
        angles = model.robot.angle_parameters
        self._parameter_scale = np.array([DEG if p in angles else 1.0 for p in model.robot.parameter_names])
        self._error_scale = np.array([e.to_internal for e in self.errors])

    @property
    def block_scales(self) -> tuple:
        """Factors from interface to internal units of the argument blocks
        ``q, qd, qdd, errors, parameters``, one per column."""
        return (self._joint_scale,) * 3 + (self._error_scale, self._parameter_scale)

    def arguments(self, q, qd, qdd, errors, parameters, g: float = STANDARD_GRAVITY) -> np.ndarray:
        """Argument rows, shape (N, len(args)), from interface units.

        Parameters
        ----------
        q, qd, qdd : array-like, shape (N, n) or (n,)
            Joint coordinates (deg or mm), velocities, accelerations.
        errors : array-like, shape (N, m) or (m,)
            Every error of :func:`error_symbols`, in its unit (deg or mm).
        parameters : array-like, shape (N, p) or (p,)
            Nominal parameters (mm; deg for angle parameters), in the robot's order.
        """
        blocks = [
            np.atleast_2d(values) * scale for values, scale in zip((q, qd, qdd, errors, parameters), self.block_scales)
        ]
        if self.model.gravity:
            blocks.append(np.full((1, 1), float(g)))
        rows = max(b.shape[0] for b in blocks)
        return np.hstack([np.broadcast_to(b, (rows, b.shape[1])) for b in blocks]).astype(float, copy=False)

    def error_values(self, inputs: Inputs) -> np.ndarray:
        """The errors of ``inputs`` in the order of :attr:`errors` (``dq`` first,
        then the geometric ones), interface units (deg or mm), shape (m,)."""
        named = dict(inputs.errors)
        return np.array(list(inputs.dq) + [named[e.name] for e in self.errors[self.model.robot.n :]], dtype=float)

    def argument_vector(self, inputs: Inputs, with_errors: bool) -> np.ndarray:
        """The argument vector for ``inputs``, with its errors or with zeros."""
        errors = self.error_values(inputs) if with_errors else np.zeros(len(self.errors))
        return self.arguments(inputs.q, inputs.qd, inputs.qdd, errors, [v for _, v in inputs.parameters], inputs.g)[0]

    def raw(self, arguments: np.ndarray) -> np.ndarray:
        """Evaluate at argument vectors, shape (len(args),) or (N, len(args))."""
        return np.asarray(self._function(np.asarray(arguments, dtype=float)))


class CompiledEvaluator(Evaluator):
    """:class:`kinerr.numeric.Evaluator` with the column kernel as its compiled
    function for every call (``backend == "columns"``), or, where the kernel
    cannot be had, the Evaluator's own default route (one warning per
    process; the routes: the table of :class:`Evaluator`).

    Same arguments, outputs, units and methods (``arguments``,
    ``argument_vector``, ``raw``) as the Evaluator; ``raw`` of ``N`` rows
    returns a column-major ``(N, n_outputs)`` array. ``threads``: see
    :func:`kinerr.numeric.compiled.resolve_threads`.
    """

    def __init__(self, model: KinematicModel, threads: int | None = None, flags: Sequence[str] = compiled.FLAGS):
        super().__init__(model, backend="numpy")  # the argument layout; a graph walk, nothing compiled
        self.threads = compiled.resolve_threads(threads)
        self.kernel = compiled._kernel_or_none(self.args, model.flat_outputs(), flags, stacklevel=3)
        if self.kernel is None:
            super().__init__(model)
        else:
            self.backend = "columns"
            kernel, count = self.kernel, self.threads
            self._function = lambda arguments, out=None: kernel(arguments, out=out, threads=count)


def shared(model, key: str, make):
    """The object ``make()`` builds for ``model``, made once per model and ``key`` and kept on the
    model itself (so it lives as long as the model, and repeated calls never compile again).

    >>> import kinerr
    >>> model = kinerr.derive_model(kinerr.load_robot("fanuc-lr-mate-100ib"))
    >>> evaluator_of(model) is evaluator_of(model)
    True
    """
    cache = model.__dict__.get("_kinerr_shared")
    if cache is None:
        cache = {}
        object.__setattr__(model, "_kinerr_shared", cache)  # the models are frozen dataclasses
    if key not in cache:
        cache[key] = make()
    return cache[key]


def evaluator_of(model: KinematicModel) -> Evaluator:
    """The model's :class:`Evaluator` (default route), compiled once per model (:func:`shared`)."""
    return shared(model, "Evaluator", lambda: Evaluator(model))


def outputs_from_raw(raw: np.ndarray) -> dict:
    """Split a flat output vector into named quantities in interface units."""
    out, k = {}, 0
    for name in QUANTITIES:
        size = int(np.prod(_SHAPES[name]))
        value = np.array(raw[k : k + size], dtype=float).reshape(_SHAPES[name])
        out[name] = np.degrees(value) if name in _ANGULAR else value
        k += size
    return out


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (deg) of the rotation ``R_a^T R_b``, robust near 0 and 180 degrees."""
    R = R_a.T @ R_b
    sin_term = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cos_term = 0.5 * (np.trace(R) - 1.0)
    return math.degrees(math.atan2(sin_term, cos_term))


@dataclass(frozen=True)
class Analysis:
    """Nominal, real and delta of the end effector in ``{0}``, interface units
    (docs/concepts.md#nominal-real-and-delta); made by :func:`analyze`.

    Parameters
    ----------
    robot : str
        The robot's name.
    inputs : Inputs
        The configuration and errors evaluated (interface units).
    gravity : bool
        Whether the model was derived with gravity (``v_dot`` then includes it).
    nominal, real : dict of str to numpy.ndarray
        Each name of :data:`kinerr.symbolic.QUANTITIES`: ``position`` (3,) mm,
        ``rotation`` (3, 3), ``v`` (3,) mm/s, ``omega`` (3,) deg/s, ``v_dot``
        (3,) mm/s^2, ``omega_dot`` (3,) deg/s^2, every vector in frame ``{0}``;
        nominal with every error 0, real with the errors of ``inputs``.
    delta : dict of str to numpy.ndarray or float
        ``nominal - real`` of ``position, v, omega, v_dot, omega_dot`` (same
        units), and ``rotation_angle``, the angle (deg, a float) of
        ``R_nominal^T R_real``.

    Attributes
    ----------
    robot, inputs, gravity, nominal, real, delta
        As given (a frozen dataclass).
    """

    robot: str
    inputs: Inputs
    gravity: bool
    nominal: dict
    real: dict
    delta: dict

    def to_dict(self) -> dict:
        """Plain JSON-ready form (lists of float at full double precision)."""

        def plain(d):
            return {k: (v.tolist() if isinstance(v, np.ndarray) else float(v)) for k, v in d.items()}

        return {
            "robot": self.robot,
            "units": dict(UNITS),
            "inputs": self.inputs.to_dict(),
            "gravity": self.gravity,
            "nominal": plain(self.nominal),
            "real": plain(self.real),
            "delta": plain(self.delta),
        }

    def _repr_html_(self) -> str:
        """Jupyter: the table of ``kinerr analyze`` in HTML, the end effector in
        ``{0}``: nominal, real and delta = nominal - real of the position (mm),
        v (mm/s), omega (deg/s), v_dot (mm/s^2) and omega_dot (deg/s^2), and the
        orientation error, the angle (deg) of ``R_nominal^T R_real``."""
        rows = []
        for name in ("position", "v", "omega", "v_dot", "omega_dot"):
            label = LABELS[name]
            for k, axis in enumerate("xyz"):
                first = k == 0
                values = (self.nominal[name][k], self.real[name][k], self.delta[name][k])
                rows.append([label if first else "", UNITS[name] if first else "", axis, *map(float, values)])
        rows.append(["orientation error", "deg", "angle", None, None, float(self.delta["rotation_angle"])])
        inputs = _html.configuration(
            self.inputs.q,
            self.inputs.qd,
            self.inputs.qdd,
            self.inputs.dq,
            extra=[
                ("parameters", _html.named(self.inputs.parameters), "mm (deg for angle parameters)"),
                ("errors", _html.named(self.inputs.errors), "mm; deg for angle errors"),
            ],
        )
        gravity = " (vd_0 = [0, 0, g])" if self.gravity else ""
        return _html.block(
            f"{self.robot}: end effector in frame {{0}}{gravity}",
            inputs,
            _html.table(["quantity", "unit", "", "nominal", "real", "delta"], rows),
            notes=["delta = nominal - real; orientation error: the angle of R_nominal^T R_real"],
        )


def analyze(model: KinematicModel, inputs: Inputs, evaluator: Evaluator | None = None) -> Analysis:
    """Evaluate ``model`` at ``inputs``: nominal (errors 0), real, delta = nominal - real.

    Parameters
    ----------
    model : KinematicModel
        The derived model (:func:`kinerr.derive_model`).
    inputs : Inputs
        The configuration (deg or mm; deg/s, mm/s; deg/s^2, mm/s^2), the
        parameters and the errors (mm, deg), interface units: made for this
        robot and error model (:func:`example_inputs`, :func:`with_overrides`).
    evaluator : Evaluator, optional
        ``Evaluator(model)`` to reuse between calls (built if not given).

    Returns
    -------
    Analysis
        The end effector in frame ``{0}``, interface units (mm, deg/s, ...).

    Raises
    ------
    KeyError, ValueError
        ``inputs`` made for another robot or error model (an error or a joint
        missing).

    >>> import kinerr
    >>> model = kinerr.derive_model(kinerr.load_robot("puma-560"))
    >>> result = analyze(model, kinerr.example_inputs(model.robot))
    >>> result.nominal["position"].shape, result.delta["rotation_angle"] >= 0
    ((3,), True)
    """
    evaluator = evaluator or evaluator_of(model)
    args = np.stack(
        [evaluator.argument_vector(inputs, with_errors=False), evaluator.argument_vector(inputs, with_errors=True)]
    )
    raw = evaluator.raw(args)
    nominal, real = outputs_from_raw(raw[0]), outputs_from_raw(raw[1])
    delta = {name: nominal[name] - real[name] for name in QUANTITIES if name != "rotation"}
    delta["rotation_angle"] = rotation_angle(nominal["rotation"], real["rotation"])
    return Analysis(
        robot=model.robot.name, inputs=inputs, gravity=model.gravity, nominal=nominal, real=real, delta=delta
    )
