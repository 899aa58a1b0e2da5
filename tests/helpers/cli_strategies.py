"""Hypothesis strategies for the command-line contract (tests/cli/test_cli_contract.py),
and the runner that checks one generated command against the contract.

The contract (README, "Errors in what you give ..."): ``kinerr.cli.main(argv)``

* returns 0 and prints finite output (JSON that parses with only finite
  numbers, or a table without ``nan``/``inf``), nothing on stderr but
  ``kinerr: note: ...`` lines; or
* returns 2, prints exactly one line ``kinerr: error: ...`` on stderr and
  nothing on stdout, and leaves the folder as it was (no file written,
  changed or removed, no folder created);
* never lets an exception escape, never prints a warning (Python would print
  it on stderr), and answers within :data:`TIME_BOUND` seconds.

Each :class:`CliCase` is run by :func:`run_case` in a fresh temporary folder
(its input files written there first, the command run with that folder as the
working directory). On Linux the command runs in a forked child of the test
process (everything is already imported, so a fork costs milliseconds): the
child is killed at the time bound, even inside a long C call, its memory is
capped (:data:`MEMORY_LIMIT`), and its stdout and stderr are captured at the
file-descriptor level, so that what a C library prints counts too. Elsewhere
it runs in-process. :func:`violations` lists what broke the contract (empty:
kept), :func:`failure_class` names the class of a failure for tallies.

Strategies, each giving :class:`CliCase` values:

* :func:`robot_file_cases`: robot files generated from scratch (1-7 joints,
  ``[[joints]]`` or ``[[dh]]``/``[[modified_dh]]`` tables, expressions in the
  parameters, rpy, tool, limits, example, error models, tolerances), valid or
  with one mutation (a key removed or renamed, a type changed, a huge, tiny or
  non-finite number, an expression bomb, a bad axis, a wrong vector length,
  a reserved or clashing name, too many joints, or a text-level edit of the
  TOML); run with ``analyze``, ``derive`` (at most 4 joints), ``sensitivity``
  or ``tolerance --samples 200``.
* :func:`option_cases`: option vectors for built-in robots (plausible, or with
  one value perturbed: wrong lengths, nasty numbers, unknown names, bad counts,
  seeds, times, paths) with ``analyze``, ``sensitivity``, ``tolerance``,
  ``compensate``, ``simulate-measurements`` or ``trajectory -o DIR``.
* :func:`csv_cases`: trajectory CSV files (``trajectory --csv``,
  ``compensate --csv``) and measurement CSV files (``calibrate``).
* :func:`workspace_cases`: a real saved workspace (``analyze --save``, ``.json``
  or ``.mat``) with byte- and text-level mutations, for ``show``
  (tests/cli/test_hardening_workspace.py mutates the parsed JSON tree; these
  mutate the file itself).
"""

from __future__ import annotations

import contextlib
import faulthandler
import functools
import hashlib
import io
import json
import math
import os
import re
import signal
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import strategies as st

from helpers import ROOT
from kinerr.cli import main

#: Seconds each command may take (measured with time.monotonic; the forked child is killed then).
TIME_BOUND = 30.0
#: Address-space limit of the forked child, bytes (protects a shared machine from runaway allocations).
MEMORY_LIMIT = 8 * 1024**3
#: Built-in robots used by the option, CSV and workspace strategies: name -> number of joints.
BUILTINS = {"fanuc-lr-mate-100ib": 5, "puma-560": 6, "adept-cobra-s600": 4}
FANUC = "fanuc-lr-mate-100ib"

# ------------------------------------------------------------------ cases and outcomes


@dataclass(frozen=True)
class CliCase:
    """One command: ``argv`` for ``kinerr.cli.main``, run in a fresh folder holding ``files``
    (relative path -> content); ``family`` and ``note`` say what was generated."""

    family: str
    argv: tuple[str, ...]
    files: tuple[tuple[str, bytes], ...] = ()
    note: str = ""

    @property
    def command(self) -> str:
        return self.argv[0] if self.argv else ""

    def describe(self, limit: int = 3000) -> str:
        """The case as a shell-like command line and its files (shortened), for failure messages."""
        args = " ".join(_quote(a) for a in self.argv)
        lines = [f"[{self.family}] {self.note}".rstrip(), f"  kinerr {_cut(args, limit)}"]
        for name, content in self.files:
            if b"\0" in content[:4096] and not name.endswith((".toml", ".csv", ".json")):
                digest = hashlib.sha256(content).hexdigest()[:16]
                lines.append(f"  --- {name} ({len(content)} bytes, binary, sha256 {digest}...; see the note)")
                continue
            text = content.decode("utf-8", "backslashreplace")
            lines.append(f"  --- {name} ({len(content)} bytes):")
            lines += ["    " + line for line in _cut(text, limit).splitlines()]
        return "\n".join(lines)

    def __repr__(self) -> str:
        files = ", ".join(f"{name!r}: {len(content)} bytes" for name, content in self.files)
        return f"CliCase({self.family!r}, argv={_cut(repr(self.argv), 2000)}, files={{{files}}}, note={self.note!r})"

    def _repr_pretty_(self, printer, cycle) -> None:  # Hypothesis prints failing examples with this
        printer.text(repr(self))


def _quote(arg: str) -> str:
    return arg if re.fullmatch(r"[A-Za-z0-9_./=:,+-]+", arg) else repr(arg)


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


@dataclass
class Outcome:
    """What one run did."""

    case: CliCase
    status: object = None  # main's return value
    out: str = ""
    err: str = ""
    seconds: float = 0.0
    exception: str | None = None  # the traceback of an exception that escaped main()
    exception_type: str | None = None
    exception_where: str | None = None  # the innermost kinerr frame: "file:line function"
    crashed: str | None = None  # the child died without a result (signal, os._exit)
    timed_out: bool = False
    warnings: list = field(default_factory=list)  # warnings Python would have printed
    changes: list = field(default_factory=list)  # ("added" | "removed" | "changed", path)
    written: dict = field(default_factory=dict)  # text of new or changed .json/.csv/.toml files
    time_bound: float = TIME_BOUND


def _listing(folder: Path) -> dict:
    out = {}
    for path in sorted(folder.rglob("*")):
        try:
            info = path.lstat()
        except OSError:
            continue
        out[path.relative_to(folder).as_posix()] = (path.is_dir(), info.st_size, info.st_mtime_ns)
    return out


def _changes(before: dict, after: dict) -> list:
    changes = [("added", p) for p in after if p not in before]
    changes += [("removed", p) for p in before if p not in after]
    changes += [("changed", p) for p in before if p in after and before[p] != after[p] and not before[p][0]]
    return sorted(changes, key=lambda c: c[1])


#: Categories Python does not print by default (the default warning filters).
_HIDDEN_CATEGORIES = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
#: Messages that libraries filter out at import time (warnings.filterwarnings("ignore", ...)).
_HIDDEN_MESSAGES = re.compile(
    r"the matrix subclass is not the recommended way|numpy\.(ndarray|ufunc|dtype) size changed"
)


def _shown_by_default(w: warnings.WarningMessage) -> bool:
    return not issubclass(w.category, _HIDDEN_CATEGORIES) and not _HIDDEN_MESSAGES.search(str(w.message))


def _kinerr_frame(exc: BaseException) -> str | None:
    where = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if "/kinerr/" in frame.filename.replace("\\", "/"):
            where = f"{frame.filename.replace(chr(92), '/').split('/kinerr/')[-1]}:{frame.lineno} {frame.name}"
    return where


class _TimeBound(BaseException):
    """Raised by the in-process alarm (no fork available)."""


def _call_main(argv) -> dict:
    """Run main(argv) here, with the warnings recorded; the record of what happened."""
    record = {"status": None, "exception": None, "exception_type": None, "exception_where": None}
    start = time.monotonic()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            record["status"] = main(list(argv))
        except _TimeBound:
            record["timed_out"] = True
        except BaseException as exc:  # the contract: nothing escapes main()
            record["exception"] = "".join(traceback.format_exception(exc))[-6000:]
            record["exception_type"] = type(exc).__name__
            record["exception_where"] = _kinerr_frame(exc)
    record["seconds"] = time.monotonic() - start
    record["warnings"] = [
        f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:{w.lineno})"
        for w in caught
        if _shown_by_default(w)
    ]
    if not isinstance(record["status"], (int, type(None))):
        record["status"] = repr(record["status"])
    return record


def _child(argv, work: Path, scratch: Path) -> None:
    """In the forked child: capture fds 1 and 2, run, write the record; never returns."""
    try:
        os.setpgid(0, 0)  # its own process group: killed with any worker processes it forks
        os.chdir(work)
        with contextlib.suppress(Exception):
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        for fd, name in ((1, "stdout"), (2, "stderr")):
            target = os.open(scratch / name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(target, fd)
            os.close(target)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        faulthandler.enable(file=2)  # a crash's Python stack goes to the captured stderr, not the test log
        # As a fresh `kinerr` process: UTF-8 text streams on the file descriptors, strict on stdout.
        sys.stdin = open(0, encoding="utf-8", closefd=False)
        sys.stdout = open(1, "w", encoding="utf-8", closefd=False)
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)
        record = _call_main(argv)
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException as exc:
                record["exception"] = record["exception"] or f"flushing the output failed: {exc!r}"
                record["exception_type"] = record["exception_type"] or type(exc).__name__
        (scratch / "record.json").write_text(json.dumps(record))
    finally:
        os._exit(0)


def _run_forked(argv, work: Path, scratch: Path, time_bound: float) -> dict:
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        _child(argv, work, scratch)
    start = time.monotonic()
    timed_out, status, done = False, 0, 0
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() - start > time_bound:
                timed_out = True
                break
            time.sleep(0.005)
    finally:
        if timed_out or not done:  # the time bound, or an interrupt of the test run
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)  # our own child's group (it and its workers), by its id
            _, status = os.waitpid(pid, 0)
    seconds = time.monotonic() - start
    record_path = scratch / "record.json"
    if record_path.exists():
        record = json.loads(record_path.read_text())
    else:
        record = {"status": None, "seconds": seconds, "warnings": []}
        if timed_out:
            record["timed_out"] = True
        elif os.WIFSIGNALED(status):
            record["crashed"] = f"killed by signal {signal.Signals(os.WTERMSIG(status)).name}"
        else:
            record["crashed"] = f"the child exited with status {os.WEXITSTATUS(status)} before its record"
    for name in ("stdout", "stderr"):
        path = scratch / name
        record["out" if name == "stdout" else "err"] = (
            path.read_bytes().decode("utf-8", "backslashreplace") if path.exists() else ""
        )
    return record


def _run_here(argv, work: Path, time_bound: float) -> dict:
    out, err = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise _TimeBound

    use_alarm = hasattr(signal, "setitimer")
    if use_alarm:
        previous = signal.signal(signal.SIGALRM, alarm)
        signal.setitimer(signal.ITIMER_REAL, time_bound)
    try:
        with contextlib.chdir(work), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            record = _call_main(argv)
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
    record["out"], record["err"] = out.getvalue(), err.getvalue()
    return record


def run_case(case: CliCase, time_bound: float = TIME_BOUND) -> Outcome:
    """Run ``case`` in a fresh temporary folder (see the module docstring)."""
    with tempfile.TemporaryDirectory(prefix="kinerr-contract-") as tmp:
        work, scratch = Path(tmp) / "work", Path(tmp) / "scratch"
        work.mkdir()
        scratch.mkdir()
        for name, content in case.files:
            path = work / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(content)
        before = _listing(work)
        if hasattr(os, "fork") and os.environ.get("KINERR_CONTRACT_IN_PROCESS") != "1":
            record = _run_forked(case.argv, work, scratch, time_bound)
        else:
            record = _run_here(case.argv, work, time_bound)
        after = _listing(work)
        changes = _changes(before, after)
        written = {}
        for kind, name in changes:
            path = work / name
            if kind != "removed" and path.suffix.lower() in (".json", ".csv", ".toml") and path.is_file():
                written[name] = path.read_bytes()[: 4 * 1024 * 1024].decode("utf-8", "backslashreplace")
    return Outcome(
        case=case,
        status=record.get("status"),
        out=record.get("out", ""),
        err=record.get("err", ""),
        seconds=record.get("seconds", 0.0),
        exception=record.get("exception"),
        exception_type=record.get("exception_type"),
        exception_where=record.get("exception_where"),
        crashed=record.get("crashed"),
        timed_out=bool(record.get("timed_out")),
        warnings=record.get("warnings", []),
        changes=changes,
        written=written,
        time_bound=time_bound,
    )


# ------------------------------------------------------------------ the contract

_NON_FINITE_WORD = re.compile(r"(?<![A-Za-z0-9_])(nan|inf|infinity|zoo|oo)(?![A-Za-z0-9_])", re.IGNORECASE)


def _strict_json(text: str):
    """json.loads that refuses NaN, Infinity and numbers beyond the float range."""

    def constant(name):
        raise ValueError(f"the JSON holds {name}")

    def number(text):
        value = float(text)
        if not math.isfinite(value):
            raise ValueError(f"the JSON number {text} is not a finite float")
        return value

    return json.loads(text, parse_constant=constant, parse_float=number)


def _non_finite_strings(node, path="$") -> list[str]:
    found = []
    if isinstance(node, dict):
        for key, value in node.items():
            found += _non_finite_strings(value, f"{path}.{key}")
    elif isinstance(node, list):
        for k, value in enumerate(node):
            found += _non_finite_strings(value, f"{path}[{k}]")
    elif isinstance(node, str) and _NON_FINITE_WORD.search(node):
        found.append(f"{path} = {_cut(node, 120)!r}")
    elif isinstance(node, int) and not isinstance(node, bool) and abs(node) > 2**1024:
        found.append(f"{path}: an integer beyond the float range")
    return found


def _check_json_text(text: str, what: str) -> list[str]:
    try:
        data = _strict_json(text)
    except (ValueError, RecursionError) as exc:
        return [f"{what} is not finite JSON: {_cut(str(exc), 200)}"]
    bad = _non_finite_strings(data)
    return [f"{what} holds a non-finite value in {bad[0]}"] if bad else []


def _check_plain_text(text: str, what: str, skip_first_line: bool = False) -> list[str]:
    body = "\n".join(text.splitlines()[1:]) if skip_first_line else text
    match = _NON_FINITE_WORD.search(body)
    if match:
        start = max(0, match.start() - 60)
        return [f"{what} holds {match.group(0)!r}: ...{body[start : match.end() + 60]!r}"]
    return []


def violations(outcome: Outcome) -> list[str]:
    """What in ``outcome`` breaks the contract (module docstring); empty if it was kept."""
    found, time_bound = [], outcome.time_bound
    if outcome.timed_out:
        found.append(f"over the time bound: stopped after {time_bound:g} s")
    elif outcome.seconds > time_bound:
        found.append(f"over the time bound: {outcome.seconds:.1f} s > {time_bound:g} s")
    if outcome.crashed:
        found.append(f"the process crashed: {outcome.crashed}")
    if outcome.exception:
        last = outcome.exception.strip().splitlines()[-1]
        found.append(f"an exception escaped main(): {_cut(last, 300)} (at {outcome.exception_where})")
    if outcome.warnings:
        found.append(f"a warning would be printed: {_cut(outcome.warnings[0], 300)}")
    if outcome.timed_out or outcome.crashed or outcome.exception:
        return found
    status, out, err = outcome.status, outcome.out, outcome.err
    if status == 2:
        if out:
            found.append(f"exit 2 with output on stdout: {_cut(out, 200)!r}")
        if "Traceback" in err:
            found.append("exit 2 with a traceback on stderr")
        if not err.startswith("kinerr: error: "):
            found.append(f"exit 2 without 'kinerr: error: ' first on stderr: {_cut(err, 300)!r}")
        elif err.count("\n") != 1 or not err.endswith("\n"):
            found.append(f"exit 2 with {err.count(chr(10))} lines on stderr instead of one: {_cut(err, 300)!r}")
        if outcome.changes:
            found.append(f"a failed run changed the folder: {outcome.changes[:5]}")
    elif status == 0 or (status == 3 and outcome.case.command == "compensate"):
        # (compensate exits 3 when some rows are not 'ok': its output is written as for exit 0)
        # a deliberate note (derive's fallback from the compact form) is fine, and so is the line that
        # says what a file holds (on stderr where stdout carries JSON or equations)
        others = [line for line in err.splitlines() if not line.startswith(("kinerr: note: ", "wrote "))]
        if others:
            found.append(f"exit 0 with text on stderr: {_cut(chr(10).join(others), 300)!r}")
        argv = outcome.case.argv
        json_output = "--format" in argv and argv[argv.index("--format") + 1 :][:1] == ("json",)
        if json_output:
            found += _check_json_text(out, "the JSON output")
        else:
            found += _check_plain_text(out, "the output", skip_first_line=outcome.case.command == "show")
        for name, text in outcome.written.items():
            if name.lower().endswith(".json"):
                found += _check_json_text(text, f"the written file {name}")
            elif name.lower().endswith(".csv"):
                found += _check_plain_text(text, f"the written file {name}")
            else:  # a robot file: names are data, only the numbers count
                found += _check_plain_text(re.sub(r'"[^"\n]*"', '""', text), f"the written file {name}")
    else:
        found.append(f"exit status {status!r} (expected 0 or 2, or 3 from compensate)")
    return found


def failure_class(outcome: Outcome, found: list[str]) -> str:
    """A short name of the class of a failure, for tallies: the command and the kind."""
    first = found[0]
    if outcome.exception:
        kind = f"{outcome.exception_type} at {outcome.exception_where}"
    elif outcome.crashed:
        kind = outcome.crashed
    else:
        kind = re.sub(r":.*", "", first)
    return f"{outcome.case.command} [{outcome.case.family}]: {kind}"


# ------------------------------------------------------------------ TOML text

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(text: str) -> str:
    out = ['"']
    for c in text:
        code = ord(c)
        if c in '"\\':
            out.append("\\" + c)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        elif 0xD800 <= code <= 0xDFFF:  # not encodable; TOML has no escape for it
            out.append("\\ufffd")
        else:
            out.append(c)
    out.append('"')
    return "".join(out)


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def toml_value(value) -> str:
    """``value`` as a TOML value (inline tables for mappings)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")


def _is_table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_text(data: dict) -> str:
    """A TOML document of ``data``: top-level tables and arrays of tables as sections."""
    lines = [
        f"{_toml_key(k)} = {toml_value(v)}"
        for k, v in data.items()
        if not isinstance(v, dict) and not _is_table_array(v)
    ]
    for key, value in data.items():
        if isinstance(value, dict):
            lines += ["", f"[{_toml_key(key)}]"] + [f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items()]
        elif _is_table_array(value):
            for item in value:
                lines += ["", f"[[{_toml_key(key)}]]"] + [f"{_toml_key(k)} = {toml_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ numbers

#: Number texts for options and CSV cells that a careful reader must refuse or survive.
NASTY_NUMBER_TEXTS = (
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "1e309",
    "-1e309",
    "1e300",
    "-1e300",
    "1e13",
    "1.0000001e12",
    "1e-320",
    "5e-324",
    "-0",
    "-0.0",
    "",
    " ",
    "1_000",
    "0x1F",
    "1e",
    "--1",
    "+-1",
    ".",
    "1.2.3",
    "\uff11\uff12",  # fullwidth digits
    "\u0661\u0662",  # Arabic-Indic digits
    "\u0663.\u0665",
    "\u2212" + "1",  # minus sign
    "1\u00a0",
    "\u00b2",
    "1" * 400,
    "9" * 5000,
    "0." + "0" * 400 + "1",
)

#: Plausible numbers: small, negative, zero, fractional.
_PLAUSIBLE = st.one_of(
    st.integers(-180, 180).map(str),
    st.integers(-18000, 18000).map(lambda k: repr(k / 100)),
    st.sampled_from(["0", "-0", "0.5", "1e-3", "2.5e1", "+3", " 7 ", "1e-12"]),
)


def number_texts(plausible=_PLAUSIBLE):
    """Mostly plausible numbers, sometimes nasty ones or any float's repr."""
    return st.one_of(
        plausible,
        plausible,
        plausible,
        st.sampled_from(NASTY_NUMBER_TEXTS),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-(10**30), 10**30).map(str),
    )


def _in_range_texts(lo: float, hi: float):
    lo, hi = max(lo, -1e4), min(hi, 1e4)
    return st.integers(0, 1000).map(lambda k: f"{lo + (hi - lo) * k / 1000:.6g}")


@st.composite
def vector_text(draw, length: int, plausible=_PLAUSIBLE) -> str:
    """A comma-separated vector: right length and plausible (mostly), one nasty item, or a wrong length."""
    mode = draw(st.sampled_from(["good", "good", "good", "one bad item", "wrong length", "odd text"]))
    if mode == "odd text":
        return draw(st.sampled_from(["", ",", " , ", ";", "1;2", "[1, 2]", "a,b", "1,,2", "\n", "-"]))
    count = length if mode != "wrong length" else draw(st.sampled_from([0, 1, length - 1, length + 1, 3 * length]))
    items = [draw(plausible) for _ in range(max(count, 0))]
    if mode == "one bad item" and items:
        items[draw(st.integers(0, len(items) - 1))] = draw(number_texts())
    text = ",".join(items)
    if draw(st.integers(0, 9)) == 0:
        text = draw(st.sampled_from([text + ",", " " + text, text.replace(",", ", ")]))
    return text


# ------------------------------------------------------------------ robot files

PARAMETER_NAMES = ("l0", "l1", "l2", "l3", "a2", "d3", "h_1")
_EXPRESSIONS = (
    "{p}",
    "-{p}",
    "{p} + 2*{q}",
    "-{p}/2",
    "({p} - {q})/3",
    "2*{p} + 5",
    "{p}*{q}/100",
    "pi*{p}/4",
    "{p}**2/{q}",
    "(({p}))",
    "-{p}/2 + {q}*0.5",
)
_NAMED_AXES = ("x", "y", "z", "-x", "-y", "-z")
_UNIT_AXES = ([0, 0, 1], [1.0, 0.0, 0.0], [0, -1, 0], [0.6, 0.8, 0], [0, 0.8, -0.6], [0.48, 0.6, 0.64])
_ANGLES = (0, 90, -90, 180, 30, 45, -12.5)
_TITLES = ("Generated arm", "Test robot \u03c3", "R2-D2", "bras g\u00e9n\u00e9r\u00e9")
_NAMES = ("gen", "arm-1", "x_y", "r")


def _small_number(draw, scale: float = 1.0):
    return draw(st.one_of(st.integers(-500, 500), st.integers(-50000, 50000).map(lambda k: k / 100))) * scale


def _cell(draw, params: list[str], allow_expression: bool = True):
    if params and allow_expression and draw(st.booleans()):
        p, q = draw(st.sampled_from(params)), draw(st.sampled_from(params))
        return draw(st.sampled_from(_EXPRESSIONS)).format(p=p, q=q)
    return draw(st.one_of(st.just(0), st.integers(-500, 500), st.integers(-50000, 50000).map(lambda k: k / 100)))


def _limits_and_q(draw, revolute: bool):
    if revolute:
        lo, hi = -draw(st.integers(5, 360)), draw(st.integers(5, 360))
    else:
        lo, hi = draw(st.integers(-200, 0)), draw(st.integers(1, 800))
    q = draw(st.integers(lo, hi))
    return [lo, hi], q


def error_names(data: dict) -> list[str]:
    """The geometric errors of a generated robot's error model (README, Error models)."""
    model = data.get("errors", "parameters")
    rows = data.get("dh") or data.get("modified_dh")
    n = len(data.get("joints") or rows or [])
    if model == "full":
        return [f"{prefix}{i}" for i in range(1, n + 2) for prefix in ("dtx", "dty", "dtz", "drx", "dry", "drz")]
    if model == "dh" and rows:
        names = []
        for i, row in enumerate(rows, start=1):
            names += ["dtheta" if row.get("type") == "prismatic" else "dd"]
            names[-1] += str(i)
            names += [f"da{i}", f"dalpha{i}"]
        return names
    return ["d" + p for p in data.get("parameters", {})]


@st.composite
def robot_data(draw, max_joints: int = 7, error_models: tuple[str, ...] = ("parameters", "full", "dh")) -> dict:
    """A valid robot file's contents (as parsed TOML), 1..max_joints joints, one of ``error_models``
    (``dh`` only for a DH table)."""
    n = draw(st.integers(1, max_joints))
    params = draw(st.lists(st.sampled_from(PARAMETER_NAMES), max_size=4, unique=True))
    data: dict = {"name": draw(st.sampled_from(_NAMES))}
    if draw(st.booleans()):
        data["title"] = draw(st.sampled_from(_TITLES))
    chain = draw(st.sampled_from(["joints", "joints", "dh", "modified_dh"]))
    if params or draw(st.booleans()):
        data["parameters"] = {p: draw(st.integers(1, 100000)) / 100 for p in params}
    q = []
    if chain == "joints":
        joints = []
        for _ in range(n):
            revolute = draw(st.integers(0, 3)) > 0
            joint: dict = {"type": "revolute" if revolute else "prismatic"}
            joint["axis"] = draw(st.one_of(st.sampled_from(_NAMED_AXES), st.sampled_from(_UNIT_AXES)))
            if draw(st.integers(0, 4)) > 0:
                joint["origin"] = [_cell(draw, params) for _ in range(3)]
            if draw(st.booleans()):
                joint["rpy"] = [draw(st.sampled_from(_ANGLES)) for _ in range(3)]
            qi = draw(st.integers(-90, 90)) if revolute else draw(st.integers(0, 300))
            if draw(st.booleans()):
                joint["limits"], qi = _limits_and_q(draw, revolute)
            joints.append(joint)
            q.append(qi)
        data["joints"] = joints
    else:
        rows = []
        for _ in range(n):
            revolute = draw(st.integers(0, 3)) > 0
            row: dict = {}
            if not revolute or draw(st.booleans()):
                row["type"] = "revolute" if revolute else "prismatic"
            row["theta"] = draw(st.sampled_from(_ANGLES))
            row["d"] = _cell(draw, params)
            row["a"] = _cell(draw, params)
            row["alpha"] = draw(st.sampled_from((0, 90, -90, 180, 45)))
            qi = draw(st.integers(-90, 90)) if revolute else draw(st.integers(0, 300))
            if draw(st.booleans()):
                row["limits"], qi = _limits_and_q(draw, revolute)
            rows.append(row)
            q.append(qi)
        data[chain] = rows
    model = draw(st.sampled_from([m for m in error_models if m != "dh" or chain != "joints"] or ["parameters"]))
    if model != "parameters" or draw(st.booleans()):
        data["errors"] = model
    if draw(st.integers(0, 3)) > 0:
        data["tool"] = {"origin": [_cell(draw, params) for _ in range(3)]}
        if draw(st.booleans()):
            data["tool"]["rpy"] = [draw(st.sampled_from(_ANGLES)) for _ in range(3)]
    names = error_names(data)
    if names and draw(st.booleans()) and draw(st.booleans()):
        data["exclude_errors"] = draw(st.lists(st.sampled_from(names), min_size=1, max_size=2, unique=True))
        names = [e for e in names if e not in data["exclude_errors"]]
    if draw(st.integers(0, 4)) > 0:
        example: dict = {"q": q}
        for key, scale in (("qd", 5.0), ("qdd", 20.0), ("dq", 0.002)):
            if draw(st.integers(0, 3)) > 0:
                example[key] = [_small_number(draw, scale) for _ in range(n)]
        chosen = draw(st.lists(st.sampled_from(names), max_size=6, unique=True)) if names else []
        if chosen:
            example["errors"] = {e: _small_number(draw, 0.0005) for e in chosen}
        data["example"] = example  # without an example q = 0, inside every generated range
    tolerable = [f"dq{i}" for i in range(1, n + 1)] + names
    if draw(st.integers(0, 2)) > 0:
        chosen = draw(st.lists(st.sampled_from(tolerable), min_size=1, max_size=6, unique=True))
        data["tolerances"] = {
            e: draw(
                st.one_of(
                    st.integers(1, 200).map(lambda k: k / 1000),
                    st.integers(1, 200).map(lambda k: {"bound": k / 1000}),
                    st.integers(1, 200).map(lambda k: {"sigma": k / 1000}),
                )
            )
            for e in chosen
        }
    return data


def _chain_key(data: dict) -> str | None:
    return next((k for k in ("joints", "dh", "modified_dh") if isinstance(data.get(k), list)), None)


def _tree_paths(node, prefix=()):
    """The path of every node below the root: keys and list indices."""
    if isinstance(node, dict):
        items = list(node.items())
    elif isinstance(node, list):
        items = list(enumerate(node))
    else:
        return
    for key, value in items:
        yield (*prefix, key)
        yield from _tree_paths(value, (*prefix, key))


def _at(data, path):
    node = data
    for key in path:
        node = node[key]
    return node


#: Replacements of a value by another type.
_RETYPED = ("text", "", True, [], {}, [[1, 2, 3]], 0, "l1 +", {"a": 1}, ["x"], 1.5)
#: Numbers at the edges of what a robot file may hold.
_EDGE_NUMBERS = (
    math.nan,
    math.inf,
    -math.inf,
    1e300,
    -1e300,
    1.7976931348623157e308,
    5e-324,
    1e-320,
    -0.0,
    10**400,
    -(10**309),
    2**63,
    2**64,
    1e12,
    1.0000001e12,
    -1e13,
)
#: Cells that must be refused fast (or evaluate to something finite).
EXPRESSION_BOMBS = (
    "9**9**9",
    "2**2**2**2**2",
    "(" * 300 + "l1" + ")" * 300,
    "(" * 60 + "l1" + ")" * 60,
    "-" * 3000 + "1",
    "l1" + " + l1" * 4000,
    "*".join(["l1"] * 500),
    "1e400",
    "1e-400",
    "l1/(l1-l1)",
    "(-l1)**0.5",
    "l1**l1",
    "pi**pi**pi",
    "(l1*1e10)**30",
    "l1**-400",
    "0**-1",
    "1/0",
    "\uff11\uff12",
    "l1 + \u0663",
    "q1",
    "g",
    "dq1",
    "__import__('os')",
    "l1.real",
    "",
    " ",
    "l1 l2",
    "l99",
    "sqrt(l1)",
    "l1**(1/3)",
    "(l1 - 100000000)**0.5",
    "1" * 5000,
    "10**10**10",
)
_BAD_AXES = (
    [1, 1, 0],
    [0, 0, 0],
    [1e-300, 0, 0],
    [math.nan, 0, 0],
    [0, 0, 1, 0],
    [0, 0],
    [0, 0, 1.0000001],
    [0, 0, 1 + 1e-12],
    [0, 0, "1"],
    [0, 0, True],
    [1e308, 1e308, 0],
    "w",
    "+z",
    "Z",
    "xy",
    "",
    7,
)
_BAD_NAMES = ("q1", "pi", "g", "l-1", "1l", "\u00e9", "", "dq1", "q_dot_1", "d l", "\u0131", "sin")


@st.composite
def _mutation(draw, data: dict, many_joints: bool = True) -> tuple[dict, str]:
    """``data`` with one mutation, and its description (``many_joints``: may give 12-120 joints)."""
    data = json.loads(json.dumps(data))  # a deep copy (the data holds only JSON types)
    paths = list(_tree_paths(data))
    chain = _chain_key(data)
    kind = draw(
        st.sampled_from(
            [
                "drop",
                "rename",
                "retype",
                "edge number",
                "edge number",
                "expression bomb",
                "expression bomb",
                "bad axis",
                "vector length",
                "duplicate joint names",
                "joint type",
                "limits",
                "parameter name",
                "error model",
                "tolerance",
                "extra key",
                "many joints",
                "example length",
            ]
        )
    )
    if kind in ("drop", "rename", "retype", "edge number") and paths:
        if kind == "edge number":
            numeric = [
                p for p in paths if isinstance(_at(data, p), (int, float)) and not isinstance(_at(data, p), bool)
            ]
            paths = numeric or paths
        path = draw(st.sampled_from(paths))
        parent = _at(data, path[:-1])
        if kind == "drop":
            del parent[path[-1]]
            return data, f"drop {path}"
        if kind == "rename":
            if isinstance(parent, dict):
                new = draw(st.sampled_from([path[-1] + "s", path[-1].upper(), path[-1][:-1], " " + path[-1], "x"]))
                parent[new] = parent.pop(path[-1])
                return data, f"rename {path} to {new!r}"
            kind = "retype"
        value = draw(st.sampled_from(_RETYPED if kind == "retype" else _EDGE_NUMBERS))
        parent[path[-1]] = value
        return data, f"{kind}: {path} = {value!r}"
    if kind == "expression bomb" and chain:
        bomb = draw(st.sampled_from(EXPRESSION_BOMBS))
        rows = data[chain]
        i = draw(st.integers(0, len(rows) - 1))
        if chain == "joints":
            cells = rows[i].setdefault("origin", [0, 0, 0])
            if isinstance(cells, list) and len(cells) == 3:
                cells[draw(st.integers(0, 2))] = bomb
        else:
            rows[i][draw(st.sampled_from(["d", "a", "theta", "alpha"]))] = bomb
        data.setdefault("parameters", {}).setdefault("l1", 100.0)
        return data, f"expression bomb in {chain} {i + 1}: {_cut(bomb, 40)!r}"
    if kind == "bad axis" and chain == "joints":
        axis = draw(st.sampled_from(_BAD_AXES))
        i = draw(st.integers(0, len(data[chain]) - 1))
        data[chain][i]["axis"] = axis
        return data, f"axis of joint {i + 1} = {axis!r}"
    if kind == "vector length":
        lists = [p for p in paths if isinstance(_at(data, p), list) and not _is_table_array(_at(data, p))]
        if lists:
            path = draw(st.sampled_from(lists))
            node = _at(data, path)
            if node and draw(st.booleans()):
                node.pop()
            else:
                node.append(node[-1] if node else 1)
            return data, f"vector length of {path} changed to {len(node)}"
    if kind == "duplicate joint names" and chain:
        for k, row in enumerate(data[chain]):
            row["name"] = "j" if k < 2 else f"j{k}"
        return data, "duplicate joint names"
    if kind == "joint type" and chain:
        value = draw(st.sampled_from(["spherical", "Revolute", "", 1, "prismatic ", ["revolute"]]))
        data[chain][0]["type"] = value
        return data, f"joint 1 type = {value!r}"
    if kind == "limits" and chain:
        value = draw(
            st.sampled_from([[10, -10], [5, 5], [math.nan, 1], [1], [-1e300, 1e300], [0, math.inf], [-1, "1"], 3])
        )
        i = draw(st.integers(0, len(data[chain]) - 1))
        data[chain][i]["limits"] = value
        return data, f"limits of joint {i + 1} = {value!r}"
    if kind == "parameter name":
        name = draw(st.sampled_from(_BAD_NAMES))
        params = data.setdefault("parameters", {})
        params[name] = 10.0
        if name == "dq1" or draw(st.booleans()):
            params["l1"], params["dl1"] = 10.0, 1.0
        return data, f"parameter named {name!r}"
    if kind == "error model":
        value = draw(st.sampled_from(["dh", "full", "bogus", 1, "", "DH"]))
        data["errors"] = value
        if draw(st.booleans()):
            data["exclude_errors"] = draw(st.sampled_from([["nope"], "dl1", [1], ["dq1"], []]))
        return data, f"errors = {value!r}, exclude_errors = {data.get('exclude_errors')!r}"
    if kind == "tolerance":
        value = draw(
            st.sampled_from(
                [-1, 0, {"sigma": -1}, {"bound": 0}, {"foo": 1}, "a", math.nan, {"sigma": 1, "bound": 1}, 1e300, 1e13]
            )
        )
        name = draw(st.sampled_from([*error_names(data), "dq1", "nope", "q1"] or ["dq1"]))
        data.setdefault("tolerances", {})[name] = value
        return data, f"tolerance {name} = {value!r}"
    if kind == "extra key":
        tables = [()] + [p for p in paths if isinstance(_at(data, p), dict)]
        path = draw(st.sampled_from(tables))
        _at(data, path)["colour"] = "red"
        return data, f"unknown key in {path or 'the top level'}"
    if kind == "many joints" and chain and many_joints:
        count = draw(st.sampled_from([12, 20, 40, 120]))
        rows = data[chain]
        data[chain] = [dict(rows[k % len(rows)]) for k in range(count)]
        data.pop("example", None)
        data.pop("tolerances", None)
        data.pop("exclude_errors", None)
        for row in data[chain]:
            row.pop("limits", None)
        return data, f"{count} joints"
    # "example length" and the fall-back of every kind that did not apply
    example = data.setdefault("example", {})
    key = draw(st.sampled_from(["q", "qd", "qdd", "dq"]))
    n = len(data[chain]) if chain else 1
    example[key] = [1.0] * draw(st.sampled_from([0, max(n - 1, 0), n + 1, 100]))
    return data, f"example.{key} of length {len(example[key])}"


_TEXT_EDITS = ("truncate", "insert", "non-ASCII digit", "duplicate line", "BOM", "CRLF", "NUL", "bad UTF-8", "comment")


@st.composite
def _text_edit(draw, text: str) -> tuple[bytes, str]:
    kind = draw(st.sampled_from(_TEXT_EDITS))
    if kind == "truncate":
        k = draw(st.integers(0, len(text)))
        return text[:k].encode(), f"text truncated at {k} of {len(text)}"
    if kind == "insert":
        k = draw(st.integers(0, len(text)))
        piece = draw(st.one_of(st.text(max_size=3), st.sampled_from(["=", "[", "]]", '"', "\n[[joints]]\n", "#"])))
        return (text[:k] + piece + text[k:]).encode("utf-8", "surrogatepass"), f"inserted {piece!r} at {k}"
    if kind == "non-ASCII digit":
        digits = [m.start() for m in re.finditer(r"[0-9]", text)]
        if digits:
            k = draw(st.sampled_from(digits))
            new = draw(st.sampled_from(["\uff10", "\u0660", "\u0966", "\u00b2"]))
            return (text[:k] + new + text[k + 1 :]).encode(), f"digit at {k} replaced by {new!r}"
    if kind == "duplicate line":
        lines = text.splitlines()
        assignments = [k for k, line in enumerate(lines) if "=" in line]
        if assignments:
            k = draw(st.sampled_from(assignments))
            lines.insert(k, lines[k])
            return ("\n".join(lines) + "\n").encode(), f"line {k + 1} repeated"
    if kind == "BOM":
        return ("\ufeff" + text).encode(), "a byte-order mark first"
    if kind == "CRLF":
        return text.replace("\n", "\r\n").encode(), "CRLF line ends"
    if kind == "NUL":
        k = draw(st.integers(0, len(text)))
        return (text[:k] + "\0" + text[k:]).encode(), f"NUL at {k}"
    if kind == "bad UTF-8":
        k = draw(st.integers(0, len(text)))
        return text[:k].encode() + b"\xff\xfe" + text[k:].encode(), f"invalid UTF-8 at {k}"
    return ("# " + "x" * 100_000 + "\n" + text).encode(), "a 100 kB comment line first"


def _builtin_text(name: str) -> str:
    return (ROOT / "kinerr" / "robot" / "builtin" / f"{name}.toml").read_text("utf-8")


@st.composite
def robot_file_cases(draw, slow: bool = False) -> CliCase:
    """A command (analyze, sensitivity, tolerance --samples 200, derive) on a robot file:
    generated valid, generated with one mutation, or generated or built-in with a text edit.

    ``derive`` runs on files of at most 4 joints with the ``parameters`` error model
    and no mutation to 12 or more joints, unless ``slow``: the compact form of the
    ``full`` and ``dh`` models takes from seconds to minutes for 2-4 joints, and of
    12 joints more than the time bound.
    """
    command = draw(st.sampled_from(["analyze", "sensitivity", "tolerance", "derive"]))
    derive = command == "derive"
    sources = ["valid", "valid", "mutated", "mutated", "mutated", "text edit", "builtin edit"]
    source = draw(st.sampled_from(sources[:-1] if derive else sources))
    note = ""
    if source == "builtin edit":
        name = draw(st.sampled_from(["fanuc-lr-mate-100ib", "adept-cobra-s600", "puma-560"]))
        content, note = draw(_text_edit(_builtin_text(name)))
        note = f"{name}: {note}"
    else:
        models = ("parameters", "full", "dh") if slow or not derive else ("parameters",)
        data = draw(robot_data(max_joints=4 if derive else 7, error_models=models))
        if source == "mutated":
            data, note = draw(_mutation(data, many_joints=slow or not derive))
        text = toml_text(data)
        if source == "text edit":
            content, note = draw(_text_edit(text))
        else:
            content = text.encode()
    argv = [command, "robot.toml"]
    if command == "tolerance":
        argv += ["--samples", "200"]
        if draw(st.booleans()):
            argv += ["--tol", "dq1=0.01"]
    if not derive and draw(st.integers(0, 5)) == 0:
        argv += ["--errors", draw(st.sampled_from(["parameters", "full", "dh"]))]
    if derive or draw(st.integers(0, 3)) > 0:
        argv += ["--format", "json"]
    return CliCase("robot file", tuple(argv), (("robot.toml", content),), f"{source}: {note}".rstrip(": "))


# ------------------------------------------------------------------ option vectors


@functools.cache
def builtin_facts(name: str) -> dict:
    """Parameters, errors, limits and example of a built-in robot (for plausible option values)."""
    from kinerr.robot import load_robot

    robot = load_robot(name)
    return {
        "n": robot.n,
        "parameters": [p for p, _ in robot.parameters],
        "errors": [e for e, _ in robot.geometric_errors],
        "limits": [(float(lo), float(hi)) for lo, hi in robot.joint_limits],
        "tolerances": bool(robot.tolerances),
    }


@st.composite
def q_text(draw, name: str) -> str:
    """A joint vector of the robot within its limits."""
    return ",".join(draw(_in_range_texts(lo, hi)) for lo, hi in builtin_facts(name)["limits"])


def _small_texts(scale: float):
    return st.integers(-1000, 1000).map(lambda k: f"{k * scale / 1000:.6g}")


_PARAM_NAMES_BAD = ("l9", "dq0", "dq99", "q1", "", " ", "DL1", "g", "pi", "dl1 extra", "d\u00e9", "dq1=1")
_ASSIGNMENT_FORMS = ("{n}", "={v}", "{n}=={v}", "{n}={v}={v}", "{n}:{v}", "{n} {v}")


@st.composite
def good_assignment(draw, names: list[str]) -> str:
    name = draw(st.sampled_from(names))
    if name.startswith("d"):  # an error: mm or deg, small
        return f"{name}={draw(_small_texts(0.5))}"
    return f"{name}={draw(st.integers(1, 100000)) / 100:g}"


@st.composite
def bad_assignment(draw, names: list[str]) -> str:
    """NAME=VALUE with an unknown name, a nasty value, or a malformed form."""
    how = draw(st.sampled_from(["name", "value", "value", "form"]))
    name = draw(st.sampled_from(_PARAM_NAMES_BAD)) if how == "name" else draw(st.sampled_from(names))
    value = draw(st.sampled_from(NASTY_NUMBER_TEXTS)) if how == "value" else "1"
    form = draw(st.sampled_from(_ASSIGNMENT_FORMS)) if how == "form" else "{n}={v}"
    return form.format(n=name, v=value)


#: Option values that must be refused, by option.
_BAD_VALUES = {
    "--samples": ("0", "-1", "1.5", "abc", "", "nan", "1e12", "10000000", "100000000", "1e308", "9" * 400),
    "--seed": ("-1", "1.5", "18446744073709551616", "1e3", "abc", "", "nan", "inf", "9" * 5000),
    "--top": ("0", "-1", "2.5", "1e9", "x", "", "1e300", "nan"),
    "--g": NASTY_NUMBER_TEXTS,
    "--profile": ("cubic", "", "QUINTIC"),
    "--segment-time": ("0", "-1", "1e-12", "nan", "1e12", "1,2,3,4,5", "", "1;2", "1e-300"),
    "--dt": ("0", "-0.1", "nan", "1e-12", "1e-5", "1e300", "10", "", "inf"),
    "--accel-fraction": ("0", "0.6", "nan", "-0.1", "1e-300", "", "0.50000001"),
    "-o": ("occupied", "occupied/x", ""),
    "--save": ("W.txt", "missing/W.json", "occupied", "", "W.JSON.bak", ".json"),
    "--poses": ("0", "-1", "2.5", "abc", "1000001", "1e3", "", "nan"),
    "--noise": ("1001", "-1", "nan", "inf", "1e-320", "", "1e300"),
    "--noise-deg": ("91", "-1", "nan", "", "1e300"),
}


def _vector_option(option: str) -> bool:
    return option in ("--q", "--qd", "--qdd", "--dq", "--base-frame", "--target", "--payload", "--wrench")


@st.composite
def _bad_value(draw, option: str, name: str, value: str) -> str:
    facts = builtin_facts(name)
    names = facts["parameters"] + facts["errors"]
    if option in ("--param", "--tol", "--sigma"):
        return draw(bad_assignment(names if option == "--param" else _tolerance_names(name)))
    if _vector_option(option):
        length = {"--base-frame": 6, "--target": 3, "--payload": 4, "--wrench": 6}.get(option, facts["n"])
        return draw(
            st.one_of(
                vector_text(length).filter(lambda v: v != value),
                st.sampled_from(["", ",", "1;2", "[1, 2]", "a,b", "1,,2", "\n", "-", " "]),
                st.builds(
                    lambda k, bad: _replace_item(value, k, bad), st.integers(0, 20), st.sampled_from(NASTY_NUMBER_TEXTS)
                ),
            )
        )
    if option == "--waypoints":
        return draw(
            st.one_of(
                st.sampled_from(["", ";", "1,2;3,4", value + ";;x", value.split(";")[0], "0;0"]),
                st.builds(
                    lambda k, bad: _replace_item(value, k, bad), st.integers(0, 40), st.sampled_from(NASTY_NUMBER_TEXTS)
                ),
            )
        )
    return draw(st.sampled_from(_BAD_VALUES[option]))


def _replace_item(text: str, k: int, new: str) -> str:
    """``text`` with its k-th number (mod the count) replaced by ``new``."""
    spans = [m.span() for m in re.finditer(r"[^,;]+", text)]
    if not spans:
        return new
    start, end = spans[k % len(spans)]
    return text[:start] + new + text[end:]


def _tolerance_names(name: str) -> list[str]:
    facts = builtin_facts(name)
    return [f"dq{i}" for i in range(1, facts["n"] + 1)] + facts["errors"]


@st.composite
def _options(draw, name: str, command: str) -> list[list[str]]:
    """Plausible option groups for ``command`` on the built-in robot ``name``."""
    facts = builtin_facts(name)
    n = facts["n"]
    names = facts["parameters"] + facts["errors"]
    groups: list[list[str]] = []

    def sometimes(k: int = 2) -> bool:
        return draw(st.integers(0, k - 1)) == 0

    if command in ("analyze", "sensitivity", "tolerance", "compensate", "dynamics"):
        if command == "compensate" or sometimes():
            groups.append(["--q", draw(q_text(name))])
    if command in ("analyze", "sensitivity", "tolerance", "dynamics"):
        for option, scale in (("--qd", 300.0), ("--qdd", 1000.0)):
            if sometimes(3):
                groups.append([option, ",".join(draw(_small_texts(scale)) for _ in range(n))])
    if command != "show" and sometimes(3):
        groups.append(["--dq", ",".join(draw(_small_texts(0.1)) for _ in range(n))])
    for _ in range(draw(st.integers(0, 2))):
        groups.append(["--param", draw(good_assignment(names))])
    if command in ("analyze", "sensitivity", "tolerance", "trajectory"):
        if sometimes(4):
            groups.append(["--gravity"])
        if sometimes(5):
            groups.append(["--g", draw(st.sampled_from(["9806.65", "0", "-9806.65", "1e3", "1e12"]))])
    if command in ("analyze", "sensitivity", "tolerance", "trajectory", "compensate") and not sometimes(4):
        groups.append(["--format", "json"])
    if command in ("analyze", "dynamics") and sometimes(4):
        groups.append(["--save", draw(st.sampled_from(["W.json", "W.mat"]))])
    if command == "dynamics":
        if sometimes(3):
            groups.append(["--g", draw(st.sampled_from(["9.80665", "0", "-9.81", "1e3", "1e9"]))])
        if sometimes(3):
            payloads = ["2,0,0,50", "0.5,10,-5,100", "1e-3,0,0,0", "40,1e3,0,0"]
            groups.append(["--payload", draw(st.sampled_from(payloads))])
        if sometimes(3):
            groups.append(["--wrench", draw(st.sampled_from(["0,0,-50,0,0,0", "10,0,0,0,1,0", "0,0,0,0,0,0"]))])
        if sometimes(3):
            groups.append(["--terms"])
        if sometimes():
            groups.append(["--format", "json"])
    if command in ("sensitivity", "trajectory") and sometimes(3):
        groups.append(["--top", draw(st.sampled_from(["1", "3", "100"]))])
    if command in ("sensitivity", "tolerance") and sometimes(4 if name == "puma-560" else 12):
        groups.append(["--dynamics"])  # the joint torques (refused for a robot without inertial data)
        if sometimes(3):
            groups.append(["--payload", draw(st.sampled_from(["2,0,0,50", "0.5,10,-5,100"]))])
    if command == "tolerance":
        groups.append(["--samples", draw(st.sampled_from(["1", "2", "10", "200"]))])
        if sometimes():
            groups.append(["--seed", draw(st.sampled_from(["0", "1", "42", "18446744073709551615"]))])
        chosen = draw(
            st.lists(
                st.sampled_from(_tolerance_names(name)),
                min_size=0 if facts["tolerances"] else 1,
                max_size=3,
                unique=True,
            )
        )
        for error in chosen:
            option = draw(st.sampled_from(["--tol", "--sigma"]))
            groups.append([option, f"{error}={draw(st.integers(1, 500)) / 1000:g}"])
        groups.append(["--quiet"])
    if command == "trajectory":
        count = draw(st.integers(1, 3))
        points = [draw(q_text(name)) for _ in range(count)]
        if count == 1 or draw(st.booleans()):
            points.insert(0, ",".join("0" if lo <= 0 <= hi else f"{lo:g}" for lo, hi in facts["limits"]))
        groups.append(["--waypoints", draw(st.sampled_from(["; ", ";", " ; "])).join(points)])
        if sometimes():
            groups.append(["--profile", draw(st.sampled_from(["quintic", "trapezoidal"]))])
        if sometimes():
            segments = len(points) - 1
            groups.append(
                [
                    "--segment-time",
                    ",".join(
                        draw(st.sampled_from(["1", "0.5", "2"])) for _ in range(draw(st.sampled_from([1, segments])))
                    ),
                ]
            )
        groups.append(["--dt", draw(st.sampled_from(["0.1", "0.25", "0.05", "0.5", "0.02"]))])
        if sometimes(3):
            groups.append(["--accel-fraction", draw(st.sampled_from(["0.25", "0.5", "0.3333", "0.01"]))])
        groups.append(["-o", draw(st.sampled_from(["out", "out/sub", "."]))])
    if command == "simulate-measurements":
        if sometimes(4):
            poses = [draw(q_text(name)) for _ in range(draw(st.integers(1, 4)))]
            groups.append(["--at", "poses.csv:" + ";".join(poses)])  # the file is written from this
        else:
            groups.append(["--poses", draw(st.sampled_from(["1", "3", "20"]))])
        if sometimes():
            groups.append(["--seed", draw(st.sampled_from(["0", "1", "42"]))])
        if sometimes():
            groups.append(["--noise", draw(st.sampled_from(["0", "0.01", "1"]))])
        if sometimes(3):
            groups.append(["--pose"])
            if sometimes():
                groups.append(["--noise-deg", draw(st.sampled_from(["0", "0.01", "1"]))])
        if sometimes(4):
            frame = [draw(_small_texts(2000.0)) for _ in range(3)] + [draw(_small_texts(180.0)) for _ in range(3)]
            groups.append(["--base-frame", ",".join(frame)])
        if sometimes(4):
            groups.append(["--target", ",".join(draw(_small_texts(100.0)) for _ in range(3))])
        if sometimes():
            groups.append(["-o", draw(st.sampled_from(["m.csv", "sub.csv"]))])
    return groups


#: The commands of :func:`option_cases` (trajectory, the slow one, has its own test).
OPTION_COMMANDS = ("analyze", "sensitivity", "tolerance", "compensate", "simulate-measurements", "dynamics")

#: Options each command takes (a perturbation may add one that the draw left out).
_COMMAND_OPTIONS = {
    "analyze": ("--q", "--qd", "--qdd", "--dq", "--param", "--g", "--save"),
    "sensitivity": ("--q", "--qd", "--qdd", "--dq", "--param", "--g", "--top"),
    "tolerance": ("--q", "--qd", "--qdd", "--dq", "--param", "--g", "--samples", "--seed", "--tol", "--sigma"),
    "trajectory": (
        "--waypoints",
        "--profile",
        "--segment-time",
        "--dt",
        "--accel-fraction",
        "--dq",
        "--param",
        "--top",
        "-o",
    ),
    "compensate": ("--q", "--dq", "--param"),
    "dynamics": ("--q", "--qd", "--qdd", "--dq", "--param", "--g", "--payload", "--wrench", "--save"),
    "simulate-measurements": (
        "--poses",
        "--seed",
        "--noise",
        "--noise-deg",
        "--base-frame",
        "--target",
        "--dq",
        "--param",
        "-o",
    ),
}
_DEFAULTS = {"--q": "0", "--waypoints": "0;0", "--base-frame": "0,0,0,0,0,0", "--target": "0,0,0"}


@st.composite
def option_cases(draw, commands: tuple[str, ...] = OPTION_COMMANDS) -> CliCase:
    """A built-in robot and plausible options for one of ``commands`` (analysis or
    calibration commands), as they are (exit 0 expected) or with one option's value perturbed."""
    name = draw(st.sampled_from(list(BUILTINS)))
    n = builtin_facts(name)["n"]
    command = draw(st.sampled_from(commands))
    if command == "dynamics" and draw(st.integers(0, 3)) > 0:
        name = "puma-560"  # the built-in robot with inertial data (the others: one line, exit 2)
    groups = draw(_options(name, command))
    note = "plausible"
    if draw(st.booleans()):
        option = draw(st.sampled_from(_COMMAND_OPTIONS[command]))
        places = [k for k, g in enumerate(groups) if g[0] == option]
        if not places:
            groups.append([option, _DEFAULTS.get(option, "1")])
            places = [len(groups) - 1]
        k = draw(st.sampled_from(places))
        groups[k][1] = draw(_bad_value(option, name, groups[k][1]))
        note = f"bad {option}: {_cut(groups[k][1], 60)!r}"
    argv = [command, name]
    files = [("occupied", b"a file, not a folder\n")]
    for group in groups:
        if group[0] == "--at":
            rows = group[1].split(":", 1)[1].split(";")
            header = ",".join(f"q{i}" for i in range(1, n + 1))
            files.append(("poses.csv", ("\n".join([header, *rows]) + "\n").encode()))
            group = ["--at", "poses.csv"]
        argv += group
    return CliCase("options", tuple(argv), tuple(files), f"{name}, {note}")


def _format(draw) -> list[str]:
    return ["--format", "json"] if draw(st.integers(0, 3)) > 0 else []


# ------------------------------------------------------------------ CSV files

_CELL_EDITS = (
    "",
    " ",
    "nan",
    "inf",
    "-inf",
    "1e300",
    "1e13",
    "1e-320",
    "\uff11",
    "1" * 10000,
    "x",
    '"1"',
    "1;2",
    "0x10",
)


@st.composite
def _trajectory_rows(draw, name: str) -> tuple[list[str], list[list[str]], str]:
    facts = builtin_facts(name)
    n = facts["n"]
    header = ["t"] + [f"q{i}" for i in range(1, n + 1)]
    groups = draw(st.sampled_from([(), ("qd",), ("qd", "qdd"), ("qdd",)]))
    for group in groups:
        header += [f"{group}{i}" for i in range(1, n + 1)]
    count = draw(st.integers(2, 30))
    dt = draw(st.sampled_from([0.01, 0.1, 0.5, 1e-6]))
    rows = []
    for k in range(count):
        row = [repr(k * dt)]
        for lo, hi in facts["limits"]:
            lo, hi = max(lo, -180), min(hi, 180)
            lo, hi = lo + (hi - lo) / 10, hi - (hi - lo) / 10  # off the limits (compensation needs room)
            row.append(f"{lo + (hi - lo) * draw(st.integers(0, 100)) / 100:.6g}")
        row += [repr(draw(st.integers(-500, 500)) / 10) for _ in range(len(header) - 1 - n)]
        rows.append(row)
    return (
        header,
        rows,
        f"{count} rows, columns {','.join(header[: n + 1])}{' + ' + '+'.join(groups) if groups else ''}",
    )


@st.composite
def _csv_edit(draw, header: list[str], rows: list[list[str]]) -> tuple[list[str], list[list[str]], str]:
    header, rows = list(header), [list(r) for r in rows]
    kind = draw(
        st.sampled_from(
            [
                "cell",
                "cell",
                "drop column",
                "extra column",
                "rename column",
                "duplicate column",
                "t order",
                "row length",
                "one row",
                "no rows",
                "header spaces",
            ]
        )
    )
    if kind == "cell" and rows:
        k, j = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, len(header) - 1))
        rows[k][j] = draw(st.sampled_from(_CELL_EDITS))
        return header, rows, f"cell ({k + 1}, {header[j]}) = {_cut(rows[k][j], 20)!r}"
    if kind == "drop column":
        j = draw(st.integers(0, len(header) - 1))
        name = header.pop(j)
        for row in rows:
            row.pop(j)
        return header, rows, f"column {name} dropped"
    if kind == "extra column":
        name = draw(st.sampled_from(["q99", "extra", "", "T", "q0", "sigma", "rx"]))
        header.append(name)
        for row in rows:
            row.append("1")
        return header, rows, f"extra column {name!r}"
    if kind == "rename column":
        j = draw(st.integers(0, len(header) - 1))
        old, header[j] = (
            header[j],
            draw(st.sampled_from([header[j].upper(), header[j] + " ", "\ufeff" + header[j], "Q1"])),
        )
        return header, rows, f"column {old} renamed {header[j]!r}"
    if kind == "duplicate column":
        j = draw(st.integers(0, len(header) - 1))
        header.append(header[j])
        for row in rows:
            row.append(row[j])
        return header, rows, f"column {header[j]} twice"
    if kind == "t order" and "t" in header and len(rows) >= 2:
        j = header.index("t")
        how = draw(st.sampled_from(["swap", "repeat", "reverse", "huge", "tiny steps"]))
        if how == "swap":
            rows[0][j], rows[1][j] = rows[1][j], rows[0][j]
        elif how == "repeat":
            rows[1][j] = rows[0][j]
        elif how == "reverse":
            for k, row in enumerate(rows):
                row[j] = repr(-k * 0.1)
        elif how == "huge":
            for k, row in enumerate(rows):
                row[j] = repr(1e11 + k * 1e10)
        else:
            for k, row in enumerate(rows):
                row[j] = repr(k * 1e-12)
        return header, rows, f"t: {how}"
    if kind == "row length" and rows:
        k = draw(st.integers(0, len(rows) - 1))
        rows[k] = rows[k][:-1] if draw(st.booleans()) else [*rows[k], "0"]
        return header, rows, f"row {k + 1} of {len(rows[k])} cells"
    if kind == "one row":
        return header, rows[:1], "one row"
    if kind == "no rows":
        return header, [], "no rows"
    return [f"  {h} " for h in header], rows, "spaces around the names"


def _csv_bytes(draw, header: list[str], rows: list[list[str]]) -> tuple[bytes, str]:
    text = "\n".join(",".join(r) for r in [header, *rows]) + "\n"
    encoding = draw(st.sampled_from(["plain"] * 6 + ["BOM", "CRLF", "blank lines", "latin-1", "empty"]))
    if encoding == "BOM":
        return ("\ufeff" + text).encode(), "with a BOM"
    if encoding == "CRLF":
        return text.replace("\n", "\r\n").encode(), "CRLF"
    if encoding == "blank lines":
        return ("\n\n" + text.replace("\n", "\n\n")).encode(), "blank lines"
    if encoding == "latin-1":
        return text.encode() + "# caf\u00e9\n".encode("latin-1"), "a latin-1 byte"
    if encoding == "empty":
        return b"", "an empty file"
    return text.encode(), ""


@functools.cache
def _measurements_text(name: str, pose: bool) -> str:
    """Simulated measurements of ``name`` (seeded, 24 poses), as simulate-measurements writes them."""
    case = CliCase(
        "setup",
        (
            "simulate-measurements",
            name,
            "--poses",
            "24",
            "--seed",
            "3",
            "--noise",
            "0.01",
            *(["--pose"] if pose else []),
        ),
    )
    outcome = run_case(case)
    if outcome.status != 0:
        raise RuntimeError(f"simulate-measurements failed: {outcome.err or outcome.exception}")
    return outcome.out


@st.composite
def csv_cases(draw) -> CliCase:
    """A trajectory CSV for trajectory/compensate --csv, or a measurement CSV for calibrate."""
    kind = draw(st.sampled_from(["trajectory", "compensate", "calibrate", "calibrate"]))
    name = draw(st.sampled_from([FANUC, "adept-cobra-s600"]))
    edited = draw(st.booleans())
    if kind in ("trajectory", "compensate"):
        header, rows, note = draw(_trajectory_rows(name))
    else:
        lines = [
            line.split(",") for line in _measurements_text(name, draw(st.integers(0, 3)) == 0).splitlines() if line
        ]
        header, rows = lines[0], lines[1:]
        how = draw(st.sampled_from(["all", "all", "few", "same pose", "sigma"]))
        if how == "few":
            rows = rows[: draw(st.integers(1, 5))]
        elif how == "same pose":
            rows = [rows[0]] * len(rows)
        elif how == "sigma":
            header = [*header, "sigma"]
            rows = [[*r, draw(st.sampled_from(["0.01", "1", "0", "-1", "1e-300", "1e12"]))] for r in rows]
        note = f"{len(rows)} measurements ({how})"
    if edited:
        header, rows, edit = draw(_csv_edit(header, rows))
        note += f"; {edit}"
    content, how = _csv_bytes(draw, header, rows)
    note += f"; {how}" if how else ""
    if kind == "trajectory":
        argv = ["trajectory", name, "--csv", "data.csv", "-o", "out"]
    elif kind == "compensate":
        argv = ["compensate", name, "--csv", "data.csv"]
        if draw(st.booleans()):
            argv += ["-o", "compensated.csv"]
    else:
        argv = ["calibrate", name, "data.csv"]
        extra = draw(st.sampled_from(["", "", "holdout", "validate", "loss", "prior", "output", "save", "frames"]))
        if extra == "holdout":
            argv += ["--holdout", draw(st.sampled_from(["0.2", "0.5", "0", "0.99", "1", "-0.1", "nan"]))]
        elif extra == "validate":
            argv += ["--validate", "data.csv"]
        elif extra == "loss":
            argv += ["--loss", draw(st.sampled_from(["huber", "soft_l1", "cauchy"]))]
            argv += ["--f-scale", draw(st.sampled_from(["0.1", "1", "0", "-1", "1e-300", "nan"]))]
        elif extra == "prior":
            argv.append("--prior")
        elif extra == "output":
            argv += ["-o", draw(st.sampled_from(["cal.toml", "cal.txt"]))]
        elif extra == "save":
            argv += ["--save", draw(st.sampled_from(["res.json", "res.txt"]))]
        elif extra == "frames":
            argv += ["--target", draw(vector_text(3)), "--base-frame", draw(vector_text(6))]
    argv += _format(draw)
    return CliCase("csv", tuple(argv), (("data.csv", content),), f"{name}: {note}")


# ------------------------------------------------------------------ workspaces


@functools.cache
def saved_workspace(suffix: str) -> bytes:
    """A real workspace saved by ``analyze --save W<suffix>`` for the FANUC."""
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / f"W{suffix}"
        with contextlib.redirect_stdout(io.StringIO()):
            status = main(["analyze", FANUC, "--save", str(target)])
        if status != 0:
            raise RuntimeError(f"analyze --save {target.name} failed")
        return target.read_bytes()


_JSON_BOMBS = (
    "NaN",
    "Infinity",
    "-Infinity",
    "1e999",
    "-1e999",
    "1" * 5000,
    "1e-400",
    "[" * 100_000 + "]" * 100_000,
    "[" * 1000 + "]" * 1000,
    '"' + "(" * 400 + "q1" + ")" * 400 + '"',
    '"9**9**9**9"',
    '"' + "q1+" * 20000 + 'q1"',
    "null",
    "{}",
    "[]",
    '"\\ud800"',
    "true",
    "[1, 2]",
    "[[1, 2, 3], [4, 5]]",
)


@st.composite
def workspace_cases(draw) -> CliCase:
    """A saved workspace with one byte- or text-level mutation, for ``kinerr show``."""
    suffix = draw(st.sampled_from([".json", ".json", ".json", ".mat"]))
    content = saved_workspace(suffix)
    if suffix == ".mat":
        kind = draw(st.sampled_from(["truncate", "flip bytes", "zero block", "json text", "none"]))
        if kind == "truncate":
            k = draw(st.integers(0, len(content)))
            content, note = content[:k], f"truncated at {k} of {len(content)}"
        elif kind == "flip bytes":
            data = bytearray(content)
            places = draw(st.lists(st.integers(0, len(data) - 1), min_size=1, max_size=8))
            for k in places:
                data[k] ^= draw(st.integers(1, 255))
            content, note = bytes(data), f"bytes changed at {places}"
        elif kind == "zero block":
            k = draw(st.integers(0, len(content)))
            content, note = content[:k] + b"\0" * 512 + content[k + 512 :], f"512 zero bytes at {k}"
        elif kind == "json text":
            content, note = saved_workspace(".json"), "JSON text in a .mat file"
        else:
            note = "unchanged"
    else:
        text = content.decode()
        kind = draw(
            st.sampled_from(["value", "value", "value", "truncate", "BOM", "bad UTF-8", "duplicate key", "ragged"])
        )
        if kind == "value":
            spans = [m.span() for m in re.finditer(r'-?\d+(\.\d+)?([eE][-+]?\d+)?|"(?:[^"\\]|\\.)*"', text)]
            start, end = draw(st.sampled_from(spans))
            bomb = draw(st.sampled_from(_JSON_BOMBS))
            text, note = (
                text[:start] + bomb + text[end:],
                f"{_cut(content.decode()[start:end], 30)!r} -> {_cut(bomb, 30)!r}",
            )
            content = text.encode("utf-8", "surrogatepass")
        elif kind == "truncate":
            k = draw(st.integers(0, len(content)))
            content, note = content[:k], f"truncated at {k} of {len(content)}"
        elif kind == "BOM":
            content, note = b"\xef\xbb\xbf" + content, "a UTF-8 byte-order mark first"
        elif kind == "bad UTF-8":
            k = draw(st.integers(0, len(content)))
            content, note = content[:k] + b"\xc3\x28" + content[k:], f"invalid UTF-8 at {k}"
        elif kind == "duplicate key":
            content, note = content.replace(b"{", b'{"robot": 1, ', 1), "a duplicate key 'robot'"
        else:
            vectors = [m.span() for m in re.finditer(r"\[\s*-?\d[^\[\]]*\]", text)]
            start, end = draw(st.sampled_from(vectors))
            inner = text[start + 1 : end - 1].rsplit(",", 1)[0]
            content, note = (text[:start] + "[" + inner + "]" + text[end:]).encode(), f"ragged vector at {start}"
    argv = ["show", f"W{suffix}"]
    if draw(st.integers(0, 3)) == 0:
        argv.append("--equations")
    return CliCase("workspace", tuple(argv), ((f"W{suffix}", content),), f"{suffix}: {note}")


__all__ = [
    "BUILTINS",
    "EXPRESSION_BOMBS",
    "MEMORY_LIMIT",
    "NASTY_NUMBER_TEXTS",
    "TIME_BOUND",
    "CliCase",
    "Outcome",
    "csv_cases",
    "error_names",
    "failure_class",
    "option_cases",
    "robot_data",
    "robot_file_cases",
    "run_case",
    "saved_workspace",
    "toml_text",
    "toml_value",
    "vector_text",
    "violations",
    "workspace_cases",
]
