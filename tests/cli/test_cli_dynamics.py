"""``kinerr dynamics`` completed (issue 12): ``--save`` (.json, .mat) and ``kinerr show``
of a saved result, the tool wrench ``--wrench``, and URDF ``<dynamics damping friction>``.

Independent routes: the wrench torque against the Jacobian-transpose identity
``tau = J(q)^T w`` (J by central finite differences of the geometric model
multiplied out in NumPy, chain_oracle.numeric_placements) and against Pinocchio's
rnea plus ``J^T w``; URDF friction against Pinocchio's own URDF reader (its
``model.damping``, ``model.friction``) and against the torque without friction
plus ``fv qd + fc sign(qd)``. Contract cases: bad input is one line, exit 2,
nothing written.
"""

from __future__ import annotations

import json
import math
import tomllib
from importlib import resources

import numpy as np
import pytest
from helpers.chain_oracle import joint_numbers, numeric_placements
from helpers.cli import run
from helpers.dynamics_oracle import add_random_inertials, pinocchio_dynamics
from helpers.oracles import inputs_dict, random_robot_data, relative_difference, rodrigues
from scipy.io import loadmat, savemat

from kinerr.numeric import DynamicsEvaluator, example_inputs, mass_matrix_at, torque_terms, with_overrides
from kinerr.robot import JointType, load_robot, robot_from_dict, robot_from_toml_text, robot_text_from_urdf
from kinerr.symbolic import derive_dynamics

RTOL = 1e-9
G = 9.80665
WRENCH = [12.5, -7.0, 30.0, 1.5, -2.25, 0.75]  # N, N m in {n+1}


def refused(capsys, *argv, match: str) -> str:
    """The contract: status 2, nothing on stdout, one line ``kinerr: error: ...`` holding ``match``."""
    status, out, err = run(capsys, *argv)
    assert status == 2, out + err
    assert out == ""
    assert err.startswith("kinerr: error: "), err
    assert err.count("\n") == 1, err
    assert err.endswith("\n"), err
    assert "Traceback" not in err
    assert match in err, err
    return err


# ---------------------------------------------------------------- --save and show


def test_save_json_is_the_json_output_and_show_prints_the_table(capsys, tmp_path):
    path = tmp_path / "puma.json"
    status, out, _ = run(capsys, "dynamics", "puma-560", "--wrench", ",".join(map(str, WRENCH)), "--format", "json")
    assert status == 0
    status, again, _ = run(
        capsys, "dynamics", "puma-560", "--wrench", ",".join(map(str, WRENCH)), "--format", "json", "--save", path
    )
    assert status == 0
    assert path.read_text() == out == again  # the file is exactly the --format json object
    d = json.loads(out)
    assert list(d) == ["robot", "units", "inputs", "nominal", "real", "delta"]
    assert d["inputs"]["wrench"] == WRENCH
    assert d["units"]["tau_joints"] == ["N m"] * 6

    _, table, _ = run(capsys, "dynamics", "puma-560", "--wrench", ",".join(map(str, WRENCH)))
    status, shown, err = run(capsys, "show", path)
    assert status == 0
    assert err == ""
    assert shown.splitlines()[0] == (
        f"kinerr dynamics workspace {path}: robot puma-560: joint torques, gravity 9.80665 m/s^2 along -z of {{0}}"
    )
    assert shown.splitlines()[1:] == table.splitlines()[1:]


def test_save_mat_holds_the_same_fields_and_shows_the_same_table(capsys, tmp_path):
    path = tmp_path / "puma.mat"
    argv = ("dynamics", "puma-560", "--terms", "--payload", "2.5,0,10,100", "--g", "9.81", "--q", "10,20,-30,40,50,60")
    status, table, _ = run(capsys, *argv, "--save", path)
    assert status == 0
    assert table.splitlines()[-1] == f"wrote {path} (the torques)"
    table = "\n".join(table.splitlines()[:-1]) + "\n"
    _, out, _ = run(capsys, *argv, "--format", "json")
    d = json.loads(out)
    mat = loadmat(path)
    for result in ("nominal", "real", "delta"):
        assert set(d[result]) == {"tau", "inertial", "coriolis", "gravity", "friction"}
        for part, values in d[result].items():
            np.testing.assert_array_equal(mat[f"{part}_{result}"].ravel(), values)
    for key in ("q", "qd", "qdd", "dq", "wrench", "payload", "payload_inertia"):
        np.testing.assert_array_equal(mat[key].ravel(), d["inputs"][key])
    assert mat["g"].item() == d["inputs"]["g"] == 9.81
    assert str(mat["robot"][0]) == "puma-560"
    assert float(mat["parameters"]["a2"][0, 0].item()) == d["inputs"]["parameters"]["a2"]
    status, shown, _ = run(capsys, "show", path)
    assert status == 0
    assert shown.splitlines()[1:] == table.splitlines()[1:]
    assert "  payload: 2.5 kg at [0, 10, 100] mm in {7}" in shown.splitlines()


def test_show_still_reads_an_analysis_workspace(capsys, tmp_path):
    path = tmp_path / "ws.json"
    assert run(capsys, "analyze", "--save", path)[0] == 0
    status, out, _ = run(capsys, "show", path)
    assert status == 0
    assert out.startswith(f"kinerr workspace {path}: robot fanuc-lr-mate-100ib")


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("out.txt", "use a .json or .mat file name"),
        ("", "the file name is empty"),
        ("no-such-dir/out.json", "no-such-dir"),
    ],
)
def test_save_destination_is_checked_before_any_work(capsys, tmp_path, name, message):
    target = str(tmp_path / name) if name else ""
    # the robot has no inertial data: the destination is refused first
    refused(capsys, "dynamics", "fanuc-lr-mate-100ib", "--save", target, match=message)
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_failed_run_writes_nothing(capsys, tmp_path):
    path = tmp_path / "out.json"
    refused(capsys, "dynamics", "fanuc-lr-mate-100ib", "--save", path, match="has no inertial data")
    refused(capsys, "dynamics", "puma-560", "--q", "1,2", "--save", path, match="q: expected 6 values")
    assert not path.exists()


def _saved(capsys, tmp_path) -> dict:
    path = tmp_path / "good.json"
    assert run(capsys, "dynamics", "puma-560", "--terms", "--payload", "1,0,0,50", "--save", path)[0] == 0
    return json.loads(path.read_text())


def _set(data: dict, where: str, value):
    *keys, last = where.split(".")
    for key in keys:
        data = data[key]
    if value is KeyError:
        del data[last]
    else:
        data[last] = value


HOSTILE = [
    ("nominal.tau", [1.0] * 5, "nominal.tau: expected 6 numbers, got 5"),
    ("real.tau", "lots", "real.tau: expected 6 numbers, got the text 'lots'"),
    ("delta.gravity", [0.0, "x", 0, 0, 0, 0], "delta.gravity[1]: expected a number, got the text 'x'"),
    ("real.coriolis", [math.nan] * 6, "real.coriolis[0]: nan is not a finite number"),
    ("nominal.friction", [1e400] * 6, "nominal.friction[0]: inf is not a finite number"),
    ("inputs.qd", [1.0] * 5, "inputs.qd: expected 6 numbers (as many as q), got 5"),
    ("inputs.q", [], "inputs.q: expected at least one number"),
    ("inputs.g", KeyError, "inputs.g: missing"),
    ("inputs.g", True, "inputs.g: expected a number, got true"),
    ("inputs.wrench", [1, 2, 3, 4, 5], "inputs.wrench: expected 6 numbers, got 5"),
    ("inputs.payload", [-1, 0, 0, 0], "inputs.payload[0]: the mass -1 kg is negative"),
    ("inputs.payload_inertia", {"a": 1}, "inputs.payload_inertia: expected 6 numbers, got a mapping"),
    ("inputs.errors", {"bad name": 1}, "inputs.errors: 'bad name' is not a parameter name"),
    ("units.tau_joints", ["N m"] * 5, "units.tau_joints: expected 6 units (as many as q), got 5"),
    ("units.tau_joints", ["N m"] * 5 + ["lb ft"], "units.tau_joints[5]: expected 'N m' or 'N', got the text 'lb ft'"),
    ("units.tau", 7, "units.tau: expected text, got 7"),
    ("nominal.power", [0.0] * 6, "nominal: 'power' is not a part of the torque"),
    ("real.tau", KeyError, "real.tau: missing"),
    ("delta.tau", [0.5] * 6, "delta.tau[0]: 0.5 is not nominal - real"),
    ("robot", ["x"], "robot: expected text, got an array of 1 element"),
    ("inputs", KeyError, "inputs: missing"),
]


HOSTILE_IDS = [f"{where}-{k}" for k, (where, _, _) in enumerate(HOSTILE)]


@pytest.mark.parametrize(("where", "value", "message"), HOSTILE, ids=HOSTILE_IDS)
def test_hostile_json_is_one_line_naming_the_field(capsys, tmp_path, where, value, message):
    data = _saved(capsys, tmp_path)
    _set(data, where, value)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data, allow_nan=True))
    refused(capsys, "show", path, match=f"'{path}' is not a valid kinerr dynamics workspace: {message}")


def _mat_variables(capsys, tmp_path) -> dict:
    path = tmp_path / "good.mat"
    assert run(capsys, "dynamics", "puma-560", "--save", path)[0] == 0
    return {k: v for k, v in loadmat(path).items() if not k.startswith("__")}


@pytest.mark.parametrize(
    ("variable", "value", "message"),
    [
        ("tau_nominal", np.ones(5), "nominal.tau (variable tau_nominal): expected 6 numbers, got 5"),
        ("q", np.array([0, 1, math.nan, 0, 0, 0.0]), "inputs.q[2] (variable q): nan is not a finite number"),
        ("g", "fast", "inputs.g (variable g): expected a number, got the text 'fast'"),
        ("tau_real", None, "real.tau (variable tau_real): missing"),
        ("wrench", np.ones((2, 3)), "inputs.wrench (variable wrench): expected 6 numbers, got 2"),
    ],
)
def test_hostile_mat_is_one_line_naming_the_variable(capsys, tmp_path, variable, value, message):
    data = _mat_variables(capsys, tmp_path)
    if value is None:
        del data[variable]
    else:
        data[variable] = value
    path = tmp_path / "bad.mat"
    savemat(path, data, oned_as="column")
    refused(capsys, "show", path, match=f"'{path}' is not a valid kinerr dynamics workspace: {message}")


def test_files_that_are_no_dynamics_result_keep_the_workspace_messages(capsys, tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"hello": 1}))
    refused(capsys, "show", path, match="is not a kinerr workspace (no 'kinerr_workspace': 1)")
    path.write_text("{not json")
    refused(capsys, "show", path, match="is not a kinerr workspace")
    refused(capsys, "show", tmp_path / "missing.json", match="missing.json")


# ---------------------------------------------------------------- --wrench


def _motion(joint, x: float) -> np.ndarray:
    T = np.eye(4)
    axis = np.array([float(c) for c in joint.axis])
    if joint.type is JointType.REVOLUTE:
        T[:3, :3] = rodrigues(axis, x)
    else:
        T[:3, 3] = axis * x
    return T


def _tool_pose(robot, placements, q_internal) -> np.ndarray:
    """``T(0,n+1)`` (mm) at real joint values in rad or mm, multiplied out in NumPy."""
    T = np.eye(4)
    for joint, F, x in zip(robot.joints, placements, q_internal):
        T = T @ F @ _motion(joint, x)
    return T @ placements[-1]


def jacobian_transpose_torques(robot, inputs: dict, wrench, h: float = 1e-6) -> np.ndarray:
    """``tau = J(q)^T [R(0,n+1) f; R(0,n+1) m]`` (N m or N), with ``J`` (tool origin,
    frame {0}, SI) by central finite differences of the geometric model."""
    placements = numeric_placements(robot, inputs["parameters"], inputs["errors"])
    q, _, _ = joint_numbers(robot, inputs["q"], inputs["qd"], inputs["qdd"], inputs["dq"])
    T = _tool_pose(robot, placements, q)
    force, moment = T[:3, :3] @ np.asarray(wrench[:3]), T[:3, :3] @ np.asarray(wrench[3:])
    tau = np.zeros(robot.n)
    for k, joint in enumerate(robot.joints):
        step = h if joint.type is JointType.REVOLUTE else h * 1000.0  # 1e-6 rad, or 1e-6 m in mm
        plus, minus = q.copy(), q.copy()
        plus[k] += step
        minus[k] -= step
        Tp, Tm = _tool_pose(robot, placements, plus), _tool_pose(robot, placements, minus)
        dp = (Tp[:3, 3] - Tm[:3, 3]) / 1000.0 / (2 * h)  # m per SI unit of the joint
        W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T
        dw = np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2
        tau[k] = dp @ force + dw @ moment
    return tau


def nominal(d: dict) -> dict:
    return dict(d, dq=[0.0] * len(d["dq"]), errors=dict.fromkeys(d["errors"], 0.0))


def test_puma_wrench_at_rest_is_the_jacobian_transpose(capsys):
    """No gravity, no motion: the torques are the wrench's alone, J(q)^T w, nominal and real."""
    robot = load_robot("puma-560")
    zeros = ",".join(["0"] * 6)
    q = "10,30,-60,20,45,-15"
    status, out, _ = run(
        capsys, "dynamics", "puma-560", "--wrench", ",".join(map(str, WRENCH)), "--g", "0", "--q", q,
        "--qd", zeros, "--qdd", zeros, "--format", "json",
    )  # fmt: skip
    assert status == 0
    d = json.loads(out)
    assert np.abs(d["real"]["tau"]).max() > 1.0
    inputs = dict(d["inputs"])
    real = jacobian_transpose_torques(robot, inputs, WRENCH)
    assert relative_difference(d["real"]["tau"], real) < 1e-7
    nom = jacobian_transpose_torques(robot, nominal(inputs), WRENCH)
    assert relative_difference(d["nominal"]["tau"], nom) < 1e-7
    np.testing.assert_allclose(d["delta"]["tau"], nom - real, atol=1e-7 * np.abs(real).max())
    assert np.abs(d["delta"]["tau"]).max() > 1e-5  # the errors move the wrench torques too


def puma_data() -> dict:
    return tomllib.loads(resources.files("kinerr.robot.builtin").joinpath("puma-560.toml").read_text())


def test_puma_wrench_in_motion_is_pinocchio_plus_the_jacobian_transpose(capsys):
    robot = load_robot("puma-560")
    _, out, _ = run(capsys, "dynamics", "puma-560", "--wrench", ",".join(map(str, WRENCH)), "--format", "json")
    d = json.loads(out)
    inputs = inputs_dict(example_inputs(robot))
    expected = pinocchio_dynamics(robot, puma_data(), inputs)["tau"] + jacobian_transpose_torques(robot, inputs, WRENCH)
    assert relative_difference(d["real"]["tau"], expected) < 1e-7


def test_random_chain_wrench_against_pinocchio_and_the_jacobian_transpose():
    rng = np.random.default_rng(11)
    data = add_random_inertials(rng, random_robot_data(rng, 5))
    robot = robot_from_dict(data)
    assert not all(robot.joint_is_revolute())  # the seed gives a prismatic joint, and a payload
    assert "payload" in data
    wrench = [float(v) for v in rng.uniform(-20, 20, 6)]
    model = derive_dynamics(robot, tool_force=wrench[:3], tool_moment=wrench[3:])
    evaluator = DynamicsEvaluator(model)
    inputs = example_inputs(robot)
    d = inputs_dict(inputs)
    for with_errors, plain in ((True, d), (False, nominal(d))):
        ours = torque_terms(evaluator, inputs, with_errors)["tau"]
        oracle = pinocchio_dynamics(robot, data, plain, payload=data.get("payload"))["tau"]
        assert relative_difference(ours, oracle + jacobian_transpose_torques(robot, plain, wrench)) < 1e-7


def test_zero_wrench_changes_nothing_and_zero_errors_give_zero_delta(capsys):
    _, plain, _ = run(capsys, "dynamics", "puma-560", "--format", "json")
    _, zero, _ = run(capsys, "dynamics", "puma-560", "--format", "json", "--wrench", "0,0,0,0,0,0")
    assert plain == zero
    errors = ",".join(["0"] * 6)
    params = [f"--param={name}=0" for name in load_robot("puma-560").error_names]
    argv = ("dynamics", "puma-560", "--format", "json", "--wrench", "1,2,3,4,5,6", "--dq", errors, *params)
    _, out, _ = run(capsys, *argv)
    d = json.loads(out)
    assert np.all(np.asarray(d["delta"]["tau"]) == 0.0)


def test_terms_with_a_wrench_keep_the_wrench_in_gravity_only():
    """With a tool wrench, the inertial part is still M(q) qdd (+ Ia qdd) and the
    Coriolis part still vanishes at qd = 0; the wrench's torques are in the
    gravity part, the torques at rest; the parts sum to tau; M(q) ignores the wrench."""
    robot = load_robot("puma-560")
    plain = DynamicsEvaluator(derive_dynamics(robot))
    loaded = DynamicsEvaluator(derive_dynamics(robot, tool_force=[5, -3, 40], tool_moment=[1, 0.5, -2]))
    inputs = example_inputs(robot)
    a, b = torque_terms(plain, inputs), torque_terms(loaded, inputs)
    parts = ("inertial", "coriolis", "gravity", "friction")
    assert relative_difference(sum(b[k] for k in parts), b["tau"]) < 1e-12
    for k in ("inertial", "coriolis", "friction"):
        assert relative_difference(b[k], a[k]) < 1e-12, k
    wrench_alone = b["tau"] - a["tau"]
    assert np.abs(wrench_alone).max() > 1.0  # the wrench matters
    assert relative_difference(b["gravity"], a["gravity"] + wrench_alone) < 1e-12
    np.testing.assert_allclose(mass_matrix_at(loaded, inputs), mass_matrix_at(plain, inputs), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--wrench", "1,2,3"], "--wrench: expected FX,FY,FZ,MX,MY,MZ (6 values: N, N m), got 3"),
        (["--wrench", "1,2,3,x,5,6"], "--wrench"),
        (["--wrench", "1,2,3,nan,5,6"], "--wrench"),
    ],
)
def test_bad_wrench_is_one_line(capsys, tmp_path, argv, message):
    path = tmp_path / "out.json"
    refused(capsys, "dynamics", "puma-560", *argv, "--save", path, match=message)
    assert not path.exists()


def test_table_shows_units_gravity_payload_and_wrench(capsys):
    _, out, _ = run(capsys, "dynamics", "puma-560", "--g", "3.7", "--payload", "2,0,0,40", "--wrench", "1,0,0,0,0,-2")
    lines = out.splitlines()
    assert lines[0].endswith("joint torques, gravity 3.7 m/s^2 along -z of {0}")
    assert "  payload: 2 kg at [0, 0, 40] mm in {7}" in lines
    assert (
        "  tool wrench on its surroundings, in {7}: force [1, 0, 0] N, moment [0, 0, -2] N m about the origin of {7}"
        in lines
    )
    rows = [line for line in lines if line[:1].isdigit()]
    assert len(rows) == 6
    assert all(row.split()[2:4] == ["N", "m"] for row in rows)
    _, out, _ = run(capsys, "dynamics", "puma-560")
    assert "  payload: none" in out.splitlines()
    assert "  tool wrench: none" in out.splitlines()


# ---------------------------------------------------------------- URDF <dynamics>

_LINK = (
    '<link name="{name}"><inertial><origin xyz="{c}" rpy="0.3 -0.2 0.1"/><mass value="{m}"/>'
    '<inertia ixx="{i}" ixy="0.001" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial></link>'
)
_JOINT = (
    '<joint name="j{k}" type="{kind}"><parent link="l{p}"/><child link="l{k}"/>'
    '<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
    '<limit lower="-1" upper="1" effort="1" velocity="1"/>{dynamics}</joint>'
)
_CHAIN = [
    ("revolute", "0 0 0.3", "0 0 0", "0 0 1"),
    ("revolute", "0.1 0 0.2", "1.5707963 0 0", "0 1 0"),
    ("prismatic", "0 0.25 0", "0 0.4 0", "1 0 0"),
    ("continuous", "0.05 0 0.1", "0 0 0.7", "0 0 1"),
]


def chain_urdf(dynamics: list[str]) -> str:
    """A four-joint chain (revolute, revolute, prismatic, continuous) with masses,
    each joint with the ``<dynamics ...>`` attributes given ("" for none)."""
    links = ['<link name="l0"/>'] + [
        _LINK.format(name=f"l{k}", c=f"0.01 {0.02 * k} -0.03", m=2.0 + k, i=0.02 * k) for k in range(1, 5)
    ]
    joints = [
        _JOINT.format(
            k=k, p=k - 1, kind=kind, xyz=xyz, rpy=rpy, axis=axis,
            dynamics=f"<dynamics {attrs}/>" if attrs else "",
        )
        for k, ((kind, xyz, rpy, axis), attrs) in enumerate(zip(_CHAIN, dynamics), start=1)
    ]  # fmt: skip
    return '<?xml version="1.0"?>\n<robot name="chain">' + "".join(links + joints) + "</robot>\n"


FRICTION = ['damping="0.7" friction="1.25"', 'damping="2.5"', 'friction="4"', 'damping="0.0" friction="0.0"']
FV = [0.7, 2.5, 0.0, 0.0]
FC = [1.25, 0.0, 4.0, 0.0]


def _imported(tmp_path, dynamics, name="chain") -> tuple:
    path = tmp_path / f"{name}.urdf"
    path.write_text(chain_urdf(dynamics))
    text = robot_text_from_urdf(path)
    return path, text, robot_from_toml_text(text, f"{name}.toml")


def _states(robot, count: int, seed: int):
    rng = np.random.default_rng(seed)
    revolute = np.array(robot.joint_is_revolute())
    for _ in range(count):
        n = robot.n
        q = np.where(revolute, rng.uniform(-50, 50, n), rng.uniform(-500, 500, n))
        qd = rng.uniform(-120, 120, n) * np.where(revolute, 1, 3)
        yield list(q), list(qd), list(rng.uniform(-300, 300, n))


def test_urdf_dynamics_imports_as_the_drive_friction(tmp_path):
    _, _, robot = _imported(tmp_path, FRICTION)
    assert [float(j.drive.fv) for j in robot.joints] == FV
    assert [float(j.drive.fc) for j in robot.joints] == FC
    assert [float(j.drive.Ia) for j in robot.joints] == [0.0] * 4
    _, _, bare = _imported(tmp_path, [""] * 4, "bare")
    with_friction = DynamicsEvaluator(derive_dynamics(robot))
    without = DynamicsEvaluator(derive_dynamics(bare))
    si = np.where(robot.joint_is_revolute(), math.pi / 180, 1e-3)
    for q, qd, qdd in _states(robot, 3, 5):
        inputs = with_overrides(robot, example_inputs(robot), q=q, qd=qd, qdd=qdd)
        ours = torque_terms(with_friction, inputs)["tau"]
        rates = np.asarray(qd) * si
        expected = torque_terms(without, inputs)["tau"] + np.array(FV) * rates + np.array(FC) * np.sign(rates)
        assert relative_difference(ours, expected) < 1e-12


def test_urdf_friction_against_pinocchio_reading_the_same_file(tmp_path):
    import pinocchio as pin

    path, _, robot = _imported(tmp_path, FRICTION)
    model = pin.buildModelFromUrdf(str(path))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -G]), np.zeros(3))
    np.testing.assert_array_equal(model.damping, FV)
    np.testing.assert_array_equal(model.friction, FC)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    si = np.where(robot.joint_is_revolute(), math.pi / 180, 1e-3)
    for q, qd, qdd in _states(robot, 3, 6):
        inputs = with_overrides(robot, example_inputs(robot), q=q, qd=qd, qdd=qdd, dq=[0.0] * 4)
        x, v, a = (np.asarray(z) * si for z in (q, qd, qdd))
        config = np.concatenate([x[:3], [math.cos(x[3]), math.sin(x[3])]])  # continuous: (cos, sin)
        data = model.createData()
        theirs = np.array(pin.rnea(model, data, config, v, a)) + model.damping * v + model.friction * np.sign(v)
        assert relative_difference(torque_terms(evaluator, inputs, with_errors=False)["tau"], theirs) < RTOL


def test_urdf_friction_round_trip_import_export_import(capsys, tmp_path):
    path, text, robot = _imported(tmp_path, FRICTION)
    toml_path = tmp_path / "chain.toml"
    assert run(capsys, "import-urdf", path, "-o", toml_path)[0] == 0
    assert toml_path.read_text() == text
    exported = tmp_path / "again.urdf"
    assert run(capsys, "export-urdf", toml_path, "-o", exported)[0] == 0
    xml = exported.read_text()
    assert xml.count("<dynamics ") == 3  # joint 4 has neither: none written
    again = robot_from_toml_text(robot_text_from_urdf(exported, "link0", "tool"), "again.toml")
    assert [float(j.drive.fv) for j in again.joints] == FV
    assert [float(j.drive.fc) for j in again.joints] == FC
    first, second = (DynamicsEvaluator(derive_dynamics(r)) for r in (robot, again))
    for q, qd, qdd in _states(robot, 2, 7):
        a = torque_terms(first, with_overrides(robot, example_inputs(robot), q=q, qd=qd, qdd=qdd, dq=[0.0] * 4))
        b = torque_terms(second, with_overrides(again, example_inputs(again), q=q, qd=qd, qdd=qdd, dq=[0.0] * 4))
        assert relative_difference(a["tau"], b["tau"]) < 1e-12
        assert relative_difference(a["friction"], b["friction"]) < 1e-15


def test_friction_of_a_massless_link_is_kept(tmp_path):
    text = (
        chain_urdf(FRICTION)
        .replace('<link name="l1"><inertial>', '<link name="l1"><x>')
        .replace('</inertial></link><link name="l2"', '</x></link><link name="l2"')
    )
    path = tmp_path / "massless.urdf"
    path.write_text(text)
    toml_text = robot_text_from_urdf(path)
    robot = robot_from_toml_text(toml_text, "massless.toml")
    assert robot.joints[0].inertial is None
    assert (float(robot.joints[0].drive.fv), float(robot.joints[0].drive.fc)) == (0.7, 1.25)


@pytest.mark.parametrize(
    ("attrs", "message"),
    [
        ('damping="-0.5"', "<dynamics damping>: -0.5 is negative"),
        ('friction="nan"', "<dynamics friction>: 'nan' is not a finite number"),
        ('friction="inf"', "<dynamics friction>: 'inf' is not a finite number"),
        ('damping="lots"', "<dynamics damping>: 'lots' is not a number"),
        ('damping="1e300"', "<dynamics damping>: 1e+300 is out of range"),
    ],
)
def test_bad_urdf_dynamics_is_one_line_naming_the_urdf_and_the_joint(capsys, tmp_path, attrs, message):
    path = tmp_path / "bad.urdf"
    path.write_text(chain_urdf(["", attrs, "", ""]))
    out = tmp_path / "bad.toml"
    refused(capsys, "import-urdf", path, "-o", out, match=f"{path}: joint 'j2': {message}")
    assert not out.exists()


def test_exported_builtin_friction_reads_back(tmp_path, capsys):
    """The PUMA 560's viscous friction (fv = B G^2) through export-urdf and import-urdf."""
    robot = load_robot("puma-560")
    path = tmp_path / "puma.urdf"
    assert run(capsys, "export-urdf", "puma-560", "-o", path)[0] == 0
    again = robot_from_toml_text(robot_text_from_urdf(path, "link0", "tool"), "again.toml")
    for a, b in zip(again.joints, robot.joints):
        assert float(a.drive.fv) == pytest.approx(float(b.drive.fv), rel=1e-12)
        assert float(a.drive.fc) == pytest.approx(float(b.drive.fc), rel=1e-12)


def test_damaged_mat_is_one_line(capsys, tmp_path):
    """Zeros over a variable's header (SciPy's compiled reader may crash on it:
    the file is read in a child process) or a cut file: one line, exit 2."""
    good = tmp_path / "good.mat"
    assert run(capsys, "dynamics", "puma-560", "--save", good)[0] == 0
    data = good.read_bytes()
    damaged = tmp_path / "Z.mat"
    for content in (data[:188] + b"\0" * 512 + data[700:], data[: len(data) // 2]):
        damaged.write_bytes(content)
        refused(capsys, "show", damaged, match="Z.mat' is not")
