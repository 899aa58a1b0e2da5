"""Time of `kinerr calibrate` on an 8-joint URDF chain with the full error model, first and cached.

    .venv/bin/python benchmarks/calibration_speed.py [--repeat 3] [--poses 50] [--puma-poses 1000]
        [--blas-threads N] [--quick]
    .venv/bin/python benchmarks/run.py --only calibration-speed [--quick]

What is timed (medians of ``--repeat`` runs, with min and max):

* **8-joint chain, first run**: a random 8-joint revolute URDF chain (seed 0,
  written by this script; ``kinerr import-urdf``, error model ``full``: 62
  errors, plus the instrument frame B (6) and the target t (3): 71 unknowns)
  and 50 measurements from ``kinerr simulate-measurements --errors full
  --poses 50 --seed 1``, then ``kinerr calibrate r.toml m.csv --errors full``
  in a fresh process with an empty cache folder (``KINERR_CACHE_DIR``): the
  whole command, Python's start and kinerr's imports included. The chain's
  Jacobian is a straight-line program (its tool pose is over
  ``PROGRAM_FRAME_NODES``), evaluated on NumPy until compiling it has paid
  (:mod:`kinerr.numeric.program_kernel`). Target <= 3 s.
* **8-joint chain, fresh process afterwards**: the same command again, a new
  process, the cache folder kept, after one untimed run with
  ``KINERR_PROGRAM_KERNEL=now`` (the program compiled into the cache, as after
  enough runs): the Jacobian's kernel is loaded from the disk cache, not
  compiled. Target <= 1 s.
* the parts: ``python -c "import kinerr.cli"`` (the imports alone), and, in
  this process, building the ``MeasurementModel`` with an empty cache and
  from the cache.
* **PUMA 560, 1,000 poses**: :func:`kinerr.calibration.calibrate` of the
  ``dh`` model from 1,000 simulated position measurements (0.01 mm noise),
  after the model is compiled. Target <= 0.3 s.

The peer. FIGAROH 1.0.2 on the same chain (with errors simulated on it: this
script's chain has no example errors, so its measurements are of the nominal
chain) and on real TIAGo data is ``benchmarks/figaroh_peer.py``: FIGAROH needs
Pinocchio and runs in its own virtual environment, so it is timed there, not
here. pybotics, the peer of ``benchmarks/calibration.py``, fits only Craig's
MDH chains, not URDF origins with the full error model.

BLAS threads: on a small busy machine a multi-threaded OpenBLAS can make the
small QR and SVD of the identifiability analysis many times slower (measured
here: 3.6-4.3 s against 1.5-1.7 s for the cached run with
``OPENBLAS_NUM_THREADS=1``, load average 7 on 2 cores); ``--blas-threads 1``
sets ``OPENBLAS_NUM_THREADS`` (and OMP, MKL) for the commands and this
process.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import blas_threads

if __name__ == "__main__":
    blas_threads.apply_from_argv()

import numpy as np

JOINTS = 8
FIGAROH = (
    "in its own virtual environment: benchmarks/figaroh_peer.py (the same 8-joint chain with simulated errors, "
    "and real TIAGo data)"
)
TARGETS = {"first": 3.0, "cached": 1.0, "puma": 0.3}


def chain_urdf(n: int = JOINTS, seed: int = 0) -> str:
    """A random serial chain of ``n`` revolute joints (origins within 0.15 m, tilted up to 0.6 rad), a tool link."""
    rng = np.random.default_rng(seed)
    lines = ['<?xml version="1.0"?>', f'<robot name="chain{n}">', '  <link name="base"/>']
    axes = ("1 0 0", "0 1 0", "0 0 1")
    for i in range(1, n + 1):
        xyz = rng.uniform(-0.15, 0.15, 3) + np.array([0.0, 0.0, 0.2])
        rpy = rng.uniform(-0.6, 0.6, 3)
        axis = axes[rng.integers(3)]
        parent = "base" if i == 1 else f"link{i - 1}"
        lines += [
            f'  <link name="link{i}"/>',
            f'  <joint name="j{i}" type="revolute">',
            f'    <parent link="{parent}"/><child link="link{i}"/>',
            f'    <origin xyz="{xyz[0]:.4f} {xyz[1]:.4f} {xyz[2]:.4f}" rpy="{rpy[0]:.4f} {rpy[1]:.4f} {rpy[2]:.4f}"/>',
            f'    <axis xyz="{axis}"/>',
            '    <limit lower="-2.8" upper="2.8" effort="10" velocity="1"/>',
            "  </joint>",
        ]
    lines += [
        '  <link name="tool"/>',
        '  <joint name="tool_fixed" type="fixed">',
        f'    <parent link="link{n}"/><child link="tool"/>',
        '    <origin xyz="0 0 0.1" rpy="0 0 0"/>',
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def kinerr_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "kinerr", *args]


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_timed(command: list[str], env: dict, cwd: Path, cpu: list | None = None) -> tuple[float, str]:
    """Wall time of ``command`` (and its CPU time, user + system, appended to ``cpu``), its output."""
    c0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    if cpu is not None:
        cpu.append(_children_cpu() - c0)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({proc.returncode}): {proc.stderr.strip()[:500]}")
    return elapsed, proc.stdout


def spread(times: list[float], cpu: list[float] | None = None) -> dict:
    out = {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times), "runs": len(times)}
    if cpu:
        out["cpu_median_s"] = statistics.median(cpu)
    return out


def chain_case(folder: Path, poses: int, repeat: int) -> dict:
    """The 8-joint chain: first runs (each with an empty cache), then fresh processes with the cache kept."""
    env = dict(os.environ)
    (folder / "chain.urdf").write_text(chain_urdf())
    setup_cache = folder / "setup-cache"
    env["KINERR_CACHE_DIR"] = str(setup_cache)
    run_timed(kinerr_command("import-urdf", "chain.urdf", "-o", "r.toml"), env, folder)
    simulate = ("simulate-measurements", "r.toml", "--errors", "full", "--poses", str(poses), "--seed", "1")
    run_timed(kinerr_command(*simulate, "-o", "m.csv"), env, folder)
    calibrate = kinerr_command("calibrate", "r.toml", "m.csv", "--errors", "full")
    first, cached, outputs = [], [], []
    cpu = {"first": [], "cached": [], "imports": []}
    for k in range(repeat):
        env["KINERR_CACHE_DIR"] = str(folder / f"cache-{k}")  # empty: the first run compiles
        elapsed, out = run_timed(calibrate, env, folder, cpu["first"])
        first.append(elapsed)
        outputs.append(out)
    # the last cache folder as after enough runs: the chain's Jacobian program compiled into it
    # (KINERR_PROGRAM_KERNEL=now, untimed; by default it is compiled once the time spent on NumPy
    # has paid for it, kinerr.numeric.program_kernel), then fresh processes load from it
    run_timed(calibrate, {**env, "KINERR_PROGRAM_KERNEL": "now"}, folder)
    cached_outputs = []
    for _ in range(repeat):
        elapsed, out = run_timed(calibrate, env, folder, cpu["cached"])
        cached.append(elapsed)
        cached_outputs.append(out)
    imports = [
        run_timed([sys.executable, "-c", "import kinerr.cli"], env, folder, cpu["imports"])[0] for _ in range(repeat)
    ]
    header = outputs[0].splitlines()[:2]
    return {
        "first": spread(first, cpu["first"]),
        "cached": spread(cached, cpu["cached"]),
        "imports": spread(imports, cpu["imports"]),
        # within each group (the compiled program's numbers may differ from NumPy's in the last bits)
        "same_output": all(o == outputs[0] for o in outputs) and all(o == cached_outputs[0] for o in cached_outputs),
        "summary": header,
        "command": "kinerr " + " ".join(calibrate[3:]),
    }


def in_process(folder: Path) -> dict:
    """Building the MeasurementModel of the chain in this process: empty cache, then from it."""
    from kinerr.calibration import MeasurementModel
    from kinerr.numeric import llvm_cache
    from kinerr.robot import load_robot
    from kinerr.symbolic import derive_model

    os.environ["KINERR_CACHE_DIR"] = str(folder / "in-process-cache")
    model = derive_model(load_robot(str(folder / "r.toml"), error_model="full"))
    t0 = time.perf_counter()
    cold = MeasurementModel(model)
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = MeasurementModel(model)
    load_s = time.perf_counter() - t0
    q = np.random.default_rng(3).uniform(-90.0, 90.0, (50, model.robot.n))
    same = all(np.array_equal(a, b) for a, b in zip(cold.robot_terms(q), warm.robot_terms(q)))
    return {
        "unknowns": len(cold.names),
        "compile_s": compile_s,
        "load_s": load_s,
        "compilations": llvm_cache.lambdify_compilations(),
        "loads": llvm_cache.lambdify_loads(),
        "bitwise_equal": same,
    }


def puma_case(poses: int, repeat: int) -> dict:
    from kinerr.calibration import (
        MeasurementModel,
        MeasurementSetup,
        calibrate,
        measurements_csv,
        measurements_from_csv_text,
        pose_limits,
        random_frames,
        random_poses,
        simulate,
    )
    from kinerr.numeric import example_inputs
    from kinerr.robot import load_robot
    from kinerr.symbolic import derive_model

    robot = load_robot("puma-560", error_model="dh")
    mm = MeasurementModel(derive_model(robot))
    ex = example_inputs(robot)
    named = dict(ex.errors)
    errors = np.concatenate([ex.dq, [named.get(e.name, 0.0) for e in mm.errors[robot.n :]]])
    q = random_poses(mm, poses, pose_limits(robot), seed=1)
    B, t = random_frames(2)
    sim = simulate(mm, q, errors, MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=3)
    fit = measurements_from_csv_text(measurements_csv(q, sim.measured), robot, "<simulated>")
    calibrate(mm, fit)  # warm-up
    times, cpu, run = [], [], None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        run = calibrate(mm, fit)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return {**spread(times, cpu), "rms_after_mm": run.rms_mm["fit_after"], "poses": poses}


def run(quick: bool = False, repeat: int | None = None, poses: int = 50, puma_poses: int | None = None) -> dict:
    repeat = repeat or (1 if quick else 3)
    puma_poses = puma_poses or (200 if quick else 1000)
    with tempfile.TemporaryDirectory(prefix="kinerr-calibration-speed-") as name:
        folder = Path(name)
        report = {"chain": chain_case(folder, poses, repeat), "in_process": in_process(folder)}
    report["puma"] = puma_case(puma_poses, repeat)
    report["figaroh"] = FIGAROH
    report["blas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS", "(unset)")
    return report


def print_report(report: dict) -> None:
    chain, part, puma = report["chain"], report["in_process"], report["puma"]
    print(
        f"calibration speed: a random {JOINTS}-joint URDF chain, error model full ({part['unknowns']} unknowns), "
        f"{os.cpu_count()} cores, OPENBLAS_NUM_THREADS={report['blas_threads']}"
    )
    print(f"  {chain['command']}: " + " / ".join(line.strip() for line in chain["summary"]))
    header = f"  {'case':<58} {'median s':>9} {'min s':>8} {'max s':>8} {'CPU s':>7}  target"
    print(header)
    print("  " + "-" * (len(header) - 2))
    rows = [
        ("8-joint chain, first run (empty cache)", chain["first"], f"<= {TARGETS['first']:g} s"),
        ("8-joint chain, fresh process afterwards (cache)", chain["cached"], f"<= {TARGETS['cached']:g} s"),
        ("  of which: python -c 'import kinerr.cli'", chain["imports"], ""),
        (f"PUMA 560 dh, {puma['poses']:,} poses, after compilation", puma, f"<= {TARGETS['puma']:g} s"),
    ]
    for label, s, target in rows:
        cpu = f"{s['cpu_median_s']:>7.3f}" if "cpu_median_s" in s else f"{'':>7}"
        print(f"  {label:<58} {s['median_s']:>9.3f} {s['min_s']:>8.3f} {s['max_s']:>8.3f} {cpu}  {target}")
    print(
        f"  MeasurementModel in process: compiled {part['compile_s']:.3f} s, from the cache {part['load_s']:.4f} s "
        f"(bitwise equal: {part['bitwise_equal']}); every calibrate output identical: {chain['same_output']}"
    )
    print(f"  FIGAROH: {report['figaroh']}")
    print(
        "  CPU s: median user + system time of the process (all its threads): the wall time it would take on an "
        f"idle core (load average {os.getloadavg()[0]:.1f} at the end of this run)"
    )
    print("  targets")
    for key, label in (("first", "first run"), ("cached", "fresh process afterwards")):
        value = chain[key]["median_s"]
        print(f"    {'met   ' if value <= TARGETS[key] else 'MISSED'}  {label}: {value:.2f} s")
    print(f"    {'met   ' if puma['median_s'] <= TARGETS['puma'] else 'MISSED'}  PUMA: {puma['median_s']:.3f} s")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=None, help="runs of each case (default 3, 1 with --quick)")
    parser.add_argument("--poses", type=int, default=50, help="measurements of the 8-joint chain")
    parser.add_argument("--puma-poses", type=int, default=None, help="PUMA poses (default 1000, 200 with --quick)")
    parser.add_argument("--quick", action="store_true", help="one run each, 200 PUMA poses")
    parser.add_argument("--blas-threads", help="OPENBLAS/OMP/MKL_NUM_THREADS for the runs (default: as set)")
    args = parser.parse_args(argv)
    print_report(run(args.quick, args.repeat, args.poses, args.puma_poses))
    return 0


if __name__ == "__main__":
    sys.exit(main())
