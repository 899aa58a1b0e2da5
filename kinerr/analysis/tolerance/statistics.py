"""Statistics of ``|delta|`` over many samples: mean, spread and high percentiles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Below this many values :func:`upper_percentiles` is ``np.percentile`` itself.
_PREFILTER_MIN = 1 << 15


def upper_percentiles(values: np.ndarray, percentiles, overwrite: bool = False) -> list[float]:
    """``np.percentile(values, percentiles)`` (method "linear"), the same
    numbers, for high percentiles of a large array: the order statistics are
    selected among the values above a threshold taken from a sample of every
    64th value (the 90th percentile of the sample), a tenth of the array, not
    among all of them; the interpolation is NumPy's, operation for operation.
    Falls back to ``np.percentile`` for small arrays, NaN, or a threshold that
    leaves too few values."""
    values = np.asarray(values, dtype=float).reshape(-1)
    n = values.size
    q = np.true_divide(np.asarray(percentiles, dtype=float), 100)
    if n < _PREFILTER_MIN or q.min() < 0.9 or np.isnan(values.max()):  # a NaN is NaN's percentile
        return list(np.percentile(values, percentiles, overwrite_input=overwrite))
    virtual = (n - 1) * q  # numpy's virtual index of the linear method
    previous = np.floor(virtual).astype(np.intp)
    following = np.minimum(previous + 1, n - 1)
    sample = values[::64].copy()
    threshold = np.partition(sample, int(0.9 * (sample.size - 1)))[int(0.9 * (sample.size - 1))]
    upper = values[values > threshold]
    below = n - upper.size
    if below > int(previous.min()):
        return list(np.percentile(values, percentiles, overwrite_input=overwrite))
    ranks = np.unique(np.concatenate([previous, following])) - below
    upper.partition(ranks)
    a, b = upper[previous - below], upper[following - below]
    gamma = virtual - previous
    out = []
    for x, y, g in zip(a, b, gamma):  # numpy's _lerp
        diff = y - x
        out.append(float(y - diff * (1 - g)) if g >= 0.5 else float(x + diff * g))
    return out


@dataclass(frozen=True)
class Statistics:
    """Statistics of ``|delta|`` over the samples, in the quantity's unit."""

    mean: float
    std: float
    p95: float
    p99: float
    max: float

    @classmethod
    def of(cls, values: np.ndarray, overwrite: bool = False) -> Statistics:
        """The statistics of ``values``; with ``overwrite`` the percentiles
        reorder ``values`` in place (no copy of a large array)."""
        mean, std, largest = float(values.mean()), float(values.std()), float(values.max())
        p95, p99 = upper_percentiles(values, (95.0, 99.0), overwrite)
        return cls(mean=mean, std=std, p95=float(p95), p99=float(p99), max=largest)

    def to_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std, "p95": self.p95, "p99": self.p99, "max": self.max}
