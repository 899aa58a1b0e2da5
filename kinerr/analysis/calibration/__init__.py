"""Calibration: the measurement model, identifiability and the identification of the errors.

The model of one position measurement (SPEC.md section 6) is

.. math::

    p_{meas} = B \\, T(0,n+1)(q + dq,\\ l + dl)\\, t

with ``T(0,n+1)`` the robot's geometric model (its errors ``e``, every error of
:func:`kinerr.numeric.error_symbols`), ``t`` the target point in the tool frame
``{n+1}`` (mm, homogeneous ``[t, 1]``) and ``B`` the 4x4 location of frame
``{0}`` in the instrument's frame (it maps ``{0}`` coordinates to instrument
coordinates; mm). ``p_meas`` is in the instrument's frame, mm.

Unknowns, in this order everywhere (:func:`unknown_names`):

* the errors ``e_1 .. e_m`` in their interface units (deg for angles, mm for lengths);
* six parameters ``b = (B_tx, B_ty, B_tz, B_rx, B_ry, B_rz)`` of a correction of
  ``B`` around a current estimate ``B0``,
  ``B = B0 · Trans(b_t) · exp([b_r]x)``, ``b_t`` in mm, ``b_r`` the rotation
  vector in deg, both expressed in ``{0}`` (so ``b = 0`` is ``B = B0``);
* the target ``t = (t_x, t_y, t_z)`` itself, mm, in ``{n+1}``.

The identification Jacobian (rows: the three coordinates of each measurement,
pose after pose; columns: the unknowns) is exact. Its error columns come from
the symbolic model, ``R_B (dR/de_j t + dp/de_j)`` with ``dp/de_j`` and
``dR/de_j`` the SymEngine derivatives of ``model.frame0["position"]`` and
``["rotation"]``, compiled once and evaluated at any errors; its ``B`` and
``t`` columns are closed forms (with the right Jacobian of SO(3) for ``b_r``).
Columns are per deg or per mm, the rows in mm.

Modules: :mod:`.model` (the compiled measurement model and its Jacobian),
:mod:`.simulate` (random poses, simulated data), :mod:`.identifiability`
(rank, dependent parameters, observability) and :mod:`.identify` (least squares).
"""

from .compensate import Compensation, CompensationModel, compensate, compensation_model
from .identifiability import Dependency, Identifiability, identifiability, row_weights
from .identify import LOSSES, Calibration, identify, register
from .measurements import (
    Measurements,
    measurements_csv,
    measurements_from_csv_text,
    poses_csv,
    poses_from_csv_text,
    read_measurements,
    read_poses,
)
from .model import (
    FRAME_UNKNOWNS,
    POSE_FRAME_UNKNOWNS,
    MeasurementModel,
    corrected_base_frame,
    corrected_target_frame,
    measurement_jacobian,
    measurement_model,
    pose_data,
    predict,
    rotation_exp,
    rotation_exp_rows,
    rotation_log,
    unknown_names,
    unknown_units,
)
from .planning import PLAN_CRITERIA, PosePlan, plan_poses
from .simulate import SimulatedData, random_poses, simulate
from .workflow import (
    CalibrationRun,
    calibrate,
    initial_frames,
    pose_limits,
    prior_sigmas,
    random_frames,
    split,
    truth_dict,
)

__all__ = [
    "FRAME_UNKNOWNS",
    "LOSSES",
    "PLAN_CRITERIA",
    "POSE_FRAME_UNKNOWNS",
    "Calibration",
    "CalibrationRun",
    "Compensation",
    "CompensationModel",
    "Dependency",
    "Identifiability",
    "MeasurementModel",
    "Measurements",
    "PosePlan",
    "SimulatedData",
    "calibrate",
    "compensate",
    "compensation_model",
    "corrected_base_frame",
    "corrected_target_frame",
    "identifiability",
    "identify",
    "initial_frames",
    "measurement_jacobian",
    "measurement_model",
    "measurements_csv",
    "measurements_from_csv_text",
    "plan_poses",
    "pose_data",
    "pose_limits",
    "poses_csv",
    "poses_from_csv_text",
    "predict",
    "prior_sigmas",
    "random_frames",
    "random_poses",
    "read_measurements",
    "read_poses",
    "register",
    "rotation_exp",
    "rotation_exp_rows",
    "rotation_log",
    "row_weights",
    "simulate",
    "split",
    "truth_dict",
    "unknown_names",
    "unknown_units",
]
