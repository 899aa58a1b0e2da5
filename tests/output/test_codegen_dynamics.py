"""Generated joint torques (``kinerr codegen --dynamics``) in Python, C and MATLAB:
against kinerr's numeric dynamics (analyze_dynamics), Pinocchio, and the command line."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tomllib
from dataclasses import replace
from functools import cache
from importlib import resources

import numpy as np
import pytest
import symengine as se
from helpers.cli import run
from helpers.dynamics_oracle import add_random_inertials, pinocchio_dynamics
from helpers.oracles import inputs_dict, random_robot_data, relative_difference

from kinerr.errors import KinerrError
from kinerr.numeric import DynamicsEvaluator, Inputs, analyze_dynamics, error_symbols, example_inputs
from kinerr.output.codegen import (
    DYNAMICS_OUTPUTS,
    dynamics_program,
    generate_dynamics,
    generate_dynamics_c_header,
    operation_count,
    render_dynamics,
)
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_dynamics

RTOL = 1e-12


def _angle_parameter_robot():
    """A DH chain with an angle parameter (``al2``, deg), a prismatic joint, the
    "parameters" error model and drives with Coulomb friction."""
    rng = np.random.default_rng(5)
    rows = [
        {"theta": 0, "d": 120.0, "a": 30.0, "alpha": -90},
        {"theta": 0, "d": 0, "a": "l2", "alpha": "al2"},
        {"type": "prismatic", "theta": 90, "d": 40.0, "a": 15.0, "alpha": 90},
        {"theta": 0, "d": "l2/2", "a": 0, "alpha": -90},
    ]
    data = add_random_inertials(rng, {"name": "angles", "parameters": {"l2": 300.0, "al2": 20.0}, "dh": rows})
    for row in rows:
        row.setdefault("inertial", {"mass": 1.0, "com": [0, 0, 0], "inertia": [0.01, 0.01, 0.01, 0, 0, 0]})
        row["inertial"]["fc"] = float(rng.uniform(0.5, 2.0))
    return robot_from_dict(data, "angles")


def _random_robot():
    """A random chain (revolute and prismatic joints, payload, drives) of oracles.random_robot_data."""
    rng = np.random.default_rng(21)
    while True:
        data = add_random_inertials(rng, random_robot_data(rng, 5))
        if any(j["type"] == "prismatic" for j in data["joints"]):
            return robot_from_dict(data, "random")


def _robot(label):
    if label == "angles":
        return _angle_parameter_robot()
    if label == "random":
        return _random_robot()
    return load_robot(label)


LABELS = ("puma-560", "ur5", "franka-panda", "random", "angles")


@cache
def model_and_program(label):
    model = derive_dynamics(_robot(label))
    return model, dynamics_program(model)


@cache
def evaluator(label):
    return DynamicsEvaluator(model_and_program(label)[0])


def random_inputs(label, rows: int, seed: int, zero_qd: bool = True):
    """Interface-unit arrays q, qd, qdd (rows, n), params (rows, p), errors (rows, m), g (rows,):
    some qd exactly zero (sign(0) = 0), parameters moved off their nominal values."""
    model, _ = model_and_program(label)
    robot = model.robot
    rng = np.random.default_rng(seed)
    n, m = robot.n, len(error_symbols(model.kinematic))
    q = rng.uniform(-180, 180, (rows, n))
    qd = rng.uniform(-200, 200, (rows, n))
    if zero_qd:
        qd[rng.random((rows, n)) < 0.25] = 0.0
    qdd = rng.uniform(-500, 500, (rows, n))
    nominal = np.array([v for _, v in robot.parameters])
    params = nominal * rng.uniform(0.9, 1.1, (rows, len(nominal)))
    errors = rng.uniform(-0.5, 0.5, (rows, m))
    g = rng.uniform(0.0, 12.0, rows)
    return q, qd, qdd, params, errors, g


def expected(label, q, qd, qdd, params, errors, g):
    """analyze_dynamics row by row: {tau_nominal, tau_real, tau_delta}, each (rows, n)."""
    model, _ = model_and_program(label)
    robot = model.robot
    names = [e.name for e in error_symbols(model.kinematic)][robot.n :]
    out = {name: [] for name in DYNAMICS_OUTPUTS}
    for k in range(q.shape[0]):
        inputs = Inputs(
            q=tuple(q[k]),
            qd=tuple(qd[k]),
            qdd=tuple(qdd[k]),
            dq=tuple(errors[k, : robot.n]),
            parameters=tuple(zip(robot.parameter_names, params[k])),
            errors=tuple(zip(names, errors[k, robot.n :])),
            g=g[k] * 1000.0,
        )
        result = analyze_dynamics(model, inputs, evaluator=evaluator(label))
        out["tau_nominal"].append(result.nominal["tau"])
        out["tau_real"].append(result.real["tau"])
        out["tau_delta"].append(result.delta["tau"])
    return {name: np.array(v) for name, v in out.items()}


def assert_close(actual: dict, reference: dict) -> None:
    """Each output within RTOL of the largest torque of its row (delta too: it is a
    difference of torques, compared on their scale)."""
    for name in DYNAMICS_OUTPUTS:
        a, e = np.atleast_2d(actual[name]), np.atleast_2d(reference[name])
        assert a.shape == e.shape, name
        scale = np.maximum(np.abs(reference["tau_real"]).max(axis=-1, keepdims=True), 1e-300)
        worst = float(np.max(np.abs(a - e) / scale))
        assert worst <= RTOL, f"{name}: {worst:.3g} relative"


def python_function(label):
    _, prog = model_and_program(label)
    namespace = {}
    exec(compile(render_dynamics(prog, "python"), f"{prog.name}.py", "exec"), namespace)
    return namespace[prog.name]


@pytest.mark.parametrize("label", LABELS)
def test_generated_python_equals_analyze_dynamics(label):
    args = random_inputs(label, 40, seed=1)
    reference = expected(label, *args)
    function = python_function(label)
    result = function(*args)  # vectorized over the 40 rows, g an array
    assert set(result) == set(DYNAMICS_OUTPUTS)
    assert_close(result, reference)
    one = function(*[a[3] for a in args])  # one configuration
    assert one["tau_real"].shape == (model_and_program(label)[0].robot.n,)
    assert_close(one, {k: v[3] for k, v in reference.items()})


def test_the_comparison_can_fail():
    """A changed error value or gravity is seen by the comparison above."""
    q, qd, qdd, params, errors, g = random_inputs("puma-560", 5, seed=2)
    reference = expected("puma-560", q, qd, qdd, params, errors, g)
    function = python_function("puma-560")
    moved = errors.copy()
    moved[:, 10] += 1e-3  # da2, mm
    with pytest.raises(AssertionError, match="tau_real"):
        assert_close(function(q, qd, qdd, params, moved, g), reference)
    with pytest.raises(AssertionError, match="tau_nominal"):
        assert_close(function(q, qd, qdd, params, errors, g * (1 + 1e-9)), reference)


def test_default_gravity_and_zero_errors():
    q, qd, qdd, params, errors, _ = random_inputs("puma-560", 10, seed=3)
    function = python_function("puma-560")
    default = function(q, qd, qdd, params, errors)
    np.testing.assert_array_equal(default["tau_real"], function(q, qd, qdd, params, errors, 9.80665)["tau_real"])
    zero = function(q, qd, qdd, params, np.zeros_like(errors))
    np.testing.assert_allclose(zero["tau_delta"], 0.0, atol=1e-12 * np.abs(zero["tau_real"]).max())
    np.testing.assert_array_equal(zero["tau_delta"], zero["tau_nominal"] - zero["tau_real"])
    # the nominal torques do not depend on the errors at all
    np.testing.assert_array_equal(zero["tau_nominal"], default["tau_nominal"])


def test_puma_560_against_pinocchio():
    """An independent route: the generated real torques at the robot file's example."""
    robot = load_robot("puma-560")
    inputs = example_inputs(robot)
    d = inputs_dict(inputs)
    errors = list(inputs.dq) + [dict(inputs.errors)[e] for e in robot.error_names]
    params = [v for _, v in inputs.parameters]
    out = python_function("puma-560")(inputs.q, inputs.qd, inputs.qdd, params, errors)
    data = tomllib.loads(resources.files("kinerr.robot.builtin").joinpath("puma-560.toml").read_text())
    oracle = pinocchio_dynamics(robot, data, d)
    assert relative_difference(out["tau_real"], oracle["tau"]) < 1e-9
    assert np.abs(out["tau_delta"]).max() > 1e-4


def test_sign_of_zero_is_zero_in_the_drive_terms():
    """Coulomb friction fc sign(qd): absent at qd = 0, +fc and -fc either side."""
    model, _ = model_and_program("angles")
    function = python_function("angles")
    q, qd, qdd, params, errors, g = (a[0] for a in random_inputs("angles", 1, seed=4))
    fc = np.array([float(j.drive.fc) for j in model.robot.joints])
    assert np.all(fc > 0)
    at = {s: function(q, np.full_like(qd, s), qdd, params, errors, g)["tau_real"] for s in (-1e-9, 0.0, 1e-9)}
    np.testing.assert_allclose(at[1e-9] - at[0.0], fc, rtol=1e-6)
    np.testing.assert_allclose(at[0.0] - at[-1e-9], fc, rtol=1e-6)


def _compile(tmp_path, prog):
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler is needed"
    (tmp_path / "tau.h").write_text(generate_dynamics_c_header(prog))
    (tmp_path / "tau.c").write_text(render_dynamics(prog, "c", header_name="tau.h"))
    library = tmp_path / "tau.so"
    flags = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-O2", "-shared", "-fPIC"]
    proc = subprocess.run(
        [cc, *flags, "-o", str(library), str(tmp_path / "tau.c"), "-lm"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr
    function = getattr(ctypes.CDLL(str(library)), prog.name)
    pointer = ctypes.c_void_p
    function.argtypes = [pointer] * 5 + [ctypes.c_double] + [pointer] * 3
    function.restype = None
    return function


@pytest.mark.parametrize("label", LABELS)
def test_generated_c_compiles_and_equals_analyze_dynamics(tmp_path, label):
    model, prog = model_and_program(label)
    function = _compile(tmp_path, prog)
    args = random_inputs(label, 12, seed=5)
    reference = expected(label, *args)
    n = model.robot.n
    result = {name: np.zeros((12, n)) for name in DYNAMICS_OUTPUTS}
    for row in range(12):
        ins = [np.ascontiguousarray(a[row], dtype=float) for a in args[:5]]
        if ins[3].size == 0:
            ins[3] = np.zeros(1)
        outs = [np.zeros(n) for _ in DYNAMICS_OUTPUTS]
        function(*[a.ctypes.data for a in ins], float(args[5][row]), *[o.ctypes.data for o in outs])
        for name, o in zip(DYNAMICS_OUTPUTS, outs):
            result[name][row] = o
    assert_close(result, reference)


def test_c_header_and_operation_count():
    model, prog = model_and_program("puma-560")
    header = generate_dynamics_c_header(prog)
    source = render_dynamics(prog, "c")
    assert "#define KINERR_PUMA_560_DYNAMICS_STANDARD_GRAVITY 9.80665" in header
    assert (
        "void kinerr_puma_560_dynamics(const double q[6], const double qd[6], const double qdd[6], "
        "const double params[4], const double errors[24], double g, double tau_nominal[6], "
        "double tau_real[6], double tau_delta[6]);"
    ) in header
    assert f"{operation_count(prog)} operations" in source
    assert '#include "kinerr_puma_560_dynamics.h"' in source
    assert "dalpha6 deg" in header
    for symbol, _ in prog.temporaries:
        assert source.count(f"const double {symbol} =") == 1
    assert len(prog.outputs["tau_nominal"]) == len(prog.outputs["tau_real"]) == 6
    # one definition per temporary, and the real torques use the errors
    real_symbols = set().union(*(e.free_symbols for e in prog.outputs["tau_real"]))
    assert real_symbols
    assert generate_dynamics(model, "c") == source


def _octave():
    exe = shutil.which("octave-cli") or shutil.which("octave")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("GNU Octave is needed in CI (.ci/run installs it)")
        pytest.skip("GNU Octave is not installed")
    return exe


def test_generated_matlab_text():
    model, prog = model_and_program("puma-560")
    text = render_dynamics(prog, "matlab")
    lines = text.splitlines()
    assert lines[0] == (
        "function [tau_nominal, tau_real, tau_delta] = kinerr_puma_560_dynamics(q, qd, qdd, params, errors, g)"
    )
    assert lines[-1] == "end"
    assert "  if nargin < 6" in lines
    assert "    g = 9.80665;" in lines
    assert "  tau_delta = tau_nominal - tau_real;" in lines
    assert "  q2 = q(2) * 0.017453292519943295;" in lines
    assert "  g_ = g * 1000.0;" in lines
    assert not any(line.rstrip() != line for line in lines)
    assert generate_dynamics(model, "matlab", name="puma_tau").startswith(
        "function [tau_nominal, tau_real, tau_delta] = puma_tau("
    )


def test_generated_matlab_runs_in_octave(tmp_path):
    octave = _octave()
    labels = ("puma-560", "angles")
    lines = ["format long"]
    references = []
    for k, label in enumerate(labels):
        (tmp_path / f"tau{k}.m").write_text(generate_dynamics(model_and_program(label)[0], "matlab", name=f"tau{k}"))
        args = random_inputs(label, 2, seed=6)
        args[5][0] = 9.80665  # row 0 calls without g: the default
        references.append(expected(label, *args))
        for row in range(2):
            vectors = ", ".join("[" + " ".join(repr(float(x)) for x in a[row]) + "]" for a in args[:5])
            gravity = "" if row == 0 else f", {float(args[5][row])!r}"
            lines.append(f"[a, b, c] = tau{k}({vectors}{gravity});")
            lines.append("printf('%.17g ', a, b, c); printf('\\n');")
    (tmp_path / "driver.m").write_text("\n".join(lines) + "\n")
    proc = subprocess.run(
        [octave, "--no-gui", "--quiet", "--no-window-system", str(tmp_path / "driver.m")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    rows = [np.array(line.split(), dtype=float) for line in proc.stdout.strip().splitlines()]
    assert len(rows) == 4
    for k, label in enumerate(labels):
        n = model_and_program(label)[0].robot.n
        got = np.array(rows[2 * k : 2 * k + 2])
        assert_close({name: got[:, j * n : (j + 1) * n] for j, name in enumerate(DYNAMICS_OUTPUTS)}, references[k])


def test_a_number_that_is_not_finite_is_refused():
    model, _ = model_and_program("ur5")
    poisoned = replace(model, tau=(model.tau[0] + se.nan, *model.tau[1:]))
    with pytest.raises(KinerrError, match=r"tau_nominal\[0\] holds nan, not a finite number"):
        dynamics_program(poisoned)


def test_cli_writes_c_header_and_source(tmp_path, capsys):
    status, out, err = run(capsys, "codegen", "puma-560", "--dynamics", "--lang", "c", "-o", str(tmp_path / "tau.c"))
    said = f"wrote {tmp_path / 'tau.c'} (C source of the torques)\nwrote {tmp_path / 'tau.h'} (its header)\n"
    assert (status, out, err) == (0, said, "")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tau.c", "tau.h"]
    assert '#include "tau.h"' in (tmp_path / "tau.c").read_text()
    assert "double tau_delta[6]" in (tmp_path / "tau.h").read_text()


def test_cli_python_and_matlab(tmp_path, capsys):
    status, out, _ = run(capsys, "codegen", "ur5", "--dynamics", "--lang", "python")
    assert status == 0
    assert "def kinerr_ur5_dynamics(q, qd, qdd, params, errors, g=9.80665):" in out
    namespace = {}
    exec(out, namespace)
    params = [v for _, v in load_robot("ur5").parameters]
    zero = namespace["kinerr_ur5_dynamics"]([0] * 6, [0] * 6, [0] * 6, params, [0] * 24)
    assert zero["tau_real"].shape == (6,)
    target = tmp_path / "ur5_tau.m"
    assert run(capsys, "codegen", "ur5", "--dynamics", "--lang", "matlab", "-o", str(target))[0] == 0
    assert target.read_text().startswith("function [tau_nominal, tau_real, tau_delta] = ur5_tau(")
    status, out, _ = run(capsys, "codegen", "franka-panda", "--dynamics", "--lang", "c")
    assert status == 0
    assert out.startswith("/* ---- kinerr_franka_panda_dynamics.h ---- */")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--lang", "c"], "fanuc-lr-mate-100ib has no inertial data (add"),
        (["adept-cobra-s600", "--lang", "python"], "adept-cobra-s600 has no inertial data"),
        (["puma-560", "--lang", "matlab", "-o", "{tmp}/1bad.m"], "'1bad' is not a valid function name"),
        (["puma-560", "--lang", "c", "-o", "{tmp}/tau.h"], "that is the header's name"),
        (["puma-560", "--lang", "c", "-o", "/nonexistent-dir/tau.c"], "cannot write"),
        (["puma-560", "--lang", "fortran"], "invalid choice: 'fortran'"),
    ],
)
def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    if "-o" not in argv:
        argv += ["-o", str(tmp_path / ("tau.c" if "c" in argv else "tau.m" if "matlab" in argv else "tau.py"))]
    status, out, err = run(capsys, "codegen", "--dynamics", *argv)
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert list(tmp_path.iterdir()) == []


def test_long_chain_route_gives_the_same_numbers(monkeypatch):
    """Chains beyond MAX_SYMENGINE_CSE_JOINTS take the linear-time elimination; same torques."""
    import kinerr.output.codegen.torque_program as torque_program

    model, prog = model_and_program("random")
    monkeypatch.setattr(torque_program, "MAX_SYMENGINE_CSE_JOINTS", 0)
    linear = dynamics_program(model)
    assert [str(s) for s, _ in linear.temporaries] != [str(s) for s, _ in prog.temporaries]
    namespace = {}
    exec(render_dynamics(linear, "python"), namespace)
    args = random_inputs("random", 20, seed=7)
    assert_close(namespace[linear.name](*args), expected("random", *args))
