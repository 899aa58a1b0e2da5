"""Every frame of the chain in ``{0}``, nominal and real, for a picture of the robot.

The numbers come from the symbolic model itself: the location matrices
``T(0,i) = T(0,1) T(1,2) ... T(i-1,i)`` of :attr:`kinerr.symbolic.KinematicModel.T_base`
(docs/concepts.md#the-direct-geometric-model), compiled once with the arguments of
:class:`kinerr.numeric.evaluate.Evaluator` and called with the errors as given
(**real**) and with every error at zero (**nominal**), as :func:`kinerr.numeric.analyze`
does for the end effector; the last frame's origin is the end-effector position.

Frames ``{0}`` (the base, the identity) .. ``{n+1}`` (the tool); lengths in mm,
every vector in ``{0}``. The joint axis of joint ``i`` in ``{0}`` is
``a_i = R(0,i) k_i``, ``k_i`` the axis in ``{i}`` of the robot description.

For a drawing, the deviations of the real chain from the nominal one (fractions
of a millimetre on metre-long links) are scaled by a factor ``K``:

.. math::

    p^{shown}_i = p^{nom}_i + K\\,(p^{real}_i - p^{nom}_i), \\qquad
    a^{shown}_i = \\frac{a^{nom}_i + K\\,(a^{real}_i - a^{nom}_i)}
                       {\\lVert a^{nom}_i + K\\,(a^{real}_i - a^{nom}_i) \\rVert}

(likewise for the x, y, z directions of each frame). ``K = 1`` is the real chain
itself; with every error zero the shown chain is the nominal one exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinerr.errors import KinerrError
from kinerr.symbolic import KinematicModel

from .evaluate import Evaluator, numpy_function
from .inputs import Inputs
from .lambdify import lambdify

#: The largest deviation of the drawn real chain, as a fraction of the chain's
#: size (largest distance of a frame origin from the base, or 1 mm), that
#: :func:`default_exaggeration` aims at.
VISIBLE_FRACTION = 0.05
#: The largest factor ``K`` accepted.
MAX_EXAGGERATION = 1e9


@dataclass(frozen=True)
class ChainFrames:
    """The frames ``{0}..{n+1}`` of one configuration, in ``{0}``, mm.

    Attributes
    ----------
    robot : str
    inputs : Inputs
        The configuration and errors (interface units: deg, mm).
    exaggeration : float
        ``K``, the factor of the deviations in the ``shown_*`` arrays.
    nominal_origins, real_origins, shown_origins : ndarray, shape (n+2, 3)
        Origin of ``{i}`` in ``{0}``, row ``i`` (mm).
    nominal_rotations, real_rotations, shown_rotations : ndarray, shape (n+2, 3, 3)
        ``R(0,i)``: its columns are the x, y, z directions of ``{i}`` in ``{0}``
        (the shown ones each re-normalised, so not exactly orthogonal).
    nominal_axes, real_axes, shown_axes : ndarray, shape (n, 3)
        Joint axis ``a_i = R(0,i) k_i`` of joint ``i`` (row ``i-1``), unit vectors.
    """

    robot: str
    inputs: Inputs
    exaggeration: float
    nominal_origins: np.ndarray
    real_origins: np.ndarray
    shown_origins: np.ndarray
    nominal_rotations: np.ndarray
    real_rotations: np.ndarray
    shown_rotations: np.ndarray
    nominal_axes: np.ndarray
    real_axes: np.ndarray
    shown_axes: np.ndarray

    @property
    def n_frames(self) -> int:
        return self.nominal_origins.shape[0]

    @property
    def largest_deviation(self) -> float:
        """``max_i |p_real_i - p_nom_i|`` (mm)."""
        return float(np.max(np.linalg.norm(self.real_origins - self.nominal_origins, axis=1)))

    @property
    def size(self) -> float:
        """Largest distance of a nominal frame origin from the base's (mm)."""
        return float(np.max(np.linalg.norm(self.nominal_origins, axis=1)))

    def to_dict(self) -> dict:
        """Plain JSON-ready form (lists of float)."""
        return {
            "robot": self.robot,
            "units": {"length": "mm", "frame": "{0}"},
            "inputs": self.inputs.to_dict(),
            "exaggeration": self.exaggeration,
            **{
                f"{which}_{what}": getattr(self, f"{which}_{what}").tolist()
                for which in ("nominal", "real", "shown")
                for what in ("origins", "rotations", "axes")
            },
        }


class FrameEvaluator:
    """``T(0,i)`` for i = 1..n+1 compiled into one function (12 numbers a frame:
    origin, then ``R(0,i)`` row by row), with the arguments of :class:`Evaluator`
    and its backend."""

    def __init__(self, model: KinematicModel, evaluator: Evaluator | None = None):
        self.model = model
        self.evaluator = evaluator or Evaluator(model)
        outputs = []
        for T in model.T_base:
            outputs.extend(T[a, 3] for a in range(3))
            outputs.extend(T[a, b] for a in range(3) for b in range(3))
        args = self.evaluator.args
        if self.evaluator.backend == "numpy":
            self._function = numpy_function(args, outputs)
        else:
            self._function = lambdify(args, outputs, self.evaluator.backend)

    def poses(self, arguments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origins (rows, n+2, 3) and rotations (rows, n+2, 3, 3) of ``{0}..{n+1}``
        at argument rows (rows, len(args)), internal units."""
        rows = np.atleast_2d(np.asarray(arguments, dtype=float))
        raw = np.asarray(self._function(rows)).reshape(rows.shape[0], -1, 12)
        count = raw.shape[1] + 1
        origins = np.zeros((rows.shape[0], count, 3))
        rotations = np.broadcast_to(np.eye(3), (rows.shape[0], count, 3, 3)).copy()
        origins[:, 1:] = raw[:, :, :3]
        rotations[:, 1:] = raw[:, :, 3:].reshape(rows.shape[0], -1, 3, 3)
        return origins, rotations


def _scaled_directions(nominal: np.ndarray, real: np.ndarray, k: float, axis: int) -> np.ndarray:
    """``(d_nom + K (d_real - d_nom)) / |...|`` along ``axis``; the nominal direction where it vanishes."""
    shown = nominal + k * (real - nominal)
    length = np.linalg.norm(shown, axis=axis, keepdims=True)
    return np.where(length > 0, shown / np.where(length > 0, length, 1.0), nominal)


def check_exaggeration(k, label: str = "the exaggeration") -> float:
    """``k`` as a float if it is a finite number, above 0 and at most 1e9."""
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise KinerrError(f"{label}: {k!r} is not a number") from None
    if not math.isfinite(k) or k <= 0 or k > MAX_EXAGGERATION:
        raise KinerrError(f"{label}: {k:g} is not a factor above 0 and at most 1e9")
    return k


def default_exaggeration(largest_deviation: float, size: float) -> float:
    """A round factor ``K`` (1, 2 or 5 times a power of ten) that draws the
    largest deviation at about :data:`VISIBLE_FRACTION` of the chain's size;
    1 when there is no deviation or it is visible already.

    >>> default_exaggeration(0.2, 1000.0)
    200.0
    >>> default_exaggeration(0.0, 1000.0)
    1.0
    """
    if largest_deviation <= 0 or not math.isfinite(largest_deviation):
        return 1.0
    target = VISIBLE_FRACTION * max(size, 1.0) / largest_deviation
    if target <= 1:
        return 1.0
    exponent = math.floor(math.log10(target))
    for mantissa in (5, 2, 1):
        k = mantissa * 10.0**exponent
        if k <= target:
            return float(min(k, MAX_EXAGGERATION))
    return float(10.0**exponent)


def chain_frames(
    model: KinematicModel, inputs: Inputs, exaggeration: float | None = None, evaluator: FrameEvaluator | None = None
) -> ChainFrames:
    """The frames ``{0}..{n+1}`` of ``model`` at ``inputs``, nominal (errors 0) and
    real (the errors of ``inputs``), in ``{0}`` (mm), and the real chain drawn with
    its deviations times ``exaggeration`` (``K``; None: :func:`default_exaggeration`).

    >>> from kinerr.robot import load_robot
    >>> from kinerr.symbolic import derive_model
    >>> from kinerr.numeric import example_inputs
    >>> model = derive_model(load_robot("fanuc-lr-mate-100ib"))
    >>> frames = chain_frames(model, example_inputs(model.robot), exaggeration=1.0)
    >>> frames.nominal_origins.shape, bool((frames.shown_origins == frames.real_origins).all())
    ((7, 3), True)
    """
    evaluator = evaluator or FrameEvaluator(model)
    if evaluator.model is not model:
        raise KinerrError("the frame evaluator was built for another model")
    base = evaluator.evaluator
    arguments = np.stack([base.argument_vector(inputs, with_errors=False), base.argument_vector(inputs, True)])
    origins, rotations = evaluator.poses(arguments)
    axes_in_frames = np.array([joint.axis for joint in model.robot.joints], dtype=float).reshape(-1, 3)
    axes_in_frames /= np.linalg.norm(axes_in_frames, axis=1, keepdims=True)
    n = model.robot.n
    # a_i = R(0,i) k_i, frame {i} being row i of the rotations
    axes = np.einsum("rjab,jb->rja", rotations[:, 1 : n + 1], axes_in_frames)
    nominal_origins, real_origins = origins
    largest = float(np.max(np.linalg.norm(real_origins - nominal_origins, axis=1)))
    size = float(np.max(np.linalg.norm(nominal_origins, axis=1)))
    k = default_exaggeration(largest, size) if exaggeration is None else check_exaggeration(exaggeration)
    return ChainFrames(
        robot=model.robot.name,
        inputs=inputs,
        exaggeration=k,
        nominal_origins=nominal_origins,
        real_origins=real_origins,
        shown_origins=real_origins if k == 1 else nominal_origins + k * (real_origins - nominal_origins),
        nominal_rotations=rotations[0],
        real_rotations=rotations[1],
        shown_rotations=rotations[1] if k == 1 else _scaled_directions(rotations[0], rotations[1], k, axis=1),
        nominal_axes=axes[0],
        real_axes=axes[1],
        shown_axes=axes[1] if k == 1 else _scaled_directions(axes[0], axes[1], k, axis=1),
    )
