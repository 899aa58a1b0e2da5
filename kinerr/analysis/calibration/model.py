"""Calibration: the measurement model, identifiability and the identification of the errors.

The model of one position measurement (docs/concepts.md#calibration-the-measurement-model) is

.. math::

    p_{meas} = B \\, T(0,n+1)(q + dq,\\ l + dl)\\, t

with ``T(0,n+1)`` the robot's geometric model (its errors ``e``, every error of
:func:`kinerr.numeric.error_symbols`), ``t`` the target point in the tool frame
``{n+1}`` (mm, homogeneous ``[t, 1]``) and ``B`` the 4x4 location of frame
``{0}`` in the instrument's frame (it maps ``{0}`` coordinates to instrument
coordinates; mm). ``p_meas`` is in the instrument's frame, mm.

Unknowns, in this order everywhere (:func:`unknown_names`):

* the errors ``e_1 .. e_m`` in their interface units (deg for angles, mm for lengths);
* six parameters ``b = (B_tx, B_ty, B_tz, B_rx, B_ry, B_rz)`` of a correction of
  ``B`` around a current estimate ``B0``,
  ``B = B0 · Trans(b_t) · exp([b_r]x)``, ``b_t`` in mm, ``b_r`` the rotation
  vector in deg, both expressed in ``{0}`` (so ``b = 0`` is ``B = B0``);
* the target ``t = (t_x, t_y, t_z)`` itself, mm, in ``{n+1}``.

The identification Jacobian (rows: the three coordinates of each measurement,
pose after pose; columns: the unknowns) is exact. Its error columns come from
the symbolic model, ``R_B (dR/de_j t + dp/de_j)`` with ``dp/de_j`` and
``dR/de_j`` the SymEngine derivatives of ``model.frame0["position"]`` and
``["rotation"]``, compiled once and evaluated at any errors; its ``B`` and
``t`` columns are closed forms (with the right Jacobian of SO(3) for ``b_r``).
Columns are per deg or per mm, the rows in mm.

Pose (orientation) measurements (``pose=True``): the instrument also measures
the orientation of a target frame ``{t}`` fixed to the tool, rotation ``R_t`` in
``{n+1}``, so the measurement is the whole location

.. math::

    p_{meas} = B\\, T(0,n+1)\\, t, \\qquad R_{meas} = R_B\\, R(0,n+1)\\, R_t,
    \\qquad R_t = R_{t0} \\exp([c]_\\times)

with ``R_t0`` the estimate of the target's rotation (the rotation of a 4x4
``target``; identity for a 3-vector) and ``c = (t_rx, t_ry, t_rz)`` a rotation
vector in deg in ``{t}``: three more unknowns after ``t_x, t_y, t_z``
(:data:`POSE_FRAME_UNKNOWNS`). The six rows of a pose are ``x, y, z`` (mm, in
the instrument frame) and the rotation vector (deg, in the target frame
``{t}``) of the orientation change ``R_pred^T R``: the orientation residual is
``log(R_pred^T R_meas)`` (deg), the rotation that takes the predicted target
frame to the measured one, expressed in the predicted target frame.

Several targets (markers of a rigid body on the tool, position data;
docs/concepts.md#several-targets): ``p_meas,k = B · T(0,n+1) · t_k`` for the
markers ``t_1 .. t_K`` in ``{n+1}``, each its own three unknowns
``t1_x .. tK_z`` in place of ``t_x, t_y, t_z`` (:func:`marker_unknowns`); a
marker a pose does not see gives no rows (:func:`markers_jacobian`,
:func:`predict_markers`). One marker is the model above, unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols
from kinerr.numeric.evaluate import Vectorized
from kinerr.numeric.llvm_cache import cached_lambdify, expression_key
from kinerr.numeric.program import Program
from kinerr.numeric.program_kernel import program_function
from kinerr.symbolic import KinematicModel
from kinerr.symbolic.cse import dag_size, substitute_together
from kinerr.units import DEG

#: LLVM's optimisation level for the tool pose and its derivatives (:class:`ToolPoseDerivatives`): an
#: 8-joint chain's identification Jacobian (62 errors) compiles in 1.38 s at 1 against 2.80 s at 3 (the
#: default), and 100 evaluations of 50 poses take 0.013 s against 0.012 s (docs/topics/speed.md).
JACOBIAN_OPT_LEVEL = 1
#: A tool pose (position and rotation) with more distinct subexpressions than this (nodes of its
#: graph, :func:`kinerr.symbolic.cse.dag_size`) takes the program route of
#: :class:`ToolPoseDerivatives`: the built-in robots have 104 to 362 (the Franka Panda), random DH
#: chains 628 at 12 joints and 963 at 18, where SymEngine's route (``diff`` of the whole expressions,
#: then ``cse`` and LLVM) took 49 to 69 s for 80 poses (hash collisions, :mod:`kinerr.symbolic.cse`).
PROGRAM_FRAME_NODES = 450
#: Names of the instrument-frame correction ``b`` and of the target ``t``.
FRAME_UNKNOWNS = ("B_tx", "B_ty", "B_tz", "B_rx", "B_ry", "B_rz", "t_x", "t_y", "t_z")
#: With pose data: also the rotation vector ``c`` (deg) of the target frame's correction.
POSE_FRAME_UNKNOWNS = (*FRAME_UNKNOWNS, "t_rx", "t_ry", "t_rz")
_FRAME_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg", "mm", "mm", "mm")
_POSE_FRAME_UNITS = (*_FRAME_UNITS, "deg", "deg", "deg")


def marker_unknowns(markers: int = 1) -> tuple[str, ...]:
    """Names of the instrument-frame correction and of the targets of ``markers`` markers:
    :data:`FRAME_UNKNOWNS` for one (``t_x, t_y, t_z``), else ``B_tx .. B_rz`` and
    ``t1_x, t1_y, t1_z, .., tK_x, tK_y, tK_z`` (docs/concepts.md#several-targets)."""
    if markers == 1:
        return FRAME_UNKNOWNS
    return FRAME_UNKNOWNS[:6] + tuple(f"t{k}_{axis}" for k in range(1, markers + 1) for axis in "xyz")


def marker_units(markers: int = 1) -> tuple[str, ...]:
    """The units of :func:`marker_unknowns` (mm and deg)."""
    return _FRAME_UNITS[:6] + ("mm",) * (3 * markers)


def marker_points(target, markers: int | None = None) -> np.ndarray:
    """The targets of position data as an array (K, 3), mm in ``{n+1}``: a 3-vector is one marker,
    an array (K, 3) K markers; None is ``markers`` (default 1) points at 0.

    Raises
    ------
    KinerrError
        Not 3 coordinates per marker, or not ``markers`` of them when ``markers`` is given.
    """
    if target is None:
        return np.zeros((1 if markers is None else int(markers), 3))
    points = np.asarray(target, dtype=float)
    points = points.reshape(1, 3) if points.shape == (3,) else points
    if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] < 1:
        raise KinerrError(f"target: expected 3 coordinates (mm) per marker, got shape {np.shape(target)}")
    if markers is not None and points.shape[0] != markers:
        raise KinerrError(f"target: {points.shape[0]} points for {markers} markers")
    return points


def _skew(w) -> np.ndarray:
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_exp(theta) -> np.ndarray:
    """``exp([theta]x)``, the rotation of the rotation vector ``theta`` (rad), Rodrigues' formula."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    K = _skew(theta)
    if angle < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + math.sin(angle) / angle * K + (1.0 - math.cos(angle)) / angle**2 * K @ K


def _right_jacobian(theta) -> np.ndarray:
    """``J_r(theta)`` with ``exp([theta + d]x) = exp([theta]x) exp([J_r d]x)`` to first order in ``d``."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    K = _skew(theta)
    if angle < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 6.0
    return np.eye(3) - (1.0 - math.cos(angle)) / angle**2 * K + (angle - math.sin(angle)) / angle**3 * K @ K


def vee(S: np.ndarray) -> np.ndarray:
    """The vector of the skew part of ``S`` (..., 3, 3), shape (..., 3)."""
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]], -1)


def rotation_exp_rows(theta) -> np.ndarray:
    """``exp([theta_k]x)`` of every row of ``theta`` (N, 3) (rad), shape (N, 3, 3)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    angle = np.linalg.norm(theta, axis=1)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    K = np.zeros((theta.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -theta[:, 2], theta[:, 1], -theta[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = theta[:, 2], -theta[:, 1], theta[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def rotation_log(R) -> np.ndarray:
    """The rotation vector (rad) ``theta`` with ``exp([theta]x) = R``, ``|theta| <= pi``.

    ``R`` of shape (3, 3) gives (3,), a stack (N, 3, 3) gives (N, 3). The angle is
    ``atan2(|v|, (tr R - 1) / 2)`` with ``v`` the vector of the skew part of ``R``
    (accurate near 0); near 180 deg the axis comes from the symmetric part.
    """
    R = np.asarray(R, dtype=float)
    single = R.ndim == 2
    R = R.reshape(-1, 3, 3)
    v = vee(R)
    s = np.linalg.norm(v, axis=1)
    c = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    angle = np.arctan2(s, c)
    small = s < 1e-12
    factor = np.where(small, 1.0 + angle**2 / 6.0, angle / np.where(small, 1.0, s))
    out = v * factor[:, None]
    near_pi = (c < 0.0) & (s < 1e-6)
    for k in np.flatnonzero(near_pi):
        # (R + R^T) / 2 - cos I = (1 - cos) a a^T: the axis from its largest column
        S = 0.5 * (R[k] + R[k].T) - c[k] * np.eye(3)
        j = int(np.argmax(np.diag(S)))
        axis = S[:, j] / np.linalg.norm(S[:, j])
        if axis @ v[k] < 0.0:
            axis = -axis
        out[k] = axis * angle[k]
    return out[0] if single else out


def right_jacobian_inverse_rows(theta) -> np.ndarray:
    """``J_r(theta_k)^-1`` of every row of ``theta`` (N, 3) (rad), shape (N, 3, 3):
    ``log(exp([theta]x) exp([d]x)) = theta + J_r^-1 d`` to first order in ``d``."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    angle = np.linalg.norm(theta, axis=1)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    coef = np.where(
        small, 1.0 / 12.0 + angle**2 / 720.0, 1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe))
    )
    K = np.zeros((theta.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -theta[:, 2], theta[:, 1], -theta[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = theta[:, 2], -theta[:, 1], theta[:, 0]
    return np.eye(3) + 0.5 * K + coef[:, None, None] * (K @ K)


def corrected_base_frame(base_frame, correction) -> np.ndarray:
    """``B = B0 · Trans(b_t) · exp([b_r]x)`` for ``correction = (b_t (mm), b_r (deg))``, shape (4, 4)."""
    B0 = np.asarray(base_frame, dtype=float)
    b = np.asarray(correction, dtype=float)
    step = np.eye(4)
    step[:3, :3] = rotation_exp(b[3:6] * DEG)
    step[:3, 3] = b[:3]
    return B0 @ step


def frame_matrix(rotation, translation) -> np.ndarray:
    """The 4x4 location ``[R, t; 0 0 0 1]`` (``rotation`` None: the identity)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def corrected_target_frame(target, correction) -> np.ndarray:
    """The target frame ``[R_t0 exp([c]x), t]`` (4, 4) in ``{n+1}`` from a ``target``
    (3-vector, mm, or 4x4 with the estimate ``R_t0``) and ``correction = c`` (deg)."""
    t, Rt0 = pose_target(target)
    return frame_matrix(Rt0 @ rotation_exp(np.asarray(correction, dtype=float).reshape(3) * DEG), t)


def unknown_names(model, pose: bool = False, markers: int = 1) -> tuple[str, ...]:
    """Names of all unknowns: the errors (model order), then :data:`FRAME_UNKNOWNS`
    (:data:`POSE_FRAME_UNKNOWNS` with ``pose``; :func:`marker_unknowns` with several markers)."""
    frame = POSE_FRAME_UNKNOWNS if pose else marker_unknowns(markers)
    return tuple(e.name for e in _errors(model)) + frame


def unknown_units(model, pose: bool = False, markers: int = 1) -> tuple[str, ...]:
    """Interface unit of each unknown of :func:`unknown_names` (deg or mm)."""
    return tuple(e.unit for e in _errors(model)) + (_POSE_FRAME_UNITS if pose else marker_units(markers))


def _errors(model):
    return model.errors if isinstance(model, MeasurementModel) else error_symbols(model)


def tool_pose_program(model: KinematicModel, wrt: str) -> Program:
    """The program (:class:`kinerr.numeric.program.Program`) of the outputs of
    :class:`ToolPoseDerivatives` (``p`` (3), ``R`` (9), then their derivatives by the variables of
    ``wrt``, row by row) in its arguments ``q, errors, parameters``: the tool pose's
    common-subexpression program differentiated (reverse for more variables than its 12 outputs,
    :meth:`kinerr.numeric.program.Program.differentiated`), nothing compiled."""
    s = model.symbols
    errors = error_symbols(model)
    args = list(s.q) + [e.symbol for e in errors] + list(s.params)
    n, m = len(s.q), len(errors)
    columns = range(n, n + m) if wrt == "errors" else range(n)
    frame = list(model.frame0["position"]) + list(model.frame0["rotation"])
    program, jacobian = Program.from_expressions(args, frame).differentiated(list(columns))
    return program.with_outputs(list(program.outputs) + [d for row in jacobian for d in row]).pruned()


class ToolPoseDerivatives:
    """The tool pose of the real model and its exact derivatives, compiled once.

    One SymEngine ``Lambdify`` (common subexpressions shared, LLVM backend
    where available) of the position ``p`` (3) and rotation ``R`` (9, row by
    row) of ``T(0,n+1)`` and of their exact derivatives with respect to the
    variables ``wrt``: every error (``"errors"``: ``dp/de_j``, ``dR/de_j``, the
    identification Jacobian) or every joint coordinate (``"joints"``:
    ``dp/dq_k``, ``dR/dq_k``, for compensation), as functions of ``q``, the
    errors and the nominal parameters (internal units, rad and mm). The
    derivatives are evaluated at the errors given, not at zero. The LLVM
    function is compiled once per robot, error model and ``wrt`` and kept in
    the disk cache (:func:`kinerr.numeric.llvm_cache.cached_lambdify`, keyed
    by the expressions): a later instance, in this process or another, loads
    it in milliseconds, with the same numbers bit for bit.

    Parameters
    ----------
    model : KinematicModel
    wrt : str
        ``"errors"`` or ``"joints"``.
    backend : str, optional
        ``"llvm"`` (default where available) or ``"lambda"``. By default, calls
        of :data:`kinerr.numeric.compiled.KERNEL_MIN_ROWS` poses or more take the
        compiled column kernel (:class:`kinerr.numeric.evaluate.Vectorized`).

    Attributes
    ----------
    route : str
        ``"symengine"`` (the above) or ``"program"``: with ``backend`` None, a tool pose of more
        than :data:`PROGRAM_FRAME_NODES` distinct subexpressions (a chain of about 10 joints or
        more; no built-in robot) is differentiated on its common-subexpression program
        (:mod:`kinerr.numeric.program`, :func:`tool_pose_program`): built in time linear in the
        program's size (times its 12 outputs), where SymEngine's ``diff`` of the whole expressions
        and its ``cse`` grow exponentially; evaluated by
        :func:`kinerr.numeric.program_kernel.program_function` (its C kernel, in the disk cache once
        the time spent on NumPy columns has paid for its compilation, else NumPy columns); the same
        numbers to about 1e-15 relative.
    """

    def __init__(self, model: KinematicModel, wrt: str, backend: str | None = None):
        s = model.symbols
        self.model = model
        self.errors = error_symbols(model)
        self.args = list(s.q) + [e.symbol for e in self.errors] + list(s.params)
        n, m = len(s.q), len(self.errors)
        columns = range(n, n + m) if wrt == "errors" else range(n)
        frame = list(model.frame0["position"]) + list(model.frame0["rotation"])
        variables = [self.args[k] for k in columns]
        dummies = [se.Symbol(f"kinerr_arg_{k}") for k in range(len(self.args))]

        made: list = []

        def outputs():
            if made:
                return made[0]
            # differentiated, then renamed as kinerr.numeric.lambdify does (no clash with the
            # cse names); renaming first gives equal expressions whose terms are summed in
            # another order, so other last bits
            p, R = frame[:3], frame[3:]
            derivatives = [se.diff(f, x) for f in p for x in variables] + [se.diff(f, x) for f in R for x in variables]
            made.append(substitute_together(frame + derivatives, dict(zip(self.args, dummies))))
            return made[0]

        vectorized = backend is None
        self.route = "symengine"
        if backend is None and dag_size(frame, cap=PROGRAM_FRAME_NODES + 1) > PROGRAM_FRAME_NODES:
            # a large model: derivatives of the tool pose's program, on NumPy columns
            # (kinerr.numeric.program; linear in the program's size times its 12 outputs)
            self.route = "program"
            self._function = program_function(tool_pose_program(model, wrt))
        else:
            if backend is None:
                backend = "llvm" if getattr(se, "have_llvm", False) else "lambda"
            # compiled once, then kept in the disk cache (kinerr.numeric.llvm_cache)
            key = expression_key(
                frame,
                "ToolPoseDerivatives 1: position (3), rotation (9) and their derivatives, row by row, "
                f"with respect to the arguments {columns.start}..{columns.stop - 1}, arguments renamed",
                "\0".join(map(str, self.args)),
            )
            # optimisation level 1: half the compile time of 3 and the same speed for these calls
            self._function = cached_lambdify(dummies, outputs, key, backend=backend, opt_level=JACOBIAN_OPT_LEVEL)
            if vectorized:  # calls of many poses: the compiled column kernel (its outputs made on first need)
                self._function = Vectorized(dummies, outputs, self._function)
        robot = model.robot
        self._joint_scale = np.where(np.array(robot.joint_is_revolute(), dtype=bool), DEG, 1.0)
        self._error_scale = np.array([e.to_internal for e in self.errors])
        self._variable_scale = self._error_scale if wrt == "errors" else self._joint_scale
        angles = robot.angle_parameters
        self._parameter_scale = np.array([DEG if p in angles else 1.0 for p in robot.parameter_names])
        self.parameters = np.array([v for _, v in robot.parameters], dtype=float)

    @property
    def n_errors(self) -> int:
        return len(self.errors)

    def error_vector(self, errors) -> np.ndarray:
        """Errors as an array of shape (m,), interface units, from an array or a
        mapping of error names (missing names are 0)."""
        m = self.n_errors
        if errors is None:
            return np.zeros(m)
        if isinstance(errors, dict):
            known = {e.name: j for j, e in enumerate(self.errors)}
            out = np.zeros(m)
            for name, value in errors.items():
                if name not in known:
                    raise KinerrError(f"unknown error {name!r} (known: {', '.join(known)})")
                out[known[name]] = float(value)
            return out
        out = np.asarray(errors, dtype=float).reshape(-1)
        if out.shape != (m,):
            raise KinerrError(f"expected {m} error values, got {out.size}")
        return out

    def evaluate(self, q, errors=None, parameters=None):
        """``p`` (N, 3) mm, ``R`` (N, 3, 3) and the derivatives ``dp`` (N, 3, k),
        ``dR`` (N, 3, 3, k), per interface unit of the ``k`` variables (deg or mm),
        at joint coordinates ``q`` (N, n) or (n,), deg or mm, the errors (interface
        units, default 0) and the nominal parameters (default the robot's)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n, m = self.model.robot.n, self.n_errors
        if q.shape[1] != n:
            raise KinerrError(f"expected {n} joint values per row, got {q.shape[1]}")
        e = self.error_vector(errors)
        params = self.parameters if parameters is None else np.asarray(parameters, dtype=float)
        rows = np.hstack(
            [
                q * self._joint_scale,
                np.broadcast_to(e * self._error_scale, (q.shape[0], m)),
                np.broadcast_to(params * self._parameter_scale, (q.shape[0], params.size)),
            ]
        )
        flat = np.atleast_2d(np.asarray(self._function(rows)))
        k = self._variable_scale.size
        p = flat[:, 0:3]
        R = flat[:, 3:12].reshape(-1, 3, 3)
        dp = flat[:, 12 : 12 + 3 * k].reshape(-1, 3, k) * self._variable_scale
        dR = flat[:, 12 + 3 * k : 12 + 12 * k].reshape(-1, 3, 3, k) * self._variable_scale
        return p, R, dp, dR


class MeasurementModel(ToolPoseDerivatives):
    """The robot part of the measurement model, compiled once: the tool pose and
    its exact derivatives with respect to every error (:class:`ToolPoseDerivatives`
    with ``wrt="errors"``), and the names and units of the unknowns.

    Parameters
    ----------
    model : KinematicModel
    backend : str, optional
        ``"llvm"`` (default where available) or ``"lambda"``.
    """

    def __init__(self, model: KinematicModel, backend: str | None = None):
        super().__init__(model, "errors", backend)
        self.names = unknown_names(self)
        self.units = unknown_units(self)
        self.pose_names = unknown_names(self, pose=True)
        self.pose_units = unknown_units(self, pose=True)

    def robot_terms(self, q_poses, errors=None, parameters=None):
        """``p``, ``R`` of ``T(0,n+1)`` and their error derivatives at every pose.

        Parameters
        ----------
        q_poses : array, shape (N, n)
            Joint coordinates, deg (revolute) or mm (prismatic).
        errors : array (m,) or dict, optional
            The errors, interface units (deg, mm); default 0.
        parameters : array (p,), optional
            Nominal parameters in the robot's order; default the robot's.

        Returns
        -------
        p : array (N, 3), mm, in ``{0}``
        R : array (N, 3, 3)
        dp : array (N, 3, m), mm per error unit (deg or mm)
        dR : array (N, 3, 3, m), per error unit
        """
        return self.evaluate(q_poses, errors, parameters)


def measurement_model(model) -> MeasurementModel:
    """``model`` compiled for calibration (a :class:`MeasurementModel` is returned as is).

    Parameters
    ----------
    model : KinematicModel or MeasurementModel

    Returns
    -------
    MeasurementModel

    Raises
    ------
    KinerrError
        Never for a derived model.
    """
    return model if isinstance(model, MeasurementModel) else MeasurementModel(model)


def base_and_target(base_frame, target):
    """``B`` (4, 4) and ``t`` (3,) of position data: ``B`` default the identity, ``t`` default 0 (mm)."""
    B = np.eye(4) if base_frame is None else np.asarray(base_frame, dtype=float)
    t = np.zeros(3) if target is None else np.asarray(target, dtype=float).reshape(3)
    if B.shape != (4, 4):
        raise KinerrError(f"base_frame: expected a 4x4 matrix, got shape {B.shape}")
    return B, t


def pose_target(target):
    """``t`` (3,) and ``R_t0`` (3, 3) from a target given as None, a 3-vector or a 4x4 frame."""
    if target is None:
        return np.zeros(3), np.eye(3)
    T = np.asarray(target, dtype=float)
    if T.shape == (4, 4):
        return T[:3, 3].copy(), T[:3, :3].copy()
    if T.size != 3:
        raise KinerrError(f"target: expected 3 coordinates or a 4x4 frame, got shape {T.shape}")
    return T.reshape(3), np.eye(3)


def predict(model, q_poses, errors=None, base_frame=None, target=None, parameters=None, pose: bool = False):
    """``p_meas = B · T(0,n+1)(q + dq, l + dl) · t`` at every pose, shape (N, 3), mm.

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    q_poses : array (N, n)
        Joint coordinates, deg (revolute) or mm (prismatic).
    errors : array (m,) or dict, optional
        The errors, deg and mm; default 0.
    base_frame : array (4, 4), optional
        ``B``, frame ``{0}`` in the instrument frame (mm); default identity.
    target : array (3,), (K, 3) or (4, 4), optional
        ``t`` in ``{n+1}`` (mm, default 0); K >= 2 points ``t_1 .. t_K`` (several markers,
        position data: :func:`predict_markers`); with ``pose`` a 4x4 frame ``[R_t, t]``
        in ``{n+1}`` (a 3-vector means ``R_t = I``).
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    pose : bool
        Predict the whole location of the target frame.

    Returns
    -------
    array (N, 3), (N, K, 3) or (N, 4, 4)
        ``p_meas``, mm, instrument frame (every marker's with K >= 2 targets); with ``pose``
        the location ``[R_B R(0,n+1) R_t, p_meas]`` of the target frame in the instrument frame.

    Raises
    ------
    KinerrError
        ``base_frame`` not 4x4, a bad target, unknown error names, joint values of
        the wrong shape.
    """
    mm = measurement_model(model)
    if not pose and np.ndim(target) == 2 and np.shape(target)[0] > 1:
        return predict_markers(mm, q_poses, errors, base_frame, target, parameters)
    if pose:
        t, Rt = pose_target(target)
        B, _ = base_and_target(base_frame, None)
    else:
        B, t = base_and_target(base_frame, target)
    p, R, _, _ = mm.robot_terms(q_poses, errors, parameters)
    y = p + R @ t
    position = y @ B[:3, :3].T + B[:3, 3]
    if not pose:
        return position
    out = np.zeros((p.shape[0], 4, 4))
    out[:, :3, :3] = B[:3, :3] @ R @ Rt
    out[:, :3, 3] = position
    out[:, 3, 3] = 1.0
    return out


def predict_markers(model, q_poses, errors=None, base_frame=None, targets=None, parameters=None) -> np.ndarray:
    """``p_meas,k = B · T(0,n+1)(q + dq, l + dl) · t_k`` of every marker ``k`` at every pose, shape
    (N, K, 3), mm, instrument frame (docs/concepts.md#several-targets).

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    q_poses : array (N, n)
        Joint coordinates, deg (revolute) or mm (prismatic).
    errors : array (m,) or dict, optional
        The errors, deg and mm; default 0.
    base_frame : array (4, 4), optional
        ``B``, frame ``{0}`` in the instrument frame (mm); default identity.
    targets : array (K, 3) or (3,)
        The markers ``t_1 .. t_K`` in ``{n+1}``, mm.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.

    Returns
    -------
    array (N, K, 3)

    Raises
    ------
    KinerrError
        As :func:`predict`.
    """
    mm = measurement_model(model)
    points = marker_points(targets)
    B, _ = base_and_target(base_frame, None)
    p, R, _, _ = mm.robot_terms(q_poses, errors, parameters)
    out = np.empty((p.shape[0], points.shape[0], 3))
    for k, t in enumerate(points):  # marker by marker: the arithmetic of one target, bit for bit
        out[:, k] = (p + R @ t) @ B[:3, :3].T + B[:3, 3]
    return out


def markers_jacobian(terms, B0, b, targets, visible=None) -> np.ndarray:
    """The identification Jacobian of several markers, (3 S, m + 6 + 3K), from the robot terms
    ``(p, R, dp, dR)`` of :meth:`MeasurementModel.robot_terms`, ``B0`` (4, 4), ``b`` (6,: mm, deg),
    the markers ``targets`` (K, 3; mm, in ``{n+1}``) and ``visible`` (N, K) bool (None: all seen;
    S the number of markers seen).

    Rows: pose after pose, within a pose marker after marker, only the markers seen, three rows
    ``x, y, z`` (mm) each. Columns: the errors, ``b``, then ``t_1 .. t_K``
    (:func:`marker_unknowns`). Marker ``k``'s rows are those of :func:`position_jacobian` with the
    target ``t_k``: its ``t`` columns ``R_B R`` go to ``t_k``'s, the others' are 0
    (docs/concepts.md#several-targets).
    """
    points = marker_points(targets)
    K = points.shape[0]
    N, m = terms[2].shape[0], terms[2].shape[2]
    J = np.zeros((N, K, 3, m + 6 + 3 * K))
    for k, t in enumerate(points):
        one = position_jacobian(terms, B0, b, t).reshape(N, 3, m + 9)
        J[:, k, :, : m + 6] = one[:, :, : m + 6]
        J[:, k, :, m + 6 + 3 * k : m + 9 + 3 * k] = one[:, :, m + 6 :]
    if visible is not None:
        J = J[np.asarray(visible, dtype=bool).reshape(N, K)]
    return J.reshape(-1, m + 6 + 3 * K)


def measurement_jacobian(
    model,
    q_poses,
    errors=None,
    base_frame=None,
    target=None,
    correction=None,
    parameters=None,
    pose: bool = False,
    visible=None,
) -> np.ndarray:
    """The identification Jacobian ``d p_meas / d x``, shape (3N, m + 9).

    ``x`` = (errors (deg, mm), ``b`` (mm, deg), ``t`` (mm)), columns in the order of
    :func:`unknown_names`; rows ``x, y, z`` of pose 1, then pose 2, ... (mm).
    The measurement is ``p_meas = B0 Trans(b_t) exp([b_r]x) T(0,n+1) t``, with
    ``B0 = base_frame`` and ``b = correction`` (default 0: the Jacobian at ``B = B0``).
    With ``y = T(0,n+1) t`` (in ``{0}``), ``R_B = R0 exp([b_r]x)``:

    .. math::

        \\frac{\\partial p}{\\partial e_j} = R_B\\Big(\\frac{\\partial R}{\\partial e_j} t
            + \\frac{\\partial p}{\\partial e_j}\\Big),\\quad
        \\frac{\\partial p}{\\partial b_t} = R_0,\\quad
        \\frac{\\partial p}{\\partial b_r} = -R_B [y]_\\times J_r(b_r),\\quad
        \\frac{\\partial p}{\\partial t} = R_B R

    (``b_r`` and angle errors per deg, i.e. the radian derivatives times pi/180).

    With ``pose``: shape (6N, m + 12), columns of :func:`unknown_names` with
    ``pose=True`` (``t_rx, t_ry, t_rz`` = ``c`` last), six rows per pose: the
    three position rows above (mm; ``c`` does not move the point) and three
    orientation rows (deg), the rotation vector ``w`` of the orientation change
    in the target frame, ``dR_meas = R_meas [w]x``, i.e. the derivative of
    ``log(R_meas(x0)^T R_meas(x))`` at ``x0``. ``target`` may be a 4x4 frame
    (its rotation is ``R_t0``), ``correction`` is ``b`` (6) or ``(b, c)`` (9);
    with ``R_t = R_t0 exp([c]x)``, ``R = R(0,n+1)``:

    .. math::

        w_{e_j} = R_t^T \\,\\mathrm{vee}\\Big(R^T \\frac{\\partial R}{\\partial e_j}\\Big),\\quad
        w_{b_t} = 0,\\quad w_{b_r} = (R R_t)^T J_r(b_r),\\quad w_t = 0,\\quad w_c = J_r(c)

    (deg per deg or per mm).

    Several markers (position data, ``target`` (K, 3) with K >= 2; ``visible`` (N, K) the markers
    seen, default all): :func:`markers_jacobian`, shape (3 S, m + 6 + 3K).
    """
    mm = measurement_model(model)
    terms = mm.robot_terms(q_poses, errors, parameters)
    if not pose and np.ndim(target) == 2 and np.shape(target)[0] > 1:
        B0, _ = base_and_target(base_frame, None)
        b = np.zeros(6) if correction is None else np.asarray(correction, dtype=float)
        return markers_jacobian(terms, B0, b, target, visible)
    if not pose:
        B0, t = base_and_target(base_frame, target)
        b = np.zeros(6) if correction is None else np.asarray(correction, dtype=float)
        return position_jacobian(terms, B0, b, t)
    B0, _ = base_and_target(base_frame, None)
    t, Rt0 = pose_target(target)
    corr = np.zeros(9)
    if correction is not None:
        given = np.asarray(correction, dtype=float).reshape(-1)
        if given.size not in (6, 9):
            raise KinerrError(f"correction: expected 6 or 9 values, got {given.size}")
        corr[: given.size] = given
    return pose_jacobian(terms, B0, corr[:6], t, Rt0, corr[6:])


def position_jacobian(terms, B0, b, t) -> np.ndarray:
    """The position rows (3N, m + 9) of :func:`measurement_jacobian` from the robot terms
    ``(p, R, dp, dR)`` of :meth:`MeasurementModel.robot_terms`, ``B0`` (4, 4), ``b`` (6,: mm, deg)
    and ``t`` (3,, mm, in ``{n+1}``)."""
    p, R, dp, dR = terms
    N, m = dp.shape[0], dp.shape[2]
    R0 = B0[:3, :3]
    E = rotation_exp(b[3:6] * DEG)
    RB = R0 @ E
    y = p + R @ t
    de = np.einsum("ab,nbj->naj", RB, dp + np.einsum("nbcj,c->nbj", dR, t))
    J = np.empty((N, 3, m + 9))
    J[:, :, :m] = de
    J[:, :, m : m + 3] = R0
    Jr = _right_jacobian(b[3:6] * DEG)
    for k in range(3):
        J[:, :, m + 3 + k] = np.cross(Jr[:, k], y) @ RB.T * DEG
    J[:, :, m + 6 : m + 9] = np.einsum("ab,nbc->nac", RB, R)
    return J.reshape(3 * N, m + 9)


def pose_jacobian(terms, B0, b, t, Rt0, c) -> np.ndarray:
    """The position and orientation rows (N, 6, m + 12) of :func:`measurement_jacobian` with
    ``pose=True``, flattened to (6N, m + 12), from the robot terms, ``B0``, ``b``, ``t``, ``R_t0`` (3, 3)
    and ``c`` (3,, deg)."""
    _, R, dp, dR = terms
    N, m = dp.shape[0], dp.shape[2]
    J = np.zeros((N, 6, m + 12))
    J[:, :3, : m + 9] = position_jacobian(terms, B0, b, t).reshape(N, 3, m + 9)
    Rt = Rt0 @ rotation_exp(c * DEG)
    # vee(R^T dR/de_j): the body angular change of {n+1}, rad per unit
    w = vee(np.einsum("nba,nbcj->njac", R, dR))  # (N, m, 3)
    J[:, 3:, :m] = np.einsum("ba,njb->naj", Rt, w) / DEG
    RRt = R @ Rt
    J[:, 3:, m + 3 : m + 6] = np.transpose(RRt, (0, 2, 1)) @ _right_jacobian(b[3:6] * DEG)
    J[:, 3:, m + 9 : m + 12] = _right_jacobian(c * DEG)
    return J.reshape(6 * N, m + 12)


def _pose_residual_rotation(R_pred, R_meas) -> np.ndarray:
    """``log(R_pred^T R_meas)`` per pose, (N, 3), rad: measured relative to predicted, target frame."""
    return rotation_log(np.transpose(R_pred, (0, 2, 1)) @ R_meas)


def pose_data(measured, count: int | None = None):
    """Positions (N, 3) and rotations (N, 3, 3) of pose measurements given as an
    array (N, 4, 4) of locations or as a pair ``(positions, rotations)``."""
    if isinstance(measured, (tuple, list)) and len(measured) == 2:
        positions = np.asarray(measured[0], dtype=float).reshape(-1, 3)
        rotations = np.asarray(measured[1], dtype=float).reshape(-1, 3, 3)
    else:
        T = np.asarray(measured, dtype=float)
        if T.ndim == 2:
            T = T[None]
        if T.shape[1:] != (4, 4):
            raise KinerrError(
                f"pose measurements: expected (N, 4, 4) locations or (positions, rotations), got {T.shape}"
            )
        positions, rotations = T[:, :3, 3], T[:, :3, :3]
    if positions.shape[0] != rotations.shape[0] or (count is not None and positions.shape[0] != count):
        raise KinerrError(
            f"pose measurements: {positions.shape[0]} positions and {rotations.shape[0]} rotations"
            + (f" for {count} poses" if count is not None else "")
        )
    return positions, rotations


__all__ = [
    "FRAME_UNKNOWNS",
    "POSE_FRAME_UNKNOWNS",
    "MeasurementModel",
    "corrected_base_frame",
    "corrected_target_frame",
    "marker_points",
    "marker_units",
    "marker_unknowns",
    "markers_jacobian",
    "measurement_jacobian",
    "measurement_model",
    "pose_data",
    "predict",
    "predict_markers",
    "rotation_exp",
    "rotation_exp_rows",
    "rotation_log",
    "unknown_names",
    "unknown_units",
]
