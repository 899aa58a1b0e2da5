"""Plain-text tables of the sensitivity, tolerance and trajectory analyses
(presentation only, no computing)."""

from __future__ import annotations

import numpy as np

from kinerr.analysis import (
    NORMAL_BOUND_SIGMAS,
    SensitivityAnalysis,
    ToleranceAnalysis,
    TorqueSensitivity,
    TorqueToleranceAnalysis,
    TrajectoryResult,
)
from kinerr.numeric import DELTA_QUANTITIES, DELTA_UNITS, LABELS
from kinerr.robot import Robot
from kinerr.units import MM_PER_M


def _values(values) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def _configuration(inputs) -> list[str]:
    return [
        f"  q   = {_values(inputs.q)}  (deg | mm)",
        f"  qd  = {_values(inputs.qd)}  (deg/s | mm/s)",
        f"  qdd = {_values(inputs.qdd)}  (deg/s^2 | mm/s^2)",
    ]


def sensitivity_table(analysis: SensitivityAnalysis, title: str, top: int | None = None) -> str:
    """For each quantity, the errors ranked by ``|S_j e_j|``, then the linear
    prediction, the exact delta and their difference."""
    lines = [
        f"{title}: first-order error model, end effector in frame {{0}}",
        *_configuration(analysis.inputs),
        "  errors: " + ", ".join(f"{e.name} = {v:g} {e.unit}" for e, v in zip(analysis.errors, analysis.values)),
        "  delta = nominal - real ~ sum_j S_j e_j,  S_j = d(delta)/d(e_j) at e = 0",
        "",
    ]
    contributions, linear, difference = analysis.contributions, analysis.linear, analysis.difference
    header = f"{'rank':>4}  {'error':<8}{'value':>10}  {'unit':<5}{'x':>15}{'y':>15}{'z':>15}{'|S_j e_j|':>15}"
    for name in DELTA_QUANTITIES:
        unit = DELTA_UNITS[name]
        lines += [f"{LABELS[name]} ({unit}): contributions S_j e_j, largest first", header, "-" * len(header)]
        ranking = analysis.ranking(name)
        for rank, j in enumerate(ranking[:top] if top else ranking, start=1):
            e, c = analysis.errors[j], contributions[name][:, j]
            lines.append(
                f"{rank:>4}  {e.name:<8}{analysis.values[j]:>10g}  {e.unit:<5}"
                + "".join(f"{x:>15.6f}" for x in c)
                + f"{np.linalg.norm(c):>15.6f}"
            )
        lines.append("-" * len(header))
        for label, vec in (
            ("linear prediction", linear[name]),
            ("exact delta", analysis.exact[name]),
            ("exact - linear", difference[name]),
        ):
            lines.append(f"      {label:<23}" + "".join(f"{x:>15.6f}" for x in vec) + f"{np.linalg.norm(vec):>15.6f}")
        lines.append("")
    lines.append("orientation: rotation vector theta of R_nominal R_real^T = exp([theta]x), deg")
    return "\n".join(lines)


def _sampling(analysis) -> list[str]:
    """The lines of a Monte Carlo analysis's samples, seed and tolerances, then a blank one."""
    return [
        f"  {analysis.samples} samples, seed {analysis.seed}",
        "  tolerances: " + ", ".join(f"{name} {tolerance}" for name, tolerance, _ in analysis.tolerances.given()),
        "",
    ]


def _ratio(bound: float, largest: float) -> str:
    """The worst case over the largest sample (``wc/max``), 8 wide; ``-`` if that is 0."""
    return f"{bound / largest:>8.3f}" if largest > 0 else f"{'-':>8}"


def _worst_case_note(formula: str, tolerances) -> str:
    """The footnote of a tolerance table: what its worst case is."""
    normal = "" if tolerances.strict else f" or {NORMAL_BOUND_SIGMAS:g} sigma_j (normal tolerances: not a strict bound)"
    return f"worst case: {formula}, first-order model, h_j = the bound t_j{normal}"


def tolerance_table(analysis: ToleranceAnalysis, title: str) -> str:
    """Tolerances, then statistics of ``|delta|`` beside the first-order worst case."""
    lines = [
        f"{title}: Monte Carlo tolerance analysis, end effector in frame {{0}}",
        *_configuration(analysis.inputs),
        *_sampling(analysis),
    ]
    header = (
        f"{'|delta|':<24}{'unit':<9}{'mean':>12}{'std':>12}{'p95':>12}{'p99':>12}{'max':>12}"
        f"{'worst case':>13}{'wc/max':>8}"
    )
    lines += [header, "-" * len(header)]
    for name in DELTA_QUANTITIES:
        s, bound = analysis.statistics[name], analysis.worst_case[name]
        lines.append(
            f"{LABELS[name]:<24}{DELTA_UNITS[name]:<9}{s.mean:>12.6g}{s.std:>12.6g}{s.p95:>12.6g}"
            f"{s.p99:>12.6g}{s.max:>12.6g}{bound:>13.6g}{_ratio(bound, s.max)}"
        )
    lines.append("-" * len(header))
    lines.append(_worst_case_note("|| sum_j |S_j| h_j ||", analysis.tolerances))
    lines.append("delta = nominal - real; orientation: rotation angle of R_nominal^T R_real")
    return "\n".join(lines)


def _torque_heading(robot: Robot, inputs, payload, what: str) -> list[str]:
    lines = [
        f"{robot.title} ({robot.name}): {what}, gravity {inputs.g / MM_PER_M:g} m/s^2 along -z of {{0}}",
        *_configuration(inputs),
    ]
    if payload is not None:
        mass, *com = payload
        lines.append(f"  payload: {mass:g} kg at {_values(com)} mm in {{{robot.n + 1}}}")
    return lines


def torque_sensitivity_table(analysis: TorqueSensitivity, robot: Robot, top: int | None = None) -> str:
    """For each joint torque, the errors ranked by ``|S_ij e_j|`` (then by
    ``|S_ij|``), then the linear prediction, the exact delta and their difference."""
    lines = [
        *_torque_heading(robot, analysis.inputs, analysis.payload, "first-order error model of the joint torques"),
        "  errors: " + ", ".join(f"{e.name} = {v:g} {e.unit}" for e, v in zip(analysis.errors, analysis.values)),
        "  delta tau = tau_nominal - tau_real ~ sum_j S_ij e_j,  S_ij = d(delta tau_i)/d(e_j) at e = 0",
        "",
    ]
    contributions = analysis.contributions
    for i, unit in enumerate(analysis.units):
        header = (
            f"{'rank':>4}  {'error':<8}{'value':>10}  {'unit':<5}{'S_ij (' + unit + ' per unit)':>22}"
            f"{'S_ij e_j (' + unit + ')':>20}"
        )
        lines += [
            f"tau{i + 1} ({unit}): nominal {analysis.nominal[i]:.6f}, contributions S_ij e_j, largest first",
            header,
            "-" * len(header),
        ]
        ranking = analysis.ranking(i)
        for rank, j in enumerate(ranking[:top] if top else ranking, start=1):
            e = analysis.errors[j]
            lines.append(
                f"{rank:>4}  {e.name:<8}{analysis.values[j]:>10g}  {e.unit:<5}"
                f"{analysis.sensitivity[i, j]:>22.6g}{contributions[i, j]:>20.6g}"
            )
        lines.append("-" * len(header))
        for label, value in (
            ("linear prediction", analysis.linear[i]),
            ("exact delta", analysis.exact[i]),
            ("exact - linear", analysis.difference[i]),
        ):
            lines.append(f"      {label:<23}{'':>22}{value:>20.6g}")
        lines.append("")
    lines.append("S_ij per unit of the error: N m (N for a prismatic joint) per deg or mm")
    return "\n".join(lines)


def torque_tolerance_table(analysis: TorqueToleranceAnalysis, robot: Robot) -> str:
    """Tolerances, then per joint statistics of ``|delta tau_i|`` beside the first-order worst case."""
    lines = [
        *_torque_heading(robot, analysis.inputs, analysis.payload, "Monte Carlo tolerance analysis, joint torques"),
        *_sampling(analysis),
    ]
    header = (
        f"{'|delta tau|':<12}{'unit':<5}{'nominal':>12}{'mean':>12}{'std':>12}{'p95':>12}{'p99':>12}{'max':>12}"
        f"{'worst case':>13}{'wc/max':>8}"
    )
    lines += [header, "-" * len(header)]
    for i, (unit, s) in enumerate(zip(analysis.units, analysis.statistics)):
        bound = float(analysis.worst_case[i])
        lines.append(
            f"{'tau' + str(i + 1):<12}{unit:<5}{analysis.nominal[i]:>12.6g}{s.mean:>12.6g}{s.std:>12.6g}"
            f"{s.p95:>12.6g}{s.p99:>12.6g}{s.max:>12.6g}{bound:>13.6g}{_ratio(bound, s.max)}"
        )
    lines.append("-" * len(header))
    lines.append(_worst_case_note("sum_j |S_ij| h_j", analysis.tolerances))
    lines.append("delta tau = tau_nominal - tau_real; N m for revolute joints, N for prismatic ones")
    return "\n".join(lines)


def trajectory_table(result: TrajectoryResult, count: int = 3) -> str:
    """Per quantity: the largest ``|delta|``, when, the RMS, and the top error sources."""
    tr = result.trajectory
    summary = result.summary(count)
    lines = [
        f"{result.title} ({result.robot}): trajectory of {len(tr)} samples, t = {tr.t[0]:g} .. {tr.t[-1]:g} s",
        f"  {tr.source}",
        "  errors: " + ", ".join(f"{e.name} = {v:g} {e.unit}" for e, v in zip(result.errors, result.values)),
        "",
    ]
    header = f"{'|delta|':<24}{'unit':<9}{'max':>12}{'at t (s)':>10}{'rms':>12}   top sources (max |S_j e_j|)"
    lines += [header, "-" * len(header)]
    for name in DELTA_QUANTITIES:
        s = summary[name]
        sources = ", ".join(f"{x['error']} ({x['max_contribution']:.4g})" for x in s["top_sources"])
        lines.append(
            f"{LABELS[name]:<24}{DELTA_UNITS[name]:<9}{s['max']:>12.6g}{s['t_at_max']:>10.4g}"
            f"{s['rms']:>12.6g}   {sources}"
        )
    lines.append("-" * len(header))
    lines.append("delta = nominal - real")
    return "\n".join(lines)
