"""Independent routes to kinerr's numbers, for the tests.

* :func:`numeric_recursion`: the recursion of docs/concepts.md#the-direct-kinematic-model written again
  with plain NumPy floats (no symbols), from the robot description.
* :func:`pinocchio_tool_state`: the same quantities from Pinocchio, a trusted
  rigid-body library, with the chain built joint by joint.
* :func:`random_robot_data`: seeded random serial chains as robot-file data.

All take interface units (mm, deg) and return mm, mm/s, mm/s^2 and deg/s,
deg/s^2, like :func:`kinerr.numeric.evaluate.analyze`.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from kinerr.robot import JointType, Robot


def rodrigues(axis, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def rpy_matrix(rpy) -> np.ndarray:
    roll, pitch, yaw = (float(a) for a in rpy)
    return rodrigues((0, 0, 1), yaw) @ rodrigues((0, 1, 0), pitch) @ rodrigues((1, 0, 0), roll)


def real_values(robot: Robot, parameters: dict, errors: dict) -> dict:
    """Symbol -> real value (mm) of every geometric parameter."""
    return {se.Symbol(name): parameters[name] + errors["d" + name] for name in parameters}


def numeric_fixed(fixed, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """(R_fixed, origin) of a FixedTransform at the given real parameter values."""
    origin = np.array([float(se.sympify(c).subs(values)) for c in fixed.origin])
    rpy = [float(se.sympify(a)) for a in fixed.rpy]
    return rpy_matrix(rpy), origin


def _joint_numbers(robot: Robot, inputs):
    scale = np.array([math.pi / 180 if j.type is JointType.REVOLUTE else 1.0 for j in robot.joints])
    q = (np.asarray(inputs["q"], float) + np.asarray(inputs["dq"], float)) * scale
    return q, np.asarray(inputs["qd"], float) * scale, np.asarray(inputs["qdd"], float) * scale


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def numeric_recursion(robot: Robot, inputs: dict, gravity: float | None = None) -> dict:
    """Tool state in {0} by the plain recursion; ``inputs`` has q, qd, qdd, dq,
    parameters and errors (dicts by name) in interface units."""
    values = real_values(robot, inputs["parameters"], inputs["errors"])
    q, qd, qdd = _joint_numbers(robot, inputs)
    w, v, wd = np.zeros(3), np.zeros(3), np.zeros(3)
    vd = np.array([0.0, 0.0, gravity]) if gravity is not None else np.zeros(3)
    R0, p0 = np.eye(3), np.zeros(3)
    steps = [*list(robot.joints), None]
    for i, joint in enumerate(steps):
        fixed = joint.fixed if joint is not None else robot.tool
        R_fixed, r = numeric_fixed(fixed, values)
        if joint is None:
            R_step = R_fixed
        else:
            k = np.array([float(c) for c in joint.axis])
            if joint.type is JointType.REVOLUTE:
                R_step = R_fixed @ rodrigues(k, q[i])
            else:
                R_step = R_fixed
                r = r + R_fixed @ k * q[i]
        R = R_step.T
        w_new = R @ w
        v_new = R @ (v + np.cross(w, r))
        wd_new = R @ wd
        vd_new = R @ (vd + np.cross(wd, r) + np.cross(w, np.cross(w, r)))
        if joint is not None and joint.type is JointType.REVOLUTE:
            wd_new = wd_new + np.cross(R @ w, qd[i] * k) + qdd[i] * k
            w_new = w_new + qd[i] * k
        elif joint is not None:
            v_new = v_new + qd[i] * k
            vd_new = vd_new + 2 * np.cross(w_new, qd[i] * k) + qdd[i] * k
        w, v, wd, vd = w_new, v_new, wd_new, vd_new
        p0 = p0 + R0 @ r
        R0 = R0 @ R_step
    return {
        "position": p0,
        "rotation": R0,
        "v": R0 @ v,
        "omega": np.degrees(R0 @ w),
        "v_dot": R0 @ vd,
        "omega_dot": np.degrees(R0 @ wd),
    }


def pinocchio_model(robot: Robot, parameters: dict, errors: dict):
    """A Pinocchio model of the real chain (lengths in mm, used as Pinocchio's unit)."""
    import pinocchio as pin

    values = real_values(robot, parameters, errors)
    model = pin.Model()
    parent = 0
    for i, joint in enumerate(robot.joints, start=1):
        R_fixed, origin = numeric_fixed(joint.fixed, values)
        axis = np.array([float(c) for c in joint.axis])
        jmodel = (
            pin.JointModelRevoluteUnaligned(axis)
            if joint.type is JointType.REVOLUTE
            else pin.JointModelPrismaticUnaligned(axis)
        )
        parent = model.addJoint(parent, jmodel, pin.SE3(R_fixed, origin), f"joint{i}")
    R_tool, p_tool = numeric_fixed(robot.tool, values)
    frame = model.addFrame(pin.Frame("tool", parent, pin.SE3(R_tool, p_tool), pin.FrameType.OP_FRAME))
    return model, frame


def pinocchio_tool_state(robot: Robot, inputs: dict) -> dict:
    """Tool state in {0} from Pinocchio's forward kinematics (real geometry)."""
    import pinocchio as pin

    model, frame = pinocchio_model(robot, inputs["parameters"], inputs["errors"])
    data = model.createData()
    q, qd, qdd = _joint_numbers(robot, inputs)
    pin.forwardKinematics(model, data, q, qd, qdd)
    pin.updateFramePlacements(model, data)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    vel = pin.getFrameVelocity(model, data, frame, world)
    acc = pin.getFrameClassicalAcceleration(model, data, frame, world)
    placement = data.oMf[frame]
    return {
        "position": np.array(placement.translation),
        "rotation": np.array(placement.rotation),
        "v": np.array(vel.linear),
        "omega": np.degrees(vel.angular),
        "v_dot": np.array(acc.linear),
        "omega_dot": np.degrees(acc.angular),
    }


def relative_difference(a, b) -> float:
    """max |a - b| over max(|b|, 1e-12): the relative agreement of two arrays."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


def random_unit(rng) -> list[float]:
    v = rng.normal(size=3)
    return list(v / np.linalg.norm(v))


def random_robot_data(rng, n_joints: int | None = None) -> dict:
    """A random serial chain as robot-file data: random axes (named or not),
    origins of numbers and parameter expressions, fixed rotations, revolute
    and prismatic joints, and a random example with random errors."""
    n = int(n_joints or rng.integers(1, 8))
    n_params = int(rng.integers(1, 5))
    params = {f"p{j}": float(rng.uniform(20, 400)) for j in range(n_params)}
    names = list(params)

    def coordinate():
        kind = rng.integers(0, 4)
        if kind == 0:
            return float(rng.uniform(-200, 200))
        if kind == 1:
            return str(rng.choice(names))
        if kind == 2:
            a, b = rng.choice(names, 2)
            return f"{a} - {b}/3 + {float(rng.uniform(-50, 50)):.4f}"
        return 0

    def axis():
        return str(rng.choice(["x", "y", "z", "-x", "-y", "-z"])) if rng.random() < 0.4 else random_unit(rng)

    joints = []
    for _ in range(n):
        joint = {
            "type": "revolute" if rng.random() < 0.7 else "prismatic",
            "axis": axis(),
            "origin": [coordinate() for _ in range(3)],
        }
        if rng.random() < 0.7:
            joint["rpy"] = [float(a) for a in rng.uniform(-180, 180, 3)]
        joints.append(joint)
    example = {
        "q": [float(x) for x in rng.uniform(-90, 90, n)],
        "qd": [float(x) for x in rng.uniform(-200, 200, n)],
        "qdd": [float(x) for x in rng.uniform(-500, 500, n)],
        "dq": [float(x) for x in rng.uniform(-0.5, 0.5, n)],
        "errors": {f"d{p}": float(rng.uniform(-0.5, 0.5)) for p in names},
    }
    tool = {"origin": [coordinate() for _ in range(3)], "rpy": [float(a) for a in rng.uniform(-180, 180, 3)]}
    return {"name": "random", "parameters": params, "joints": joints, "tool": tool, "example": example}


def inputs_dict(analysis_inputs) -> dict:
    """kinerr's Inputs as the plain dict the oracles take."""
    return {
        "q": list(analysis_inputs.q),
        "qd": list(analysis_inputs.qd),
        "qdd": list(analysis_inputs.qdd),
        "dq": list(analysis_inputs.dq),
        "parameters": dict(analysis_inputs.parameters),
        "errors": dict(analysis_inputs.errors),
    }
