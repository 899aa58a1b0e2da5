"""Error models: which geometric errors the symbolic model carries.

A robot file chooses one with ``errors = "parameters" | "dh" | "full"``
(default ``"parameters"``) and may leave single errors out with
``exclude_errors = ["dl0", ...]``. Every model also has the joint errors
``dq1..dqn`` (the joint zero offsets), which cannot be left out; they come
first in ``model.symbols.errors``, the geometric errors after them in the
order given here.

* ``"parameters"`` (the seed study's): every named parameter ``p`` gets an
  error ``dp``, and the model uses ``p + dp`` wherever ``p`` appears (mm; deg
  for a parameter used in DH angle cells).
* ``"dh"`` (robots given by a DH table): each DH cell gets an error added to
  it, see :mod:`kinerr.robot.dh`: ``dd<i>`` or ``dtheta<i>``, ``da<i>``,
  ``dalpha<i>``, and Hayati's ``dbeta<i>`` for modified-DH rows whose axis is
  nearly parallel to the previous one. The ``[tool]`` transform is exact.
* ``"full"``: six small errors for each link frame ``{i}``, i = 1..n+1 (the
  tool is ``{n+1}``), inserted after its fixed transform and before its joint
  motion::

      T(i-1,i) = Fixed_i E_i Motion_i,   T(n,n+1) = Fixed_tool E_{n+1}
      E_i = Trans(dtx_i, dty_i, dtz_i) Rot(x, drx_i) Rot(y, dry_i) Rot(z, drz_i)

  translations in mm and rotations in deg, along and about the axes of the
  frame that ``Fixed_i`` reaches. (With a revolute joint about ``z`` the
  rotation ``drz_i`` acts like ``dq_i``; both are kept, as a full model is.)

Angle errors are degrees at the interface and radians inside the expressions.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence

from kinerr.errors import KinerrError

#: The six errors of a link frame in the ``"full"`` model: (prefix, unit).
FRAME_ERRORS = (("dtx", "mm"), ("dty", "mm"), ("dtz", "mm"), ("drx", "deg"), ("dry", "deg"), ("drz", "deg"))


class ErrorModel(enum.Enum):
    PARAMETERS = "parameters"
    DH = "dh"
    FULL = "full"


def frame_error_names(i: int) -> tuple[str, ...]:
    """The six ``"full"``-model errors of frame ``{i}``.

    >>> frame_error_names(2)
    ('dtx2', 'dty2', 'dtz2', 'drx2', 'dry2', 'drz2')
    """
    return tuple(f"{prefix}{i}" for prefix, _ in FRAME_ERRORS)


def read_error_model(data: Mapping, source: str) -> tuple[ErrorModel, tuple[str, ...]]:
    """The ``errors`` choice and the ``exclude_errors`` list of a robot file."""
    text = data.get("errors", ErrorModel.PARAMETERS.value)
    try:
        model = ErrorModel(text)
    except ValueError:
        raise KinerrError(f"{source}: errors: unknown error model {text!r} (use parameters, dh or full)") from None
    excluded = data.get("exclude_errors", [])
    if not isinstance(excluded, list) or not all(isinstance(e, str) for e in excluded):
        raise KinerrError(f"{source}: exclude_errors: expected a list of error names")
    return model, tuple(excluded)


def chosen_model(file_model: tuple, override: str | None, source: str) -> tuple[ErrorModel, tuple]:
    """The file's (model, excluded), or the ``override`` model: with another
    model than the file's, the file's exclusions are dropped."""
    if override is None:
        return file_model
    model, _ = read_error_model({"errors": override}, source)
    return model, () if model is not file_model[0] else file_model[1]


def model_errors(
    model: ErrorModel,
    excluded: Sequence[str],
    n: int,
    parameter_units: Sequence,
    dh_errors: Sequence | None,
    source: str,
) -> tuple[tuple[str, str], ...]:
    """(name, unit) of every geometric error of ``model``, less ``excluded``.

    ``parameter_units`` is (parameter, unit) in file order; ``dh_errors`` is
    :func:`kinerr.robot.dh.error_units` of the robot's table, or None without one."""
    if model is ErrorModel.PARAMETERS:
        errors = tuple(("d" + name, unit) for name, unit in parameter_units)
    elif model is ErrorModel.DH:
        if dh_errors is None:
            raise KinerrError(
                f"{source}: errors: the 'dh' error model needs a [[dh]] or "
                "[[modified_dh]] table (this chain is given by [[joints]])"
            )
        errors = tuple(dh_errors)
    else:
        errors = tuple((f"{prefix}{i}", unit) for i in range(1, n + 2) for prefix, unit in FRAME_ERRORS)
    names = [name for name, _ in errors]
    for name in excluded:
        if name not in names:
            if name.startswith("dq") and name[2:].isdigit():
                raise KinerrError(
                    f"{source}: exclude_errors: {name!r} is a joint error; joint errors are always in the model"
                )
            raise KinerrError(
                f"{source}: exclude_errors: {name!r} is not an error of the "
                f"{model.value!r} model (its errors: {', '.join(names)})"
            )
    return tuple((name, unit) for name, unit in errors if name not in set(excluded))


def check_names(errors: Sequence, parameter_names: Sequence[str], reserved: set[str], source: str) -> None:
    """Error names must differ from the parameters and the joint symbols."""
    for name, _ in errors:
        if name in parameter_names or name in reserved:
            raise KinerrError(
                f"{source}: the error {name!r} of the error model has the name of a "
                "parameter or a joint symbol; rename the parameter"
            )
