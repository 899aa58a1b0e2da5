"""Layer 5, analyses beyond one configuration.

Error sensitivity (the symbolic first-order model, ranked contributions),
tolerance analysis (Monte Carlo and the first-order worst case) and
trajectories (profiles, splines, nominal, real and delta along a path).

Imports: every layer below: :mod:`kinerr.errors`, :mod:`kinerr.robot`,
:mod:`kinerr.symbolic`, :mod:`kinerr.numeric`, :mod:`kinerr.display`.
"""

from .sensitivity import (
    FirstOrderModel,
    SensitivityAnalysis,
    SensitivityEvaluator,
    error_values,
    first_order_model,
    sensitivity_analysis,
)
from .tolerance import (
    NORMAL_BOUND_SIGMAS,
    Distribution,
    Statistics,
    Tolerance,
    ToleranceAnalysis,
    Tolerances,
    model_tolerances,
    monte_carlo,
    sample_errors,
    tolerance_from_entry,
    worst_case_bounds,
)
from .trajectory import (
    JointTrajectory,
    Profile,
    TrajectoryResult,
    contributions_csv,
    evaluate_trajectory,
    read_trajectory_csv,
    results_csv,
    spline_derivatives,
    trajectory_from_csv_text,
    waypoint_trajectory,
    waypoints_from_text,
)

__all__ = [
    "NORMAL_BOUND_SIGMAS",
    "Distribution",
    "FirstOrderModel",
    "JointTrajectory",
    "Profile",
    "SensitivityAnalysis",
    "SensitivityEvaluator",
    "Statistics",
    "Tolerance",
    "ToleranceAnalysis",
    "Tolerances",
    "TrajectoryResult",
    "contributions_csv",
    "error_values",
    "evaluate_trajectory",
    "first_order_model",
    "model_tolerances",
    "monte_carlo",
    "read_trajectory_csv",
    "results_csv",
    "sample_errors",
    "sensitivity_analysis",
    "spline_derivatives",
    "tolerance_from_entry",
    "trajectory_from_csv_text",
    "waypoint_trajectory",
    "waypoints_from_text",
    "worst_case_bounds",
]
