"""The vectorized column kernel (kinerr.numeric.compiled) against the scalar C
reference and the LLVM Evaluator, in one run on one machine.

    python benchmarks/vectorized.py [--robots NAME,...] [--sizes 10000,1000000] [--repeats 5] [--json FILE]

For each robot (default: the FANUC LR Mate 100iB, the PUMA 560 with its dh
errors, the Franka Panda with its dh errors; each with the error model of its
robot file) and each N (configurations; each is a nominal row, every error 0,
and a real row, random errors: 2N rows, all 24 outputs):

* c_ref: kinerr's generated scalar C (benchmarks/c_reference.py, ``-O3
  -march=native``) looped over row-major rows, one core;
* llvm: the Evaluator's SymEngine LLVM function on row-major rows, one core;
* cols_1: the column kernel on one thread, the rows laid out by columns (the
  layout it is fastest on: the SIMD limit with only the ctypes call around it);
* rows_1: the same kernel given row-major rows (what the Evaluator's callers
  pass today; the kernel transposes each block of 64 rows);
* cols_all: the column kernel on every core (``os.cpu_count()`` threads).

Each figure is the median wall time of ``--repeats`` runs, in ns per
configuration (nominal + real); for the one-thread contenders the median CPU
time of the calling thread is shown beside it (``cpu``), which a loaded
machine does not inflate. Ratios: ``c_ref / cols_1`` and ``llvm / cols_1`` of
the CPU times (how much faster the kernel is on one core), and the all-core
efficiency ``(cols_1 / cols_all) / cores`` of the wall times (it can only be
measured on an idle machine). Before timing, every contender is checked
against the LLVM Evaluator on the first 2,000 rows.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import c_reference

from kinerr.numeric import Evaluator
from kinerr.numeric.compiled import compile_columns
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

DEFAULT_ROBOTS = ("fanuc-lr-mate-100ib", "puma-560", "franka-panda")


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def measure(function, repeats: int, rows: np.ndarray, out: np.ndarray, options: dict) -> tuple[float, float]:
    """Median wall time and median CPU time of this thread (s) of ``function(rows, out=out, **options)``."""
    function(rows, out=out, **options)  # warm: the output's pages touched, the code loaded
    walls, cpus = [], []
    for _ in range(repeats):
        cpu, wall = time.thread_time(), time.perf_counter()
        function(rows, out=out, **options)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.thread_time() - cpu)
    return statistics.median(walls), statistics.median(cpus)


def argument_rows(evaluator: Evaluator, n_configs: int, seed: int = 0) -> np.ndarray:
    """(2N, n_args), row-major: the real rows (random errors per row) then the nominal ones."""
    rng = np.random.default_rng(seed)
    robot = evaluator.model.robot
    n, m = robot.n, len(evaluator.errors)
    rows = np.empty((2 * n_configs, len(evaluator.args)))
    params = np.array([v for _, v in robot.parameters])
    step = 250_000
    for start in range(0, n_configs, step):  # in pieces, to bound the temporaries
        k = min(step, n_configs - start)
        q, qd, qdd = rng.uniform(-170, 170, (k, n)), rng.uniform(-200, 200, (k, n)), rng.uniform(-500, 500, (k, n))
        real = evaluator.arguments(q, qd, qdd, rng.uniform(-0.2, 0.2, (k, m)), params)
        rows[start : start + k] = real
        real[:, evaluator.error_columns] = 0.0
        rows[n_configs + start : n_configs + start + k] = real
    return rows


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def bench(name: str, sizes: list[int], repeats: int, cores: int) -> list[dict]:
    robot = load_robot(name)
    model = derive_model(robot)
    evaluator = Evaluator(model)
    assert evaluator.backend == "llvm", f"the LLVM route is not available ({evaluator.backend})"
    start = time.perf_counter()
    kernel = compile_columns(evaluator.args, model.flat_outputs())
    build_s = time.perf_counter() - start
    assert kernel is not None, "no compiled kernel on this machine"
    cref = c_reference.CReference(model, evaluator.args)
    results = []
    for n_configs in sizes:
        rows = argument_rows(evaluator, n_configs)
        columns = np.asfortranarray(rows)
        n_rows, n_out = rows.shape[0], kernel.n_outputs
        out_rows = np.empty((n_rows, n_out))
        out_cols = np.empty((n_rows, n_out), order="F")
        check = slice(0, min(2000, n_rows))
        evaluator._function(rows[check], out=out_rows[check])
        reference = out_rows[check].copy()
        cref(np.ascontiguousarray(rows[check]), out_rows[check])
        agreement = {"c_ref": relative(out_rows[check], reference)}
        kernel(columns[check], out=out_cols[check], threads=1)
        agreement["cols"] = relative(out_cols[check], reference)
        kernel(rows[check], out=out_rows[check], threads=cores)
        agreement["rows"] = relative(out_rows[check], reference)
        assert max(agreement.values()) < 1e-12, agreement
        r = repeats if n_configs <= 100_000 else max(3, repeats // 2)
        contenders = {
            "c_ref": (cref, rows, out_rows, {}),
            "llvm": (evaluator._function, rows, out_rows, {}),
            "cols_1": (kernel, columns, out_cols, {"threads": 1}),
            "rows_1": (kernel, rows, out_rows, {"threads": 1}),
            "cols_all": (kernel, columns, out_cols, {"threads": cores}),
        }
        timings = {key: measure(call, r, *rest) for key, (call, *rest) in contenders.items()}
        per = 1e9 / n_configs
        ns = {k: wall * per for k, (wall, _) in timings.items()}
        cpu = {k: c * per for k, (_, c) in timings.items() if k != "cols_all"}
        results.append(
            {
                "robot": name,
                "joints": robot.n,
                "n_args": len(evaluator.args),
                "n_configs": n_configs,
                "build_s": build_s,
                "ns_per_config": ns,
                "cpu_ns_per_config": cpu,
                "agreement": agreement,
                "ratios": {
                    "c_ref/cols_1": ns["c_ref"] / ns["cols_1"],
                    "llvm/cols_1": ns["llvm"] / ns["cols_1"],
                    "cpu c_ref/cols_1": cpu["c_ref"] / cpu["cols_1"],
                    "cpu llvm/cols_1": cpu["llvm"] / cpu["cols_1"],
                    "all_core_efficiency": ns["cols_1"] / ns["cols_all"] / cores,
                },
                "repeats": r,
            }
        )
        del rows, columns, out_rows, out_cols, contenders
    return results


def table(results: list[dict], cores: int) -> str:
    head = (
        f"{'robot':<20} {'N':>8} | {'c_ref':>13} {'llvm':>13} {'cols_1':>13} {'rows_1':>13} {'cols_all':>8}"
        f" | {'c_ref/':>6} {'llvm/':>6} {'eff.':>5}"
    )
    lines = [
        f"ns per configuration (nominal + real, 24 outputs each), median wall (cpu of the calling thread); "
        f"all = {cores} threads",
        "ratios c_ref/cols_1 and llvm/cols_1 of the cpu times; eff. = (cols_1 / cols_all) / cores, of the wall times",
        head,
        f"{'':<20} {'':>8} | {'':>13} {'':>13} {'':>13} {'':>13} {'':>8} | {'cols_1':>6} {'cols_1':>6} {'':>5}",
        "-" * len(head),
    ]
    for row in results:
        ns, cpu, ratio = row["ns_per_config"], row["cpu_ns_per_config"], row["ratios"]
        cell = {key: f"{ns[key]:6.0f} ({cpu[key]:4.0f})" for key in cpu}
        lines.append(
            f"{row['robot']:<20} {row['n_configs']:>8.0e} | {cell['c_ref']:>13} {cell['llvm']:>13} "
            f"{cell['cols_1']:>13} {cell['rows_1']:>13} {ns['cols_all']:8.0f} | {ratio['cpu c_ref/cols_1']:6.2f} "
            f"{ratio['cpu llvm/cols_1']:6.2f} {ratio['all_core_efficiency']:5.2f}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default=",".join(DEFAULT_ROBOTS))
    parser.add_argument("--sizes", default="10000,1000000", help="configurations (each nominal + real)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    cores = os.cpu_count() or 1
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    load_before = load_average()
    results = []
    for name in args.robots.split(","):
        results.extend(bench(name, sizes, args.repeats, cores))
    print(table(results, cores))
    print(f"cores {cores}; load average (1, 5, 15 min) before {load_before}, after {load_average()}")
    builds = ", ".join(f"{r['robot']} {r['build_s']:.2f}" for r in results[:: len(sizes)])
    print(f"kernel build (s; a compilation, or the cache): {builds}")
    if args.json:
        args.json.write_text(json.dumps({"cores": cores, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
