"""Identifiability of the unknowns of the measurement model: rank, dependent
parameters (pivoted QR of the column-scaled Jacobian) and observability indices."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from kinerr import _html
from kinerr.errors import KinerrError

from .model import measurement_jacobian, measurement_model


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


def _pivot(A: np.ndarray, tolerance: float, reference: float) -> list[int]:
    """Columns of ``A`` kept by a pivoted QR (modified Gram-Schmidt, each step taking the column
    of largest remaining norm, the first in order among ties): the pivots with ``|R_kk| >
    tolerance · reference``, in the order chosen."""
    A = np.array(A, dtype=float)
    remaining = list(range(A.shape[1]))
    chosen = []
    while remaining and len(chosen) < A.shape[0]:
        norms = np.linalg.norm(A[:, remaining], axis=0)
        best = float(norms.max())
        if best <= tolerance * reference:
            break
        j = remaining[int(np.flatnonzero(norms >= best * (1.0 - TIE))[0])]
        q = A[:, j] / np.linalg.norm(A[:, j])
        chosen.append(j)
        remaining.remove(j)
        for _ in range(2):  # twice, for orthogonality to rounding level
            A[:, remaining] -= np.outer(q, q @ A[:, remaining])
    return chosen


def _analyse(
    J: np.ndarray, names, units, m: int, tolerance: float, zero_tolerance: float, coefficient_tolerance: float, known=()
):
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
    errors=None,
    base_frame=None,
    target=None,
    tolerance: float = 1e-9,
    zero_tolerance: float = 1e-12,
    coefficient_tolerance: float = 1e-6,
    parameters=None,
    pose: bool = False,
    sigma_mm=None,
    sigma_deg=None,
    known=(),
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

    ``known`` names unknowns that are given, not identified (e.g. the six
    ``B_*`` when the instrument frame is known): they are left out of the
    analysis, so the errors they would absorb can become identifiable.

    With ``pose``: pose data, six rows per pose and the three more unknowns
    ``t_rx, t_ry, t_rz`` (:func:`measurement_jacobian` with ``pose=True``;
    ``target`` may be a 4x4 frame). ``sigma_mm`` and ``sigma_deg`` (a number
    or one per pose, shape (N,)) weight the rows as :func:`identify` does
    (rows divided by them; ``jacobian`` is then the weighted one); default 1.

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> from kinerr.analysis.calibration import random_poses
    >>> model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    >>> a = identifiability(model, random_poses(model, 50, seed=1), target=[10, 20, 30])
    >>> a.rank, sorted(a.dependent)
    (15, ['dl0', 'dl4', 'dq1', 'dq5'])
    >>> {k: round(v, 9) for k, v in a.dependent["dl0"].items()}
    {'B_tz': 1.0}
    """
    mm = measurement_model(model)
    J = measurement_jacobian(mm, q_poses, errors, base_frame, target, parameters=parameters, pose=pose)
    weights = row_weights(J.shape[0] // (6 if pose else 3), pose, sigma_mm, sigma_deg)
    if weights is not None:
        J = J * weights[:, None]
    names, units = (mm.pose_names, mm.pose_units) if pose else (mm.names, mm.units)
    return _analyse(J, names, units, mm.n_errors, tolerance, zero_tolerance, coefficient_tolerance, known)


def _sigma(value, count: int, label: str) -> np.ndarray:
    sigma = np.asarray(value, dtype=float)
    sigma = np.full(count, float(sigma)) if sigma.ndim == 0 else sigma.reshape(-1)
    if sigma.shape != (count,) or not np.all(np.isfinite(sigma)) or np.any(sigma <= 0.0):
        raise KinerrError(f"{label}: expected a positive number or {count} positive values (one per pose)")
    return sigma


def row_weights(count: int, pose: bool, sigma_mm=None, sigma_deg=None):
    """Row weights ``1 / sigma`` of the residuals of ``count`` poses, (3N,) or (6N,),
    or None when both sigmas are None (unit weights).

    Rows per pose: ``x, y, z`` weighted by ``1 / sigma_mm`` and, with ``pose``,
    ``rx, ry, rz`` by ``1 / sigma_deg``; each a number or one value per pose (N,),
    in mm and deg (a missing one is 1).
    """
    if sigma_mm is None and sigma_deg is None:
        return None
    s_mm = _sigma(1.0 if sigma_mm is None else sigma_mm, count, "sigma_mm")
    if not pose:
        return np.repeat(1.0 / s_mm, 3)
    s_deg = _sigma(1.0 if sigma_deg is None else sigma_deg, count, "sigma_deg")
    return np.hstack([np.repeat(1.0 / s_mm[:, None], 3, 1), np.repeat(1.0 / s_deg[:, None], 3, 1)]).reshape(-1)


__all__ = ["Dependency", "Identifiability", "identifiability", "row_weights"]
