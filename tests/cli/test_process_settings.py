"""The CLI's process settings (kinerr.cli._process): glibc's malloc thresholds fixed, unless the
user's environment sets a MALLOC_ tunable."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from kinerr.cli import _process

GLIBC = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"


@pytest.mark.skipif(not GLIBC, reason="glibc's mallopt only")
def test_thresholds_are_set_on_glibc(monkeypatch):
    for name in [n for n in list(os.environ) if n.startswith("MALLOC_")]:
        monkeypatch.delenv(name)
    assert _process.keep_freed_memory() is True


def test_a_malloc_tunable_of_the_user_is_left_alone(monkeypatch):
    monkeypatch.setenv("MALLOC_ARENA_MAX", "2")
    assert _process.keep_freed_memory() is False


@pytest.mark.skipif(not GLIBC, reason="glibc's mallopt only")
def test_a_command_runs_with_the_setting():
    """The setting is made after the parse and before NumPy: a command still works, --version too."""
    run = [sys.executable, "-m", "kinerr"]
    out = subprocess.run([*run, "analyze", "--format", "json"], capture_output=True, text=True, check=True)
    assert '"delta"' in out.stdout
    assert subprocess.run([*run, "--version"], capture_output=True, text=True, check=True).stdout.startswith("kinerr")
