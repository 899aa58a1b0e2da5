"""Optimal pose selection for calibration: an exchange algorithm on a candidate pool.

``count`` poses are chosen from a pool of ``M`` candidate poses (random within
the joint limits, or given) so as to maximise an observability criterion of
the identification Jacobian of the chosen poses (:func:`measurement_jacobian`):
position data, three rows per pose (``b = 3``), or with pose data
(``MeasurementSetup(pose=True)``), six rows per pose (``b = 6``: ``x, y, z`` in mm, then ``rx, ry, rz`` in
deg) and the three more unknowns ``t_rx, t_ry, t_rz``. The rows may be weighted
(the setup's ``sigma_mm``, ``sigma_deg``: each row divided by its sigma, as
:func:`identifiability` and :func:`identify` do) before anything else is
computed; the criterion is then that of the weighted Jacobian.

Scaling and identifiable set (both fixed once, on the whole pool)
------------------------------------------------------------------
The (weighted) Jacobian of every candidate is computed once, in one batched
call. Its identifiable columns are those :func:`identifiability` finds on the
whole pool (with the same ``pose``, ``sigma_mm`` and ``sigma_deg``)
(pivoted QR of the column-scaled pool Jacobian); the others are left out of
every design. Each identifiable column ``k`` is divided by the **fixed** scale

.. math::

    s_k = \\lVert J^{pool}_{:,k} \\rVert \\sqrt{N / M}

(``N = count``), the root mean square of the column over the pool, scaled so
that a random design of ``N`` poses has scaled columns of unit norm on average
(as :func:`identifiability` makes them for the design itself). With fixed
scaling the criterion is a function of the design alone, so exchanges are well
defined and the information matrix updates by blocks; the D-optimal design does
not depend on the scale at all, and O1 is on the scale of the O1 of
:func:`identifiability`, though not equal to it (that one scales by the
design's own column norms).

Criteria
--------
With ``A_i`` (b x r) the scaled identifiable rows of pose ``i`` and the
information matrix ``M = sum_{i in design} A_i^T A_i`` (r x r, dimensionless),

* ``"D"``: ``log det M`` (D-optimality), i.e. ``2 sum log sigma_k`` over the
  singular values of the scaled design Jacobian;
* ``"O1"``: Borm and Menq's index ``(sigma_1 ... sigma_r)^(1/r) / sqrt(bN)
  = exp(log det M / (2r)) / sqrt(bN)`` (``bN`` rows: ``3N`` for position
  data, ``6N`` for pose data).

For a given ``count`` both are increasing functions of ``log det M``, so both
choose the same poses (Sun and Hollerbach, 2008, on O1 and D-optimality); they
differ in the value reported.

Exchange (Fedorov's algorithm, in block form)
---------------------------------------------
Exchanging design pose ``j`` for candidate ``i`` changes ``M`` to
``M - A_j^T A_j + A_i^T A_i``. By the matrix determinant lemma and Woodbury's
identity, with ``D_j = A_j M^-1 A_j^T``, ``W_j = (I - D_j)^-1``,
``P_i = A_i M^-1 A_i^T`` and ``C_ij = A_i M^-1 A_j^T`` (all b x b),

.. math::

    \\frac{\\det M'}{\\det M} = \\det(I - D_j)\\,
        \\det\\big(I + P_i + C_{ij} W_j C_{ij}^T\\big)

so the gain of every (candidate, design pose) pair is a batched b x b
computation from one product ``A M^-1 A_design^T``; no r x r determinant or SVD
is recomputed per candidate. With ``b = 3`` the 3 x 3 determinants are written
out (six entries of each symmetric matrix); with ``b = 6`` the symmetric
positive definite 6 x 6 matrices are stacked and their log determinants taken
at once (``numpy.linalg.slogdet``). Each iteration makes the best exchange
(largest gain) if it increases ``log det M`` by more than ``tolerance``; the
algorithm stops when no exchange does, or after ``max_iterations`` exchanges.
The criterion never decreases. The start is a greedy sequential design or a
random one (the same one that is reported as the random comparison, so that the
planned design is never worse than it). The criterion is carried by the update
formula.

Block updates (the cost per step)
---------------------------------
Neither the greedy build-up nor the exchange inverts ``M`` or recomputes the
blocks at each step. ``M^-1``, every candidate's ``P_i = A_i M^-1 A_i^T`` and
(in the exchange) the cross blocks ``C_ij = A_i M^-1 A_j^T`` of every candidate
and design pose follow each addition or removal of a pose ``k`` by Woodbury's
identity: with ``g = M^-1 A_k^T``, ``S = I +- A_k g = L L^T`` and ``W = g L^-T``,
``M^-1 -= +- W W^T`` and ``P_i -= +- (A_i W)(A_i W)^T`` (the same for ``C_ij``),
``O(r^2 b + candidates · r b)`` per pose (the exchange: ``+ candidates · N b^2``)
instead of ``O(candidates · r^2)``. Every ``REFRESH_STEPS`` updates (and after a
removal with ``S`` near singular) the blocks are recomputed exactly from the
Cholesky factor ``M = L L^T``: ``X = L^-1 A^T`` (one triangular solve),
``P_i = X_i^T X_i``, ``C_ij = X_i^T X_j``, ``M^-1`` by LAPACK's ``potri``; this
bounds the rounding drift (below ``1e-10`` relative after 120 updates by Woodbury
alone on the 200-joint chain of issue 23). The greedy build-up starts from
the exact blocks of ``M = delta I`` (``A_i A_i^T / delta``). An exchange is an
addition followed by a removal (so that ``M`` stays positive definite in
between), made with one pass over the candidates' rows and one over the cross
blocks for both, the cross blocks of the new design pose coming from the same
product (:meth:`_Blocks.exchange`). The pairs are scored a few candidates at a
time (``_PAIR_BLOCK`` pairs), so that the temporaries of the 3 x 3 determinants
stay in the processor's cache. All of it runs with OpenBLAS on one thread
(:func:`kinerr._blas.one_blas_thread`): the
products are thin and bound by memory, and on a loaded machine the threads'
waiting made them several times slower. The
cross blocks are kept when they fit in ``CROSS_BLOCK_BYTES`` (``8 · M b^2 N``
bytes for ``M`` candidates); else they are recomputed at each exchange, one chunk
at a time (``O(candidates · r N b)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.linalg.blas
import scipy.linalg.lapack

from kinerr import _html
from kinerr._blas import one_blas_thread
from kinerr.errors import KinerrError

from .cell import CellConstraints, CellReport, cell_filter, range_limits
from .identifiability import analyse_jacobian
from .model import measurement_model
from .setup import MeasurementSetup
from .simulate import random_poses

PLAN_CRITERIA = ("O1", "D")
PLAN_STARTS = ("random", "greedy")


@dataclass(frozen=True)
class PlanOptions:
    """The criterion and the exchange algorithm of :func:`plan_poses`.

    Parameters
    ----------
    criterion : {"O1", "D"}
        ``"D"``: ``log det(S^T S)``; ``"O1"``: ``(sigma_1 ... sigma_r)^(1/r) /
        sqrt(bN)``, with ``S`` the (weighted) Jacobian of the chosen poses
        restricted to the identifiable columns and divided by the fixed column
        scale ``s_k`` (see :mod:`.planning`) and ``sigma_k`` its singular values.
    start : {"greedy", "random"}
        The initial design: a greedy sequential build-up (each step adds the
        candidate with the largest ``det(I + A_i M^-1 A_i^T)``; default), or the
        random comparison design (then ``value >= random_value`` always; a
        singular random design falls back to the greedy one).
    max_iterations : int
        Cap on the number of exchanges.
    tolerance : float
        Smallest increase of ``log det M`` accepted for an exchange.
    rank_tolerance : float
        Rank tolerance of :func:`identifiability` on the pool.
    chunk : int
        Candidates scored at once (memory ``~ 72 chunk · count`` bytes; with
        pose data ``~ 900 chunk · count`` bytes), besides the kept cross blocks
        of the exchange (``72 M · count`` bytes, ``288 M · count`` with pose
        data, for ``M`` candidates, when that is at most 256 MiB).
    decimals : int, optional
        Round every candidate pose to this many decimals of a deg (mm for a
        prismatic joint) before anything is computed, so that the chosen poses
        are the rounded ones and the criterion is theirs (``kinerr plan-poses``:
        3, i.e. 0.001 deg); a value rounded past a joint limit is rounded
        inwards instead. None (default): not rounded.

    Raises
    ------
    KinerrError
        An unknown criterion or start, decimals not a whole number from 0 to 12.
    """

    criterion: str = "O1"
    start: str = "greedy"
    max_iterations: int = 1000
    tolerance: float = 1e-10
    rank_tolerance: float = 1e-9
    chunk: int = 2000
    decimals: int | None = None

    def __post_init__(self):
        if self.criterion not in PLAN_CRITERIA:
            raise KinerrError(f"unknown criterion {self.criterion!r} (known: {', '.join(PLAN_CRITERIA)})")
        if self.start not in PLAN_STARTS:
            raise KinerrError(f"unknown start {self.start!r} (known: {', '.join(PLAN_STARTS)})")
        if self.decimals is not None and (
            isinstance(self.decimals, bool)
            or not isinstance(self.decimals, (int, np.integer))
            or not 0 <= self.decimals <= 12
        ):
            raise KinerrError(f"decimals: expected a whole number from 0 to 12, got {self.decimals!r}")


@dataclass(frozen=True)
class PosePlan:
    """Poses chosen for calibration by :func:`plan_poses`.

    Attributes
    ----------
    poses : array (count, n)
        The chosen joint coordinates, deg (revolute) or mm (prismatic).
    indices : array (count,)
        Their rows in the candidate pool ``candidates``.
    criterion : str
        ``"O1"`` or ``"D"``.
    value : float
        The criterion of the chosen poses (dimensionless; see the module).
    random_value : float
        The criterion of ``count`` random poses of the same pool and seed.
    random_poses : array (count, n)
        Those random poses, deg or mm.
    random_indices : array (count,)
    iterations : int
        Number of exchanges made.
    converged : bool
        True if no exchange improves the criterion (False: stopped at the cap).
    trace : tuple of float
        The criterion at the start and after each exchange (non-decreasing),
        from the block updates.
    start : str
        ``"random"`` or ``"greedy"``.
    identifiable : tuple of str
        The unknowns the criterion is computed on (identifiable on the pool).
    unidentifiable : tuple of str
        The other unknowns (left out).
    column_scale : array (r,)
        ``s_k`` of each identifiable column (the unit of the weighted Jacobian's
        column, e.g. mm per deg without weights); the scaled Jacobian is
        ``J[:, identifiable] / column_scale`` (``J`` weighted).
    candidates : array (M, n)
        The candidate pool, deg or mm (with cell constraints: the candidates
        that meet them; ``indices`` are rows of it).
    pose : bool
        True for pose data (six rows per pose), False for position data (three).
    cell : CellReport or None
        With cell constraints: the candidates drawn and kept, and how many
        each constraint removed (:class:`~kinerr.analysis.calibration.cell.CellReport`).
    """

    poses: np.ndarray
    indices: np.ndarray
    criterion: str
    value: float
    random_value: float
    random_poses: np.ndarray
    random_indices: np.ndarray
    iterations: int
    converged: bool
    trace: tuple
    start: str
    identifiable: tuple
    unidentifiable: tuple
    column_scale: np.ndarray
    candidates: np.ndarray = field(repr=False)
    pose: bool = False
    cell: CellReport | None = None

    def _repr_html_(self) -> str:
        """Jupyter: the criterion of the chosen poses beside that of as many random
        ones, and the chosen poses (deg or mm)."""
        rows = [[k + 1, *map(float, q)] for k, q in enumerate(self.poses)]
        header = ["pose", *(f"q{i + 1}" for i in range(self.poses.shape[1]))]
        return _html.block(
            f"{self.count} poses from {self.candidates.shape[0]} candidates, criterion {self.criterion}: "
            f"planned {self.value:g}, {self.count} random poses of the same pool {self.random_value:g}",
            _html.paragraph(
                f"{self.iterations} exchanges ({'converged' if self.converged else 'stopped at the cap'}); "
                f"identifiable unknowns: {len(self.identifiable)}"
            ),
            *([_html.paragraph("; ".join(line.strip() for line in self.cell.lines()))] if self.cell else []),
            _html.table(header, rows, units=["", *(["deg | mm"] * self.poses.shape[1])], number=_html.general),
        )

    @property
    def count(self) -> int:
        return int(self.indices.size)

    @property
    def rows_per_pose(self) -> int:
        """Measurement rows per pose: 6 for pose data, 3 for position data."""
        return 6 if self.pose else 3


def _criterion_value(logdet: float, criterion: str, r: int, count: int, rows_per_pose: int = 3) -> float:
    if criterion == "D":
        return float(logdet)
    if not math.isfinite(logdet):
        return 0.0
    return float(math.exp(logdet / (2.0 * r)) / math.sqrt(float(rows_per_pose) * count))


def _logdet(M: np.ndarray) -> float:
    sign, value = np.linalg.slogdet(M)
    return float(value) if sign > 0 else -math.inf


def _factor(M: np.ndarray):
    """``(M^-1, L)`` with ``M = L L^T`` (Cholesky; the inverse from it by LAPACK's ``potri``), or
    None if ``M`` is not positive definite."""
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return None
    lower, info = scipy.linalg.lapack.dpotri(L, lower=1)
    if info != 0:
        return None
    Minv = np.ascontiguousarray(np.tril(lower))
    Minv += np.tril(Minv, -1).T
    return Minv, L


def _inverse(M: np.ndarray) -> np.ndarray | None:
    factor = _factor(M)
    return None if factor is None else factor[0]


_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _sym_det(q, shift=1.0):
    """``det(shift · I + Q)`` of symmetric 3 x 3 matrices given by their six entries
    ``q = (q00, q11, q22, q01, q02, q12)`` (arrays of any one shape)."""
    a, b, c, d, e, f = q
    a = a + shift
    b = b + shift
    c = c + shift
    return a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e)


def _spd_logdet(Q: np.ndarray) -> np.ndarray:
    """``log det`` of a stack of symmetric positive definite matrices (..., b, b);
    ``-inf`` where a determinant is not positive (rounding)."""
    sign, value = np.linalg.slogdet(Q)
    return np.where(sign > 0, value, -np.inf)


class _Pool:
    """The scaled identifiable rows of the candidates, ``A_i`` (b x r), laid out
    for batched products: in chunks of candidates, each a (bc, r) matrix whose
    row ``a · c + i`` is row ``a`` of candidate ``i`` of the chunk."""

    def __init__(self, A: np.ndarray, chunk: int):
        self.A = A  # (M, b, r)
        self.size, self.b, self.r = A.shape
        self.chunks = []
        for start in range(0, self.size, chunk):
            block = A[start : start + chunk]
            c = block.shape[0]
            self.chunks.append((start, c, np.ascontiguousarray(block.transpose(1, 0, 2)).reshape(self.b * c, self.r)))

    def information(self, design: np.ndarray) -> np.ndarray:
        B = self.A[design].reshape(-1, self.r)
        return B.T @ B

    def factor_blocks(self, rows: np.ndarray, c: int, L: np.ndarray):
        """``X = L^-1 A^T`` of a chunk's rows (r, b c) and the blocks ``A_i M^-1 A_i^T = X_i^T X_i``
        (c, b, b) for ``M = L L^T``: half the work of :meth:`blocks` (a triangular solve)."""
        X = scipy.linalg.solve_triangular(L, rows.T, lower=True, check_finite=False)
        R = X.reshape(self.r, self.b, c).transpose(2, 1, 0)  # (c, b, r)
        return X, R @ R.transpose(0, 2, 1)

    def blocks(self, rows: np.ndarray, c: int, Minv: np.ndarray) -> np.ndarray:
        """``A_i M^-1 A_i^T`` of the ``c`` candidates of a chunk, (c, b, b)."""
        b = self.b
        G = (rows @ Minv).reshape(b, c, -1).transpose(1, 0, 2)  # (c, b, r)
        R = rows.reshape(b, c, -1).transpose(1, 2, 0)  # (c, r, b)
        return G @ R


#: Block updates between two exact recomputations of ``M^-1`` (Cholesky) and of every ``Q_c``.
REFRESH_STEPS = 100

#: Entries (candidate, design pose) scored at once by the exchange, and entries of the cross blocks
#: updated at once: blocks small enough for the temporaries to stay in the processor's cache.
_PAIR_BLOCK = 16384
_ROW_BLOCK = 65536

#: Largest size (bytes) of the cross blocks ``A_i M^-1 A_j^T`` (every candidate ``i``, design pose ``j``)
#: that the exchange keeps and updates; above it they are recomputed at each exchange, chunk by chunk.
CROSS_BLOCK_BYTES = 2**28


def _add_gram(S: np.ndarray, X: np.ndarray, alpha: float) -> None:
    """``S += alpha · X X^T`` in place (``S`` square, C-contiguous; ``X`` (r, b)): one BLAS ``gemm``
    with ``beta = 1`` on the transposed view (``X X^T`` is symmetric), no r x r temporary."""
    if S.flags.c_contiguous and S.dtype == np.float64:
        out = scipy.linalg.blas.dgemm(alpha, X, X, beta=1.0, c=S.T, trans_b=1, overwrite_c=1)
        if np.shares_memory(out, S):
            return
    S += alpha * (X @ X.T)  # not in place by BLAS: the plain way


class _Blocks:
    """``M^-1`` (r x r) and every candidate's ``Q_c = A_c M^-1 A_c^T`` (b x b), kept up to date
    by Woodbury's identity when a pose is added to or removed from the design (``O(r^2 b +
    candidates · r b)`` per pose instead of ``O(candidates · r^2)``), and recomputed exactly
    (``M^-1`` by Cholesky) every :data:`REFRESH_STEPS` updates to bound the rounding drift.

    With a ``design`` (the exchange), also the cross blocks ``C_ij = A_i M^-1 A_j^T`` of every
    candidate ``i`` and design position ``j`` (:meth:`cross_blocks`), kept the same way when they
    fit in :data:`CROSS_BLOCK_BYTES` (``O(candidates · N b^2)`` per update instead of
    ``O(candidates · r N b)`` per exchange)."""

    def __init__(
        self,
        pool: _Pool,
        M: np.ndarray,
        Minv: np.ndarray,
        Q: list | None = None,
        refresh=REFRESH_STEPS,
        design: np.ndarray | None = None,
    ):
        self.pool = pool
        self.M = np.array(M, dtype=float, order="C")  # own copies, updated in place
        self.Minv = None if Minv is None else np.array(Minv, dtype=float, order="C")
        self.refresh_steps = int(refresh)
        self.since = 0
        self.design = None if design is None else np.array(design)
        self.rows_d = None if design is None else self._design_rows()
        self.keep_cross = self.design is not None and 8 * pool.size * self.design.size * pool.b**2 <= CROSS_BLOCK_BYTES
        self.C = None
        self.Q = Q
        if Q is None and not self.refresh():  # M not positive definite: the blocks from the Minv given
            self.Q = [pool.blocks(rows, c, self.Minv) for _, c, rows in pool.chunks]
            if self.keep_cross:
                self.C = list(self._cross_chunks())

    def _design_rows(self) -> np.ndarray:
        """The design's rows as (b N, r), row ``e N + j`` = row ``e`` of design pose ``j``."""
        return self.pool.A[self.design].transpose(1, 0, 2).reshape(-1, self.pool.r)

    def _cross_chunks(self):
        Y = self.Minv @ self.rows_d.T  # (r, b N)
        for _, _, rows in self.pool.chunks:
            yield rows @ Y

    def cross_blocks(self):
        """``C_ij`` of each chunk, (b c, b N): row ``a c + i`` (the chunk's layout), column ``e N + j``,
        i.e. ``C.reshape(b, c, b, N)[a, i, e, j] = (C_ij)_ae`` (kept, or computed one chunk at a time)."""
        return self.C if self.C is not None else self._cross_chunks()

    def replace(self, j: int, i: int) -> None:
        """Design position ``j`` now holds candidate ``i`` (after :meth:`update` added it and removed
        the one it held): its cross blocks ``A_c M^-1 A_i^T`` computed anew."""
        self.design[j] = i
        N = self.design.size
        self.rows_d[j::N] = self.pool.A[i]
        if self.C is not None:
            column = self.Minv @ self.pool.A[i].T  # (r, b)
            for (_, _, rows), C in zip(self.pool.chunks, self.C):
                C[:, j::N] = rows @ column

    def exchange(self, i: int, j: int) -> bool:
        """Design position ``j`` takes candidate ``i`` instead of the pose ``k`` it held: the addition
        of ``i`` and the removal of ``k`` (:meth:`update` twice, in that order, so that ``M`` stays
        positive definite in between) and the new cross blocks (:meth:`replace`), with one pass over
        the candidates' rows and one over the cross blocks for all three: with ``W_1`` and ``W_2`` the
        factors of the addition and of the removal, ``Q_c -= (A_c W_1)(A_c W_1)^T - (A_c W_2)(A_c W_2)^T``,
        ``C_cl -= (A_c W_1)(A_l W_1)^T - (A_c W_2)(A_l W_2)^T`` and ``C_cj = A_c M^-1 A_i^T`` from the
        same product ``A_c [W_1, W_2, M^-1 A_i^T]``. False: ``M`` not positive definite."""
        pool, b = self.pool, self.pool.b
        N = self.design.size
        Ai, Ak = pool.A[i], pool.A[self.design[j]]
        _add_gram(self.M, Ai.T, 1.0)
        _add_gram(self.M, Ak.T, -1.0)
        self.since += 2
        eye = np.eye(b)
        gi = self.Minv @ Ai.T  # (r, b)
        S1 = eye + Ai @ gi
        L1 = np.linalg.cholesky(0.5 * (S1 + S1.T))  # S1 >= I
        W1 = np.linalg.solve(L1, gi.T).T
        gk = self.Minv @ Ak.T - W1 @ (W1.T @ Ak.T)  # M^-1 A_k^T after the addition
        S2 = eye - Ak @ gk
        try:
            L2 = np.linalg.cholesky(0.5 * (S2 + S2.T))
        except np.linalg.LinAlgError:
            L2 = None
        if L2 is None or self.since >= self.refresh_steps or np.diag(L2).min() < 1e-3:
            self.design[j] = i
            self.rows_d[j::N] = Ai
            return self.refresh()
        W2 = np.linalg.solve(L2, gk.T).T
        _add_gram(self.Minv, W1, -1.0)
        _add_gram(self.Minv, W2, 1.0)
        keep = self.C is not None
        V = np.concatenate([W1, W2, gi] if keep else [W1, W2], axis=1)
        if keep:
            Ud = self.rows_d @ V[:, : 2 * b]  # (b N, 2b): A_l [W_1, W_2]
            Ud[:, b:] *= -1.0
            UdT = np.ascontiguousarray(Ud.T)
            # C_cj = A_c M'^-1 A_i^T = A_c M^-1 A_i^T - (A_c W_1)(A_i W_1)^T + (A_c W_2)(A_i W_2)^T
            Vi = np.concatenate([-(Ai @ W1).T, (Ai @ W2).T, eye])  # (3b, b)
            step = max(1, _ROW_BLOCK // UdT.shape[1])
            out = np.empty((step, UdT.shape[1]))
        for k, (_, c, rows) in enumerate(pool.chunks):
            UV = rows @ V  # (b c, 2b or 3b)
            U1 = UV[:, :b].reshape(b, c, b).transpose(1, 0, 2)  # (c, b, b): A_c W_1
            U2 = UV[:, b : 2 * b].reshape(b, c, b).transpose(1, 0, 2)
            self.Q[k] = self.Q[k] - U1 @ U1.transpose(0, 2, 1) + U2 @ U2.transpose(0, 2, 1)
            if keep:
                C = self.C[k]
                U = UV[:, : 2 * b]
                for s in range(0, C.shape[0], step):
                    e = min(C.shape[0], s + step)
                    C[s:e] -= np.matmul(U[s:e], UdT, out=out[: e - s])
                C[:, j::N] = UV @ Vi
        self.design[j] = i
        self.rows_d[j::N] = Ai
        return True

    def refresh(self) -> bool:
        """``M^-1`` and every ``Q_c`` recomputed from ``M``; False if ``M`` is not positive definite."""
        factor = _factor(self.M)
        if factor is None:
            return False
        self.Minv, L = factor
        Xd = None  # L^-1 A_j^T of the design poses, (r, b N): C_ij = X_i^T Xd_j
        if self.keep_cross:
            Xd = scipy.linalg.solve_triangular(L, self.rows_d.T, lower=True, check_finite=False)
        self.Q, C = [], []
        for _, c, rows in self.pool.chunks:
            X, Q = self.pool.factor_blocks(rows, c, L)
            self.Q.append(Q)
            if Xd is not None:
                C.append(X.T @ Xd)
        self.C = C if Xd is not None else None
        self.since = 0
        return True

    def update(self, Ai: np.ndarray, sign: float) -> bool:
        """``M += sign · A_i^T A_i`` (``sign`` +1: add pose ``i``; -1: remove it), ``M^-1`` and the
        ``Q_c`` with it: ``g = M^-1 A_i^T``, ``S = I + sign · A_i g = L L^T``, ``W = g L^-T``,
        ``M^-1 -= sign · W W^T``, ``Q_c -= sign · (A_c W)(A_c W)^T``. False: ``M`` not positive definite."""
        _add_gram(self.M, Ai.T, sign)
        self.since += 1
        g = self.Minv @ Ai.T  # (r, b)
        S = np.eye(self.pool.b) + sign * (Ai @ g)
        try:
            L = np.linalg.cholesky(0.5 * (S + S.T))
        except np.linalg.LinAlgError:
            return self.refresh()
        # periodic; or a removal with S = I - A_i M^-1 A_i^T near singular (an addition has S >= I)
        if self.since >= self.refresh_steps or (sign < 0 and np.diag(L).min() < 1e-3):
            return self.refresh()
        W = np.linalg.solve(L, g.T).T  # g L^-T
        _add_gram(self.Minv, W, -sign)
        b = self.pool.b
        if self.C is not None:
            UdT = (self.rows_d @ W).T  # (b, b N): (A_j W)^T
            step = max(1, _ROW_BLOCK // UdT.shape[1])
            out = np.empty((step, UdT.shape[1]))
        for k, (_, c, rows) in enumerate(self.pool.chunks):
            UW = rows @ W  # (b c, b)
            U = UW.reshape(b, c, b).transpose(1, 0, 2)  # (c, b, b): A_c W
            self.Q[k] = self.Q[k] - sign * (U @ U.transpose(0, 2, 1))
            if self.C is not None:  # C -= sign · (A_c W)(A_j W)^T, a block of rows at a time, in place
                C = self.C[k]
                for s in range(0, C.shape[0], step):
                    e = min(C.shape[0], s + step)
                    t = np.matmul(UW[s:e], UdT, out=out[: e - s])
                    if sign > 0:
                        C[s:e] -= t
                    else:
                        C[s:e] += t
        return True


def _block_score(Q: np.ndarray, b: int) -> np.ndarray:
    """``det(I + Q_c)`` (b = 3) or its log (b = 6, the same order) of a chunk's blocks (c, b, b)."""
    if b == 3:
        return _sym_det(tuple(Q[:, a, e] for a, e in _PAIRS))
    return _spd_logdet(np.eye(b) + Q)


def _greedy(pool: _Pool, count: int, refresh: int = REFRESH_STEPS) -> np.ndarray:
    """Sequential build-up: add the candidate with the largest ``det(I + A_i M^-1 A_i^T)``,
    starting from ``M = delta I`` (a small ridge, so that the first poses are defined). The blocks
    ``A_i M^-1 A_i^T`` start exact (``A_i A_i^T / delta``) and follow each addition by :class:`_Blocks`."""
    r = pool.r
    delta = 1e-6 * float(np.einsum("iak,iak->", pool.A, pool.A)) / pool.size
    b = pool.b
    Q = []
    for _, c, rows in pool.chunks:
        R = rows.reshape(b, c, r).transpose(1, 0, 2)  # (c, b, r)
        Q.append((R @ R.transpose(0, 2, 1)) / delta)
    state = _Blocks(pool, delta * np.eye(r), np.eye(r) / delta, Q, refresh)
    chosen = np.zeros(pool.size, dtype=bool)
    design = []
    for step in range(count):
        score = np.concatenate([_block_score(q, b) for q in state.Q])
        score[chosen] = -np.inf
        i = int(np.argmax(score))
        design.append(i)
        chosen[i] = True
        if step + 1 < count:
            state.update(pool.A[i], 1.0)
    return np.array(design)


def _best_exchange(pool: _Pool, in_design: np.ndarray, state: _Blocks):
    """The best exchange ``(log gain, candidate, design position)``, ``gain = det M' / det M``
    (``-inf`` when no exchange is possible), from the blocks ``P_i`` (``state.Q``), ``D_j`` (those of
    the design poses) and ``C_ij`` (``state.cross_blocks()``) of the design ``state.design``."""
    design = state.design
    N, nb = design.size, pool.b
    eye = np.eye(nb)
    ImD = eye - np.concatenate(state.Q)[design]  # I - D_j
    removal = np.linalg.det(ImD)  # det(I - D_j) > 0 unless removing j makes M singular
    ok = removal > 1e-12
    # W_j = (I - D_j)^-1 = L_j L_j^T, so C_ij W_j C_ij^T = E_ij E_ij^T with E_ij = C_ij L_j
    W = np.linalg.inv(np.where(ok[:, None, None], ImD, eye))
    L = np.linalg.cholesky(0.5 * (W + W.transpose(0, 2, 1)))
    if nb != 3:
        log_removal = np.log(np.where(ok, removal, 1.0))
    best = (-np.inf, -1, -1)
    step = max(1, _PAIR_BLOCK // N) if nb == 3 else None
    for (start, c, _), P_chunk, C in zip(pool.chunks, state.Q, state.cross_blocks()):
        C = C.reshape(nb, c, nb, N)  # C[a, i, e, j] = (C_ij)_ae
        # the candidates a block at a time (the 3 x 3 case: the temporaries stay in cache); the first
        # largest gain in (candidate, position) order, as one argmax over the chunk would give
        for s in range(0, c, step or c):
            e = min(c, s + (step or c))
            if nb == 3:  # the 3 x 3 determinants written out; gain = det M' / det M
                Cs = C[:, s:e]
                P = tuple(P_chunk[s:e, a, f] for a, f in _PAIRS)
                E = np.empty_like(Cs)  # E[a, i, f, j] = (E_ij)_af = sum_e (C_ij)_ae (L_j)_ef
                for f in range(3):
                    np.multiply(Cs[:, :, 0, :], L[:, 0, f], out=E[:, :, f, :])
                    E[:, :, f, :] += Cs[:, :, 1, :] * L[:, 1, f]
                    E[:, :, f, :] += Cs[:, :, 2, :] * L[:, 2, f]
                q = []
                for (a, b), p in zip(_PAIRS, P):
                    q.append(E[a, :, 0] * E[b, :, 0] + E[a, :, 1] * E[b, :, 1] + E[a, :, 2] * E[b, :, 2] + p[:, None])
                gain = _sym_det(q) * removal
            else:  # stacks of b x b matrices; gain = log(det M' / det M)
                E = np.matmul(C.transpose(1, 3, 0, 2), L)  # E[i, j] = E_ij (b x b)
                Q = E @ E.transpose(0, 1, 3, 2)
                Q += (eye + P_chunk)[:, None]
                gain = _spd_logdet(Q) + log_removal
            gain[in_design[start + s : start + e]] = -np.inf
            gain[:, ~ok] = -np.inf
            flat = int(np.argmax(gain))
            value = float(gain.flat[flat])
            if value > best[0]:
                best = (value, start + s + flat // N, flat % N)
    value, i, j = best
    if nb == 3:
        value = math.log(value) if value > 0.0 else -math.inf
    return value, i, j


def _candidate_pool(mm, candidates, limits, rng) -> np.ndarray:
    """The candidate poses (M, n): ``candidates`` random ones within ``limits``, or those given (checked)."""
    n = mm.model.robot.n
    if np.ndim(candidates) == 0:
        return random_poses(mm, int(candidates), limits=limits, seed=rng)
    pool = np.array(candidates, dtype=float, ndmin=2)
    if pool.ndim != 2 or pool.shape[1] != n:
        raise KinerrError(f"candidates: expected an (M, {n}) array of poses, got shape {pool.shape}")
    if not np.all(np.isfinite(pool)):
        raise KinerrError("candidates: every joint value must be finite")
    if limits is not None:
        lim = np.asarray(limits, dtype=float)
        if lim.shape != (n, 2) or np.any(lim[:, 1] < lim[:, 0]):
            raise KinerrError(f"limits: expected an ({n}, 2) array of (lower, upper)")
        outside = np.any((pool < lim[:, 0]) | (pool > lim[:, 1]), axis=1)
        if outside.any():
            raise KinerrError(
                f"candidates: {int(outside.sum())} of {len(pool)} poses lie outside the joint limits "
                f"(first: row {int(np.argmax(outside))})"
            )
    return pool


def _default_limits(mm) -> np.ndarray:
    """+-180 deg (revolute), +-500 mm (prismatic): the limits of :func:`random_poses` when none are given."""
    half = np.where(np.array(mm.model.robot.joint_is_revolute(), dtype=bool), 180.0, 500.0)
    return np.stack([-half, half], axis=1)


def _joint_units(mm) -> list[str]:
    return ["deg" if revolute else "mm" for revolute in mm.model.robot.joint_is_revolute()]


def _rounded(pool: np.ndarray, decimals: int, bounds: np.ndarray) -> np.ndarray:
    """``pool`` rounded to ``decimals``; a value that rounding takes past ``bounds`` (n, 2) is
    rounded inwards (to the nearest rounded value within them)."""
    step = 10.0**-decimals
    lo = np.round(bounds[:, 0], decimals)
    lo = np.where(lo < bounds[:, 0], np.round(lo + step, decimals), lo)
    hi = np.round(bounds[:, 1], decimals)
    hi = np.where(hi > bounds[:, 1], np.round(hi - step, decimals), hi)
    narrow = np.flatnonzero(lo > hi)
    if narrow.size:
        i = int(narrow[0])
        raise KinerrError(
            f"q{i + 1}: no value rounded to {decimals} decimals lies within {bounds[i, 0]:g}:{bounds[i, 1]:g}"
        )
    return np.clip(np.round(pool, decimals), lo, hi)


def _too_few(report: CellReport, count: int) -> str:
    name, what, alone, _ = report.worst
    return (
        f"only {report.kept} of {report.drawn} candidate poses meet the cell constraints, fewer than the "
        f"{count} poses to choose; the {name} constraint removed the most ({alone} alone; {what}): "
        "give more candidates or loosen it"
    )


def _start_design(pool_rows: _Pool, count: int, r: int, start: str, random_design: np.ndarray):
    """The initial design, ``M^-1`` of it and the start actually used (a singular random design: greedy)."""
    used_start = start
    design = random_design.copy() if start == "random" else _greedy(pool_rows, count)
    Minv = _inverse(pool_rows.information(design))
    if Minv is None and start == "random":
        used_start = "greedy"
        design = _greedy(pool_rows, count)
        Minv = _inverse(pool_rows.information(design))
    if Minv is None:
        raise KinerrError(
            f"no design of {count} poses from these candidates identifies the {r} parameters; "
            "use more poses or more candidates"
        )
    return design, Minv, used_start


def _exchange(pool_rows: _Pool, design: np.ndarray, Minv: np.ndarray, options: PlanOptions):
    """Fedorov exchanges until none gains more than ``options.tolerance`` (or the cap): the design
    (changed in place), the ``log det M`` trace, the number of exchanges and whether it converged."""
    M = pool_rows.information(design)
    logdet = _logdet(M)
    state = _Blocks(pool_rows, M, Minv, design=design)
    in_design = np.zeros(pool_rows.size, dtype=bool)
    in_design[design] = True
    trace = [logdet]
    converged = False
    iterations = 0
    while iterations < options.max_iterations:
        log_gain, i, j = _best_exchange(pool_rows, in_design, state)
        if not log_gain > options.tolerance:
            converged = True
            break
        removed = design[j]
        in_design[removed] = False
        in_design[i] = True
        design[j] = i
        logdet += log_gain
        trace.append(logdet)
        iterations += 1
        if not state.exchange(i, j):  # add first, then remove: M stays positive definite in between
            break  # cannot happen with gain > 0; kept as a guard
    return design, trace, iterations, converged


def _generic_rank(
    mm, setup: MeasurementSetup, unknowns: int, pool_size: int, limits, errors, parameters, options
) -> int:
    """The rank random poses within ``limits`` give, when the pool has fewer rows than twice the
    ``unknowns`` (too few to show the model's rank); else 0 (the pool's rank decides)."""
    if pool_size * setup.rows_per_pose >= 2 * unknowns:
        return 0
    reference = random_poses(mm, -(-2 * unknowns // setup.rows_per_pose), limits, 0)
    plain = setup.replace(sigma_mm=None, sigma_deg=None)  # the pool's sigmas do not fit these poses
    J = plain.weighted_jacobian(mm, reference, errors, parameters)
    names, units = plain.names(mm), plain.units(mm)
    return int(analyse_jacobian(J, names, units, mm.n_errors, options.rank_tolerance, 1e-12, 1e-6).rank)


def plan_poses(
    model,
    count: int,
    candidates=1000,
    setup: MeasurementSetup | None = None,
    *,
    limits=None,
    seed=None,
    errors=None,
    parameters=None,
    options: PlanOptions | None = None,
    cell: CellConstraints | None = None,
) -> PosePlan:
    """Choose ``count`` calibration poses from a candidate pool that maximise
    an observability criterion (Fedorov exchange with block updates, :mod:`.planning`).

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
        Pass a :class:`MeasurementModel` to reuse its compiled functions.
    count : int
        Number of poses to choose; at least ``ceil(r / b)`` for ``r``
        identifiable unknowns (``b`` measurement rows per pose: 3, or 6 with
        pose data).
    candidates : int or array (M, n)
        A number of random candidate poses drawn uniformly within ``limits``
        (:func:`random_poses`), or the candidate poses themselves, deg
        (revolute) or mm (prismatic); the chosen poses are rows of it.
    setup : MeasurementSetup, optional
        ``pose`` (plan for pose data: six rows per pose, ``x, y, z`` in mm and
        ``rx, ry, rz`` in deg, and the unknowns of :func:`unknown_names` with
        ``pose=True``), ``base_frame`` (``B``, 4x4) and ``target`` (mm in
        ``{n+1}``; with pose data it may be a 4x4 target frame; (K, 3) for K
        markers, docs/concepts.md#several-targets, each planned pose seeing every
        marker: 3K rows, ``visible`` is not used) where the
        Jacobian is taken, and ``sigma_mm``, ``sigma_deg`` (mm, deg: a number
        or one per candidate pose; each row of the Jacobian is divided by its
        sigma before the identifiable set, the column scale and the criterion
        are computed). Default ``MeasurementSetup()``.
    limits : array (n, 2), optional
        Lower and upper joint limits, deg or mm; default +-180 deg (revolute),
        +-500 mm (prismatic). Candidates given as an array must lie within them.
    seed : int or numpy Generator, optional
        Seeds the candidate pool and the random design (the start, with
        ``start="random"``, and the comparison).
    errors : array (m,) or dict, optional
        The errors (deg, mm) at which the Jacobian is taken; default 0.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    options : PlanOptions, optional
        The criterion, the start, the exchange's cap and tolerances, the
        chunk size and the rounding of the poses (``decimals``); default
        ``PlanOptions()``.
    cell : CellConstraints, optional
        The constraints of the cell (joint sub-ranges, a floor, a workspace
        box, the instrument's line of sight; :mod:`.cell`): a random pool is
        drawn within the sub-ranges, then (after the rounding) every candidate
        that does not meet the constraints is removed before the exchange.
        The frames are taken at ``errors`` and ``parameters``.

    Returns
    -------
    PosePlan

    Raises
    ------
    KinerrError
        A ``count`` below 1, above the pool or too small for the identifiable
        unknowns; candidates of the wrong shape, not finite or outside the
        limits; sigmas that are not positive; no design that identifies them;
        a sub-range outside the limits; fewer than ``count`` candidates that
        meet the cell constraints (saying which constraint removed the most).
    """
    with one_blas_thread():  # thin products and factorisations, bound by memory: see kinerr._blas
        return _plan_poses(model, count, candidates, setup, limits, seed, errors, parameters, options, cell)


def _plan_poses(model, count, candidates, setup, limits, seed, errors, parameters, options, cell) -> PosePlan:
    setup = MeasurementSetup() if setup is None else setup
    if setup.visible is not None:  # a planned pose sees every marker
        setup = setup.replace(visible=None)
    options = PlanOptions() if options is None else options
    criterion = options.criterion
    mm = measurement_model(model)
    rng = np.random.default_rng(seed)
    count = int(count)
    if count < 1:
        raise KinerrError(f"count must be at least 1, got {count}")
    cell = CellConstraints() if cell is None else cell
    if not isinstance(cell, CellConstraints):
        raise KinerrError(f"cell: expected CellConstraints, got {type(cell).__name__}")
    n = mm.model.robot.n
    if limits is not None:
        limits = np.asarray(limits, dtype=float)
        if limits.shape != (n, 2) or np.any(limits[:, 1] < limits[:, 0]):
            raise KinerrError(f"limits: expected an ({n}, 2) array of (lower, upper)")
    bounds = _default_limits(mm) if limits is None else limits
    draw_limits = limits  # the random pool's: the sub-ranges, within the limits
    if cell.ranges:
        draw_limits = bounds = range_limits(cell, bounds, _joint_units(mm))
    drawn = np.ndim(candidates) == 0
    pool = _candidate_pool(mm, candidates, draw_limits if drawn else limits, rng)
    if options.decimals is not None:  # within the limits drawn from; a given pool within those it was checked against
        edges = bounds if drawn else limits if limits is not None else np.tile([-np.inf, np.inf], (n, 1))
        pool = _rounded(pool, int(options.decimals), edges)
    report = None
    if cell.applied:
        keep, report = cell_filter(mm, pool, cell, bounds, setup.target, errors, parameters)
        pool = pool[keep]
        if pool.shape[0] < count:
            raise KinerrError(_too_few(report, count))
    M_pool = pool.shape[0]
    if count > M_pool:
        raise KinerrError(f"count={count} is more than the {M_pool} candidate poses")
    pose = setup.pose
    rows_per_pose = setup.rows_per_pose
    J = setup.weighted_jacobian(mm, pool, errors, parameters)
    names, units = setup.names(mm), setup.units(mm)
    analysis = analyse_jacobian(J, names, units, mm.n_errors, options.rank_tolerance, 1e-12, 1e-6)
    mask = analysis.identifiable_mask()
    r = int(mask.sum())
    generic = _generic_rank(mm, setup, J.shape[1], M_pool, draw_limits, errors, parameters, options)
    r_needed = max(r, generic)  # one rule, whatever the pool: the parameters that random poses identify
    needed = -(-r_needed // rows_per_pose)
    if count < needed:
        raise KinerrError(
            f"count={count} poses give {rows_per_pose * count} measurement rows, fewer than the {r_needed} "
            f"identifiable parameters: at least {needed} poses are needed"
        )
    if generic > r:
        raise KinerrError(
            f"the {M_pool} candidate poses identify {r} of the {generic} parameters that random poses identify: "
            "give more candidates"
        )
    scale = analysis.column_norms[mask] * math.sqrt(count / M_pool)
    pool_rows = _Pool((J[:, mask] / scale).reshape(M_pool, rows_per_pose, r), max(1, int(options.chunk)))

    random_design = np.sort(rng.choice(M_pool, size=count, replace=False))
    random_logdet = _logdet(pool_rows.information(random_design))
    design, Minv, used_start = _start_design(pool_rows, count, r, options.start, random_design)
    design, trace, iterations, converged = _exchange(pool_rows, design, Minv, options)

    order = np.argsort(design, kind="stable")
    design = design[order]
    return PosePlan(
        poses=pool[design].copy(),
        indices=design,
        criterion=criterion,
        value=_criterion_value(trace[-1], criterion, r, count, rows_per_pose),
        random_value=_criterion_value(random_logdet, criterion, r, count, rows_per_pose),
        random_poses=pool[random_design].copy(),
        random_indices=random_design,
        iterations=iterations,
        converged=converged,
        trace=tuple(_criterion_value(v, criterion, r, count, rows_per_pose) for v in trace),
        start=used_start,
        identifiable=analysis.identifiable,
        unidentifiable=tuple(name for name, keep in zip(names, mask) if not keep),
        column_scale=scale,
        candidates=pool,
        pose=pose,
        cell=report,
    )


__all__ = ["PLAN_CRITERIA", "CellConstraints", "CellReport", "PlanOptions", "PosePlan", "plan_poses"]
