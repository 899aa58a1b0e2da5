"""The compact σ-form: exact, within the study's σ counts, deterministic."""

import os
import subprocess
import sys
from dataclasses import FrozenInstanceError
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy
from helpers.oracles import random_robot_data

from kinerr.display import compact as compact_module
from kinerr.display import compact_form, trigpoly
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"
#: σ definitions the seed study needed for the FANUC end effector in {0} (docs/concepts.md#the-compact-sigma-form).
STUDY_SIGMAS = {"v": 9, "omega": 7, "v_dot": 21, "omega_dot": 12}


@pytest.fixture(scope="module")
def fanuc_forms(fanuc):
    return {name: compact_form(fanuc.frame0[name]) for name in QUANTITIES}


def assert_equal_at_random_points(full, form, seed: int, points: int = 30, digits: int = 40):
    """``form.expand()`` equals ``full`` at random points, in 40-digit arithmetic."""
    full = sympy.Matrix(full.tolist()).applyfunc(sympy.sympify)
    back = form.expand()
    assert back.shape == full.shape
    assert not any(s.name.startswith("σ") for s in back.free_symbols)
    symbols = sorted(full.free_symbols | back.free_symbols, key=lambda s: s.name)
    f_full = sympy.lambdify(symbols, list(full), "mpmath")
    f_back = sympy.lambdify(symbols, list(back), "mpmath")
    rng = np.random.default_rng(seed)
    with mpmath.workdps(digits):
        for _ in range(points):
            x = [mpmath.mpf(float(v)) for v in rng.uniform(-3, 3, len(symbols))]
            a, b = f_full(*x), f_back(*x)
            scale = max(max(abs(v) for v in a), mpmath.mpf(1))
            assert max(abs(u - v) for u, v in zip(a, b)) / scale < mpmath.mpf(10) ** (-digits + 8)


def test_fanuc_sigma_counts_within_the_study(fanuc_forms):
    counts = {name: fanuc_forms[name].sigmas for name in STUDY_SIGMAS}
    for name, limit in STUDY_SIGMAS.items():
        assert counts[name] <= limit, counts


@pytest.mark.parametrize("name", QUANTITIES)
def test_fanuc_compact_forms_equal_the_full_expressions(fanuc, fanuc_forms, name):
    assert_equal_at_random_points(fanuc.frame0[name], fanuc_forms[name], seed=QUANTITIES.index(name))


def test_expansion_is_exact_in_the_canonical_form(fanuc, fanuc_forms):
    """Symbolic check: full minus expanded has an empty canonical trig form."""
    for name in ("position", "rotation", "omega", "v"):
        full = [sympy.sympify(e) for e in fanuc.frame0[name]]
        back = list(fanuc_forms[name].expand())
        differences = [sympy.expand(a - b) for a, b in zip(full, back)]
        variables = trigpoly.trig_variables(differences, budget=10**9)
        assert all(trigpoly.fourier_form(d, variables) == {} for d in differences), name


def test_parallel_joints_2_to_4_are_one_angle_sum(fanuc_forms):
    q = {f"{p}{i}": sympy.Symbol(f"{p}{i}") for p in ("q", "dq") for i in range(1, 6)}
    angle = q["dq2"] + q["dq3"] + q["dq4"] + q["q2"] + q["q3"] + q["q4"]
    for name in ("rotation", "omega", "v", "v_dot", "omega_dot"):
        form = fanuc_forms[name]
        names = {d: s for s, d in form.where}
        assert angle in names, name
        assert form.where[0] == ("σ1", angle) or angle in names
        text = form.to_text(name)
        assert "s(dq4 + q4)" not in text
        assert "c(dq4 + q4)" not in text
        assert "s(dq3 + q3)" not in text
    assert fanuc_forms["omega"].where == (("σ1", angle),)


def test_text_shows_the_study_abbreviations(fanuc_forms):
    text = fanuc_forms["v"].to_text("v")
    assert text.splitlines()[0].startswith("v_x = ")
    assert "where:" in text
    assert "  σ1 = dq2 + dq3 + q2 + q3" in text
    assert "q̇1" in text
    assert "s(dq1 + q1)" in text
    assert "c(σ1)" in text
    assert "sin" not in text
    assert "q_dot" not in text
    assert "**" not in text


def test_the_same_input_gives_the_same_text_in_another_process(fanuc_forms):
    code = (
        "from kinerr.symbolic.model import derive_model; from kinerr.robot import load_robot;"
        "from kinerr.display.compact import compact_form;"
        f"print(compact_form(derive_model(load_robot('{FANUC}')).frame0['v_dot']).to_text('v_dot'))"
    )
    outputs = set()
    for seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        outputs.add(
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
        )
    assert outputs == {fanuc_forms["v_dot"].to_text("v_dot") + "\n"}


def test_every_intermediate_frame_vector(fanuc):
    for i, state in enumerate(fanuc.states):
        for k, field in enumerate(("w", "v", "wd", "vd")):
            matrix = getattr(state, field)
            assert_equal_at_random_points(matrix, compact_form(matrix), seed=10 * i + k, points=8, digits=30)


def test_sympy_input_without_errors_and_small_shapes():
    x, y = sympy.symbols("x y")
    form = compact_form(
        sympy.Matrix([[sympy.sin(x) ** 2 + sympy.cos(x) ** 2, 0], [2 * sympy.sin(x) * sympy.cos(x), x * y + x]])
    )
    assert form.expr[0, 0] == 1
    assert form.expr[0, 1] == 0
    assert sympy.expand(form.expr[1, 0] - sympy.sin(2 * x).expand(trig=True)) == 0
    assert form.to_text("M").splitlines()[0] == "M_11 = 1"
    single = compact_form(sympy.Matrix([sympy.cos(x) * sympy.cos(y) - sympy.sin(x) * sympy.sin(y)]))
    assert single.to_text("a") == "a = c(σ1)\nwhere:\n  σ1 = x + y"


def test_compact_form_is_frozen(fanuc_forms):
    with pytest.raises(FrozenInstanceError):
        fanuc_forms["v"].where = ()


def test_latex_and_markdown_of_one_form(fanuc_forms):
    form = fanuc_forms["v"]
    latex = form.to_latex(r"{}^{0}v_{6}")
    assert latex.startswith("\\begin{align*}")
    assert latex.endswith("\\end{align*}")
    assert r"\intertext{where:}" in latex
    assert r"\sigma_{1} &= dq_{2} + dq_{3} + q_{2} + q_{3}" in latex
    assert r"\dot{q}_{1}" in latex
    assert r"\mathrm{s}\left(" in latex
    markdown = form.to_markdown("v")
    assert markdown.count("$$") % 2 == 0
    assert "where:" in markdown
    jupyter = form._repr_latex_()
    assert jupyter.startswith("\\begin{align*}")
    assert "intertext" not in jupyter


def test_strings_read_back(fanuc, fanuc_forms):
    data = fanuc_forms["omega_dot"].to_strings()
    assert list(data["where"]) == [f"σ{k}" for k in range(1, len(data["where"]) + 1)]
    sigmas = {}
    for name, text in data["where"].items():
        sigmas[sympy.Symbol(name)] = sympy.sympify(text).xreplace(sigmas)
    back = sympy.Matrix([sympy.sympify(e).xreplace(sigmas) for e in data["expr"]])
    assert back == fanuc_forms["omega_dot"].expand()


def test_large_entries_fall_back_to_common_subexpressions(monkeypatch):
    robot = robot_from_dict(random_robot_data(np.random.default_rng(5), n_joints=2), source="random-5")
    matrix = derive_model(robot).frame0["v"]
    monkeypatch.setattr(compact_module, "MAX_EXPANDED_TERMS", 1)
    form = compact_form(matrix)
    assert form.sigmas > 0
    assert_equal_at_random_points(matrix, form, seed=5, points=5, digits=30)


def test_random_chain_compact_form_is_exact():
    robot = robot_from_dict(random_robot_data(np.random.default_rng(11), n_joints=2), source="random-11")
    model = derive_model(robot)
    for name in ("position", "omega"):
        assert_equal_at_random_points(model.frame0[name], compact_form(model.frame0[name]), seed=11, points=5)


def test_trig_canonical_form_known_values():
    x, y = sympy.symbols("x y")
    variables = trigpoly.TrigVariables(gens=(), angles=(x, y))
    one = trigpoly.fourier_form(sympy.expand(sympy.sin(x) ** 2 + sympy.cos(x) ** 2), variables)
    assert one == {((), (0, 0)): (Fraction(1), Fraction(0))}
    form = trigpoly.fourier_form(sympy.cos(x) * sympy.cos(y) - sympy.sin(x) * sympy.sin(y), variables)
    assert form == {((), (1, 1)): (Fraction(1, 2), Fraction(0)), ((), (-1, -1)): (Fraction(1, 2), Fraction(0))}
    A = trigpoly.choose_angle_basis([form], 2)
    assert A in (((1, 1), (0, 1)), ((1, 0), (1, 1)))
    # cos(2x) = 2 cos(x)^2 - 1 (degree of sin at most 1)
    double = trigpoly.fourier_form(sympy.expand(sympy.cos(x) ** 2 - sympy.sin(x) ** 2), variables)
    assert trigpoly.product_form(double, 0, 2) == {(2, 0, 0, 0): Fraction(2), (0, 0, 0, 0): Fraction(-1)}


def test_dh_robot_with_error_angles_is_exact():
    """The Cobra's DH error angles (dalpha, dtheta) are opaque beyond the budget."""
    model = derive_model(load_robot("adept-cobra-s600"))
    for name in ("position", "omega"):
        form = compact_form(model.frame0[name])
        assert form.sigmas <= 10
        assert_equal_at_random_points(model.frame0[name], form, seed=21, points=6, digits=30)


def test_pythagorean_reduction_of_opaque_angles():
    a = sympy.Symbol("a")
    gens = (sympy.cos(a), sympy.sin(a))
    pairs = trigpoly.pythagorean_pairs(gens)
    assert pairs == [(1, 0)]
    # sin^3 cos = sin cos - sin cos^3
    reduced = trigpoly.pythagorean_reduce({(1, 3): Fraction(1)}, pairs)
    assert reduced == {(1, 1): Fraction(1), (3, 1): Fraction(-1)}
