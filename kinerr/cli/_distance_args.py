"""Options of distance data (``--distance``, ``--anchor``, ``--zero-offset``) of simulate-measurements,
identifiability and plan-poses, and the distance part of simulate-measurements
(:mod:`kinerr.analysis.calibration.distance`, docs/concepts.md#distance-data)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from kinerr.analysis.calibration.distance_fit import distances_csv, random_anchor, simulate_distances, truth_dict
from kinerr.errors import KinerrError
from kinerr.limits import MAX_COORDINATE_MM, require_finite
from kinerr.output import write_files_atomically

from ._calibration_args import point_from_text
from ._common import number, wrote

#: The random zero offset of simulated distances (mm): uniform in this range.
RANDOM_ZERO_OFFSET_MM = (0.0, 100.0)


def add_distance_arguments(parser, simulate: bool = False) -> None:
    """``--distance`` (distance data: one length per posture from a fixed anchor), ``--anchor X,Y,Z``
    (mm, in {0}) and, with ``simulate``, ``--zero-offset MM``."""
    parser.add_argument(
        "--distance",
        action="store_true",
        help="distance data (a cable sensor, a ballbar, a laser distance meter): d = |p(q) - a| + d0, one length "
        "per posture from a fixed anchor a",
    )
    where = "the anchor a in frame {0}, mm" + (" (default: random)" if simulate else " (default: a generic point)")
    parser.add_argument("--anchor", metavar="X,Y,Z", help=f"with --distance: {where}")
    if simulate:
        parser.add_argument(
            "--zero-offset", metavar="MM", help="with --distance: the sensor's zero offset d0, mm (default: random)"
        )


def check_distance_options(args, pose_options=()) -> None:
    """``--anchor`` and ``--zero-offset`` need ``--distance``; ``--distance`` takes none of the options
    ``pose_options`` (``(label, given)`` pairs: ``--pose``, ``--base-frame``, ...)."""
    if not args.distance:
        for label, value in (("--anchor", args.anchor), ("--zero-offset", getattr(args, "zero_offset", None))):
            if value is not None:
                raise KinerrError(f"{label}: needs --distance (distance data)")
        return
    refuse_pose_options(pose_options)


def refuse_pose_options(pose_options) -> None:
    """Distance data: none of the options ``pose_options`` (``(label, given)`` pairs) is given."""
    for label, given in pose_options:
        if given:
            raise KinerrError(
                f"{label}: distance data have one length per posture, no orientation and no instrument frame "
                "(leave it out, or measure positions)"
            )


def anchor_from_args(args) -> np.ndarray | None:
    """``--anchor`` (mm, in {0}) or None."""
    return point_from_text(args.anchor, "--anchor")


def zero_offset_from_args(args) -> float | None:
    """``--zero-offset`` (mm, within the coordinates kinerr accepts) or None."""
    if getattr(args, "zero_offset", None) is None:
        return None
    value = number(args.zero_offset, "--zero-offset", bounded=False)
    if abs(value) > MAX_COORDINATE_MM:
        raise KinerrError(f"--zero-offset: {value:g} mm is beyond the {MAX_COORDINATE_MM:g} mm kinerr accepts")
    return value


def write_simulated_distances(args, model, robot, q, errors, target, noise, units, rng, out, extra_truth) -> int:
    """``kinerr simulate-measurements --distance``: the distances ``|p(q) - a| + d0`` with noise at
    ``q`` (``q1..qn, d`` and ``sigma`` with noise), the anchor and zero offset given or random, and
    the truth file beside ``out`` (or the CSV on standard output)."""
    anchor = anchor_from_args(args)
    d0 = zero_offset_from_args(args)
    anchor = random_anchor(model, q, target, rng) if anchor is None else anchor
    d0 = float(rng.uniform(*RANDOM_ZERO_OFFSET_MM)) if d0 is None else d0
    measured, _ = simulate_distances(model, q, errors, anchor, d0, target, noise, seed=rng)
    if not np.all(np.isfinite(measured)):
        raise KinerrError("the simulated distances are not finite numbers: --noise or --target is too large")
    if np.any(measured <= 0):
        k = int(np.flatnonzero(measured <= 0)[0])
        raise KinerrError(
            f"the simulated distance of posture {k + 1} is {measured[k]:g} mm, not positive: the anchor is on the "
            "target's path or --zero-offset is too negative"
        )
    text = distances_csv(q, measured, noise if noise > 0 else None, units=units, robot=robot)
    if out is None:
        print(text, end="")
        return 0
    truth = truth_dict(model, errors, anchor, d0, target, noise, len(q)) | extra_truth
    require_finite(truth, "the truth file")
    truth_path = Path(out).with_suffix(".truth.json")
    write_files_atomically({truth_path: json.dumps(truth, indent=1, allow_nan=False) + "\n", Path(out): text})
    wrote(args, out, f"{len(q)} simulated distances")
    wrote(args, truth_path, "the truth: the errors and the setup that made them")
    return 0


__all__ = [
    "add_distance_arguments",
    "anchor_from_args",
    "check_distance_options",
    "refuse_pose_options",
    "write_simulated_distances",
    "zero_offset_from_args",
]
