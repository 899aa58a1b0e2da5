"""The calibrated chain of the calibration section: every cell of the robot's
description with its nominal value, the identified error acting on it and the
calibrated value (nominal + error).

* A robot given by a DH table (:mod:`kinerr.robot.dh`): its DH rows, one line a
  cell (``theta, d, a, alpha`` and Hayati's ``beta``), read back from the
  elementary steps of the description. The joint variable's cell carries the
  joint error ``dq_i``; in the ``"dh"`` error model every other cell its own
  error (``dd_i``, ``da_i``, ...); in the ``"parameters"`` model a cell is its
  expression at ``p + dp``.
* A robot given by ``[[joints]]``: the origin and rpy of every joint and of the
  tool as written, and the joint zero ``dq_i``.
* With the ``"full"`` model's frame errors ``E_i`` (``T = Fixed_i E_i Motion_i``)
  also the origin and rpy of every ``Fixed_i E_i``, nominal (``E_i = I``) and
  calibrated (a DH robot keeps its DH rows for the nominal cells and ``dq_i``).

Values in interface units: mm, deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr.robot import JointType, Robot, StepKind, to_symengine
from kinerr.robot.errormodels import frame_error_names
from kinerr.robot.names import error_name
from kinerr.symbolic.geometry import fixed_location, frame_error_location

_X, _Y, _Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)
_COLUMN = {
    (StepKind.ROTATION, _Z): "theta",
    (StepKind.TRANSLATION, _Z): "d",
    (StepKind.TRANSLATION, _X): "a",
    (StepKind.ROTATION, _X): "alpha",
    (StepKind.ROTATION, _Y): "beta",
}


@dataclass(frozen=True)
class Cell:
    """One line of the chain table.

    Attributes
    ----------
    where : str
        ``row 2`` (a DH row), ``joint 2``, ``tool`` or ``frame {2}``.
    cell : str
        ``theta``, ``d``, ``a``, ``alpha``, ``beta``; ``x``, ``y``, ``z``, ``roll``,
        ``pitch``, ``yaw``; ``joint zero``.
    unit : str
        ``mm`` or ``deg``.
    nominal, calibrated : float
        The cell's value, nominal and with the identified errors.
    errors : tuple of str
        The errors that act on the cell (none: an exact cell).
    """

    where: str
    cell: str
    unit: str
    nominal: float
    calibrated: float
    errors: tuple

    @property
    def error(self) -> float:
        """``calibrated - nominal``."""
        return self.calibrated - self.nominal


def _axis(axis) -> tuple:
    return tuple(int(c) if float(c) == int(c) else float(c) for c in axis)


def is_dh(robot: Robot) -> bool:
    """Whether the robot's chain was given by a DH table (its fixed transforms are DH steps)."""
    return any(j.fixed.steps for j in robot.joints)


def _modified(robot: Robot) -> bool:
    """Modified DH: the first joint's steps start with ``alpha, a`` (standard: ``theta, d`` only)."""
    return any(_axis(s.axis) != _Z for s in robot.joints[0].fixed.steps)


def dh_steps(robot: Robot) -> list[list[tuple]]:
    """The DH table of ``robot`` as its rows, each a list of ``(column, step, joint)`` in
    the order the convention applies them (``joint``: the step's joint, 1-based, or
    ``None`` for the tool's): the standard convention puts row ``i``'s ``a, alpha`` in
    front of joint ``i+1`` (the tool for the last row), the modified one in joint ``i``."""
    modified = _modified(robot)
    n = robot.n
    rows: list[list[tuple]] = [[] for _ in range(n)]
    x_rows: list[list[tuple]] = [[] for _ in range(n)]
    owners = [(i, joint.fixed) for i, joint in enumerate(robot.joints, start=1)] + [(None, robot.tool)]
    for i, fixed in owners:
        for step in fixed.steps:
            column = _COLUMN[(step.kind, _axis(step.axis))]
            if column in ("theta", "d") or modified:
                rows[i - 1].append((column, step, i))
            else:  # standard: the a, alpha of the previous row (the last row's in the tool)
                x_rows[(i if i is not None else n + 1) - 2].append((column, step, i))
    if modified:
        return rows
    return [z + x for z, x in zip(rows, x_rows)]


class _Values:
    """The nominal and calibrated values of the parameters (inside units: mm, rad)
    and of the errors (interface and inside units)."""

    def __init__(self, robot: Robot, calibration: dict):
        self.robot = robot
        self.errors = {name: float(e["value"]) for name, e in calibration["errors"].items()}
        self.units = calibration["units"]
        self.nominal, self.real = {}, {}
        for name, value in robot.parameters:
            angle = name in robot.angle_parameters
            inside = math.radians(value) if angle else float(value)
            self.nominal[se.Symbol(name)] = inside
            d = self.errors.get(error_name(name), 0.0) if robot.error_model == "parameters" else 0.0
            self.real[se.Symbol(name)] = inside + (math.radians(d) if angle else d)

    def inside(self, name: str) -> float:
        """The error ``name`` in inside units (rad for deg), 0 if the model has none."""
        value = self.errors.get(name, 0.0)
        return math.radians(value) if self.units.get(name) == "deg" else value

    def parameter_errors(self, expr) -> tuple:
        """The ``"parameters"`` model's errors of the parameters in ``expr``."""
        if self.robot.error_model != "parameters":
            return ()
        names = sorted(str(s) for s in to_symengine(expr).free_symbols)
        return tuple(error_name(p) for p in names if error_name(p) in self.errors)

    def value(self, expr, real: bool) -> float:
        return float(to_symengine(expr).subs(self.real if real else self.nominal))


def dh_cells(robot: Robot, calibration: dict) -> list[Cell]:
    """Every DH cell of ``robot`` (module docstring), nominal and calibrated."""
    values = _Values(robot, calibration)
    step_errors = robot.error_model == "dh"
    cells = []
    for i, row in enumerate(dh_steps(robot), start=1):
        revolute = robot.joints[i - 1].type is JointType.REVOLUTE
        for column, step, _ in row:
            angle = step.kind is StepKind.ROTATION
            nominal = values.value(step.value, False)
            calibrated = values.value(step.value, True)
            errors = list(values.parameter_errors(step.value))
            if step_errors and step.error is not None and step.error in values.errors:
                errors.append(step.error)
                calibrated += values.inside(step.error)
            if column == ("theta" if revolute else "d") and step.error is None:
                errors.append(f"dq{i}")  # the joint variable's cell
                calibrated += values.inside(f"dq{i}")
            scale = 180.0 / math.pi if angle else 1.0
            cells.append(
                Cell(f"row {i}", column, "deg" if angle else "mm", nominal * scale, calibrated * scale, tuple(errors))
            )
    return cells


def _rpy(R: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of ``R = Rz(yaw) Ry(pitch) Rx(roll)``, each within 180 deg of ``near``."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    rpy = np.array([roll, pitch, yaw])
    return near + (rpy - near + math.pi) % (2 * math.pi) - math.pi


def _numeric(T) -> np.ndarray:
    return np.array([[float(T[a, b]) for b in range(4)] for a in range(4)])


def frame_cells(robot: Robot, calibration: dict) -> list[Cell]:
    """The origin and rpy (mm, deg) of every joint's fixed transform and of the tool's,
    nominal and calibrated, and every joint's zero ``dq_i`` (module docstring)."""
    values = _Values(robot, calibration)
    full = robot.error_model == "full"
    step_errors = {name: values.inside(name) for name in values.errors} if robot.error_model == "dh" else None
    owners = [(f"joint {i}", i, joint.fixed) for i, joint in enumerate(robot.joints, start=1)]
    owners.append(("tool", robot.n + 1, robot.tool))
    cells = []
    for where, i, fixed in owners:
        frame_errors = tuple(e for e in frame_error_names(i) if e in values.errors) if full else ()
        nominal_T = _numeric(fixed_location(fixed, values.nominal))
        real_T = _numeric(fixed_location(fixed, values.real, step_errors))
        if frame_errors:
            E = frame_error_location([values.inside(name) for name in frame_error_names(i)])
            real_T = real_T @ _numeric(E)
        if fixed.steps:
            nominal_origin, nominal_rpy = nominal_T[:3, 3], _rpy(nominal_T[:3, :3], np.zeros(3))
        else:  # as written
            nominal_origin = np.array([values.value(c, False) for c in fixed.origin])
            nominal_rpy = np.array([values.value(c, False) for c in fixed.rpy])
        exact_rpy = not fixed.steps and not any(e.startswith("dr") for e in frame_errors)
        real_rpy = (
            np.array([values.value(c, True) for c in fixed.rpy]) if exact_rpy else _rpy(real_T[:3, :3], nominal_rpy)
        )
        rotation = nominal_T[:3, :3]
        for k, label in enumerate("xyz"):
            # E_i = Trans(dt) Rot(...): the origin moves by R_fixed dt, the rotation errors do not move it
            moving = [e for e in frame_errors if e[:3] in ("dtx", "dty", "dtz")]
            moving = [e for e in moving if abs(rotation[k, "xyz".index(e[2])]) > 1e-12]
            errors = [*values.parameter_errors(fixed.origin[k]), *moving]
            cells.append(Cell(where, label, "mm", nominal_origin[k], real_T[k, 3], tuple(errors)))
        for k, label in enumerate(("roll", "pitch", "yaw")):
            errors = [*values.parameter_errors(fixed.rpy[k]), *(e for e in frame_errors if e.startswith("dr"))]
            cells.append(
                Cell(where, label, "deg", math.degrees(nominal_rpy[k]), math.degrees(real_rpy[k]), tuple(errors))
            )
        if i <= robot.n and not is_dh(robot):
            unit = "deg" if robot.joints[i - 1].type is JointType.REVOLUTE else "mm"
            dq = values.errors.get(f"dq{i}", 0.0)
            cells.append(Cell(where, "joint zero", unit, 0.0, dq, (f"dq{i}",) if f"dq{i}" in values.errors else ()))
    return cells


#: The DH columns in the order of a DH table, with their headers.
DH_COLUMNS = (("theta", "θ (deg)"), ("d", "d (mm)"), ("a", "a (mm)"), ("alpha", "\u03b1 (deg)"), ("beta", "β (deg)"))


def dh_table(robot: Robot, calibration: dict | None) -> tuple[list[str], list[list]]:
    """``(columns, rows)``: the DH table of ``robot`` by row, each row ``[row, {column: Cell}]``,
    the columns those that any row has (theta, d, a, alpha, beta); the cells nominal
    and, with ``calibration``, calibrated (without: calibrated = nominal)."""
    if calibration is None:  # every error of the model at 0: the nominal table, each cell with its errors
        calibration = {"errors": {name: {"value": 0.0} for name, _ in robot.error_units}, "units": {}}
    cells = dh_cells(robot, calibration)
    rows: dict[str, dict] = {}
    for cell in cells:
        rows.setdefault(cell.where, {})[cell.cell] = cell
    present = [c for c, _ in DH_COLUMNS if any(c in r for r in rows.values())]
    return present, [[where, row] for where, row in rows.items()]
