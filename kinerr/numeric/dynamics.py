"""Joint torques in numbers: nominal, real and delta (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

The dynamic model (:class:`kinerr.symbolic.DynamicModel`) is compiled by the
same :class:`kinerr.numeric.Evaluator` as the kinematic one: its outputs are
the Newton-Euler torques ``tau_rigid`` and the drive coefficients ``Ia, fv,
fc`` (:meth:`kinerr.symbolic.DynamicModel.flat_outputs`), evaluated with the
errors as given (**real**) and at zero (**nominal**); ``delta = nominal -
real``. The drive terms ``Ia qdd + fv qd + fc sign(qd)`` are put together
here, in SI (the ``sign`` is not compiled: the evaluator's NumPy route has no
``sign``).

Units: inputs as everywhere in kinerr (deg, deg/s, deg/s^2; mm, mm/s, mm/s^2
for prismatic joints; ``Inputs.g`` in mm/s^2); torques in N m (revolute) and
N (prismatic); ``M(q)`` in SI (per rad/s^2 or m/s^2); gravity shown in m/s^2.

The torque splits into (:func:`torque_terms`)
``tau = M(q) qdd + c(q, qd) + g(q) + friction``: ``inertial`` (``M(q) qdd``,
rotor inertias included), ``coriolis`` (Coriolis and centrifugal), ``gravity``
(with the tool wrench of the model, if any) and ``friction`` (``fv qd + fc sign(qd)``).

Many configurations at once: :func:`batch_torques` (``tau`` nominal, real and
delta as ``(N, n)`` arrays, chunk by chunk, the same numbers as
:func:`analyze_dynamics` row by row).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.symbolic import DynamicModel
from kinerr.units import DEG, MM_PER_M, STANDARD_GRAVITY

from .batch import _validate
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
        Rows evaluated at once (the work space is ``chunk_size`` rows); large
        chunks take the compiled column kernel, on every core (when: the table
        of routes of :class:`kinerr.numeric.Evaluator`).

    Returns
    -------
    TorqueBatch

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
    nominal, real = np.empty((rows, n)), np.empty((rows, n))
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
    return TorqueBatch(nominal=nominal, real=real, delta=nominal - real)
