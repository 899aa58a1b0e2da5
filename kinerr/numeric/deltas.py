"""Nominal, real and delta for many evaluations at once (arrays of N rows).

:class:`kinerr.numeric.evaluate.Evaluator` returns one flat row per evaluation,
``position (3), rotation (9, row by row), v, omega, v_dot, omega_dot (3
each)``; this module splits a block of such rows into named arrays and forms
the deltas, all vectorized over the rows.

Units: position mm, v mm/s, v_dot mm/s^2, omega deg/s, omega_dot deg/s^2,
orientation deg; every vector is expressed in frame ``{0}``. As everywhere in
kinerr, ``delta = nominal - real``.

The orientation delta is a vector too: the rotation vector ``theta`` (axis
times angle, deg, in ``{0}``) of the small rotation that takes the real tool
orientation to the nominal one,

.. math::

    R_{nominal} = \\exp([\\theta]_\\times)\\, R_{real}, \\qquad
    [\\theta]_\\times = \\log(R_{nominal} R_{real}^T),

so that ``|theta|`` is the angle of ``R_nominal^T R_real`` that
``kinerr analyze`` reports, and for small errors ``theta`` is linear in them.
"""

from __future__ import annotations

import numpy as np

from kinerr.symbolic import QUANTITIES

#: The quantities that have a delta vector, in display order.
DELTA_QUANTITIES = ("position", "orientation", "v", "omega", "v_dot", "omega_dot")

#: Interface unit of each delta quantity.
DELTA_UNITS = {
    "position": "mm",
    "orientation": "deg",
    "v": "mm/s",
    "omega": "deg/s",
    "v_dot": "mm/s^2",
    "omega_dot": "deg/s^2",
}

#: Short labels for tables and plots.
LABELS = {
    "position": "position",
    "orientation": "orientation",
    "v": "linear velocity v",
    "omega": "angular velocity w",
    "v_dot": "linear acceleration vd",
    "omega_dot": "angular acceleration wd",
}

_SIZES = {name: (9 if name == "rotation" else 3) for name in QUANTITIES}
_ANGULAR = ("omega", "omega_dot")


def outputs_from_rows(raw: np.ndarray) -> dict:
    """Split evaluator rows, shape (N, 24), into named arrays in interface units.

    Returns ``position, v, omega, v_dot, omega_dot`` of shape (N, 3) and
    ``rotation`` of shape (N, 3, 3); angular quantities converted to degrees.
    """
    raw = np.atleast_2d(raw)
    out, k = {}, 0
    for name in QUANTITIES:
        block = raw[:, k : k + _SIZES[name]]
        if name == "rotation":
            block = block.reshape(-1, 3, 3)
        out[name] = np.degrees(block) if name in _ANGULAR else np.array(block)
        k += _SIZES[name]
    return out


def vee(A: np.ndarray) -> np.ndarray:
    """The vector of the antisymmetric part of 3x3 matrices, shape (..., 3).

    ``vee(A) = (A32 - A23, A13 - A31, A21 - A12) / 2``, so that
    ``vee(skew(w)) = w``.

    >>> vee(np.array([[0., -3, 2], [3, 0, -1], [-2, 1, 0]]))
    array([1., 2., 3.])
    """
    return 0.5 * np.stack(
        [A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0], A[..., 1, 0] - A[..., 0, 1]], axis=-1
    )


def rotation_vector(A: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle, deg) of rotation matrices, shape (..., 3).

    The angle is ``atan2(|vee(A)|, (trace A - 1) / 2)``, accurate at every
    angle; the axis is ``vee(A) / |vee(A)|``, accurate away from 180 degrees
    (deltas of real robots are far from it).

    >>> c, s = np.cos(0.1), np.sin(0.1)
    >>> np.round(rotation_vector(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])), 12)
    array([0.        , 0.        , 5.72957795])
    """
    s = vee(A)
    sin_angle = np.linalg.norm(s, axis=-1)
    cos_angle = 0.5 * (np.trace(A, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(sin_angle, cos_angle)
    # angle / sin(angle) -> 1 as the angle -> 0
    scale = np.where(sin_angle > 1e-300, angle / np.where(sin_angle > 1e-300, sin_angle, 1.0), 1.0)
    return np.degrees(s * scale[..., None])


def orientation_delta(R_nominal: np.ndarray, R_real: np.ndarray) -> np.ndarray:
    """``theta`` with ``[theta]x = log(R_nominal R_real^T)``, deg, in ``{0}``; shape (N, 3)."""
    R_nominal, R_real = np.asarray(R_nominal), np.asarray(R_real)
    if R_nominal.shape[0] == 1 and R_real.shape[0] > 1:
        # one nominal for many real rows (Monte Carlo): a plain loop over rows, no batched matmul
        return rotation_vector(np.einsum("ik,njk->nij", R_nominal[0], R_real))
    return rotation_vector(R_nominal @ np.swapaxes(R_real, -1, -2))


def deltas(nominal: dict, real: dict) -> dict:
    """``nominal - real`` for every quantity of :data:`DELTA_QUANTITIES`, shape (N, 3).

    ``nominal`` may hold a single evaluation (N = 1), broadcast against ``real``.
    """
    out = {}
    for name in DELTA_QUANTITIES:
        if name == "orientation":
            out[name] = orientation_delta(nominal["rotation"], real["rotation"])
        else:
            out[name] = nominal[name] - real[name]
    return out


def norms(vectors: dict) -> dict:
    """The Euclidean norm of each (N, 3) array: ``|delta|``, shape (N,)."""
    return {name: np.sqrt(np.einsum("...i,...i->...", value, value)) for name, value in vectors.items()}
