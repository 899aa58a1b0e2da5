"""The vectorized column kernel against its limit and its peers, and the Monte
Carlo end to end: the speed section of benchmarks/run.py (issue 13).

    python benchmarks/speed.py [--quick] [--robots NAME,...] [--json FILE]

For each robot (default: the FANUC LR Mate 100iB, the PUMA 560 and the Franka
Panda, each with the error model of its robot file: the PUMA's and the
Panda's are "dh") and N configurations (1e6; 2e4 with --quick), every figure in
ns per configuration, nominal + real, all 24 outputs, median of the repeats
(the CPU time of the calling thread beside the wall time for one-core
contenders: a loaded machine does not inflate it):

* ``c_reference``: kinerr's generated scalar C (benchmarks/c_reference.py,
  ``-O3 -march=native``) over the 2N row-major argument rows, one core;
* ``llvm``: the Evaluator's SymEngine LLVM function over the same rows, one core;
* ``symforce``, ``casadi``: their generated code for the same outputs
  (benchmarks/peers.py; SymForce from the interpreter of
  ``$KINERR_SYMFORCE_PYTHON``), one core, checked against the Evaluator first;
* ``simd_limit``: the plain column kernel (``compile_columns(args,
  outputs)``) over the 2N rows laid out by columns, already in internal units,
  one ctypes call, one thread: the kernel with no Python around it;
* ``kinerr_one_core`` / ``kinerr_all_cores``: what a user calls,
  ``evaluate_batch(model, q, qd, qdd, errors, results=("nominal", "real"),
  out=...)`` from interface units (deg, mm; row-major arrays as users have
  them), on one thread and on every core;
* ``kinerr_with_delta_all_cores``: the same with the delta and the rotation
  angle too (a fresh result each time).

Monte Carlo end to end: ``monte_carlo`` of 1e6 samples (2e4 with --quick) at
the robot's example configuration, with the tolerances of its robot file
(the FANUC's; for robots without any, +-0.05 on every error), evaluator and
sensitivities built beforehand: sampling, evaluation and statistics; beside it
the pure evaluation of as many rows (the plain kernel, all cores).

Targets (issue 13): one core <= 1.3 x the SIMD limit and >= 2.5 x faster than
the scalar C; all cores >= 0.8 x cores x the one-core rate; the Monte Carlo
<= 0.25 s on all cores and <= 2 x the pure evaluation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import c_reference
import peers

from kinerr.analysis import SensitivityEvaluator, first_order_model, model_tolerances, monte_carlo
from kinerr.numeric import BatchEvaluator, Evaluator, evaluate_batch, example_inputs
from kinerr.numeric.compiled import compile_columns, resolve_threads
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

DEFAULT_ROBOTS = ("fanuc-lr-mate-100ib", "puma-560", "franka-panda")
TARGETS = {"simd_limit_ratio": 1.3, "vs_c_reference": 2.5, "all_core_efficiency": 0.8, "mc_s": 0.25, "mc_vs_eval": 2.0}


def load_average() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``), else :func:`platform.processor`."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def measure(function, repeats: int) -> dict:
    """Median wall and calling-thread CPU time (s) of ``function()``, after one warm-up call."""
    function()
    walls, cpus = [], []
    for _ in range(repeats):
        cpu, wall = time.thread_time(), time.perf_counter()
        function()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.thread_time() - cpu)
    return {"wall": statistics.median(walls), "cpu": statistics.median(cpus), "min_wall": min(walls)}


def worst_relative(got: np.ndarray, reference: np.ndarray) -> float:
    """Largest difference of an output vector relative to its largest component."""
    worst = 0.0
    for a, b in ((0, 3), (3, 12), (12, 15), (15, 18), (18, 21), (21, 24)):
        scale = np.maximum(np.max(np.abs(reference[:, a:b]), axis=1), 1e-300)
        worst = max(worst, float(np.max(np.max(np.abs(got[:, a:b] - reference[:, a:b]), axis=1) / scale)))
    return worst


def bench_robot(name: str, quick: bool, cores: int) -> dict:
    n_configs = 20_000 if quick else 1_000_000
    n_samples = 20_000 if quick else 1_000_000
    repeats = 3 if quick else 7
    robot = load_robot(name)
    model = derive_model(robot)
    evaluator = Evaluator(model, backend="llvm")
    batch = BatchEvaluator(evaluator)
    start = time.perf_counter()
    assert batch.kernel is not None, "no column kernel on this machine (no C compiler?)"
    plain = compile_columns(evaluator.args, model.flat_outputs())
    build_s = time.perf_counter() - start
    rng = np.random.default_rng(0)
    n, m = robot.n, len(evaluator.errors)
    q = rng.uniform(-170, 170, (n_configs, n))
    qd = rng.uniform(-200, 200, (n_configs, n))
    qdd = rng.uniform(-500, 500, (n_configs, n))
    errors = rng.uniform(-0.2, 0.2, (n_configs, m))
    params = [v for _, v in robot.parameters]
    real_rows = evaluator.arguments(q, qd, qdd, errors, params)
    rows = np.vstack([real_rows, real_rows])
    rows[n_configs:, evaluator.error_columns] = 0.0  # the nominal rows
    columns = np.asfortranarray(rows)
    out_rows = np.empty((2 * n_configs, 24))
    out_columns = np.empty((2 * n_configs, 24), order="F")

    # -- the same numbers from every contender, before any timing
    check = slice(0, 2000)
    reference = np.asarray(evaluator.raw(rows[check]))
    agreement = {}
    cref = c_reference.CReference(model, evaluator.args)
    cref(np.ascontiguousarray(rows[check]), out_rows[check])
    agreement["c_reference"] = worst_relative(out_rows[check], reference)
    plain(columns[check], out=out_columns[check], threads=1)
    agreement["simd_limit"] = worst_relative(out_columns[check], reference)
    result = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, results=("nominal", "real"), kernel=True)
    both = np.vstack([np.asarray(result.blocks["real"][: check.stop // 2]), result.blocks["nominal"][:1000]])
    ref_both = np.vstack([reference[:1000], np.asarray(evaluator.raw(rows[n_configs : n_configs + 1000]))])
    degrees = 180.0 / np.pi
    ref_both[:, 15:18] *= degrees  # evaluate_batch gives omega and omega_dot in deg/s, deg/s^2
    ref_both[:, 21:24] *= degrees
    agreement["kinerr"] = worst_relative(both, ref_both)
    contenders_peers = peers.build_peers(model, evaluator)
    unavailable = {}
    for key, peer in contenders_peers.items():
        if peer.call is None:
            unavailable[key] = peer.reason
            continue
        peer.call(np.ascontiguousarray(rows[check]), out_rows[check])
        agreement[key] = worst_relative(out_rows[check], reference)
    assert max(agreement.values()) < 1e-12, agreement

    # -- timing
    contiguous = np.ascontiguousarray(rows)
    timings = {
        "c_reference": measure(lambda: cref(contiguous, out_rows), repeats),
        "llvm": measure(lambda: evaluator._function(rows, out=out_rows), max(2, repeats // 2)),
        "simd_limit": measure(lambda: plain(columns, out=out_columns, threads=1), repeats),
    }
    for key, peer in contenders_peers.items():
        if peer.call is not None:
            timings[key] = measure(lambda p=peer: p.call(contiguous, out_rows), repeats)
    selection = {"evaluator": batch, "results": ("nominal", "real"), "kernel": True, "out": result}
    timings["kinerr_one_core"] = measure(
        lambda: evaluate_batch(model, q, qd, qdd, errors, workers=1, **selection), repeats
    )
    timings["kinerr_all_cores"] = measure(
        lambda: evaluate_batch(model, q, qd, qdd, errors, workers=cores, **selection), repeats
    )
    timings["kinerr_with_delta_all_cores"] = measure(
        lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, workers=cores),
        max(2, repeats // 2),
    )
    # -- the same on one core for N = 1e4 configurations (the data in cache)
    n_small = min(10_000, n_configs)
    small_rows = np.vstack([rows[:n_small], rows[n_configs : n_configs + n_small]])
    small_columns, small_out = np.asfortranarray(small_rows), np.empty((2 * n_small, 24), order="F")
    small_rows_out = np.empty((2 * n_small, 24))
    part = slice(0, n_small)
    small = {
        "c_reference": measure(lambda: cref(small_rows, small_rows_out), 3 * repeats),
        "simd_limit": measure(lambda: plain(small_columns, out=small_out, threads=1), 3 * repeats),
    }
    small_result = evaluate_batch(
        model, q[part], qd[part], qdd[part], errors[part], evaluator=batch, results=("nominal", "real"), kernel=True
    )
    small["kinerr_one_core"] = measure(
        lambda: evaluate_batch(
            model,
            q[part],
            qd[part],
            qdd[part],
            errors[part],
            evaluator=batch,
            results=("nominal", "real"),
            kernel=True,
            workers=1,
            out=small_result,
        ),
        3 * repeats,
    )
    in_cache = {key: v["cpu"] * 1e9 / n_small for key, v in small.items()}
    per = 1e9 / n_configs
    ns = {k: v["wall"] * per for k, v in timings.items()}
    cpu_ns = {k: v["cpu"] * per for k, v in timings.items() if "all_cores" not in k}

    # -- Monte Carlo end to end, and the pure evaluation of as many rows
    inputs = example_inputs(robot)
    tolerances = model_tolerances(model)
    tolerance_source = "robot file"
    if not tolerances.any:
        tolerances = model_tolerances(model, bounds={e.name: 0.05 for e in evaluator.errors})
        tolerance_source = "+-0.05 on every error"
    sensitivity = SensitivityEvaluator(first_order_model(model), evaluator)
    mc = measure(
        lambda: monte_carlo(model, inputs, tolerances, n_samples, 1, evaluator, sensitivity, threads=cores),
        max(3, repeats // 2),
    )
    mc_one = measure(
        lambda: monte_carlo(model, inputs, tolerances, n_samples, 1, evaluator, sensitivity, threads=1),
        max(3, repeats // 2),
    )
    sample_rows = evaluator.arguments(
        inputs.q, inputs.qd, inputs.qdd, rng.uniform(-0.05, 0.05, (n_samples, m)), params, inputs.g
    )
    sample_columns = np.asfortranarray(sample_rows)
    sample_out = np.empty((n_samples, 24), order="F")
    pure = measure(lambda: plain(sample_columns, out=sample_out, threads=cores), repeats)
    one, limit, c = cpu_ns["kinerr_one_core"], cpu_ns["simd_limit"], cpu_ns["c_reference"]
    return {
        "title": robot.title,
        "joints": robot.n,
        "error_model": getattr(robot, "error_model", "parameters"),
        "errors": m,
        "n_configs": n_configs,
        "kernel_build_s": build_s,
        "agreement": agreement,
        "unavailable": unavailable,
        "ns_per_config": ns,
        "cpu_ns_per_config": cpu_ns,
        "in_cache_cpu_ns_per_config": {"n_configs": n_small, **in_cache},
        "monte_carlo": {
            "samples": n_samples,
            "tolerances": tolerance_source,
            "all_cores_s": mc["wall"],
            "one_core_s": mc_one["wall"],
            "pure_evaluation_all_cores_s": pure["wall"],
        },
        "ratios": {
            "one_core/simd_limit (cpu)": one / limit,
            "c_reference/one_core (cpu)": c / one,
            "in cache: one_core/simd_limit (cpu)": in_cache["kinerr_one_core"] / in_cache["simd_limit"],
            "in cache: c_reference/one_core (cpu)": in_cache["c_reference"] / in_cache["kinerr_one_core"],
            "all_core_efficiency": (ns["kinerr_one_core"] / ns["kinerr_all_cores"]) / cores,
            "mc/pure_evaluation": mc["wall"] / pure["wall"],
        },
        "load_average": load_average(),
    }


def targets(report: dict) -> list[tuple[str, bool, str]]:
    out = []
    cores = report["cores"]
    for name, row in report["robots"].items():
        r = row["ratios"]
        mc = row["monte_carlo"]
        n_small = row["in_cache_cpu_ns_per_config"]["n_configs"]
        out += [
            (
                f"{name}: N = {n_small:.0e}, one core <= {TARGETS['simd_limit_ratio']} x the SIMD limit",
                r["in cache: one_core/simd_limit (cpu)"] <= TARGETS["simd_limit_ratio"],
                f"{r['in cache: one_core/simd_limit (cpu)']:.2f} x",
            ),
            (
                f"{name}: N = {n_small:.0e}, one core >= {TARGETS['vs_c_reference']} x faster than the scalar C",
                r["in cache: c_reference/one_core (cpu)"] >= TARGETS["vs_c_reference"],
                f"{r['in cache: c_reference/one_core (cpu)']:.2f} x faster",
            ),
            (
                f"{name}: N = {row['n_configs']:.0e}, one core <= {TARGETS['simd_limit_ratio']} x the SIMD limit",
                r["one_core/simd_limit (cpu)"] <= TARGETS["simd_limit_ratio"],
                f"{r['one_core/simd_limit (cpu)']:.2f} x",
            ),
            (
                f"{name}: N = {row['n_configs']:.0e}, one core >= {TARGETS['vs_c_reference']} x faster than "
                "the scalar C",
                r["c_reference/one_core (cpu)"] >= TARGETS["vs_c_reference"],
                f"{r['c_reference/one_core (cpu)']:.2f} x faster",
            ),
            (
                f"{name}: all cores >= {TARGETS['all_core_efficiency']} x {cores} x the one-core rate",
                r["all_core_efficiency"] >= TARGETS["all_core_efficiency"],
                f"{r['all_core_efficiency'] * cores:.2f} x the one-core rate ({r['all_core_efficiency']:.2f} per core)",
            ),
            (
                f"{name}: Monte Carlo of {mc['samples']:.0e} samples <= {TARGETS['mc_s']} s on all cores",
                mc["all_cores_s"] <= TARGETS["mc_s"],
                f"{mc['all_cores_s']:.3f} s",
            ),
            (
                f"{name}: Monte Carlo <= {TARGETS['mc_vs_eval']} x the pure evaluation of its rows",
                r["mc/pure_evaluation"] <= TARGETS["mc_vs_eval"],
                f"{r['mc/pure_evaluation']:.2f} x ({mc['pure_evaluation_all_cores_s']:.3f} s)",
            ),
        ]
    return out


ORDER = (
    "c_reference",
    "llvm",
    "symforce",
    "casadi",
    "simd_limit",
    "kinerr_one_core",
    "kinerr_all_cores",
    "kinerr_with_delta_all_cores",
)


def print_report(report: dict) -> None:
    print(
        f"speed: ns per configuration (nominal + real, 24 outputs), median wall (cpu of the calling thread); "
        f"{report['cores']} cores; load average before {report['load_before']}"
    )
    for name, row in report["robots"].items():
        print(
            f"\n{row['title']} ({name}): {row['joints']} joints, error model {row['error_model']}, "
            f"{row['errors']} errors, N = {row['n_configs']:.0e}, kernel build {row['kernel_build_s']:.2f} s, "
            f"load {row['load_average']}"
        )
        ns, cpu = row["ns_per_config"], row["cpu_ns_per_config"]
        for key in ORDER:
            if key not in ns:
                if key in row["unavailable"]:
                    print(f"  {key:<28} unavailable: {row['unavailable'][key]}")
                continue
            extra = f" ({cpu[key]:8.1f})" if key in cpu else ""
            agree = row["agreement"].get(key)
            check = f"   check {agree:.1e}" if agree is not None else ""
            print(f"  {key:<28} {ns[key]:9.1f}{extra}{check}")
        small = row["in_cache_cpu_ns_per_config"]
        print(
            f"  N = {small['n_configs']:.0e} (in cache), cpu ns per configuration, one core: c_reference "
            f"{small['c_reference']:.1f}, simd_limit {small['simd_limit']:.1f}, kinerr_one_core "
            f"{small['kinerr_one_core']:.1f}"
        )
        mc = row["monte_carlo"]
        print(
            f"  Monte Carlo {mc['samples']:.0e} samples ({mc['tolerances']}): all cores {mc['all_cores_s']:.3f} s, "
            f"one core {mc['one_core_s']:.3f} s; pure evaluation of as many rows, all cores "
            f"{mc['pure_evaluation_all_cores_s']:.3f} s"
        )
        print("  ratios  " + "   ".join(f"{k} {v:.3g}" for k, v in row["ratios"].items()))
    print("\ntargets (issue 13)")
    for label, ok, value in report["targets"]:
        print(f"  {'met   ' if ok else 'MISSED'}  {label}: {value}")


def run(robots, quick: bool) -> dict:
    cores = resolve_threads(None)
    report = {"cores": cores, "quick": quick, "load_before": load_average(), "robots": {}}
    for name in robots:
        report["robots"][name] = bench_robot(name, quick, cores)
    report["targets"] = [list(t) for t in targets(report)]
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small N and few repeats")
    parser.add_argument("--robots", default=",".join(DEFAULT_ROBOTS))
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    report = run(args.robots.split(","), args.quick)
    print_report(report)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
