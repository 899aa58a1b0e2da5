"""The batched compiled evaluator against the symbolic model and the numeric recursion."""

import math

import numpy as np
import pytest
import symengine as se
from helpers.oracles import numeric_recursion, random_robot_data, relative_difference

from kinerr.errors import KinerrError
from kinerr.numeric import BatchEvaluator, Evaluator, error_symbols, evaluate_batch, iter_batches
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"


def _all(result):
    return np.hstack([result.blocks[r] for r in result.results])


def _random_inputs(robot, model, rng, n_rows, per_row_errors=True):
    n = robot.n
    q = rng.uniform(-120, 120, (n_rows, n))
    qd = rng.uniform(-300, 300, (n_rows, n))
    qdd = rng.uniform(-600, 600, (n_rows, n))
    m = len(error_symbols(model))
    errors = rng.uniform(-0.5, 0.5, (n_rows, m) if per_row_errors else (m,))
    return q, qd, qdd, errors


def _oracle_row(robot, model, q, qd, qdd, errors, zero_errors=False):
    names = [e.name for e in error_symbols(model)]
    values = dict(zip(names, [0.0] * len(names) if zero_errors else errors))
    plain = {
        "q": q,
        "qd": qd,
        "qdd": qdd,
        "dq": [values[f"dq{i + 1}"] for i in range(robot.n)],
        "parameters": dict(robot.parameters),
        "errors": {k: values[k] for k in robot.error_names},
    }
    return numeric_recursion(robot, plain)


def _symbolic_row(model, evaluator, args_row):
    """Direct substitution into the SymEngine expressions (no compilation)."""
    point = dict(zip(evaluator.args, [float(a) for a in args_row]))
    out = {}
    for name in QUANTITIES:
        value = np.array(model.frame0[name].subs(point).tolist(), dtype=float)
        value = value.reshape(3, 3) if name == "rotation" else value.reshape(3)
        out[name] = np.degrees(value) if name in ("omega", "omega_dot") else value
    return out


@pytest.mark.parametrize(("seed", "n_rows", "chunk"), [(0, 1, 4096), (1, 1001, 256), (2, 37, 5), (3, 4096, 4096)])
def test_batch_agrees_with_symbolic_model_and_numeric_recursion(seed, n_rows, chunk):
    rng = np.random.default_rng(seed)
    robot = load_robot(FANUC) if seed % 2 == 0 else robot_from_dict(random_robot_data(rng), "random")
    model = derive_model(robot)
    q, qd, qdd, errors = _random_inputs(robot, model, rng, n_rows)
    result = evaluate_batch(model, q, qd, qdd, errors, chunk_size=chunk)
    evaluator = Evaluator(model)
    for k in sorted(set(rng.integers(0, n_rows, 5)) | {n_rows - 1}):
        real = _oracle_row(robot, model, q[k], qd[k], qdd[k], errors[k])
        nominal = _oracle_row(robot, model, q[k], qd[k], qdd[k], errors[k], zero_errors=True)
        args = evaluator.arguments(q[k], qd[k], qdd[k], errors[k], [v for _, v in robot.parameters])[0]
        symbolic = _symbolic_row(model, evaluator, args)
        for name in QUANTITIES:
            assert relative_difference(result.real[name][k], real[name]) <= 1e-12, name
            assert relative_difference(result.real[name][k], symbolic[name]) <= 1e-12, name
            assert relative_difference(result.nominal[name][k], nominal[name]) <= 1e-12, name
            if name != "rotation":
                expected = nominal[name] - real[name]
                scale = max(np.max(np.abs(real[name])), 1e-12)
                assert np.max(np.abs(result.delta[name][k] - expected)) <= 1e-12 * scale, name
        R = nominal["rotation"].T @ real["rotation"]
        angle = math.degrees(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
        assert result.delta["rotation_angle"][k] == pytest.approx(angle, rel=1e-6, abs=1e-9)


def test_shared_errors_equal_repeated_per_row_errors():
    rng = np.random.default_rng(5)
    robot = load_robot(FANUC)
    model = derive_model(robot)
    q, qd, qdd, errors = _random_inputs(robot, model, rng, 300, per_row_errors=False)
    shared = evaluate_batch(model, q, qd, qdd, errors)
    repeated = evaluate_batch(model, q, qd, qdd, np.tile(errors, (300, 1)))
    np.testing.assert_array_equal(_all(shared), _all(repeated))


def test_numpy_backend_matches_llvm():
    rng = np.random.default_rng(7)
    robot = robot_from_dict(random_robot_data(rng, 4), "random")
    model = derive_model(robot)
    q, qd, qdd, errors = _random_inputs(robot, model, rng, 50)
    fast = evaluate_batch(model, q, qd, qdd, errors)
    plain = evaluate_batch(model, q, qd, qdd, errors, evaluator=BatchEvaluator(Evaluator(model, backend="numpy")))
    scale = np.max(np.abs(_all(fast)), axis=0)
    assert np.all(np.abs(_all(fast) - _all(plain)) <= 1e-12 * np.maximum(scale, 1.0))


def test_selections_and_streaming_equal_the_full_result():
    rng = np.random.default_rng(8)
    robot = load_robot(FANUC)
    model = derive_model(robot)
    q, qd, qdd, errors = _random_inputs(robot, model, rng, 700)
    full = evaluate_batch(model, q, qd, qdd, errors)
    part = evaluate_batch(model, q, qd, qdd, errors, quantities=("v", "rotation"), results=("delta", "real"))
    assert set(part.delta) == {"v", "rotation_angle"}
    assert set(part.real) == {"v", "rotation"}
    assert not part.nominal
    np.testing.assert_array_equal(part.delta["v"], full.delta["v"])
    np.testing.assert_array_equal(part.delta["rotation_angle"], full.delta["rotation_angle"])
    np.testing.assert_array_equal(part.real["rotation"], full.real["rotation"])
    pieces = list(iter_batches(model, q, qd, qdd, errors, quantities=("omega",), results=("delta",), chunk_size=300))
    assert [s.start for s, _ in pieces] == [0, 300, 600]
    np.testing.assert_array_equal(np.concatenate([r.delta["omega"] for _, r in pieces]), full.delta["omega"])


def test_zero_errors_give_zero_delta_in_batches():
    rng = np.random.default_rng(9)
    robot = load_robot(FANUC)
    model = derive_model(robot)
    q, qd, qdd, _ = _random_inputs(robot, model, rng, 100)
    result = evaluate_batch(model, q, qd, qdd)
    assert np.all(result.blocks["delta"] == 0.0)
    assert result.delta["v"].shape == (100, 3)


def test_nan_propagates_to_its_own_row_only():
    rng = np.random.default_rng(10)
    robot = load_robot(FANUC)
    model = derive_model(robot)
    q, qd, qdd, errors = _random_inputs(robot, model, rng, 10)
    q[3, 1] = np.nan
    errors[7, 0] = np.inf
    result = evaluate_batch(model, q, qd, qdd, errors)
    assert result.invalid.tolist() == [k in (3, 7) for k in range(10)]
    assert np.isnan(result.real["position"][3]).any()
    assert np.isfinite(np.delete(_all(result), [3, 7], axis=0)).all()


def test_empty_batch():
    model = derive_model(load_robot(FANUC))
    result = evaluate_batch(model, np.zeros((0, 5)))
    assert result.real["v"].shape == (0, 3)
    assert result.delta["rotation_angle"].shape == (0,)
    assert result.real["rotation"].shape == (0, 3, 3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"q": np.zeros((4, 3))}, r"q: expected shape \(N, 5\) or \(5,\), got \(4, 3\)"),
        ({"q": np.zeros((4, 5)), "qd": np.zeros((3, 5))}, r"qd: has 3 rows where the batch has 4"),
        ({"q": np.zeros((4, 5)), "errors": np.zeros(3)}, r"errors: expected shape \(N, 10\) or \(10,\)"),
        ({"q": [["a"] * 5]}, r"q: expected real numbers, got dtype <U1"),
        ({"q": np.zeros((2, 5), dtype=complex)}, r"q: expected real numbers, got dtype complex128"),
        ({"q": np.zeros((2, 5), dtype=bool)}, r"q: expected real numbers, got dtype bool"),
        ({"q": np.zeros((2, 5, 1))}, r"q: expected shape \(N, 5\)"),
        ({"q": np.zeros((2, 5)), "quantities": ("speed",)}, r"unknown quantity 'speed'"),
        ({"q": np.zeros((2, 5)), "results": ("best",)}, r"unknown result 'best'"),
        ({"q": np.zeros((2, 5)), "chunk_size": 0}, r"chunk_size must be a whole number of at least 1"),
        ({"q": np.zeros((2, 5)), "workers": 0}, r"workers must be a whole number of at least 1"),
    ],
)
def test_bad_batch_inputs(kwargs, message):
    model = derive_model(load_robot(FANUC))
    with pytest.raises(KinerrError, match=message):
        evaluate_batch(model, **kwargs)


def test_out_must_match():
    model = derive_model(load_robot(FANUC))
    first = evaluate_batch(model, np.zeros((3, 5)))
    with pytest.raises(KinerrError, match="out= holds another selection or number of rows"):
        evaluate_batch(model, np.zeros((4, 5)), out=first)


def test_symbolic_substitution_helper_is_exact():
    """Guard for the test's own route: SymEngine subs of floats is plain evaluation."""
    x = se.Symbol("x")
    assert float((se.sin(x) * 2).subs({x: 0.5})) == 2 * math.sin(0.5)


def test_derivation_is_deterministic_across_processes():
    """No global state: two fresh processes print the same model."""
    import subprocess
    import sys

    code = (
        "from kinerr.robot import load_robot; from kinerr.symbolic.model import derive_model; "
        "m = derive_model(load_robot('fanuc-lr-mate-100ib')); print(m.frame0['v_dot'])"
    )
    runs = [
        subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            env={"PYTHONHASHSEED": str(seed), "PATH": ""},
        ).stdout
        for seed in (1, 2)
    ]
    assert runs[0] == runs[1]
    assert "q_ddot_1" in runs[0]
    here = derive_model(load_robot(FANUC))
    assert str(here.frame0["v_dot"]) + "\n" == runs[0]


def test_angle_parameters_are_converted_like_the_single_evaluator():
    """A DH robot with parameters in angle cells (deg outside, rad inside)."""
    from kinerr.numeric import analyze, example_inputs, with_overrides

    data = {
        "name": "angles",
        "parameters": {"th": 30.0, "al": -60.0, "l": 100.0},
        "dh": [{"theta": "th + 5", "d": "l", "a": 50, "alpha": "al"}, {"theta": 0, "d": 0, "a": "2*l", "alpha": 0}],
    }
    robot = robot_from_dict(data, "angles")
    model = derive_model(robot)
    errors = [0.1, -0.2, 0.3, -0.2, 0.1]  # dq1 dq2 dth dal dl
    inputs = with_overrides(
        robot,
        example_inputs(robot),
        q=[20, -35],
        qd=[50, 60],
        qdd=[5, 6],
        dq=errors[:2],
        values=dict(zip(["dth", "dal", "dl"], errors[2:])),
    )
    single = analyze(model, inputs)
    batch = evaluate_batch(model, [20, -35], [50, 60], [5, 6], errors)
    for name in QUANTITIES:
        np.testing.assert_allclose(batch.real[name][0], single.real[name], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(batch.nominal[name][0], single.nominal[name], rtol=1e-13, atol=1e-12)


def test_single_evaluator_numpy_backend_matches_llvm():
    robot = load_robot(FANUC)
    model = derive_model(robot)
    fast, plain = Evaluator(model), Evaluator(model, backend="numpy")
    rows = np.random.default_rng(12).uniform(-1, 1, (4, len(fast.args)))
    np.testing.assert_allclose(plain.raw(rows), fast.raw(rows), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(plain.raw(rows[0]), fast.raw(rows[0]), rtol=1e-12, atol=1e-9)
    assert plain.raw(rows[0]).shape == (24,)
