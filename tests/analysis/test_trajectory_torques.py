"""Joint torques in batches (kinerr.numeric.batch_torques) and along trajectories
(kinerr.analysis.trajectory.trajectory_torques, ``kinerr trajectory --dynamics``):
against a loop over analyze_dynamics, against Pinocchio's rnea, exact zero deltas,
NaN rows, the CSV and plot files, the command-line contract; and plots whose
legends are never placed by matplotlib's "best" search."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import matplotlib.legend
import numpy as np
import pytest
from helpers.cli import run
from helpers.dynamics_oracle import add_random_inertials, pinocchio_dynamics
from helpers.oracles import inputs_dict, random_robot_data, relative_difference

from kinerr.analysis import Profile, evaluate_trajectory, waypoint_trajectory
from kinerr.analysis.trajectory import torques_csv, trajectory_torques
from kinerr.errors import KinerrError
from kinerr.numeric import DynamicsEvaluator, analyze_dynamics, batch_torques, example_inputs
from kinerr.robot import load_robot, robot_from_dict
from kinerr.symbolic import derive_dynamics, derive_model

PNG = b"\x89PNG\r\n\x1a\n"


class _Compiled(tuple):
    """(robot, dynamic model, evaluator), shown by name only: a failing test's report
    prints its arguments, and the symbolic model's text is enormous."""

    def __repr__(self) -> str:
        return f"<{self[0].name}: robot, dynamic model, evaluator>"


@pytest.fixture(scope="module")
def puma_compiled(puma_dynamics):
    return _Compiled((puma_dynamics.robot, puma_dynamics, DynamicsEvaluator(puma_dynamics)))


def random_rows(rng, N, n):
    q = rng.uniform(-120, 120, (N, n))
    qd = rng.uniform(-90, 90, (N, n))
    qdd = rng.uniform(-200, 200, (N, n))
    qd[0, :] = 0.0  # sign(0) = 0 in the Coulomb term
    qd[1, ::2] = -qd[1, ::2]
    return q, qd, qdd


def loop(model, evaluator, inputs, q, qd, qdd):
    rows = [
        analyze_dynamics(model, replace(inputs, q=tuple(a), qd=tuple(b), qdd=tuple(c)), evaluator)
        for a, b, c in zip(q, qd, qdd)
    ]
    return {key: np.array([getattr(r, key)["tau"] for r in rows]) for key in ("nominal", "real", "delta")}


def test_batch_equals_a_loop_over_analyze_dynamics(puma_compiled):
    robot, model, evaluator = puma_compiled
    inputs = example_inputs(robot)
    q, qd, qdd = random_rows(np.random.default_rng(0), 9, robot.n)
    errors = evaluator.error_values(inputs)
    parameters = [v for _, v in inputs.parameters]
    result = batch_torques(evaluator, q, qd, qdd, errors, parameters, g=inputs.g, chunk_size=4)  # 3 chunks
    expected = loop(model, evaluator, inputs, q, qd, qdd)
    for key in ("nominal", "real", "delta"):
        np.testing.assert_allclose(getattr(result, key), expected[key], rtol=1e-13, atol=1e-12)
    assert np.abs(result.delta).max() > 1e-4  # the errors matter
    assert not result.invalid.any()


@pytest.mark.parametrize("seed", range(4))
def test_batch_of_random_chains_with_prismatic_joints(seed):
    """Random chains (revolute and prismatic joints, drives with Coulomb friction), one
    set of errors per row, against analyze_dynamics row by row."""
    rng = np.random.default_rng(500 + seed)
    data = add_random_inertials(rng, random_robot_data(rng))
    robot = robot_from_dict(data)
    model = derive_dynamics(robot)
    evaluator = DynamicsEvaluator(model)
    inputs = example_inputs(robot)
    N = 6
    q, qd, qdd = random_rows(rng, N, robot.n)
    names = [e.name for e in evaluator.evaluator.errors[robot.n :]]
    errors = rng.uniform(-0.3, 0.3, (N, robot.n + len(names)))
    result = batch_torques(model, q, qd, qdd, errors, g=inputs.g)
    for k in range(N):
        row_inputs = replace(
            inputs,
            q=tuple(q[k]),
            qd=tuple(qd[k]),
            qdd=tuple(qdd[k]),
            dq=tuple(errors[k, : robot.n]),
            errors=tuple((name, float(v)) for name, v in zip(names, errors[k, robot.n :])),
        )
        a = analyze_dynamics(model, row_inputs, evaluator)
        for key in ("nominal", "real", "delta"):
            np.testing.assert_allclose(getattr(result, key)[k], getattr(a, key)["tau"], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("with_errors", [False, True])
def test_batch_against_pinocchio(puma_compiled, with_errors):
    robot, _, evaluator = puma_compiled
    inputs = example_inputs(robot)
    q, qd, qdd = random_rows(np.random.default_rng(1), 4, robot.n)
    errors = evaluator.error_values(inputs) if with_errors else None
    result = batch_torques(evaluator, q, qd, qdd, errors)
    d = inputs_dict(inputs)
    if not with_errors:
        d = dict(d, dq=[0.0] * robot.n, errors=dict.fromkeys(d["errors"], 0.0))
    for k in range(len(q)):
        row = dict(d, q=list(q[k]), qd=list(qd[k]), qdd=list(qdd[k]))
        oracle = pinocchio_dynamics(robot, _puma_data(), row)["tau"]
        assert relative_difference(result.real[k], oracle) < 1e-9


def _puma_data():
    import tomllib
    from importlib import resources

    return tomllib.loads(resources.files("kinerr.robot.builtin").joinpath("puma-560.toml").read_text())


def test_zero_errors_give_exactly_zero_delta(puma_compiled):
    robot, _, evaluator = puma_compiled
    q, qd, qdd = random_rows(np.random.default_rng(2), 5, robot.n)
    result = batch_torques(evaluator, q, qd, qdd)  # errors default to zero
    assert not np.any(result.delta)
    np.testing.assert_array_equal(result.nominal, result.real)


def test_a_nan_row_is_marked_and_the_others_are_unchanged(puma_compiled):
    robot, _, evaluator = puma_compiled
    errors = evaluator.error_values(example_inputs(robot))
    q, qd, qdd = random_rows(np.random.default_rng(3), 4, robot.n)
    clean = batch_torques(evaluator, q, qd, qdd, errors)
    q[2, 1] = np.nan
    dirty = batch_torques(evaluator, q, qd, qdd, errors)
    np.testing.assert_array_equal(dirty.invalid, [False, False, True, False])
    keep = [0, 1, 3]
    np.testing.assert_array_equal(dirty.real[keep], clean.real[keep])
    assert np.isnan(dirty.real[2]).any()


def test_bad_shapes_are_refused(puma_compiled):
    _, _, evaluator = puma_compiled
    with pytest.raises(KinerrError, match=r"q: expected shape \(N, 6\)"):
        batch_torques(evaluator, np.zeros((3, 5)))
    with pytest.raises(KinerrError, match="qd: has 2 rows where the batch has 3"):
        batch_torques(evaluator, np.zeros((3, 6)), np.zeros((2, 6)))
    with pytest.raises(KinerrError, match="chunk_size"):
        batch_torques(evaluator, np.zeros((3, 6)), chunk_size=0)
    with pytest.raises(KinerrError, match="g: "):
        batch_torques(evaluator, np.zeros((3, 6)), g=float("nan"))


# ------------------------------------------------------------------ along a trajectory


def _motion(robot):
    return waypoint_trajectory(
        [[0.0] * robot.n, [30, -20, 45, 10, 20, 30], [0.0] * robot.n], Profile.TRAPEZOIDAL, [0.8, 1.2], 0.02
    )


def test_trajectory_torques_are_analyze_dynamics_at_each_sample(puma_compiled):
    robot, model, evaluator = puma_compiled
    inputs = replace(example_inputs(robot), g=3000.0)  # mm/s^2, carried to the torques
    trajectory = _motion(robot)
    result = trajectory_torques(model, trajectory, inputs, evaluator)
    for k in (0, 17, 55, len(trajectory) - 1):
        at = replace(inputs, q=tuple(trajectory.q[k]), qd=tuple(trajectory.qd[k]), qdd=tuple(trajectory.qdd[k]))
        a = analyze_dynamics(model, at, evaluator)
        np.testing.assert_allclose(result.nominal[k], a.nominal["tau"], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(result.delta[k], a.delta["tau"], rtol=1e-12, atol=1e-13)
    summary = result.summary()
    assert list(summary) == [str(i) for i in range(1, robot.n + 1)]
    assert summary["2"]["max_abs_tau_nominal"] == pytest.approx(np.abs(result.nominal[:, 1]).max())
    header = torques_csv(result).splitlines()[0].split(",")
    assert header[:2] == ["t", "nominal_tau1"]
    assert header[-1] == "delta_tau6"
    assert len(header) == 1 + 3 * robot.n


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


WAYPOINTS = "0,0,0,0,0,0; 30,-20,45,10,20,30; 0,0,0,0,0,0"


def test_cli_dynamics_files_hold_analyze_dynamics(tmp_path, capsys, puma_compiled):
    robot, model, evaluator = puma_compiled
    out = tmp_path / "out"
    argv = ["trajectory", "puma-560", "--waypoints", WAYPOINTS, "--dt", "0.02", "-o", out, "--g", "5000"]
    status, printed, err = run(capsys, *argv, "--dynamics", "--format", "json")
    assert status == 0
    assert [line.split(" ")[0] for line in err.splitlines()] == ["wrote"] * 6  # on stderr: stdout is the JSON
    summary = json.loads(printed)
    assert summary["dynamics"]["g"] == pytest.approx(5.0)  # m/s^2 in what is printed
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["trajectory.csv", "contributions.csv", "delta_norms.png", "contributions.png", "torques.csv", "torques.png"]
    )
    assert (out / "torques.png").read_bytes()[:8] == PNG
    header, table = _read_csv(out / "torques.csv")
    n = robot.n
    _, joints = _read_csv(out / "trajectory.csv")  # t, q, qd, qdd as the trajectory file has them
    np.testing.assert_array_equal(table[:, 0], joints[:, 0])
    inputs = replace(example_inputs(robot), g=5000.0)
    for k in (0, 33, len(table) // 2, len(table) - 1):
        q, qd, qdd = joints[k, 1 : 1 + n], joints[k, 1 + n : 1 + 2 * n], joints[k, 1 + 2 * n : 1 + 3 * n]
        a = analyze_dynamics(model, replace(inputs, q=tuple(q), qd=tuple(qd), qdd=tuple(qdd)), evaluator)
        for block, key in enumerate(("nominal", "real", "delta")):
            assert header[1 + block * n] == f"{key}_tau1"
            got = table[k, 1 + block * n : 1 + (block + 1) * n]
            # 12 significant digits in the file, and q, qd, qdd read back from 12 digits
            np.testing.assert_allclose(got, getattr(a, key)["tau"], rtol=1e-9, atol=1e-9)
    for joint, s in summary["dynamics"]["joints"].items():
        i = int(joint) - 1
        assert s["max_abs_delta_tau"] == pytest.approx(np.abs(table[:, 1 + 2 * n + i]).max(), rel=1e-10)
    # without --dynamics the torque files are not written
    status, _, _ = run(capsys, *argv[:-2], "-o", tmp_path / "plain", "--g", "5000")
    assert status == 0
    assert not (tmp_path / "plain" / "torques.csv").exists()


def test_cli_zero_errors_give_exactly_zero_delta_tau(tmp_path, capsys):
    robot = load_robot("puma-560")
    zeros = [f"{name}=0" for name, _ in example_inputs(robot).errors]
    argv = ["trajectory", "puma-560", "--waypoints", WAYPOINTS, "--dt", "0.05", "--dynamics", "-o", tmp_path]
    argv += ["--dq", ",".join(["0"] * robot.n)]
    for z in zeros:
        argv += ["--param", z]
    status, _, err = run(capsys, *argv)
    assert (status, err) == (0, "")
    header, table = _read_csv(tmp_path / "torques.csv")
    n = robot.n
    assert header[1 + 2 * n] == "delta_tau1"
    assert not np.any(table[:, 1 + 2 * n :])
    np.testing.assert_array_equal(table[:, 1 : 1 + n], table[:, 1 + n : 1 + 2 * n])
    assert np.abs(table[:, 1 : 1 + n]).max() > 1.0  # the torques themselves are not zero


@pytest.mark.parametrize("existing", [False, True])
def test_cli_robot_without_inertial_data(tmp_path, capsys, existing):
    out = tmp_path / "out"
    if existing:
        out.mkdir()
    argv = ["trajectory", "fanuc-lr-mate-200id", "--waypoints", WAYPOINTS, "--dynamics", "-o", out]
    status, printed, err = run(capsys, *argv)
    assert status == 2
    assert printed == ""
    assert err.count("\n") == 1
    assert err.startswith("kinerr: error: --dynamics: fanuc-lr-mate-200id has no inertial data")
    assert "Traceback" not in err
    assert (list(out.iterdir()) == []) if existing else not out.exists()


def test_cli_a_torque_file_that_cannot_be_written_writes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "torques.csv").mkdir(parents=True)  # a folder where the file should go
    argv = ["trajectory", "puma-560", "--waypoints", WAYPOINTS, "--dt", "0.05", "--dynamics", "-o", out]
    status, printed, err = run(capsys, *argv)
    assert (status, printed) == (2, "")
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["torques.csv"]  # nothing else written


# ------------------------------------------------------------------ plots


def test_no_legend_is_placed_by_the_best_search(monkeypatch, puma_compiled):
    """loc="best" costs a test of every point per candidate place (minutes on a million
    samples): every trajectory plot must give its legends a fixed place."""
    from kinerr.output import plots

    def refuse(*args, **kwargs):
        raise AssertionError('a legend asked for loc="best"')

    monkeypatch.setattr(matplotlib.legend.Legend, "_find_best_position", refuse)
    robot, model, evaluator = puma_compiled
    inputs = example_inputs(robot)
    trajectory = _motion(robot)
    result = evaluate_trajectory(derive_model(robot), trajectory, inputs)
    torques = trajectory_torques(model, trajectory, inputs, evaluator)
    for png in (plots.contributions_png(result, 3), plots.delta_norms_png(result), plots.torques_png(torques)):
        assert png[:8] == PNG
    hist = plots.calibration_histogram_png({"fit_after": [0.1, 0.2, 0.3], "holdout_after": [0.2]}, "h")
    assert hist[:8] == PNG


def test_the_best_search_guard_can_fail(monkeypatch):
    """The guard above sees a legend left at matplotlib's default placement."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    calls = []
    monkeypatch.setattr(matplotlib.legend.Legend, "_find_best_position", lambda *a, **k: calls.append(1) or (0, 0))
    figure = Figure()
    ax = figure.subplots()
    ax.plot([0, 1], [0, 1], label="x")
    ax.legend()
    FigureCanvasAgg(figure).draw()
    assert calls
