"""Optimal pose selection (plan_poses): planned beats random, the exchange is
monotone and locally optimal, the block update of the criterion agrees with a
direct SVD of the chosen poses' scaled Jacobian, and the checks of the inputs."""

import math
import re

import numpy as np
import pytest

from kinerr.analysis.calibration import (
    MeasurementSetup,
    PlanOptions,
    PosePlan,
    identifiability,
    measurement_jacobian,
    plan_poses,
    pose_limits,
    random_poses,
    rotation_exp,
    row_weights,
)
from kinerr.analysis.calibration.cell import CellConstraints, cell_filter, pose_frames, segment_distance
from kinerr.errors import KinerrError
from kinerr.numeric import example_inputs
from kinerr.numeric.frames import FrameEvaluator, chain_frames
from kinerr.numeric.inputs import with_overrides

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
OPTION_FIELDS = ("criterion", "start", "max_iterations", "tolerance", "rank_tolerance", "chunk", "decimals")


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


# --- the cell: joint sub-ranges, a floor, a workspace box, the instrument's line of sight, rounding
# (kinerr.analysis.calibration.cell). The frames of the checks are chain_frames' (kinerr.numeric.frames),
# not the filter's own compiled function.

CELL_TARGET = np.array([0.0, 0.0, 50.0])


def independent_frames(kin, poses, target=CELL_TARGET):
    """Per pose: the nominal origins {0}..{n+1} (n+2, 3), the target point (3,) and the tool z
    axis (3,), mm in {0}, from chain_frames."""
    evaluator = FrameEvaluator(kin)
    base = example_inputs(kin.robot)
    out = []
    for q in np.atleast_2d(poses):
        f = chain_frames(kin, with_overrides(kin.robot, base, q=list(q)), exaggeration=1.0, evaluator=evaluator)
        R = f.nominal_rotations[-1]
        out.append((f.nominal_origins, f.nominal_origins[-1] + R @ target, R[:, 2]))
    return out


def checked_points(origins, tool_point):
    """Every joint origin {1}..{n}, the tool origin {n+1} and the target."""
    return np.vstack([origins[1:], tool_point])


def test_pose_frames_agree_with_chain_frames(puma_measurement):
    poses = random_poses(puma_measurement, 5, seed=4)
    mine = pose_frames(puma_measurement, poses, CELL_TARGET)
    for k, (origins, point, z) in enumerate(independent_frames(puma_measurement.model, poses)):
        np.testing.assert_allclose(mine.origins[k], origins, atol=1e-9)
        np.testing.assert_allclose(mine.targets[k, 0], point, atol=1e-9)
        np.testing.assert_allclose(mine.outward[k], z, atol=1e-12)


def test_no_chosen_pose_below_the_floor_or_outside_the_box(puma_measurement):
    kin = puma_measurement.model
    limits = pose_limits(kin.robot)
    pool = random_poses(puma_measurement, 600, limits, seed=21)
    floor, box = -150.0, ((-700.0, 700.0), (-600.0, 800.0), (-150.0, 1000.0))
    cell = CellConstraints(floor=floor, box=box)
    p = plan_poses(puma_measurement, 25, pool, MeasurementSetup(target=CELL_TARGET), limits=limits, seed=3, cell=cell)
    # the filter removed something (the test can fail), and exactly the poses the independent frames refuse
    frames = independent_frames(kin, pool)
    below = np.array([np.any(checked_points(o, t)[:, 2] < floor) for o, t, _ in frames])
    lo, hi = np.array(box).T
    outside = np.array([np.any((checked_points(o, t) < lo) | (checked_points(o, t) > hi)) for o, t, _ in frames])
    assert below.sum() > 50
    assert outside.sum() > 50
    report = {name: (alone, in_turn) for name, _, alone, in_turn in p.cell.removed}
    assert report == {"floor": (below.sum(), below.sum()), "box": (outside.sum(), (outside & ~below).sum())}
    assert p.cell.drawn == 600
    assert p.cell.kept == (~below & ~outside).sum() == len(p.candidates)
    np.testing.assert_array_equal(p.candidates, pool[~below & ~outside])
    # every chosen pose above the floor and inside the box, by the independent frames
    assert p.count == 25
    for origins, point, _ in independent_frames(kin, p.poses):
        points = checked_points(origins, point)
        assert np.all(points[:, 2] >= floor)
        assert np.all((points >= lo) & (points <= hi))
    assert p.value > p.random_value
    # Jupyter shows the counts
    assert f"cell constraints: {p.cell.kept} of 600 candidates kept" in p._repr_html_()


def _facing_cases(kin):
    """A PUMA pose, its target and tool z axis, and instrument positions: along +z (faces it),
    along -z (faces away), and beyond the middle of the upper arm seen from the target (blocked)."""
    q = np.array([[20.0, -40.0, 150.0, 10.0, 30.0, 0.0]])
    ((origins, point, z),) = independent_frames(kin, q)
    facing = point + 1500.0 * z
    away = point - 1500.0 * z
    lengths = np.linalg.norm(np.diff(origins, axis=0), axis=1)
    k = int(np.argmax(lengths[:-1]))  # the longest link that does not end at the tool
    middle = 0.5 * (origins[k] + origins[k + 1])
    behind = point + 3.0 * (middle - point)
    return q, point, z, facing, away, behind


def test_line_of_sight_on_hand_made_cases(puma_measurement):
    q, point, z, facing, away, behind = _facing_cases(puma_measurement.model)
    mm = puma_measurement

    def kept(instrument, acceptance, radius=None):
        cell = CellConstraints(instrument=instrument, acceptance=acceptance, link_radius=radius)
        keep, _ = cell_filter(mm, q, cell, target=CELL_TARGET)
        return bool(keep[0])

    assert kept(facing, 10.0)
    assert kept(facing, 10.0, radius=30.0)  # nothing between the target and an instrument straight out of it
    assert not kept(away, 60.0)
    assert kept(away, 180.0)  # the whole sphere accepts it
    # 30 deg off the axis: in a 40 deg cone, not in a 20 deg one
    side = np.cross(z, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    tilted = point + 1500.0 * (np.cos(np.radians(30.0)) * z + np.sin(np.radians(30.0)) * side)
    assert kept(tilted, 40.0)
    assert not kept(tilted, 20.0)
    # the upper arm between the target and the instrument: seen without links, blocked with them
    assert kept(behind, 180.0)
    assert not kept(behind, 180.0, radius=5.0)


def test_segment_distance_against_sampling():
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, 801)
    for _ in range(40):
        p1, q1, p2, q2 = rng.normal(size=(4, 3)) * 100.0
        if rng.random() < 0.2:
            q2 = p2 + 1e-3 * (q1 - p1)  # nearly parallel, short
        a = p1 + s[:, None] * (q1 - p1)
        b = p2 + s[:, None] * (q2 - p2)
        sampled = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
        exact = float(segment_distance(p1, q1, p2, q2))
        assert exact <= sampled + 1e-9
        assert exact == pytest.approx(sampled, abs=0.5)  # the sampling's spacing: 1/800 of ~200 mm
    # parallel and points
    assert segment_distance([0, 0, 0], [10, 0, 0], [3, 4, 0], [20, 4, 0]) == pytest.approx(4.0)
    assert segment_distance([0, 0, 0], [0, 0, 0], [3, 4, 0], [3, 4, 0]) == pytest.approx(5.0)
    assert segment_distance([0, 0, 0], [10, 0, 0], [5, 3, 0], [5, 3, 0]) == pytest.approx(3.0)


def test_ranges_are_respected_and_filter_a_given_pool(puma_measurement):
    limits = pose_limits(puma_measurement.model.robot)
    cell = CellConstraints(ranges={"q2": (-30.0, 60.0), "q5": (10.0, 80.0)})
    p = plan(puma_measurement, limits=limits, cell=cell, candidates=800, count=15)
    for poses in (p.poses, p.candidates):
        assert np.all((poses[:, 1] >= -30.0) & (poses[:, 1] <= 60.0))
        assert np.all((poses[:, 4] >= 10.0) & (poses[:, 4] <= 80.0))
    assert p.candidates.shape[0] == 800  # drawn within the ranges: none removed
    pool = random_poses(puma_measurement, 500, limits, seed=8)
    inside = (pool[:, 1] >= -30.0) & (pool[:, 1] <= 60.0) & (pool[:, 4] >= 10.0) & (pool[:, 4] <= 80.0)
    p = plan(puma_measurement, limits=limits, cell=cell, candidates=pool, count=15)
    np.testing.assert_array_equal(p.candidates, pool[inside])
    assert p.cell.removed[0][2] == (~inside).sum() > 0
    with pytest.raises(KinerrError, match=r"range q2=-30:300 deg: outside joint 2's limits"):
        plan(puma_measurement, limits=limits, cell=CellConstraints(ranges={"q2": (-30.0, 300.0)}))
    with pytest.raises(KinerrError, match="the robot has 6 joints"):
        plan(puma_measurement, limits=limits, cell=CellConstraints(ranges={"q7": (0.0, 1.0)}))


def test_rounding_to_a_thousandth_of_a_degree_and_the_criterion_of_the_rounded_poses(puma_measurement):
    limits = pose_limits(puma_measurement.model.robot)
    p = plan(puma_measurement, limits=limits, decimals=3)
    for poses in (p.poses, p.candidates, p.random_poses):
        thousandths = poses * 1000.0
        np.testing.assert_allclose(thousandths, np.round(thousandths), rtol=0, atol=1e-6)
        assert np.all((poses >= limits[:, 0]) & (poses <= limits[:, 1]))
    assert p.value == pytest.approx(direct(puma_measurement, p, p.poses), rel=1e-9)
    # not rounded by default: the random pool has all its digits
    assert not np.allclose(plan(puma_measurement).poses * 1000.0 % 1.0, 0.0)
    # a limit that is not a multiple of 0.001: rounded inwards
    odd = limits.copy()
    odd[1] = (-30.0004, 59.9996)
    q = plan(puma_measurement, limits=odd, decimals=3, candidates=3000).candidates[:, 1]
    assert q.min() >= -30.0
    assert q.max() <= 59.999
    with pytest.raises(KinerrError, match="decimals"):
        PlanOptions(decimals=-1)


def test_too_few_candidates_left_says_how_many_and_which_constraint(puma_measurement):
    cell = CellConstraints(floor=300.0, box=((-900, 900), (-900, 900), (-900, 1500)))
    with pytest.raises(KinerrError) as error:
        plan(puma_measurement, limits=pose_limits(puma_measurement.model.robot), cell=cell, count=20, candidates=400)
    message = str(error.value)
    assert "\n" not in message
    kept = int(re.search(r"only (\d+) of 400 candidate poses meet the cell constraints", message).group(1))
    assert kept < 20
    assert "the floor constraint removed the most" in message


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"box": ((100, -100), (0, 1), (0, 1))}, "box: x from 100 to -100 mm: the minimum must be below the maximum"),
        ({"box": ((0, 1), (0, 1))}, "box: expected"),
        ({"floor": float("nan")}, "floor: expected a finite number"),
        ({"ranges": {"q2": (60, -30)}}, "range q2: the lower value 60 is above the upper value -30"),
        ({"ranges": {"x2": (0, 1)}}, "is not a joint name"),
        ({"instrument": (1, 2, 3)}, "acceptance half-angle"),
        ({"acceptance": 30}, "give the instrument's position"),
        ({"instrument": (1, 2, 3), "acceptance": 0}, "above 0 and at most 180"),
        ({"instrument": (1, 2, 3), "acceptance": 30, "link_radius": -1}, "above 0 mm"),
        ({"link_radius": 10}, "give the instrument's position"),
    ],
)
def test_bad_cell_constraints(kwargs, message):
    with pytest.raises(KinerrError, match=re.escape(message)):
        CellConstraints(**kwargs)
