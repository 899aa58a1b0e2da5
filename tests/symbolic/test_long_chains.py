"""Long serial chains (issue 11): derive and analyze stay polynomial in the number of joints.

The chains are those of benchmarks/long_chains.py: revolute joints about z, y,
x in turn, each at ``[l_i, 10, -5]`` from the previous one. On this chain
SymEngine's ``cse`` (inside ``Lambdify``) stalled from 151 joints on, and the
σ-form's substitution and bound took minutes from 25 joints on; the tests
assert the behaviour (what is attempted, what is printed, the numbers), not
the time.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import re

import numpy as np
import pytest
import symengine as se
import sympy
from helpers import ROOT
from helpers.oracles import inputs_dict, numeric_recursion, relative_difference

from kinerr.cli import main
from kinerr.display import compact as compact_module
from kinerr.display import trigpoly
from kinerr.numeric import Evaluator, example_inputs
from kinerr.numeric.evaluate import MAX_LLVM_DAG_SIZE, numpy_function
from kinerr.robot import robot_from_toml_text
from kinerr.symbolic import QUANTITIES, derive_model
from kinerr.symbolic.cse import common_subexpressions, dag_size, substitute_together, tree_size


def _benchmark_module():
    spec = importlib.util.spec_from_file_location("long_chains", ROOT / "benchmarks" / "long_chains.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


chain_toml = _benchmark_module().chain_toml


def chain(n: int):
    return robot_from_toml_text(chain_toml(n), source=f"chain-{n}")


@pytest.fixture(scope="module")
def chain10():
    return derive_model(chain(10))


def _flat(matrix) -> list:
    return [e for row in matrix.tolist() for e in row]


def _values_at(robot, inputs) -> dict:
    """Symbol name -> value (internal units: rad, mm) of the example inputs, errors included."""
    deg = math.pi / 180
    values = {}
    for i in range(robot.n):
        values[f"q{i + 1}"] = inputs.q[i] * deg
        values[f"dq{i + 1}"] = inputs.dq[i] * deg
        values[f"q_dot_{i + 1}"] = inputs.qd[i] * deg
        values[f"q_ddot_{i + 1}"] = inputs.qdd[i] * deg
    values.update(dict(inputs.parameters))
    values.update(dict(inputs.errors))
    return values


def _oracle_vector(oracle: dict, name: str) -> np.ndarray:
    """The oracle's quantity in the model's internal units (rad/s for angular ones)."""
    value = np.asarray(oracle[name], float).reshape(-1)
    return np.radians(value) if name in ("omega", "omega_dot") else value


def _evaluate_form(expr_rows: list, where: list, values: dict) -> np.ndarray:
    """The σ definitions evaluated one after the other (SymEngine, floats), then the entries."""
    known = dict(values)

    def value(e):
        e = se.sympify(e)
        return float(e.subs({s: known[str(s)] for s in e.free_symbols}))

    for name, definition in where:
        known[name] = value(definition)
    return np.array([value(e) for e in expr_rows])


# ---------------------------------------------------------------- the σ-form budget


def test_sigma_budget_in_all_entries_is_checked_before_expanding(chain10, monkeypatch):
    """The 10-joint chain's omega: each entry within the bound per entry, all
    three together beyond MAX_TOTAL_EXPANDED_TERMS: the σ-form is not attempted
    (nothing is expanded, no Fourier form), the CSE form is exact."""

    def not_called(*_args, **_kwargs):
        raise AssertionError("the σ-form was attempted beyond its budget")

    matrix = chain10.frame0["omega"]
    monkeypatch.setattr(se, "expand", not_called)
    monkeypatch.setattr(trigpoly, "trig_variables", not_called)
    monkeypatch.setattr(trigpoly, "fourier_form", not_called)
    form = compact_module.compact_form(matrix)
    assert form.note == f"more than {compact_module.MAX_TOTAL_EXPANDED_TERMS:,} expanded terms in all"
    assert form.sigmas > 0
    robot = chain10.robot
    values = _values_at(robot, example_inputs(robot))
    expected = _oracle_vector(numeric_recursion(robot, inputs_dict(example_inputs(robot))), "omega")
    got = _evaluate_form(list(form.expr), list(form.where), values)
    assert relative_difference(got, expected) < 1e-12


def test_sigma_budget_is_a_bound_on_the_graph(chain10):
    """omega: every entry's bound within MAX_EXPANDED_TERMS, their sum beyond
    MAX_TOTAL_EXPANDED_TERMS; the position is within both and gets its σ-form."""
    entries = [se.sympify(e) for e in _flat(chain10.frame0["omega"])]
    free = {sympy.Symbol(str(s)) for e in entries for s in e.free_symbols}
    pairs = compact_module._real_value_pairs(free)
    substitution = {x: sympy.Symbol(f"_kinerr_real_{x.name}") - dx for x, dx in pairs}
    substituted = compact_module._substituted(entries, substitution)
    memo = {}
    bounds = [compact_module.expanded_size_bound(e, memo) for e in substituted]
    assert max(bounds) <= compact_module.MAX_EXPANDED_TERMS
    assert sum(bounds) > compact_module.MAX_TOTAL_EXPANDED_TERMS
    assert compact_module.sigma_budget_note(substituted) is not None
    position = compact_module.compact_form(chain10.frame0["position"])
    assert position.note is None
    assert "c(dq1 + q1)" in position.to_text("p")  # the σ-form reads q1 + dq1 as one value (cse would name it)


def test_sigma_budget_on_the_fourier_terms_stops_the_fourier_form(chain10, monkeypatch):
    """The 10-joint chain's rotation is within the bounds on the expanded terms;
    its Fourier form has 74,880 terms. With a budget of 5,000 the Fourier forms
    stop there (what is left of the budget is passed on, entry by entry), nothing
    after them is made, and the CSE form is exact. (A 15-joint chain's rotation
    has 844,000, beyond the real budget.)"""
    monkeypatch.setattr(compact_module, "MAX_SIGMA_SPECTRUM", 5000)
    seen = []
    fourier_form = trigpoly.fourier_form

    def counted(expression, variables, max_terms=None):
        seen.append(max_terms)
        return fourier_form(expression, variables, max_terms=max_terms)

    def not_called(*_args, **_kwargs):
        raise AssertionError("the σ-form went on beyond the budget")

    monkeypatch.setattr(trigpoly, "fourier_form", counted)
    monkeypatch.setattr(trigpoly, "choose_angle_basis", not_called)
    monkeypatch.setattr(trigpoly, "product_form", not_called)
    form = compact_module.compact_form(chain10.frame0["rotation"])
    assert form.note == "more than 5,000 Fourier terms"
    assert seen[0] == 5000
    assert len(seen) < 9
    assert all(b < a for a, b in itertools.pairwise(seen))
    robot = chain10.robot
    inputs = example_inputs(robot)
    expected = np.asarray(numeric_recursion(robot, inputs_dict(inputs))["rotation"]).reshape(-1)
    got = _evaluate_form(list(form.expr), list(form.where), _values_at(robot, inputs))
    assert relative_difference(got, expected) < 1e-12


def test_fourier_form_stops_at_its_budget():
    x, y = sympy.symbols("x y")
    variables = trigpoly.TrigVariables(gens=(), angles=(x, y))
    e = sympy.expand(sympy.cos(x) ** 3 * sympy.cos(y) ** 3)  # 4 x 4 phases
    assert len(trigpoly.fourier_form(e, variables)) == 16
    assert trigpoly.fourier_form(e, variables, max_terms=16) == trigpoly.fourier_form(e, variables)
    with pytest.raises(trigpoly.SpectrumTooLarge):
        trigpoly.fourier_form(e, variables, max_terms=15)


def test_thirty_joints_skip_the_substitution_and_symengine_cse(monkeypatch):
    """Beyond MAX_SIGMA_TREE_SIZE the σ-form is given up before the real values
    are substituted; beyond MAX_CSE_TREE_SIZE SymEngine's cse is not run."""
    model = derive_model(chain(30))
    matrix = model.frame0["v_dot"]
    entries = _flat(matrix)
    assert tree_size(entries) > compact_module.MAX_CSE_TREE_SIZE > compact_module.MAX_SIGMA_TREE_SIZE

    def not_called(*_args, **_kwargs):
        raise AssertionError("called beyond the size budget")

    monkeypatch.setattr(compact_module, "_substituted", not_called)
    monkeypatch.setattr(se, "cse", not_called)
    form = compact_module.compact_form(matrix)
    assert form.note == f"more than {compact_module.MAX_SIGMA_TREE_SIZE:,} nodes written out as trees"
    names = [name for name, _ in form.where]
    assert names == [f"σ{k}" for k in range(1, len(names) + 1)]
    robot = model.robot
    inputs = example_inputs(robot)
    expected = _oracle_vector(numeric_recursion(robot, inputs_dict(inputs)), "v_dot")
    got = _evaluate_form(list(form.expr), list(form.where), _values_at(robot, inputs))
    assert relative_difference(got, expected) < 1e-10


# ---------------------------------------------------------------- kinerr derive on 30 joints

_SUPERSCRIPTS = {c: str(k) for k, c in enumerate("⁰¹²³⁴⁵⁶⁷⁸⁹")}


def _from_text(text: str) -> sympy.Expr:
    """One expression of ``kinerr derive``'s text output, read back."""
    text = text.replace("q̈", "q_ddot_").replace("q̇", "q_dot_").replace("σ", "sigma")
    text = re.sub("[⁰¹²³⁴⁵⁶⁷⁸⁹]+", lambda m: "**" + "".join(_SUPERSCRIPTS[c] for c in m.group()), text)
    text = re.sub(r"(?<![\w.])s\(", "sin(", text)
    text = re.sub(r"(?<![\w.])c\(", "cos(", text)
    text = re.sub(r"(?<=[\w)])\s+(?=[\w(])", "*", text)  # products are written by juxtaposition
    return sympy.sympify(text)


def _read_text_output(out: str) -> dict:
    """``{quantity heading: (components, where)}`` from the text output."""
    blocks = {}
    current = None
    for line in out.splitlines():
        if line and not line.startswith(" ") and line.endswith(":"):
            current = line
            blocks[current] = ([], [])
        elif current and line.startswith("    σ"):
            name, _, definition = line.strip().partition(" = ")
            blocks[current][1].append((name.replace("σ", "sigma"), _from_text(definition)))
        elif current and line.startswith("  ") and " = " in line:
            _, _, expression = line.strip().partition(" = ")
            blocks[current][0].append(_from_text(expression))
    return blocks


def test_derive_of_thirty_joints_completes_with_one_note(tmp_path, capsys):
    path = tmp_path / "chain-30.toml"
    path.write_text(chain_toml(30), encoding="utf-8")
    assert main(["derive", str(path)]) == 0
    out, err = capsys.readouterr()
    notes = [line for line in err.splitlines() if line.startswith("kinerr: note:")]
    assert len(notes) == 1, err
    assert notes[0].startswith("kinerr: note: position, rotation, v, omega, v_dot, omega_dot: too large for the σ-form")
    assert err == notes[0] + "\n"
    blocks = _read_text_output(out)
    assert len(blocks) == len(QUANTITIES)
    robot = chain(30)
    inputs = example_inputs(robot)
    oracle = numeric_recursion(robot, inputs_dict(inputs))
    values = _values_at(robot, inputs)
    for (components, where), name in zip(blocks.values(), QUANTITIES):
        got = _evaluate_form(components, where, values)
        assert relative_difference(got, _oracle_vector(oracle, name)) < 1e-10, name


def test_derive_of_a_builtin_robot_prints_no_note_when_all_fit(capsys):
    assert main(["derive", "fanuc-lr-mate-100ib", "--quantity", "v,omega"]) == 0
    _, err = capsys.readouterr()
    assert err == ""


# ---------------------------------------------------------------- kinerr analyze on 200 joints


def test_analyze_of_two_hundred_joints_equals_the_plain_recursion(tmp_path, capsys):
    path = tmp_path / "chain-200.toml"
    path.write_text(chain_toml(200), encoding="utf-8")
    assert main(["analyze", str(path), "--format", "json"]) == 0
    result = json.loads(capsys.readouterr().out)
    robot = chain(200)
    inputs = inputs_dict(example_inputs(robot))
    real = numeric_recursion(robot, inputs)
    nominal = numeric_recursion(robot, dict(inputs, dq=[0.0] * robot.n, errors=dict.fromkeys(inputs["errors"], 0.0)))
    for name in QUANTITIES:
        assert relative_difference(result["real"][name], real[name]) < 1e-10, name
        assert relative_difference(result["nominal"][name], nominal[name]) < 1e-10, name


def test_large_models_take_the_numpy_route_small_ones_llvm():
    """The choice counts distinct subexpressions, not the size written out as
    trees: a 30-joint chain (a tree of about 1e11 nodes) is compiled by LLVM."""
    small_model = derive_model(chain(30))
    small = Evaluator(small_model)
    large_model = derive_model(chain(60))
    large = Evaluator(large_model)
    assert dag_size(large_model.flat_outputs()) > MAX_LLVM_DAG_SIZE >= dag_size(small_model.flat_outputs())
    assert tree_size(small_model.flat_outputs()) > 10**10
    assert large.backend == "numpy"
    if getattr(se, "have_llvm", False):
        assert small.backend == "llvm"


def test_numpy_route_equals_llvm_on_a_sub_chain():
    model = derive_model(chain(12))
    fast, plain = Evaluator(model, backend="lambda"), Evaluator(model, backend="numpy")
    rows = np.random.default_rng(3).uniform(-1, 1, (5, len(fast.args)))
    np.testing.assert_allclose(plain.raw(rows), fast.raw(rows), rtol=1e-11, atol=1e-9)
    np.testing.assert_allclose(plain.raw(rows[1]), fast.raw(rows[1]), rtol=1e-11, atol=1e-9)


# ---------------------------------------------------------------- the linear walks


def _doubling(depth: int):
    """x_{k+1} = x_k (x_k + y): a graph of a few nodes per step, a tree of about 2^depth."""
    x, y = se.symbols("x y")
    e = x
    for _ in range(depth):
        e = e * (e + y)
    return e


def test_common_subexpressions_are_linear_in_the_graph_and_exact():
    deep = _doubling(80)
    assert tree_size([deep]) == 10**12  # capped: 2^80 written out
    assert dag_size([deep]) < 400
    replacements, (reduced,) = common_subexpressions([deep], prefix="t")
    assert 70 <= len(replacements) <= 250
    # exact: the straight-line program evaluated equals the nested product
    x, y = 0.999, 0.001
    known = {"x": x, "y": y}
    for symbol, definition in replacements:
        known[str(symbol)] = float(definition.subs({s: known[str(s)] for s in definition.free_symbols}))
    value = float(reduced.subs({s: known[str(s)] for s in reduced.free_symbols}))
    expected = x
    for _ in range(80):
        expected = expected * (expected + y)
    assert value == pytest.approx(expected, rel=1e-12)
    call = numpy_function(list(se.symbols("x y")), [deep])
    assert call(np.array([x, y]))[0] == pytest.approx(expected, rel=1e-12)


def test_substitution_together_keeps_what_the_entries_share():
    a, b, c, x, y = se.symbols("a b c x y")

    def doubling(depth):
        e = a
        for _ in range(depth):
            e = e * (e + b)
        return e

    small = doubling(8)
    entries = [small * x, small * y]
    assert substitute_together(entries, {b: c + 1}) == [e.subs({b: c + 1}) for e in entries]
    # substituted one by one, the two copies of the shared 2^40-tree would be
    # compared node by node (the walk below would not end); together they are one
    deep = doubling(40)
    together = substitute_together([deep * x, deep * y], {b: c + 1})
    assert dag_size(together) < dag_size([deep]) + 20


def test_a_symengine_without_llvm_is_said_once(monkeypatch, capsys):
    """Without LLVM the NumPy route is taken and said once: a KinerrNote in
    Python, one `kinerr: note:` line on the command line, the result unchanged."""
    import warnings

    from kinerr.cli import main
    from kinerr.errors import KinerrNote
    from kinerr.numeric import evaluate as evaluate_module

    assert main(["analyze", "--format", "json"]) == 0
    expected = json.loads(capsys.readouterr().out)
    monkeypatch.setattr(se, "have_llvm", False)
    monkeypatch.setattr(evaluate_module, "_NOTES_GIVEN", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = Evaluator(derive_model(chain(3)))
        Evaluator(derive_model(chain(4)))
    assert first.backend == "numpy"
    notes = [w for w in caught if issubclass(w.category, KinerrNote)]
    assert len(notes) == 1
    assert "no LLVM backend" in str(notes[0].message)
    monkeypatch.setattr(evaluate_module, "_NOTES_GIVEN", set())
    assert main(["analyze", "--format", "json"]) == 0
    out, err = capsys.readouterr()
    assert err.count("kinerr: note: this SymEngine has no LLVM backend") == 1
    assert err.count("\n") == 1
    result = json.loads(out)
    for name in QUANTITIES:
        assert relative_difference(result["real"][name], expected["real"][name]) < 1e-12, name
