"""The HTML report: self-contained, with the numbers of the library, and
rendered by a real browser (headless Chromium) with its equations, tables,
images and the interactive picture of the robot (without a script error); a
screenshot is saved."""

import base64
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text
from helpers.browser import LAYOUT_CHECK, chromium, html_tags, run_browser, watch_in_chromium

from kinerr.cli import main
from kinerr.numeric import analyze, example_inputs
from kinerr.symbolic import derive_model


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
                *(["--static"] if equations == "full" else []),
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    text = out.read_text("utf-8")
    tags = html_tags(text)
    names = [t for t, _ in tags]
    if equations == "full":  # --static: no script at all
        assert "script" not in names
    else:  # plotly.js inline once, and the figure's own script
        from plotly.offline import get_plotlyjs

        scripts = [a for t, a in tags if t == "script"]
        assert len(scripts) == 2
        assert all("src" not in a for a in scripts)
        assert text.count(get_plotlyjs()[:2000]) == 1
    assert "link" not in names
    assert "iframe" not in names
    images = [a for t, a in tags if t == "img"]
    assert len(images) == 6  # sensitivity, tolerance, trajectory (2), robot picture, error map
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


def test_report_picture_and_error_map_are_the_models(tmp_path, capsys):
    from kinerr.analysis.error_map import error_map
    from kinerr.numeric.frames import chain_frames
    from kinerr.output.robot_figure import figure_data
    from kinerr.robot import robot_from_dict

    out = tmp_path / "r.html"
    argv = ["report", str(_robot_file(tmp_path)), "-o", str(out), "--samples", "500", "--equations", "full"]
    assert main([*argv, "--map-joints", "1,3", "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    text = out.read_text("utf-8")
    robot = robot_from_dict(RPR_ROBOT, "rpr")
    model = derive_model(robot)
    inputs = example_inputs(robot)
    frames = chain_frames(model, inputs)
    assert summary["picture"]["exaggeration"] == frames.exaggeration
    traces = {t["name"]: t for t in figure_data(text)}
    for name, origins in (
        ("nominal chain", frames.nominal_origins),
        (f"real chain, deviations x {frames.exaggeration:g}", frames.shown_origins),
    ):
        trace = traces[name]
        np.testing.assert_allclose(np.column_stack([trace["x"], trace["y"], trace["z"]]), origins, rtol=0, atol=1e-12)
    assert f"K = {frames.exaggeration:g}" in text
    m = error_map(model, inputs, joints=(1, 3))
    assert summary["error_map"]["joints"] == [1, 3]
    assert summary["error_map"]["worst"]["delta_mm"] == pytest.approx(m.worst[2], rel=1e-12)
    assert f"Largest {m.worst[2]:.4g} mm at q1 = {m.worst[0]:.6g} deg" in text
    tags = html_tags(text)
    ids = [a.get("id") for t, a in tags if t == "img"]
    assert "plot-robot" in ids
    assert "plot-error_map" in ids
    # --static: the same picture as an image, no script
    static = tmp_path / "s.html"
    assert main(["report", str(_robot_file(tmp_path)), "-o", str(static), "--samples", "500", "--static"]) == 0
    assert "script" not in [t for t, _ in html_tags(static.read_text("utf-8"))]
    capsys.readouterr()


@pytest.mark.parametrize("joints", ["1,1", "0,2", "1,4", "1", "1,2,3", "x,1", "1.5,2"])
def test_report_bad_map_joints_writes_nothing(joints, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", str(_robot_file(tmp_path)), "-o", str(out), "--map-joints", joints]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: --map-joints")
    assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rpr.toml"]


def test_report_to_a_folder_is_refused(tmp_path, capsys):
    assert main(["report", "-o", str(tmp_path), "--equations", "full"]) == 2
    assert "is a folder" in capsys.readouterr().err


@pytest.mark.parametrize("equations", ["recursive", "compact", "full"])
def test_report_renders_in_headless_chromium(tmp_path, capsys, equations):
    """Every MathML subscript (``<msub>``: σ6, d4, dd4, ...) laid out below its base's
    baseline and smaller, as MathML Core lays it out: not on the baseline, where
    ``σ6 = d4 + dd4`` would read as products."""
    browser = chromium()
    report = tmp_path / "report.html"
    form = [] if equations == "recursive" else ["--equations", equations]  # recursive: the default
    assert main(["report", "-o", str(report), "--samples", "20000", *form]) == 0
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
    probe.write_text(report.read_text("utf-8").replace("</body>", LAYOUT_CHECK), "utf-8")
    dom = run_browser([browser, *flags, "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()])
    assert 'id="kinerr-check">{' in dom.stdout, dom.stderr[-2000:]
    check = json.loads(dom.stdout.split('id="kinerr-check">', 1)[1].split("</pre>", 1)[0])
    assert check["math"] >= 24, check
    assert check["math_laid_out"] == check["math"], check
    assert check["msub"] > 50, check
    assert check["msub_shifted"] >= 0.95 * check["msub"], check  # MathML layout
    assert check["msub_smaller"] >= 0.95 * check["msub"], check
    assert check["mfrac_stacked"] == check["mfrac"], check
    assert check["images"] == 6, check
    assert check["images_decoded"] == 6, check
    assert check["table_rows"] > 80, check
    # the interactive picture: drawn by plotly.js, without a script error
    record, console = watch_in_chromium(report.read_text("utf-8"), tmp_path, "watch")
    assert record["errors"] == [], record
    assert console == [], console
    assert record["plots"] == 1, record
    assert record["canvases"] >= 1, record
    # the screenshot of the report itself
    shot = tmp_path / "report.png"
    result = run_browser([browser, *flags, "--window-size=1280,2400", f"--screenshot={shot}", report.as_uri()])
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
