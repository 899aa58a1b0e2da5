"""Layer 1, the robot description: what the robot is, as data.

A frozen :class:`Robot` (joints, tool, parameters, error model, example,
mass properties: :class:`Inertial`, :class:`Drive`), the
robot file's TOML schema and its reader, DH and modified DH tables, the error
models, the names of the model's symbols, the safe expression parser, URDF
import and the built-in robot files (:mod:`kinerr.robot.builtin`).

Imports: :mod:`kinerr.errors` only (no other kinerr layer).
"""

from .description import (
    CalibrationRecord,
    Drive,
    Example,
    FixedTransform,
    Inertial,
    Joint,
    JointType,
    Robot,
    Step,
    StepKind,
)
from .errormodels import FRAME_ERRORS, ErrorModel, frame_error_names
from .expr import exact_number, number_from_text, parse_expression, parse_printed_expression, to_symengine, to_sympy
from .files import read_bounded, read_bounded_text
from .inertial import check_inertia
from .library import builtin_robot_names, load_robot, robot_file_text
from .names import error_name, joint_symbol_names, reserved_names
from .schema import robot_from_dict, robot_from_toml_text
from .urdf import robot_text_from_urdf, rpy_from_matrix, yourdfpy_module

__all__ = [
    "FRAME_ERRORS",
    "CalibrationRecord",
    "Drive",
    "ErrorModel",
    "Example",
    "FixedTransform",
    "Inertial",
    "Joint",
    "JointType",
    "Robot",
    "Step",
    "StepKind",
    "builtin_robot_names",
    "check_inertia",
    "error_name",
    "exact_number",
    "frame_error_names",
    "joint_symbol_names",
    "load_robot",
    "number_from_text",
    "parse_expression",
    "parse_printed_expression",
    "read_bounded",
    "read_bounded_text",
    "reserved_names",
    "robot_file_text",
    "robot_from_dict",
    "robot_from_toml_text",
    "robot_text_from_urdf",
    "rpy_from_matrix",
    "to_symengine",
    "to_sympy",
    "yourdfpy_module",
]
