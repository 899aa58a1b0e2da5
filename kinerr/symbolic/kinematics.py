"""The direct kinematic model: base-to-tool propagation of velocities and
accelerations (docs/concepts.md#the-direct-kinematic-model).

Every vector of step ``i`` is expressed in frame ``{i}``; ``R = R(i,i-1)`` and
``r = r(i-1,i)`` (the origin of ``{i}`` in ``{i-1}``, mm). Angular quantities are
in rad/s and rad/s^2, linear ones in mm/s and mm/s^2. ``w`` is the angular
velocity, ``v`` the linear velocity of the frame origin, ``wd`` and ``vd`` their
derivatives, all relative to ``{0}``. Revolute ``[R]`` and prismatic ``[T]``
terms apply to their joint type only:

.. math::

    \\omega_i = R\\,\\omega_{i-1} + [R]\\, \\dot q_i k_i

    v_i = R\\,(v_{i-1} + \\omega_{i-1} \\times r) + [T]\\, \\dot q_i k_i

    \\dot\\omega_i = R\\,\\dot\\omega_{i-1} + [R]\\,((R\\,\\omega_{i-1}) \\times \\dot q_i k_i + \\ddot q_i k_i)

    \\dot v_i = R\\,(\\dot v_{i-1} + \\dot\\omega_{i-1} \\times r + \\omega_{i-1} \\times (\\omega_{i-1} \\times r))
               + [T]\\,(2\\,\\omega_i \\times \\dot q_i k_i + \\ddot q_i k_i)
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se

from kinerr.robot import JointType

from .geometry import skew_matrix


@dataclass(frozen=True)
class LinkState:
    """Angular velocity ``w``, linear velocity ``v`` of the origin, and their
    derivatives ``wd``, ``vd``, of one frame, expressed in that frame (3x1)."""

    w: se.Matrix
    v: se.Matrix
    wd: se.Matrix
    vd: se.Matrix


def base_state(gravity=None) -> LinkState:
    """State of ``{0}``: all zero, except ``vd_0 = [0, 0, g]`` with gravity
    (the Newton-Euler trick of a base accelerating upwards at ``g``)."""
    zero = se.zeros(3, 1)
    vd = se.Matrix([0, 0, gravity]) if gravity is not None else se.zeros(3, 1)
    return LinkState(w=zero, v=zero, wd=zero, vd=vd)


def propagate(
    prev: LinkState, R: se.Matrix, r: se.Matrix, joint_type: JointType | None = None, axis=None, qd=0, qdd=0
) -> LinkState:
    """One step of the recursion, from ``{i-1}`` to ``{i}``.

    Parameters
    ----------
    prev : LinkState
        ``w, v, wd, vd`` of ``{i-1}``, expressed in ``{i-1}``.
    R : 3x3 matrix
        ``R(i,i-1)``, the transpose of the rotation of ``T(i-1,i)``.
    r : 3x1 matrix
        ``r(i-1,i)``, origin of ``{i}`` in ``{i-1}`` (mm).
    joint_type : JointType or None
        Type of joint ``i``; ``None`` for the tool frame, which has no joint.
    axis : 3-sequence
        ``k_i``, unit joint axis in ``{i}``.
    qd, qdd :
        Joint velocity and acceleration (rad/s, rad/s^2 or mm/s, mm/s^2).
    """
    w_prev_cross_r = skew_matrix(prev.w) * r
    R_w_prev = R * prev.w
    w = R_w_prev
    v = R * (prev.v + w_prev_cross_r)
    wd = R * prev.wd
    vd = R * (prev.vd + skew_matrix(prev.wd) * r + skew_matrix(prev.w) * w_prev_cross_r)
    if joint_type is not None:
        k = se.Matrix(3, 1, list(axis))
        qd_k = k * qd
        if joint_type is JointType.REVOLUTE:
            w = w + qd_k
            wd = wd + skew_matrix(R_w_prev) * qd_k + k * qdd
        else:
            v = v + qd_k
            vd = vd + 2 * (skew_matrix(w) * qd_k) + k * qdd
    return LinkState(w=w, v=v, wd=wd, vd=vd)


def base_frame_state(R_0: se.Matrix, state: LinkState) -> LinkState:
    """Express a frame's state in ``{0}``: ``0x = R(0,i) x`` for each vector."""
    return LinkState(w=R_0 * state.w, v=R_0 * state.v, wd=R_0 * state.wd, vd=R_0 * state.vd)
