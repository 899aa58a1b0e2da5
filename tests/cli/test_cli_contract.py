"""Property-based tests of the command-line contract (issue 11, item 8).

Every generated command (robot files, option vectors, trajectory options, CSV
files, saved workspaces: tests/helpers/cli_strategies.py) must keep the contract of
``kinerr.cli.main``: exit 0 with finite output (on stderr at most
``kinerr: note:`` lines), or exit 2 with exactly one ``kinerr: error:`` line,
nothing on stdout, no traceback and the folder left as it was; no exception
escapes, no warning is printed, and each command answers within
``cli_strategies.TIME_BOUND`` (30 s). Each example
runs in a fresh temporary folder, in a forked child on Linux (killed at the
time bound, memory capped), see tests/helpers/cli_strategies.py.

Profiles (Hypothesis settings registered here, applied to these tests only):

* ``kinerr-cli-ci`` (the default): derandomized, so CI runs the same examples
  with a fixed seed on every run; :data:`CI_EXAMPLES` examples per test (a few
  hundred in all); no shrinking, so a failure is reported at once (each case
  carries a note saying what was generated or mutated).
* ``kinerr-cli-thorough``: random seeds, ten times the examples, shrinking on
  (slow when a command hits the time bound: each shrinking step may take 30 s),
  and ``derive`` also on robot files with the ``full`` and ``dh`` error models
  or mutated to 12 or more joints.
  By hand::

      KINERR_CLI_PROFILE=thorough .venv/bin/python -m pytest tests/cli/test_cli_contract.py --hypothesis-show-statistics

``KINERR_CLI_EXAMPLES=N`` sets the number of examples of every test in either
profile. ``--hypothesis-show-statistics`` shows the outcome counts of each test
as events (``exit 0``, ``exit 2``, ``exit 2: analyze``, ...);
``KINERR_CLI_SUMMARY=FILE`` also writes them (and each test's run time) as
JSON (under ``pytest -n``, the parts of every worker together), and ``pytest -s``
prints them. ``KINERR_CONTRACT_IN_PROCESS=1`` runs the
commands in the test process instead of forked children (a SIGALRM then
interrupts Python code at the time bound, not a long C call).
"""

import fcntl
import json
import os
import time
from collections import Counter

import pytest
from helpers.cli_strategies import (
    csv_cases,
    failure_class,
    option_cases,
    robot_file_cases,
    run_case,
    violations,
    workspace_cases,
)
from hypothesis import HealthCheck, Phase, event, given, settings

#: Examples per test in the CI profile (the thorough profile runs ten times as many).
CI_EXAMPLES = {"robot files": 100, "options": 120, "trajectory options": 20, "csv files": 60, "workspaces": 40}

settings.register_profile(
    "kinerr-cli-ci",
    derandomize=True,
    database=None,
    deadline=None,
    phases=(Phase.explicit, Phase.generate),
    suppress_health_check=list(HealthCheck),
    print_blob=False,
)
settings.register_profile(
    "kinerr-cli-thorough", derandomize=False, database=None, deadline=None, suppress_health_check=list(HealthCheck)
)
PROFILE = "kinerr-cli-" + os.environ.get("KINERR_CLI_PROFILE", "ci")
#: Whether robot files include the slow derive cases (see cli_strategies.robot_file_cases).
SLOW = PROFILE == "kinerr-cli-thorough"


def contract_settings(test: str) -> settings:
    """The profile's settings with the test's number of examples."""
    examples = CI_EXAMPLES[test] * (10 if PROFILE == "kinerr-cli-thorough" else 1)
    if os.environ.get("KINERR_CLI_EXAMPLES"):
        examples = int(os.environ["KINERR_CLI_EXAMPLES"])
    return settings(settings.get_profile(PROFILE), max_examples=examples)


#: Outcome counts of each test: {test: Counter({"exit 0": .., "exit 2": .., "failed": ..})}.
OUTCOMES: dict = {}
#: The failing cases seen (counted once).
FAILED: set = set()
#: Seconds from each test's first example to the end of its last one: {test: [start, end]}.
TIMES: dict = {}


@pytest.fixture(scope="module", autouse=True)
def _summary():
    """Print (``pytest -s``) and write (``KINERR_CLI_SUMMARY``) the outcome counts after the module."""
    yield
    summary = {
        test: {**counts, "examples": sum(counts.values()), "seconds": round(TIMES[test][1] - TIMES[test][0], 1)}
        for test, counts in OUTCOMES.items()
    }
    print(f"\nCLI contract ({PROFILE}):")
    for test, row in summary.items():
        print(
            f"  {test}: {row['examples']} examples, {row['exit 0']} exit 0, {row['exit 2']} exit 2,"
            f" {row['failed']} failed, {row['seconds']} s"
        )
    if os.environ.get("KINERR_CLI_SUMMARY"):
        write_summary(os.environ["KINERR_CLI_SUMMARY"], summary)


def write_summary(path: str, summary: dict) -> None:
    """Write the summary as JSON; under ``pytest -n`` each worker adds the tests it
    ran to what the other workers of the same run wrote (the file locked meanwhile)."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    with open(path, "a+", encoding="utf-8") as out:
        fcntl.flock(out, fcntl.LOCK_EX)
        out.seek(0)
        try:
            before = json.loads(out.read())
        except ValueError:
            before = {}
        tests = dict(before.get("tests", {})) if run and before.get("run") == run else {}
        tests.update(summary)
        out.seek(0)
        out.truncate()
        json.dump({"profile": PROFILE, **({"run": run} if run else {}), "tests": tests}, out, indent=1)


def check_contract(test: str, case) -> None:
    """Run the case, count its outcome (also as a Hypothesis event), and assert the contract."""
    counts = OUTCOMES.setdefault(test, Counter({"exit 0": 0, "exit 2": 0, "failed": 0}))
    TIMES.setdefault(test, [time.monotonic(), 0.0])
    outcome = run_case(case)
    found = violations(outcome)
    label = "failed" if found else f"exit {outcome.status}"
    if not (found and case in FAILED):  # Hypothesis runs a failing example once more to report it
        counts[label] += 1
    if found:
        FAILED.add(case)
    TIMES[test][1] = time.monotonic()
    event(label)
    event(f"{label}: {case.command}")
    assert not found, (
        f"the CLI contract is broken ({failure_class(outcome, found)}):\n  - "
        + "\n  - ".join(found)
        + f"\n{case.describe()}\nstdout: {outcome.out[:1000]!r}\nstderr: {outcome.err[:2000]!r}"
        + (f"\n{outcome.exception}" if outcome.exception else "")
    )


@contract_settings("robot files")
@given(robot_file_cases(slow=SLOW))
@pytest.mark.slow
def test_robot_files_keep_the_cli_contract(case):
    check_contract("robot files", case)


@contract_settings("options")
@given(option_cases())
@pytest.mark.slow
def test_option_vectors_keep_the_cli_contract(case):
    check_contract("options", case)


@contract_settings("trajectory options")
@given(option_cases(commands=("trajectory",)))
@pytest.mark.slow
def test_trajectory_option_vectors_keep_the_cli_contract(case):
    check_contract("trajectory options", case)


@contract_settings("csv files")
@given(csv_cases())
@pytest.mark.slow
def test_csv_files_keep_the_cli_contract(case):
    check_contract("csv files", case)


@contract_settings("workspaces")
@given(workspace_cases())
def test_mutated_workspace_files_keep_the_cli_contract(case):
    check_contract("workspaces", case)
