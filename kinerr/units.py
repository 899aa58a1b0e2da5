"""kinerr's units and the factors between them, defined once (layer 0).

At the interface (robot files, options, results) lengths are in mm, revolute
joint values and angular results in degrees, gravity in mm/s^2 for the
kinematics and m/s^2 for the dynamics; inside the expressions angles are in
radians. The conventions: docs/concepts.md#units.

>>> round(180 * DEG, 12) == round(__import__("math").pi, 12)
True
>>> STANDARD_GRAVITY == STANDARD_GRAVITY_SI * MM_PER_M
True
"""

from __future__ import annotations

import math

#: Radians per degree: an interface angle (deg) times this is the internal one (rad).
DEG = math.pi / 180.0
#: Millimetres per metre: URDF's and the dynamics' metres to kinerr's millimetres. An
#: int, so that it is exact in symbolic products (``--g`` of ``kinerr derive``) and
#: the same as ``1000.0`` in floating point.
MM_PER_M = 1000
#: Standard gravity, mm/s^2: ``g`` of the kinematic model (``--gravity``) unless told otherwise.
STANDARD_GRAVITY = 9806.65
#: Standard gravity, m/s^2: ``g`` of the dynamics (``kinerr dynamics --g``, generated torque code).
STANDARD_GRAVITY_SI = 9.80665
