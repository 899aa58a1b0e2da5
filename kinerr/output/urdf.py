"""URDF out: a kinerr robot (nominal or real) as URDF.

URDF lengths are metres, kinerr's millimetres; angles radians. The reader of
URDF files (and the unit conventions) is :mod:`kinerr.robot.urdf`.

Export (:func:`urdf_from_robot`): links ``link0`` (the base) .. ``link<n>``
and ``tool``, joints ``joint1`` .. ``joint<n>`` and the fixed ``tool_joint``.
Each joint origin is the numeric ``Fixed_i`` of the model (its DH steps,
origin and rpy, and with ``real`` every error of the error model, the joint
error ``dq_i`` folded in as ``Fixed_i Motion_i(dq_i)``, so that URDF joint
value ``q`` is kinerr's real coordinate ``q + dq``). Joint limits are the
robot's ``limits`` (deg to rad, mm to m; they bound the URDF joint value,
which is kinerr's ``q``); a joint without limits gets placeholders (``±pi``
rad, ``±1`` m). Effort and velocity are always 0 placeholders: kinerr does
not know them.

Mass properties: link ``i``'s ``<inertial>`` is kinerr's body of link ``i``
(its frame ``{i}`` is URDF link ``link<i>``'s, nominal or real: the mass
moves with its link), origin ``xyz`` its centre of mass (mm to m), ``rpy`` 0,
the inertia about the centre of mass in the axes of ``{i}``; the payload is
the ``tool`` link's. Expressions are taken at the parameters of the inputs.
Friction: a joint whose drive has ``fv`` or ``fc`` not zero gets
``<dynamics damping="fv" friction="fc"/>`` (N m s/rad and N m, or N s/m and
N for a prismatic joint: the units of both), as ``import-urdf`` reads it back.
What URDF cannot hold, kinerr writes in a ``<kinerr version="1">`` element
of the ``<robot>`` (URDF readers ignore elements they do not know;
:mod:`kinerr.robot.urdf` reads it back): each drive's rotor inertia ``Ia``
(``<drive joint="joint<i>" rotor_inertia="..."/>``, kg m^2 or kg, the inertia
Pinocchio calls the joint's ``armature``) and the ``[compliance]`` entries
(``<compliance joint="joint<i>" c="..." s="..."/>``, c in deg/(N m), s
dimensionless). :func:`urdf_extension_notes` names them, for the one note the
command prints.
"""

from __future__ import annotations

import math

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.numeric import Inputs, example_inputs
from kinerr.robot import JointType, Robot, yourdfpy_module
from kinerr.symbolic import fixed_location, make_symbols, matrix_from_axis_angle, model_terms
from kinerr.units import DEG, MM_PER_M

#: The version of the ``<kinerr>`` extension element (module docstring).
EXTENSION_VERSION = 1


def _motion(joint, dq: float) -> np.ndarray:
    """``Motion_i(dq)``: rotation by ``dq`` rad about, or translation by ``dq`` mm along, ``k_i``."""
    axis = [float(c) for c in joint.axis]
    T = np.eye(4)
    if joint.type is JointType.REVOLUTE:
        T[:3, :3] = np.array(matrix_from_axis_angle(axis, dq).tolist(), dtype=float)
    else:
        T[:3, 3] = np.array(axis) * dq
    return T


def _parameter_values(robot: Robot, symbols, inputs: Inputs) -> dict:
    """The parameter symbols at the values of ``inputs`` (mm; rad for angle parameters)."""
    return dict(zip(symbols.params, (v * (DEG if p in robot.angle_parameters else 1.0) for p, v in inputs.parameters)))


def body_numbers(robot: Robot, inputs: Inputs) -> list[tuple[float, np.ndarray, np.ndarray] | None]:
    """``(mass kg, com mm, inertia 3x3 kg m^2)`` of links 1..n and then of the
    payload (None where massless), numeric at the parameters of ``inputs``."""
    symbols = make_symbols(robot.n, robot.parameter_names, robot.error_names)
    values = _parameter_values(robot, symbols, inputs)
    out = []
    for body in [*(joint.inertial for joint in robot.joints), robot.payload]:
        if body is None:
            out.append(None)
            continue

        def number(cell):
            return float(cell.subs(values)) if isinstance(cell, se.Basic) else float(cell)

        out.append(
            (
                number(body.mass),
                np.array([number(c) for c in body.com]),
                np.array([[number(c) for c in row] for row in body.matrix().tolist()]),
            )
        )
    return out


def drive_numbers(robot: Robot, inputs: Inputs) -> list[tuple[float, float]]:
    """``(fv, fc)`` of joints 1..n, numeric at the parameters of ``inputs``
    (N m s/rad and N m, or N s/m and N for a prismatic joint)."""
    symbols = make_symbols(robot.n, robot.parameter_names, robot.error_names)
    values = _parameter_values(robot, symbols, inputs)

    def number(cell):
        return float(cell.subs(values)) if isinstance(cell, se.Basic) else float(cell)

    return [(number(joint.drive.fv), number(joint.drive.fc)) for joint in robot.joints]


def rotor_inertias(robot: Robot, inputs: Inputs) -> list[float]:
    """The drives' rotor inertias ``Ia`` of joints 1..n (kg m^2, or kg for a prismatic joint),
    numeric at the parameters of ``inputs``: what a URDF cannot hold."""
    symbols = make_symbols(robot.n, robot.parameter_names, robot.error_names)
    values = _parameter_values(robot, symbols, inputs)
    return [
        float(joint.drive.Ia.subs(values)) if isinstance(joint.drive.Ia, se.Basic) else float(joint.drive.Ia)
        for joint in robot.joints
    ]


def _urdf_dynamics(yourdfpy, drive: tuple[float, float]):
    """A URDF ``<dynamics damping friction>``, or None when both are zero."""
    fv, fc = drive
    if not (fv or fc):
        return None
    return yourdfpy.Dynamics(damping=fv, friction=fc)


def fixed_locations(robot: Robot, inputs: Inputs, real: bool) -> list[np.ndarray]:
    """``Fixed_1 .. Fixed_n`` and the tool's, numeric (mm), nominal or with
    every error of ``inputs`` (joint errors folded in when ``real``)."""
    symbols = make_symbols(robot.n, robot.parameter_names, robot.error_names)
    real_subs, cell_errors, frame_errors = model_terms(robot, symbols)
    values = _parameter_values(robot, symbols, inputs)
    named = dict(inputs.errors)
    units = dict(robot.error_units)
    for symbol in symbols.dparams:
        name = str(symbol)
        scale = DEG if units[name] == "deg" else 1.0
        values[symbol] = named.get(name, 0.0) * scale if real else 0.0
    fixed = [joint.fixed for joint in robot.joints] + [robot.tool]
    out = []
    for i, (transform, frame_error) in enumerate(zip(fixed, frame_errors)):
        T = fixed_location(transform, real_subs, cell_errors)
        if frame_error is not None:
            T = T * frame_error
        M = np.array(T.subs(values).tolist(), dtype=float)
        if real and i < robot.n:
            joint = robot.joints[i]
            dq = inputs.dq[i] * (DEG if joint.type is JointType.REVOLUTE else 1.0)
            M = M @ _motion(joint, dq)
        out.append(M)
    return out


def _check_finite(robot: Robot, locations: list[np.ndarray], real: bool, bodies=(), drives=()) -> None:
    """Refuse joint origins, limits, mass properties or friction that are not finite:
    a URDF file never holds ``inf`` or ``nan``. The message names the joint (or link) and the field."""
    chain = "real" if real else "nominal"
    for i, drive in enumerate(drives, start=1):
        if not all(math.isfinite(v) for v in drive):
            raise KinerrError(
                f"cannot export the {chain} chain of {robot.name} as URDF: joint {i} (URDF joint 'joint{i}'): "
                f"the friction fv, fc is not finite ({drive[0]:g}, {drive[1]:g}); check --param"
            )
    for i, body in enumerate(bodies, start=1):
        if body is None:
            continue
        what = f"link {i} (URDF link 'link{i}')" if i <= robot.n else "the payload (URDF link 'tool')"
        for field, values in zip(("mass", "com (mm)", "inertia"), body):
            values = np.atleast_1d(np.asarray(values, dtype=float))
            if not np.all(np.isfinite(values)):
                shown = ", ".join(f"{v:g}" for v in values.ravel())
                raise KinerrError(
                    f"cannot export the {chain} chain of {robot.name} as URDF: {what}: {field} is not finite "
                    f"([{shown}]); the parameters are too large for double precision (check --param)"
                )
    for i, M in enumerate(locations, start=1):
        joint = robot.joints[i - 1] if i <= robot.n else None
        name = f"joint{i}" if joint is not None else "tool_joint"
        what = f"joint {i}" if joint is not None else "the tool"
        fields = [("origin xyz (mm)", M[:3, 3]), ("origin rotation", M[:3, :3])]
        if joint is not None:
            fields.append(("axis", np.array([float(c) for c in joint.axis])))
            if joint.limits is not None:
                fields.append(("limits", np.array([float(v) for v in joint.limits])))
        for field, values in fields:
            values = np.asarray(values, dtype=float)
            if not np.all(np.isfinite(values)):
                shown = ", ".join(f"{v:g}" for v in values.ravel())
                raise KinerrError(
                    f"cannot export the {chain} chain of {robot.name} as URDF: {what} (URDF joint {name!r}): "
                    f"{field} is not finite ([{shown}]); the parameters or errors are too large for double "
                    "precision (check --param and --dq)"
                )


def _urdf_inertial(yourdfpy, body):
    """A URDF ``<inertial>`` (m, origin at the centre of mass, axes of the link) or None."""
    if body is None:
        return None
    mass, com, inertia = body
    origin = np.eye(4)
    origin[:3, 3] = com / MM_PER_M
    return yourdfpy.Inertial(origin=origin, mass=mass, inertia=inertia)


def urdf_from_robot(robot: Robot, inputs: Inputs | None = None, real: bool = False) -> str:
    """The robot's chain as URDF text (metres, radians), nominal or real.

    Parameters
    ----------
    robot : Robot
        The robot (:func:`kinerr.load_robot`).
    inputs : Inputs or None
        The parameters (mm, deg) and, for ``real``, the errors (mm, deg) and
        joint errors ``dq`` (deg or mm) the chain is taken at; None: the robot
        file's example (:func:`kinerr.numeric.example_inputs`).
    real : bool
        The real chain (every error of the error model folded into the joint
        origins, ``dq_i`` as ``Fixed_i Motion_i(dq_i)``) instead of the nominal one.

    Returns
    -------
    str
        The URDF document: links ``link0`` (the base, frame ``{0}``) ..
        ``link<n>`` and ``tool``, joints ``joint1`` .. ``joint<n>`` and
        ``tool_joint``; each joint's origin the pose of frame ``{i}`` in frame
        ``{i-1}`` (m, rad), its limits in rad or m; the mass properties (kg,
        m, kg m^2, in the axes of each link's frame) and friction where the
        robot file has them (module docstring).

    Raises
    ------
    KinerrError
        A joint origin, axis, limit, mass property or friction is not finite
        (parameters or errors too large for double precision): the message
        names the joint or link and the field.
    """
    yourdfpy = yourdfpy_module()
    inputs = inputs or example_inputs(robot)
    with np.errstate(all="ignore"):  # a value that is not finite is named below, not warned about
        locations = fixed_locations(robot, inputs, real)
        bodies = body_numbers(robot, inputs)
        drives = drive_numbers(robot, inputs)
    _check_finite(robot, locations, real, bodies, drives)
    inertials = [None, *(_urdf_inertial(yourdfpy, body) for body in bodies)]
    names = [f"link{i}" for i in range(robot.n + 1)] + ["tool"]
    links = [yourdfpy.Link(name=name, inertial=inertial) for name, inertial in zip(names, inertials)]
    joints = []
    for i, (M, joint) in enumerate(zip(locations, [*list(robot.joints), None]), start=1):
        origin = M.copy()
        origin[:3, 3] /= MM_PER_M
        parent = f"link{i - 1}"
        if joint is None:
            joints.append(yourdfpy.Joint(name="tool_joint", type="fixed", parent=parent, child="tool", origin=origin))
            continue
        revolute = joint.type is JointType.REVOLUTE
        if joint.limits is None:
            lower, upper = (-math.pi, math.pi) if revolute else (-1.0, 1.0)
        elif revolute:
            lower, upper = (math.radians(v) for v in joint.limits)
        else:
            lower, upper = (v / MM_PER_M for v in joint.limits)
        limit = yourdfpy.Limit(effort=0.0, velocity=0.0, lower=lower, upper=upper)
        joints.append(
            yourdfpy.Joint(
                name=f"joint{i}",
                type="revolute" if revolute else "prismatic",
                parent=parent,
                child=f"link{i}",
                origin=origin,
                axis=np.array([float(c) for c in joint.axis]),
                limit=limit,
                dynamics=_urdf_dynamics(yourdfpy, drives[i - 1]),
            )
        )
    model = yourdfpy.URDF(
        robot=yourdfpy.Robot(name=robot.name + ("-real" if real else ""), links=links, joints=joints),
        build_scene_graph=False,
        load_meshes=False,
    )
    text = model.write_xml_string()
    text = text.decode("utf-8") if isinstance(text, bytes) else text
    rotors = rotor_inertias(robot, inputs)
    if not (any(rotors) or robot.compliance):
        return text
    return _with_extension(text, rotors, robot.compliance)


def _with_extension(text: str, rotors: list[float], compliance: tuple) -> str:
    """``text`` with the ``<kinerr>`` element (module docstring) as the last child of ``<robot>``."""
    from lxml import etree

    root = etree.fromstring(text.encode("utf-8"))
    extension = etree.SubElement(root, "kinerr", version=str(EXTENSION_VERSION))
    for i, ia in enumerate(rotors, start=1):
        if ia != 0.0:
            etree.SubElement(extension, "drive", joint=f"joint{i}", rotor_inertia=repr(float(ia)))
    by_joint: dict[int, dict] = {}
    for name, value in compliance:
        by_joint.setdefault(int(name[1:]), {})[name[0]] = repr(float(value))
    for i in sorted(by_joint):
        etree.SubElement(extension, "compliance", joint=f"joint{i}", **by_joint[i])
    etree.indent(root, space="  ")
    return etree.tostring(root, xml_declaration=True, encoding="utf-8", pretty_print=True).decode("utf-8")


def urdf_extension_notes(robot: Robot, inputs: Inputs | None = None) -> list[str]:
    """What :func:`urdf_from_robot` writes in its ``<kinerr>`` element because URDF has no
    place for it, one phrase per kind (empty when nothing): for the command's note."""
    inputs = inputs or example_inputs(robot)
    notes = []
    rotors = [
        f"joint {i}{f' {joint.name!r}' if joint.name else ''} ({ia:g})"
        for i, (joint, ia) in enumerate(zip(robot.joints, rotor_inertias(robot, inputs)), start=1)
        if ia != 0.0
    ]
    if rotors:
        notes.append("the drives' rotor inertias Ia (kg m^2; Pinocchio's armature): " + ", ".join(rotors))
    if robot.compliance:
        notes.append("the joint compliances of [compliance]: " + ", ".join(f"{k} = {v:g}" for k, v in robot.compliance))
    return notes


__all__ = [
    "EXTENSION_VERSION",
    "body_numbers",
    "drive_numbers",
    "fixed_locations",
    "rotor_inertias",
    "urdf_extension_notes",
    "urdf_from_robot",
]
