"""The symbolic model against the plain numeric recursion and Pinocchio."""

import numpy as np
import pytest
from helpers.oracles import inputs_dict, numeric_recursion, pinocchio_tool_state, random_robot_data, relative_difference

from kinerr.numeric import Evaluator, analyze, example_inputs, with_overrides
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_model

RTOL = 1e-9


def _compare(result: dict, oracle: dict, rtol: float = RTOL) -> float:
    worst = 0.0
    for name in QUANTITIES:
        diff = relative_difference(result[name], oracle[name])
        assert diff <= rtol, f"{name}: relative difference {diff:.3e}"
        worst = max(worst, diff)
    return worst


def test_fanuc_against_pinocchio_and_numeric_recursion():
    robot = load_robot("fanuc-lr-mate-100ib")
    inputs = example_inputs(robot)
    result = analyze(derive_model(robot), inputs)
    plain = inputs_dict(inputs)
    _compare(result.real, pinocchio_tool_state(robot, plain))
    _compare(result.real, numeric_recursion(robot, plain))
    nominal = dict(plain, dq=[0.0] * robot.n, errors=dict.fromkeys(plain["errors"], 0.0))
    _compare(result.nominal, pinocchio_tool_state(robot, nominal))


def test_fanuc_known_values():
    """Hand-checkable nominal values: zero pose and the example's position."""
    robot = load_robot("fanuc-lr-mate-100ib")
    model = derive_model(robot)
    zero = with_overrides(
        robot,
        example_inputs(robot),
        q=[0] * 5,
        qd=[0] * 5,
        qdd=[0] * 5,
        dq=[0] * 5,
        values={f"dl{j}": 0.0 for j in range(5)},
    )
    result = analyze(model, zero)
    # zero pose: J2 axis at (0, l1, l0), upper arm up by l2, forearm along y by l3, flange l4
    np.testing.assert_allclose(result.real["position"], [0, 150 + 220 + 225, 350 + 250], atol=1e-12)
    np.testing.assert_allclose(result.real["rotation"], np.eye(3), atol=1e-15)
    # only J1 turning at 90 deg/s: the flange moves on a circle of radius 595 mm about z
    spin = with_overrides(robot, zero, qd=[90, 0, 0, 0, 0])
    r = analyze(model, spin).real
    np.testing.assert_allclose(r["omega"], [0, 0, 90], atol=1e-12)
    np.testing.assert_allclose(r["v"], [-595 * np.pi / 2, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(r["v_dot"], [0, -595 * (np.pi / 2) ** 2, 0], rtol=1e-14)


@pytest.mark.parametrize("seed", range(60))
def test_random_chains_against_pinocchio(seed):
    rng = np.random.default_rng(seed)
    robot = robot_from_dict(random_robot_data(rng), source=f"random-{seed}")
    inputs = example_inputs(robot)
    model = derive_model(robot)
    result = analyze(model, inputs)
    plain = inputs_dict(inputs)
    _compare(result.real, pinocchio_tool_state(robot, plain))
    _compare(result.real, numeric_recursion(robot, plain))


@pytest.mark.parametrize("seed", range(10))
def test_gravity_option_adds_g_to_every_linear_acceleration(seed):
    """With vd_0 = [0, 0, g], the tool's vd in {0} is the kinematic one plus g along z."""
    rng = np.random.default_rng(100 + seed)
    robot = robot_from_dict(random_robot_data(rng), source="random")
    inputs = example_inputs(robot)
    plain = analyze(derive_model(robot), inputs)
    heavy = analyze(derive_model(robot, gravity=True), inputs)
    np.testing.assert_allclose(heavy.real["v_dot"], plain.real["v_dot"] + [0, 0, inputs.g], rtol=1e-12, atol=1e-9)
    _compare(heavy.real, numeric_recursion(robot, inputs_dict(inputs), gravity=inputs.g))
    for name in ("position", "v", "omega", "omega_dot"):
        np.testing.assert_allclose(heavy.real[name], plain.real[name], rtol=1e-13, atol=1e-12)


@pytest.mark.slow
def test_pinocchio_max_difference_report(capsys):
    """Prints the largest relative difference against Pinocchio (FANUC + 60 random chains)."""
    worst = 0.0
    robots = [load_robot("fanuc-lr-mate-100ib")]
    robots += [robot_from_dict(random_robot_data(np.random.default_rng(s)), "random") for s in range(60)]
    for robot in robots:
        inputs = example_inputs(robot)
        result = analyze(derive_model(robot), inputs)
        worst = max(worst, _compare(result.real, pinocchio_tool_state(robot, inputs_dict(inputs))))
    with capsys.disabled():
        print(f"\nlargest relative difference against Pinocchio: {worst:.3e}")
    assert worst <= RTOL


def test_evaluator_batches_rows_like_single_calls():
    robot = load_robot("fanuc-lr-mate-100ib")
    model = derive_model(robot)
    ev = Evaluator(model)
    inputs = example_inputs(robot)
    rows = np.stack([ev.argument_vector(inputs, True), ev.argument_vector(inputs, False)])
    np.testing.assert_array_equal(ev.raw(rows)[0], ev.raw(rows[0]))
