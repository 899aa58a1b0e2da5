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

import numpy as np

from kinerr import _html
from kinerr.errors import KinerrError
from kinerr.units import DEG

from .identifiability import identifiability
from .identify import Calibration, FitOptions, identify, register
from .measurements import Measurements
from .model import MeasurementModel, frame_matrix, measurement_model, predict, rotation_exp_rows
from .setup import MeasurementSetup
from .simulate import random_poses

#: A row is an outlier when its residual distance exceeds this many times the
#: median residual distance (about 5.4 standard deviations for Gaussian noise,
#: whose median distance in 3D is 1.54 sigma).
OUTLIER_FACTOR = 3.5
#: ... and exceeds this (mm), so that noise-free data have no outliers.
OUTLIER_FLOOR_MM = 1e-6
#: Rounds of re-estimating a robust loss's residual scale from its own fit.
ROBUST_SCALE_ROUNDS = 5
#: Random poses used to find how many unknowns the robot's data can identify at best.
GENERIC_POSES = 60


@dataclass(frozen=True)
class CalibrationRun:
    """The result of :func:`calibrate` (its :meth:`to_dict` is ``kinerr calibrate``'s JSON).

    Attributes
    ----------
    robot, error_model : str
        The robot's name and its error model.
    calibration, registration : Calibration
        The fit with the errors, and the registration-only fit (nominal geometry).
    fit, holdout : Measurements
        The rows fitted and the rows held out (possibly none).
    rms_mm, max_mm : dict
        ``fit_before``, ``fit_after``, ``holdout_before``, ``holdout_after`` (None without held-out rows).
    outliers : tuple of int
        Data rows of the measurement file (1-based, header not counted) with a large residual.
    loss : str
        The loss of the fit (:data:`LOSSES`).
    prior : bool
        A MAP fit with a prior on the errors (``MeasurementSetup.prior_sigma``).
    """

    robot: str
    error_model: str
    calibration: Calibration
    registration: Calibration
    fit: Measurements
    holdout: Measurements
    rms_mm: dict
    max_mm: dict
    outliers: tuple
    loss: str
    prior: bool = False

    def error_rows(self) -> list[dict]:
        """One row per error: name, unit, value, std, status, reason."""
        c = self.calibration
        m = len(c.errors)
        why = {d.name: d for d in (c.identifiability.unidentifiable if c.identifiability else ())}
        rows = []
        for k in range(m):
            name = c.names[k]
            if name in c.fitted:
                status, reason, std = "identified", "", float(c.standard_errors[k])
            else:
                status, std = "fixed", None
                d = why.get(name)
                if d is None or d.reason == "zero":
                    reason = "does not move the measured point (zero column): fixed at 0"
                else:
                    combination = " + ".join(f"{coef:.6g}·{other}" for other, coef in d.combination)
                    reason = f"depends on others: its column = {combination or '0'}; fixed at 0"
            rows.append(
                {
                    "name": name,
                    "unit": c.units[k],
                    "value": float(c.errors[k]),
                    "std": std,
                    "status": status,
                    "reason": reason,
                }
            )
        return rows

    def _repr_html_(self) -> str:
        """Jupyter: the errors (value, standard error, status), the instrument frame
        ``B`` and the target ``t`` (mm), and the RMS and largest position residuals
        (mm) before (registration only) and after calibration (``kinerr calibrate``)."""
        c = self.calibration
        analysis = c.identifiability
        errors = [
            [r["name"], r["value"], r["std"], r["unit"], r["status"] + (f": {r['reason']}" if r["reason"] else "")]
            for r in self.error_rows()
        ]
        frame = [[f"row {k + 1}", *map(float, row)] for k, row in enumerate(np.asarray(c.base_frame))]
        residuals = [
            [label, *(table[f"{key}_{when}"] for table in (self.rms_mm, self.max_mm) for when in ("before", "after"))]
            for label, key in (("fit set", "fit"), ("holdout set", "holdout"))
            if self.rms_mm.get(f"{key}_after") is not None
        ]
        rank = f"rank {analysis.rank}, condition number {analysis.condition_number:g}, " if analysis else ""
        return _html.block(
            f"{self.robot}: calibration from {len(self.fit)} poses ({len(self.holdout)} held out), "
            f"{'pose' if self.fit.pose else 'position'} data, loss {self.loss}",
            _html.paragraph(f"unknowns {len(c.names)}, {rank}error model {self.error_model}"),
            _html.table(["error", "value", "std", "unit", "status"], errors),
            _html.table(["B (instrument from {0})", "1", "2", "3", "4 (mm)"], frame),
            _html.paragraph(f"target t in {{n+1}}: {_html.vector(c.target, 'mm')}"),
            _html.table(
                ["position residual", "RMS before", "RMS after", "max before", "max after"],
                residuals,
                units=["", "mm", "mm", "mm", "mm"],
            ),
            notes=["before = registration only (nominal geometry, B and t fitted); after = calibrated"],
        )

    def to_dict(self) -> dict:
        c = self.calibration
        analysis = c.identifiability
        errors = {row["name"]: {k: row[k] for k in ("value", "std", "status", "reason")} for row in self.error_rows()}
        return {
            "robot": self.robot,
            "error_model": self.error_model,
            "measurement": "pose" if self.fit.pose else "position",
            "poses": {"fit": len(self.fit), "holdout": len(self.holdout)},
            "errors": errors,
            "base_frame": np.asarray(c.base_frame).tolist(),
            "target": [float(v) for v in c.target],
            **({"target_rotation": np.asarray(c.target_rotation).tolist()} if self.fit.pose else {}),
            "rank": int(analysis.rank) if analysis else None,
            "parameters": len(c.names),
            "condition_number": float(analysis.condition_number) if analysis else None,
            "rms_mm": dict(self.rms_mm),
            "max_mm": dict(self.max_mm),
            "outliers": list(self.outliers),
        }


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


def _residual_distances(mm: MeasurementModel, data: Measurements, fit: Calibration, errors) -> np.ndarray:
    predicted = predict(mm, data.q, errors, fit.base_frame, fit.target)
    return np.linalg.norm(predicted - data.position, axis=1)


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
    poses = random_poses(mm, GENERIC_POSES, pose_limits(mm.model.robot) if limits is None else limits, seed)
    generic = MeasurementSetup(
        pose=setup.pose,
        target=np.array([10.0, 20.0, 30.0]),
        base_frame_known=setup.base_frame_known,
        target_known=setup.target_known,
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
    if rows * n_fit < needed:
        raise KinerrError(
            f"{fit.source}: {n_fit} measurements in the fit set give {rows * n_fit} equations; the "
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
        target = target[:3, 3] if target_frame else target.reshape(3)
    B0, t0 = initial_frames(mm, fit.q, fit.position, base_frame=setup.base_frame, target=target)
    target0 = t0
    if pose:
        rotation = setup.target[:3, :3] if target_frame else _initial_target_rotation(mm, fit, B0)
        target0 = frame_matrix(rotation, t0)
    return setup.replace(
        base_frame=B0, target=target0, sigma_mm=fit.sigma, sigma_deg=setup.sigma_deg if pose else None, prior_sigma=None
    )


def _robust_fit(mm, fit: Measurements, measured, setup: MeasurementSetup, loss: str, f_scale, max_nfev, calibration):
    """The fit with a robust loss: its residual scale given, or 2.5 robust standard deviations
    (1.4826 median |r|) of the residuals of ``calibration`` (the plain fit), re-estimated from each
    robust fit until it settles."""
    scale = f_scale if f_scale is not None else _robust_scale(calibration.residuals)
    for _ in range(1 if f_scale is not None else ROBUST_SCALE_ROUNDS):
        options = FitOptions(loss=loss, f_scale=scale, max_nfev=max_nfev)
        calibration = identify(mm, fit.q, measured, setup, options=options)
        if f_scale is not None:
            break
        previous, scale = scale, _robust_scale(calibration.residuals)
        if abs(scale - previous) <= 0.05 * previous:
            break
    return calibration


def _summary(mm: MeasurementModel, fit: Measurements, holdout: Measurements, registration, calibration):
    """RMS and largest residual distances (mm) before and after, and the outlier rows of the fit set."""
    zero = np.zeros(mm.n_errors)
    d = {
        "fit_before": _residual_distances(mm, fit, registration, zero),
        "fit_after": _residual_distances(mm, fit, calibration, calibration.errors),
    }
    if len(holdout):
        d["holdout_before"] = _residual_distances(mm, holdout, registration, zero)
        d["holdout_after"] = _residual_distances(mm, holdout, calibration, calibration.errors)
    keys = ("fit_before", "fit_after", "holdout_before", "holdout_after")
    rms = {k: _rms(d[k]) if k in d else None for k in keys}
    largest = {k: (float(d[k].max()) if k in d else None) for k in keys}
    after = d["fit_after"]
    bound = max(OUTLIER_FACTOR * float(np.median(after)), OUTLIER_FLOOR_MM)
    outliers = tuple(fit.rows[k] for k in np.flatnonzero(after > bound))
    return rms, largest, outliers


def calibrate(
    model,
    fit: Measurements,
    holdout: Measurements | None = None,
    setup: MeasurementSetup | None = None,
    *,
    loss: str = "linear",
    f_scale: float | None = None,
    limits=None,
    max_nfev: int | None = None,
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
    loss : str
        ``"linear"`` or a robust loss (``"huber"``, ``"soft_l1"``, ``"cauchy"``).
    f_scale : float, optional
        Residual (mm) beyond which a robust loss down-weights; default 2.5 times
        the robust standard deviation (1.4826 median absolute residual) of the
        residuals, first of the plain fit, then of each robust fit until it changes
        by less than 5 % (at most :data:`ROBUST_SCALE_ROUNDS` fits).
    limits : array (n, 2), optional
        Joint limits (deg, mm) of the random poses that find how many unknowns
        the data can identify at best; default :func:`pose_limits`.
    max_nfev : int, optional
        Cap on the solver's function evaluations (a fit that hits it did not converge).

    Returns
    -------
    CalibrationRun

    Raises
    ------
    KinerrError
        Held-out data of another kind, a setup for another kind of data or with
        ``sigma_mm``, too few or identical poses, an unknown loss, a fit that did
        not converge.
    """
    setup = MeasurementSetup(pose=fit.pose) if setup is None else setup
    mm = measurement_model(model)
    kin = mm.model
    pose = fit.pose
    holdout = holdout if holdout is not None else fit.subset([])
    if len(holdout) and holdout.pose != pose:
        raise KinerrError(
            f"{holdout.source}: the held-out data must be of the same kind (position or pose) as the fit data"
        )
    if setup.pose != pose:
        kind = ("position", "pose")
        raise KinerrError(f"{fit.source}: {kind[pose]} data, but the measurement setup is for {kind[setup.pose]} data")
    if setup.sigma_mm is not None:
        raise KinerrError("calibrate: the position sigmas are the measurement file's sigma column (setup.sigma_mm)")
    _check_fit_set(mm, fit, setup, limits)
    n_fit = len(fit)
    measured = (fit.position, _rotations(fit)) if pose else fit.position
    fit_setup = _fit_setup(mm, fit, setup)
    registration = register(mm, fit.q, measured, fit_setup)
    start = registration.target_frame if pose else registration.target
    fit_setup = fit_setup.replace(base_frame=registration.base_frame, target=start)
    calibration = identify(mm, fit.q, measured, fit_setup, options=FitOptions(max_nfev=max_nfev))
    prior = setup.prior_sigma
    if prior is not None:
        # the measurement noise of the plain fit: weight the rows by it, so that e_j / sigma_j is a true prior
        scale = 1.0 if fit.sigma is None else fit.sigma
        noise = max(float(np.sqrt(np.mean((calibration.residuals / np.reshape(scale, (-1, 1))) ** 2))), 1e-9)
        fit_setup = fit_setup.replace(
            sigma_mm=noise * (np.ones(n_fit) if fit.sigma is None else fit.sigma),
            sigma_deg=noise * (1.0 if setup.sigma_deg is None else setup.sigma_deg) if pose else None,
            prior_sigma=prior,
        )
        calibration = identify(mm, fit.q, measured, fit_setup, options=FitOptions(max_nfev=max_nfev))
    if loss != "linear":
        calibration = _robust_fit(mm, fit, measured, fit_setup, loss, f_scale, max_nfev, calibration)
    if not calibration.success:
        raise KinerrError(
            f"the solver did not converge (best iterate: RMS {calibration.rms:.6g} mm over {n_fit} poses)"
        )
    rms, largest, outliers = _summary(mm, fit, holdout, registration, calibration)
    return CalibrationRun(
        robot=kin.robot.name,
        error_model=kin.robot.error_model,
        calibration=calibration,
        registration=registration,
        fit=fit,
        holdout=holdout,
        rms_mm=rms,
        max_mm=largest,
        outliers=outliers,
        loss=loss,
        prior=prior is not None,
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
    """The truth behind simulated measurements, as ``kinerr simulate-measurements`` writes it (JSON)."""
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
