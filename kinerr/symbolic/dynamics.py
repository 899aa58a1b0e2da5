"""The inverse dynamic model: Newton-Euler joint torques with the geometric
errors built in (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

The forward half is the kinematic recursion of :mod:`kinerr.symbolic.kinematics`,
run by :func:`kinerr.symbolic.derive_model` with gravity (``vd_0 = [0, 0, g]``:
the base accelerating upward at ``g``, which is gravity along ``-z`` of
``{0}``): this module reads its ``w_i``, ``wd_i``, ``vd_i`` and location
matrices and adds, per link ``i`` (all in ``{i}``):

.. math::

    a_{ci} = \\dot v_i + \\dot\\omega_i \\times c_i + \\omega_i \\times (\\omega_i \\times c_i)

    F_i = m_i\\, a_{ci}, \\qquad N_i = I_i\\, \\dot\\omega_i + \\omega_i \\times (I_i\\, \\omega_i)

then, from the tool ``{n+1}`` to the base, with ``R = R(i,i+1)`` and ``r = r(i,i+1)``:

.. math::

    f_i = F_i + R\\, f_{i+1}, \\qquad
    n_i = N_i + R\\, n_{i+1} + c_i \\times F_i + r \\times (R\\, f_{i+1})

    \\tau_i = n_i \\cdot k_i\\ [R] \\quad\\text{or}\\quad f_i \\cdot k_i\\ [T],
    \\qquad + I_{a,i}\\, \\ddot q_i + f_{v,i}\\, \\dot q_i + f_{c,i}\\, \\mathrm{sign}(\\dot q_i)

``f_{n+1}, n_{n+1}`` are the payload's ``F, N + c x F`` (in ``{n+1}``) plus the
wrench the tool exerts on its surroundings (zero by default).

Units. The dynamics is in SI: m, kg, s; forces N, moments and torques N m (N
for a prismatic joint). The kinematic model is in mm, so its linear
quantities are turned into metres exactly where they enter, in
:func:`si_state` (``vd_i``) and :func:`si_length` (``r(i,i+1)``, ``c_i``):
a factor ``1/1000`` (the symbol ``g`` stays in mm/s^2, as in the kinematic
model). Angular quantities are in rad/s, rad/s^2. Prismatic joint rates
``qd``, ``qdd`` are in mm/s, mm/s^2 in the symbols, and are turned into m/s,
m/s^2 in :func:`drive_torque`.

The real model uses the real location matrices; the mass properties are fixed
in each link's frame ``{i}`` (at the nominal parameters), so they move with
their link. The nominal model is the real one with every error at zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import symengine as se

from kinerr.errors import KinerrError
from kinerr.robot import Drive, Inertial, JointType, Robot
from kinerr.robot.inertial import missing_data_message

from .geometry import rotation_part, skew_matrix, translation_part
from .kinematics import LinkState
from .model import KinematicModel, derive_model
from .symbols import ModelSymbols

#: Metres per millimetre (exact); kinerr's lengths (mm) enter the dynamics (SI) times this.
M_PER_MM = se.Rational(1, 1000)


def si_length(r) -> se.Matrix:
    """A length vector in mm as metres: ``r_m = r_mm / 1000`` (3x1)."""
    return se.Matrix(3, 1, [M_PER_MM * c for c in r])


def si_state(state: LinkState) -> LinkState:
    """``w, wd`` (rad/s, rad/s^2) unchanged; ``v, vd`` from mm/s, mm/s^2 to m/s, m/s^2."""
    return LinkState(w=state.w, v=si_length(state.v), wd=state.wd, vd=si_length(state.vd))


def com_acceleration(state: LinkState, c: se.Matrix) -> se.Matrix:
    """Acceleration of the centre of mass, in ``{i}``, m/s^2:

    .. math:: a_{ci} = \\dot v_i + \\dot\\omega_i \\times c_i + \\omega_i \\times (\\omega_i \\times c_i)

    ``state`` in SI (:func:`si_state`), ``c`` the centre of mass in ``{i}``, m.
    """
    return state.vd + skew_matrix(state.wd) * c + skew_matrix(state.w) * (skew_matrix(state.w) * c)


def newton_force(mass, a_c: se.Matrix) -> se.Matrix:
    """Newton: ``F_i = m_i a_ci`` (N, in ``{i}``; kg times m/s^2)."""
    return a_c * mass


def euler_moment(inertia: se.Matrix, w: se.Matrix, wd: se.Matrix) -> se.Matrix:
    """Euler, about the centre of mass, in ``{i}`` (N m):

    .. math:: N_i = I_i\\, \\dot\\omega_i + \\omega_i \\times (I_i\\, \\omega_i)

    ``inertia`` (``I_i``) about the centre of mass in the axes of ``{i}``
    (kg m^2), ``w`` rad/s, ``wd`` rad/s^2.
    """
    return inertia * wd + skew_matrix(w) * (inertia * w)


@dataclass(frozen=True)
class BodyWrench:
    """``F`` (N) and ``N`` (N m, about the centre of mass ``c``, m) of one body, in its frame."""

    F: se.Matrix
    N: se.Matrix
    c: se.Matrix


def body_wrench(body: Inertial | None, state: LinkState) -> BodyWrench:
    """The Newton and Euler equations of one body whose frame has ``state`` (SI);
    zero for a massless body (None)."""
    if body is None:
        zero = se.zeros(3, 1)
        return BodyWrench(F=zero, N=zero, c=zero)
    c = si_length(body.com)
    return BodyWrench(
        F=newton_force(body.mass, com_acceleration(state, c)), N=euler_moment(body.matrix(), state.w, state.wd), c=c
    )


def backward_step(
    wrench: BodyWrench, R_next: se.Matrix, r_next: se.Matrix, f_next: se.Matrix, n_next: se.Matrix
) -> tuple[se.Matrix, se.Matrix]:
    """Force and moment on link ``i`` from link ``i-1`` (in ``{i}``, N and N m,
    the moment about the origin of ``{i}``):

    .. math::

        f_i = F_i + R\\, f_{i+1}, \\qquad
        n_i = N_i + R\\, n_{i+1} + c_i \\times F_i + r \\times (R\\, f_{i+1})

    ``R = R(i,i+1)``, ``r = r(i,i+1)`` (m); ``f_next, n_next`` in ``{i+1}``.
    """
    R_f = R_next * f_next
    f = wrench.F + R_f
    n = wrench.N + R_next * n_next + skew_matrix(wrench.c) * wrench.F + skew_matrix(r_next) * R_f
    return f, n


def joint_torque(joint_type: JointType, axis: Sequence, f: se.Matrix, n: se.Matrix):
    """``tau_i = n_i . k_i`` (revolute, N m) or ``f_i . k_i`` (prismatic, N); ``k_i`` in ``{i}``."""
    vector = n if joint_type is JointType.REVOLUTE else f
    return sum((vector[k] * axis[k] for k in range(3)), se.Integer(0))


def drive_torque(drive: Drive, joint_type: JointType, qd, qdd, coulomb: bool = True):
    """What the drive adds: ``Ia qdd + fv qd + fc sign(qd)`` (N m or N).

    Revolute: ``qd, qdd`` in rad/s, rad/s^2. Prismatic: in mm/s, mm/s^2 in the
    symbols, turned into m/s, m/s^2 here (times 1/1000). Without ``coulomb``
    the ``fc`` term is left out (the numeric evaluator adds it, see
    :mod:`kinerr.numeric.dynamics`).
    """
    scale = se.Integer(1) if joint_type is JointType.REVOLUTE else M_PER_MM
    tau = drive.Ia * qdd * scale + drive.fv * qd * scale
    if coulomb:
        tau = tau + drive.fc * se.sign(qd)
    return tau


@dataclass(frozen=True, repr=False)
class DynamicModel:
    """Symbolic inverse dynamic model of one robot, nominal and real (SymEngine).

    A frozen dataclass made by :func:`derive_dynamics`: its constructor takes
    the attributes below, in this order. Its ``robot``, ``symbols`` and
    ``gravity`` (always True) are the kinematic model's. Inside, lengths are in
    m (SI), the symbol ``g`` in mm/s^2 as in the kinematic model.

    Attributes
    ----------
    kinematic : KinematicModel
        The model with gravity whose recursion this one continues.
    wrenches : tuple of BodyWrench
        ``F_i, N_i, c_i`` of links 1..n (in ``{i}``), then the payload's (in ``{n+1}``).
    forces, moments : tuple of 3x1 matrices
        ``f_i``, ``n_i`` in ``{i}``, i = 1..n+1 (N, N m; ``[n]`` is the tool's).
    tau_rigid : tuple
        The Newton-Euler torques ``n_i . k_i`` or ``f_i . k_i`` (N m or N).
    tau : tuple
        ``tau_rigid`` plus :func:`drive_torque`: the joint torques.
    """

    kinematic: KinematicModel
    wrenches: tuple
    forces: tuple
    moments: tuple
    tau_rigid: tuple
    tau: tuple

    def __repr__(self) -> str:  # the expressions can be gigabytes written out
        return f"DynamicModel(robot={self.robot.name!r}, n={self.robot.n})"

    @property
    def robot(self) -> Robot:
        return self.kinematic.robot

    @property
    def symbols(self) -> ModelSymbols:
        return self.kinematic.symbols

    @property
    def gravity(self) -> bool:
        return True

    def drive_coefficients(self) -> list:
        """``Ia_1..Ia_n, fv_1..fv_n, fc_1..fc_n`` as given (kg m^2 or kg, ...)."""
        drives = [joint.drive for joint in self.robot.joints]
        return [d.Ia for d in drives] + [d.fv for d in drives] + [d.fc for d in drives]

    def flat_outputs(self) -> list:
        """What :class:`kinerr.numeric.Evaluator` compiles: ``tau_rigid`` (n),
        then :meth:`drive_coefficients` (3n), the drive terms being put together
        numerically (:mod:`kinerr.numeric.dynamics`)."""
        return list(self.tau_rigid) + self.drive_coefficients()


def derive_dynamics(
    robot: Robot,
    kinematic: KinematicModel | None = None,
    tool_force: Sequence = (0, 0, 0),
    tool_moment: Sequence = (0, 0, 0),
) -> DynamicModel:
    """Derive the joint torques of ``robot`` (nominal and real, errors as symbols).

    Parameters
    ----------
    robot : Robot
        With mass properties (:attr:`kinerr.robot.Robot.has_inertial_data`).
    kinematic : KinematicModel, optional
        Its model derived with gravity (derived here when not given).
    tool_force, tool_moment : 3-sequences
        The wrench the tool exerts on its surroundings, in ``{n+1}``, N and N m
        (the moment about the origin of ``{n+1}``); zero by default.

    Returns
    -------
    DynamicModel
        ``tau`` of every joint (N m for a revolute joint, N for a prismatic
        one) as an expression of ``q, qd, qdd``, the parameters, the errors and
        ``g``, by the Newton-Euler recursion
        (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Raises
    ------
    kinerr.errors.KinerrError
        The robot has no inertial data, or ``kinematic`` was derived without gravity.

    Examples
    --------
    >>> from kinerr.robot import load_robot
    >>> model = derive_dynamics(load_robot("puma-560"))
    >>> len(model.tau), len(model.forces)
    (6, 7)
    """
    if robot.links_without_inertial_data:
        raise KinerrError(missing_data_message(robot, robot.source))
    if not robot.has_inertial_data:
        raise KinerrError(f"{robot.source}: the robot has no inertial data (no link has a mass)")
    kinematic = kinematic or derive_model(robot, gravity=True)
    if not kinematic.gravity:
        raise KinerrError("the dynamic model continues a kinematic model derived with gravity")
    n = robot.n
    states = [si_state(s) for s in kinematic.states]
    wrenches = [body_wrench(joint.inertial, states[i]) for i, joint in enumerate(robot.joints, start=1)]
    wrenches.append(body_wrench(robot.payload, states[n + 1]))
    tool = wrenches[n]
    f = tool.F + se.Matrix(3, 1, list(tool_force))
    m = tool.N + skew_matrix(tool.c) * tool.F + se.Matrix(3, 1, list(tool_moment))
    forces, moments = [f], [m]
    for i in range(n, 0, -1):
        T_next = kinematic.T_parent[i]  # T(i,i+1)
        f, m = backward_step(wrenches[i - 1], rotation_part(T_next), si_length(translation_part(T_next)), f, m)
        forces.insert(0, f)
        moments.insert(0, m)
    s = kinematic.symbols
    tau_rigid, tau = [], []
    for i, joint in enumerate(robot.joints):
        rigid = joint_torque(joint.type, joint.axis, forces[i], moments[i])
        tau_rigid.append(rigid)
        tau.append(rigid + drive_torque(joint.drive, joint.type, s.qd[i], s.qdd[i]))
    return DynamicModel(
        kinematic=kinematic,
        wrenches=tuple(wrenches),
        forces=tuple(forces),
        moments=tuple(moments),
        tau_rigid=tuple(tau_rigid),
        tau=tuple(tau),
    )


def mass_matrix(model: DynamicModel) -> se.Matrix:
    """``M(q)``, n x n, in SI: ``tau = M(q) qdd + ...`` with ``qdd`` in rad/s^2
    and m/s^2 (kg m^2, kg m, kg entries).

    ``M_jk = d tau_j / d qdd_k`` (Newton-Euler is affine in ``qdd``; a
    prismatic column times 1000, its symbol being in mm/s^2), plus the rotor
    inertias ``Ia`` on the diagonal. Depends on ``q`` and the errors only."""
    qdd = model.symbols.qdd
    n = len(qdd)
    column_scale = [se.Integer(1) if j.type is JointType.REVOLUTE else 1 / M_PER_MM for j in model.robot.joints]
    M = se.zeros(n, n)
    for j in range(n):
        for k in range(n):
            M[j, k] = se.diff(model.tau_rigid[j], qdd[k]) * column_scale[k]
    for j, joint in enumerate(model.robot.joints):
        M[j, j] = M[j, j] + joint.drive.Ia
    return M


def gravity_vector(model: DynamicModel) -> se.Matrix:
    """``g(q)``, n x 1: the torques at rest (``qd = qdd = 0``: gravity, and the
    tool wrench the model was derived with), N m or N."""
    s = model.symbols
    rest = dict.fromkeys(s.qd + s.qdd, 0)
    return se.Matrix(len(model.tau_rigid), 1, [t.subs(rest) for t in model.tau_rigid])
