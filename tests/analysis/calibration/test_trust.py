"""Checks before anything is called identified (issue 21, item 1): statuses, plausibility,
identifiability at the solution, warnings, and the model selection by cross-validation."""

import itertools

import numpy as np
import pytest

from kinerr.analysis.calibration import (
    STATUSES,
    CalibrationOptions,
    MeasurementModel,
    MeasurementSetup,
    Plausibility,
    calibrate,
    identifiability,
    measurements_csv,
    measurements_from_csv_text,
    pose_limits,
    random_frames,
    random_poses,
    simulate,
    start_identifiability,
)
from kinerr.analysis.calibration.selection import candidates
from kinerr.errors import KinerrError
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

#: The PUMA's errors of the issue's walk-through (kinerr simulate-measurements' example errors).
PUMA_ERRORS = {
    "dq1": 0.02,
    "dq2": -0.015,
    "dq3": 0.01,
    "dq4": 0.03,
    "dq5": -0.02,
    "dq6": 0.01,
    "dd1": 0.05,
    "da2": 0.1,
    "dalpha2": 0.01,
    "dd3": -0.05,
    "da3": 0.03,
    "dalpha3": -0.01,
    "dd4": 0.08,
    "dalpha4": 0.015,
}
ON_AXIS = np.array([0.0, 0.0, 100.0])  # a tracker target on the flange axis, mm in {n+1}


@pytest.fixture(scope="module")
def puma():
    return MeasurementModel(derive_model(load_robot("puma-560", error_model="dh")))


def as_data(mm, q, measured, scale=1.0):
    """Measurements through the CSV text, as the workflow reads them (positions times ``scale``)."""
    return measurements_from_csv_text(measurements_csv(q, np.asarray(measured) * scale), mm.model.robot, "<sim>")


def on_axis_data(mm, seed=2, poses=50, noise=0.01):
    q = random_poses(mm, poses, pose_limits(mm.model.robot), seed=seed)
    B, _ = random_frames(seed + 1)
    errors = mm.error_vector(PUMA_ERRORS)
    data = simulate(mm, q, errors, MeasurementSetup(base_frame=B, target=ON_AXIS, noise_mm=noise), seed=seed + 2)
    return q, B, errors, as_data(mm, q, data.measured)


DEFAULT_PLAUSIBILITY = Plausibility()


def assert_nothing_implausible_identified(run, plausibility=DEFAULT_PLAUSIBILITY):
    """No identified error with a standard error beyond its plausible size; a value beyond it is flagged."""
    flagged = {w.code: w.message for w in run.warnings}.get("beyond-plausible", "")
    for row in run.error_rows():
        assert row["status"] in STATUSES
        if row["status"] == "identified":
            scale = plausibility.scale(row["name"], row["unit"])[0]
            assert row["std"] <= scale, row
            if abs(row["value"]) > scale:
                assert "beyond its plausible size" in row["reason"], row
                assert row["name"] in flagged, row


# ---------------------------------------------------------------- the PUMA, target free on the flange axis


@pytest.mark.parametrize("seed", [2, 3])
def test_puma_free_target_on_the_flange_axis_is_not_called_identified(puma, seed):
    _, _, _, data = on_axis_data(puma, seed)
    run = calibrate(puma, data, options=CalibrationOptions(select="none"))
    assert_nothing_implausible_identified(run)
    rows = {r["name"]: r for r in run.error_rows()}
    poorly = [name for name, r in rows.items() if r["status"] == "poorly identified"]
    assert poorly  # the wrist errors that the target on the axis cannot pin down (dq5, dalpha5, ...)
    for name in poorly:
        assert "held at 0" in rows[name]["reason"]
        assert "plausible size" in rows[name]["reason"]
        assert rows[name]["value"] == 0.0
        assert rows[name]["std"] is None
    codes = {w.code: w.message for w in run.warnings}
    assert "target-near-last-axis" in codes
    assert "mm in {n+1}" in codes["target-near-last-axis"]
    assert "100" in codes["target-near-last-axis"]
    assert "poorly-identified" in codes
    assert abs(run.calibration.target[2] - 100.0) < 1.0  # no longer the -12 mm of an absorbed wrist error
    assert run.to_dict()["warnings"] == [w.to_dict() for w in run.warnings]


def test_puma_with_the_target_held_is_within_four_standard_errors(puma):
    q, B, errors, data = on_axis_data(puma, 2)
    run = calibrate(
        puma, data, setup=MeasurementSetup.with_known(target=ON_AXIS), options=CalibrationOptions(select="none")
    )
    c = run.calibration
    assert not run.poorly_identified
    assert "target-near-last-axis" not in {w.code for w in run.warnings}
    rows = {r["name"]: r for r in run.error_rows()}
    assert rows["dq6"]["status"] == "not observed"  # rotation about the axis through the point
    analysis = identifiability(puma, q, MeasurementSetup(base_frame=B, target=ON_AXIS, target_known=True))
    keep = analysis.identifiable_mask()[: puma.n_errors]
    fitted = np.array([name in c.fitted for name in c.names[: puma.n_errors]])
    np.testing.assert_array_equal(fitted, keep)
    # dependent errors are 0 in the fit; compare the errors whose truth is not absorbed elsewhere
    for k in np.flatnonzero(keep):
        if puma.names[k] in ("dd2",):  # dd2 carries dd3's -0.05 (their columns are equal)
            continue
        assert abs(c.errors[k] - errors[k]) <= 4 * c.standard_errors[k], puma.names[k]


def test_statuses_on_clean_data_are_identified_fixed_or_not_observed(puma):
    q = random_poses(puma, 60, pose_limits(puma.model.robot), seed=7)
    B, t = random_frames(8)
    data = simulate(
        puma, q, puma.error_vector(PUMA_ERRORS), MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=9
    )
    run = calibrate(puma, as_data(puma, q, data.measured), options=CalibrationOptions(select="none"))
    assert {r["status"] for r in run.error_rows()} <= {"identified", "fixed", "not observed"}
    assert run.warnings == ()


def test_plausible_scale_is_the_users_and_the_tolerances(puma):
    # a true da2 of 3 mm, well determined: identified with the default 10 mm; beyond a plausible
    # size of 1 mm it is kept and flagged (row and warning); an error whose standard error exceeds
    # the plausible size is held; a tolerance in the robot file wins over the scale
    q = random_poses(puma, 60, pose_limits(puma.model.robot), seed=7)
    B, t = random_frames(8)
    errors = puma.error_vector(PUMA_ERRORS | {"da2": 3.0})
    data = as_data(
        puma, q, simulate(puma, q, errors, MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=9).measured
    )
    run = calibrate(puma, data, options=CalibrationOptions(select="none"))
    rows = {r["name"]: r for r in run.error_rows()}
    assert rows["da2"]["status"] == "identified"
    assert rows["da2"]["value"] == pytest.approx(3.0, abs=0.01)
    assert rows["da2"]["reason"] == ""
    assert "beyond-plausible" not in {w.code for w in run.warnings}
    run = calibrate(puma, data, options=CalibrationOptions(plausibility=Plausibility(mm=1.0), select="none"))
    rows = {r["name"]: r for r in run.error_rows()}
    assert rows["da2"]["status"] == "identified"
    assert "beyond its plausible size 1 mm" in rows["da2"]["reason"]
    assert "da2 = 3" in {w.code: w.message for w in run.warnings}["beyond-plausible"]
    assert_nothing_implausible_identified(run, Plausibility(mm=1.0))
    stds = {
        r["name"]: r["std"]
        for r in calibrate(puma, data, options=CalibrationOptions(select="none")).error_rows()
        if r["std"]
    }
    tight = min(stds.values()) * 0.999  # below every standard error but the smallest
    name = min(stds, key=stds.get)
    run = calibrate(
        puma, data, options=CalibrationOptions(plausibility=Plausibility(deg=tight, mm=tight), select="none")
    )
    rows = {r["name"]: r for r in run.error_rows()}
    assert rows[name]["status"] == "poorly identified", rows[name]
    assert "its standard error is larger than its plausible size" in rows[name]["reason"]
    assert_nothing_implausible_identified(run, Plausibility(deg=tight, mm=tight))
    tolerance = Plausibility(deg=tight, mm=tight, tolerances=((name, 5.0),))
    assert tolerance.scale(name, rows[name]["unit"]) == (5.0, "its tolerance in the robot file")


@pytest.mark.parametrize(("field", "value"), [("deg", 0), ("deg", -1), ("mm", float("nan")), ("mm", "x")])
def test_plausibility_bad_input(field, value):
    with pytest.raises(KinerrError, match=f"plausible_{field}"):
        Plausibility(**{field: value})


def test_select_bad_input(puma):
    _, _, _, data = on_axis_data(puma, 2, poses=20)
    with pytest.raises(KinerrError, match="select"):
        calibrate(puma, data, options=CalibrationOptions(select="aic"))
    with pytest.raises(KinerrError, match="fewer than the 5 folds"):
        calibrate(puma, data.subset(range(4)), options=CalibrationOptions(select="cv"))


# ---------------------------------------------------------------- warnings


def test_metres_data_warn_about_the_units(puma):
    q = random_poses(puma, 40, pose_limits(puma.model.robot), seed=3)
    B, t = random_frames(4)
    measured = simulate(puma, q, puma.error_vector(PUMA_ERRORS), MeasurementSetup(base_frame=B, target=t)).measured
    run = calibrate(puma, as_data(puma, q, measured, scale=1e-3), options=CalibrationOptions(select="none"))
    units = [w for w in run.warnings if w.code == "units-suspected"]
    assert len(units) == 1
    assert "the measurements look like metres; give --units m" in units[0].message
    assert_nothing_implausible_identified(run)
    # the same data in mm: no such warning
    run = calibrate(puma, as_data(puma, q, measured), options=CalibrationOptions(select="none"))
    assert "units-suspected" not in {w.code for w in run.warnings}


def test_holdout_from_another_frame_is_warned_about(puma):
    q = random_poses(puma, 40, pose_limits(puma.model.robot), seed=3)
    other = random_poses(puma, 10, pose_limits(puma.model.robot), seed=13)
    B, t = random_frames(4)
    B2, _ = random_frames(14)
    errors = puma.error_vector(PUMA_ERRORS)
    fit = as_data(
        puma, q, simulate(puma, q, errors, MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=9).measured
    )
    held = as_data(puma, other, simulate(puma, other, errors, MeasurementSetup(base_frame=B2, target=t)).measured)
    run = calibrate(puma, fit, held, options=CalibrationOptions(select="none"))
    codes = {w.code: w.message for w in run.warnings}
    assert "the held-out data do not share the fitted instrument frame or target" in codes["holdout-mismatch"]
    good = as_data(puma, other, simulate(puma, other, errors, MeasurementSetup(base_frame=B, target=t)).measured)
    assert "holdout-mismatch" not in {
        w.code for w in calibrate(puma, fit, good, options=CalibrationOptions(select="none")).warnings
    }


def test_holdout_worse_than_registration_is_warned_about():
    from kinerr.analysis.calibration.trust import holdout_warnings

    rms = {"fit_before": 1.0, "fit_after": 0.1, "holdout_before": 0.5, "holdout_after": 0.6}
    (w,) = holdout_warnings(rms)
    assert w.code == "holdout-worse"
    assert w.message.startswith("these data do not support this model")
    assert holdout_warnings(rms | {"holdout_after": 0.2}) == []
    assert holdout_warnings(rms | {"holdout_after": None}) == []


# ---------------------------------------------------------------- identifiability: the same start as calibrate


def test_identifiability_of_a_measurement_file_agrees_with_calibrate(puma):
    _, _, _, data = on_axis_data(puma, 2)
    analysis, at = start_identifiability(puma, data)
    run = calibrate(puma, data, options=CalibrationOptions(select="none"))
    assert analysis.rank == run.calibration.identifiability.rank == run.to_dict()["rank"]
    assert analysis.condition_number == pytest.approx(run.to_dict()["condition_number"], rel=1e-9)
    assert np.linalg.norm(at.start_frames()[1] - ON_AXIS) < 1.0  # the registration's target
    assert run.to_dict()["rank_at_solution"] == run.solution.rank


# ---------------------------------------------------------------- model selection by cross-validation


def half_zero_case(mm, seed, poses, noise, scale=0.03):
    """Half of the identifiable errors exactly 0, the others N(0, scale); 200 held-out poses."""
    limits = pose_limits(mm.model.robot)
    q, q_held = random_poses(mm, poses, limits, seed=seed), random_poses(mm, 200, limits, seed=seed + 100)
    B, t = random_frames(seed + 1)
    keep = identifiability(mm, q, MeasurementSetup(base_frame=B, target=t)).identifiable_mask()[: mm.n_errors]
    errors = np.where(keep, np.random.default_rng(seed + 2).normal(0.0, scale, mm.n_errors), 0.0)
    errors[np.flatnonzero(keep)[::2]] = 0.0
    setup = MeasurementSetup(base_frame=B, target=t, noise_mm=noise)
    fit = as_data(mm, q, simulate(mm, q, errors, setup, seed=seed + 3).measured)
    held = as_data(mm, q_held, simulate(mm, q_held, errors, setup, seed=seed + 4).measured)
    return fit, held


@pytest.mark.parametrize("seed", [2, 3])
def test_cv_selection_does_not_overfit_few_data(puma, seed):
    # 20 poses (60 equations) for 26 unknowns, the errors of the size of the noise
    fit, held = half_zero_case(puma, seed, 20, 0.1)
    default = calibrate(puma, fit, held)
    unselected = calibrate(puma, fit, held, options=CalibrationOptions(select="none"))
    assert default.selection["method"] == "cv"
    assert unselected.selection is None
    registration_only = default.rms_mm["holdout_before"]
    assert default.rms_mm["holdout_after"] <= registration_only
    assert default.rms_mm["holdout_after"] < unselected.rms_mm["holdout_after"]
    chosen = default.selection["errors"]
    rows = {r["name"]: r for r in default.error_rows()}
    for name in default.not_selected:
        assert name not in chosen
        assert rows[name]["status"] == "fixed"
        assert "cross-validation" in rows[name]["reason"]
    names = [cand["name"] for cand in default.selection["candidates"]]
    assert names[0] == "registration only"
    assert default.selection["chosen"] in names
    assert all(cand["cv_rms_mm"] > 0 for cand in default.selection["candidates"])


def test_cv_selection_with_ample_data_chooses_the_full_set(puma):
    fit, held = half_zero_case(puma, 2, 300, 0.01)
    run = calibrate(puma, fit, held)
    assert run.selection["chosen"] == "plausible set"
    assert run.not_selected == ()
    fitted = [name for name in run.calibration.fitted if name in puma.names[: puma.n_errors]]
    assert sorted(run.selection["errors"]) == sorted(fitted)


def test_candidates_are_nested_and_start_with_registration():
    out = candidates(["a", "b", "c", "d", "e", "f", "g", "h"], ["a", "b", "c", "d", "e", "f", "g"], list("abcdefgh"))
    assert out[0] == ("registration only", None)
    sets = [set(errors or ()) for _, errors in out]
    assert all(a <= b for a, b in itertools.pairwise(sets))
    assert out[-2][0] == "plausible set"
    assert out[-1][0] == "every identifiable error"


def test_errors_left_out_by_the_selection_are_not_called_poorly_identified(puma):
    # a robot without errors: cross-validation keeps registration only; the errors it leaves out
    # are "fixed" (not chosen), never "poorly identified", and no poorly-identified warning names them
    q = random_poses(puma, 60, pose_limits(puma.model.robot), seed=11)
    B, t = random_frames(12)
    zero = np.zeros(puma.n_errors)
    data = as_data(
        puma, q, simulate(puma, q, zero, MeasurementSetup(base_frame=B, target=t, noise_mm=0.01), seed=13).measured
    )
    run = calibrate(puma, data)
    assert run.selection["chosen"] == "registration only"
    assert run.not_selected
    assert run.poorly_identified == ()
    assert "poorly-identified" not in {w.code for w in run.warnings}
    statuses = {r["name"]: r["status"] for r in run.error_rows()}
    assert {statuses[name] for name in run.not_selected} == {"fixed"}
