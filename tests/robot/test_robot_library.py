"""Every built-in robot, in every error model, against Pinocchio: built from the
kinerr chain joint by joint, and read from the exported URDF by Pinocchio's own
URDF reader. Position, rotation, v, w, vd, wd at seeded random configurations,
with and without errors, to 1e-9 relative."""

import math
from importlib import resources

import numpy as np
import pytest
from helpers.chain_oracle import (
    joint_numbers,
    numeric_placements,
    pinocchio_from_chain,
    pinocchio_from_urdf,
    random_configuration,
    random_errors,
    tool_state,
)
from helpers.oracles import relative_difference

from kinerr.cli import main
from kinerr.numeric import Evaluator, analyze, example_inputs, with_overrides
from kinerr.output import urdf_from_robot
from kinerr.robot import builtin_robot_names, load_robot
from kinerr.symbolic import QUANTITIES, derive_model

RTOL = 1e-9
ROBOTS = builtin_robot_names()
CASES = [
    (name, model)
    for name in ROBOTS
    for model in ("parameters", "dh", "full")
    if not (model == "dh" and name == "fanuc-lr-mate-100ib")
]


def _compare(result: dict, oracle: dict) -> None:
    for name in QUANTITIES:
        diff = relative_difference(result[name], oracle[name])
        assert diff <= RTOL, f"{name}: relative difference {diff:.3e}"


def _inputs(robot, rng, with_errors: bool):
    config = random_configuration(rng, robot)
    if not with_errors:
        config["dq"] = [0.0] * robot.n
    errors = random_errors(rng, robot) if with_errors else dict.fromkeys(robot.error_names, 0.0)
    return with_overrides(robot, example_inputs(robot), values=errors, **config)


def test_library_lists_at_least_seven_robots_with_sources(capsys):
    assert main(["robots"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) >= 7
    for name in ROBOTS:
        text = resources.files("kinerr.robot.builtin").joinpath(name + ".toml").read_text("utf-8")
        assert "Source" in text or "docs/concepts.md#" in text, f"{name}: no source of its numbers"
        robot = load_robot(name)
        assert robot.example.qd != (0.0,) * robot.n, f"{name}: no [example]"
    types = {name: "".join("R" if r else "P" for r in load_robot(name).joint_is_revolute()) for name in ROBOTS}
    assert types["adept-cobra-s600"] == "RRPR"
    assert types["stanford-arm"] == "RRPRRR"
    assert load_robot("franka-panda").n == 7


@pytest.mark.parametrize(("name", "model"), CASES)
def test_builtin_against_pinocchio_from_the_chain(name, model):
    robot = load_robot(name, model)
    kinematic = derive_model(robot)
    evaluator = Evaluator(kinematic)
    rng = np.random.default_rng(sum(map(ord, name + model)))
    for k in range(3):
        inputs = _inputs(robot, rng, with_errors=k > 0)
        result = analyze(kinematic, inputs, evaluator)
        placements = numeric_placements(robot, dict(inputs.parameters), dict(inputs.errors))
        pin_model, frame = pinocchio_from_chain(robot, placements)
        q, qd, qdd = joint_numbers(robot, inputs.q, inputs.qd, inputs.qdd, inputs.dq)
        _compare(result.real, tool_state(pin_model, frame, q, qd, qdd))
        nominal = numeric_placements(robot, dict(inputs.parameters), {})
        pin_model, frame = pinocchio_from_chain(robot, nominal)
        q, qd, qdd = joint_numbers(robot, inputs.q, inputs.qd, inputs.qdd, [0.0] * robot.n)
        _compare(result.nominal, tool_state(pin_model, frame, q, qd, qdd))


def _urdf_joint_numbers(robot, inputs):
    """URDF joint values: rad, or m for prismatic joints; no dq (it is in the origins)."""
    scale = np.array([math.pi / 180 if r else 1e-3 for r in robot.joint_is_revolute()])
    return [np.asarray(v, float) * scale for v in (inputs.q, inputs.qd, inputs.qdd)]


@pytest.mark.parametrize(("name", "model"), CASES)
def test_builtin_against_pinocchio_from_the_exported_urdf(name, model):
    robot = load_robot(name, model)
    kinematic = derive_model(robot)
    evaluator = Evaluator(kinematic)
    rng = np.random.default_rng(1000 + sum(map(ord, name + model)))
    for k in range(2):
        inputs = _inputs(robot, rng, with_errors=k > 0)
        result = analyze(kinematic, inputs, evaluator)
        q, qd, qdd = _urdf_joint_numbers(robot, inputs)
        for real, expected in ((True, result.real), (False, result.nominal)):
            pin_model, frame = pinocchio_from_urdf(urdf_from_robot(robot, inputs, real=real))
            assert pin_model.nq == robot.n
            _compare(expected, tool_state(pin_model, frame, q, qd, qdd, length_scale=1000.0))


def test_every_builtin_analyzes_from_the_command_line(capsys):
    for name in ROBOTS:
        assert main(["analyze", name, "--format", "json"]) == 0
        assert '"delta"' in capsys.readouterr().out
