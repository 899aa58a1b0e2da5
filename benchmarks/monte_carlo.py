"""Time of the Monte Carlo tolerance analysis at one configuration.

    .venv/bin/python benchmarks/monte_carlo.py [--samples 1000000] [--robot fanuc-lr-mate-100ib] [--repeat 3]

Measures :func:`kinerr.analysis.tolerance.monte_carlo` end to end (sampling, argument
rows, the compiled model through ``Evaluator.raw``, deltas, norms,
percentiles, the first-order worst case), after the model is derived and
compiled (those times are printed apart), and a breakdown of one run's
batches. The target of issue 6 is 1e6 samples in <= 2 s on two cores.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from kinerr.analysis import SensitivityEvaluator, first_order_model, model_tolerances, monte_carlo, sample_errors
from kinerr.analysis.tolerance import CHUNK
from kinerr.numeric import Evaluator, deltas, example_inputs, norms, outputs_from_rows
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1_000_000)
    parser.add_argument("--robot", default="fanuc-lr-mate-100ib")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    start = time.perf_counter()
    robot = load_robot(args.robot)
    model = derive_model(robot)
    derived = time.perf_counter()
    evaluator = Evaluator(model)
    sensitivity = SensitivityEvaluator(first_order_model(model), evaluator)
    compiled = time.perf_counter()
    inputs = example_inputs(robot)
    tolerances = model_tolerances(model)
    print(f"robot {robot.name}, {len(evaluator.errors)} errors, backend {evaluator.backend}, {os.cpu_count()} cores")
    print(f"derive {derived - start:.3f} s, compile model + first-order model {compiled - derived:.3f} s")

    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        result = monte_carlo(
            model, inputs, tolerances, args.samples, seed=0, evaluator=evaluator, sensitivity_evaluator=sensitivity
        )
        times.append(time.perf_counter() - t0)
    print(
        f"monte_carlo, {args.samples} samples: min {min(times):.3f} s, median {statistics.median(times):.3f} s "
        f"over {args.repeat} runs"
    )
    print(
        f"  |delta v| mean {result.statistics['v'].mean:.6g} mm/s, max {result.statistics['v'].max:.6g}, "
        f"worst case {result.worst_case['v']:.6g}"
    )

    # where one run's time goes, batch by batch
    parts = dict.fromkeys(("sampling", "argument rows", "Evaluator.raw", "deltas and norms"), 0.0)
    rng = np.random.default_rng(0)
    nominal = outputs_from_rows(evaluator.raw(evaluator.argument_vector(inputs, False)[None, :]))
    params = [v for _, v in inputs.parameters]
    for begin in range(0, args.samples, CHUNK):
        count = min(CHUNK, args.samples - begin)
        t0 = time.perf_counter()
        errors = sample_errors(tolerances, count, rng)
        t1 = time.perf_counter()
        rows = evaluator.arguments(inputs.q, inputs.qd, inputs.qdd, errors, params, inputs.g)
        t2 = time.perf_counter()
        raw = evaluator.raw(rows)
        t3 = time.perf_counter()
        norms(deltas(nominal, outputs_from_rows(raw)))
        t4 = time.perf_counter()
        for key, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            parts[key] += dt
    print("  breakdown: " + ", ".join(f"{k} {v:.3f} s" for k, v in parts.items()))


if __name__ == "__main__":
    main()
