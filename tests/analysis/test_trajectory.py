"""Trajectories: profiles, spline derivatives, CSV input and output, and the
deltas at every sample against single-configuration results."""

import csv
import io
import json

import numpy as np
import pytest
from helpers.analysis_fixtures import RPR_ROBOT, toml_text

from kinerr.analysis import (
    JointTrajectory,
    Profile,
    evaluate_trajectory,
    results_csv,
    sensitivity_analysis,
    spline_derivatives,
    trajectory_from_csv_text,
    waypoint_trajectory,
    waypoints_from_text,
)
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import analyze, example_inputs, with_overrides
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_model

FANUC = load_robot("fanuc-lr-mate-100ib")
RPR = robot_from_dict(RPR_ROBOT, "rpr")


@pytest.mark.parametrize("robot", [FANUC, RPR], ids=["fanuc", "rpr"])
@pytest.mark.parametrize("profile", list(Profile))
def test_deltas_at_sample_times_equal_single_configuration_results(robot, profile):
    rng = np.random.default_rng(21)
    points = rng.uniform(-60, 60, (3, robot.n))
    trajectory = waypoint_trajectory(points, profile, [0.7, 1.1], 0.05)
    model = derive_model(robot)
    inputs = example_inputs(robot)
    result = evaluate_trajectory(model, trajectory, inputs)
    for k in rng.choice(len(trajectory), 8, replace=False):
        single = with_overrides(robot, inputs, q=trajectory.q[k], qd=trajectory.qd[k], qdd=trajectory.qdd[k])
        one = analyze(model, single)
        for name in ("position", "v", "omega", "v_dot", "omega_dot"):
            np.testing.assert_allclose(result.delta[name][k], one.delta[name], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(result.nominal[name][k], one.nominal[name], rtol=1e-13, atol=1e-12)
        assert np.linalg.norm(result.delta["orientation"][k]) == pytest.approx(
            one.delta["rotation_angle"], rel=1e-10, abs=1e-13
        )
        contribution = np.linalg.norm(sensitivity_analysis(model, single).contributions["v"], axis=0)
        np.testing.assert_allclose(result.contributions["v"][k], contribution, rtol=1e-12, atol=1e-12)


def test_quintic_profile():
    a, b, T = np.array([0.0, 10.0]), np.array([30.0, -20.0]), 2.0
    tr = waypoint_trajectory([a, b], Profile.QUINTIC, T, 0.001)
    assert tr.t[0] == 0
    assert tr.t[-1] == pytest.approx(T)
    assert len(tr) == 2001
    np.testing.assert_allclose(tr.q[[0, -1]], [a, b], atol=1e-12)
    np.testing.assert_allclose(tr.qd[[0, -1]], 0, atol=1e-12)
    np.testing.assert_allclose(tr.qdd[[0, -1]], 0, atol=1e-12)
    # peak velocity 15/8 (b - a) / T at mid time
    np.testing.assert_allclose(tr.qd[1000], 15 / 8 * (b - a) / T, rtol=1e-12)
    # velocity and acceleration are the derivatives of q (central differences)
    np.testing.assert_allclose(np.gradient(tr.q, tr.t, axis=0)[1:-1], tr.qd[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(tr.qd, tr.t, axis=0)[1:-1], tr.qdd[1:-1], atol=1e-3)


def test_trapezoidal_profile():
    a, b, T = np.array([0.0, 5.0]), np.array([90.0, -4.0]), 3.0
    tr = waypoint_trajectory([a, b, a], Profile.TRAPEZOIDAL, [T, T], 0.01)
    assert tr.t[-1] == pytest.approx(2 * T)
    assert len(tr) == 601
    np.testing.assert_allclose(tr.q[[0, 300, 600]], [a, b, a], atol=1e-12)
    np.testing.assert_allclose(tr.qd[[0, 300, 600]], 0, atol=1e-12)
    # accel fraction 1/3: peak velocity 1.5 d / T, acceleration 4.5 d / T^2
    np.testing.assert_allclose(tr.qd[150], 1.5 * (b - a) / T, rtol=1e-12)
    np.testing.assert_allclose(tr.qdd[50], 4.5 * (b - a) / T**2, rtol=1e-12)
    np.testing.assert_allclose(tr.qdd[150], 0, atol=1e-12)
    # central differences, exact except beside the jumps of qdd (error a dt / 4)
    np.testing.assert_allclose(np.gradient(tr.q, tr.t, axis=0)[1:299], tr.qd[1:299], atol=0.12)
    # a triangular profile (fraction 1/2): peak velocity 2 d / T
    tri = waypoint_trajectory([a, b], Profile.TRAPEZOIDAL, T, 0.01, accel_fraction=0.5)
    np.testing.assert_allclose(tri.qd[150], 2 * (b - a) / T, rtol=1e-12)


def test_spline_is_exact_for_cubics_and_converges_for_smooth_motion():
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 5, 12))
    c = rng.normal(size=(4, 3))
    y = sum(c[k] * t[:, None] ** k for k in range(4))
    qd, qdd = spline_derivatives(t, y)
    np.testing.assert_allclose(qd, c[1] + 2 * c[2] * t[:, None] + 3 * c[3] * t[:, None] ** 2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qdd, 2 * c[2] + 6 * c[3] * t[:, None], rtol=1e-9, atol=1e-9)
    errors = []
    for n in (20, 40, 80):
        t = np.linspace(0, 2, n)
        qd, qdd = spline_derivatives(t, np.sin(3 * t)[:, None])
        errors.append(np.abs(qd[:, 0] - 3 * np.cos(3 * t)).max())
    assert errors[0] / errors[1] > 6
    assert errors[1] / errors[2] > 6


def _csv(rows, header):
    return "\n".join([",".join(header)] + [",".join(str(x) for x in r) for r in rows]) + "\n"


def test_csv_trajectory_round_trip_and_derivatives():
    t = np.linspace(0, 1, 11)
    q = np.column_stack([t**3, 2 * t, 1 - t**2])
    header = ["t", "q1", "q2", "q3"]
    tr = trajectory_from_csv_text(_csv(np.column_stack([t, q]), header), 3)
    np.testing.assert_allclose(tr.q, q)
    np.testing.assert_allclose(tr.qd, np.column_stack([3 * t**2, 2 + 0 * t, -2 * t]), atol=1e-12)
    assert "cubic spline" in tr.source
    qd = np.ones_like(q) * 7
    given = trajectory_from_csv_text(_csv(np.column_stack([q, t, qd]), ["q1", "q2", "q3", "t", "qd1", "qd2", "qd3"]), 3)
    np.testing.assert_array_equal(given.qd, qd)  # given columns are used as they are
    np.testing.assert_allclose(given.qdd[:, 0], 6 * t, atol=1e-9)  # the missing group comes from the spline


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "the file is empty"),
        ("t,q1,q2\n0,1,2\n", "missing columns q3"),
        ("t,q1,q2,q3,qd1\n0,1,2,3,4\n", "missing columns qd2, qd3"),
        ("t,q1,q2,q3,x\n0,1,2,3,4\n", "line 1: unknown column 'x'"),
        ("t,q1,q2,q3,q1\n0,1,2,3,4\n", "column 'q1' appears twice"),
        ("t,q1,q2,q3\n0,1,2,3\n0.1,1,2,3\n0.1,1,2,3\n0.3,1,2,3\n", r"line 4: time 0.1 s is not after the previous"),
        ("t,q1,q2,q3\n0,1,2,3\n0.1,1,abc,3\n", "line 3, column q2: 'abc' is not a number"),
        ("t,q1,q2,q3\n0,1,2,3\n0.1,1,nan,3\n", "line 3, column q2: 'nan' is not a finite number"),
        ("t,q1,q2,q3\n0,1,2,3\n0.1,1,2\n", "line 3: expected 4 cells, got 3"),
        ("t,q1,q2,q3\n0,1,2,3\n", "needs at least 2 rows"),
        ("t,q1,q2,q3\n0,1,2,3\n1,1,2,3\n2,1,2,3\n", "need at least 4 samples to compute qd and qdd"),
    ],
)
def test_bad_csv(text, message):
    with pytest.raises(KinerrError, match=message):
        trajectory_from_csv_text(text, 3, "traj.csv")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: waypoint_trajectory([[0, 0]], Profile.QUINTIC, 1, 0.1), "too few waypoints: need at least 2, got 1"),
        (lambda: waypoint_trajectory([[0, 0], [1, 1]], Profile.QUINTIC, -1, 0.1), "segment times must be positive"),
        (lambda: waypoint_trajectory([[0, 0], [1, 1]], Profile.QUINTIC, [1, 2], 0.1), "expected 1 or 1 values"),
        (lambda: waypoint_trajectory([[0, 0], [1, 1]], Profile.QUINTIC, 1, 0), "the time step must be positive"),
        (
            lambda: waypoint_trajectory([[0, 0], [1, 1]], Profile.TRAPEZOIDAL, 1, 0.1, 0.7),
            r"acceleration fraction must be in \(0, 0.5\]",
        ),
        (lambda: waypoints_from_text("1,2,3", 3), "too few waypoints: need at least 2, got 1"),
        (lambda: waypoints_from_text("1,2,3; 4,5", 3), "waypoint 2: expected 3 values"),
        (lambda: waypoints_from_text("1,2,3; 4,x,6", 3), "waypoint 2: 'x' is not a number"),
    ],
)
def test_bad_waypoints(call, message):
    with pytest.raises(KinerrError, match=message):
        call()


def test_results_csv_holds_the_numbers():
    model = derive_model(RPR)
    tr = waypoint_trajectory([[0, 100, 0], [40, 160, -30]], Profile.QUINTIC, 1.0, 0.1)
    result = evaluate_trajectory(model, tr, example_inputs(RPR))
    rows = list(csv.DictReader(io.StringIO(results_csv(result))))
    assert len(rows) == len(tr) == 11
    for k in (0, 5, 10):
        assert float(rows[k]["t"]) == pytest.approx(tr.t[k])
        assert float(rows[k]["delta_v_dot_y"]) == pytest.approx(result.delta["v_dot"][k, 1], rel=1e-11, abs=1e-12)
        assert float(rows[k]["abs_delta_orientation"]) == pytest.approx(
            np.linalg.norm(result.delta["orientation"][k]), rel=1e-11
        )


def test_cli_writes_csv_and_plots(tmp_path, capsys):
    robot_file = tmp_path / "rpr.toml"
    robot_file.write_text(toml_text(RPR_ROBOT))
    out = tmp_path / "out"
    assert (
        main(
            [
                "trajectory",
                str(robot_file),
                "--waypoints",
                "-10,100,0; 40,160,-30; 0,120,10",
                "--profile",
                "trapezoidal",
                "--segment-time",
                "0.5,1",
                "--dt",
                "0.02",
                "-o",
                str(out),
                "--format",
                "json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["samples"] == 76
    assert data["t_end"] == pytest.approx(1.5)
    for name in ("trajectory.csv", "contributions.csv", "delta_norms.png", "contributions.png"):
        assert str(out / name) in data["files"]
    assert (out / "delta_norms.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header = (out / "contributions.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "position_dq1", "position_dq2"]
    # the same trajectory from a CSV file of its own samples gives the same deltas at the samples
    samples = JointTrajectory(
        t=np.linspace(0, 1, 21),
        q=np.column_stack([np.linspace(0, 40, 21)] * 3),
        qd=np.full((21, 3), 40.0),
        qdd=np.zeros((21, 3)),
    )
    text = _csv(
        np.column_stack([samples.t, samples.q, samples.qd, samples.qdd]),
        ["t", "q1", "q2", "q3", "qd1", "qd2", "qd3", "qdd1", "qdd2", "qdd3"],
    )
    (tmp_path / "traj.csv").write_text(text)
    assert main(["trajectory", str(robot_file), "--csv", str(tmp_path / "traj.csv"), "-o", str(out)]) == 0
    table = capsys.readouterr().out
    assert "trajectory of 21 samples" in table
    assert "qd and qdd given" in table


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["trajectory"], "one of the arguments --csv --waypoints is required"),
        (["trajectory", "--waypoints", "0,0,0,0,0"], "too few waypoints"),
        (["trajectory", "--csv", "missing.csv"], "trajectory file 'missing.csv' not found"),
        (["trajectory", "--waypoints", "0,0,0,0,0;1,1,1,1,1", "--segment-time", "0"], "segment times must be positive"),
        (["trajectory", "--waypoints", "0,0,0,0,0;1,1,1,1,1", "--top", "0"], "--top: expected a positive number"),
    ],
)
def test_cli_bad_input_writes_nothing(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "-o", "out"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert message in err
    assert err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_cli_bad_csv_names_the_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,q1,q2,q3,q4,q5\n0,0,0,0,0,0\n0.1,0,0,zero,0,0\n")
    assert main(["trajectory", "--csv", str(path), "-o", str(tmp_path / "out")]) == 2
    assert f"{path}, line 3, column q3: 'zero' is not a number" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
