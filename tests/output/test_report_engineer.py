"""The report an engineer reads (issue 22, item 2): fast by default (the recursive
form, collapsed; the sigma listing only with --equations compact), a one-screen
summary followed by the calibrated chain or the example, a DH robot's DH table
(nominal, identified error, calibrated value, checked against the calibration
result), the PDF of the same report (its tables' text extracted), the
``wrote PATH (what)`` line and the progress lines on stderr."""

import json
import os
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text
from helpers.browser import LAYOUT_CHECK, chromium, run_browser

from kinerr.cli import main
from kinerr.numeric import analyze, example_inputs, with_overrides
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

#: The PUMA 560's DH table (standard, puma-560.toml): theta, d, a, alpha per row, deg and mm.
PUMA_DH = [(0, 0, 0, 90), (0, 0, 431.8, 0), (0, 150.05, 20.3, -90), (0, 431.8, 0, 90), (0, 0, 0, -90), (0, 0, 0, 0)]
FAST = ["--samples", "500"]
ALPHA = "\u03b1 (deg)"


class _Page(HTMLParser):
    """The sections in order, every table (by id where it has one) as rows of cell
    texts, and for every <math> whether it sits inside a <details>."""

    def __init__(self):
        super().__init__()
        self.sections, self.tables, self.by_id = [], [], {}
        self.details = 0
        self.math_outside_details = self.math = 0
        self._cell = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self.sections.append(attrs.get("id"))
        elif tag == "details":
            self.details += 1
        elif tag == "math":
            self.math += 1
            self.math_outside_details += self.details == 0
        elif tag == "table":
            self.tables.append([])
            if attrs.get("id"):
                self.by_id[attrs["id"]] = self.tables[-1]
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "details":
            self.details -= 1
        elif tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _page(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    return page


@pytest.fixture(scope="module")
def puma_calibration(tmp_path_factory):
    """``kinerr simulate-measurements`` and ``kinerr calibrate --save`` of the PUMA 560, as an engineer runs them."""
    folder = tmp_path_factory.mktemp("puma")
    csv, saved = folder / "m.csv", folder / "cal.json"
    argv = ["simulate-measurements", "puma-560", "--poses", "40", "--seed", "5", "--noise", "0.01", "-o", str(csv)]
    assert main(argv) == 0
    assert main(["calibrate", "puma-560", str(csv), "--save", str(saved)]) == 0
    return saved


@pytest.fixture(scope="module")
def puma_report(puma_calibration, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "rep.html"
    assert main(["report", "puma-560", "--calibration", str(puma_calibration), "-o", str(out), "--static"]) == 0
    return out.read_text("utf-8")


def test_default_report_is_the_recursive_form_collapsed(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "puma-560", "-o", str(out), *FAST, "--static"]) == 0
    text = out.read_text("utf-8")
    page = _page(text)
    assert page.sections[:3] == ["summary", "example", "robot"]  # the example table right after the summary
    assert "equations" in page.sections
    assert "recursive" not in page.sections
    assert 'class="where"' not in text  # no sigma listing unless asked
    assert page.math > 200  # the recursive form's assignments, as MathML ...
    assert page.math_outside_details == 0  # ... every one collapsed behind a <details>
    assert 'xmlns="http://www.w3.org/1998/Math/MathML"' in text
    assert "<mfenced" not in text  # not MathML Core: Chromium does not lay it out
    # --full-equations (--equations compact): the sigma listing, collapsed as well
    small, robot = tmp_path / "c.html", tmp_path / "rpr.toml"
    robot.write_text(toml_text(RPR_ROBOT))
    assert main(["report", str(robot), "-o", str(small), *FAST, "--static", "--full-equations"]) == 0
    compact = _page(small.read_text("utf-8"))
    assert 'class="where"' in small.read_text("utf-8")
    assert compact.math_outside_details == 0
    capsys.readouterr()


def test_a_dh_robot_shows_its_dh_table_not_zero_origins(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "puma-560", "-o", str(out), *FAST, "--static"]) == 0
    table = _page(out.read_text("utf-8")).by_id["dh-table"]
    assert table[0][:6] == ["DH row", "joint", "θ (deg)", "d (mm)", "a (mm)", ALPHA]
    assert [[float(x) for x in row[2:6]] for row in table[1:]] == [list(map(float, r)) for r in PUMA_DH]
    assert table[2][-1] == "dq2, dd2, da2, dalpha2"  # the errors acting on row 2's cells
    capsys.readouterr()


def test_the_calibrated_dh_table_is_nominal_plus_identified(puma_report, puma_calibration):
    result = json.loads(puma_calibration.read_text("utf-8"))
    page = _page(puma_report)
    assert page.sections[:4] == ["summary", "robot", "calibration", "example"]
    table = page.by_id["dh-table"]
    assert table[0] == ["DH row", "joint", "", "θ (deg)", "d (mm)", "a (mm)", ALPHA]
    rows = table[1:]
    assert len(rows) == 3 * 6
    names = {"θ (deg)": "dq{i}", "d (mm)": "dd{i}", "a (mm)": "da{i}", ALPHA: "dalpha{i}"}
    seen = set()
    for i in range(1, 7):
        nominal, identified, calibrated = rows[3 * (i - 1) : 3 * i]
        assert (nominal[0], nominal[2], identified[2], calibrated[2]) == (
            str(i),
            "nominal",
            "identified error",
            "calibrated",
        )
        for k, pattern in enumerate(names.values(), start=3):
            e = result["errors"][pattern.format(i=i)]
            n, d, c = float(nominal[k]), float(identified[k].split()[0]), float(calibrated[k])
            assert n == pytest.approx(PUMA_DH[i - 1][k - 3], abs=1e-12)
            assert d == pytest.approx(e["value"], rel=1e-5, abs=1e-12)  # the result's number (6 digits)
            assert c == pytest.approx(PUMA_DH[i - 1][k - 3] + e["value"], rel=1e-9, abs=1e-9)  # nominal + identified
            assert identified[k].endswith("" if e["status"] == "identified" else f"({e['status']})")
            seen.add(pattern.format(i=i))
    assert seen == set(result["errors"])
    assert any(float(r[5]) != float(n[5]) for n, r in zip(rows[0::3], rows[2::3]))  # a calibrated a differs


def test_a_calibrated_report_says_identified_and_its_real_robot_is_the_calibrated_one(puma_report, puma_calibration):
    result = json.loads(puma_calibration.read_text("utf-8"))
    assert "example value" not in puma_report
    page = _page(puma_report)
    errors = next(t for t in page.tables if t[0][:3] == ["error", "unit", "identified"])
    assert [row[0] for row in errors[1:]] == list(result["errors"])
    assert [float(row[2]) for row in errors[1:]] == pytest.approx(
        [e["value"] for e in result["errors"].values()], rel=1e-5, abs=1e-12
    )
    # the example's real robot: the identified errors (an independent evaluation of the model)
    robot = load_robot("puma-560")
    identified = {k: e["value"] for k, e in result["errors"].items()}
    base = example_inputs(robot)
    inputs = with_overrides(
        robot,
        base,
        dq=[identified[f"dq{i}"] for i in range(1, 7)],
        values={k: v for k, v in identified.items() if not re.fullmatch(r"dq\d+", k)},
    )
    delta = analyze(derive_model(robot), inputs).delta
    for x in delta["position"]:
        assert f"{x:.6f}" in puma_report
    # the summary's headline numbers are the result's
    summary = puma_report.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    assert f"{result['rms_mm']['fit_before']:.4g}" in summary
    assert f"{result['rms_mm']['fit_after']:.4g}" in summary
    assert f"{np.linalg.norm(delta['position']):.4g}" in summary


def test_wrote_line_quiet_and_progress(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "fanuc-lr-mate-100ib", "-o", str(out), *FAST, "--static"]) == 0
    captured = capsys.readouterr()
    assert re.fullmatch(rf"wrote {re.escape(str(out))} \(HTML report, [0-9.]+ [kM]B\)\n", captured.out), captured.out
    assert captured.err == ""  # not a terminal: no progress
    assert main(["report", "fanuc-lr-mate-100ib", "-o", str(out), *FAST, "--static", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert (
        main(["report", "fanuc-lr-mate-100ib", "-o", str(out), *FAST, "--static", "--progress", "--format", "json"])
        == 0
    )
    captured = capsys.readouterr()
    assert json.loads(captured.out)["file"] == str(out)
    lines = captured.err.splitlines()
    assert lines[-1].startswith(f"wrote {out} (HTML report")  # stdout carries the JSON
    assert any(re.fullmatch(r"report: tolerance analysis \(500 samples\) \(\d+\.\d s\)", x) for x in lines), lines
    assert lines[-2].startswith("report: done (")


def test_pdf_of_the_report_with_the_tables_text(puma_calibration, tmp_path, capsys):
    chromium()  # skipped without a browser outside CI
    try:
        from pypdf import PdfReader
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("pypdf is not installed (the test extra of pyproject.toml)")
        pytest.skip("pypdf is not installed")
    out = tmp_path / "report.pdf"
    assert main(["report", "puma-560", "--calibration", str(puma_calibration), "-o", str(out)]) == 0
    assert re.fullmatch(rf"wrote {re.escape(str(out))} \(PDF report, .+\)\n", capsys.readouterr().out)
    data = out.read_bytes()
    assert data.startswith(b"%PDF")
    assert len(data) > 50_000
    reader = PdfReader(out)
    assert len(reader.pages) >= 5
    text = " ".join(" ".join(page.extract_text().split()) for page in reader.pages)
    result = json.loads(puma_calibration.read_text("utf-8"))
    for words in (
        "Summary",
        "Kinematic chain: the calibrated DH table",
        "identified error",
        "calibrated",
        "Position residuals",
    ):
        assert words in text, words
    assert f"{result['rms_mm']['fit_after']:.4g}" in text
    assert "431.8" in text
    a2 = 431.8 + result["errors"]["da2"]["value"]
    assert f"{a2:.10g}" in text  # the calibrated a2 of the DH table


def test_pdf_without_a_browser_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KINERR_BROWSER", "no-such-browser-kinerr")
    out = tmp_path / "report.pdf"
    assert main(["report", "fanuc-lr-mate-100ib", "-o", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: cannot write a PDF: KINERR_BROWSER='no-such-browser-kinerr'")
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
    monkeypatch.delenv("KINERR_BROWSER")
    monkeypatch.setenv("PATH", str(tmp_path))  # no browser on the PATH
    assert main(["report", "fanuc-lr-mate-100ib", "-o", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert "no Chromium or Chrome on this machine" in err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_the_calibrated_puma_report_lays_out_subscripts_and_fractions_in_chromium(puma_report, tmp_path):
    """The issue's case (``σ6 = d4 + dd4`` read as products): in the report of the calibrated
    PUMA, every subscript below its base's baseline and smaller, every fraction stacked."""
    browser = chromium()
    probe = tmp_path / "probe.html"
    probe.write_text(puma_report.replace("</body>", LAYOUT_CHECK), "utf-8")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = run_browser([browser, *flags, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()])
    assert 'id="kinerr-check">{' in dom.stdout, dom.stderr[-2000:]
    check = json.loads(dom.stdout.split('id="kinerr-check">', 1)[1].split("</pre>", 1)[0])
    assert check["msub"] > 1000, check
    assert check["msub_shifted"] == check["msub"], check
    assert check["msub_smaller"] == check["msub"], check
    assert check["mfrac"] > 50, check
    assert check["mfrac_stacked"] == check["mfrac"], check
    assert check["math_laid_out"] == check["math"], check
