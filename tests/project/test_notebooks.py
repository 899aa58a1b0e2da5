"""The notebooks of ``examples/`` run, and show real results.

Each notebook is executed with nbclient on the ``python3`` kernel of the test
extra (ipykernel), in a fresh temporary working directory; any cell that
raises fails the test. Then a few outputs are checked against kinerr called
here, in the test process: the seed study's delta table holds the numbers of
:func:`kinerr.analyze`, the dynamics notebook's table those of
:func:`kinerr.analyze_dynamics`, the calibration finds the simulated truth.
The notebooks are stored without outputs, and write nothing outside a
temporary folder (the working directory stays empty).
"""

from __future__ import annotations

import re
import time
import warnings
from pathlib import Path

import nbformat
import pytest
from helpers import ROOT
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

import kinerr
from kinerr._html import fixed

EXAMPLES = ROOT / "examples"
NOTEBOOKS = sorted(EXAMPLES.glob("*.ipynb"))
#: Seconds one cell may take (each notebook runs in well under a minute).
CELL_TIMEOUT = 120


def execute(path: Path, cwd: Path):
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(
        notebook, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}
    )
    client.execute()
    return notebook


def outputs(notebook, tag: str) -> list:
    """The outputs of the one code cell tagged ``tag``."""
    (cell,) = [c for c in notebook.cells if tag in c.metadata.get("tags", [])]
    return cell.outputs


def data(notebook, tag: str, mime: str) -> str:
    found = [o.data[mime] for o in outputs(notebook, tag) if mime in o.get("data", {})]
    assert found, f"cell {tag!r} shows no {mime}"
    return found[0]


def stdout(notebook, tag: str) -> str:
    return "".join(o.text for o in outputs(notebook, tag) if o.output_type == "stream" and o.name == "stdout")


def check_seed_study(notebook):
    robot = kinerr.load_robot("fanuc-lr-mate-100ib")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", kinerr.KinerrNote)
        result = kinerr.analyze(kinerr.derive_model(robot), kinerr.example_inputs(robot))
    table = data(notebook, "analysis", "text/html")
    for name in ("position", "v", "omega", "v_dot", "omega_dot"):
        for value in result.delta[name]:
            assert f">{fixed(value)}<" in table, (name, value)
    latex = data(notebook, "sigma-form", "text/latex")
    assert latex.startswith(r"\begin{align*}")
    assert r"\sigma_{1} &=" in latex
    workspace = stdout(notebook, "workspace")
    assert "robot: fanuc-lr-mate-100ib" in workspace
    assert "'p_60_delta'" in workspace


def check_tolerance(notebook):
    assert "contributions S_j e_j, largest first" in data(notebook, "sensitivity", "text/html")
    table = data(notebook, "tolerance", "text/html")
    assert "20000 samples, seed 0" in table
    assert "worst case" in table
    assert data(notebook, "plot", "image/png")


def check_calibration(notebook):
    assert "identified" in data(notebook, "calibration", "text/html")
    match = re.search(
        r"largest \|identified - true\| over the identified errors: ([0-9.]+)", stdout(notebook, "comparison")
    )
    assert match
    assert float(match.group(1)) < 0.005  # 0.01 mm noise on 40 poses: the truth within a few micrometres


def check_dynamics(notebook):
    robot = kinerr.load_robot("puma-560")
    result = kinerr.analyze_dynamics(kinerr.derive_dynamics(robot), kinerr.example_inputs(robot))
    table = data(notebook, "torques", "text/html")
    for key in ("nominal", "real", "delta"):
        for value in getattr(result, key)["tau"]:
            assert f">{fixed(value)}<" in table, (key, value)
    assert r"\tau_{6} &=" in data(notebook, "recursion", "text/latex")
    assert stdout(notebook, "trajectory").startswith("201 samples")
    assert data(notebook, "plot", "image/png")


CHECKS = {
    "01-seed-study": check_seed_study,
    "02-tolerance-and-sensitivity": check_tolerance,
    "03-calibration": check_calibration,
    "04-dynamics": check_dynamics,
}


def test_every_notebook_is_checked():
    assert sorted(p.stem for p in NOTEBOOKS) == sorted(CHECKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_stored_without_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    assert notebook.metadata.kernelspec.name == "python3"
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == []
            assert cell.execution_count is None
    assert notebook.cells[0].cell_type == "markdown"
    assert "delta = nominal − real" in notebook.cells[0].source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_and_shows_results(path, tmp_path):
    before = sorted(EXAMPLES.iterdir())
    start = time.perf_counter()
    notebook = execute(path, tmp_path)
    print(f"{path.name}: {time.perf_counter() - start:.1f} s")
    assert list(tmp_path.iterdir()) == []  # nothing written where it ran
    assert sorted(EXAMPLES.iterdir()) == before
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert errors == []
    CHECKS[path.stem](notebook)


def test_a_cell_that_raises_fails_the_run(tmp_path):
    path = tmp_path / "broken.ipynb"
    notebook = nbformat.v4.new_notebook(
        cells=[nbformat.v4.new_code_cell("x = 1"), nbformat.v4.new_code_cell("raise ValueError('broken example')")]
    )
    nbformat.write(notebook, path)
    with pytest.raises(CellExecutionError, match="broken example"):
        execute(path, tmp_path)
