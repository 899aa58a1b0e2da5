"""Tolerances: reading, Monte Carlo reproducibility and convergence on a known
linear case, and the first-order worst case against the samples."""

import json
import math

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text
from helpers.oracles import random_robot_data

from kinerr.analysis import Distribution, model_tolerances, monte_carlo, sample_errors
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import error_symbols, example_inputs
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_model

#: Three prismatic joints along x, y, z: delta position = -(dl_i + dq_i) on each axis, exactly.
XYZ_ROBOT = {
    "name": "xyz",
    "parameters": {"a": 100.0, "b": 200.0, "c": 300.0},
    "joints": [
        {"type": "prismatic", "axis": "x", "origin": ["a", 0, 0]},
        {"type": "prismatic", "axis": "y", "origin": [0, "b", 0]},
        {"type": "prismatic", "axis": "z", "origin": [0, 0, "c"]},
    ],
    "example": {"q": [10, 20, 30], "qd": [1, 2, 3], "qdd": [0, 0, 0]},
}


def _model(data, tolerances=None):
    data = dict(data)
    if tolerances is not None:
        data["tolerances"] = tolerances
    return derive_model(robot_from_dict(data, data["name"]))


def test_tolerance_forms_and_overrides():
    model = _model(RPR_ROBOT)
    tol = model_tolerances(model)
    by_name = dict(zip([e.name for e in tol.errors], tol.entries))
    assert by_name["dq1"].distribution is Distribution.UNIFORM
    assert by_name["dq1"].value == 0.05
    assert by_name["dq2"].distribution is Distribution.NORMAL
    assert by_name["dq2"].value == 0.02
    assert by_name["da"].value == 0.0
    assert by_name["da"].origin == "none"
    assert not tol.strict
    over = model_tolerances(model, bounds={"dq2": 0.1}, sigmas={"da": 0.3})
    by_name = dict(zip([e.name for e in over.errors], over.entries))
    assert by_name["dq2"].distribution is Distribution.UNIFORM
    assert by_name["dq2"].origin == "command line"
    assert by_name["da"].distribution is Distribution.NORMAL
    assert by_name["da"].value == 0.3
    np.testing.assert_allclose(over.half_widths(), [0.05, 0.1, 0, 0.1, 0.9, 0])


def test_every_fanuc_error_has_an_assumed_tolerance():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    tol = model_tolerances(model)
    assert [e.name for e in tol.errors] == [e.name for e in error_symbols(model)]
    assert all(t.value > 0 and t.origin == "robot file" for t in tol.entries)
    assert tol.strict


@pytest.mark.parametrize(
    ("tolerances", "bounds", "sigmas", "message"),
    [
        ({"dl9": 0.1}, None, None, "tolerance for unknown error 'dl9'"),
        ({"a": 0.1}, None, None, "'a' is a parameter, its error is 'da'"),
        ({"dq1": -0.1}, None, None, r"tolerances.dq1: a tolerance cannot be negative \(got -0.1\)"),
        ({"dq1": "big"}, None, None, "tolerances.dq1: 'big' is not a number"),
        ({"dq1": {"bound": 0.1, "sigma": 0.1}}, None, None, "expected { bound = T } or { sigma = S }"),
        ({"dq1": {"sigma": -1}}, None, None, "tolerances.dq1.sigma: a tolerance cannot be negative"),
        ({}, {"dx": 1.0}, None, "--tol: tolerance for unknown error 'dx'"),
        ({}, {"dq1": -1.0}, None, "--tol dq1: a tolerance cannot be negative"),
        ({}, {"dq1": 1.0}, {"dq1": 1.0}, "--tol and --sigma both given for 'dq1'"),
    ],
)
def test_bad_tolerances(tolerances, bounds, sigmas, message):
    with pytest.raises(KinerrError, match=message):
        model_tolerances(_model(RPR_ROBOT, tolerances), bounds=bounds, sigmas=sigmas)


def test_tolerances_must_be_a_table():
    with pytest.raises(KinerrError, match="tolerances: expected a table"):
        robot_from_dict(dict(RPR_ROBOT, tolerances=[1, 2]), "bad")


def test_sampling_follows_the_distributions():
    model = _model(RPR_ROBOT, {"dq1": 0.5, "dq2": {"sigma": 2.0}})
    tol = model_tolerances(model)
    e = sample_errors(tol, 200_000, np.random.default_rng(1))
    assert e.shape == (200_000, 6)
    assert np.abs(e[:, 0]).max() <= 0.5
    assert e[:, 0].std() == pytest.approx(0.5 / math.sqrt(3), rel=0.01)
    assert e[:, 1].std() == pytest.approx(2.0, rel=0.01)
    assert np.all(e[:, 2:] == 0)


def test_monte_carlo_is_reproducible_for_a_seed():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    inputs = example_inputs(model.robot)
    tol = model_tolerances(model)
    a = monte_carlo(model, inputs, tol, 70_000, seed=7)  # more than one batch
    b = monte_carlo(model, inputs, tol, 70_000, seed=7)
    c = monte_carlo(model, inputs, tol, 70_000, seed=8)
    assert a.to_dict() == b.to_dict()
    assert a.statistics["v"].mean != c.statistics["v"].mean


def _maxwell_cdf(x: float, s: float) -> float:
    return math.erf(x / (s * math.sqrt(2))) - math.sqrt(2 / math.pi) * (x / s) * math.exp(-x * x / (2 * s * s))


def _maxwell_quantile(p: float, s: float) -> float:
    lo, hi = 0.0, 10 * s
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _maxwell_cdf(mid, s) < p else (lo, mid)
    return 0.5 * (lo + hi)


def test_monte_carlo_converges_on_a_known_linear_case():
    """Normal errors of sigma 0.03 (joint) and 0.04 (length) on each axis: each
    component of delta position is N(0, 0.05^2), so |delta| has the Maxwell law."""
    tolerances = {**{f"dq{i}": {"sigma": 0.03} for i in (1, 2, 3)}, **{f"d{p}": {"sigma": 0.04} for p in "abc"}}
    model = _model(XYZ_ROBOT, tolerances)
    inputs = example_inputs(model.robot)
    tol = model_tolerances(model)
    s = 0.05
    mean, std = 2 * s * math.sqrt(2 / math.pi), s * math.sqrt(3 - 8 / math.pi)
    errors = []
    for n in (1_000, 10_000, 100_000, 400_000):
        stats = monte_carlo(model, inputs, tol, n, seed=11).statistics["position"]
        assert abs(stats.mean - mean) < 5 * std / math.sqrt(n)
        errors.append(abs(stats.mean - mean))
    assert errors[-1] < errors[0]
    assert stats.std == pytest.approx(std, rel=0.01)
    assert stats.p95 == pytest.approx(_maxwell_quantile(0.95, s), rel=0.01)
    assert stats.p99 == pytest.approx(_maxwell_quantile(0.99, s), rel=0.01)
    # velocities do not depend on the errors of this robot
    assert monte_carlo(model, inputs, tol, 1000, seed=1).statistics["v"].max < 1e-12


def test_worst_case_is_reached_on_a_one_axis_linear_case():
    model = _model(XYZ_ROBOT, {"dq1": 0.2, "da": 0.3})
    result = monte_carlo(model, example_inputs(model.robot), model_tolerances(model), 100_000, seed=3)
    assert result.worst_case["position"] == pytest.approx(0.5, rel=1e-12)
    assert 0.97 * 0.5 < result.statistics["position"].max <= 0.5


@pytest.mark.parametrize("seed", range(8))
def test_worst_case_never_below_the_sampled_max_for_linear_models(seed):
    """Random chains of prismatic joints (random axes, fixed rotations): every
    delta is linear in the errors, so the first-order bound is a true bound."""
    rng = np.random.default_rng(300 + seed)
    data = random_robot_data(rng)
    for joint in data["joints"]:
        joint["type"] = "prismatic"
    names = [f"dq{i}" for i in range(1, len(data["joints"]) + 1)] + [f"d{p}" for p in data["parameters"]]
    model = _model(data, {name: float(rng.uniform(0.01, 1.0)) for name in names})
    result = monte_carlo(model, example_inputs(model.robot), model_tolerances(model), 20_000, seed=seed)
    for name, stats in result.statistics.items():
        assert stats.max <= result.worst_case[name] * (1 + 1e-12) + 1e-12, name
    assert result.statistics["position"].max > 0.5 * result.worst_case["position"]


def test_fanuc_worst_case_is_above_the_sampled_max():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    result = monte_carlo(model, example_inputs(model.robot), model_tolerances(model), 50_000, seed=0)
    for name, stats in result.statistics.items():
        assert 0 < stats.p95 < stats.p99 <= stats.max <= result.worst_case[name], name


def test_cli_json_and_no_progress_bar_off_a_terminal(capsys):
    assert (
        main(
            [
                "tolerance",
                "--samples",
                "5000",
                "--seed",
                "4",
                "--format",
                "json",
                "--tol",
                "dq1=0.1",
                "--sigma",
                "dl1=0.02",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert captured.err == ""
    data = json.loads(captured.out)
    assert data["samples"] == 5000
    assert data["seed"] == 4
    assert data["worst_case_is_strict"] is False
    assert {"error": "dl1", "unit": "mm", "distribution": "normal", "value": 0.02, "origin": "command line"} in data[
        "tolerances"
    ]
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    tol = model_tolerances(model, bounds={"dq1": 0.1}, sigmas={"dl1": 0.02})
    direct = monte_carlo(model, example_inputs(model.robot), tol, 5000, seed=4)
    assert data["quantities"]["v"]["p99"] == direct.statistics["v"].p99
    assert data["quantities"]["v"]["worst_case"] == direct.worst_case["v"]


def test_cli_table_on_a_robot_file(tmp_path, capsys):
    path = tmp_path / "rpr.toml"
    path.write_text(toml_text(RPR_ROBOT))
    assert main(["tolerance", str(path), "--samples", "2000", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "dq2 sigma 0.02 mm" in out
    assert "not a strict bound" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["tolerance", "--samples", "0"], "the number of samples must be an integer from 1"),
        (["tolerance", "--samples", "1.5"], "--samples: '1.5' is not a whole number"),
        (["tolerance", "--seed", "x"], "--seed: 'x' is not a number"),
        (["tolerance", "--tol", "dl7=0.1"], "--tol: tolerance for unknown error 'dl7'"),
        (["tolerance", "--tol", "l1=0.1"], "'l1' is a parameter, its error is 'dl1'"),
        (["tolerance", "--tol", "dq1=-0.1"], "--tol dq1: a tolerance cannot be negative"),
        (["tolerance", "--sigma", "dq1"], "--sigma: expected NAME=VALUE"),
    ],
)
def test_cli_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert err.count("\n") == 1


def test_cli_robot_without_tolerances(tmp_path, capsys):
    path = tmp_path / "xyz.toml"
    path.write_text(
        toml_text(
            dict(XYZ_ROBOT, tool={"origin": [0, 0, 0]}, example=dict(XYZ_ROBOT["example"], dq=[0, 0, 0], errors={}))
        )
    )
    assert main(["tolerance", str(path)]) == 2
    assert "every tolerance is zero, nothing to sample" in capsys.readouterr().err
    assert main(["tolerance", str(path), "--tol", "da=0.1", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["quantities"]["position"]["max"] <= data["quantities"]["position"]["worst_case"] == 0.1


def test_file_tolerances_with_another_error_model(capsys):
    """With --errors, the file's tolerances of errors the chosen model lacks are dropped."""
    assert main(["tolerance", "--errors", "full", "--samples", "2000", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {t["error"] for t in data["tolerances"] if t["value"] > 0} == {f"dq{i}" for i in range(1, 6)}
    with pytest.raises(KinerrError, match="unknown error 'dl0'"):
        model_tolerances(derive_model(load_robot("fanuc-lr-mate-100ib", error_model="full")))
