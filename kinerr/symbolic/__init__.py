"""Layer 2, the symbolic model: the equations, derived with SymEngine.

The model's symbols, the location matrices and the forward chain (the direct
geometric model), how the errors enter the matrices, the base-to-tool
propagation of ``w, v, wd, vd`` (the direct kinematic model), and
:func:`derive_model` with its result object :class:`KinematicModel`.

Imports: :mod:`kinerr.errors` and :mod:`kinerr.robot`.
"""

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
    "QUANTITIES",
    "KinematicModel",
    "LinkState",
    "ModelSymbols",
    "base_frame_state",
    "base_state",
    "derive_model",
    "fixed_location",
    "forward_chain",
    "frame_error_location",
    "inverse_location",
    "joint_location",
    "location_matrix",
    "make_symbols",
    "matrix_from_axis_angle",
    "matrix_from_rpy",
    "model_terms",
    "propagate",
    "rotation_part",
    "skew_matrix",
    "translation_part",
]
