"""Joint torques in numbers: nominal, real and delta (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

The dynamic model (:class:`kinerr.symbolic.DynamicModel`) is compiled by the
same :class:`kinerr.numeric.Evaluator` as the kinematic one: its outputs are
the Newton-Euler torques ``tau_rigid`` and the drive coefficients ``Ia, fv,
fc`` (:meth:`kinerr.symbolic.DynamicModel.flat_outputs`), evaluated with the
errors as given (**real**) and at zero (**nominal**); ``delta = nominal -
real``. The drive terms ``Ia qdd + fv qd + fc sign(qd)`` are put together
here, in SI (the ``sign`` is not compiled: the evaluator's NumPy route has no
``sign``), except in the torque kernel of :func:`batch_torques`
(:func:`torque_kernel_outputs`, C's ``sign`` of :data:`kinerr.numeric.cprint.C_FORMS`).

Units: inputs as everywhere in kinerr (deg, deg/s, deg/s^2; mm, mm/s, mm/s^2
for prismatic joints; ``Inputs.g`` in mm/s^2); torques in N m (revolute) and
N (prismatic); ``M(q)`` in SI (per rad/s^2 or m/s^2); gravity shown in m/s^2.

The torque splits into (:func:`torque_terms`)
``tau = M(q) qdd + c(q, qd) + g(q) + friction``: ``inertial`` (``M(q) qdd``,
rotor inertias included), ``coriolis`` (Coriolis and centrifugal), ``gravity``
(with the tool wrench of the model, if any) and ``friction`` (``fv qd + fc sign(qd)``).

Many configurations at once: :func:`batch_torques` (``tau`` nominal, real and
delta as ``(N, n)`` arrays, the same numbers as :func:`analyze_dynamics` row
by row): large calls by the torque kernel (the column kernel of
:mod:`kinerr.numeric.compiled` with the drive terms in its program, the
nominal program specialised and the delta in the same pass, written straight
into the result), others chunk by chunk through the Evaluator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.symbolic import DynamicModel
from kinerr.symbolic.dynamics import drive_torque
from kinerr.units import DEG, MM_PER_M, STANDARD_GRAVITY

from . import compiled as _compiled
from .batch import _Batch, _validate
from .evaluate import Evaluator, shared
from .inputs import Inputs

#: The parts of the torque, in the order :func:`torque_terms` returns them.
TORQUE_TERMS = ("inertial", "coriolis", "gravity", "friction")
DYNAMICS_UNITS = {
    "tau": "N m (revolute) or N (prismatic)",
    "q": "deg (revolute) or mm (prismatic)",
    "qd": "deg/s or mm/s",
    "qdd": "deg/s^2 or mm/s^2",
    "dq": "deg or mm",
    "parameters": "mm (deg for angle parameters)",
    "errors": "mm or deg",
    "g": "m/s^2",
}


class DynamicsEvaluator:
    """The dynamic model compiled once (:class:`kinerr.numeric.Evaluator` on
    :meth:`kinerr.symbolic.DynamicModel.flat_outputs`: ``tau_rigid, Ia, fv,
    fc``, docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Parameters
    ----------
    model : DynamicModel
        The derived dynamic model (:func:`kinerr.derive_dynamics`).
    backend : {None, "llvm", "numpy", "lambda"}, optional
        The route of evaluation (the table of :class:`kinerr.numeric.Evaluator`).

    Attributes
    ----------
    model : DynamicModel
        ``model``.
    evaluator : Evaluator
        Its evaluator (arguments in internal units: rad, mm, and ``g`` in mm/s^2).
    si_scale : numpy.ndarray, shape (n,)
        Per joint, interface rates (deg/s, mm/s) to SI (rad/s, m/s).
    internal_unit : numpy.ndarray, shape (n,)
        An SI unit rate (1 rad/s^2, 1 m/s^2) in the model's internal units
        (rad/s^2, mm/s^2).
    n : int
        The number of joints.
    lazy : kinerr.numeric.compiled.LazyKernel or None
        The torque kernel of :func:`batch_torques` (:func:`torque_kernel_outputs`:
        ``tau`` real, nominal and delta in one pass, drive terms included), looked
        up or compiled on first need; None off the default route (``backend`` given).

    Raises
    ------
    KinerrError
        An unknown ``backend``.
    """

    def __init__(self, model: DynamicModel, backend: str | None = None):
        self.model = model
        self.evaluator = Evaluator(model, backend)
        revolute = np.array(model.robot.joint_is_revolute(), dtype=bool)
        # interface rates (deg/s, mm/s) to SI (rad/s, m/s), per joint
        self.si_scale = np.where(revolute, DEG, 1.0 / MM_PER_M)
        # an SI unit rate (1 rad/s^2, 1 m/s^2) in the model's internal units (rad/s^2, mm/s^2)
        self.internal_unit = np.where(revolute, 1.0, MM_PER_M)
        self.lazy = None
        if self.evaluator.vectorized:
            inner = self.evaluator
            n = model.robot.n
            self.lazy = _compiled.LazyKernel(
                inner.args,
                lambda: torque_kernel_outputs(model),
                scales=np.concatenate([*inner.block_scales, [1.0] * int(model.gravity)]),
                zero=range(inner.error_columns.start, inner.error_columns.stop),
                extra=[_compiled.nominal_output(j) - _compiled.real_output(j) for j in range(n)],
            )

    @property
    def n(self) -> int:
        return self.model.robot.n

    def rows(self, inputs: Inputs, with_errors: bool) -> np.ndarray:
        """The argument vector at ``inputs`` (internal units), errors as given or zero."""
        return self.evaluator.argument_vector(inputs, with_errors)

    def evaluate(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``tau_rigid, Ia, fv, fc``, each (N, n), at argument rows (N, len(args))."""
        raw = np.atleast_2d(self.evaluator.raw(np.atleast_2d(rows)))
        n = self.n
        return raw[:, :n], raw[:, n : 2 * n], raw[:, 2 * n : 3 * n], raw[:, 3 * n : 4 * n]

    def error_values(self, inputs: Inputs) -> np.ndarray:
        """The errors of ``inputs`` in the order of the evaluator's errors
        (``dq`` first, then the geometric ones), interface units (deg or mm), shape (m,)."""
        return self.evaluator.error_values(inputs)

    def with_zeros(self, row: np.ndarray, qd: bool, qdd: bool, g: bool) -> np.ndarray:
        """``row`` with ``qd``, ``qdd`` or ``g`` set to zero where False."""
        out = row.copy()
        n = self.n
        if not qd:
            out[n : 2 * n] = 0.0
        if not qdd:
            out[2 * n : 3 * n] = 0.0
        if not g:
            out[-1] = 0.0
        return out


def torque_kernel_outputs(model: DynamicModel) -> list:
    """``tau_i = tau_rigid_i + Ia_i qdd_i + fv_i qd_i + fc_i sign(qd_i)`` (n expressions, N m or
    N; :func:`kinerr.symbolic.dynamics.drive_torque`): the outputs of the torque kernel of
    :func:`batch_torques`, in the Evaluator's arguments (internal units: rad/s, mm/s; the drive
    terms in SI as in :func:`torque_terms`). SymEngine adds the drive terms into the
    Newton-Euler sum (terms in the same ``qdd_i`` are collected): the same torques as the NumPy
    sum of :func:`batch_torques`' chunked route to about 1e-14 of each row's largest."""
    s = model.symbols
    return [
        tau + drive_torque(joint.drive, joint.type, s.qd[i], s.qdd[i])
        for i, (tau, joint) in enumerate(zip(model.tau_rigid, model.robot.joints))
    ]


def _drive(Ia, fv, fc, qd_si, qdd_si) -> tuple[np.ndarray, np.ndarray]:
    """``Ia qdd`` and ``fv qd + fc sign(qd)`` (SI)."""
    return Ia * qdd_si, fv * qd_si + fc * np.sign(qd_si)


def joint_torques(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``tau`` (n,), N m or N, at ``inputs``: the real robot, or the nominal one
    without ``with_errors``."""
    return torque_terms(evaluator, inputs, with_errors)["tau"]


def torque_terms(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> dict:
    """``tau`` and its parts :data:`TORQUE_TERMS` (each (n,), N m or N); they sum to ``tau``.

    With ``W = tau_NE(q, 0, 0, g=0)`` (the tool wrench of the model alone, zero without one):
    ``inertial = tau_NE(q, 0, qdd, g=0) - W + Ia qdd``, ``coriolis = tau_NE(q, qd, 0, g=0) - W``,
    ``gravity = tau_NE(q, 0, 0, g)`` (with the wrench), ``friction = fv qd + fc sign(qd)``, and
    ``tau = tau_NE(q, qd, qdd, g) + Ia qdd + friction`` (one evaluation each;
    docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Parameters
    ----------
    evaluator : DynamicsEvaluator
        The compiled dynamic model.
    inputs : Inputs
        The configuration (deg or mm; deg/s, mm/s; deg/s^2, mm/s^2), the
        parameters and errors (mm, deg) and gravity ``g`` (mm/s^2, along
        ``-z`` of frame ``{0}``), interface units.
    with_errors : bool
        The real robot (errors of ``inputs``), or the nominal one (errors 0).

    Returns
    -------
    dict of str to numpy.ndarray
        ``"tau"`` and each name of :data:`TORQUE_TERMS`, shape (n,), N m for
        revolute joints and N for prismatic ones.

    Raises
    ------
    KeyError, ValueError
        ``inputs`` made for another robot or error model.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_dynamics
    >>> from kinerr.numeric import example_inputs
    >>> model = derive_dynamics(load_robot("puma-560"))
    >>> parts = torque_terms(DynamicsEvaluator(model), example_inputs(model.robot))
    >>> bool(np.allclose(sum(parts[k] for k in TORQUE_TERMS), parts["tau"]))
    True
    """
    row = evaluator.rows(inputs, with_errors)
    v = evaluator.with_zeros
    rows = np.stack(
        [
            row,
            v(row, False, True, False),
            v(row, True, False, False),
            v(row, False, False, True),
            v(row, False, False, False),
        ]
    )
    rigid, Ia, fv, fc = evaluator.evaluate(rows)
    qd_si = np.asarray(inputs.qd, float) * evaluator.si_scale
    qdd_si = np.asarray(inputs.qdd, float) * evaluator.si_scale
    rotor, friction = _drive(Ia[0], fv[0], fc[0], qd_si, qdd_si)
    wrench = rigid[4]
    return {
        "tau": rigid[0] + rotor + friction,
        "inertial": rigid[1] - wrench + rotor,
        "coriolis": rigid[2] - wrench,
        "gravity": rigid[3],
        "friction": friction,
    }


def mass_matrix_at(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``M(q)`` (n, n) at ``inputs.q`` in SI (kg m^2, kg m, kg): column ``k`` is
    ``tau_NE(q, 0, e_k, g=0) - W`` for a unit SI acceleration of joint ``k`` (``W``
    the tool wrench's torques, :func:`torque_terms`), plus ``Ia_k``.

    Parameters
    ----------
    evaluator : DynamicsEvaluator
        The compiled dynamic model.
    inputs : Inputs
        The configuration (only ``q``, deg or mm, the parameters and errors
        are used), interface units.
    with_errors : bool
        The real robot (errors of ``inputs``), or the nominal one (errors 0).

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``M(q)``, SI: the torque (N m) or force (N) of joint ``i`` per unit
        acceleration (rad/s^2 or m/s^2) of joint ``k``.

    Raises
    ------
    KeyError, ValueError
        ``inputs`` made for another robot or error model.
    """
    row = evaluator.with_zeros(evaluator.rows(inputs, with_errors), False, False, False)
    n = evaluator.n
    rows = np.repeat(row[None, :], n + 1, axis=0)
    rows[np.arange(n), 2 * n + np.arange(n)] = evaluator.internal_unit
    rigid, Ia, _, _ = evaluator.evaluate(rows)  # the last row: the tool wrench alone (zero without one)
    return (rigid[:n] - rigid[n]).T + np.diag(Ia[0])


def dynamics_evaluator_of(model: DynamicModel) -> DynamicsEvaluator:
    """The dynamic model's :class:`DynamicsEvaluator` (default route), compiled once per model
    (kinerr.numeric.evaluate.shared)."""
    return shared(model, "DynamicsEvaluator", lambda: DynamicsEvaluator(model))


def gravity_torques(evaluator: DynamicsEvaluator, inputs: Inputs, with_errors: bool = True) -> np.ndarray:
    """``g(q)`` (n,), N m or N: the torques holding the robot still at ``inputs.q``.

    Parameters
    ----------
    evaluator : DynamicsEvaluator
        The compiled dynamic model.
    inputs : Inputs
        The configuration (``q`` deg or mm), parameters, errors and gravity
        ``inputs.g`` (mm/s^2, along ``-z`` of frame ``{0}``), interface units.
    with_errors : bool
        The real robot (errors of ``inputs``), or the nominal one (errors 0).

    Returns
    -------
    numpy.ndarray, shape (n,)
        The ``"gravity"`` part of :func:`torque_terms` (with the tool wrench of
        the model, if any): N m for revolute joints, N for prismatic ones.

    Raises
    ------
    KeyError, ValueError
        ``inputs`` made for another robot or error model.
    """
    return torque_terms(evaluator, inputs, with_errors)["gravity"]


def dynamics_inputs_dict(inputs: Inputs, payload: tuple | None = None) -> dict:
    """``inputs`` as JSON-ready numbers with gravity in m/s^2, and the
    ``payload`` ``(mass, cx, cy, cz)`` (kg, mm) when one was given."""
    out = dict(inputs.to_dict(), g=inputs.g / MM_PER_M)
    if payload is not None:
        out["payload"] = list(payload)
    return out


@dataclass(frozen=True)
class DynamicsAnalysis:
    """Nominal, real and delta joint torques at one configuration; made by
    :func:`analyze_dynamics`.

    Parameters
    ----------
    robot : str
        The robot's name.
    inputs : Inputs
        The configuration evaluated, interface units (gravity ``g`` mm/s^2).
    nominal, real : dict of str to numpy.ndarray
        ``tau`` (and, with terms, each name of :data:`TORQUE_TERMS`), shape
        (n,), N m for revolute joints and N for prismatic ones; nominal with
        every error 0, real with the errors of ``inputs``.
    delta : dict of str to numpy.ndarray
        ``nominal - real`` of each.
    payload : tuple of float, optional
        ``(mass, cx, cy, cz)`` (kg; mm in the tool frame) when one was given on
        top of the robot file, else None.

    Attributes
    ----------
    robot, inputs, nominal, real, delta, payload
        As given (a frozen dataclass).
    """

    robot: str
    inputs: Inputs
    nominal: dict
    real: dict
    delta: dict
    payload: tuple | None = None

    def to_dict(self) -> dict:
        """``{"robot", "units", "inputs", "nominal", "real", "delta"}``, JSON-ready
        (gravity in ``inputs`` in m/s^2)."""
        inputs = dynamics_inputs_dict(self.inputs, self.payload)

        def plain(d):
            return {k: np.asarray(v, float).tolist() for k, v in d.items()}

        return {
            "robot": self.robot,
            "units": dict(DYNAMICS_UNITS),
            "inputs": inputs,
            "nominal": plain(self.nominal),
            "real": plain(self.real),
            "delta": plain(self.delta),
        }

    def _repr_html_(self) -> str:
        """Jupyter: per joint, ``tau`` (and its parts, when computed) nominal, real
        and delta = nominal - real, N m (revolute joints) or N (prismatic ones)
        (the table of ``kinerr dynamics``)."""
        labels = {
            "tau": "tau",
            "inertial": "inertial M(q) qdd",
            "coriolis": "Coriolis, centrifugal",
            "gravity": "gravity",
            "friction": "friction",
        }
        keys = [k for k in ("tau", *TORQUE_TERMS) if k in self.nominal]
        rows = []
        for i in range(len(self.nominal["tau"])):
            for key in keys:
                values = (self.nominal[key][i], self.real[key][i], self.delta[key][i])
                rows.append([i + 1 if key == "tau" else None, labels[key], *map(float, values)])
        g = self.inputs.g / MM_PER_M
        extra = [("errors", _html.named(self.inputs.errors), "mm; deg for angle errors"), ("g", f"{g:g}", "m/s^2")]
        if self.payload is not None:
            mass, *com = self.payload
            extra.append(("payload", f"{mass:g} kg at {_html.vector(com)}", "kg; mm in the tool frame"))
        unit = "N m | N"
        return _html.block(
            f"{self.robot}: joint torques, gravity {g:g} m/s^2 along -z of {{0}}",
            _html.configuration(self.inputs.q, self.inputs.qd, self.inputs.qdd, self.inputs.dq, extra=extra),
            _html.table(["joint", "part", "nominal", "real", "delta"], rows, units=["", "", unit, unit, unit]),
            notes=["delta = nominal - real; N m for revolute joints, N for prismatic ones"],
        )


def analyze_dynamics(
    model: DynamicModel,
    inputs: Inputs,
    evaluator: DynamicsEvaluator | None = None,
    terms: bool = False,
    payload: tuple | None = None,
) -> DynamicsAnalysis:
    """``tau`` nominal (errors 0), real, and delta = nominal - real at ``inputs``;
    with ``terms``, its parts too (:func:`torque_terms`).

    Parameters
    ----------
    model : DynamicModel
        The derived dynamic model (:func:`kinerr.derive_dynamics`).
    inputs : Inputs
        The configuration (deg or mm; deg/s, mm/s; deg/s^2, mm/s^2), the
        parameters and errors (mm, deg) and gravity ``g`` (mm/s^2, along
        ``-z`` of frame ``{0}``), interface units.
    evaluator : DynamicsEvaluator, optional
        ``DynamicsEvaluator(model)`` to reuse between calls.
    terms : bool
        Also the parts :data:`TORQUE_TERMS` of ``tau``.
    payload : tuple of float, optional
        ``(mass, cx, cy, cz)`` (kg, mm) recorded in the result (already in ``model``).

    Returns
    -------
    DynamicsAnalysis
        Torques in N m (revolute joints) or N (prismatic ones).

    Raises
    ------
    KeyError, ValueError
        ``inputs`` made for another robot or error model.
    """
    evaluator = evaluator or dynamics_evaluator_of(model)
    keys = ("tau", *TORQUE_TERMS) if terms else ("tau",)
    nominal_all = torque_terms(evaluator, inputs, with_errors=False)
    real_all = torque_terms(evaluator, inputs, with_errors=True)
    nominal = {k: nominal_all[k] for k in keys}
    real = {k: real_all[k] for k in keys}
    delta = {k: nominal[k] - real[k] for k in keys}
    return DynamicsAnalysis(
        robot=model.robot.name, inputs=inputs, nominal=nominal, real=real, delta=delta, payload=payload
    )


@dataclass(frozen=True)
class TorqueBatch:
    """Joint torques of :func:`batch_torques`, each of shape (N, n), N m (revolute)
    or N (prismatic): ``nominal`` (errors 0), ``real`` (errors as given) and
    ``delta = nominal - real``."""

    nominal: np.ndarray
    real: np.ndarray
    delta: np.ndarray

    @property
    def n_rows(self) -> int:
        return self.real.shape[0]

    @property
    def invalid(self) -> np.ndarray:
        """True on rows whose torques are not finite (NaN or inf in that row's input)."""
        bad = np.zeros(self.n_rows, dtype=bool)
        for block in (self.nominal, self.real, self.delta):
            bad |= ~np.isfinite(block).all(axis=1)
        return bad


#: Rows per chunk of :func:`batch_torques` (work space: about 0.5 KB a row), enough for the column
#: kernel (from 256 rows; the table of routes of :class:`kinerr.numeric.Evaluator`) and small enough
#: that a chunk's temporaries (a few hundred KB) come back from the allocator's free memory instead of
#: fresh pages of the system: the PUMA, 1e6 rows, one core, 357 ns a row with 65,536-row chunks
#: (page faults on every chunk), 200 ns with 4,096.
TORQUE_CHUNK = 4096
#: Calls of :func:`batch_torques` of at least this many rows take the torque kernel
#: (:attr:`DynamicsEvaluator.lazy`) where it is had (the rule of :class:`kinerr.numeric.compiled.LazyKernel`,
#: two evaluations a row counted); smaller ones the chunked route (the Evaluator's, its own column
#: kernel from 256 rows). One block of the kernel (1,024 rows). The torque kernel is faster on fewer rows
#: too (the PUMA, one core: 70 against 112 us for 256 rows, 83 against 165 for 512, 112 against 258 for
#: 1,024), but calls of a few hundred rows are left to the Evaluator's route, whose own kernel they
#: exercise (tests/numeric/test_batch_kernels.py, test_compiled_kernel.py).
TORQUE_KERNEL_MIN_ROWS = 1024


def _float_rows(block: np.ndarray) -> np.ndarray:
    """``block`` as float64 rows the kernel reads by pointer and stride (whole doubles)."""
    if block.dtype != np.float64 or any(s % 8 for s in block.strides) or block.ctypes.data % 8:
        return np.ascontiguousarray(block, dtype=np.float64)
    return block


def _checked_out(out, rows: int, n: int, blocks) -> tuple:
    """``(real, nominal, delta)`` of ``out`` (:func:`batch_torques`), or KinerrError."""
    if not isinstance(out, TorqueBatch):
        raise KinerrError(f"out must be a TorqueBatch, not {type(out).__name__}")
    arrays = (out.real, out.nominal, out.delta)
    for array in arrays:
        if (
            not isinstance(array, np.ndarray)
            or array.dtype != np.float64
            or array.shape != (rows, n)
            or not array.flags.writeable
            or any(s % 8 for s in array.strides)
            or array.ctypes.data % 8
        ):
            raise KinerrError(f"out: its arrays must be writable float64 arrays of shape ({rows}, {n})")
    for k, array in enumerate(arrays):
        if any(np.may_share_memory(array, other) for other in (*arrays[k + 1 :], *blocks)):
            raise KinerrError("out: its arrays must not share memory with each other or with an input")
    return arrays


def _kernel_torques(kernel, batch: _Batch, threads: int | None = None, out: tuple | None = None) -> TorqueBatch:
    """:func:`batch_torques` by the torque kernel: one pass over the rows, reading the
    input blocks where they are (units converted in the kernel) and writing ``tau``
    real, nominal and ``delta = nominal - real`` straight into the result's arrays
    (the kernel's columns ``j``, ``n + j`` and ``2n + j``, :func:`torque_kernel_outputs`);
    rows whose errors are all 0 take the nominal torques as their real ones, bit for bit.
    ``out``: ``(real, nominal, delta)``, checked float64 ``(N, n)`` arrays to write into,
    else new ones."""
    rows, n = batch.n_rows, kernel.n_outputs // 3
    if out is None:
        out = (np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n)))
    real, nominal, delta = out
    blocks = [_float_rows(block) for block in batch.blocks if block.shape[1]]
    x_pointers, x_strides = [], []
    for block in blocks:
        shared = block.shape[0] == 1
        base, (step, column) = block.ctypes.data, block.strides
        x_pointers += [base + c * column for c in range(block.shape[1])]
        x_strides += [0 if shared else step // 8] * block.shape[1]
    g = np.array([batch.g])
    if len(x_pointers) < kernel.n_args:  # gravity
        x_pointers.append(g.ctypes.data)
        x_strides.append(0)
    o_pointers, o_strides = [], []
    for target in (real, nominal, delta):
        o_pointers += [target.ctypes.data + j * target.strides[1] for j in range(n)]
        o_strides += [target.strides[0] // 8] * n
    pointers = tuple(np.array(v, dtype=np.int64) for v in (x_pointers, x_strides, o_pointers, o_strides))
    kernel._run(rows, pointers, threads, keep=(blocks, g, real, nominal, delta))
    return TorqueBatch(nominal=nominal, real=real, delta=delta)


def batch_torques(
    model: DynamicModel | DynamicsEvaluator,
    q,
    qd=None,
    qdd=None,
    errors=None,
    parameters=None,
    *,
    g: float = STANDARD_GRAVITY,
    chunk_size: int = TORQUE_CHUNK,
    out: TorqueBatch | None = None,
) -> TorqueBatch:
    """``tau`` nominal, real and delta for a batch of configurations, one vectorised call.

    .. math:: \\tau = \\tau_{NE}(q, \\dot q, \\ddot q, g) + I_a \\ddot q + f_v \\dot q
              + f_c \\operatorname{sign}(\\dot q), \\qquad \\delta\\tau = \\tau_{nominal} - \\tau_{real}

    (docs/concepts.md#the-inverse-dynamic-model-newton-euler; ``qd``, ``qdd`` in rad/s, rad/s^2 or m/s, m/s^2 in the
    drive terms), per row the same numbers as :func:`analyze_dynamics`.

    Parameters
    ----------
    model : DynamicModel or DynamicsEvaluator
        The model, or its compiled evaluator (to reuse between calls).
    q, qd, qdd : array-like, shape (N, n) or (n,)
        Joint coordinates (deg or mm), velocities (deg/s or mm/s), accelerations
        (deg/s^2 or mm/s^2); a single row is shared by all rows. ``qd``, ``qdd`` default 0.
    errors : array-like, shape (N, m) or (m,), optional
        Every error of the model (``dq`` first, :meth:`DynamicsEvaluator.error_values`),
        deg or mm; default zero. Shared, or one set per row.
    parameters : array-like, shape (N, p) or (p,), optional
        Nominal parameters (mm; deg for angle parameters); default the robot's.
    g : float
        Gravity along ``-z`` of ``{0}``, mm/s^2 (as :attr:`Inputs.g`).
    chunk_size : int
        Rows evaluated at once by the chunked route (the work space is
        ``chunk_size`` rows); large chunks take the Evaluator's column kernel
        (when: the table of routes of :class:`kinerr.numeric.Evaluator`).
    out : TorqueBatch, optional
        Arrays to write the torques into (each float64, shape (N, n), none sharing
        memory with another or with an input), e.g. the result of an earlier call
        of as many rows: returned, filled. A caller that evaluates batch after
        batch spares fresh memory for every result (its first touch, page by
        page, can cost more than the kernel: benchmarks/pinocchio_cpp.py).

    Returns
    -------
    TorqueBatch
        New arrays, or ``out``.

    Routes. Calls of :data:`TORQUE_KERNEL_MIN_ROWS` rows or more on the default
    route take the torque kernel (:attr:`DynamicsEvaluator.lazy`, compiled once
    calls have asked for :data:`kinerr.numeric.compiled.KERNEL_COMPILE_ROWS`
    evaluations, two a row, or found in the disk cache), on every core
    (``KINERR_THREADS``): one pass, ``tau`` real, nominal (its own specialised
    program) and delta written into the result, the inputs read where they are.
    Its numbers agree with the chunked route's to about 1e-14 of each row's
    largest torque (another program of the same expressions, the drive terms
    summed in another order); a row whose errors are all 0 gets
    ``real == nominal`` bit for bit and a delta of exactly 0 on both routes (on the
    kernel's, errors of -0.0 too). Other calls, and every call where the kernel
    cannot be had: chunk by chunk, the Evaluator's outputs and the drive terms
    in NumPy.

    Non-finite input is not rejected: it gives NaN in its own row only
    (:attr:`TorqueBatch.invalid`). Cost: two evaluations of the compiled model
    per row (real, then nominal), linear in N.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_dynamics
    >>> result = batch_torques(derive_dynamics(load_robot("puma-560")), np.zeros((5, 6)))
    >>> result.real.shape, bool(np.all(result.delta == 0))
    ((5, 6), True)
    """
    evaluator = model if isinstance(model, DynamicsEvaluator) else dynamics_evaluator_of(model)
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise KinerrError("chunk_size must be a whole number of at least 1")
    compiled = evaluator.evaluator
    batch = _validate(compiled, q, qd, qdd, errors, parameters, g)
    rows, n = batch.n_rows, evaluator.n
    arrays = None if out is None else _checked_out(out, rows, n, batch.blocks)
    if evaluator.lazy is not None and rows >= TORQUE_KERNEL_MIN_ROWS:
        kernel = evaluator.lazy.for_rows(2 * rows)  # nominal and real: two evaluations a row
        if kernel is not None:
            result = _kernel_torques(kernel, batch, out=arrays)
            return result if out is None else out
    real, nominal, delta = arrays or (np.empty((rows, n)), np.empty((rows, n)), None)
    work = np.empty((min(chunk_size, max(rows, 1)), len(compiled.args)))
    qd_block, qdd_block = batch.blocks[1], batch.blocks[2]
    for a in range(0, rows, chunk_size):
        b = min(a + chunk_size, rows)
        args = work[: b - a]
        batch.fill_arguments(compiled, a, b, args)
        # the drive terms in SI, from the interface values as in torque_terms
        qd_si = (qd_block if qd_block.shape[0] == 1 else qd_block[a:b]) * evaluator.si_scale
        qdd_si = (qdd_block if qdd_block.shape[0] == 1 else qdd_block[a:b]) * evaluator.si_scale
        for target, with_errors in ((real, True), (nominal, False)):
            if not with_errors:
                args[:, compiled.error_columns] = 0.0
            rigid, Ia, fv, fc = evaluator.evaluate(args)
            rotor, friction = _drive(Ia, fv, fc, qd_si, qdd_si)
            target[a:b] = rigid + rotor + friction
    if delta is None:
        return TorqueBatch(nominal=nominal, real=real, delta=nominal - real)
    np.subtract(nominal, real, out=delta)
    return out
