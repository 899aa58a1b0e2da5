"""The HTML report: self-contained, with the numbers of the library, and
rendered by a real browser (headless Chromium) with its equations, tables
and images; a screenshot is saved."""

import base64
import json
import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from analysis_fixtures import RPR_ROBOT, toml_text

from kinerr.cli import main
from kinerr.numeric import analyze, example_inputs
from kinerr.symbolic import derive_model


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _tags(text: str) -> list:
    parser = _Tags()
    parser.feed(text)
    return parser.tags


def _robot_file(tmp_path) -> Path:
    path = tmp_path / "rpr.toml"
    path.write_text(toml_text(RPR_ROBOT))
    return path


@pytest.mark.parametrize("equations", ["full", "compact"])
def test_report_is_self_contained_and_holds_the_numbers(tmp_path, capsys, equations):
    out = tmp_path / "r.html"
    assert (
        main(
            [
                "report",
                str(_robot_file(tmp_path)),
                "-o",
                str(out),
                "--samples",
                "3000",
                "--equations",
                equations,
                "--format",
                "json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    text = out.read_text("utf-8")
    tags = _tags(text)
    names = [t for t, _ in tags]
    assert "script" not in names
    assert "link" not in names
    assert "iframe" not in names
    images = [a for t, a in tags if t == "img"]
    assert len(images) == 4
    for attrs in images:
        assert attrs["src"].startswith("data:image/png;base64,")
        assert base64.b64decode(attrs["src"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    for t, attrs in tags:
        for key in ("src", "href"):
            assert not attrs.get(key, "").startswith(("http:", "https:", "//", "file:")), (t, attrs)
    assert names.count("math") >= 3 * 5 + 9  # every component of p, R, v, w, vd, wd
    assert names.count("table") >= 10
    robot = __import__("kinerr.robot", fromlist=["robot_from_dict"]).robot_from_dict(RPR_ROBOT, "rpr")
    delta = analyze(derive_model(robot), example_inputs(robot)).delta
    for x in delta["v"]:
        assert f"{x:.6f}" in text
    assert summary["file"] == str(out)
    assert summary["tolerance"]["samples"] == 3000
    assert summary["sensitivity"]["v"]["exact"] == pytest.approx(list(delta["v"]), rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--waypoints", "0,0,0,0,0"], "too few waypoints"),
        (["--tol", "dl9=1"], "tolerance for unknown error 'dl9'"),
        (["--samples", "-5"], "the number of samples must be an integer from 1"),
    ],
)
def test_report_bad_input_writes_nothing(argv, message, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "-o", str(out), "--equations", "full", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_report_to_a_folder_is_refused(tmp_path, capsys):
    assert main(["report", "-o", str(tmp_path), "--equations", "full"]) == 2
    assert "is a folder" in capsys.readouterr().err


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("Chromium is not installed (CI installs the Debian package 'chromium')")
    pytest.skip("Chromium is not installed")


_CHECK = """<pre id="kinerr-check"></pre><script>
window.addEventListener("load", function () {
  document.querySelectorAll("details").forEach(function (d) { d.open = true; });
  var shifted = 0, subs = document.querySelectorAll("msub");
  subs.forEach(function (s) {
    var base = s.children[0].getBoundingClientRect(), sub = s.children[1].getBoundingClientRect();
    if (sub.bottom > base.bottom + 1 && sub.height > 0) shifted++;
  });
  var images = Array.from(document.images);
  var maths = Array.from(document.querySelectorAll("math"));
  var rows = Array.from(document.querySelectorAll("table tr")).filter(function (r) {
    return r.getBoundingClientRect().height > 0; });
  document.getElementById("kinerr-check").textContent = JSON.stringify({
    msub: subs.length, msub_shifted: shifted,
    math: maths.length, math_laid_out: maths.filter(function (m) {
      var b = m.getBoundingClientRect(); return b.width > 0 && b.height > 0; }).length,
    images: images.length, images_decoded: images.filter(function (i) {
      return i.complete && i.naturalWidth > 100 && i.getBoundingClientRect().width > 100; }).length,
    table_rows: rows.length, height: document.documentElement.scrollHeight});
});
</script></body>"""


def _run(command: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("equations", ["compact", "full"])
def test_report_renders_in_headless_chromium(tmp_path, capsys, equations):
    browser = _chromium()
    report = tmp_path / "report.html"
    assert main(["report", "-o", str(report), "--samples", "20000", "--equations", equations]) == 0
    capsys.readouterr()
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        f"--user-data-dir={tmp_path / 'profile'}",
    ]
    # the layout, measured inside the browser by a checking copy of the page
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text("utf-8").replace("</body>", _CHECK), "utf-8")
    dom = _run([browser, *flags, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()])
    assert 'id="kinerr-check">{' in dom.stdout, dom.stderr[-2000:]
    check = json.loads(dom.stdout.split('id="kinerr-check">', 1)[1].split("</pre>", 1)[0])
    assert check["math"] >= 24, check
    assert check["math_laid_out"] == check["math"], check
    assert check["msub"] > 50, check
    assert check["msub_shifted"] >= 0.95 * check["msub"], check  # MathML layout
    assert check["images"] == 4, check
    assert check["images_decoded"] == 4, check
    assert check["table_rows"] > 80, check
    # the screenshot of the report itself
    shot = tmp_path / "report.png"
    result = _run([browser, *flags, "--window-size=1280,2400", f"--screenshot={shot}", report.as_uri()])
    assert shot.exists(), result.stderr[-2000:]
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"))
    assert pixels.shape == (2400, 1280)
    assert (pixels < 128).mean() > 0.01
    assert (pixels > 200).mean() > 0.5
    target = os.environ.get("KINERR_SCREENSHOT_DIR")
    if target:
        Path(target).mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, Path(target) / f"report-{equations}.png")
    with capsys.disabled():
        print(f"\nreport screenshot: {shot}")
