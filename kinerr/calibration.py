"""Calibration from Python: the API behind ``kinerr simulate-measurements``,
``identifiability``, ``plan-poses``, ``calibrate`` and ``compensate``.

The measurement model is ``p_meas = B · T(0,n+1)(q + dq, l + dl) · t``
(docs/concepts.md#calibration-the-measurement-model) (and, for pose data, the orientation ``R_B R(0,n+1) R_t``); the
identification Jacobian is the exact derivative of the symbolic model. The
functions live in :mod:`kinerr.analysis.calibration`; this module gathers
them for users:

>>> import kinerr
>>> from kinerr import calibration
>>> model = kinerr.derive_model(kinerr.load_robot("fanuc-lr-mate-100ib"))
>>> poses = calibration.random_poses(model, 50, calibration.pose_limits(model.robot), seed=0)
>>> result = calibration.identifiability(model, poses, target=[10.0, 20.0, 30.0])
>>> result.rank, sorted(d.name for d in result.unidentifiable)
(15, ['dl0', 'dl4', 'dq1', 'dq5'])
"""

from .analysis.calibration import (
    Calibration,
    CalibrationRun,
    Compensation,
    Identifiability,
    Measurements,
    PosePlan,
    SimulatedData,
    calibrate,
    compensate,
    identifiability,
    identify,
    measurements_csv,
    plan_poses,
    pose_limits,
    prior_sigmas,
    random_poses,
    read_measurements,
    read_poses,
    register,
    simulate,
    split,
)

__all__ = [
    "Calibration",
    "CalibrationRun",
    "Compensation",
    "Identifiability",
    "Measurements",
    "PosePlan",
    "SimulatedData",
    "calibrate",
    "compensate",
    "identifiability",
    "identify",
    "measurements_csv",
    "plan_poses",
    "pose_limits",
    "prior_sigmas",
    "random_poses",
    "read_measurements",
    "read_poses",
    "register",
    "simulate",
    "split",
]
