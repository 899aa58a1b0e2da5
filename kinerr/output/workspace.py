"""Saving and loading a kinerr workspace (symbolic results, inputs, numbers).

A workspace is a JSON object::

    {"kinerr_workspace": 1, "robot": NAME, "robot_source": SOURCE, "gravity": bool,
     "frame0": {quantity: nested lists of expression strings},
     "analysis": {...} or null}

The expression strings are in the symbol names of :mod:`kinerr.symbolic.symbols`, read
by ``sympy.sympify`` as they are; :func:`load_workspace` reads them back with
kinerr's own safe parser, never with ``eval``. Files are written atomically
(:func:`kinerr.output.files.write_atomically`), so a failed run leaves no
partial file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy

from kinerr.errors import KinerrError
from kinerr.numeric import Analysis, Inputs
from kinerr.robot import parse_printed_expression, to_sympy
from kinerr.symbolic import QUANTITIES, KinematicModel

from .files import write_atomically
from .matfile import mat_bytes, read_mat

FORMAT_VERSION = 1


def frame0_strings(model: KinematicModel) -> dict:
    """Each base-frame quantity as expression strings: a list of 3, or 3x3 for rotation."""
    out = {}
    for name in QUANTITIES:
        rows = [[str(e) for e in row] for row in model.frame0[name].tolist()]
        out[name] = rows if name == "rotation" else [row[0] for row in rows]
    return out


def workspace_dict(model: KinematicModel, analysis: Analysis | None = None) -> dict:
    return {
        "kinerr_workspace": FORMAT_VERSION,
        "robot": model.robot.name,
        "robot_source": model.robot.source,
        "gravity": model.gravity,
        "frame0": frame0_strings(model),
        "analysis": analysis.to_dict() if analysis is not None else None,
    }


WORKSPACE_SUFFIXES = (".json", ".mat")


def check_workspace_path(path: str | Path) -> None:
    """Refuse, before any work is done, a file name that is not ``.json`` or ``.mat``."""
    if Path(path).suffix.lower() not in WORKSPACE_SUFFIXES:
        raise KinerrError(f"cannot save a workspace as {str(path)!r}: use a .json or .mat file name")


def save_workspace(path: str | Path, model: KinematicModel, analysis: Analysis | None = None) -> None:
    """Save the model's symbolic results (and an analysis, if given): JSON for
    ``.json``, a MATLAB data file for ``.mat`` (:mod:`kinerr.output.matfile`)."""
    check_workspace_path(path)
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        write_atomically(path, json.dumps(workspace_dict(model, analysis), indent=1) + "\n")
    elif suffix == ".mat":
        write_atomically(path, mat_bytes(model, analysis))


@dataclass(frozen=True)
class Workspace:
    """A loaded workspace: ``frame0`` maps each quantity to a SymPy matrix
    (3x1, or 3x3 for rotation); ``analysis`` is the saved numbers or None."""

    robot: str
    robot_source: str
    gravity: bool
    frame0: dict
    analysis: dict | None


def analysis_from_dict(data: dict) -> Analysis:
    """The :class:`~kinerr.numeric.Analysis` of a saved workspace's numbers."""
    inp = data["inputs"]
    inputs = Inputs(
        q=tuple(inp["q"]),
        qd=tuple(inp["qd"]),
        qdd=tuple(inp["qdd"]),
        dq=tuple(inp["dq"]),
        parameters=tuple(inp["parameters"].items()),
        errors=tuple(inp["errors"].items()),
        g=float(inp.get("g", 9806.65)),
    )

    def arrays(d):
        return {k: (float(v) if k == "rotation_angle" else np.asarray(v, dtype=float)) for k, v in d.items()}

    return Analysis(
        robot=str(data.get("robot", "")),
        inputs=inputs,
        gravity=bool(data.get("gravity", False)),
        nominal=arrays(data["nominal"]),
        real=arrays(data["real"]),
        delta=arrays(data["delta"]),
    )


def load_workspace(path: str | Path) -> Workspace:
    """Load a workspace written by :func:`save_workspace` (``.json`` or ``.mat``)."""
    if Path(path).suffix.lower() == ".mat":
        return Workspace(**read_mat(path))
    try:
        data = json.loads(Path(path).read_text("utf-8"))
    except FileNotFoundError:
        raise KinerrError(f"workspace {str(path)!r} not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise KinerrError(f"{str(path)!r} is not a kinerr workspace: {exc}") from None
    if not isinstance(data, dict) or data.get("kinerr_workspace") != FORMAT_VERSION:
        raise KinerrError(f"{str(path)!r} is not a kinerr workspace (no 'kinerr_workspace': {FORMAT_VERSION})")
    try:
        frame0 = {}
        for name in QUANTITIES:
            rows = data["frame0"][name]
            rows = rows if name == "rotation" else [[e] for e in rows]
            frame0[name] = sympy.Matrix([[to_sympy(parse_printed_expression(e)) for e in row] for row in rows])
        return Workspace(
            robot=str(data["robot"]),
            robot_source=str(data.get("robot_source", "")),
            gravity=bool(data.get("gravity", False)),
            frame0=frame0,
            analysis=data.get("analysis"),
        )
    except (KeyError, TypeError, KinerrError) as exc:
        raise KinerrError(f"{str(path)!r} is not a valid kinerr workspace: {exc}") from None
