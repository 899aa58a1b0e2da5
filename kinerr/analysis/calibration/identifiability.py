"""Identifiability of the unknowns of the measurement model: rank, dependent
parameters (pivoted QR of the column-scaled Jacobian) and observability indices."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.linalg.blas

from kinerr import _html
from kinerr._blas import one_blas_thread
from kinerr.errors import KinerrError

from .model import measurement_model
from .setup import MeasurementSetup, row_weights


@dataclass(frozen=True)
class Dependency:
    """An unknown that the data cannot identify.

    ``reason`` is ``"zero"`` (its column vanishes: it does not move the
    measurements) or ``"dependent"``: its column equals
    ``sum_k coefficient_k · column_k`` over the identifiable unknowns of
    ``combination``, ``(name, coefficient)`` pairs, coefficients in the unit of
    this unknown's column ratio (e.g. mm per deg), so a change ``d`` of it has
    the same first-order effect as changes ``coefficient_k · d`` of the others.
    """

    name: str
    reason: str
    combination: tuple = ()


@dataclass(frozen=True)
class Identifiability:
    """Identifiability of the unknowns from a set of poses (position data).

    Attributes
    ----------
    names, units : tuple of str
        All unknowns (:func:`unknown_names`) and their units.
    jacobian : array (3N, m + 9)
        The identification Jacobian, interface units.
    column_norms : array (m + 9,)
        Euclidean norm of each column; the scaled Jacobian is
        ``jacobian / column_norms`` (each non-zero column scaled to unit norm).
    rank : int
        Numeric rank of the scaled Jacobian.
    tolerance : float
        Relative tolerance of the rank (see :func:`identifiability`).
    identifiable : tuple of str
        The identifiable unknowns (the first ``rank`` pivots).
    unidentifiable : tuple of Dependency
    singular_values : array (rank,)
        Of the scaled Jacobian restricted to the identifiable columns.
    condition_number : float
        ``sigma_1 / sigma_rank`` of that matrix (the observability index O3).
    O1 : float
        ``(sigma_1 ... sigma_rank)^(1/rank) / sqrt(3N)`` (Borm and Menq).
    known : tuple of str
        The unknowns given, not identified (left out of the analysis).
    """

    names: tuple
    units: tuple
    jacobian: np.ndarray = field(repr=False)
    column_norms: np.ndarray
    rank: int
    tolerance: float
    identifiable: tuple
    unidentifiable: tuple
    singular_values: np.ndarray
    condition_number: float
    O1: float
    known: tuple = ()

    def _repr_html_(self) -> str:
        """Jupyter: the rank, the observability indices, the identifiable unknowns,
        and each other one with why (a zero column, or the combination it depends on)."""
        rows = []
        for d in self.unidentifiable:
            if d.reason == "zero":
                why = "does not move the measurements (zero column)"
            else:
                why = "column = " + (" + ".join(f"{coef:.6g}·{other}" for other, coef in d.combination) or "0")
            rows.append([d.name, d.reason, why])
        return _html.block(
            f"identifiability: rank {self.rank} of {len(self.names)} unknowns, condition number (O3) "
            f"{self.condition_number:g}, O1 {self.O1:g}",
            _html.paragraph("identifiable: " + (", ".join(self.identifiable) or "none")),
            _html.table(["not identifiable", "reason", "dependence"], rows),
            notes=["fixed at 0 by calibrate; a coefficient is in the unit of the column ratio (e.g. mm per deg)"],
        )

    @property
    def O3(self) -> float:
        """The condition number (observability index O3)."""
        return self.condition_number

    @property
    def dependent(self) -> dict:
        """``{name: {other: coefficient}}`` of every dependent unknown."""
        return {d.name: dict(d.combination) for d in self.unidentifiable if d.reason == "dependent"}

    @property
    def zero(self) -> tuple:
        """Names of the unknowns whose column is zero."""
        return tuple(d.name for d in self.unidentifiable if d.reason == "zero")

    def identifiable_mask(self) -> np.ndarray:
        keep = set(self.identifiable)
        return np.array([name in keep for name in self.names])


#: Columns whose remaining norms are within this relative amount of the largest count as tied;
#: the first of them in model order is taken, so that exactly dependent columns (dd2 and dd3 of
#: parallel joints, ...) are split the same way wherever the model is linearised.
TIE = 1e-8


#: Pivots between two compactions of the working copy in :func:`_pivot` (the chosen columns dropped).
_COMPACT = 32


def _pivot(A: np.ndarray, tolerance: float, reference: float) -> list[int]:
    """Columns of ``A`` kept by a pivoted QR (modified Gram-Schmidt, each step taking the column
    of largest remaining norm, the first in order among ties): the pivots with ``|R_kk| >
    tolerance · reference``, in the order chosen.

    The columns are worked on as the rows of a contiguous copy, projected in place (one ``gemv``
    and one rank-one ``ger`` per projection, no copies per step), the chosen ones dropped every
    :data:`_COMPACT` pivots."""
    A = np.asarray(A, dtype=float)
    T = np.array(A.T, order="C")  # (columns, rows): row k is the remaining part of column index[k]
    index = np.arange(T.shape[0])  # increasing: the first tied row is the first tied column
    alive = np.ones(T.shape[0], dtype=bool)
    chosen = []
    while alive.any() and len(chosen) < A.shape[0]:
        norms = np.sqrt(np.einsum("ij,ij->i", T, T))
        norms[~alive] = -1.0
        best = float(norms.max())
        if best <= tolerance * reference:
            break
        k = int(np.flatnonzero(norms >= best * (1.0 - TIE))[0])
        q = T[k] / np.linalg.norm(T[k])
        chosen.append(int(index[k]))
        alive[k] = False
        for _ in range(2):  # twice, for orthogonality to rounding level
            scipy.linalg.blas.dger(-1.0, q, T @ q, a=T.T, overwrite_a=True)  # T -= (T q) q^T, in place
        if len(chosen) % _COMPACT == 0:
            T, index, alive = np.ascontiguousarray(T[alive]), index[alive], alive[alive]
    return chosen


def analyse_jacobian(
    J: np.ndarray, names, units, m: int, tolerance: float, zero_tolerance: float, coefficient_tolerance: float, known=()
) -> Identifiability:
    """The identifiability analysis of an identification Jacobian (the method of :func:`identifiability`).

    Parameters
    ----------
    J : array (rows, k)
        The (weighted) identification Jacobian, its columns the unknowns ``names``.
    names, units : sequence of str
        The unknowns and their units (deg or mm).
    m : int
        The first ``m`` columns are errors; the others (the instrument frame and the target) are
        pivoted first.
    tolerance, zero_tolerance, coefficient_tolerance : float
        As in :func:`identifiability`.
    known : sequence of str
        Unknowns left out of the analysis (given, not identified).

    Returns
    -------
    Identifiability

    Raises
    ------
    KinerrError
        A ``known`` name that is not one of ``names``.
    """
    with one_blas_thread():  # QR, pivoting and SVD: see kinerr._blas
        return _analysis(J, names, units, m, tolerance, zero_tolerance, coefficient_tolerance, known)


def _analysis(J, names, units, m, tolerance, zero_tolerance, coefficient_tolerance, known) -> Identifiability:
    norms = np.linalg.norm(J, axis=0)
    zero = norms <= zero_tolerance * max(norms.max(), 1e-300)
    scale = np.where(zero, 1.0, norms)
    S = J / scale
    if S.shape[0] > S.shape[1]:
        # Everything below (pivots, projections, R factors, singular values) is unchanged when S is
        # multiplied on the left by an orthogonal matrix: work on the square R of S = Q R, which is
        # as small as the number of unknowns, whatever the number of measurements.
        S = np.linalg.qr(S, mode="r")
    unknown_names = sorted(set(known) - set(names))
    if unknown_names:
        raise KinerrError(f"known: {unknown_names[0]!r} is not an unknown (unknowns: {', '.join(names)})")
    given = np.array([name in set(known) for name in names])  # known: not unknowns at all
    zero &= ~given
    frame = [c for c in range(m, J.shape[1]) if not zero[c] and not given[c]]
    errs = [c for c in range(m) if not zero[c] and not given[c]]
    # The instrument frame and the target are always fitted: pivot among their
    # columns first, then among the error columns, made orthogonal to them.
    reference = 1.0  # unit columns: the largest diagonal of a pivoted QR is 1
    kept_frame = [frame[k] for k in _pivot(S[:, frame], tolerance, reference)]
    if kept_frame:
        Q, _ = np.linalg.qr(S[:, kept_frame])
        rest = S[:, errs] - Q @ (Q.T @ S[:, errs])
    else:
        rest = S[:, errs]
    kept_errors = [errs[k] for k in _pivot(rest, tolerance, reference)]
    identifiable = sorted(kept_errors + kept_frame)
    dependent = [c for c in range(J.shape[1]) if not zero[c] and not given[c] and c not in identifiable]
    order = identifiable + dependent
    r = len(identifiable)
    R = scipy.linalg.qr(S[:, order], mode="r")[0]
    out = []
    if dependent:
        X = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r : len(order)])
    for k, c in enumerate(dependent):
        combination = []
        for i, a in enumerate(identifiable):
            x = X[i, k]
            if abs(x) > coefficient_tolerance:
                combination.append((names[a], float(x * norms[c] / norms[a])))
        out.append((c, Dependency(names[c], "dependent", tuple(combination))))
    out += [(c, Dependency(names[c], "zero")) for c in range(J.shape[1]) if zero[c]]
    out.sort(key=lambda item: item[0])
    sigma = np.linalg.svd(S[:, identifiable], compute_uv=False) if r else np.zeros(0)
    condition = float(sigma[0] / sigma[-1]) if r else math.inf
    O1 = float(np.exp(np.mean(np.log(sigma))) / math.sqrt(J.shape[0])) if r else 0.0
    return Identifiability(
        names=tuple(names),
        units=tuple(units),
        jacobian=J,
        column_norms=norms,
        rank=r,
        tolerance=tolerance,
        identifiable=tuple(names[c] for c in identifiable),
        unidentifiable=tuple(d for _, d in out),
        singular_values=sigma,
        condition_number=condition,
        O1=O1,
        known=tuple(name for name in names if name in set(known)),
    )


def identifiability(
    model,
    q_poses,
    setup: MeasurementSetup | None = None,
    *,
    errors=None,
    parameters=None,
    tolerance: float = 1e-9,
    zero_tolerance: float = 1e-12,
    coefficient_tolerance: float = 1e-6,
) -> Identifiability:
    """Which unknowns position (or pose) data at ``q_poses`` can identify, and how well.

    The identification Jacobian ``J`` (:func:`measurement_jacobian`, at
    ``errors``, ``B = base_frame``, ``t = target``) is column-scaled: every
    column with norm above ``zero_tolerance`` times the largest is divided by
    its norm (unit columns, so units do not matter); the others are **zero**
    columns. Among the scaled columns a pivoted QR
    (``scipy.linalg.qr(..., pivoting=True)``) picks the identifiable set, first
    among the nine ``B`` and ``t`` columns (they are always fitted), then among
    the error columns made orthogonal to the chosen ones: a pivot is kept when
    ``|R_kk| > tolerance`` (columns have unit norm); the number kept is the
    numeric rank. Each other unknown is **dependent**: with ``R11`` and ``R12``
    the blocks of the QR of ``[identifiable, dependent]``, ``R11 x = R12`` gives
    its column as a combination of identifiable ones (coefficients of the scaled
    columns above ``coefficient_tolerance`` are reported, converted to the
    unscaled ones), as in Khalil and Gautier's grouping of parameters.

    Observability indices of the scaled Jacobian restricted to the identifiable
    columns, singular values ``sigma_1 >= ... >= sigma_r``:
    ``O1 = (sigma_1 ... sigma_r)^(1/r) / sqrt(rows)`` (Borm and Menq) and
    ``O3 = sigma_1 / sigma_r``, the condition number.

    The result depends on the target: with ``t = 0`` rotations about axes
    through the target point do not move it.

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    q_poses : array (N, n)
        Joint coordinates, deg (revolute) or mm (prismatic).
    setup : MeasurementSetup, optional
        Where the Jacobian is taken and how its rows count: ``base_frame`` (``B``,
        instrument frame from ``{0}``, default identity), ``target`` (``t`` in
        ``{n+1}``, mm, default 0; with ``pose`` it may be a 4x4 target frame),
        ``pose`` (pose data: six rows per pose and the three more unknowns
        ``t_rx, t_ry, t_rz``, :func:`measurement_jacobian` with ``pose=True``),
        ``sigma_mm`` and ``sigma_deg`` (mm, deg; each row divided by its sigma
        as :func:`identify` does, ``jacobian`` is then the weighted one) and
        ``base_frame_known`` / ``target_known``: known unknowns are left out of
        the analysis, so the errors they would absorb can become identifiable.
        Default ``MeasurementSetup()``.
    errors : array (m,) or dict, optional
        The errors (deg, mm) at which the Jacobian is taken; default 0.
    parameters : array (p,), optional
        Nominal parameters in the robot's order; default the robot's.
    tolerance, zero_tolerance, coefficient_tolerance : float
        The rank tolerance (of ``|R_kk|``, unit columns), the relative norm below
        which a column is zero, and the smallest reported coefficient.

    Returns
    -------
    Identifiability

    Raises
    ------
    KinerrError
        Poses of the wrong shape, sigmas that are not positive (one number or one
        per pose), unknown error names.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> from kinerr.analysis.calibration import MeasurementSetup, random_poses
    >>> model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    >>> a = identifiability(model, random_poses(model, 50, seed=1), MeasurementSetup(target=[10, 20, 30]))
    >>> a.rank, sorted(a.dependent)
    (15, ['dl0', 'dl4', 'dq1', 'dq5'])
    >>> {k: round(v, 9) for k, v in a.dependent["dl0"].items()}
    {'B_tz': 1.0}
    """
    setup = MeasurementSetup() if setup is None else setup
    mm = measurement_model(model)
    J = setup.weighted_jacobian(mm, q_poses, errors, parameters)
    return analyse_jacobian(
        J, setup.names(mm), setup.units(mm), mm.n_errors, tolerance, zero_tolerance, coefficient_tolerance, setup.known
    )


__all__ = ["Dependency", "Identifiability", "analyse_jacobian", "identifiability", "row_weights"]
