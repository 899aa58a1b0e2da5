"""MATLAB workspace files and `kinerr show`."""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest
import sympy
from scipy.io import loadmat, savemat

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import analyze, example_inputs
from kinerr.output import load_workspace, matlab_text
from kinerr.robot import load_robot
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"


def _same_expressions(a: sympy.Matrix, b: sympy.Matrix, rng) -> None:
    """Equal at random points (compiled with SymEngine: SymPy's subs is slow here)."""
    import symengine as se

    symbols = sorted(a.free_symbols | b.free_symbols, key=str)
    points = rng.uniform(-1, 1, (3, len(symbols)))
    fa = se.Lambdify([se.sympify(s) for s in symbols], [se.sympify(e) for e in a])
    fb = se.Lambdify([se.sympify(s) for s in symbols], [se.sympify(e) for e in b])
    np.testing.assert_allclose(fa(points), fb(points), rtol=1e-12, atol=1e-9)


def test_mat_file_holds_numbers_inputs_and_symbolic_text(tmp_path, capsys):
    target = tmp_path / "ws.mat"
    assert main(["analyze", "--save", str(target)]) == 0
    capsys.readouterr()
    data = loadmat(str(target))
    robot = load_robot(FANUC)
    model = derive_model(robot)
    result = analyze(model, example_inputs(robot))
    short = {"position": "p", "rotation": "R", "v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}
    for name in QUANTITIES:
        base = f"{short[name]}_60"
        np.testing.assert_array_equal(data[base + "_nominal"].reshape(result.nominal[name].shape), result.nominal[name])
        np.testing.assert_array_equal(data[base + "_real"].reshape(result.real[name].shape), result.real[name])
        delta = result.delta["rotation_angle" if name == "rotation" else name]
        np.testing.assert_array_equal(data[base + "_delta"].reshape(np.shape(delta)), delta)
        texts = [str(c[0]) for c in data[base + "_sym"].reshape(-1)]
        assert all("**" not in t for t in texts)  # MATLAB powers
        back = sympy.Matrix(len(texts), 1, [sympy.sympify(t.replace("^", "**")) for t in texts])
        _same_expressions(back, model.sympy(name).reshape(len(texts), 1), np.random.default_rng(0))
    np.testing.assert_array_equal(data["q"].reshape(-1), [45, 12, 22.5, -15, 30])
    assert float(data["parameters"]["l1"][0, 0][0, 0]) == 150.0
    assert float(data["errors"]["dl2"][0, 0][0, 0]) == -0.0694


def test_mat_and_json_round_trip(tmp_path, capsys):
    robot = load_robot(FANUC)
    model = derive_model(robot)
    rng = np.random.default_rng(1)
    for suffix in (".json", ".mat"):
        target = tmp_path / f"ws{suffix}"
        assert main(["analyze", "--save", str(target)]) == 0
        ws = load_workspace(target)
        assert ws.robot == FANUC
        assert not ws.gravity
        for name in QUANTITIES:
            _same_expressions(ws.frame0[name], model.sympy(name), rng)
        assert ws.analysis["delta"]["rotation_angle"] == pytest.approx(0.6180087957699285, rel=1e-15)
        np.testing.assert_allclose(ws.analysis["real"]["v"], [1050.268291, -3919.613706, 4664.303765], atol=1e-6)
        assert main(["show", str(target)]) == 0
        out = capsys.readouterr().out
        assert "linear velocity v" in out
        assert "-54.137963" in out
        assert "v_dot: 3x1" in out
    assert main(["derive", "--save", str(tmp_path / "d.mat")]) == 0
    assert load_workspace(tmp_path / "d.mat").analysis is None
    assert "v_60_nominal" not in loadmat(str(tmp_path / "d.mat"))


def test_matlab_text():
    x, y = sympy.symbols("x y")
    assert matlab_text(x**2 * sympy.cos(y) / 3) == "x^2*cos(y)/3"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, r"is not a kinerr workspace \(no kinerr_workspace"),
        (b"plain text, not MATLAB", r"is not a MATLAB data file"),
    ],
)
def test_mat_that_is_not_a_workspace(tmp_path, capsys, content, message):
    target = tmp_path / "other.mat"
    if content is None:
        savemat(str(target), {"x": np.arange(3)})
    else:
        target.write_bytes(content)
    with pytest.raises(KinerrError, match=message):
        load_workspace(target)
    assert main(["show", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1


def test_json_that_is_not_a_workspace(tmp_path, capsys):
    target = tmp_path / "other.json"
    target.write_text(json.dumps({"hello": 1}))
    assert main(["show", str(target)]) == 2
    assert "is not a kinerr workspace" in capsys.readouterr().err
    target.write_text("{not json")
    assert main(["show", str(target)]) == 2
    assert "is not a kinerr workspace" in capsys.readouterr().err
    assert main(["show", str(tmp_path / "missing.json")]) == 2
    assert "not found" in capsys.readouterr().err


def test_unknown_save_format_writes_nothing(tmp_path, capsys):
    assert main(["analyze", "--save", str(tmp_path / "ws.txt")]) == 2
    assert "use a .json or .mat file name" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_octave_reads_the_mat_file(tmp_path, capsys):
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is None:
        if os.environ.get("CI"):
            pytest.fail("GNU Octave is needed in CI (.ci/run installs it)")
        pytest.skip("GNU Octave is not installed")
    target = tmp_path / "ws.mat"
    assert main(["analyze", "--save", str(target)]) == 0
    proc = subprocess.run(
        [
            octave,
            "--no-gui",
            "--quiet",
            "--no-window-system",
            "--eval",
            "load('ws.mat'); printf('%.12g %.12g %.12g\\n', v_60_delta); "
            "printf('%s\\n', class(v_60_sym{1})); printf('%g\\n', parameters.l3);",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.split("\n")
    np.testing.assert_allclose([float(x) for x in lines[0].split()], [-54.137963, 12.363272, 20.059136], atol=1e-6)
    assert lines[1] == "char"
    assert lines[2] == "220"


def test_bad_save_suffix_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import kinerr.cli.derive as derive_command

    def boom(*args, **kwargs):
        raise AssertionError("derivation ran before the file name was checked")

    monkeypatch.setattr(derive_command, "derive_model", boom)
    assert main(["derive", "--save", str(tmp_path / "ws.csv")]) == 2
    assert "use a .json or .mat file name" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
