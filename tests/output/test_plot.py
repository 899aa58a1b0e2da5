"""``kinerr plot`` and the numbers behind it: the frames drawn are the model's own
(checked against a plain NumPy product of the robot's placements and against
Pinocchio's joint placements), the real chain is scaled exactly as documented,
the files are valid PNG, SVG and HTML with the data drawn, the HTML view runs in
headless Chromium without a script error, and bad input is one line, exit 2,
nothing written. Also the error map of the report (:mod:`kinerr.analysis.error_map`)."""

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text
from helpers.browser import html_tags, watch_in_chromium
from helpers.chain_oracle import numeric_placements, pinocchio_from_chain, random_errors
from helpers.oracles import rodrigues

from kinerr.analysis.error_map import error_map, joint_range, mapped_joints
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import analyze, example_inputs, with_overrides
from kinerr.numeric.frames import chain_frames, default_exaggeration
from kinerr.output.robot_figure import figure_data, figure_html, figure_png, figure_svg, robot_figure
from kinerr.robot import JointType, builtin_robot_names, load_robot
from kinerr.symbolic import derive_model

BUILTIN = sorted(builtin_robot_names())
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _oracle_frames(robot, inputs, with_errors: bool) -> tuple[np.ndarray, np.ndarray]:
    """``T(0,i)`` for i = 0..n+1 multiplied out in NumPy: ``Fixed_i`` (tests/helpers/chain_oracle.py,
    every error of the model) then the joint motion ``Rot(k, q + dq)`` or ``Trans(k (q + dq))``."""
    errors = dict(inputs.errors) if with_errors else {}
    placements = numeric_placements(robot, dict(inputs.parameters), errors)
    T = np.eye(4)
    out = [T]
    for k, (joint, fixed) in enumerate(zip(robot.joints, placements)):
        dq = inputs.dq[k] if with_errors else 0.0
        axis = np.array([float(c) for c in joint.axis])
        motion = np.eye(4)
        if joint.type is JointType.REVOLUTE:
            motion[:3, :3] = rodrigues(axis, math.radians(inputs.q[k] + dq))
        else:
            motion[:3, 3] = axis / np.linalg.norm(axis) * (inputs.q[k] + dq)
        T = T @ fixed @ motion
        out.append(T)
    out.append(T @ placements[-1])
    stack = np.array(out)
    return stack[:, :3, 3], stack[:, :3, :3]


def _random_inputs(robot, seed: int):
    rng = np.random.default_rng(seed)
    lo, hi = robot.joint_limits.T
    lo, hi = np.where(np.isfinite(lo), lo, -170.0), np.where(np.isfinite(hi), hi, 170.0)
    base = example_inputs(robot)
    return with_overrides(
        robot,
        base,
        q=list(rng.uniform(lo, hi)),
        dq=list(rng.uniform(-0.3, 0.3, robot.n)),
        values=random_errors(rng, robot),
    )


@pytest.mark.parametrize("errors", [None, "full"])
@pytest.mark.parametrize("name", BUILTIN)
def test_frames_are_the_models_and_match_a_plain_product_of_the_placements(name, errors):
    robot = load_robot(name, error_model=errors)
    model = derive_model(robot)
    for inputs in (example_inputs(robot), _random_inputs(robot, 7)):
        frames = chain_frames(model, inputs)
        scale = max(frames.size, 1.0)
        for with_errors, origins, rotations in (
            (False, frames.nominal_origins, frames.nominal_rotations),
            (True, frames.real_origins, frames.real_rotations),
        ):
            p, R = _oracle_frames(robot, inputs, with_errors)
            assert origins.shape == (robot.n + 2, 3)
            np.testing.assert_allclose(origins, p, rtol=0, atol=1e-9 * scale)
            np.testing.assert_allclose(rotations, R, rtol=0, atol=1e-12)
        # the last origin and rotation are the end effector of kinerr analyze
        a = analyze(model, inputs)
        np.testing.assert_allclose(frames.real_origins[-1], a.real["position"], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(frames.nominal_origins[-1], a.nominal["position"], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(frames.real_rotations[-1], a.real["rotation"], rtol=0, atol=1e-12)
        # joint axes a_i = R(0,i) k_i, unit vectors
        k = np.array([np.asarray(j.axis, float) / np.linalg.norm(np.asarray(j.axis, float)) for j in robot.joints])
        np.testing.assert_allclose(frames.real_axes, np.einsum("iab,ib->ia", frames.real_rotations[1:-1], k))
        np.testing.assert_allclose(np.linalg.norm(frames.nominal_axes, axis=1), 1.0, rtol=1e-12)
        assert (frames.nominal_origins[0] == 0).all()
        assert (frames.nominal_rotations[0] == np.eye(3)).all()


@pytest.mark.parametrize("name", ["fanuc-lr-mate-100ib", "puma-560", "stanford-arm"])
def test_frames_match_pinocchio_joint_placements(name):
    import pinocchio as pin

    robot = load_robot(name)
    model = derive_model(robot)
    inputs = _random_inputs(robot, 3)
    frames = chain_frames(model, inputs)
    placements = numeric_placements(robot, dict(inputs.parameters), dict(inputs.errors))
    pmodel, tool = pinocchio_from_chain(robot, placements)
    data = pmodel.createData()
    scale = np.array([math.pi / 180 if j.type is JointType.REVOLUTE else 1.0 for j in robot.joints])
    q = (np.array(inputs.q) + np.array(inputs.dq)) * scale
    pin.framesForwardKinematics(pmodel, data, q)
    for i in range(1, robot.n + 1):
        np.testing.assert_allclose(frames.real_origins[i], data.oMi[i].translation, atol=1e-9 * frames.size)
        np.testing.assert_allclose(frames.real_rotations[i], data.oMi[i].rotation, atol=1e-12)
    np.testing.assert_allclose(frames.real_origins[-1], data.oMf[tool].translation, atol=1e-9 * frames.size)


def test_exaggeration_scales_the_deviations_exactly():
    robot = load_robot("puma-560")
    model = derive_model(robot)
    inputs = example_inputs(robot)
    one = chain_frames(model, inputs, exaggeration=1)
    assert one.exaggeration == 1.0
    assert (one.shown_origins == one.real_origins).all()
    assert (one.shown_axes == one.real_axes).all()
    assert one.largest_deviation > 0
    k = 37.5
    big = chain_frames(model, inputs, exaggeration=k)
    np.testing.assert_allclose(
        big.shown_origins - big.nominal_origins, k * (big.real_origins - big.nominal_origins), rtol=1e-12, atol=1e-12
    )
    raw = big.nominal_axes + k * (big.real_axes - big.nominal_axes)
    np.testing.assert_allclose(big.shown_axes, raw / np.linalg.norm(raw, axis=1, keepdims=True), rtol=1e-14)
    assert not np.allclose(big.shown_axes, big.nominal_axes, atol=1e-6)  # the axes do move
    # zero errors: the real chain is the nominal one exactly, whatever K
    zero = with_overrides(robot, inputs, dq=[0.0] * robot.n, values=dict.fromkeys(robot.error_names, 0.0))
    for factor in (None, 1.0, 1e6):
        frames = chain_frames(model, zero, exaggeration=factor)
        assert (frames.real_origins == frames.nominal_origins).all()
        assert (frames.shown_origins == frames.nominal_origins).all()
        assert (frames.shown_axes == frames.nominal_axes).all()
        assert frames.largest_deviation == 0.0
    assert chain_frames(model, zero).exaggeration == 1.0


def test_default_exaggeration_makes_the_largest_deviation_visible():
    for name in BUILTIN:
        robot = load_robot(name)
        frames = chain_frames(derive_model(robot), example_inputs(robot))
        k, shown = frames.exaggeration, frames.exaggeration * frames.largest_deviation
        assert k >= 1
        assert shown <= 0.05 * frames.size * (1 + 1e-12), name
        assert shown > 0.005 * frames.size or k == 1, name
        assert f"{k:g}".lstrip("0.")[0] in "125", k
    assert default_exaggeration(0.2, 1000.0) == 200.0
    assert default_exaggeration(100.0, 1000.0) == 1.0


@pytest.mark.parametrize("bad", [0, -1, math.nan, math.inf, 1e308])
def test_bad_exaggeration_is_refused(bad):
    robot = load_robot("fanuc-lr-mate-100ib")
    with pytest.raises(KinerrError, match=r"not a factor above 0|not a number"):
        chain_frames(derive_model(robot), example_inputs(robot), exaggeration=bad)


def _fanuc_picture(real=True, k=None):
    robot = load_robot("fanuc-lr-mate-100ib")
    frames = chain_frames(derive_model(robot), example_inputs(robot), exaggeration=k)
    return robot, frames, robot_figure(frames, "FANUC test", real=real)


def test_the_picture_draws_the_frames_origins_axes_and_labels():
    robot, frames, picture = _fanuc_picture()
    (nominal,) = picture.lines("chain", "nominal")
    (real,) = picture.lines("chain", "real")
    assert (nominal.points == frames.nominal_origins).all()
    assert (real.points == frames.shown_origins).all()
    assert picture.caption == f"real chain, deviations x {frames.exaggeration:g}" == "real chain, deviations x 10"
    axes = picture.lines("axis", "nominal")
    assert len(axes) == robot.n
    for line in axes:
        i = line.frame
        direction = line.points[1] - line.points[0]
        assert (line.points[0] == frames.nominal_origins[i]).all()
        np.testing.assert_allclose(direction / np.linalg.norm(direction), frames.nominal_axes[i - 1], atol=1e-14)
    assert len(picture.lines("triad", "nominal")) == 3 * (robot.n + 2)
    labels = " ".join(text for text, _ in picture.labels)
    for i in range(robot.n + 2):
        assert f"{{{i}}}" in labels
    # without --real: the nominal chain only
    _, _, plain = _fanuc_picture(real=False)
    assert plain.lines("chain", "real") == []
    assert plain.caption == ""


def test_png_and_svg_files_are_valid_with_their_labels(tmp_path):
    from PIL import Image

    robot, _, picture = _fanuc_picture()
    png = figure_png(picture)
    assert png[:8] == PNG_SIGNATURE
    path = tmp_path / "f.png"
    path.write_bytes(png)
    image = Image.open(path)
    assert image.size[0] > 600
    assert image.size[1] > 600
    pixels = np.asarray(image.convert("L"))
    assert (pixels < 100).mean() > 0.002  # something is drawn
    svg = figure_svg(picture)
    root = ET.fromstring(svg)  # valid XML
    texts = " ".join("".join(e.itertext()) for e in root.iter() if e.tag.endswith("text"))
    for i in range(robot.n + 2):
        assert f"{{{i}}}" in texts
    assert "real chain, deviations x 10" in texts
    assert "x0 (mm)" in texts


def test_html_holds_plotly_inline_and_the_traces_are_the_origins():
    _, frames, picture = _fanuc_picture()
    html = figure_html(picture)
    tags = html_tags(html)
    scripts = [attrs for tag, attrs in tags if tag == "script"]
    assert scripts  # plotly.js and the figure, inline
    assert all("src" not in attrs for attrs in scripts)
    assert "link" not in [tag for tag, _ in tags]
    data = figure_data(html)
    assert len(data) == len(picture.polylines) + 1
    by_name = {}
    for trace, line in zip(data, picture.polylines):
        assert trace["type"] == "scatter3d"
        points = np.column_stack([trace["x"], trace["y"], trace["z"]])
        assert (points == line.points).all()
        by_name.setdefault(trace["name"], points)
    assert (by_name["nominal chain"] == frames.nominal_origins).all()
    assert (by_name["real chain, deviations x 10"] == frames.shown_origins).all()
    assert data[-1]["mode"] == "text"
    assert "{6}" in data[-1]["text"]


def test_html_view_runs_in_headless_chromium_without_errors(tmp_path):
    _, _, picture = _fanuc_picture()
    html = figure_html(picture)
    record, console = watch_in_chromium(html, tmp_path, "good")
    assert record["errors"] == [], record
    assert console == [], console
    assert record["plots"] == 1, record
    assert record["traces"] == len(picture.polylines) + 1, record
    assert record["canvases"] >= 1, record  # the WebGL scene
    # the check can fail: the same page with plotly.js broken is caught
    broken = html.replace("Plotly.newPlot(", "Plotly.newPlotBroken(", 1)
    record, console = watch_in_chromium(broken, tmp_path, "broken")
    assert any("newPlotBroken" in e for e in record["errors"]), record
    assert record["plots"] == 0
    assert any("newPlotBroken" in line for line in console), console


# ------------------------------------------------------------------ the command


@pytest.mark.parametrize("name", BUILTIN)
def test_plot_command_writes_the_frames_of_every_builtin_robot(name, tmp_path, capsys):
    out = tmp_path / "robot.png"
    assert main(["plot", name, "--real", "-o", str(out), "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    robot = load_robot(name)
    p, _ = _oracle_frames(robot, example_inputs(robot), with_errors=True)
    np.testing.assert_allclose(d["real_origins"], p, atol=1e-9 * max(np.abs(p).max(), 1))
    k = d["exaggeration"]
    shown, nominal, real = (np.array(d[f"{w}_origins"]) for w in ("shown", "nominal", "real"))
    np.testing.assert_allclose(shown - nominal, k * (real - nominal), atol=1e-9 * max(np.abs(p).max(), 1))


def test_plot_command_formats_and_options(tmp_path, capsys, monkeypatch):
    svg, html = tmp_path / "r.svg", tmp_path / "r.html"
    assert main(["plot", "puma-560", "--q", "10,-20,30,0,45,0", "--exaggerate", "1", "-o", str(svg)]) == 0
    assert capsys.readouterr().out == f"wrote {svg} (real chain, deviations x 1)\n"
    ET.parse(svg)
    robot = load_robot("puma-560")
    inputs = with_overrides(robot, example_inputs(robot), q=[10, -20, 30, 0, 45, 0])
    frames = chain_frames(derive_model(robot), inputs, exaggeration=1)
    assert main(["plot", "puma-560", "--q", "10,-20,30,0,45,0", "--exaggerate", "1", "-o", str(html)]) == 0
    capsys.readouterr()
    data = figure_data(html.read_text("utf-8"))
    real = next(t for t in data if t["name"] == "real chain, deviations x 1")
    np.testing.assert_allclose(np.column_stack([real["x"], real["y"], real["z"]]), frames.real_origins, atol=1e-12)
    # no -o: ROBOT.png in the current folder; nominal only without --real
    monkeypatch.chdir(tmp_path)
    assert main(["plot", "ur5"]) == 0
    assert capsys.readouterr().out == "wrote ur5.png (the nominal chain)\n"
    assert (tmp_path / "ur5.png").read_bytes()[:8] == PNG_SIGNATURE
    # a robot file with a prismatic joint
    robot_file = tmp_path / "rpr.toml"
    robot_file.write_text(toml_text(RPR_ROBOT))
    assert main(["plot", str(robot_file), "--real", "-o", str(tmp_path / "rpr.svg")]) == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--exaggerate", "0"], "--exaggerate: 0 is not a factor above 0"),
        (["--exaggerate", "-2"], "--exaggerate: -2 is not a factor above 0"),
        (["--exaggerate", "nan"], "--exaggerate: 'nan' is not a finite number"),
        (["--exaggerate", "inf"], "--exaggerate"),
        (["--exaggerate", "1e308"], "--exaggerate: 1e+308 is not a factor above 0 and at most 1e9"),
        (["--exaggerate", "x"], "--exaggerate"),
        (["-o", "{tmp}/robot.jpg"], "is not a .png, .svg or .html file"),
        (["-o", "{tmp}/robot"], "is not a .png, .svg or .html file"),
        (["-o", "{tmp}"], "it is a folder"),
        (["-o", "{tmp}/folder.png"], "it is a folder"),
        (["-o", "{tmp}/missing/robot.png"], "does not exist"),
        (["--q", "1,2"], "expected 5 values"),
        (["--errors", "nonsense"], "nonsense"),
        (["no-such-robot"], "no-such-robot"),
    ],
)
def test_plot_bad_input_is_one_line_and_writes_nothing(argv, message, tmp_path, capsys, monkeypatch):
    (tmp_path / "folder.png").mkdir()
    monkeypatch.chdir(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    if "-o" not in argv:
        argv += ["-o", str(tmp_path / "robot.png")]
    assert main(["plot", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("kinerr: error: "), captured.err
    assert captured.err.count("\n") == 1, captured.err
    assert message in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.png"]


# ------------------------------------------------------------------ the error map


def test_error_map_is_the_models_position_error_on_the_grid():
    robot = load_robot("fanuc-lr-mate-100ib")
    model = derive_model(robot)
    inputs = example_inputs(robot)
    m = error_map(model, inputs, points=7)
    assert m.joints == (2, 3)  # joint 1 turns the whole arm: |delta p| does not change with it
    assert m.delta.shape == (7, 7)
    lo, hi = robot.joint_limits[1]
    assert m.values_i[0] == lo
    assert m.values_i[-1] == hi
    for a, b in ((0, 0), (3, 5), (6, 2)):
        q = list(inputs.q)
        q[1], q[2] = m.values_i[a], m.values_j[b]
        at = with_overrides(robot, inputs, q=q)
        p_nominal, _ = _oracle_frames(robot, at, with_errors=False)
        p_real, _ = _oracle_frames(robot, at, with_errors=True)
        assert m.delta[b, a] == pytest.approx(np.linalg.norm(p_nominal[-1] - p_real[-1]), rel=1e-9)
        assert m.delta[b, a] == pytest.approx(np.linalg.norm(analyze(model, at).delta["position"]), rel=1e-9)
    qi, qj, worst = m.worst
    assert worst == m.delta.max()
    assert qi in m.values_i
    assert qj in m.values_j
    # joint 1's sweep leaves |delta p| unchanged, to rounding
    q1 = error_map(model, inputs, joints=(1, 2), points=5)
    assert np.ptp(q1.delta, axis=1).max() < 1e-9
    # zero errors: exactly zero everywhere
    zero = with_overrides(robot, inputs, dq=[0.0] * robot.n, values=dict.fromkeys(robot.error_names, 0.0))
    assert (error_map(model, zero, points=5).delta == 0).all()


def test_error_map_joints_and_ranges_for_every_robot():
    for name in BUILTIN:
        robot = load_robot(name)
        model = derive_model(robot)
        inputs = example_inputs(robot)
        i, j = mapped_joints(model, inputs)
        assert 1 <= i < j <= robot.n
        for k in (i, j):
            lo, hi = joint_range(model, inputs, k)
            assert lo < hi
            assert math.isfinite(lo)
            assert math.isfinite(hi)
    fanuc = derive_model(load_robot("fanuc-lr-mate-100ib"))
    with pytest.raises(KinerrError, match="two different joints"):
        error_map(fanuc, example_inputs(fanuc.robot), joints=(2, 2))
    with pytest.raises(KinerrError, match="two different joints"):
        error_map(fanuc, example_inputs(fanuc.robot), joints=(0, 9))
    with pytest.raises(KinerrError, match="points per joint"):
        error_map(fanuc, example_inputs(fanuc.robot), points=1)
