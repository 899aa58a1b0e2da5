"""Pose data: the orientation residuals (RMS and largest angle, deg) of ``calibrate``
before and after, fit and held-out (issue 21, item 2)."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinerr.analysis.calibration import calibrate, measurement_model, predict, read_measurements, split
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.output.calibration_report import calibration_result_dict, calibration_result_from_dict
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

SETS = ("fit_before", "fit_after", "holdout_before", "holdout_after")


@pytest.fixture(scope="module")
def puma():
    return measurement_model(derive_model(load_robot("puma-560")))


def simulated(folder, *options, pose=True):
    csv = folder / "m.csv"
    argv = ["simulate-measurements", "puma-560", "--poses", "50", "--seed", "4", *options, "-o", str(csv)]
    assert main([*argv, *(["--pose"] if pose else [])]) == 0
    return read_measurements(csv, load_robot("puma-560"))


@pytest.fixture(scope="module")
def noise_free(puma, tmp_path_factory):
    data = simulated(tmp_path_factory.mktemp("pose"), "--noise", "0", "--noise-deg", "0")
    fit, holdout = split(data, 0.2, 1)
    return calibrate(puma, fit, holdout)


def scipy_angles(mm, data, fit, errors):
    """The angles (deg) between the measured and the predicted orientations, by scipy."""
    predicted = predict(mm, data.q, errors, fit.base_frame, fit.target_frame, pose=True)
    measured = Rotation.from_rotvec(np.asarray(data.rotation), degrees=True)
    return (Rotation.from_matrix(predicted[:, :3, :3]).inv() * measured).magnitude() * 180 / np.pi


def test_noise_free_pose_data_after_calibration_below_1e6_deg(noise_free):
    run = noise_free
    assert set(run.rms_deg) == set(run.max_deg) == set(run.rms_mm) == set(SETS)
    assert run.rms_deg["fit_after"] < 1e-6
    assert run.rms_deg["holdout_after"] < 1e-6
    assert run.max_deg["fit_after"] < 1e-6
    assert run.max_deg["holdout_after"] < 1e-6
    # the robot's example errors tilt the flange: registration alone cannot absorb them
    assert run.rms_deg["fit_before"] > 1e-3
    assert run.rms_deg["holdout_before"] > 1e-3
    for k in SETS:
        assert run.max_deg[k] >= run.rms_deg[k]
    assert run.rms_deg["fit_after"] == pytest.approx(run.calibration.rms_deg, rel=1e-6, abs=1e-9)
    assert "orientation residual" in run._repr_html_()
    data = run.to_dict()
    assert data["rms_deg"] == run.rms_deg
    assert data["max_deg"] == run.max_deg


def test_angles_are_those_of_scipy(puma, tmp_path):
    data = simulated(tmp_path, "--noise", "0.01", "--noise-deg", "0.02")
    fit, holdout = split(data, 0.25, 2)
    run = calibrate(puma, fit, holdout)
    zero = np.zeros(len(run.calibration.errors))
    for part, rows in (("fit", fit), ("holdout", holdout)):
        for when, frame, errors in (
            ("before", run.registration, zero),
            ("after", run.calibration, run.calibration.errors),
        ):
            angles = scipy_angles(puma, rows, frame, errors)
            assert run.rms_deg[f"{part}_{when}"] == pytest.approx(np.sqrt(np.mean(angles**2)), rel=1e-9)
            assert run.max_deg[f"{part}_{when}"] == pytest.approx(angles.max(), rel=1e-9)
    # at the noise floor after calibration: 0.02 deg per component, sqrt(3) times that in angle
    assert run.rms_deg["fit_after"] == pytest.approx(0.02 * np.sqrt(3), rel=0.3)


def test_position_data_have_no_orientation_residuals(puma, tmp_path):
    data = simulated(tmp_path, "--noise", "0.01", pose=False)
    run = calibrate(puma, *split(data, 0.2, 1))
    assert run.rms_deg is None
    assert run.max_deg is None
    assert "rms_deg" not in run.to_dict()
    assert "max_deg" not in run.to_dict()
    saved = calibration_result_dict(run, puma)
    saved["rms_deg"] = dict(run.rms_mm)
    with pytest.raises(KinerrError, match="rms_deg: unknown field for position data"):
        calibration_result_from_dict(saved)


def test_saved_result_checks_the_orientation_summaries(noise_free, puma):
    saved = calibration_result_dict(noise_free, puma)
    assert calibration_result_from_dict(json.loads(json.dumps(saved)))["rms_deg"] == noise_free.rms_deg
    wrong = json.loads(json.dumps(saved))
    wrong["max_deg"]["fit_before"] *= 2
    with pytest.raises(KinerrError, match=r"max_deg\.fit_before: .* deg is not that of orientation_residuals"):
        calibration_result_from_dict(wrong)
    older = json.loads(json.dumps(saved))
    del older["rms_deg"], older["max_deg"]
    assert "rms_deg" not in calibration_result_from_dict(older)  # files of an earlier kinerr still load
    half = json.loads(json.dumps(saved))
    del half["max_deg"]
    with pytest.raises(KinerrError, match="max_deg: missing"):
        calibration_result_from_dict(half)
