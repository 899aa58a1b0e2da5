"""Random error vectors drawn within their tolerances, for the Monte Carlo analyses.

Every batch of samples has its own seeded NumPy generator
(:func:`chunk_generator`), so the numbers depend on the seed only, not on the
order or the thread the batches are drawn on. :func:`draw_raw` draws the raw
numbers (uniform in [0, 1) or standard normal) and :func:`raw_to_sample` gives
the affine map to the samples; :func:`sample_columns` applies it.
"""

from __future__ import annotations

import numpy as np

from .tolerances import Distribution, Tolerances


def sample_errors(tolerances: Tolerances, size: int, rng: np.random.Generator) -> np.ndarray:
    """``size`` error vectors, shape (size, m), interface units: ``t (2u - 1)``
    with ``u`` uniform in [0, 1) for a bound, ``sigma z`` with ``z`` standard normal."""
    entries = tolerances.entries
    uniform = np.array([t.distribution is Distribution.UNIFORM for t in entries])
    values = np.array([t.value for t in entries])
    out = np.zeros((size, len(entries)))
    if uniform.any():
        out[:, uniform] = rng.uniform(-1.0, 1.0, (size, int(uniform.sum()))) * values[uniform]
    if (~uniform).any():
        out[:, ~uniform] = rng.standard_normal((size, int((~uniform).sum()))) * values[~uniform]
    return out


def chunk_generator(seed: int, chunk: int) -> np.random.Generator:
    """The generator of the Monte Carlo's batch number ``chunk`` (samples
    ``chunk * CHUNK`` onwards): its own stream of ``SeedSequence(seed)``, so
    that batches can be drawn in any order, on any thread. The bit generator is
    NumPy's SFC64 (measured here 1.7 ns a uniform number against 2.2 for the
    default PCG64, and 7.6 against 9.6 ns a normal one)."""
    return np.random.Generator(np.random.SFC64(np.random.SeedSequence(seed, spawn_key=(chunk,))))


def sample_columns(tolerances: Tolerances, size: int, rng: np.random.Generator) -> list:
    """The Monte Carlo's errors as columns (interface units): for each error a
    float64 array of ``size`` samples, uniform in ``[-t, t]`` for a bound (as
    ``rng.uniform(-t, t)``) or normal ``sigma z`` (as ``rng.normal(0, sigma)``),
    drawn column after column in the order of the errors; ``0.0`` for an
    error without a tolerance (not drawn). The raw numbers of :func:`draw_raw`
    made samples as the Monte Carlo kernel makes them (:func:`raw_to_sample`)."""
    raw = draw_raw(tolerances, size, rng, [np.empty(size) for _ in tolerances.entries])
    A, B = raw_to_sample(tolerances)
    return [u if np.ndim(u) == 0 else u * a + b for u, a, b in zip(raw, A, B)]


def draw_raw(tolerances: Tolerances, size: int, rng: np.random.Generator, buffers: list) -> list:
    """The random numbers of :func:`sample_columns`, not yet scaled: for each
    error with a tolerance, ``size`` numbers ``u`` uniform in [0, 1)
    (``rng.random``) or ``z`` standard normal (``rng.standard_normal``), drawn
    in the same order from the same stream (NumPy's ``uniform(-t, t)`` is
    ``-t + 2t u`` and ``normal(0, sigma)`` is ``0 + sigma z`` of these very
    numbers), into ``buffers`` (reused, one per error); ``0.0`` for an error
    without a tolerance."""
    out = []
    for t, buffer in zip(tolerances.entries, buffers):
        if t.value == 0:
            out.append(0.0)
            continue
        column = buffer[:size]
        if t.distribution is Distribution.UNIFORM:
            rng.random(out=column)
        else:
            rng.standard_normal(out=column)
        out.append(column)
    return out


def raw_to_sample(tolerances: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` per error: the sample is ``u A + B`` of :func:`draw_raw`'s ``u``
    (``A = 2t, B = -t`` for a bound, ``A = sigma, B = 0`` for a normal tolerance)."""
    A = np.array([2.0 * t.value if t.distribution is Distribution.UNIFORM else t.value for t in tolerances.entries])
    B = np.array([-t.value if t.distribution is Distribution.UNIFORM else 0.0 for t in tolerances.entries])
    return A, B
