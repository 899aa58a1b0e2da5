"""The calibration section of the HTML report: the saved calibration result
(``kinerr calibrate --save``) built from a run and read back with every field
checked, the section's numbers, its two plots, its rendering in headless
Chromium, and ``kinerr report --calibration`` with a bad file."""

import base64
import copy
import html
import json
import math
import os
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from helpers.browser import chromium, run_browser

from kinerr.analysis.calibration import (
    MeasurementSetup,
    measurements_csv,
    measurements_from_csv_text,
    pose_limits,
    random_frames,
    random_poses,
    simulate,
    split,
)
from kinerr.analysis.calibration.workflow import calibrate
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.limits import MAX_CALIBRATION_RESULT_BYTES
from kinerr.numeric import example_inputs
from kinerr.output.calibration_report import (
    SETS,
    calibration_result_dict,
    calibration_result_from_dict,
    calibration_result_json,
    read_calibration_result,
)

#: The report options shared by these tests (full equations: fast).
REPORT = ["--equations", "full", "--samples", "2000"]


def _data(robot, model, outlier_row=None):
    inputs = example_inputs(robot)
    # a tenth of the example errors: within the robot file's tolerances (plausible, so identified)
    errors = {f"dq{i}": 0.1 * v for i, v in enumerate(inputs.dq, start=1)} | {k: 0.1 * v for k, v in inputs.errors}
    q = random_poses(model, 40, pose_limits(robot), seed=2)
    B, t = random_frames(5)
    sim = simulate(model, q, errors, MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=4)
    measured = sim.measured.copy()
    if outlier_row is not None:
        measured[outlier_row - 1, 0] += 1.0  # a gross error of 1 mm
    return measurements_from_csv_text(measurements_csv(sim.q, measured), robot, "sim.csv")


@pytest.fixture(scope="module")
def run(fanuc):
    """A calibration of simulated data, 10 of 40 poses held out, one fitted row a gross outlier."""
    robot, model = fanuc.robot, fanuc
    fit, _ = split(_data(robot, model), 0.25, 0)  # the split depends on the row count only
    outlier = fit.rows[3]
    fit, holdout = split(_data(robot, model, outlier), 0.25, 0)
    result = calibrate(model, fit, holdout)
    assert result.outliers == (outlier,)
    return result


@pytest.fixture(scope="module")
def saved(run, fanuc, tmp_path_factory):
    path = tmp_path_factory.mktemp("calibration") / "result.json"
    path.write_text(calibration_result_json(run, fanuc), "utf-8")
    return path


# ------------------------------------------------------------------ the saved file


def test_saved_result_is_the_json_of_calibrate_plus_residuals_and_rows(run, fanuc, saved):
    result = calibration_result_dict(run, fanuc)
    contract = run.to_dict()
    assert {k: result[k] for k in contract} == contract
    assert set(result) - set(contract) == {"units", "loss", "residuals", "rows", "residual_vectors"}
    assert result["units"] == {row["name"]: row["unit"] for row in run.error_rows()}
    assert result["loss"] == "linear"
    assert result["rows"] == {"fit": list(run.fit.rows), "holdout": list(run.holdout.rows)}
    assert len(result["rows"]["fit"]) == 30
    assert len(result["rows"]["holdout"]) == 10
    residuals = result["residuals"]
    assert set(residuals) == set(SETS)
    np.testing.assert_allclose(residuals["fit_after"], np.linalg.norm(run.calibration.residuals, axis=1), rtol=1e-9)
    np.testing.assert_allclose(residuals["fit_before"], np.linalg.norm(run.registration.residuals, axis=1), rtol=1e-9)
    # per axis: measured - predicted, those of the fits
    vectors = result["residual_vectors"]
    np.testing.assert_allclose(vectors["fit_after"], run.calibration.residuals, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(vectors["fit_before"], run.registration.residuals, rtol=1e-9, atol=1e-12)
    for k in SETS:
        np.testing.assert_allclose(np.linalg.norm(np.reshape(vectors[k], (-1, 3)), axis=1), residuals[k], rtol=1e-12)
    for k in SETS:
        d = np.asarray(residuals[k])
        assert math.sqrt(np.mean(d**2)) == pytest.approx(run.rms_mm[k], rel=1e-12)
        assert d.max() == pytest.approx(run.max_mm[k], rel=1e-12)
    assert np.median(residuals["holdout_after"]) < 0.1 < np.median(residuals["holdout_before"])
    # the file reads back to the same numbers, bit for bit
    assert read_calibration_result(saved) == result
    assert json.loads(saved.read_text("utf-8")) == result


def test_saved_result_without_held_out_poses(run, fanuc):
    fit = run.fit
    result = calibration_result_dict(calibrate(fanuc, fit), fanuc)
    assert result["poses"] == {"fit": 30, "holdout": 0}
    assert result["residuals"]["holdout_before"] == result["residuals"]["holdout_after"] == []
    assert result["rows"]["holdout"] == []
    assert result["rms_mm"]["holdout_after"] is None
    assert result["max_mm"]["holdout_before"] is None
    assert calibration_result_from_dict(copy.deepcopy(result)) == result


def _set(path: str, value):
    """A change of the saved result: the entry at ``path`` (dots and [k]) set to ``value``."""

    def change(data):
        keys = [int(k) if k.isdigit() else k for k in path.replace("[", ".").replace("]", "").split(".")]
        for key in keys[:-1]:
            data = data[key]
        data[keys[-1]] = value

    return change


def _delete(path: str):
    def change(data):
        *parents, last = path.split(".")
        for key in parents:
            data = data[key]
        del data[last]

    return change


def _scale(path: str, factor: float):
    def change(data):
        table, key = path.split(".")
        data[table][key] *= factor

    return change


def _drop_last(path: str):
    def change(data):
        table, key = path.split(".")
        data[table][key].pop()

    return change


BAD = [
    (_delete("residuals"), "residuals: missing"),
    (_delete("rows.holdout"), "rows.holdout: missing"),
    (_delete("errors.dl1.std"), "errors.dl1.std: missing"),
    (_set("surplus", math.inf), "surplus: holds a number that is not finite"),
    (_set("warnings", "units"), "warnings: expected a list, got a string"),
    (_set("warnings", [{"code": "x"}]), "warnings[0].message: missing"),
    (_set("warnings", [{"code": "x", "message": "m", "level": 1}]), "warnings[0].level: unknown field"),
    (_set("warnings", [{"code": "", "message": "m"}]), "warnings[0].code: is empty"),
    (_set("residual_vectors.fit_after[3]", [0.0, 0.0]), "residual_vectors.fit_after[3]: expected 3 entries, got 2"),
    (_set("residual_vectors.fit_after[3]", [5.0, 0.0, 0.0]), "residual_vectors.fit_after[3]: its length 5 is not"),
    (_drop_last("residual_vectors.holdout_before"), "residual_vectors.holdout_before: expected 10 entries, got 9"),
    (_set("orientation_residuals", {}), "orientation_residuals: unknown field for position data"),
    (_set("residuals.fit_after", "0.1"), "residuals.fit_after: expected a list, got a string"),
    (_set("rank", "15"), "rank: expected an integer or null, got a string"),
    (_set("poses.fit", True), "poses.fit: expected an integer, got a boolean"),
    (_set("errors.dl1.value", None), "errors.dl1.value: expected a number, got null"),
    (_set("errors.dl1.value", math.nan), "errors.dl1.value: nan is not a finite number"),
    (_set("residuals.fit_after[2]", math.nan), "residuals.fit_after[2]: nan is not a finite number"),
    (_set("base_frame[1][2]", math.inf), "base_frame[1][2]: inf is not a finite number"),
    (_set("condition_number", math.nan), "condition_number: nan is not a finite number"),
    (_set("residuals.holdout_before[0]", -1.0), "residuals.holdout_before[0]: -1 is below 0"),
    (_drop_last("residuals.fit_after"), "residuals.fit_after: expected 30 entries, got 29"),
    (_drop_last("rows.fit"), "rows.fit: expected 30 entries, got 29"),
    (_scale("rms_mm.fit_after", 2.0), "rms_mm.fit_after: "),
    (_scale("max_mm.holdout_before", 0.5), "max_mm.holdout_before: "),
    (_set("rms_mm.holdout_after", None), "rms_mm.holdout_after: expected a number, got null"),
    (_set("errors.dq1.std", 0.1), "errors.dq1.std: a fixed error has no standard error"),
    (
        _set("errors.dq2.status", "guessed"),
        "errors.dq2.status: 'guessed' is not one of identified, poorly identified, fixed, not observed",
    ),
    (
        _set("errors.dq2", {"value": 0.1, "std": None, "status": "identified", "reason": ""}),
        "errors.dq2.std: expected a number, got null",
    ),
    (_set("units.dq2", "rad"), "units.dq2: 'rad' is not one of deg, mm"),
    (_set("target", [1.0, 2.0]), "target: expected 3 entries, got 2"),
    (_set("base_frame[0][0]", 2.0), "base_frame: its 3x3 block is not a rotation"),
    (_set("base_frame[3]", [0, 0, 1, 1]), "base_frame[3]: expected [0, 0, 0, 1]"),
    (_set("outliers", [999]), "outliers[0]: row 999 is not a row of the fit set"),
    (_set("loss", "l2"), "loss: 'l2' is not one of linear"),
    (_set("measurement", "pose"), "target_rotation: missing (pose data)"),
    (_set("target_rotation", np.eye(3).tolist()), "target_rotation: unknown field for position data"),
    (_set("robot", ""), "robot: is empty"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_bad_saved_results_are_rejected_with_the_field(saved, tmp_path, change, message):
    data = json.loads(saved.read_text("utf-8"))
    change(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data), "utf-8")  # NaN and inf as JSON's NaN, Infinity
    with pytest.raises(KinerrError) as raised:
        read_calibration_result(path)
    text = str(raised.value)
    assert text.startswith(f"{path}: not a kinerr calibration result: {message}"), text
    assert "\n" not in text


def test_files_that_are_no_calibration_result(tmp_path):
    cases = {
        "list.json": ("[1, 2]", "top level: expected an object, got a list"),
        "text.json": ("robot = 1", "not JSON"),
    }
    for name, (text, message) in cases.items():
        (tmp_path / name).write_text(text, "utf-8")
        with pytest.raises(KinerrError, match=f"not a kinerr calibration result: {message}"):
            read_calibration_result(tmp_path / name)
    with pytest.raises(KinerrError, match="not found"):
        read_calibration_result(tmp_path / "missing.json")
    with pytest.raises(KinerrError, match="is a folder"):
        read_calibration_result(tmp_path)
    with pytest.raises(KinerrError, match="calibration result '/dev/zero': not a regular file"):
        read_calibration_result("/dev/zero")
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    with pytest.raises(KinerrError, match="not a regular file"):
        read_calibration_result(fifo)
    big = tmp_path / "big.json"
    with open(big, "wb") as file:
        file.truncate(MAX_CALIBRATION_RESULT_BYTES + 1)
    with pytest.raises(KinerrError, match=f"more than the {MAX_CALIBRATION_RESULT_BYTES} kinerr reads"):
        read_calibration_result(big)


def test_pose_results_carry_the_target_rotation(saved):
    data = json.loads(saved.read_text("utf-8"))
    c, s = math.cos(0.3), math.sin(0.3)
    data["measurement"], data["target_rotation"] = "pose", [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    assert calibration_result_from_dict(copy.deepcopy(data))["target_rotation"] == data["target_rotation"]
    data["target_rotation"][0][0] = -c
    with pytest.raises(KinerrError, match="target_rotation: is not a rotation"):
        calibration_result_from_dict(data)


# ------------------------------------------------------------------ the report


class _Section(HTMLParser):
    """The tables (rows of cell texts) and images of the calibration section, and every image id."""

    def __init__(self):
        super().__init__()
        self.depth = 0  # > 0 inside section#calibration
        self.tables, self.images, self.all_images, self.headings, self.text = [], [], [], [], []
        self._cell = None
        self._heading = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.all_images.append(attrs)
        if tag == "section" and attrs.get("id") == "calibration":
            self.depth = 1
            return
        if not self.depth:
            return
        if tag == "section":
            self.depth += 1
        elif tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(attrs)
        elif tag == "h3":
            self._heading = []

    def handle_endtag(self, tag):
        if not self.depth:
            return
        if tag == "section":
            self.depth -= 1
        elif tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "h3" and self._heading is not None:
            self.headings.append("".join(self._heading))
            self._heading = None

    def handle_data(self, data):
        if not self.depth:
            return
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)
        if self._heading is not None:
            self._heading.append(data)


def _section(html_text: str) -> _Section:
    parser = _Section()
    parser.feed(html_text)
    return parser


def _g(value) -> str:
    return "–" if value is None else f"{value:.6g}"


@pytest.fixture(scope="module")
def reports(saved, tmp_path_factory):
    """The report with --calibration (and its JSON summary) and the same report without."""
    folder = tmp_path_factory.mktemp("reports")
    with_, without = folder / "with.html", folder / "without.html"
    assert main(["report", "-o", str(without), *REPORT]) == 0
    assert main(["report", "-o", str(with_), *REPORT, "--calibration", str(saved), "--format", "json"]) == 0
    return with_, without


@pytest.mark.slow
def test_report_with_calibration_holds_the_numbers_and_two_more_images(reports, saved, run, capsys):
    capsys.readouterr()
    with_, without = reports
    result = read_calibration_result(saved)
    plain, section = _section(without.read_text("utf-8")), _section(with_.read_text("utf-8"))
    assert plain.tables == []
    assert 'href="#calibration"' not in without.read_text("utf-8")
    assert 'href="#calibration"' in with_.read_text("utf-8")
    assert len(section.all_images) == len(plain.all_images) + 3
    assert [a["id"] for a in section.images] == [
        "plot-calibration_residuals",
        "plot-calibration_axes",
        "plot-calibration_histogram",
    ]
    for attrs in section.images:
        assert attrs["src"].startswith("data:image/png;base64,")
        assert base64.b64decode(attrs["src"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert section.headings == [
        "Calibrated chain",
        "Identified errors",
        "Instrument frame and target",
        "Position residuals",
    ]
    _chain, errors, frame, residuals = section.tables
    assert errors[0] == ["error", "unit", "identified error", "standard error", "status", "reason"]
    assert errors[1:] == [
        [name, result["units"][name], _g(e["value"]), _g(e["std"]), e["status"], e["reason"]]
        for name, e in result["errors"].items()
    ]
    assert sum(row[4] == "identified" for row in errors[1:]) == 6
    assert [row[1:] for row in frame[1:]] == [[f"{v:.6f}" for v in row] for row in result["base_frame"]]
    assert residuals[1:] == [
        ["fit", "30", *(_g(result[t][f"fit_{w}"]) for t in ("rms_mm", "max_mm") for w in ("before", "after"))],
        ["held out", "10", *(_g(result[t][f"holdout_{w}"]) for t in ("rms_mm", "max_mm") for w in ("before", "after"))],
    ]
    text = " ".join("".join(section.text).split())
    assert f"rank {result['rank']}, condition number {_g(result['condition_number'])}" in text
    assert f"{result['parameters']} unknowns" in text
    assert f"[{', '.join(f'{v:.6f}' for v in result['target'])}]" in text
    assert f"data rows {run.outliers[0]}." in text


@pytest.mark.slow
def test_report_json_summary_names_the_calibration(saved, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "-o", str(out), *REPORT, "--calibration", str(saved), "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["calibration"] == {"file": str(saved), "rms_mm": read_calibration_result(saved)["rms_mm"]}
    assert main(["report", "-o", str(out), *REPORT, "--format", "json"]) == 0
    assert "calibration" not in json.loads(capsys.readouterr().out)


_CHECK = """<pre id="kinerr-check"></pre><script>
window.addEventListener("load", function () {
  var section = document.getElementById("calibration");
  var visible = function (e) { var b = e.getBoundingClientRect(); return b.width > 0 && b.height > 0; };
  var images = Array.from(section.querySelectorAll("img"));
  document.getElementById("kinerr-check").textContent = JSON.stringify({
    rows: Array.from(section.querySelectorAll("table tr")).filter(visible).map(function (r) {
      return Array.from(r.cells).map(function (c) { return c.textContent; }); }),
    images: images.length,
    images_decoded: images.filter(function (i) {
      return i.complete && i.naturalWidth > 300 && i.getBoundingClientRect().width > 300; }).length,
    all_images_decoded: Array.from(document.images).filter(function (i) {
      return i.complete && i.naturalWidth > 100; }).length,
    nav: Array.from(document.querySelectorAll("nav a")).map(function (a) { return a.textContent; })});
});
</script></body>"""


@pytest.mark.slow
def test_calibration_section_renders_in_headless_chromium(reports, saved, tmp_path):
    browser = chromium()
    with_, without = reports
    probe = tmp_path / "probe.html"
    probe.write_text(with_.read_text("utf-8").replace("</body>", _CHECK), "utf-8")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", f"--user-data-dir={tmp_path / 'p'}"]
    dom = run_browser([browser, *flags, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()])
    assert 'id="kinerr-check">{' in dom.stdout, dom.stderr[-2000:]
    check = json.loads(dom.stdout.split('id="kinerr-check">', 1)[1].split("</pre>", 1)[0])
    result = read_calibration_result(saved)
    names = list(result["errors"])
    rows = check["rows"]
    # the chain, errors (header + one row each), B (header + 4 rows), residuals (header + fit + held out)
    chain = len(_section(with_.read_text("utf-8")).tables[0])
    assert len(rows) == chain + (1 + len(names)) + 5 + 3, rows
    errors = rows[chain : chain + 1 + len(names)]
    assert [r[0] for r in errors[1:]] == names
    assert [r[2] for r in errors[1:]] == [_g(result["errors"][n]["value"]) for n in names]
    assert rows[-2][:3] == ["fit", "30", _g(result["rms_mm"]["fit_before"])]
    assert rows[-1][:4] == [
        "held out",
        "10",
        _g(result["rms_mm"]["holdout_before"]),
        _g(result["rms_mm"]["holdout_after"]),
    ]
    assert check["images"] == check["images_decoded"] == 3, check
    assert check["all_images_decoded"] == len(_section(without.read_text("utf-8")).all_images) + 3, check
    assert check["nav"][:3] == ["Summary", "Robot", "Calibration"]  # the calibration right after the summary


# ------------------------------------------------------------------ kinerr report --calibration, bad input


def _fails(capsys, tmp_path, argv, message):
    out = tmp_path / "report.html"
    before = set(tmp_path.iterdir())
    assert main(["report", "-o", str(out), *REPORT, *argv]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("kinerr: error: "), captured.err
    assert captured.err.count("\n") == 1, captured.err
    assert message in captured.err, captured.err
    assert "Traceback" not in captured.err
    assert captured.out == ""
    assert set(tmp_path.iterdir()) == before  # no report written


def test_report_with_a_missing_calibration_file(tmp_path, capsys):
    _fails(capsys, tmp_path, ["--calibration", str(tmp_path / "none.json")], "calibration result")
    _fails(capsys, tmp_path, ["--calibration", str(tmp_path)], "is a folder")


def test_report_with_a_bad_calibration_file(saved, tmp_path, capsys):
    data = json.loads(saved.read_text("utf-8"))
    data["residuals"]["fit_after"][0] = math.nan
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data), "utf-8")
    _fails(
        capsys,
        tmp_path,
        ["--calibration", str(bad)],
        f"kinerr: error: {bad}: not a kinerr calibration result: residuals.fit_after[0]: nan is not a finite number",
    )
    del data["rows"]
    bad.write_text(json.dumps(data), "utf-8")
    _fails(capsys, tmp_path, ["--calibration", str(bad)], "not a kinerr calibration result: rows: missing")
    bad.write_text("{", "utf-8")
    _fails(capsys, tmp_path, ["--calibration", str(bad)], "not a kinerr calibration result: not JSON")


def test_report_of_another_robot_than_the_calibration(saved, tmp_path, capsys):
    _fails(capsys, tmp_path, ["puma-560", "--calibration", str(saved)], "the result is of robot 'fanuc-lr-mate-100ib'")
    _fails(capsys, tmp_path, ["--errors", "full", "--calibration", str(saved)], "with error model 'parameters'")


# ------------------------------------------------------------------ warnings, the calibrated chain, per-axis plots


def test_fields_of_a_newer_result_are_kept_as_they_are(saved):
    data = json.loads(saved.read_text("utf-8"))
    data["surplus"] = {"selection": ["dl1"], "rms": [0.1, 0.2]}
    assert calibration_result_from_dict(copy.deepcopy(data))["surplus"] == data["surplus"]


def _old(data: dict) -> dict:
    """The result as kinerr wrote it before warnings and per-axis residuals (the fields of then only)."""
    fields = (
        "robot error_model measurement poses errors base_frame target rank parameters condition_number "
        "rms_mm max_mm outliers units loss residuals rows target_rotation"
    ).split()
    return {k: v for k, v in data.items() if k in fields}


def _report(tmp_path, result: dict, *argv) -> str:
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result), "utf-8")
    out = tmp_path / "report.html"
    assert main(["report", *argv, "-o", str(out), *REPORT, "--static", "--calibration", str(path)]) == 0
    return out.read_text("utf-8")


def _calibration_html(html_text: str) -> str:
    start = html_text.index('<section id="calibration">')
    return html_text[start : html_text.index("</section>", start)]


WARNINGS = [
    {"code": "units-suspected", "message": "the measurements look like metres; give --units m"},
    {"code": "target-on-axis", "message": "the target is 0.1 mm from the axis of joint 6 <check>"},
]


def test_warnings_come_first_in_the_section(saved, tmp_path, capsys):
    data = json.loads(saved.read_text("utf-8"))
    data["warnings"] = WARNINGS
    section = _calibration_html(_report(tmp_path, data))
    body = section.split("</h2>", 1)[1]
    assert body.startswith('<div id="calibration-warnings"'), body[:200]
    block = body.split("</div>", 1)[0]
    lines = [html.unescape(re.sub(r"<[^>]+>", "", p)) for p in re.findall(r"<p [^>]*>(.*?)</p>", block)]
    assert lines == [f"warning: {w['message']}" for w in WARNINGS]
    assert 'data-code="units-suspected"' in block
    assert 'data-code="target-on-axis"' in block
    assert "&lt;check&gt;" in block  # escaped
    assert section.index("calibration-warnings") < section.index("<h3>")


def test_no_warnings_no_warning_block(saved, tmp_path, capsys):
    data = json.loads(saved.read_text("utf-8"))
    data["warnings"] = []
    assert "calibration-warnings" not in _report(tmp_path, data)
    data.pop("warnings")
    html_text = _report(tmp_path, data)
    assert "calibration-warnings" not in html_text
    assert "warning:" not in _calibration_html(html_text)


def test_an_old_result_without_warnings_or_vectors_still_renders(saved, tmp_path, capsys):
    old = _old(json.loads(saved.read_text("utf-8")))
    assert "warnings" not in old
    assert "residual_vectors" not in old
    result = read_calibration_result(saved)
    checked = calibration_result_from_dict(copy.deepcopy(old))
    assert checked["warnings"] == []
    assert "residual_vectors" not in checked
    html_text = _report(tmp_path, old)
    section = _section(html_text)
    assert [a["id"] for a in section.images] == ["plot-calibration_residuals", "plot-calibration_histogram"]
    text = " ".join("".join(section.text).split())
    assert "No per-axis residuals plot: the result file has no per-pose residual vectors" in text
    assert section.headings[0] == "Calibrated chain"
    _chain, errors, _frame, _residuals = section.tables
    assert [row[2] for row in errors[1:]] == [_g(e["value"]) for e in result["errors"].values()]


def test_no_identified_error_is_an_example_value_and_no_mathtext(reports):
    with_, _ = reports
    html_text = with_.read_text("utf-8")
    section = _section(html_text)
    for table in section.tables:
        assert all("example" not in cell for cell in table[0]), table[0]
    assert "identified error" in section.tables[0][0]
    assert "identified error" in section.tables[1][0]
    assert "example value" not in _calibration_html(html_text)
    assert "mathdefault" not in html_text
    assert "\\mathdefault" not in html_text


def test_the_chain_of_a_joints_robot_as_written(reports, saved, fanuc):
    """fanuc (joints table, parameters model): every origin and rpy as written, the
    parameter's error on its cell, calibrated = nominal + error; the joint zeros dq_i."""
    with_, _ = reports
    result = read_calibration_result(saved)
    chain = _section(with_.read_text("utf-8")).tables[0]
    assert chain[0] == [
        "frame",
        "cell",
        "unit",
        "nominal",
        "error",
        "identified error",
        "standard error",
        "status",
        "calibrated",
    ]
    robot = fanuc.robot
    nominal = dict(robot.parameters)
    lines, frame = {}, None
    for row in chain[1:]:
        frame = row[0] or frame
        lines[(frame, row[1])] = row
    assert len(lines) == 7 * robot.n + 6
    for i, joint in enumerate([*robot.joints, None], start=1):
        fixed = joint.fixed if joint else robot.tool
        where = f"joint {i}" if joint else "tool"
        for k, axis in enumerate("xyz"):
            row = lines[(where, axis)]
            written = str(fixed.origin[k])
            if written in nominal:  # a parameter: its error acts on the cell
                e = result["errors"][f"d{written}"]
                assert row[4] == f"d{written}"
                assert row[5] == _g(e["value"])
                assert row[7] == e["status"]
                assert float(row[3]) == nominal[written]
                assert float(row[8]) == pytest.approx(nominal[written] + e["value"], rel=1e-9)
            else:
                assert row[4] == "none"
                assert row[7] == "exact"
                assert float(row[3]) == float(written) == float(row[8])
        for label in ("roll", "pitch", "yaw"):
            assert float(lines[(where, label)][3]) == float(lines[(where, label)][8]) == 0.0
        if joint:
            row, e = lines[(where, "joint zero")], result["errors"][f"dq{i}"]
            assert row[4] == f"dq{i}"
            assert row[5] == _g(e["value"])
            assert row[6] == _g(e["std"])
            assert float(row[8]) == pytest.approx(e["value"], rel=1e-9, abs=1e-12)


#: The PUMA 560's DH table (standard, puma-560.toml): theta, d, a, alpha per row, deg and mm.
PUMA_DH = [(0, 0, 0, 90), (0, 0, 431.8, 0), (0, 150.05, 20.3, -90), (0, 431.8, 0, 90), (0, 0, 0, -90), (0, 0, 0, 0)]


@pytest.fixture(scope="module")
def puma_saved(puma, tmp_path_factory):
    """A calibration of the PUMA 560 with its DH error model, from simulated data with DH errors."""
    robot = puma.robot
    rng = np.random.default_rng(11)
    truth = {name: rng.normal(0.0, 0.05 if unit == "mm" else 0.01) for name, unit in robot.error_units}
    truth |= {f"dq{i}": rng.normal(0.0, 0.01) for i in range(1, 7)}
    q = random_poses(puma, 40, pose_limits(robot), seed=3)
    B, t = random_frames(7)
    sim = simulate(puma, q, truth, MeasurementSetup(base_frame=B, target=t, noise_mm=0.005), seed=8)
    data = measurements_from_csv_text(measurements_csv(sim.q, sim.measured), robot, "puma.csv")
    fit, holdout = split(data, 0.2, 1)
    run_ = calibrate(puma, fit, holdout)
    path = tmp_path_factory.mktemp("puma") / "puma.json"
    path.write_text(calibration_result_json(run_, puma), "utf-8")
    return path


def test_a_dh_robot_shows_its_dh_table_with_nominal_error_and_calibrated(puma_saved, tmp_path, capsys):
    result = read_calibration_result(puma_saved)
    assert result["error_model"] == "dh"
    html_text = _report(tmp_path, json.loads(puma_saved.read_text("utf-8")), "puma-560", "--errors", "dh")
    section = _section(html_text)
    assert section.headings[0] == "Calibrated chain"
    chain = section.tables[0]
    assert chain[0][0] == "DH row"
    assert chain[0][3:] == ["nominal", "error", "identified error", "standard error", "status", "calibrated"]
    cells, where = {}, None
    for row in chain[1:]:
        where = row[0] or where
        cells[(where, row[1])] = row
    assert len(cells) == 4 * 6
    units = {"theta": "deg", "d": "mm", "a": "mm", "alpha": "deg"}
    errors_of = {"theta": "dq{i}", "d": "dd{i}", "a": "da{i}", "alpha": "dalpha{i}"}
    shown = set()
    for i, row_values in enumerate(PUMA_DH, start=1):
        for column, nominal in zip(("theta", "d", "a", "alpha"), row_values):
            row = cells[(f"row {i}", column)]
            name = errors_of[column].format(i=i)
            e = result["errors"][name]
            assert row[2] == units[column]
            assert float(row[3]) == pytest.approx(nominal, abs=1e-12)  # the DH table, not zeros
            assert row[4] == name
            assert row[5] == _g(e["value"])
            assert row[6] == _g(e["std"])
            assert row[7] == e["status"]
            assert float(row[8]) == pytest.approx(nominal + e["value"], rel=1e-9, abs=1e-12)
            shown.add(name)
    assert shown == set(result["errors"])  # every error of the dh model on its cell
    identified = [n for n, e in result["errors"].items() if e["status"] == "identified" and abs(e["value"]) > 1e-6]
    assert identified, result["errors"]
    a2 = cells[("row 2", "a")]
    assert float(a2[8]) != float(a2[3])  # a calibrated value differs from the nominal one
    assert "example value" not in _calibration_html(html_text)
    assert "mathdefault" not in html_text


def test_log_tick_labels_are_plain_text():
    import matplotlib

    from kinerr.output import plots

    assert plots.log_tick_label(1.0) == "1"
    assert plots.log_tick_label(0.05) == "0.05"
    assert plots.log_tick_label(1e-9) == "10⁻⁹"
    assert plots.log_tick_label(1e5) == "10⁵"
    for low, high in ((1e-11, 1e-9), (0.004, 0.6), (0.02, 0.05), (1e-3, 300.0)):
        residuals = {
            "fit_before": [high, high / 2],
            "fit_after": [low, low * 2],
            "holdout_before": [],
            "holdout_after": [],
        }
        rows = {"fit": [1, 2], "holdout": []}
        with matplotlib.rc_context({"text.parse_math": False}):
            figure = plots.calibration_residuals_figure(residuals, rows, "t")
            figure.canvas.draw() if figure.canvas is not None else None
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            FigureCanvasAgg(figure).draw()
            (ax,) = figure.axes
            labels = [t.get_text() for t in ax.yaxis.get_ticklabels(which="both")]
        shown = [text for text in labels if text]
        assert shown, (low, high, labels)
        for text in shown:
            assert "$" not in text, text
            assert "\\" not in text, text
            assert "mathdefault" not in text, text
    png = plots.calibration_residuals_png(residuals, rows, "t")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def pose_run(puma):
    """A calibration of the PUMA 560 from simulated pose data (positions and orientations)."""
    from kinerr.analysis.calibration import rotation_log
    from kinerr.analysis.calibration.model import frame_matrix
    from kinerr.units import DEG

    robot = puma.robot
    rng = np.random.default_rng(1)
    truth = {name: rng.normal(0.0, 0.05 if unit == "mm" else 0.01) for name, unit in robot.error_units}
    truth |= {f"dq{i}": rng.normal(0.0, 0.01) for i in range(1, 7)}
    q = random_poses(puma, 40, pose_limits(robot), seed=3)
    B, t = random_frames(7)
    setup = MeasurementSetup(
        base_frame=B, target=frame_matrix(np.eye(3), t), noise_mm=0.005, noise_deg=0.001, pose=True
    )
    sim = simulate(puma, q, truth, setup, seed=8)
    text = measurements_csv(sim.q, sim.measured, rotation_log(sim.measured_rotation) / DEG)
    fit, holdout = split(measurements_from_csv_text(text, robot, "pose.csv"), 0.2, 1)
    return calibrate(puma, fit, holdout, MeasurementSetup(pose=True))


def test_pose_data_show_the_orientation_residuals(pose_run, puma, tmp_path, capsys):
    result = calibration_result_dict(pose_run, puma)
    orientation = result["orientation_residuals"]
    np.testing.assert_allclose(orientation["fit_after"], pose_run.calibration.orientation_residuals, atol=1e-9)
    np.testing.assert_allclose(orientation["fit_before"], pose_run.registration.orientation_residuals, atol=1e-9)
    np.testing.assert_allclose(result["residual_vectors"]["fit_after"], pose_run.calibration.residuals, atol=1e-9)
    assert read_calibration_result_text(result)["orientation_residuals"] == orientation
    html_text = _report(tmp_path, result, "puma-560")
    section = _section(html_text)
    assert section.headings[-1] == "Orientation residuals"
    assert [a["id"] for a in section.images][-1] == "plot-calibration_orientation"
    table = section.tables[-1]
    assert table[0] == ["set", "poses", "RMS before (deg)", "RMS after (deg)", "max before (deg)", "max after (deg)"]
    for row, part in zip(table[1:], ("fit", "holdout")):
        angles = {w: np.linalg.norm(orientation[f"{part}_{w}"], axis=1) for w in ("before", "after")}
        assert row[1] == str(len(angles["after"]))
        assert row[2:] == [
            _g(math.sqrt(np.mean(angles["before"] ** 2))),
            _g(math.sqrt(np.mean(angles["after"] ** 2))),
            _g(angles["before"].max()),
            _g(angles["after"].max()),
        ]
    fit_angles = np.linalg.norm(pose_run.calibration.orientation_residuals, axis=1)
    assert float(table[1][3]) == pytest.approx(math.sqrt(np.mean(fit_angles**2)), rel=1e-5)
    # an older pose result without them: a note, no plot
    old = _old(result)
    section = _section(_report(tmp_path, old, "puma-560"))
    assert "plot-calibration_orientation" not in [a["id"] for a in section.images]
    assert "The result file has no orientation residuals" in " ".join("".join(section.text).split())


def read_calibration_result_text(result: dict) -> dict:
    return calibration_result_from_dict(json.loads(json.dumps(result)))


def test_the_chain_with_frame_errors_of_the_full_model(fanuc_full, tmp_path, capsys):
    """fanuc with the "full" model: each origin coordinate moved by its frame error (the
    fixed rotations are the identity), the rpy by the three rotation errors together."""
    robot = fanuc_full.robot
    rng = np.random.default_rng(5)
    truth = {name: rng.normal(0.0, 0.05 if unit == "mm" else 0.01) for name, unit in robot.error_units}
    q = random_poses(fanuc_full, 40, pose_limits(robot), seed=3)
    B, t = random_frames(2)
    sim = simulate(fanuc_full, q, truth, MeasurementSetup(base_frame=B, target=t, noise_mm=0.002), seed=6)
    run_ = calibrate(fanuc_full, measurements_from_csv_text(measurements_csv(sim.q, sim.measured), robot, "f.csv"))
    result = calibration_result_dict(run_, fanuc_full)
    chain = _section(_report(tmp_path, result, "--errors", "full")).tables[0]
    lines, where = {}, None
    for row in chain[1:]:
        where = row[0] or where
        lines[(where, row[1])] = row
    nominal = dict(robot.parameters)
    moved = 0
    for i, fixed in enumerate([*(j.fixed for j in robot.joints), robot.tool], start=1):
        where = f"joint {i}" if i <= robot.n else "tool"
        for k, axis in enumerate("xyz"):
            row, name = lines[(where, axis)], f"dt{axis}{i}"
            e = result["errors"][name]
            written = str(fixed.origin[k])
            assert row[4] == name
            assert row[5] == _g(e["value"])
            assert float(row[3]) == nominal.get(written, float(written) if written.lstrip("-").isdigit() else 0)
            assert float(row[8]) == pytest.approx(float(row[3]) + e["value"], rel=1e-9, abs=1e-12)
            moved += e["value"] != 0
        for label in ("roll", "pitch", "yaw"):
            assert lines[(where, label)][4] == f"drx{i} + dry{i} + drz{i}"
    assert moved > 0


def test_a_result_too_large_with_its_per_axis_residuals_is_saved_without_them(run, fanuc, monkeypatch):
    from kinerr.output import calibration_report

    text = calibration_result_json(run, fanuc)
    data = json.loads(text)
    without = {k: v for k, v in data.items() if k != "residual_vectors"}
    small = len((json.dumps(without, indent=1) + "\n").encode("utf-8"))
    assert small < len(text.encode("utf-8"))
    monkeypatch.setattr(calibration_report, "MAX_CALIBRATION_RESULT_BYTES", small)
    saved = json.loads(calibration_result_json(run, fanuc))
    assert saved == without
    assert "residual_vectors" not in calibration_result_from_dict(saved)
