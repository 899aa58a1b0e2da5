"""Independent numeric routes for robots with any chain form and error model.

* :func:`numeric_placements`: the location ``Fixed_i`` (with every error of the
  robot's error model) of each link, multiplied out in plain NumPy from the
  robot description and the error-model rules of kinerr.robot.errormodels' docstring.
* :func:`pinocchio_from_chain`: a Pinocchio model built joint by joint from
  those placements (lengths in mm, Pinocchio's unit here).
* :func:`pinocchio_from_urdf`: a Pinocchio model read by Pinocchio's own URDF
  reader (metres).
* :func:`tool_state`: position, rotation, v, w, vd, wd of a frame in the world
  (mm and deg, like kinerr.numeric.evaluate.analyze).
* :func:`dh_matrix_standard`, :func:`dh_matrix_modified`: textbook DH matrices.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from helpers.oracles import rodrigues, rpy_matrix
from kinerr.robot import JointType, Robot, StepKind

FRAME_ERROR_PREFIXES = ("dtx", "dty", "dtz", "drx", "dry", "drz")


def _homogeneous(R=None, p=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def internal_values(robot: Robot, parameters: dict, errors: dict) -> tuple[dict, dict]:
    """Parameter symbol -> nominal value, and error name -> value, internal units (mm, rad)."""
    deg = math.pi / 180
    units = dict(robot.error_units)
    params = {se.Symbol(p): v * (deg if p in robot.angle_parameters else 1.0) for p, v in parameters.items()}
    errs = {name: errors.get(name, 0.0) * (deg if units[name] == "deg" else 1.0) for name in units}
    return params, errs


def numeric_placements(robot: Robot, parameters: dict, errors: dict) -> list[np.ndarray]:
    """``Fixed_1 .. Fixed_n, Fixed_tool`` (4x4, mm) with the errors of the robot's model."""
    params, errs = internal_values(robot, parameters, errors)
    if robot.error_model == "parameters":
        values = {s: v + errs.get("d" + str(s), 0.0) for s, v in params.items()}
    else:
        values = params
    out = []
    transforms = [j.fixed for j in robot.joints] + [robot.tool]
    for i, fixed in enumerate(transforms, start=1):
        T = np.eye(4)
        for step in fixed.steps:
            value = float(se.sympify(step.value).subs(values))
            if robot.error_model == "dh" and step.error is not None:
                value += errs.get(step.error, 0.0)
            axis = np.array([float(c) for c in step.axis])
            T = T @ (
                _homogeneous(R=rodrigues(axis, value))
                if step.kind is StepKind.ROTATION
                else _homogeneous(p=axis * value)
            )
        origin = np.array([float(se.sympify(c).subs(values)) for c in fixed.origin])
        T = T @ _homogeneous(rpy_matrix([float(a) for a in fixed.rpy]), origin)
        if robot.error_model == "full":
            e = [errs.get(f"{prefix}{i}", 0.0) for prefix in FRAME_ERROR_PREFIXES]
            R = rodrigues((1, 0, 0), e[3]) @ rodrigues((0, 1, 0), e[4]) @ rodrigues((0, 0, 1), e[5])
            T = T @ _homogeneous(R, e[:3])
        out.append(T)
    return out


def joint_numbers(robot: Robot, q, qd, qdd, dq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real joint coordinates, velocities, accelerations in rad or mm."""
    scale = np.array([math.pi / 180 if j.type is JointType.REVOLUTE else 1.0 for j in robot.joints])
    return (
        (np.asarray(q, float) + np.asarray(dq, float)) * scale,
        np.asarray(qd, float) * scale,
        np.asarray(qdd, float) * scale,
    )


def pinocchio_from_chain(robot: Robot, placements: list[np.ndarray]):
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i, (joint, T) in enumerate(zip(robot.joints, placements), start=1):
        axis = np.array([float(c) for c in joint.axis])
        jmodel = (
            pin.JointModelRevoluteUnaligned(axis)
            if joint.type is JointType.REVOLUTE
            else pin.JointModelPrismaticUnaligned(axis)
        )
        parent = model.addJoint(parent, jmodel, pin.SE3(T[:3, :3], T[:3, 3]), f"joint{i}")
    T = placements[-1]
    frame = model.addFrame(pin.Frame("tool", parent, pin.SE3(T[:3, :3], T[:3, 3]), pin.FrameType.OP_FRAME))
    return model, frame


def pinocchio_from_urdf(text: str, tool: str = "tool"):
    import pinocchio as pin

    model = pin.buildModelFromXML(text)
    return model, model.getFrameId(tool)


def tool_state(model, frame, q, qd, qdd, length_scale: float = 1.0) -> dict:
    """The frame's state in the world; lengths times ``length_scale`` (1000 for a model in metres)."""
    import pinocchio as pin

    data = model.createData()
    pin.forwardKinematics(model, data, np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float))
    pin.updateFramePlacements(model, data)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    vel = pin.getFrameVelocity(model, data, frame, world)
    acc = pin.getFrameClassicalAcceleration(model, data, frame, world)
    placement = data.oMf[frame]
    return {
        "position": np.array(placement.translation) * length_scale,
        "rotation": np.array(placement.rotation),
        "v": np.array(vel.linear) * length_scale,
        "omega": np.degrees(vel.angular),
        "v_dot": np.array(acc.linear) * length_scale,
        "omega_dot": np.degrees(acc.angular),
    }


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def dh_matrix_standard(theta, d, a, alpha) -> np.ndarray:
    """Spong's A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), written out entry by entry."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def dh_matrix_modified(alpha, a, theta, d, beta: float = 0.0) -> np.ndarray:
    """Craig's ^{i-1}T_i = Rx(alpha) Tx(a) Rz(theta) Tz(d), entry by entry, after Ry(beta)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    T = np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1.0]])
    return _rot_y(beta) @ T


def random_configuration(rng, robot: Robot) -> dict:
    """Random q, qd, qdd, dq in interface units."""
    revolute = np.array(robot.joint_is_revolute())
    n = robot.n
    q = np.where(revolute, rng.uniform(-180, 180, n), rng.uniform(100, 500, n))
    return {
        "q": list(q),
        "qd": list(rng.uniform(-150, 150, n)),
        "qdd": list(rng.uniform(-300, 300, n)),
        "dq": list(rng.uniform(-0.2, 0.2, n)),
    }


def random_errors(rng, robot: Robot) -> dict:
    return {name: float(rng.uniform(-0.2, 0.2)) for name in robot.error_names}
