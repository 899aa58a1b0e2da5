"""The first-order error model against finite differences of the exact model,
known values, and the quadratic shrinking of its residual."""

import itertools
import json
import math

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text
from helpers.oracles import random_robot_data

from kinerr.analysis import SensitivityEvaluator, first_order_model, sensitivity_analysis
from kinerr.cli import main
from kinerr.numeric import (
    DELTA_QUANTITIES,
    Evaluator,
    analyze,
    deltas,
    example_inputs,
    outputs_from_rows,
    rotation_vector,
    with_overrides,
)
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_model


def _robots():
    yield load_robot("fanuc-lr-mate-100ib")
    yield robot_from_dict(RPR_ROBOT, "rpr-test")
    for seed in range(4):
        yield robot_from_dict(random_robot_data(np.random.default_rng(200 + seed)), f"random-{seed}")


def _exact_deltas(evaluator, inputs, error_rows):
    """Exact nominal - real for each row of errors (interface units), shape (N, 3) per quantity."""
    params = [v for _, v in inputs.parameters]
    nominal = outputs_from_rows(
        evaluator.raw(evaluator.arguments(inputs.q, inputs.qd, inputs.qdd, np.zeros(error_rows.shape[1]), params))
    )
    real = outputs_from_rows(evaluator.raw(evaluator.arguments(inputs.q, inputs.qd, inputs.qdd, error_rows, params)))
    return deltas(nominal, real)


@pytest.mark.parametrize("robot", list(_robots()), ids=lambda r: r.name + r.source)
def test_sensitivity_matches_central_differences_of_the_exact_model(robot):
    model = derive_model(robot)
    ev = Evaluator(model)
    S = SensitivityEvaluator(first_order_model(model), ev).sensitivities(
        ev.argument_vector(example_inputs(robot), with_errors=False)
    )
    m = len(ev.errors)
    h = 1e-4  # deg or mm
    steps = np.vstack([np.eye(m) * h, -np.eye(m) * h])
    d = _exact_deltas(ev, example_inputs(robot), steps)
    for name in DELTA_QUANTITIES:
        fd = ((d[name][:m] - d[name][m:]) / (2 * h)).T  # (3, m)
        scale = max(np.abs(S[name][0]).max(), 1e-3)
        np.testing.assert_allclose(S[name][0], fd, rtol=0, atol=1e-6 * scale, err_msg=name)


def test_fanuc_known_sensitivities():
    """Position: dl0 lifts the tool along z, so delta changes by -1 mm/mm in z;
    dq1 turns the tool about z: S = -(z x p) pi/180 per degree; orientation: dq1 gives -z."""
    robot = load_robot("fanuc-lr-mate-100ib")
    result = sensitivity_analysis(derive_model(robot), example_inputs(robot))
    names = [e.name for e in result.errors]
    S = result.sensitivity
    np.testing.assert_allclose(S["position"][:, names.index("dl0")], [0, 0, -1], atol=1e-14)
    p = analyze(
        derive_model(robot),
        with_overrides(robot, example_inputs(robot), dq=[0] * 5, values={f"dl{j}": 0.0 for j in range(5)}),
    ).real["position"]
    np.testing.assert_allclose(
        S["position"][:, names.index("dq1")], -np.cross([0, 0, 1], p) * math.pi / 180, rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(S["orientation"][:, names.index("dq1")], [0, 0, -1], atol=1e-12)
    # every joint error turns the orientation by exactly its own angle (unit axes)
    for i in range(5):
        assert np.linalg.norm(S["orientation"][:, i]) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(
    "robot", [load_robot("fanuc-lr-mate-100ib"), robot_from_dict(RPR_ROBOT, "rpr")], ids=["fanuc", "rpr"]
)
def test_linear_prediction_error_shrinks_quadratically(robot):
    model = derive_model(robot)
    ev = Evaluator(model)
    sev = SensitivityEvaluator(first_order_model(model), ev)
    base = example_inputs(robot)
    scales = [1e-1, 1e-2, 1e-3]
    residuals = {name: [] for name in DELTA_QUANTITIES}
    for s in scales:
        inputs = with_overrides(robot, base, dq=[s * x for x in base.dq], values={k: s * v for k, v in base.errors})
        result = sensitivity_analysis(model, inputs, ev, sev)
        for name in DELTA_QUANTITIES:
            residuals[name].append(np.linalg.norm(result.difference[name]))
    for name, r in residuals.items():
        if r[0] < 1e-12 * np.linalg.norm(result.exact[name] / scales[-1]):
            continue  # linear in the errors for this quantity
        for coarse, fine in itertools.pairwise(r):
            assert 90 < coarse / fine < 110, f"{name}: residuals {r}"


def test_zero_errors_and_linear_models():
    robot = robot_from_dict(RPR_ROBOT, "rpr")
    model = derive_model(robot)
    zero = with_overrides(robot, example_inputs(robot), dq=[0, 0, 0], values={"dh": 0, "da": 0, "dt": 0})
    result = sensitivity_analysis(model, zero)
    for name in DELTA_QUANTITIES:
        assert np.all(result.contributions[name] == 0)
        np.testing.assert_allclose(result.exact[name], 0, atol=1e-12)
    # a chain of prismatic joints only: the position is linear in every error
    data = {
        "name": "ppp",
        "parameters": {"a": 100.0, "b": 50.0},
        "joints": [
            {"type": "prismatic", "axis": "x", "origin": ["a", 0, 0]},
            {"type": "prismatic", "axis": [0, 0.6, 0.8], "origin": [0, "b", 0], "rpy": [20, 30, 40]},
        ],
        "example": {"q": [10, 20], "qd": [5, 7], "qdd": [1, 2], "dq": [0.3, -0.2], "errors": {"da": 0.4, "db": 1}},
    }
    linear = sensitivity_analysis(derive_model(robot_from_dict(data, "ppp")), example_inputs(robot_from_dict(data)))
    np.testing.assert_allclose(linear.linear["position"], linear.exact["position"], rtol=0, atol=1e-12)


def test_rotation_vector_round_trip():
    rng = np.random.default_rng(5)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, 3.0)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        np.testing.assert_allclose(rotation_vector(R), np.degrees(angle * axis), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(rotation_vector(np.eye(3)), [0, 0, 0])


def test_cli_json_agrees_with_the_library(capsys):
    assert main(["sensitivity", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    robot = load_robot("fanuc-lr-mate-100ib")
    analysis = analyze(derive_model(robot), example_inputs(robot))
    assert set(data["quantities"]) == set(DELTA_QUANTITIES)
    for name in ("position", "v", "omega", "v_dot", "omega_dot"):
        np.testing.assert_allclose(data["quantities"][name]["exact"], analysis.delta[name], rtol=1e-12)
    assert data["quantities"]["orientation"]["exact_norm"] == pytest.approx(analysis.delta["rotation_angle"], rel=1e-12)
    for q in data["quantities"].values():
        norms = [r["norm"] for r in q["ranking"]]
        assert norms == sorted(norms, reverse=True)
        np.testing.assert_allclose(
            np.sum([r["contribution"] for r in q["ranking"]], axis=0), q["linear"], rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(np.subtract(q["exact"], q["linear"]), q["difference"], atol=1e-12)


def test_cli_table_on_a_robot_file_with_a_prismatic_joint(tmp_path, capsys):
    path = tmp_path / "rpr.toml"
    path.write_text(toml_text(RPR_ROBOT))
    assert main(["sensitivity", str(path), "--top", "2"]) == 0
    out = capsys.readouterr().out
    assert "linear velocity v (mm/s)" in out
    assert "exact - linear" in out
    assert "dq2" in out  # the prismatic joint's error, in mm


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sensitivity", "--top", "0"], "--top: expected a positive number"),
        (["sensitivity", "--top", "x"], "--top: 'x' is not a number"),
        (["sensitivity", "--q", "1,2"], "q: expected 5 values"),
        (["sensitivity", "--param", "dl9=1"], "unknown parameter or error 'dl9'"),
    ],
)
def test_cli_bad_input(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert err.count("\n") == 1
