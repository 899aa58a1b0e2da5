"""The torque kernel of batch_torques (issue 23: drive terms, nominal pass and delta in the
column kernel): the same torques as the chunked route (the Evaluator's outputs and the drive
terms in NumPy, np.sign), C's sign against np.sign, exactly zero deltas at zero errors, NaN
rows, shared and strided inputs, thread counts, and which calls take it."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
import symengine as se
from helpers.dynamics_oracle import add_random_inertials
from helpers.oracles import random_robot_data

from kinerr.errors import KinerrError
from kinerr.numeric import compiled
from kinerr.numeric import dynamics as D
from kinerr.numeric.dynamics import DynamicsEvaluator, batch_torques
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_dynamics

RTOL = 1e-13
needs_cc = pytest.mark.skipif(shutil.which("cc") is None and not os.environ.get("CI"), reason="no C compiler")
pytestmark = [needs_cc, pytest.mark.usefixtures("kernel_cache")]


def row_relative(a: np.ndarray, b: np.ndarray, scale: np.ndarray) -> float:
    """The largest |a - b| of a row against that row's largest |scale| (at least 1e-12)."""
    s = np.maximum(np.abs(scale).max(axis=1), 1e-12)
    return float((np.abs(a - b).max(axis=1) / s).max())


def pair(model):
    """The default-route evaluator with its torque kernel compiled, and the LLVM one (no kernel)."""
    fast, slow = DynamicsEvaluator(model), DynamicsEvaluator(model, backend="llvm")
    assert slow.lazy is None
    assert fast.lazy.get() is not None, "the torque kernel did not compile"
    return fast, slow


def rows_with_zero_rates(rng, N, n, qd_max=120.0):
    """q, qd, qdd (deg, deg/s, deg/s^2; mm for prismatic joints) with qd of 0.0 and -0.0 in
    some rows and columns (the Coulomb term's sign(0))."""
    q = rng.uniform(-150, 150, (N, n))
    qd = rng.uniform(-qd_max, qd_max, (N, n))
    qdd = rng.uniform(-400, 400, (N, n))
    qd[0] = 0.0
    qd[1] = -0.0
    qd[2:200:3, ::2] = 0.0
    qd[3:200:3, 1::2] = -0.0
    return q, qd, qdd


def assert_same_torques(a, b):
    for name in ("real", "nominal"):
        worst = row_relative(getattr(a, name), getattr(b, name), getattr(b, name))
        assert worst < RTOL, f"{name}: {worst:.3g}"
    assert row_relative(a.delta, b.delta, b.real) < RTOL


@pytest.fixture(scope="module")
def chain():
    """A random chain with prismatic joints and drives with Coulomb friction on every link."""
    for seed in range(500, 540):
        rng = np.random.default_rng(seed)
        data = add_random_inertials(rng, random_robot_data(rng))
        robot = robot_from_dict(data)
        revolute = robot.joint_is_revolute()
        if not all(revolute) and any(revolute) and all(float(j.drive.fc) > 0 for j in robot.joints):
            return derive_dynamics(robot)
    raise AssertionError("no random chain with prismatic joints and Coulomb friction on every joint")


@pytest.mark.parametrize("name", ["puma-560", "franka-panda"])
def test_kernel_route_equals_the_chunked_route_builtin(name, puma_dynamics):
    model = puma_dynamics if name == "puma-560" else derive_dynamics(load_robot(name))
    fast, slow = pair(model)
    rng = np.random.default_rng(1)
    N, n = 3000, model.robot.n
    q, qd, qdd = rows_with_zero_rates(rng, N, n)
    errors = rng.uniform(-0.3, 0.3, (N, len(fast.evaluator.errors)))
    calls = fast.lazy.kernel_calls
    a, b = batch_torques(fast, q, qd, qdd, errors), batch_torques(slow, q, qd, qdd, errors)
    assert fast.lazy.kernel_calls == calls + 1, "the call did not take the torque kernel"
    assert_same_torques(a, b)
    assert np.abs(a.delta).max() > 1e-4  # the errors matter
    assert a.real.shape == (N, n)
    assert a.real.flags.c_contiguous


def test_kernel_route_with_drives_coulomb_and_prismatic_joints(chain):
    """fc sign(qd) on every joint, at qd = 0.0 and -0.0 too, revolute and prismatic joints
    (the drive terms in SI: m/s for mm/s), per-row errors and parameters."""
    fast, slow = pair(chain)
    rng = np.random.default_rng(2)
    N, n = 2500, chain.robot.n
    q, qd, qdd = rows_with_zero_rates(rng, N, n, qd_max=5.0)  # small rates: the Coulomb term weighs
    errors = rng.uniform(-0.3, 0.3, (N, len(fast.evaluator.errors)))
    base = np.array([v for _, v in chain.robot.parameters])
    parameters = base + rng.uniform(-1.0, 1.0, (N, len(base)))
    a, b = batch_torques(fast, q, qd, qdd, errors, parameters), batch_torques(slow, q, qd, qdd, errors, parameters)
    assert_same_torques(a, b)
    # the Coulomb term is there: flipping the sign of qd at small rates moves tau by about 2 fc
    flipped = batch_torques(fast, q, -qd, qdd, errors, parameters)
    fc = np.array([float(j.drive.fc) for j in chain.robot.joints])
    moving = np.abs(qd[500:]) > 1.0
    jump = np.abs(a.real[500:] - flipped.real[500:])[moving]
    assert np.median(jump / np.broadcast_to(2 * fc, qd[500:].shape)[moving]) > 0.5
    # sign(0) = sign(-0.0) = 0: rows 0 and 1 (qd 0.0 and -0.0 everywhere) agree with the NumPy route
    assert row_relative(a.real[:2], b.real[:2], b.real[:2]) < RTOL


def test_c_sign_is_numpys_sign():
    x = se.Symbol("x")
    kernel = compiled.compile_columns([x], [se.sign(x), 3 * se.sign(x) + x])
    assert kernel is not None
    values = np.array([1.5, -2.0, 0.0, -0.0, np.nan, 1e-310, -1e-310, 1e300, -1e300])
    got = kernel(values[:, None])
    expected = np.sign(values)
    np.testing.assert_array_equal(got[:, 0], expected)
    assert not np.signbit(got[3, 0]), "sign(-0.0) is +0.0, as np.sign's"
    np.testing.assert_array_equal(got[:, 1], 3 * expected + values)


def test_zero_error_rows_give_exactly_zero_delta(chain):
    """Rows whose errors are all 0 or -0.0 (among rows with errors): real == nominal bit for
    bit, delta exactly 0; and the nominal torques do not depend on the errors."""
    fast, slow = pair(chain)
    rng = np.random.default_rng(3)
    N, n = 2048, chain.robot.n
    q, qd, qdd = rows_with_zero_rates(rng, N, n)
    m = len(fast.evaluator.errors)
    errors = rng.uniform(-0.3, 0.3, (N, m))
    zero_rows = np.arange(5, N, 7)
    errors[zero_rows] = 0.0
    errors[zero_rows[::2]] = -0.0
    a = batch_torques(fast, q, qd, qdd, errors)
    assert not np.any(a.delta[zero_rows])
    np.testing.assert_array_equal(a.real[zero_rows], a.nominal[zero_rows])
    others = np.setdiff1d(np.arange(N), zero_rows)
    assert np.all(np.abs(a.delta[others]).max(axis=1) > 0)
    clean = batch_torques(fast, q, qd, qdd)  # no errors at all
    assert not np.any(clean.delta)
    np.testing.assert_array_equal(clean.real, clean.nominal)
    np.testing.assert_array_equal(clean.nominal, a.nominal)
    assert_same_torques(a, batch_torques(slow, q, qd, qdd, errors))


def test_nan_rows_stay_in_their_rows(chain):
    fast, _ = pair(chain)
    rng = np.random.default_rng(4)
    N, n = 1500, chain.robot.n
    q, qd, qdd = rows_with_zero_rates(rng, N, n)
    errors = rng.uniform(-0.3, 0.3, len(fast.evaluator.errors))
    clean = batch_torques(fast, q, qd, qdd, errors)
    q[700, 1] = np.nan
    qd[900, 0] = np.nan  # the Coulomb term's sign(NaN) is NaN
    dirty = batch_torques(fast, q, qd, qdd, errors)
    bad = np.zeros(N, dtype=bool)
    bad[[700, 900]] = True
    np.testing.assert_array_equal(dirty.invalid, bad)
    assert np.isnan(dirty.real[900, 0])
    np.testing.assert_array_equal(dirty.real[~bad], clean.real[~bad])
    np.testing.assert_array_equal(dirty.delta[~bad], clean.delta[~bad])


def test_shared_and_strided_inputs(puma_dynamics):
    """One row shared by all (stride 0), column slices of larger arrays, Fortran order and
    integers: the numbers of contiguous copies."""
    fast, slow = pair(puma_dynamics)
    rng = np.random.default_rng(5)
    N, n = 1200, 6
    wide = rng.uniform(-100, 100, (N, 3 * n))
    q = wide[:, ::3]  # a column stride of 3 doubles
    qd = np.asfortranarray(rng.uniform(-90, 90, (N, n)))
    qdd = rng.integers(-300, 300, n)  # one row, integers
    errors = rng.uniform(-0.2, 0.2, len(fast.evaluator.errors))
    a = batch_torques(fast, q, qd, qdd, errors)
    copies = np.ascontiguousarray(q), np.ascontiguousarray(qd), np.tile(qdd.astype(float), (N, 1))
    b = batch_torques(fast, *copies, np.tile(errors, (N, 1)))
    for name in ("real", "nominal", "delta"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert_same_torques(a, batch_torques(slow, q, qd, qdd, errors))


def test_the_thread_count_does_not_change_the_numbers(puma_dynamics, monkeypatch):
    fast, _ = pair(puma_dynamics)
    rng = np.random.default_rng(6)
    N = 3 * compiled.MIN_ROWS_PER_THREAD + 77
    q, qd, qdd = rows_with_zero_rates(rng, N, 6)
    errors = rng.uniform(-0.2, 0.2, (N, len(fast.evaluator.errors)))
    results = []
    for threads in ("1", "3"):
        monkeypatch.setenv(compiled.THREADS_ENV, threads)
        results.append(batch_torques(fast, q, qd, qdd, errors))
    for name in ("real", "nominal", "delta"):
        np.testing.assert_array_equal(getattr(results[0], name), getattr(results[1], name))


def test_which_calls_take_the_torque_kernel(puma_dynamics, monkeypatch, tmp_path):
    """Calls below TORQUE_KERNEL_MIN_ROWS take the chunked route; larger ones the torque
    kernel once it is compiled (KERNEL_COMPILE_ROWS evaluations asked for, two a row)."""
    monkeypatch.setenv("KINERR_CACHE_DIR", str(tmp_path))  # not compiled by the other tests
    evaluator = DynamicsEvaluator(puma_dynamics)
    lazy = evaluator.lazy
    assert compiled.lazy_kernels_of(evaluator) == [lazy]
    q = np.zeros((D.TORQUE_KERNEL_MIN_ROWS - 1, 6))
    batch_torques(evaluator, q)
    assert lazy.kernel_calls == 0
    assert lazy._rows == 0
    monkeypatch.setattr(compiled, "KERNEL_COMPILE_ROWS", 4 * D.TORQUE_KERNEL_MIN_ROWS)
    q = np.zeros((D.TORQUE_KERNEL_MIN_ROWS, 6))
    batch_torques(evaluator, q)  # 2 x MIN_ROWS evaluations: looked up only
    assert lazy._rows == 2 * D.TORQUE_KERNEL_MIN_ROWS
    assert lazy._compiled is False
    result = batch_torques(evaluator, q)  # 4 x MIN_ROWS: compiled, and taken
    assert lazy._kernel is not None
    assert lazy.kernel_calls == 1
    assert not np.any(result.delta)


@pytest.mark.parametrize("rows", [50, 1500])  # the chunked route, the torque kernel
def test_out_takes_the_torques(puma_dynamics, rows):
    fast, _ = pair(puma_dynamics)
    rng = np.random.default_rng(7)
    q, qd, qdd = rows_with_zero_rates(rng, rows, 6)
    errors = rng.uniform(-0.2, 0.2, (rows, len(fast.evaluator.errors)))
    expected = batch_torques(fast, q, qd, qdd, errors)
    out = D.TorqueBatch(*(np.full((rows, 6), np.nan) for _ in range(3)))
    assert batch_torques(fast, q, qd, qdd, errors, out=out, chunk_size=16) is out
    for name in ("real", "nominal", "delta"):
        np.testing.assert_array_equal(getattr(out, name), getattr(expected, name))
    with pytest.raises(KinerrError, match="shape"):
        batch_torques(fast, q[:-1], qd[:-1], qdd[:-1], errors[:-1], out=out)
    with pytest.raises(KinerrError, match="share memory"):
        batch_torques(fast, out.real, qd, qdd, errors, out=out)
    with pytest.raises(KinerrError, match="share memory"):
        batch_torques(fast, q, qd, qdd, errors, out=D.TorqueBatch(out.real, out.real, out.delta))
    with pytest.raises(KinerrError, match="TorqueBatch"):
        batch_torques(fast, q, qd, qdd, errors, out=(out.real, out.nominal, out.delta))
