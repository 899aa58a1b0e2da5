"""The batch kernel (nominal, real, delta and the rotation angle in one compiled
pass, kinerr.numeric.batch) and the Monte Carlo kernel (the six |delta| of a
sample, kinerr.analysis.tolerance) against the LLVM and NumPy routes, the plain
numeric recursion and themselves (thread count, row position, layout), and
their fallback when there is no compiler."""

from __future__ import annotations

import os
import shutil
import warnings

import numpy as np
import pytest
from helpers.batch_models import model_of, random_batch
from helpers.oracles import inputs_dict, numeric_recursion, random_robot_data

from kinerr.analysis import model_tolerances, monte_carlo
from kinerr.analysis import tolerance as tolerance_module
from kinerr.numeric import (
    BatchEvaluator,
    BatchResult,
    Evaluator,
    ccache,
    compiled,
    error_symbols,
    evaluate_batch,
    example_inputs,
)
from kinerr.numeric.compiled import BLOCK_ROWS
from kinerr.robot import load_robot, robot_from_dict
from kinerr.robot.library import builtin_robot_names
from kinerr.symbolic import QUANTITIES, derive_model

RTOL = 1e-13
needs_cc = pytest.mark.skipif(
    shutil.which("cc") is None and not os.environ.get("CI"), reason="no C compiler (the fallback is tested below)"
)
_SIZES = {"position": 3, "rotation": 9, "v": 3, "omega": 3, "v_dot": 3, "omega_dot": 3}


@pytest.fixture(autouse=True)
def cache_dir(kernel_cache):
    """Every test here compiles into the session's private kernel folder (tests/conftest.py)."""
    return kernel_cache


def agree(got, reference, what: str) -> None:
    """Every output vector of every row: max |got - ref| <= RTOL max |ref|
    (the deltas: relative to the nominal vector, whose difference they are)."""
    for name, size in _SIZES.items():
        for result in ("nominal", "real"):
            a, b = getattr(got, result)[name].reshape(-1, size), getattr(reference, result)[name].reshape(-1, size)
            scale = np.maximum(np.max(np.abs(b), axis=1), 1e-300)
            worst = float(np.max(np.max(np.abs(a - b), axis=1) / scale))
            assert worst < RTOL, f"{what}: {result} {name} differs by {worst:.3g}"
        if name == "rotation":
            continue
        scale = np.maximum(np.max(np.abs(reference.nominal[name]), axis=1), 1e-300)
        worst = float(np.max(np.max(np.abs(got.delta[name] - reference.delta[name]), axis=1) / scale))
        assert worst < RTOL, f"{what}: delta {name} differs by {worst:.3g}"
    assert np.max(np.abs(got.delta["rotation_angle"] - reference.delta["rotation_angle"])) < 1e-12


@needs_cc
@pytest.mark.parametrize("name", builtin_robot_names())
def test_every_builtin_robot_against_the_llvm_route(name):
    model, batch = model_of(name)
    q, qd, qdd, errors = random_batch(model, 3 * BLOCK_ROWS + 5, seed=len(name), shared_qd=len(name) % 2 == 0)
    reference = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False)
    got = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
    assert batch.kernel is not None
    assert all(block.flags.f_contiguous for block in got.blocks.values())
    assert np.abs(got.delta["position"]).max() > 1e-6, "the errors change nothing: the test would be blind"
    agree(got, reference, name)


@needs_cc
@pytest.mark.parametrize("seed", range(4))
def test_random_chains_against_the_numeric_recursion(seed):
    rng = np.random.default_rng(900 + seed)
    robot = robot_from_dict(random_robot_data(rng), source=f"random-{seed}")
    model = derive_model(robot)
    batch = BatchEvaluator(Evaluator(model))
    inputs = example_inputs(robot)
    errors = batch.evaluator.error_values(inputs)
    q, qd, qdd = (np.array(v, dtype=float) for v in (inputs.q, inputs.qd, inputs.qdd))
    got = evaluate_batch(model, np.vstack([q, q]), qd, qdd, errors, evaluator=batch, kernel=True)
    oracle = numeric_recursion(robot, inputs_dict(inputs))
    for name in QUANTITIES:
        expected = np.asarray(oracle[name]).reshape(-1)
        value = got.real[name][1].reshape(-1)
        assert np.max(np.abs(value - expected)) <= 1e-9 * max(1.0, np.max(np.abs(expected))), name
    q_rows, qd_rows, qdd_rows, error_rows = random_batch(model, 150, seed)
    reference = evaluate_batch(model, q_rows, qd_rows, qdd_rows, error_rows, evaluator=batch, kernel=False)
    agree(evaluate_batch(model, q_rows, qd_rows, qdd_rows, error_rows, evaluator=batch, kernel=True), reference, "rnd")


@needs_cc
def test_rows_do_not_depend_on_count_position_layout_or_threads():
    model, batch = model_of("puma-560")
    q, qd, qdd, errors = random_batch(model, 7 * BLOCK_ROWS + 13, seed=5)
    reference = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, workers=1)
    for threads in (2, 3):
        again = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, workers=threads)
        for result in reference.blocks:
            assert np.array_equal(again.blocks[result], reference.blocks[result])
    for n in (1, 2, BLOCK_ROWS - 1, BLOCK_ROWS, BLOCK_ROWS + 1):
        part = evaluate_batch(model, q[:n], qd[:n], qdd[:n], errors[:n], evaluator=batch, kernel=True)
        for result in reference.blocks:
            assert np.array_equal(part.blocks[result], reference.blocks[result][:n]), (n, result)
    permutation = np.random.default_rng(1).permutation(q.shape[0])
    shuffled = evaluate_batch(
        model, q[permutation], qd[permutation], qdd[permutation], errors[permutation], evaluator=batch, kernel=True
    )
    assert np.array_equal(shuffled.blocks["delta"], reference.blocks["delta"][permutation])
    # strided, Fortran-ordered inputs and a C-ordered out= (strided writes)
    wide = np.zeros((q.shape[0] * 2, q.shape[1] + 2))
    wide[::2, 1:-1] = q
    c_out = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False)
    assert c_out.blocks["real"].flags.c_contiguous
    again = evaluate_batch(
        model, wide[::2, 1:-1], np.asfortranarray(qd), qdd, errors, evaluator=batch, kernel=True, out=c_out
    )
    assert again is c_out
    for result in reference.blocks:
        assert np.array_equal(c_out.blocks[result], reference.blocks[result])
    # one selection: the same columns as the full result
    part = evaluate_batch(
        model, q, qd, qdd, errors, evaluator=batch, kernel=True, quantities=("omega", "rotation"), results=("delta",)
    )
    assert np.array_equal(part.delta["omega"], reference.delta["omega"])
    assert np.array_equal(part.delta["rotation_angle"], reference.delta["rotation_angle"])


def _layouts(array: np.ndarray) -> dict:
    """The same (N, k) values in other memory layouts."""
    n, k = array.shape
    wide = np.zeros((2 * n, k + 5))
    wide[::2, 3 : 3 + k] = array
    odd = np.ndarray((n, k), dtype=float, buffer=np.zeros(8 * n * k + 8, dtype=np.uint8), offset=4)
    odd[...] = array
    assert not odd.flags.aligned
    return {
        "C": np.ascontiguousarray(array),
        "Fortran": np.asfortranarray(array),
        "negative row stride": array[::-1].copy()[::-1],
        "negative column stride": array[:, ::-1].copy()[:, ::-1],
        "rows of a wider, taller array": wide[::2, 3 : 3 + k],
        "every other row of a Fortran array": np.asfortranarray(np.repeat(array, 2, axis=0))[::2],
        "not 8-byte aligned": odd,
    }


@needs_cc
@pytest.mark.parametrize("name", ["fanuc-lr-mate-100ib", "puma-560"])
def test_input_and_output_layouts_give_the_same_bits(name):
    """evaluate_batch on the kernel reads q, qd, qdd and errors in place, by
    pointer and stride (the kernel copies each block into its buffer, a run of
    a row-major array's neighbouring columns at once, and asks for the next
    block ahead): C or Fortran order, negative strides, strided slices, an
    unaligned array (the checked column route), on one thread or two, into
    Fortran-ordered, C-ordered or strided result blocks. Every way gives the
    bits of C-ordered input into a new result, and those are the LLVM route's
    numbers to RTOL."""
    model, batch = model_of(name)
    n = 5 * BLOCK_ROWS + 37  # several blocks per thread and a short last one
    q, qd, qdd, errors = random_batch(model, n, seed=31)
    reference = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, workers=1)
    # new blocks: Fortran order, each on a 64-byte boundary (compiled.aligned_columns)
    assert all(block.flags.f_contiguous and block.ctypes.data % 64 == 0 for block in reference.blocks.values())
    agree(reference, evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False), name)
    arrays = {"q": q, "qd": qd, "qdd": qdd, "errors": errors}
    for argument, array in arrays.items():
        for what, layout in _layouts(array).items():
            assert np.array_equal(layout, array)
            given = dict(arrays, **{argument: layout})
            for workers in (1, 2):
                got = evaluate_batch(model, **given, evaluator=batch, kernel=True, workers=workers)
                for result in reference.blocks:
                    assert np.array_equal(got.blocks[result], reference.blocks[result]), (argument, what, workers)
    # every input in one of the layouts at once, into result blocks of other layouts
    mixed = {a: list(_layouts(v).values())[1 + i] for i, (a, v) in enumerate(arrays.items())}
    c_ordered = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False)
    assert c_ordered.blocks["real"].flags.c_contiguous
    wide = {r: np.full((n, 2 * b.shape[1] + 1), np.nan)[:, 1::2] for r, b in reference.blocks.items()}
    strided = BatchResult(reference.quantities, reference.results, wide, reference.columns)
    for out in (c_ordered, strided):
        for workers in (1, 2):
            for block in out.blocks.values():
                block[...] = np.nan
            assert evaluate_batch(model, **mixed, evaluator=batch, kernel=True, workers=workers, out=out) is out
            for result in reference.blocks:
                assert np.array_equal(out.blocks[result], reference.blocks[result]), (result, workers)


@needs_cc
def test_nan_rows_stay_in_their_rows_and_zero_errors_give_zero_delta():
    model, batch = model_of("franka-panda")
    q, qd, qdd, errors = random_batch(model, 2 * BLOCK_ROWS + 3, seed=8)
    clean = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
    q[5, 2] = np.nan
    errors[70, 0] = np.nan  # only the real row 70 and its delta
    dirty = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
    assert np.array_equal(np.flatnonzero(dirty.invalid), [5, 70])
    assert np.isfinite(dirty.blocks["nominal"][70]).all()
    assert not np.isfinite(dirty.blocks["real"][70]).all()
    others = ~np.isin(np.arange(q.shape[0]), [5, 70])
    for result in clean.blocks:
        assert np.array_equal(dirty.blocks[result][others], clean.blocks[result][others])
    zero = evaluate_batch(model, q[:64], qd[:64], qdd[:64], np.zeros_like(errors[:64]), evaluator=batch, kernel=True)
    finite = np.isfinite(zero.blocks["delta"]).all(axis=1)
    assert np.array_equal(zero.blocks["delta"][finite], np.zeros_like(zero.blocks["delta"][finite]))
    assert np.array_equal(zero.blocks["nominal"][finite], zero.blocks["real"][finite])


@needs_cc
def test_the_default_takes_the_kernel_for_large_batches_only(monkeypatch):
    """Below KERNEL_MIN_ROWS the LLVM function; from it, the kernel if it is
    compiled; compiled once the calls have asked for KERNEL_COMPILE_ROWS rows."""
    robot = robot_from_dict(random_robot_data(np.random.default_rng(77), 5), source="random-default")
    model = derive_model(robot)  # a model whose kernel no other test compiles
    batch = BatchEvaluator(Evaluator(model))
    q, qd, qdd, errors = random_batch(model, 300, seed=2)
    count = compiled.compilations()
    small = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)  # looked up in the cache, not compiled
    assert batch._kernel is None, "a small batch compiled the kernel"
    assert compiled.compilations() == count
    assert small.blocks["real"].flags.c_contiguous
    monkeypatch.setattr(compiled, "KERNEL_MIN_ROWS", 100)
    monkeypatch.setattr(compiled, "KERNEL_COMPILE_ROWS", 1000)
    middle = evaluate_batch(model, q[:20], qd[:20], qdd[:20], errors[:20], evaluator=batch)  # 320 rows in all
    assert batch.lazy._rows == 320, "a call below KERNEL_MIN_ROWS was not counted"
    middle = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)  # 620
    assert compiled.compilations() == count, "a batch below KERNEL_COMPILE_ROWS compiled the kernel"
    assert middle.blocks["real"].flags.c_contiguous
    monkeypatch.setattr(compiled, "KERNEL_COMPILE_ROWS", 1200)
    middle = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)  # 920
    assert compiled.compilations() == count
    assert batch.lazy.kernel_calls == 0
    large = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)  # 1220: the kernel pays, compiled
    assert compiled.compilations() == count + 1
    assert large.blocks["real"].flags.f_contiguous
    assert batch.lazy.kernel_calls == 1
    agree(large, small, "default")
    monkeypatch.undo()  # the thresholds of the package
    again = BatchEvaluator(Evaluator(model))  # the kernel is in the disk cache now: taken, not compiled
    assert evaluate_batch(model, q, qd, qdd, errors, evaluator=again).blocks["real"].flags.f_contiguous
    assert compiled.compilations() == count + 1
    assert again.lazy.kernel_calls == 1


@needs_cc
@pytest.mark.parametrize("rows", [compiled.KERNEL_MIN_ROWS, 1000, 10_000])
def test_small_batches_take_the_kernel_in_the_cache(rows):
    """With the kernel in the disk cache, a fresh evaluator's batches from
    KERNEL_MIN_ROWS (a few hundred) rows up take it (counted calls, nothing
    compiled, column-major blocks), with the LLVM route's numbers; below, the
    LLVM route."""
    assert compiled.KERNEL_MIN_ROWS <= 300
    model, batch = model_of("puma-560")
    assert batch.kernel is not None  # compiled once (or found), as a user's earlier process left it
    fresh = BatchEvaluator(Evaluator(model))
    q, qd, qdd, errors = random_batch(model, rows, seed=rows)
    count = compiled.compilations()
    below = evaluate_batch(model, q[:10], qd[:10], qdd[:10], errors[:10], evaluator=fresh)
    assert fresh.lazy.kernel_calls == 0
    assert below.blocks["real"].flags.c_contiguous
    got = evaluate_batch(model, q, qd, qdd, errors, evaluator=fresh)
    assert fresh.lazy.kernel_calls == 1, f"a batch of {rows} rows did not take the cached kernel"
    assert compiled.compilations() == count, "the kernel was compiled again"
    assert all(block.flags.f_contiguous for block in got.blocks.values())
    agree(got, evaluate_batch(model, q, qd, qdd, errors, evaluator=fresh, kernel=False), f"{rows} rows")
    assert np.abs(got.delta["position"]).max() > 1e-6


@needs_cc
def test_announced_rows_compile_the_kernel_at_once():
    """compiled.expect_rows (LazyKernel.expect): rows announced by a command
    count at once: the kernel is compiled before the first call where they
    reach KERNEL_COMPILE_ROWS, else only looked up."""
    robot = robot_from_dict(random_robot_data(np.random.default_rng(78), 4), source="random-expect")
    model = derive_model(robot)  # a model whose kernel no other test compiles
    batch = BatchEvaluator(Evaluator(model))
    count = compiled.compilations()
    assert compiled.expect_rows(batch, 1000) == [None]  # looked up only
    assert compiled.compilations() == count
    assert batch.lazy._rows == 1000
    assert compiled.expect_rows(batch, compiled.KERNEL_COMPILE_ROWS)[0] is not None
    assert compiled.compilations() == count + 1
    q, qd, qdd, errors = random_batch(model, 300, seed=3)
    evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)
    assert batch.lazy.kernel_calls == 1
    assert compiled.lazy_kernels_of(Evaluator(model, backend="llvm")) == []
    evaluator = Evaluator(model)
    assert compiled.lazy_kernels_of(evaluator) == [evaluator._function.lazy]


def test_no_compiler_falls_back_to_the_same_numbers(monkeypatch):
    monkeypatch.setitem(compiled._state, "warned", False)
    monkeypatch.setattr(ccache.shutil, "which", lambda name, *a, **k: None)
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    batch = BatchEvaluator(Evaluator(model))
    q, qd, qdd, errors = random_batch(model, 200, seed=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
        evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
        tolerances = model_tolerances(model)
        inputs = example_inputs(model.robot)
        fallback = monte_carlo(model, inputs, tolerances, 5000, seed=1, evaluator=batch.evaluator)
    notes = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(notes) == 1, notes
    assert "no C compiler" in notes[0]
    assert batch.kernel is None
    reference = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False)
    for result in reference.blocks:
        assert np.array_equal(got.blocks[result], reference.blocks[result])
    numpy_route = monte_carlo(model, inputs, tolerances, 5000, seed=1, evaluator=batch.evaluator, kernel=False)
    assert fallback.to_dict() == numpy_route.to_dict()


@needs_cc
@pytest.mark.parametrize("name", ["fanuc-lr-mate-100ib", "puma-560"])
def test_monte_carlo_kernel_against_the_numpy_route(name):
    model, batch = model_of(name)
    inputs = example_inputs(model.robot)
    tolerances = model_tolerances(
        model,
        bounds={e.name: 0.05 for e in batch.evaluator.errors[::2]},
        sigmas={e.name: 0.02 for e in batch.evaluator.errors[1::2]},
    )
    samples = tolerance_module.CHUNK + 1000  # two batches, the second partial
    fast = monte_carlo(model, inputs, tolerances, samples, seed=4, evaluator=batch.evaluator, threads=2, kernel=True)
    assert tolerance_module._monte_carlo_kernel(batch.evaluator) is not None
    slow = monte_carlo(model, inputs, tolerances, samples, seed=4, evaluator=batch.evaluator, kernel=False)
    for quantity in fast.statistics:
        a, b = fast.statistics[quantity].to_dict(), slow.statistics[quantity].to_dict()
        assert b["max"] > 0
        for key in a:
            assert abs(a[key] - b[key]) <= 1e-11 * b["max"], (quantity, key, a[key], b[key])
    one = monte_carlo(model, inputs, tolerances, samples, seed=4, evaluator=batch.evaluator, threads=1, kernel=True)
    assert one.to_dict() == fast.to_dict(), "the thread count changed the numbers"
    other = monte_carlo(model, inputs, tolerances, samples, seed=5, evaluator=batch.evaluator, threads=2, kernel=True)
    assert other.to_dict() != fast.to_dict(), "the seed changes nothing"


def test_monte_carlo_batches_are_drawn_from_the_seed_and_their_number():
    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    tolerances = model_tolerances(model)
    a = tolerance_module.sample_columns(tolerances, 100, tolerance_module.chunk_generator(7, 3))
    b = tolerance_module.sample_columns(tolerances, 100, tolerance_module.chunk_generator(7, 3))
    c = tolerance_module.sample_columns(tolerances, 100, tolerance_module.chunk_generator(7, 4))
    drawn = [k for k, t in enumerate(tolerances.entries) if t.value > 0]
    assert drawn
    assert all(np.array_equal(a[k], b[k]) for k in drawn)
    assert not np.array_equal(a[drawn[0]], c[drawn[0]])
    for k, t in enumerate(tolerances.entries):
        if t.value == 0:
            assert a[k] == 0.0
        else:
            assert np.all(np.abs(a[k]) <= t.value)


@needs_cc
def test_large_calls_of_the_default_route_take_the_kernel(monkeypatch):
    """Evaluator.raw, the sensitivities' derivatives and batch_torques: calls of
    KERNEL_MIN_ROWS rows or more go through the column kernel, with the numbers
    of the LLVM function."""
    from kinerr.analysis import SensitivityEvaluator, first_order_model
    from kinerr.numeric import DynamicsEvaluator, batch_torques
    from kinerr.symbolic import derive_dynamics

    robot = load_robot("puma-560")
    model = derive_model(robot)
    evaluator = Evaluator(model)
    llvm = Evaluator(model, backend="llvm")
    assert evaluator.vectorized
    assert not llvm.vectorized
    sensitivity = SensitivityEvaluator(first_order_model(model), evaluator)
    sensitivity_llvm = SensitivityEvaluator(first_order_model(model), llvm)
    rng = np.random.default_rng(0)
    q, qd, qdd, errors = random_batch(model, 200, seed=9)
    rows = evaluator.arguments(q, qd, qdd, errors, [v for _, v in robot.parameters])
    small = evaluator.raw(rows)
    assert evaluator._function._kernel is None, "a small call compiled the kernel"
    monkeypatch.setattr(compiled, "KERNEL_MIN_ROWS", 100)
    monkeypatch.setattr(compiled, "KERNEL_COMPILE_ROWS", 100)
    large = evaluator.raw(rows)
    assert evaluator._function._kernel, "a large call did not take the kernel"
    scale = np.maximum(np.abs(small).max(axis=0), 1e-300)
    assert np.max(np.abs(large - small) / scale) < RTOL
    got, expected = sensitivity.sensitivities(rows), sensitivity_llvm.sensitivities(rows)
    assert sensitivity._function._kernel
    for name in expected:
        assert np.max(np.abs(got[name] - expected[name])) <= 1e-12 * np.max(np.abs(expected[name])), name
    dynamics = derive_dynamics(robot)
    fast, slow = DynamicsEvaluator(dynamics), DynamicsEvaluator(dynamics, backend="llvm")
    n_errors = len(fast.evaluator.errors)
    errors = rng.uniform(-0.2, 0.2, (200, n_errors))
    a = batch_torques(fast, q, qd, qdd, errors)
    b = batch_torques(slow, q, qd, qdd, errors)
    assert fast.evaluator._function._kernel
    for x, y in ((a.real, b.real), (a.nominal, b.nominal)):
        assert np.max(np.abs(x - y)) <= RTOL * np.max(np.abs(y))
    assert np.max(np.abs(a.delta - b.delta)) <= RTOL * np.max(np.abs(b.real))
    assert np.abs(a.delta).max() > 1e-6


def test_raw_numbers_scaled_in_the_kernel_are_numpys_samples():
    """draw_raw + raw_to_sample (what the kernel computes, u A + B) give exactly
    NumPy's uniform(-t, t) and normal(0, sigma) drawn in the same order; so
    does sample_columns, the NumPy route's samples."""
    model = derive_model(load_robot("puma-560"))
    errors = error_symbols(model)
    tolerances = model_tolerances(
        model, bounds={e.name: 0.05 for e in errors[::3]}, sigmas={e.name: 0.02 for e in errors[1::3]}
    )
    rng = tolerance_module.chunk_generator(3, 1)
    expected = []
    for t in tolerances.entries:
        if t.value == 0:
            expected.append(None)
        elif t.distribution is tolerance_module.Distribution.UNIFORM:
            expected.append(rng.uniform(-t.value, t.value, 1000))
        else:
            expected.append(rng.normal(0.0, t.value, 1000))
    buffers = [np.empty(2000) for _ in errors]
    raw = tolerance_module.draw_raw(tolerances, 1000, tolerance_module.chunk_generator(3, 1), buffers)
    columns = tolerance_module.sample_columns(tolerances, 1000, tolerance_module.chunk_generator(3, 1))
    A, B = tolerance_module.raw_to_sample(tolerances)
    for k, t in enumerate(tolerances.entries):
        if t.value == 0:
            assert raw[k] == 0.0
            assert columns[k] == 0.0
        else:
            assert np.array_equal(raw[k] * A[k] + B[k], expected[k]), errors[k].name
            assert np.array_equal(columns[k], expected[k]), errors[k].name


@needs_cc
def test_an_output_overlapping_an_input_reads_the_input_as_it_was():
    import symengine as se

    x, y = se.symbols("x y")
    kernel = compiled.compile_columns([x, y], [x + 2 * y])
    n = 5 * BLOCK_ROWS + 3
    memory = np.arange(n + 1, dtype=float)
    before = memory.copy()
    kernel.columns(n, [memory[:n], 1.0], [memory[1:]], threads=2)  # writes row i into input row i + 1
    assert np.array_equal(memory[1:], before[:n] + 2.0)


@needs_cc
def test_calibration_jacobians_of_many_poses_take_the_kernel(monkeypatch):
    from kinerr.analysis.calibration.model import ToolPoseDerivatives

    model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    default, llvm = ToolPoseDerivatives(model, "errors"), ToolPoseDerivatives(model, "errors", backend="llvm")
    rows = np.random.default_rng(4).uniform(-1.5, 1.5, (300, len(default.args)))
    monkeypatch.setattr(compiled, "KERNEL_MIN_ROWS", 100)
    monkeypatch.setattr(compiled, "KERNEL_COMPILE_ROWS", 100)
    got, expected = np.asarray(default._function(rows)), np.asarray(llvm._function(rows))
    assert default._function._kernel, "300 poses did not take the kernel"
    assert np.max(np.abs(got - expected)) <= RTOL * np.max(np.abs(expected))


@needs_cc
def test_monte_carlo_compiles_its_kernel_only_where_it_pays(monkeypatch):
    """Below KERNEL_MIN_SAMPLES a kernel not yet in the cache is not compiled
    (the LLVM route); once compiled, the same model's small runs take it."""
    robot = robot_from_dict(random_robot_data(np.random.default_rng(4242), 4), source="random-mc")
    model = derive_model(robot)  # a model whose kernel no other test compiles
    evaluator = Evaluator(model)
    inputs = example_inputs(model.robot)
    tolerances = model_tolerances(model, bounds={e.name: 0.05 for e in evaluator.errors})
    count = compiled.compilations()
    monte_carlo(model, inputs, tolerances, 2000, seed=1, evaluator=evaluator)
    assert compiled.compilations() == count, "a small run compiled the kernel"
    assert tolerance_module._KERNELS[evaluator].kernel is None
    monkeypatch.setattr(tolerance_module, "KERNEL_MIN_SAMPLES", 3000)
    monte_carlo(model, inputs, tolerances, 3000, seed=1, evaluator=evaluator)
    assert compiled.compilations() == count + 1
    fresh = Evaluator(model)  # a new evaluator of the same model: the kernel is in the cache now
    monte_carlo(model, inputs, tolerances, 2000, seed=1, evaluator=fresh)
    assert compiled.compilations() == count + 1
    assert tolerance_module._KERNELS[fresh].kernel is not None


@pytest.mark.parametrize("kind", ["uniform", "ties", "normal", "constant", "skewed", "nan"])
def test_upper_percentiles_are_numpys_exactly(kind):
    rng = np.random.default_rng(len(kind))
    for n in (1, 100, tolerance_module._PREFILTER_MIN - 1, tolerance_module._PREFILTER_MIN, 70_001, 400_000):
        x = {
            "uniform": lambda size: rng.random(size),
            "ties": lambda size: np.round(rng.random(size) * 30),
            "normal": lambda size: np.abs(rng.standard_normal(size)),
            "constant": lambda size: np.full(size, 2.5),
            "skewed": lambda size: rng.random(size) ** 9,
            "nan": lambda size: np.where(rng.random(size) < 0.001, np.nan, rng.random(size)),
        }[kind](n)
        expected = np.percentile(x, [95.0, 99.0])
        got = tolerance_module.upper_percentiles(x.copy(), (95.0, 99.0), overwrite=True)
        assert np.array_equal(got, expected, equal_nan=True), (n, got, expected)


@needs_cc
def test_streamed_chunks_take_the_route_of_the_whole_batch():
    """iter_batches decides the route once for all its rows: with the kernel in
    the cache every chunk, the short last one too, has the numbers of one
    evaluate_batch call bit for bit."""
    from kinerr.numeric import iter_batches

    model, batch = model_of("puma-560")
    assert batch.kernel is not None
    q, qd, qdd, errors = random_batch(model, 1000, seed=12)
    whole = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)
    assert whole.blocks["real"].flags.f_contiguous  # the kernel's
    pieces = list(iter_batches(model, q, qd, qdd, errors, evaluator=batch, chunk_size=300))
    assert [len(range(*s.indices(1000))) for s, _ in pieces] == [300, 300, 300, 100]
    for result in ("nominal", "real", "delta"):
        joined = np.concatenate([np.asarray(r.blocks[result]) for _, r in pieces])
        assert np.array_equal(joined, whole.blocks[result]), result


@needs_cc
def test_the_evaluator_takes_its_cached_kernel_from_a_few_hundred_rows():
    """Evaluator.raw (the default route: Vectorized) of a fresh evaluator takes
    the plain kernel found in the disk cache for 300 rows, not for 100, with
    the LLVM function's numbers; nothing is compiled."""
    model, _ = model_of("fanuc-lr-mate-100ib")
    first = Evaluator(model)
    assert first._function.lazy.get(compile=True) is not None  # as an earlier process left it
    evaluator, llvm = Evaluator(model), Evaluator(model, backend="llvm")
    q, qd, qdd, errors = random_batch(model, 300, seed=21)
    rows = evaluator.arguments(q, qd, qdd, errors, [v for _, v in model.robot.parameters])
    count = compiled.compilations()
    evaluator.raw(rows[:100])
    assert evaluator._function.lazy.kernel_calls == 0
    got = evaluator.raw(rows)
    assert evaluator._function.lazy.kernel_calls == 1
    assert compiled.compilations() == count
    expected = llvm.raw(rows)
    scale = np.maximum(np.abs(expected).max(axis=0), 1e-300)
    assert np.max(np.abs(got - expected) / scale) < 1e-12
