"""The vectorized column kernel (kinerr.numeric.compiled) against the scalar C
reference and the LLVM Evaluator, in one run on one machine.

    python benchmarks/vectorized.py [--robots NAME,...] [--sizes 10000,1000000] [--repeats 5] [--json FILE]
    python benchmarks/vectorized.py --nominal [--robots ...] [--sizes ...] [--repeats 5]
    python benchmarks/vectorized.py --break-even [--robots ...] [--repeats 5]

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
  pass; the kernel copies each block of rows into its buffer, as it does
  columns);
* cols_all: the column kernel on every core (``os.cpu_count()`` threads).

``--nominal`` (issue 23, items 4 and 5): nominal + real on one core against a
hand-written SIMD build of the same expressions with a specialised nominal
program (``c_reference.SimdReference``: one ``omp simd`` loop over all rows,
columns in internal units, ``-O3``): ``hand`` (real + specialised nominal),
``hand_same`` (the real program twice, the nominal one with the errors at
0.0, as kinerr's kernel did before), ``hand_al`` (``hand`` on arrays that start
on 64-byte boundaries, as the result blocks of ``evaluate_batch`` do; NumPy's
start 16 bytes past one), ``cols`` (the batch kernel itself, one
ctypes call, one thread, on one column-major matrix of the arguments in
interface units: the layout it is fastest on), ``kinerr`` (``evaluate_batch(...,
results=("nominal", "real"), workers=1, out=...)`` from interface units, the
kernel taken by the default rule, cache warm), ``kinerr_all`` (the same with
delta and angle, every core) and the temporaries of each program; then the
per-row cost of ``evaluate_batch`` (default route and results, ``out=``
reused, every core) at each size against the largest.

``--break-even``: when compiling the batch kernel pays, in a fresh cache
folder: the kernel's compilation, the LLVM function's (what the batch route
compiles otherwise), the LLVM route's and the kernel's cost per configuration
(``evaluate_batch``, all results, every core), the rows at which the
compilation is repaid, and the time of one call of a few rows by each route
(where the kernel in the cache starts to pay: ``KERNEL_MIN_ROWS``).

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
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import c_reference
import speed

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
    return _median_cpu(lambda: function(rows, out=out, **options), repeats)  # the warm-up call touches out's pages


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


def _median_cpu(function, repeats: int) -> tuple[float, float]:
    """Median wall and calling-thread CPU time (s) of ``function()`` after a warm-up call (:func:`speed.measure`)."""
    timed = speed.measure(function, repeats)
    return timed["wall"], timed["cpu"]


def _configurations(model, evaluator, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    k, m = model.robot.n, len(evaluator.errors)
    q, qd, qdd = rng.uniform(-170, 170, (n, k)), rng.uniform(-200, 200, (n, k)), rng.uniform(-500, 500, (n, k))
    return q, qd, qdd, rng.uniform(-0.2, 0.2, (n, m))


def bench_nominal(name: str, sizes: list[int], repeats: int, cores: int) -> list[dict]:
    """The ``--nominal`` figures of one robot (module docstring)."""
    from kinerr.numeric import BatchEvaluator, evaluate_batch
    from kinerr.numeric.compiled import aligned_columns as _aligned_columns
    from kinerr.numeric.kernel_source import c_source

    robot = load_robot(name)
    model = derive_model(robot)
    evaluator = Evaluator(model)
    batch = BatchEvaluator(evaluator)
    assert batch.kernel is not None, "no compiled kernel on this machine"
    zero = range(evaluator.error_columns.start, evaluator.error_columns.stop)
    hand = c_reference.SimdReference(batch.args, batch._outputs, zero=zero)
    source = c_source(batch.args, batch.lazy.outputs, **batch.lazy.options)
    temporaries = {
        "kernel real": source.count("const double kinerr_t"),
        "kernel nominal": source.count("const double kinerr_u"),
        **{f"hand {k}": v for k, v in hand.counts.items()},
    }
    params = [v for _, v in robot.parameters]

    def one_size(n: int) -> dict:
        q, qd, qdd, errors = _configurations(model, evaluator, n)
        real_cols = np.asfortranarray(evaluator.arguments(q, qd, qdd, errors, params))
        zero_cols = real_cols.copy(order="F")
        zero_cols[:, evaluator.error_columns] = 0.0
        out_real, out_nominal = np.empty((n, 24), order="F"), np.empty((n, 24), order="F")
        selection = {"evaluator": batch, "results": ("nominal", "real")}
        mine = evaluate_batch(model, q, qd, qdd, errors, **selection)
        assert batch.lazy.kernel_calls > 0, "evaluate_batch did not take the kernel"
        hand.real(real_cols, out_real)
        hand.nominal(real_cols, out_nominal)
        agreement = max(
            relative(np.asarray(mine.blocks["real"]), out_real),
            relative(np.asarray(mine.blocks["nominal"]), out_nominal),
        )
        assert agreement < 1e-12, agreement
        # the batch kernel itself on the layout it is fastest on: one column-major matrix of the
        # arguments in interface units (its unit conversion in), 48 output columns, one call, one thread
        kernel = batch.kernel
        iface = np.asfortranarray(
            np.hstack([q, qd, qdd, errors, np.broadcast_to(np.asarray(params, dtype=float), (n, len(params)))])
            if not model.gravity
            else np.hstack(
                [
                    q,
                    qd,
                    qdd,
                    errors,
                    np.broadcast_to(np.asarray(params, dtype=float), (n, len(params))),
                    np.full((n, 1), 9806.65),
                ]
            )
        )
        both = np.empty((n, 48), order="F")
        step = np.int64(n * 8)
        pointers = (
            iface.ctypes.data + np.arange(iface.shape[1], dtype=np.int64) * step,
            np.ones(iface.shape[1], dtype=np.int64),
            np.concatenate(
                [
                    both.ctypes.data + np.arange(48, dtype=np.int64) * step,
                    np.zeros(kernel.n_outputs - 48, dtype=np.int64),
                ]
            ),
            np.concatenate([np.ones(48, dtype=np.int64), np.zeros(kernel.n_outputs - 48, dtype=np.int64)]),
        )
        kernel._run(n, pointers, 1, keep=(iface, both))
        assert (
            max(
                relative(both[:, :24], np.asarray(mine.blocks["real"])),
                relative(both[:, 24:], np.asarray(mine.blocks["nominal"])),
            )
            < 1e-15
        )
        # the hand-written build on columns that start on 64-byte boundaries, as evaluate_batch's
        # new result blocks do (NumPy's arrays start 16 bytes past one, which slows vector stores)
        aligned = [_aligned_columns(*real_cols.shape), _aligned_columns(n, 24), _aligned_columns(n, 24)]
        aligned[0][...] = real_cols
        hand.real(aligned[0], aligned[1])
        assert np.array_equal(aligned[1], out_real)
        r = repeats if n <= 100_000 else max(3, repeats // 2)
        timings = {
            "kernel_cols": _median_cpu(lambda: kernel._run(n, pointers, 1, keep=(iface, both)), r),
            "hand": _median_cpu(lambda: (hand.real(real_cols, out_real), hand.nominal(real_cols, out_nominal)), r),
            "hand_aligned": _median_cpu(
                lambda: (hand.real(aligned[0], aligned[1]), hand.nominal(aligned[0], aligned[2])), r
            ),
            "hand_same": _median_cpu(lambda: (hand.real(real_cols, out_real), hand.real(zero_cols, out_nominal)), r),
            "kinerr": _median_cpu(
                lambda: evaluate_batch(model, q, qd, qdd, errors, **selection, workers=1, out=mine), r
            ),
        }
        aligned.clear()  # freed before the fresh results: arrays kept here change what the allocator gives them
        everything = [evaluate_batch(model, q, qd, qdd, errors, evaluator=batch)]
        timings["kinerr_all"] = _median_cpu(
            lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, out=everything[0]), r
        )
        everything.clear()
        # then a fresh result each call: its pages touched first by the kernel's threads
        timings["kinerr_all_fresh"] = _median_cpu(lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch), r)
        per = 1e9 / n
        return {
            "robot": name,
            "n_configs": n,
            "temporaries": temporaries,
            "ns_wall": {k: w * per for k, (w, _) in timings.items()},
            "ns_cpu": {k: c * per for k, (_, c) in timings.items()},
            "agreement": agreement,
            "load": load_average(),
        }

    return [one_size(n) for n in sizes]


def nominal_table(results: list[dict], cores: int) -> str:
    lines = [
        "ns per configuration, nominal + real, one thread (cpu of the calling thread; kinerr_all: every core, "
        "wall, with delta and angle, out= reused; fresh: a new result each call)",
        f"{'robot':<20} {'N':>8} | {'hand':>7} {'hand_same':>9} {'cols':>7} {'cols/hand':>9} {'kinerr':>7} "
        f"{'kinerr/hand':>11} {'hand_same/hand':>14} {'hand_al':>7} {'kinerr/hand_al':>14} | "
        f"{'kinerr_all':>10} {'fresh':>7} "
        f"{'per row vs largest N':>20} | temporaries",
    ]
    largest = {}
    for row in results:
        largest.setdefault(row["robot"], {})[row["n_configs"]] = row["ns_wall"]["kinerr_all"]
    for row in results:
        cpu, wall = row["ns_cpu"], row["ns_wall"]
        sizes = largest[row["robot"]]
        vs = wall["kinerr_all"] / sizes[max(sizes)]
        t = row["temporaries"]
        lines.append(
            f"{row['robot']:<20} {row['n_configs']:>8.0e} | {cpu['hand']:7.1f} {cpu['hand_same']:9.1f} "
            f"{cpu['kernel_cols']:7.1f} {cpu['kernel_cols'] / cpu['hand']:9.2f} {cpu['kinerr']:7.1f} "
            f"{cpu['kinerr'] / cpu['hand']:11.2f} {cpu['hand_same'] / cpu['hand']:14.2f} "
            f"{cpu['hand_aligned']:7.1f} {cpu['kinerr'] / cpu['hand_aligned']:14.2f} | "
            f"{wall['kinerr_all']:10.1f} {wall['kinerr_all_fresh']:7.1f} {vs:20.2f} | "
            f"real {t['kernel real']}, nominal {t['kernel nominal']} "
            f"(load {row['load']})"
        )
    return "\n".join(lines)


def bench_break_even(name: str, repeats: int, n: int = 200_000) -> dict:
    """The ``--break-even`` figures of one robot, in a fresh cache folder."""
    import tempfile

    from kinerr.numeric import BatchEvaluator, ccache, evaluate_batch

    robot = load_robot(name)
    model = derive_model(robot)
    with tempfile.TemporaryDirectory(prefix="kinerr-break-even-") as folder:
        os.chmod(folder, 0o700)
        previous = os.environ.get(ccache.CACHE_ENV)
        os.environ[ccache.CACHE_ENV] = folder
        try:
            evaluator = Evaluator(model)
            batch = BatchEvaluator(evaluator)
            start = time.perf_counter()
            batch.prepare()
            llvm_s = time.perf_counter() - start
            start = time.perf_counter()
            assert batch.kernel is not None
            kernel_s = time.perf_counter() - start
            fresh = BatchEvaluator(Evaluator(model))
            start = time.perf_counter()
            assert fresh.lazy.get(compile=False) is not None
            lookup_s = time.perf_counter() - start
        finally:
            if previous is None:
                os.environ.pop(ccache.CACHE_ENV, None)
            else:
                os.environ[ccache.CACHE_ENV] = previous
    q, qd, qdd, errors = _configurations(model, evaluator, n)
    out_llvm = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False)
    out_kernel = evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True)
    llvm = (
        _median_cpu(
            lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=False, out=out_llvm), repeats
        )[0]
        / n
    )
    kern = (
        _median_cpu(
            lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, out=out_kernel), repeats
        )[0]
        / n
    )
    kern_1 = (
        _median_cpu(
            lambda: evaluate_batch(model, q, qd, qdd, errors, evaluator=batch, kernel=True, workers=1, out=out_kernel),
            repeats,
        )[0]
        / n
    )
    crossover = {}
    for rows in (64, 128, 256, 512, 1024):
        part = (q[:rows], qd[:rows], qdd[:rows], errors[:rows])
        times = {}
        for route in (False, True):
            out = evaluate_batch(model, *part, evaluator=batch, kernel=route)
            times[route] = _median_cpu(
                lambda r=route, o=out, p=part: evaluate_batch(model, *p, evaluator=batch, kernel=r, out=o), 5 * repeats
            )[0]
        crossover[rows] = (times[False] * 1e6, times[True] * 1e6)
    return {
        "robot": name,
        "crossover_us": crossover,
        "kernel_compile_s": kernel_s,
        "llvm_compile_s": llvm_s,
        "lookup_s": lookup_s,
        "llvm_us": llvm * 1e6,
        "kernel_us": kern * 1e6,
        "kernel_one_thread_us": kern_1 * 1e6,
        "break_even_rows": kernel_s / (llvm - kern),
        "break_even_rows_one_thread": kernel_s / (llvm - kern_1),
        "break_even_rows_without_llvm": max(0.0, kernel_s - llvm_s) / (llvm - kern),
        "load": load_average(),
    }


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
    parser.add_argument("--nominal", action="store_true", help="against the hand-written SIMD build (docstring)")
    parser.add_argument("--break-even", action="store_true", help="when compiling the kernel pays (docstring)")
    args = parser.parse_args(argv)
    cores = os.cpu_count() or 1
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    load_before = load_average()
    if args.break_even:
        for name in args.robots.split(","):
            row = bench_break_even(name, args.repeats)
            print(
                f"{name}: kernel compiled in {row['kernel_compile_s']:.2f} s (LLVM {row['llvm_compile_s']:.2f} s, "
                f"cache look-up {row['lookup_s'] * 1e3:.0f} ms); us per configuration (all results): LLVM route "
                f"{row['llvm_us']:.3f}, kernel {row['kernel_us']:.3f} ({cores} threads), "
                f"{row['kernel_one_thread_us']:.3f} (1 thread); break-even {row['break_even_rows']:.3g} rows "
                f"({row['break_even_rows_one_thread']:.3g} on one thread, {row['break_even_rows_without_llvm']:.3g} "
                f"where the kernel spares the LLVM compilation); load {row['load']}"
            )
            calls = ", ".join(f"{n}: {a:.0f} / {b:.0f}" for n, (a, b) in row["crossover_us"].items())
            print(f"  one call, us, LLVM route / kernel (all results, {cores} threads) by rows: {calls}")
        return 0
    if args.nominal:
        results = []
        for name in args.robots.split(","):
            results.extend(bench_nominal(name, sizes, args.repeats, cores))
        print(nominal_table(results, cores))
        print(f"cores {cores}; load average (1, 5, 15 min) before {load_before}, after {load_average()}")
        if args.json:
            args.json.write_text(json.dumps({"cores": cores, "results": results}, indent=2))
        return 0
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
