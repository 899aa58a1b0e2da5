"""``kinerr derive`` formats: text, a LaTeX document that compiles, Markdown, JSON; bad input."""

import json

import numpy as np
import pytest
import sympy
from helpers.cli import run
from helpers.latex import compile_latex

from kinerr.display import derivation
from kinerr.robot import load_robot
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"


def test_latex_document_compiles(capsys, tmp_path):
    status, out, _ = run(capsys, "derive", "--format", "latex")
    assert status == 0
    assert out.startswith("\\documentclass")
    assert "\\usepackage{amsmath}" in out
    assert out.count("\\begin{align*}") == out.count("\\end{align*}") == len(QUANTITIES)
    log = compile_latex(tmp_path, out)
    assert "Undefined control sequence" not in log


def test_latex_fragment_pastes_into_a_paper(capsys, tmp_path):
    status, out, _ = run(capsys, "derive", "--format", "latex", "--latex-fragment", "--quantity", "v,omega")
    assert status == 0
    assert "\\documentclass" not in out
    assert "\\begin{document}" not in out
    assert out.count("\\begin{align*}") == 2
    assert "\\sigma_{1} &= dq_{2} + dq_{3} + q_{2} + q_{3}" in out
    paper = (
        "\\documentclass{article}\n\\usepackage{amsmath}\n\\begin{document}\nOur robot:\n" + out + "\\end{document}\n"
    )
    compile_latex(tmp_path, paper, "paper")


def test_latex_of_an_intermediate_frame_compiles(capsys, tmp_path):
    status, out, _ = run(capsys, "derive", "--format", "latex", "--frame", "4")
    assert status == 0
    assert "{}^{4}\\dot{v}_{4}" in out
    assert "{}^{0}R_{4}" in out
    compile_latex(tmp_path, out)


def test_markdown_uses_display_blocks(capsys):
    status, out, _ = run(capsys, "derive", "--format", "markdown", "--quantity", "omega")
    assert status == 0
    assert out.startswith("# FANUC LR Mate 100iB")
    blocks = out.split("$$")
    assert len(blocks) % 2 == 1
    assert len(blocks) >= 9
    assert "## angular velocity of frame {6}, expressed in {0} [rad/s]" in out
    assert "\\sigma_{1} = dq_{2} + dq_{3} + dq_{4} + q_{2} + q_{3} + q_{4}" in out


def test_text_of_a_frame_and_quantities(capsys):
    status, out, _ = run(capsys, "derive", "--frame", "3", "--quantity", "omega,v")
    assert status == 0
    assert "frame {3} in itself" in out
    assert "angular velocity of frame {3}, expressed in {3}" in out
    assert "omega_x = " in out
    assert "v_z = " in out
    assert "position" not in out
    assert out.index("angular velocity") < out.index("linear velocity")  # the order asked for


def test_json_keeps_frame0_and_adds_compact(capsys):
    status, out, _ = run(capsys, "derive", "--format", "json")
    data = json.loads(out)
    assert status == 0
    assert {"robot", "frame0", "compact"} <= set(data)
    assert data["frame"] == 0
    assert set(data["compact"]) == set(QUANTITIES)
    model = derive_model(load_robot(FANUC))
    symbols = sorted(
        {sympy.Symbol(str(s)) for name in QUANTITIES for e in model.frame0[name] for s in e.free_symbols},
        key=lambda s: s.name,
    )
    rng = np.random.default_rng(7)
    point = dict(zip(symbols, (sympy.Float(x, 30) for x in rng.uniform(-2, 2, len(symbols)))))
    for name in QUANTITIES:
        compact = data["compact"][name]
        assert set(compact) == {"expr", "where"}
        values = {}
        for sigma, text in compact["where"].items():
            values[sympy.Symbol(sigma)] = sympy.sympify(text).xreplace(values).xreplace(point)
        got = np.array(compact["expr"], dtype=object).reshape(-1)
        full = np.array(data["frame0"][name], dtype=object).reshape(-1)
        for a, b in zip(got, full):
            x = sympy.sympify(a).xreplace(values).xreplace(point)
            y = sympy.sympify(b).xreplace(point)
            assert abs(float(x - y)) <= 1e-20 * max(1.0, abs(float(y)))


def test_json_of_a_frame_has_its_full_expressions(capsys):
    status, out, _ = run(capsys, "derive", "--format", "json", "--frame", "2", "--quantity", "v_dot")
    data = json.loads(out)
    assert status == 0
    assert data["frame"] == 2
    assert set(data["compact"]) == {"v_dot"}
    model = derive_model(load_robot(FANUC))
    assert data["expressions"]["v_dot"] == [str(e) for e in model.states[2].vd]


def test_derivation_displays_as_latex_in_jupyter():
    result = derivation(derive_model(load_robot(FANUC)), 0, ("omega",))
    latex = result._repr_latex_()
    assert latex.startswith("\\begin{align*}")
    assert latex.endswith("\\end{align*}")
    assert "\\intertext" not in latex
    assert "\\text{where:}" in latex


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--quantity", "speed"], "--quantity: unknown quantity 'speed'"),
        (["--quantity", ","], "--quantity: give at least one of"),
        (["--frame", "7"], "--frame: 7 is out of range (0 for the tool in {0}, or 1..6)"),
        (["--frame", "-1"], "--frame: -1 is out of range"),
        (["--frame", "two"], "--frame: 'two' is not a frame index"),
        (["--format", "pdf"], "argument --format: invalid choice: 'pdf'"),
        (["--latex-fragment"], "--latex-fragment needs --format latex"),
        (["--full", "--format", "json"], "--full needs --format text"),
    ],
)
def test_bad_input(capsys, argv, message):
    status, out, err = run(capsys, "derive", *argv)
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_unwritable_save_path_leaves_nothing(capsys, tmp_path):
    target = tmp_path / "missing" / "ws.json"
    status, _, err = run(capsys, "derive", "--quantity", "omega", "--save", str(target))
    assert status == 2
    assert "kinerr: error: cannot write" in err
    assert not target.parent.exists()
    assert list(tmp_path.iterdir()) == []


def test_model_displays_as_latex_in_jupyter():
    latex = derive_model(load_robot(FANUC))._repr_latex_()
    assert latex.startswith("\\begin{align*}")
    assert latex.count("\\text{where:}") == len(QUANTITIES)
    assert "\\sigma_{1} &= dq_{2} + dq_{3} + dq_{4} + q_{2} + q_{3} + q_{4}" in latex
