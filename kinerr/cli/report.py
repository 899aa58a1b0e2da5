"""``kinerr report``: one self-contained HTML report of the error analysis."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from kinerr.analysis import model_tolerances
from kinerr.errors import KinerrError
from kinerr.limits import require_finite
from kinerr.numeric import example_inputs, with_overrides
from kinerr.output import check_destination, make_report, report_html, write_atomically
from kinerr.output.calibration_report import read_calibration_result
from kinerr.symbolic import derive_model

from ._analysis_args import (
    add_configuration_arguments,
    add_tolerance_arguments,
    add_trajectory_arguments,
    inputs_from_args,
    samples_and_seed,
    tolerance_overrides,
    trajectory_from_args,
)
from ._common import add_robot_argument, print_json, robot_from_args, vector, wrote

#: The forms of the equations (kinerr.output.report.equations).
EQUATION_FORMS = ("recursive", "compact", "full")


def register(sub) -> None:
    parser = sub.add_parser(
        "report",
        help="one self-contained HTML (or PDF) report (tables, plots, equations)",
        description="Write one HTML file, viewable without network (or, with -o FILE.pdf, the same report "
        "as a PDF, printed by headless Chromium): a one-screen summary, then the calibrated chain (with "
        "--calibration) or the example's nominal/real/delta, the robot (a DH robot's DH table), its "
        "equations (MathML: the recursive form, collapsed; --equations compact for the closed sigma form), "
        "the sensitivity ranking, "
        "the tolerance statistics, a picture of the robot (interactive 3D view, nominal and real chain) "
        "and a map of |delta position| over two joints' ranges, a trajectory's plots; for a robot with "
        "inertial data, the joint torques (nominal, real, delta) at the example and along the trajectory. "
        "Default trajectory: a quintic motion from the zero pose to the example configuration and back. "
        "With --calibration, also a calibration's identified errors, residuals and their plots, and the "
        "report's real robot is the calibrated one (the identified errors; --dq and --param change them). "
        "Progress lines on stderr on a terminal (--progress: always).",
    )
    add_robot_argument(parser)
    parser.add_argument(
        "-o",
        "--out",
        default="report.html",
        help="the file to write: .pdf for a PDF (needs Chromium or Chrome), else HTML (default report.html)",
    )
    parser.add_argument(
        "--equations",
        choices=EQUATION_FORMS,
        default="recursive",
        help="recursive: the recursion link by link (the default, fast); compact: also the closed form with "
        "its sigma definitions (the full sigma listing: seconds to minutes for 6-joint robots); full: the "
        "closed expressions written out",
    )
    parser.add_argument(
        "--full-equations",
        dest="equations",
        action="store_const",
        const="compact",
        help="the full sigma listing: the same as --equations compact",
    )
    parser.add_argument(
        "--progress",
        action="store_true",
        help="progress lines and bar on stderr even when it is not a terminal (default: on a terminal only)",
    )
    add_configuration_arguments(parser)
    add_tolerance_arguments(parser, default_samples=100_000)
    add_trajectory_arguments(parser, required=False)
    parser.add_argument(
        "--calibration",
        metavar="RESULT.json",
        default=None,
        help="add a calibration section from the result that kinerr calibrate --save wrote",
    )
    parser.add_argument(
        "--map-joints",
        metavar="I,J",
        default=None,
        help="the two joints (numbered from 1) of the map of |delta position| (default: the first two whose "
        "motion changes it)",
    )
    parser.add_argument(
        "--static",
        action="store_true",
        help="no script: the picture of the robot as a PNG image only, not the interactive 3D view (plotly.js "
        "inline, about 4.6 MB)",
    )
    parser.add_argument(
        "--format",
        choices=("table", "json"),
        default="table",
        help="what to print once the file is written: a summary line or a JSON summary",
    )
    parser.set_defaults(func=run)


def run(args) -> int:
    started = time.monotonic()
    robot = robot_from_args(args)
    samples, seed = samples_and_seed(args)
    equations = args.equations
    map_joints = _map_joints(args.map_joints, robot.n)
    out = Path(args.out)
    check_destination(out)  # before any work (a folder, a link, a long name, an input: refused there)
    pdf = out.suffix.lower() == ".pdf"
    if pdf:
        from kinerr.output.report.pdf import find_browser

        browser = find_browser()  # before any work: no browser, one line
    calibration = None
    if args.calibration is not None:
        calibration = read_calibration_result(args.calibration)
        if (calibration["robot"], calibration["error_model"]) != (robot.name, robot.error_model):
            raise KinerrError(
                f"--calibration {args.calibration}: the result is of robot {calibration['robot']!r} with error "
                f"model {calibration['error_model']!r}, the report of {robot.name!r} with error model "
                f"{robot.error_model!r}; give the robot (and --errors) the calibration used"
            )
    inputs = _inputs(robot, args, calibration)
    show = not args.quiet and (args.progress or sys.stderr.isatty())

    def stage(name: str) -> None:
        if show:
            print(f"report: {name} ({time.monotonic() - started:.1f} s)", file=sys.stderr, flush=True)

    stage("deriving the model")
    model = derive_model(robot, gravity=args.gravity)
    bounds, sigmas = tolerance_overrides(args)
    tolerances = model_tolerances(
        model, bounds=bounds, sigmas=sigmas, strict_file=getattr(args, "errors", None) is None
    )
    trajectory = trajectory_from_args(robot, args, default_waypoints=[[0.0] * robot.n, list(inputs.q), [0.0] * robot.n])
    with _progress_bar(samples if tolerances.any else 0, show) as bar:
        report = make_report(
            model,
            inputs,
            tolerances,
            samples,
            seed,
            trajectory,
            equations,
            bar.update,
            calibration=calibration,
            map_joints=map_joints,
            stage=stage,
        )
    # Everything is computed (and checked) before the file is written: the page,
    # and the summary printed once it is written.
    s = report.sensitivity.to_dict()
    summary = {
        "robot": robot.name,
        "file": str(out),
        "equations": equations,
        "sensitivity": s["quantities"],
        "tolerance": report.tolerance.to_dict() if report.tolerance else None,
        "trajectory": report.trajectory.summary() if report.trajectory else None,
    }
    summary["recursive_form"] = [
        {
            "quantities": list(form.quantities),
            "assignments": len(form.assignments),
            "operations": form.operations.to_dict(),
            "closed_written_out": form.closed_operations.to_dict(),
        }
        for form in report.recursive
    ]
    if report.dynamics is not None:
        summary["dynamics"] = report.dynamics.to_dict()
        if report.torques is not None:
            summary["dynamics"]["trajectory"] = report.torques.summary()
    if report.picture is not None:
        summary["picture"] = {
            "exaggeration": report.picture.frames.exaggeration,
            "largest_deviation_mm": report.picture.frames.largest_deviation,
        }
    if report.error_map is not None:
        m = report.error_map
        summary["error_map"] = {"joints": list(m.joints), "points": [len(m.values_i), len(m.values_j)]}
        summary["error_map"]["worst"] = dict(zip(("q_i", "q_j", "delta_mm"), m.worst))
    if calibration is not None:
        summary["calibration"] = {"file": str(args.calibration), "rms_mm": calibration["rms_mm"]}
    require_finite(summary, "the report's result")
    stage("writing the page")
    if pdf:
        from kinerr.output.report.pdf import pdf_from_html

        stage("printing the PDF (headless Chromium)")
        data = pdf_from_html(report_html(report, interactive=False), browser)
        write_atomically(out, data)
        what = f"PDF report, {_size(len(data))}"
    else:
        html = report_html(report, interactive=not args.static)
        write_atomically(out, html)
        what = f"HTML report, {_size(len(html.encode('utf-8')))}"
    stage("done")
    if args.format == "json":
        print_json(summary)
    wrote(args, out, what)
    return 0


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 100_000 else f"{n / 1e3:.0f} kB"


def _inputs(robot, args, calibration: dict | None):
    """The example: the robot file's, with a calibration's identified errors in place of its
    errors, then the command line's changes (--q, --dq, --param, ...)."""
    if calibration is None:
        return inputs_from_args(robot, args)
    identified = {name: float(e["value"]) for name, e in calibration["errors"].items()}
    base = example_inputs(robot)
    dq = [identified.get(f"dq{i}", v) for i, v in enumerate(base.dq, start=1)]
    values = {name: identified[name] for name, _ in base.errors if name in identified}
    return inputs_from_args(robot, args, base=with_overrides(robot, base, dq=dq, values=values))


def _progress_bar(total: int, show: bool):
    """A tqdm bar of the Monte Carlo samples on stderr (``show``), on runs over half a second."""
    from tqdm import tqdm

    return tqdm(total=total, unit=" samples", unit_scale=True, file=sys.stderr, delay=0.5, disable=not show)


def _map_joints(text: str | None, n: int) -> tuple[int, int] | None:
    """``--map-joints I,J``: two different joints from 1 to n; None stays None."""
    if text is None:
        return None
    values = vector(text, "--map-joints")
    if len(values) != 2 or any(v != int(v) or not 1 <= v <= n for v in values) or values[0] == values[1]:
        raise KinerrError(f"--map-joints: {text!r} is not two different joints from 1 to {n} (I,J)")
    return int(values[0]), int(values[1])
