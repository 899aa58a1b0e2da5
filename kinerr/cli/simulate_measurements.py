"""``kinerr simulate-measurements``: measurements of a simulated real robot, with the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from kinerr.analysis.calibration import (
    MeasurementSetup,
    measurements_csv,
    pose_limits,
    random_frames,
    random_poses,
    read_poses,
    rotation_log,
    simulate,
    truth_dict,
)
from kinerr.errors import KinerrError
from kinerr.limits import MAX_NOISE_DEG, MAX_NOISE_MM, MAX_SIMULATED_POSES, require_finite
from kinerr.numeric import example_inputs, with_overrides
from kinerr.output import check_destinations, write_files_atomically
from kinerr.symbolic import derive_model

from ._calibration_args import add_unit_arguments, file_units, frame_from_text, positive_integer, targets_from_text
from ._common import add_quiet_argument, add_robot_argument, assignments, number, robot_from_args, seed, vector, wrote
from ._compliance_args import add_compliance_arguments, compliance_truth, simulated_model, split_compliance_values
from ._distance_args import add_distance_arguments, check_distance_options, write_simulated_distances
from ._marker_args import add_marker_arguments, marker_options, marker_targets, marker_visible


def register(sub) -> None:
    parser = sub.add_parser(
        "simulate-measurements",
        help="simulated tracker measurements of a real robot, and the truth",
        description=(
            "Measurements of the real robot (its errors from the robot file's example, --dq and "
            "--param) at random poses within the joint limits, or at the poses of a file: the "
            "target's position in the instrument's frame, with Gaussian noise. The instrument "
            "frame and the target are random unless given. With -o FILE.csv the truth (errors, "
            "frames, noise) is written beside it as FILE.truth.json. With --noise, the CSV has a sigma column "
            "(the noise used, per row). --units and --joint-units give the units of the CSV files (--at and the "
            "output); the options and the truth file stay in mm and deg."
        ),
    )
    add_robot_argument(parser)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--poses", help="number of random poses within the joint limits")
    where.add_argument("--at", metavar="POSES.csv", help="measure at these poses (q1..qn, e.g. from plan-poses)")
    parser.add_argument("--seed", default=None, help="seed of the poses, frames and noise (default: random)")
    parser.add_argument("--noise", default="0", metavar="MM", help="noise standard deviation per coordinate, mm")
    parser.add_argument("--pose", action="store_true", help="pose data: also the target frame's orientation rx,ry,rz")
    parser.add_argument(
        "--noise-deg", default="0", metavar="DEG", help="with --pose: orientation noise per component, deg"
    )
    parser.add_argument("--dq", help="joint errors, comma-separated (deg or mm); default: the example's")
    parser.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="set a parameter or an error (mm or deg); repeatable"
    )
    parser.add_argument("--base-frame", metavar="X,Y,Z,RX,RY,RZ", help="instrument frame B: mm, rotation vector deg")
    parser.add_argument(
        "--target",
        action="append",
        metavar="X,Y,Z",
        help="target in the tool frame {n+1}, mm (with --markers K: once per marker, in order)",
    )
    add_marker_arguments(parser)
    add_unit_arguments(parser, "the written positions and sigma, and the prismatic joint columns (--at and output)")
    add_compliance_arguments(parser)
    add_distance_arguments(parser, simulate=True)
    parser.add_argument("-o", "--output", metavar="FILE.csv", help="the CSV file (default: standard output)")
    add_quiet_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    robot = robot_from_args(args)
    units = file_units(args)
    count = positive_integer(args.poses, "--poses", MAX_SIMULATED_POSES) if args.poses is not None else None
    rng_seed = seed(args.seed)
    noise = number(args.noise, "--noise", bounded=False)
    if not 0 <= noise <= MAX_NOISE_MM:
        raise KinerrError(f"--noise: expected a value from 0 to {MAX_NOISE_MM:g} mm, got {noise:g}")
    noise_deg = number(args.noise_deg, "--noise-deg", bounded=False)
    if not 0 <= noise_deg <= MAX_NOISE_DEG:
        raise KinerrError(f"--noise-deg: expected a value from 0 to {MAX_NOISE_DEG:g} deg, got {noise_deg:g}")
    if noise_deg and not args.pose:
        raise KinerrError("--noise-deg: orientation noise needs --pose")
    check_distance_options(args, (("--pose", args.pose), ("--base-frame", args.base_frame is not None)))
    markers, missing = marker_options(args, (("--pose", args.pose), ("--distance", getattr(args, "distance", False))))
    B, given = frame_from_text(args.base_frame, "--base-frame"), targets_from_text(args.target, "--target")
    t = given if markers == 1 else None
    if markers == 1 and np.ndim(given) == 2:
        marker_targets(markers, given, None, None)  # the message: --target repeated for one marker
    values, true_compliance = split_compliance_values(robot, assignments(args.param, "--param"))
    inputs = with_overrides(robot, example_inputs(robot), dq=vector(args.dq, "--dq"), values=values)
    out = Path(args.output) if args.output is not None else None
    if out is not None:
        check_destinations([out, out.with_suffix(".truth.json")])  # before any work (folders, links, long names)
        if out.suffix.lower() != ".csv":
            raise KinerrError(f"-o: {args.output!r}: give the path of a .csv file")
    rng = np.random.default_rng(rng_seed)
    random_B, random_t = random_frames(rng)
    B = random_B if B is None else B
    t = random_t if t is None else t
    t = marker_targets(markers, given, t, rng)  # K markers: (K, 3) (docs/concepts.md#several-targets)
    errors = {f"dq{i}": v for i, v in enumerate(inputs.dq, start=1)} | dict(inputs.errors)
    # the real robot's c_i, s_i: the file's [compliance] and --param cI=, sI= (plain model without any)
    model, true_compliance = simulated_model(args, robot, derive_model(robot), true_compliance)
    errors |= true_compliance
    if count is None:
        q = read_poses(args.at, robot, units.length, units.angle)
        count = len(q)
    else:
        q = random_poses(model, count, pose_limits(robot), rng)
    target = t
    if args.distance:  # distance data: q1..qn, d (docs/concepts.md#distance-data)
        extra = compliance_truth(model)
        return write_simulated_distances(args, model, robot, q, errors, t, noise, units, rng, out, extra)
    if args.pose:  # the target frame: a random orientation in {n+1} too
        target = random_frames(rng)[0]
        target[:3, 3] = t
    setup = MeasurementSetup(pose=args.pose, base_frame=B, target=target, noise_mm=noise, noise_deg=noise_deg)
    if markers > 1:  # the markers each row sees
        setup = setup.replace(visible=marker_visible(markers, missing, count, rng))
    data = simulate(model, q, errors, setup, seed=rng)
    if not np.all(np.isfinite(data.measured if markers == 1 else data.measured[setup.visible])):
        raise KinerrError("the simulated measurements are not finite numbers: --noise or --target is too large")
    rotation = np.degrees(rotation_log(data.measured_rotation)) if args.pose else None
    sigma = noise if noise > 0 else None  # the noise used, per row: calibrate weights the rows by it
    text = measurements_csv(data.q, data.measured, rotation, sigma, units=units, robot=robot)
    truth = truth_dict(model, errors, B, t, noise, count) | compliance_truth(model)
    if args.pose:
        truth |= {"target_rotation": target[:3, :3].tolist(), "noise_deg": noise_deg}
    if markers > 1:
        truth |= {"missing": missing, "seen": int(setup.visible.sum())}
    if out is None:
        print(text, end="")
        return 0
    require_finite(truth, "the truth file")
    truth_path = out.with_suffix(".truth.json")
    write_files_atomically({truth_path: json.dumps(truth, indent=1, allow_nan=False) + "\n", out: text})
    wrote(args, out, f"{len(q)} simulated poses")
    wrote(args, truth_path, "the truth: the errors and the setup that made them")
    return 0
