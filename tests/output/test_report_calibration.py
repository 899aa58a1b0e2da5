"""The calibration section of the HTML report: the saved calibration result
(``kinerr calibrate --save``) built from a run and read back with every field
checked, the section's numbers, its two plots, its rendering in headless
Chromium, and ``kinerr report --calibration`` with a bad file."""

import base64
import copy
import json
import math
import os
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
    errors = {f"dq{i}": v for i, v in enumerate(inputs.dq, start=1)} | dict(inputs.errors)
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
    assert set(result) - set(contract) == {"units", "loss", "residuals", "rows"}
    assert result["units"] == {row["name"]: row["unit"] for row in run.error_rows()}
    assert result["loss"] == "linear"
    assert result["rows"] == {"fit": list(run.fit.rows), "holdout": list(run.holdout.rows)}
    assert len(result["rows"]["fit"]) == 30
    assert len(result["rows"]["holdout"]) == 10
    residuals = result["residuals"]
    assert set(residuals) == set(SETS)
    np.testing.assert_allclose(residuals["fit_after"], np.linalg.norm(run.calibration.residuals, axis=1), rtol=1e-9)
    np.testing.assert_allclose(residuals["fit_before"], np.linalg.norm(run.registration.residuals, axis=1), rtol=1e-9)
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
    (_set("surplus", 1), "surplus: unknown field"),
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
    (_set("errors.dq2.status", "guessed"), "errors.dq2.status: 'guessed' is not one of identified, fixed"),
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


def test_report_with_calibration_holds_the_numbers_and_two_more_images(reports, saved, run, capsys):
    capsys.readouterr()
    with_, without = reports
    result = read_calibration_result(saved)
    plain, section = _section(without.read_text("utf-8")), _section(with_.read_text("utf-8"))
    assert plain.tables == []
    assert 'href="#calibration"' not in without.read_text("utf-8")
    assert 'href="#calibration"' in with_.read_text("utf-8")
    assert len(section.all_images) == len(plain.all_images) + 2
    assert [a["id"] for a in section.images] == ["plot-calibration_residuals", "plot-calibration_histogram"]
    for attrs in section.images:
        assert attrs["src"].startswith("data:image/png;base64,")
        assert base64.b64decode(attrs["src"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert section.headings == ["Identified errors", "Instrument frame and target", "Position residuals"]
    errors, frame, residuals = section.tables
    assert errors[0] == ["error", "unit", "value", "standard error", "status", "reason"]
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
    # errors (header + one row each), B (header + 4 rows), residuals (header + fit + held out)
    assert len(rows) == (1 + len(names)) + 5 + 3, rows
    assert [r[0] for r in rows[1 : 1 + len(names)]] == names
    assert [r[2] for r in rows[1 : 1 + len(names)]] == [_g(result["errors"][n]["value"]) for n in names]
    assert rows[-2][:3] == ["fit", "30", _g(result["rms_mm"]["fit_before"])]
    assert rows[-1][:4] == [
        "held out",
        "10",
        _g(result["rms_mm"]["holdout_before"]),
        _g(result["rms_mm"]["holdout_after"]),
    ]
    assert check["images"] == check["images_decoded"] == 2, check
    assert check["all_images_decoded"] == len(_section(without.read_text("utf-8")).all_images) + 2, check
    assert check["nav"][-1] == "Calibration"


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
