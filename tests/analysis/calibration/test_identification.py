"""Calibration: the measurement model p = B T(0,n+1) t, its exact identification
Jacobian against central differences, identifiability (rank, dependent
parameters shown by hand) and identification from simulated data."""

import math

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text

from kinerr.analysis import (
    FRAME_UNKNOWNS,
    MeasurementModel,
    corrected_base_frame,
    identifiability,
    identify,
    measurement_jacobian,
    predict,
    random_poses,
    register,
    rotation_exp,
    simulate,
)
from kinerr.analysis.calibration import POSE_FRAME_UNKNOWNS, FitOptions, MeasurementSetup
from kinerr.errors import KinerrError
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

#: A planar 2R arm: both joints about z, frame {0} on the axis of joint 1.
PLANAR_2R = {
    "name": "planar-2r",
    "title": "planar 2R test arm",
    "parameters": {"h": 100.0, "a1": 300.0, "a2": 200.0},
    "joints": [
        {"type": "revolute", "axis": "z", "origin": [0, 0, "h"]},
        {"type": "revolute", "axis": "z", "origin": ["a1", 0, 0]},
    ],
    "tool": {"origin": ["a2", 0, 0]},
    "example": {
        "q": [30, 45],
        "qd": [10, 10],
        "qdd": [1, 1],
        "dq": [0.1, -0.1],
        "errors": {"dh": 0.1, "da1": 0.1, "da2": -0.1},
    },
}

DEG = math.pi / 180


def frame(rpy_deg, origin):
    """A 4x4 location from a rotation vector (deg) and an origin (mm)."""
    T = np.eye(4)
    T[:3, :3] = rotation_exp(np.radians(rpy_deg))
    T[:3, 3] = origin
    return T


B_TRUE = frame([20.0, -35.0, 110.0], [1500.0, -400.0, 250.0])
T_TRUE = np.array([15.0, -25.0, 40.0])


@pytest.fixture(scope="module")
def planar_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("robots") / "planar-2r.toml"
    path.write_text(toml_text(PLANAR_2R), "utf-8")
    return path


@pytest.fixture(scope="module")
def planar(planar_path):
    return MeasurementModel(derive_model(load_robot(planar_path)))


def example_errors(mm):
    robot = mm.model.robot
    return np.concatenate(
        [robot.example.dq, [dict(robot.example.errors).get(e.name, 0.0) for e in mm.errors[robot.n :]]]
    )


# ---------------------------------------------------------------- identifiability by hand


def test_planar_2r_rank_and_dependencies_by_hand(planar):
    # y = T(0,3) t = (a1 c1 + (a2 + tx) c12 - ty s12, a1 s1 + (a2 + tx) s12 + ty c12, h + tz):
    # dh, t_z and B_tz all shift along z; da2 is t_x; dq1 turns the plane about the
    # z axis of {0} like B_rz; dq2 turns (a2 + tx, ty) about joint 2: with ty = 0
    # that is (a2 + tx) rad of t_y. 14 unknowns, rank 9.
    q = random_poses(planar, 30, seed=3)
    target = [10.0, 0.0, 5.0]
    a = identifiability(planar, q, MeasurementSetup(base_frame=B_TRUE, target=target))
    assert a.names == ("dq1", "dq2", "dh", "da1", "da2", *FRAME_UNKNOWNS)
    assert a.rank == 9
    assert set(a.identifiable) == {"da1", "B_tx", "B_ty", "B_tz", "B_rx", "B_ry", "B_rz", "t_x", "t_y"}
    assert a.zero == ()
    dependent = a.dependent
    assert set(dependent) == {"dq1", "dq2", "dh", "da2", "t_z"}
    assert {k: set(v) for k, v in dependent.items()} == {
        "dq1": {"B_rz"},
        "dq2": {"t_y"},
        "dh": {"B_tz"},
        "da2": {"t_x"},
        "t_z": {"B_tz"},
    }
    assert dependent["dq1"]["B_rz"] == pytest.approx(1.0, abs=1e-12)
    assert dependent["dh"]["B_tz"] == pytest.approx(1.0, abs=1e-12)
    assert dependent["da2"]["t_x"] == pytest.approx(1.0, abs=1e-12)
    assert dependent["dq2"]["t_y"] == pytest.approx(210.0 * DEG, rel=1e-12)  # mm per deg
    # the dependencies hold for the unscaled columns
    J = a.jacobian
    col = {name: J[:, k] for k, name in enumerate(a.names)}
    for name, combination in dependent.items():
        rebuilt = sum(c * col[other] for other, c in combination.items())
        np.testing.assert_allclose(col[name], rebuilt, atol=1e-9 * np.abs(col[name]).max())
    # rank and indices agree with the singular values of the scaled Jacobian
    S = J / a.column_norms
    assert np.linalg.matrix_rank(S, tol=1e-9) == a.rank
    sigma = np.linalg.svd(S[:, a.identifiable_mask()], compute_uv=False)
    assert a.condition_number == pytest.approx(sigma[0] / sigma[-1], rel=1e-10) == a.O3
    assert a.O1 == pytest.approx(np.prod(sigma) ** (1 / 9) / math.sqrt(J.shape[0]), rel=1e-10)


def test_planar_2r_with_general_target_dq2_is_a_combination(planar):
    q = random_poses(planar, 30, seed=4)
    a = identifiability(planar, q, MeasurementSetup(base_frame=B_TRUE, target=[10.0, 20.0, 5.0]))
    assert a.rank == 9
    # d y / d dq2 = R12 (-ty, a2 + tx) per rad
    assert a.dependent["dq2"] == pytest.approx({"t_x": -20.0 * DEG, "t_y": 210.0 * DEG}, rel=1e-10)


def test_zero_columns_are_reported(planar_path):
    # the full error model's rotations of the tool frame {3} do not move a target at its origin
    mm = MeasurementModel(derive_model(load_robot(planar_path, error_model="full")))
    q = random_poses(mm, 20, seed=5)
    a = identifiability(mm, q, MeasurementSetup(base_frame=B_TRUE, target=[0.0, 0.0, 0.0]))
    assert set(a.zero) == {"drx3", "dry3", "drz3"}
    assert not set(a.zero) & set(a.identifiable)
    assert len(a.identifiable) + len(a.unidentifiable) == len(a.names)


def test_fanuc_dependent_parameters(fanuc_measurement):
    q = random_poses(fanuc_measurement, 50, seed=11)
    a = identifiability(fanuc_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE))
    assert a.rank == 15
    assert set(a.identifiable) == {"dq2", "dq3", "dq4", "dl1", "dl2", "dl3"} | set(FRAME_UNKNOWNS)
    dependent = a.dependent
    assert set(dependent) == {"dq1", "dq5", "dl0", "dl4"}
    assert dependent["dl0"] == pytest.approx({"B_tz": 1.0}, abs=1e-10)  # height of J2 = instrument z
    assert dependent["dq1"] == pytest.approx({"B_rz": 1.0}, abs=1e-10)  # J1 = rotation about z of {0}
    assert dependent["dl4"] == pytest.approx({"t_y": 1.0}, abs=1e-10)  # l4 lies along the tool's y
    # dq5 turns t about the y axis of {5}: d t = (t_z, 0, -t_x) per rad
    assert dependent["dq5"] == pytest.approx({"t_x": T_TRUE[2] * DEG, "t_z": -T_TRUE[0] * DEG}, rel=1e-10)
    assert 1.0 <= a.condition_number < 100.0
    assert a.O1 > 0.0


# ---------------------------------------------------------------- the Jacobian


@pytest.mark.parametrize("name", ["fanuc", "puma"])
def test_jacobian_matches_central_differences(name, request):
    mm = request.getfixturevalue(f"{name}_measurement")
    q = random_poses(mm, 5, seed=7)
    errors = example_errors(mm) * 3.0  # away from zero
    b = np.array([0.3, -0.2, 0.5, 2.0, -3.0, 1.5])  # away from B = B0 as well
    J = measurement_jacobian(mm, q, errors, B_TRUE, T_TRUE, correction=b)
    m = mm.n_errors
    x0 = np.concatenate([errors, b, T_TRUE])

    def f(x):
        return predict(mm, q, x[:m], corrected_base_frame(B_TRUE, x[m : m + 6]), x[m + 6 :]).reshape(-1)

    h = 1e-4  # deg or mm
    assert J.shape == (3 * len(q), m + 9)
    for k in range(m + 9):
        step = np.zeros(m + 9)
        step[k] = h
        fd = (f(x0 + step) - f(x0 - step)) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(J).max()), err_msg=mm.names[k])


def test_prediction_is_the_measurement_model(fanuc_measurement):
    q = random_poses(fanuc_measurement, 4, seed=8)
    errors = example_errors(fanuc_measurement)
    p, R, _, _ = fanuc_measurement.robot_terms(q, errors)
    expected = [
        (B_TRUE @ np.block([[R[i], p[i][:, None]], [np.zeros((1, 3)), 1]]) @ np.r_[T_TRUE, 1])[:3] for i in range(4)
    ]
    np.testing.assert_allclose(predict(fanuc_measurement, q, errors, B_TRUE, T_TRUE), expected, atol=1e-9)
    by_name = {e.name: v for e, v in zip(fanuc_measurement.errors, errors)}
    np.testing.assert_allclose(predict(fanuc_measurement, q, by_name, B_TRUE, T_TRUE), expected, atol=1e-9)


# ---------------------------------------------------------------- identification


def true_errors(mm, q, seed):
    """Random errors, zero where the data cannot identify them."""
    a = identifiability(mm, q, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE))
    rng = np.random.default_rng(seed)
    e = rng.normal(0.0, 0.1, mm.n_errors)
    keep = a.identifiable_mask()[: mm.n_errors]
    return np.where(keep, e, 0.0), keep


START_B = B_TRUE @ frame([0.5, -0.3, 0.8], [2.0, -1.5, 1.0])
START_T = T_TRUE + np.array([1.0, -2.0, 1.5])


@pytest.mark.parametrize("name", ["fanuc", "puma"])
def test_noise_free_identification_is_exact(name, request):
    mm = request.getfixturevalue(f"{name}_measurement")
    q = random_poses(mm, 60, seed=21)
    errors, keep = true_errors(mm, q, seed=22)
    data = simulate(mm, q, errors, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE))
    np.testing.assert_array_equal(data.measured, data.exact)
    result = identify(mm, q, data.measured, MeasurementSetup(base_frame=START_B, target=START_T))
    assert result.success
    assert set(result.fitted) == set(result.identifiability.identifiable)
    np.testing.assert_allclose(result.errors[keep], errors[keep], rtol=0, atol=1e-8)
    np.testing.assert_array_equal(result.errors[~keep], 0.0)
    np.testing.assert_allclose(result.base_frame, B_TRUE, rtol=0, atol=1e-8)
    np.testing.assert_allclose(result.target, T_TRUE, rtol=0, atol=1e-8)
    assert result.rms < 1e-9
    assert result.max_residual < 1e-8
    # the baseline: nominal geometry with B and t fitted leaves the errors' effect
    baseline = register(mm, q, data.measured, MeasurementSetup(base_frame=START_B, target=START_T))
    assert baseline.fitted == FRAME_UNKNOWNS
    np.testing.assert_array_equal(baseline.errors, 0.0)
    assert baseline.rms > 1e3 * max(result.rms, 1e-12)


def test_registration_of_a_nominal_robot_is_exact(fanuc_measurement):
    q = random_poses(fanuc_measurement, 20, seed=31)
    data = simulate(fanuc_measurement, q, None, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE))
    result = register(fanuc_measurement, q, data.measured, MeasurementSetup(base_frame=START_B, target=START_T))
    np.testing.assert_allclose(result.base_frame, B_TRUE, atol=1e-8)
    np.testing.assert_allclose(result.target, T_TRUE, atol=1e-8)
    assert result.rms < 1e-9


def test_noisy_identification_within_four_standard_errors(fanuc_measurement):
    q = random_poses(fanuc_measurement, 80, seed=41)
    errors, keep = true_errors(fanuc_measurement, q, seed=42)
    data = simulate(
        fanuc_measurement, q, errors, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE, noise_mm=0.01), seed=43
    )
    assert (data.measured - data.exact).std() == pytest.approx(0.01, rel=0.2)
    result = identify(fanuc_measurement, q, data.measured, MeasurementSetup(base_frame=START_B, target=START_T))
    m = fanuc_measurement.n_errors
    se = result.standard_errors[:m]
    assert np.all(se[keep] > 0)
    assert np.all(se[~keep] == 0)
    assert np.all(np.abs(result.errors[keep] - errors[keep]) < 4 * se[keep])
    np.testing.assert_array_less(np.abs(result.target - T_TRUE), 4 * result.standard_errors[m + 6 :])
    assert 0.005 < result.rms < 0.03  # about sqrt(3) * 0.01 mm per point
    assert result.standard_error("dq2") == se[fanuc_measurement.names.index("dq2")]


@pytest.mark.parametrize(
    ("loss", "method"), [("huber", "trf"), ("soft_l1", "trf"), ("cauchy", "trf"), ("linear", "lm")]
)
def test_losses_and_methods(fanuc_measurement, loss, method):
    q = random_poses(fanuc_measurement, 50, seed=51)
    errors, _keep = true_errors(fanuc_measurement, q, seed=52)
    data = simulate(fanuc_measurement, q, errors, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE))
    result = identify(
        fanuc_measurement,
        q,
        data.measured,
        MeasurementSetup(base_frame=START_B, target=START_T),
        options=FitOptions(loss=loss, method=method),
    )
    np.testing.assert_allclose(result.errors, errors, atol=1e-7)


def test_robust_loss_resists_an_outlier(fanuc_measurement):
    q = random_poses(fanuc_measurement, 60, seed=61)
    errors, _keep = true_errors(fanuc_measurement, q, seed=62)
    measured = simulate(
        fanuc_measurement, q, errors, MeasurementSetup(base_frame=B_TRUE, target=T_TRUE, noise_mm=0.005), seed=63
    ).measured.copy()
    measured[7] += [3.0, -2.0, 4.0]  # one gross error, mm
    plain = identify(fanuc_measurement, q, measured, MeasurementSetup(base_frame=START_B, target=START_T))
    robust = identify(
        fanuc_measurement,
        q,
        measured,
        MeasurementSetup(base_frame=START_B, target=START_T),
        options=FitOptions(loss="soft_l1", f_scale=0.02),
    )
    assert np.abs(robust.errors - errors).max() < 0.2 * np.abs(plain.errors - errors).max()


def test_bad_arguments(fanuc_measurement):
    q = random_poses(fanuc_measurement, 10, seed=1)
    with pytest.raises(KinerrError, match="loss"):
        identify(fanuc_measurement, q, np.zeros((10, 3)), options=FitOptions(loss="square"))
    with pytest.raises(KinerrError, match="lm"):
        identify(fanuc_measurement, q, np.zeros((10, 3)), options=FitOptions(loss="huber", method="lm"))
    with pytest.raises(KinerrError, match="unknown error"):
        simulate(fanuc_measurement, q, {"dl9": 1.0})
    with pytest.raises(KinerrError, match="limits"):
        random_poses(fanuc_measurement, 3, limits=[[0, 1]])


def test_random_poses_and_simulated_noise(fanuc_measurement):
    limits = np.array([[-160, 160], [-90, 90], [0, 10], [-5, 5], [-360, 360]], dtype=float)
    q = random_poses(fanuc_measurement, 500, limits=limits, seed=2)
    assert q.shape == (500, 5)
    assert np.all(q >= limits[:, 0])
    assert np.all(q <= limits[:, 1])
    default = random_poses(fanuc_measurement, 500, seed=2)
    assert np.all(np.abs(default) <= 180)
    assert np.abs(default).max() > 170
    np.testing.assert_array_equal(
        random_poses(fanuc_measurement, 5, seed=9), random_poses(fanuc_measurement, 5, seed=9)
    )
    a = simulate(fanuc_measurement, q[:5], None, MeasurementSetup(noise_mm=0.1), seed=3)
    b = simulate(fanuc_measurement, q[:5], None, MeasurementSetup(noise_mm=0.1), seed=3)
    np.testing.assert_array_equal(a.measured, b.measured)
    assert not np.array_equal(a.measured, a.exact)


# ---------------------------------------------------------------- pose (orientation) data

T_FRAME = frame([30.0, 10.0, -50.0], T_TRUE)  # target frame [R_t, t] in {n+1}
START_T_FRAME = T_FRAME @ frame([1.0, -0.5, 0.8], [1.0, -2.0, 1.5])


@pytest.mark.parametrize("name", ["fanuc", "puma"])
def test_pose_jacobian_matches_central_differences(name, request):
    from kinerr.analysis.calibration import corrected_target_frame, rotation_log

    mm = request.getfixturevalue(f"{name}_measurement")
    q = random_poses(mm, 5, seed=7)
    m = mm.n_errors
    errors = np.random.default_rng(1).normal(0.0, 0.3, m)
    correction = np.array([0.3, -0.2, 0.5, 2.0, -3.0, 1.5, 1.0, -2.0, 0.7])  # b and c
    J = measurement_jacobian(mm, q, errors, B_TRUE, T_FRAME, correction=correction, pose=True)
    assert J.shape == (6 * len(q), m + 12)
    x0 = np.concatenate([errors, correction[:6], T_TRUE, correction[6:]])

    def f(x):
        target = T_FRAME.copy()
        target[:3, 3] = x[m + 6 : m + 9]
        target = corrected_target_frame(target, x[m + 9 :])
        return predict(mm, q, x[:m], corrected_base_frame(B_TRUE, x[m : m + 6]), target, pose=True)

    R0 = np.transpose(f(x0)[:, :3, :3], (0, 2, 1))
    h = 1e-4
    for k in range(m + 12):
        step = np.zeros(m + 12)
        step[k] = h
        plus, minus = f(x0 + step), f(x0 - step)
        d_pos = (plus[:, :3, 3] - minus[:, :3, 3]) / (2 * h)
        d_rot = (rotation_log(R0 @ plus[:, :3, :3]) - rotation_log(R0 @ minus[:, :3, :3])) / (2 * h) / DEG
        fd = np.hstack([d_pos, d_rot]).reshape(-1)
        np.testing.assert_allclose(J[:, k], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(J).max()), err_msg=mm.pose_names[k])
    # the position rows are those of position data
    np.testing.assert_allclose(
        J.reshape(len(q), 6, -1)[:, :3, : m + 9].reshape(-1, m + 9),
        measurement_jacobian(mm, q, errors, B_TRUE, T_TRUE, correction=correction[:6]),
        atol=1e-12,
    )


def test_fanuc_pose_identifiability(fanuc_measurement):
    # Pose data add three unknowns, the target's rotation c, and identify them (rank 15 -> 18),
    # but no error: dq1, dq5, dl0, dl4 stay dependent. dq5 does NOT become identifiable: a
    # rotation about J5 (the y axis of {5}, along which the tool offset l4 lies) is a constant
    # change of the target frame, t -> Ry(dq5) t and R_t -> Ry(dq5) R_t, which the six target
    # unknowns absorb exactly, whatever the data (with R_t0 = I: dq5 = t_ry + the turn of t).
    # Likewise dq1 = B_rz, dl0 = B_tz, dl4 = t_y.
    q = random_poses(fanuc_measurement, 50, seed=11)
    target = np.eye(4)
    target[:3, 3] = T_TRUE
    a = identifiability(fanuc_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=target, pose=True))
    assert a.names[-12:] == POSE_FRAME_UNKNOWNS
    assert a.rank == 18
    assert set(a.identifiable) == {"dq2", "dq3", "dq4", "dl1", "dl2", "dl3"} | set(POSE_FRAME_UNKNOWNS)
    assert set(a.dependent) == {"dq1", "dq5", "dl0", "dl4"}
    assert a.dependent["dq5"] == pytest.approx(
        {"t_x": T_TRUE[2] * DEG, "t_z": -T_TRUE[0] * DEG, "t_ry": 1.0}, rel=1e-9, abs=1e-9
    )
    # what pose data do make identifiable: with the target at the flange origin (t = 0, on the
    # J5 axis) position data do not see dq5 at all (zero column), pose data do (through t_ry)
    position = identifiability(fanuc_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=[0, 0, 0]))
    pose = identifiability(fanuc_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=None, pose=True))
    assert position.zero == ("dq5",)
    assert pose.zero == ()
    assert pose.dependent["dq5"] == pytest.approx({"t_ry": 1.0}, abs=1e-9)


def test_puma_pose_data_see_the_wrist(puma_measurement):
    # The PUMA's flange frame origin is its wrist centre: with t = 0, position data see none of
    # the wrist's errors (dq4, dq5, dalpha4, dalpha5 are zero columns), pose data identify them.
    q = random_poses(puma_measurement, 50, seed=12)
    position = identifiability(puma_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=[0, 0, 0]))
    pose = identifiability(puma_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=None, pose=True))
    assert {"dq4", "dq5", "dalpha4", "dalpha5"} <= set(position.zero)
    assert {"dq4", "dq5", "dalpha4", "dalpha5"} <= set(pose.identifiable)
    assert pose.rank == 29
    assert position.rank == 20


@pytest.mark.parametrize("name", ["fanuc", "puma"])
@pytest.mark.parametrize("weighted", [False, True])
def test_noise_free_pose_identification_is_exact(name, weighted, request):
    mm = request.getfixturevalue(f"{name}_measurement")
    q = random_poses(mm, 40, seed=21)
    sigmas = {"sigma_mm": np.full(40, 0.01), "sigma_deg": 0.005} if weighted else {}
    a = identifiability(mm, q, MeasurementSetup(base_frame=B_TRUE, target=T_FRAME, pose=True, **sigmas))
    keep = a.identifiable_mask()[: mm.n_errors]
    errors = np.where(keep, np.random.default_rng(22).normal(0.0, 0.1, mm.n_errors), 0.0)
    data = simulate(mm, q, errors, MeasurementSetup(base_frame=B_TRUE, target=T_FRAME, pose=True))
    assert data.pose
    assert data.poses.shape == (40, 4, 4)
    result = identify(
        mm, q, data.poses, MeasurementSetup(base_frame=START_B, target=START_T_FRAME, pose=True, **sigmas)
    )
    assert result.success
    assert result.pose
    assert set(result.fitted) == set(a.identifiable)
    np.testing.assert_allclose(result.errors[keep], errors[keep], rtol=0, atol=1e-8)
    np.testing.assert_array_equal(result.errors[~keep], 0.0)
    np.testing.assert_allclose(result.base_frame, B_TRUE, atol=1e-8)
    np.testing.assert_allclose(result.target_frame, T_FRAME, atol=1e-8)
    assert result.rms < 1e-9
    assert result.rms_deg < 1e-9
    # the pair (positions, rotations) is the same data; registration is the baseline
    pair = identify(
        mm,
        q,
        (data.measured, data.measured_rotation),
        MeasurementSetup(base_frame=START_B, target=START_T_FRAME, pose=True, **sigmas),
    )
    np.testing.assert_allclose(pair.errors, result.errors, atol=1e-10)
    baseline = register(
        mm, q, data.poses, MeasurementSetup(base_frame=START_B, target=START_T_FRAME, pose=True, **sigmas)
    )
    assert baseline.fitted == POSE_FRAME_UNKNOWNS
    assert baseline.rms > 1e3 * max(result.rms, 1e-12)


def test_noisy_pose_identification_weighted(fanuc_measurement):
    q = random_poses(fanuc_measurement, 80, seed=41)
    sig = {"sigma_mm": 0.01, "sigma_deg": 0.005}
    a = identifiability(fanuc_measurement, q, MeasurementSetup(base_frame=B_TRUE, target=T_FRAME, pose=True, **sig))
    keep = a.identifiable_mask()[: fanuc_measurement.n_errors]
    errors = np.where(keep, np.random.default_rng(42).normal(0.0, 0.1, fanuc_measurement.n_errors), 0.0)
    data = simulate(
        fanuc_measurement,
        q,
        errors,
        MeasurementSetup(base_frame=B_TRUE, target=T_FRAME, noise_mm=0.01, pose=True, noise_deg=0.005),
        seed=43,
    )
    assert np.degrees(data.measured_rotation[0] @ data.exact_rotation[0].T).std() > 0
    result = identify(
        fanuc_measurement, q, data.poses, MeasurementSetup(base_frame=START_B, target=START_T_FRAME, pose=True, **sig)
    )
    se = result.standard_errors[: fanuc_measurement.n_errors]
    assert np.all(np.abs(result.errors[keep] - errors[keep]) < 4 * se[keep])
    assert result.orientation_residuals.std() == pytest.approx(0.005, rel=0.25)
    assert 0.005 < result.rms < 0.03
    assert 0.003 < result.rms_deg < 0.015


def test_pose_bad_arguments(fanuc_measurement):
    q = random_poses(fanuc_measurement, 4, seed=1)
    with pytest.raises(KinerrError, match="pose measurements"):
        identify(fanuc_measurement, q, np.zeros((4, 3)), MeasurementSetup(pose=True))
    with pytest.raises(KinerrError, match="sigma_mm"):
        identify(fanuc_measurement, q, np.zeros((4, 3)), MeasurementSetup(sigma_mm=[1.0, 2.0]))
    with pytest.raises(KinerrError, match="sigma_deg"):
        identify(fanuc_measurement, q, np.tile(np.eye(4), (4, 1, 1)), MeasurementSetup(pose=True, sigma_deg=-1.0))
    with pytest.raises(KinerrError, match="correction"):
        measurement_jacobian(fanuc_measurement, q, pose=True, correction=np.zeros(7))


@pytest.fixture(scope="module")
def fanuc_full_measurement(fanuc_full):
    return MeasurementModel(fanuc_full)


def test_jacobian_matches_central_differences_in_the_full_error_model(fanuc_full_measurement):
    """The third error model (six errors per link frame) as the other two are checked above."""
    mm = fanuc_full_measurement
    q = random_poses(mm, 4, seed=9)
    errors = np.random.default_rng(10).normal(0.0, 0.05, mm.n_errors)
    J = measurement_jacobian(mm, q, errors, B_TRUE, T_TRUE)
    m = mm.n_errors
    assert m == 5 + 36

    def f(e):
        return predict(mm, q, e, B_TRUE, T_TRUE).reshape(-1)

    h = 1e-4
    for k in range(m):
        step = np.zeros(m)
        step[k] = h
        fd = (f(errors + step) - f(errors - step)) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, rtol=0, atol=1e-6 * max(1.0, np.abs(J).max()), err_msg=mm.names[k])


def test_rpr_arm_dependencies_by_hand(tmp_path):
    """The RPR test chain (tests/helpers/analysis_fixtures.py), position data, a general target:

    * joint 1 turns about the base z: dq1 is a rotation of the instrument about z, dq1 = B_rz;
    * its origin (0, 0, h) shifts the rest along the base z, which joint 1 does not move: dh = B_tz;
    * joint 2 slides along x of {2}, and {2} is turned by pitch 90 deg, so that x of {2} is -z of {1}
      (= -z of {0}, joint 1 turning about z): its offset dq2 = -B_tz, and so is da, the x of {3}'s
      origin in {2};
    * joint 3's offset turns the target about joint 3's axis and dt moves it along the tool's z:
      both are changes of the target t in {n+1}.

    So no error of this chain can be identified from position data: the rank is that of B and t."""
    path = tmp_path / "rpr.toml"
    path.write_text(toml_text(RPR_ROBOT))
    mm = MeasurementModel(derive_model(load_robot(path)))
    a = identifiability(mm, random_poses(mm, 30, seed=11), MeasurementSetup(target=[10.0, 20.0, 30.0]))
    assert a.rank == 9
    assert set(a.identifiable) == set(FRAME_UNKNOWNS)
    dependent = a.dependent
    assert dependent["dq1"] == pytest.approx({"B_rz": 1.0})
    assert dependent["dh"] == pytest.approx({"B_tz": 1.0})
    assert dependent["dq2"] == pytest.approx({"B_tz": -1.0})
    assert dependent["da"] == pytest.approx({"B_tz": -1.0})
    assert set(dependent["dq3"]) <= {"t_x", "t_y", "t_z"}
    assert set(dependent["dt"]) <= {"t_x", "t_y", "t_z"}
    # dt moves the target along the tool's z, turned by roll 10 deg about x: (0, sin 10, cos 10)
    assert dependent["dt"] == pytest.approx({"t_y": np.sin(np.radians(10)), "t_z": np.cos(np.radians(10))})
