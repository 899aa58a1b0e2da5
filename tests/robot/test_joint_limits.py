"""Joint limits: the ``limits = [lo, hi]`` key of robot files (``[[joints]]``
tables and DH rows), its checks and messages, the example inside them, URDF
import and export of ``<limit lower upper>``, and the built-in robots' limits."""

import math
import re
from importlib import metadata, resources
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import run
from lxml import etree

from kinerr.errors import KinerrError
from kinerr.output import urdf_from_robot
from kinerr.robot import builtin_robot_names, load_robot, robot_from_toml_text, robot_text_from_urdf

ROBOTS_DIR = Path(
    metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots")
)
UR5_URDF = (ROBOTS_DIR / "ur_description/urdf/ur5_robot.urdf", "base_link", "tool0")

JOINTS_TOML = """\
name = "rp"
[parameters]
l1 = 100.0
[[joints]]
type = "revolute"
axis = "z"
limits = [-90, 120.5]
[[joints]]
type = "prismatic"
axis = "z"
origin = [0, 0, "l1"]
limits = [10, 250]
[[joints]]
type = "revolute"
axis = "x"
[example]
q = [30, 100, 400]
"""

DH_TOML = """\
name = "rrp-dh"
[parameters]
d1 = 300.0
a1 = 200.0
[[{key}]]
theta = 0
d = "d1"
a = "a1"
alpha = 90
limits = [-170, 170]
[[{key}]]
theta = 0
d = 0
a = 0
alpha = -90
[[{key}]]
type = "prismatic"
theta = 0
d = 0
a = 0
alpha = 0
limits = [0, 400]
[example]
q = [10, 20, 30]
"""


def _with(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


# ------------------------------------------------------------------ reading


def test_limits_from_joints_tables():
    robot = robot_from_toml_text(JOINTS_TOML, "rp.toml")
    assert [j.limits for j in robot.joints] == [(-90.0, 120.5), (10.0, 250.0), None]
    assert all(isinstance(v, float) for v in robot.joints[0].limits)
    limits = robot.joint_limits
    assert limits.shape == (3, 2)
    np.testing.assert_array_equal(limits, [[-90, 120.5], [10, 250], [-np.inf, np.inf]])
    limits[0, 0] = 0.0  # a copy: the frozen description is not changed
    assert robot.joint_limits[0, 0] == -90.0


@pytest.mark.parametrize("key", ["dh", "modified_dh"])
def test_limits_from_dh_rows(key):
    robot = robot_from_toml_text(DH_TOML.format(key=key), "rrp.toml")
    assert [j.limits for j in robot.joints] == [(-170.0, 170.0), None, (0.0, 400.0)]
    np.testing.assert_array_equal(robot.joint_limits[:, 1], [170, np.inf, 400])


def test_limits_kept_with_another_error_model():
    robot = load_robot("puma-560", error_model="full")
    assert robot.joints[1].limits == (-45.0, 225.0)


def test_no_limits_at_all():
    text = _with(_with(JOINTS_TOML, "limits = [-90, 120.5]\n", ""), "limits = [10, 250]\n", "")
    robot = robot_from_toml_text(text, "rp.toml")
    assert all(j.limits is None for j in robot.joints)
    assert np.isinf(robot.joint_limits).all()


def test_example_on_the_limits_is_inside():
    text = _with(JOINTS_TOML, "q = [30, 100, 400]", "q = [-90, 250, 0]")
    assert robot_from_toml_text(text, "rp.toml").example.q == (-90.0, 250.0, 0.0)


# ------------------------------------------------------------------ bad limits, on the command line

BAD = [
    ("equal", JOINTS_TOML, ("[-90, 120.5]", "[90, 90]"), r"joint 1: limits: the lower limit 90 deg is not below"),
    ("reversed", JOINTS_TOML, ("[10, 250]", "[250, 10]"), r"joint 2: limits: the lower limit 250 mm is not below"),
    ("nan", JOINTS_TOML, ("[-90, 120.5]", "[-90, nan]"), r"joint 1: limits\[1\]: nan is not a finite number"),
    ("inf", JOINTS_TOML, ("[-90, 120.5]", "[-inf, 120.5]"), r"joint 1: limits\[0\]: -inf is not a finite number"),
    ("string", JOINTS_TOML, ("[10, 250]", '[10, "250"]'), r"joint 2: limits\[1\]: '250' is not a number"),
    ("bool", JOINTS_TOML, ("[10, 250]", "[true, 250]"), r"joint 2: limits\[0\]: True is not a number"),
    ("one value", JOINTS_TOML, ("[-90, 120.5]", "[-90]"), r"joint 1: limits: expected 2 values, got 1"),
    ("three values", JOINTS_TOML, ("[-90, 120.5]", "[-90, 0, 90]"), r"joint 1: limits: expected 2 values, got 3"),
    ("not a list", JOINTS_TOML, ("[-90, 120.5]", "90"), r"joint 1: limits: expected a list of 2 values"),
    (
        "example outside",
        JOINTS_TOML,
        ("q = [30, 100, 400]", "q = [30, 260, 400]"),
        r"example.q: joint 2: q2 = 260 mm is outside its limits \[10, 250\] mm",
    ),
    (
        "example below",
        JOINTS_TOML,
        ("q = [30, 100, 400]", "q = [-90.5, 100, 400]"),
        r"example.q: joint 1: q1 = -90.5 deg is outside its limits \[-90, 120.5\] deg",
    ),
    (
        "dh reversed",
        DH_TOML.format(key="dh"),
        ("[-170, 170]", "[170, -170]"),
        r"dh row 1: limits: the lower limit 170 deg is not below the upper limit -170 deg",
    ),
    (
        "modified dh nan",
        DH_TOML.format(key="modified_dh"),
        ("[0, 400]", "[0, nan]"),
        r"modified_dh row 3: limits\[1\]: nan is not a finite number",
    ),
    (
        "dh example outside",
        DH_TOML.format(key="dh"),
        ("q = [10, 20, 30]", "q = [10, 20, 401]"),
        r"example.q: joint 3: q3 = 401 mm is outside its limits \[0, 400\] mm",
    ),
]


@pytest.mark.parametrize(("label", "text", "change", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_limits(tmp_path, capsys, monkeypatch, label, text, change, message):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "robot.toml"
    path.write_text(_with(text, *change))
    with pytest.raises(KinerrError, match=message):
        robot_from_toml_text(path.read_text(), str(path))
    out_file = tmp_path / "out.json"
    status, out, err = run(capsys, "analyze", str(path), "--save", str(out_file))
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert f"{path}: " in err
    assert re.search(message, err), err
    assert not out_file.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["robot.toml"]


# ------------------------------------------------------------------ URDF


def _urdf_limits(text: str) -> dict:
    """{joint name: (lower, upper)} of the URDF text's moving joints."""
    root = etree.fromstring(text.encode("utf-8"))
    out = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is not None:
            out[joint.get("name")] = (float(limit.get("lower")), float(limit.get("upper")))
    return out


def test_ur5_urdf_limits_round_trip(tmp_path):
    path, base, tip = UR5_URDF
    text = robot_text_from_urdf(path, base, tip)
    robot = robot_from_toml_text(text, "ur5.toml")
    # example-robot-data's UR5: +-2 pi rad, the elbow +-pi rad
    np.testing.assert_allclose(robot.joint_limits, [[-360, 360]] * 2 + [[-180, 180]] + [[-360, 360]] * 3, atol=1e-9)
    exported = urdf_from_robot(robot)
    written = _urdf_limits(exported)
    np.testing.assert_allclose(
        [written[f"joint{i}"] for i in range(1, 7)], np.radians(robot.joint_limits), rtol=0, atol=1e-12
    )
    (tmp_path / "again.urdf").write_text(exported)
    again = robot_from_toml_text(robot_text_from_urdf(tmp_path / "again.urdf"), "again.toml")
    np.testing.assert_allclose(again.joint_limits, robot.joint_limits, rtol=0, atol=1e-9)


HAND_URDF = """<robot name="hand">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="flange"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.05" upper="0.35" effort="100" velocity="0.5"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="-0.5" effort="5" velocity="2"/></joint>
  <joint name="tool" type="fixed"><parent link="l4"/><child link="flange"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/></joint>
</robot>
"""


def test_hand_written_urdf_limits_round_trip(tmp_path):
    (tmp_path / "hand.urdf").write_text(HAND_URDF)
    text = robot_text_from_urdf(tmp_path / "hand.urdf")
    assert "Joint limits are not kept" not in text
    robot = robot_from_toml_text(text, "hand.toml")
    deg = math.degrees
    assert robot.joints[0].limits == pytest.approx((deg(-2.5), deg(2.5)), abs=1e-9)
    assert robot.joints[1].limits is None  # continuous
    assert robot.joints[2].limits == pytest.approx((50.0, 350.0), abs=1e-9)  # m -> mm
    assert robot.joints[3].limits == pytest.approx((deg(-3.0), deg(-0.5)), abs=1e-9)
    # the example q is 0 where 0 is inside the range, else the middle of the range
    assert robot.example.q == pytest.approx((0.0, 0.0, 200.0, deg(-1.75)), abs=1e-9)

    exported = urdf_from_robot(robot)
    written = _urdf_limits(exported)
    assert written["joint1"] == pytest.approx((-2.5, 2.5), abs=1e-12)
    assert written["joint2"] == (-math.pi, math.pi)  # no limits: the placeholders
    assert written["joint3"] == pytest.approx((0.05, 0.35), abs=1e-12)
    assert written["joint4"] == pytest.approx((-3.0, -0.5), abs=1e-12)

    (tmp_path / "again.urdf").write_text(exported)
    again = robot_from_toml_text(robot_text_from_urdf(tmp_path / "again.urdf"), "again.toml")
    for i in (0, 2, 3):
        assert again.joints[i].limits == pytest.approx(robot.joints[i].limits, abs=1e-9)
    assert again.joints[1].limits == pytest.approx((-180.0, 180.0), abs=1e-9)  # the placeholders read back


def test_urdf_import_without_usable_limits(tmp_path):
    """No <limit> on a revolute joint, or lower >= upper (URDF's default 0, 0): no limits kept."""
    text = HAND_URDF.replace('<limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>', "").replace(
        '<limit lower="0.05" upper="0.35"', '<limit upper="0.0"'
    )
    (tmp_path / "hand.urdf").write_text(text)
    robot = robot_from_toml_text(robot_text_from_urdf(tmp_path / "hand.urdf"), "hand.toml")
    assert [j.limits is None for j in robot.joints] == [True, True, True, False]


def test_builtin_export_writes_the_limits():
    robot = load_robot("stanford-arm")
    written = _urdf_limits(urdf_from_robot(robot, real=True))
    assert written["joint1"] == pytest.approx((math.radians(-170), math.radians(170)), abs=1e-15)
    assert written["joint3"] == pytest.approx((0.3048, 1.27), abs=1e-15)  # 12..50 inch, m
    assert written["joint5"] == pytest.approx((-math.pi / 2, math.pi / 2), abs=1e-15)


# ------------------------------------------------------------------ the robot library


@pytest.mark.parametrize("name", builtin_robot_names())
def test_builtin_robots_have_limits_on_every_joint(name):
    robot = load_robot(name)
    limits = robot.joint_limits
    assert np.isfinite(limits).all(), name
    assert (limits[:, 0] < limits[:, 1]).all()
    q = np.array(robot.example.q)
    assert ((limits[:, 0] <= q) & (q <= limits[:, 1])).all(), (name, q, limits)
    # each range is given with its source, or said to be assumed, in a comment
    text = resources.files("kinerr.robot.builtin").joinpath(name + ".toml").read_text("utf-8")
    assert "# Joint limits:" in text
    lines = [line for line in text.splitlines() if line.startswith("limits = ")]
    assert len(lines) == robot.n
    assert all("#" in line for line in lines), name
