"""Random revolute DH chains (the chains of ``benchmarks/growth.py``), for the tests of large models."""

from __future__ import annotations

import random


def chain_toml(n: int, inertial: bool = False, seed: int = 0) -> str:
    """A random revolute DH chain of ``n`` joints (as ``benchmarks/growth.py``), optionally with masses."""
    r = random.Random(seed)
    lines = [f'name = "rand-{n}"', 'errors = "dh"', ""]
    for _ in range(n):
        lines += [
            "[[dh]]",
            f"theta = {r.choice([0, 90, -90])}",
            f"d = {r.randint(0, 200)}",
            f"a = {r.randint(50, 300)}",
            f"alpha = {r.choice([0, 90, -90])}",
            "limits = [-170, 170]",
            "",
        ]
        if inertial:
            lines += ["[dh.inertial]", "mass = 2.5", "com = [-20, 5, 30]", "inertia = [0.02, 0.03, 0.01, 0, 0, 0]", ""]
    return "\n".join(lines)
