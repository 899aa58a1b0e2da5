"""The growth table of issue 23: every command's time against the number of joints.

Random revolute DH chains with the dh error model (seeded, as ``/tmp/probe/gen.py``
of the issue's measurements), each command in a fresh process with an empty
``KINERR_CACHE_DIR`` (so no compiled function comes from the disk cache), a
per-run timeout, the median of ``--repeat`` runs::

    python benchmarks/growth.py                        # n = 6 12 18 25 50 100 200, every command
    python benchmarks/growth.py --sizes 6,12 --commands sensitivity,calibrate --repeat 1
    python benchmarks/growth.py --json growth.json     # also the raw times
    python benchmarks/growth.py --warm                 # the steady state of a user's machine

``--warm``: the disk cache is kept for each chain, and before its timed runs each command runs once,
untimed, with ``KINERR_PROGRAM_KERNEL=now`` (every compiled route compiled at once, the large models'
programs included, :mod:`kinerr.numeric.program_kernel`); the timed runs then load what they need
from the cache, as on a machine where the commands have run before.

A run over the timeout is reported as ``> T``; a failed one as ``failed`` (its
last line of stderr below the table). ``calibrate`` fits the measurements
``simulate-measurements`` wrote for the same chain (made once, outside the timing,
if that command is not in the list). The exponent column is the slope of
log(time) against log(n) between the smallest and the largest size with a time.
``plan-poses --count 20`` fails by design from 18 joints on (20 poses give 60 rows, fewer than
the chain's identifiable parameters); ``--plan-count auto`` asks for just enough poses.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SIZES = (6, 12, 18, 25, 50, 100, 200)
COMMANDS = (
    "sensitivity",
    "tolerance",
    "simulate-measurements",
    "calibrate",
    "derive",
    "identifiability",
    "plan-poses",
    "compensate",
    "trajectory",
    "report",
)


def dh_toml(n: int, seed: int = 0, inertial: bool = False) -> str:
    """A random revolute DH chain of ``n`` joints, dh error model (the generator of the issue's table;
    the tests' chains too, ``tests/helpers/chains.py``), with the same masses on every link if
    ``inertial``."""
    r = random.Random(seed)
    lines = [f'name = "rand-{n}"', 'errors = "dh"', ""]
    for _ in range(n):
        lines += [
            "[[dh]]",
            f"theta = {r.choice([0, 90, -90])}",
            f"d = {r.randint(0, 200)}",
            f"a = {r.randint(50, 300)}",
            f"alpha = {r.choice([0, 90, -90])}",
            "limits = [-170, 170]",
            "",
        ]
        if inertial:
            lines += ["[dh.inertial]", "mass = 2.5", "com = [-20, 5, 30]", "inertia = [0.02, 0.03, 0.01, 0, 0, 0]", ""]
    return "\n".join(lines)


def command_line(command: str, robot: Path, n: int, work: Path, plan_count: int = 20) -> list[str]:
    """The arguments of ``kinerr`` for ``command`` on the chain ``robot`` of ``n`` joints."""
    zeros = ",".join(["0"] * n)
    tens = ",".join(["10"] * n)
    measurements = work / f"m{n}.csv"
    table = {
        "sensitivity": ["sensitivity", str(robot)],
        "tolerance": ["tolerance", str(robot), "--samples", "100000", "--tol", "dq1=0.01"],
        "simulate-measurements": [
            "simulate-measurements",
            str(robot),
            "--poses",
            "80",
            "--seed",
            "1",
            "-o",
            str(measurements),
        ],
        "calibrate": ["calibrate", str(robot), str(measurements)],
        "derive": ["derive", str(robot), "--format", "json"],
        "identifiability": ["identifiability", str(robot)],
        "plan-poses": ["plan-poses", str(robot), "--count", str(plan_count), "-o", str(work / f"plan{n}.csv")],
        "compensate": ["compensate", str(robot), "--q", tens],
        "trajectory": ["trajectory", str(robot), "--waypoints", f"{zeros};{tens}", "-o", str(work / f"traj{n}")],
        "report": ["report", str(robot), "-o", str(work / f"report{n}.html")],
    }
    return table[command]


def run_once(
    kinerr: list[str], arguments: list[str], timeout: float, cache: str | None = None, extra_env: dict | None = None
) -> tuple[float | None, str]:
    """Wall time of one fresh process with an empty cache folder, or the folder ``cache`` kept
    (None: timed out or failed), and why."""
    kept = cache is not None
    cache = cache or tempfile.mkdtemp(prefix="kinerr-growth-cache-")
    env = dict(os.environ, KINERR_CACHE_DIR=cache, **(extra_env or {}))
    start = time.perf_counter()
    try:
        done = subprocess.run(
            [*kinerr, *arguments], env=env, capture_output=True, text=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired:
        return None, "timeout"
    finally:
        if not kept:
            shutil.rmtree(cache, ignore_errors=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no stderr)"])[-1]
        return None, f"failed: {last}"
    return elapsed, ""


def exponent(times: dict) -> float | None:
    """Slope of log(time) against log(n) between the smallest and the largest n with a time."""
    known = sorted((n, t) for n, t in times.items() if isinstance(t, float))
    if len(known) < 2:
        return None
    (n0, t0), (n1, t1) = known[0], known[-1]
    return math.log(t1 / t0) / math.log(n1 / n0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)), help="numbers of joints, comma-separated")
    parser.add_argument("--commands", default=",".join(COMMANDS), help="commands, comma-separated")
    parser.add_argument("--repeat", type=int, default=3, help="runs per cell (median; default 3)")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per run (default 120)")
    parser.add_argument("--kinerr", default=None, help="the kinerr executable (default: this Python's -m kinerr)")
    parser.add_argument("--work", default=None, help="folder for the robot files and outputs (default: temporary)")
    parser.add_argument("--json", default=None, help="also write the raw times to this file")
    parser.add_argument(
        "--plan-count",
        default="20",
        help="poses of plan-poses (default 20, the issue's; 'auto': enough for the chain's errors, "
        "max(20, (4n + 12) // 3 + 1), since 20 poses identify at most 60 parameters and plan-poses refuses fewer rows)",
    )
    parser.add_argument(
        "--warm",
        action="store_true",
        help="keep each chain's disk cache and run each command once, untimed, with KINERR_PROGRAM_KERNEL=now first",
    )
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    commands = [c for c in args.commands.split(",") if c]
    unknown = sorted(set(commands) - set(COMMANDS))
    if unknown:
        parser.error(f"unknown commands: {', '.join(unknown)}")
    kinerr = [args.kinerr] if args.kinerr else [sys.executable, "-m", "kinerr"]
    work = Path(args.work or tempfile.mkdtemp(prefix="kinerr-growth-"))
    work.mkdir(parents=True, exist_ok=True)
    results: dict = {c: {} for c in commands}
    notes = []
    for n in sizes:
        robot = work / f"r{n}.toml"
        robot.write_text(dh_toml(n))
        cache = str(work / f"cache{n}") if args.warm else None
        if "calibrate" in commands and "simulate-measurements" not in commands:
            made, why = run_once(kinerr, command_line("simulate-measurements", robot, n, work), 10 * args.timeout)
            if made is None:
                notes.append(f"n={n}: simulate-measurements for calibrate {why}")
        for command in commands:
            times, why = [], ""
            count = max(20, (4 * n + 12) // 3 + 1) if args.plan_count == "auto" else int(args.plan_count)
            line = command_line(command, robot, n, work, count)
            if args.warm:
                run_once(kinerr, line, 10 * args.timeout, cache, {"KINERR_PROGRAM_KERNEL": "now"})
            for _ in range(args.repeat):
                t, why = run_once(kinerr, line, args.timeout, cache)
                if t is None:
                    break
                times.append(t)
            if len(times) == args.repeat:
                results[command][n] = statistics.median(times)
            else:
                results[command][n] = f"> {args.timeout:g}" if why == "timeout" else "failed"
                if why != "timeout":
                    notes.append(f"{command} n={n}: {why}")
            shown = results[command][n]
            print(f"{command:22s} n={n:4d}  {shown if isinstance(shown, str) else f'{shown:.2f} s'}", flush=True)
    header = "| command | " + " | ".join(map(str, sizes)) + " | exponent |"
    print()
    print(header)
    print("|" + "---|" * (len(sizes) + 2))
    for command in commands:
        cells = []
        for n in sizes:
            v = results[command].get(n)
            cells.append(v if isinstance(v, str) else f"{v:.2f} s")
        e = exponent(results[command])
        print(f"| `{command}` | " + " | ".join(cells) + f" | {'' if e is None else f'{e:.2f}'} |")
    for note in notes:
        print(note)
    if args.json:
        Path(args.json).write_text(json.dumps({"sizes": sizes, "times": results, "notes": notes}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
