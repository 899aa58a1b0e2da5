"""The recursive form of a model: the recursion itself, link by link.

The closed form of a 6- or 7-joint robot's ``v``, ``v_dot`` or joint torques
runs to hundreds of ``σ`` definitions: exact, but not readable. The recursive
form (Khalil's "customized" symbolic model, as SYMORO writes it) is the
recursion of docs/concepts.md#the-direct-kinematic-model and
docs/concepts.md#the-inverse-dynamic-model-newton-euler written out as a straight-line program:
named intermediate variables, each a small expression of the model's symbols
and earlier variables, link by link, with every product by 0 or 1 and every
term that vanishes removed, and the outputs last.

It is built by running the recursion on symbols, step by step, with the
per-link equations of :mod:`kinerr.symbolic` (:func:`~kinerr.symbolic.propagate`,
:func:`~kinerr.symbolic.body_wrench`, :func:`~kinerr.symbolic.backward_step`,
:func:`~kinerr.symbolic.joint_torque`, :func:`~kinerr.symbolic.drive_torque`)
fed with the variables of the previous step; never from the expanded closed
form. Each step costs the same whatever ``n``: the program's length and its
operation count grow linearly with the number of joints.

Names (frames as in docs/concepts.md#frames: ``{0}`` base, ``{i}`` link ``i``, ``{n+1}`` tool;
``c`` a component ``x``, ``y``, ``z``; ``ab`` a matrix entry, rows and columns 1..3):

==================  =====================================================================
``S3``, ``C3``      ``sin``, ``cos`` of joint 3's real coordinate ``q3 + dq3`` (rad)
``S3_1``, ``C3_1``  other sines and cosines of ``T(2,3)`` (fixed rotations with errors)
``R3_ab``           entry ``ab`` of ``R(2,3)``, the rotation of ``{3}`` in ``{2}``
``r3c``             ``r(2,3)``, the origin of ``{3}`` in ``{2}`` (mm)
``w3c``, ``v3c``    angular (rad/s) and linear (mm/s) velocity of ``{3}``, in ``{3}``
``wd3c``, ``vd3c``  their derivatives (rad/s^2, mm/s^2), in ``{3}``
``R0_3_ab``         entry ``ab`` of ``R(0,3)``
``p0_3c``           ``r(0,3)``, the origin of ``{3}`` in ``{0}`` (mm)
``U3_k``            the ``k``-th subexpression shared by the equations of step 3
``F3c``, ``N3c``    Newton force (N) and Euler moment about the centre of mass (N m), in ``{3}``
``f3c``, ``n3c``    force (N) and moment about the origin of ``{3}`` (N m) on link 3 from link 2
``tau3``            joint 3's torque, N m (N for a prismatic joint): an output
==================  =====================================================================

A component that is identically zero is not defined, and its uses vanish; one
that is a copy of a symbol or variable (or its negative) is not defined either:
its uses are the symbol itself. A name that a robot's own symbol already has
gets a trailing ``_``. The outputs are named as in the closed form
(``v_x``, ``rotation_12``, ``tau_3``).

Operation counts (:class:`Operations`): a sum of ``k`` terms is ``k - 1``
additions (subtractions included), a product of ``k`` factors ``k - 1``
multiplications, a numeric factor other than ``±1`` one more (a sign is free),
an integer power ``x^e`` is ``e - 1`` multiplications (a negative power one
more, the division), and ``sin``, ``cos``, ``sign`` are functions. The
recursive form's counts are those of its assignments and outputs, each counted
once. The closed form's counts are those of the full closed expressions
(``KinematicModel.frame0``, ``DynamicModel.tau``) **written out**: every
subexpression counted at each of its uses, as ``kinerr derive --full`` prints
them (computed on the expression graph, in time linear in its size).

The parts, one module each: the counts (:mod:`kinerr.display.operation_counts`),
the result and its printers (:mod:`kinerr.display.recursive_document`), the
program builder and the kinematic recursion
(:mod:`kinerr.display.recursive_program`), the Newton-Euler recursion
(:mod:`kinerr.display.recursive_dynamics`); this module makes the kinematic
form (:func:`recursive_form`) and gathers their public names.
"""

from __future__ import annotations

from kinerr.symbolic import QUANTITIES, DynamicModel, KinematicModel

from .derivation import frame_matrices
from .operation_counts import Operations as Operations
from .operation_counts import written_out_operations
from .recursive_document import Assignment as Assignment
from .recursive_document import RecursiveForm
from .recursive_document import latex_variable as latex_variable
from .recursive_dynamics import recursive_dynamics
from .recursive_program import Program, count_operations, finish, kinematic_program, output_components, reserved_symbols

_STATE_FIELDS = {"v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}


def recursive_form(model: KinematicModel | DynamicModel, frame: int = 0, quantities=QUANTITIES) -> RecursiveForm:
    """The kinematic model of ``frame`` (0: the tool in ``{0}``) as its recursion;
    for a :class:`~kinerr.symbolic.DynamicModel`, its joint torques
    (:func:`recursive_dynamics`, with the symbol ``g``).

    Outputs as :func:`kinerr.display.derivation`: frame 0 the tool frame
    ``{n+1}`` in ``{0}`` (``0v = R(0,n+1) v_{n+1}``, ...), frame ``i`` its own
    ``w_i, v_i, wd_i, vd_i`` in ``{i}`` and its location ``r(0,i)``, ``R(0,i)``.
    Lengths mm, angles rad, velocities mm/s and rad/s.

    >>> from kinerr.display import text_of
    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> form = recursive_form(derive_model(load_robot("fanuc-lr-mate-100ib")), quantities=["omega"])
    >>> [a.name for a in form.assignments][:4]
    ['C1', 'S1', 'C2', 'S2']
    >>> label, expr = form.outputs["omega"][2]
    >>> label, text_of(expr)
    ('omega_z', 'R0_4_32 w5y + R0_5_31 U5_1 + R0_5_33 U5_2')
    """
    if isinstance(model, DynamicModel):
        return recursive_dynamics(model)
    n = model.robot.n
    closed = frame_matrices(model, frame)  # checks the frame
    quantities = tuple(quantities)
    program = Program(reserved_symbols(model))
    kin = kinematic_program(program, model)
    which = n + 1 if frame == 0 else frame
    R0, p0, state = kin.R0[which], kin.p0[which], kin.states[which]
    outputs = {}
    for q in quantities:
        if q == "position":
            value = p0
        elif q == "rotation":
            value = R0
        else:
            value = getattr(state, _STATE_FIELDS[q])
            if frame == 0:
                value = R0 * value
        outputs[q] = output_components(q, value)
    assignments, outputs = finish(program.assignments, outputs, reserved_symbols(model))
    closed_ops = written_out_operations([e for q in quantities for e in closed[q]])
    return RecursiveForm(
        title=f"{model.robot.title} ({model.robot.name})",
        n=n,
        frame=frame,
        quantities=quantities,
        assignments=tuple(assignments),
        outputs=outputs,
        operations=count_operations(assignments, outputs),
        closed_operations=closed_ops,
        gravity="vd0 = [0, 0, g], g in mm/s^2 (prepared for Newton-Euler)" if model.gravity else None,
    )
