"""``kinerr plan-poses`` in a real cell (issue 22, item 4): --range, --floor, --box, --instrument with
--acceptance and --link-radius, the rounding to 0.001 deg, --plot, the 'wrote' lines, and bad input in
one line with nothing written. The chosen poses are checked with chain_frames (kinerr.numeric.frames),
not with the filter's own frames."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from helpers.cli import fails, run

from kinerr.numeric import example_inputs
from kinerr.numeric.frames import FrameEvaluator, chain_frames
from kinerr.numeric.inputs import with_overrides
from kinerr.robot import load_robot
from kinerr.symbolic import derive_model

PUMA = "puma-560"
TARGET = np.array([0.0, 0.0, 50.0])
FLOOR = -200.0
BOX = ((-800.0, 800.0), (-700.0, 900.0), (-200.0, 1100.0))
INSTRUMENT = np.array([2000.0, 300.0, 400.0])
CELL = [
    "--target",
    "0,0,50",
    f"--floor={FLOOR:g}",
    "--box=" + ",".join(f"{lo:g}:{hi:g}" for lo, hi in BOX),
    "--range",
    "q2=-30:120",
    "--instrument",
    ",".join(f"{v:g}" for v in INSTRUMENT),
    "--acceptance",
    "60",
    "--link-radius",
    "40",
]


@pytest.fixture(scope="module")
def puma_model():
    return derive_model(load_robot(PUMA))


def read_poses(path):
    lines = path.read_text().splitlines()
    assert lines[0] == "q1,q2,q3,q4,q5,q6"
    return lines[1:], np.array([[float(c) for c in line.split(",")] for line in lines[1:]])


def frames_of(model, poses):
    """(origins (n+2, 3), target point (3,), tool z axis (3,)) of each pose, nominal, from chain_frames."""
    evaluator, base = FrameEvaluator(model), example_inputs(model.robot)
    out = []
    for q in poses:
        f = chain_frames(model, with_overrides(model.robot, base, q=list(q)), exaggeration=1.0, evaluator=evaluator)
        R = f.nominal_rotations[-1]
        out.append((f.nominal_origins, f.nominal_origins[-1] + R @ TARGET, R[:, 2]))
    return out


def test_a_plan_in_a_cell_keeps_every_pose_in_it(capsys, tmp_path, puma_model):
    out, plot = tmp_path / "poses.csv", tmp_path / "poses.png"
    args = ["plan-poses", PUMA, "--count", "20", "--candidates", "2000", "--seed", "1", *CELL]
    status, text, err = run(capsys, *args, "-o", out, "--plot", plot)
    assert (status, err) == (0, ""), err
    assert text.endswith(f"wrote {out} (20 poses, q1..q6)\nwrote {plot} (20 poses drawn over one another)\n")
    kept = int(re.search(r"cell constraints: (\d+) of 2000 candidates kept", text).group(1))
    assert 20 <= kept < 2000
    for name in ("joint ranges q2 -30:120", "floor:", "box:", "acceptance:", "line of sight:"):
        assert re.search(rf"    {re.escape(name)}.*: removes \d+ alone, \d+ in turn", text), (name, text)
    cells, poses = read_poses(out)
    assert poses.shape == (20, 6)
    # rounded to 0.001 deg: at most three decimals in the file
    assert all(re.fullmatch(r"-?\d+(\.\d{1,3})?", c) for line in cells for c in line.split(",")), cells[:2]
    assert np.all((poses[:, 1] >= -30.0) & (poses[:, 1] <= 120.0))  # --range
    lo, hi = np.array(BOX).T
    for origins, point, z in frames_of(puma_model, poses):
        points = np.vstack([origins[1:], point])  # every joint origin, the tool origin, the target
        assert np.all(points[:, 2] >= FLOOR)
        assert np.all((points >= lo) & (points <= hi))
        sight = INSTRUMENT - point
        assert np.degrees(np.arccos(sight @ z / np.linalg.norm(sight))) <= 60.0 + 1e-9
    # --plot: a non-empty PNG
    data = plot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000


def test_json_says_which_constraints_were_applied_and_what_they_removed(capsys, tmp_path):
    out = tmp_path / "poses.csv"
    args = ["plan-poses", PUMA, "--count", "20", "--candidates", "1500", "--seed", "2", *CELL, "--format", "json"]
    status, text, err = run(capsys, *args, "-o", out)
    assert status == 0
    assert err == f"wrote {out} (20 poses, q1..q6)\n"  # stdout is the JSON alone
    plan = json.loads(text)
    constraints = plan["constraints"]
    applied = [entry["constraint"] for entry in constraints["applied"]]
    assert applied == ["range", "floor", "box", "acceptance", "sight"]
    assert constraints["candidates_drawn"] == 1500
    removed = sum(entry["removed_in_turn"] for entry in constraints["applied"])
    assert constraints["candidates_kept"] == 1500 - removed
    assert all(entry["removed_alone"] >= entry["removed_in_turn"] for entry in constraints["applied"])
    assert constraints["floor_mm"] == FLOOR
    assert constraints["box_mm"] == [list(side) for side in BOX]
    assert constraints["ranges"] == {"q2": [-30.0, 120.0]}
    assert constraints["acceptance_deg"] == 60.0
    assert constraints["link_radius_mm"] == 40.0
    assert plan["rounding"] == 0.001
    poses = np.array(plan["poses"])
    np.testing.assert_array_equal(poses, np.round(poses, 3))
    np.testing.assert_array_equal(poses, read_poses(out)[1])


def test_no_cell_no_constraints_and_quiet(capsys, tmp_path):
    out = tmp_path / "poses.csv"
    status, text, err = run(capsys, "plan-poses", PUMA, "--count", "10", "--candidates", "100", "-o", out, "-q")
    assert (status, err) == (0, "")
    assert "cell constraints" not in text
    assert "wrote" not in text
    assert len(read_poses(out)[0]) == 10
    status, text, _ = run(capsys, "plan-poses", PUMA, "--count", "10", "--candidates", "100", "--format", "json")
    assert json.loads(text)["constraints"]["applied"] == []


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--box=100:-100,0:1,0:1"], "--box: x from 100 to -100 mm: the minimum must be below the maximum"),
        (["--box", "1:2,3:4"], "--box: expected XMIN:XMAX,YMIN:YMAX,ZMIN:ZMAX"),
        (["--range", "q2=-30:300"], "--range q2=-30:300 deg: outside joint 2's limits"),
        (["--range", "q9=0:1"], "--range q9: the robot has 6 joints"),
        (["--range", "q2=60:-30"], "the lower value 60 is above the upper value -30"),
        (["--range", "q2:0:1"], "--range: expected QI=LO:HI"),
        (["--range", "q2=0:1", "--range", "q2=0:2"], "--range: q2 is given twice"),
        (["--floor", "x"], "--floor"),
        (["--instrument", "1,2,3"], "--instrument and --acceptance go together"),
        (["--acceptance", "30"], "--instrument and --acceptance go together"),
        (["--instrument", "1,2,3", "--acceptance", "0"], "--acceptance: expected a half-angle above 0"),
        (["--instrument", "1,2,3", "--acceptance", "30", "--link-radius", "0"], "--link-radius: expected a radius"),
        (["--link-radius", "5"], "--link-radius: give --instrument"),
        (["--floor", "2000"], "only 0 of 300 candidate poses meet the cell constraints"),
        (["--floor", "400"], "the floor constraint removed the most"),
    ],
)
def test_bad_input_is_one_line_and_nothing_is_written(capsys, tmp_path, extra, message):
    out, plot = tmp_path / "poses.csv", tmp_path / "poses.png"
    args = ["plan-poses", PUMA, "--count", "20", "--candidates", "300", *extra, "-o", out, "--plot", plot]
    fails(capsys, *args, message=message)
    assert not out.exists()
    assert not plot.exists()
    assert list(tmp_path.iterdir()) == []


def test_plot_must_be_a_png(capsys, tmp_path):
    fails(capsys, "plan-poses", PUMA, "--count", "10", "--plot", tmp_path / "p.svg", message="give the path of a .png")


def test_the_picture_draws_each_pose_once_faint(puma_model):
    from kinerr.analysis.calibration import measurement_model, random_poses
    from kinerr.analysis.calibration.cell import CellConstraints, pose_frames
    from kinerr.output.pose_plot import POSE_ALPHA, poses_figure

    mm = measurement_model(puma_model)
    poses = random_poses(mm, 7, seed=2)
    frames = pose_frames(mm, poses, TARGET)
    cell = CellConstraints(floor=FLOOR, box=BOX, instrument=INSTRUMENT, acceptance=60.0)
    (ax,) = poses_figure(frames, "seven poses", cell).axes
    chains = [line for line in ax.lines if line.get_alpha() == POSE_ALPHA]
    assert len(chains) == 7
    for line, (origins, _, _) in zip(chains, frames_of(puma_model, poses)):
        x, y, z = line.get_data_3d()
        np.testing.assert_allclose(np.column_stack([x, y, z]), origins, atol=1e-9)
    box_edges = [line for line in ax.lines if line.get_linestyle() == "--"]
    assert len(box_edges) == 12
