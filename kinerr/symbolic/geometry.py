"""The direct geometric model: location matrices and the forward chain.

Frames: ``{0}`` base, ``{i}`` link ``i`` (origin on joint axis ``i``),
``{n+1}`` tool. Names in code: ``T_parent[i-1]`` is ``T(i-1,i)``, the location
of ``{i}`` in ``{i-1}``; ``T_base[i-1]`` is ``T(0,i)``. Lengths in mm, angles in
radians.

A location (homogeneous transformation) matrix is

.. math::

    T(i-1,i) = \\begin{bmatrix} R(i-1,i) & r(i-1,i) \\\\ 0\\;0\\;0 & 1 \\end{bmatrix}

built as a shift by the fixed origin vector, then the fixed rotation, then the
joint motion: rotation by ``q_i + dq_i`` about ``k_i``, or translation by
``q_i + dq_i`` along ``k_i``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import symengine as se

from kinerr.robot import FixedTransform, Joint, JointType, Step, StepKind, to_symengine


def matrix_from_axis_angle(axis: Sequence, angle) -> se.Matrix:
    """Rotation by ``angle`` (rad) about the unit vector ``axis`` (Rodrigues).

    .. math:: R = \\cos\\theta\\, I + \\sin\\theta\\, [k]_\\times + (1 - \\cos\\theta)\\, k k^T

    >>> import symengine as se
    >>> matrix_from_axis_angle((1, 0, 0), se.Symbol("t"))
    [1, 0, 0]
    [0, cos(t), -sin(t)]
    [0, sin(t), cos(t)]
    <BLANKLINE>
    """
    k = se.Matrix(3, 1, [to_symengine(c) for c in axis])
    c, s = se.cos(angle), se.sin(angle)
    return c * se.eye(3) + s * skew_matrix(k) + (1 - c) * (k * k.T)


def skew_matrix(w) -> se.Matrix:
    """Skew-symmetric matrix of the 3-vector ``w``: ``skew(w) r = w x r``.

    .. math:: [w]_\\times = \\begin{bmatrix} 0 & -w_z & w_y \\\\ w_z & 0 & -w_x \\\\ -w_y & w_x & 0 \\end{bmatrix}

    >>> skew_matrix([1, 2, 3])
    [0, -3, 2]
    [3, 0, -1]
    [-2, 1, 0]
    <BLANKLINE>
    """
    wx, wy, wz = (to_symengine(w[k]) for k in range(3))
    return se.Matrix([[0, -wz, wy], [wz, 0, -wx], [-wy, wx, 0]])


_X, _Y, _Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


def matrix_from_rpy(rpy: Sequence) -> se.Matrix:
    """Fixed rotation from roll, pitch, yaw (rad), URDF convention:
    ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    roll, pitch, yaw = rpy
    R = se.eye(3)
    for axis, angle in ((_Z, yaw), (_Y, pitch), (_X, roll)):
        if angle != 0:
            R = R * matrix_from_axis_angle(axis, angle)
    return R


def location_matrix(R: se.Matrix, r: se.Matrix) -> se.Matrix:
    """The 4x4 homogeneous matrix ``[[R, r], [0 0 0 1]]``."""
    T = se.eye(4)
    for a in range(3):
        for b in range(3):
            T[a, b] = R[a, b]
        T[a, 3] = r[a]
    return T


def rotation_part(T: se.Matrix) -> se.Matrix:
    """``R`` of ``T = [[R, r], [0, 1]]``."""
    return se.Matrix(3, 3, [T[a, b] for a in range(3) for b in range(3)])


def translation_part(T: se.Matrix) -> se.Matrix:
    """``r`` of ``T = [[R, r], [0, 1]]``, as a 3x1 matrix."""
    return se.Matrix(3, 1, [T[a, 3] for a in range(3)])


def real_parameters(params: Sequence, dparams: Sequence) -> dict:
    """Substitution ``{l_j: l_j + dl_j}`` that turns nominal lengths into real ones."""
    return {p: p + dp for p, dp in zip(params, dparams)}


def step_location(step: Step, real: Mapping, errors: Mapping | None = None) -> se.Matrix | None:
    """``Trans(k, v)`` or ``Rot(k, v)`` of one elementary step at ``v = value + error``
    (mm or rad; the error only where ``errors`` has the step's error name);
    None for the identity (``v = 0``)."""
    value = to_symengine(step.value).subs(real)
    if errors and step.error in errors:
        value = value + errors[step.error]
    if value == 0:
        return None
    if step.kind is StepKind.ROTATION:
        return location_matrix(matrix_from_axis_angle(step.axis, value), se.zeros(3, 1))
    return location_matrix(se.eye(3), se.Matrix(3, 1, [to_symengine(c) * value for c in step.axis]))


def frame_error_location(errors: Sequence) -> se.Matrix:
    """The small transform of the ``"full"`` error model (mm, rad):
    ``E = Trans(dtx, dty, dtz) Rot(x, drx) Rot(y, dry) Rot(z, drz)``."""
    dtx, dty, dtz, drx, dry, drz = errors
    R = se.eye(3)
    for axis, angle in ((_X, drx), (_Y, dry), (_Z, drz)):
        if angle != 0:
            R = R * matrix_from_axis_angle(axis, angle)
    return location_matrix(R, se.Matrix([dtx, dty, dtz]))


def fixed_location(fixed: FixedTransform, real: Mapping, errors: Mapping | None = None) -> se.Matrix:
    """``S_1 ... S_k Trans(origin) Rot(rpy)`` with every parameter at its real
    value and the DH cell ``errors`` (name -> symbol) added to their steps (mm, rad)."""
    r = se.Matrix(3, 1, [to_symengine(c).subs(real) for c in fixed.origin])
    T = location_matrix(matrix_from_rpy(fixed.rpy), r)
    for step in reversed(fixed.steps):
        T_step = step_location(step, real, errors)
        if T_step is not None:
            T = T_step * T
    return T


def joint_location(
    joint: Joint, q_real, real: Mapping, errors: Mapping | None = None, frame_error: se.Matrix | None = None
) -> se.Matrix:
    """Location matrix ``T(i-1,i)`` of joint ``i`` at the real coordinate ``q_real``.

    Revolute: ``R = R_fixed Rot(k, q)``, ``r = origin``.
    Prismatic: ``R = R_fixed``, ``r = origin + R_fixed k q`` (q in mm).
    ``T_fixed = Fixed_i`` (:func:`fixed_location`), times the ``"full"``
    model's ``frame_error`` ``E_i`` where given.
    """
    T_fixed = fixed_location(joint.fixed, real, errors)
    if frame_error is not None:
        T_fixed = T_fixed * frame_error
    R_fixed, origin = rotation_part(T_fixed), translation_part(T_fixed)
    if joint.type is JointType.REVOLUTE:
        return location_matrix(R_fixed * matrix_from_axis_angle(joint.axis, q_real), origin)
    k = se.Matrix(3, 1, list(joint.axis))
    return location_matrix(R_fixed, origin + R_fixed * k * q_real)


def inverse_location(T: se.Matrix) -> se.Matrix:
    """``T^-1 = [[R^T, -R^T r], [0, 1]]``; ``R(i,i-1) = R(i-1,i)^T``."""
    Rt = rotation_part(T).T
    return location_matrix(Rt, -(Rt * translation_part(T)))


def forward_chain(T_parent: Sequence[se.Matrix]) -> list[se.Matrix]:
    """``T(0,i) = T(0,1) T(1,2) ... T(i-1,i)`` for every ``i``.

    ``T_parent[i-1]`` is ``T(i-1,i)``; the result's ``[i-1]`` is ``T(0,i)``.
    """
    chain = []
    T = se.eye(4)
    for T_step in T_parent:
        T = T * T_step
        chain.append(T)
    return chain
