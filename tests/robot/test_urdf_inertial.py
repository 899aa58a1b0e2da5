"""Mass properties through URDF: ``import-urdf`` keeps ``<inertial>`` (fixed
links merged, links behind joints outside the chain folded in at 0),
``export-urdf`` writes it, and the built-in UR5 and Panda carry their published
data; each against Pinocchio's rnea, crba and computeGeneralizedGravity on the
same URDF (1e-9 relative)."""

from __future__ import annotations

import math
import tomllib
from importlib import metadata, resources
from pathlib import Path

import numpy as np
import pytest
from helpers.dynamics_oracle import pinocchio_dynamics
from helpers.oracles import inputs_dict, relative_difference

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.numeric import DynamicsEvaluator, example_inputs, mass_matrix_at, torque_terms, with_overrides
from kinerr.output import urdf_from_robot
from kinerr.robot import load_robot, robot_from_dict, robot_from_toml_text, robot_text_from_urdf
from kinerr.robot.urdf import import_urdf, merge_bodies
from kinerr.symbolic import derive_dynamics

RTOL = 1e-9
G = 9.80665
ROBOTS_DIR = Path(
    metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots")
)
CHAINS = {
    "ur5": (ROBOTS_DIR / "ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "panda": (ROBOTS_DIR / "panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
}


def pinocchio_chain(path, base: str, joint_names: list[str], g: float = G):
    """Pinocchio's model of the URDF, every joint but ``joint_names`` locked at 0
    (``buildReducedModel``: their bodies merged into their parents), gravity
    ``g`` along -z of link ``base``; and the joint ids in ``joint_names`` order."""
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(path))
    locked = [jid for jid in range(1, full.njoints) if full.names[jid] not in joint_names]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    R_base = np.array(data.oMf[model.getFrameId(base)].rotation)
    model.gravity = pin.Motion(R_base @ np.array([0.0, 0.0, -g]), np.zeros(3))
    ids = [model.getJointId(name) for name in joint_names]
    assert all(jid < model.njoints for jid in ids)
    return model, ids


def pinocchio_torques(model, ids, revolute, q, qd, qdd, friction=False) -> dict:
    """``tau``, ``M`` and ``gravity`` (SI) at kinerr's interface q, qd, qdd (deg or mm), in chain order;
    with ``friction``, ``tau`` adds the URDF's ``<dynamics>``: ``damping qd + friction sign(qd)``."""
    import pinocchio as pin

    scale = np.where(revolute, math.pi / 180, 1e-3)
    qv, vv, av = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    for k, jid in enumerate(ids):
        joint = model.joints[jid]
        angle, rate, acceleration = (np.asarray(x)[k] * scale[k] for x in (q, qd, qdd))
        if joint.nq == 2:  # continuous: (cos q, sin q)
            qv[joint.idx_q : joint.idx_q + 2] = math.cos(angle), math.sin(angle)
        else:
            qv[joint.idx_q] = angle
        vv[joint.idx_v], av[joint.idx_v] = rate, acceleration
    data = model.createData()
    order = [model.joints[jid].idx_v for jid in ids]
    tau = np.array(pin.rnea(model, data, qv, vv, av))
    if friction:
        tau = tau + np.asarray(model.damping) * vv + np.asarray(model.friction) * np.sign(vv)
    tau = tau[order]
    M = np.array(pin.crba(model, data, qv))
    M = (np.triu(M) + np.triu(M, 1).T)[np.ix_(order, order)]
    gravity = np.array(pin.computeGeneralizedGravity(model, data, qv))[order]
    return {"tau": tau, "M": M, "gravity": gravity}


def kinerr_torques(evaluator, inputs, with_errors=True) -> dict:
    terms = torque_terms(evaluator, inputs, with_errors)
    return {"tau": terms["tau"], "M": mass_matrix_at(evaluator, inputs, with_errors), "gravity": terms["gravity"]}


def largest_difference(a: dict, b: dict) -> float:
    return max(relative_difference(a[k], b[k]) for k in ("tau", "M", "gravity"))


def random_states(rng, robot, count: int):
    revolute = np.array(robot.joint_is_revolute())
    for _ in range(count):
        n = robot.n
        q = np.where(revolute, rng.uniform(-180, 180, n), rng.uniform(0, 40, n))
        yield q, rng.uniform(-150, 150, n), rng.uniform(-300, 300, n)


def joint_names(text: str) -> list[str]:
    data = tomllib.loads(text)
    return [row["name"] for row in data["joints"]]


def compare_with_urdf(
    robot, path, base, names, seed, with_errors=False, count=4, backend=None, edit=None, friction=False
) -> float:
    """Largest relative difference, over random states, of kinerr's torques (nominal,
    or real) and Pinocchio's on ``path`` with joints ``names`` (the rest locked;
    ``edit(model)`` may change Pinocchio's model first)."""
    model, ids = pinocchio_chain(path, base, names)
    if edit is not None:
        edit(model)
    evaluator = DynamicsEvaluator(derive_dynamics(robot), backend)
    revolute = np.array(robot.joint_is_revolute())
    rng = np.random.default_rng(seed)
    worst = 0.0
    base_inputs = example_inputs(robot)
    for q, qd, qdd in random_states(rng, robot, count):
        dq = None if with_errors else [0.0] * robot.n
        inputs = with_overrides(robot, base_inputs, q=list(q), qd=list(qd), qdd=list(qdd), dq=dq)
        ours = kinerr_torques(evaluator, inputs, with_errors)
        worst = max(worst, largest_difference(ours, pinocchio_torques(model, ids, revolute, q, qd, qdd, friction)))
    return worst


# ---------------------------------------------------------------- import


@pytest.mark.parametrize("key", sorted(CHAINS))
def test_imported_urdf_against_pinocchio_on_the_same_file(key):
    path, base, tip = CHAINS[key]
    text, notes = import_urdf(path, base, tip)
    robot = robot_from_toml_text(text, f"{key}.toml")
    assert robot.has_inertial_data
    # the NumPy route: SymEngine's cse clashes with parameters named x<k> (see below)
    worst = compare_with_urdf(robot, path, base, joint_names(text), seed=21, backend="numpy", friction=True)
    assert worst < RTOL, f"{key}: {worst:.3e}"
    if key == "panda":  # the fingers (prismatic, beside the tip) are held at 0, with a note each
        assert len(notes) == 2
        assert all("not in the chain: held at 0" in note for note in notes)
        assert sum(line.startswith("# Note: joint 'panda_finger_joint") for line in text.splitlines()) == 2
    else:
        assert notes == ()


# SymEngine's Lambdify(cse=True) names its temporaries x0, x1, ...: before kinerr.numeric.lambdify
# renamed the arguments, these imported parameters x1, x2, ... clashed with them (wrong torques).
@pytest.mark.parametrize("backend", ["llvm", "lambda"])
@pytest.mark.parametrize("key", sorted(CHAINS))
def test_imported_urdf_with_the_cse_backends(key, backend):
    path, base, tip = CHAINS[key]
    text = robot_text_from_urdf(path, base, tip)
    robot = robot_from_toml_text(text, f"{key}.toml")
    assert (
        compare_with_urdf(robot, path, base, joint_names(text), seed=100, count=20, backend=backend, friction=True)
        < RTOL
    )


# ---------------------------------------------------------------- built-in robots

UR5_JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def builtin_data(name: str) -> dict:
    return tomllib.loads(resources.files("kinerr.robot.builtin").joinpath(f"{name}.toml").read_text())


def test_builtin_ur5_against_pinocchio_on_its_urdf():
    """The built-in UR5 (DH, data converted to the DH link frames) moves and weighs
    like example-robot-data's ur5_robot.urdf (whose pi/2 is 1.57079632679: 1e-11)."""
    path, base, _ = CHAINS["ur5"]
    worst = compare_with_urdf(load_robot("ur5"), path, base, UR5_JOINTS, seed=5)
    assert worst < RTOL, f"{worst:.3e}"


def test_builtin_panda_against_pinocchio_on_its_urdf():
    """The built-in Panda (Gaz et al. 2019, modified DH frames) against
    example-robot-data's panda.urdf (the same identified values, in the same
    frames) without the hand: link 7 alone, the fingers locked."""
    import pinocchio as pin

    path, base, _ = CHAINS["panda"]
    data = builtin_data("franka-panda")["modified_dh"][6]["inertial"]
    ixx, iyy, izz, ixy, ixz, iyz = data["inertia"]
    link7 = pin.Inertia(
        data["mass"], np.array(data["com"]) * 1e-3, np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    )

    def without_hand(model):
        model.inertias[model.getJointId("panda_joint7")] = link7

    worst = compare_with_urdf(load_robot("franka-panda"), path, base, PANDA_JOINTS, seed=6, edit=without_hand)
    assert worst < RTOL, f"{worst:.3e}"


@pytest.mark.parametrize("name", ["ur5", "franka-panda"])
@pytest.mark.parametrize("with_errors", [False, True])
def test_builtin_against_the_joint_by_joint_oracle(name, with_errors):
    robot = load_robot(name)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    rng = np.random.default_rng(8)
    for q, qd, qdd in random_states(rng, robot, 3):
        inputs = with_overrides(robot, example_inputs(robot), q=list(q), qd=list(qd), qdd=list(qdd))
        d = inputs_dict(inputs)
        if not with_errors:
            d = dict(d, dq=[0.0] * robot.n, errors=dict.fromkeys(d["errors"], 0.0))
        oracle = pinocchio_dynamics(robot, builtin_data(name), d)
        assert largest_difference(kinerr_torques(evaluator, inputs, with_errors), oracle) < RTOL


# ---------------------------------------------------------------- export


@pytest.mark.parametrize("name", ["ur5", "franka-panda", "puma-560"])
def test_exported_real_urdf_gives_kinerr_real_torques(name, tmp_path):
    """export-urdf --real (the example's errors, dq folded in): Pinocchio on that
    file gives kinerr's real torques at kinerr's q; it imports back to the same bodies."""
    robot = load_robot(name)
    path = tmp_path / f"{name}-real.urdf"
    assert main(["export-urdf", name, "--real", "-o", str(path)]) == 0
    names = [f"joint{i}" for i in range(1, robot.n + 1)]
    model, ids = pinocchio_chain(path, "link0", names)
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    revolute = np.array(robot.joint_is_revolute())
    drives = any(float(j.drive.Ia) or float(j.drive.fv) or float(j.drive.fc) for j in robot.joints)
    rng = np.random.default_rng(9)
    for q, qd, qdd in random_states(rng, robot, 3):
        inputs = with_overrides(robot, example_inputs(robot), q=list(q), qd=list(qd), qdd=list(qdd))
        ours = kinerr_torques(evaluator, inputs)
        if drives:  # URDF has no rotor inertia: compare the rigid-body part
            terms = torque_terms(evaluator, inputs)
            Ia = np.array([float(j.drive.Ia) for j in robot.joints])
            ours = dict(
                ours,
                tau=terms["tau"] - terms["friction"] - Ia * np.asarray(qdd) * np.where(revolute, math.pi / 180, 1e-3),
                M=ours["M"] - np.diag(Ia),
            )
        theirs = pinocchio_torques(model, ids, revolute, q, qd, qdd)
        assert largest_difference(ours, theirs) < RTOL
    again = robot_from_toml_text(robot_text_from_urdf(path, "link0", "tool"), "again.toml")
    for a, b in zip(again.joints, robot.joints):
        assert (a.inertial is None) == (b.inertial is None)
        if a.inertial is not None:
            assert float(a.inertial.mass) == pytest.approx(float(b.inertial.mass), rel=1e-15)


# ---------------------------------------------------------------- merging and folding

LINK = '<link name="{name}">{inertial}</link>'
INERTIAL = (
    '<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{m}"/>'
    '<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0.001" iyz="-0.002"/></inertial>'
)
JOINT = (
    '<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>'
    '<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
    '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
)


def _urdf(links: dict, joints: list) -> str:
    body = "".join(
        LINK.format(
            name=name,
            inertial=""
            if spec is None
            else INERTIAL.format(**{"ixx": 0.05, "iyy": 0.04, "izz": 0.03, "ixy": 0.004, **spec}),
        )
        for name, spec in links.items()
    )
    return '<robot name="t">' + body + "".join(JOINT.format(**{"axis": "0 0 1", **j}) for j in joints) + "</robot>"


def _chain_urdf() -> str:
    """base -j1- a -j2- b =fixed= c (a fixed child body, turned) =fixed= tip -j4- d (beyond the tip, prismatic)."""
    links = {
        "base": {"xyz": "0 0 0.1", "rpy": "0 0 0", "m": 5},
        "a": {"xyz": "0.1 0.02 0.3", "rpy": "0.3 -0.2 0.5", "m": 3},
        "b": {"xyz": "0.2 -0.05 0.01", "rpy": "0 0.4 0", "m": 2},
        "c": {
            "xyz": "0.03 0.01 0.05",
            "rpy": "1.0 0.2 -0.3",
            "m": 0.7,
            "ixx": 0.004,
            "iyy": 0.005,
            "izz": 0.006,
            "ixy": 0,
        },
        "tip": None,
        "d": {"xyz": "0 0.05 0.02", "rpy": "0 0 0.7", "m": 1.5},
    }
    joints = [
        {"name": "j1", "type": "revolute", "parent": "base", "child": "a", "xyz": "0 0 0.2", "rpy": "0 0 0"},
        {
            "name": "j2",
            "type": "continuous",
            "parent": "a",
            "child": "b",
            "xyz": "0.1 0.2 0.3",
            "rpy": "1.2 0.1 -0.4",
            "axis": "0 1 0",
        },
        {"name": "j3", "type": "fixed", "parent": "b", "child": "c", "xyz": "0.3 0 0.1", "rpy": "0.2 0.5 1.0"},
        {"name": "jt", "type": "fixed", "parent": "c", "child": "tip", "xyz": "0 0 0.05", "rpy": "0 0 0.3"},
        {
            "name": "j4",
            "type": "prismatic",
            "parent": "tip",
            "child": "d",
            "xyz": "0.02 0 0.1",
            "rpy": "0.1 0 0",
            "axis": "1 0 0",
        },
    ]
    return _urdf(links, joints)


def test_fixed_child_merged_and_body_beyond_the_tip_folded(tmp_path, capsys):
    path = tmp_path / "chain.urdf"
    path.write_text(_chain_urdf())
    text, notes = import_urdf(path, "base", "tip")
    robot = robot_from_toml_text(text, "chain.toml")
    assert [float(j.inertial.mass) for j in robot.joints] == pytest.approx([3.0, 2.0 + 0.7 + 1.5], rel=1e-15)
    assert len(notes) == 1
    assert "joint 'j4' (prismatic) is not in the chain: held at 0" in notes[0]
    assert f"# Note: {notes[0]}." in text
    # Pinocchio merges the fixed link c, and (j4 locked at 0) the body d, itself
    worst = compare_with_urdf(robot, path, "base", ["j1", "j2"], seed=3, backend="numpy")
    assert worst < RTOL, f"{worst:.3e}"
    out = tmp_path / "chain.toml"
    assert main(["import-urdf", str(path), "--base", "base", "--tip", "tip", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert err == f"kinerr: note: {notes[0]}\n"
    assert out.read_text() == text


def test_massless_chain_has_no_inertial_tables(tmp_path):
    path = tmp_path / "bare.urdf"
    path.write_text(
        _urdf(
            {"a": {"xyz": "0 0 0", "rpy": "0 0 0", "m": 2}, "b": None},
            [{"name": "j1", "type": "revolute", "parent": "a", "child": "b", "xyz": "0 0 0.2", "rpy": "0 0 0"}],
        )
    )
    text = robot_text_from_urdf(path)
    assert not any(line.startswith("[joints.inertial]") for line in text.splitlines())
    assert not robot_from_toml_text(text, "bare.toml").has_inertial_data


def test_merge_bodies_is_the_parallel_axis_theorem():
    rng = np.random.default_rng(4)
    parts = []
    for _ in range(3):
        A = rng.normal(size=(3, 3))
        parts.append((float(rng.uniform(0.5, 3)), rng.normal(size=3), A @ A.T + np.eye(3)))
    mass, com, inertia = merge_bodies(parts)
    # the inertia about the origin is the sum of the parts' (Steiner), either way
    about_origin = sum(t + m * (c @ c * np.eye(3) - np.outer(c, c)) for m, c, t in parts)
    np.testing.assert_allclose(inertia + mass * (com @ com * np.eye(3) - np.outer(com, com)), about_origin, rtol=1e-13)
    assert mass == pytest.approx(sum(m for m, _, _ in parts))


# ---------------------------------------------------------------- bad <inertial>


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"m": -1}, r"link 'b': <inertial>: the mass -1 kg is negative"),
        (
            {"m": 1, "ixx": 0.01, "iyy": 0.01, "izz": -0.01, "ixy": 0},
            r"link 'b': <inertial>: inertia: not positive definite",
        ),
        ({"m": "nan"}, r"link 'b': <inertial>: the mass holds a number that is not finite"),
        ({"m": 1, "ixx": "inf"}, r"link 'b': <inertial>: the inertia holds a number that is not finite"),
        ({"m": 1, "xyz": "0 nan 0"}, r"link 'b': <inertial>: the origin holds a number that is not finite"),
    ],
)
def test_bad_inertial_is_one_line_naming_the_urdf_and_the_link(tmp_path, capsys, spec, message):
    path = tmp_path / "bad.urdf"
    path.write_text(
        _urdf(
            {"a": None, "b": dict({"xyz": "0 0 0", "rpy": "0 0 0"}, **spec)},
            [{"name": "j1", "type": "revolute", "parent": "a", "child": "b", "xyz": "0 0 0.2", "rpy": "0 0 0"}],
        )
    )
    with pytest.raises(KinerrError, match=message):
        robot_text_from_urdf(path)
    out = tmp_path / "bad.toml"
    assert main(["import-urdf", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert str(path) in err
    assert "link 'b'" in err
    assert not out.exists()


def test_exported_payload_is_the_tool_links_inertial(tmp_path):
    """A payload on the tool frame is the URDF ``tool`` link's ``<inertial>``; Pinocchio agrees."""
    data = builtin_data("ur5")
    data["payload"] = {"mass": 2.5, "com": [10.0, -20.0, 60.0], "inertia": [0.02, 0.03, 0.025, 0.001, -0.002, 0.0015]}
    robot = robot_from_dict(data, "ur5-payload.toml")
    path = tmp_path / "payload.urdf"
    path.write_text(urdf_from_robot(robot, example_inputs(robot), real=True))
    model, ids = pinocchio_chain(path, "link0", [f"joint{i}" for i in range(1, robot.n + 1)])
    evaluator = DynamicsEvaluator(derive_dynamics(robot))
    revolute = np.array(robot.joint_is_revolute())
    for q, qd, qdd in random_states(np.random.default_rng(12), robot, 3):
        inputs = with_overrides(robot, example_inputs(robot), q=list(q), qd=list(qd), qdd=list(qdd))
        theirs = pinocchio_torques(model, ids, revolute, q, qd, qdd)
        assert largest_difference(kinerr_torques(evaluator, inputs), theirs) < RTOL
