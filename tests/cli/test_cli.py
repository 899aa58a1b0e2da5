"""The command line: JSON contracts, saving, and every bad input with its message."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy
from helpers import ROOT
from helpers.cli import run

from kinerr.errors import KinerrError
from kinerr.numeric import analyze, example_inputs
from kinerr.output import load_workspace
from kinerr.robot import load_robot, parse_expression, robot_from_dict, robot_from_toml_text
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"
FANUC_TOML = (ROOT / "kinerr" / "robot" / "builtin" / f"{FANUC}.toml").read_text()


def test_analyze_default_prints_the_fanuc_table(capsys):
    status, out, err = run(capsys, "analyze")
    assert status == 0
    assert err == ""
    assert "FANUC LR Mate 100iB" in out
    for label in (
        "position",
        "linear velocity v",
        "angular velocity w",
        "linear acceleration vd",
        "angular acceleration wd",
        "mm/s^2",
        "deg/s",
        "nominal",
        "real",
        "delta",
    ):
        assert label in out
    expected = analyze(derive_model(load_robot(FANUC)), example_inputs(load_robot(FANUC)))
    assert f"{expected.delta['v'][0]:.6f}" in out


def test_analyze_json_contract(capsys):
    status, out, _ = run(capsys, "analyze", "--format", "json")
    data = json.loads(out)
    assert status == 0
    assert set(data) == {"robot", "units", "inputs", "nominal", "real", "delta"}
    assert data["robot"] == FANUC
    for key in ("nominal", "real"):
        assert set(data[key]) == set(QUANTITIES)
        assert np.array(data[key]["rotation"]).shape == (3, 3)
        for name in ("position", "v", "omega", "v_dot", "omega_dot"):
            assert len(data[key][name]) == 3
    assert set(data["delta"]) == {"position", "v", "omega", "v_dot", "omega_dot", "rotation_angle"}
    for name in ("position", "v", "omega", "v_dot", "omega_dot"):
        np.testing.assert_array_equal(
            np.array(data["nominal"][name]) - np.array(data["real"][name]), data["delta"][name]
        )
    assert data["units"]["v"] == "mm/s"
    assert data["units"]["omega"] == "deg/s"
    assert data["inputs"]["q"] == [45, 12, 22.5, -15, 30]
    # full double precision: the JSON numbers are exactly the library's
    result = analyze(derive_model(load_robot(FANUC)), example_inputs(load_robot(FANUC)))
    assert data["real"]["v_dot"] == result.real["v_dot"].tolist()


def test_analyze_overrides(capsys):
    _, out, _ = run(
        capsys,
        "analyze",
        "--format",
        "json",
        "--q",
        "-15,0,0,0,0",
        "--qd",
        "0,0,0,0,0",
        "--qdd",
        "0,0,0,0,0",
        "--dq",
        "0,0,0,0,0",
        "--param",
        "l1=151",
        *(arg for j in range(5) for arg in ("--param", f"dl{j}=0")),
    )
    data = json.loads(out)
    assert data["inputs"]["q"][0] == -15
    assert data["inputs"]["parameters"]["l1"] == 151
    assert data["delta"]["position"] == [0.0, 0.0, 0.0]
    # zero pose rotated by -15 deg about z: reach l1 + l3 + l4 = 596 mm
    np.testing.assert_allclose(np.hypot(*data["nominal"]["position"][:2]), 151 + 220 + 225)
    _, out, _ = run(capsys, "analyze", "--format", "json", "--param", "dl1=0.2")
    assert json.loads(out)["inputs"]["errors"]["dl1"] == 0.2


@pytest.mark.slow
def test_derive_json_reads_back_with_sympify(capsys):
    status, out, _ = run(capsys, "derive", "--format", "json")
    data = json.loads(out)
    assert status == 0
    assert {"robot", "frame0"} <= set(data)
    assert set(data["frame0"]) == set(QUANTITIES)
    model = derive_model(load_robot(FANUC))
    rng = np.random.default_rng(3)
    symbols = [
        sympy.Symbol(str(s))
        for s in model.symbols.q
        + model.symbols.dq
        + model.symbols.qd
        + model.symbols.qdd
        + model.symbols.params
        + model.symbols.dparams
    ]
    point = dict(zip(symbols, rng.uniform(-1, 1, len(symbols))))
    for name in QUANTITIES:
        text = np.array(data["frame0"][name], dtype=object).reshape(-1)
        ours = model.sympy(name).reshape(len(text), 1)
        for k, expr in enumerate(text):
            back = sympy.sympify(expr)
            assert back.free_symbols <= set(symbols)
            assert float(back.subs(point)) == pytest.approx(float(ours[k].subs(point)), rel=1e-12, abs=1e-12)


def test_derive_text(capsys):
    status, out, _ = run(capsys, "derive", "--full")
    assert status == 0
    assert "v_x = " in out
    assert "omega_dot_z = " in out
    assert "rotation_11 = " in out
    assert "sin(dq1 + q1)" in out


def test_save_and_load_workspace(capsys, tmp_path):
    target = tmp_path / "ws.json"
    status, _, _ = run(capsys, "analyze", "--save", str(target))
    assert status == 0
    ws = load_workspace(target)
    model = derive_model(load_robot(FANUC))
    assert ws.robot == FANUC
    assert ws.analysis["inputs"]["dq"] == [0.35, 0.15, 0.2563, 0.0087, 0.2]
    for name in QUANTITIES:
        assert sympy.simplify(ws.frame0[name] - model.sympy(name)) == sympy.zeros(*ws.frame0[name].shape)
    assert [p.name for p in tmp_path.iterdir()] == ["ws.json"]  # no temporary file left
    status, _, _ = run(capsys, "derive", "--save", str(tmp_path / "d.json"))
    assert status == 0
    assert load_workspace(tmp_path / "d.json").analysis is None


def test_robots_lists_builtins(capsys):
    status, out, _ = run(capsys, "robots")
    assert status == 0
    assert FANUC in out
    assert "RRRRR" in out


# ------------------------------------------------------------------ bad input


def _robot_file(tmp_path, text: str) -> str:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return str(path)


def _fanuc_with(old: str, new: str) -> str:
    assert old in FANUC_TOML
    return FANUC_TOML.replace(old, new, 1)


BAD_FILES = [
    ("unknown joint type", ('type = "revolute"', 'type = "spherical"'), r"joint 1: unknown joint type 'spherical'"),
    ("unknown axis", ('axis = "z"', 'axis = "w"'), r"joint 1: axis: unknown axis 'w'"),
    ("zero axis", ('axis = "z"', "axis = [0, 0, 0]"), r"joint 1: axis: the axis vector is zero"),
    ("non-unit axis", ('axis = "z"', "axis = [0, 0, 2]"), r"joint 1: axis: .* is not a unit vector \(norm 2\)"),
    ("axis length", ('axis = "z"', "axis = [0, 1]"), r"joint 1: axis: expected 3 values, got 2"),
    (
        "injection",
        ('origin = [0, 0, "l0"]', "origin = [0, 0, \"__import__('os').system('touch HACKED')\"]"),
        r"joint 1.origin\[2\]: expression .*: character \"'\" is not allowed",
    ),
    (
        "unknown parameter",
        ('origin = [0, 0, "l0"]', 'origin = [0, 0, "l9 + 1"]'),
        r"joint 1.origin\[2\]: expression 'l9 \+ 1': unknown parameter 'l9'",
    ),
    ("bad grammar", ('origin = [0, 0, "l0"]', 'origin = [0, 0, "l0 +* 2"]'), r"unexpected '\*'"),
    ("origin length", ('origin = [0, 0, "l0"]', 'origin = [0, "l0"]'), r"joint 1.origin: expected 3 values, got 2"),
    ("example length", ("q = [45, 12, 22.5, -15, 30]", "q = [45, 12]"), r"example.q: expected 5 values, got 2"),
    ("non-number", ("l1 = 150.0", 'l1 = "abc"'), r"parameters.l1: 'abc' is not a number"),
    ("nan", ("l1 = 150.0", "l1 = nan"), r"parameters.l1: nan is not a finite number"),
    (
        "inf",
        ("qd = [240, 270, 270, 330, 480]", "qd = [240, inf, 270, 330, 480]"),
        r"example.qd\[1\]: inf is not a finite number",
    ),
    ("unknown key", ('type = "revolute"', 'typ = "revolute"'), r"joint 1: unknown key 'typ'"),
    ("unknown error", ("dl0 = 0.1", "dl9 = 0.1"), r"example.errors: unknown key 'dl9'"),
    (
        "malformed",
        ("[parameters]", "[parameters"),
        rf"malformed TOML: .*line {FANUC_TOML.splitlines().index('[parameters]') + 1}\b",
    ),
    ("reserved name", ("l1 = 150.0", "q1 = 150.0"), r"parameters.q1: the name is reserved"),
]


@pytest.mark.parametrize(("label", "change", "message"), BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_robot_files(tmp_path, capsys, monkeypatch, label, change, message):
    monkeypatch.chdir(tmp_path)
    path = _robot_file(tmp_path, _fanuc_with(*change))
    with pytest.raises(KinerrError, match=message):
        robot_from_toml_text(Path(path).read_text(), path)
    out_file = tmp_path / "out.json"
    status, out, err = run(capsys, "analyze", path, "--save", str(out_file))
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert path in err or label in ("injection",) or "robot.toml" in err
    assert not out_file.exists()
    assert not (tmp_path / "HACKED").exists()


BAD_ARGS = [
    (["analyze", "no-such-robot"], r"unknown robot 'no-such-robot'; built-in robots: .*fanuc-lr-mate-100ib"),
    (["analyze", "missing.toml"], r"robot file 'missing.toml' not found"),
    (["analyze", "--q", "1,2,3"], r"q: expected 5 values \(one per joint\), got 3"),
    (["analyze", "--qd", "1,2,x,4,5"], r"--qd: 'x' is not a number"),
    (["analyze", "--qdd", "1,2,nan,4,5"], r"--qdd: 'nan' is not a finite number"),
    (["analyze", "--dq", "1,2,inf,4,5"], r"--dq: 'inf' is not a finite number"),
    (["analyze", "--param", "zz=1"], r"unknown parameter or error 'zz' \(known: l0, l1, .*dl4\)"),
    (["analyze", "--param", "l1"], r"--param: expected NAME=VALUE, got 'l1'"),
    (["analyze", "--param", "l1=abc"], r"--param l1: 'abc' is not a number"),
    (["analyze", "--format", "xml"], r"invalid choice: 'xml'"),
    (["analyze", "--save", "/nonexistent-dir/x.json"], r"cannot write '/nonexistent-dir/x.json'"),
    (["nonsense"], r"invalid choice: 'nonsense'"),
]


@pytest.mark.parametrize(("argv", "message"), BAD_ARGS, ids=[" ".join(a) for a, _ in BAD_ARGS])
def test_bad_arguments(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    import re

    assert re.search(message, err), err
    assert list(tmp_path.iterdir()) == []


def test_expression_parser_never_runs_python(tmp_path):
    marker = tmp_path / "ran"
    for text in [
        f"__import__('os').system('touch {marker}')",
        "l1.__class__",
        "[l1]",
        "l1; l2",
        "lambda: 1",
        "l1 if l1 else l2",
        "l1 == l2",
        "exp(l1)",
    ]:
        with pytest.raises(KinerrError):
            parse_expression(text, {"l1": 1, "l2": 2})
    assert not marker.exists()


def test_expression_grammar_values():
    import symengine as se

    l1, l2 = se.Symbol("l1"), se.Symbol("l2")
    names = {"l1": l1, "l2": l2}
    assert parse_expression("-2**2", names) == -4
    assert parse_expression("2**3**2", names) == 512
    assert parse_expression("(l1 + l2) / 2 - pi", names) == (l1 + l2) / 2 - se.pi
    assert parse_expression("1.5e2 * l1", names) == 150 * l1
    assert parse_expression("0.1", names) == se.Rational(1, 10)
    with pytest.raises(KinerrError, match="division by zero"):
        parse_expression("l1 / 0", names)
    with pytest.raises(KinerrError, match=r"missing '\)'|ends too early"):
        parse_expression("(l1 + 2", names)
    with pytest.raises(KinerrError, match="is empty"):
        parse_expression("  ", names)


def test_library_rejects_bad_dicts():
    with pytest.raises(KinerrError, match="expected at least one"):
        robot_from_dict({"name": "x", "joints": []})
    with pytest.raises(KinerrError, match="the name is the error of parameter 'l'"):
        robot_from_dict({"parameters": {"l": 1.0, "dl": 2.0}, "joints": [{"type": "revolute", "axis": "z"}]})


def test_installed_console_script_prints_one_line_and_no_traceback(tmp_path):
    exe = Path(sys.executable).parent / "kinerr"
    command = [str(exe)] if exe.exists() else [sys.executable, "-m", "kinerr"]
    proc = subprocess.run(
        [*command, "analyze", "--q", "1,2"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert proc.returncode == 2
    assert proc.stderr == "kinerr: error: q: expected 5 values (one per joint), got 2\n"
    assert "Traceback" not in proc.stderr
    assert proc.stdout == ""
    ok = subprocess.run([*command, "analyze"], capture_output=True, text=True, cwd=tmp_path)
    assert ok.returncode == 0
    assert "delta" in ok.stdout


@pytest.mark.slow
def test_errors_option_replaces_the_error_model(capsys):
    status, out, _ = run(capsys, "analyze", "puma-560", "--errors", "full", "--format", "json")
    data = json.loads(out)
    assert status == 0
    assert "dtx1" in data["inputs"]["errors"]
    assert "da2" not in data["inputs"]["errors"]
    status, out, _ = run(capsys, "derive", "puma-560", "--errors", "parameters", "--format", "json")
    assert status == 0
    assert "dd3 + d3" in out.replace("d3 + dd3", "dd3 + d3")
    assert "dtx1" not in out
    status, _, err = run(capsys, "analyze", "--errors", "bogus")
    assert status == 2
    assert "unknown error model 'bogus'" in err


def test_saved_files_get_the_usual_permissions(capsys, tmp_path):
    old = os.umask(0o022)
    try:
        status, _, _ = run(capsys, "derive", "--save", str(tmp_path / "ws.json"))
    finally:
        os.umask(old)
    assert status == 0
    assert (tmp_path / "ws.json").stat().st_mode & 0o777 == 0o644
