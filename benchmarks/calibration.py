"""Time of a calibration and of a compensation, and the same calibration with pybotics.

    .venv/bin/python benchmarks/calibration.py [--poses 1000] [--rows 1000] [--repeat 5]
        [--pybotics-python /tmp/pyb/bin/python] [--pybotics-repeat 1] [--pybotics-converged]
        [--blas-threads N]

kinerr (medians of ``--repeat`` runs, after the models are compiled; the compile
times are printed apart):

* **calibrate**: the PUMA 560 ``dh`` model (24 errors, plus the instrument
  frame B and the target t) from ``--poses`` simulated position measurements
  (the robot file's example errors, a random B and t, 0.01 mm noise per
  coordinate) with the whole workflow
  :func:`kinerr.calibration.calibrate` (generic rank check,
  Kabsch start, registration baseline, identifiability, least squares, outliers).
  Compile = building the ``MeasurementModel`` once. Target <= 1 s.
* **compensate**: a ``--rows`` trajectory of the PUMA (smooth, within its joint
  limits, away from the wrist singularity) with the example errors,
  :func:`kinerr.calibration.compensate` with a compiled
  ``CompensationModel``. Target <= 1 s.

pybotics (https://github.com/nnadeau/pybotics), in its own virtualenv, run via
subprocess on the same data written to a file: it fits Craig's modified-DH
parameters with ``scipy.optimize.least_squares`` (its
``OptimizationHandler`` and ``optimize_accuracy``: one residual per point,
the distance, finite-difference Jacobian, scipy's defaults, as in its
calibration example). The PUMA is given to it in the modified-DH form of
kinerr's standard-DH table (the same chain: kinerr's frame {0}, no tool
transform; checked against kinerr's nominal model before timing), with the same
start as kinerr's (its Kabsch B and t), the world frame (6) and the tool
position (3) fitted and the 17 MDH parameters that match kinerr's 17
identifiable dh errors (row 1 and theta6, d6 left out: the world frame and the
tool absorb them; d2 left out: J2 and J3 are parallel, d2 and d3 are one
parameter). So both fit the same model family to the same data: the RMS of the
residual distances after the fit should agree. With scipy's defaults pybotics
stops early (xtol, after 2 Jacobians); ``--pybotics-converged`` adds a run with
tolerances 1e-12 that reaches kinerr's RMS (it takes minutes).

BLAS threads: on a small, busy machine a multi-threaded OpenBLAS can make the
small QR and SVD of the identifiability analysis 10-100 times slower;
``--blas-threads 1`` sets ``OPENBLAS_NUM_THREADS`` (and OMP, MKL) before numpy
loads, for both kinerr and pybotics.

pybotics needs numpy < 2 (kinerr's venv has numpy 2), so it lives in a separate
venv; create it with

    python3 -m venv /tmp/pyb && /tmp/pyb/bin/pip install pybotics numpy scipy

Without it the script says so and runs kinerr's part only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import blas_threads

blas_threads.apply_from_argv()

import numpy as np

from kinerr.calibration import (
    CompensationModel,
    MeasurementModel,
    MeasurementSetup,
    calibrate,
    compensate,
    initial_frames,
    measurements_csv,
    measurements_from_csv_text,
    pose_limits,
    predict,
    random_frames,
    random_poses,
    simulate,
)
from kinerr.numeric import example_inputs
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

NOISE_MM = 0.01
HOLDOUT = 200  # independent poses to validate both fits on (not fitted)
#: pybotics' least_squares calls: scipy's defaults (its calibration example), and tolerances
#: tightened so that it converges (kinerr's workflow uses 1e-15 with its exact Jacobian).
#: (The second takes minutes: 218 finite-difference Jacobians, 334 s here; --pybotics-converged.)
PYBOTICS_RUNS = {
    "scipy defaults": {},
    "tol 1e-12, x_scale jac": {"ftol": 1e-12, "xtol": 1e-12, "gtol": 1e-12, "x_scale": "jac"},
}
LEAST_SQUARES_STATUS = {0: "max_nfev", 1: "gtol", 2: "ftol", 3: "xtol", 4: "ftol and xtol"}

#: kinerr's PUMA 560 (standard DH, builtin/puma-560.toml) as Craig's modified DH,
#: rows (alpha_{i-1} deg, a_{i-1} mm, theta_i deg, d_i mm): row i takes theta_i, d_i of
#: standard row i and a, alpha of standard row i-1. Rot(x, alpha) and Trans(x, a)
#: commute, and the last standard row has a6 = alpha6 = 0, so the product is the same
#: T(0,6) from the same frame {0}.
PUMA_MDH = [
    (0.0, 0.0, 0.0, 0.0),
    (90.0, 0.0, 0.0, 0.0),
    (0.0, 431.8, 0.0, 150.05),
    (-90.0, 20.3, 0.0, 431.8),
    (90.0, 0.0, 0.0, 0.0),
    (-90.0, 0.0, 0.0, 0.0),
]
#: The MDH parameters pybotics fits (per row: alpha, a, theta, d), the counterparts of
#: kinerr's identifiable dh errors: row 1 is the world frame's, theta6 and d6 the tool's, d2 = d3.
PUMA_MDH_MASK = [
    (False, False, False, False),
    (True, True, True, False),
    (True, True, True, True),
    (True, True, True, True),
    (True, True, True, True),
    (True, True, False, False),
]

PYBOTICS_RUNNER = textwrap.dedent(
    '''
    """Runs in pybotics' venv: reads the problem (JSON), fits, prints the result (JSON)."""
    import json, sys, time
    from importlib.metadata import version
    import numpy as np
    import scipy.optimize
    import pybotics
    from pybotics.robot import Robot
    from pybotics.optimization import OptimizationHandler, optimize_accuracy, compute_absolute_errors
    from pybotics.geometry import matrix_2_vector

    problem = json.load(open(sys.argv[1]))
    repeat = int(sys.argv[2])
    mdh = np.array(problem["mdh"], float)
    mdh[:, 0] = np.radians(mdh[:, 0])
    mdh[:, 2] = np.radians(mdh[:, 2])
    q = np.radians(np.array(problem["q"], float))
    measured = np.array(problem["measured"], float)
    q_check = np.radians(np.array(problem["check_q"], float))

    def nominal():
        robot = Robot.from_parameters(mdh.copy())
        robot.world_frame = np.array(problem["base_frame"], float)
        robot.tool.position = np.array(problem["target"], float)
        return robot

    check = np.array([nominal().fk(x)[:3, 3] for x in q_check])
    runs = {}
    for name, options in problem["runs"].items():
        times, result = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            handler = OptimizationHandler(
                robot=nominal(),
                kinematic_chain_mask=list(np.array(problem["mask"], bool).ravel()),
                tool_mask=[True, True, True, False, False, False],
                world_mask=[True] * 6,
            )
            x0 = handler.generate_optimization_vector()
            result = scipy.optimize.least_squares(
                fun=optimize_accuracy, x0=x0, args=(handler, q, measured), **options
            )
            times.append(time.perf_counter() - t0)
        handler.apply_optimization_vector(result.x)
        fit = compute_absolute_errors(q, measured, handler.robot)
        holdout = compute_absolute_errors(
            np.radians(np.array(problem["holdout_q"], float)),
            np.array(problem["holdout_measured"], float),
            handler.robot,
        )
        runs[name] = {
            "times": times,
            "parameters": int(x0.size),
            "nfev": int(result.nfev),
            "njev": int(result.njev or 0),
            "status": int(result.status),
            "success": bool(result.success),
            "rms_fit": float(np.sqrt(np.mean(fit ** 2))),
            "rms_holdout": float(np.sqrt(np.mean(holdout ** 2))),
        }
    print(json.dumps({"version": version("pybotics"), "numpy": np.__version__, "runs": runs, "check": check.tolist()}))
    '''
)


def median_time(function, repeat: int):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), max(times), result


def puma_errors(robot, mm) -> np.ndarray:
    ex = example_inputs(robot)
    named = dict(ex.errors)
    return np.concatenate([ex.dq, [named.get(e.name, 0.0) for e in mm.errors[robot.n :]]])


def trajectory(robot, rows: int) -> np.ndarray:
    """A smooth closed joint path within the limits; q5 in [20, 80] deg, away from the wrist singularity."""
    s = np.linspace(0.0, 1.0, rows, endpoint=False)[:, None]
    centre = np.array([0.0, 60.0, -120.0, 20.0, 50.0, 0.0])
    amplitude = np.array([120.0, 60.0, 60.0, 90.0, 30.0, 180.0])
    phase = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    q = centre + amplitude * np.sin(2.0 * math.pi * s * np.array([1, 2, 1, 3, 2, 1]) + phase)
    limits = pose_limits(robot)
    assert np.all((q >= limits[:, 0]) & (q <= limits[:, 1]))
    return q


def row(label: str, median: float, low: float, high: float, target: str, result: str) -> str:
    return f"{label:<56} {median:>9.3f} {low:>9.3f} {high:>9.3f}  {target:<8} {result}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--rows", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--pybotics-python", default=os.environ.get("PYBOTICS_PYTHON", "/tmp/pyb/bin/python"))
    parser.add_argument("--pybotics-repeat", type=int, default=1, help="pybotics runs (each takes seconds)")
    parser.add_argument(
        "--pybotics-converged", action="store_true", help="also pybotics with tight tolerances (minutes)"
    )
    parser.add_argument(
        "--blas-threads", help="OPENBLAS/OMP/MKL_NUM_THREADS for this run and pybotics' (default: as set)"
    )
    args = parser.parse_args()

    robot = load_robot("puma-560", error_model="dh")
    t0 = time.perf_counter()
    kin = derive_model(robot)
    derive_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    mm = MeasurementModel(kin)
    measurement_compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    cm = CompensationModel(kin)
    compensation_compile_s = time.perf_counter() - t0
    errors = puma_errors(robot, mm)

    limits = pose_limits(robot)
    q = random_poses(mm, args.poses + HOLDOUT, limits, seed=args.seed)
    B, t = random_frames(args.seed + 1)
    sim = simulate(mm, q, errors, MeasurementSetup(base_frame=B, target=t, noise_mm=NOISE_MM), seed=args.seed + 2)
    fit_q, fit_p = q[: args.poses], sim.measured[: args.poses]
    hold_q, hold_p = q[args.poses :], sim.measured[args.poses :]
    fit = measurements_from_csv_text(measurements_csv(fit_q, fit_p), robot, "<simulated>")
    holdout = measurements_from_csv_text(measurements_csv(hold_q, hold_p), robot, "<simulated holdout>")

    print(
        f"PUMA 560 dh: {mm.n_errors} errors + 9 frame unknowns; {args.poses} simulated position measurements "
        f"(example errors, noise {NOISE_MM} mm per coordinate, random B and t), {HOLDOUT} more held out; "
        f"{os.cpu_count()} cores, Python {sys.version.split()[0]}, numpy {np.__version__}, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}"
    )
    print(
        f"derive_model {derive_s:.3f} s; compile MeasurementModel {measurement_compile_s:.3f} s; "
        f"compile CompensationModel {compensation_compile_s:.3f} s (once, not in the times below)"
    )
    calibrate(mm, fit, holdout)  # warm-up (first-call costs of the compiled function and SciPy)
    med, low, high, run = median_time(lambda: calibrate(mm, fit, holdout), args.repeat)
    c = run.calibration
    q_traj = trajectory(robot, args.rows)
    compensate(cm, q_traj[:10], errors, limits=limits)  # warm-up
    cmed, clow, chigh, comp = median_time(lambda: compensate(cm, q_traj, errors, limits=limits), args.repeat)

    header = f"{'task':<56} {'median s':>9} {'min s':>9} {'max s':>9}  {'target':<8} result"
    print()
    print(header)
    print("-" * len(header))
    print(
        row(
            f"kinerr calibrate ({args.poses} poses, {args.repeat} runs)",
            med,
            low,
            high,
            "<= 1 s",
            f"RMS {run.rms_mm['fit_before']:.4f} -> {run.rms_mm['fit_after']:.5f} mm (fit), "
            f"held out {run.rms_mm['holdout_after']:.5f} mm; rank {c.identifiability.rank}, "
            f"{len(c.fitted)} unknowns fitted, nfev {c.nfev}",
        )
    )
    print(
        row(
            f"kinerr compensate ({args.rows} rows, {args.repeat} runs)",
            cmed,
            clow,
            chigh,
            "<= 1 s",
            f"{int(comp.converged.sum())}/{args.rows} converged, position error "
            f"{comp.position_error_mm_before.max():.3f} -> {comp.position_error_mm_after.max():.2e} mm (max), "
            f"orientation {comp.orientation_error_deg_before.max():.4f} -> "
            f"{comp.orientation_error_deg_after.max():.2e} deg, iterations <= {comp.iterations.max()}",
        )
    )
    pybotics(args, mm, fit_q, fit_p, hold_q, hold_p, run)


def pybotics(args, mm, fit_q, fit_p, hold_q, hold_p, run) -> None:
    python = Path(args.pybotics_python)
    label = "pybotics"
    if not python.exists():
        print(
            f"{label}: not run: no Python at {python} (create it with: python3 -m venv /tmp/pyb && "
            "/tmp/pyb/bin/pip install pybotics numpy scipy; or give --pybotics-python)"
        )
        return
    # the same start as kinerr's workflow: its Kabsch estimate of B and t from the nominal robot
    B0, t0 = initial_frames(mm, fit_q, fit_p)
    check_q = fit_q[:5]
    problem = {
        "mdh": PUMA_MDH,
        "mask": PUMA_MDH_MASK,
        "q": fit_q.tolist(),
        "measured": fit_p.tolist(),
        "holdout_q": hold_q.tolist(),
        "holdout_measured": hold_p.tolist(),
        "base_frame": B0.tolist(),
        "target": list(map(float, t0)),
        "check_q": check_q.tolist(),
        "runs": PYBOTICS_RUNS if args.pybotics_converged else dict(list(PYBOTICS_RUNS.items())[:1]),
    }
    with tempfile.TemporaryDirectory() as folder:
        data, runner = Path(folder) / "problem.json", Path(folder) / "run_pybotics.py"
        data.write_text(json.dumps(problem), "utf-8")
        runner.write_text(PYBOTICS_RUNNER, "utf-8")
        try:
            done = subprocess.run(
                [str(python), str(runner), str(data), str(args.pybotics_repeat)],
                capture_output=True,
                text=True,
                timeout=3600,
                check=False,
            )
        except (OSError, subprocess.TimeoutExpired) as error:
            print(f"{label}: could not run: {error}")
            return
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        print(f"{label}: failed (exit {done.returncode}): {last}")
        return
    result = json.loads(done.stdout.strip().splitlines()[-1])
    for name, r in result["runs"].items():
        times = r["times"]
        print(
            row(
                f"pybotics, {name} ({len(fit_q)} poses, {len(times)} run(s))",
                statistics.median(times),
                min(times),
                max(times),
                "",
                f"RMS {r['rms_fit']:.5f} mm (fit), held out {r['rms_holdout']:.5f} mm; "
                f"{r['parameters']} parameters fitted, nfev {r['nfev']}, njev {r['njev']}, "
                f"status {r['status']} ({LEAST_SQUARES_STATUS.get(r['status'], '?')})",
            )
        )
    # pybotics' nominal model is kinerr's: the same positions at the start values
    expected = predict(mm, check_q, None, B0, t0)
    mismatch = float(np.abs(np.array(result["check"]) - expected).max())
    print(
        f"\npybotics {result['version']} (numpy {result['numpy']}, its own venv {python.parent.parent}); its nominal "
        f"MDH PUMA against kinerr's nominal model at {len(check_q)} poses: max difference {mismatch:.1e} mm"
    )


if __name__ == "__main__":
    main()
