"""Joint-torque errors (kinerr.analysis.torque_errors, ``kinerr sensitivity --dynamics``,
``kinerr tolerance --dynamics``): the symbolic sensitivities against central
differences of the exact real model, the linear prediction against the exact delta,
exact zeros, the Monte Carlo against the first-order model, and the command line."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from helpers.dynamics_oracle import add_random_inertials
from helpers.oracles import random_robot_data

from kinerr.analysis import (
    Distribution,
    Tolerance,
    Tolerances,
    TorqueSensitivityEvaluator,
    model_tolerances,
    sample_errors,
    torque_deltas,
    torque_first_order,
    torque_monte_carlo,
    torque_sensitivity,
)
from kinerr.cli import main
from kinerr.numeric import DynamicsEvaluator, analyze_dynamics, example_inputs, with_overrides
from kinerr.robot import robot_from_dict
from kinerr.symbolic import derive_dynamics


def _random_robot(seed: int):
    rng = np.random.default_rng(seed)
    return robot_from_dict(add_random_inertials(rng, random_robot_data(rng, 5)), f"random-{seed}")


@pytest.fixture(scope="module")
def puma_torques(puma_dynamics):
    """(robot, dynamic model, its evaluator, its torque sensitivity evaluator) of the PUMA 560."""
    model = puma_dynamics
    evaluator = DynamicsEvaluator(model)
    return model.robot, model, evaluator, TorqueSensitivityEvaluator(torque_first_order(model), evaluator)


def _setup(robot):
    model = derive_dynamics(robot)
    evaluator = DynamicsEvaluator(model)
    return robot, model, evaluator, TorqueSensitivityEvaluator(torque_first_order(model), evaluator)


def _central_differences(evaluator, inputs, m: int, h: float) -> np.ndarray:
    """``d(delta tau)/d e_j`` (n, m) by central differences of the exact real model, step ``h`` (deg or mm)."""
    steps = np.vstack([np.eye(m) * h, -np.eye(m) * h])
    d = torque_deltas(evaluator, inputs, steps)
    return ((d[:m] - d[m:]) / (2 * h)).T


@pytest.mark.parametrize("which", ["puma-560", "random-31", "random-32"])
def test_sensitivity_matches_central_differences_of_the_exact_model(which, puma_torques):
    robot, model, evaluator, sev = puma_torques if which == "puma-560" else _setup(_random_robot(int(which[-2:])))
    inputs = example_inputs(robot)
    S = torque_sensitivity(model, inputs, evaluator, sev).sensitivity
    m = len(evaluator.evaluator.errors)
    assert S.shape == (robot.n, m)
    fd = _central_differences(evaluator, inputs, m, 1e-4)
    scale = np.abs(S).max()
    assert scale > 1e-3  # the errors do move the torques
    np.testing.assert_allclose(S, fd, rtol=0, atol=1e-6 * scale)
    # and at another configuration (the sensitivities depend on q, qd, qdd)
    rng = np.random.default_rng(9)
    other = replace(
        inputs,
        q=tuple(rng.uniform(-90, 90, robot.n)),
        qd=tuple(rng.uniform(-100, 100, robot.n)),
        qdd=tuple(rng.uniform(-100, 100, robot.n)),
    )
    S2 = sev.sensitivities(evaluator.rows(other, with_errors=True))[0]  # the error columns are ignored
    np.testing.assert_allclose(S2, _central_differences(evaluator, other, m, 1e-4), rtol=0, atol=1e-6 * scale)


def test_the_comparison_can_fail(puma_torques):
    """A sign error or a wrong unit (per rad instead of per deg) is seen by the finite differences."""
    robot, model, evaluator, sev = puma_torques
    inputs = example_inputs(robot)
    S = torque_sensitivity(model, inputs, evaluator, sev).sensitivity
    fd = _central_differences(evaluator, inputs, S.shape[1], 1e-4)
    assert np.abs(-S - fd).max() > 1e-3
    assert np.abs(S[:, : robot.n] * 180 / math.pi - fd[:, : robot.n]).max() > 1e-3


@pytest.mark.parametrize("which", ["puma-560", "random-33"])
def test_linear_prediction_approaches_the_exact_delta(which, puma_torques):
    """``exact - sum_j S_ij e_j`` shrinks as the square of the errors."""
    robot, model, evaluator, sev = puma_torques if which == "puma-560" else _setup(_random_robot(33))
    base = example_inputs(robot)
    residuals, exacts = [], []
    for s in (1e-1, 1e-2, 1e-3):
        inputs = with_overrides(robot, base, dq=[s * x for x in base.dq], values={k: s * v for k, v in base.errors})
        result = torque_sensitivity(model, inputs, evaluator, sev)
        residuals.append(np.abs(result.difference).max())
        exacts.append(np.abs(result.exact).max())
    assert residuals[2] < 1e-4 * exacts[2]  # close for small errors
    for coarse, fine in itertools.pairwise(residuals):
        assert 80 < coarse / fine < 120, residuals


def test_exact_delta_is_the_dynamics_command_delta_and_zero_errors_give_zeros(puma_torques):
    robot, model, evaluator, sev = puma_torques
    inputs = example_inputs(robot)
    result = torque_sensitivity(model, inputs, evaluator, sev)
    dynamics = analyze_dynamics(model, inputs, evaluator)
    np.testing.assert_array_equal(result.exact, dynamics.delta["tau"])
    np.testing.assert_allclose(result.contributions.sum(axis=1), result.linear, rtol=1e-15)
    zero = replace(inputs, dq=(0.0,) * robot.n, errors=tuple((k, 0.0) for k, _ in inputs.errors))
    at_zero = torque_sensitivity(model, zero, evaluator, sev)
    assert not np.any(at_zero.contributions)
    assert not np.any(at_zero.exact)
    assert not np.any(at_zero.linear)
    np.testing.assert_array_equal(at_zero.sensitivity, result.sensitivity)  # S does not depend on the errors


def test_ranking_is_by_contribution_then_by_sensitivity(puma_torques):
    robot, model, evaluator, sev = puma_torques
    result = torque_sensitivity(model, example_inputs(robot), evaluator, sev)
    for i in range(robot.n):
        order = result.ranking(i)
        assert sorted(order) == list(range(len(result.errors)))
        c = np.abs(result.contributions[i, order])
        assert np.all(np.diff(c) <= 0)
        zero = [j for j in order if result.contributions[i, j] == 0]
        s = np.abs(result.sensitivity[i, zero])
        assert np.all(np.diff(s) <= 0)


def test_monte_carlo_is_seeded_and_zero_tolerances_give_zero(puma_torques):
    robot, model, evaluator, sev = puma_torques
    inputs = example_inputs(robot)
    tolerances = model_tolerances(model.kinematic, bounds={"dq2": 0.02, "da2": 0.05}, sigmas={"dalpha3": 0.01})
    run = [torque_monte_carlo(model, inputs, tolerances, 3000, seed, evaluator, sev) for seed in (4, 4, 5)]
    assert run[0].to_dict() == run[1].to_dict()
    assert run[0].statistics[1].mean != run[2].statistics[1].mean
    # the statistics are those of the exact deltas of the same samples
    errors = sample_errors(tolerances, 3000, np.random.default_rng(4))
    exact = np.abs(torque_deltas(evaluator, inputs, errors))
    assert run[0].statistics[1].max == exact[:, 1].max()
    assert run[0].statistics[2].mean == pytest.approx(exact[:, 2].mean(), rel=1e-14)
    # bounds only for a strict case: the first-order worst case covers every sample up to second order
    strict = model_tolerances(model.kinematic, bounds={"dq2": 0.02, "da2": 0.05})
    result = torque_monte_carlo(model, inputs, strict, 2000, 1, evaluator, sev)
    for i, s in enumerate(result.statistics):
        assert s.max <= result.worst_case[i] * (1 + 1e-3) + 1e-12
    # every tolerance zero: the exact delta is exactly zero
    entries = tuple(Tolerance(e.name, Distribution.UNIFORM, 0.0) for e in tolerances.errors)
    none = Tolerances(errors=tolerances.errors, entries=entries)
    zero = sample_errors(none, 100, np.random.default_rng(0))
    assert not np.any(torque_deltas(evaluator, inputs, zero))


def test_monte_carlo_mean_of_one_small_error_is_the_first_order_mean(puma_torques):
    """One error uniform in [-t, t]: E|delta tau_i| = |S_ij| t / 2, within the sampling error."""
    robot, model, evaluator, sev = puma_torques
    inputs = example_inputs(robot)
    t, samples = 0.01, 20000
    S = torque_sensitivity(model, inputs, evaluator, sev).sensitivity
    names = [e.name for e in evaluator.evaluator.errors]
    for name in ("dq2", "da2"):
        j = names.index(name)
        result = torque_monte_carlo(model, inputs, model_tolerances(model.kinematic, bounds={name: t}), samples, 3)
        for i in (0, 1, 2):
            expected = abs(S[i, j]) * t / 2
            sampling = abs(S[i, j]) * t / math.sqrt(12 * samples)  # std of the mean of |S e|
            assert result.statistics[i].mean == pytest.approx(expected, abs=5 * sampling + 1e-6 * expected)
            assert result.worst_case[i] == pytest.approx(abs(S[i, j]) * t, rel=1e-14)


def run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_sensitivity_json_and_table_agree_with_the_library(capsys, puma_torques):
    robot, model, evaluator, sev = puma_torques
    result = torque_sensitivity(model, example_inputs(robot), evaluator, sev)
    status, out, err = run_cli(capsys, "sensitivity", "puma-560", "--dynamics", "--format", "json")
    assert (status, err) == (0, "")
    data = json.loads(out)
    assert data["inputs"]["g"] == pytest.approx(9.80665, rel=1e-15)
    names = [e.name for e in result.errors]
    for i, torque in enumerate(data["torques"]):
        assert torque["exact"] == result.exact[i]
        ranked = torque["ranking"]
        assert [r["error"] for r in ranked] == [names[j] for j in result.ranking(i)]
        for r in ranked:
            assert r["sensitivity"] == result.sensitivity[i, names.index(r["error"])]
        assert sum(r["contribution"] for r in ranked) == pytest.approx(torque["linear"], abs=1e-15)
        assert torque["unit"] == "N m"
    assert data["torques"][1]["ranking"][0]["sensitivity_unit"].startswith("N m per ")

    status, out, err = run_cli(capsys, "sensitivity", "puma-560", "--dynamics", "--top", "3")
    assert (status, err) == (0, "")
    assert "tau2 (N m)" in out
    assert "exact - linear" in out
    block = out.split("tau2 (N m)")[1].splitlines()
    rows = [line.split() for line in block[3:6]]
    top3 = [names[j] for j in result.ranking(1)[:3]]
    assert [r[1] for r in rows] == top3
    assert block[6].startswith("---")  # --top 3: three rows only


@pytest.mark.slow
def test_cli_gravity_and_payload(capsys, puma_torques):
    robot, *_ = puma_torques
    _, out, _ = run_cli(capsys, "sensitivity", "puma-560", "--dynamics", "--format", "json", "--g", "0")
    d0 = json.loads(out)
    assert d0["inputs"]["g"] == 0
    zero_g = replace(example_inputs(robot), g=0.0)
    expected = torque_sensitivity(derive_dynamics(robot), zero_g)
    assert [t["exact"] for t in d0["torques"]] == pytest.approx(expected.exact.tolist(), abs=1e-15)

    _, out, _ = run_cli(capsys, "sensitivity", "puma-560", "--dynamics", "--format", "json", "--payload", "2,0,0,80")
    loaded = json.loads(out)
    assert loaded["inputs"]["payload"] == [2, 0, 0, 80]
    _, out, _ = run_cli(capsys, "sensitivity", "puma-560", "--dynamics", "--format", "json")
    base = json.loads(out)
    assert abs(loaded["torques"][1]["nominal"] - base["torques"][1]["nominal"]) > 1.0

    status, out, err = run_cli(
        capsys,
        "tolerance",
        "puma-560",
        "--dynamics",
        "--tol",
        "da2=0.05",
        "--samples",
        "500",
        "--seed",
        "2",
        "--format",
        "json",
        "--quiet",
    )
    assert (status, err) == (0, "")
    d = json.loads(out)
    assert [t["joint"] for t in d["torques"]] == [1, 2, 3, 4, 5, 6]
    assert (d["samples"], d["seed"]) == (500, 2)
    status, out2, _ = run_cli(
        capsys,
        "tolerance",
        "puma-560",
        "--dynamics",
        "--tol",
        "da2=0.05",
        "--samples",
        "500",
        "--seed",
        "2",
        "--format",
        "json",
        "--quiet",
    )
    assert out2 == out
    status, out, _ = run_cli(capsys, "tolerance", "puma-560", "--dynamics", "--tol", "da2=0.05", "--samples", "500")
    assert status == 0
    assert "tau2" in out
    assert "worst case" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sensitivity", "--dynamics"], "fanuc-lr-mate-100ib has no inertial data"),
        (["tolerance", "fanuc-lr-mate-100ib", "--dynamics"], "fanuc-lr-mate-100ib has no inertial data"),
        (["sensitivity", "puma-560", "--payload", "1,0,0,0"], "--payload: only with --dynamics"),
        (["sensitivity", "puma-560", "--dynamics", "--gravity"], "--gravity: the joint torques always include"),
        (["sensitivity", "puma-560", "--dynamics", "--payload", "1,2"], "--payload: expected MASS,CX,CY,CZ"),
        (["sensitivity", "puma-560", "--dynamics", "--g", "x"], "--g: 'x' is not a number"),
        (["sensitivity", "puma-560", "--dynamics", "--q", "1,2"], "q: expected 6 values"),
        (["tolerance", "puma-560", "--dynamics"], "every tolerance is zero"),
        (["tolerance", "puma-560", "--dynamics", "--tol", "dl1=1"], "unknown error 'dl1'"),
        (["tolerance", "puma-560", "--dynamics", "--tol", "da2=0.1", "--samples", "0"], "number of samples"),
    ],
)
def test_cli_bad_input(argv, message, capsys):
    status, out, err = run_cli(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert err.count("\n") == 1


def test_numpy_route_gives_the_same_sensitivities():
    """The route of large models (NumPy on the shared graph of the derivatives) agrees with LLVM."""
    robot = _random_robot(34)
    model = derive_dynamics(robot)
    inputs = example_inputs(robot)
    S = {}
    for backend in ("llvm", "numpy"):
        evaluator = DynamicsEvaluator(model, backend)
        sev = TorqueSensitivityEvaluator(torque_first_order(model), evaluator)
        S[backend] = torque_sensitivity(model, inputs, evaluator, sev).sensitivity
    np.testing.assert_allclose(S["numpy"], S["llvm"], rtol=1e-12, atol=1e-12 * np.abs(S["llvm"]).max())
