"""Compensation: joint commands q_c with T_real(0,n+1)(q_c) = T_nominal(0,n+1)(q),
checked against the forward model of kinerr.numeric.Evaluator (an independent
compilation of the whole model) at q_c with the errors and at q without."""

import math

import numpy as np
import pytest

from kinerr.analysis.calibration import CompensationModel, CompensationOptions, compensate, rotation_log
from kinerr.analysis.calibration.cartesian import compensate_targets
from kinerr.analysis.calibration.compensate import step_warnings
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
        c = compensate(cm, q, {})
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
        compensate(cm, q, errors, limits, strict=True)
    c = compensate(cm, q, errors, limits)  # strict=False, the default: every row gets a status
    np.testing.assert_array_equal(c.converged, [True, False, True])
    assert list(c.status) == ["ok", "limit", "ok"]
    assert c.position_error_mm_after[1] > 1e-6
    assert np.all(c.q_command >= limits[:, 0])
    assert np.all(c.q_command <= limits[:, 1])


def test_bad_arguments(puma_compensation):
    _, cm, _ = puma_compensation
    with pytest.raises(KinerrError, match="limits"):
        compensate(cm, np.zeros(6), {}, limits=[[0, 1]])
    with pytest.raises(KinerrError, match="joint values"):
        compensate(cm, np.zeros(5), {})
    with pytest.raises(KinerrError, match="unknown error"):
        compensate(cm, np.zeros(6), {"dl9": 1.0})


# ------------------------------------------------------------------ defaults, statuses, damping


def test_the_default_errors_are_the_robot_files(puma_compensation):
    """compensate(model, q) uses the robot file's example errors, by name as the CLI does;
    a mapping and a sequence of (name, value) pairs give the same commands, {} none."""
    _, cm, ev = puma_compensation
    q = regular_poses(cm, 4, FREE, seed=12)
    ex = example_inputs(cm.model.robot)
    by_name = {f"dq{i}": v for i, v in enumerate(ex.dq, start=1)} | dict(ex.errors)
    default = compensate(cm, q)
    np.testing.assert_array_equal(default.q_command, compensate(cm, q, by_name).q_command)
    np.testing.assert_array_equal(default.q_command, compensate(cm, q, tuple(by_name.items())).q_command)
    np.testing.assert_array_equal(default.q_command, compensate(cm, q, example_errors(cm)).q_command)
    assert np.abs(default.correction).max() > 1e-3
    np.testing.assert_array_equal(compensate(cm, q, {}).q_command, q)
    pos, ang = pose_errors(ev, q, default.q_command, example_errors(cm))
    assert pos.max() < 1e-6
    assert ang.max() < 1e-6
    assert list(default.status) == ["ok"] * 4


def _wrist_path(count=21, half=2.0):
    """PUMA joint commands with q5 from +half to -half deg through the wrist singularity q5 = 0."""
    q = np.tile([10.0, 20.0, -30.0, 40.0, 0.0, 60.0], (count, 1))
    q[:, 4] = np.linspace(half, -half, count)
    return q


def test_a_path_through_the_wrist_singularity_is_damped_not_aborted(puma_compensation):
    """At q5 = 0 the nominal wrist is singular and the real one (axis errors) needs a swing of
    q4 and q6 to reach the nominal orientation exactly. Damped least squares keeps q4, q6 near
    the path and leaves a small residual (status residual), every other row ok; without
    damping the swing is taken (a step of several deg between rows)."""
    _, cm, ev = puma_compensation
    q = _wrist_path()
    errors = example_errors(cm)
    c = compensate(cm, q, errors, cm.model.robot.joint_limits)
    status = list(c.status)
    assert status[10] == "residual"  # q5 = 0
    assert status.count("ok") >= 15
    assert set(status) <= {"ok", "residual"}
    pos, ang = pose_errors(ev, q, c.q_command, errors)
    np.testing.assert_allclose(pos, c.position_error_mm_after, atol=1e-9)
    ok = c.status == "ok"
    assert pos[ok].max() < 1e-6
    assert ang[ok].max() < 1e-6
    assert 1e-6 < ang[~ok].max() < 0.01
    assert pos[~ok].max() < 0.01
    assert c.steps[:, 3].max() < 1.0  # q4 stays near the path
    undamped = compensate(cm, q, errors, cm.model.robot.joint_limits, options=CompensationOptions(damping=0.0))
    assert undamped.steps[:, 3].max() > 3.0  # the exact solution swings the wrist
    warned = step_warnings(undamped.steps, 3.0)
    assert "q4" in warned[10]
    assert "q6" in warned[10]
    assert step_warnings(c.steps, 3.0) == [""] * len(q)


def test_unreachable_and_limit_statuses(puma_compensation):
    _, cm, _ = puma_compensation
    far = np.tile([[3000.0, 0.0, 0.0]], (1, 1))
    r = compensate_targets(cm, np.vstack([[400.0, 100.0, 300.0], far[0], [410.0, 100.0, 300.0]]), errors={})
    assert list(r.status) == ["ok", "unreachable", "ok"]
    assert r.position_error_mm[1] > 1000.0


# ------------------------------------------------------------------ Cartesian targets


def regular_path(cm, limits, count, seed, margin=15.0):
    """A straight joint-space path (count rows) between two random poses whose every row is
    regular (as :func:`regular_poses`), as (N, n)."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, count)[:, None]
    for _ in range(200):
        a, b = rng.uniform(limits[:, 0] + margin, limits[:, 1] - margin, (2, cm.n))
        b = a + np.clip(b - a, -40.0, 40.0)
        q = a + (b - a) * s
        _, R, dp, dR = cm.terms(q)
        w = np.einsum("nabk,ncb->nkac", dR, R)
        Jw = np.stack([w[:, :, 2, 1], w[:, :, 0, 2], w[:, :, 1, 0]], axis=1)
        J = np.concatenate([dp / 1000.0, Jw], axis=1) / (math.pi / 180)
        if np.linalg.svd(J, compute_uv=False)[:, min(5, cm.n - 1)].min() > 0.1:
            return q
    raise AssertionError("no regular path found")


@pytest.mark.parametrize("name", ["puma", "panda"])
def test_cartesian_targets_round_trip(name, request):
    """Targets from the real model's forward kinematics (the Evaluator, an independent
    compilation) -> joint commands -> the real tool (the Evaluator) at the targets."""
    _, cm, ev = request.getfixturevalue(f"{name}_compensation")
    limits = PANDA_LIMITS if name == "panda" else np.asarray(cm.model.robot.joint_limits, float)
    q = regular_path(cm, limits, 25, seed=13)
    errors = np.random.default_rng(14).normal(0.0, 0.2, cm.n_errors)
    p, R = forward(ev, q, errors)
    c = compensate_targets(cm, p, R, errors, limits, seed=q[0] + 0.5)
    assert list(c.status) == ["ok"] * len(q)
    p_real, R_real = forward(ev, c.q_command, errors)
    position = np.linalg.norm(p_real - p, axis=1)
    angle = np.degrees(np.linalg.norm(rotation_log(np.transpose(R, (0, 2, 1)) @ R_real), axis=1))
    assert position.max() < 1e-6
    assert angle.max() < 1e-6
    np.testing.assert_allclose(c.position_error_mm, position, atol=1e-9)
    assert c.steps.max() < 10.0  # one branch: no jump between rows
    if name == "puma":  # six joints: the branch of the path
        np.testing.assert_allclose(c.q_command, q, atol=1e-6)
    # the pre-distorted targets are the nominal tool at the commands
    p_nom, R_nom = forward(ev, c.q_command, np.zeros(len(ev.errors)))
    np.testing.assert_allclose(c.nominal_position, p_nom, atol=1e-9)
    np.testing.assert_allclose(c.nominal_rotation, R_nom, atol=1e-12)
    if name == "panda":
        # seven joints: a controller's nominal inverse kinematics of T' gives q_c back only if it
        # resolves the redundancy at the same point of the self-motion (e.g. the same q7 of
        # Franka's IK); the minimum-norm path from another start drifts along it
        return
    # ... and the nominal inverse kinematics of them, on the same branch, gives the commands back
    back = compensate_targets(cm, c.nominal_position, c.nominal_rotation, {}, limits, seed=c.q_command[0] + 0.5)
    assert list(back.status) == ["ok"] * len(q)
    np.testing.assert_allclose(back.q_command, c.q_command, atol=1e-6)
    p_again, R_again = forward(ev, back.q_command, errors)
    assert np.linalg.norm(p_again - p, axis=1).max() < 1e-6
    assert np.degrees(np.linalg.norm(rotation_log(np.transpose(R, (0, 2, 1)) @ R_again), axis=1)).max() < 1e-6


def test_panda_redundancy_minimum_norm_from_the_previous_row(panda_compensation):
    """Seven joints: each row's change from the previous row is (to first order) the smallest
    one that reaches the target: orthogonal to the self-motion (null space of the 6x7 Jacobian)."""
    _, cm, ev = panda_compensation
    q = regular_path(cm, PANDA_LIMITS, 15, seed=15)
    errors = example_errors(cm)
    p, R = forward(ev, q, errors)
    c = compensate_targets(cm, p, R, errors, PANDA_LIMITS, seed=q[0])
    assert list(c.status) == ["ok"] * len(q)
    _, Rc, dp, dR = cm.terms(c.q_command, errors)
    w = np.einsum("nabk,ncb->nkac", dR, Rc)
    J = np.concatenate([dp, np.stack([w[:, :, 2, 1], w[:, :, 0, 2], w[:, :, 1, 0]], axis=1)], axis=1)
    null = np.linalg.svd(J)[2][:, -1, :]
    d = np.diff(c.q_command, axis=0)
    cosine = np.abs(np.sum(null[1:] * d, axis=1)) / np.linalg.norm(d, axis=1)
    assert cosine.max() < 0.05


def test_position_only_targets(puma_compensation):
    _, cm, ev = puma_compensation
    q = regular_path(cm, np.asarray(cm.model.robot.joint_limits, float), 10, seed=16)
    errors = example_errors(cm)
    p, _ = forward(ev, q, errors)
    c = compensate_targets(cm, p, None, errors, seed=q[0])
    assert list(c.status) == ["ok"] * len(q)
    p_real, _ = forward(ev, c.q_command, errors)
    assert np.linalg.norm(p_real - p, axis=1).max() < 1e-6
    np.testing.assert_array_equal(c.orientation_error_deg, 0.0)


def test_the_first_row_is_found_from_other_starts(puma_compensation):
    """A seed far from the target's branch: the middle of the limits and random starts are tried."""
    _, cm, ev = puma_compensation
    errors = example_errors(cm)
    q = np.array([[60.0, 100.0, -120.0, 30.0, 40.0, 50.0]])
    p, R = forward(ev, q, errors)
    c = compensate_targets(cm, p, R, errors, seed=[-150, -40, 40, -100, -90, -250])
    assert c.status[0] == "ok"
    p_real, _ = forward(ev, c.q_command, errors)
    assert np.linalg.norm(p_real - p) < 1e-6


def test_cartesian_bad_arguments(puma_compensation):
    _, cm, _ = puma_compensation
    with pytest.raises(KinerrError, match="position: expected"):
        compensate_targets(cm, np.zeros((2, 2)))
    with pytest.raises(KinerrError, match="rotation: expected"):
        compensate_targets(cm, np.zeros((2, 3)), np.eye(3)[None].repeat(3, axis=0))
    with pytest.raises(KinerrError, match="seed: expected 6"):
        compensate_targets(cm, np.zeros((1, 3)) + 300.0, seed=[1, 2])


def test_compensation_summary_of_hand_made_rows():
    from kinerr.analysis.calibration.compensate import compensation_summary, row_steps, step_warnings

    q = np.array([[0.0, 0.0], [1.0, 5.0], [13.0, 4.0], [13.5, 4.5]])  # q1 revolute, q2 prismatic
    steps = row_steps(q)
    warned = step_warnings(steps, 10.0)
    summary = compensation_summary(
        ["ok", "residual", "ok", "limit"],
        [0.1, 0.4, 0.2, 0.0],
        [0.01, 0.0, 0.03, 0.0],
        steps,
        warned,
        10.0,
        [True, False],
    )
    assert summary["rows"] == 4
    assert summary["status"] == {"ok": 2, "residual": 1, "limit": 1, "unreachable": 0}
    assert summary["worst_residual_mm"] == 0.4
    assert summary["worst_residual_deg"] == 0.03
    assert summary["worst_step"] == {"value": 12.0, "row": 3, "joint": "q1", "unit": "deg"}
    assert summary["rows_over_max_step"] == 1
    steps_prismatic = row_steps(q[:, ::-1])
    assert compensation_summary(["ok"] * 4, [0] * 4, [0] * 4, steps_prismatic, [""] * 4, 10.0, [True, False])[
        "worst_step"
    ] == {"value": 12.0, "row": 3, "joint": "q2", "unit": "mm"}
