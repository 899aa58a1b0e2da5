"""URDF in: a serial chain of a URDF as a kinerr robot file.

URDF files are read and written with yourdfpy (a maintained, light URDF
library: it parses into plain dataclasses and writes them back, with full
float precision, without loading meshes); kinerr adds the chain extraction
and the unit change. URDF lengths are metres, kinerr's millimetres: every
length is multiplied by 1000 on import and divided by 1000 on export. Angles
are radians in URDF and degrees in robot files.

A URDF joint's location is ``Trans(xyz) Rot(rpy)`` with ``Rot(rpy) =
Rz(yaw) Ry(pitch) Rx(roll)``, then the motion about or along ``axis``: the
very form of a kinerr ``[[joints]]`` table, so the import is exact.

Import (:func:`robot_text_from_urdf`): the chain from ``base`` to ``tip``;
``revolute`` and ``continuous`` joints become revolute, ``prismatic`` stays;
``fixed`` joints are folded into the origin of the next moving joint (or,
after the last one, into the ``[tool]``). Every origin coordinate becomes a
parameter ``x<i>, y<i>, z<i>`` (mm; frame ``{i}``, the tool being ``{n+1}``),
so the file's ``"parameters"`` error model has an error for each. The
``<limit lower upper>`` of a revolute or prismatic joint becomes its
``limits`` (rad to deg, m to mm; a missing bound is 0, as in the URDF
specification, and a range with ``lower == upper`` is not kept; ``lower >
upper`` is refused); continuous joints have none. A mimic joint in the chain
is refused, naming it, and so are two links or two joints of the same name;
every name is written as a TOML string with its quotes, backslashes and
control characters escaped, so any import reads back. The example ``q`` is 0, or the middle of the limits of a
joint whose range does not hold 0.

Mass properties (:func:`import_urdf`): link ``i``'s body is the child link of
moving joint ``i`` with every link hanging from it except through moving joint
``i+1``: links joined by fixed joints are merged into it (as URDF readers such
as Pinocchio do), and links behind moving joints outside the chain (beyond the
tip, or on a side branch such as a gripper's fingers) are folded in at joint
value 0, with a note. Each ``<inertial>`` (origin ``xyz``, ``rpy``) is taken
into frame ``{i}`` exactly, ``c = R xyz + p``, ``I = R I_urdf R^T`` with
``(R, p)`` the link frame in ``{i}``, and the parts are combined by the
parallel-axis theorem (:func:`merge_bodies`); the result is written as the
row's ``[joints.inertial]`` (mass kg, com mm, inertia kg m^2 about the com). A
link without ``<inertial>``, or with zero mass and inertia, is massless, and a
massless chain gets no inertial tables (but for friction, below).

Only what the chain needs stops an import. A link whose ``<inertial>`` has no
``<mass>``, or a positive mass with a zero or missing ``<inertia>`` (common for
tool and sensor links), and any link hanging from the chain (beyond the tip, or
on a side branch) whose ``<inertial>`` or joint origin is unusable, makes the
body it belongs to unknown: that row gets ``[joints.inertial] missing = true``
(the kinematics, calibration and export work; the dynamic model is refused
naming the link), with one note naming the URDF link. A link of the chain
itself (the child of a joint from ``base`` to ``tip``) whose mass is negative
or not finite, or whose inertia is not positive definite (and not zero), is
refused, naming the link.

Friction (:func:`_drive`): a moving joint's ``<dynamics damping friction>``
is its drive's viscous ``fv`` (damping, N m s/rad or N s/m) and Coulomb ``fc``
(friction, N m or N), written in the link's ``[joints.inertial]`` (a table of
``fv``, ``fc`` only for a massless link) when not zero; a value that is not a
finite number, or is negative, is refused, naming the URDF and the joint.

kinerr's own extension (:func:`_extension`): what a URDF cannot hold and
``kinerr export-urdf`` writes in a ``<kinerr version="1">`` element of the
``<robot>`` (:mod:`kinerr.output.urdf`) is read back: ``<drive joint
rotor_inertia>`` becomes the drive's ``Ia`` (kg m^2, or kg), ``<compliance
joint c s>`` the ``[compliance]`` entries ``c<i>``, ``s<i>``, ``i`` counted
along the imported chain. Other URDF readers ignore the element.

Export, which needs the symbolic model, is in :mod:`kinerr.output.urdf`.
"""

from __future__ import annotations

import io
import logging
import math
import re
from pathlib import Path

import numpy as np

from ..errors import KinerrError
from ..limits import MAX_MAGNITUDE, MAX_URDF_BYTES
from ..units import MM_PER_M
from .files import read_bounded
from .inertial import TRIANGLE_TOLERANCE, check_inertia

_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
_NAMED_AXES = {(1, 0, 0): "x", (0, 1, 0): "y", (0, 0, 1): "z", (-1, 0, 0): "-x", (0, -1, 0): "-y", (0, 0, -1): "-z"}
#: The body of a link whose mass properties are unknown (written ``missing = true``).
_MISSING = "missing"
#: Rounding of imported numbers (mm, deg): far below any tolerance of interest,
#: it turns 89.99999999999999 into 90.
_DIGITS = 10


def yourdfpy_module():
    """yourdfpy, imported on first use, with its logging quietened."""
    import yourdfpy

    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    return yourdfpy


def _load(path: str | Path):
    """Parse strictly (lxml), then read with yourdfpy, without meshes: ``(urdf, root element)``."""
    from lxml import etree

    path = Path(path)
    data = read_bounded(path, "URDF file", MAX_URDF_BYTES)
    try:
        root = etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise KinerrError(f"{path}: malformed URDF (not well-formed XML): {exc}") from None
    if root.tag != "robot":
        raise KinerrError(f"{path}: malformed URDF: the root element is <{root.tag}>, not <robot>")
    if not root.get("name"):
        raise KinerrError(f"{path}: malformed URDF: the <robot> element has no name attribute")
    for tag in ("link", "joint"):  # yourdfpy would keep one of two same-named elements silently
        seen: set = set()
        for element in root.findall(tag):
            name = element.get("name")
            if name in seen:
                raise KinerrError(f"{path}: malformed URDF: two <{tag}> elements are named {name!r}")
            seen.add(name)
    yourdfpy = yourdfpy_module()
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises KeyError, AttributeError, ... on bad elements
        raise KinerrError(f"{path}: malformed URDF: {type(exc).__name__}: {exc}") from None
    return urdf, root


def _extension_number(element, attribute: str, where: str, low: float) -> float:
    value = element.get(attribute)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise KinerrError(f"{where}: {attribute}={str(value)[:60]!r} is not a number") from None
    if not math.isfinite(number) or not low <= number <= MAX_MAGNITUDE:
        raise KinerrError(f"{where}: {attribute}={number:g} is out of range ({low:g} .. {MAX_MAGNITUDE:g})")
    return number + 0.0


def _extension(root, moving: list, path) -> tuple[dict, dict, list[str]]:
    """What kinerr's ``<kinerr>`` element holds (kinerr.output.urdf: what URDF cannot):
    ``({joint index: Ia}, {joint index: {"c": .., "s": ..}}, notes)``, joints counted 1.. along the
    chain; an entry for a joint outside the chain is left out, with a note. A malformed element
    (an unknown child or attribute, a number out of range, a joint named twice) is refused."""
    elements = root.findall("kinerr")
    if not elements:
        return {}, {}, []
    if len(elements) > 1:
        raise KinerrError(f"{path}: malformed URDF: two <kinerr> elements")
    extension = elements[0]
    if extension.get("version") != "1":
        raise KinerrError(f"{path}: <kinerr version={extension.get('version')!r}>: this kinerr reads version '1'")
    index = {j.name: i for i, j in enumerate(moving, start=1)}
    known = {"drive": ("joint", "rotor_inertia"), "compliance": ("joint", "c", "s")}
    rotors, compliance, outside, seen = {}, {}, [], set()
    for child in extension:
        if not isinstance(child.tag, str):  # a comment
            continue
        where = f"{path}: <kinerr><{child.tag} joint={child.get('joint')!r}>"
        if child.tag not in known:
            raise KinerrError(f"{path}: <kinerr>: unknown element <{child.tag}> (expected drive or compliance)")
        unknown = sorted(set(child.attrib) - set(known[child.tag]))
        if unknown or child.get("joint") is None:
            raise KinerrError(f"{where}: unknown attribute {unknown[0]!r}" if unknown else f"{where}: no joint")
        name = child.get("joint")
        if (child.tag, name) in seen:
            raise KinerrError(f"{where}: given twice")
        seen.add((child.tag, name))
        if name not in index:
            outside.append(name)
            continue
        i = index[name]
        if child.tag == "drive":
            rotors[i] = _extension_number(child, "rotor_inertia", where, 0.0)
            continue
        entry = {}
        for key, low in (("c", 0.0), ("s", -MAX_MAGNITUDE)):
            if child.get(key) is not None:
                entry[key] = _extension_number(child, key, where, low)
        if "c" in entry and moving[i - 1].type == "prismatic":
            raise KinerrError(f"{where}: a compliance c is for revolute joints only")
        compliance[i] = entry
    notes = [f"<kinerr> entries for joints outside the chain left out: {', '.join(map(repr, outside))}"] * bool(outside)
    return rotors, compliance, notes


def _chain(urdf, base: str | None, tip: str | None, path) -> tuple[list, str]:
    """The joints from ``base`` to ``tip``, in order from the base, and the base link
    (the root link if ``base`` is None)."""
    joints = urdf.robot.joints
    links = [link.name for link in urdf.robot.links]
    for j in joints:
        if j.parent is None or j.child is None:
            raise KinerrError(f"{path}: malformed URDF: joint {j.name!r} lacks a parent or a child link")
    parent_joint, children = {}, {}
    for j in joints:
        if j.child in parent_joint:
            raise KinerrError(
                f"{path}: link {j.child!r} is the child of two joints "
                f"({parent_joint[j.child].name!r}, {j.name!r}): not a tree"
            )
        parent_joint[j.child] = j
        children.setdefault(j.parent, []).append(j)
    for start in parent_joint:  # a tree: following the parents from any link ends at a root
        seen, link = [start], start
        while link in parent_joint:
            link = parent_joint[link].parent
            if link in seen:
                loop = [*seen[seen.index(link) :], link][::-1]  # parent -> child
                cycle = " -> ".join(repr(name) for name in loop)
                raise KinerrError(f"{path}: the joints form a cycle ({cycle}): not a tree")
            seen.append(link)
    known = set(links) | set(parent_joint) | set(children)
    for label, name in (("--base", base), ("--tip", tip)):
        if name is not None and name not in known:
            raise KinerrError(f"{path}: {label}: no link {name!r} (links: {', '.join(links)})")
    if base is None:
        roots = [name for name in links if name not in parent_joint]
        if len(roots) != 1:
            raise KinerrError(f"{path}: the URDF has {len(roots)} root links ({', '.join(roots)}); give --base")
        base = roots[0]
    if tip is None:
        tip, seen = base, []
        while children.get(tip):
            below = children[tip]
            if len(below) > 1:
                raise KinerrError(
                    f"{path}: link {tip!r} branches into "
                    f"{', '.join(repr(j.child) for j in below)}; a serial chain is required "
                    "(give --tip to choose one branch)"
                )
            seen.append(below[0])
            tip = below[0].child
        return seen, base
    chain, link = [], tip
    while link != base:
        if link not in parent_joint:
            raise KinerrError(f"{path}: no path from link {base!r} to link {tip!r} ({tip!r} is not below {base!r})")
        chain.append(parent_joint[link])
        link = parent_joint[link].parent
    return chain[::-1], base


def _check_joint_numbers(joint, path) -> None:
    """A joint's origin and axis: finite, and the origin within
    :data:`kinerr.limits.MAX_MAGNITUDE` mm."""
    if joint.axis is not None:
        axis = np.asarray(joint.axis, dtype=float)
        if axis.shape != (3,) or not np.isfinite(axis).all():
            raise KinerrError(f"{path}: joint {joint.name!r}: the axis must be three finite numbers")
    if joint.origin is not None:
        origin = np.asarray(joint.origin, dtype=float)
        if not np.isfinite(origin).all():
            raise KinerrError(f"{path}: joint {joint.name!r}: the origin holds a number that is not finite")
        if np.abs(origin[:3, 3]).max() * MM_PER_M > MAX_MAGNITUDE:
            raise KinerrError(
                f"{path}: joint {joint.name!r}: the origin is out of range (|xyz| <= {MAX_MAGNITUDE / MM_PER_M:g} m)"
            )


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) with ``R = Rz(yaw) Ry(pitch) Rx(roll)``;
    at ``pitch = ±pi/2`` the roll is taken as 0.

    >>> [round(a, 12) for a in rpy_from_matrix(np.array([[0., -1, 0], [1, 0, 0], [0, 0, 1]]))]
    [0.0, -0.0, 1.570796326795]
    """
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:
        return 0.0, pitch, math.atan2(-R[0, 1], R[1, 1])
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _clean(value: float) -> float:
    return round(float(value), _DIGITS) + 0.0


def _number(value: float) -> str:
    return repr(_clean(value))


def _identifier(text: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-")
    return name or "robot"


def _quote(text: str) -> str:
    """``text`` as a TOML basic string: backslash, quote and every control character escaped,
    so that any URDF name reads back as it was.

    >>> print(_quote('a"b\\nc'))
    "a\\"b\\u000ac"
    """
    out = []
    for c in text:
        if c in '"\\':
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _limits(joint, path) -> tuple[float, float] | None:
    """The joint's ``<limit lower upper>`` in deg or mm, or None (continuous
    joints, no ``<limit>``, or ``lower == upper``); ``lower > upper`` is refused."""
    if joint.type not in ("revolute", "prismatic") or joint.limit is None:
        return None
    lower, upper = (0.0 if v is None else float(v) for v in (joint.limit.lower, joint.limit.upper))
    if math.isfinite(lower) and math.isfinite(upper) and lower > upper:
        raise KinerrError(
            f"{path}: joint {joint.name!r}: its <limit> has lower {lower:g} above upper {upper:g} (reversed limits)"
        )
    if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
        return None
    if joint.type == "revolute":
        return _clean(math.degrees(lower)), _clean(math.degrees(upper))
    return _clean(lower * MM_PER_M), _clean(upper * MM_PER_M)


def robot_text_from_urdf(path: str | Path, base: str | None = None, tip: str | None = None) -> str:
    """The robot-file (TOML) text of the chain from link ``base`` to ``tip``.

    Without ``base``, the URDF's root link; without ``tip``, follow the
    chain from ``base`` while it does not branch. The notes of
    :func:`import_urdf` are comments in the text.

    Parameters
    ----------
    path : str or Path
        The URDF file (lengths in m, angles in rad, masses in kg).
    base, tip : str, optional
        The names of the first and the last link of the chain.

    Returns
    -------
    str
        A robot file with ``[[joints]]`` tables (mm and deg, the file's units),
        the links' inertial data where the URDF has them, and joint limits.

    Raises
    ------
    kinerr.errors.KinerrError
        A file that cannot be read, is too large or is not URDF; an unknown
        ``base`` or ``tip``; a chain that branches, has no moving joint, or
        holds a joint other than revolute, continuous, prismatic or fixed; a
        number that is not finite or out of range.
    """
    return import_urdf(path, base, tip)[0]


def import_urdf(path: str | Path, base: str | None = None, tip: str | None = None) -> tuple[str, tuple[str, ...]]:
    """The robot-file text of :func:`robot_text_from_urdf` and its notes
    (joints held at 0 to fold the bodies behind them into a link; inertias
    kept though they break the triangle inequality), for the caller to show."""
    urdf, root = _load(path)
    chain, base = _chain(urdf, base, tip, path)
    for j in chain:
        _check_joint_numbers(j, path)
    for j in chain:
        if getattr(j, "mimic", None) is not None:  # q_j = m q_i + o: not an independent coordinate
            raise KinerrError(
                f"{path}: joint {j.name!r} mimics joint {j.mimic.joint!r}; kinerr does not model mimic joints "
                "(choose a chain without it with --base/--tip, or make it fixed)"
            )
        if j.type not in _MOVING and j.type != "fixed":
            raise KinerrError(
                f"{path}: joint {j.name!r} is {j.type!r}; the chain may hold only revolute, "
                "continuous, prismatic and fixed joints"
            )
    moving = [j for j in chain if j.type in _MOVING]
    if not moving:
        end = chain[-1].child if chain else base
        raise KinerrError(f"{path}: the chain from link {base!r} to link {end!r} has no moving joint")
    first = chain[0].parent if chain else base
    last = chain[-1].child
    bodies, notes = _chain_bodies(urdf, moving, {j.child for j in chain}, path)
    rotors, compliance, extension_notes = _extension(root, moving, path)
    notes = [*notes, *extension_notes]
    lines = [
        f"# Imported from {Path(path).name} by kinerr import-urdf: the chain from link",
        f"# {first!r} to link {last!r}. URDF metres are converted to mm, radians to degrees.",
        "# Every origin coordinate is a parameter x<i>, y<i>, z<i> of frame {i} (mm; the tool is",
        "# {n+1}); fixed joints are folded into the next origin. The limits of revolute and",
        "# prismatic joints are kept (deg, mm); continuous joints have none.",
        "# Each link's <inertial> (and those of the links fixed to it) is link i's",
        "# [joints.inertial] in frame {i}: mass kg, com mm, inertia kg m^2 about the com.",
        *(["# A link marked missing = true has no usable <inertial> (see the notes)."] if _MISSING in bodies else []),
        *(f"# Note: {note}." for note in notes),
        "",
        f"name = {_quote(_identifier(urdf.robot.name))}",
        f"title = {_quote(urdf.robot.name + ' (from URDF)')}",
        "",
        "[parameters]",
    ]
    frames, pending, tables = [], np.eye(4), []
    for j in chain:
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
        pending = pending @ origin
        if j.type in _MOVING:
            frames.append((j, pending))
            pending = np.eye(4)
    frames.append((None, pending))
    examples = {"q": [], "qd": [], "qdd": []}
    for i, (joint, T) in enumerate(frames, start=1):
        xyz = [_clean(c * MM_PER_M) for c in T[:3, 3]]
        for axis_name, value in zip("xyz", xyz):
            lines.append(f"{axis_name}{i} = {value!r}")
        rpy = [_number(math.degrees(a)) for a in rpy_from_matrix(T[:3, :3])]
        table = ["", "[tool]" if joint is None else "[[joints]]"]
        if joint is not None:
            axis = np.array([0.0, 0.0, 1.0] if joint.axis is None else joint.axis, dtype=float)
            largest = np.max(np.abs(axis))
            if largest == 0.0:
                raise KinerrError(f"{path}: joint {joint.name!r} has a zero axis")
            axis = axis / largest  # scaled first, so that a tiny or huge axis neither under- nor overflows
            axis = axis / np.linalg.norm(axis)
            key = tuple(round(c) for c in axis)
            axis_text = (
                _quote(_NAMED_AXES[key])
                if key in _NAMED_AXES and np.allclose(axis, key, atol=1e-15)
                else "[" + ", ".join(repr(float(c)) for c in axis) + "]"
            )
            jtype = _MOVING[joint.type]
            table += [f"name = {_quote(joint.name)}", f"type = {_quote(jtype)}", f"axis = {axis_text}"]
            limits = _limits(joint, path)
            if limits is not None:
                table.append(f"limits = [{limits[0]!r}, {limits[1]!r}]")
            inside = limits is None or limits[0] <= 0.0 <= limits[1]
            examples["q"].append(0.0 if inside else _clean((limits[0] + limits[1]) / 2))
            examples["qd"].append(30.0 if jtype == "revolute" else 100.0)
            examples["qdd"].append(10.0 if jtype == "revolute" else 50.0)
        table += [f'origin = ["x{i}", "y{i}", "z{i}"]', f"rpy = [{', '.join(rpy)}]"]
        drive = (*_drive(joint, path), rotors.get(i, 0.0)) if joint is not None else (0.0, 0.0, 0.0)
        if joint is not None and bodies[i - 1] is _MISSING:
            table += ["[joints.inertial]          # unknown: the URDF's <inertial> is unusable", "missing = true"]
            table += _drive_lines(drive)
        elif joint is not None and bodies[i - 1] is not None:
            table += _inertial_table(bodies[i - 1]) + _drive_lines(drive)
        elif any(drive):
            table += ["[joints.inertial]          # a massless link: its drive only", *_drive_lines(drive)]
        tables += table
    lines += tables
    if compliance:
        lines += ["", "[compliance]              # from the URDF's <kinerr> element: c deg/(N m), s 1"]
        lines += [f"{key}{i} = {value!r}" for i in sorted(compliance) for key, value in compliance[i].items()]
    lines += [
        "",
        "[example]                 # q in deg (mm for prismatic joints); errors are 0",
        *(f"{k} = [{', '.join(repr(v) for v in vals)}]" for k, vals in examples.items()),
    ]
    return "\n".join(lines) + "\n", tuple(notes)


def _drive(joint, path) -> tuple[float, float]:
    """``(fv, fc)`` of a joint's ``<dynamics damping friction>`` (0 when absent):
    viscous friction N m s/rad (N s/m for a prismatic joint) and Coulomb friction
    N m (N), the units of URDF and of kinerr's drives alike; each a finite number,
    not negative, within :data:`kinerr.limits.MAX_MAGNITUDE`."""
    dynamics = joint.dynamics
    if dynamics is None:
        return 0.0, 0.0
    out = []
    for attribute, value in (("damping", dynamics.damping), ("friction", dynamics.friction)):
        where = f"{path}: joint {joint.name!r}: <dynamics {attribute}>"
        if value is None:
            out.append(0.0)
            continue
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise KinerrError(f"{where}: {str(value)[:60]!r} is not a number") from None
        if not math.isfinite(number):
            raise KinerrError(f"{where}: {str(value)[:60]!r} is not a finite number")
        if number < 0:
            raise KinerrError(f"{where}: {number:g} is negative")
        if number > MAX_MAGNITUDE:
            raise KinerrError(f"{where}: {number:g} is out of range (<= {MAX_MAGNITUDE:g})")
        out.append(number + 0.0)
    return out[0], out[1]


def _drive_lines(drive: tuple[float, float, float]) -> list[str]:
    """The ``fv``, ``fc``, ``Ia`` lines of an ``inertial`` table (none for zero)."""
    fv, fc, ia = drive
    lines = [f"Ia = {ia!r}                 # <kinerr><drive rotor_inertia>: kg m^2 (kg)"] if ia else []
    if fv:
        lines.append(f"fv = {fv!r}                 # <dynamics damping>: N m s/rad (N s/m)")
    if fc:
        lines.append(f"fc = {fc!r}                 # <dynamics friction>: N m (N)")
    return lines


def _link_body(link, path):
    """``(mass kg, com m, inertia 3x3 kg m^2 about the com)`` of a link's
    ``<inertial>``, in the link's frame (the inertial origin's rotation applied),
    or None for a link without one or with zero mass (and zero inertia): checked
    finite, the mass not negative, the inertia positive definite."""
    inertial = link.inertial
    where = f"{path}: link {link.name!r}: <inertial>"
    if inertial is None:
        return None
    if inertial.mass is None:
        raise KinerrError(f"{where}: the <mass> is missing")
    mass = float(inertial.mass)
    origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, dtype=float)
    inertia = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, dtype=float)
    for field, values in (("mass", np.array([mass])), ("origin", origin), ("inertia", inertia)):
        if not np.isfinite(values).all():
            raise KinerrError(f"{where}: the {field} holds a number that is not finite")
    if (
        np.abs(origin[:3, 3]).max() * MM_PER_M > MAX_MAGNITUDE
        or mass > MAX_MAGNITUDE
        or np.abs(inertia).max() > MAX_MAGNITUDE
    ):
        raise KinerrError(f"{where}: a number is out of range (|value| <= {MAX_MAGNITUDE:g})")
    if mass < 0:
        raise KinerrError(f"{where}: the mass {mass:g} kg is negative")
    if mass == 0:
        if np.any(inertia != 0):
            raise KinerrError(f"{where}: the mass is 0 kg but the inertia is not zero")
        return None
    ixx, iyy, izz, ixy, ixz, iyz = (
        inertia[0, 0],
        inertia[1, 1],
        inertia[2, 2],
        inertia[0, 1],
        inertia[0, 2],
        inertia[1, 2],
    )
    check_inertia([ixx, iyy, izz, ixy, ixz, iyz], f"{where}: inertia", triangle=False)
    R = origin[:3, :3]
    return mass, origin[:3, 3].copy(), R @ inertia @ R.T


def merge_bodies(bodies) -> tuple[float, np.ndarray, np.ndarray]:
    """One rigid body from several given in the same frame, each ``(mass, com,
    inertia about its com)``: total mass, centre of mass, and the inertia about
    it by the parallel-axis theorem, ``I = sum(I_k + m_k (|d_k|^2 E - d_k d_k^T))``,
    ``d_k = c_k - c`` (any consistent units).

    >>> point = np.zeros((3, 3))
    >>> m, c, inertia = merge_bodies([(1.0, np.array([1.0, 0, 0]), point), (1.0, np.array([-1.0, 0, 0]), point)])
    >>> m, c.tolist(), np.diag(inertia).tolist()
    (2.0, [0.0, 0.0, 0.0], [0.0, 2.0, 2.0])
    """
    mass = sum(m for m, _, _ in bodies)
    com = sum(m * c for m, c, _ in bodies) / mass
    inertia = np.zeros((3, 3))
    for m, c, tensor in bodies:
        d = c - com
        inertia = inertia + tensor + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _lacking(link) -> str | None:
    """Why a link's ``<inertial>`` gives no mass properties though the link has one
    (no ``<mass>``; a positive mass with a zero or missing ``<inertia>``), or None."""
    inertial = link.inertial
    if inertial is None:
        return None
    if inertial.mass is None:
        return "its <inertial> has no <mass>"
    try:
        mass = float(inertial.mass)
    except (TypeError, ValueError):
        return None  # refused by _link_body
    if mass > 0 and inertial.inertia is None:
        return f"its <inertial> has a mass ({mass:g} kg) but no <inertia>"
    if mass > 0 and not np.any(np.asarray(inertial.inertia, dtype=float)):
        return f"its <inertia> is zero (mass {mass:g} kg)"
    return None


def _part(link, T, on_chain: bool, path):
    """``(body in the moving link's frame or None, why it is unknown or None)`` of one URDF link
    at ``T``: a link off the chain whose ``<inertial>`` is refused is unknown, not an error."""
    reason = _lacking(link)
    if reason is not None:
        return None, reason
    try:
        body = _link_body(link, path)
    except KinerrError as exc:
        if on_chain:
            raise
        return None, str(exc).removeprefix(f"{path}: link {link.name!r}: ")
    if body is None:
        return None, None
    m, c, tensor = body
    R = T[:3, :3]
    return (m, R @ c + T[:3, 3], R @ tensor @ R.T), None


def _chain_bodies(urdf, moving: list, on_chain: set, path) -> tuple[list, list[str]]:
    """The body of each moving joint's link, in its frame ``{i}`` (the child link
    of moving joint ``i``), SI, or None (massless), or :data:`_MISSING`: that link and
    every link hanging from it, except through the next moving joint of the chain;
    links joined by fixed joints are merged, links behind other moving joints (beyond
    the tip, or on a side branch) are folded in at joint value 0 (their origin
    only). ``on_chain``: the links from base to tip (their bad data are errors; off
    the chain they make the body unknown). Also the notes: one per joint held at 0,
    one per link whose data are unknown, one per link whose inertia breaks the
    triangle inequality. A massless chain has no body at all."""
    links = {link.name: link for link in urdf.robot.links}
    children = {}
    for j in urdf.robot.joints:
        children.setdefault(j.parent, []).append(j)
    bodies, notes = [], []
    for i, joint in enumerate(moving):
        stop = moving[i + 1].name if i + 1 < len(moving) else None
        parts, stack, missing = [], [(joint.child, np.eye(4))], False
        where = f"link {i + 1} ({joint.child!r})"
        while stack:
            name, T = stack.pop()
            body, reason = _part(links[name], T, name in on_chain, path) if name in links else (None, None)
            if reason is not None:
                notes.append(
                    f"link {name!r}: {reason}: {where} is imported without inertial data (missing = true; "
                    "kinematics, calibration and export work, the dynamic model needs its data)"
                )
                missing = True
            if body is not None:
                parts.append(body)
            for below in children.get(name, []):
                if below.name == stop:
                    continue
                try:
                    _check_joint_numbers(below, path)
                except KinerrError as exc:
                    if below.child in on_chain:
                        raise
                    notes.append(
                        f"joint {below.name!r} is not in the chain and unusable "
                        f"({str(exc).removeprefix(f'{path}: ')}): the links behind it are left out, "
                        f"{where} is imported without inertial data (missing = true)"
                    )
                    missing = True
                    continue
                if below.type != "fixed":
                    notes.append(
                        f"joint {below.name!r} ({below.type}) is not in the chain: held at 0, the links behind it "
                        f"are folded into link {i + 1} ({joint.child!r})"
                    )
                origin = np.eye(4) if below.origin is None else np.asarray(below.origin, dtype=float)
                stack.append((below.child, T @ origin))
        body = _MISSING if missing else merge_bodies(parts) if parts else None
        if body is not None and body is not _MISSING and _breaks_triangle(body[2]):
            notes.append(
                f"the inertia of link {i + 1} breaks the triangle inequality: kept, with check_triangle = false"
            )
        bodies.append(body)
    return bodies, notes


def _breaks_triangle(inertia: np.ndarray) -> bool:
    moments = np.linalg.eigvalsh(inertia)
    return bool(moments[2] > moments[0] + moments[1] + TRIANGLE_TOLERANCE * moments[2])


def _inertial_table(body) -> list[str]:
    """The ``[joints.inertial]`` lines of a body ``(kg, m, kg m^2)``: com in mm."""
    mass, com, tensor = body
    scale = np.abs(tensor).max()
    cells = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]
    cells = [0.0 if abs(v) <= 1e-15 * scale else float(v) + 0.0 for v in cells]
    lines = [
        "[joints.inertial]          # kg; mm in {i}; kg m^2 about the com, axes of {i}",
        f"mass = {float(mass)!r}",
        f"com = [{', '.join(_number(c * MM_PER_M) for c in com)}]",
        f"inertia = [{', '.join(repr(v) for v in cells)}]   # ixx, iyy, izz, ixy, ixz, iyz",
    ]
    if _breaks_triangle(tensor):
        lines.append("check_triangle = false     # the URDF's data break the triangle inequality")
    return lines
