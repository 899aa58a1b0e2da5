"""Built-in robots' models with their batch evaluators, kept for a test session, and seeded
random batches of configurations (interface units), for the tests of the batch kernel."""

from __future__ import annotations

import numpy as np

from kinerr.numeric import BatchEvaluator, Evaluator, error_symbols
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

_MODELS: dict = {}


def model_of(name: str):
    """``(model, BatchEvaluator)`` of the built-in robot ``name``, made once per session."""
    if name not in _MODELS:
        model = derive_model(load_robot(name))
        _MODELS[name] = (model, BatchEvaluator(Evaluator(model)))
    return _MODELS[name]


def random_batch(model, n_rows: int, seed: int, shared_qd: bool = False):
    """``q, qd, qdd, errors``: uniform in +-170 deg, +-200 deg/s, +-500 deg/s^2 and +-0.3 (mm or
    deg), ``n_rows`` rows each (``qd`` one shared row with ``shared_qd``)."""
    rng = np.random.default_rng(seed)
    n, m = model.robot.n, len(error_symbols(model))
    q = rng.uniform(-170, 170, (n_rows, n))
    qd = rng.uniform(-200, 200, n if shared_qd else (n_rows, n))
    qdd = rng.uniform(-500, 500, (n_rows, n))
    errors = rng.uniform(-0.3, 0.3, (n_rows, m))
    return q, qd, qdd, errors
