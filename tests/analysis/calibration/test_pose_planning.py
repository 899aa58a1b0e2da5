"""Optimal pose selection (plan_poses): planned beats random, the exchange is
monotone and locally optimal, the block update of the criterion agrees with a
direct SVD of the chosen poses' scaled Jacobian, and the checks of the inputs."""

import math

import numpy as np
import pytest

from kinerr.analysis.calibration import (
    MeasurementSetup,
    PlanOptions,
    PosePlan,
    identifiability,
    measurement_jacobian,
    plan_poses,
    random_poses,
    rotation_exp,
    row_weights,
)
from kinerr.errors import KinerrError

TARGET = [15.0, -25.0, 40.0]
BASE = np.eye(4)
BASE[:3, :3] = rotation_exp(np.radians([20.0, -35.0, 110.0]))
BASE[:3, 3] = [1500.0, -400.0, 250.0]


@pytest.fixture(scope="module", params=["fanuc", "puma"])
def robot(request):
    """The measurement model of each robot (conftest.py's fanuc_measurement, puma_measurement)."""
    return request.getfixturevalue(f"{request.param}_measurement")


def direct(mm, plan: PosePlan, poses, criterion=None):
    """The criterion of ``poses`` from scratch: SVD of the Jacobian's identifiable
    columns divided by the plan's fixed column scale."""
    criterion = criterion or plan.criterion
    J = measurement_jacobian(mm, poses, base_frame=BASE, target=TARGET)
    columns = [mm.names.index(name) for name in plan.identifiable]
    sigma = np.linalg.svd(J[:, columns] / plan.column_scale, compute_uv=False)
    if criterion == "D":
        return 2.0 * np.sum(np.log(sigma))
    return math.exp(np.mean(np.log(sigma))) / math.sqrt(J.shape[0])


#: The keyword arguments of the helpers below that are fields of the setup and of the options.
SETUP_FIELDS = ("base_frame", "target", "pose", "sigma_mm", "sigma_deg")
OPTION_FIELDS = ("criterion", "start", "max_iterations", "tolerance", "rank_tolerance", "chunk")


def plan_with(mm, options):
    """plan_poses with ``options`` split into its MeasurementSetup, its PlanOptions and the rest."""
    setup = MeasurementSetup(**{k: options.pop(k) for k in SETUP_FIELDS if k in options})
    plan_options = PlanOptions(**{k: options.pop(k) for k in OPTION_FIELDS if k in options})
    return plan_poses(mm, setup=setup, options=plan_options, **options)


def plan(mm, **kwargs):
    options = {"count": 20, "candidates": 1500, "seed": 7, "base_frame": BASE, "target": TARGET}
    options.update(kwargs)
    return plan_with(mm, options)


@pytest.mark.parametrize("criterion", ["O1", "D"])
def test_planned_beats_random_monotone_and_agrees_with_direct(robot, criterion):
    p = plan(robot, criterion=criterion)
    assert p.criterion == criterion
    assert p.value > p.random_value
    assert p.converged
    assert p.iterations == len(p.trace) - 1 > 0
    assert np.all(np.diff(p.trace) >= 0.0)
    assert p.trace[-1] == p.value
    # the value carried by the block updates equals a direct recomputation
    assert p.value == pytest.approx(direct(robot, p, p.poses), rel=1e-9)
    assert p.random_value == pytest.approx(direct(robot, p, p.random_poses), rel=1e-9)
    assert p.poses.shape == (20, robot.model.robot.n)
    assert len(set(p.indices.tolist())) == 20
    np.testing.assert_array_equal(p.poses, p.candidates[p.indices])
    assert set(p.identifiable).isdisjoint(p.unidentifiable)
    assert len(p.identifiable) + len(p.unidentifiable) == len(robot.names)


def test_random_start_starts_from_the_random_design(puma_measurement):
    p = plan(puma_measurement, criterion="D", start="random")
    assert p.start == "random"
    assert p.trace[0] == pytest.approx(p.random_value, rel=1e-12)
    assert np.all(np.diff(p.trace) >= 0.0)
    assert p.value == pytest.approx(direct(puma_measurement, p, p.poses), rel=1e-9)
    assert p.value > p.random_value


def test_o1_and_d_choose_the_same_poses(fanuc_measurement):
    # both are increasing functions of log det(S^T S) for a fixed count
    o1, d = plan(fanuc_measurement, criterion="O1"), plan(fanuc_measurement, criterion="D")
    np.testing.assert_array_equal(o1.indices, d.indices)
    r = len(d.identifiable)
    assert o1.value == pytest.approx(math.exp(d.value / (2 * r)) / math.sqrt(3 * 20), rel=1e-12)


def test_no_single_exchange_improves_the_final_design(fanuc_measurement):
    # brute force over every (design pose, candidate) pair of a small pool
    p = plan(fanuc_measurement, count=8, candidates=60, criterion="D")
    assert p.converged
    best = direct(fanuc_measurement, p, p.poses)
    for j in range(p.count):
        for i in range(len(p.candidates)):
            if i in p.indices:
                continue
            trial = p.poses.copy()
            trial[j] = p.candidates[i]
            assert direct(fanuc_measurement, p, trial) <= best + 1e-9


def test_candidates_given_as_an_array_are_respected(fanuc_measurement):
    pool = random_poses(fanuc_measurement, 400, seed=11)
    p = plan(fanuc_measurement, candidates=pool, count=15)
    np.testing.assert_array_equal(p.candidates, pool)
    np.testing.assert_array_equal(p.poses, pool[p.indices])
    rows = {tuple(row) for row in pool}
    assert all(tuple(pose) in rows for pose in p.poses)
    assert all(tuple(pose) in rows for pose in p.random_poses)


def test_poses_within_limits(puma_measurement):
    limits = np.array([[-160, 160], [-225, 45], [-45, 225], [-110, 170], [-100, 100], [-266, 266]], dtype=float)
    p = plan(puma_measurement, limits=limits)
    for poses in (p.poses, p.random_poses, p.candidates):
        assert np.all(poses >= limits[:, 0])
        assert np.all(poses <= limits[:, 1])
    # candidates outside the limits are refused
    pool = random_poses(puma_measurement, 100, seed=3)
    with pytest.raises(KinerrError, match="outside the joint limits"):
        plan(puma_measurement, candidates=pool, limits=limits)


def test_deterministic_for_a_seed(fanuc_measurement):
    a, b = plan(fanuc_measurement, seed=5), plan(fanuc_measurement, seed=5)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.random_indices, b.random_indices)
    assert a.value == b.value
    assert a.trace == b.trace
    c = plan(fanuc_measurement, seed=6)
    assert not np.array_equal(a.candidates, c.candidates)


def test_too_few_poses_says_how_many_are_needed(puma_measurement):
    r = len(plan(puma_measurement, count=20).identifiable)
    needed = math.ceil(r / 3)
    assert plan(puma_measurement, count=needed).count == needed
    with pytest.raises(KinerrError, match=rf"fewer than the {r} identifiable parameters: at least {needed} poses"):
        plan(puma_measurement, count=needed - 1)


def test_bad_arguments(fanuc_measurement):
    with pytest.raises(KinerrError, match="unknown criterion"):
        plan(fanuc_measurement, criterion="A")
    with pytest.raises(KinerrError, match="unknown start"):
        plan(fanuc_measurement, start="best")
    with pytest.raises(KinerrError, match="more than the 30 candidate poses"):
        plan(fanuc_measurement, candidates=30, count=40)
    with pytest.raises(KinerrError, match="expected an"):
        plan(fanuc_measurement, candidates=np.zeros((30, 2)))


# --- pose data: six rows per pose (x, y, z mm; rx, ry, rz deg), 6 x 6 block updates

TARGET_FRAME = np.eye(4)
TARGET_FRAME[:3, :3] = rotation_exp(np.radians([30.0, 10.0, -50.0]))
TARGET_FRAME[:3, 3] = TARGET


def direct_pose(mm, plan: PosePlan, poses, criterion=None, sigma_mm=None, sigma_deg=None):
    """The criterion of ``poses`` from scratch with pose data: SVD of the weighted
    pose Jacobian's identifiable columns divided by the plan's column scale."""
    criterion = criterion or plan.criterion
    J = measurement_jacobian(mm, poses, base_frame=BASE, target=TARGET_FRAME, pose=True)
    weights = row_weights(len(poses), True, sigma_mm, sigma_deg)
    if weights is not None:
        J = J * weights[:, None]
    assert J.shape[0] == 6 * len(poses)
    columns = [mm.pose_names.index(name) for name in plan.identifiable]
    sigma = np.linalg.svd(J[:, columns] / plan.column_scale, compute_uv=False)
    if criterion == "D":
        return 2.0 * np.sum(np.log(sigma))
    return math.exp(np.mean(np.log(sigma))) / math.sqrt(J.shape[0])


def plan_pose(mm, **kwargs):
    options = {"count": 20, "candidates": 1000, "seed": 7, "base_frame": BASE, "target": TARGET_FRAME, "pose": True}
    options.update(kwargs)
    return plan_with(mm, options)


def test_pose_data_planned_beats_random_monotone_and_agrees_with_direct(robot):
    d = plan_pose(robot, criterion="D")
    o1 = plan_pose(robot, criterion="O1")
    for p in (d, o1):
        assert p.pose
        assert p.rows_per_pose == 6
        assert p.value > p.random_value
        assert p.converged
        assert p.iterations == len(p.trace) - 1 > 0
        assert np.all(np.diff(p.trace) >= 0.0)
        assert p.trace[-1] == p.value
        # the value carried by the 6 x 6 block updates equals a direct recomputation
        assert p.value == pytest.approx(direct_pose(robot, p, p.poses), rel=1e-9)
        assert p.random_value == pytest.approx(direct_pose(robot, p, p.random_poses), rel=1e-9)
        assert len(set(p.indices.tolist())) == 20
        np.testing.assert_array_equal(p.poses, p.candidates[p.indices])
    # the identifiable set is that of identifiability(pose=True) on the whole pool
    pool = identifiability(robot, d.candidates, MeasurementSetup(base_frame=BASE, target=TARGET_FRAME, pose=True))
    assert d.identifiable == pool.identifiable
    assert set(d.unidentifiable) == {dep.name for dep in pool.unidentifiable}
    assert {"t_rx", "t_ry", "t_rz"} <= set(d.identifiable)
    assert len(d.identifiable) + len(d.unidentifiable) == len(robot.pose_names)
    # O1 and D choose the same poses; O1 counts 6N rows
    np.testing.assert_array_equal(o1.indices, d.indices)
    r = len(d.identifiable)
    assert o1.value == pytest.approx(math.exp(d.value / (2 * r)) / math.sqrt(6 * 20), rel=1e-12)
    # the orientation rows add information: more identifiable unknowns than position data
    assert r > len(plan(robot, candidates=300).identifiable)


def test_pose_data_weights(fanuc_measurement):
    sigma_mm = np.linspace(0.01, 0.05, 1000)  # one per candidate
    sigma_deg = 0.005
    p = plan_pose(fanuc_measurement, criterion="D", start="random", sigma_mm=sigma_mm, sigma_deg=sigma_deg)
    assert p.trace[0] == pytest.approx(p.random_value, rel=1e-12)
    assert np.all(np.diff(p.trace) >= 0.0)
    assert p.value > p.random_value
    assert p.value == pytest.approx(
        direct_pose(fanuc_measurement, p, p.poses, sigma_mm=sigma_mm[p.indices], sigma_deg=sigma_deg), rel=1e-9
    )
    assert p.random_value == pytest.approx(
        direct_pose(fanuc_measurement, p, p.random_poses, sigma_mm=sigma_mm[p.random_indices], sigma_deg=sigma_deg),
        rel=1e-9,
    )
    pool = identifiability(
        fanuc_measurement,
        p.candidates,
        MeasurementSetup(base_frame=BASE, target=TARGET_FRAME, pose=True, sigma_mm=sigma_mm, sigma_deg=sigma_deg),
    )
    assert p.identifiable == pool.identifiable
    # one sigma for every row only scales the Jacobian: the scaled criterion is unchanged
    small = {"count": 10, "candidates": 300, "criterion": "D"}
    unit, same = (
        plan_pose(fanuc_measurement, **small),
        plan_pose(fanuc_measurement, sigma_mm=0.1, sigma_deg=0.1, **small),
    )
    np.testing.assert_array_equal(unit.indices, same.indices)
    assert same.value == pytest.approx(unit.value, rel=1e-9, abs=1e-9)
    with pytest.raises(KinerrError, match="sigma_deg"):
        plan_pose(fanuc_measurement, sigma_deg=np.ones(5))


def test_pose_data_too_few_poses_counts_six_rows(puma_measurement):
    r = len(plan_pose(puma_measurement, count=20, candidates=300).identifiable)
    needed = math.ceil(r / 6)
    assert plan_pose(puma_measurement, count=needed, candidates=300).count == needed
    with pytest.raises(
        KinerrError,
        match=rf"give {6 * (needed - 1)} measurement rows, fewer than the {r} identifiable parameters: "
        rf"at least {needed} poses",
    ):
        plan_pose(puma_measurement, count=needed - 1, candidates=300)
