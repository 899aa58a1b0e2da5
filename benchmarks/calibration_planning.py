"""Time of optimal calibration pose selection (:func:`kinerr.calibration.plan_poses`).

    .venv/bin/python benchmarks/calibration_planning.py [--robot puma-560] [--error-model dh]
        [--count 50] [--candidates 10000] [--repeat 3] [--criterion O1] [--start greedy]

Measures ``plan_poses`` end to end (candidate pool, one batched Jacobian of the
pool, identifiability on the pool, greedy start, Fedorov exchanges), after the
model is derived and compiled (that time is printed apart), and prints the
median over ``--repeat`` runs. The target is 50 poses from 10,000 candidates
for the PUMA 560 dh model in <= 5 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from kinerr.calibration import MeasurementModel, MeasurementSetup, PlanOptions, plan_poses
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

TARGET = (15.0, -25.0, 40.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="puma-560")
    parser.add_argument("--error-model", default="dh")
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--candidates", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--criterion", default="O1")
    parser.add_argument("--start", default="greedy")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()

    t0 = time.perf_counter()
    model = MeasurementModel(derive_model(load_robot(args.robot, error_model=args.error_model)))
    print(
        f"robot {args.robot} ({args.error_model}), {model.n_errors} errors, {os.cpu_count()} cores; "
        f"derive + compile {time.perf_counter() - t0:.3f} s"
    )
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        plan = plan_poses(
            model,
            args.count,
            candidates=args.candidates,
            setup=MeasurementSetup(target=TARGET),
            seed=args.seed,
            options=PlanOptions(criterion=args.criterion, start=args.start),
        )
        times.append(time.perf_counter() - t0)
    print(
        f"plan_poses, {args.count} poses from {args.candidates} candidates ({args.criterion}, start {plan.start}): "
        f"median {statistics.median(times):.3f} s, min {min(times):.3f} s over {args.repeat} runs"
    )
    print(
        f"  {len(plan.identifiable)} identifiable unknowns, {plan.iterations} exchanges, converged {plan.converged}; "
        f"{args.criterion} planned {plan.value:.6g}, random {plan.random_value:.6g}"
    )


if __name__ == "__main__":
    main()
