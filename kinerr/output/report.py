"""One self-contained HTML report of a robot's error analysis.

:func:`make_report` computes everything a report shows (the example's
nominal, real and delta; the first-order sensitivity ranking; the Monte Carlo
tolerance statistics; a picture of the robot at the example, nominal and real
(:mod:`kinerr.output.robot_figure`); a map of ``|delta position|`` over two joints'
ranges (:func:`kinerr.analysis.error_map.error_map`); a trajectory with its plots; for a robot with inertial
data, the joint torques nominal, real and delta at the example and along the
trajectory; optionally a calibration result,
:mod:`kinerr.output.calibration_report`); :func:`report_html` turns
it into one HTML file that needs no network to view: the equations are
MathML (SymPy's presentation printer, rendered natively by browsers), the
plots are PNG images embedded as ``data:`` URIs, the style sheet is inline.
The only script is the interactive 3D view of the robot (plotly.js, inline
once, with a static PNG of the same picture beside it); ``interactive=False``
writes a page without any script.

The equations are the base-frame position, rotation, v, w, vd, wd of the
tool, either in the compact sigma form of :mod:`kinerr.display.compact`
(docs/concepts.md#the-compact-sigma-form), or in full.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import sympy
from sympy.printing.mathml import mathml

from kinerr.analysis import (
    JointTrajectory,
    SensitivityAnalysis,
    SensitivityEvaluator,
    ToleranceAnalysis,
    Tolerances,
    TrajectoryResult,
    evaluate_trajectory,
    first_order_model,
    monte_carlo,
    sensitivity_analysis,
)
from kinerr.analysis.calibration.workflow import OUTLIER_FACTOR
from kinerr.analysis.error_map import ErrorMap, error_map
from kinerr.analysis.trajectory import TrajectoryTorques, trajectory_torques
from kinerr.display import RecursiveForm, compact_form, recursive_form
from kinerr.errors import KinerrError
from kinerr.numeric import (
    DELTA_QUANTITIES,
    DELTA_UNITS,
    LABELS,
    UNITS,
    Analysis,
    DynamicsAnalysis,
    DynamicsEvaluator,
    Evaluator,
    Inputs,
    analyze,
    analyze_dynamics,
    error_symbols,
)
from kinerr.numeric.frames import chain_frames
from kinerr.robot import JointType, to_sympy
from kinerr.symbolic import QUANTITIES, KinematicModel, derive_dynamics
from kinerr.units import MM_PER_M

if TYPE_CHECKING:
    from .robot_figure import RobotFigure

#: Rows of the sensitivity ranking shown per quantity.
RANKING_ROWS = 10

#: Longest full expression (characters of its plain text) shown as MathML; longer
#: ones are named with their length (``kinerr derive`` prints them).
MAX_FULL_CHARACTERS = 20_000


@dataclass(frozen=True)
class Equation:
    """One base-frame quantity's equations: ``components`` as (label, expression)
    and, in the compact form, the ``where`` definitions as (name, expression)."""

    quantity: str
    components: tuple
    where: tuple


@dataclass(frozen=True)
class Report:
    """Everything a report shows, computed."""

    model: KinematicModel
    inputs: Inputs
    equations: tuple
    equation_form: str
    analysis: Analysis
    sensitivity: SensitivityAnalysis
    tolerance: ToleranceAnalysis | None
    trajectory: TrajectoryResult | None
    plots: dict  # name -> PNG bytes
    calibration: dict | None = None  # a checked saved calibration result, or None
    dynamics: DynamicsAnalysis | None = None  # the torques at the example (robots with inertial data)
    torques: TrajectoryTorques | None = None  # the torques along the trajectory (idem)
    recursive: tuple = ()  # RecursiveForm of the kinematic model, then of the torques (robots with inertial data)
    picture: RobotFigure | None = None  # the robot at the example, nominal and real (deviations x K)
    error_map: ErrorMap | None = None  # |delta position| over two joints' ranges (robots of 2 joints or more)


_SYMBOL_LABELS = {
    "position": ("p", ""),
    "rotation": ("R", ""),
    "v": ("v", ""),
    "omega": ("ω", ""),
    "v_dot": ("v", "\u0307"),
    "omega_dot": ("ω", "\u0307"),
}


def _display_symbols(expr: sympy.Basic) -> sympy.Basic:
    """``q_dot_1`` -> ``q̇1``, ``q_ddot_1`` -> ``q̈1`` for printing (names only)."""
    mapping = {}
    for s in expr.free_symbols:
        m = re.fullmatch(r"q_(dot|ddot)_(\d+)", s.name)
        if m:
            mapping[s] = sympy.Symbol(("q\u0307" if m.group(1) == "dot" else "q\u0308") + "_" + m.group(2))
    return expr.xreplace(mapping) if mapping else expr


def model_equations(model: KinematicModel, form: str) -> tuple:
    """The base-frame equations, ``form`` ``"compact"`` (sigma form) or ``"full"``."""
    out = []
    for name in QUANTITIES:
        labels = [f"{a + 1}{b + 1}" for a in range(3) for b in range(3)] if name == "rotation" else ["x", "y", "z"]
        if form == "compact":
            cf = compact_form(model.sympy(name))
            entries, where = list(cf.expr), tuple(cf.where)
        else:
            entries, where = list(model.frame0[name]), ()
        out.append(Equation(name, tuple(zip(labels, entries)), where))
    return tuple(out)


def make_report(
    model: KinematicModel,
    inputs: Inputs,
    tolerances: Tolerances | None,
    samples: int,
    seed: int,
    trajectory: JointTrajectory | None,
    equation_form: str = "compact",
    progress=None,
    calibration: dict | None = None,
    map_joints: tuple[int, int] | None = None,
) -> Report:
    """Compute every part of the report (``tolerances`` None or all zero: no
    tolerance section; ``trajectory`` None: no trajectory section; ``calibration``
    a saved calibration result, checked by
    :func:`~kinerr.output.calibration_report.calibration_result_from_dict`, or
    None: no calibration section). A robot with inertial data gets a dynamics
    section (:func:`kinerr.numeric.analyze_dynamics` at ``inputs``, gravity
    ``inputs.g``; :func:`kinerr.analysis.trajectory.trajectory_torques` along
    ``trajectory``); one without, none. The picture of the robot is drawn at
    ``inputs`` with the default factor of :func:`kinerr.numeric.frames.chain_frames`;
    the error map (robots of two joints or more) is over ``map_joints`` (numbered
    from 1; default :func:`kinerr.analysis.error_map.mapped_joints`)."""
    from . import plots  # matplotlib, imported only for reports and trajectories
    from .robot_figure import figure_png, robot_figure

    if calibration is not None:
        expected = [e.name for e in error_symbols(model)]
        if list(calibration["errors"]) != expected:
            raise KinerrError(
                f"the calibration result's errors ({', '.join(calibration['errors'])}) are not the model's "
                f"({', '.join(expected)})"
            )
    evaluator = Evaluator(model)
    sensitivity_evaluator = SensitivityEvaluator(first_order_model(model), evaluator)
    analysis = analyze(model, inputs, evaluator)
    sensitivity = sensitivity_analysis(model, inputs, evaluator, sensitivity_evaluator)
    names = [e.name for e in sensitivity.errors]
    figures = {
        "sensitivity_v": plots.sensitivity_png(
            names,
            np.linalg.norm(sensitivity.contributions["v"], axis=0),
            "v",
            f"{model.robot.title}: contributions to |delta v| at the example",
        )
    }
    frames = chain_frames(model, inputs)
    q = ", ".join(_number(v) for v in inputs.q)
    unit = "deg" if all(model.robot.joint_is_revolute()) else "deg or mm"
    picture = robot_figure(frames, f"{model.robot.title} at the example, q = {q} ({unit})", real=True)
    figures["robot"] = figure_png(picture)
    workspace_map = None
    if model.robot.n >= 2:
        workspace_map = error_map(model, inputs, map_joints)
        i, j = workspace_map.joints
        figures["error_map"] = plots.error_map_png(
            workspace_map, f"{model.robot.title}: |delta position| over q{i} and q{j}, other joints at the example"
        )
    tolerance = None
    if tolerances is not None and tolerances.any:
        tolerance = monte_carlo(model, inputs, tolerances, samples, seed, evaluator, sensitivity_evaluator, progress)
        figures["tolerance"] = plots.tolerance_png(tolerance)
    trajectory_result = None
    if trajectory is not None:
        trajectory_result = evaluate_trajectory(model, trajectory, inputs, evaluator, sensitivity_evaluator)
        figures["delta_norms"] = plots.delta_norms_png(trajectory_result)
        figures["contributions"] = plots.contributions_png(trajectory_result)
    dynamics = torques = None
    recursive = [recursive_form(model)]
    if model.robot.has_inertial_data:
        dynamic_model = derive_dynamics(model.robot, model if model.gravity else None)
        recursive.append(recursive_form(dynamic_model))
        dynamics_evaluator = DynamicsEvaluator(dynamic_model)
        dynamics = analyze_dynamics(dynamic_model, inputs, dynamics_evaluator)
        if trajectory is not None:
            torques = trajectory_torques(dynamic_model, trajectory, inputs, dynamics_evaluator)
            figures["torques"] = plots.torques_png(torques)
    if calibration is not None:
        residuals, rows = calibration["residuals"], calibration["rows"]
        figures["calibration_residuals"] = plots.calibration_residuals_png(
            residuals, rows, f"{model.robot.title}: residual distance per pose, before and after calibration"
        )
        figures["calibration_histogram"] = plots.calibration_histogram_png(
            residuals, f"{model.robot.title}: residual distances after calibration"
        )
    return Report(
        model=model,
        inputs=inputs,
        equations=model_equations(model, equation_form),
        equation_form=equation_form,
        analysis=analysis,
        sensitivity=sensitivity,
        tolerance=tolerance,
        trajectory=trajectory_result,
        plots=figures,
        calibration=calibration,
        dynamics=dynamics,
        torques=torques,
        recursive=tuple(recursive),
        picture=picture,
        error_map=workspace_map,
    )


# ------------------------------------------------------------------ HTML

_STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 72em; padding: 0 1em;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #bbb; margin-top: 2em; } h3 { margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #f0f0f0; } td.text, th.text { text-align: left; }
.eq { overflow-x: auto; padding: 0.25em 0; } .eq math { math-style: normal; font-size: 1.1em; }
.where { margin-left: 2em; color: #333; }
img { max-width: 100%; border: 1px solid #ddd; } .note { color: #555; font-size: 0.92em; }
details summary { cursor: pointer; font-weight: bold; margin: 0.5em 0; }
"""


def _e(text) -> str:
    return html.escape(str(text))


def _number(x: float, digits: int = 6) -> str:
    return f"{x:.{digits}g}"


def _table(header: list[str], rows: list[list], text_columns: int | tuple = 1) -> str:
    """An HTML table; ``text_columns`` the number of leading text (left-aligned)
    columns, or a tuple of their indices."""
    text = set(range(text_columns)) if isinstance(text_columns, int) else set(text_columns)
    head = "".join(f'<th class="text">{_e(h)}</th>' if k in text else f"<th>{_e(h)}</th>" for k, h in enumerate(header))
    body = []
    for row in rows:
        cells = "".join(
            f'<td class="text">{_e(c)}</td>' if k in text else f"<td>{_e(c)}</td>" for k, c in enumerate(row)
        )
        body.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _math(lhs: str, expr) -> str:
    text = str(expr)
    if len(text) > MAX_FULL_CHARACTERS:
        return (
            f'<div class="eq"><math><mrow>{lhs}<mo>=</mo><mtext>(an expression of {len(text)} characters, '
            "not shown: see kinerr derive)</mtext></mrow></math></div>"
        )
    body = mathml(_display_symbols(to_sympy(expr)), printer="presentation")
    return f'<div class="eq"><math><mrow>{lhs}<mo>=</mo>{body}</mrow></math></div>'


def _lhs(quantity: str, component: str) -> str:
    letter, accent = _SYMBOL_LABELS[quantity]
    base = f"<mi>{letter}</mi>" if not accent else f'<mover accent="true"><mi>{letter}</mi><mo>{accent}</mo></mover>'
    return f"<mmultiscripts>{base}<mi>{_e(component)}</mi><none/><mprescripts/><none/><mn>0</mn></mmultiscripts>"


def _where_lhs(name: str) -> str:
    m = re.fullmatch(r"(\D+)(\d+)", name)
    return f"<msub><mi>{_e(m.group(1))}</mi><mn>{m.group(2)}</mn></msub>" if m else f"<mi>{_e(name)}</mi>"


def _image(name: str, png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<p><img id="plot-{name}" alt="{_e(alt)}" src="data:image/png;base64,{data}"></p>'


def _robot_section(report: Report) -> str:
    robot = report.model.robot
    rows = []
    for i, joint in enumerate(robot.joints, start=1):
        rows.append(
            [
                f"{i}",
                joint.type.value,
                ", ".join(str(c) for c in joint.axis),
                ", ".join(str(c) for c in joint.fixed.origin),
                ", ".join(f"{float(a) * 180 / np.pi:g}" for a in joint.fixed.rpy),
            ]
        )
    rows.append(
        [
            "tool",
            "fixed",
            "",
            ", ".join(str(c) for c in robot.tool.origin),
            ", ".join(f"{float(a) * 180 / np.pi:g}" for a in robot.tool.rpy),
        ]
    )
    tolerances = (
        dict(zip([e.name for e in report.tolerance.tolerances.errors], report.tolerance.tolerances.entries))
        if report.tolerance
        else {}
    )
    errors = [
        [
            e.name,
            e.unit,
            _number(v),
            tolerances[e.name].describe(e.unit) if e.name in tolerances and tolerances[e.name].value > 0 else "none",
        ]
        for e, v in zip(report.sensitivity.errors, report.sensitivity.values)
    ]
    types = "".join("R" if j.type is JointType.REVOLUTE else "P" for j in robot.joints)
    return "".join(
        [
            '<section id="robot"><h2>Robot</h2>',
            f"<p>{_e(robot.title)} (<code>{_e(robot.name)}</code>, from <code>{_e(robot.source)}</code>): "
            f"{robot.n} joints ({types}), error model <code>{_e(robot.error_model)}</code>.</p>",
            "<h3>Kinematic chain</h3>",
            _table(["link", "joint", "axis k_i in {i}", "origin of {i} in {i-1} (mm)", "rpy (deg)"], rows, 5),
            "<h3>Parameters</h3>",
            _table(["parameter", "nominal (mm or deg)"], [[k, _number(v)] for k, v in robot.parameters]),
            "<h3>Errors</h3>",
            _table(["error", "unit", "example value", "tolerance"], errors, 2),
            "</section>",
        ]
    )


def _equations_section(report: Report) -> str:
    form = report.equation_form
    parts = [
        '<section id="equations"><h2>Equations of the end effector in frame {0}</h2>',
        '<p class="note">Angles in radians inside the expressions, lengths in mm; every joint and '
        "length appears at its real value (q + dq, l + dl); the nominal model is the same with every "
        "error 0. "
        + (
            "Compact form: repeated subexpressions named σ<sub>k</sub> (defined under “where”), as in the seed study."
            if form == "compact"
            else "Full expressions (open each quantity)."
        )
        + "</p>",
    ]
    for eq in report.equations:
        body = "".join(_math(_lhs(eq.quantity, label), expr) for label, expr in eq.components)
        if eq.where:
            body += (
                '<p class="where">where:</p><div class="where">'
                + "".join(_math(_where_lhs(name), expr) for name, expr in eq.where)
                + "</div>"
            )
        title = f"{_e(eq.quantity)}" + (f" ({len(eq.where)} σ definitions)" if eq.where else "")
        if form == "compact":
            parts.append(f"<h3>{title}</h3>{body}")
        else:
            parts.append(f"<details><summary>{title}</summary>{body}</details>")
    parts.append("</section>")
    return "".join(parts)


def _recursive_section(report: Report) -> str:
    """The models as their recursion (``kinerr derive --form recursive``), with
    the operations each needs beside those of the closed form written out."""
    forms: tuple[RecursiveForm, ...] = report.recursive
    if not forms:
        return ""

    def what(form: RecursiveForm) -> str:
        return "joint torques" if form.quantities == ("tau",) else "end effector in {0} (all six quantities)"

    rows = [
        [
            what(f),
            f"{len(f.assignments):,}",
            f"{f.operations.multiplications:,}",
            f"{f.operations.additions:,}",
            f"{f.closed_operations.multiplications:,}",
            f"{f.closed_operations.additions:,}",
        ]
        for f in forms
    ]
    parts = [
        '<section id="recursive"><h2>Recursive form</h2>',
        "<p>The same models as their recursion, link by link: named intermediate variables, every product "
        "by 0 or 1 and every vanishing term removed (the customized symbolic model of SYMORO), as "
        "<code>kinerr derive --form recursive</code> prints it. Angles in rad, lengths in mm; "
        "s(x) = sin(x), c(x) = cos(x).</p>",
        _table(
            [
                "model",
                "assignments",
                "multiplications",
                "additions",
                "closed form written out: multiplications",
                "additions",
            ],
            rows,
        ),
    ]
    for form in forms:
        parts.append(f"<details><summary>{_e(what(form))}</summary><pre>{_e(form.to_text())}</pre></details>")
    parts.append("</section>")
    return "".join(parts)


def _example_section(report: Report) -> str:
    a = report.analysis
    inp = a.inputs
    rows = []
    for name in ("position", "v", "omega", "v_dot", "omega_dot"):
        for k, axis in enumerate("xyz"):
            rows.append(
                [
                    LABELS[name] if k == 0 else "",
                    UNITS[name] if k == 0 else "",
                    axis,
                    f"{a.nominal[name][k]:.6f}",
                    f"{a.real[name][k]:.6f}",
                    f"{a.delta[name][k]:.6f}",
                ]
            )
    config = "; ".join(
        f"{label} = [{', '.join(_number(v) for v in vec)}]"
        for label, vec in (("q", inp.q), ("qd", inp.qd), ("qdd", inp.qdd), ("dq", inp.dq))
    )
    return "".join(
        [
            '<section id="example"><h2>Example configuration: nominal, real, delta</h2>',
            f"<p>{_e(config)} (deg | mm, per s, per s²); errors: "
            f"{_e(', '.join(f'{k} = {_number(v)}' for k, v in inp.errors))}.</p>",
            _table(["quantity", "unit", "", "nominal", "real", "delta"], rows, 3),
            f"<p>Orientation error: angle of R<sub>nominal</sub><sup>T</sup> R<sub>real</sub> = "
            f"{a.delta['rotation_angle']:.6f} deg. delta = nominal − real.</p></section>",
        ]
    )


def _picture_section(report: Report, interactive: bool) -> str:
    """The robot at the example (interactive, with its PNG beside it, or the PNG
    alone) and the map of ``|delta position|``."""
    picture = report.picture
    if picture is None:
        return ""
    from .robot_figure import figure_div

    frames = picture.frames
    parts = [
        '<section id="picture"><h2>Picture of the robot</h2>',
        f"<p>The chain at the example configuration, every frame in {{0}} (mm): the origins of frames "
        f"{{0}}..{{{frames.n_frames - 1}}} joined by links (grey), the joint axes as arrows (purple), the x, y, z "
        f"of each frame (red, green, blue). The real chain (orange, dashed) has its deviations from the nominal "
        f"one drawn {_number(frames.exaggeration)} times their size: drawn origins p<sub>nom</sub> + K "
        f"(p<sub>real</sub> − p<sub>nom</sub>), K = {_number(frames.exaggeration)}; the largest deviation of "
        f"an origin is {_number(frames.largest_deviation, 4)} mm.</p>",
    ]
    alt = f"the robot at the example, {picture.caption}"
    if interactive:
        parts += [
            '<p class="note">Drag to rotate, scroll to zoom.</p>',
            figure_div(picture, "kinerr-robot"),
            "<details><summary>Static picture (PNG)</summary>",
            _image("robot", report.plots["robot"], alt),
            "</details>",
        ]
    else:
        parts.append(_image("robot", report.plots["robot"], alt))
    m = report.error_map
    if m is not None:
        i, j = m.joints
        qi, qj, worst = m.worst
        bi, bj, best = m.best
        units = m.units
        parts += [
            "<h3>Where the robot is worst: |delta position| over two joints</h3>",
            f"<p>|p<sub>nominal</sub> − p<sub>real</sub>| (mm, frame {{0}}) on a {len(m.values_i)} &times; "
            f"{len(m.values_j)} grid of q{i} ({_number(m.values_i[0])} … {_number(m.values_i[-1])} {units[0]}) "
            f"and q{j} ({_number(m.values_j[0])} … {_number(m.values_j[-1])} {units[1]}), the other joints "
            f"and the errors as in the example. Largest {_number(worst, 4)} mm at q{i} = {_number(qi)} "
            f"{units[0]}, q{j} = {_number(qj)} {units[1]}; smallest {_number(best, 4)} mm at q{i} = "
            f"{_number(bi)} {units[0]}, q{j} = {_number(bj)} {units[1]}.</p>",
            _image("error_map", report.plots["error_map"], f"|delta position| over q{i} and q{j}"),
        ]
    parts.append("</section>")
    return "".join(parts)


def _sensitivity_section(report: Report) -> str:
    s = report.sensitivity
    contributions, linear, difference = s.contributions, s.linear, s.difference
    parts = [
        '<section id="sensitivity"><h2>Sensitivity: which error matters most</h2>',
        '<p class="note">First-order model: delta ≈ Σ<sub>j</sub> S<sub>j</sub> e<sub>j</sub> with '
        "S<sub>j</sub> = ∂(nominal − real)/∂e<sub>j</sub> at e = 0 (symbolic derivatives); errors ranked "
        "by |S<sub>j</sub> e<sub>j</sub>| at the example configuration and errors.</p>",
    ]
    for name in DELTA_QUANTITIES:
        unit = DELTA_UNITS[name]
        ranking = s.ranking(name)
        rows = []
        for rank, j in enumerate(ranking[:RANKING_ROWS], start=1):
            e, c = s.errors[j], contributions[name][:, j]
            rows.append(
                [
                    str(rank),
                    e.name,
                    f"{_number(s.values[j])} {e.unit}",
                    *(f"{x:.6f}" for x in c),
                    f"{np.linalg.norm(c):.6f}",
                ]
            )
        for label, vec in (
            ("linear prediction", linear[name]),
            ("exact delta", s.exact[name]),
            ("exact − linear", difference[name]),
        ):
            rows.append(["", label, "", *(f"{x:.6f}" for x in vec), f"{np.linalg.norm(vec):.6f}"])
        more = len(ranking) - RANKING_ROWS
        parts.append(
            f"<h3>{_e(LABELS[name])} ({_e(unit)})</h3>"
            + _table(["rank", "error", "value", "x", "y", "z", "|S_j e_j|"], rows, 3)
            + (f'<p class="note">… and {more} smaller contributions.</p>' if more > 0 else "")
        )
    parts.append(_image("sensitivity_v", report.plots["sensitivity_v"], "contributions to |delta v|"))
    parts.append("</section>")
    return "".join(parts)


def _tolerance_section(report: Report) -> str:
    t = report.tolerance
    if t is None:
        return (
            '<section id="tolerance"><h2>Tolerance analysis</h2><p>No tolerances: the robot file has no '
            "[tolerances] table and none were given.</p></section>"
        )
    rows = []
    for name in DELTA_QUANTITIES:
        st, bound = t.statistics[name], t.worst_case[name]
        rows.append(
            [
                LABELS[name],
                DELTA_UNITS[name],
                *(_number(x) for x in (st.mean, st.std, st.p95, st.p99, st.max)),
                _number(bound),
                f"{bound / st.max:.3f}" if st.max > 0 else "–",
            ]
        )
    described = ", ".join(f"{name} {tolerance}" for name, tolerance, _ in t.tolerances.given())
    strict = "" if t.tolerances.strict else " Normal tolerances enter the bound at 3 σ, so it is not strict."
    return "".join(
        [
            '<section id="tolerance"><h2>Tolerance analysis (Monte Carlo)</h2>',
            f"<p>{t.samples} samples, seed {t.seed}; tolerances: {_e(described)}. "
            "Errors without a tolerance are 0.</p>",
            _table(["|delta|", "unit", "mean", "std", "p95", "p99", "max", "worst case", "worst case / max"], rows, 2),
            f'<p class="note">Worst case: ‖Σ<sub>j</sub> |S<sub>j</sub>| h<sub>j</sub>‖ from the first-order model, '
            f"h<sub>j</sub> the bound of error j.{strict}</p>",
            _image("tolerance", report.plots["tolerance"], "tolerance statistics"),
            "</section>",
        ]
    )


def _trajectory_section(report: Report) -> str:
    r = report.trajectory
    if r is None:
        return ""
    summary = r.summary()
    rows = [
        [
            LABELS[name],
            DELTA_UNITS[name],
            _number(s["max"]),
            _number(s["t_at_max"], 4),
            _number(s["rms"]),
            ", ".join(f"{x['error']} ({x['max_contribution']:.4g})" for x in s["top_sources"]),
        ]
        for name, s in summary.items()
    ]
    tr = r.trajectory
    return "".join(
        [
            '<section id="trajectory"><h2>Trajectory</h2>',
            f"<p>{len(tr)} samples, t = {tr.t[0]:g} … {tr.t[-1]:g} s; {_e(tr.source)}; the example's errors.</p>",
            _table(["|delta|", "unit", "max", "at t (s)", "rms", "top sources (max |S_j e_j|)"], rows, 2),
            _image("delta_norms", report.plots["delta_norms"], "|delta| along the trajectory"),
            _image("contributions", report.plots["contributions"], "top error sources along the trajectory"),
            "</section>",
        ]
    )


def _dynamics_section(report: Report) -> str:
    d = report.dynamics
    if d is None:
        return ""
    units = ["N m" if r else "N" for r in report.model.robot.joint_is_revolute()]
    rows = [
        [str(i + 1), unit, f"{d.nominal['tau'][i]:.6f}", f"{d.real['tau'][i]:.6f}", _number(d.delta["tau"][i])]
        for i, unit in enumerate(units)
    ]  # delta to 6 significant digits: it is often far below the torques' last fixed digit
    parts = [
        '<section id="dynamics"><h2>Dynamics: joint torques</h2>',
        f"<p>Newton-Euler inverse dynamics (rotor inertia and friction included) at the example "
        f"configuration and errors, gravity {d.inputs.g / MM_PER_M:g} m/s² along −z of {{0}}. "
        "The mass properties move with their link.</p>",
        _table(["joint", "unit", "tau nominal", "tau real", "delta tau"], rows, 2),
        '<p class="note">delta tau = tau<sub>nominal</sub> − tau<sub>real</sub>; N m for revolute joints, '
        "N for prismatic ones.</p>",
    ]
    r = report.torques
    if r is not None:
        summary = r.summary()
        rows = [
            [
                joint,
                s["unit"],
                _number(s["max_abs_tau_nominal"]),
                _number(s["t_at_max_tau"], 4),
                _number(s["max_abs_delta_tau"]),
                _number(s["t_at_max_delta_tau"], 4),
                _number(s["rms_delta_tau"]),
            ]
            for joint, s in summary.items()
        ]
        parts += [
            "<h3>Along the trajectory</h3>",
            _table(
                ["joint", "unit", "max |tau nominal|", "at t (s)", "max |delta tau|", "at t (s)", "rms delta tau"],
                rows,
                2,
            ),
            _image("torques", report.plots["torques"], "joint torques and delta tau along the trajectory"),
        ]
    parts.append("</section>")
    return "".join(parts)


def _optional(value, digits: int = 6) -> str:
    return "–" if value is None else _number(value, digits)


_SET_LABELS = {"fit": "fit", "holdout": "held out"}


def _calibration_section(report: Report) -> str:
    c = report.calibration
    if c is None:
        return ""
    poses = c["poses"]
    errors = [
        [name, c["units"][name], _number(e["value"]), _optional(e["std"]), e["status"], e["reason"]]
        for name, e in c["errors"].items()
    ]
    identified = sum(e["status"] == "identified" for e in c["errors"].values())
    residuals = []
    for part in ("fit", "holdout"):
        if poses[part] == 0:
            residuals.append([_SET_LABELS[part], "0", "–", "–", "–", "–"])
            continue
        residuals.append(
            [
                _SET_LABELS[part],
                str(poses[part]),
                *(
                    _optional(c[table][f"{part}_{when}"])
                    for table in ("rms_mm", "max_mm")
                    for when in ("before", "after")
                ),
            ]
        )
    frame = [[f"{v:.6f}" for v in row] for row in c["base_frame"]]
    rank = "–" if c["rank"] is None else str(c["rank"])
    condition = _optional(c["condition_number"])
    outliers = (
        f"Outliers (residual after calibration above {OUTLIER_FACTOR:g} times the median): data rows "
        + ", ".join(str(r) for r in c["outliers"])
        + "."
        if c["outliers"]
        else "No outliers."
    )
    return "".join(
        [
            '<section id="calibration"><h2>Calibration</h2>',
            f"<p>Robot <code>{_e(c['robot'])}</code>, error model <code>{_e(c['error_model'])}</code>, "
            f"{_e(c['measurement'])} measurements: {poses['fit']} poses fitted, {poses['holdout']} held out; "
            f"loss {_e(c['loss'])}. {c['parameters']} unknowns (errors, instrument frame B, target t), "
            f"rank {rank}, condition number {condition}; {identified} of {len(c['errors'])} errors "
            "identified, the others fixed at 0.</p>",
            "<h3>Identified errors</h3>",
            _table(["error", "unit", "value", "standard error", "status", "reason"], errors, (0, 1, 4, 5)),
            '<p class="note">Standard error: from the residuals and the Jacobian at the solution; '
            "fixed errors have none.</p>",
            "<h3>Instrument frame and target</h3>",
            "<p>Instrument frame B (instrument coordinates of frame {0}, mm):</p>",
            _table(["", "1", "2", "3", "4"], [[f"row {i + 1}", *row] for i, row in enumerate(frame)]),
            f"<p>Target t in frame {{n+1}} (mm): [{_e(', '.join(f'{v:.6f}' for v in c['target']))}].</p>",
            (
                "<p>Target rotation R<sub>t</sub> in frame {n+1}:</p>"
                + _table(
                    ["", "1", "2", "3"],
                    [[f"row {i + 1}", *(f"{v:.6f}" for v in row)] for i, row in enumerate(c["target_rotation"])],
                )
                if "target_rotation" in c
                else ""
            ),
            "<h3>Position residuals</h3>",
            _table(
                ["set", "poses", "RMS before (mm)", "RMS after (mm)", "max before (mm)", "max after (mm)"], residuals
            ),
            f'<p class="note">Residual distance |measured − predicted| of each pose; before: the nominal '
            f"geometry with B and t fitted (registration only); after: with the identified errors. "
            f"{_e(outliers)}</p>",
            _image(
                "calibration_residuals",
                report.plots["calibration_residuals"],
                "residual distance per pose, before and after calibration",
            ),
            _image(
                "calibration_histogram",
                report.plots["calibration_histogram"],
                "histogram of the residual distances after calibration",
            ),
            "</section>",
        ]
    )


def report_html(report: Report, interactive: bool = True) -> str:
    """The report as one HTML document, without any external resource; with
    ``interactive``, plotly.js inline once for the 3D view of the robot, else
    no script at all."""
    robot = report.model.robot
    title = f"kinerr report: {robot.title}"
    sections = [
        _robot_section(report),
        _equations_section(report),
        _recursive_section(report),
        _example_section(report),
        _picture_section(report, interactive),
        _sensitivity_section(report),
        _tolerance_section(report),
        _trajectory_section(report),
        _dynamics_section(report),
        _calibration_section(report),
    ]
    contents = [
        ("robot", "Robot"),
        ("equations", "Equations"),
        *([("recursive", "Recursive form")] if report.recursive else []),
        ("example", "Example"),
        *([("picture", "Picture")] if report.picture is not None else []),
        ("sensitivity", "Sensitivity"),
        ("tolerance", "Tolerance analysis"),
    ]
    if report.trajectory is not None:
        contents.append(("trajectory", "Trajectory"))
    if report.dynamics is not None:
        contents.append(("dynamics", "Dynamics"))
    if report.calibration is not None:
        contents.append(("calibration", "Calibration"))
    nav = " · ".join(f'<a href="#{k}">{_e(v)}</a>' for k, v in contents)
    script = ""
    if interactive and report.picture is not None:
        from .robot_figure import plotly_script

        script = plotly_script()
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e(title)}</title><style>{_STYLE}</style>{script}</head><body>"
        f'<h1>{_e(title)}</h1><p class="note">Frame {{0}} is the base; delta = nominal − real; lengths in '
        "mm, angles in degrees at the interface. Generated by kinerr.</p>"
        f"<nav>{nav}</nav>{''.join(sections)}</body></html>\n"
    )
