"""The cell of a calibration: where the robot may go and what the instrument must see.

:class:`CellConstraints` holds the limits a real cell puts on the measurement poses that
:func:`~kinerr.analysis.calibration.plan_poses` chooses from, and :func:`cell_filter` applies
them to a candidate pool before the exchange algorithm (``kinerr plan-poses --range --floor
--box --instrument --acceptance --link-radius``). Every coordinate is in the robot's base
frame ``{0}``, mm; angles in deg.

The points of a pose
--------------------
The frames are those of the symbolic model, ``T(0,i) = T(0,1) ... T(i-1,i)``
(:attr:`kinerr.symbolic.KinematicModel.T_base`, docs/concepts.md#the-direct-geometric-model),
compiled once per measurement model, at the errors given to the planning (default 0: the
nominal robot) and the nominal parameters. The **checked points** of a pose are the origins of
the joint frames ``{1}..{n}`` (every joint origin), the origin of the tool frame ``{n+1}`` and
the target point(s) ``p_k = T(0,n+1) t_k`` (the setup's ``target``, mm in ``{n+1}``; one per
marker). The base origin ``{0}`` does not move and is not checked.

The constraints, in the order they are applied
-----------------------------------------------
``range``
    Joint sub-ranges ``q_i in [lo, hi]`` (deg or mm), within the joint limits. A random pool is
    drawn within them (then they remove nothing); a given pool is filtered.
``floor``
    Every checked point at or above the plane ``z = Z`` (``z >= Z``).
``box``
    Every checked point within ``[xmin, xmax] x [ymin, ymax] x [zmin, zmax]`` (bounds included).
``acceptance``
    The line of sight from the instrument position ``I`` to each target: the angle between the
    target's **outward axis** and the direction ``I - p_k`` to the instrument is at most the
    acceptance half-angle (the cone of a tracker's reflector). The outward axis is the z axis of
    the tool frame ``{n+1}``, ``R(0,n+1) e_z``; with pose data and a 4x4 target frame, the z
    axis of that frame, ``R(0,n+1) R_t e_z``.
``sight``
    (with ``link_radius``) No link blocks a line of sight. The links are the line segments
    between consecutive frame origins ``{0} -> {1} -> ... -> {n+1}`` (the stick figure of
    ``kinerr plot``) and the segments ``{n+1} -> p_k`` (the target mounts), each a capsule of
    radius ``link_radius`` (mm) around its segment. The line of sight of target ``k`` is the
    segment from ``p_k`` to ``I``, less its first ``link_radius`` (the ball around the target,
    where the target's own mount is): it is blocked when any link segment comes closer to it
    than ``link_radius`` (the exact distance between two segments). A link that leaves the
    target away from the instrument (at more than 90 deg from the line of sight) therefore never
    blocks it; one that points towards the instrument does.

Counts
------
:class:`CellReport` gives, for each constraint applied, how many candidates it removes
**alone** (of the whole pool, whatever the others) and **in turn** (of those the constraints
before it kept, in the order above; these add up to the candidates removed).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import symengine as se

from kinerr.errors import KinerrError
from kinerr.numeric.lambdify import lambdify

#: The constraints of :class:`CellConstraints`, in the order :func:`cell_filter` applies them.
CELL_CONSTRAINTS = ("range", "floor", "box", "acceptance", "sight")

_AXES = "xyz"


def _finite(value, label: str, unit: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise KinerrError(f"{label}: {value!r} is not a number ({unit})") from None
    if not math.isfinite(number):
        raise KinerrError(f"{label}: expected a finite number ({unit}), got {number:g}")
    return number


def _ranges(value) -> tuple:
    """``{"q2": (-30, 60)}`` or ``[("q2", -30, 60)]`` -> ``(("q2", -30.0, 60.0),)``, checked."""
    if value is None:
        return ()
    items = list(value.items()) if isinstance(value, Mapping) else list(value)
    out, seen = [], set()
    for item in items:
        item = tuple(item)
        if len(item) == 2:
            name, bounds = item
            bounds = tuple(np.asarray(bounds, dtype=float).reshape(-1)) if not isinstance(bounds, str) else ()
        elif len(item) == 3:
            name, bounds = item[0], item[1:]
        else:
            raise KinerrError(f"ranges: expected (joint, lower, upper), got {item!r}")
        name = str(name)
        if len(name) < 2 or name[0] != "q" or not name[1:].isdigit() or int(name[1:]) < 1:
            raise KinerrError(f"ranges: {name!r} is not a joint name (q1, q2, ...)")
        if len(bounds) != 2:
            raise KinerrError(f"ranges: {name}: expected a lower and an upper value")
        lo, hi = (_finite(b, f"range {name}", "deg or mm") for b in bounds)
        if lo > hi:
            raise KinerrError(f"range {name}: the lower value {lo:g} is above the upper value {hi:g}")
        if name in seen:
            raise KinerrError(f"range {name}: given twice")
        seen.add(name)
        out.append((name, lo, hi))
    return tuple(out)


def _box(value):
    if value is None:
        return None
    try:
        box = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise KinerrError("box: expected ((xmin, xmax), (ymin, ymax), (zmin, zmax)) in mm") from None
    if box.shape != (3, 2):
        raise KinerrError(f"box: expected ((xmin, xmax), (ymin, ymax), (zmin, zmax)) in mm, got shape {box.shape}")
    if not np.all(np.isfinite(box)):
        raise KinerrError("box: every bound must be a finite number (mm)")
    for axis, (lo, hi) in zip(_AXES, box):
        if lo >= hi:
            raise KinerrError(f"box: {axis} from {lo:g} to {hi:g} mm: the minimum must be below the maximum")
    return tuple((float(lo), float(hi)) for lo, hi in box)


@dataclass(frozen=True)
class CellConstraints:
    """The constraints of a real cell on the planned poses (see :mod:`.cell`).

    Parameters
    ----------
    ranges : mapping or sequence, optional
        Joint sub-ranges: ``{"q2": (-30, 60)}`` or ``[("q2", -30, 60)]`` (deg, or mm for a
        prismatic joint), within the joint limits of the planning.
    floor : float, optional
        ``Z`` (mm in ``{0}``): every joint origin, the tool origin and the target(s) at ``z >= Z``.
    box : ((xmin, xmax), (ymin, ymax), (zmin, zmax)), optional
        The workspace box (mm in ``{0}``): the same points within it.
    instrument : (x, y, z), optional
        The instrument's position ``I`` (mm in ``{0}``); needs ``acceptance``.
    acceptance : float, optional
        The target's acceptance half-angle (deg, above 0 and at most 180): the angle between the
        outward axis (the tool z axis) and the direction to the instrument at most this.
    link_radius : float, optional
        With ``instrument``: the links, capsules of this radius (mm, above 0) around the segments
        between consecutive frame origins, must not block the line of sight.

    Raises
    ------
    KinerrError
        A bound that is not a finite number, a range or a box side with its minimum above its
        maximum, an instrument without its acceptance (or the reverse), an acceptance outside
        (0, 180] deg, a link radius that is not above 0 or without an instrument.
    """

    ranges: tuple = ()
    floor: float | None = None
    box: tuple | None = None
    instrument: tuple | None = None
    acceptance: float | None = None
    link_radius: float | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "ranges", _ranges(self.ranges))
        if self.floor is not None:
            set_(self, "floor", _finite(self.floor, "floor", "mm"))
        set_(self, "box", _box(self.box))
        if self.instrument is not None:
            point = np.asarray(self.instrument, dtype=float).reshape(-1)
            if point.shape != (3,) or not np.all(np.isfinite(point)):
                raise KinerrError("instrument: expected 3 finite coordinates (mm in {0})")
            set_(self, "instrument", tuple(float(v) for v in point))
            if self.acceptance is None:
                raise KinerrError("instrument: give the target's acceptance half-angle (deg) too")
        if self.acceptance is not None:
            if self.instrument is None:
                raise KinerrError("acceptance: give the instrument's position too")
            angle = _finite(self.acceptance, "acceptance", "deg")
            if not 0.0 < angle <= 180.0:
                raise KinerrError(f"acceptance: expected a half-angle above 0 and at most 180 deg, got {angle:g}")
            set_(self, "acceptance", angle)
        if self.link_radius is not None:
            if self.instrument is None:
                raise KinerrError("link radius: give the instrument's position too (the links block its sight)")
            radius = _finite(self.link_radius, "link radius", "mm")
            if radius <= 0.0:
                raise KinerrError(f"link radius: expected a radius above 0 mm, got {radius:g}")
            set_(self, "link_radius", radius)

    @property
    def applied(self) -> tuple[str, ...]:
        """The constraints given, in the order they are applied (names of :data:`CELL_CONSTRAINTS`)."""
        given = {
            "range": bool(self.ranges),
            "floor": self.floor is not None,
            "box": self.box is not None,
            "acceptance": self.instrument is not None,
            "sight": self.link_radius is not None,
        }
        return tuple(name for name in CELL_CONSTRAINTS if given[name])

    @property
    def needs_frames(self) -> bool:
        return any(name != "range" for name in self.applied)

    def describe(self, name: str) -> str:
        """One line of what constraint ``name`` asks, with its values."""
        if name == "range":
            return "joint ranges " + ", ".join(f"{q} {lo:g}:{hi:g}" for q, lo, hi in self.ranges)
        if name == "floor":
            return f"floor: every joint origin, the tool and the target at z >= {self.floor:g} mm"
        if name == "box":
            sides = ", ".join(f"{a} {lo:g}:{hi:g}" for a, (lo, hi) in zip(_AXES, self.box))
            return f"box: every joint origin, the tool and the target within {sides} mm"
        if name == "acceptance":
            at = ",".join(f"{v:g}" for v in self.instrument)
            return f"acceptance: tool z axis within {self.acceptance:g} deg of the direction to the instrument at {at}"
        if name == "sight":
            return f"line of sight: no link (radius {self.link_radius:g} mm) between the target and the instrument"
        raise KinerrError(f"unknown cell constraint {name!r} (known: {', '.join(CELL_CONSTRAINTS)})")

    def to_dict(self) -> dict:
        return {
            "ranges": {q: [lo, hi] for q, lo, hi in self.ranges},
            "floor_mm": self.floor,
            "box_mm": None if self.box is None else [list(side) for side in self.box],
            "instrument_mm": None if self.instrument is None else list(self.instrument),
            "acceptance_deg": self.acceptance,
            "link_radius_mm": self.link_radius,
            "outward_axis": "z of the tool frame {n+1} (of the target frame with a 4x4 target)",
        }


@dataclass(frozen=True)
class CellReport:
    """What :func:`cell_filter` did to a pool: ``drawn`` candidates, ``kept`` of them, and for
    each constraint applied ``(name, description, removed alone, removed in turn)``."""

    drawn: int
    kept: int
    removed: tuple

    @property
    def worst(self):
        """The entry of the constraint that removes the most candidates alone (None if none applied)."""
        return max(self.removed, key=lambda entry: entry[2]) if self.removed else None

    def to_dict(self) -> dict:
        return {
            "candidates_drawn": self.drawn,
            "candidates_kept": self.kept,
            "applied": [
                {"constraint": name, "what": what, "removed_alone": alone, "removed_in_turn": in_turn}
                for name, what, alone, in_turn in self.removed
            ],
        }

    def lines(self) -> list[str]:
        """The report as lines of text (the table of ``kinerr plan-poses``)."""
        out = [f"cell constraints: {self.kept} of {self.drawn} candidates kept"]
        for _, what, alone, in_turn in self.removed:
            out.append(f"  {what}: removes {alone} alone, {in_turn} in turn")
        return out


def range_limits(constraints: CellConstraints, limits: np.ndarray, joint_units, label: str = "range") -> np.ndarray:
    """``limits`` (n, 2) narrowed to the constraints' ranges, each checked to lie within them
    (``label`` begins the messages).

    Raises
    ------
    KinerrError
        A range of a joint the robot has not, or outside that joint's limits.
    """
    limits = np.array(limits, dtype=float)
    n = limits.shape[0]
    for name, lo, hi in constraints.ranges:
        i = int(name[1:]) - 1
        if i >= n:
            raise KinerrError(f"{label} {name}: the robot has {n} joints (q1..q{n})")
        low, high = limits[i]
        unit = joint_units[i]
        if lo < low or hi > high:
            raise KinerrError(
                f"{label} {name}={lo:g}:{hi:g} {unit}: outside joint {i + 1}'s limits {low:g}:{high:g} {unit}"
            )
        limits[i] = (lo, hi)
    return limits


# ------------------------------------------------------------------ the frames of many poses

_FRAMES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _frame_function(mm):
    """``T(0,1) .. T(0,n+1)`` of ``mm``'s model compiled with the measurement model's arguments
    (``q``, the errors, the parameters; internal units), 12 numbers a frame (origin, then the
    rotation row by row); kept for the model."""
    function = _FRAMES.get(mm)
    if function is None:
        outputs = []
        for T in mm.model.T_base:
            outputs.extend(T[a, 3] for a in range(3))
            outputs.extend(T[a, b] for a in range(3) for b in range(3))
        backend = "llvm" if getattr(se, "have_llvm", False) else "lambda"
        function = lambdify(mm.args, outputs, backend)
        _FRAMES[mm] = function
    return function


@dataclass(frozen=True)
class PoseFrames:
    """The frames of poses in ``{0}`` (mm): ``origins`` (N, n+2, 3) of ``{0}..{n+1}``, the tool
    rotations ``tool_rotations`` (N, 3, 3) ``R(0,n+1)``, the target points ``targets`` (N, K, 3)
    and the targets' outward axes ``outward`` (N, 3) (see :mod:`.cell`)."""

    origins: np.ndarray
    tool_rotations: np.ndarray
    targets: np.ndarray
    outward: np.ndarray


def pose_frames(mm, poses, target=None, errors=None, parameters=None) -> PoseFrames:
    """The frames, target points and outward axes of ``poses`` (N, n), deg or mm.

    Parameters
    ----------
    mm : MeasurementModel
    poses : array (N, n)
    target : array (3,), (K, 3) or (4, 4), optional
        The target(s) in ``{n+1}``, mm (a 4x4 target frame: its origin and its z axis); default 0.
    errors : array (m,) or dict, optional
        Default 0 (the nominal robot).
    parameters : array (p,), optional
        Default the robot's.
    """
    q = np.atleast_2d(np.asarray(poses, dtype=float))
    n = mm.model.robot.n
    if q.shape[1] != n:
        raise KinerrError(f"expected {n} joint values per pose, got {q.shape[1]}")
    e = mm.error_vector(errors)
    params = mm.parameters if parameters is None else np.asarray(parameters, dtype=float).reshape(-1)
    rows = np.hstack(
        [
            q * mm._joint_scale,
            np.broadcast_to(e * mm._error_scale, (q.shape[0], e.size)),
            np.broadcast_to(params * mm._parameter_scale, (q.shape[0], params.size)),
        ]
    )
    raw = np.asarray(_frame_function(mm)(rows), dtype=float).reshape(q.shape[0], -1, 12)
    origins = np.zeros((q.shape[0], raw.shape[1] + 1, 3))
    origins[:, 1:] = raw[:, :, :3]
    R = raw[:, -1, 3:].reshape(-1, 3, 3)
    axis = np.array([0.0, 0.0, 1.0])
    points = np.zeros((1, 3))
    if target is not None:
        T = np.asarray(target, dtype=float)
        if T.shape == (4, 4):
            points, axis = T[:3, 3].reshape(1, 3), T[:3, 2]
        else:
            points = T.reshape(-1, 3)
    targets = origins[:, -1][:, None, :] + np.einsum("nab,kb->nka", R, points)
    return PoseFrames(origins, R, targets, np.einsum("nab,b->na", R, axis))


# ------------------------------------------------------------------ geometry


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """The distance between the segments ``[p1, q1]`` and ``[p2, q2]`` (arrays (..., 3),
    broadcast), exact, for segments of any length (a zero-length one is a point); after
    Ericson, *Real-Time Collision Detection*, 2005, section 5.1.9."""
    p1, q1, p2, q2 = (np.asarray(v, dtype=float) for v in (p1, q1, p2, q2))
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    scale = np.maximum(np.maximum(a, e), 1e-300)
    tiny = 1e-24 * scale
    point1, point2 = a <= tiny, e <= tiny
    safe_a, safe_e = np.where(point1, 1.0, a), np.where(point2, 1.0, e)
    denominator = a * e - b * b
    parallel = denominator <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denominator), 0.0, 1.0))
    t = (b * s + f) / safe_e
    below, above = t < 0.0, t > 1.0
    s = np.where(below, np.clip(-c / safe_a, 0.0, 1.0), np.where(above, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # a segment that is a point
    s = np.where(point2, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(point2, 0.0, t)
    s = np.where(point1, 0.0, s)
    t = np.where(point1, np.clip(f / safe_e, 0.0, 1.0), t)
    t = np.where(point1 & point2, 0.0, t)
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.sqrt(np.einsum("...i,...i", gap, gap))


def _checked_points(frames: PoseFrames) -> np.ndarray:
    """The joint origins ``{1}..{n}``, the tool origin and the targets, (N, n+1+K, 3)."""
    return np.concatenate([frames.origins[:, 1:], frames.targets], axis=1)


def floor_ok(frames: PoseFrames, floor: float) -> np.ndarray:
    return np.all(_checked_points(frames)[..., 2] >= floor, axis=1)


def box_ok(frames: PoseFrames, box) -> np.ndarray:
    points = _checked_points(frames)
    lo, hi = np.array(box, dtype=float).T
    return np.all((points >= lo) & (points <= hi), axis=(1, 2))


def acceptance_ok(frames: PoseFrames, instrument, acceptance: float) -> np.ndarray:
    """Each target's outward axis within ``acceptance`` deg of the direction to the instrument."""
    to_instrument = np.asarray(instrument, dtype=float) - frames.targets  # (N, K, 3)
    length = np.linalg.norm(to_instrument, axis=2)
    cosine = np.einsum("nka,na->nk", to_instrument, frames.outward) / np.where(length > 0, length, 1.0)
    angle = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return np.all((length > 0) & (angle <= acceptance + 1e-9), axis=1)


def link_segments(frames: PoseFrames) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (N, S, 3) of the links: ``{i} -> {i+1}`` for i = 0..n, then ``{n+1} -> p_k``."""
    o = frames.origins
    tool = np.broadcast_to(o[:, -1:], frames.targets.shape)
    return np.concatenate([o[:, :-1], tool], axis=1), np.concatenate([o[:, 1:], frames.targets], axis=1)


def sight_ok(frames: PoseFrames, instrument, radius: float) -> np.ndarray:
    """No link segment closer than ``radius`` to any line of sight (less its first ``radius``)."""
    instrument = np.asarray(instrument, dtype=float)
    starts, ends = link_segments(frames)  # (N, S, 3)
    ok = np.ones(frames.origins.shape[0], dtype=bool)
    for k in range(frames.targets.shape[1]):
        p = frames.targets[:, k]  # (N, 3)
        to_instrument = instrument - p
        length = np.linalg.norm(to_instrument, axis=1, keepdims=True)
        skip = np.minimum(radius, length)
        begin = p + to_instrument * (skip / np.where(length > 0, length, 1.0))
        distance = segment_distance(begin[:, None], instrument[None, None], starts, ends)  # (N, S)
        ok &= np.all(distance >= radius, axis=1)
    return ok


def cell_filter(mm, pool, constraints: CellConstraints, limits=None, target=None, errors=None, parameters=None):
    """The candidates of ``pool`` (M, n) that meet ``constraints``: ``(mask (M,), CellReport)``.

    ``limits`` (n, 2) are the ranges' limits (the ranges filter the pool: a pool drawn within
    them keeps every pose); ``target``, ``errors`` and ``parameters`` as :func:`pose_frames`.
    """
    pool = np.atleast_2d(np.asarray(pool, dtype=float))
    tests = {}
    for name in constraints.applied:
        if name == "range":
            lo, hi = np.array(limits, dtype=float).T
            tests[name] = np.all((pool >= lo) & (pool <= hi), axis=1)
    if constraints.needs_frames:
        frames = pose_frames(mm, pool, target, errors, parameters)
        if constraints.floor is not None:
            tests["floor"] = floor_ok(frames, constraints.floor)
        if constraints.box is not None:
            tests["box"] = box_ok(frames, constraints.box)
        if constraints.instrument is not None:
            tests["acceptance"] = acceptance_ok(frames, constraints.instrument, constraints.acceptance)
        if constraints.link_radius is not None:
            tests["sight"] = sight_ok(frames, constraints.instrument, constraints.link_radius)
    keep = np.ones(pool.shape[0], dtype=bool)
    removed = []
    for name in constraints.applied:
        passed = tests[name]
        removed.append((name, constraints.describe(name), int((~passed).sum()), int((keep & ~passed).sum())))
        keep &= passed
    return keep, CellReport(int(pool.shape[0]), int(keep.sum()), tuple(removed))


__all__ = [
    "CELL_CONSTRAINTS",
    "CellConstraints",
    "CellReport",
    "PoseFrames",
    "cell_filter",
    "pose_frames",
    "range_limits",
    "segment_distance",
]
