"""kinerr's batch torques against Pinocchio's C++ ``rnea`` loop, one core, nominal + real.

    python benchmarks/pinocchio_cpp.py [--rows N] [--repeats R] [--robots NAME,...]
                                       [--headers DIR] [--json FILE]

Issue 23's target: "PUMA and Panda torques, nominal + real, batch of 1e6:
>= 3x Pinocchio's C++ rnea, kinerr on one core".

Per robot (built-in puma-560 and franka-panda by default):

1. The robot's joint errors ``dq`` and every geometric error of its error model
   are drawn at random (uniform, +-0.2 mm or deg, seeded) and the nominal and the
   real chain exported with ``kinerr export-urdf`` (``--real --dq=... --param
   NAME=VALUE``): the real URDF folds ``dq`` into the joint origins, so that both
   models take the same joint values ``q``. The rotor inertias ``Ia`` are read
   from the file's ``<kinerr>`` element (Pinocchio ignores it) and given to the
   C++ program, which sets them as ``model.armature``; viscous and Coulomb
   friction come from the URDF's ``<dynamics damping friction>`` (Pinocchio's
   ``model.damping``, ``model.friction``; rnea itself does not add them).
2. ``N`` random rows (seeded): ``q`` uniform within the joint limits, ``qd``
   uniform in +-180 deg/s, ``qdd`` in +-500 deg/s^2; written once in SI (rad,
   rad/s, rad/s^2) to a binary file for the C++ program.
3. benchmarks/pinocchio_rnea.cpp, compiled with g++ ``-O3`` (C++17) against
   the headers and libraries the ``pin`` wheel ships (``cmeel.prefix``), with
   Eigen's and urdfdom's headers from the PyPI packages ``cmeel-eigen`` and
   ``cmeel-urdfdom-headers`` (the wheel ships neither; ``--headers DIR`` where
   they were installed with ``pip --target DIR``, else this environment):
   ``pinocchio::urdf::buildModel`` of both files, gravity
   (0, 0, -9.80665), armature, then per row ``rnea`` of the nominal and of the
   real model plus friction, every row's torques stored, single thread, timed
   with ``std::chrono::steady_clock``. Three builds: ``header`` (rnea
   instantiated in the program, -O3 -march=native), ``header_generic`` (the
   same, -O3 for the baseline x86-64: Eigen's SSE2 code) and ``library`` (the
   explicit instantiation inside ``libpinocchio_default.so``, as the wheel
   built it). The fastest one is the reference.
   ABI note: with -march=native on an AVX machine Eigen would align its heap
   blocks to 32 or 64 bytes and free with its own aligned free, and the
   wheel's library (built for 16) then crashes in ``buildModel``; so the
   program is built with ``EIGEN_MAX_ALIGN_BYTES=16`` and
   ``EIGEN_MALLOC_ALREADY_ALIGNED=1`` (AVX code, the wheel's layout).
4. kinerr: ``kinerr.numeric.dynamics.batch_torques(evaluator, q, qd, qdd,
   errors=...)`` on the same rows (interface units, deg), its evaluator
   (``dynamics_evaluator_of``) built once and warm (the column kernel announced
   and compiled before timing), ``KINERR_THREADS=1``: nominal, real and delta.
   ``batch_torques`` takes its torque kernel (``DynamicsEvaluator.lazy``: real,
   nominal and delta torques, drive terms included, in one pass, written
   straight into the result). Also ``batch_torques(..., out=)`` into the arrays
   of an earlier call, written before (as the C++ program's output vector, zeroed
   before its timed pass): the same work without the first touch of fresh memory
   for the result (three (N, n) arrays; on this virtual machine the first touch
   of memory returned to the host costs up to about 0.6 us a row for the Panda,
   more than the kernel): where the time goes.
5. Before timing, the first ``--check`` rows of both are compared: the largest
   ``|tau_pinocchio - tau_kinerr|`` over a row, against that row's largest
   ``|tau|``, must be <= ``--tolerance`` (1e-8), else the benchmark stops.

Timing: ``--repeats`` rounds; in each round the C++ builds (one timed pass
each, after an untimed pass over the first 10,000 rows) and then kinerr, so
that a change in the machine's load falls on all of them; medians, with the
load average (``os.getloadavg``) before and after. The machine's other work
counts: quote the load with the figures.
"""

from __future__ import annotations

import os

# one core for kinerr's kernel and nothing else of NumPy's
os.environ["KINERR_THREADS"] = "1"
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse
import hashlib
import json
import platform
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "pinocchio_rnea.cpp"
DEFAULT_ROBOTS = ("puma-560", "franka-panda")
TARGET_RATIO = 3.0
QD_MAX_DEG = 180.0  # deg/s (mm/s for a prismatic joint)
QDD_MAX_DEG = 500.0  # deg/s^2
ERROR_MAX = 0.2  # mm or deg
#: The compile definitions of the wheel's CMake targets (lib/cmake/pinocchio/pinocchioTargets.cmake)
#: and the urdfdom headers' version (cmeel-urdfdom-headers 3.0.0); see the module docstring for the
#: two Eigen ones.
DEFINES = (
    "-DNDEBUG",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    "-DPINOCCHIO_WITH_URDFDOM",
    "-DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3",
    "-DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0",
    "-DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0",
    "-DEIGEN_MAX_ALIGN_BYTES=16",
    "-DEIGEN_MALLOC_ALREADY_ALIGNED=1",
)
FLAGS = ("-std=c++17", "-O3")
#: The builds of the C++ loop: their flags on top of FLAGS and DEFINES (module docstring).
VARIANTS = {
    "header": ("-march=native",),
    "header_generic": (),
    "library": ("-march=native", "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION"),
}
LIBRARIES = ("-lpinocchio_parsers", "-lpinocchio_default", "-lurdfdom_model")
INSTALL_HINT = (
    "install the headers the pin wheel lacks, e.g. "
    "`python -m pip install --target /tmp/pinocchio-headers cmeel-eigen cmeel-urdfdom-headers==3.0.0` "
    "and pass --headers /tmp/pinocchio-headers (or install them into this environment)"
)


class Skip(Exception):
    """What this machine lacks for the benchmark (one line)."""


# ---------------------------------------------------------------- the C++ side


def _prefixes(extra: str | None) -> list[Path]:
    """The cmeel prefixes to search for headers: ``extra`` (a ``pip --target`` folder or a
    prefix) first, then this environment's site-packages."""
    out = []
    if extra:
        root = Path(extra)
        out += [root / "cmeel.prefix", root]
    for key in ("purelib", "platlib"):
        out.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix")
    return out


def toolchain(headers: str | None) -> dict:
    """The compiler, the pin wheel's prefix and the include folders of Eigen and urdfdom's
    headers; :class:`Skip` with what is missing."""
    compiler = shutil.which(os.environ.get("CXX", "g++"))
    if compiler is None:
        raise Skip("no C++ compiler (g++, or $CXX)")
    try:
        import pinocchio
    except ImportError:
        raise Skip("Pinocchio is not installed (pip install pin)") from None
    prefix = Path(pinocchio.__file__).resolve()  # .../cmeel.prefix/lib/python3.X/site-packages/pinocchio
    while prefix.name != "cmeel.prefix" and prefix != prefix.parent:
        prefix = prefix.parent
    if not (prefix / "include" / "pinocchio" / "algorithm" / "rnea.hpp").is_file():
        raise Skip(f"the pin wheel's headers are not in {prefix}/include")
    found = {}
    for what, relative, probe in (
        ("eigen", "include/eigen3", "Eigen/Core"),
        ("urdfdom_headers", "include/urdfdom_headers", "urdf_model/model.h"),
    ):
        for root in _prefixes(headers):
            if (root / relative / probe).is_file():
                found[what] = root / relative
                break
        else:
            raise Skip(f"no {probe} ({what}): {INSTALL_HINT}")
    return {
        "compiler": compiler,
        "version": subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout.splitlines()[0],
        "prefix": prefix,
        "pinocchio": pinocchio.__version__,
        **found,
    }


def build(tools: dict, variant: str, build_dir: Path) -> Path:
    """The compiled program of ``variant`` (cached in ``build_dir`` by the hash of its
    source, flags and prefix: a first build takes one to two minutes)."""
    prefix = tools["prefix"]
    command = [
        tools["compiler"],
        *FLAGS,
        *DEFINES,
        *VARIANTS[variant],
        f"-I{prefix / 'include'}",
        f"-I{tools['eigen']}",
        f"-I{tools['urdfdom_headers']}",
        str(SOURCE),
        "-o",
        "OUT",
        f"-L{prefix / 'lib'}",
        f"-Wl,-rpath,{prefix / 'lib'}",
        *LIBRARIES,
    ]
    key = hashlib.sha256((SOURCE.read_text() + "\0".join(command) + tools["version"]).encode()).hexdigest()[:16]
    target = build_dir / f"pinocchio_rnea-{variant}-{key}"
    if target.is_file():
        return target
    build_dir.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".partial")
    command[command.index("OUT")] = str(partial)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {SOURCE.name} ({variant}) failed:\n{done.stderr[-4000:]}")
    partial.replace(target)
    print(f"  compiled the {variant} build in {time.perf_counter() - start:.0f} s: {target}", file=sys.stderr)
    return target


def run_program(program: Path, files: dict, rows: int, repeats: int, check: int) -> tuple[list[float], np.ndarray]:
    """The C++ loop's seconds per pass and the first ``check`` rows' torques (check, 2, n)."""
    done = subprocess.run(
        [
            str(program),
            str(files["nominal"]),
            str(files["real"]),
            str(files["rows"]),
            str(rows),
            str(files["armature"]),
            str(repeats),
            str(check),
            str(files["out"]),
        ],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise RuntimeError(f"{program.name} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    seconds = [float(line.split()[1]) for line in done.stdout.splitlines() if line.startswith("seconds ")]
    torques = np.fromfile(files["out"], dtype=np.float64)
    n = files["n"]
    return seconds, torques.reshape(-1, 2, n)


# ---------------------------------------------------------------- the robot, its files and rows


def export(robot_name: str, dq: np.ndarray, errors: dict, folder: Path) -> dict:
    """The nominal and the real URDF by ``kinerr export-urdf``; the rotor inertias of its
    ``<kinerr>`` element (the same in both)."""
    from lxml import etree

    files = {}
    for which in ("nominal", "real"):
        path = folder / f"{robot_name}-{which}.urdf"
        command = [sys.executable, "-m", "kinerr", "export-urdf", robot_name, "-o", str(path), "-q"]
        if which == "real":
            command += ["--real", "--dq=" + ",".join(repr(float(v)) for v in dq)]
            for name, value in errors.items():
                command += ["--param", f"{name}={float(value)!r}"]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"kinerr export-urdf failed: {done.stderr.strip()}")
        files[which] = path
    rotors = []
    for which in ("nominal", "real"):
        root = etree.parse(str(files[which])).getroot()
        n = len([j for j in root.findall("joint") if j.get("type") != "fixed"])
        ia = np.zeros(n)
        for drive in root.findall("kinerr/drive"):
            ia[int(drive.get("joint").removeprefix("joint")) - 1] = float(drive.get("rotor_inertia"))
        rotors.append(ia)
    if not np.array_equal(rotors[0], rotors[1]):
        raise RuntimeError("the nominal and the real URDF disagree on the rotor inertias")
    files["Ia"] = rotors[0]
    return files


def random_rows(robot, rows: int, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q`` within the joint limits, ``qd``, ``qdd`` (interface units: deg, deg/s, deg/s^2)."""
    n = robot.n
    low = np.array([j.limits[0] if j.limits else -180.0 for j in robot.joints])
    high = np.array([j.limits[1] if j.limits else 180.0 for j in robot.joints])
    q = rng.uniform(low, high, (rows, n))
    qd = rng.uniform(-QD_MAX_DEG, QD_MAX_DEG, (rows, n))
    qdd = rng.uniform(-QDD_MAX_DEG, QDD_MAX_DEG, (rows, n))
    return q, qd, qdd


def load_text() -> dict:
    one, five, fifteen = os.getloadavg()
    return {"1min": one, "5min": five, "15min": fifteen}


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The largest ``|a - b|`` of a row against that row's largest ``|b|`` (at least 1e-12)."""
    scale = np.maximum(np.abs(b).max(axis=-1), 1e-12)
    return float((np.abs(a - b).max(axis=-1) / scale).max())


# ---------------------------------------------------------------- one robot


def bench_robot(name: str, args, tools: dict, programs: dict, work: Path) -> dict:
    from kinerr.numeric import example_inputs, with_overrides
    from kinerr.numeric.dynamics import batch_torques, dynamics_evaluator_of
    from kinerr.robot import load_robot
    from kinerr.symbolic import derive_dynamics
    from kinerr.units import STANDARD_GRAVITY

    robot = load_robot(name)
    n = robot.n
    rng = np.random.default_rng(args.seed)
    example = example_inputs(robot)
    error_names = [e for e, _ in example.errors]
    dq = rng.uniform(-ERROR_MAX, ERROR_MAX, n)
    geometric = dict(zip(error_names, rng.uniform(-ERROR_MAX, ERROR_MAX, len(error_names))))
    inputs = with_overrides(robot, example, dq=tuple(dq), values=geometric)
    folder = work / name
    folder.mkdir(parents=True, exist_ok=True)
    files = export(name, dq, geometric, folder)
    ia_kinerr = np.array([float(j.drive.Ia) for j in robot.joints])
    if not np.allclose(files["Ia"], ia_kinerr, rtol=1e-12, atol=0.0):
        raise RuntimeError(f"{name}: the URDF's rotor inertias {files['Ia']} are not kinerr's {ia_kinerr}")

    q, qd, qdd = random_rows(robot, args.rows, rng)
    model = derive_dynamics(robot)
    evaluator = dynamics_evaluator_of(model)
    scale = evaluator.si_scale
    rows_si = np.ascontiguousarray(np.hstack([q * scale, qd * scale, qdd * scale]))
    files.update(rows=folder / "rows.bin", armature=folder / "armature.bin", out=folder / "out.bin", n=n)
    rows_si.tofile(files["rows"])
    del rows_si
    files["Ia"].astype(np.float64).tofile(files["armature"])
    errors = evaluator.error_values(inputs)

    # kinerr warm: the kernel announced (compiled now, or found in the disk cache), one full call
    kernel_note = "kernel route not inspected"
    try:
        from kinerr.numeric.compiled import KERNEL_COMPILE_ROWS, expect_rows, lazy_kernels_of

        expect_rows(evaluator, max(args.rows, KERNEL_COMPILE_ROWS))
        lazies = lazy_kernels_of(evaluator)
    except ImportError:
        lazies = []
    start = time.perf_counter()
    result = batch_torques(evaluator, q, qd, qdd, errors=errors, g=STANDARD_GRAVITY)
    warm_s = time.perf_counter() - start
    calls_before = sum(lazy.kernel_calls for lazy in lazies)

    # -- the same numbers
    check = min(args.check, args.rows)
    agreement = {}
    for variant, program in programs.items():
        _, torques = run_program(program, files, check, 1, check)
        agreement[variant] = {
            "nominal": relative_difference(torques[:, 0], result.nominal[:check]),
            "real": relative_difference(torques[:, 1], result.real[:check]),
        }
        worst = max(agreement[variant].values())
        if not worst <= args.tolerance:
            raise RuntimeError(
                f"{name}: Pinocchio ({variant}) and kinerr disagree: {worst:.3e} relative > {args.tolerance:g}"
            )
    real_vs_nominal = relative_difference(result.real[:check], result.nominal[:check])
    del result

    # batch_torques into the arrays of an earlier call (out=), as the C++ program writes into its output
    # vector, zeroed before its timed pass: the same work without fresh memory for the result
    out = batch_torques(evaluator, q, qd, qdd, errors=errors, g=STANDARD_GRAVITY)

    def into_out() -> float:
        start = time.perf_counter()
        batch_torques(evaluator, q, qd, qdd, errors=errors, g=STANDARD_GRAVITY, out=out)
        return time.perf_counter() - start

    # -- timing, round after round
    times = {variant: [] for variant in programs} | {"kinerr": [], "kinerr_out": []}
    loads = [load_text()]
    for _ in range(args.repeats):
        for variant, program in programs.items():
            seconds, _ = run_program(program, files, args.rows, 1, 0)
            times[variant] += seconds
        start = time.perf_counter()
        batch_torques(evaluator, q, qd, qdd, errors=errors, g=STANDARD_GRAVITY)
        times["kinerr"].append(time.perf_counter() - start)
        times["kinerr_out"].append(into_out())
        loads.append(load_text())
    kernel_calls = sum(lazy.kernel_calls for lazy in lazies) - calls_before
    if lazies:
        kernel_note = f"{kernel_calls} calls took the column kernel during timing"

    per_row = {key: statistics.median(value) * 1e9 / args.rows for key, value in times.items()}
    spread = {key: [min(value) * 1e9 / args.rows, max(value) * 1e9 / args.rows] for key, value in times.items()}
    best = min(programs, key=lambda v: per_row[v])
    return {
        "robot": name,
        "title": robot.title,
        "joints": n,
        "error_model": robot.error_model,
        "errors": len(errors),
        "rows": args.rows,
        "repeats": args.repeats,
        "backend": evaluator.evaluator.backend,
        "kernel": kernel_note,
        "kinerr_warm_call_s": warm_s,
        "check_rows": check,
        "relative_difference_pinocchio_vs_kinerr": agreement,
        "relative_real_minus_nominal": real_vs_nominal,
        "ns_per_row": per_row,
        "ns_per_row_min_max": spread,
        "pinocchio_reference": best,
        "ratio_pinocchio_over_kinerr": per_row[best] / per_row["kinerr"],
        "ratio_pinocchio_over_kinerr_out": per_row[best] / per_row["kinerr_out"],
        # the fastest round of each (less sensitive to the other work of a shared machine)
        "ratio_of_minima": min(spread[v][0] for v in programs) / spread["kinerr"][0],
        "load": loads,
    }


# ---------------------------------------------------------------- report


def machine(tools: dict) -> dict:
    import speed

    cpu = speed.cpu_model()
    import kinerr

    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "kinerr": getattr(kinerr, "__version__", None),
        "pinocchio": tools["pinocchio"],
        "compiler": tools["version"],
        "flags": {variant: " ".join(FLAGS + extra) for variant, extra in VARIANTS.items()},
        "KINERR_THREADS": os.environ["KINERR_THREADS"],
        # glibc's malloc tunables, when set: they decide whether NumPy's temporaries are fresh
        # pages (first-touch faults) or reused memory
        "malloc_env": {k: v for k, v in os.environ.items() if k.startswith(("MALLOC_", "GLIBC_TUNABLES"))},
    }


def print_report(report: dict) -> None:
    m = report["machine"]
    print(f"kinerr vs Pinocchio C++ rnea: {m['cpu']}, {m['cores']} cores, {m['date_utc']} UTC")
    print(f"Pinocchio {m['pinocchio']} ({m['compiler']}), kinerr on one core (KINERR_THREADS=1); builds:")
    for variant, flags in m["flags"].items():
        print(f"  {variant}: {flags}{' + rnea from libpinocchio_default.so' if variant == 'library' else ''}")
    if m["malloc_env"]:
        print("malloc tunables set: " + ", ".join(f"{k}={v}" for k, v in m["malloc_env"].items()))
    print("ns per row = one configuration's nominal + real torques; medians of the rounds")
    print()
    variants = list(m["flags"])
    columns = [f"pin {v}" for v in variants] + ["kinerr", "ratio", "kinerr out=", "ratio"]
    print(f"{'robot':13s} {'rows':>9s} " + " ".join(f"{c:>15s}" for c in columns) + "  load 1min before/after")
    for row in report["robots"]:
        ns = row["ns_per_row"]
        cells = [f"{ns[v]:15.1f}" for v in variants] + [
            f"{ns['kinerr']:15.1f}",
            f"{row['ratio_pinocchio_over_kinerr']:14.2f}x",
            f"{ns['kinerr_out']:15.1f}",
            f"{row['ratio_pinocchio_over_kinerr_out']:14.2f}x",
        ]
        loads = row["load"]
        print(
            f"{row['robot']:13s} {row['rows']:9,d} "
            + " ".join(cells)
            + f"  {loads[0]['1min']:.2f}/{loads[-1]['1min']:.2f}"
        )
    print("min..max of the rounds, ns per row:")
    for row in report["robots"]:
        spread = row["ns_per_row_min_max"]
        print(f"  {row['robot']:13s} " + ", ".join(f"{k} {lo:.0f}..{hi:.0f}" for k, (lo, hi) in spread.items()))
    print(
        "ratio: the fastest Pinocchio build's ns per row / kinerr's (batch_torques, new result arrays;"
        " batch_torques(out=) into those of an earlier call)"
    )
    print(
        "ratio of the fastest rounds (Pinocchio's best build / batch_torques): "
        + ", ".join(f"{row['robot']} {row['ratio_of_minima']:.2f}x" for row in report["robots"])
    )
    print()
    for row in report["robots"]:
        agree = row["relative_difference_pinocchio_vs_kinerr"]
        text = ", ".join(f"{v}: nominal {a['nominal']:.1e}, real {a['real']:.1e}" for v, a in agree.items())
        print(
            f"{row['robot']}: {row['error_model']} errors ({row['errors']}), backend {row['backend']}, {row['kernel']};"
            f" first {row['check_rows']} rows agree to (relative) {text};"
            f" real differs from nominal by {row['relative_real_minus_nominal']:.1e}"
        )
    print()
    for row in report["robots"]:
        ratio = row["ratio_pinocchio_over_kinerr"]
        verdict = "met" if ratio >= TARGET_RATIO else f"MISSED by {TARGET_RATIO / ratio:.2f}x"
        print(
            f"target {row['robot']}: kinerr >= {TARGET_RATIO:g}x Pinocchio's C++ rnea "
            f"({row['pinocchio_reference']} build): {ratio:.2f}x, {verdict}"
        )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=1_000_000, help="configurations per pass (default 1e6)")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds (default 3)")
    parser.add_argument("--robots", default=",".join(DEFAULT_ROBOTS), help="comma-separated built-in robots")
    parser.add_argument("--check", type=int, default=1000, help="rows compared before timing (default 1000)")
    parser.add_argument("--tolerance", type=float, default=1e-8, help="largest relative difference allowed")
    parser.add_argument("--seed", type=int, default=23)
    parser.add_argument("--headers", metavar="DIR", help="where cmeel-eigen and cmeel-urdfdom-headers are installed")
    parser.add_argument(
        "--build-dir",
        metavar="DIR",
        default=str(Path(tempfile.gettempdir()) / "kinerr-pinocchio-cpp"),
        help="where the compiled C++ programs are kept (default: the temp folder)",
    )
    parser.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    args = parser.parse_args(argv)
    if args.rows < 1 or args.repeats < 1 or args.check < 1:
        parser.error("--rows, --repeats and --check must be at least 1")
    try:
        tools = toolchain(args.headers)
    except Skip as why:
        print(f"pinocchio_cpp: skipped: {why}", file=sys.stderr)
        return 2
    programs = {variant: build(tools, variant, Path(args.build_dir)) for variant in VARIANTS}
    report = {"machine": machine(tools), "robots": []}
    with tempfile.TemporaryDirectory(prefix="kinerr-pincpp-") as work:
        for name in args.robots.split(","):
            print(f"  {name} ...", file=sys.stderr)
            report["robots"].append(bench_robot(name, args, tools, programs, Path(work)))
    report["uptime"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print_report(report)
    print(f"\n{report['uptime']}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
