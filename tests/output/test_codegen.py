"""Generated Python, C and MATLAB code against the library's numbers."""

import ctypes
import os
import shutil
import subprocess

import numpy as np
import pytest
from helpers.oracles import random_robot_data

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import Evaluator
from kinerr.output import generate, generate_c_header, kinematic_program, operation_count, program
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_model

SIZES = {"position": 3, "rotation": 9, "v": 3, "omega": 3, "v_dot": 3, "omega_dot": 3}


def _models():
    rng = np.random.default_rng(11)
    yield "fanuc", derive_model(load_robot("fanuc-lr-mate-100ib"))
    yield (
        "random-prismatic",
        derive_model(
            robot_from_dict(
                {
                    **random_robot_data(rng, 4),
                    "joints": [
                        {"type": "prismatic", "axis": [0.6, 0.0, 0.8], "origin": [1, "p0", 3]},
                        {"type": "revolute", "axis": "x", "origin": [0, 0, "p0"], "rpy": [10, 20, 30]},
                    ],
                    "example": {},
                },
                "random",
            ),
            gravity=True,
        ),
    )
    yield "puma-dh", derive_model(load_robot("puma-560"))


MODELS = list(_models())


def _inputs(model, rng, rows):
    """Random argument rows (internal units) and their split into groups."""
    ev = Evaluator(model)
    args = rng.uniform(-1.5, 1.5, (rows, len(ev.args)))
    n, m, p = model.robot.n, len(ev.errors), len(model.symbols.params)
    args[:, 3 * n + m : 3 * n + m + p] = rng.uniform(50, 400, (rows, p))  # lengths
    if model.gravity:
        args[:, -1] = 9806.65
    groups = {
        "q": args[:, :n],
        "qd": args[:, n : 2 * n],
        "qdd": args[:, 2 * n : 3 * n],
        "errors": args[:, 3 * n : 3 * n + m],
        "params": args[:, 3 * n + m : 3 * n + m + p],
    }
    if model.gravity:
        groups["g"] = args[:, -1:]
    return ev, args, groups


def _expected(ev, args):
    raw = ev.raw(args)
    out, k = {}, 0
    for name in QUANTITIES:
        out[name] = raw[:, k : k + SIZES[name]]
        k += SIZES[name]
    return out


def _close(actual, expected):
    scale = max(np.max(np.abs(expected)), 1e-300)
    assert np.max(np.abs(np.asarray(actual) - expected)) <= 1e-12 * scale


@pytest.mark.parametrize(("label", "model"), MODELS, ids=[m[0] for m in MODELS])
def test_generated_python_is_vectorized_and_exact(label, model):
    rng = np.random.default_rng(1)
    ev, args, groups = _inputs(model, rng, 200)
    namespace = {}
    exec(compile(generate(model, "python", angles="rad"), "generated.py", "exec"), namespace)
    function = namespace[program(model).name]
    ordered = [groups[g] for g in program(model).inputs]
    result = function(*ordered)
    expected = _expected(ev, args)
    for name in QUANTITIES:
        shape = (200, 3, 3) if name == "rotation" else (200, 3)
        assert result[name].shape == shape
        _close(result[name].reshape(200, -1), expected[name])
    one = function(*[g[7] for g in ordered])  # a single configuration
    _close(one["v"], expected["v"][7])


@pytest.mark.parametrize(("label", "model"), MODELS, ids=[m[0] for m in MODELS])
def test_generated_c_compiles_and_matches(tmp_path, label, model):
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed"
    prog = program(model)
    (tmp_path / "model.h").write_text(generate_c_header(prog))
    (tmp_path / "model.c").write_text(generate(model, "c", header_name="model.h", angles="rad"))
    library = tmp_path / "model.so"
    proc = subprocess.run(
        [
            cc,
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-O2",
            "-shared",
            "-fPIC",
            "-o",
            str(library),
            str(tmp_path / "model.c"),
            "-lm",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr
    function = getattr(ctypes.CDLL(str(library)), prog.name)
    rng = np.random.default_rng(2)
    ev, args, groups = _inputs(model, rng, 20)
    expected = _expected(ev, args)
    for row in range(20):
        ins = [np.ascontiguousarray(groups[g][row]) for g in prog.inputs]
        outs = {name: np.zeros(SIZES[name]) for name in QUANTITIES}
        function(
            *[a.ctypes.data_as(ctypes.c_void_p) for a in ins],
            *[outs[name].ctypes.data_as(ctypes.c_void_p) for name in QUANTITIES],
        )
        for name in QUANTITIES:
            _close(outs[name], expected[name][row])


def _octave():
    exe = shutil.which("octave-cli") or shutil.which("octave")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("GNU Octave is needed in CI (.ci/run installs it)")
        pytest.skip("GNU Octave is not installed")
    return exe


@pytest.mark.parametrize(("label", "model"), MODELS[:2], ids=[m[0] for m in MODELS[:2]])
def test_generated_matlab_runs_in_octave(tmp_path, label, model):
    octave = _octave()
    prog = program(model)
    (tmp_path / "kinerr_model.m").write_text(generate(model, "matlab", name="kinerr_model", angles="rad"))
    rng = np.random.default_rng(3)
    ev, args, groups = _inputs(model, rng, 3)
    expected = _expected(ev, args)
    lines = ["format long"]
    for row in range(3):
        values = ", ".join("[" + " ".join(repr(float(x)) for x in groups[g][row]) + "]" for g in prog.inputs)
        lines.append(f"[p, R, v, w, vd, wd] = kinerr_model({values});")
        lines.append("printf('%.17g ', p, R', v, w, vd, wd); printf('\\n');")
    script = tmp_path / "driver.m"
    script.write_text("\n".join(lines) + "\n")
    proc = subprocess.run(
        [octave, "--no-gui", "--quiet", "--no-window-system", str(script)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    rows = [np.array(line.split(), dtype=float) for line in proc.stdout.strip().splitlines()]
    assert len(rows) == 3
    for row, values in enumerate(rows):
        k = 0
        for name in QUANTITIES:
            _close(values[k : k + SIZES[name]], expected[name][row])
            k += SIZES[name]


def test_operation_count_and_sharing():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    prog = program(model)
    count = operation_count(prog)
    source = generate(model, "c")
    assert f"{count} operations" in source
    assert 100 < count < 2000
    assert len(prog.temporaries) > 20
    # shared: every temporary is assigned once and used
    for symbol, _ in prog.temporaries:
        assert source.count(f"const double {symbol} =") == 1
        assert source.count(f"{symbol}") >= 2


def test_reserved_parameter_names_are_renamed(tmp_path):
    data = {
        "name": "words",
        "parameters": {"double": 10.0, "end": 20.0, "q": 5.0},
        "joints": [{"type": "revolute", "axis": "z", "origin": [0, "double", "end + q"]}],
        "tool": {"origin": [1, 0, 0]},
    }
    model = derive_model(robot_from_dict(data))
    namespace = {}
    exec(generate(model, "python", angles="rad"), namespace)
    out = namespace[program(model).name]([0.0], [1.0], [0.0], [10.0, 20.0, 5.0], [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(out["position"], [1.0, 10.0, 25.0])
    assert "const double double_" in generate(model, "c")


def test_cli_codegen_writes_files_and_rejects_bad_input(tmp_path, capsys):
    assert main(["codegen", "--lang", "c", "-o", str(tmp_path / "fanuc.c")]) == 0
    assert (tmp_path / "fanuc.h").exists()
    assert '#include "fanuc.h"' in (tmp_path / "fanuc.c").read_text()
    assert main(["codegen", "--lang", "matlab", "-o", str(tmp_path / "fanuc_model.m")]) == 0
    assert (
        (tmp_path / "fanuc_model.m")
        .read_text()
        .startswith("function [position, rotation, v, omega, v_dot, omega_dot] = fanuc_model(")
    )
    capsys.readouterr()
    assert main(["codegen", "--lang", "python"]) == 0
    assert "def kinerr_fanuc_lr_mate_100ib(q, qd, qdd, params, errors):" in capsys.readouterr().out
    assert main(["codegen", "--lang", "fortran"]) == 2
    assert "invalid choice: 'fortran'" in capsys.readouterr().err
    assert main(["codegen", "--lang", "c", "-o", "/nonexistent-dir/x.c"]) == 2
    assert "cannot write" in capsys.readouterr().err
    assert main(["codegen", "--lang", "matlab", "-o", str(tmp_path / "1bad.m")]) == 2
    assert "not a valid function name" in capsys.readouterr().err
    assert not (tmp_path / "1bad.m").exists()
    with pytest.raises(KinerrError, match="unknown language 'rust'"):
        generate(MODELS[0][1], "rust")


def _interface_arguments(model, inputs):
    """The generated function's arguments in the interface's units (deg, mm), from ``inputs``."""
    from kinerr.numeric import Evaluator

    errors = Evaluator(model).error_values(inputs)
    return [list(inputs.q), list(inputs.qd), list(inputs.qdd), [v for _, v in inputs.parameters], list(errors)]


@pytest.mark.parametrize("name", ["puma-560", "fanuc-lr-mate-100ib", "stanford-arm"])
def test_generated_code_takes_the_interface_units_like_analyze(tmp_path, name):
    """By default the kinematic code takes deg and mm and returns deg/s, as kinerr analyze does:
    the generated Python and C at the robot file's example against analyze's real numbers."""
    from kinerr import analyze
    from kinerr.numeric import example_inputs

    robot = load_robot(name)
    model = derive_model(robot)
    inputs = example_inputs(robot)
    expected = analyze(model, inputs).real
    arguments = _interface_arguments(model, inputs)
    namespace = {}
    exec(generate(model, "python"), namespace)
    out = namespace[program(model).name](*arguments)
    for quantity in QUANTITIES:
        np.testing.assert_allclose(np.ravel(out[quantity]), np.ravel(expected[quantity]), rtol=1e-12, atol=1e-9)
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed"
    prog = program(model)
    header = generate_c_header(kinematic_program(model))
    assert "Units: deg (revolute joints, angle parameters and errors), mm; outputs mm, mm/s, mm/s^2, deg/s" in header
    (tmp_path / "m.h").write_text(header)
    (tmp_path / "m.c").write_text(generate(model, "c", header_name="m.h"))
    library = tmp_path / "m.so"
    proc = subprocess.run(
        [cc, "-std=c99", "-O1", "-shared", "-fPIC", "-o", str(library), str(tmp_path / "m.c"), "-lm"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    function = getattr(ctypes.CDLL(str(library)), prog.name)
    ins = [np.ascontiguousarray(a, dtype=float) for a in arguments]
    outs = {q: np.zeros(SIZES[q]) for q in QUANTITIES}
    function(
        *[a.ctypes.data_as(ctypes.c_void_p) for a in ins],
        *[outs[q].ctypes.data_as(ctypes.c_void_p) for q in QUANTITIES],
    )
    for quantity in QUANTITIES:
        np.testing.assert_allclose(outs[quantity], np.ravel(expected[quantity]), rtol=1e-12, atol=1e-9)


def test_radians_option_and_dynamics_say_their_units(capsys):
    assert main(["codegen", "puma-560", "--lang", "python", "--radians"]) == 0
    assert "Units: rad (revolute joints, angle parameters and errors), mm; outputs mm, mm/s, mm/s^2, rad/s" in (
        capsys.readouterr().out
    )
    assert main(["codegen", "puma-560", "--lang", "c", "--dynamics", "--radians"]) == 0
    text = capsys.readouterr().out
    assert "rad, rad/s, rad/s^2 for a" in text
    assert "* 0.017453292519943295" not in text.split("{", 1)[1]  # nothing scaled: rad in, rad used
    assert main(["codegen", "puma-560", "--lang", "c", "--dynamics"]) == 0
    assert "deg, deg/s, deg/s^2 for a" in capsys.readouterr().out


def test_dynamics_code_in_radians_gives_the_torques_of_the_code_in_degrees():
    from kinerr.output import generate_dynamics
    from kinerr.symbolic import derive_dynamics

    model = derive_dynamics(load_robot("puma-560"))
    functions = {}
    for angles in ("deg", "rad"):
        namespace = {}
        exec(generate_dynamics(model, "python", angles=angles), namespace)
        functions[angles] = namespace["kinerr_puma_560_dynamics"]
    rng = np.random.default_rng(4)
    q, qd, qdd = rng.uniform(-90, 90, (3, 10, 6))
    params = [431.8, 20.3, 150.05, 431.8]
    errors = rng.uniform(-0.1, 0.1, (10, 24))
    angle = np.array(
        [
            n.startswith(("dq", "dalpha"))
            for n in [f"dq{i}" for i in range(1, 7)] + [f"{k}{i}" for i in range(1, 7) for k in ("dd", "da", "dalpha")]
        ]
    )
    in_rad = np.where(angle, np.radians(errors), errors)
    a = functions["deg"](q, qd, qdd, params, errors)
    b = functions["rad"](np.radians(q), np.radians(qd), np.radians(qdd), params, in_rad)
    assert np.max(np.abs(a["tau_real"])) > 1.0
    for key in ("tau_nominal", "tau_real", "tau_delta"):
        np.testing.assert_allclose(b[key], a[key], rtol=1e-12, atol=1e-9)
