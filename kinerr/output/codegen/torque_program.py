"""The joint torques of a :class:`~kinerr.symbolic.DynamicModel` as a program
(docs/concepts.md#the-inverse-dynamic-model-newton-euler): nominal (every error
0) and real, their common subexpressions shared.

Unlike the kinematic program, the generated torque function takes interface
units and converts them itself: :attr:`DynamicsProgram.scales` holds the
factors, the same as :class:`kinerr.numeric.Evaluator`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import symengine as se

from kinerr.numeric import error_symbols
from kinerr.symbolic import DynamicModel
from kinerr.symbolic.cse import substitute_together
from kinerr.units import DEG, MM_PER_M

from .elimination import Program, check_angle_unit, check_finite_program, check_name, eliminated, function_name

#: What the generated dynamics returns, each of n values (N m; N for prismatic joints).
DYNAMICS_OUTPUTS = ("tau_nominal", "tau_real", "tau_delta")
#: Longer chains are eliminated in linear time (kinerr.symbolic.cse.common_subexpressions):
#: SymEngine's cse can take time exponential in the depth of a long chain's
#: graph (see kinerr.symbolic.cse); up to 40 joints it takes well under a second.
MAX_SYMENGINE_CSE_JOINTS = 60


@dataclass(frozen=True)
class DynamicsProgram(Program):
    """The joint torques of a :class:`~kinerr.symbolic.DynamicModel`, nominal
    and real, after common-subexpression elimination over both.

    ``outputs`` holds ``tau_nominal`` and ``tau_real`` (n expressions each, N m
    or N, in the model's internal units: rad, mm, mm/s^2); ``scales[group]``
    the factor of each input from the unit the generated code takes (deg,
    deg/s, deg/s^2, or rad with ``angles="rad"``; mm, m/s^2) to the internal
    one; ``units[group]`` each input's ``(name, unit)`` for the generated
    documentation.
    """

    units: dict = field(default_factory=dict)


def dynamics_function_name(model: DynamicModel) -> str:
    """``kinerr_<robot name>_dynamics``: ``kinerr_puma_560_dynamics``."""
    return function_name(model) + "_dynamics"


def dynamics_program(model: DynamicModel, name: str | None = None, angles: str = "deg") -> DynamicsProgram:
    """The torques of ``model`` ready to print: ``tau_real`` is ``model.tau``
    (Newton-Euler plus ``Ia qdd + fv qd + fc sign(qd)``) with the errors as
    symbols, ``tau_nominal`` the same with every error set to zero; one
    common-subexpression elimination over both. Refused if a number is not
    finite (:func:`~kinerr.output.codegen.elimination.check_finite_program`).
    ``angles``: the unit of the code's joint angles, angle parameters and angle
    errors, ``"deg"`` (the interface's, default) or ``"rad"``."""
    check_angle_unit(angles)
    if name is not None:
        check_name(name)
    s, robot = model.symbols, model.robot
    errors = error_symbols(model.kinematic)
    revolute = robot.joint_is_revolute()
    angle_parameters = robot.angle_parameters
    deg = DEG if angles == "deg" else 1.0
    joint_scale = tuple(deg if r else 1.0 for r in revolute)
    inputs = {
        "q": s.q,
        "qd": s.qd,
        "qdd": s.qdd,
        "params": s.params,
        "errors": tuple(e.symbol for e in errors),
        "g": (s.g,),
    }
    scales = {
        "q": joint_scale,
        "qd": joint_scale,
        "qdd": joint_scale,
        "params": tuple(deg if p in angle_parameters else 1.0 for p in robot.parameter_names),
        "errors": tuple(e.to_internal if e.unit == "mm" else deg for e in errors),
        "g": (float(MM_PER_M),),
    }
    a = angles
    joint_units = [(a, f"{a}/s", f"{a}/s^2") if r else ("mm", "mm/s", "mm/s^2") for r in revolute]
    units = {
        "q": tuple((str(x), u[0]) for x, u in zip(s.q, joint_units)),
        "qd": tuple((str(x), u[1]) for x, u in zip(s.qd, joint_units)),
        "qdd": tuple((str(x), u[2]) for x, u in zip(s.qdd, joint_units)),
        "params": tuple((p, a if p in angle_parameters else "mm") for p in robot.parameter_names),
        "errors": tuple((e.name, e.unit if e.unit == "mm" else a) for e in errors),
        "g": (("g", "m/s^2"),),
    }
    real = list(model.tau)
    # in one call, so that the torques keep sharing their subexpressions
    nominal = substitute_together(real, {e.symbol: se.Integer(0) for e in errors})
    inputs, temporaries, reduced = eliminated(inputs, nominal + real, linear=robot.n > MAX_SYMENGINE_CSE_JOINTS)
    n = robot.n
    prog = DynamicsProgram(
        name=name or dynamics_function_name(model),
        inputs=inputs,
        temporaries=temporaries,
        outputs={"tau_nominal": tuple(reduced[:n]), "tau_real": tuple(reduced[n:])},
        scales=scales,
        units=units,
        angle_unit=angles,
    )
    check_finite_program(prog, robot.name)
    return prog
