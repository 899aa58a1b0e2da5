"""Time and peak memory of kinerr's big files: the Panda's full error model saved
as .json and as .mat, ``kinerr show`` of the saved workspaces, and a
1-million-row trajectory CSV.

    .venv/bin/python benchmarks/big_files.py [--repeat 3] [--rows 1000000]
        [--only save,show,trajectory] [--keep DIR] [--python PYTHON] [--pythonpath DIR]

Every figure is the command line run as a fresh process (``kinerr ...``, the
way a user runs it), timed from start to exit (wall clock, median of
``--repeat`` runs, with min and max), and its peak resident memory (the
largest of the runs, from ``wait4``'s rusage of that process alone):

* **save**: ``kinerr derive franka-panda --errors full --save p.json`` and
  the same with ``--save p.mat`` (the derivation and the printed equations are
  the same in both; the difference is the saving). Target: .mat within 2x of .json.
  ``kinerr analyze franka-panda --errors full --save`` likewise (the numbers too).
* **show**: ``kinerr show p.json`` and ``kinerr show p.mat`` on the files the
  save step wrote (about 160 MB of expressions each).
* **trajectory**: ``kinerr trajectory --csv big.csv -o out`` for the default
  robot (the 5-joint FANUC) on ``--rows`` rows of ``t, q1..q5`` (smooth
  sinusoids within the joint limits, 1 ms apart), written once with
  :func:`kinerr.analysis.joint_trajectory_csv`; qd and qdd come from the
  spline. The script also times :func:`kinerr.analysis.read_trajectory_csv`
  alone, in this process (its own peak memory is not measured apart).

``--pythonpath DIR`` runs the kinerr of another tree (for a before/after
comparison: ``git archive OLD kinerr | tar -x -C DIR``; the in-process read is
then skipped), ``--python`` another interpreter.
"""

from __future__ import annotations

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ROBOT = "franka-panda"


def run_once(command: list[str], env: dict, cwd: Path) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (MB) of one run of ``command``; it must exit with 0."""
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=cwd)
    _, status, usage = os.wait4(process.pid, 0)
    elapsed = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    error = process.stderr.read().decode(errors="replace")
    process.stderr.close()
    if process.returncode != 0:
        raise SystemExit(f"{shlex.join(command)} exited with {process.returncode}: {error.strip()}")
    return elapsed, usage.ru_maxrss / 1024  # ru_maxrss is in KiB on Linux


def measure(label: str, command: list[str], env: dict, cwd: Path, repeat: int) -> dict:
    times, peaks = [], []
    for _ in range(repeat):
        elapsed, peak = run_once(command, env, cwd)
        times.append(elapsed)
        peaks.append(peak)
    row = {"label": label, "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times)}
    row["peak_mb"] = max(peaks)
    print(
        f"  {label:<48} {row['median_s']:9.2f} s  (min {row['min_s']:.2f}, max {row['max_s']:.2f}, "
        f"{repeat} run{'s' if repeat > 1 else ''})  peak {row['peak_mb']:8.0f} MB",
        flush=True,
    )
    return row


def trajectory_csv_text(rows: int) -> str:
    """``rows`` samples of a smooth motion of the FANUC LR Mate 100iB, 1 ms apart."""
    from kinerr.analysis import joint_trajectory_csv
    from kinerr.robot import load_robot

    robot = load_robot("fanuc-lr-mate-100ib")
    limits = robot.joint_limits
    t = np.arange(rows) * 1e-3
    middle, half = limits.mean(axis=1), 0.4 * (limits[:, 1] - limits[:, 0]) / 2
    periods = np.array([7.0, 5.0, 3.0, 2.0, 1.3])[: robot.n]
    q = middle + half * np.sin(2 * np.pi * t[:, None] / periods + np.arange(robot.n))
    return joint_trajectory_csv(t, q)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (default 3)")
    parser.add_argument("--rows", type=int, default=1_000_000, help="rows of the trajectory CSV (default 1e6)")
    parser.add_argument("--only", default="save,show,trajectory", help="parts to run (default all)")
    parser.add_argument("--keep", help="folder for the files (default: a temporary folder, removed)")
    parser.add_argument("--python", default=sys.executable, help="Python that runs kinerr (default this one)")
    parser.add_argument("--pythonpath", help="PYTHONPATH for the kinerr runs (another tree, for before/after)")
    args = parser.parse_args()
    parts = set(args.only.split(","))
    env = dict(os.environ)
    if args.pythonpath:
        env["PYTHONPATH"] = args.pythonpath
    kinerr = [args.python, "-m", "kinerr"]
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(args.keep or temporary)
        folder.mkdir(parents=True, exist_ok=True)
        print(f"kinerr: {shlex.join(kinerr)}" + (f" (PYTHONPATH={args.pythonpath})" if args.pythonpath else ""))
        print(f"files in {folder}")
        if "save" in parts:
            print(f"save ({ROBOT}, --errors full):")
            for command in ("derive", "analyze"):
                for suffix in (".json", ".mat"):
                    target = folder / f"{command}{suffix}"
                    measure(
                        f"{command} --save {target.name}",
                        [*kinerr, command, ROBOT, "--errors", "full", "--save", str(target)],
                        env,
                        folder,
                        args.repeat,
                    )
            for suffix in (".json", ".mat"):
                size = (folder / f"analyze{suffix}").stat().st_size
                print(f"  analyze{suffix}: {size / 1e6:.1f} MB")
        if "show" in parts:
            print("show:")
            for suffix in (".json", ".mat"):
                target = folder / f"analyze{suffix}"
                if not target.exists():
                    print(f"  {target.name}: not there (run the save part first, with --keep)")
                    continue
                measure(f"show {target.name}", [*kinerr, "show", str(target)], env, folder, args.repeat)
        if "trajectory" in parts:
            csv_path = folder / f"trajectory_{args.rows}.csv"
            if not csv_path.exists():
                csv_path.write_text(trajectory_csv_text(args.rows))
            print(f"trajectory ({args.rows:,} rows, {csv_path.stat().st_size / 1e6:.1f} MB):")
            if not args.pythonpath:
                from kinerr.analysis import read_trajectory_csv

                times = []
                for _ in range(args.repeat):
                    start = time.perf_counter()
                    read_trajectory_csv(csv_path, 5)
                    times.append(time.perf_counter() - start)
                print(f"  {'read_trajectory_csv (in process)':<48} {statistics.median(times):9.2f} s")
            measure(
                "trajectory --csv",
                [*kinerr, "trajectory", "--csv", str(csv_path), "-o", str(folder / "out")],
                env,
                folder,
                args.repeat,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
