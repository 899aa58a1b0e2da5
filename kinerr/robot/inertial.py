"""Mass properties in a robot file: the ``inertial`` tables and the ``[payload]``.

Each chain row (a ``[[joints]]`` table, a ``[[dh]]`` or ``[[modified_dh]]``
row) may carry a sub-table ``inertial`` for link ``i``, the body that joint
``i`` moves, and the file may have one ``[payload]``, a body fixed to the tool
frame ``{n+1}``::

    [[joints]]
    type = "revolute"
    axis = "z"
    [joints.inertial]                 # ([dh.inertial] after a [[dh]] row, ...)
    mass = 17.4                       # kg, > 0
    com = [-363.8, 6, 227.5]          # mm, in the link's frame
    inertia = [0.13, 0.524, 0.539, 0, 0, 0]   # ixx, iyy, izz, ixy, ixz, iyz:
                                      # kg m^2, about the centre of mass,
                                      # axes of the link's frame
    Ia = 2.32                         # optional: reflected rotor inertia,
                                      # kg m^2 (kg for a prismatic joint)
    fv = 1.25                         # optional: viscous friction, N m s/rad (N s/m)
    fc = 0.5                          # optional: Coulomb friction, N m (N)
    check_triangle = false            # optional, links only: accept published data
                                      # that break the triangle inequality (say so)
    [payload]                         # optional, in {n+1}: mass, com, inertia as above
    mass = 2.0
    com = [0, 0, 50]
    inertia = [0.01, 0.01, 0.01, 0, 0, 0]

Every cell is a number or an expression in the parameters (as for lengths);
expressions are taken at the nominal parameters: the geometric errors move the
link's frame, and its mass moves with it, rigidly. A link without ``inertial``
is massless (a table of ``Ia``, ``fv``, ``fc`` only gives a massless link
its drive); a robot whose links have no mass has no dynamic model. A table
``missing = true`` (with drive keys or none, as ``kinerr import-urdf`` writes
for a URDF link with zero or missing inertia) says that the link's mass
properties are unknown: the kinematics work, the dynamic model is refused,
naming the link (:attr:`kinerr.robot.Robot.links_without_inertial_data`).

Checks: ``mass`` finite and positive; ``com`` three cells; ``inertia`` six
cells making a positive definite tensor whose principal moments obey the
triangle inequality (each at most the sum of the other two, within
:data:`TRIANGLE_TOLERANCE` of the largest; a link's ``check_triangle = false``
turns that one off, for published data that break it, as the PUMA 560's link 3
of Armstrong, Khatib and Burdick does); ``Ia``, ``fv``, ``fc`` finite and not
negative.

The link's frame is kinerr's ``{i}`` for ``[[joints]]`` and modified DH rows
(Craig's frame ``i`` is ``{i}``), and the standard DH link frame ``i`` for
``[[dh]]`` rows, as the published data are; the reader converts the latter to
``{i}`` exactly (:func:`kinerr.robot.dh.link_frame`, :func:`in_parent_frame`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import symengine as se

from kinerr.errors import KinerrError

from .description import Drive, Inertial
from .expr import cell_value, exact_number, is_finite_number, parse_expression

#: The keys of a link's ``inertial`` table, and of the ``[payload]``.
LINK_KEYS = frozenset({"mass", "com", "inertia", "Ia", "fv", "fc", "check_triangle", "missing"})
PAYLOAD_KEYS = frozenset({"mass", "com", "inertia"})
#: Relative tolerance of the triangle inequality (of the largest principal moment).
TRIANGLE_TOLERANCE = 1e-9
_BODY_KEYS = ("mass", "com", "inertia")


def _cell(value, names: Mapping, values: Mapping, where: str) -> tuple[se.Basic, float]:
    """An exact cell and its value at the nominal parameters."""
    if isinstance(value, str):
        try:
            expr = parse_expression(value, names)
            return expr, cell_value(expr, values, value)
        except KinerrError as exc:
            raise KinerrError(f"{where}: {exc}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KinerrError(f"{where}: {value!r} is not a number or an expression")
    if not is_finite_number(value):
        raise KinerrError(f"{where}: {value!r} is not a finite number")
    number = exact_number(value)
    try:
        return number, cell_value(number, {}, repr(value))
    except KinerrError as exc:
        raise KinerrError(f"{where}: {exc}") from None


def _cells(value, length: int, names, values, where: str) -> tuple[tuple, list[float]]:
    if not isinstance(value, list) or len(value) != length:
        got = f"{len(value)} values" if isinstance(value, list) else repr(value)
        raise KinerrError(f"{where}: expected a list of {length} numbers or expressions, got {got}")
    pairs = [_cell(v, names, values, f"{where}[{k}]") for k, v in enumerate(value)]
    return tuple(p[0] for p in pairs), [p[1] for p in pairs]


def check_inertia(numbers, where: str, triangle: bool = True) -> None:
    """Raise unless ``ixx, iyy, izz, ixy, ixz, iyz`` (kg m^2) make a positive
    definite tensor whose principal moments obey the triangle inequality
    (that one not checked when ``triangle`` is false).

    >>> check_inertia([1, 1, 1, 0, 0, 0], "inertia")
    >>> check_inertia([1, 1, 3, 0, 0, 0], "inertia")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    kinerr.errors.KinerrError: inertia: breaks the triangle inequality: principal moments 1, 1, 3 kg m^2 ...
    """
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in numbers)
    moments = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    shown = ", ".join(f"{m:.6g}" for m in moments)
    if not moments[0] > 0:
        raise KinerrError(f"{where}: not positive definite: principal moments {shown} kg m^2")
    if triangle and moments[2] > moments[0] + moments[1] + TRIANGLE_TOLERANCE * moments[2]:
        raise KinerrError(
            f"{where}: breaks the triangle inequality: principal moments {shown} kg m^2 "
            "(the largest may not exceed the sum of the other two)"
        )


def read_body(table: Mapping, names: Mapping, values: Mapping, where: str, allowed=PAYLOAD_KEYS) -> Inertial:
    """The :class:`Inertial` of an ``inertial`` table or the ``[payload]``.

    ``names`` maps parameter names to symbols, ``values`` to their nominal
    values (file units); ``where`` starts every message (file and link).
    """
    if not isinstance(table, Mapping):
        raise KinerrError(f"{where}: expected a table (mass, com, inertia)")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise KinerrError(f"{where}.{unknown[0]}: unknown field (allowed: {', '.join(sorted(allowed))})")
    for key in _BODY_KEYS:
        if key not in table:
            raise KinerrError(f"{where}.{key} is missing (a body needs mass, com and inertia)")
    triangle = table.get("check_triangle", True)
    if not isinstance(triangle, bool):
        raise KinerrError(f"{where}.check_triangle: expected true or false")
    mass, mass_value = _cell(table["mass"], names, values, f"{where}.mass")
    if not mass_value > 0:
        raise KinerrError(f"{where}.mass: {mass_value:g} kg is not positive")
    com, _ = _cells(table["com"], 3, names, values, f"{where}.com")
    inertia, numbers = _cells(table["inertia"], 6, names, values, f"{where}.inertia")
    check_inertia(numbers, f"{where}.inertia", triangle)
    return Inertial(mass=mass, com=com, inertia=inertia)


def read_drive(table: Mapping, names: Mapping, values: Mapping, where: str) -> Drive:
    """The :class:`Drive` (``Ia``, ``fv``, ``fc``, each 0 when absent) of an ``inertial`` table."""
    cells = {}
    for key in ("Ia", "fv", "fc"):
        if key in table:
            expr, value = _cell(table[key], names, values, f"{where}.{key}")
            if value < 0:
                raise KinerrError(f"{where}.{key}: {value:g} is negative")
            cells[key] = expr
    return Drive(**cells)


def read_link(table: Mapping, names: Mapping, values: Mapping, where: str) -> tuple[Inertial | None, Drive]:
    """The body and the drive of a chain row's ``inertial`` table; the body is
    None (a massless link) when the table has only drive keys (``Ia``, ``fv``, ``fc``)."""
    if isinstance(table, Mapping) and "missing" in table:
        if table["missing"] is not True or set(table) & {*_BODY_KEYS, "check_triangle"}:
            raise KinerrError(f"{where}.missing: only `missing = true`, without mass, com and inertia")
    if isinstance(table, Mapping) and not set(table) & {*_BODY_KEYS, "check_triangle"}:
        unknown = sorted(set(table) - LINK_KEYS)
        if unknown:
            raise KinerrError(f"{where}.{unknown[0]}: unknown field (allowed: {', '.join(sorted(LINK_KEYS))})")
        return None, read_drive(table, names, values, where)
    return read_body(table, names, values, where, LINK_KEYS), read_drive(table, names, values, where)


def missing_data_message(robot, name: str) -> str | None:
    """One line naming the first link of ``robot`` (given as ``name``) whose mass properties
    the file marks unknown, or None when there is none."""
    links = robot.links_without_inertial_data
    if not links:
        return None
    others = f" (and {len(links) - 1} more links)" if len(links) > 1 else ""
    return (
        f"{name}: link {links[0]} (moved by {robot.joint_label(links[0])}) has no inertial data{others}: its inertial "
        "table says missing = true; give its mass, com and inertia for the dynamic model"
    )


def data_missing(row: Mapping) -> bool:
    """Whether a chain row's ``inertial`` table says ``missing = true`` (checked by :func:`read_link`)."""
    table = row.get("inertial")
    return isinstance(table, Mapping) and table.get("missing") is True


def in_parent_frame(body: Inertial, R: se.Matrix, p: se.Matrix) -> Inertial:
    """``body`` given in a frame ``{b}`` fixed to the link, expressed in ``{a}``
    where ``{b}`` sits at ``p`` (mm) with rotation ``R = R(a,b)``:

    .. math:: c_a = R\\, c_b + p, \\qquad I_a = R\\, I_b\\, R^T

    (the inertia stays about the centre of mass; exact).
    """
    c = R * se.Matrix(3, 1, list(body.com)) + p
    I_a = R * body.matrix() * R.T
    inertia = tuple(se.expand(I_a[a, b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))
    return Inertial(mass=body.mass, com=tuple(se.expand(c[k]) for k in range(3)), inertia=inertia)
