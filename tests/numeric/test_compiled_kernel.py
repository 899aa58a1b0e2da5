"""The compiled column kernel (kinerr.numeric.compiled) against the LLVM
Evaluator, the plain numeric recursion and itself (layout, thread count, row
position), its disk cache, and the fallback when there is no compiler."""

from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest
import symengine as se
from helpers.oracles import inputs_dict, numeric_recursion, random_robot_data, relative_difference

from kinerr.errors import KinerrError
from kinerr.numeric import DynamicsEvaluator, Evaluator, analyze, batch_torques, ccache, compiled, example_inputs
from kinerr.numeric.compiled import BLOCK_ROWS, compile_columns, resolve_threads
from kinerr.numeric.evaluate import CompiledEvaluator
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import QUANTITIES, derive_dynamics, derive_model

RTOL = 1e-13
HAVE_CC = shutil.which("cc") is not None
# CI installs a C compiler: there, a missing one fails these tests instead of skipping them
needs_cc = pytest.mark.skipif(
    not HAVE_CC and not os.environ.get("CI"), reason="no C compiler (the fallback is tested below)"
)


@pytest.fixture(autouse=True)
def cache_dir(kernel_cache):
    """Every test here compiles into the session's private kernel folder (tests/conftest.py)."""
    return kernel_cache


_MODELS: dict = {}


def model_of(name: str, dynamics: bool = False):
    if (name, dynamics) not in _MODELS:
        robot = load_robot(name)
        _MODELS[name, dynamics] = derive_dynamics(robot) if dynamics else derive_model(robot)
    return _MODELS[name, dynamics]


def random_rows(evaluator: Evaluator, n_rows: int, seed: int) -> np.ndarray:
    """Nominal and real argument rows (internal units) at random configurations:
    the first half with every error 0, the second with random errors per row."""
    rng = np.random.default_rng(seed)
    robot = evaluator.model.robot
    n, m = robot.n, len(evaluator.errors)
    half = n_rows // 2
    q = rng.uniform(-170, 170, (n_rows, n))
    qd = rng.uniform(-200, 200, (n_rows, n))
    qdd = rng.uniform(-500, 500, (n_rows, n))
    errors = np.vstack([np.zeros((half, m)), rng.uniform(-0.5, 0.5, (n_rows - half, m))])
    params = [v for _, v in robot.parameters]
    return evaluator.arguments(q, qd, qdd, errors, params)


def groups(model) -> list[int]:
    """The sizes of the model's output vectors: position, rotation (9), v, omega,
    v_dot, omega_dot; for the torques tau, Ia, fv, fc (n each)."""
    n_outputs = len(model.flat_outputs())
    if n_outputs == 24:
        return [3, 9, 3, 3, 3, 3]
    return [model.robot.n] * (n_outputs // model.robot.n)


def worst_relative(got: np.ndarray, reference: np.ndarray, sizes: list[int]) -> float:
    """The largest relative difference of one output vector (position, v, tau,
    ...) of one row: max |got - ref| / max |ref| over its components. (Entry
    by entry, a component that cancels to near zero has no relative precision
    in either route: about 1e-16 of the terms that cancel.)"""
    worst, k = 0.0, 0
    for size in sizes:
        difference = np.max(np.abs(got[:, k : k + size] - reference[:, k : k + size]), axis=1)
        scale = np.max(np.abs(reference[:, k : k + size]), axis=1)
        if np.any(difference > 0):
            worst = max(worst, float(np.max(difference / np.maximum(scale, 1e-300))))
        k += size
    assert k == reference.shape[1]
    return worst


CASES = [
    ("fanuc-lr-mate-100ib", False),
    ("puma-560", False),
    ("franka-panda", False),
    ("puma-560", True),
    ("franka-panda", True),
]


@needs_cc
@pytest.mark.parametrize(("name", "dynamics"), CASES)
def test_same_numbers_as_the_llvm_evaluator(name, dynamics):
    model = model_of(name, dynamics)
    reference = Evaluator(model)
    fast = CompiledEvaluator(model)
    assert fast.backend == "columns"
    assert fast.args == reference.args
    rows = random_rows(reference, 1001, seed=len(name))
    expected = reference.raw(rows)
    got = fast.raw(rows)
    assert got.shape == expected.shape
    sizes = groups(model)  # (not in an assert: pytest would print the model, written out as trees)
    worst = worst_relative(got, expected, sizes)
    assert worst < RTOL, f"relative difference {worst:.3g}"
    assert not np.array_equal(got[:500], got[501:1001]), "the errors change nothing: the test would be blind"
    # one configuration, as analyze() passes it
    worst = worst_relative(fast.raw(rows[7])[None, :], expected[7:8], sizes)
    assert worst < RTOL, f"relative difference {worst:.3g}"


@needs_cc
def test_puma_dh_errors_reach_the_kernel():
    """The PUMA 560's dh errors, one at a time: the kernel's change of the
    output equals the LLVM evaluator's (so no error column is dropped or swapped)."""
    model = model_of("puma-560")
    reference, fast = Evaluator(model), CompiledEvaluator(model)
    base = random_rows(reference, 2, seed=3)[:1]
    rows = np.repeat(base, len(reference.errors), axis=0)
    columns = range(reference.error_columns.start, reference.error_columns.stop)
    for row, column in enumerate(columns):
        rows[row, column] += 1e-3
    change_fast = fast.raw(rows) - fast.raw(base)
    change_llvm = reference.raw(rows) - reference.raw(base)
    assert np.all(np.max(np.abs(change_llvm), axis=1) > 0)
    assert relative_difference(change_fast, change_llvm) < 1e-9


@needs_cc
@pytest.mark.parametrize("seed", range(3))
def test_random_chains_against_the_numeric_recursion(seed):
    rng = np.random.default_rng(500 + seed)
    robot = robot_from_dict(random_robot_data(rng), source=f"random-{seed}")
    model = derive_model(robot)
    fast = CompiledEvaluator(model)
    assert fast.backend == "columns"
    inputs = example_inputs(robot)
    result = analyze(model, inputs, evaluator=fast)
    oracle = numeric_recursion(robot, inputs_dict(inputs))
    for name in QUANTITIES:
        assert relative_difference(result.real[name], oracle[name]) < 1e-9, name
    rows = random_rows(fast, 300, seed)
    sizes = groups(model)
    worst = worst_relative(fast.raw(rows), Evaluator(model).raw(rows), sizes)
    assert worst < RTOL, f"relative difference {worst:.3g}"


@needs_cc
def test_rows_do_not_depend_on_layout_position_or_threads(monkeypatch):
    """Bit for bit: N = 1, N not a multiple of the block, rows laid out by
    rows, by columns or strided, shuffled, and 1, 2 or 3 threads."""
    model = model_of("fanuc-lr-mate-100ib")
    fast = CompiledEvaluator(model)
    kernel = fast.kernel
    rows = random_rows(fast, 5 * BLOCK_ROWS + 17, seed=11)
    reference = kernel(np.asfortranarray(rows), threads=1)
    for threads in (1, 2, 3):
        assert np.array_equal(kernel(rows, threads=threads), reference)
        assert np.array_equal(kernel(np.asfortranarray(rows), threads=threads), reference)
    assert np.array_equal(kernel(rows[::-1], threads=2), reference[::-1])
    wide = np.zeros((rows.shape[0] * 2, rows.shape[1] + 3))
    wide[::2, 1:-2] = rows
    assert np.array_equal(kernel(wide[::2, 1:-2]), reference)
    out_rows = np.full((rows.shape[0], kernel.n_outputs), np.nan)  # C order: strided writes
    assert kernel(rows, out=out_rows, threads=2) is out_rows
    assert np.array_equal(out_rows, reference)
    permutation = np.random.default_rng(0).permutation(rows.shape[0])
    assert np.array_equal(kernel(rows[permutation]), reference[permutation])
    for n in (1, 2, BLOCK_ROWS - 1, BLOCK_ROWS, BLOCK_ROWS + 1):
        assert np.array_equal(kernel(rows[:n]), reference[:n])
    assert np.array_equal(kernel(rows[5]), reference[5])
    assert kernel(rows[:0]).shape == (0, kernel.n_outputs)
    # many rows, so that every thread gets several blocks
    many = np.tile(rows, (40, 1))
    assert np.array_equal(kernel(many, threads=1), kernel(many, threads=os.cpu_count() or 2))
    # the same through the Evaluator's interface and KINERR_THREADS
    monkeypatch.setenv("KINERR_THREADS", "2")
    threads = CompiledEvaluator(model).threads
    assert threads == 2
    one_thread = CompiledEvaluator(model, threads=1).raw(many)
    assert np.array_equal(one_thread, kernel(many))


@needs_cc
def test_columns_in_any_order_and_stride_give_the_same_bits():
    """kernel.columns copies its inputs into its block buffer by runs of
    neighbouring columns (kernel.c.in, kinerr_gather): one column-major column,
    a run of a row-major array, a lone column of one (its neighbours given in
    another order), a negative stride, a column shared by every row. Each way
    gives the bits of the column-major call, on one thread and on several (each
    thread asking ahead for its own next block only), and these are the LLVM
    Evaluator's numbers."""
    model = model_of("fanuc-lr-mate-100ib")
    fast = CompiledEvaluator(model)
    kernel = fast.kernel
    n = 3 * BLOCK_ROWS + 29
    rows = random_rows(fast, n, seed=21)
    reference = kernel(np.asfortranarray(rows), threads=1)
    assert reference.flags.f_contiguous
    assert reference.ctypes.data % 64 == 0  # compiled.aligned_columns
    worst = worst_relative(reference, Evaluator(model).raw(rows), groups(model))
    assert worst < RTOL, f"relative difference {worst:.3g}"

    def run(inputs, threads):
        out = np.full((n, kernel.n_outputs), np.nan, order="F")
        kernel.columns(n, inputs, [out[:, j] for j in range(kernel.n_outputs)], threads=threads)
        return out

    k = rows.shape[1]
    backwards = rows[::-1].copy()[::-1]  # row stride negative
    flipped = rows[:, ::-1].copy()  # neighbours in the opposite order: no run
    order = np.random.default_rng(3).permutation(k)
    scrambled = rows[:, order].copy()  # each column a lone strided column
    where = np.argsort(order)
    shared = rows.copy()
    shared[:, 2] = rows[0, 2]
    layouts = {
        "row-major runs": [rows[:, j] for j in range(k)],
        "negative row stride": [backwards[:, j] for j in range(k)],
        "neighbours reversed": [flipped[:, k - 1 - j] for j in range(k)],
        "scrambled columns": [scrambled[:, where[j]] for j in range(k)],
        "every other column of a wider array": [np.repeat(rows, 2, axis=1)[:, 2 * j] for j in range(k)],
    }
    for threads in (1, 2, 3):
        for what, inputs in layouts.items():
            assert np.array_equal(run(inputs, threads), reference), (what, threads)
    one_value = [rows[:, j] for j in range(k)]
    one_value[2] = float(rows[0, 2])  # a number: stride 0
    assert np.array_equal(run(one_value, 2), kernel(np.asfortranarray(shared), threads=1))


@needs_cc
def test_a_nan_stays_in_its_row():
    model = model_of("fanuc-lr-mate-100ib")
    fast = CompiledEvaluator(model)
    rows = random_rows(fast, 2 * BLOCK_ROWS, seed=2)
    clean = fast.raw(rows)
    rows[5, 0] = np.nan  # q1 of row 5
    dirty = fast.raw(rows)
    assert np.isnan(dirty[5]).any()
    others = np.arange(rows.shape[0]) != 5
    assert np.array_equal(dirty[others], clean[others])


@needs_cc
def test_zero_errors_give_the_nominal_rows_exactly():
    """Real rows with every error 0 are the nominal rows: delta exactly 0."""
    model = model_of("franka-panda")
    fast = CompiledEvaluator(model)
    rows = random_rows(fast, 130, seed=4)
    real = rows.copy()
    real[:, fast.error_columns] = 0.0
    assert np.array_equal(fast.raw(rows[:65]) - fast.raw(real[:65]), np.zeros((65, fast.n_outputs)))


@needs_cc
def test_the_cache_is_reused_and_follows_the_model(cache_dir):
    x, y = se.symbols("x y")
    first = compile_columns([x, y], [se.sin(x) * y, x**2 - se.cos(y) / 3])
    assert first is not None
    assert first.path.parent == cache_dir
    count, mtime = compiled.compilations(), first.path.stat().st_mtime_ns
    again = compile_columns([x, y], [se.sin(x) * y, x**2 - se.cos(y) / 3])
    assert compiled.compilations() == count, "the second construction compiled again"
    assert again.path == first.path
    assert again.path.stat().st_mtime_ns == mtime
    values = again(np.array([[0.5, 2.0], [-1.0, 0.25]]))
    expected = [[np.sin(0.5) * 2, 0.25 - np.cos(2.0) / 3], [np.sin(-1.0) * 0.25, 1.0 - np.cos(0.25) / 3]]
    assert np.allclose(values, expected, rtol=1e-15, atol=0)
    changed = compile_columns([x, y], [se.sin(x) * y, x**2 - se.cos(y) / 4])
    assert compiled.compilations() == count + 1
    assert changed.path != first.path
    assert changed(np.array([[0.5, 2.0]]))[0, 1] == pytest.approx(0.25 - np.cos(2.0) / 4, rel=1e-15)
    # a damaged file in the cache (of a model this process has not loaded) is compiled again
    outputs = [se.cos(x) * y]
    target = ccache.plan([x, y], outputs, ccache.FLAGS, {})["target"]
    target.write_bytes(b"not a library")
    repaired = compile_columns([x, y], outputs)
    assert compiled.compilations() == count + 2
    assert repaired.path == target
    assert repaired(np.array([[0.5, 2.0]]))[0, 0] == pytest.approx(2 * np.cos(0.5), rel=1e-15)
    assert not [p for p in cache_dir.iterdir() if p.name.startswith(".kinerr-")], "temporary files left behind"


@needs_cc
def test_a_cache_folder_others_may_write_into_is_not_used(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("KINERR_CACHE_DIR", str(shared))
    x = se.Symbol("x")
    kernel = compile_columns([x], [se.cos(x) + 1])
    assert kernel is not None
    assert kernel.path.parent != shared
    assert list(shared.iterdir()) == []
    assert kernel(np.array([0.0])) == pytest.approx([2.0])


def _fresh_warning_state(monkeypatch):
    monkeypatch.setitem(compiled._state, "warned", False)


def test_no_compiler_falls_back_with_one_warning(monkeypatch):
    _fresh_warning_state(monkeypatch)
    monkeypatch.setattr(ccache.shutil, "which", lambda name, *a, **k: None)
    model = model_of("fanuc-lr-mate-100ib")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kernel = compile_columns(Evaluator(model).args, model.flat_outputs())
        assert kernel is None
        fallback = CompiledEvaluator(model)
        CompiledEvaluator(model)
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1, messages
    assert "no C compiler" in messages[0]
    assert fallback.kernel is None
    assert fallback.backend in ("llvm", "numpy")
    reference = Evaluator(model)
    rows = random_rows(reference, 20, seed=1)
    assert np.array_equal(fallback.raw(rows), reference.raw(rows))


def test_an_empty_path_falls_back(monkeypatch):
    _fresh_warning_state(monkeypatch)
    monkeypatch.setenv("PATH", "")
    x = se.Symbol("x")
    with pytest.warns(RuntimeWarning, match="cc is not on PATH"):
        assert compile_columns([x], [se.sin(x)]) is None


@needs_cc
def test_a_failed_compilation_or_a_large_model_falls_back(monkeypatch):
    x = se.Symbol("x")
    _fresh_warning_state(monkeypatch)
    with pytest.warns(RuntimeWarning, match="failed"):
        assert compile_columns([x], [se.sin(x) + 7], flags=(*compiled.FLAGS, "-fno-such-flag-at-all")) is None
    _fresh_warning_state(monkeypatch)
    monkeypatch.setattr(ccache, "MAX_DAG_SIZE", 3)
    with pytest.warns(RuntimeWarning, match="more than 3 distinct subexpressions"):
        assert compile_columns([x], [se.sin(x) * x + 1]) is None
    _fresh_warning_state(monkeypatch)
    monkeypatch.setattr(ccache, "MAX_DAG_SIZE", 100)
    with pytest.warns(RuntimeWarning, match="no C function for"):
        assert compile_columns([x], [se.gamma(x)]) is None


def test_c_source_prints_numbers_exactly():
    x = se.Symbol("x")
    source = compiled.c_source([x], [x * se.Rational(1, 3) + se.pi + x**-2 + se.sqrt(x)], vector_math=False)
    body = source.split("#pragma omp simd")[1]
    assert repr(1 / 3) in body
    assert repr(float(np.pi)) in body
    assert "(1.0/kinerr_sq(kinerr_a0))" in body
    assert "sqrt(kinerr_a0)" in body
    assert "declare simd" not in source
    assert "declare simd" in compiled.c_source([x], [se.sin(x)], vector_math=True)


def test_a_symbol_outside_the_arguments_is_an_error():
    x, y = se.symbols("x y")
    with pytest.raises(KinerrError, match="y is not among its arguments"):
        compiled.c_source([x], [x + y])


def test_thread_counts(monkeypatch):
    assert resolve_threads(3) == 3
    monkeypatch.setenv("KINERR_THREADS", "5")
    assert resolve_threads() == 5
    monkeypatch.setenv("KINERR_THREADS", "many")
    with pytest.raises(KinerrError, match="KINERR_THREADS must be a whole number"):
        resolve_threads()
    for bad in (0, -2, 1.5, True):
        with pytest.raises(KinerrError, match="thread count must be a whole number"):
            resolve_threads(bad)
    monkeypatch.delenv("KINERR_THREADS")
    assert resolve_threads() >= 1


@needs_cc
def test_bad_shapes_are_refused():
    x, y = se.symbols("x y")
    kernel = compile_columns([x, y], [x * y])
    with pytest.raises(KinerrError, match="rows of 2 arguments"):
        kernel(np.zeros((4, 3)))
    with pytest.raises(KinerrError, match="out must be"):
        kernel(np.zeros((4, 2)), out=np.zeros((4, 2)))
    with pytest.raises(KinerrError, match="out must be"):
        kernel(np.zeros((4, 2)), out=np.zeros((4, 1), dtype=np.float32))


@needs_cc
def test_the_torques_through_the_dynamics_evaluator():
    """The kernel in place of the DynamicsEvaluator's Evaluator: the same
    torques (N m), nominal, real and delta, for 500 configurations of the Panda."""
    model = model_of("franka-panda", dynamics=True)
    reference = DynamicsEvaluator(model)
    fast = DynamicsEvaluator(model)
    fast.evaluator = CompiledEvaluator(model)
    rng = np.random.default_rng(8)
    n = model.robot.n
    q, qd, qdd = rng.uniform(-150, 150, (500, n)), rng.uniform(-90, 90, (500, n)), rng.uniform(-300, 300, (500, n))
    errors = rng.uniform(-0.3, 0.3, len(reference.evaluator.errors))
    expected = batch_torques(reference, q, qd, qdd, errors)
    got = batch_torques(fast, q, qd, qdd, errors)
    for name in ("nominal", "real"):
        worst = relative_difference(getattr(got, name), getattr(expected, name))
        assert worst < RTOL, f"{name}: relative difference {worst:.3g}"
    assert relative_difference(got.delta, expected.delta) < 1e-9
