"""Calibration from Python: the API behind ``kinerr simulate-measurements``,
``identifiability``, ``plan-poses``, ``calibrate`` and ``compensate``.

The measurement model is ``p_meas = B · T(0,n+1)(q + dq, l + dl) · t``
(docs/concepts.md#calibration-the-measurement-model) (and, for pose data, the orientation ``R_B R(0,n+1) R_t``); the
identification Jacobian is the exact derivative of the symbolic model. A
:class:`MeasurementSetup` says how the robot is measured (position or pose
data, the instrument frame ``B`` and the target ``t``, known or fitted, the
noise, the row weights, a prior) and is given to :func:`simulate`,
:func:`identifiability`, :func:`plan_poses`, :func:`identify`,
:func:`register` and :func:`calibrate`. The functions live in
:mod:`kinerr.analysis.calibration`; this module gathers them for users.
Joint compliances ``c_i`` and scale errors ``s_i`` (``dq_i += c_i tau_i(q) + s_i q_i``,
docs/concepts.md#joint-compliance-and-scale-errors) are extra errors of the model
:func:`compliant_model` (and :func:`compliant_compensation_model` for :func:`compensate`),
which every function takes in place of the kinematic model. Several targets per row (a
rigid marker body, docs/concepts.md#several-targets): a ``target`` of K points (K, 3) in
:class:`MeasurementSetup`, measurements (N, K, 3) with NaN where a marker was not seen
(:func:`predict_markers`, :func:`marker_unknowns`):

>>> import kinerr
>>> from kinerr import calibration
>>> model = kinerr.derive_model(kinerr.load_robot("fanuc-lr-mate-100ib"))
>>> poses = calibration.random_poses(model, 50, calibration.pose_limits(model.robot), seed=0)
>>> setup = calibration.MeasurementSetup(target=[10.0, 20.0, 30.0])
>>> result = calibration.identifiability(model, poses, setup)
>>> result.rank, sorted(d.name for d in result.unidentifiable)
(15, ['dl0', 'dl4', 'dq1', 'dq5'])
"""

from .analysis.calibration import (
    LOSSES,
    PLAN_CRITERIA,
    STATUSES,
    Calibration,
    CalibrationOptions,
    CalibrationRun,
    CalibrationWarning,
    CellConstraints,
    CellReport,
    Compensation,
    CompensationModel,
    CompensationOptions,
    CompliantCompensationModel,
    CompliantMeasurementModel,
    DistanceCalibration,
    FitOptions,
    Identifiability,
    MeasurementModel,
    Measurements,
    MeasurementSetup,
    PlanOptions,
    Plausibility,
    PosePlan,
    SimulatedData,
    calibrate,
    compensate,
    compensation_model,
    compliant_compensation_model,
    compliant_model,
    distances_csv,
    identifiability,
    identify,
    initial_frames,
    marker_unknowns,
    measurement_model,
    measurements_csv,
    measurements_from_csv_text,
    plan_poses,
    pose_limits,
    predict,
    predict_distances,
    predict_markers,
    prior_sigmas,
    random_frames,
    random_poses,
    read_measurements,
    read_poses,
    register,
    simulate,
    simulate_distances,
    split,
    start_identifiability,
)
from .analysis.calibration.cartesian import TargetCompensation, compensate_targets
from .analysis.calibration.compensate import ROW_STATUSES

__all__ = [
    "LOSSES",
    "PLAN_CRITERIA",
    "ROW_STATUSES",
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
    "TargetCompensation",
    "calibrate",
    "compensate",
    "compensate_targets",
    "compensation_model",
    "compliant_compensation_model",
    "compliant_model",
    "distances_csv",
    "identifiability",
    "identify",
    "initial_frames",
    "marker_unknowns",
    "measurement_model",
    "measurements_csv",
    "measurements_from_csv_text",
    "plan_poses",
    "pose_limits",
    "predict",
    "predict_distances",
    "predict_markers",
    "prior_sigmas",
    "random_frames",
    "random_poses",
    "read_measurements",
    "read_poses",
    "register",
    "simulate",
    "simulate_distances",
    "split",
    "start_identifiability",
]
