"""Random revolute DH chains for the tests of large models: the generator of ``benchmarks/growth.py``
(loaded from its file, as ``tests/symbolic/test_long_chains.py`` loads its benchmark), so that the
tests and the growth table use the same chains."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_GROWTH = Path(__file__).resolve().parents[2] / "benchmarks" / "growth.py"


def _growth_module():
    spec = importlib.util.spec_from_file_location("kinerr_benchmark_growth", _GROWTH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dh_toml = _growth_module().dh_toml


def chain_toml(n: int, inertial: bool = False, seed: int = 0) -> str:
    """A random revolute DH chain of ``n`` joints, dh error model, optionally with masses."""
    return _dh_toml(n, seed=seed, inertial=inertial)
