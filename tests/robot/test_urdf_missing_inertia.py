"""import-urdf with links whose inertial data are zero, missing or broken: imported without
inertial data for that link (``missing = true``) with one note; kinematics, calibration and
export work; the dynamics name the link. Links outside --base..--tip never stop an import."""

import re

import numpy as np
import pytest

from kinerr.analysis.calibration import MeasurementSetup, identify, simulate
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.robot import robot_from_toml_text
from kinerr.robot.urdf import import_urdf
from kinerr.symbolic import derive_dynamics, derive_model

GOOD = '<inertial><origin xyz="{c}" rpy="0 0 0"/><mass value="{m}"/>' + (
    '<inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
)
ZERO = (
    '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/>'
    '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>'
)
NO_INERTIA = '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.3"/></inertial>'
NO_MASS = (
    '<inertial><origin xyz="0 0 0" rpy="0 0 0"/>'
    '<inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>'
)
NEGATIVE = (
    '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="-1"/>'
    '<inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>'
)


def _arm(tool: str = ZERO, finger: str = NEGATIVE, finger_origin: str = "0.05 0 0") -> str:
    """base -j1- l1 -j2- l2 =j3 (fixed)= tool -j4 (prismatic)- finger."""
    joint = (
        '<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><origin xyz="{o}" rpy="0 0 0"/>'
        '<axis xyz="{a}"/><limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/></joint>'
    )
    return (
        '<robot name="arm"><link name="base"/>'
        f'<link name="l1">{GOOD.format(c="0 0 0.1", m=2)}</link>'
        f'<link name="l2">{GOOD.format(c="0.1 0 0", m=1)}</link>'
        f'<link name="tool">{tool}</link><link name="finger">{finger}</link>'
        + joint.format(n="j1", t="revolute", p="base", c="l1", o="0 0 0.3", a="0 0 1", lo=-3, hi=3)
        + joint.format(n="j2", t="revolute", p="l1", c="l2", o="0 0 0.2", a="0 1 0", lo=-2, hi=2)
        + '<joint name="j3" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>'
        + joint.format(n="j4", t="prismatic", p="tool", c="finger", o=finger_origin, a="1 0 0", lo=0, hi=0.04)
        + "</robot>"
    )


@pytest.fixture
def arm(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(_arm())
    return path


def test_zero_inertia_tool_link_imports_without_its_inertial_data(arm, tmp_path, capsys):
    text, notes = import_urdf(arm, "base", "tool")
    robot = robot_from_toml_text(text, "arm.toml")
    assert robot.links_without_inertial_data == (2,)
    assert not robot.has_inertial_data
    assert float(robot.joints[0].inertial.mass) == pytest.approx(2.0)  # link 1 keeps its data
    zero = [note for note in notes if note.startswith("link 'tool'")]
    assert len(zero) == 1
    assert zero[0].startswith("link 'tool': its <inertia> is zero (mass 0.2 kg): link 2 ('l2') is imported without")
    assert "missing = true" in text
    # on the command line: one note per such link, on stderr, and the file reads back
    out = tmp_path / "arm.toml"
    assert main(["import-urdf", str(arm), "--base", "base", "--tip", "tool", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("kinerr: note: link 'tool': its <inertia> is zero") == 1
    assert out.read_text() == text


def test_kinematics_calibration_and_export_work_the_dynamics_name_the_link(arm, tmp_path, capsys):
    robot_file = tmp_path / "arm.toml"
    assert main(["import-urdf", str(arm), "--base", "base", "--tip", "tool", "-o", str(robot_file)]) == 0
    capsys.readouterr()
    assert main(["analyze", str(robot_file)]) == 0
    assert main(["export-urdf", str(robot_file), "-o", str(tmp_path / "back.urdf")]) == 0
    capsys.readouterr()
    robot = robot_from_toml_text(robot_file.read_text(), str(robot_file))
    model = derive_model(robot)
    q = np.random.default_rng(1).uniform(-60, 60, (20, 2))
    truth = MeasurementSetup(target=[10.0, 20.0, 30.0])
    data = simulate(model, q, {"dx2": 0.3}, truth)
    fit = identify(model, q, data.measured, MeasurementSetup(target=[10.0, 20.0, 30.0]))
    assert fit.rms < 1e-6
    message = "link 2 (moved by joint 2 (j2)) has no inertial data"
    with pytest.raises(KinerrError, match=re.escape(message)):
        derive_dynamics(robot)
    for argv in (
        ["dynamics", str(robot_file)],
        ["trajectory", str(robot_file), "--dynamics", "--waypoints", "0,0;10,10"],
    ):
        status = main(argv)
        err = capsys.readouterr().err
        assert status == 2, argv
        assert err.startswith("kinerr: error: "), err
        assert err.count("\n") == 1, err
        assert message in err, err


@pytest.mark.parametrize(
    ("tool", "reason"),
    [(NO_INERTIA, "its <inertial> has a mass (0.3 kg) but no <inertia>"), (NO_MASS, "its <inertial> has no <mass>")],
)
def test_missing_inertia_or_mass_is_a_note_too(tmp_path, tool, reason):
    path = tmp_path / "arm.urdf"
    path.write_text(_arm(tool=tool, finger=GOOD.format(c="0 0 0", m=0.1)))
    text, notes = import_urdf(path, "base", "tool")
    assert [n for n in notes if n.startswith("link 'tool'")] == [
        f"link 'tool': {reason}: link 2 ('l2') is imported without inertial data (missing = true; "
        "kinematics, calibration and export work, the dynamic model needs its data)"
    ]
    assert robot_from_toml_text(text, "arm.toml").links_without_inertial_data == (2,)


def test_a_broken_link_outside_the_chain_never_stops_the_import(arm):
    # finger (mass -1) hangs beyond the tip 'l2': a note, and link 2 has no inertial data
    text, notes = import_urdf(arm, "base", "l2")
    assert any(n.startswith("link 'finger': <inertial>: the mass -1 kg is negative: link 2") for n in notes)
    assert robot_from_toml_text(text, "arm.toml").links_without_inertial_data == (2,)
    # within the chain (the default tip is 'finger') it is refused, naming the link
    with pytest.raises(KinerrError, match="link 'finger': <inertial>: the mass -1 kg is negative"):
        import_urdf(arm)


def test_an_unusable_joint_outside_the_chain_never_stops_the_import(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(_arm(tool=GOOD.format(c="0 0 0", m=0.1), finger_origin="0 1e10 0"))
    text, notes = import_urdf(path, "base", "tool")
    assert any(n.startswith("joint 'j4' is not in the chain and unusable") for n in notes)
    robot = robot_from_toml_text(text, "arm.toml")
    assert robot.links_without_inertial_data == (2,)
    assert robot.n == 2


def test_good_links_are_imported_as_before(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(_arm(tool=GOOD.format(c="0 0 0", m=0.1), finger=GOOD.format(c="0 0 0", m=0.1)))
    text, notes = import_urdf(path, "base", "tool")
    assert "missing" not in text
    assert not any("inertial data" in n for n in notes)
    robot = robot_from_toml_text(text, "arm.toml")
    assert robot.has_inertial_data
    assert robot.links_without_inertial_data == ()
    assert float(robot.joints[1].inertial.mass) == pytest.approx(1.0 + 0.1 + 0.1)


ROBOT = """
name = "two"
[[dh]]
theta = 0
d = 100
a = 200
alpha = 0
[dh.inertial]
mass = 2
com = [0, 0, 0]
inertia = [0.01, 0.01, 0.01, 0, 0, 0]
[[dh]]
theta = 0
d = 0
a = 150
alpha = 0
[dh.inertial]
{second}
"""


def test_missing_true_in_a_robot_file(capsys):
    robot = robot_from_toml_text(ROBOT.format(second="missing = true\nfv = 0.5"), "two.toml")
    assert robot.links_without_inertial_data == (2,)
    assert float(robot.joints[1].drive.fv) == 0.5
    with pytest.raises(KinerrError, match=r"two.toml: link 2 \(moved by joint 2\) has no inertial data"):
        derive_dynamics(robot)
    for second in ("missing = false", "missing = true\nmass = 1\ncom = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]"):
        with pytest.raises(KinerrError, match=r"inertial\.missing: only `missing = true`"):
            robot_from_toml_text(ROBOT.format(second=second), "two.toml")
