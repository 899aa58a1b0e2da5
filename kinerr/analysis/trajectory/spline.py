"""The derivatives of sampled joint coordinates: the not-a-knot cubic spline.

Derivatives not given in a trajectory CSV file come from the interpolating
cubic spline of each joint's ``q(t)`` with not-a-knot ends (the same spline as
SciPy's ``CubicSpline`` default): ``qd = s'(t_k)``, ``qdd = s''(t_k)``. It is
exact for motions that are polynomials of degree 3 or less in ``t``; it needs
at least :data:`SPLINE_MIN_SAMPLES` samples.
"""

from __future__ import annotations

import numpy as np

from kinerr.errors import KinerrError

#: Fewest samples for the spline derivatives.
SPLINE_MIN_SAMPLES = 4


def _thomas(sub: np.ndarray, diag: np.ndarray, sup: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a diagonally dominant tridiagonal system for every column of ``rhs`` (K, k).

    ``sub[i]``, ``diag[i]``, ``sup[i]``: the coefficients of unknowns ``i-1``, ``i``,
    ``i+1`` in row ``i``. The Thomas algorithm on Python floats (one list per column):
    the same operations in the same order as on NumPy rows, so the same numbers, without
    NumPy's cost per scalar operation (a million rows: about 3 s instead of 10 s).
    """
    size = len(diag)
    sub_, diag_, sup_ = sub.tolist(), diag.tolist(), sup.tolist()
    c = [0.0] * size
    denominators = [0.0] * size
    c[0] = sup_[0] / diag_[0]
    denominators[0] = diag_[0]
    for i in range(1, size):
        denominator = diag_[i] - sub_[i] * c[i - 1]
        denominators[i] = denominator
        c[i] = sup_[i] / denominator if i < size - 1 else 0.0
    x = np.empty_like(rhs)
    for j in range(rhs.shape[1]):
        r = rhs[:, j].tolist()
        d = [0.0] * size
        d[0] = r[0] / denominators[0]
        for i in range(1, size):
            d[i] = (r[i] - sub_[i] * d[i - 1]) / denominators[i]
        for i in range(size - 2, -1, -1):
            d[i] = d[i] - c[i] * d[i + 1]
        x[:, j] = d
    return x


def spline_derivatives(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives at the knots of the not-a-knot cubic spline.

    With ``h_i = t_{i+1} - t_i`` and secant slopes ``m_i``, the knot slopes
    ``s_i`` solve ``h_i s_{i-1} + 2 (h_{i-1} + h_i) s_i + h_{i-1} s_{i+1} =
    3 (h_i m_{i-1} + h_{i-1} m_i)`` inside, with the not-a-knot conditions at
    both ends (third derivative continuous at the second and last-but-one
    knots). The end rows are combined with their neighbours so that the
    remaining system is diagonally dominant, then solved by the Thomas
    algorithm.

    Parameters
    ----------
    t : array, shape (N,), strictly increasing, N >= 4
    y : array, shape (N, k)
        One column per interpolated function.

    Examples
    --------
    >>> t = np.array([0.0, 0.5, 1.5, 2.0, 3.0])
    >>> qd, qdd = spline_derivatives(t, (t**3 - 2 * t)[:, None])
    >>> bool(np.allclose(qd[:, 0], 3 * t**2 - 2)), bool(np.allclose(qdd[:, 0], 6 * t))
    (True, True)
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    N = len(t)
    if N < SPLINE_MIN_SAMPLES:
        raise KinerrError(
            f"need at least {SPLINE_MIN_SAMPLES} samples to compute qd and qdd from a spline, "
            f"got {N} (give qd and qdd columns)"
        )
    h = np.diff(t)
    m = np.diff(y, axis=0) / h[:, None]
    # the not-a-knot end rows: a0 s0 + b0 s1 = r0, and a_end s_{N-1} + b_end s_{N-2} = r_end
    d0, d1 = h[0] + h[1], h[-1] + h[-2]
    r0 = ((h[0] + 2 * d0) * h[1] * m[0] + h[0] ** 2 * m[1]) / d0
    r_end = (h[-1] ** 2 * m[-2] + (2 * d1 + h[-1]) * h[-2] * m[-1]) / d1
    # interior rows i = 1..N-2 for the unknowns s_1..s_{N-2}
    sub = h[1:].copy()  # coefficient of s_{i-1}
    diag = 2 * (h[:-1] + h[1:])  # coefficient of s_i
    sup = h[:-1].copy()  # coefficient of s_{i+1}
    rhs = 3 * (h[1:, None] * m[:-1] + h[:-1, None] * m[1:])
    # row 1 minus row 0 removes s_0 (both have the coefficient h_1 for it)
    diag[0] -= d0
    rhs[0] -= r0
    # row N-2 minus row N-1 removes s_{N-1} (coefficient h_{N-3} in both)
    diag[-1] -= d1
    rhs[-1] -= r_end
    sub[0] = 0.0
    sup[-1] = 0.0
    inner = _thomas(sub, diag, sup, rhs)
    s = np.empty_like(y)
    s[1:-1] = inner
    s[0] = (r0 - d0 * s[1]) / h[1]
    s[-1] = (r_end - d1 * s[-2]) / h[-2]
    second = np.empty_like(y)
    second[:-1] = (6 * m - 4 * s[:-1] - 2 * s[1:]) / h[:, None]
    second[-1] = (-6 * m[-1] + 2 * s[-2] + 4 * s[-1]) / h[-1]
    return s, second
