"""Invariants of the model and finite differences of the geometric model."""

import numpy as np
import pytest
import symengine as se
from helpers.oracles import numeric_recursion, random_robot_data

from kinerr.numeric import Evaluator, analyze, example_inputs, outputs_from_raw, with_overrides
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_model, forward_chain, matrix_from_axis_angle, skew_matrix

FANUC = "fanuc-lr-mate-100ib"


def _zero_errors(robot, inputs):
    return with_overrides(robot, inputs, dq=[0.0] * robot.n, values={k: 0.0 for k, _ in inputs.errors})


@pytest.mark.parametrize("seed", range(8))
def test_zero_errors_give_zero_delta(seed):
    rng = np.random.default_rng(seed)
    robot = robot_from_dict(random_robot_data(rng)) if seed else load_robot(FANUC)
    result = analyze(derive_model(robot), _zero_errors(robot, example_inputs(robot)))
    for name, value in result.delta.items():
        assert np.all(value == 0.0), name
    for name in QUANTITIES:
        np.testing.assert_array_equal(result.real[name], result.nominal[name])


def test_real_model_with_errors_zero_is_the_nominal_model():
    """Substituting 0 for every error symbol leaves no error symbol and gives the
    nominal geometry of the independent numeric recursion."""
    robot = load_robot(FANUC)
    model = derive_model(robot)
    zero = dict.fromkeys(model.symbols.errors, 0)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-90, 90, 5), rng.uniform(-300, 300, 5), rng.uniform(-50, 50, 5)
        point = dict(zip(model.symbols.q, np.radians(q)))
        point.update(zip(model.symbols.qd, np.radians(qd)))
        point.update(zip(model.symbols.qdd, np.radians(qdd)))
        point.update({se.Symbol(k): v for k, v in robot.parameters})
        plain = {
            "q": q,
            "qd": qd,
            "qdd": qdd,
            "dq": [0.0] * 5,
            "parameters": dict(robot.parameters),
            "errors": dict.fromkeys(robot.error_names, 0.0),
        }
        expected = numeric_recursion(robot, plain)
        for name in QUANTITIES:
            nominal = model.frame0[name].subs(zero)
            free = set().union(*(e.free_symbols for e in nominal))
            assert not free & set(model.symbols.errors)
            value = np.array(nominal.subs(point).tolist(), dtype=float).reshape(expected[name].shape)
            if name in ("omega", "omega_dot"):
                value = np.degrees(value)
            np.testing.assert_allclose(value, expected[name], rtol=1e-10, atol=1e-9)


def test_errors_change_the_result_in_the_expected_direction():
    """A pure length error dl4 > 0 lengthens the flange along its y axis: delta = -dl4 * y_tool."""
    robot = load_robot(FANUC)
    base = _zero_errors(robot, example_inputs(robot))
    result = analyze(derive_model(robot), with_overrides(robot, base, values={"dl4": 0.5}))
    y_tool = result.nominal["rotation"][:, 1]
    np.testing.assert_allclose(result.delta["position"], -0.5 * y_tool, atol=1e-12)
    assert result.delta["rotation_angle"] == pytest.approx(0.0, abs=1e-6)


def test_joint_error_gives_its_angle_as_orientation_error():
    robot = load_robot(FANUC)
    base = _zero_errors(robot, example_inputs(robot))
    result = analyze(derive_model(robot), with_overrides(robot, base, dq=[0, 0, 0, 0, 0.75]))
    assert result.delta["rotation_angle"] == pytest.approx(0.75, rel=1e-9)


def test_inverse_location_and_chain():
    robot = load_robot(FANUC)
    model = derive_model(robot)
    values = {
        s: float(v)
        for s, v in zip(model.symbols.q + model.symbols.dq, [0.3, -0.2, 0.5, 0.1, 0.9, 0.01, 0.02, 0.03, 0.04, 0.05])
    }
    values.update({s: 100.0 + k for k, s in enumerate(model.symbols.params + model.symbols.dparams)})
    for i in range(1, robot.n + 2):
        product = (model.T_parent[i - 1] * model.inverse(i)).subs(values)
        np.testing.assert_allclose(np.array(product.tolist(), dtype=float), np.eye(4), atol=1e-12)
    chain = forward_chain(model.T_parent)
    assert all((a - b).expand() == se.zeros(4, 4) for a, b in zip(chain, model.T_base))


def test_rotation_and_skew_helpers():
    t = 0.7
    R = np.array(matrix_from_axis_angle((0, 0, 1), se.Float(t)).tolist(), dtype=float)
    np.testing.assert_allclose(R, [[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]], atol=1e-15)
    w, r = np.array([1.0, -2.0, 0.5]), np.array([0.3, 4.0, -1.0])
    S = np.array(skew_matrix(list(w)).tolist(), dtype=float)
    np.testing.assert_allclose(S @ r, np.cross(w, r))
    np.testing.assert_allclose(S @ S @ r, np.cross(w, np.cross(w, r)))


def _trajectory(t, a, b, c):
    """q(t) = a + b sin(c t) in interface units, with its exact derivatives."""
    return a + b * np.sin(c * t), b * c * np.cos(c * t), -b * c * c * np.sin(c * t)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_velocities_and_accelerations_are_derivatives_of_the_geometric_model(seed):
    rng = np.random.default_rng(seed)
    robot = load_robot(FANUC) if seed == 0 else robot_from_dict(random_robot_data(rng))
    model = derive_model(robot)
    ev = Evaluator(model)
    base = example_inputs(robot)
    a, b, c = rng.uniform(-60, 60, robot.n), rng.uniform(10, 60, robot.n), rng.uniform(0.5, 2, robot.n)
    h = 1e-4

    def state(t):
        q, qd, qdd = _trajectory(t, a, b, c)
        inputs = with_overrides(robot, base, q=q.tolist(), qd=qd.tolist(), qdd=qdd.tolist())
        return outputs_from_raw(ev.raw(ev.argument_vector(inputs, with_errors=True)))

    for t in rng.uniform(0, 3, 4):
        s_m, s_0, s_p = state(t - h), state(t), state(t + h)
        v_fd = (s_p["position"] - s_m["position"]) / (2 * h)
        a_fd = (s_p["position"] - 2 * s_0["position"] + s_m["position"]) / h**2
        R_dot = (s_p["rotation"] - s_m["rotation"]) / (2 * h)
        W = R_dot @ s_0["rotation"].T
        w_fd = np.degrees([W[2, 1], W[0, 2], W[1, 0]])
        wd_fd = (s_p["omega"] - s_m["omega"]) / (2 * h)
        vd_fd = (s_p["v"] - s_m["v"]) / (2 * h)
        scale = lambda x: max(np.max(np.abs(x)), 1.0)  # noqa: E731
        assert np.max(np.abs(v_fd - s_0["v"])) <= 1e-6 * scale(s_0["v"])
        assert np.max(np.abs(w_fd - s_0["omega"])) <= 1e-6 * scale(s_0["omega"])
        assert np.max(np.abs(a_fd - s_0["v_dot"])) <= 1e-4 * scale(s_0["v_dot"])
        assert np.max(np.abs(vd_fd - s_0["v_dot"])) <= 1e-6 * scale(s_0["v_dot"])
        assert np.max(np.abs(wd_fd - s_0["omega_dot"])) <= 1e-6 * scale(s_0["omega_dot"])
