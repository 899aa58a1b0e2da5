"""No cliff in the number of joints (issue 23, item 1): the programs of every symbolic-to-numeric
route grow at most quadratically with the chain's length and are built without walking the model
as trees; their derivatives agree with SymEngine's ``diff`` and with finite differences.

Random revolute DH chains with the dh error model (the chains of ``benchmarks/growth.py``, with
inertial data for the torques). Not timed: the sizes are counted operations; a build that walked
the graphs as trees (SymEngine's ``diff`` + ``cse`` of the 50-joint tool pose) would not finish.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import symengine as se
from helpers.chains import chain_toml

import kinerr
from kinerr.analysis.calibration.model import ToolPoseDerivatives, tool_pose_program
from kinerr.analysis.sensitivity import (
    SensitivityEvaluator,
    compile_derivatives,
    derivative_program,
    first_order_model,
    range_of,
    uses_program,
)
from kinerr.analysis.torque_errors import TorqueSensitivityEvaluator, torque_first_order
from kinerr.numeric import error_symbols, evaluator_of
from kinerr.numeric.dynamics import DynamicsEvaluator
from kinerr.numeric.lambdify import lambdify
from kinerr.numeric.program import Program
from kinerr.symbolic import QUANTITIES

SIZES = (6, 12, 25, 50)


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chains")
    out = {}
    for n in SIZES:
        path = folder / f"r{n}.toml"
        path.write_text(chain_toml(n, inertial=True))
        out[n] = kinerr.load_robot(str(path))
    return out


def _exponent(sizes, counts) -> float:
    """Least-squares slope of log(count) against log(n)."""
    return float(np.polyfit(np.log(sizes), np.log(counts), 1)[0])


def _assert_at_most_quadratic(counts: dict, what: str) -> None:
    sizes = sorted(counts)
    exponent = _exponent(sizes, [counts[n] for n in sizes])
    assert exponent <= 2.0, f"{what}: operations grow as n^{exponent:.2f}: {counts}"
    for a, b in itertools.pairwise(sizes):  # and every step: no cliff between two sizes
        assert counts[b] <= 1.2 * (b / a) ** 2 * counts[a], f"{what}: {a} -> {b} joints: {counts}"


def test_program_operations_grow_at_most_quadratically(chains):
    kinematics, sensitivities, jacobian, torques = {}, {}, {}, {}
    for n, robot in chains.items():
        model = kinerr.derive_model(robot)
        evaluator_args = _evaluator_args(model)
        kinematics[n] = Program.from_expressions(evaluator_args, model.flat_outputs()).operations()
        flat = [f for name in QUANTITIES for f in model.frame0[name]]
        columns = range(3 * n, 3 * n + len(error_symbols(model)))
        sensitivities[n] = derivative_program(evaluator_args, flat, columns).operations()
        jacobian[n] = tool_pose_program(model, "errors").operations()
        dynamics = kinerr.derive_dynamics(robot)
        torques[n] = Program.from_expressions(_evaluator_args(dynamics), list(dynamics.tau_rigid)).operations()
    _assert_at_most_quadratic(kinematics, "kinematics")
    _assert_at_most_quadratic(sensitivities, "sensitivities")
    _assert_at_most_quadratic(jacobian, "calibration Jacobian")
    _assert_at_most_quadratic(torques, "torques")
    # measured: n = 6, 12, 25, 50: kinematics 633, 1329, 2837, 5737; sensitivities 4106, 11115,
    # 25451, 52662; calibration Jacobian 2257, 5251, 11765, 24309; torques 651, 1482, 3281, 6739
    for counts in (kinematics, torques):  # one recursion step per joint: linear in n
        assert _exponent(sorted(counts), [counts[n] for n in sorted(counts)]) < 1.3, counts
    for counts in (sensitivities, jacobian):  # reverse differentiation: linear in n times the 24 or 12 outputs
        assert _exponent(sorted(counts), [counts[n] for n in sorted(counts)]) < 1.5, counts


def _evaluator_args(model) -> list:
    s = model.symbols
    args = list(s.q + s.qd + s.qdd) + [e.symbol for e in error_symbols(model)] + list(s.params)
    return [*args, s.g] if model.gravity else args


def test_large_chains_take_the_program_route(chains):
    """The 50-joint tool pose: on SymEngine's route (``diff`` of the whole expressions, ``cse``) this
    took over 200 s at 25 joints; the program and its evaluation are built here."""
    model = kinerr.derive_model(chains[50])
    derivatives = ToolPoseDerivatives(model, "errors")
    assert derivatives.route == "program"
    assert uses_program([f for name in QUANTITIES for f in model.frame0[name]])
    q = np.linspace(-60.0, 60.0, 50)
    p, R, _dp, dR = derivatives.evaluate(np.stack([q, -q]))
    assert p.shape == (2, 3)
    assert dR.shape == (2, 3, 3, len(derivatives.errors))
    np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-12)  # a rotation
    # the built-in robots keep SymEngine's route (same numbers as before, bit for bit)
    puma = kinerr.derive_model(kinerr.load_robot("puma-560"))
    assert ToolPoseDerivatives(puma, "errors").route == "symengine"
    assert not uses_program([f for name in QUANTITIES for f in puma.frame0[name]])


def _rows(args, robot, count, seed=1, error_scale=0.01):
    """Random argument rows: joints in rad, errors small, parameters the robot's (internal units)."""
    rng = np.random.default_rng(seed)
    rows = rng.uniform(-1.5, 1.5, size=(count, len(args)))
    names = [str(a) for a in args]
    for name, value in robot.parameters:
        scale = math.pi / 180 if name in robot.angle_parameters else 1.0
        rows[:, names.index(name)] = value * scale
    errors = {str(a) for a in args if str(a).startswith("d")}
    for k, name in enumerate(names):
        if name in errors and name not in dict(robot.parameters):
            rows[:, k] *= error_scale
    return rows


def test_program_derivatives_agree_with_symengine_diff_and_finite_differences():
    robot = kinerr.load_robot("puma-560")
    model = kinerr.derive_model(robot)
    m = len(error_symbols(model))
    program = tool_pose_program(model, "errors")
    s = model.symbols
    args = list(s.q) + [e.symbol for e in error_symbols(model)] + list(s.params)
    frame = list(model.frame0["position"]) + list(model.frame0["rotation"])
    variables = args[len(s.q) : len(s.q) + m]
    reference = lambdify(args, frame + [se.diff(f, x) for f in frame for x in variables], backend="llvm")
    rows = _rows(args, robot, 9)
    got = program.numpy_function()(rows)
    want = np.asarray(reference(rows))
    scale = np.abs(want).max(axis=0) + 1.0
    assert np.max(np.abs(got - want) / scale) < 1e-9
    # finite differences of the program's own tool pose
    f = program.numpy_function()
    h = 1e-6
    for j in (0, 7, m - 1):
        up, down = rows.copy(), rows.copy()
        up[:, len(s.q) + j] += h
        down[:, len(s.q) + j] -= h
        fd = (f(up)[:, :12] - f(down)[:, :12]) / (2 * h)
        np.testing.assert_allclose(got[:, 12 + np.arange(12) * m + j], fd, rtol=1e-6, atol=1e-6)


def test_sensitivities_from_the_program_match_symengine_route():
    """The program route of :class:`SensitivityEvaluator` (taken by large models) gives the numbers
    of SymEngine's route on a built-in robot to 1e-12 relative."""
    model = kinerr.derive_model(kinerr.load_robot("franka-panda"))
    evaluator = evaluator_of(model)
    first_order = first_order_model(model)
    old = SensitivityEvaluator(first_order, evaluator)
    new = SensitivityEvaluator(first_order, evaluator)
    flat = [f for name in QUANTITIES for f in model.frame0[name]]
    new._function = derivative_program(evaluator.args, flat, range_of(evaluator.error_columns)).numpy_function()
    rows = _rows(evaluator.args, model.robot, 5)
    a, b = old.sensitivities(rows), new.sensitivities(rows)
    for name in a:
        scale = np.abs(a[name]).max() + 1e-300
        assert np.abs(a[name] - b[name]).max() / scale < 1e-12, name
    assert a["position"].shape == (5, 3, len(old.errors))


def test_torque_sensitivities_from_the_program_match_symengine_route():
    model = kinerr.derive_dynamics(kinerr.load_robot("puma-560"))
    evaluator = DynamicsEvaluator(model)
    first_order = torque_first_order(model)
    old = TorqueSensitivityEvaluator(first_order, evaluator)
    inner = evaluator.evaluator
    program = derivative_program(inner.args, list(model.tau_rigid), range_of(inner.error_columns))
    rows = _rows(inner.args, model.robot, 4)
    new_flat = program.numpy_function()(
        np.where(np.isin(np.arange(rows.shape[1]), range_of(inner.error_columns)), 0.0, rows)
    )
    old_flat = compile_derivatives(inner, list(first_order.jacobian))(
        np.where(np.isin(np.arange(rows.shape[1]), range_of(inner.error_columns)), 0.0, rows)
    )
    scale = np.abs(old_flat).max() + 1e-300
    assert np.abs(new_flat - old_flat).max() / scale < 1e-12
    assert old.sensitivities(rows).shape == (4, 6, len(old.errors))


def test_program_at_zero_and_pruning():
    x, e, y = se.symbols("x e y")
    program = Program.from_expressions([x, e, y], [se.sin(x + e) * (y + e) ** 2, se.cos(x + e) * y])
    derivatives, jacobian = program.derivatives([1])
    at_zero = derivatives.with_outputs([row[0] for row in jacobian]).at({1: 0})
    f = at_zero.numpy_function()
    got = f(np.array([[0.3, 99.0, 2.0]]))[0]  # the error column is fixed to 0 in the program
    want = [math.cos(0.3) * 4 + math.sin(0.3) * 4, -math.sin(0.3) * 2]
    np.testing.assert_allclose(got, want, rtol=1e-14)
    assert len(at_zero.statements) <= len(derivatives.statements)


def test_reverse_and_forward_derivatives_agree(chains):
    """:meth:`Program.gradients` (reverse) and :meth:`Program.derivatives` (forward) on a 12-joint
    chain: the same numbers to 1e-12, and reverse smaller for the 12 outputs of the tool pose."""
    model = kinerr.derive_model(chains[12])
    s = model.symbols
    errors = error_symbols(model)
    args = list(s.q) + [e.symbol for e in errors] + list(s.params)
    frame = list(model.frame0["position"]) + list(model.frame0["rotation"])
    columns = list(range(len(s.q), len(s.q) + len(errors)))
    rows = _rows(args, model.robot, 6)
    results = {}
    for mode in ("derivatives", "gradients"):
        program = Program.from_expressions(args, frame)
        derivatives, jacobian = getattr(program, mode)(columns)
        flat = derivatives.with_outputs(list(derivatives.outputs) + [d for row in jacobian for d in row]).pruned()
        results[mode] = (flat.operations(), flat.numpy_function()(rows))
    forward, reverse = results["derivatives"], results["gradients"]
    scale = np.abs(forward[1]).max(axis=0) + 1.0
    assert np.max(np.abs(forward[1] - reverse[1]) / scale) < 1e-12
    assert reverse[0] < 0.8 * forward[0]  # 5,251 against 7,265 operations
