"""Outputs that say what they wrote and files a person can read (issue 22, in part): the writers'
"wrote" lines, export-urdf's note on what URDF cannot hold, plan-poses' rounding, and a typo in a
robot file's [tolerances] caught by every command."""

from __future__ import annotations

import re
from pathlib import Path

from helpers.cli import fails, run

BUILTIN = Path(__file__).parents[2] / "kinerr" / "robot" / "builtin"


def test_simulate_measurements_says_what_it_wrote(capsys, tmp_path):
    out = tmp_path / "m.csv"
    status, text, _ = run(capsys, "simulate-measurements", "puma-560", "--poses", "7", "-o", out)
    assert status == 0
    truth = tmp_path / "m.truth.json"
    assert (
        text == f"wrote {out} (7 simulated poses)\nwrote {truth} (the truth: the errors and the setup that made them)\n"
    )
    assert len(out.read_text().splitlines()) == 8


def test_export_urdf_names_the_rotor_inertias_it_cannot_write(capsys, tmp_path):
    out = tmp_path / "p.urdf"
    status, text, err = run(capsys, "export-urdf", "puma-560", "-o", out)
    assert status == 0
    assert text == f"wrote {out} (nominal chain, 6 joints)\n"
    assert err.startswith(
        "kinerr: note: URDF cannot hold the drives' rotor inertias Ia (kg m^2; Pinocchio's armature): joint 1"
    )
    assert "written in the file's <kinerr> element" in err
    assert err.count("\n") == 1
    status, _, err = run(capsys, "export-urdf", "ur5", "-o", tmp_path / "u.urdf")  # no Ia: no note
    assert (status, err) == (0, "")


def test_plan_poses_writes_poses_rounded_to_a_thousandth_of_a_degree(capsys, tmp_path):
    out = tmp_path / "poses.csv"
    assert run(capsys, "plan-poses", "puma-560", "--count", "10", "--candidates", "60", "-o", out)[0] == 0
    cells = [c for line in out.read_text().splitlines()[1:] for c in line.split(",")]
    assert len(cells) == 60
    assert all(re.fullmatch(r"-?\d+(\.\d{1,3})?", c) for c in cells), cells[:6]


def test_a_tolerance_for_an_error_the_model_has_not_is_refused_by_analyze(capsys, tmp_path):
    text = (BUILTIN / "fanuc-lr-mate-100ib.toml").read_text().replace("[tolerances]\n", "[tolerances]\nda7 = 0.1\n", 1)
    (tmp_path / "f.toml").write_text(text)
    for command in ("analyze", "plot"):
        fails(capsys, command, tmp_path / "f.toml", message="tolerances: tolerance for unknown error 'da7'")


def test_show_prints_a_saved_calibration_result(capsys, tmp_path):
    csv, saved = tmp_path / "m.csv", tmp_path / "r.json"
    assert run(capsys, "simulate-measurements", "puma-560", "--poses", "30", "--seed", "3", "-o", csv)[0] == 0
    status, table, _ = run(capsys, "calibrate", "puma-560", csv, "--save", saved)
    assert status == 0
    status, shown, err = run(capsys, "show", saved)
    assert (status, err) == (0, "")
    assert shown.startswith(f"kinerr calibration result {saved}: calibration of puma-560 (error model dh, position")
    # the error rows, the instrument frame and the residuals as calibrate printed them
    rows = [line for line in table.splitlines() if line.startswith(("dq", "dd", "da", "dalpha", "fit set", "  ["))]
    assert rows
    assert all(row in shown.splitlines() for row in rows)


def test_show_refuses_a_damaged_calibration_result_in_one_line(capsys, tmp_path):
    saved = tmp_path / "r.json"
    saved.write_text('{"robot": "puma-560", "measurement": "position", "errors": {}}')
    fails(capsys, "show", saved, message="not a kinerr calibration result")


def _writers(tmp_path):
    """Every command that writes files: (argv, the files it writes)."""
    m = tmp_path / "m.csv"
    return [
        (["simulate-measurements", "ur5", "--poses", "30", "--seed", "1", "-o", m], [m, tmp_path / "m.truth.json"]),
        (
            ["calibrate", "ur5", m, "-o", tmp_path / "c.toml", "--save", tmp_path / "c.mat"],
            [tmp_path / "c.toml", tmp_path / "c.mat"],
        ),
        (["analyze", "ur5", "--save", tmp_path / "w.json"], [tmp_path / "w.json"]),
        (["derive", "ur5", "--save", tmp_path / "w.mat"], [tmp_path / "w.mat"]),
        (["dynamics", "ur5", "--save", tmp_path / "d.json"], [tmp_path / "d.json"]),
        (["codegen", "ur5", "--lang", "c", "-o", tmp_path / "k.c"], [tmp_path / "k.c", tmp_path / "k.h"]),
        (["codegen", "ur5", "--lang", "python", "-o", tmp_path / "k.py"], [tmp_path / "k.py"]),
        (["export-urdf", "ur5", "-o", tmp_path / "u.urdf"], [tmp_path / "u.urdf"]),
        (["import-urdf", tmp_path / "u.urdf", "-o", tmp_path / "u.toml"], [tmp_path / "u.toml"]),
        (["plot", "ur5", "-o", tmp_path / "p.png"], [tmp_path / "p.png"]),
        (
            ["trajectory", "ur5", "--waypoints", "0,0,0,0,0,0;10,10,10,10,10,10", "-o", tmp_path / "t"],
            [
                tmp_path / "t" / name
                for name in ("trajectory.csv", "contributions.csv", "delta_norms.png", "contributions.png")
            ],
        ),
    ]


def test_every_writer_says_one_line_per_file_and_quiet_silences_it(capsys, tmp_path):
    for argv, files in _writers(tmp_path):
        status, out, err = run(capsys, *argv)
        assert status == 0, (argv, err)
        # on stdout, or on stderr where stdout holds data (derive's equations)
        said = [line for line in (out + err).splitlines() if line.startswith("wrote ")]
        assert [line.split(" ")[1] for line in said] == [str(f) for f in files], (argv, out)
        assert all(re.fullmatch(r"wrote \S+ \(.+\)", line) for line in said), said
        assert all(f.stat().st_size > 0 for f in files)
    for argv, files in _writers(tmp_path / "quiet"):
        (tmp_path / "quiet").mkdir(exist_ok=True)
        status, out, err = run(capsys, *argv, "--quiet")
        assert status == 0
        assert "wrote " not in out + err, (argv, out)
        assert all(f.exists() for f in files)


def test_the_wrote_line_goes_to_stderr_where_stdout_is_json(capsys, tmp_path):
    import json

    status, out, err = run(capsys, "analyze", "ur5", "--format", "json", "--save", tmp_path / "w.json")
    assert status == 0
    json.loads(out)  # stdout is the JSON alone
    assert err == f"wrote {tmp_path / 'w.json'} (workspace: the model and this analysis)\n"


def test_export_urdf_writes_only_a_urdf_file(capsys, tmp_path):
    data = tmp_path / "m.csv"
    data.write_text("q1,q2\n1,2\n")
    fails(capsys, "export-urdf", "puma-560", "-o", data, message="give the path of a .urdf (or .xml) file")
    assert data.read_text() == "q1,q2\n1,2\n"  # the user's file is not overwritten
    assert run(capsys, "export-urdf", "ur5", "-o", tmp_path / "u.xml")[0] == 0
