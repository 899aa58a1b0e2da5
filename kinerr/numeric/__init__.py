"""Layer 3, numbers: the model evaluated for the nominal and the real geometry.

The inputs (a configuration with its errors, in interface units), the
compiled single-configuration evaluator and :func:`analyze` (nominal, real
and delta = nominal - real), the batched evaluator over arrays of
configurations, and the deltas and norms of whole batches.

Imports: :mod:`kinerr.errors`, :mod:`kinerr.robot`, :mod:`kinerr.symbolic`.
"""

from .batch import BatchEvaluator, BatchResult, evaluate_batch, iter_batches
from .deltas import (
    DELTA_QUANTITIES,
    DELTA_UNITS,
    LABELS,
    deltas,
    norms,
    orientation_delta,
    outputs_from_rows,
    rotation_vector,
    vee,
)
from .evaluate import UNITS, Analysis, ErrorSymbol, Evaluator, analyze, error_symbols, outputs_from_raw, rotation_angle
from .inputs import STANDARD_GRAVITY, Inputs, example_inputs, with_overrides

__all__ = [
    "DELTA_QUANTITIES",
    "DELTA_UNITS",
    "LABELS",
    "STANDARD_GRAVITY",
    "UNITS",
    "Analysis",
    "BatchEvaluator",
    "BatchResult",
    "ErrorSymbol",
    "Evaluator",
    "Inputs",
    "analyze",
    "deltas",
    "error_symbols",
    "evaluate_batch",
    "example_inputs",
    "iter_batches",
    "norms",
    "orientation_delta",
    "outputs_from_raw",
    "outputs_from_rows",
    "rotation_angle",
    "rotation_vector",
    "vee",
    "with_overrides",
]
