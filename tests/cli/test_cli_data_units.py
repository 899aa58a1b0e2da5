"""The data's own units on the command line (--units m|mm, --joint-units rad|deg), the sigma
column of simulate-measurements and calibrate --sigma-mm, and measured joint values past a limit."""

import json
import math

import numpy as np
import pytest
from helpers.cli import fails, run

from kinerr.analysis.calibration.measurements import read_measurements
from kinerr.cli import main
from kinerr.errors import KinerrNote
from kinerr.robot import load_robot

FANUC = "fanuc-lr-mate-100ib"


def _simulate(capsys, path, *extra):
    status, _, err = run(capsys, "simulate-measurements", FANUC, "--seed", "4", "--noise", "0.01", "-o", path, *extra)
    assert status == 0, err


#: A real robot whose errors lie within the robot file's tolerances (so that they are identified).
TRUTH = ("--dq", "0,0.02,0.03,-0.01,0", "--param", "dl1=0.05", "--param", "dl2=-0.04", "--param", "dl3=0.03")
FRAMES = ("--base-frame", "1500,200,-300,10,20,30", "--target", "30,30,50")
SI = ("--units", "m", "--joint-units", "rad")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("units")
    paths = {}
    for name, units in (("mm", ()), ("si", SI)):
        for kind, seed, count in (("fit", "4", "60"), ("validate", "5", "20")):
            paths[name, kind] = folder / f"{name}-{kind}.csv"
            argv = ["simulate-measurements", FANUC, "--seed", seed, "--noise", "0.01", "--poses", count]
            assert main([*argv, *TRUTH, *FRAMES, *units, "-o", str(paths[name, kind])]) == 0
    return paths


def _numbers(data, prefix=""):
    """Every number of a JSON result, by its path."""
    if isinstance(data, dict):
        return {k: v for key, value in data.items() for k, v in _numbers(value, f"{prefix}.{key}").items()}
    if isinstance(data, list):
        return {k: v for i, value in enumerate(data) for k, v in _numbers(value, f"{prefix}[{i}]").items()}
    if isinstance(data, (int, float)) and not isinstance(data, bool):
        return {prefix: float(data)}
    return {}


def test_metres_and_radians_calibrate_as_the_mm_and_deg_file(files, capsys):
    si = files["si", "fit"].read_text().splitlines()
    mm = files["mm", "fit"].read_text().splitlines()
    assert si[0] == mm[0] == "q1,q2,q3,q4,q5,x,y,z,sigma"
    a, b = ([float(v) for v in line.split(",")] for line in (mm[1], si[1]))
    assert b[:5] == pytest.approx([math.radians(v) for v in a[:5]], rel=1e-15)
    assert b[5:] == pytest.approx([v / 1000 for v in a[5:]], rel=1e-15)  # x, y, z and sigma in m
    results = []
    for name, units in (("mm", ()), ("si", SI)):
        status, out, err = run(
            capsys, "calibrate", FANUC, files[name, "fit"], "--validate", files[name, "validate"], "--format", "json",
            *units,
        )  # fmt: skip
        assert status == 0, err
        results.append(json.loads(out))
    mm_result, si_result = results
    compared = 0
    for key in ("errors", "base_frame", "target", "rms_mm", "max_mm"):
        expected, got = _numbers(mm_result[key]), _numbers(si_result[key])
        assert expected.keys() == got.keys()
        for path, value in expected.items():
            # the registration-only maximum (a fit with mm-sized residuals) is as precise as its solver, 1e-8 mm
            tolerance = 1e-8 if key == "max_mm" and path.endswith("before") else 1e-9
            assert got[path] == pytest.approx(value, abs=tolerance), (key, path)
            compared += 1
    assert compared > 30
    statuses = {e["status"] for e in mm_result["errors"].values()}
    assert "identified" in statuses, statuses
    assert mm_result["rms_mm"]["fit_after"] < 0.02  # a real calibration, in mm


def test_validate_file_is_read_in_the_same_units(files, capsys):
    status, out, err = run(
        capsys, "calibrate", FANUC, files["si", "fit"], "--validate", files["mm", "validate"], "--format", "json",
        "--units", "m", "--joint-units", "rad",
    )  # fmt: skip
    assert status == 0, err
    # the mm/deg validation file read as m and rad: its joint values land past the limits (a note, not a refusal)
    assert "past the joint's limits" in err
    assert json.loads(out)["rms_mm"]["holdout_after"] > 100


def test_simulate_writes_the_sigma_it_used(tmp_path, capsys):
    status, out, _ = run(capsys, "simulate-measurements", FANUC, "--poses", "4", "--seed", "1", "--noise", "0.02")
    assert status == 0
    lines = out.splitlines()
    assert lines[0] == "q1,q2,q3,q4,q5,x,y,z,sigma"
    assert {line.split(",")[-1] for line in lines[1:]} == {"0.02"}
    status, out, _ = run(capsys, "simulate-measurements", FANUC, "--poses", "4", "--seed", "1")
    assert out.splitlines()[0] == "q1,q2,q3,q4,q5,x,y,z"  # no noise: no sigma column
    status, out, _ = run(
        capsys, "simulate-measurements", FANUC, "--poses", "2", "--seed", "1", "--noise", "0.02", "--pose",
        "--noise-deg", "0.01", "--units", "m", "--joint-units", "rad",
    )  # fmt: skip
    lines = out.splitlines()
    assert lines[0] == "q1,q2,q3,q4,q5,x,y,z,rx,ry,rz,sigma"
    assert lines[1].split(",")[-1] == "2e-05"  # the sigma in metres too
    rotation = [float(v) for v in lines[1].split(",")[8:11]]
    assert max(abs(v) for v in rotation) <= math.pi + 1e-12  # rotation vectors in rad


def test_simulate_at_poses_in_radians(tmp_path, capsys):
    deg, rad = tmp_path / "deg.csv", tmp_path / "rad.csv"
    q = np.array([[10.0, 20.0, -30.0, 40.0, 50.0], [-5.0, 15.0, 25.0, -35.0, 45.0]])
    deg.write_text("q1,q2,q3,q4,q5\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in q))
    rad.write_text(
        "q1,q2,q3,q4,q5\n" + "".join(",".join(repr(math.radians(float(v))) for v in row) + "\n" for row in q)
    )
    outputs = []
    for path, units in ((deg, ()), (rad, ("--joint-units", "rad"))):
        status, out, err = run(capsys, "simulate-measurements", FANUC, "--at", path, "--seed", "2", *units)
        assert status == 0, err
        outputs.append(np.array([[float(v) for v in line.split(",")] for line in out.splitlines()[1:]]))
    np.testing.assert_allclose(outputs[1][:, :5], np.radians(q), rtol=1e-15)
    np.testing.assert_allclose(outputs[1][:, 5:], outputs[0][:, 5:], rtol=1e-13)


def test_identifiability_of_poses_in_radians(files, capsys):
    status, deg, _ = run(capsys, "identifiability", FANUC, files["mm", "fit"], "--format", "json")
    assert status == 0
    status, rad, err = run(capsys, "identifiability", FANUC, files["si", "fit"], "--format", "json", *SI)
    assert status == 0, err
    a, b = _numbers(json.loads(deg)), _numbers(json.loads(rad))
    assert a.keys() == b.keys()
    for key, value in a.items():
        assert b[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_compensate_a_trajectory_in_radians(tmp_path, capsys):
    deg, rad = tmp_path / "deg.csv", tmp_path / "rad.csv"
    q = [10.0, 20.0, -30.0, 40.0, 50.0, 60.0]
    deg.write_text("t,q1,q2,q3,q4,q5,q6\n0," + ",".join(map(repr, q)) + "\n")
    rad.write_text("t,q1,q2,q3,q4,q5,q6\n0," + ",".join(repr(math.radians(v)) for v in q) + "\n")
    status, out, err = run(capsys, "compensate", "puma-560", "--csv", deg, "--format", "json")
    assert status == 0, err
    expected = json.loads(out)["q_command"][0]
    written = tmp_path / "c.csv"
    status, out, err = run(
        capsys, "compensate", "puma-560", "--csv", rad, "--joint-units", "rad", "-o", written, "--format", "json"
    )
    assert status == 0, err
    assert json.loads(out)["q_command"][0] == pytest.approx(expected, abs=1e-9)  # the table in deg
    row = [float(v) for v in written.read_text().splitlines()[1].split(",")]
    assert row[1:] == pytest.approx([math.radians(v) for v in expected], abs=1e-12)  # the file in rad, as read


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("calibrate", FANUC, "M", "--units", "km"), "--units: expected m or mm, got 'km'"),
        (("calibrate", FANUC, "M", "--joint-units", "grad"), "--joint-units: expected rad or deg, got 'grad'"),
        (("identifiability", FANUC, "M", "--units", "inch"), "--units: expected m or mm"),
        (("simulate-measurements", FANUC, "--poses", "3", "--joint-units", "turn", "-o", "OUT"), "rad or deg"),
        (("compensate", FANUC, "--q", "1,2,3,4,5", "--units", "cm"), "--units: expected m or mm"),
        (("calibrate", FANUC, "M", "--sigma-mm", "0", "-o", "OUT.toml"), "--sigma-mm: expected a value > 0 mm"),
        (("calibrate", FANUC, "M", "--sigma-mm", "0.01"), "--sigma-mm: "),
    ],
)
def test_bad_units_and_sigma_are_one_line(files, tmp_path, capsys, argv, message):
    paths = {"M": files["mm", "fit"], "OUT": tmp_path / "out.csv", "OUT.toml": tmp_path / "out.toml"}
    argv = [paths.get(a, a) for a in argv]
    fails(capsys, *argv, message=message)
    assert list(tmp_path.iterdir()) == []


def test_sigma_mm_is_the_sigma_column(tmp_path, capsys):
    """Pose data: --sigma-mm weighs the position rows as a sigma column would."""
    with_column = tmp_path / "p.csv"
    status, _, err = run(
        capsys, "simulate-measurements", FANUC, "--poses", "30", "--seed", "6", "--noise", "0.05", "--pose",
        "--noise-deg", "0.002", "-o", with_column, *TRUTH,
    )  # fmt: skip
    assert status == 0, err
    lines = with_column.read_text().splitlines()
    without = tmp_path / "q.csv"
    without.write_text("".join(line.rsplit(",", 1)[0] + "\n" for line in lines))
    results = {}
    for name, path, extra in (
        ("column", with_column, ()),
        ("option", without, ("--sigma-mm", "0.05")),
        ("default", without, ()),
    ):
        status, out, err = run(capsys, "calibrate", FANUC, path, "--sigma-deg", "0.002", "--format", "json", *extra)
        assert status == 0, err
        data = json.loads(out)
        results[name] = _numbers({k: data[k] for k in ("errors", "base_frame", "target", "rms_mm")})
    for key, value in results["column"].items():
        assert results["option"][key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    # the default 1 mm against 0.002 deg weighs the rows differently: another result
    assert any(results["default"][k] != pytest.approx(v, rel=1e-6) for k, v in results["column"].items())


def test_a_measured_joint_value_past_its_limit_is_accepted(tmp_path, capsys):
    robot = load_robot(FANUC)
    assert robot.joint_limits[1].tolist() == [-90.0, 90.0]
    rng = np.random.default_rng(3)
    q = rng.uniform(-60, 60, (30, 5))
    q[4, 1] = 90.18  # what the robot did, 0.18 deg past the file's limit
    poses = tmp_path / "poses.csv"
    poses.write_text("q1,q2,q3,q4,q5\n" + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in q))
    measured = tmp_path / "m.csv"
    status, _, err = run(capsys, "simulate-measurements", FANUC, "--at", poses, "--seed", "1", "--noise", "0.01",
                         "-o", measured, *TRUTH)  # fmt: skip
    assert status == 0, err
    assert err == (
        f"kinerr: note: {poses}, line 6, column q2: 90.18 deg is past the joint's limits [-90, 90] deg; "
        "accepted as measured\n"
    )
    status, out, err = run(capsys, "calibrate", FANUC, measured, "--format", "json")
    assert status == 0, err
    assert err.count("kinerr: note: ") == 1
    assert f"{measured}, line 6, column q2: 90.18 deg is past the joint's limits" in err
    assert json.loads(out)["poses"]["fit"] == 30
    with pytest.warns(KinerrNote, match="line 6, column q2"):
        assert read_measurements(measured, robot).q[4, 1] == 90.18  # kept as measured


def test_compensation_keeps_its_commands_within_the_limits(capsys):
    """At q2 = 90 deg (its upper limit) the nominal pose would need q2 beyond it: q2 stays at 90."""
    status, out, err = run(capsys, "compensate", FANUC, "--q", "10,90,20,30,40", "--dq", "0,-0.5,0,0,0",
                           "--format", "json")  # fmt: skip
    assert status == 0, err
    data = json.loads(out)
    limits = load_robot(FANUC).joint_limits
    q_command = np.array(data["q_command"])
    assert np.all(q_command >= limits[:, 0])
    assert np.all(q_command <= limits[:, 1])
    assert q_command[1] == 90.0
    # a commanded trajectory past a limit is still refused (a command, not a measurement)
    fails(capsys, "compensate", FANUC, "--q", "10,90.18,20,30,40", message="q2 = 90.18 is outside the joint's limits")
