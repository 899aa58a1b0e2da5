"""Model selection: which errors to fit, chosen by k-fold cross-validation on the fit set.

The candidates are nested sets of errors: registration only (none), the errors in the order of
their scaled sensitivity (the order in which the pivoted QR of the unit-column Jacobian picks
them, :func:`sensitivity_order`) cut at a quarter, a half and three quarters of the plausible set,
the plausible set (the identifiable errors but the poorly identified ones,
:func:`~kinerr.analysis.calibration.trust.trusted_fit`), and every identifiable error when that
differs. Each candidate is fitted :data:`FOLDS` times (weighted linear least squares of the
position residuals linearised at the checked fit's solution: one Gauss-Newton step, the errors
left out set to 0), each time without one fold of the rows, and scored by the RMS residual
distance (mm) of the rows left out, predicted with that fit's errors, instrument frame and
target. The candidate of least cross-validated RMS is chosen. The cost: one Jacobian and at most
``6 x FOLDS`` small linear solves, then one more nonlinear fit when a smaller set is chosen.
"""

from __future__ import annotations

import numpy as np

from kinerr.errors import KinerrError

from . import trust
from .identifiability import _pivot
from .model import measurement_jacobian

#: The number of folds of the cross-validation.
FOLDS = 5
#: The default model selection (``select=None``) is cross-validation from this many rows of the fit set.
SELECT_MIN_ROWS = 2 * FOLDS
#: The fractions of the plausible set on the sensitivity path.
PATH_FRACTIONS = (0.25, 0.5, 0.75)


def sensitivity_order(analysis, m: int) -> list[str]:
    """The identifiable errors of ``analysis`` in the order a pivoted QR of the unit columns picks
    them (largest remaining scaled column first), after the identifiable frame and target columns."""
    J, norms = analysis.jacobian, analysis.column_norms
    names = analysis.names
    keep = set(analysis.identifiable)
    S = J / np.where(norms > 0, norms, 1.0)
    frame = [c for c in range(m, len(names)) if names[c] in keep]
    errs = [c for c in range(m) if names[c] in keep]
    if frame:
        Q, _ = np.linalg.qr(S[:, frame])
        rest = S[:, errs] - Q @ (Q.T @ S[:, errs])
    else:
        rest = S[:, errs]
    order = [errs[k] for k in _pivot(rest, analysis.tolerance, 1.0)]
    order += [c for c in errs if c not in order]
    return [names[c] for c in order]


class _Linearised:
    """The position residuals of the fit set linearised at the checked fit's solution:
    ``r(x + d) = r0 + J d`` (mm), rows weighted by ``1 / sigma`` for the fits."""

    def __init__(self, mm, fit, setup, c):
        self.m = mm.n_errors
        J = measurement_jacobian(mm, fit.q, c.errors, c.base_frame, c.target)
        self.J = J.reshape(len(fit), 3, -1)
        self.r0 = (-np.asarray(c.residuals)).reshape(len(fit), 3)  # predicted - measured
        sigma = np.ones(len(fit)) if fit.sigma is None else np.asarray(fit.sigma, dtype=float)
        self.w = 1.0 / sigma
        self.x = np.asarray(c.values[: self.J.shape[2]], dtype=float)
        names = mm.names
        self.frame = [k for k in range(self.m, len(names)) if names[k] not in set(setup.known)]
        self.names = names

    def cv_rms(self, errors, fitted_errors, folds: int) -> float:
        """The cross-validated RMS (mm) of fitting the frame and ``errors`` (the other fitted errors at 0)."""
        index = {name: k for k, name in enumerate(self.names)}
        free = self.frame + [index[name] for name in errors]
        dropped = [index[name] for name in fitted_errors if name not in set(errors)]
        base = self.r0 - self.J[:, :, dropped] @ self.x[dropped]  # the dropped errors set to 0
        n = base.shape[0]
        order = np.random.default_rng(0).permutation(n)
        squared = 0.0
        for part in np.array_split(order, folds):
            train = np.setdiff1d(order, part)
            predicted = base[part]
            if free:  # nothing to fit when the frames are known and no error is
                w = np.repeat(self.w[train], 3)
                A = self.J[train][:, :, free].reshape(-1, len(free)) * w[:, None]
                delta = np.linalg.lstsq(A, -base[train].reshape(-1) * w, rcond=None)[0]
                predicted = predicted + self.J[part][:, :, free] @ delta
            squared += float(np.sum(predicted**2))
        return float(np.sqrt(squared / n))


def candidates(order: list[str], plausible: list[str], identifiable: list[str]) -> list[tuple[str, tuple]]:
    """The candidate sets ``(name, errors)`` (errors None for registration only), nested, no repeats."""
    path = [name for name in order if name in set(plausible)]
    out = [("registration only", None)]
    seen = set()
    for fraction in PATH_FRACTIONS:
        k = round(fraction * len(path))
        if 0 < k < len(path) and k not in seen:
            seen.add(k)
            out.append((f"first {k} by sensitivity", tuple(path[:k])))
    out.append(("plausible set", tuple(path)))
    if set(identifiable) != set(path):
        out.append(("every identifiable error", tuple(name for name in order if name in set(identifiable))))
    return out


def check_select(select, rows: int, folds: int = FOLDS) -> str:
    """``select`` checked (``"cv"``, ``"none"``, or None: ``"cv"`` from :data:`SELECT_MIN_ROWS` rows).

    Raises
    ------
    KinerrError
        Another value, or ``"cv"`` with fewer rows than folds.
    """
    if select not in (None, "cv", "none"):
        raise KinerrError(f"--select: expected cv or none, got {select!r}")
    if select is None:
        return "cv" if rows >= SELECT_MIN_ROWS else "none"
    if select == "cv" and rows < folds:
        raise KinerrError(
            f"--select cv: {rows} rows in the fit set, fewer than the {folds} folds of the cross-validation "
            "(use --select none)"
        )
    return select


def select_errors(mm, fit, setup, full, folds: int = FOLDS):
    """Choose the errors to fit by ``folds``-fold cross-validation (module docstring).

    Parameters
    ----------
    mm : MeasurementModel
    fit : Measurements
        The fit set (rows are split into folds, seeded, the same for every candidate).
    setup : MeasurementSetup
        The setup of the fits (its known frames are not refitted).
    full : TrustedFit
        The checked fit of every identifiable error on the whole fit set.
    folds : int

    Returns
    -------
    chosen : tuple of str
        The errors to fit.
    selection : dict
        ``method``, ``folds``, ``chosen`` (the candidate's name), ``errors`` and ``candidates``
        (``name``, ``errors``, ``cv_rms_mm``).

    Raises
    ------
    KinerrError
        Fewer rows than folds.
    """
    check_select("cv", len(fit), folds)
    c = full.calibration
    m = len(c.errors)
    analysis = c.identifiability
    error_names = set(c.names[:m])
    order = sensitivity_order(analysis, m)
    plausible = [name for name in c.fitted if name in error_names]
    identifiable = [name for name in analysis.identifiable if name in error_names]
    linear = _Linearised(mm, fit, setup, c)
    rows = []
    for name, errors in candidates(order, plausible, identifiable):
        rms = linear.cv_rms(errors or (), plausible, folds)
        rows.append({"name": name, "errors": list(errors or ()), "cv_rms_mm": rms})
    best = min(rows, key=lambda r: r["cv_rms_mm"])
    selection = {"method": "cv", "folds": folds, "chosen": best["name"], "errors": best["errors"], "candidates": rows}
    return tuple(best["errors"]), selection


def refit_selected(mm, fit, fit_setup, trusted, select, plausibility, plain):
    """The model selection of :func:`~kinerr.analysis.calibration.calibrate` (``select`` ``"cv"`` or
    ``"none"``): the checked fit (:func:`~kinerr.analysis.calibration.trust.trusted_fit` with the
    fitter ``plain``) of the chosen errors, the selection's record (None without one) and the
    errors not chosen."""
    if select == "none":
        return trusted, None, ()
    chosen, record = select_errors(mm, fit, fit_setup, trusted)
    fitted = set(trusted.calibration.fitted)
    not_selected = tuple(
        name for name in trusted.calibration.names[: mm.n_errors] if name in fitted and name not in chosen
    )
    if not not_selected:
        return trusted, record, ()
    why = "not chosen by cross-validation (see the selection): fixed at 0"
    hold = dict(trusted.held) | dict.fromkeys(not_selected, why)
    again = trust.trusted_fit(mm, fit.q, fit_setup, plain, plausibility, tuple(hold.items()))
    return again, record, not_selected


__all__ = [
    "FOLDS",
    "PATH_FRACTIONS",
    "SELECT_MIN_ROWS",
    "candidates",
    "check_select",
    "refit_selected",
    "select_errors",
    "sensitivity_order",
]
