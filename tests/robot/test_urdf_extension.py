"""kinerr's ``<kinerr>`` URDF extension (kinerr.output.urdf, kinerr.robot.urdf): what URDF cannot
hold (the drives' rotor inertias, the joint compliances) is written by export-urdf and read back by
import-urdf, so the torques survive the round trip; Pinocchio with the noted armature agrees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers.cli import fails, run

import kinerr
from kinerr.errors import KinerrError
from kinerr.numeric.dynamics import batch_torques
from kinerr.robot import robot_from_toml_text
from kinerr.robot.urdf import import_urdf
from kinerr.symbolic import derive_dynamics

BUILTIN = Path(__file__).parents[2] / "kinerr" / "robot" / "builtin"


def _torques(robot, q, qd, qdd):
    return batch_torques(derive_dynamics(robot), q, qd, qdd).nominal


def _states(robot, seed=3, rows=5):
    rng = np.random.default_rng(seed)
    lo, hi = np.array([j.limits for j in robot.joints], dtype=float).T
    q = rng.uniform(lo, hi, (rows, robot.n))
    return q, rng.uniform(-90, 90, (rows, robot.n)), rng.uniform(-200, 200, (rows, robot.n))


def _round_trip(tmp_path, capsys, name):
    urdf = tmp_path / f"{name}.urdf"
    status, _out, err = run(capsys, "export-urdf", name, "-o", urdf)
    assert status == 0, err
    text, _notes = import_urdf(urdf)
    return urdf, robot_from_toml_text(text, "imported"), err


def test_puma_torques_survive_export_and_import_through_the_extension(tmp_path, capsys):
    original = kinerr.load_robot("puma-560")
    urdf, imported, err = _round_trip(tmp_path, capsys, "puma-560")
    assert "rotor inertias Ia" in err
    assert "<kinerr> element" in err
    assert err.count("\n") == 1
    assert '<kinerr version="1">' in urdf.read_text()
    q, qd, qdd = _states(original)
    a, b = _torques(original, q, qd, qdd), _torques(imported, q, qd, qdd)
    assert np.max(np.abs(a)) > 10.0  # the rotor inertias matter: several N m at these accelerations
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * np.max(np.abs(a)))
    # without the extension the torques differ by Ia qdd: the element is what carries them
    bare = urdf.read_text()
    bare = bare[: bare.index("<kinerr")] + bare[bare.index("</kinerr>") + len("</kinerr>") :]
    (tmp_path / "bare.urdf").write_text(bare)
    stripped = robot_from_toml_text(import_urdf(tmp_path / "bare.urdf")[0], "bare")
    ia = np.array([j.drive.Ia for j in imported.joints], dtype=float)
    np.testing.assert_allclose(a - _torques(stripped, q, qd, qdd), qdd * np.radians(1) * ia, atol=1e-9)


def test_pinocchio_with_the_noted_armature_gives_kinerr_s_torques(tmp_path, capsys):
    import pinocchio as pin

    original = kinerr.load_robot("puma-560")
    urdf, imported, _ = _round_trip(tmp_path, capsys, "puma-560")
    model = pin.buildModelFromXML(urdf.read_text())  # reads the chain, ignores <kinerr>
    model.gravity.linear = np.array([0.0, 0.0, -9.80665])
    model.armature = np.array([float(j.drive.Ia) for j in imported.joints])
    data = model.createData()
    q, qd, qdd = _states(original, seed=5)
    expected = _torques(original, q, qd, qdd)
    for row in range(len(q)):
        tau = pin.rnea(model, data, np.radians(q[row]), np.radians(qd[row]), np.radians(qdd[row]))
        fv = np.array([float(j.drive.fv) for j in imported.joints])
        np.testing.assert_allclose(tau + fv * np.radians(qd[row]), expected[row], rtol=1e-9, atol=1e-9)


def test_compliance_survives_the_round_trip(tmp_path, capsys):
    source = tmp_path / "ur5c.toml"
    text = (BUILTIN / "ur5.toml").read_text() + "\n[compliance]\nc2 = 0.002\ns3 = 1e-4\n"
    source.write_text(text)
    urdf = tmp_path / "ur5c.urdf"
    status, _, err = run(capsys, "export-urdf", source, "-o", urdf)
    assert status == 0
    assert "[compliance]: c2 = 0.002, s3 = 0.0001" in err
    imported = robot_from_toml_text(import_urdf(urdf)[0], "imported")
    assert dict(imported.compliance) == {"c2": 0.002, "s3": 1e-4}


@pytest.mark.parametrize(
    ("element", "message"),
    [
        ('<drive joint="joint1" rotor_inertia="-1"/>', "rotor_inertia=-1 is out of range"),
        ('<drive joint="joint1" rotor_inertia="nan"/>', "is out of range"),
        ('<drive joint="joint1" rotor_inertia="x"/>', "'x' is not a number"),
        ('<drive joint="joint1" inertia="1"/>', "unknown attribute 'inertia'"),
        ('<motor joint="joint1"/>', "unknown element <motor>"),
        ('<drive joint="joint1" rotor_inertia="1"/><drive joint="joint1" rotor_inertia="2"/>', "given twice"),
        ('<compliance joint="joint2" c="-0.1"/>', "c=-0.1 is out of range"),
    ],
)
def test_a_bad_extension_is_refused_in_one_line(tmp_path, capsys, element, message):
    urdf = tmp_path / "u.urdf"
    assert run(capsys, "export-urdf", "ur5", "-o", urdf)[0] == 0
    text = urdf.read_text().replace("</robot>", f'<kinerr version="1">{element}</kinerr></robot>')
    urdf.write_text(text)
    with pytest.raises(KinerrError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        import_urdf(urdf)
    fails(capsys, "import-urdf", urdf, "-o", tmp_path / "out.toml", message=message)
    assert not (tmp_path / "out.toml").exists()


def test_extension_entries_of_joints_outside_the_chain_are_left_out_with_a_note(tmp_path, capsys):
    urdf = tmp_path / "p.urdf"
    assert run(capsys, "export-urdf", "puma-560", "-o", urdf)[0] == 0
    text, notes = import_urdf(urdf, tip="link3")
    robot = robot_from_toml_text(text, "imported")
    assert robot.n == 3
    assert [float(j.drive.Ia) for j in robot.joints] == pytest.approx([1.134029968642, 2.324814845, 0.576873331938])
    assert any("'joint4', 'joint5', 'joint6'" in note for note in notes)
