"""The recursive form (``kinerr derive --form recursive``, ``--dynamics``):
run numerically, assignment by assignment, against the compiled closed form
(:class:`kinerr.numeric.Evaluator`) for every built-in robot, and the torques
against :class:`kinerr.numeric.DynamicsEvaluator` and Pinocchio; no product by
0 or 1, no zero or copied variable; operation counts linear in n; the command
line (formats, bad input, the printing budget of long chains)."""

from __future__ import annotations

import importlib.util
import json
import math

import numpy as np
import pytest
import symengine as se
from helpers import ROOT, puma_data
from helpers.cli import run
from helpers.dynamics_oracle import add_random_inertials, pinocchio_dynamics
from helpers.latex import compile_latex
from helpers.oracles import inputs_dict, random_robot_data

import kinerr.display.printing as printing
from kinerr.display import derivation, recursive_dynamics, recursive_form
from kinerr.display.derivation import frame_matrices
from kinerr.numeric import DynamicsEvaluator, Evaluator, example_inputs
from kinerr.numeric.lambdify import lambdify
from kinerr.robot import builtin_robot_names, load_robot, robot_from_dict, robot_from_toml_text
from kinerr.symbolic import QUANTITIES, derive_dynamics, derive_model

RTOL = 1e-9
DYNAMIC_ROBOTS = ("puma-560", "ur5", "franka-panda")


def _chain_toml(n: int) -> str:
    spec = importlib.util.spec_from_file_location("long_chains", ROOT / "benchmarks" / "long_chains.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.chain_toml(n)


def run_program(form, values: dict) -> dict:
    """The outputs of ``form`` at ``values`` (symbol name -> float): every
    assignment in order, each with plain floats (symengine substitution)."""
    env = {se.Symbol(name): se.RealDouble(v) for name, v in values.items()}
    for a in form.assignments:
        assert se.Symbol(a.name) not in env, f"{a.name} is assigned twice or shadows a symbol"
        value = a.expr.xreplace(env)
        assert not value.free_symbols, f"{a.name} uses {value.free_symbols} before they are defined"
        env[se.Symbol(a.name)] = se.RealDouble(float(value))
    return {q: np.array([float(e.xreplace(env)) for _, e in rows]) for q, rows in form.outputs.items()}


def random_arguments(evaluator, rng, with_errors: bool) -> np.ndarray:
    """Internal units (rad, mm, rad/s ...): q, qd, qdd, errors, parameters (, g)."""
    n = evaluator.model.robot.n
    row = np.concatenate(
        [
            rng.uniform(-math.pi, math.pi, n),
            rng.uniform(-2, 2, n),
            rng.uniform(-3, 3, n),
            rng.uniform(-2, 2, len(evaluator.errors)) * with_errors,  # large: every error term counts
            rng.uniform(50, 400, len(evaluator.model.symbols.params)),
        ]
    )
    if evaluator.model.gravity:
        row = np.append(row, 9806.65)
    return row


def close(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return bool(np.all(np.abs(a - b) <= RTOL * (1 + np.abs(b))))


# ------------------------------------------------------------------ kinematics


@pytest.mark.parametrize("name", builtin_robot_names())
def test_kinematic_recursion_equals_the_closed_form(name):
    model = derive_model(load_robot(name))
    form = recursive_form(model)
    evaluator = Evaluator(model)
    rng = np.random.default_rng(12)
    for with_errors in (False, True):
        row = random_arguments(evaluator, rng, with_errors)
        closed = evaluator.raw(row)
        got = run_program(form, {str(s): v for s, v in zip(evaluator.args, row)})
        flat = np.concatenate([got[q] for q in QUANTITIES])
        assert close(flat, closed), (name, with_errors, np.max(np.abs(flat - closed)))


def test_intermediate_frame_and_gravity():
    model = derive_model(load_robot("puma-560"), gravity=True)
    rng = np.random.default_rng(3)
    for frame in (2, 4, 7):
        form = recursive_form(model, frame, ("v_dot", "omega", "rotation"))
        closed = frame_matrices(model, frame)
        args = list(Evaluator(model).args)
        f = lambdify(args, [e for q in form.quantities for e in closed[q]], backend="lambda")
        row = random_arguments(Evaluator(model), rng, True)
        got = run_program(form, {str(s): v for s, v in zip(args, row)})
        assert close(np.concatenate([got[q] for q in form.quantities]), np.asarray(f(row)).ravel())


def test_only_what_the_quantities_need():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    omega = recursive_form(model, quantities=["omega"])
    full = recursive_form(model)
    assert not any(a.name.startswith(("v", "p0_", "wd", "r")) for a in omega.assignments)
    assert len(omega.assignments) < len(full.assignments)
    assert omega.operations.multiplications < full.operations.multiplications


# ------------------------------------------------------------------ dynamics


def tau_from_evaluator(evaluator: DynamicsEvaluator, row) -> np.ndarray:
    """Closed route: compiled ``tau_rigid`` plus the drive terms (revolute joints: rad/s)."""
    n = evaluator.n
    rigid, Ia, fv, fc = (x[0] for x in evaluator.evaluate(np.atleast_2d(row)))
    qd, qdd = row[n : 2 * n], row[2 * n : 3 * n]
    return rigid + Ia * qdd + fv * qd + fc * np.sign(qd)


@pytest.mark.parametrize("name", DYNAMIC_ROBOTS)
def test_torque_recursion_equals_the_closed_torques(name):
    model = derive_dynamics(load_robot(name))
    form = recursive_dynamics(model)
    evaluator = DynamicsEvaluator(model)
    rng = np.random.default_rng(5)
    for with_errors in (False, True):
        row = random_arguments(evaluator.evaluator, rng, with_errors)
        got = run_program(form, {str(s): v for s, v in zip(evaluator.evaluator.args, row)})["tau"]
        assert close(got, tau_from_evaluator(evaluator, row)), (name, with_errors)


@pytest.mark.parametrize("with_errors", [False, True])
def test_puma_torque_recursion_against_pinocchio(with_errors):
    robot = load_robot("puma-560")
    model = derive_dynamics(robot)
    inputs = example_inputs(robot)
    evaluator = DynamicsEvaluator(model)
    row = evaluator.rows(inputs, with_errors)
    got = run_program(recursive_dynamics(model), {str(s): v for s, v in zip(evaluator.evaluator.args, row)})["tau"]
    d = inputs_dict(inputs)
    if not with_errors:
        d = dict(d, dq=[0.0] * len(d["dq"]), errors=dict.fromkeys(d["errors"], 0.0))
    oracle = pinocchio_dynamics(robot, puma_data(), d)["tau"]
    assert np.max(np.abs(got - oracle)) <= 1e-9 * (1 + np.max(np.abs(oracle)))


@pytest.mark.parametrize("seed", range(6))
def test_random_robots_torque_recursion(seed):
    """Random chains (prismatic joints, fixed rotations, payloads, friction, centres
    of mass in the parameters) against their closed torques, compiled."""
    rng = np.random.default_rng(100 + seed)
    robot = robot_from_dict(add_random_inertials(rng, random_robot_data(rng)))
    model = derive_dynamics(robot)
    evaluator = Evaluator(model.kinematic)
    f = lambdify(list(evaluator.args), list(model.tau), backend="lambda")
    for with_errors in (False, True):
        row = random_arguments(evaluator, rng, with_errors)
        got = run_program(recursive_dynamics(model), {str(s): v for s, v in zip(evaluator.args, row)})["tau"]
        assert close(got, np.asarray(f(row)).ravel()), (seed, with_errors)
    form = recursive_dynamics(model)
    assert not any(_bad_products(a.expr) for a in form.assignments)


def test_gravity_value_put_in():
    model = derive_dynamics(load_robot("ur5"))
    form = recursive_dynamics(model, g=se.Integer(0))
    assert all("g" not in {str(s) for s in a.expr.free_symbols} for a in form.assignments)
    evaluator = DynamicsEvaluator(model)
    row = random_arguments(evaluator.evaluator, np.random.default_rng(1), True)
    row[-1] = 0.0
    got = run_program(form, {str(s): v for s, v in zip(evaluator.evaluator.args, row)})["tau"]
    assert close(got, tau_from_evaluator(evaluator, row))


# ------------------------------------------------------------------ the program's shape


def _bad_products(expr) -> list:
    bad, stack = [], [expr]
    while stack:
        x = stack.pop()
        if isinstance(x, se.Mul) and any(a.is_Number and a in (0, 1) for a in x.args):
            bad.append(x)
        stack.extend(x.args)
    return bad


@pytest.mark.parametrize("make", ["kinematic", "dynamic"])
def test_no_product_by_zero_or_one_no_zero_no_copy(make):
    robot = load_robot("franka-panda")
    form = recursive_form(derive_model(robot)) if make == "kinematic" else recursive_dynamics(derive_dynamics(robot))
    for a in form.assignments:
        assert a.expr.args, f"{a.name} = {a.expr} is a copy or a constant"
        assert a.expr != 0
        negated = isinstance(a.expr, se.Mul) and len(a.expr.args) == 2 and a.expr.args[0] == -1
        assert not (negated and not a.expr.args[1].args), f"{a.name} = {a.expr} is a negated copy"
        assert not _bad_products(a.expr), a
    names = [a.name for a in form.assignments]
    assert len(names) == len(set(names))


CLASHING = """
name = "clash"
title = "Parameters named like the recursive form's variables"
[parameters]
C1 = 100.0
r2y = 50.0
U2_1 = 20.0
w2z = 30.0
[[joints]]
type = "revolute"
axis = "z"
origin = [0, 0, "C1"]
[[joints]]
type = "revolute"
axis = "x"
origin = ["w2z", "r2y", "U2_1"]
[[joints]]
type = "prismatic"
axis = "y"
origin = ["U2_1", 0, "C1"]
[tool]
origin = [0, "U2_1", 10]
"""


def test_names_that_clash_with_the_robots_symbols():
    model = derive_model(robot_from_toml_text(CLASHING, source="clash"))
    form = recursive_form(model)
    reserved = {str(s) for s in model.symbols.params}
    assert not reserved & {a.name for a in form.assignments}
    evaluator = Evaluator(model)
    row = random_arguments(evaluator, np.random.default_rng(9), True)
    got = run_program(form, {str(s): v for s, v in zip(evaluator.args, row)})
    assert close(np.concatenate([got[q] for q in QUANTITIES]), evaluator.raw(row))


def test_operations_grow_linearly_with_n():
    forms = {}
    for n in (10, 20):
        model = derive_model(robot_from_toml_text(_chain_toml(n), source=f"chain-{n}"))
        forms[n] = recursive_form(model)
    ratio = forms[20].operations.multiplications / forms[10].operations.multiplications
    assert 1.8 < ratio < 2.2, ratio
    ratio = forms[20].operations.additions / forms[10].operations.additions
    assert 1.8 < ratio < 2.2, ratio
    assert 1.8 < len(forms[20].assignments) / len(forms[10].assignments) < 2.2
    # the closed form written out grows much faster
    assert forms[20].closed_operations.multiplications > 100 * forms[10].closed_operations.multiplications


def test_operation_counts_by_hand():
    from kinerr.display import written_out_operations

    x, y, z = se.symbols("x y z")
    ops = written_out_operations([x * y * z - 2 * x + se.sin(x) ** 3, -x])
    assert (ops.multiplications, ops.additions, ops.functions) == (2 + 1 + 2, 2, 1)
    shared = x + y
    assert written_out_operations([shared * shared * z]).additions == 1  # a power: (x + y)**2 * z
    assert written_out_operations([(shared + z) * (shared - z)]).additions == 4


# ------------------------------------------------------------------ command line


def test_cli_formats(capsys, tmp_path):
    status, out, err = run(capsys, "derive", "puma-560", "--dynamics", "--format", "json")
    assert status == 0
    assert err == ""
    data = json.loads(out)
    assert data["form"] == "recursive"
    assert list(data["recursive"]["outputs"]["tau"]) == [f"tau_{k}" for k in range(1, 7)]
    assert data["recursive"]["operations"]["recursive"]["multiplications"] > 0
    status, out, _ = run(capsys, "derive", "puma-560", "--dynamics", "--format", "latex")
    assert status == 0
    assert out.startswith("\\documentclass")
    assert out.rstrip().endswith("\\end{document}")
    assert out.count("\\begin{align*}") == out.count("\\end{align*}") > 6
    compile_latex(tmp_path, out)
    status, out, _ = run(capsys, "derive", "fanuc-lr-mate-100ib", "--form", "recursive", "--format", "markdown")
    assert status == 0
    assert out.count("\\begin{aligned}") == out.count("\\end{aligned}") > 1
    status, out, _ = run(capsys, "derive", "fanuc-lr-mate-100ib", "--form", "recursive", "--quantity", "omega")
    assert status == 0
    assert "operations: recursive form:" in out
    assert "closed form written out:" in out
    assert "omega_z = " in out
    assert "v_x" not in out


def test_cli_closed_is_still_the_default(capsys):
    status, out, _ = run(capsys, "derive", "fanuc-lr-mate-100ib", "--quantity", "omega")
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    assert status == 0
    assert out == derivation(model, 0, ("omega",)).to_text()


@pytest.mark.parametrize(
    "argv",
    [
        ["derive", "fanuc-lr-mate-100ib", "--dynamics"],  # no inertial data
        ["derive", "puma-560", "--g", "9.81"],
        ["derive", "puma-560", "--dynamics", "--g", "x"],
        ["derive", "puma-560", "--dynamics", "--quantity", "v"],
        ["derive", "puma-560", "--dynamics", "--frame", "2"],
        ["derive", "puma-560", "--form", "recursive", "--full"],
    ],
)
def test_cli_bad_input_is_one_line(capsys, argv):
    status, out, err = run(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1


def test_long_expressions_are_not_printed_whole(capsys, tmp_path, monkeypatch):
    """Beyond the printing budget (made small here, a 30-joint chain's in use):
    JSON frame0 is null and the recursion is given; --full prints the compact
    form; --save is refused before anything is written."""
    monkeypatch.setattr(printing, "MAX_PRINTED_TREE_SIZE", 1000)
    status, out, err = run(capsys, "derive", "fanuc-lr-mate-100ib", "--format", "json")
    assert status == 0
    data = json.loads(out)
    assert data["frame0"] is None
    assert data["frame0_recursive"]["assignments"]
    assert "kinerr: note: the full expressions in {0} are too large" in err
    status, out, err = run(capsys, "derive", "fanuc-lr-mate-100ib", "--full", "--quantity", "omega")
    assert status == 0
    assert "σ1" in out
    assert "too large to print" in err
    path = tmp_path / "ws.json"
    status, out, err = run(capsys, "derive", "fanuc-lr-mate-100ib", "--save", str(path))
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1
    assert not path.exists()
    for name in ("ws.json", "ws.mat"):  # analyze --save too, in both formats, before anything is printed
        path = tmp_path / name
        status, out, err = run(capsys, "analyze", "fanuc-lr-mate-100ib", "--save", str(path))
        assert (status, out) == (2, "")
        assert "are too large to write out whole" in err
        assert err.count("\n") == 1
        assert not path.exists()
