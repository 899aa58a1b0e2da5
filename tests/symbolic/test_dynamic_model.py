"""The dynamic model (kinerr.symbolic.dynamics, kinerr.numeric.dynamics, ``kinerr dynamics``):
against Pinocchio's rnea, crba and computeGeneralizedGravity, known values,
exact zero deltas, the power balance, and the command line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from helpers import puma_data
from helpers.cli import run
from helpers.dynamics_oracle import add_random_inertials, pinocchio_dynamics, random_body
from helpers.oracles import inputs_dict, random_robot_data, relative_difference

from kinerr.errors import KinerrError
from kinerr.numeric import (
    TORQUE_TERMS,
    DynamicsEvaluator,
    analyze_dynamics,
    example_inputs,
    gravity_torques,
    mass_matrix_at,
    torque_terms,
)
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_dynamics, gravity_vector, mass_matrix

RTOL = 1e-9
G = 9.80665


def nominal(d: dict) -> dict:
    return dict(d, dq=[0.0] * len(d["dq"]), errors=dict.fromkeys(d["errors"], 0.0))


def compare(robot, data, inputs, payload=None, with_errors=True) -> float:
    """Largest relative difference of tau, M(q) and g(q) against Pinocchio."""
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    d = inputs_dict(inputs)
    oracle = pinocchio_dynamics(robot, data, d if with_errors else nominal(d), payload=payload)
    terms = torque_terms(evaluator, inputs, with_errors)
    return max(
        relative_difference(terms["tau"], oracle["tau"]),
        relative_difference(mass_matrix_at(evaluator, inputs, with_errors), oracle["M"]),
        relative_difference(terms["gravity"], oracle["gravity"]),
    )


@pytest.mark.parametrize("with_errors", [False, True])
def test_puma_560_against_pinocchio(with_errors):
    robot = load_robot("puma-560")
    assert compare(robot, puma_data(), example_inputs(robot), with_errors=with_errors) < RTOL


def test_puma_560_errors_change_the_torques():
    robot = load_robot("puma-560")
    result = analyze_dynamics(derive_dynamics(robot), example_inputs(robot))
    assert np.abs(result.delta["tau"]).max() > 1e-4  # the example errors move tau2 by about 0.013 N m
    np.testing.assert_array_equal(result.delta["tau"], result.nominal["tau"] - result.real["tau"])


def random_standard_or_modified(rng, key: str) -> dict:
    """A random DH or modified DH chain with random mass properties and DH errors."""
    n = int(rng.integers(2, 7))
    rows = []
    for _ in range(n):
        rows.append(
            {
                "type": "revolute" if rng.random() < 0.75 else "prismatic",
                "theta": float(rng.uniform(-180, 180)),
                "d": float(rng.uniform(-300, 300)),
                "a": float(rng.uniform(-300, 300)),
                "alpha": float(rng.choice([0, 90, -90, rng.uniform(-180, 180)])),
            }
        )
    data = {"name": "random-dh", key: rows, "errors": "dh"}
    data = add_random_inertials(rng, data)
    robot = robot_from_dict(data)
    data["example"] = {
        "q": [float(x) for x in rng.uniform(-90, 90, n)],
        "qd": [float(x) for x in rng.uniform(-200, 200, n)],
        "qdd": [float(x) for x in rng.uniform(-500, 500, n)],
        "dq": [float(x) for x in rng.uniform(-0.5, 0.5, n)],
        "errors": {name: float(rng.uniform(-0.5, 0.5)) for name in robot.error_names},
    }
    return data


@pytest.mark.parametrize("seed", range(50))
def test_random_chains_against_pinocchio(seed):
    rng = np.random.default_rng(1000 + seed)
    data = add_random_inertials(rng, random_robot_data(rng))
    robot = robot_from_dict(data)
    assert compare(robot, data, example_inputs(robot), data.get("payload")) < RTOL


@pytest.mark.parametrize("seed", range(16))
def test_random_dh_tables_against_pinocchio(seed):
    rng = np.random.default_rng(2000 + seed)
    data = random_standard_or_modified(rng, "dh" if seed % 2 == 0 else "modified_dh")
    robot = robot_from_dict(data)
    assert compare(robot, data, example_inputs(robot), data.get("payload")) < RTOL


def test_the_oracle_sees_a_wrong_inertia():
    """The comparison can fail: a changed mass on one link is seen."""
    rng = np.random.default_rng(7)
    data = add_random_inertials(rng, random_robot_data(rng, 4), drives=False)
    robot = robot_from_dict(data)
    data["joints"][1]["inertial"] = dict(
        data["joints"][1]["inertial"], mass=data["joints"][1]["inertial"]["mass"] * 1.01
    )
    assert compare(robot, data, example_inputs(robot), data.get("payload")) > 1e-6


def test_pendulum_and_lift_known_values():
    """A revolute pendulum about y (com 200 mm along x) and a lift along z (SI by hand)."""
    body = {"mass": 2.0, "com": [200, 0, 0], "inertia": [0.01, 0.02, 0.03, 0, 0, 0], "Ia": 0.5, "fv": 0.3, "fc": 0.2}
    data = {"name": "pendulum", "joints": [{"type": "revolute", "axis": "y", "inertial": body}]}
    robot = robot_from_dict(data)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    q, qd, qdd = 30.0, 40.0, 50.0
    inputs = replace(example_inputs(robot), q=(q,), qd=(qd,), qdd=(qdd,))
    tau = torque_terms(evaluator, inputs)["tau"][0]
    th, w, a = math.radians(q), math.radians(qd), math.radians(qdd)
    # about y: the com is at r (cos th, 0, -sin th) in {0}; the weight's moment about y is
    # (r x (-m g z))_y = +m g r cos th, so the motor holds it with -m g r cos th
    expected = (0.02 + 2.0 * 0.2**2 + 0.5) * a - 2.0 * G * 0.2 * math.cos(th) + 0.3 * w + 0.2
    assert tau == pytest.approx(expected, rel=1e-12)

    body = {"mass": 3.0, "com": [10, 20, 30], "inertia": [0.01, 0.01, 0.01, 0, 0, 0], "Ia": 0.7, "fv": 2.0, "fc": 1.5}
    data = {"name": "lift", "joints": [{"type": "prismatic", "axis": "z", "inertial": body}]}
    robot = robot_from_dict(data)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    inputs = replace(example_inputs(robot), q=(100.0,), qd=(-250.0,), qdd=(400.0,))  # mm, mm/s, mm/s^2
    tau = torque_terms(evaluator, inputs)["tau"][0]
    assert tau == pytest.approx(3.0 * (G + 0.4) + 0.7 * 0.4 + 2.0 * -0.25 - 1.5, rel=1e-12)


def test_zero_errors_give_exactly_zero_delta():
    robot = load_robot("puma-560")
    inputs = example_inputs(robot)
    zero = replace(inputs, dq=(0.0,) * robot.n, errors=tuple((k, 0.0) for k, _ in inputs.errors))
    result = analyze_dynamics(derive_dynamics(robot), zero, terms=True)
    for key in ("tau", *TORQUE_TERMS):
        assert not np.any(result.delta[key])
        np.testing.assert_array_equal(result.nominal[key], result.real[key])


def test_terms_sum_to_tau_and_gravity_is_the_torque_at_rest():
    rng = np.random.default_rng(3)
    data = add_random_inertials(rng, random_robot_data(rng, 5))
    robot = robot_from_dict(data)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    inputs = example_inputs(robot)
    terms = torque_terms(evaluator, inputs)
    total = sum(terms[k] for k in TORQUE_TERMS)
    assert relative_difference(total, terms["tau"]) < 1e-13
    rest = replace(inputs, qd=(0.0,) * robot.n, qdd=(0.0,) * robot.n)
    np.testing.assert_allclose(torque_terms(evaluator, rest)["tau"], gravity_torques(evaluator, inputs), rtol=1e-13)


def test_symbolic_mass_matrix_and_gravity_vector_match_the_numbers():
    rng = np.random.default_rng(11)
    data = add_random_inertials(rng, random_robot_data(rng, 3))
    robot = robot_from_dict(data)
    model = derive_dynamics(robot)
    evaluator = DynamicsEvaluator(model)
    inputs = example_inputs(robot)
    row = evaluator.rows(inputs, with_errors=True)
    values = dict(zip(evaluator.evaluator.args, (float(x) for x in row)))
    M = np.array(mass_matrix(model).subs(values).tolist(), dtype=float)
    g = np.array(gravity_vector(model).subs(values).tolist(), dtype=float).ravel()
    assert relative_difference(M, mass_matrix_at(evaluator, inputs)) < 1e-12
    assert relative_difference(g, gravity_torques(evaluator, inputs)) < 1e-12
    assert relative_difference(M, M.T) < 1e-14


def _trajectory(rng, n):
    a, b, w, phi = rng.uniform(-60, 60, n), rng.uniform(10, 50, n), rng.uniform(0.5, 2, n), rng.uniform(0, 6, n)

    def at(t):  # interface units (deg or mm), derivatives per s
        return (a + b * np.sin(w * t + phi), b * w * np.cos(w * t + phi), -b * w**2 * np.sin(w * t + phi))

    return at


@pytest.mark.parametrize("seed", range(5))
def test_power_balance_without_friction(seed):
    """qd . (tau - g(q)) = dT/dt, T = qd^T M(q) qd / 2, along a smooth trajectory (no friction)."""
    rng = np.random.default_rng(300 + seed)
    data = add_random_inertials(rng, random_robot_data(rng), drives=False)
    for row in data["joints"]:
        if "inertial" in row:
            row["inertial"]["Ia"] = float(rng.uniform(0, 1))  # rotor inertia is kinetic energy too
    robot = robot_from_dict(data)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    base = example_inputs(robot)
    at = _trajectory(rng, robot.n)
    scale = evaluator.si_scale

    def energy(t):
        q, qd, _ = at(t)
        M = mass_matrix_at(evaluator, replace(base, q=tuple(q)))
        v = qd * scale
        return 0.5 * v @ M @ v

    h = 1e-3
    for t in rng.uniform(0, 5, 3):
        q, qd, qdd = at(t)
        inputs = replace(base, q=tuple(q), qd=tuple(qd), qdd=tuple(qdd))
        terms = torque_terms(evaluator, inputs)
        power = (qd * scale) @ (terms["tau"] - terms["gravity"])
        dT = (energy(t - 2 * h) - 8 * energy(t - h) + 8 * energy(t + h) - energy(t + 2 * h)) / (12 * h)
        assert power == pytest.approx(dT, rel=1e-7, abs=1e-9 * max(1.0, abs(power)))


def test_no_inertial_data_is_refused_by_the_library():
    with pytest.raises(KinerrError, match="has no inertial data"):
        derive_dynamics(load_robot("fanuc-lr-mate-100ib"))


def test_cli_table(capsys):
    status, out, err = run(capsys, "dynamics", "puma-560")
    assert status == 0
    assert err == ""
    lines = out.splitlines()
    assert lines[0].startswith("Unimation PUMA 560 (puma-560): joint torques, gravity 9.80665 m/s^2")
    rows = [line.split() for line in lines if line[:1].isdigit()]
    assert [r[0] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    robot = load_robot("puma-560")
    result = analyze_dynamics(derive_dynamics(robot), example_inputs(robot))
    for r, nom, real, delta in zip(rows, result.nominal["tau"], result.real["tau"], result.delta["tau"]):
        assert [float(x) for x in r[-3:]] == pytest.approx([nom, real, delta], abs=1e-6)


def test_cli_json_shape_and_terms(capsys):
    status, out, _ = run(capsys, "dynamics", "puma-560", "--format", "json", "--terms")
    assert status == 0
    d = json.loads(out)
    assert list(d) == ["robot", "units", "inputs", "nominal", "real", "delta"]
    assert {"q", "qd", "qdd", "dq", "g"} <= set(d["inputs"])
    assert d["inputs"]["g"] == G
    assert d["units"]["tau"].startswith("N m")
    for part in ("nominal", "real", "delta"):
        assert set(d[part]) == {"tau", *TORQUE_TERMS}
        total = np.sum([d[part][k] for k in TORQUE_TERMS], axis=0)
        np.testing.assert_allclose(total, d[part]["tau"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.subtract(d["nominal"]["tau"], d["real"]["tau"]), d["delta"]["tau"], atol=1e-15)

    status, out, _ = run(capsys, "dynamics", "puma-560", "--format", "json")
    assert set(json.loads(out)["nominal"]) == {"tau"}


def test_cli_gravity_and_payload(capsys):
    _, out, _ = run(capsys, "dynamics", "puma-560", "--format", "json", "--terms", "--g", "0")
    d = json.loads(out)
    assert d["inputs"]["g"] == 0
    assert not np.any(d["real"]["gravity"])
    _, out, _ = run(
        capsys,
        "dynamics",
        "puma-560",
        "--format",
        "json",
        "--g",
        "0",
        "--q",
        "0,0,0,0,0,0",
        "--qd",
        "0,0,0,0,0,0",
        "--qdd",
        "0,0,0,0,0,0",
    )
    assert not np.any(json.loads(out)["real"]["tau"])

    _, out, _ = run(capsys, "dynamics", "puma-560", "--format", "json", "--terms")
    base = json.loads(out)
    _, out, _ = run(capsys, "dynamics", "puma-560", "--format", "json", "--terms", "--payload", "2.5,0,0,100")
    loaded = json.loads(out)
    assert loaded["inputs"]["payload"] == [2.5, 0, 0, 100]
    assert abs(loaded["real"]["gravity"][1] - base["real"]["gravity"][1]) > 1.0  # 2.5 kg at the wrist is felt at J2
    # against Pinocchio with the same point mass (a tiny inertia in the oracle, its tensor being zero here)
    robot = load_robot("puma-560")
    inputs = example_inputs(robot)
    payload = {"mass": 2.5, "com": [0, 0, 100], "inertia": [0, 0, 0, 0, 0, 0]}
    oracle = pinocchio_dynamics(robot, puma_data(), inputs_dict(inputs), payload=payload)
    assert relative_difference(loaded["real"]["tau"], oracle["tau"]) < RTOL


def test_cli_errors(capsys, tmp_path):
    status, out, err = run(capsys, "dynamics")
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: fanuc-lr-mate-100ib has no inertial data (add [joints.inertial]")
    assert err.count("\n") == 1
    for bad in ("1,2,3", "-1,0,0,0", "x,0,0,0"):
        status, out, err = run(capsys, "dynamics", "puma-560", "--payload", bad)
        assert status == 2
        assert out == ""
        assert err.startswith("kinerr: error: --payload")


def test_random_body_is_physical():
    from kinerr.robot import check_inertia

    rng = np.random.default_rng(0)
    for _ in range(100):
        check_inertia(random_body(rng)["inertia"], "inertia")
