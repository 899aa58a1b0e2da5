"""Independent routes to kinerr's joint torques, for the tests.

* :func:`pinocchio_dynamics`: a Pinocchio model (SI: metres) built joint by
  joint from the robot's numeric placements (:func:`chain_oracle.numeric_placements`,
  every error of its model) and the mass properties read from the robot-file
  data directly (a standard DH row's converted here from the DH link frame
  with the textbook ``Trans(x, a_i) Rot(x, alpha_i)``), with the rotor
  inertias as Pinocchio's armature; the torques of ``rnea`` plus friction,
  ``crba``'s ``M(q)`` and ``computeGeneralizedGravity``'s ``g(q)``.
* :func:`random_body`, :func:`add_random_inertials`: physical random mass
  properties for :func:`oracles.random_robot_data` chains.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from helpers.chain_oracle import joint_numbers, numeric_placements
from helpers.oracles import rodrigues
from kinerr.robot import JointType, Robot

MM = 1e-3


def _value(cell, parameters: dict) -> float:
    if isinstance(cell, str):
        return float(se.sympify(cell).subs({se.Symbol(k): v for k, v in parameters.items()}))
    return float(cell)


def _tensor(cells, parameters) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = (_value(c, parameters) for c in cells)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _body(table, parameters, R=None, p_mm=None):
    """(mass kg, com m, I 3x3 kg m^2) in kinerr's frame; ``R, p_mm``: the data's frame in it."""
    import pinocchio as pin

    mass = _value(table["mass"], parameters)
    com = np.array([_value(c, parameters) for c in table["com"]])
    inertia = _tensor(table["inertia"], parameters)
    if R is not None:
        com, inertia = R @ com + p_mm, R @ inertia @ R.T
    return pin.Inertia(mass, com * MM, inertia)


def chain_rows(data: dict) -> tuple[str, list]:
    for key in ("joints", "dh", "modified_dh"):
        if key in data:
            return key, data[key]
    raise AssertionError("no chain")


def pinocchio_dynamics(robot: Robot, data: dict, inputs: dict, g: float = 9.80665, payload: dict | None = None):
    """``{"tau", "M", "gravity"}`` (SI) of the real robot at ``inputs`` (interface units:
    q, qd, qdd, dq, parameters, errors), by Pinocchio, from the robot-file ``data``."""
    import pinocchio as pin

    placements = numeric_placements(robot, inputs["parameters"], inputs["errors"])
    key, rows = chain_rows(data)
    params = inputs["parameters"]
    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -g]), np.zeros(3))
    parent = 0
    armature = []
    for i, (joint, T, row) in enumerate(zip(robot.joints, placements, rows), start=1):
        axis = np.array([float(c) for c in joint.axis])
        revolute = joint.type is JointType.REVOLUTE
        jmodel = pin.JointModelRevoluteUnaligned(axis) if revolute else pin.JointModelPrismaticUnaligned(axis)
        parent = model.addJoint(parent, jmodel, pin.SE3(T[:3, :3], T[:3, 3] * MM), f"joint{i}")
        table = row.get("inertial", {})
        if "mass" in table:
            R = p = None
            if key == "dh":  # standard DH link frame i in kinerr's {i}: Trans(x, a_i) Rot(x, alpha_i)
                alpha = math.radians(_value(row["alpha"], params))
                R, p = rodrigues((1, 0, 0), alpha), np.array([_value(row["a"], params), 0.0, 0.0])
            model.appendBodyToJoint(parent, _body(table, params, R, p), pin.SE3.Identity())
        armature.append(_value(table.get("Ia", 0), params))
    if payload is not None:
        T = placements[-1]
        model.appendBodyToJoint(parent, _body(payload, params), pin.SE3(T[:3, :3], T[:3, 3] * MM))
    model.armature = np.array(armature)
    q, qd, qdd = joint_numbers(robot, inputs["q"], inputs["qd"], inputs["qdd"], inputs["dq"])
    prismatic = ~np.array(robot.joint_is_revolute())
    for x in (q, qd, qdd):
        x[prismatic] *= MM
    pdata = model.createData()
    tau = np.array(pin.rnea(model, pdata, q, qd, qdd))
    fv = np.array([_value(r.get("inertial", {}).get("fv", 0), params) for r in rows])
    fc = np.array([_value(r.get("inertial", {}).get("fc", 0), params) for r in rows])
    tau = tau + fv * qd + fc * np.sign(qd)
    M = np.array(pin.crba(model, pdata, q))
    M = np.triu(M) + np.triu(M, 1).T
    gravity = np.array(pin.computeGeneralizedGravity(model, pdata, q))
    return {"tau": tau, "M": M, "gravity": gravity}


def random_body(rng, scale_mm: float = 200.0) -> dict:
    """A physical body: random mass and centre of mass, and an inertia that is a
    sum of point masses about the centre of mass, turned at random (so positive
    definite and within the triangle inequality)."""
    mass = float(rng.uniform(0.2, 20.0))
    points = rng.normal(size=(4, 3)) * rng.uniform(0.02, 0.3)
    weights = rng.uniform(0.1, 1.0, 4) * mass / 4
    inertia = sum(w * (p @ p * np.eye(3) - np.outer(p, p)) for w, p in zip(weights, points))
    inertia = inertia + 1e-4 * np.eye(3)
    return {
        "mass": mass,
        "com": [float(c) for c in rng.uniform(-scale_mm, scale_mm, 3)],
        "inertia": [
            float(inertia[0, 0]),
            float(inertia[1, 1]),
            float(inertia[2, 2]),
            float(inertia[0, 1]),
            float(inertia[0, 2]),
            float(inertia[1, 2]),
        ],
    }


def add_random_inertials(rng, data: dict, drives: bool = True) -> dict:
    """Random ``inertial`` tables on most links of ``data`` (some links left
    massless, some com cells as parameter expressions), drives, and a payload
    half of the time. Returns ``data`` (changed in place)."""
    _, rows = chain_rows(data)
    names = list(data.get("parameters", {}))
    for k, row in enumerate(rows):
        if k > 0 and rng.random() < 0.15:
            continue
        body = random_body(rng)
        if names and rng.random() < 0.3:
            body["com"][int(rng.integers(0, 3))] = f"{rng.choice(names)}/2"
        if drives:
            body.update(Ia=float(rng.uniform(0, 2)), fv=float(rng.uniform(0, 5)), fc=float(rng.uniform(0, 3)))
        row["inertial"] = body
    if rng.random() < 0.5:
        data["payload"] = random_body(rng, 50.0)
    return data
