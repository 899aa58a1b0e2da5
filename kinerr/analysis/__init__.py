"""Layer 5, analyses beyond one configuration.

Calibration (the measurement model, identifiability, identification),
error sensitivity (the symbolic first-order model, ranked contributions),
tolerance analysis (Monte Carlo and the first-order worst case), both also
for the joint torques (:mod:`kinerr.analysis.torque_errors`), and
trajectories (profiles, splines, nominal, real and delta along a path).

The names are imported on first use (:mod:`kinerr._lazy`): a command that needs one
analysis does not load the others (``kinerr analyze`` none of them).

Imports: every layer below: :mod:`kinerr.errors`, :mod:`kinerr.robot`,
:mod:`kinerr.symbolic`, :mod:`kinerr.numeric`, :mod:`kinerr.display`.
"""

from kinerr._lazy import lazy_exports

#: Where each name lives (imported on first use: kinerr._lazy).
_EXPORTS = {
    "Calibration": "kinerr.analysis.calibration",
    "Dependency": "kinerr.analysis.calibration",
    "FRAME_UNKNOWNS": "kinerr.analysis.calibration",
    "Identifiability": "kinerr.analysis.calibration",
    "LOSSES": "kinerr.analysis.calibration",
    "MeasurementModel": "kinerr.analysis.calibration",
    "SimulatedData": "kinerr.analysis.calibration",
    "corrected_base_frame": "kinerr.analysis.calibration",
    "identifiability": "kinerr.analysis.calibration",
    "identify": "kinerr.analysis.calibration",
    "measurement_jacobian": "kinerr.analysis.calibration",
    "measurement_model": "kinerr.analysis.calibration",
    "predict": "kinerr.analysis.calibration",
    "random_poses": "kinerr.analysis.calibration",
    "register": "kinerr.analysis.calibration",
    "rotation_exp": "kinerr.analysis.calibration",
    "simulate": "kinerr.analysis.calibration",
    "unknown_names": "kinerr.analysis.calibration",
    "unknown_units": "kinerr.analysis.calibration",
    "FirstOrderModel": "kinerr.analysis.sensitivity",
    "SensitivityAnalysis": "kinerr.analysis.sensitivity",
    "SensitivityEvaluator": "kinerr.analysis.sensitivity",
    "compile_derivatives": "kinerr.analysis.sensitivity",
    "derivatives_at_zero": "kinerr.analysis.sensitivity",
    "error_values": "kinerr.analysis.sensitivity",
    "first_order_model": "kinerr.analysis.sensitivity",
    "sensitivity_analysis": "kinerr.analysis.sensitivity",
    "ToleranceAnalysis": "kinerr.analysis.tolerance",
    "check_sampling": "kinerr.analysis.tolerance",
    "monte_carlo": "kinerr.analysis.tolerance",
    "worst_case_bounds": "kinerr.analysis.tolerance",
    "sample_errors": "kinerr.analysis.tolerance.sampling",
    "Statistics": "kinerr.analysis.tolerance.statistics",
    "Distribution": "kinerr.analysis.tolerance.tolerances",
    "NORMAL_BOUND_SIGMAS": "kinerr.analysis.tolerance.tolerances",
    "Tolerance": "kinerr.analysis.tolerance.tolerances",
    "Tolerances": "kinerr.analysis.tolerance.tolerances",
    "model_tolerances": "kinerr.analysis.tolerance.tolerances",
    "tolerance_from_entry": "kinerr.analysis.tolerance.tolerances",
    "MAX_TORQUE_NUMBERS": "kinerr.analysis.torque_errors",
    "TorqueFirstOrder": "kinerr.analysis.torque_errors",
    "TorqueSensitivity": "kinerr.analysis.torque_errors",
    "TorqueSensitivityEvaluator": "kinerr.analysis.torque_errors",
    "TorqueToleranceAnalysis": "kinerr.analysis.torque_errors",
    "torque_deltas": "kinerr.analysis.torque_errors",
    "torque_first_order": "kinerr.analysis.torque_errors",
    "torque_monte_carlo": "kinerr.analysis.torque_errors",
    "torque_sensitivity": "kinerr.analysis.torque_errors",
    "torque_unit": "kinerr.analysis.torque_errors",
    "JointTrajectory": "kinerr.analysis.trajectory",
    "Profile": "kinerr.analysis.trajectory",
    "TrajectoryResult": "kinerr.analysis.trajectory",
    "contributions_csv": "kinerr.analysis.trajectory",
    "contributions_csv_blocks": "kinerr.analysis.trajectory",
    "evaluate_trajectory": "kinerr.analysis.trajectory",
    "joint_samples_from_csv_text": "kinerr.analysis.trajectory",
    "joint_trajectory_csv": "kinerr.analysis.trajectory",
    "read_joint_samples": "kinerr.analysis.trajectory",
    "read_trajectory_csv": "kinerr.analysis.trajectory",
    "results_csv": "kinerr.analysis.trajectory",
    "results_csv_blocks": "kinerr.analysis.trajectory",
    "spline_derivatives": "kinerr.analysis.trajectory",
    "trajectory_from_csv_text": "kinerr.analysis.trajectory",
    "waypoint_trajectory": "kinerr.analysis.trajectory",
    "waypoints_from_text": "kinerr.analysis.trajectory",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
