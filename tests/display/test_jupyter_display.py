"""Jupyter display of results: ``_repr_html_`` tables and ``_repr_latex_`` equations.

Every HTML view must be well-formed XML (parsed by ``xml.etree``), hold the
numbers of the result's ``to_dict()`` (parsed back from the cells) with their
units, and escape what it shows. Every LaTeX view must be one ``align*``
environment whose rows matplotlib's mathtext parser (an independent LaTeX
parser) reads, with the expected symbols.
"""

from __future__ import annotations

import dataclasses
import logging
import re
import tempfile
import warnings
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import kinerr
from kinerr import _html, calibration
from kinerr.analysis import torque_monte_carlo, torque_sensitivity
from kinerr.analysis.calibration import random_frames
from kinerr.display import recursive_dynamics, recursive_form
from kinerr.output.tables import _cell, analysis_table

FANUC = "fanuc-lr-mate-100ib"
#: A cell of :func:`kinerr._html.fixed` carries 6 decimals: half a unit of the last one.
FIXED = 5.1e-7
#: A cell of :func:`kinerr._html.general` carries 6 significant digits.
GENERAL = 5.1e-6


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", kinerr.KinerrNote)  # no LLVM here: the NumPy route's note
        yield


class _Tables(HTMLParser):
    """Tables of an HTML text: ``[{"caption", "header", "rows"}]``, cells as text."""

    def __init__(self):
        super().__init__()
        self.tables, self._cell, self._row, self._where = [], None, None, None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append({"caption": "", "header": [], "rows": []})
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "caption":
            self._where = "caption"

    def handle_endtag(self, tag):
        table = self.tables[-1] if self.tables else None
        if tag in ("td", "th"):
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr":
            if not table["header"]:
                table["header"] = self._row
            else:
                table["rows"].append(self._row)
        elif tag == "caption":
            self._where = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        elif self._where == "caption":
            self.tables[-1]["caption"] += data


def tables_of(html: str) -> list[dict]:
    ET.fromstring(html)  # well-formed: one root, every tag closed, no HTML-only entity
    parser = _Tables()
    parser.feed(html)
    parser.close()
    return parser.tables


def close(cell: str, value, tol: float = FIXED, relative: bool = False) -> bool:
    allowed = tol * max(1.0, abs(value)) if relative else tol
    return abs(float(cell) - value) <= allowed


# ------------------------------------------------------------------ the helper


def test_helper_escapes_text_and_formats_numbers_as_the_cli():
    html = _html.table(
        ["name <x>", "value"], [["a & <b> \"c\" 'd'", 1.25], ["big", 2.5e10], [_html.Raw("<em>x</em>"), None]]
    )
    tables = tables_of(html)
    assert tables[0]["header"] == ["name <x>", "value"]
    assert tables[0]["rows"][0] == ["a & <b> \"c\" 'd'", _cell(1.25).strip()]
    assert tables[0]["rows"][1][1] == _cell(2.5e10).strip() == "2.500000000e+10"
    assert "<script" not in _html.table(["x"], [["<script>alert(1)</script>"]])
    assert "<em>x</em>" in html  # Raw is not escaped again
    for value in (0.0, -1e-9, 123456.7891234, -999999999.0, 1e9, float("nan")):
        assert _html.fixed(value) == _cell(value).strip()


def test_block_is_one_well_formed_element_with_escaped_title_and_notes():
    html = _html.block("robot <&>", _html.paragraph("p < q"), notes=["delta = nominal - real & more"])
    root = ET.fromstring(html)
    assert root.tag == "div"
    assert "robot <&>" in "".join(root.itertext())
    assert "delta = nominal - real & more" in "".join(root.itertext())


# ------------------------------------------------------------------ analysis (kinerr/numeric/evaluate.py)


@pytest.fixture(scope="module")
def fanuc_case(fanuc):
    """The FANUC's robot, model (conftest.py's fanuc) and example inputs."""
    return SimpleNamespace(robot=fanuc.robot, model=fanuc, inputs=kinerr.example_inputs(fanuc.robot))


QUANTITY_UNITS = {"position": "mm", "v": "mm/s", "omega": "deg/s", "v_dot": "mm/s^2", "omega_dot": "deg/s^2"}


def test_analysis_html_holds_the_numbers_of_to_dict_with_units(fanuc_case):
    model, inputs = fanuc_case.model, fanuc_case.inputs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = kinerr.analyze(model, inputs)
    data = result.to_dict()
    table = tables_of(result._repr_html_())[-1]
    assert table["header"][3:] == ["nominal", "real", "delta"]
    rows = table["rows"]
    assert len(rows) == 3 * len(QUANTITY_UNITS) + 1
    text = analysis_table(result)  # the command line's table: the same cells
    for q, (name, unit) in enumerate(QUANTITY_UNITS.items()):
        assert rows[3 * q][1] == unit
        for k in range(3):
            row = rows[3 * q + k]
            assert row[2] == "xyz"[k]
            for column, key in zip(row[3:], ("nominal", "real", "delta")):
                assert close(column, data[key][name][k])
                assert column in text
    assert rows[-1][1] == "deg"
    assert close(rows[-1][-1], data["delta"]["rotation_angle"])
    assert "45, 12, 22.5, -15, 30" in result._repr_html_()  # the configuration shown


def test_analysis_html_zero_errors_give_exactly_zero_delta(fanuc_case):
    robot, model, inputs = fanuc_case.robot, fanuc_case.model, fanuc_case.inputs
    zero = dataclasses.replace(inputs, dq=(0.0,) * robot.n, errors=tuple((name, 0.0) for name, _ in inputs.errors))
    result = kinerr.analyze(model, zero)
    rows = tables_of(result._repr_html_())[-1]["rows"]
    assert {row[-1] for row in rows} == {"0.000000"}
    assert all(row[3] == row[4] for row in rows[:-1])  # nominal == real


def test_analysis_html_escapes_the_robot_name(fanuc_case):
    model, inputs = fanuc_case.model, fanuc_case.inputs
    result = dataclasses.replace(kinerr.analyze(model, inputs), robot="<b>r&d</b>")
    html = result._repr_html_()
    assert "<b>" not in html
    assert "&lt;b&gt;r&amp;d&lt;/b&gt;" in html
    tables_of(html)


# ------------------------------------------------------------------ sensitivity and tolerance


def test_sensitivity_html_ranks_as_to_dict(fanuc_case):
    model, inputs = fanuc_case.model, fanuc_case.inputs
    result = kinerr.sensitivity_analysis(model, inputs)
    data = result.to_dict()["quantities"]
    tables = tables_of(result._repr_html_())[1:]  # after the configuration
    assert len(tables) == len(data)
    for table, q in zip(tables, data.values()):
        assert f"({q['unit']})" in table["caption"]
        assert table["header"][4] == f"x ({q['unit']})"
        ranked = table["rows"][: len(q["ranking"])]
        assert [row[1] for row in ranked] == [r["error"] for r in q["ranking"]]
        for row, r in zip(ranked, q["ranking"]):
            assert int(row[0]) == q["ranking"].index(r) + 1
            assert all(close(c, v) for c, v in zip(row[4:7], r["contribution"]))
            assert close(row[7], r["norm"])
            assert close(row[8], float(np.linalg.norm(r["sensitivity"])))
            assert row[9] == r["sensitivity_unit"]
        linear, exact, difference = table["rows"][len(q["ranking"]) :]
        assert all(close(c, v) for c, v in zip(linear[4:7], q["linear"]))
        assert all(close(c, v) for c, v in zip(exact[4:7], q["exact"]))
        assert all(close(c, v) for c, v in zip(difference[4:7], q["difference"]))


def test_tolerance_html_holds_the_statistics_of_to_dict(fanuc_case):
    model, inputs = fanuc_case.model, fanuc_case.inputs
    result = kinerr.monte_carlo(model, inputs, kinerr.model_tolerances(model), 2000, seed=3)
    data = result.to_dict()
    tables = tables_of(result._repr_html_())
    given = tables[1]["rows"]
    assert [row[0] for row in given] == [t["error"] for t in data["tolerances"] if t["value"] > 0]
    assert given[0][1] == "+-0.05 deg"
    stats = tables[2]
    assert stats["header"][2:] == ["mean", "std", "p95", "p99", "max", "worst case", "wc/max"]
    for row, (name, q) in zip(stats["rows"], data["quantities"].items()):
        assert row[1] == q["unit"]
        for cell, key in zip(row[2:], ("mean", "std", "p95", "p99", "max", "worst_case", "worst_case_over_max")):
            assert close(cell, q[key], GENERAL, relative=True), (name, key)
    assert "2000 samples, seed 3" in result._repr_html_()


# ------------------------------------------------------------------ dynamics


@pytest.fixture(scope="module")
def puma_case(puma_dynamics):
    """The PUMA 560's robot, dynamic model (conftest.py's puma_dynamics) and example inputs."""
    robot = puma_dynamics.robot
    return SimpleNamespace(robot=robot, model=puma_dynamics, inputs=kinerr.example_inputs(robot))


def test_dynamics_html_holds_the_torques_of_to_dict(puma_case):
    robot, model, inputs = puma_case.robot, puma_case.model, puma_case.inputs
    result = kinerr.analyze_dynamics(model, inputs, terms=True)
    data = result.to_dict()
    table = tables_of(result._repr_html_())[-1]
    assert table["header"] == ["joint", "part", "nominal (N m | N)", "real (N m | N)", "delta (N m | N)"]
    parts = ("tau", "inertial", "coriolis", "gravity", "friction")
    assert len(table["rows"]) == robot.n * len(parts)
    for r, row in enumerate(table["rows"]):
        joint, part = divmod(r, len(parts))
        assert row[0] == (str(joint + 1) if part == 0 else "")
        for cell, key in zip(row[2:], ("nominal", "real", "delta")):
            assert close(cell, data[key][parts[part]][joint])
    assert "9.80665" in result._repr_html_()


def test_torque_sensitivity_html_holds_the_numbers_of_to_dict(puma_case):
    robot, model, inputs = puma_case.robot, puma_case.model, puma_case.inputs
    result = torque_sensitivity(model, inputs)
    data = result.to_dict()
    tables = tables_of(result._repr_html_())[1:]
    assert len(tables) == robot.n
    for table, torque in zip(tables, data["torques"]):
        assert table["caption"].startswith(f"tau{torque['joint']} ({torque['unit']})")
        ranked = table["rows"][: len(torque["ranking"])]
        assert [row[1] for row in ranked] == [r["error"] for r in torque["ranking"]]
        for row, r in zip(ranked, torque["ranking"]):
            assert close(row[4], r["sensitivity"], GENERAL, relative=True)
            assert row[5] == r["sensitivity_unit"]
            assert close(row[6], r["contribution"], GENERAL, relative=True)
        for row, key in zip(table["rows"][len(torque["ranking"]) :], ("linear", "exact", "difference")):
            assert close(row[6], torque[key], GENERAL, relative=True)


def test_torque_tolerance_html_holds_the_statistics_of_to_dict(puma_case):
    robot, model, inputs = puma_case.robot, puma_case.model, puma_case.inputs
    tolerances = kinerr.model_tolerances(kinerr.derive_model(robot), bounds={"dq2": 0.05, "da2": 0.1})
    result = torque_monte_carlo(model, inputs, tolerances, 500, seed=1)
    data = result.to_dict()
    tables = tables_of(result._repr_html_())
    assert [row[0] for row in tables[1]["rows"]] == ["dq2", "da2"]
    for row, torque in zip(tables[2]["rows"], data["torques"]):
        assert row[:2] == [f"tau{torque['joint']}", torque["unit"]]
        for cell, key in zip(row[2:], ("nominal", "mean", "std", "p95", "p99", "max", "worst_case")):
            assert close(cell, torque[key], GENERAL, relative=True), key


# ------------------------------------------------------------------ calibration


@pytest.fixture(scope="module")
def calibrated(fanuc_case):
    robot, model, inputs = fanuc_case.robot, fanuc_case.model, fanuc_case.inputs
    limits = calibration.pose_limits(robot)
    errors = kinerr.Evaluator(model).error_values(inputs)
    base_frame, target = random_frames(7)
    fit_q = calibration.random_poses(model, 30, limits, seed=1)
    check_q = calibration.random_poses(model, 20, limits, seed=2)
    with tempfile.TemporaryDirectory() as folder:
        files = []
        for name, q, seed in (("fit.csv", fit_q, 3), ("check.csv", check_q, 4)):
            data = calibration.simulate(
                model,
                q,
                errors,
                calibration.MeasurementSetup(base_frame=base_frame, target=target, noise_mm=0.01),
                seed=seed,
            )
            path = Path(folder) / name
            path.write_text(calibration.measurements_csv(data.q, data.measured))
            files.append(calibration.read_measurements(path, robot))
    run = calibration.calibrate(model, *files)
    return SimpleNamespace(model=model, limits=limits, target=target, fit_q=fit_q, run=run)


def test_calibration_run_html_holds_errors_frames_and_residuals(calibrated):
    run = calibrated.run
    data = run.to_dict()
    tables = tables_of(run._repr_html_())
    errors, frame, residuals = tables
    assert [row[0] for row in errors["rows"]] == list(data["errors"])
    for row, e in zip(errors["rows"], data["errors"].values()):
        assert close(row[1], e["value"])
        assert (row[2] == "") == (e["std"] is None)
        if e["std"] is not None:
            assert close(row[2], e["std"])
        assert row[4].startswith(e["status"])
    assert row[3] in ("mm", "deg")
    for row, values in zip(frame["rows"], data["base_frame"]):
        assert all(close(c, v) for c, v in zip(row[1:], values))
    assert residuals["header"][1:] == ["RMS before (mm)", "RMS after (mm)", "max before (mm)", "max after (mm)"]
    for row, key in zip(residuals["rows"], ("fit", "holdout")):
        assert close(row[1], data["rms_mm"][f"{key}_before"])
        assert close(row[2], data["rms_mm"][f"{key}_after"])
        assert close(row[4], data["max_mm"][f"{key}_after"])


def test_identification_and_identifiability_html(calibrated):
    model, fit = calibrated.model, calibrated.run.calibration
    rows = tables_of(fit._repr_html_())[0]["rows"]
    assert [row[0] for row in rows] == list(fit.names)
    for row, name in zip(rows, fit.names):
        assert close(row[1], fit.value(name))
        assert row[4] == ("fitted" if name in fit.fitted else "fixed")
    analysis = calibration.identifiability(
        model, calibrated.fit_q, calibration.MeasurementSetup(target=calibrated.target)
    )
    html = analysis._repr_html_()
    (table,) = tables_of(html)
    assert [row[0] for row in table["rows"]] == [d.name for d in analysis.unidentifiable]
    assert f"rank {analysis.rank} of {len(analysis.names)}" in html
    assert "dq1" in [row[0] for row in table["rows"]]


def test_compensation_and_plan_html(calibrated):
    model, limits, run = calibrated.model, calibrated.limits, calibrated.run
    q = np.array([[45.0, 12.0, 22.5, -15.0, 30.0], [10.0, 20.0, 30.0, 40.0, 50.0]])
    result = calibration.compensate(model, q, run.calibration.errors, limits=limits)
    rows = tables_of(result._repr_html_())[0]["rows"]
    assert len(rows) == 2
    for k, row in enumerate(rows):
        assert close(row[1], result.position_error_mm_before[k], GENERAL, relative=True)
        commands = [float(x) for x in row[7].strip("[]").split(",")]
        assert np.allclose(commands, result.q_command[k], atol=FIXED)
    plan = calibration.plan_poses(model, 12, candidates=200, limits=limits, seed=1)
    rows = tables_of(plan._repr_html_())[0]["rows"]
    assert np.allclose([[float(c) for c in row[1:]] for row in rows], plan.poses, rtol=GENERAL)


# ------------------------------------------------------------------ LaTeX


@pytest.fixture(scope="module")
def mathtext():
    from matplotlib.mathtext import MathTextParser

    logging.getLogger("matplotlib.font_manager").setLevel(logging.ERROR)
    return MathTextParser("path")


def align_rows(latex: str) -> list[str]:
    """The rows of the one ``align*`` environment of ``latex``, checked: braces balance."""
    assert latex.startswith(r"\begin{align*}")
    assert latex.rstrip().endswith(r"\end{align*}")
    assert latex.count(r"\begin{") == latex.count(r"\end{") == 1
    depth = 0
    for c in re.sub(r"\\[{}]", "", latex):
        depth += {"{": 1, "}": -1}.get(c, 0)
        assert depth >= 0
    assert depth == 0
    body = latex.strip()[len(r"\begin{align*}") : -len(r"\end{align*}")]
    return [r.strip() for r in re.split(r"\\\\\n", body) if r.strip()]


def parse_rows(parser, rows: list[str]) -> int:
    """Parse every equation row (and continuation row, ``&\\quad ...``) with
    matplotlib's mathtext; returns how many equations (rows ``lhs &= rhs``) there are."""
    count = 0
    for row in rows:
        if row.startswith(r"&\text"):
            continue
        parser.parse("$" + row.replace("&", "") + "$")
        count += not row.startswith("&")
    return count


def test_mathtext_rejects_broken_latex(mathtext):
    with pytest.raises(ValueError, match="Expected"):  # the check below can fail
        mathtext.parse(r"$\frac{a$")


def test_model_latex_is_the_sigma_form(fanuc_case, mathtext):
    model = fanuc_case.model
    rows = align_rows(model._repr_latex_())
    assert parse_rows(mathtext, rows) > 18
    text = "\n".join(rows)
    for symbol in (r"\sigma_{1}", r"\dot{q}_{1}", r"dq_{2}", r"dl_{3}", r"\mathrm{c}\left("):
        assert symbol in text
    headings = [r for r in rows if r.startswith(r"&\text")]
    assert headings[0] == r"&\text{position of frame \{6\} in \{0\} [mm]}"
    form = kinerr.compact_form(model.frame0["v"])
    assert parse_rows(mathtext, align_rows(form._repr_latex_())) == 3 + form.sigmas


def test_recursive_form_latex_has_a_row_per_assignment(fanuc_case, mathtext):
    model = fanuc_case.model
    form = recursive_form(model, quantities=("v", "omega"))
    rows = align_rows(form._repr_latex_())
    assert parse_rows(mathtext, rows) == len(form.assignments) + 6
    headings = [r for r in rows if r.startswith(r"&\text{")]
    assert len(headings) == len(form.sections()) + len(form.quantities)
    assert headings[0] == r"&\text{link 1}"
    assert headings[-1] == r"&\text{angular velocity of frame \{6\}, expressed in \{0\} [rad/s]}"
    assert r"\omega_{2y} &= S_{2} \dot{q}_{1}" in rows


def test_recursive_torques_latex(puma_case, mathtext):
    robot, model = puma_case.robot, puma_case.model
    form = recursive_dynamics(model)
    rows = align_rows(form._repr_latex_())
    assert parse_rows(mathtext, rows) == len(form.assignments) + robot.n
    assert any(r.startswith(r"\tau_{6} &=") for r in rows)
