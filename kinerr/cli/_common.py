"""Argument helpers shared by the subcommands (parsing only, no computing)."""

from __future__ import annotations

import json
import sys

from kinerr.errors import KinerrError
from kinerr.limits import check_count, check_seed, require_finite
from kinerr.robot import Robot, load_robot, number_from_text

DEFAULT_ROBOT = "fanuc-lr-mate-100ib"


def add_robot_argument(parser) -> None:
    """The ROBOT argument and ``--errors MODEL``, which replaces the file's error model."""
    parser.add_argument(
        "robot",
        nargs="?",
        default=DEFAULT_ROBOT,
        help=f"built-in robot name or path of a .toml robot file (default: {DEFAULT_ROBOT})",
    )
    parser.add_argument(
        "--errors",
        metavar="MODEL",
        default=None,
        help="error model instead of the robot file's: parameters, dh (DH robots) or full",
    )


def robot_from_args(args) -> Robot:
    if str(args.robot).lower().endswith(".csv"):
        raise KinerrError(
            f"ROBOT: {args.robot!r} is a CSV file, not a robot; give the robot first "
            f"(kinerr {args.command} ROBOT {args.robot} ...)"
        )
    return load_robot(args.robot, error_model=getattr(args, "errors", None))


def number(text: str, label: str, bounded: bool = True) -> float:
    """A finite number, within the documented range (:mod:`kinerr.limits`) unless
    not ``bounded`` (the caller checks a range of its own)."""
    return number_from_text(text, label, bounded)


def whole_number(text: str, label: str, low: int, high: int) -> int:
    """A whole number from ``low`` to ``high`` (``"1e3"`` is accepted)."""
    value = number(text, label)
    if value != int(value):
        raise KinerrError(f"{label}: {text!r} is not a whole number")
    return check_count(value, label, low, high)


def seed(text: str | None, label: str = "--seed") -> int | None:
    """A random seed, 0 to 2**64 - 1, read exactly; None stays None (a random seed)."""
    if text is None:
        return None
    stripped = text.strip()
    if stripped.isascii() and stripped.isdigit():
        if len(stripped) > 20:  # more digits than 2**64 has
            raise KinerrError(f"{label}: a number of {len(stripped)} digits is not a seed (0 to 2**64 - 1)")
        return check_seed(int(stripped), label)
    value = number(text, label)  # "x" is not a number; "1e3" is a seed
    if value != int(value) or value < 0:
        raise KinerrError(f"{label}: {text!r} is not a seed (a whole number from 0 to 2**64 - 1)")
    return check_seed(int(value), label)


def vector(text: str | None, label: str, bounded: bool = True) -> list[float] | None:
    """``"45,12,22.5"`` -> ``[45.0, 12.0, 22.5]``; None stays None."""
    if text is None:
        return None
    return [number(item.strip(), label, bounded) for item in text.split(",")]


def assignments(items: list[str] | None, label: str) -> dict[str, float]:
    """``["l1=151", "dl1=0.2"]`` -> ``{"l1": 151.0, "dl1": 0.2}``."""
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise KinerrError(f"{label}: expected NAME=VALUE, got {item!r}")
        out[name.strip()] = number(value.strip(), f"{label} {name.strip()}")
    return out


def print_json(obj, what: str = "the result") -> None:
    """``obj`` as JSON on stdout, after checking that every number in it is finite."""
    require_finite(obj, what)
    sys.stdout.write(json.dumps(obj, indent=1, allow_nan=False) + "\n")


def add_quiet_argument(parser) -> None:
    """``-q/--quiet``: no ``wrote PATH (what)`` line for the files the command writes."""
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="do not print a 'wrote PATH (what)' line for each file written"
    )


def wrote(args, path, what: str = "", stream=None) -> None:
    """One line ``wrote PATH (what)`` for a file the command has written, unless ``--quiet``
    (:func:`add_quiet_argument`) was given: on stdout, or on stderr where stdout carries the
    command's result as data (``--format json``; ``stream`` to choose)."""
    if getattr(args, "quiet", False):
        return
    if stream is None:
        stream = sys.stderr if getattr(args, "format", None) == "json" else sys.stdout
    print(f"wrote {path}" + (f" ({what})" if what else ""), file=stream)
