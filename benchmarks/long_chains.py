"""kinerr on long serial chains: ``kinerr analyze`` and ``kinerr derive`` at 10 to 200 joints.

    python benchmarks/long_chains.py [--joints 10,25,50,100,200] [--repeats 3] [--timeout 600]

For each n a chain of n revolute joints is written as a robot file
(:func:`chain_toml`: axes z, y, x in turn, like an arm's alternating joints;
joint i at ``[l_i, 10, -5]`` mm from the previous one, so every link has a
parameter and an error ``dl_i``), and the two commands run on it as fresh
subprocesses (``python -m kinerr``, imports included). Each run is measured
by a small wrapper process of its own: wall time around the child and the
child's peak resident memory (``getrusage(RUSAGE_CHILDREN).ru_maxrss``,
so no other run can raise it). A run is repeated ``--repeats`` times (the
median is shown) unless one run takes more than 10 s; a run that exceeds
``--timeout`` is shown as such.

Last, the growth exponent of each command: the least-squares slope of
log(time) against log(n) over the chains measured (1 is linear), and the same
over the chains of 50 joints or more: the start-up (``import kinerr.cli`` in a
fresh process, measured the same way and shown) dominates the short runs.

The chain with these offsets is the one on which ``kinerr analyze`` stalled
in SymEngine's ``cse`` from 151 joints on (see :mod:`kinerr.symbolic.cse`).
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
from pathlib import Path

#: Runs longer than this (s) are not repeated.
REPEAT_BELOW_S = 10.0
#: The second growth exponent is fitted over the chains of at least this many joints.
LARGE_N = 50

_WRAPPER = """
import json, resource, subprocess, sys, time
start = time.perf_counter()
try:
    proc = subprocess.run(sys.argv[2:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=float(sys.argv[1]))
    status, stderr = proc.returncode, proc.stderr.decode("utf-8", "replace")
except subprocess.TimeoutExpired:
    status, stderr = "timeout", ""
wall = time.perf_counter() - start
peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({"wall_s": wall, "peak_mb": peak_kb / 1024, "status": status, "stderr": stderr[-2000:]}))
"""


def chain_toml(n: int) -> str:
    """A robot file: n revolute joints, axes z, y, x in turn, origins ``[l_i, 10, -5]``."""
    axes = ("z", "y", "x")
    lines = [f'name = "chain-{n}"', f'title = "Serial chain, {n} revolute joints"', "", "[parameters]"]
    lines += [f"l{i} = {100 + 10 * (i % 7)}.0" for i in range(1, n + 1)]
    for i in range(1, n + 1):
        lines += [
            "",
            "[[joints]]",
            'type = "revolute"',
            f'axis = "{axes[(i - 1) % 3]}"',
            f'origin = ["l{i}", 10, -5]',
            "limits = [-180, 180]",
        ]
    lines += ["", "[tool]", "origin = [0, 0, 50]", "rpy = [0, 0, 0]", "", "[example]"]
    lines.append(f"q = {[7 * (i % 11) - 20 for i in range(n)]}")
    lines.append(f"qd = {[20 + 3 * (i % 5) for i in range(n)]}")
    lines.append(f"qdd = {[5 + (i % 4) for i in range(n)]}")
    lines.append(f"dq = {[round(0.01 * ((i % 5) - 2), 3) for i in range(n)]}")
    lines += ["", "[example.errors]"]
    lines += [f"dl{i} = {round(0.02 * ((i % 7) - 3), 3)}" for i in range(1, n + 1)]
    return "\n".join(lines) + "\n"


def measure_once(argv: list[str], timeout: float) -> dict:
    """Wall time and peak memory of one run of ``argv``, in a wrapper process of its own."""
    proc = subprocess.run(
        [sys.executable, "-c", _WRAPPER, str(timeout), *argv], capture_output=True, text=True, check=True
    )
    return json.loads(proc.stdout)


def measure(argv: list[str], repeats: int, timeout: float) -> dict:
    runs = [measure_once(argv, timeout)]
    while len(runs) < repeats and runs[0]["status"] == 0 and runs[0]["wall_s"] < REPEAT_BELOW_S:
        runs.append(measure_once(argv, timeout))
    ok = [r for r in runs if r["status"] == 0]
    if not ok:
        return {"status": runs[0]["status"], "stderr": runs[0]["stderr"], "runs": len(runs)}
    return {
        "status": 0,
        "wall_s": statistics.median(r["wall_s"] for r in ok),
        "peak_mb": max(r["peak_mb"] for r in ok),
        "runs": len(ok),
        "notes": sorted({line for r in ok for line in r["stderr"].splitlines() if line.startswith("kinerr: note:")}),
    }


def growth_exponent(ns: list[int], times: list[float]) -> float | None:
    """Least-squares slope of log(time) against log(n)."""
    if len(ns) < 2:
        return None
    x = [math.log(n) for n in ns]
    y = [math.log(t) for t in times]
    mx, my = statistics.fmean(x), statistics.fmean(y)
    sxx = sum((a - mx) ** 2 for a in x)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sxx if sxx else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joints", default="10,25,50,100,200", help="comma-separated chain lengths")
    parser.add_argument("--repeats", type=int, default=3, help="runs per measurement (median), if each is short")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds before a run is given up")
    parser.add_argument("--json", metavar="FILE", help="also write the measurements as JSON")
    args = parser.parse_args(argv)
    ns = [int(t) for t in args.joints.split(",") if t.strip()]
    commands = ("analyze", "derive")
    results = {}
    startup = measure([sys.executable, "-c", "import kinerr.cli"], args.repeats, args.timeout)
    with tempfile.TemporaryDirectory() as tmp:
        for n in ns:
            path = Path(tmp) / f"chain-{n}.toml"
            path.write_text(chain_toml(n), encoding="utf-8")
            for command in commands:
                argv_n = [sys.executable, "-m", "kinerr", command, str(path)]
                results[(n, command)] = measure(argv_n, args.repeats, args.timeout)
                print(f"  measured n={n} {command}", file=sys.stderr, flush=True)

    header = f"{'n':>5}  {'analyze s':>10}  {'analyze MB':>10}  {'derive s':>10}  {'derive MB':>10}"
    print(f"kinerr on serial chains (python {sys.version.split()[0]}, {os.cpu_count()} CPUs)")
    print(f"start-up (import kinerr.cli): {startup['wall_s']:.2f} s, {startup['peak_mb']:.0f} MB")
    print(header)
    print("-" * len(header))

    def cells(r):
        if r["status"] != 0:
            return f"{r['status']!s:>10}", f"{'-':>10}"
        return f"{r['wall_s']:>10.2f}", f"{r['peak_mb']:>10.0f}"

    for n in ns:
        a, d = cells(results[(n, "analyze")]), cells(results[(n, "derive")])
        print(f"{n:>5}  {a[0]}  {a[1]}  {d[0]}  {d[1]}")
    print("-" * len(header))
    exponents = {}
    for command in commands:
        done = [(n, results[(n, command)]["wall_s"]) for n in ns if results[(n, command)]["status"] == 0]
        exponents[command] = growth_exponent([n for n, _ in done], [t for _, t in done])
        large = [(n, t) for n, t in done if n >= LARGE_N]
        exponents[command + "_large_n"] = growth_exponent([n for n, _ in large], [t for _, t in large])
        value, value_large = (
            "n/a" if x is None else f"{x:.2f}" for x in (exponents[command], exponents[command + "_large_n"])
        )
        print(f"growth exponent of {command} (slope of log time vs log n): {value}; over n >= {LARGE_N}: {value_large}")
    notes = sorted({note for r in results.values() for note in r.get("notes", [])})
    if notes:
        print("derive's notes:")
        for note in notes:
            print("  " + note)
    if args.json:
        rows = [{"n": n, "command": c, **results[(n, c)]} for n in ns for c in commands]
        report = {"startup": startup, "runs": rows, "exponents": exponents}
        Path(args.json).write_text(json.dumps(report, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
