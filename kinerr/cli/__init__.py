"""The ``kinerr`` command line: parses arguments and calls the library.

Each subcommand lives in its own module with ``register(subparsers)``, which
adds its parser and sets ``func`` (``args -> exit status``). User errors
(:class:`kinerr.errors.KinerrError`, bad arguments) print one line
``kinerr: error: ...`` on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from kinerr._version import __version__
from kinerr.errors import KinerrError, KinerrNote, one_line

from ._process import keep_freed_memory

#: The subcommands and their modules (``kinerr.cli.<module>``), in the order ``kinerr --help``
#: lists them. A run imports only its own command's module (and so only what that command
#: needs): ``kinerr --version`` and ``kinerr robots`` start in a fraction of a second.
COMMAND_MODULES = {
    "robots": "robots",
    "analyze": "analyze",
    "plot": "plot",
    "dynamics": "dynamics",
    "derive": "derive",
    "show": "show",
    "codegen": "codegen",
    "sensitivity": "sensitivity",
    "tolerance": "tolerance",
    "trajectory": "trajectory",
    "report": "report",
    "import-urdf": "import_urdf",
    "export-urdf": "export_urdf",
    "simulate-measurements": "simulate_measurements",
    "identifiability": "identifiability",
    "plan-poses": "plan_poses",
    "calibrate": "calibrate",
    "compensate": "compensate",
}


def command_module(name: str):
    """The module of the subcommand ``name`` (a key of :data:`COMMAND_MODULES`), imported."""
    return importlib.import_module(f"kinerr.cli.{COMMAND_MODULES[name]}")


#: The options (argparse names) whose value is an input file: no output of the run may be one of them.
INPUT_OPTIONS = ("robot", "csv", "at", "poses", "measurements", "validate", "calibration", "urdf", "file", "targets")
#: Options whose value is a comma-separated vector that may start with '-'.
VECTOR_OPTIONS = (
    "--q",
    "--qd",
    "--qdd",
    "--dq",
    "--waypoints",
    "--payload",
    "--floor",
    "--box",
    "--instrument",
    "--seed-q",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, as for every user error
        raise KinerrError(message)


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser of ``kinerr`` with the subcommands ``commands`` (names of :data:`COMMAND_MODULES`;
    default every one, in their order), each registered by its module."""
    parser = _Parser(
        prog="kinerr", description="Symbolic kinematic models of serial robots with their geometric errors."
    )
    parser.add_argument("--version", action="version", version=f"kinerr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES if commands is None else commands:
        command_module(name).register(sub)
    return parser


def _parser_for(argv: list[str]) -> argparse.ArgumentParser:
    """The parser a run needs: only its own subcommand when ``argv`` starts with one, none for
    ``--version`` alone, else every one (for ``--help`` and for the message of a wrong command)."""
    if argv and argv[0] in COMMAND_MODULES:
        return build_parser((argv[0],))
    if argv == ["--version"]:
        return build_parser(())
    return build_parser()


def _join_vector_values(argv: list[str]) -> list[str]:
    """``--q -15,3`` -> ``--q=-15,3``, so a vector may start with a minus sign."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] in VECTOR_OPTIONS and k + 1 < len(argv):
            out.append(f"{argv[k]}={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def _print_note(message, category, *_args, **_kwargs) -> None:
    """A :class:`KinerrNote` as one line ``kinerr: note: ...`` (other warnings are ignored)."""
    if issubclass(category, KinerrNote):
        print(f"kinerr: note: {one_line(str(message))}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    declared: list = []
    try:
        args = _parser_for(argv).parse_args(_join_vector_values(argv))
        keep_freed_memory()  # before NumPy allocates anything (kinerr.cli._process)
        import numpy as np  # after the parse: kinerr --version does without it

        # No Python or NumPy warning is printed: what is printed or saved is checked
        # finite (kinerr.limits.require_finite), and a failure is one line.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            warnings.simplefilter("always", KinerrNote)  # given once each by kinerr itself
            warnings.showwarning = _print_note
            given = [getattr(args, name, None) for name in INPUT_OPTIONS]
            if any(isinstance(value, str) for value in given):  # no output may overwrite them
                from kinerr.output.files import run_inputs

                run_inputs(given)
                declared.append(run_inputs)
            return args.func(args)
    except KinerrError as exc:
        print(f"kinerr: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except MemoryError:  # a run within the limits that still needs more memory than this machine has
        print(
            "kinerr: error: not enough memory for this run (fewer samples, a shorter trajectory or a smaller "
            "robot need less)",
            file=sys.stderr,
        )
        return 2
    except BrokenPipeError:
        return 0
    finally:
        for forget in declared:  # the next run in this process declares its own
            forget(())
