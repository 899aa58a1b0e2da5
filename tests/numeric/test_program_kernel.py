"""The large models' programs on the column kernel (issue 23, item 6): kinerr.numeric.program_kernel.

The compiled program gives the NumPy route's numbers (the same operations in the same order, only
``sin``/``cos`` from another library), its C source is the same whenever the program is made again
(so the disk cache finds it), and the rule of when it is compiled (time spent on NumPy, added up in
the cache across processes, against the estimated compilation) does what it says.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import symengine as se
from helpers.chains import chain_toml

from kinerr.analysis.calibration.model import MeasurementModel, tool_pose_program
from kinerr.errors import KinerrError
from kinerr.numeric import ccache
from kinerr.numeric import program_kernel as pk
from kinerr.numeric.program import Program
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="the kernel needs a C compiler (CI has one)")


@pytest.fixture(scope="module")
def chain12(tmp_path_factory):
    path = tmp_path_factory.mktemp("chain") / "rand-12.toml"
    path.write_text(chain_toml(12))
    return derive_model(load_robot(str(path), error_model="dh"))


def _rows(program: Program, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.5, 1.5, (n, len(program.inputs)))


def _compare(function, reference, program, sizes=(1, 7, 1024, 1500)):
    for n in sizes:  # one row, a partial block, a whole block, more
        rows = _rows(program, n, seed=n)
        a, b = function(rows), reference(rows)
        assert a.shape == b.shape == (n, len(program.outputs))
        scale = np.abs(b).max(axis=1, keepdims=True)
        assert np.all(np.abs(a - b) <= 1e-13 * scale)
    one = _rows(program, 1)[0]
    assert np.allclose(function(one), reference(one), rtol=0, atol=1e-13 * np.abs(reference(one)).max())


def test_both_builds_give_the_numpy_numbers_of_a_chain_jacobian(chain12, kernel_cache, monkeypatch):
    program = tool_pose_program(chain12, "errors")
    assert program.operations() > 5000  # a program the NumPy route evaluates slowly
    numpy = pk.program_function(program, "never")
    assert numpy.route == "numpy"
    optimised = pk.program_function(program, "now")
    assert optimised.route == "optimised"
    _compare(optimised, numpy, program)
    monkeypatch.setattr(pk, "TIERS", pk.TIERS[1:])
    quick = pk.program_function(program, "now")
    assert quick.route == "quick"
    _compare(quick, numpy, program)


def test_every_operation_of_the_printer(kernel_cache, monkeypatch):
    x, y, z = se.symbols("x y z")
    expressions = [
        se.sin(x) * se.cos(y) + z**2,
        1 / (x**2 + 1) + y**-3 + se.sqrt(z**2 + 2),
        1 / se.sqrt(x**2 + 3) + se.atan2(y, x) + se.exp(x / 4),
        se.tan(x / 3) + se.asin(x / 2) + se.acos(y / 2) + se.atan(z),
        se.sinh(x) + se.cosh(y) + se.tanh(z) + se.log(x**2 + 1) + se.Abs(y) + (z**2 + 1) ** se.Rational(1, 3),
        se.Integer(7),
    ]
    program = Program.from_expressions([x, y, z], expressions)
    rows = np.random.default_rng(4).uniform(-1.2, 1.2, (300, 3))
    exact = np.array([[float(e.subs(dict(zip((x, y, z), map(float, row))))) for e in expressions] for row in rows[:40]])
    for tiers, route in ((pk.TIERS, "optimised"), (pk.TIERS[1:], "quick")):
        monkeypatch.setattr(pk, "TIERS", tiers)
        function = pk.program_function(program, "now")
        assert function.route == route
        assert np.allclose(function(rows)[:40], exact, rtol=1e-14, atol=1e-14)


def test_the_same_program_made_again_has_the_same_source_and_is_loaded(chain12, kernel_cache):
    first = tool_pose_program(chain12, "errors")
    again = tool_pose_program(chain12, "errors")
    assert pk.program_source(first) == pk.program_source(again)
    pk.program_function(first, "now")
    before = ccache.compilations()
    loaded = pk.program_function(again)  # "auto": in the cache, so loaded, not compiled
    assert loaded.route == "optimised"
    assert ccache.compilations() == before
    rows = _rows(first, 50)
    assert np.array_equal(loaded(rows), pk.program_function(first, "now")(rows))


def _small_program(seed: float) -> Program:
    x, y = se.symbols("x y")
    return Program.from_expressions([x, y], [se.sin(x) * y + seed, se.cos(y) * x**2])


def _target(program: Program, flags) -> Path:
    return ccache.plan_source(pk.program_source(program), flags, pk.vector_math_available())["target"]


def test_time_spent_on_numpy_is_kept_and_pays_for_the_builds(kernel_cache, monkeypatch):
    program = _small_program(0.125)
    ops = program.operations()
    quick, optimised = pk.compile_estimate(ops, "quick"), pk.compile_estimate(ops, "optimised")
    assert 0 < quick < optimised
    first = pk.program_function(program)  # nothing spent yet: NumPy, the time added up
    assert first.route == "numpy"
    spent_file = pk.spent_path(pk.program_source(program))
    monkeypatch.setattr(pk, "SAVE_EVERY_S", 0.0)
    first(np.ones((10, 2)))  # a small call: counts for both builds
    total, small = pk.read_spent(spent_file)
    assert 0 < small == total < quick
    first(np.ones((pk.QUICK_ROWS, 2)))  # a large call: counts only for the optimised build
    total2, small2 = pk.read_spent(spent_file)
    assert small2 == small
    assert total2 > total
    assert not _target(program, pk.QUICK_FLAGS).exists()
    assert pk.program_function(program).route == "numpy"  # still less than either estimate
    before = ccache.compilations()
    spent_file.write_text(f"{quick * 1.01!r} {quick * 1.01!r}\n")  # as if earlier processes had spent that
    assert pk.program_function(program).route == "quick"
    assert ccache.compilations() == before + 1
    assert _target(program, pk.QUICK_FLAGS).is_file()
    assert pk.program_function(program).route == "quick"  # now loaded from the cache
    assert ccache.compilations() == before + 1
    spent_file.write_text(f"{optimised * 1.01!r} {quick * 1.01!r}\n")
    assert pk.program_function(program).route == "optimised"
    assert ccache.compilations() == before + 2


def test_the_choice_is_made_once_per_function(kernel_cache, monkeypatch):
    monkeypatch.setattr(pk, "SAVE_EVERY_S", 0.0)
    monkeypatch.setattr(pk, "TIERS", tuple((t[0], t[1], 1e6, t[3], t[4]) for t in pk.TIERS))
    program = _small_program(0.375)
    numpy = pk.program_function(program)
    for _ in range(3):
        numpy(np.ones((5, 2)))
    assert numpy.route == "numpy"  # never switched in the middle of its use
    monkeypatch.setattr(pk, "TIERS", tuple((t[0], t[1], 0.0, t[3], t[4]) for t in pk.TIERS))
    assert pk.program_function(program).route == "optimised"  # an estimate of 0 s: paid at once


def test_large_programs_and_never_are_not_compiled(kernel_cache, monkeypatch):
    program = _small_program(0.5)
    assert pk.program_function(program, "never").route == "numpy"
    ops = program.operations()
    monkeypatch.setattr(pk, "TIERS", tuple((t[0], t[1], t[2], t[3], ops - 1) for t in pk.TIERS))
    assert pk.program_function(program, "now").route == "numpy"


def test_policy_from_the_environment(kernel_cache, monkeypatch):
    program = _small_program(0.625)
    monkeypatch.setenv(pk.POLICY_ENV, "now")
    assert pk.program_function(program).route == "optimised"
    monkeypatch.setenv(pk.POLICY_ENV, "sometimes")
    with pytest.raises(KinerrError, match="KINERR_PROGRAM_KERNEL must be one of auto, now, never"):
        pk.program_function(program)


def test_no_compiler_leaves_numpy_with_one_note(kernel_cache, monkeypatch):
    program = _small_program(0.75)
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.setitem(pk._state, "warned", False)
    with pytest.warns(Warning, match="not compiled .*no C compiler"):
        function = pk.program_function(program, "now")
    assert function.route == "numpy"
    assert np.allclose(function(np.array([[0.5, 2.0]])), [[math.sin(0.5) * 2 + 0.75, math.cos(2.0) * 0.25]])


def test_calibration_jacobian_of_a_large_chain_on_the_kernel(chain12, kernel_cache, monkeypatch):
    monkeypatch.setenv(pk.POLICY_ENV, "now")
    compiled = MeasurementModel(chain12)
    monkeypatch.setenv(pk.POLICY_ENV, "never")
    plain = MeasurementModel(chain12)
    assert compiled.route == plain.route == "program"
    assert (compiled._function.route, plain._function.route) == ("optimised", "numpy")
    q = np.random.default_rng(2).uniform(-90, 90, (40, 12))
    errors = np.random.default_rng(3).normal(0, 0.05, compiled.n_errors)
    for a, b in zip(compiled.evaluate(q, errors), plain.evaluate(q, errors)):
        assert np.allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))


def test_calibrate_cli_is_the_same_on_both_routes(tmp_path, kernel_cache):
    robot = tmp_path / "rand-12.toml"
    robot.write_text(chain_toml(12))
    run = [sys.executable, "-m", "kinerr"]
    simulate = [*run, "simulate-measurements", str(robot), "--poses", "40", "--seed", "3", "--noise", "0.01"]
    subprocess.run([*simulate, "-o", str(tmp_path / "m.csv"), "-q"], check=True)
    outputs = {}
    for policy in ("never", "now"):
        env = {**os.environ, pk.POLICY_ENV: policy}
        proc = subprocess.run(
            [*run, "calibrate", str(robot), str(tmp_path / "m.csv"), "--format", "json"],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        outputs[policy] = json.loads(proc.stdout)
    a, b = outputs["never"], outputs["now"]
    assert a["rms_mm"]["fit_after"] == pytest.approx(b["rms_mm"]["fit_after"], rel=1e-9)
    assert list(a["errors"]) == list(b["errors"])
    assert [e["status"] for e in a["errors"].values()] == [e["status"] for e in b["errors"].values()]
    for name, ea in a["errors"].items():
        assert ea["value"] == pytest.approx(b["errors"][name]["value"], rel=1e-7, abs=1e-9), name


def test_a_large_models_kinematics_on_the_program_kernel(tmp_path, kernel_cache, monkeypatch):
    """A model over the LLVM bound (a 60-joint chain): the Evaluator's default route is its program,
    compiled with ``now``; the numbers are those of the plain NumPy route."""
    from kinerr.numeric import Evaluator
    from kinerr.numeric.evaluate import MAX_LLVM_DAG_SIZE
    from kinerr.symbolic.cse import dag_size

    path = tmp_path / "rand-60.toml"
    path.write_text(chain_toml(60))
    model = derive_model(load_robot(str(path), error_model="dh"))
    assert dag_size(model.flat_outputs(), cap=MAX_LLVM_DAG_SIZE + 1) > MAX_LLVM_DAG_SIZE
    monkeypatch.setenv(pk.POLICY_ENV, "now")
    default = Evaluator(model)
    plain = Evaluator(model, backend="numpy")
    assert default.backend == plain.backend == "numpy"
    assert default._function.small.route == "optimised"
    monkeypatch.setenv(pk.POLICY_ENV, "never")  # no program made: the graph walk itself
    assert not isinstance(Evaluator(model)._function.small, pk.ProgramFunction)
    rows = np.random.default_rng(5).uniform(-1.0, 1.0, (64, len(default.args)))
    a, b = default._function(rows), plain._function(rows)
    scale = np.abs(b).max(axis=1, keepdims=True)
    assert np.all(np.abs(a - b) <= 1e-13 * scale)


def test_a_damaged_build_in_the_cache_is_removed_and_made_again(kernel_cache, monkeypatch):
    program = _small_program(0.875)
    target = _target(program, pk.FLAGS)  # never loaded in this process (a loaded library must not be overwritten)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(b"not a library")
    monkeypatch.setitem(pk._state, "warned", False)
    with pytest.warns(Warning, match="does not load"):
        damaged = pk.program_function(program)
    assert damaged.route == "numpy"
    assert not target.exists()
    again = pk.program_function(program, "now")
    assert again.route == "optimised"
    assert np.allclose(again(np.array([[0.5, 2.0]])), [[math.sin(0.5) * 2 + 0.875, math.cos(2.0) * 0.25]])
