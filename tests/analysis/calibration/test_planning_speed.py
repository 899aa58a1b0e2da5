"""The block updates of the pose planner (issue 23): the greedy build-up and the exchange keep
``M^-1`` and every candidate's ``Q_c = A_c M^-1 A_c^T`` by Woodbury's identity instead of
inverting ``M`` and recomputing every ``Q_c`` per step. Checked against a plain reference
(an inverse recomputed at every step, written here) on random pools."""

import numpy as np
import pytest

from kinerr.analysis.calibration import planning
from kinerr.analysis.calibration.identifiability import TIE, _pivot
from kinerr.analysis.calibration.planning import REFRESH_STEPS, _Blocks, _greedy, _Pool


def random_pool(size, b, r, seed, chunk=70):
    """A random pool of ``size`` candidates, ``A_i`` (b x r) with columns of unequal scale."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((size, b, r)) * rng.uniform(0.2, 3.0, r)
    return _Pool(A, chunk)


def reference_greedy(A, count):
    """The greedy build-up from scratch: ``M = delta I``, ``M^-1`` by ``inv`` at every step,
    every candidate scored by ``det(I + A_i M^-1 A_i^T)``."""
    size, b, r = A.shape
    delta = 1e-6 * float(np.sum(A * A)) / size
    M = delta * np.eye(r)
    design = []
    for _ in range(count):
        Minv = np.linalg.inv(M)
        score = np.linalg.det(np.eye(b) + A @ Minv @ A.transpose(0, 2, 1))
        score[design] = -np.inf
        i = int(np.argmax(score))
        design.append(i)
        M = M + A[i].T @ A[i]
    return np.array(design)


def exact_blocks(A, M):
    Minv = np.linalg.inv(M)
    return Minv, A @ Minv @ A.transpose(0, 2, 1)


@pytest.mark.parametrize("b", [3, 6])
@pytest.mark.parametrize("refresh", [REFRESH_STEPS, 5, 10**9])
def test_greedy_picks_the_poses_of_the_reference(b, refresh):
    """Same poses, in the same order, as the plain greedy; with the default refresh, a short one and
    none at all (every step by Woodbury, through the small-ridge start and past full rank)."""
    r, count = 45, 40 if b == 3 else 20  # b·count > r: the ridge phase and the full-rank phase
    pool = random_pool(260, b, r, seed=b + 11)
    expected = reference_greedy(pool.A, count)
    got = _greedy(pool, count, refresh)
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("b", [3, 6])
def test_blocks_agree_with_exact_ones_after_many_updates(b):
    """After the greedy's additions and then many removals and additions (exchanges) with no
    refresh, ``M^-1`` and every ``Q_c`` equal the exact ones to a tight tolerance."""
    r = 30
    pool = random_pool(200, b, r, seed=3 * b)
    A = pool.A
    rng = np.random.default_rng(5)
    design = list(rng.choice(pool.size, size=2 * r // b, replace=False))
    M = sum(A[i].T @ A[i] for i in design)
    Minv, Q = exact_blocks(A, M)
    state = _Blocks(pool, M, Minv, refresh=10**9)
    spare = [i for i in range(pool.size) if i not in design]
    for _ in range(60):  # exchanges: add a spare pose, remove a design pose
        k = int(rng.integers(len(design)))
        new = spare.pop(int(rng.integers(len(spare))))
        assert state.update(A[new], 1.0)
        assert state.update(A[design[k]], -1.0)
        spare.append(design[k])
        design[k] = new
    assert state.since == 120  # all of them by Woodbury, no refresh
    M = sum(A[i].T @ A[i] for i in design)
    Minv, Q = exact_blocks(A, M)
    np.testing.assert_allclose(state.M, M, rtol=0, atol=1e-11 * np.abs(M).max())
    np.testing.assert_allclose(state.Minv, Minv, rtol=0, atol=1e-9 * np.abs(Minv).max())
    got = np.concatenate(state.Q)
    np.testing.assert_allclose(got, Q, rtol=0, atol=1e-9 * np.abs(Q).max())
    # and the diagonal blocks of the design poses, the ones that decide the exchange, to 1e-9 relative
    np.testing.assert_allclose(got[design], Q[design], rtol=1e-9, atol=0)


def test_greedy_blocks_agree_with_exact_ones_from_the_ridge_start():
    """The ridge start makes ``M^-1`` huge (``1/delta``); after ``count`` additions by Woodbury alone
    (more than r/b, so past full rank) the blocks are those of ``delta I + sum A_i^T A_i``."""
    r, b, count = 60, 3, 50
    pool = random_pool(300, b, r, seed=17)
    A = pool.A
    delta = 1e-6 * float(np.sum(A * A)) / pool.size
    start = [A[s : s + c] @ A[s : s + c].transpose(0, 2, 1) / delta for s, c, _ in pool.chunks]
    state = _Blocks(pool, delta * np.eye(r), np.eye(r) / delta, start, 10**9)
    design = reference_greedy(A, count)
    for i in design:
        state.update(A[i], 1.0)
    M = delta * np.eye(r) + sum(A[i].T @ A[i] for i in design)
    Minv, Q = exact_blocks(A, M)
    got = np.concatenate(state.Q)
    np.testing.assert_allclose(got, Q, rtol=0, atol=1e-8 * np.abs(Q).max())
    np.testing.assert_allclose(got[design], Q[design], rtol=1e-7, atol=0)
    np.testing.assert_allclose(state.Minv, Minv, rtol=0, atol=1e-8 * np.abs(Minv).max())


def test_periodic_refresh_makes_the_blocks_exact():
    """Every REFRESH_STEPS updates the blocks are recomputed from M (Cholesky inverse)."""
    r, b = 20, 3
    pool = random_pool(120, b, r, seed=2)
    A = pool.A
    M = sum(A[i].T @ A[i] for i in range(10))
    state = _Blocks(pool, M, np.linalg.inv(M), refresh=4)
    for i in range(10, 14):
        state.update(A[i], 1.0)
    assert state.since == 0
    Minv, Q = exact_blocks(A, state.M)
    np.testing.assert_allclose(state.Minv, Minv, rtol=0, atol=1e-12 * np.abs(Minv).max())
    np.testing.assert_allclose(np.concatenate(state.Q), Q, rtol=1e-12, atol=1e-14 * np.abs(Q).max())


def test_no_inverse_per_greedy_step(monkeypatch):
    """The cost claim: the greedy factors M (and recomputes every block) only at the refreshes."""
    calls = []
    real = planning._factor
    monkeypatch.setattr(planning, "_factor", lambda M: calls.append(1) or real(M))
    pool = random_pool(200, 3, 30, seed=4)
    _greedy(pool, 60, 25)
    assert len(calls) == 2  # after updates 25 and 50 of 59


def reference_exchange(A, design, tolerance=1e-10, cap=200):
    """Fedorov's exchange from scratch: every (candidate, design position) pair scored by the
    ``log det`` of the exchanged information matrix; the best one made while it gains."""
    design = list(design)
    M = sum(A[k].T @ A[k] for k in design)
    sequence = []
    for _ in range(cap):
        base = np.linalg.slogdet(M)[1]
        best = (-np.inf, -1, -1)
        for i in range(A.shape[0]):
            if i in design:
                continue
            for j, k in enumerate(design):
                sign, value = np.linalg.slogdet(M - A[k].T @ A[k] + A[i].T @ A[i])
                if sign > 0 and value - base > best[0]:
                    best = (value - base, i, j)
        gain, i, j = best
        if not gain > tolerance:
            break
        M = M - A[design[j]].T @ A[design[j]] + A[i].T @ A[i]
        design[j] = i
        sequence.append((i, j))
    return design, sequence


@pytest.mark.parametrize("b", [3, 6])
@pytest.mark.parametrize("keep_cross_blocks", [True, False])
@pytest.mark.parametrize("small_blocks", [False, True])
def test_exchange_makes_the_exchanges_of_the_reference(b, keep_cross_blocks, small_blocks, monkeypatch):
    """From a random start, the same exchanges (candidate and position, in order) and the same
    final design as the brute-force exchange, with the cross blocks kept and updated or recomputed
    at every exchange, and with the pairs scored and the cross blocks updated a few at a time
    (small_blocks: the cache-sized blocks of a large pool); the carried log det equals the final
    design's; M^-1 and the blocks exact."""
    if not keep_cross_blocks:
        monkeypatch.setattr(planning, "CROSS_BLOCK_BYTES", 0)
    if small_blocks:  # a block of 2 candidates (b = 3), of 5 rows of the cross blocks
        monkeypatch.setattr(planning, "_PAIR_BLOCK", 25)
        monkeypatch.setattr(planning, "_ROW_BLOCK", 5 * 36)  # b N = 36 columns
    r, N = 18, 12 if b == 3 else 6
    pool = random_pool(70, b, r, seed=b + 40, chunk=25)
    A = pool.A
    start = np.random.default_rng(b).choice(pool.size, size=N, replace=False)
    expected, sequence = reference_exchange(A, start)
    assert len(sequence) > 5  # enough exchanges to test something
    M = sum(A[k].T @ A[k] for k in start)
    design = start.copy()
    got, trace, iterations, converged = planning._exchange(pool, design, np.linalg.inv(M), planning.PlanOptions())
    assert converged
    assert iterations == len(sequence)
    np.testing.assert_array_equal(got, expected)
    M = sum(A[k].T @ A[k] for k in got)
    assert trace[-1] == pytest.approx(np.linalg.slogdet(M)[1], abs=1e-9)


@pytest.mark.parametrize("b", [3, 6])
def test_cross_blocks_follow_the_exchanges(b):
    """After many exchanges by Woodbury (no refresh), the kept cross blocks equal A_i M^-1 A_j^T."""
    r = 20
    pool = random_pool(90, b, r, seed=b + 7, chunk=40)
    A = pool.A
    rng = np.random.default_rng(1)
    design = rng.choice(pool.size, size=3 * r // b, replace=False)
    M = sum(A[k].T @ A[k] for k in design)
    state = _Blocks(pool, M, np.linalg.inv(M), refresh=10**9, design=design)
    assert state.C is not None
    for _ in range(40):
        j = int(rng.integers(design.size))
        i = int(rng.choice(np.setdiff1d(np.arange(pool.size), state.design)))
        assert state.update(A[i], 1.0)
        assert state.update(A[state.design[j]], -1.0)
        state.replace(j, i)
    assert state.since == 80
    M = sum(A[k].T @ A[k] for k in state.design)
    Minv = np.linalg.inv(M)
    Ad = A[state.design]
    for (start, c, _), C in zip(pool.chunks, state.C):  # C[a, i, e, j] = (A_i M^-1 A_j^T)_ae
        exact = np.einsum("iar,rs,jes->aiej", A[start : start + c], Minv, Ad)
        got = C.reshape(b, c, b, design.size)
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9 * np.abs(exact).max())


@pytest.mark.parametrize("b", [3, 6])
def test_one_pass_exchange_equals_addition_removal_and_new_cross_blocks(b):
    """``_Blocks.exchange`` (one pass over the rows and the cross blocks) leaves M, M^-1, every Q_c and
    every cross block as the addition, the removal and the recomputed column of ``update`` and
    ``replace`` do, and as the exact ones; with a refresh falling inside the exchanges."""
    r = 24
    pool = random_pool(110, b, r, seed=b + 21, chunk=45)
    A = pool.A
    rng = np.random.default_rng(8)
    design = rng.choice(pool.size, size=3 * r // b, replace=False)
    M = sum(A[k].T @ A[k] for k in design)
    one = _Blocks(pool, M, np.linalg.inv(M), refresh=9, design=design)
    two = _Blocks(pool, M, np.linalg.inv(M), refresh=10**9, design=design)
    for _ in range(12):
        j = int(rng.integers(design.size))
        i = int(rng.choice(np.setdiff1d(np.arange(pool.size), one.design)))
        assert one.exchange(i, j)
        assert two.update(A[i], 1.0)
        assert two.update(A[two.design[j]], -1.0)
        two.replace(j, i)
    np.testing.assert_array_equal(one.design, two.design)
    M = sum(A[k].T @ A[k] for k in one.design)
    Minv = np.linalg.inv(M)
    np.testing.assert_allclose(one.M, M, rtol=0, atol=1e-11 * np.abs(M).max())
    for state in (one, two):
        np.testing.assert_allclose(state.Minv, Minv, rtol=0, atol=1e-9 * np.abs(Minv).max())
        Q = np.concatenate(state.Q)
        exact = A @ Minv @ A.transpose(0, 2, 1)
        np.testing.assert_allclose(Q, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
        Ad = A[state.design]
        for (start, c, _), C in zip(pool.chunks, state.C):
            exact = np.einsum("iar,rs,jes->aiej", A[start : start + c], Minv, Ad)
            got = C.reshape(b, c, b, design.size)
            np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9 * np.abs(exact).max())
    assert one.since < 24  # the refresh (every 9 updates) happened inside the exchanges


def test_factor_inverse_and_blocks_from_the_cholesky_factor():
    """``_factor``: M^-1 (LAPACK potri) and L with L L^T = M; the blocks from L (a triangular solve)
    equal A_i M^-1 A_i^T from ``inv``; None for a matrix that is not positive definite."""
    pool = random_pool(50, 3, 12, seed=31, chunk=20)
    A = pool.A
    M = sum(A[k].T @ A[k] for k in range(6))
    Minv, L = planning._factor(M)
    np.testing.assert_allclose(L @ L.T, M, rtol=0, atol=1e-12 * np.abs(M).max())
    np.testing.assert_allclose(Minv, np.linalg.inv(M), rtol=1e-10, atol=1e-12 * np.abs(Minv).max())
    np.testing.assert_array_equal(Minv, Minv.T)
    exact = A @ np.linalg.inv(M) @ A.transpose(0, 2, 1)
    for start, c, rows in pool.chunks:
        _, Q = pool.factor_blocks(rows, c, L)
        np.testing.assert_allclose(Q, exact[start : start + c], rtol=1e-9, atol=1e-12 * np.abs(exact).max())
    assert planning._factor(M - 2.0 * np.abs(M).max() * np.eye(12)) is None
    assert planning._inverse(np.diag([1.0, -1.0])) is None


def reference_pivot(A, tolerance, reference, tie):
    """Modified Gram-Schmidt with column pivoting, the plain way: the remaining columns projected
    (twice) at every step, the largest remaining norm taken, the first in order among ties."""
    A = np.array(A, dtype=float)
    remaining, chosen = list(range(A.shape[1])), []
    while remaining and len(chosen) < A.shape[0]:
        norms = np.linalg.norm(A[:, remaining], axis=0)
        best = norms.max()
        if best <= tolerance * reference:
            break
        j = remaining[int(np.flatnonzero(norms >= best * (1.0 - tie))[0])]
        q = A[:, j] / np.linalg.norm(A[:, j])
        chosen.append(j)
        remaining.remove(j)
        for _ in range(2):
            A[:, remaining] -= np.outer(q, q @ A[:, remaining])
    return chosen


@pytest.mark.parametrize("shape", [(60, 90), (120, 80), (40, 40)])
def test_identifiability_pivots_are_those_of_the_plain_gram_schmidt(shape):
    """The in-place pivoting of the identifiability analysis (issue 23: no copy of the remaining
    columns per step, compacted every few pivots) picks the columns, in the order, of the plain
    modified Gram-Schmidt: with exactly dependent columns (copies, the tie that the first in
    order must win; sums of others) and zero ones, more columns than rows and fewer."""
    rows, cols = shape
    rng = np.random.default_rng(cols)
    A = rng.standard_normal((rows, cols)) * rng.uniform(0.5, 2.0, cols)
    A[:, 7] = A[:, 3]  # a copy: tied with column 3 all the way, 3 must be taken
    A[:, 11] = -A[:, 2]
    A[:, 20] = A[:, 5] + 2.0 * A[:, 9]  # dependent on earlier columns
    A[:, 25] = 0.0
    norms = np.linalg.norm(A, axis=0)
    A = A / np.where(norms > 0, norms, 1.0)  # unit columns, as the analysis makes them
    got = _pivot(A, 1e-9, 1.0)
    expected = reference_pivot(A, 1e-9, 1.0, TIE)
    assert got == expected
    assert len(got) == min(rows, cols - 4)  # the copies, the dependent and the zero column are left out
    assert 3 in got
    assert not {7, 11, 20, 25} & set(got)


def test_one_blas_thread_sets_one_thread_and_restores_the_counts():
    """The planner and the identifiability analysis run BLAS on one thread (issue 23: the
    threads' waiting on a loaded machine); the counts are those of before after the block, also
    when it raises, and nested blocks restore the outer one's (read by threadpoolctl)."""
    import scipy.linalg  # noqa: F401  (SciPy's OpenBLAS loaded, beside NumPy's)
    from threadpoolctl import threadpool_info, threadpool_limits

    from kinerr._blas import one_blas_thread

    def counts():
        return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]

    assert counts(), "no BLAS library found in this process"

    def inside():
        with one_blas_thread():
            assert counts() == [1] * len(counts())
            with one_blas_thread():
                pass
            assert counts() == [1] * len(counts())
            raise RuntimeError("inside")

    with threadpool_limits(limits=2, user_api="blas"):
        assert set(counts()) == {2}
        with pytest.raises(RuntimeError, match="inside"):
            inside()
        assert set(counts()) == {2}


@pytest.mark.parametrize("order", ["C", "F"])
def test_add_gram_in_place(order):
    """``_add_gram``: ``S += alpha X X^T`` in the array itself (by BLAS for a C-ordered one, the plain
    way otherwise), the same numbers as the plain update."""
    rng = np.random.default_rng(12)
    S = rng.standard_normal((40, 40))
    S = np.array(S + S.T, order=order)
    X = rng.standard_normal((40, 3))
    expected = S - 2.5 * (X @ X.T)
    before = S.__array_interface__["data"][0]
    planning._add_gram(S, X, -2.5)
    assert S.__array_interface__["data"][0] == before
    np.testing.assert_allclose(S, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_calibrate_runs_on_one_blas_thread():
    """The calibration's fit (small QR and SVD) runs inside one_blas_thread, as the planner does."""
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info, threadpool_limits

    from kinerr._blas import on_one_blas_thread
    from kinerr.analysis.calibration import workflow

    def counts():
        return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]

    assert workflow.calibrate.__wrapped__.__name__ == "calibrate"  # the decorated function
    with threadpool_limits(limits=2, user_api="blas"):
        inside = on_one_blas_thread(counts)()
        assert inside == [1] * len(inside)
        assert inside
        assert set(counts()) == {2}
