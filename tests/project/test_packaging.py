"""The project's metadata agrees with itself: one version, one licence.

The version's one source is ``kinerr/_version.py``; ``pyproject.toml`` reads
it from there (``dynamic``), and the citation file and the changelog must name
the same. The wheel itself is built, installed and run by ``.ci/run``.
"""

from __future__ import annotations

import re
import tomllib

import pytest
import yaml
from helpers import ROOT

import kinerr
from kinerr.cli import main

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))


def test_version_has_one_source():
    assert PYPROJECT["project"]["dynamic"] == ["version"]
    assert "version" not in PYPROJECT["project"]
    attr = PYPROJECT["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    module, name = attr.rsplit(".", 1)
    assert getattr(__import__(module, fromlist=[name]), name) == kinerr.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", kinerr.__version__)


def test_kinerr_version_prints_it(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"kinerr {kinerr.__version__}"


def test_citation_file_names_the_version_and_licence():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text("utf-8"))
    assert cff["cff-version"] == "1.2.0"
    for key in ("message", "title", "authors", "version", "license", "abstract"):
        assert cff.get(key), f"CITATION.cff: {key} is missing"
    assert str(cff["version"]) == kinerr.__version__
    assert cff["license"] == PYPROJECT["project"]["license"] == "MIT"
    assert all("name" in a or "family-names" in a for a in cff["authors"])


def test_licence_file_matches_pyproject():
    assert PYPROJECT["project"]["license-files"] == ["LICENSE"]
    assert (ROOT / "LICENSE").read_text("utf-8").startswith("MIT License\n")


def test_changelog_has_the_released_version():
    releases = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text("utf-8"), re.M)
    assert releases[0] == "Unreleased"
    assert kinerr.__version__ in releases


def test_built_in_robot_files_and_the_kernel_template_are_package_data():
    data = PYPROJECT["tool"]["setuptools"]["package-data"]
    assert data == {"kinerr.numeric": ["*.c.in"], "kinerr.robot.builtin": ["*.toml"]}
    files = sorted(p.stem for p in (ROOT / "kinerr" / "robot" / "builtin").glob("*.toml"))
    assert files == list(kinerr.builtin_robot_names())
    assert [p.name for p in (ROOT / "kinerr" / "numeric").glob("*.c.in")] == ["kernel.c.in"]
