"""The specialised nominal program of the batch kernel (issue 23, item 5): the
nominal outputs come from the outputs with the errors substituted by 0 before
the common subexpressions, they equal the real program at zero errors to
1e-14, and zero errors still give exactly zero delta (bit for bit), on the
kernel route and on the LLVM route."""

from __future__ import annotations

import os
import re
import shutil

import numpy as np
import pytest
from helpers.batch_models import model_of, random_batch

from kinerr.numeric import compiled, evaluate_batch
from kinerr.numeric.kernel_source import c_source
from kinerr.robot.library import builtin_robot_names

needs_cc = pytest.mark.skipif(
    shutil.which("cc") is None and not os.environ.get("CI"), reason="no C compiler (the fallback is tested elsewhere)"
)
_VECTORS = ((0, 3), (3, 12), (12, 15), (15, 18), (18, 21), (21, 24))


@pytest.fixture(autouse=True)
def cache_dir(kernel_cache):
    """Every kernel here is compiled into the session's private folder (tests/conftest.py)."""
    return kernel_cache


def worst_relative(got: np.ndarray, reference: np.ndarray) -> float:
    """Largest difference of an output vector (rows of 24) relative to its largest component."""
    worst = 0.0
    for a, b in _VECTORS:
        scale = np.maximum(np.max(np.abs(reference[:, a:b]), axis=1), 1e-300)
        worst = max(worst, float(np.max(np.max(np.abs(got[:, a:b] - reference[:, a:b]), axis=1) / scale)))
    return worst


def test_the_nominal_program_is_the_specialised_one():
    """The kernel's nominal program (temporaries kinerr_u, its own vector loop)
    is the outputs with the errors at 0 before CSE: far smaller than the real
    one (kinerr_t) for the PUMA's dh errors, and it reads no error column; rows
    of zero errors take it as their real outputs (the select)."""
    _model, batch = model_of("puma-560")
    source = c_source(batch.args, batch.lazy.outputs, vector_math=False, **batch.lazy.options)
    real = len(re.findall(r"const double kinerr_t\d+ =", source))
    nominal = len(re.findall(r"const double kinerr_u\d+ =", source))
    assert 0 < nominal < 0.6 * real, (real, nominal)
    loops = source.split("#pragma omp simd")
    nominal_loop = next(loop for loop in loops if "kinerr_u0 =" in loop)
    nominal_loop = nominal_loop[: nominal_loop.index("\n    }")]
    assert "kinerr_t" not in nominal_loop
    assert "o1[23 * oc1 + i] =" in nominal_loop
    errors = range(batch.evaluator.error_columns.start, batch.evaluator.error_columns.stop)
    read = {int(k) for k in re.findall(r"x\[(\d+) \* xc \+ i\]", nominal_loop)}
    assert read, "the nominal program reads no argument"
    assert not read & set(errors), "the nominal program reads an error"
    assert "kinerr_pick(kinerr_zero, o1[0 * oc1 + i], o0[0 * oc0 + i])" in source


@needs_cc
@pytest.mark.parametrize("name", builtin_robot_names())
def test_specialised_nominal_equals_the_real_program_at_zero_errors(name):
    """The nominal block of the kernel (the specialised program) against the
    real program with every error 0.0 (the plain kernel of the same outputs,
    C, the same units): 1e-14 of each output vector."""
    model, batch = model_of(name)
    q, qd, qdd, errors = random_batch(model, 500, seed=len(name))
    got = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, results=("nominal",))
    assert batch.kernel is not None
    plain = compiled.compile_columns(batch.args, batch.lazy.outputs)  # the real program only
    params = [v for _, v in model.robot.parameters]
    rows = batch.evaluator.arguments(q, qd, qdd, np.zeros_like(errors), params)
    reference = np.asarray(plain(rows))
    worst = worst_relative(np.asarray(got.blocks["nominal"]), reference)
    assert worst <= 1e-14, f"{name}: the specialised nominal differs by {worst:.3g}"
    # and the real program with errors is not the nominal one (the comparison is not blind)
    real = np.asarray(plain(batch.evaluator.arguments(q, qd, qdd, errors, params)))
    assert worst_relative(real, reference) > 1e-8


@needs_cc
@pytest.mark.parametrize("name", builtin_robot_names())
@pytest.mark.parametrize("kernel", [True, False], ids=["kernel", "llvm"])
def test_zero_errors_give_exactly_zero_delta(name, kernel):
    """Rows whose errors are all 0 (or -0.0), shared or per row, mixed with rows
    with errors in one batch: delta is 0.0 bit for bit, real == nominal."""
    model, batch = model_of(name)
    rows = 3 * 64 + 7
    q, qd, qdd, errors = random_batch(model, rows, seed=7 + len(name))
    zero_rows = np.arange(rows) % 3 == 0
    errors[zero_rows] = 0.0
    errors[1::6] = -0.0  # rows 1, 7, ...: negative zeros are zero errors too
    zero_rows[1::6] = True
    mixed = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=kernel)
    assert mixed.blocks["real"].flags.f_contiguous is kernel
    delta = np.asarray(mixed.blocks["delta"])
    assert np.all(delta[zero_rows] == 0.0), f"{name}: zero errors gave a delta of {np.abs(delta[zero_rows]).max()}"
    assert np.array_equal(mixed.blocks["real"][zero_rows], mixed.blocks["nominal"][zero_rows])
    assert np.abs(delta[~zero_rows, :3]).max() > 1e-6, "the errors change nothing: the test would be blind"
    shared = evaluate_batch(model, q, qd, qdd, np.zeros(errors.shape[1]), evaluator=batch, kernel=kernel)
    assert np.all(np.asarray(shared.blocks["delta"]) == 0.0)
    assert np.array_equal(shared.blocks["real"], shared.blocks["nominal"])
    # the nominal outputs do not depend on the errors of their row
    assert np.array_equal(shared.blocks["nominal"], mixed.blocks["nominal"])
