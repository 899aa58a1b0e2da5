"""The whole calibration of a robot from a measurement file, as ``kinerr calibrate`` runs it.

1. The measurements are split into a fit set and a held-out set (a random
   fraction, seeded, or a separate validation file).
2. A first estimate of the instrument frame ``B`` and the target ``t`` by
   point-set registration (Kabsch) of the nominal robot's flange path on the
   measured points, alternating with the linear least-squares ``t``.
3. **Registration only**: the nominal geometry with ``B`` and ``t`` fitted,
   the baseline before calibration.
4. **Calibration**: the identifiable errors with ``B`` and ``t``
   (:func:`~kinerr.analysis.calibration.identify`); dependent errors stay at 0.
   With a robust loss the residual scale is estimated from a first fit and the
   fit repeated with it.
5. RMS and largest position residual of both fits on the fit set and on the
   held-out set; rows whose residual distance exceeds :data:`OUTLIER_FACTOR`
   times the median distance (and 1 µm) are listed as outliers (data rows
   of the measurement file, 1-based, the header not counted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from kinerr._blas import on_one_blas_thread
from kinerr.errors import KinerrError
from kinerr.units import DEG

from . import distance_fit as _distance_fit
from . import selection as _selection
from . import trust
from .identifiability import identifiability
from .identify import Calibration, FitOptions, identify, register, row_distances
from .measurements import Measurements
from .model import (
    MeasurementModel,
    frame_matrix,
    marker_points,
    measurement_model,
    predict,
    rotation_exp_rows,
    rotation_log,
)
from .result import CalibrationRun

# the outlier rule of the summary (OUTLIER_FACTOR times the median residual distance, and
# OUTLIER_FLOOR_MM): defined with the model selection, which does not score these rows
from .selection import OUTLIER_FACTOR, OUTLIER_FLOOR_MM
from .setup import MeasurementSetup
from .simulate import random_poses

#: Rounds of re-estimating a robust loss's residual scale from its own fit.
ROBUST_SCALE_ROUNDS = 5
#: Random poses used to find how many unknowns the robot's data can identify at best.
GENERIC_POSES = 60


def _kabsch(points: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """The rigid transform ``B`` (4x4) minimising ``|B points - measured|``."""
    a, b = points.mean(axis=0), measured.mean(axis=0)
    H = (points - a).T @ (measured - b)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0])
    R = Vt.T @ D @ U.T
    B = np.eye(4)
    B[:3, :3], B[:3, 3] = R, b - R @ a
    return B


def initial_frames(
    model, q, measured, iterations: int = 10, base_frame=None, target=None
) -> tuple[np.ndarray, np.ndarray]:
    """First estimates of ``B`` (4x4) and ``t`` (mm) from the nominal robot.

    Alternates the registration of ``p_i + R_i t`` on the measured points
    (Kabsch) with the linear least squares of ``t`` given ``B``, from ``t = 0``;
    a ``base_frame`` or ``target`` given is kept as it is.

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    q : array (N, n)
        Joint coordinates, deg or mm.
    measured : array (N, 3)
        Measured target positions, mm, instrument frame.
    iterations : int
        Rounds of the alternation.
    base_frame : array (4, 4), optional
        ``B`` (instrument frame from ``{0}``) when known.
    target : array (3,), optional
        ``t`` in ``{n+1}`` (mm) when known.

    Returns
    -------
    B : array (4, 4)
    t : array (3,), mm, in ``{n+1}``

    Raises
    ------
    KinerrError
        Joint coordinates of the wrong shape.
    """
    mm = measurement_model(model)
    p, R, _, _ = mm.robot_terms(np.atleast_2d(q))
    if np.ndim(measured) == 3:  # several markers (N, K, 3), NaN where not seen
        return _initial_marker_frames(p, R, np.asarray(measured, dtype=float), iterations, base_frame, target)
    t = np.zeros(3) if target is None else np.asarray(target, dtype=float)
    B = np.eye(4) if base_frame is None else np.asarray(base_frame, dtype=float)
    for _ in range(iterations if base_frame is None or target is None else 0):
        if base_frame is None:
            B = _kabsch(p + R @ t, measured)
        if target is None:
            A = np.einsum("ij,njk->nik", B[:3, :3], R).reshape(-1, 3)
            rhs = (measured - B[:3, 3] - p @ B[:3, :3].T).reshape(-1)
            t = np.linalg.lstsq(A, rhs, rcond=None)[0]
    return B, t


def _initial_marker_frames(p, R, measured, iterations: int, base_frame, target):
    """:func:`initial_frames` of several markers: the registration of ``p_i + R_i t_k`` on the
    markers seen (Kabsch), alternating with the linear least squares of each ``t_k`` given ``B``
    from its rows seen, from every ``t_k = 0``; ``B`` (4, 4) and the markers (K, 3)."""
    K = measured.shape[1]
    seen = np.isfinite(measured).all(axis=2)
    T = np.zeros((K, 3)) if target is None else marker_points(target, K).copy()
    B = np.eye(4) if base_frame is None else np.asarray(base_frame, dtype=float)
    for _ in range(iterations if base_frame is None or target is None else 0):
        if base_frame is None:
            points = p[:, None, :] + np.einsum("nij,kj->nki", R, T)
            B = _kabsch(points[seen], measured[seen])
        if target is None:
            for k in range(K):
                rows = seen[:, k]
                A = np.einsum("ij,njk->nik", B[:3, :3], R[rows]).reshape(-1, 3)
                rhs = (measured[rows, k] - B[:3, 3] - p[rows] @ B[:3, :3].T).reshape(-1)
                T[k] = np.linalg.lstsq(A, rhs, rcond=None)[0]
    return B, T


def _residual_distances(mm: MeasurementModel, data: Measurements, fit: Calibration, errors) -> np.ndarray:
    predicted = predict(mm, data.q, errors, fit.base_frame, fit.target)
    if data.markers > 1:  # a row's distance: the RMS of its seen markers' (docs/concepts.md#several-targets)
        return row_distances(data.position - predicted)
    return np.linalg.norm(predicted - data.position, axis=1)


def _orientation_angles(mm: MeasurementModel, data: Measurements, fit: Calibration, errors) -> np.ndarray:
    """Pose data: the angle (deg) of ``R_pred^T R_meas`` of every pose, the length of its
    orientation residual ``log(R_pred^T R_meas)`` (as the saved ``orientation_residuals``)."""
    predicted = predict(mm, data.q, errors, fit.base_frame, fit.target_frame, pose=True)
    relative = np.transpose(predicted[:, :3, :3], (0, 2, 1)) @ _rotations(data)
    return np.linalg.norm(rotation_log(relative), axis=1) / DEG


def _rotations(data: Measurements) -> np.ndarray:
    """The measured orientations of pose data as rotation matrices (N, 3, 3)."""
    return rotation_exp_rows(data.rotation * DEG)


def _robust_scale(residuals: np.ndarray) -> float:
    return max(2.5 * 1.4826 * float(np.median(np.abs(residuals))), 1e-6)


def _rms(d: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(d**2))) if d.size else None


def split(data: Measurements, holdout: float, seed) -> tuple[Measurements, Measurements]:
    """A random ``holdout`` fraction of the rows held out (at least one row when the fraction > 0).

    Parameters
    ----------
    data : Measurements
    holdout : float
        The fraction held out, in [0, 1).
    seed : int or numpy Generator
        Seeds the random permutation of the rows.

    Returns
    -------
    fit, held : Measurements
        The rows fitted and the rows held out, each in file order.

    Raises
    ------
    KinerrError
        A fraction outside [0, 1).
    """
    if not 0.0 <= holdout < 1.0:
        raise KinerrError(f"--holdout: expected a fraction in [0, 1), got {holdout:g}")
    n = len(data)
    count = 0 if holdout == 0 else max(1, round(holdout * n))
    order = np.random.default_rng(seed).permutation(n)
    return data.subset(np.sort(order[count:])), data.subset(np.sort(order[:count]))


def pose_limits(robot) -> np.ndarray:
    """The robot's joint limits (n, 2), deg or mm, with +-180 deg (revolute) or
    +-500 mm (prismatic) where a joint has none: the range random poses are drawn from.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    array (n, 2)
        Lower and upper limit of each joint, deg or mm, all finite.

    Raises
    ------
    KinerrError
        Never for a loaded robot (its limits are checked when it is read).
    """
    limits = np.array(robot.joint_limits, dtype=float)
    default = np.where(robot.joint_is_revolute(), 180.0, 500.0)
    limits[:, 0] = np.where(np.isfinite(limits[:, 0]), limits[:, 0], -default)
    limits[:, 1] = np.where(np.isfinite(limits[:, 1]), limits[:, 1], default)
    return limits


def generic_rank(mm: MeasurementModel, limits=None, seed: int = 0, setup: MeasurementSetup | None = None) -> int:
    """The number of unknowns random poses within the limits identify (the most any data can), for
    the kind of data of ``setup`` and its known frames (default: position data, nothing known)."""
    setup = MeasurementSetup() if setup is None else setup
    if setup.distance:
        return _distance_fit.generic_rank(mm, pose_limits(mm.model.robot) if limits is None else limits, seed, setup)
    poses = random_poses(mm, GENERIC_POSES, pose_limits(mm.model.robot) if limits is None else limits, seed)
    target = np.array([10.0, 20.0, 30.0])
    if setup.markers > 1:  # K markers off every axis, apart from each other
        target = target + np.random.default_rng(1).uniform(-40.0, 40.0, (setup.markers, 3))
    generic = MeasurementSetup(
        pose=setup.pose, target=target, base_frame_known=setup.base_frame_known, target_known=setup.target_known
    )
    return identifiability(mm, poses, generic).rank


def _initial_target_rotation(mm: MeasurementModel, data: Measurements, B: np.ndarray) -> np.ndarray:
    """The rotation ``R_t`` closest to every ``(R_B R_i)^T R_meas,i`` (their chordal mean)."""
    _, R, _, _ = mm.robot_terms(data.q)
    S = np.einsum("nji,jk,nkl->il", R, B[:3, :3].T, _rotations(data))
    U, _, Vt = np.linalg.svd(S)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    return U @ D @ Vt


def prior_sigmas(tolerances) -> np.ndarray:
    """Prior standard deviations of the errors from their tolerances: ``t / sqrt(3)``
    for a uniform ``+-t`` (its standard deviation), ``sigma`` for a normal law,
    no prior (inf) where the tolerance is 0.

    Parameters
    ----------
    tolerances : Tolerances
        The tolerances of every error of the model
        (:func:`kinerr.analysis.model_tolerances`), deg and mm.

    Returns
    -------
    array (m,)
        ``MeasurementSetup.prior_sigma``: deg and mm, inf for no prior.

    Raises
    ------
    KinerrError
        Never (the tolerances are checked when they are read).
    """
    out = []
    for t in tolerances.entries:
        sigma = t.value if t.distribution.value == "normal" else t.value / math.sqrt(3.0)
        out.append(sigma if sigma > 0 else math.inf)
    return np.array(out)


def _check_fit_set(mm: MeasurementModel, fit: Measurements, setup: MeasurementSetup, limits) -> None:
    """Enough poses for the unknowns this robot's data can identify, and not all the same."""
    n_fit = len(fit)
    needed = generic_rank(mm, limits, setup=setup) + 1
    rows = setup.rows_per_pose
    if fit.markers > 1:  # the rows of the markers seen (3 per marker seen; the poses needed at that mean)
        rows = 3 * int(fit.visible.sum()) / n_fit
    if rows * n_fit < needed:
        raise KinerrError(
            f"{fit.source}: {n_fit} measurements in the fit set give {round(rows * n_fit)} equations; the "
            f"{needed - 1} identifiable unknowns of this robot need at least {math.ceil(needed / rows)} poses"
        )
    if np.ptp(fit.q, axis=0).max() == 0.0:
        raise KinerrError(
            f"{fit.source}: every pose of the fit set is the same configuration; the data cannot tell the "
            "errors apart (rank 0 of the errors): measure at different joint values"
        )


def _fit_setup(mm: MeasurementModel, fit: Measurements, setup: MeasurementSetup) -> MeasurementSetup:
    """The setup of the fits: the start frames (Kabsch, and the chordal mean of the target's rotation)
    where not given, the file's ``sigma`` column, no prior."""
    pose = fit.pose
    target = setup.target
    target_frame = pose and target is not None and np.shape(target) == (4, 4)
    if target is not None:
        target = target[:3, 3] if target_frame else target.reshape(3) if fit.markers == 1 else target
    B0, t0 = initial_frames(mm, fit.q, fit.position, base_frame=setup.base_frame, target=target)
    target0 = t0
    if pose:
        rotation = setup.target[:3, :3] if target_frame else _initial_target_rotation(mm, fit, B0)
        target0 = frame_matrix(rotation, t0)
    return setup.replace(
        base_frame=B0,
        target=target0,
        sigma_mm=fit.sigma,
        sigma_deg=setup.sigma_deg if pose else None,
        prior_sigma=None,
        visible=fit.visible,
    )


def _registered_setup(mm, fit: Measurements, setup: MeasurementSetup):
    """The setup of the fits with the registration's instrument frame and target as start values,
    and the registration (:func:`register`)."""
    if setup.distance:
        return _distance_fit.registered_setup(mm, fit, setup)
    fit_setup = _fit_setup(mm, fit, setup)
    measured = (fit.position, _rotations(fit)) if fit.pose else fit.position
    registration = register(mm, fit.q, measured, fit_setup)
    start = registration.target_frame if fit.pose else registration.target
    return fit_setup.replace(base_frame=registration.base_frame, target=start), registration


def start_identifiability(model, fit: Measurements, setup: MeasurementSetup | None = None):
    """The identifiability that :func:`calibrate` starts from: at the instrument frame and target
    of the registration of the nominal robot on ``fit`` (free unless known in ``setup``), the
    rows weighted by the file's sigmas.

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    fit : Measurements
    setup : MeasurementSetup, optional
        As for :func:`calibrate`; default ``MeasurementSetup(pose=fit.pose)``.

    Returns
    -------
    Identifiability, MeasurementSetup
        The analysis, and the setup it was taken at.

    Raises
    ------
    KinerrError
        As :func:`calibrate`'s registration.
    """
    mm = measurement_model(model)
    setup = MeasurementSetup(pose=fit.pose, distance=fit.distance is not None) if setup is None else setup
    setup = _data_setup(fit, setup)
    fit_setup, _ = _registered_setup(mm, fit, setup)
    return identifiability(mm, fit.q, fit_setup), fit_setup


def _robust_fit(mm, fit: Measurements, measured, setup: MeasurementSetup, how, calibration, hold):
    """The fit with a robust loss (``how`` = loss, f_scale, max_nfev), the errors ``hold`` at 0: its
    residual scale given, or 2.5 robust standard deviations (1.4826 median |r|) of the residuals of
    ``calibration`` (the plain fit), re-estimated from each robust fit until it settles."""
    loss, f_scale, max_nfev = how
    scale = f_scale if f_scale is not None else _robust_scale(calibration.seen_residuals)
    for _ in range(1 if f_scale is not None else ROBUST_SCALE_ROUNDS):
        options = FitOptions(loss=loss, f_scale=scale, max_nfev=max_nfev)
        # from the previous fit's solution (a robust loss from the registration can stall far from it)
        at, start = trust.setup_at_solution(setup, calibration), calibration.errors
        calibration = identify(mm, fit.q, measured, at, options=options, hold=tuple(hold), start_errors=start)
        if f_scale is not None:
            break
        previous, scale = scale, _robust_scale(calibration.seen_residuals)
        if abs(scale - previous) <= 0.05 * previous:
            break
    return calibration


def _summary(mm: MeasurementModel, fit: Measurements, holdout: Measurements, registration, calibration):
    """RMS and largest residual distances (mm) before and after, the outlier rows of the fit
    set, and with pose data the RMS and largest orientation residual angles (deg), else None."""
    if fit.distance is not None:
        return _distance_fit.summary(mm, fit, holdout, registration, calibration)
    zero = np.zeros(mm.n_errors)
    keys = ("fit_before", "fit_after", "holdout_before", "holdout_after")

    def residuals(of):
        d = {"fit_before": of(mm, fit, registration, zero), "fit_after": of(mm, fit, calibration, calibration.errors)}
        if len(holdout):
            d["holdout_before"] = of(mm, holdout, registration, zero)
            d["holdout_after"] = of(mm, holdout, calibration, calibration.errors)
        rms = {k: _rms(d[k]) if k in d else None for k in keys}
        largest = {k: (float(d[k].max()) if k in d else None) for k in keys}
        return d, rms, largest

    d, rms, largest = residuals(_residual_distances)
    after = d["fit_after"]
    bound = max(OUTLIER_FACTOR * float(np.median(after)), OUTLIER_FLOOR_MM)
    outliers = tuple(fit.rows[k] for k in np.flatnonzero(after > bound))
    rms_deg = largest_deg = None
    if fit.pose:
        _, rms_deg, largest_deg = residuals(_orientation_angles)
    return rms, largest, outliers, rms_deg, largest_deg


@dataclass(frozen=True)
class CalibrationOptions:
    """How :func:`calibrate` fits and checks.

    Parameters
    ----------
    loss : str
        ``"linear"`` or a robust loss (``"huber"``, ``"soft_l1"``, ``"cauchy"``).
    f_scale : float, optional
        Residual (mm) beyond which a robust loss down-weights; default 2.5 times
        the robust standard deviation (1.4826 median absolute residual) of the
        residuals, first of the plain fit, then of each robust fit until it changes
        by less than 5 % (at most :data:`ROBUST_SCALE_ROUNDS` fits).
    max_nfev : int, optional
        Cap on the solver's function evaluations (a fit that hits it did not converge).
    plausibility : Plausibility, optional
        The plausible size of each error (default :class:`~kinerr.analysis.calibration.trust.Plausibility`
        with the robot file's tolerances, 2 deg and 10 mm): an error whose standard error
        exceeds it is ``poorly identified``, held at 0 and the fit repeated
        (:func:`~kinerr.analysis.calibration.trust.trusted_fit`), as is one that is not
        identifiable at the solution; a value beyond it is flagged.
    select : str, optional
        ``"cv"``: choose the errors to fit by k-fold cross-validation on the fit set
        (:func:`~kinerr.analysis.calibration.selection.select_errors`; the errors left out are
        ``fixed``); ``"none"``: fit every plausible identifiable error. Default ``"cv"`` with the
        linear loss when the fit set has at least
        :data:`~kinerr.analysis.calibration.selection.SELECT_MIN_ROWS` rows, else ``"none"``.
    """

    loss: str = "linear"
    f_scale: float | None = None
    max_nfev: int | None = None
    plausibility: trust.Plausibility | None = None
    select: str | None = None


@on_one_blas_thread  # small QR and SVD: threads cost more than they give (kinerr._blas)
def calibrate(
    model,
    fit: Measurements,
    holdout: Measurements | None = None,
    setup: MeasurementSetup | None = None,
    *,
    options: CalibrationOptions | None = None,
    limits=None,
) -> CalibrationRun:
    """Calibrate from measurements (module docstring); ``holdout`` may be None or empty.

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    fit, holdout : Measurements
        Position data, or pose data (``rotation`` given) for both.
    setup : MeasurementSetup, optional
        ``pose`` (must match the data); ``base_frame`` (``B``, 4x4, mm) and
        ``target`` (``t`` in ``{n+1}``, mm; with pose data a 4x4 frame also
        gives the start of the target's rotation, else it starts at the
        chordal mean), held when ``base_frame_known`` / ``target_known``, else
        the start values (default: the Kabsch registration of the nominal
        robot); ``sigma_deg`` (pose data: the standard deviation of the
        measured orientation components, deg, against that of the position
        coordinates, the file's ``sigma`` column or 1 mm; default 1 deg);
        ``prior_sigma`` (prior standard deviations of the errors,
        :func:`prior_sigmas` of the robot's tolerances, for a MAP fit: the
        measurement noise is estimated from a first, plain fit and the
        measurement rows weighted by it). ``sigma_mm`` must be None (the
        position sigmas are the file's ``sigma`` column); the noise fields are
        not used. Default ``MeasurementSetup(pose=fit.pose)``.
    options : CalibrationOptions, optional
        The loss, its scale, the solver's cap, the plausible sizes and the model selection.
    limits : array (n, 2), optional
        Joint limits (deg, mm) of the random poses that find how many unknowns
        the data can identify at best; default :func:`pose_limits`.

    Returns
    -------
    CalibrationRun

    Raises
    ------
    KinerrError
        Held-out data of another kind, a setup for another kind of data or with
        ``sigma_mm``, too few or identical poses, an unknown loss, a fit that did
        not converge, ``select`` not ``"cv"`` or ``"none"``, or ``"cv"`` with fewer rows than folds.
    """
    setup = MeasurementSetup(pose=fit.pose, distance=fit.distance is not None) if setup is None else setup
    options = CalibrationOptions() if options is None else options
    mm = measurement_model(model)
    holdout = holdout if holdout is not None else fit.subset([])
    setup = _data_setup(fit, setup)
    _check_data(fit, holdout, setup)
    select = None if options.select is None else _selection.check_select(options.select, len(fit))
    _check_fit_set(mm, fit, setup, limits)
    measured = (fit.position, _rotations(fit)) if fit.pose else fit.position if fit.distance is None else fit.distance
    fit_setup, registration = _registered_setup(mm, fit, setup)
    plausibility = trust.default_plausibility(mm.model) if options.plausibility is None else options.plausibility
    solver = FitOptions(max_nfev=options.max_nfev)

    def plain(hold, at=fit_setup):
        return identify(mm, fit.q, measured, at, options=solver, hold=hold)

    trusted = trust.trusted_fit(mm, fit.q, fit_setup, plain, plausibility)
    if select is None:
        select = "cv" if options.loss == "linear" and len(fit) >= _selection.SELECT_MIN_ROWS else "none"
    trusted, selection, not_selected = _selection.refit_selected(
        mm, fit, fit_setup, trusted, select, plausibility, plain, ridge=setup.prior_sigma is None
    )
    checks = [trusted]
    not_chosen = tuple((name, why) for name, why in trusted.held if name in not_selected)
    if setup.prior_sigma is not None:
        fit_setup = _prior_setup(fit, fit_setup, setup, trusted.calibration.residuals)
        checks.append(trust.trusted_fit(mm, fit.q, fit_setup, partial(plain, at=fit_setup), plausibility, trusted.held))
    if options.loss != "linear":
        # checked on the robust fits themselves: the plain fit's standard errors carry the outliers
        first = trusted.calibration

        def robust(hold):
            how = (options.loss, options.f_scale, options.max_nfev)
            return _robust_fit(mm, fit, measured, fit_setup, how, first, hold)

        checks.append(trust.trusted_fit(mm, fit.q, fit_setup, robust, plausibility, not_chosen))
    calibration, held = checks[-1].calibration, checks[-1].held
    poorly = tuple((name, why) for name, why in held if name not in not_selected)
    if not calibration.success:
        raise KinerrError(
            f"the solver did not converge (best iterate: RMS {calibration.rms:.6g} mm over {len(fit)} poses)"
        )
    rms, largest, outliers, rms_deg, largest_deg = _summary(mm, fit, holdout, registration, calibration)
    return CalibrationRun(
        robot=mm.model.robot.name,
        error_model=mm.model.robot.error_model,
        calibration=calibration,
        registration=registration,
        fit=fit,
        holdout=holdout,
        rms_mm=rms,
        max_mm=largest,
        outliers=outliers,
        rms_deg=rms_deg,
        max_deg=largest_deg,
        loss=options.loss,
        prior=setup.prior_sigma is not None,
        warnings=trust.run_warnings(mm, fit, registration, calibration, checks, rms, setup, plausibility, poorly),
        poorly_identified=poorly,
        solution=checks[-1].solution,
        plausibility=plausibility,
        selection=selection,
        not_selected=not_selected,
        known=setup.known,
    )


def _data_setup(fit: Measurements, setup: MeasurementSetup) -> MeasurementSetup:
    """``setup`` for the markers of ``fit`` (docs/concepts.md#several-targets): a setup of one
    marker without a target takes the file's K markers.

    Raises
    ------
    KinerrError
        Targets given for another number of markers than the file's.
    """
    if setup.markers == fit.markers:
        return setup
    if setup.markers == 1 and setup.target is None:
        return setup.replace(markers=fit.markers)
    raise KinerrError(
        f"{fit.source}: {fit.markers} marker(s) per row, but the measurement setup gives {setup.markers} target(s)"
    )


def _check_data(fit: Measurements, holdout: Measurements, setup: MeasurementSetup) -> None:
    """The held-out data and the setup are for the fit data's kind; the position sigmas are the file's."""
    _distance_fit.check_data(fit, holdout, setup)
    if len(holdout) and holdout.pose != fit.pose:
        raise KinerrError(
            f"{holdout.source}: the held-out data must be of the same kind (position or pose) as the fit data"
        )
    if setup.pose != fit.pose:
        kind = ("position", "pose")
        raise KinerrError(
            f"{fit.source}: {kind[fit.pose]} data, but the measurement setup is for {kind[setup.pose]} data"
        )
    if setup.sigma_mm is not None:
        raise KinerrError("calibrate: the position sigmas are the measurement file's sigma column (setup.sigma_mm)")
    if fit.markers > 1 and not fit.visible.any(axis=0).all():
        k = int(np.flatnonzero(~fit.visible.any(axis=0))[0]) + 1
        raise KinerrError(
            f"{fit.source}: marker {k} is seen in no row of the fit set (its rows are all held out): "
            "its position cannot be fitted"
        )
    if len(holdout) and holdout.markers != fit.markers:
        raise KinerrError(
            f"{holdout.source}: {holdout.markers} marker(s) per row, but the fit data have {fit.markers}: "
            "the held-out data must measure the same markers"
        )


def _prior_setup(
    fit: Measurements, fit_setup: MeasurementSetup, setup: MeasurementSetup, residuals
) -> MeasurementSetup:
    """The setup of the MAP fit: ``fit_setup`` (the registered start) with the rows weighted by the
    measurement noise of the plain fit (its ``residuals``), so that ``e_j / sigma_j`` of the prior
    ``setup.prior_sigma`` is a true prior."""
    scale = 1.0 if fit.sigma is None else fit.sigma
    if np.ndim(residuals) == 3:  # several markers, NaN where not seen
        noise = max(float(np.sqrt(np.nanmean((residuals / np.reshape(scale, (-1, 1, 1))) ** 2))), 1e-9)
    else:
        noise = max(float(np.sqrt(np.mean((residuals / np.reshape(scale, (-1, 1))) ** 2))), 1e-9)
    return fit_setup.replace(
        sigma_mm=noise * (np.ones(len(fit)) if fit.sigma is None else fit.sigma),
        sigma_deg=noise * (1.0 if setup.sigma_deg is None else setup.sigma_deg) if fit.pose else None,
        prior_sigma=setup.prior_sigma,
    )


def random_frames(seed) -> tuple[np.ndarray, np.ndarray]:
    """A random instrument frame ``B`` and target ``t`` for simulations: ``B``
    a uniformly random rotation and a translation of 2000 mm in a random
    direction; ``t`` uniform in a 100 mm cube centred 50 mm along z of ``{n+1}``.

    Parameters
    ----------
    seed : int or numpy Generator

    Returns
    -------
    B : array (4, 4)
        Frame ``{0}`` in the instrument frame, mm.
    t : array (3,)
        The target in ``{n+1}``, mm.

    Raises
    ------
    KinerrError
        Never.
    """
    rng = np.random.default_rng(seed)
    quaternion = rng.normal(size=4)
    w, x, y, z = quaternion / np.linalg.norm(quaternion)
    R = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    direction = rng.normal(size=3)
    B = np.eye(4)
    B[:3, :3], B[:3, 3] = R, 2000.0 * direction / np.linalg.norm(direction)
    t = rng.uniform(-50.0, 50.0, 3) + np.array([0.0, 0.0, 50.0])
    return B, t


def truth_dict(model, errors, base_frame, target, noise_mm: float, poses: int) -> dict:
    """The truth behind simulated measurements, as ``kinerr simulate-measurements`` writes it (JSON);
    the targets (K, 3) of several markers are written as ``"markers": K`` and ``"targets"`` (K
    lists of 3, mm in ``{n+1}``) instead of ``"target"``."""
    if np.ndim(target) == 2 and np.shape(target)[0] > 1:
        points = np.asarray(target, dtype=float)
        out = truth_dict(model, errors, base_frame, points[0], noise_mm, poses)
        del out["target"]
        return out | {"markers": int(points.shape[0]), "targets": points.tolist()}
    mm = measurement_model(model)
    m = mm.n_errors
    return {
        "robot": mm.model.robot.name,
        "error_model": mm.model.robot.error_model,
        "errors": {mm.names[k]: float(v) for k, v in zip(range(m), mm.error_vector(errors))},
        "units": {mm.names[k]: mm.units[k] for k in range(m)},
        "base_frame": np.asarray(base_frame, dtype=float).tolist(),
        "target": [float(v) for v in target],
        "noise_mm": float(noise_mm),
        "poses": int(poses),
    }
