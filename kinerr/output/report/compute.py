"""Every part of a report computed: :func:`make_report`."""

from __future__ import annotations

import re

import numpy as np

from kinerr.analysis import (
    JointTrajectory,
    SensitivityAnalysis,
    SensitivityEvaluator,
    Tolerances,
    evaluate_trajectory,
    first_order_model,
    monte_carlo,
    sensitivity_analysis,
)
from kinerr.analysis.error_map import ErrorMap, error_map
from kinerr.analysis.trajectory import trajectory_torques
from kinerr.display import recursive_form
from kinerr.errors import KinerrError
from kinerr.numeric import Inputs, analyze, analyze_dynamics, dynamics_evaluator_of, error_symbols, evaluator_of
from kinerr.numeric.frames import chain_frames
from kinerr.symbolic import KinematicModel, derive_dynamics

from .content import Report, model_equations
from .markup import number


def make_report(
    model: KinematicModel,
    inputs: Inputs,
    tolerances: Tolerances | None,
    samples: int,
    seed: int,
    trajectory: JointTrajectory | None,
    equation_form: str = "recursive",
    progress=None,
    calibration: dict | None = None,
    map_joints: tuple[int, int] | None = None,
    stage=None,
) -> Report:
    """Compute every part of the report of ``model``, for :func:`report_html`.

    Parameters
    ----------
    model : KinematicModel
        The derived model (:func:`kinerr.derive_model`); derived with gravity,
        the dynamics section uses it too.
    inputs : Inputs
        The example: joint values ``q, qd, qdd`` (deg, deg/s, deg/s^2 for a
        revolute joint; mm, mm/s, mm/s^2 for a prismatic one), the parameters
        (mm, deg), the errors (mm, deg) and gravity ``g`` (mm/s^2, along ``-z``
        of frame ``{0}``). Every section but the trajectory is at the example.
    tolerances : Tolerances or None
        The tolerance of each error (mm, deg); None or all zero: no Monte
        Carlo tolerance analysis (the section says so).
    samples : int
        Monte Carlo samples of the tolerance analysis.
    seed : int
        Seed of the Monte Carlo samples: the same seed, the same report.
    trajectory : JointTrajectory or None
        Joint values over time (s) for the trajectory section (and, for a
        robot with inertial data, the torques along it); None: no trajectory.
    equation_form : {"recursive", "compact", "full"}
        The equations as the recursive form only (fast: milliseconds), or also
        in the closed compact sigma form (seconds to minutes for a 6-joint
        robot) or in full (:mod:`~kinerr.output.report.equations`).
    progress : callable or None
        Called by the Monte Carlo analysis as samples are done
        (:func:`kinerr.analysis.monte_carlo`).
    calibration : dict or None
        A saved calibration result, checked by
        :func:`~kinerr.output.calibration_report.calibration_result_from_dict`,
        of the same errors as the model; None: no calibration section.
    map_joints : (int, int) or None
        The two joints (numbered from 1) of the map of ``|delta position|``
        (robots of two joints or more); None: those of
        :func:`kinerr.analysis.error_map.mapped_joints`.
    stage : callable or None
        Called with the name of each part (``"sensitivity"``, ``"picture"``,
        ...) as its computation starts, for progress lines.

    Returns
    -------
    Report
        The example's nominal, real and delta in frame ``{0}``, the
        sensitivity ranking, the tolerance statistics, the trajectory, the
        equations, the recursive form, the picture of the robot (drawn with
        the default factor of :func:`kinerr.numeric.frames.chain_frames`), the
        error map, the plots as PNG bytes; for a robot with inertial data the
        joint torques (N m, N for a prismatic joint) at ``inputs``
        (:func:`kinerr.numeric.analyze_dynamics`, gravity ``inputs.g``) and
        along ``trajectory`` (:func:`kinerr.analysis.trajectory.trajectory_torques`).

    Raises
    ------
    KinerrError
        The calibration result's errors are not the model's (names or order);
        ``map_joints`` are not two different joints from 1 to n; ``samples``
        or ``seed`` are out of range (:func:`kinerr.analysis.tolerance.check_sampling`).
    """
    from .. import plots  # matplotlib, imported only for reports and trajectories

    if calibration is not None:
        _check_calibration_errors(model, calibration)
    step = stage or (lambda _name: None)
    step("sensitivity at the example")
    evaluator = evaluator_of(model)
    sensitivity_evaluator = SensitivityEvaluator(first_order_model(model), evaluator)
    analysis = analyze(model, inputs, evaluator)
    sensitivity = sensitivity_analysis(model, inputs, evaluator, sensitivity_evaluator)
    figures = {"sensitivity_v": _sensitivity_png(plots, model, sensitivity)}
    step("picture of the robot")
    picture = _picture(model, inputs, figures)
    step("map of |delta position|")
    workspace_map = _error_map(plots, model, inputs, map_joints, figures)
    tolerance = None
    if tolerances is not None and tolerances.any:
        step(f"tolerance analysis ({samples:,} samples)")
        tolerance = monte_carlo(model, inputs, tolerances, samples, seed, evaluator, sensitivity_evaluator, progress)
        figures["tolerance"] = plots.tolerance_png(tolerance)
    trajectory_result = None
    if trajectory is not None:
        step("trajectory")
        trajectory_result = evaluate_trajectory(model, trajectory, inputs, evaluator, sensitivity_evaluator)
        figures["delta_norms"] = plots.delta_norms_png(trajectory_result)
        figures["contributions"] = plots.contributions_png(trajectory_result)
    step("recursive form" + (" and dynamics" if model.robot.has_inertial_data else ""))
    recursive, dynamics, torques = _dynamics_parts(plots, model, inputs, trajectory, figures)
    if calibration is not None:
        step("calibration plots")
        _calibration_plots(plots, model, calibration, figures)
    if equation_form != "recursive":
        step(f"equations ({equation_form} form)")
    equations = model_equations(model, equation_form)
    return Report(
        model=model,
        inputs=inputs,
        equations=equations,
        equation_form=equation_form,
        analysis=analysis,
        sensitivity=sensitivity,
        tolerance=tolerance,
        trajectory=trajectory_result,
        plots=figures,
        calibration=calibration,
        dynamics=dynamics,
        torques=torques,
        recursive=recursive,
        picture=picture,
        error_map=workspace_map,
    )


def _check_calibration_errors(model: KinematicModel, calibration: dict) -> None:
    """Refuse a calibration result whose errors are not the model's, in its order."""
    expected = [e.name for e in error_symbols(model)]
    names = list(calibration["errors"])
    # joint compliances c<i> and scale errors s<i> (calibrate --compliance / --scale-errors) come after them
    extra = names[len(expected) :]
    if names[: len(expected)] != expected or not all(re.fullmatch(r"[cs][0-9]+", name) for name in extra):
        raise KinerrError(
            f"the calibration result's errors ({', '.join(calibration['errors'])}) are not the model's "
            f"({', '.join(expected)})"
        )


def _sensitivity_png(plots, model: KinematicModel, sensitivity: SensitivityAnalysis) -> bytes:
    """The bar chart of each error's contribution to ``|delta v|`` at the example."""
    return plots.sensitivity_png(
        [e.name for e in sensitivity.errors],
        np.linalg.norm(sensitivity.contributions["v"], axis=0),
        "v",
        f"{model.robot.title}: contributions to |delta v| at the example",
    )


def _picture(model: KinematicModel, inputs: Inputs, figures: dict):
    """The robot at the example, nominal and real; its PNG into ``figures["robot"]``."""
    from ..robot_figure import figure_png, robot_figure

    frames = chain_frames(model, inputs)
    q = ", ".join(number(v) for v in inputs.q)
    unit = "deg" if all(model.robot.joint_is_revolute()) else "deg or mm"
    picture = robot_figure(frames, f"{model.robot.title} at the example, q = {q} ({unit})", real=True)
    figures["robot"] = figure_png(picture)
    return picture


def _error_map(plots, model: KinematicModel, inputs: Inputs, map_joints, figures: dict) -> ErrorMap | None:
    """The map of ``|delta position|`` over two joints (robots of two joints or
    more, else None); its PNG into ``figures["error_map"]``."""
    if model.robot.n < 2:
        return None
    workspace_map = error_map(model, inputs, map_joints)
    i, j = workspace_map.joints
    figures["error_map"] = plots.error_map_png(
        workspace_map, f"{model.robot.title}: |delta position| over q{i} and q{j}, other joints at the example"
    )
    return workspace_map


def _dynamics_parts(plots, model: KinematicModel, inputs: Inputs, trajectory, figures: dict) -> tuple:
    """``(recursive forms, torques at the example, torques along the trajectory)``:
    the recursive form of the kinematic model, then for a robot with inertial
    data that of the torques, the torques at ``inputs`` and along ``trajectory``
    (if given; its plot into ``figures["torques"]``). Without inertial data:
    the kinematic recursive form alone, None, None."""
    recursive = [recursive_form(model)]
    dynamics = torques = None
    if model.robot.has_inertial_data:
        dynamic_model = derive_dynamics(model.robot, model if model.gravity else None)
        recursive.append(recursive_form(dynamic_model))
        dynamics_evaluator = dynamics_evaluator_of(dynamic_model)
        dynamics = analyze_dynamics(dynamic_model, inputs, dynamics_evaluator)
        if trajectory is not None:
            torques = trajectory_torques(dynamic_model, trajectory, inputs, dynamics_evaluator)
            figures["torques"] = plots.torques_png(torques)
    return tuple(recursive), dynamics, torques


def _calibration_plots(plots, model: KinematicModel, calibration: dict, figures: dict) -> None:
    """The residual distance per pose, before and after calibration, their
    histogram after, and (where the result has them) the residuals per axis,
    position and orientation, into ``figures``."""
    residuals, rows = calibration["residuals"], calibration["rows"]
    figures["calibration_residuals"] = plots.calibration_residuals_png(
        residuals, rows, f"{model.robot.title}: residual distance per pose, before and after calibration"
    )
    figures["calibration_histogram"] = plots.calibration_histogram_png(
        residuals, f"{model.robot.title}: residual distances after calibration"
    )
    if "residual_vectors" in calibration:
        figures["calibration_axes"] = plots.calibration_axes_png(
            calibration["residual_vectors"],
            rows,
            f"{model.robot.title}: position residual per axis (instrument frame), before and after calibration",
        )
    if "orientation_residuals" in calibration:
        figures["calibration_orientation"] = plots.calibration_axes_png(
            calibration["orientation_residuals"],
            rows,
            f"{model.robot.title}: orientation residual per axis (target frame), before and after calibration",
            unit="deg",
            labels=("rx", "ry", "rz"),
        )
