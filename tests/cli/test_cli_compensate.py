"""``kinerr compensate``: Cartesian targets (``--targets``, ``--as-nominal-targets``), the
per-row statuses and step warnings, kinerr's own trajectory CSV, exit 3, bad input.

The round trips are checked with the forward kinematics of kinerr.numeric.Evaluator (an
independent compilation of the whole model), not with the Newton code that solved them."""

import csv
import io
import json
import math
import re
import shlex
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import fails, run
from scipy.spatial.transform import Rotation

from kinerr.analysis.calibration import CompensationModel, compensate, rotation_log
from kinerr.analysis.calibration.cartesian import compensate_targets
from kinerr.cli import main
from kinerr.numeric import Evaluator, example_inputs
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def calibrated_puma(tmp_path_factory):
    """A PUMA 560 robot file calibrated from 40 simulated poses (the example errors as truth)."""
    folder = tmp_path_factory.mktemp("calibrated")
    measured, robot = folder / "m.csv", folder / "calibrated.toml"
    assert main(["simulate-measurements", "puma-560", "--poses", "40", "--seed", "1", "--noise", "0.001",
                 "-o", str(measured), "-q"]) == 0  # fmt: skip
    assert main(["calibrate", "puma-560", str(measured), "-o", str(robot), "-q"]) == 0
    return robot


def real_forward(robot_path, q):
    """The real tool frame (the robot file's example errors) at ``q`` by the Evaluator: p (N, 3), R (N, 3, 3)."""
    robot = load_robot(str(robot_path))
    ev = Evaluator(derive_model(robot))
    ex = example_inputs(robot)
    named = {f"dq{i}": v for i, v in enumerate(ex.dq, start=1)} | dict(ex.errors)
    errors = np.array([named.get(e.name, 0.0) for e in ev.errors])
    return _forward(ev, q, errors)


def _forward(ev, q, errors):
    q = np.atleast_2d(q)
    zeros = np.zeros_like(q)
    raw = ev.raw(ev.arguments(q, zeros, zeros, errors, [v for _, v in ev.model.robot.parameters]))
    return raw[:, 0:3], raw[:, 3:12].reshape(-1, 3, 3)


def nominal_forward(robot_path, q):
    robot = load_robot(str(robot_path))
    ev = Evaluator(derive_model(robot))
    return _forward(ev, q, np.zeros(len(ev.errors)))


def regular_path(name, count, seed):
    """A straight joint-space path of regular poses (smallest singular value of the
    Jacobian, m/rad and rad/rad, above 0.1) within the limits less 15 deg."""
    robot = load_robot(name)
    cm = CompensationModel(derive_model(robot))
    limits = np.asarray(robot.joint_limits, float)
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, count)[:, None]
    for _ in range(200):
        a, b = rng.uniform(limits[:, 0] + 15, limits[:, 1] - 15, (2, cm.n))
        q = a + np.clip(b - a, -40, 40) * s
        _, R, dp, dR = cm.terms(q)
        w = np.einsum("nabk,ncb->nkac", dR, R)
        Jw = np.stack([w[:, :, 2, 1], w[:, :, 0, 2], w[:, :, 1, 0]], axis=1)
        J = np.concatenate([dp / 1000.0, Jw], axis=1) / (math.pi / 180)
        if np.linalg.svd(J, compute_uv=False)[:, 5].min() > 0.1:
            return q
    raise AssertionError("no regular path")


def write_targets(path, p, R, t=None):
    rv = Rotation.from_matrix(R).as_rotvec(degrees=True)
    header = (["t"] if t is not None else []) + ["x", "y", "z", "rx", "ry", "rz"]
    rows = [
        ([repr(float(t[k]))] if t is not None else []) + [repr(float(v)) for v in (*p[k], *rv[k])]
        for k in range(len(p))
    ]
    path.write_text(",".join(header) + "\n" + "".join(",".join(r) + "\n" for r in rows))


def read_rows(path):
    return list(csv.DictReader(io.StringIO(Path(path).read_text())))


def joints(rows, n):
    return np.array([[float(r[f"q{i}"]) for i in range(1, n + 1)] for r in rows])


def angle_deg(R1, R2):
    return np.degrees(np.linalg.norm(rotation_log(np.transpose(R1, (0, 2, 1)) @ R2), axis=1))


@pytest.mark.parametrize("robot", ["calibrated", "franka-panda"])
def test_cartesian_targets_round_trip(robot, calibrated_puma, tmp_path, capsys):
    """Targets = the real robot's tool at a path -> joint commands -> the real tool (Evaluator) at
    the targets, within 1e-6 mm and 1e-6 deg; every row ok, exit 0, the file said."""
    name = "puma-560" if robot == "calibrated" else "franka-panda"
    path = calibrated_puma if robot == "calibrated" else name
    q = regular_path(name, 20, seed=3)
    p, R = real_forward(path, q)
    targets, out = tmp_path / "targets.csv", tmp_path / "commands.csv"
    write_targets(targets, p, R, t=np.arange(len(q)) * 0.5)
    seed = ",".join(f"{v:.3f}" for v in q[0] + 0.5)
    status, text, err = run(capsys, "compensate", path, "--targets", targets, f"--seed-q={seed}", "-o", out)
    assert status == 0, err
    assert err == ""
    assert f"wrote {out} (joint commands of the real robot, with each row's status)" in text
    assert re.search(r"status +ok 20, residual 0, limit 0, unreachable 0", text)
    rows = read_rows(out)
    assert list(rows[0]) == ["t", *[f"q{i}" for i in range(1, len(q[0]) + 1)], "status", "residual_mm",
                             "residual_deg", "max_step", "step_warning"]  # fmt: skip
    assert [r["status"] for r in rows] == ["ok"] * 20
    assert [float(r["t"]) for r in rows] == pytest.approx(np.arange(20) * 0.5)
    q_c = joints(rows, len(q[0]))
    p_real, R_real = real_forward(path, q_c)
    assert np.linalg.norm(p_real - p, axis=1).max() < 1e-6
    assert angle_deg(R, R_real).max() < 1e-6
    if name == "puma-560":
        np.testing.assert_allclose(q_c, q, atol=1e-6)  # six joints: the path's own branch


def test_nominal_targets_round_trip(calibrated_puma, tmp_path, capsys):
    """--as-nominal-targets: T' = FK_nominal(q_real). A controller's nominal inverse kinematics of
    T' (on the branch of the seed) gives the real commands back, and the real robot there is at T."""
    q = regular_path("puma-560", 15, seed=4)
    p, R = real_forward(calibrated_puma, q)
    targets, out = tmp_path / "targets.csv", tmp_path / "nominal.csv"
    write_targets(targets, p, R)
    seed = ",".join(f"{v:.3f}" for v in q[0] + 0.5)
    argv = ["compensate", calibrated_puma, "--targets", targets, f"--seed-q={seed}"]
    status, _, err = run(capsys, *argv, "--as-nominal-targets", "-o", out)
    assert status == 0, err
    rows = read_rows(out)
    assert list(rows[0])[:6] == ["x", "y", "z", "rx", "ry", "rz"]
    p_nom = np.array([[float(r[c]) for c in "xyz"] for r in rows])
    R_nom = Rotation.from_rotvec([[float(r[c]) for c in ("rx", "ry", "rz")] for r in rows], degrees=True).as_matrix()
    q_real = joints(rows, 6)
    # the written targets are the nominal robot's tool at the real commands (Evaluator)
    p_check, R_check = nominal_forward(calibrated_puma, q_real)
    assert np.linalg.norm(p_check - p_nom, axis=1).max() < 1e-9
    assert angle_deg(R_check, R_nom).max() < 1e-9
    assert np.linalg.norm(p_nom - p, axis=1).min() > 0.05  # pre-distorted: not the targets
    # the controller: nominal inverse kinematics of T' (no errors), from a seed off the solution
    model = derive_model(load_robot("puma-560"))
    back = compensate_targets(model, p_nom, R_nom, {}, seed=q_real[0] + 1.0)
    assert list(back.status) == ["ok"] * 15
    np.testing.assert_allclose(back.q_command, q_real, atol=1e-6)
    p_real, R_real = real_forward(calibrated_puma, back.q_command)
    assert np.linalg.norm(p_real - p, axis=1).max() < 1e-6
    assert angle_deg(R, R_real).max() < 1e-6


def test_a_path_through_the_wrist_singularity_is_written_whole(tmp_path, capsys):
    """The PUMA's nominal path with q5 from 2 to -2 deg: the real robot (example errors) cannot
    reach the nominal orientation at q5 = 0 without swinging q4 and q6; the rows there are
    'residual' (damped), the others ok, all rows written, exit 3; with --max-step 0.2 the
    steps are flagged per row and once on stderr."""
    trajectory, out = tmp_path / "wrist.csv", tmp_path / "c.csv"
    q5 = np.linspace(2.0, -2.0, 41)
    trajectory.write_text(
        "t,q1,q2,q3,q4,q5,q6\n" + "".join(f"{k * 0.1!r},10,20,-30,40,{float(v)!r},60\n" for k, v in enumerate(q5))
    )
    status, text, err = run(capsys, "compensate", "puma-560", "--csv", trajectory, "-o", out, "--max-step", "0.2")
    assert status == 3
    counts = re.search(r"status +ok (\d+), residual (\d+), limit 0, unreachable 0", text)
    assert counts, text
    assert int(counts[2]) >= 1
    assert int(counts[1]) + int(counts[2]) == 41
    assert len(read_rows(out)) == 41
    notes = err.splitlines()
    assert len(notes) == 1
    assert notes[0].startswith("kinerr: note: ")
    assert "--max-step 0.2" in notes[0]
    status, text, err = run(capsys, "compensate", "puma-560", "--csv", trajectory, "--format", "json", "-q")
    data = json.loads(text)
    assert status == 3
    assert data["rows"][20]["status"] == "residual"
    assert 0 < data["orientation_error_deg"]["after"][20] < 0.01
    assert data["summary"]["status"]["residual"] == int(counts[2])
    assert data["summary"]["worst_step"]["value"] < 1.0  # no wrist swing
    assert data["summary"]["rows_over_max_step"] == 0  # the default --max-step (10)
    # Cartesian targets through the same singularity (the nominal tool along the path)
    p, R = nominal_forward("puma-560", np.column_stack([np.tile([10, 20, -30, 40], (41, 1)), q5, np.full(41, 60.0)]))
    targets = tmp_path / "targets.csv"
    write_targets(targets, p, R)
    argv = ["compensate", "puma-560", "--targets", targets, "--seed-q", "10,20,-30,40,2,60", "-o", out]
    status, text, err = run(capsys, *argv, "--max-step", "0.05")
    assert status == 3
    rows = read_rows(out)
    assert len(rows) == 41
    assert {r["status"] for r in rows} == {"ok", "residual"}
    assert any(r["step_warning"] for r in rows)
    assert all(float(r["max_step"]) > 0.05 for r in rows if r["step_warning"])
    assert err.count("kinerr: note: ") == 1


def test_kinerr_s_own_trajectory_csv_is_accepted(tmp_path, capsys):
    folder = tmp_path / "traj"
    assert main(["trajectory", "puma-560", "--waypoints", "0,10,0,0,30,0;20,-30,40,20,50,30", "--dt", "0.05",
                 "-o", str(folder), "-q"]) == 0  # fmt: skip
    capsys.readouterr()
    trajectory = folder / "trajectory.csv"
    assert "nominal_position_x" in trajectory.read_text().splitlines()[0]
    out = tmp_path / "c.csv"
    status, text, err = run(capsys, "compensate", "puma-560", "--csv", trajectory, "-o", out)
    assert status == 0, err
    assert err.count("\n") == 1
    assert err.startswith("kinerr: note: ")
    assert "columns ignored (nominal_position_x" in err
    assert "rows                21" in text
    assert f"wrote {out} (the compensated joint trajectory t, q1..qn)" in text
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    source = np.loadtxt(trajectory, delimiter=",", skiprows=1)
    assert written.shape == (21, 7)
    np.testing.assert_array_equal(written[:, 0], source[:, 0])
    model = derive_model(load_robot("puma-560"))
    expected = compensate(model, source[:, 1:7], None, load_robot("puma-560").joint_limits)
    np.testing.assert_allclose(written[:, 1:], expected.q_command, atol=1e-12)
    # the compensated trajectory reads back as a trajectory
    assert main(["trajectory", "puma-560", "--csv", str(out), "-o", str(tmp_path / "again"), "-q"]) == 0


def test_exit_3_when_a_target_is_out_of_reach(tmp_path, capsys):
    targets, out = tmp_path / "t.csv", tmp_path / "c.csv"
    targets.write_text("x,y,z\n400,100,300\n3000,0,0\n410,100,300\n")
    status, text, _err = run(capsys, "compensate", "puma-560", "--targets", targets, "-o", out)
    assert status == 3
    assert re.search(r"status +ok 2, residual 0, limit 0, unreachable 1", text)
    rows = read_rows(out)
    assert [r["status"] for r in rows] == ["ok", "unreachable", "ok"]
    assert "residual_deg" not in rows[0]  # position targets: no orientation residual
    assert float(rows[1]["residual_mm"]) > 1000
    p_real, _ = real_forward("puma-560", joints(rows, 6)[[0, 2]])
    np.testing.assert_allclose(p_real, [[400, 100, 300], [410, 100, 300]], atol=1e-6)
    status, text, _ = run(capsys, "compensate", "puma-560", "--targets", targets, "--format", "json")
    assert status == 3
    data = json.loads(text)
    assert [r["status"] for r in data["rows"]] == ["ok", "unreachable", "ok"]
    assert data["summary"]["status"] == {"ok": 2, "residual": 0, "limit": 0, "unreachable": 1}


def test_units_of_the_targets_file(tmp_path, capsys):
    """--units m and --joint-units rad: the targets (x, y, z in m, rx, ry, rz in rad) and the
    commands written (revolute joints in rad) as the file's."""
    q = regular_path("puma-560", 5, seed=6)
    p, R = real_forward("puma-560", q)
    mm, metres = tmp_path / "mm.csv", tmp_path / "m.csv"
    write_targets(mm, p, R)
    rv = Rotation.from_matrix(R).as_rotvec()
    metres.write_text(
        "x,y,z,rx,ry,rz\n"
        + "".join(",".join(repr(float(v)) for v in [*(p[k] / 1000), *rv[k]]) + "\n" for k in range(5))
    )
    seed = ",".join(f"{v:.3f}" for v in q[0])
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["compensate", "puma-560", "--targets", str(mm), f"--seed-q={seed}", "-o", str(a), "-q"]) == 0
    argv = ["compensate", "puma-560", "--targets", str(metres), f"--seed-q={seed}", "-o", str(b), "-q"]
    assert main([*argv, "--units", "m", "--joint-units", "rad"]) == 0
    np.testing.assert_allclose(np.radians(joints(read_rows(a), 6)), joints(read_rows(b), 6), atol=1e-10)


def test_bad_input_is_one_line_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "c.csv"
    cases = [
        ("x,y\n1,2\n", [], "missing columns z"),
        ("x,y,z,rx\n400,100,300,1\n", [], "missing columns ry, rz"),
        ("x,y,z\n400,abc,300\n", [], "line 2, column y: 'abc' is not a number"),
        ("x,y,z,w\n400,100,300,1\n", [], "unknown column 'w'"),
        ("x,y,z\n", [], "no targets"),
        ("x,y,z\n4e9,0,0\n", [], "beyond the"),
        ("x,y,z\n400,100,300\n", ["--units", "cm"], "--units: expected m or mm"),
        ("x,y,z\n400,100,300\n", ["--joint-units", "grad"], "--joint-units: expected rad or deg"),
        ("x,y,z\n400,100,300\n", ["--max-step", "0"], "--max-step: expected one positive number"),
        ("x,y,z\n400,100,300\n", ["--seed-q", "1,2"], "--seed-q: expected 6 values"),
        ("x,y,z\n400,100,300\n", ["--seed-q", "0,0,0,0,0,900"], "--seed-q: q6 = 900 is outside"),
    ]
    for k, (text, extra, message) in enumerate(cases):
        targets = tmp_path / f"t{k}.csv"
        targets.write_text(text)
        fails(capsys, "compensate", "puma-560", "--targets", targets, "-o", out, *extra, message=message)
        assert not out.exists()
    fails(capsys, "compensate", "puma-560", "--csv", tmp_path / "t0.csv", "--as-nominal-targets", message="--targets")
    fails(capsys, "compensate", "puma-560", "--q", "0,0,0,0,0,0", "--seed-q", "0,0,0,0,0,0", message="--seed-q")
    fails(capsys, "compensate", "puma-560", "--targets", tmp_path / "t0.csv", "--q", "1,2,3,4,5,6",
          message="not allowed with argument")  # fmt: skip
    fails(capsys, "compensate", "puma-560", message="one of the arguments --q --csv is required")
    assert not out.exists()


def fenced_blocks(text):
    """``(language, content)`` of every fenced block of a Markdown text, in order."""
    blocks, language, lines = [], None, []
    for line in text.splitlines(keepends=True):
        if line.startswith("```"):
            if language is None:
                language, lines = line[3:].strip(), []
            else:
                blocks.append((language, "".join(lines)))
                language = None
        elif language is not None:
            lines.append(line)
    return blocks


def test_the_documented_commands_run(tmp_path, capsys, monkeypatch):
    """The sh blocks of docs/topics/calibration.md's last section 'Correct a program' run, in
    order, in a fresh folder with the targets file the section shows (exit 0, or 3 where the
    line says so), and print the tables the section shows."""
    page = (ROOT / "docs" / "topics" / "calibration.md").read_text()
    section = page.split("\n## Correct a program\n", 1)[1]
    assert "\n## " not in section  # the page ends with it
    blocks = fenced_blocks(section)
    targets = next(text for language, text in blocks if language == "text" and text.startswith("x,y,z"))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "targets.csv").write_text(targets)
    outputs = []
    for block in (text for language, text in blocks if language == "sh"):
        for line in block.strip().splitlines():
            command, _, comment = line.partition("  # ")
            argv = shlex.split(command)
            assert argv[0] == "kinerr"
            status = main(argv[1:])
            out, err = capsys.readouterr()
            assert status == (3 if "exit 3" in comment else 0), (command, err)
            outputs.append(out)
    assert len(outputs) == 6
    shown = [text for language, text in blocks if language == ""]
    assert len(shown) == 2
    for table in shown:
        assert any(table in out for out in outputs), table
