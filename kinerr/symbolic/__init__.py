"""Layer 2, the symbolic model: the equations, derived with SymEngine.

The model's symbols, the location matrices and the forward chain (the direct
geometric model), how the errors enter the matrices, the base-to-tool
propagation of ``w, v, wd, vd`` (the direct kinematic model),
:func:`derive_model` with its result object :class:`KinematicModel`, and the
Newton-Euler joint torques (:func:`derive_dynamics`, :class:`DynamicModel`).

Imports: :mod:`kinerr.errors` and :mod:`kinerr.robot`.
"""

from .dynamics import (
    M_PER_MM,
    BodyWrench,
    DynamicModel,
    backward_step,
    body_wrench,
    com_acceleration,
    derive_dynamics,
    drive_torque,
    euler_moment,
    gravity_vector,
    joint_torque,
    mass_matrix,
    newton_force,
    si_length,
    si_state,
)
from .errorterms import model_terms
from .geometry import (
    fixed_location,
    forward_chain,
    frame_error_location,
    inverse_location,
    joint_location,
    location_matrix,
    matrix_from_axis_angle,
    matrix_from_rpy,
    rotation_part,
    skew_matrix,
    translation_part,
)
from .kinematics import LinkState, base_frame_state, base_state, propagate
from .model import QUANTITIES, KinematicModel, derive_model
from .symbols import ModelSymbols, make_symbols

__all__ = [
    "M_PER_MM",
    "QUANTITIES",
    "BodyWrench",
    "DynamicModel",
    "KinematicModel",
    "LinkState",
    "ModelSymbols",
    "backward_step",
    "base_frame_state",
    "base_state",
    "body_wrench",
    "com_acceleration",
    "derive_dynamics",
    "derive_model",
    "drive_torque",
    "euler_moment",
    "fixed_location",
    "forward_chain",
    "frame_error_location",
    "gravity_vector",
    "inverse_location",
    "joint_location",
    "joint_torque",
    "location_matrix",
    "make_symbols",
    "mass_matrix",
    "matrix_from_axis_angle",
    "matrix_from_rpy",
    "model_terms",
    "newton_force",
    "propagate",
    "rotation_part",
    "si_length",
    "si_state",
    "skew_matrix",
    "translation_part",
]
