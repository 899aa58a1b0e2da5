"""The calibration commands end to end: simulate-measurements -> plan-poses ->
identifiability -> calibrate -> analyze the calibrated file, the JSON contract,
and every bad input with its message (one line, exit 2, nothing written)."""

import json
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import fails, run

from kinerr.analysis.calibration import measurement_model, predict, read_measurements
from kinerr.cli import main
from kinerr.numeric import analyze, example_inputs
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

FANUC = "fanuc-lr-mate-100ib"


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    csv = folder / "fanuc.csv"
    assert (
        main(["simulate-measurements", FANUC, "--poses", "60", "--seed", "3", "--noise", "0.01", "-o", str(csv)]) == 0
    )
    return csv, json.loads(csv.with_suffix(".truth.json").read_text())


def test_simulated_measurements_are_the_real_robot_seen_by_the_instrument(simulated):
    csv, truth = simulated
    robot = load_robot(FANUC)
    data = read_measurements(csv, robot)
    assert len(data) == truth["poses"] == 60
    assert truth["noise_mm"] == 0.01
    inputs = example_inputs(robot)
    expected = {f"dq{i}": v for i, v in enumerate(inputs.dq, start=1)} | dict(inputs.errors)
    assert truth["errors"] == pytest.approx(expected, abs=0)
    B = np.array(truth["base_frame"])
    np.testing.assert_allclose(B[:3, :3].T @ B[:3, :3], np.eye(3), atol=1e-12)
    exact = predict(measurement_model(derive_model(robot)), data.q, truth["errors"], B, truth["target"])
    residual = data.position - exact
    assert 0.005 < residual.std() < 0.02  # the noise, 0.01 mm per coordinate
    limits = robot.joint_limits
    assert np.all(data.q >= limits[:, 0])
    assert np.all(data.q <= limits[:, 1])


def test_calibrate_json_contract_and_the_truth(simulated, capsys):
    csv, truth = simulated
    status, out, err = run(capsys, "calibrate", FANUC, csv, "--holdout", "0.2", "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert set(data) == {
        "robot",
        "error_model",
        "measurement",
        "poses",
        "errors",
        "base_frame",
        "target",
        "rank",
        "parameters",
        "condition_number",
        "rms_mm",
        "max_mm",
        "outliers",
        "rank_at_solution",
        "condition_number_at_solution",
        "plausible",
        "selection",
        "warnings",
    }
    assert data["selection"]["method"] == "cv"
    assert data["selection"]["chosen"] == "plausible set"
    assert {w["code"] for w in data["warnings"]} <= {"beyond-plausible"}  # its example errors exceed its tolerances
    assert data["rank_at_solution"] == 15
    assert data["robot"] == FANUC
    assert data["measurement"] == "position"
    assert data["poses"] == {"fit": 48, "holdout": 12}
    assert data["parameters"] == 10 + 9
    assert data["rank"] == 15
    assert set(data["rms_mm"]) == set(data["max_mm"]) == {"fit_before", "fit_after", "holdout_before", "holdout_after"}
    fixed = {name for name, e in data["errors"].items() if e["status"] == "fixed"}
    assert fixed == {"dq1", "dq5", "dl0", "dl4"}
    for name, e in data["errors"].items():
        assert set(e) == {"value", "std", "status", "reason"}
        if e["status"] == "fixed":
            assert e["value"] == 0.0
            assert e["std"] is None
            assert "depends on others" in e["reason"]
        else:
            assert abs(e["value"] - truth["errors"][name]) < 4 * e["std"], name
    noise_rms = 0.01 * np.sqrt(3)  # RMS distance of the noise
    assert data["rms_mm"]["holdout_after"] < 1.5 * noise_rms
    assert data["rms_mm"]["holdout_before"] > 10 * data["rms_mm"]["holdout_after"]
    assert data["outliers"] == []
    np.testing.assert_allclose(data["base_frame"], truth["base_frame"], atol=0.5)


def test_calibrated_robot_file_reproduces_the_real_positions(tmp_path, capsys):
    """CLI round trip without noise: the calibrated file's analyze gives the simulated real positions."""
    csv = tmp_path / "m.csv"
    assert (
        main(["simulate-measurements", FANUC, "--poses", "40", "--seed", "5", "--target", "0,0,0", "-o", str(csv)]) == 0
    )
    truth = json.loads(csv.with_suffix(".truth.json").read_text())
    calibrated = tmp_path / "calibrated.toml"
    status, out, err = run(capsys, "calibrate", FANUC, csv, "-o", calibrated)
    assert status == 0, err
    text = calibrated.read_text()
    assert text.startswith("# Calibrated by kinerr calibrate from m.csv (SHA-256 ")
    robot = load_robot(calibrated)
    assert robot.calibration is not None
    assert robot.calibration.measurements == "m.csv"
    model = derive_model(robot)
    B = np.array(robot.calibration.base_frame)
    t = np.array(robot.calibration.target)  # absorbs dl4 (and dq5), which the data cannot tell from it
    original = load_robot(FANUC)
    q = read_measurements(csv, original).q
    for k in range(0, 40, 7):
        inputs = example_inputs(robot)
        real = analyze(model, type(inputs)(**{**inputs.__dict__, "q": tuple(q[k])})).real
        target = np.ravel(real["position"]) + np.asarray(real["rotation"]) @ t
        measured = read_measurements(csv, original).position[k]
        # the identified geometry, seen through the identified instrument frame, is where the point was measured
        np.testing.assert_allclose(B[:3, :3] @ target + B[:3, 3], measured, atol=1e-6)
    # the identifiable errors are the truth's; the rest are 0 in the file
    for name, value in dict(robot.example.errors).items():
        if name in ("dl0", "dl4"):
            assert value == 0.0
        else:
            assert value == pytest.approx(truth["errors"][name], abs=1e-7)
    status, out, _ = run(capsys, "analyze", calibrated)
    assert status == 0
    assert "position" in out


def test_plan_poses_beats_random_and_feeds_identifiability(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    status, out, err = run(
        capsys,
        "plan-poses",
        FANUC,
        "--count",
        "20",
        "--candidates",
        "500",
        "--seed",
        "1",
        "--format",
        "json",
        "-o",
        poses,
    )
    assert status == 0, err
    plan = json.loads(out)
    assert plan["planned"] > plan["random"]
    assert len(plan["poses"]) == 20
    status, out, err = run(capsys, "identifiability", FANUC, poses, "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert data["poses"] == 20
    assert data["rank"] == 15
    dependent = {d["name"]: d["combination"] for d in data["unidentifiable"]}
    assert set(dependent) == {"dq1", "dq5", "dl0", "dl4"}
    assert dependent["dl0"] == pytest.approx({"B_tz": 1.0})
    assert dependent["dq1"] == pytest.approx({"B_rz": 1.0})
    status, out, _ = run(capsys, "identifiability", FANUC)
    assert status == 0
    assert "depends on others" in out
    assert "rank 15" in out


def _csv(tmp_path, text, name="m.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


HEADER = "q1,q2,q3,q4,q5,x,y,z\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("q1,q2,q3,q4,x,y,z\n1,2,3,4,5,6,7\n", "missing columns q5"),
        (HEADER.replace("\n", ",w\n") + "1,2,3,4,5,6,7,8,9\n", "unknown column 'w'"),
        (HEADER + "1,2,3,4,5,6,7,abc\n", "line 2, column z: 'abc' is not a number"),
        (HEADER + "1,2,3,4,5,6,7,nan\n", "line 2, column z: 'nan' is not a finite number"),
        (HEADER + "1,2,3,4,5,6,7\n", "line 2: expected 8 cells, got 7"),
        (HEADER, "has a header but no measurements"),
        ("q1,q2,q3,q4,q5,x,y,z,rx\n1,2,3,4,5,6,7,8,9\n", "missing columns ry, rz"),
        (HEADER + "".join(f"{k},2,3,4,5,6,7,8\n" for k in range(3)), "need at least 6 poses"),
        (HEADER + "".join("1,2,3,4,5,6,7,8\n" for _ in range(10)), "every pose of the fit set is the same"),
    ],
)
def test_calibrate_bad_measurements(tmp_path, capsys, text, message):
    path = _csv(tmp_path, text)
    out = tmp_path / "c.toml"
    fails(capsys, "calibrate", FANUC, path, "-o", out, message=message)
    assert not out.exists()


def test_calibration_commands_bad_arguments(tmp_path, capsys, simulated):
    csv, _ = simulated
    fails(capsys, "calibrate", FANUC, tmp_path / "none.csv", message="measurement file")
    fails(capsys, "calibrate", FANUC, csv, "--holdout", "1.5", message="--holdout: expected a fraction")
    fails(capsys, "calibrate", FANUC, csv, "-o", tmp_path, message="it is a folder")
    fails(capsys, "calibrate", FANUC, csv, "-o", tmp_path / "x.txt", message="give the path of a .toml robot file")
    fails(capsys, "calibrate", FANUC, csv, "--f-scale", "-1", message="--f-scale")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "0", message="--poses: expected a whole number from 1")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "5", "--noise", "-1", message="--noise")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "5", "--seed", "-1", message="--seed")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "5", "--target", "1,2", message="--target: expected 3")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "5", "-o", tmp_path / "x.txt", message=".csv file")
    fails(capsys, "plan-poses", FANUC, "--count", "5", "--candidates", "3", message="smaller than --count")
    fails(capsys, "plan-poses", FANUC, "--count", "2", "--candidates", "100", message="at least")
    fails(capsys, "identifiability", FANUC, tmp_path / "none.csv", message="poses file")
    fails(capsys, "calibrate", FANUC, "/dev/zero", message="not a regular file")
    fails(capsys, "compensate", FANUC, "--csv", "/dev/zero", message="not a regular file")
    fails(capsys, "simulate-measurements", FANUC, "--poses", "5", "--noise", "1e308", message="from 0 to 1000 mm")
    fails(
        capsys, "simulate-measurements", FANUC, "--poses", "5", "--target", "1e308,0,0", message="beyond the 1e+06 mm"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_simulate_prints_csv_without_output(capsys):
    status, out, _ = run(capsys, "simulate-measurements", FANUC, "--poses", "3", "--seed", "1")
    assert status == 0
    lines = out.splitlines()
    assert lines[0] == "q1,q2,q3,q4,q5,x,y,z"
    assert len(lines) == 4
    assert Path("fanuc.truth.json").exists() is False


def test_pose_data_round_trip(tmp_path, capsys):
    csv = tmp_path / "pose.csv"
    argv = ["simulate-measurements", "puma-560", "--errors", "dh", "--poses", "60", "--seed", "2", "--pose"]
    assert main([*argv, "-o", str(csv)]) == 0
    truth = csv.with_suffix(".truth.json")
    said = f"wrote {csv} (60 simulated poses)\nwrote {truth} (the truth: the errors and the setup that made them)\n"
    assert capsys.readouterr().out == said
    assert csv.read_text().splitlines()[0] == "q1,q2,q3,q4,q5,q6,x,y,z,rx,ry,rz"
    truth = json.loads(csv.with_suffix(".truth.json").read_text())
    status, out, err = run(capsys, "calibrate", "puma-560", csv, "--errors", "dh", "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert data["measurement"] == "pose"
    assert data["parameters"] == 24 + 12
    # the target frame absorbs the errors it cannot be told from (dq6 and the like: hundredths of a degree)
    assert np.array(data["target_rotation"]) == pytest.approx(np.array(truth["target_rotation"]), abs=1e-3)
    assert data["rms_mm"]["fit_after"] < 1e-6
    # POSES.csv right after ROBOT: argparse gives optional positionals their values before the options
    status, out, _ = run(capsys, "identifiability", "puma-560", csv, "--errors", "dh", "--pose", "--format", "json")
    assert status == 0
    assert json.loads(out)["rank"] == data["rank"]


def test_prior_uses_the_tolerances(tmp_path, capsys):
    """Errors drawn within the FANUC's tolerances (+-0.05 deg, +-0.1 mm): the MAP fit agrees with the truth
    and its standard errors are no larger than those of the plain fit."""
    csv = tmp_path / "m.csv"
    errors = ["--dq", "0.02,0.03,-0.01,0.02,0.01", "--param", "dl1=0.05", "--param", "dl2=-0.04", "--param", "dl3=0.06"]
    assert (
        main(
            ["simulate-measurements", FANUC, "--poses", "30", "--seed", "4", "--noise", "0.02", *errors, "-o", str(csv)]
        )
        == 0
    )
    truth = json.loads(csv.with_suffix(".truth.json").read_text())
    capsys.readouterr()  # simulate-measurements' "wrote" line
    status, out, err = run(capsys, "calibrate", FANUC, csv, "--prior", "--format", "json")
    assert status == 0, err
    with_prior = json.loads(out)
    _, out, _ = run(capsys, "calibrate", FANUC, csv, "--format", "json")
    plain = json.loads(out)
    # the prior pulls towards 0 and narrows the standard errors, a little, with these well-determined errors
    for name, e in with_prior["errors"].items():
        if e["status"] == "identified":
            assert e["std"] <= plain["errors"][name]["std"] * (1 + 1e-9)
            assert abs(e["value"] - truth["errors"][name]) < 4 * e["std"]
    puma = tmp_path / "puma.csv"
    assert main(["simulate-measurements", "puma-560", "--poses", "20", "--seed", "1", "-o", str(puma)]) == 0
    fails(capsys, "calibrate", "puma-560", puma, "--prior", message="has no [tolerances]")


def test_compensate_one_row_and_a_trajectory(tmp_path, capsys):
    status, out, err = run(capsys, "compensate", "puma-560", "--q", "10,20,-30,40,50,60", "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert set(data) >= {"robot", "rows", "q_command", "position_error_mm", "orientation_error_deg"}
    assert len(data["q_command"]) == 6
    assert data["position_error_mm"]["before"] > 0.1
    assert data["position_error_mm"]["after"] < 1e-6
    assert data["orientation_error_deg"]["after"] < 1e-6
    # independent check: the real robot at q_command is where the nominal one is at q
    robot = load_robot("puma-560")
    model = derive_model(robot)
    inputs = example_inputs(robot)
    real = analyze(model, type(inputs)(**{**inputs.__dict__, "q": tuple(data["q_command"])})).real
    nominal = analyze(model, type(inputs)(**{**inputs.__dict__, "q": (10.0, 20.0, -30.0, 40.0, 50.0, 60.0)})).nominal
    np.testing.assert_allclose(real["position"], nominal["position"], atol=1e-6)
    np.testing.assert_allclose(real["rotation"], nominal["rotation"], atol=1e-8)
    trajectory = tmp_path / "t.csv"
    trajectory.write_text("t,q1,q2,q3,q4,q5,q6\n0,10,20,-30,40,50,60\n1,12,22,-28,42,52,62\n")
    out_csv = tmp_path / "c.csv"
    status, out, err = run(capsys, "compensate", "puma-560", "--csv", trajectory, "-o", out_csv, "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert len(data["q_command"]) == 2
    assert data["q_command"][0] == pytest.approx(
        json.loads(run(capsys, "compensate", "puma-560", "--q", "10,20,-30,40,50,60", "--format", "json")[1])[
            "q_command"
        ]
    )
    lines = out_csv.read_text().splitlines()
    assert lines[0] == "t,q1,q2,q3,q4,q5,q6"
    assert [float(v) for v in lines[2].split(",")] == pytest.approx([1.0, *data["q_command"][1]], abs=1e-12)


def test_compensate_bad_input(tmp_path, capsys):
    fails(capsys, "compensate", "puma-560", "--q", "10,20,-30,40,50,600", message="outside the joint's limits")
    fails(capsys, "compensate", "puma-560", "--q", "1,2,3", message="expected 6 values")
    fails(capsys, "compensate", "puma-560", message="one of the arguments --q --csv is required")
    fails(capsys, "compensate", "puma-560", "--q", "1,2,3,4,5,6", "-o", tmp_path / "x.csv", message="for --csv input")
    bad = tmp_path / "t.csv"
    bad.write_text("t,q1,q2,q3,q4,q5,q6\n0,10,20,-30,40,50,nan\n")
    fails(capsys, "compensate", "puma-560", "--csv", bad, "-o", tmp_path / "c.csv", message="not a finite number")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
    # a sample outside the limits is named by its line in the file (a blank line before it counts)
    bad.write_text("t,q1,q2,q3,q4,q5,q6\n0,10,20,-30,40,50,60\n\n1,10,20,-30,40,50,600\n")
    message = "t.csv, line 4: q6 = 600 is outside the joint's limits"
    fails(capsys, "compensate", "puma-560", "--csv", bad, message=message)


def test_calibrate_saves_the_result_for_the_report(simulated, tmp_path, capsys):
    from kinerr.output.calibration_report import read_calibration_result

    csv, _ = simulated
    saved = tmp_path / "result.json"
    status, out, err = run(capsys, "calibrate", FANUC, csv, "--holdout", "0.2", "--format", "json", "--save", saved)
    assert status == 0, err
    result = read_calibration_result(saved)
    printed = json.loads(out)
    assert {k: result[k] for k in printed} == printed
    assert len(result["residuals"]["fit_after"]) == 48
    assert max(result["residuals"]["holdout_after"]) == pytest.approx(printed["max_mm"]["holdout_after"])
    fails(capsys, "calibrate", FANUC, csv, "--save", tmp_path / "r.txt", message="--save")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_known_instrument_frame_and_target_make_more_errors_identifiable(tmp_path, capsys):
    csv = tmp_path / "m.csv"
    frame, target = "1500,-200,300,10,-20,30", "20,30,40"
    argv = ["simulate-measurements", FANUC, "--poses", "40", "--seed", "6", "--noise", "0.005"]
    assert main([*argv, "--base-frame", frame, "--target", target, "-o", str(csv)]) == 0
    capsys.readouterr()  # simulate-measurements' "wrote" line
    truth = json.loads(csv.with_suffix(".truth.json").read_text())
    _, out, _ = run(capsys, "calibrate", FANUC, csv, "--format", "json")
    unknown = json.loads(out)
    assert {n for n, e in unknown["errors"].items() if e["status"] == "fixed"} == {"dq1", "dq5", "dl0", "dl4"}
    status, out, err = run(capsys, "calibrate", FANUC, csv, "--base-frame", frame, "--format", "json")
    assert status == 0, err
    with_frame = json.loads(out)
    assert {n for n, e in with_frame["errors"].items() if e["status"] == "fixed"} == {"dq5", "dl4"}
    np.testing.assert_allclose(with_frame["base_frame"], truth["base_frame"], rtol=0, atol=1e-12)  # held as given
    status, out, err = run(
        capsys, "calibrate", FANUC, csv, "--base-frame", frame, "--target", target, "--format", "json"
    )
    assert status == 0, err
    both = json.loads(out)
    assert all(e["status"] == "identified" for e in both["errors"].values())
    assert both["target"] == pytest.approx([20.0, 30.0, 40.0], abs=0)
    for name, e in both["errors"].items():
        assert abs(e["value"] - truth["errors"][name]) < 4 * e["std"], name


# ---------------------------------------------------------------- issue 21: statuses, warnings, selection (H21-trust)


@pytest.fixture(scope="module")
def puma_on_axis(tmp_path_factory):
    """PUMA 560 (dh errors) measured at a tracker target on the flange axis, free in the fit."""
    csv = tmp_path_factory.mktemp("axis") / "puma.csv"
    argv = ["simulate-measurements", "puma-560", "--errors", "dh", "--poses", "50", "--seed", "2"]
    assert main([*argv, "--noise", "0.01", "--target", "0,0,100", "-o", str(csv)]) == 0
    return csv


def test_calibrate_puma_on_axis_warns_and_holds_the_implausible(puma_on_axis, capsys):
    status, out, _ = run(capsys, "calibrate", "--errors", "dh", "puma-560", puma_on_axis, "--format", "json")
    assert status == 0
    result = json.loads(out)
    codes = {w["code"]: w["message"] for w in result["warnings"]}
    assert "target-near-last-axis" in codes
    assert "100" in codes["target-near-last-axis"]
    for name, row in result["errors"].items():
        assert row["status"] in ("identified", "poorly identified", "fixed", "not observed")
        if row["status"] == "identified":
            limit = 2.0 if name.startswith(("dq", "dalpha", "dbeta")) else 10.0
            assert abs(row["value"]) <= limit or "beyond its plausible size" in row["reason"], name
            assert row["std"] <= limit, name
    assert result["selection"]["method"] == "cv"
    assert result["plausible"] == {"deg": 2.0, "mm": 10.0, "tolerances": {}}
    status, out, _ = run(capsys, "calibrate", "--errors", "dh", "puma-560", puma_on_axis)
    first = out.splitlines()[0]
    assert first.startswith("warning: the target t = [")
    assert "poorly identified: fitted" in out
    assert "errors chosen by 5-fold cross-validation" in out


def test_identifiability_of_a_measurement_file_agrees_with_calibrate(puma_on_axis, capsys):
    _, out, _ = run(capsys, "identifiability", "--errors", "dh", "puma-560", puma_on_axis, "--format", "json")
    analysis = json.loads(out)
    _, out, _ = run(capsys, "calibrate", "--errors", "dh", "puma-560", puma_on_axis, "--format", "json")
    result = json.loads(out)
    assert analysis["rank"] == result["rank"]
    assert analysis["condition_number"] == pytest.approx(result["condition_number"], rel=1e-9)
    assert abs(analysis["target"][2] - 100.0) < 1.0  # the registration's target, not 0


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--plausible-deg", "0"], "--plausible-deg: expected a finite value > 0 deg, got 0"),
        (["--plausible-deg", "-2"], "--plausible-deg: expected a finite value > 0 deg"),
        (["--plausible-mm", "nan"], "--plausible-mm"),
        (["--plausible-mm", "ten"], "--plausible-mm"),
        (["--select", "aic"], "--select"),
    ],
)
def test_calibrate_bad_trust_options(puma_on_axis, tmp_path, capsys, option, message):
    out = tmp_path / "c.toml"
    fails(capsys, "calibrate", "--errors", "dh", "puma-560", puma_on_axis, *option, "-o", out, message=message)
    assert not out.exists()


def test_calibrate_select_cv_with_fewer_rows_than_folds(puma_on_axis, tmp_path, capsys):
    small = tmp_path / "small.csv"
    small.write_text("\n".join(puma_on_axis.read_text().splitlines()[:5]) + "\n")
    fails(capsys, "calibrate", "--errors", "dh", "puma-560", small, "--select", "cv", message="fewer than the 5 folds")


def test_calibrate_pose_data_reports_orientation_residuals(tmp_path, capsys):
    csv = tmp_path / "pose.csv"
    argv = ["simulate-measurements", "puma-560", "--poses", "40", "--seed", "3", "--pose"]
    assert main([*argv, "--noise", "0", "--noise-deg", "0", "-o", str(csv)]) == 0
    status, out, err = run(capsys, "calibrate", "puma-560", csv, "--holdout", "0.2")
    assert status == 0, err
    lines = out.splitlines()
    start = lines.index(next(line for line in lines if line.startswith("orientation residual (deg)")))
    assert lines[start - 3].startswith("position residual (mm)")
    assert lines[start].split()[3:] == ["RMS", "before", "RMS", "after", "max", "before", "max", "after"]
    for line, part in zip(lines[start + 1 : start + 3], ("fit set", "holdout set")):
        assert line.startswith(part)
        before, after = (float(v) for v in line.split()[2:4])
        assert before > 1e-3
        assert after == 0.0
    status, out, err = run(capsys, "calibrate", "puma-560", csv, "--holdout", "0.2", "--format", "json")
    assert status == 0, err
    data = json.loads(out)
    assert set(data["rms_deg"]) == set(data["max_deg"]) == set(data["rms_mm"])
    assert data["rms_deg"]["holdout_after"] < 1e-6 < data["rms_deg"]["holdout_before"]


def test_calibrate_position_data_have_no_orientation_residuals(simulated, capsys):
    csv, _ = simulated
    status, out, err = run(capsys, "calibrate", FANUC, csv)
    assert status == 0, err
    assert "orientation residual" not in out
    status, out, err = run(capsys, "calibrate", FANUC, csv, "--format", "json")
    assert status == 0, err
    assert "rms_deg" not in json.loads(out)
    assert "max_deg" not in json.loads(out)
