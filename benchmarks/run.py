"""kinerr's speed, measured against its peers in one run on one machine.

    python benchmarks/run.py [--quick] [--json FILE] [--robots NAME,...]

For each robot (default: the FANUC LR Mate 100iB, the PUMA 560 and the 7-joint
Franka Panda, each with the error model of its robot file; the Panda's is "dh"):

* derive_s: kinerr's derivation of the full model, cold (the first derivation
  in a fresh Python process, imports excluded) and warm (repeated in one
  process), against ``naive``, a plain SymPy transcription of the seed
  study's script (benchmarks/naive.py);
* build_s: building the evaluator (kinerr: LLVM compilation; naive: sympy.cse
  and lambdify);
* eval_ns_per_config: nominal and real (all six outputs) for N configurations
  (1e6; 2e4 with --quick): kinerr's batched evaluator; Pinocchio's
  forwardKinematics plus frame velocity and classical acceleration called
  once per configuration from Python, for the nominal and the real model; the
  C reference (benchmarks/c_reference.py) looped over the batch;
* ops_after_cse: operation count of the outputs after common-subexpression
  elimination, kinerr (SymEngine) against naive (SymPy).

* the speed section (benchmarks/speed.py; ``--only speed`` runs it alone):
  the vectorized column kernel on one core and on every core against the SIMD
  limit (the plain kernel with no Python around it), the scalar C reference,
  SymForce's generated C++ and CasADi's generated C (benchmarks/peers.py,
  where they are installed), and the Monte Carlo end to end, with the targets
  of issue 13.
* ``--only calibration-speed`` (benchmarks/calibration_speed.py): ``kinerr
  calibrate`` of an 8-joint URDF chain with the full error model, first run
  and fresh process afterwards (the Jacobian from the disk cache), and the
  PUMA from 1,000 poses (issue 21).

Every figure is a median over repeated runs, with its spread (min and max).
Before timing, the contenders are checked against each other on a few rows.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import symengine as se
import sympy

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

import c_reference
import calibration_speed
import naive
import speed

from kinerr.numeric import BatchEvaluator, Evaluator, error_symbols, evaluate_batch
from kinerr.numeric import compiled as compiled_module
from kinerr.robot import load_robot, to_symengine
from kinerr.symbolic import derive_model

DEFAULT_ROBOTS = ("fanuc-lr-mate-100ib", "puma-560", "franka-panda")
#: Also measured in the full mode: the Panda with six errors per link frame.
EXTRA_ROBOTS = ("franka-panda:full",)
TARGETS = {
    "fanuc_derive_warm_s": 0.050,
    "fanuc_eval_vs_c": 1.5,
    "fanuc_eval_vs_pinocchio": 10.0,
    "derive_vs_naive": 10.0,
    "seven_joint_derive_s": 1.0,
}


def summary(samples) -> dict:
    samples = sorted(float(s) for s in samples)
    return {"median": statistics.median(samples), "min": samples[0], "max": samples[-1], "runs": len(samples)}


def timed(function, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        out.append(time.perf_counter() - start)
    return out


def count_ops(expressions) -> int:
    """Arithmetic operations in SymEngine trees: k-1 for a sum or product of
    k terms, 1 for a power or a function call."""
    seen, total = set(), 0
    stack = list(expressions)
    while stack:
        e = stack.pop()
        if e in seen:
            continue
        seen.add(e)
        args = e.args
        if not args:
            continue
        if isinstance(e, (se.Add, se.Mul)):
            total += len(args) - 1
        else:
            total += 1
        stack.extend(args)
    return total


def ops_after_cse(outputs) -> int:
    replacements, reduced = se.cse([to_symengine(e) for e in outputs])
    return count_ops([e for _, e in replacements] + list(reduced))


def load(spec: str):
    """``NAME`` or ``NAME:ERROR_MODEL`` (the file's error model replaced)."""
    name, _, error_model = spec.partition(":")
    return load_robot(name, error_model=error_model or None)


def cold_derivation(spec: str) -> float:
    name, _, error_model = spec.partition(":")
    code = (
        "import time; from kinerr.robot import load_robot; from kinerr.symbolic.model import derive_model; "
        f"t = time.perf_counter(); derive_model(load_robot({name!r}, error_model={error_model or None!r})); "
        "print(time.perf_counter() - t)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(proc.stdout.strip())


def random_batch(robot, model, n_rows: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    n, m = robot.n, len(error_symbols(model))
    q = rng.uniform(-120, 120, (n_rows, n))
    qd = rng.uniform(-200, 200, (n_rows, n))
    qdd = rng.uniform(-500, 500, (n_rows, n))
    errors = rng.uniform(-0.2, 0.2, m)
    return q, qd, qdd, errors


def pinocchio_setup(robot, errors_by_name: dict):
    from helpers.chain_oracle import numeric_placements, pinocchio_from_chain

    parameters = dict(robot.parameters)
    zero = dict.fromkeys(errors_by_name, 0.0)
    nominal = pinocchio_from_chain(robot, numeric_placements(robot, parameters, zero))
    real = pinocchio_from_chain(robot, numeric_placements(robot, parameters, errors_by_name))
    return nominal, real


def pinocchio_loop(models, q, qd, qdd, dq, joint_scale):
    """What a numeric user writes: one call per configuration, nominal and real."""
    import pinocchio as pin

    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    (m_nom, f_nom), (m_real, f_real) = models
    d_nom, d_real = m_nom.createData(), m_real.createData()
    out = []
    for k in range(q.shape[0]):
        qk, vk, ak = q[k] * joint_scale, qd[k] * joint_scale, qdd[k] * joint_scale
        for model, data, frame, qq in ((m_nom, d_nom, f_nom, qk), (m_real, d_real, f_real, qk + dq)):
            pin.forwardKinematics(model, data, qq, vk, ak)
            placement = pin.updateFramePlacement(model, data, frame)
            vel = pin.getFrameVelocity(model, data, frame, world)
            acc = pin.getFrameClassicalAcceleration(model, data, frame, world)
            out.append((placement.translation, vel.linear, acc.linear))
    return out


def bench_robot(name: str, quick: bool) -> dict:
    repeats = 2 if quick else 7
    n_eval = 20_000 if quick else 1_000_000
    n_pin = 500 if quick else 20_000
    robot = load(name)
    model = derive_model(robot)
    row = {
        "title": robot.title,
        "joints": robot.n,
        "error_model": getattr(robot, "error_model", "parameters"),
        "error_symbols": len(model.symbols.errors),
    }

    # -- derivation
    cold = [cold_derivation(name) for _ in range(repeats)]
    warm = timed(lambda: derive_model(robot), repeats * 3)
    # SymPy memoizes every operation in a global cache: a second identical
    # derivation is mostly cache hits. The naive figure clears the cache before
    # each run (what a derivation costs); the cached one is reported beside it.
    naive_times, naive_outputs = [], None
    for _ in range(1 if quick else 3):
        sympy.core.cache.clear_cache()
        start = time.perf_counter()
        naive_outputs = naive.build(model)
        naive_times.append(time.perf_counter() - start)
    cached = timed(lambda: naive.build(model), 1 if quick else 3)
    row["derive_s"] = {
        "kinerr_cold": statistics.median(cold),
        "kinerr_warm": statistics.median(warm),
        "naive": statistics.median(naive_times),
        "naive_sympy_cache_warm": statistics.median(cached),
    }
    row["derive_spread_s"] = {
        "kinerr_cold": summary(cold),
        "kinerr_warm": summary(warm),
        "naive": summary(naive_times),
        "naive_sympy_cache_warm": summary(cached),
    }

    # -- evaluators
    evaluator = Evaluator(model)
    build_kinerr = timed(lambda: BatchEvaluator(Evaluator(model)), repeats)
    compiled = BatchEvaluator(evaluator)
    sym_args = [sympy.Symbol(str(a)) for a in evaluator.args]
    start = time.perf_counter()
    naive_function, _, _ = naive.compile_outputs(naive_outputs, sym_args)
    build_naive = time.perf_counter() - start
    cref = c_reference.CReference(model, evaluator.args)
    row["build_s"] = {"kinerr": statistics.median(build_kinerr), "naive": build_naive}
    row["ops_after_cse"] = {"kinerr": ops_after_cse(model.flat_outputs()), "naive": ops_after_cse(naive_outputs)}

    # -- the same numbers from every contender
    q, qd, qdd, errors = random_batch(robot, model, n_eval)
    params = [v for _, v in robot.parameters]
    result = evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled, results=("nominal", "real"))
    args_real = evaluator.arguments(q, qd, qdd, errors, params)
    args_nominal = args_real.copy()
    args_nominal[:, evaluator.error_columns] = 0.0
    args_both = np.ascontiguousarray(np.vstack([args_real, args_nominal]))
    c_out = np.empty((args_both.shape[0], cref.n_outputs))
    cref(args_both, c_out)
    check = slice(0, 5)
    c_real_v = c_out[check, 12:15]
    assert np.allclose(result.real["v"][check], c_real_v, rtol=1e-12, atol=1e-9), "C reference disagrees"
    naive_real = np.array(
        [np.asarray(naive_function(*row_args), dtype=float).reshape(-1) for row_args in args_real[check]]
    )
    assert np.allclose(naive_real[:, 12:15], c_real_v, rtol=1e-10, atol=1e-8), "naive disagrees"
    joint_scale = evaluator._joint_scale
    dq = errors[: robot.n] * joint_scale
    pin_models = pinocchio_setup(robot, dict(zip([e.name for e in error_symbols(model)], errors)))
    pin_out = pinocchio_loop(pin_models, q[check], qd[check], qdd[check], dq, joint_scale)
    pin_real_v = np.array([pin_out[2 * k + 1][1] for k in range(5)])
    assert np.allclose(pin_real_v, result.real["v"][check], rtol=1e-9, atol=1e-7), "Pinocchio disagrees"

    # -- evaluation
    out = evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled, results=("nominal", "real"))
    kinerr_eval = timed(
        lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled, results=("nominal", "real"), out=out),
        repeats,
    )
    out_one = evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled, workers=1, results=("nominal", "real"))
    kinerr_one_core = timed(
        lambda: evaluate_batch(
            model, q, qd, qdd, errors, evaluator=compiled, workers=1, results=("nominal", "real"), out=out_one
        ),
        repeats,
    )
    kinerr_fresh = timed(
        lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled, workers=1, results=("nominal", "real")),
        repeats,
    )
    with_delta = timed(lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=compiled), repeats)
    c_eval = timed(lambda: cref(args_both, c_out), repeats)
    pin_eval = timed(
        lambda: pinocchio_loop(pin_models, q[:n_pin], qd[:n_pin], qdd[:n_pin], dq, joint_scale), max(1, repeats // 2)
    )
    per = 1e9 / n_eval
    row["n_configs"] = {"kinerr": n_eval, "c_reference": n_eval, "pinocchio": n_pin}
    row["eval_ns_per_config"] = {
        "kinerr": statistics.median(kinerr_eval) * per,
        "pinocchio": statistics.median(pin_eval) * 1e9 / n_pin,
        "c_reference": statistics.median(c_eval) * per,
        "kinerr_one_core": statistics.median(kinerr_one_core) * per,
        "kinerr_fresh_output_one_core": statistics.median(kinerr_fresh) * per,
        "kinerr_with_delta": statistics.median(with_delta) * per,
    }
    row["eval_spread_ns_per_config"] = {
        "kinerr": {k: v * per for k, v in summary(kinerr_eval).items() if k != "runs"},
        "c_reference": {k: v * per for k, v in summary(c_eval).items() if k != "runs"},
        "pinocchio": {k: v * 1e9 / n_pin for k, v in summary(pin_eval).items() if k != "runs"},
    }
    e = row["eval_ns_per_config"]
    d = row["derive_s"]
    row["ratios"] = {
        "derive_kinerr_warm/naive": d["kinerr_warm"] / d["naive"],
        "derive_kinerr_cold/naive": d["kinerr_cold"] / d["naive"],
        "eval_kinerr/pinocchio": e["kinerr"] / e["pinocchio"],
        "eval_kinerr/c_reference": e["kinerr"] / e["c_reference"],
        "eval_kinerr_one_core/c_reference": e["kinerr_one_core"] / e["c_reference"],
    }
    row["default_run_used_the_column_kernel"] = bool(compiled._kernel) and n_eval >= compiled_module.KERNEL_MIN_ROWS
    return row


def peak_memory(name: str, n_rows: int) -> dict:
    """Peak resident memory (Linux VmHWM) of a fresh process that evaluates
    ``n_rows`` random configurations (q of shape (N, n), shared qd, qdd and
    errors), measured from just after the inputs are made: keeping the deltas
    of v and omega, and, separately, streaming all outputs of v through
    iter_batches with a running maximum."""
    code = f"""
import time, numpy as np
from pathlib import Path
from kinerr.robot import load_robot, to_symengine
from kinerr.symbolic.model import derive_model
from kinerr.numeric.batch import evaluate_batch, iter_batches
def hwm():
    line = [l for l in Path("/proc/self/status").read_text().splitlines() if l.startswith("VmHWM")][0]
    return int(line.split()[1])
def reset():
    Path("/proc/self/clear_refs").write_text("5")
robot = load_robot({name!r}); model = derive_model(robot)
q = np.empty(({n_rows}, robot.n))
np.random.default_rng(0).random(out=q)
q *= 180.0
q -= 90.0
reset(); inputs = hwm()
t = time.perf_counter()
r = evaluate_batch(model, q, np.full(robot.n, 100.0), None, None, quantities=("v", "omega"), results=("delta",))
kept, t_kept = hwm(), time.perf_counter() - t
del r
reset()
t = time.perf_counter()
worst = 0.0
kept_results = ("nominal", "real", "delta")
for rows, part in iter_batches(model, q, np.full(robot.n, 100.0), quantities=("v",), results=kept_results):
    worst = max(worst, float(np.abs(part.delta["v"]).max()))
print(inputs, kept, hwm(), t_kept, time.perf_counter() - t)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    inputs, kept, streamed, t_kept, t_streamed = proc.stdout.split()
    mib = 1 / 1024  # VmHWM is in KiB
    return {
        "n_rows": n_rows,
        "resident_with_inputs_mib": int(inputs) * mib,
        "peak_keeping_delta_v_omega_mib": int(kept) * mib,
        "peak_streaming_mib": int(streamed) * mib,
        "keep_s": float(t_kept),
        "stream_s": float(t_streamed),
    }


def machine() -> dict:
    cpu = speed.cpu_model()
    versions = {}
    for module in ("numpy", "sympy", "symengine", "pinocchio"):
        try:
            versions[module] = __import__(module).__version__
        except ImportError:
            versions[module] = None
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "llvm": bool(getattr(se, "have_llvm", False)),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        **versions,
    }


def targets(report: dict) -> list[tuple[str, bool, str]]:
    out = []
    robots = report["robots"]
    fanuc = robots.get("fanuc-lr-mate-100ib")
    if fanuc:
        warm = fanuc["derive_s"]["kinerr_warm"]
        out.append(("FANUC derived in <= 50 ms warm", warm <= TARGETS["fanuc_derive_warm_s"], f"{warm * 1e3:.2f} ms"))
        r = fanuc["ratios"]["eval_kinerr/c_reference"]
        out.append(("FANUC evaluation <= 1.5 x C reference", r <= TARGETS["fanuc_eval_vs_c"], f"{r:.2f} x"))
        r = fanuc["eval_ns_per_config"]["pinocchio"] / fanuc["eval_ns_per_config"]["kinerr"]
        out.append(
            (
                "FANUC evaluation >= 10 x faster than Pinocchio loop",
                r >= TARGETS["fanuc_eval_vs_pinocchio"],
                f"{r:.1f} x faster",
            )
        )
    for name, row in robots.items():
        r = row["derive_s"]["naive"] / row["derive_s"]["kinerr_warm"]
        out.append(
            (f"{name}: derivation >= 10 x faster than naive", r >= TARGETS["derive_vs_naive"], f"{r:.0f} x faster")
        )
        if row["joints"] >= 7 and row["error_symbols"] >= 4 * row["joints"]:
            t = row["derive_s"]["kinerr_warm"]
            out.append(
                (
                    f"{name}: 7 joints, 4+ errors per joint derived in <= 1 s",
                    t <= TARGETS["seven_joint_derive_s"],
                    f"{t * 1e3:.1f} ms ({row['error_symbols']} errors)",
                )
            )
    return out


def print_report(report: dict) -> None:
    m = report["machine"]
    print(f"kinerr benchmark: {m['cpu']}, {m['cores']} cores, Python {m['python']}, LLVM {m['llvm']}, {m['date']}")
    print("medians (min..max) over repeated runs" + ("; QUICK MODE, small N" if report["quick"] else ""))
    for name, row in report["robots"].items():
        d, s, e, es = (
            row["derive_s"],
            row["derive_spread_s"],
            row["eval_ns_per_config"],
            row["eval_spread_ns_per_config"],
        )
        print(
            f"\n{row['title']} ({name}): {row['joints']} joints, error model {row['error_model']}, "
            f"{row['error_symbols']} error symbols"
        )
        print(
            f"  derive   kinerr cold {d['kinerr_cold'] * 1e3:9.2f} ms   warm {d['kinerr_warm'] * 1e3:9.2f} ms"
            f" ({s['kinerr_warm']['min'] * 1e3:.2f}..{s['kinerr_warm']['max'] * 1e3:.2f})"
            f"   naive SymPy {d['naive'] * 1e3:10.1f} ms"
            f" (with SymPy's cache warm {d['naive_sympy_cache_warm'] * 1e3:.1f})"
        )
        print(
            f"  build    kinerr {row['build_s']['kinerr'] * 1e3:.1f} ms   naive cse+lambdify "
            f"{row['build_s']['naive'] * 1e3:.1f} ms"
        )
        print(f"  ops after cse   kinerr {row['ops_after_cse']['kinerr']}   naive {row['ops_after_cse']['naive']}")
        print(
            f"  eval (nominal + real, ns/config)  kinerr {e['kinerr']:9.1f} "
            f"({es['kinerr']['min']:.1f}..{es['kinerr']['max']:.1f})"
            f"   C reference {e['c_reference']:9.1f} ({es['c_reference']['min']:.1f}..{es['c_reference']['max']:.1f})"
            f"   Pinocchio loop {e['pinocchio']:10.1f}"
        )
        print(
            f"       kinerr on one core {e['kinerr_one_core']:.1f}; one core with a fresh output "
            f"{e['kinerr_fresh_output_one_core']:.1f}; all cores with delta {e['kinerr_with_delta']:.1f}"
        )
        print("  ratios  " + "   ".join(f"{k} {v:.3g}" for k, v in row["ratios"].items()))
        print(f"  default run took the column kernel: {row['default_run_used_the_column_kernel']}")
    mem = report["memory"]
    print(
        f"\nmemory, FANUC, N = {mem['n_rows']:,}: resident with the inputs {mem['resident_with_inputs_mib']:.0f} MiB;"
        f" peak keeping delta v and omega {mem['peak_keeping_delta_v_omega_mib']:.0f} MiB ({mem['keep_s']:.1f} s);"
        f" peak streaming nominal, real, delta of v {mem['peak_streaming_mib']:.0f} MiB ({mem['stream_s']:.1f} s)"
    )
    print("\ntargets")
    for label, ok, value in report["targets"]:
        print(f"  {'met   ' if ok else 'MISSED'}  {label}: {value}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small N and few repeats (CI)")
    parser.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    parser.add_argument(
        "--only",
        choices=("speed", "calibration-speed"),
        help="run only the speed section (benchmarks/speed.py: the vectorized kernel, its limit, its peers, "
        "the Monte Carlo end to end) or the calibration's (benchmarks/calibration_speed.py)",
    )
    parser.add_argument(
        "--robots",
        help="comma-separated NAME or NAME:ERROR_MODEL (default: "
        f"{','.join(DEFAULT_ROBOTS)}, and {','.join(EXTRA_ROBOTS)} without --quick)",
    )
    args = parser.parse_args(argv)
    if args.only == "calibration-speed":
        report = {"machine": machine(), "quick": args.quick}
        report["calibration_speed"] = calibration_speed.run(args.quick)
        calibration_speed.print_report(report["calibration_speed"])
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
        return 0
    if args.only == "speed":
        report = {"machine": machine(), "quick": args.quick}
        report["speed"] = speed.run((args.robots or ",".join(speed.DEFAULT_ROBOTS)).split(","), args.quick)
        speed.print_report(report["speed"])
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
        return 0
    if args.robots is None:
        args.robots = ",".join(DEFAULT_ROBOTS + (() if args.quick else EXTRA_ROBOTS))
    report = {"machine": machine(), "quick": args.quick, "robots": {}}
    for name in args.robots.split(","):
        report["robots"][name] = bench_robot(name, args.quick)
    report["memory"] = peak_memory(DEFAULT_ROBOTS[0], 100_000 if args.quick else 10_000_000)
    report["targets"] = [list(t) for t in targets(report)]
    speed_robots = [name for name in args.robots.split(",") if name in speed.DEFAULT_ROBOTS] or speed.DEFAULT_ROBOTS
    report["speed"] = speed.run(speed_robots, args.quick)
    print_report(report)
    print()
    speed.print_report(report["speed"])
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
