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
:mod:`kinerr.analysis.calibration`; this module gathers them for users:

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
    Compensation,
    CompensationModel,
    CompensationOptions,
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
    identifiability,
    identify,
    initial_frames,
    measurement_model,
    measurements_csv,
    measurements_from_csv_text,
    plan_poses,
    pose_limits,
    predict,
    prior_sigmas,
    random_frames,
    random_poses,
    read_measurements,
    read_poses,
    register,
    simulate,
    split,
    start_identifiability,
)

__all__ = [
    "LOSSES",
    "PLAN_CRITERIA",
    "STATUSES",
    "Calibration",
    "CalibrationOptions",
    "CalibrationRun",
    "CalibrationWarning",
    "Compensation",
    "CompensationModel",
    "CompensationOptions",
    "FitOptions",
    "Identifiability",
    "MeasurementModel",
    "MeasurementSetup",
    "Measurements",
    "PlanOptions",
    "Plausibility",
    "PosePlan",
    "SimulatedData",
    "calibrate",
    "compensate",
    "compensation_model",
    "identifiability",
    "identify",
    "initial_frames",
    "measurement_model",
    "measurements_csv",
    "measurements_from_csv_text",
    "plan_poses",
    "pose_limits",
    "predict",
    "prior_sigmas",
    "random_frames",
    "random_poses",
    "read_measurements",
    "read_poses",
    "register",
    "simulate",
    "split",
    "start_identifiability",
]
