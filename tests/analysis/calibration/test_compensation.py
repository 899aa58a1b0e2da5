"""Compensation: joint commands q_c with T_real(0,n+1)(q_c) = T_nominal(0,n+1)(q),
checked against the forward model of kinerr.numeric.Evaluator (an independent
compilation of the whole model) at q_c with the errors and at q without."""

import math

import numpy as np
import pytest

from kinerr.analysis.calibration import CompensationModel, compensate, rotation_log
from kinerr.errors import KinerrError
from kinerr.numeric import Evaluator, example_inputs
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

#: Franka Panda joint limits (deg), from its robot file (Franka specifications).
PANDA_LIMITS = np.array([[-166, 166], [-101, 101], [-166, 166], [-176, -4], [-166, 166], [-1, 215], [-166, 166]], float)


def setup(model):
    """(model, its compensation model, its Evaluator)."""
    return model, CompensationModel(model), Evaluator(model)


@pytest.fixture(scope="module")
def fanuc_compensation(fanuc):
    return setup(fanuc)


@pytest.fixture(scope="module")
def fanuc_full_compensation(fanuc_full):
    return setup(fanuc_full)


@pytest.fixture(scope="module")
def puma_compensation(puma):
    return setup(puma)


@pytest.fixture(scope="module")
def panda_compensation():
    return setup(derive_model(load_robot("franka-panda")))


def example_errors(cm):
    ex = example_inputs(cm.model.robot)
    named = dict(ex.errors)
    return np.concatenate([ex.dq, [named.get(e.name, 0.0) for e in cm.errors[cm.n :]]])


def forward(ev, q, errors):
    """Tool position (mm) and rotation of T(0,n+1) by the Evaluator, (N, 3), (N, 3, 3)."""
    q = np.atleast_2d(q)
    zeros = np.zeros_like(q)
    raw = ev.raw(ev.arguments(q, zeros, zeros, errors, [v for _, v in ev.model.robot.parameters]))
    return raw[:, 0:3], raw[:, 3:12].reshape(-1, 3, 3)


def pose_errors(ev, q, q_c, errors):
    """|p_nom(q) - p_real(q_c)| (mm) and the angle between the rotations (deg), per row."""
    p_nom, R_nom = forward(ev, q, np.zeros(len(ev.errors)))
    p_real, R_real = forward(ev, q_c, errors)
    angle = np.linalg.norm(rotation_log(np.transpose(R_nom, (0, 2, 1)) @ R_real), axis=1)
    return np.linalg.norm(p_nom - p_real, axis=1), np.degrees(angle)


def regular_poses(cm, count, limits, seed, margin=10.0):
    """Random poses within limits (less a margin) away from singularities: the smallest
    singular value of [J_p (m/rad); J_w (rad/rad)] above 0.05."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(50):
        if len(out) >= count:
            break
        q = rng.uniform(limits[:, 0] + margin, limits[:, 1] - margin, (4 * count, cm.n))
        _, R, dp, dR = cm.terms(q)
        w = np.einsum("nabk,ncb->nkac", dR, R)
        Jw = np.stack([w[:, :, 2, 1], w[:, :, 0, 2], w[:, :, 1, 0]], axis=1)  # per deg, rad
        J = np.concatenate([dp / 1000.0, Jw], axis=1) / (math.pi / 180)
        s = np.linalg.svd(J, compute_uv=False)[:, min(5, cm.n - 1)]
        out += list(q[s > 0.05])
    return np.array(out[:count])


FREE = np.array([[-170.0, 170.0]] * 6)


@pytest.mark.parametrize("name", ["puma", "panda"])
@pytest.mark.parametrize("source", ["example", "random"])
def test_whole_pose_reached(name, source, request):
    _model, cm, ev = request.getfixturevalue(f"{name}_compensation")
    limits = PANDA_LIMITS if name == "panda" else FREE
    q = regular_poses(cm, 20, limits, seed=1)
    errors = example_errors(cm) if source == "example" else np.random.default_rng(2).normal(0.0, 0.2, cm.n_errors)
    c = compensate(cm, q, errors)
    assert c.full_pose
    assert c.converged.all()
    assert np.all(c.iterations >= 1)
    pos, ang = pose_errors(ev, q, c.q_command, errors)
    assert pos.max() < 1e-6
    assert ang.max() < 1e-6
    np.testing.assert_allclose(c.position_error_mm_after, pos, atol=1e-9)
    before, before_ang = pose_errors(ev, q, q, errors)
    np.testing.assert_allclose(c.position_error_mm_before, before, rtol=1e-9)
    np.testing.assert_allclose(c.orientation_error_deg_before, before_ang, rtol=1e-6, atol=1e-9)
    assert before.min() > 1e-3  # the errors matter
    assert np.abs(c.correction).max() < 5.0  # a small correction near q


def test_redundancy_is_resolved_by_the_smallest_change(panda_compensation):
    # With 7 joints the solutions near q form a curve; the minimum-norm Newton steps
    # give (to first order) the smallest change: q_c - q is orthogonal to the
    # self-motion direction (null space of the 6x7 Jacobian at q_c) to first order.
    _, cm, _ev = panda_compensation
    q = regular_poses(cm, 20, PANDA_LIMITS, seed=3)
    errors = np.random.default_rng(4).normal(0.0, 0.2, cm.n_errors)
    c = compensate(cm, q, errors)
    _, R, dp, dR = cm.terms(c.q_command, errors)
    w = np.einsum("nabk,ncb->nkac", dR, R)
    J = np.concatenate([dp, np.stack([w[:, :, 2, 1], w[:, :, 0, 2], w[:, :, 1, 0]], axis=1)], axis=1)
    null = np.linalg.svd(J)[2][:, -1, :]  # unit self-motion direction, (N, 7)
    d = c.correction
    cosine = np.abs(np.sum(null * d, axis=1)) / np.linalg.norm(d, axis=1)
    assert cosine.max() < 0.05


def test_fewer_than_six_joints_position_exact(fanuc_compensation, fanuc_full_compensation):
    # the "parameters" error model (dq, dl: no axis misalignment) keeps the FANUC's
    # reachable poses, so even the orientation is reached
    _, cm, ev = fanuc_compensation
    q = np.random.default_rng(5).uniform(-120, 120, (20, 5))
    errors = example_errors(cm)
    c = compensate(cm, q, errors)
    assert not c.full_pose
    assert c.converged.all()
    pos, ang = pose_errors(ev, q, c.q_command, errors)
    assert pos.max() < 1e-6
    assert ang.max() < 1e-6
    # with misaligned axes (full error model) the orientation cannot all be reached
    # with five joints: the position is exact, the angle reduced as far as it goes
    _, cm, ev = fanuc_full_compensation
    errors = np.random.default_rng(6).normal(0.0, 0.2, cm.n_errors)
    c = compensate(cm, q, errors)
    assert c.converged.all()
    pos, ang = pose_errors(ev, q, c.q_command, errors)
    assert pos.max() < 1e-6
    np.testing.assert_allclose(c.orientation_error_deg_after, ang, atol=1e-9)
    # (it may exceed the angle at q: there the position was off, exact position costs orientation)
    assert ang.min() > 1e-4  # a remainder is left
    # stationary: no joint motion that keeps the position (to first order) reduces the angle
    _, _R, dp, _dR = cm.terms(c.q_command, errors)
    rng = np.random.default_rng(7)
    for i in range(5):
        null = np.linalg.svd(dp[i])[2][3:].T  # (5, 2)
        for _ in range(4):
            step = null @ rng.normal(size=2)
            step *= 1e-3 / np.linalg.norm(step)
            qs = c.q_command[i] + np.stack([step, -step])
            _, angles = pose_errors(ev, np.stack([q[i]] * 2), qs, errors)
            assert angles.min() >= ang[i] - 1e-9


def test_zero_errors_change_nothing(puma_compensation, fanuc_compensation):
    for _, cm, _ in (puma_compensation, fanuc_compensation):
        q = np.random.default_rng(8).uniform(-90, 90, (6, cm.n))
        c = compensate(cm, q, None)
        np.testing.assert_array_equal(c.q_command, q)
        np.testing.assert_array_equal(c.iterations, 0)
        assert c.converged.all()
        single = compensate(cm, q[0], np.zeros(cm.n_errors))
        assert single.q_command.shape == (cm.n,)
        np.testing.assert_array_equal(single.q_command, q[0])


def test_joint_limits_are_respected(panda_compensation, puma_compensation):
    _, cm, ev = panda_compensation
    q = regular_poses(cm, 6, PANDA_LIMITS, seed=9)
    errors = np.random.default_rng(10).normal(0.0, 0.2, cm.n_errors)
    free = compensate(cm, q, errors)
    # block the direction in which joint 1 wants to move: the 7th joint takes over
    limits = PANDA_LIMITS.copy()
    row = 0
    if free.correction[row, 0] > 0:
        limits[0, 1] = q[row, 0]
    else:
        limits[0, 0] = q[row, 0]
    c = compensate(cm, q[row : row + 1], errors, limits)
    assert c.converged.all()
    assert np.all(c.q_command >= limits[:, 0])
    assert np.all(c.q_command <= limits[:, 1])
    pos, ang = pose_errors(ev, q[row : row + 1], c.q_command, errors)
    assert pos.max() < 1e-6
    assert ang.max() < 1e-6
    # six joints: no freedom left, the target is out of reach within the limits
    _, cm, _ = puma_compensation
    q = regular_poses(cm, 3, FREE, seed=11)
    errors = example_errors(cm)
    free = compensate(cm, q, errors)
    j = int(np.argmax(np.abs(free.correction[1])))
    sign = np.sign(free.correction[1, j])
    limits = FREE.copy()
    # joint j may not move the way row 2 needs; rows 1 and 3 are well inside the window
    limits[j] = [q[1, j], 170.0] if sign < 0 else [-170.0, q[1, j]]
    q[[0, 2], j] = q[1, j] - 30.0 * sign
    with pytest.raises(KinerrError, match=r"row 2: position error .* mm, orientation error .* deg .*at a limit"):
        compensate(cm, q, errors, limits)
    c = compensate(cm, q, errors, limits, strict=False)
    np.testing.assert_array_equal(c.converged, [True, False, True])
    assert c.position_error_mm_after[1] > 1e-6
    assert np.all(c.q_command >= limits[:, 0])
    assert np.all(c.q_command <= limits[:, 1])


def test_bad_arguments(puma_compensation):
    _, cm, _ = puma_compensation
    with pytest.raises(KinerrError, match="limits"):
        compensate(cm, np.zeros(6), None, limits=[[0, 1]])
    with pytest.raises(KinerrError, match="joint values"):
        compensate(cm, np.zeros(5), None)
    with pytest.raises(KinerrError, match="unknown error"):
        compensate(cm, np.zeros(6), {"dl9": 1.0})
