"""The recursive form of the joint torques: the Newton-Euler recursion, link by link.

The forward kinematic recursion of :mod:`kinerr.display.recursive_program`,
then the body wrenches, the backward recursion from the tool and the joint
torques (docs/concepts.md#the-inverse-dynamic-model-newton-euler), each step
named as in :mod:`kinerr.display.recursive`.
"""

from __future__ import annotations

import symengine as se

from kinerr.robot import to_symengine
from kinerr.symbolic import (
    BodyWrench,
    DynamicModel,
    LinkState,
    backward_step,
    body_wrench,
    drive_torque,
    joint_torque,
    si_length,
    skew_matrix,
)

from .operation_counts import written_out_operations
from .recursive_document import RecursiveForm
from .recursive_program import Program, count_operations, finish, kinematic_program, reserved_symbols


def recursive_dynamics(model: DynamicModel, g=None) -> RecursiveForm:
    """The joint torques as the Newton-Euler recursion (docs/concepts.md#the-inverse-dynamic-model-newton-euler).

    Forward, link by link: the kinematic recursion with ``vd_0 = [0, 0, g]``,
    then ``F_i = m_i a_ci``, ``N_i = I_i wd_i + w_i x (I_i w_i)`` in ``{i}``
    (:func:`~kinerr.symbolic.body_wrench`, SI: ``vd_i`` times 1/1000);
    backward from the tool: ``f_i``, ``n_i`` in ``{i}``
    (:func:`~kinerr.symbolic.backward_step`), and ``tau_i`` with the drive
    terms ``Ia qdd + fv qd + fc sign(qd)``. N, N m; lengths inside in m.

    Parameters
    ----------
    model : DynamicModel
    g : SymEngine number, optional
        Gravity in mm/s^2 (the model's unit for ``g``) put in for the symbol ``g``.
    """
    kinematic = model.kinematic
    robot = model.robot
    n = robot.n
    s = kinematic.symbols
    program = Program(reserved_symbols(kinematic))
    kin = kinematic_program(program, kinematic, gravity=g if g is not None else s.g)
    wrenches = []
    bodies = [joint.inertial for joint in robot.joints] + [robot.payload]
    for i, body in enumerate(bodies, start=1):
        state = kin.states[i]
        section = f"link {i}" if i <= n else f"tool {{{i}}}"
        wrench = body_wrench(body, LinkState(w=state.w, v=se.zeros(3, 1), wd=state.wd, vd=si_length(state.vd)))
        exprs = program.shared([*wrench.F, *wrench.N], f"U{i}_", section)
        wrenches.append(
            BodyWrench(
                F=program.vector(f"F{i}", exprs[0:3], section),
                N=program.vector(f"N{i}", exprs[3:6], section),
                c=wrench.c,
            )
        )
    tool = wrenches[n]
    section = f"backward, tool {{{n + 1}}}"
    f = program.vector(f"f{n + 1}", tool.F, section)
    m = program.vector(f"n{n + 1}", tool.N + skew_matrix(tool.c) * tool.F, section)
    forces, moments = [None] * (n + 1), [None] * (n + 1)
    for i in range(n, 0, -1):
        section = f"backward, link {i}"
        f_i, n_i = backward_step(wrenches[i - 1], kin.R[i + 1], si_length(kin.r[i + 1]), f, m)
        exprs = program.shared([*f_i, *n_i], f"U{i}_", section)
        f = program.vector(f"f{i}", exprs[0:3], section)
        m = program.vector(f"n{i}", exprs[3:6], section)
        forces[i], moments[i] = f, m
    rows = []
    for i, joint in enumerate(robot.joints, start=1):
        tau = joint_torque(joint.type, joint.axis, forces[i], moments[i])
        tau = tau + drive_torque(joint.drive, joint.type, s.qd[i - 1], s.qdd[i - 1])
        rows.append((f"tau_{i}", to_symengine(tau)))
    outputs = {"tau": rows}
    assignments, outputs = finish(program.assignments, outputs, reserved_symbols(kinematic))
    closed = list(model.tau)  # with the symbol g: the same operations
    gravity = "vd0 = [0, 0, g], g in mm/s^2" if g is None else f"vd0 = [0, 0, {g}] mm/s^2"
    return RecursiveForm(
        title=f"{robot.title} ({robot.name})",
        n=n,
        frame=0,
        quantities=("tau",),
        assignments=tuple(assignments),
        outputs=outputs,
        operations=count_operations(assignments, outputs),
        closed_operations=written_out_operations(closed),
        gravity=gravity,
    )
