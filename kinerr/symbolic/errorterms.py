"""How the errors of a robot's error model enter its location matrices.

The error model itself (which errors exist, their names and units) is part of
the robot description (:mod:`kinerr.robot.errormodels`); this module turns it
into the substitutions and extra transforms that
:func:`kinerr.symbolic.derive_model` applies. Angles in radians, lengths in mm.
"""

from __future__ import annotations

from kinerr.robot import ErrorModel, frame_error_names

from .geometry import frame_error_location


def model_terms(robot, symbols) -> tuple[dict, dict, list]:
    """What :func:`kinerr.symbolic.derive_model` needs to put the errors in.

    Returns ``real`` (``{p: p + dp}`` for the ``"parameters"`` model, else
    empty), ``cell_errors`` (DH error name -> symbol, ``"dh"`` model) and
    ``frame_errors`` (``E_1 .. E_{n+1}`` of the ``"full"`` model, else Nones).
    A left-out error is zero.
    """
    model = ErrorModel(robot.error_model)
    by_name = {str(s): s for s in symbols.dparams}
    real, cell_errors, frame_errors = {}, {}, [None] * (robot.n + 1)
    if model is ErrorModel.PARAMETERS:
        real = {p: p + by_name["d" + str(p)] for p in symbols.params if "d" + str(p) in by_name}
    elif model is ErrorModel.DH:
        cell_errors = by_name
    else:
        frame_errors = [
            frame_error_location([by_name.get(name, 0) for name in frame_error_names(i)]) for i in range(1, robot.n + 2)
        ]
    return real, cell_errors, frame_errors
