"""Calibration: identify a robot's errors from measurements, say what can be identified, compensate.

The measurement model ``p_meas = B · T(0,n+1)(q + dq, l + dl) · t``
(docs/concepts.md#calibration-the-measurement-model), its unknowns and their order are described in :mod:`.model`.

Modules: :mod:`.model` (the compiled measurement model and its Jacobian),
:mod:`.setup` (:class:`MeasurementSetup`: what is measured, the frames, noise, weights, prior),
:mod:`.simulate` (random poses, simulated data), :mod:`.identifiability`
(rank, dependent parameters, observability), :mod:`.identify` (least squares),
:mod:`.compliance` (joint compliances ``c_i`` and scale errors ``s_i`` as extra errors),
:mod:`.planning` (pose selection), :mod:`.compensate` (joint commands),
:mod:`.measurements` (measurement and pose files), :mod:`.distance` and :mod:`.distance_fit`
(distance data: ``d = |p(q) - a| + d0``, docs/concepts.md#distance-data), :mod:`.workflow` (the
whole calibration as ``kinerr calibrate`` runs it), :mod:`.trust` (plausible sizes, the
statuses, identifiability at the solution, the warnings), :mod:`.selection` (the errors to
fit, by cross-validation) and :mod:`.result` (:class:`CalibrationRun`).
"""

from .cell import CellConstraints, CellReport
from .compensate import Compensation, CompensationModel, CompensationOptions, compensate, compensation_model
from .compliance import (
    CompliantCompensationModel,
    CompliantMeasurementModel,
    StaticTorques,
    compliant_compensation_model,
    compliant_model,
)
from .distance import DISTANCE_UNKNOWNS, distance_jacobian, predict_distances
from .distance_fit import DistanceCalibration, distances_csv, simulate_distances
from .identifiability import Dependency, Identifiability, analyse_jacobian, identifiability
from .identify import LOSSES, Calibration, FitOptions, identify, register, row_distances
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
    marker_unknowns,
    markers_jacobian,
    measurement_jacobian,
    measurement_model,
    pose_data,
    predict,
    predict_markers,
    rotation_exp,
    rotation_exp_rows,
    rotation_log,
    unknown_names,
    unknown_units,
)
from .planning import PLAN_CRITERIA, PlanOptions, PosePlan, plan_poses
from .result import STATUSES
from .selection import select_errors
from .setup import MeasurementSetup, row_weights
from .simulate import SimulatedData, random_poses, simulate
from .trust import CalibrationWarning, Plausibility, trusted_fit
from .workflow import (
    CalibrationOptions,
    CalibrationRun,
    calibrate,
    initial_frames,
    pose_limits,
    prior_sigmas,
    random_frames,
    split,
    start_identifiability,
    truth_dict,
)

__all__ = [
    "DISTANCE_UNKNOWNS",
    "FRAME_UNKNOWNS",
    "LOSSES",
    "PLAN_CRITERIA",
    "POSE_FRAME_UNKNOWNS",
    "STATUSES",
    "Calibration",
    "CalibrationOptions",
    "CalibrationRun",
    "CalibrationWarning",
    "CellConstraints",
    "CellReport",
    "Compensation",
    "CompensationModel",
    "CompensationOptions",
    "CompliantCompensationModel",
    "CompliantMeasurementModel",
    "Dependency",
    "DistanceCalibration",
    "FitOptions",
    "Identifiability",
    "MeasurementModel",
    "MeasurementSetup",
    "Measurements",
    "PlanOptions",
    "Plausibility",
    "PosePlan",
    "SimulatedData",
    "StaticTorques",
    "analyse_jacobian",
    "calibrate",
    "compensate",
    "compensation_model",
    "compliant_compensation_model",
    "compliant_model",
    "corrected_base_frame",
    "corrected_target_frame",
    "distance_jacobian",
    "distances_csv",
    "identifiability",
    "identify",
    "initial_frames",
    "marker_unknowns",
    "markers_jacobian",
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
    "predict_distances",
    "predict_markers",
    "prior_sigmas",
    "random_frames",
    "random_poses",
    "read_measurements",
    "read_poses",
    "register",
    "rotation_exp",
    "rotation_exp_rows",
    "rotation_log",
    "row_distances",
    "row_weights",
    "select_errors",
    "simulate",
    "simulate_distances",
    "split",
    "start_identifiability",
    "trusted_fit",
    "truth_dict",
    "unknown_names",
    "unknown_units",
]
