"""Mass properties in robot files (kinerr.robot.inertial): layout, frames, checks, messages."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import symengine as se

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.robot import check_inertia, load_robot, robot_from_dict

BODY = {"mass": 2.0, "com": [10, 20, 30], "inertia": [0.02, 0.03, 0.04, 0.001, 0.002, 0.003]}


def chain(body=BODY, payload=None) -> dict:
    data = {
        "name": "arm",
        "parameters": {"l1": 300.0},
        "joints": [
            {"type": "revolute", "axis": "z", "name": "base", "origin": [0, 0, 100], "inertial": dict(BODY)},
            {"type": "revolute", "axis": "y", "name": "elbow", "origin": [0, 0, "l1"], "inertial": body},
        ],
        "tool": {"origin": [0, 0, 50]},
    }
    if payload is not None:
        data["payload"] = payload
    return data


def toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)


def toml_text(data: dict) -> str:
    """Just enough TOML for :func:`chain` data."""
    lines = [f'name = "{data["name"]}"', "[parameters]"]
    lines += [f"{k} = {toml_value(v)}" for k, v in data["parameters"].items()]
    for joint in data["joints"]:
        lines.append("[[joints]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in joint.items() if k != "inertial"]
        if "inertial" in joint:
            lines.append("[joints.inertial]")
            lines += [f"{k} = {toml_value(v)}" for k, v in joint["inertial"].items()]
    lines.append("[tool]")
    lines += [f"{k} = {toml_value(v)}" for k, v in data["tool"].items()]
    if "payload" in data:
        lines.append("[payload]")
        lines += [f"{k} = {toml_value(v)}" for k, v in data["payload"].items()]
    return "\n".join(lines) + "\n"


def test_the_reader_keeps_the_cells_exact_and_the_toml_layout_reads():
    robot = robot_from_dict(chain(dict(BODY, com=[0, "l1/2", 5], Ia=0.5, fv=1, fc="l1/1000")))
    link = robot.joints[1]
    assert link.name == "elbow"
    assert link.inertial.com == (0, se.Symbol("l1") / 2, 5)
    assert link.inertial.mass == 2
    assert link.drive.Ia == se.Rational(1, 2)
    assert link.drive.fc == se.Symbol("l1") / 1000
    M = np.array(link.inertial.matrix().tolist(), dtype=float)
    np.testing.assert_array_equal(M, [[0.02, 0.001, 0.002], [0.001, 0.03, 0.003], [0.002, 0.003, 0.04]])
    assert robot.has_inertial_data
    assert robot.payload is None


def test_a_standard_dh_row_is_converted_from_its_link_frame():
    """Data in the DH link frame i become c = Rx(alpha) c_DH + (a, 0, 0), I = Rx I_DH Rx^T in {i}."""
    body = {"mass": 1.0, "com": [1, 2, 3], "inertia": [0.1, 0.2, 0.25, 0.01, 0.02, 0.03]}
    row = {"theta": 10, "d": 20, "a": "a1", "alpha": 30, "inertial": body}
    robot = robot_from_dict({"name": "dh", "parameters": {"a1": 200.0}, "dh": [row]})
    link = robot.joints[0].inertial
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    com = [float(se.sympify(x).subs({se.Symbol("a1"): 200.0})) for x in link.com]
    np.testing.assert_allclose(com, Rx @ [1, 2, 3] + [200, 0, 0], rtol=1e-14)
    I_dh = np.array([[0.1, 0.01, 0.02], [0.01, 0.2, 0.03], [0.02, 0.03, 0.25]])
    np.testing.assert_allclose(np.array(link.matrix().tolist(), dtype=float), Rx @ I_dh @ Rx.T, atol=1e-15)
    modified = robot_from_dict({"name": "mdh", "modified_dh": [dict(row, a=200)]})
    assert modified.joints[0].inertial.com == (1, 2, 3)  # Craig's frame i is kinerr's {i}


def test_the_builtin_puma_carries_its_published_data():
    robot = load_robot("puma-560")
    assert robot.joints[0].inertial is None  # link 1: its 0.35 kg m^2 is in Ia1
    assert float(robot.joints[0].drive.Ia) == pytest.approx(0.35 + 200e-6 * 62.6111**2)
    assert [float(j.inertial.mass) for j in robot.joints[1:]] == [17.4, 4.8, 0.82, 0.34, 0.09]
    # link 2: r = (-0.3638, 0.006, 0.2275) m in DH frame 2 (alpha2 = 0), a2 = 431.8 mm
    com = [float(se.sympify(x).subs({se.Symbol("a2"): 431.8})) for x in robot.joints[1].inertial.com]
    assert com == pytest.approx([431.8 - 363.8, 6, 227.5])


def test_a_drive_only_table_leaves_the_link_massless():
    data = chain()
    data["joints"][1]["inertial"] = {"Ia": 0.2, "fv": 0.1}
    robot = robot_from_dict(data)
    assert robot.joints[1].inertial is None
    assert robot.joints[1].drive.Ia == se.Rational(1, 5)


def test_check_triangle_false_accepts_published_data_that_break_it():
    bad = dict(BODY, inertia=[0.066, 0.086, 0.0125, 0, 0, 0])
    with pytest.raises(KinerrError, match="triangle inequality"):
        robot_from_dict(chain(bad))
    robot_from_dict(chain(dict(bad, check_triangle=False)))
    with pytest.raises(KinerrError, match="not positive definite"):
        robot_from_dict(chain(dict(bad, inertia=[0.1, 0.1, -0.01, 0, 0, 0], check_triangle=False)))


def test_check_inertia_edges():
    check_inertia([0.175, 0.35, 0.175, 0, 0, 0], "i")  # equality: a flat plate
    with pytest.raises(KinerrError, match="not positive definite"):
        check_inertia([1, 1, 1, 2, 0, 0], "i")


def bad(where, **changes):
    body = dict(BODY)
    for key, value in changes.items():
        if value is None:
            body.pop(key)
        else:
            body[key] = value
    return body


#: (body of joint 2, payload, the message after "<file>: ")
BAD_FILES = [
    (bad(0, mass=None), None, "joint 2 (elbow): inertial.mass is missing"),
    (bad(0, mass=-1.5), None, "joint 2 (elbow): inertial.mass: -1.5 kg is not positive"),
    (bad(0, mass=0), None, "joint 2 (elbow): inertial.mass: 0 kg is not positive"),
    (bad(0, mass="l1 - 300"), None, "joint 2 (elbow): inertial.mass: 0 kg is not positive"),
    (bad(0, mass="x"), None, "joint 2 (elbow): inertial.mass: "),
    (bad(0, mass=True), None, "joint 2 (elbow): inertial.mass: True is not a number or an expression"),
    (bad(0, inertia=[1, 1, 1, 2, 0, 0]), None, "joint 2 (elbow): inertial.inertia: not positive definite"),
    (bad(0, inertia=[-1, 1, 1, 0, 0, 0]), None, "joint 2 (elbow): inertial.inertia: not positive definite"),
    (bad(0, inertia=[1, 1, 3, 0, 0, 0]), None, "joint 2 (elbow): inertial.inertia: breaks the triangle inequality"),
    (bad(0, inertia=[1, 1, 1]), None, "joint 2 (elbow): inertial.inertia: expected a list of 6"),
    (bad(0, inertia=None), None, "joint 2 (elbow): inertial.inertia is missing"),
    (bad(0, com=[1, 2]), None, "joint 2 (elbow): inertial.com: expected a list of 3 numbers or expressions, got 2"),
    (bad(0, com=[1, 2, 3, 4]), None, "joint 2 (elbow): inertial.com: expected a list of 3"),
    (bad(0, com=5), None, "joint 2 (elbow): inertial.com: expected a list of 3"),
    (bad(0, com=[1, "1/(l1 - 300)", 3]), None, "joint 2 (elbow): inertial.com[1]: expression"),
    (bad(0, Ia=-0.1), None, "joint 2 (elbow): inertial.Ia: -0.1 is negative"),
    (bad(0, fv=-1), None, "joint 2 (elbow): inertial.fv: -1 is negative"),
    (bad(0, density=3), None, "joint 2 (elbow): inertial.density: unknown field"),
    (bad(0, check_triangle="no"), None, "joint 2 (elbow): inertial.check_triangle: expected true or false"),
    (BODY, dict(BODY, Ia=1.0), "payload.Ia: unknown field (allowed: com, inertia, mass)"),
    (BODY, dict(BODY, colour="red"), "payload.colour: unknown field"),
    (BODY, bad(0, mass=None), "payload.mass is missing"),
    (BODY, bad(0, inertia=[1, 1, 3, 0, 0, 0]), "payload.inertia: breaks the triangle inequality"),
    (BODY, bad(0, com=[0, 0]), "payload.com: expected a list of 3"),
]


@pytest.mark.parametrize(("body", "payload", "message"), BAD_FILES)
def test_bad_inertial_data_one_line_naming_file_link_and_field(tmp_path, capsys, body, payload, message):
    path = tmp_path / "arm.toml"
    path.write_text(toml_text(chain(copy.deepcopy(body), payload)))
    status = main(["dynamics", str(path)])
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ""
    assert err.startswith(f"kinerr: error: {path}: {message}"), err
    assert err.count("\n") == 1


def test_a_dh_row_message_names_the_row_as_a_joint(tmp_path, capsys):
    path = tmp_path / "dh.toml"
    path.write_text(
        'name = "dh"\n[[dh]]\ntheta = 0\nd = 0\na = 0\nalpha = 0\nname = "waist"\n'
        "[dh.inertial]\nmass = -2\ncom = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n"
    )
    status = main(["dynamics", str(path)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith(f"kinerr: error: {path}: joint 1 (waist): inertial.mass: -2 kg is not positive")


def test_no_inertial_data(tmp_path, capsys):
    path = tmp_path / "bare.toml"
    data = chain()
    for joint in data["joints"]:
        joint.pop("inertial")
    path.write_text(toml_text(data))
    status = main(["dynamics", str(path)])
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ""
    assert (
        err == f"kinerr: error: {path} has no inertial data (add [joints.inertial] tables with mass, com and "
        "inertia, or [dh.inertial] / [modified_dh.inertial] after DH rows; see kinerr.robot.inertial)\n"
    )
