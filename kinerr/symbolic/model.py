"""Derive a robot's symbolic model with its geometric errors built in.

:func:`derive_model` walks the chain once: the location matrices ``T(i-1,i)``
at the real geometry (``q_i + dq_i``, ``l_j + dl_j``), the forward chain
``T(0,i)``, then the propagation of :mod:`kinerr.symbolic.kinematics` from ``{0}`` to
the tool ``{n+1}``, and finally the operational quantities in ``{0}``:

.. math::

    {}^0v = R(0,n+1)\\, v_{n+1},\\quad {}^0\\omega = R(0,n+1)\\, \\omega_{n+1},\\quad
    {}^0\\dot v = R(0,n+1)\\, \\dot v_{n+1},\\quad {}^0\\dot\\omega = R(0,n+1)\\, \\dot\\omega_{n+1}

The result is a :class:`KinematicModel`; numbers come from :mod:`kinerr.numeric`, and
its display (the σ-form, Jupyter's ``_repr_latex_``) from :mod:`kinerr.display`.
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se

from kinerr.robot import Robot, to_sympy

from .errorterms import model_terms
from .geometry import fixed_location, forward_chain, inverse_location, joint_location, rotation_part, translation_part
from .kinematics import LinkState, base_frame_state, base_state, propagate
from .symbols import ModelSymbols, make_symbols

#: The base-frame quantities of a model, in this order everywhere: the tool
#: frame ``{n+1}`` in ``{0}``, ``position`` (3x1, mm) and ``rotation`` (3x3), then
#: expressed in ``{0}`` ``v`` (mm/s), ``omega`` (rad/s), ``v_dot`` (mm/s^2) and
#: ``omega_dot`` (rad/s^2); the keys of :attr:`KinematicModel.frame0`.
QUANTITIES = ("position", "rotation", "v", "omega", "v_dot", "omega_dot")


@dataclass(frozen=True, repr=False)
class KinematicModel:
    """Symbolic geometric and kinematic model of one robot (SymEngine).

    A frozen dataclass made by :func:`derive_model`: its constructor takes the
    attributes below, in this order. Frames as in docs/concepts.md#frames;
    angles in rad, lengths in mm inside the expressions (the symbols ``q``,
    ``dq`` of revolute joints are radians).

    Attributes
    ----------
    robot : Robot
        The description the model was derived from.
    symbols : ModelSymbols
        The symbols of the expressions: ``q``, ``dq``, ``qd``, ``qdd``, the
        parameters and their errors, ``g``.
    gravity : bool
        Whether ``vd_0 = [0, 0, g]`` (prepared for Newton-Euler) instead of 0.
    T_parent : tuple of 4x4 matrices
        ``T_parent[i-1] = T(i-1,i)``, i = 1..n+1 (the last is the tool's).
    T_base : tuple of 4x4 matrices
        ``T_base[i-1] = T(0,i)``; ``T_base[-1] = T(0,n+1)``, the geometric model.
    states : tuple of LinkState
        ``states[i]`` holds ``w_i, v_i, wd_i, vd_i`` in ``{i}``, i = 0..n+1.
    frame0 : dict of str to matrix
        The end effector in ``{0}``: ``position`` (3x1, mm), ``rotation``
        (3x3), ``v`` (mm/s), ``omega`` (rad/s), ``v_dot`` (mm/s^2),
        ``omega_dot`` (rad/s^2), keys as in :data:`QUANTITIES`.
    """

    robot: Robot
    symbols: ModelSymbols
    gravity: bool
    T_parent: tuple
    T_base: tuple
    states: tuple
    frame0: dict

    def __repr__(self) -> str:  # the expressions can be gigabytes written out
        return f"KinematicModel(robot={self.robot.name!r}, n={self.robot.n})"

    def inverse(self, i: int) -> se.Matrix:
        """``T(i,i-1) = T(i-1,i)^-1`` for i = 1..n+1."""
        return inverse_location(self.T_parent[i - 1])

    def frame_state(self, i: int, in_base: bool = False) -> LinkState:
        """``w, v, wd, vd`` of frame ``{i}``, in ``{i}`` or, with ``in_base``, in ``{0}``."""
        state = self.states[i]
        if in_base and i > 0:
            return base_frame_state(rotation_part(self.T_base[i - 1]), state)
        return state

    def flat_outputs(self) -> list:
        """Every base-frame expression in one list: position (3), rotation (9,
        row by row), v, omega, v_dot, omega_dot (3 each), as :data:`QUANTITIES`."""
        outputs = []
        for name in QUANTITIES:
            outputs.extend(self.frame0[name])  # matrices iterate row by row
        return outputs

    def sympy(self, quantity: str) -> sympy.Matrix:
        """A base-frame quantity as a SymPy matrix, for display."""
        import sympy  # only here: the CLI's numbers need SymEngine only

        return sympy.Matrix(self.frame0[quantity].tolist()).applyfunc(to_sympy)


def derive_model(robot: Robot, gravity: bool = False) -> KinematicModel:
    """Derive the direct geometric and kinematic model of ``robot``.

    Parameters
    ----------
    robot : Robot
    gravity : bool
        Seed the recursion with ``vd_0 = [0, 0, g]`` instead of zero.

    Returns
    -------
    KinematicModel
        Nominal and real at once: every error a symbol, 0 for the nominal
        robot; the tool frame ``{n+1}`` in ``{0}`` in ``frame0`` (mm, rad).

    Raises
    ------
    kinerr.errors.KinerrError
        Not raised for a :class:`Robot` from :func:`kinerr.robot.load_robot`
        (the description is checked when it is read).

    Examples
    --------
    >>> from kinerr.robot import load_robot
    >>> model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    >>> model.frame0["omega"].shape, len(model.states)
    ((3, 1), 7)
    """
    symbols: ModelSymbols = make_symbols(robot.n, robot.parameter_names, robot.error_names)
    real, cell_errors, frame_errors = model_terms(robot, symbols)

    T_parent = [
        joint_location(joint, q + dq, real, cell_errors, frame_error)
        for joint, q, dq, frame_error in zip(robot.joints, symbols.q, symbols.dq, frame_errors)
    ]
    T_last = fixed_location(robot.tool, real, cell_errors)
    T_parent.append(T_last if frame_errors[-1] is None else T_last * frame_errors[-1])
    T_base = forward_chain(T_parent)

    states = [base_state(symbols.g if gravity else None)]
    for i, T_step in enumerate(T_parent):
        R_i_prev = rotation_part(T_step).T
        r = translation_part(T_step)
        if i < robot.n:
            joint = robot.joints[i]
            states.append(propagate(states[-1], R_i_prev, r, joint.type, joint.axis, symbols.qd[i], symbols.qdd[i]))
        else:
            states.append(propagate(states[-1], R_i_prev, r))

    T_tool = T_base[-1]
    tool0 = base_frame_state(rotation_part(T_tool), states[-1])
    frame0 = {
        "position": translation_part(T_tool),
        "rotation": rotation_part(T_tool),
        "v": tool0.v,
        "omega": tool0.w,
        "v_dot": tool0.vd,
        "omega_dot": tool0.wd,
    }
    return KinematicModel(
        robot=robot,
        symbols=symbols,
        gravity=gravity,
        T_parent=tuple(T_parent),
        T_base=tuple(T_base),
        states=tuple(states),
        frame0=frame0,
    )
