"""Per built-in robot and error model: the number of error symbols and the
time to derive the full model (first derivation in a fresh process, and the
median of repeated derivations in one process).

    python benchmarks/error_models.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from kinerr.errors import KinerrError
from kinerr.robot import builtin_robot_names, load_robot
from kinerr.symbolic import derive_model

MODELS = ("parameters", "dh", "full")


def first_derivation(name: str, model: str) -> float:
    code = (
        "import time; from kinerr.robot import load_robot; from kinerr.symbolic.model import derive_model; "
        f"r = load_robot({name!r}, error_model={model!r}); t = time.perf_counter(); derive_model(r); "
        "print(time.perf_counter() - t)"
    )
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args(argv)
    print(f"{'robot':<22}{'model':<12}{'errors (dq + geometric)':>26}{'first ms':>11}{'median ms':>11}")
    for name in builtin_robot_names():
        for model in MODELS:
            try:
                robot = load_robot(name, error_model=model)
            except KinerrError:
                print(f"{name:<22}{model:<12}{'n/a (no DH table)':>26}")
                continue
            derived = derive_model(robot)
            n_errors = len(derived.symbols.errors)
            first = first_derivation(name, model)
            times = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                derive_model(robot)
                times.append(time.perf_counter() - start)
            counts = f"{n_errors} ({robot.n} + {n_errors - robot.n})"
            print(f"{name:<22}{model:<12}{counts:>26}{first * 1e3:>11.1f}{statistics.median(times) * 1e3:>11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
