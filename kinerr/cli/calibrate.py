"""``kinerr calibrate``: identify a robot's errors from measurements."""

from __future__ import annotations

import hashlib
from pathlib import Path

from kinerr.analysis import model_tolerances
from kinerr.analysis.calibration import (
    LOSSES,
    CalibrationOptions,
    MeasurementSetup,
    calibrate,
    prior_sigmas,
    read_measurements,
    split,
)
from kinerr.analysis.calibration.trust import PLAUSIBLE_DEG, PLAUSIBLE_MM, Plausibility, positive_scale
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.output import check_destinations, write_files_atomically
from kinerr.output.calibrated import calibrated_robot_text
from kinerr.output.calibration_report import calibration_result_json, calibration_result_mat
from kinerr.output.calibration_tables import calibration_table
from kinerr.symbolic import derive_model

from ._calibration_args import add_unit_arguments, file_units, frame_from_text, targets_from_text
from ._common import add_quiet_argument, add_robot_argument, number, print_json, robot_from_args, seed, wrote
from ._compliance_args import add_compliance_arguments, model_from_args
from ._distance_args import refuse_pose_options


def register(sub) -> None:
    parser = sub.add_parser(
        "calibrate",
        help="identify the errors from measurements",
        description="Fit the identifiable errors of the robot's error model, the instrument frame "
        "and the target to the measurements (SciPy least_squares with the exact symbolic "
        "Jacobian); dependent errors are fixed at 0 and said so. Reports each error with its "
        "standard error, and the position residuals before (registration only) and after, on the "
        "fit set and on held-out data.",
    )
    add_robot_argument(parser)
    parser.add_argument("measurements", metavar="MEASUREMENTS.csv", help="q1..qn, x, y, z (and optional sigma)")
    held = parser.add_mutually_exclusive_group()
    held.add_argument("--holdout", metavar="FRACTION", help="hold out this fraction of the rows (default 0)")
    held.add_argument("--validate", metavar="FILE.csv", help="validation measurements, not fitted")
    parser.add_argument("--loss", choices=LOSSES, default="linear", help="linear, or a robust loss")
    parser.add_argument("--f-scale", metavar="MM", help="residual (mm) beyond which a robust loss down-weights")
    parser.add_argument(
        "--prior",
        action="store_true",
        help="MAP fit: the robot file's tolerances as a Gaussian prior on the errors (uniform +-t: sigma t/sqrt(3))",
    )
    parser.add_argument(
        "--sigma-deg",
        metavar="DEG",
        help="pose data: orientation noise (deg) against position noise (sigma column, --sigma-mm, or 1 mm); default 1",
    )
    parser.add_argument(
        "--base-frame",
        metavar="X,Y,Z,RX,RY,RZ",
        help="the instrument frame B when it is known (mm, rotation vector deg): held, not identified",
    )
    parser.add_argument(
        "--target",
        action="append",
        metavar="X,Y,Z",
        help="the target in {n+1} when it is known (mm): held; with markers (x1,y1,z1,..) once per marker",
    )
    parser.add_argument("--seed", default="0", help="seed of the held-out split (default 0)")
    parser.add_argument(
        "--plausible-deg",
        metavar="DEG",
        help="plausible size of an angle error without a tolerance in the robot file (default 2): "
        "an error whose standard error or value exceeds it is poorly identified, held at 0",
    )
    parser.add_argument(
        "--plausible-mm",
        metavar="MM",
        help="plausible size of a length error without a tolerance in the robot file (default 10)",
    )
    parser.add_argument(
        "--select",
        choices=("cv", "none"),
        help="choose the errors to fit by k-fold cross-validation on the fit set (cv, the default when there "
        "are enough rows) or fit every identifiable error (none)",
    )
    parser.add_argument(
        "--sigma-mm",
        metavar="MM",
        help="position noise (mm, in mm whatever --units) of every row, for a file without a sigma column; default 1",
    )
    add_unit_arguments(parser)
    add_compliance_arguments(parser, plausible=True)
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument("-o", "--output", metavar="CALIBRATED.toml", help="write the calibrated robot file")
    parser.add_argument(
        "--save",
        metavar="RESULT.json|.mat",
        help="write the result with per-pose residuals (JSON, or a MATLAB .mat file), for kinerr report "
        "--calibration and kinerr show",
    )
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def _tolerances(model, args):
    """The robot file's tolerances of the model's errors, None when it has none that apply."""
    try:
        return model_tolerances(model, strict_file=getattr(args, "errors", None) is None)
    except KinerrError:
        return None  # --prior reports them; the plausible scales apply instead


def _plausible(text, option: str, unit: str, default: float) -> float:
    """A plausible scale option: a finite number > 0, or its default."""
    return default if text is None else positive_scale(number(text, option), option, unit)


def run(args) -> int:
    robot = robot_from_args(args)
    out = Path(args.output) if args.output is not None else None
    save = Path(args.save) if args.save is not None else None
    check_destinations([p for p in (out, save) if p is not None])  # before any work (folders refused there)
    if out is not None and out.suffix.lower() != ".toml":
        raise KinerrError(f"-o: {args.output!r}: give the path of a .toml robot file")
    if save is not None and save.suffix.lower() not in (".json", ".mat"):
        raise KinerrError(f"--save: {args.save!r}: give the path of a .json or .mat file")
    units = file_units(args)
    data = read_measurements(args.measurements, robot, units.length, units.angle)
    if args.sigma_mm is not None:
        data = data.with_sigma(number(args.sigma_mm, "--sigma-mm"), "--sigma-mm")
    if args.validate:
        holdout = read_measurements(args.validate, robot, units.length, units.angle)
        if args.sigma_mm is not None and holdout.sigma is None:
            holdout = holdout.with_sigma(data.sigma[0], "--sigma-mm")
        fit = data
    else:
        fraction = number(args.holdout, "--holdout") if args.holdout is not None else 0.0
        fit, holdout = split(data, fraction, seed(args.seed))
    f_scale = None
    if args.f_scale is not None:
        f_scale = number(args.f_scale, "--f-scale")
        if f_scale <= 0:
            raise KinerrError(f"--f-scale: expected a value > 0 mm, got {f_scale:g}")
    sigma_deg = None
    if args.sigma_deg is not None:
        sigma_deg = number(args.sigma_deg, "--sigma-deg")
        if sigma_deg <= 0:
            raise KinerrError(f"--sigma-deg: expected a value > 0 deg, got {sigma_deg:g}")
    if data.distance is not None:  # one length per posture: no orientation, no instrument frame
        refuse_pose_options((("--sigma-deg", args.sigma_deg is not None), ("--base-frame", args.base_frame)))
    model = derive_model(robot)
    measurement = model_from_args(args, robot, model)  # with --compliance / --scale-errors
    prior = None
    if args.prior:
        tolerances = model_tolerances(model, strict_file=getattr(args, "errors", None) is None)
        if not tolerances.any:
            raise KinerrError(f"--prior: {robot.source} has no [tolerances] for the errors of its error model")
        prior = prior_sigmas(tolerances)
    setup = MeasurementSetup.with_known(
        base_frame=frame_from_text(args.base_frame, "--base-frame"),
        target=targets_from_text(args.target, "--target"),
        pose=fit.pose,
        sigma_deg=sigma_deg,
        prior_sigma=prior,
        distance=fit.distance is not None,  # distance data (docs/concepts.md#distance-data)
    )
    plausibility = Plausibility.from_tolerances(
        _tolerances(model, args),
        deg=_plausible(args.plausible_deg, "--plausible-deg", "deg", PLAUSIBLE_DEG),
        mm=_plausible(args.plausible_mm, "--plausible-mm", "mm", PLAUSIBLE_MM),
        compliance=None
        if args.plausible_compliance is None
        else _plausible(args.plausible_compliance, "--plausible-compliance", "deg/(N m)", 0.0),
        scale_error=None
        if args.plausible_scale is None
        else _plausible(args.plausible_scale, "--plausible-scale", "", 0.0),
    )
    options = CalibrationOptions(loss=args.loss, f_scale=f_scale, plausibility=plausibility, select=args.select)
    if prior is not None and measurement is not model:  # no tolerances of c_i, s_i: no prior on them
        prior = list(prior) + [float("inf")] * (measurement.n_errors - len(prior))
        setup = setup.replace(prior_sigma=prior)
    run_ = calibrate(measurement, fit, holdout, setup, options=options)
    require_finite(run_.to_dict(), "the calibration")  # before anything is written
    if out is not None:
        c = run_.calibration
        digest = hashlib.sha256(Path(args.measurements).read_bytes()).hexdigest()
        header = [
            f"Calibrated by kinerr calibrate from {Path(args.measurements).name} (SHA-256 {digest}),",
            f"{len(run_.fit)} poses fitted, {len(run_.holdout)} held out, error model {robot.error_model}, "
            f"loss {args.loss}" + (", tolerances as prior (MAP)." if args.prior else "."),
            f"RMS {'distance' if run_.fit.distance is not None else 'position'} residual (mm): "
            + ", ".join(f"{k} {v:.6g}" for k, v in run_.rms_mm.items() if v is not None)
            + " (before = registration only).",
            "Errors that the data could not identify are fixed at 0 (see kinerr calibrate's report).",
            *(f"warning: {w.message}" for w in run_.warnings),
            *(
                f"marker t{k} in {{n+1}} (mm): [{', '.join(f'{v:.9g}' for v in point)}]"
                for k, point in enumerate(c.targets if c.markers > 1 else (), start=1)
            ),
            "",
        ]
        m = getattr(measurement, "n_geometric", len(c.errors))  # the errors come first (dq1..dqn, geometric)
        errors = {name: float(v) for name, v in zip(c.names[robot.n : m], c.errors[robot.n : m])}
        extra = {}
        if measurement is not model:  # the identified c_i, s_i: the calibrated file's [compliance]
            extra = {
                "compliance": {name: float(v) for name, v in zip(c.names[m : len(c.errors)], c.errors[m:])},
                "payload": measurement.torques.payload if measurement.torques is not None else None,
            }
        text = calibrated_robot_text(
            robot,
            [float(v) for v in c.errors[: robot.n]],
            errors,
            c.base_frame,
            c.target if c.markers == 1 else c.targets[0],  # several markers: the first (all in the header)
            header=header,
            target_rotation=c.target_rotation if run_.fit.pose else None,
            measurements=Path(args.measurements).name,
            sha256=digest,
            rms_mm={k: v for k, v in run_.rms_mm.items() if v is not None},
            **extra,
        )
    result_text = None
    if save is not None:
        mat = save.suffix.lower() == ".mat"
        result_text = (calibration_result_mat if mat else calibration_result_json)(run_, measurement)
    files = {}
    if out is not None:
        files[out] = text
    if save is not None:
        files[save] = result_text
    write_files_atomically(files)  # both or neither
    if args.format == "json":
        print_json(run_.to_dict())
    else:
        print(calibration_table(run_, f"{robot.title} ({robot.name})"))
    if out is not None:
        wrote(args, out, "the calibrated robot file")
    if save is not None:
        wrote(args, save, "the calibration result, for kinerr report --calibration and kinerr show")
    return 0
