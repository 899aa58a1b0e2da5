"""Simulated position measurements of a robot with errors, and random poses within joint limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinerr.errors import KinerrError

from .model import MeasurementModel, _frame, measurement_model, predict


def random_poses(model, count: int, limits=None, seed=None) -> np.ndarray:
    """``count`` joint configurations drawn uniformly within joint limits, shape (count, n).

    Parameters
    ----------
    model : KinematicModel or MeasurementModel
    limits : array (n, 2), optional
        Lower and upper limit of each joint, deg (revolute) or mm (prismatic);
        default +-180 deg for revolute joints, +-500 mm for prismatic ones.
    seed : int or numpy Generator, optional
    """
    kin = model.model if isinstance(model, MeasurementModel) else model
    revolute = np.array(kin.robot.joint_is_revolute(), dtype=bool)
    if limits is None:
        half = np.where(revolute, 180.0, 500.0)
        limits = np.stack([-half, half], axis=1)
    limits = np.asarray(limits, dtype=float)
    if limits.shape != (revolute.size, 2) or np.any(limits[:, 1] < limits[:, 0]):
        raise KinerrError(f"limits: expected an ({revolute.size}, 2) array of (lower, upper)")
    rng = np.random.default_rng(seed)
    return rng.uniform(limits[:, 0], limits[:, 1], size=(int(count), revolute.size))


@dataclass(frozen=True)
class SimulatedData:
    """Simulated measurements of a "real" robot and the truth behind them.

    Attributes
    ----------
    q : array (N, n)
        Joint coordinates, deg or mm.
    measured : array (N, 3)
        ``exact`` plus Gaussian noise, mm, instrument frame.
    exact : array (N, 3)
        ``B · T(0,n+1)(q + dq, l + dl) · t`` with the true errors, mm.
    errors : array (m,)
        The true errors, deg and mm, model order.
    base_frame : array (4, 4)
        The true ``B``.
    target : array (3,)
        The true ``t``, mm, in ``{n+1}``.
    noise_mm : float
        Standard deviation of the noise on each coordinate, mm.
    """

    q: np.ndarray
    measured: np.ndarray
    exact: np.ndarray
    errors: np.ndarray
    base_frame: np.ndarray
    target: np.ndarray
    noise_mm: float


def simulate(model, q_poses, errors, base_frame=None, target=None, noise_mm=0.0, seed=None) -> SimulatedData:
    """Measured positions of the real robot (``errors`` given) at ``q_poses``.

    ``p_meas = B · T(0,n+1)(q + dq, l + dl) · t + noise``, the noise independent
    Gaussian, standard deviation ``noise_mm`` on each coordinate (mm).
    ``errors`` is an array (m,) or a mapping of error names (deg, mm).
    """
    mm = measurement_model(model)
    B, t = _frame(base_frame, target)
    e = mm.error_vector(errors)
    q = np.atleast_2d(np.asarray(q_poses, dtype=float))
    exact = predict(mm, q, e, B, t)
    measured = exact
    if noise_mm:
        measured = exact + np.random.default_rng(seed).normal(0.0, float(noise_mm), size=exact.shape)
    return SimulatedData(q, measured, exact, e, B, t, float(noise_mm))


__all__ = ["SimulatedData", "random_poses", "simulate"]
