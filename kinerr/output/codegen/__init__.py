"""Generated code: the full model as one function in Python, C or MATLAB.

:func:`~kinerr.output.codegen.kinematic.generate` writes one function that
computes, from the joint values, the parameters and the errors, the end
effector in frame ``{0}``: position, rotation, v, omega, v_dot, omega_dot. The
common subexpressions of all outputs are eliminated together (SymEngine
``cse``) and shared.

Units of the generated code are the interface's, as every kinerr command
takes them: revolute joint values in deg, deg/s, deg/s^2; prismatic ones and
every length in mm; angle parameters and errors in deg. Outputs: position mm,
rotation (3x3), v mm/s, omega deg/s, v_dot mm/s^2, omega_dot deg/s^2. With
``angles="rad"`` (``kinerr codegen --radians``) every angle is in rad instead,
the model's internal unit (:func:`~kinerr.output.codegen.kinematic.kinematic_program`
holds the factors). Argument order: ``q, qd, qdd`` (n each),
``params`` (the robot's parameters in file order), ``errors`` (every error of
:func:`kinerr.numeric.evaluate.error_symbols`, joint errors first), and ``g`` (mm/s^2)
for a model derived with gravity.

* ``python``: needs only NumPy; each argument may be an array whose last axis
  holds the values, so one call evaluates many configurations.
* ``c``: C99 and libm only, a header
  (:func:`~kinerr.output.codegen.kinematic.generate_c_header`) and a source.
* ``matlab``: a plain ``.m`` function (runs in MATLAB and GNU Octave).

The joint torques (:func:`~kinerr.output.codegen.torque_printers.generate_dynamics`,
docs/concepts.md#the-inverse-dynamic-model-newton-euler) are one
function of their own: from ``q, qd, qdd, params, errors`` and ``g`` in
the same units (deg, deg/s, deg/s^2 for revolute joints, or rad with
``angles="rad"``; mm, mm/s, mm/s^2 for prismatic ones and lengths; angle
parameters and errors in deg or rad; gravity in m/s^2 along ``-z`` of
``{0}``, 9.80665 by default), it returns
``tau_nominal`` (every error 0), ``tau_real`` and ``tau_delta = tau_nominal -
tau_real``, N m (N for prismatic joints), the common subexpressions of the
nominal and real torques shared. Rotor inertia and friction are included:
``Ia qdd + fv qd + fc sign(qd)`` with ``sign(0) = 0`` in every language.

Generated code never holds a number that is not finite (``numpy.nan``, ``NAN``,
``Inf``, a literal beyond 1.8e308): such a model is refused with a
:class:`~kinerr.errors.KinerrError` naming the output component
(:func:`~kinerr.output.codegen.elimination.check_finite_program`).

Modules, lowest first: :mod:`~kinerr.output.codegen.reserved` (the names an
input must not keep), :mod:`~kinerr.output.codegen.elimination` (the program:
common-subexpression elimination, checks), :mod:`~kinerr.output.codegen.printers`
(what every language's printer shares), :mod:`~kinerr.output.codegen.kinematic`
(the end effector's function), :mod:`~kinerr.output.codegen.torque_program` and
:mod:`~kinerr.output.codegen.torque_printers` (the joint torques' function).
"""

from .elimination import ANGLE_UNITS, LANGUAGES, Program, check_finite_program, function_name, operation_count, program
from .kinematic import generate, generate_c_header, kinematic_program
from .torque_printers import generate_dynamics, generate_dynamics_c_header, render_dynamics
from .torque_program import (
    DYNAMICS_OUTPUTS,
    MAX_SYMENGINE_CSE_JOINTS,
    DynamicsProgram,
    dynamics_function_name,
    dynamics_program,
)

__all__ = [
    "ANGLE_UNITS",
    "DYNAMICS_OUTPUTS",
    "LANGUAGES",
    "MAX_SYMENGINE_CSE_JOINTS",
    "DynamicsProgram",
    "Program",
    "check_finite_program",
    "dynamics_function_name",
    "dynamics_program",
    "function_name",
    "generate",
    "generate_c_header",
    "generate_dynamics",
    "generate_dynamics_c_header",
    "kinematic_program",
    "operation_count",
    "program",
    "render_dynamics",
]
