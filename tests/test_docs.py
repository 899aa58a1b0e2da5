"""The documentation site's generated pages agree with the code, without building the site.

The generators of ``docs/_ext/kinerr_docs.py`` are run directly: the robot file
reference lists every key the reader accepts (and its defaults are the
reader's), the CLI page every subcommand, the robots page every built-in robot,
the API pages every public module, and the Getting started page shows what
``kinerr analyze`` prints. The full build (``sphinx -W``, notebooks executed)
runs in ``.ci/run``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))

import kinerr_docs  # noqa: E402

from kinerr.cli import build_parser, main  # noqa: E402
from kinerr.robot import builtin_robot_names, dh, inertial, load_robot, robot_from_toml_text, schema  # noqa: E402


def _documented_keys(reference: str) -> dict[str, set[str]]:
    """Section -> keys, read back from the generated Markdown."""
    out, section = {}, None
    for line in reference.splitlines():
        if line.startswith("### "):
            section = line[4:].strip("`")
            out[section] = set()
        elif line.startswith("| `") and section is not None:
            out[section].add(line.split("`")[1])
        elif line.startswith("| *") and section is not None:
            out[section].add(line.split("|")[1].strip())
    return out


def test_robot_file_reference_lists_every_key_the_reader_accepts():
    documented = _documented_keys(kinerr_docs.robot_file_reference())
    # the reader's key sets, named here independently of the generator's own mapping
    assert documented["top level"] == set(schema._TOP_KEYS)
    assert documented["[[joints]]"] == set(schema._JOINT_KEYS)
    assert documented["[[dh]] and [[modified_dh]] rows"] == set(dh._ROW_KEYS)
    assert documented["[joints.inertial], [dh.inertial], [modified_dh.inertial]"] == set(inertial.LINK_KEYS)
    assert documented["[payload]"] == set(inertial.PAYLOAD_KEYS)
    assert documented["[tool]"] == set(schema._TOOL_KEYS)
    assert documented["[example]"] == set(schema._EXAMPLE_KEYS)
    assert documented["[calibration]"] == set(schema._CALIBRATION_KEYS)
    # every table the top level names has its own section
    for table in ("parameters", "tool", "payload", "example", "tolerances", "calibration"):
        assert f"[{table}]" in documented


@pytest.mark.parametrize("change", ["missing", "extra"])
def test_a_key_out_of_step_with_the_schema_stops_the_build(monkeypatch, change):
    docs = {section: dict(keys) for section, keys in kinerr_docs.KEY_DOCS.items()}
    if change == "missing":
        del docs["[[joints]]"]["limits"]
        expected = r"\[\[joints\]\]: 'limits' is accepted by the schema but not documented"
    else:
        docs["[tool]"]["scale"] = ("mm", "1", "not a key of the reader")
        expected = r"\[tool\]: 'scale' is documented but not in the schema"
    monkeypatch.setattr(kinerr_docs, "KEY_DOCS", docs)
    with pytest.raises(ValueError, match=expected):
        kinerr_docs.robot_file_reference()


def test_the_documented_defaults_are_the_readers():
    """A file with only the required keys reads as the reference says it does."""
    robot = robot_from_toml_text(
        '[parameters]\nl1 = 100.0\n[[joints]]\ntype = "revolute"\naxis = "z"\n', "some/where/my-arm.toml"
    )
    defaults = kinerr_docs.KEY_DOCS
    assert robot.name == "my-arm"  # name: the file's name without .toml
    assert robot.title == robot.name  # title: name
    assert defaults["top level"]["errors"][1] == "`parameters`"
    assert robot.error_model == "parameters"
    joint = robot.joints[0]
    assert all(float(c) == 0 for c in joint.fixed.origin)
    assert all(float(c) == 0 for c in joint.fixed.rpy)
    assert joint.limits is None
    assert joint.inertial is None
    assert not robot.has_inertial_data
    assert all(float(c) == 0 for c in robot.tool.origin)
    assert all(float(c) == 0 for c in robot.tool.rpy)
    assert robot.example.q == robot.example.qd == robot.example.qdd == robot.example.dq == (0.0,)
    assert dict(robot.example.errors) == {"dl1": 0.0}
    assert robot.tolerances == ()
    assert robot.calibration is None
    assert robot.payload is None
    # a DH row's type defaults to revolute; a drive's Ia, fv, fc to 0
    row = robot_from_toml_text(
        "[[dh]]\ntheta = 0\nd = 0\na = 100\nalpha = 0\n"
        "[dh.inertial]\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [0.1, 0.1, 0.1, 0, 0, 0]\n",
        "row.toml",
    )
    assert row.joint_is_revolute() == (True,)
    drive = row.joints[0].drive
    assert float(drive.Ia) == float(drive.fv) == float(drive.fc) == 0.0
    for key in ("Ia", "fv", "fc"):
        assert defaults["[joints.inertial], [dh.inertial], [modified_dh.inertial]"][key][1] == "0"


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_the_cli_page_has_every_subcommand():
    commands = _subcommands(build_parser())
    assert len(commands) >= 17
    table = kinerr_docs.cli_table()
    for name in commands:
        assert f"| `kinerr {name}` |" in table
    page = (DOCS / "cli.md").read_text("utf-8")
    assert "```{include} _generated/fragments/cli-commands.md" in page
    assert re.search(r"\.\. argparse::\n\s+:module: kinerr_docs\n\s+:func: cli_parser\n\s+:prog: kinerr", page)


def test_the_rendered_parser_is_kinerr_s_parser_with_escaped_help():
    """The CLI reference shows the real parser: the same commands and options,
    and help texts that read as written once docutils has parsed them."""
    from docutils.core import publish_doctree

    original, shown = _subcommands(build_parser()), _subcommands(kinerr_docs.cli_parser())
    assert list(shown) == list(original)
    for name, parser in original.items():
        options = [a.option_strings for a in parser._actions]
        assert [a.option_strings for a in shown[name]._actions] == options
        for before, after in zip(parser._actions, shown[name]._actions):
            if before.help and before.help is not argparse.SUPPRESS and "%" not in before.help:
                text = publish_doctree(after.help, settings_overrides={"report_level": 5}).astext()
                assert " ".join(text.split()) == " ".join(before.help.split()), (name, before.option_strings)
    assert kinerr_docs._rst_text("|delta| of q_dot_1 * 2 `x`") == r"\|delta\| of q\_dot\_1 \* 2 \`x\`"


def test_the_robots_page_has_every_builtin_robot_and_its_sources():
    page = kinerr_docs.robots_page()
    names = builtin_robot_names()
    assert len(names) >= 7
    for name in names:
        robot = load_robot(name)
        summary = next(line for line in page.splitlines() if line.startswith(f"| `{name}` |"))
        assert robot.title in summary
        assert summary.rstrip(" |").endswith("yes" if robot.has_inertial_data else "no")
        assert f"`{robot.error_model}`" in summary
        text = (ROOT / "kinerr" / "robot" / "builtin" / f"{name}.toml").read_text("utf-8")
        first_comment = text.splitlines()[0].lstrip("# ")
        assert first_comment
        assert first_comment in page
        assert f'name = "{name}"' in page  # the whole file is shown


def test_the_api_pages_cover_every_public_module():
    import importlib
    import pkgutil

    import kinerr

    pages = {package: kinerr_docs.api_page(package, title) for package, title in kinerr_docs.API_PACKAGES}
    text = "\n".join(pages.values())
    for info in pkgutil.walk_packages(kinerr.__path__, "kinerr."):
        name = info.name
        if name.startswith("kinerr.cli") or any(part.startswith("_") for part in name.split(".")):
            continue
        importlib.import_module(name)
        assert f".. automodule:: {name}\n" in text, name
    toctree = (DOCS / "api.md").read_text("utf-8")
    for package, _ in kinerr_docs.API_PACKAGES:
        assert f"_generated/api/{package}\n" in toctree
    top = kinerr_docs.api_toplevel()
    for name in kinerr.__all__:
        assert f"kinerr.{name}" in top


def test_getting_started_shows_what_kinerr_analyze_prints(capsys):
    page = (DOCS / "getting-started.md").read_text("utf-8")
    shown = page.split("```text\n", 1)[1].split("```", 1)[0]
    assert main(["analyze"]) == 0
    assert capsys.readouterr().out == shown


def test_the_quick_start_commands_are_the_readme_s():
    page = (DOCS / "getting-started.md").read_text("utf-8")
    readme = (ROOT / "README.md").read_text("utf-8")
    commands = re.findall(r"```sh\n(python3 -m venv .*?)\n```", page)
    assert commands == [
        "python3 -m venv .venv && .venv/bin/pip install . && .venv/bin/kinerr analyze",
        "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest",
    ]
    for command in commands:
        assert f"```sh\n{command}\n```" in readme
    assert commands[1] in (ROOT / ".ci" / "run").read_text("utf-8")


def test_notebooks_are_copied_listed_and_removed_with_their_source(tmp_path, monkeypatch):
    examples = tmp_path / "examples"
    examples.mkdir()
    notebook = {"cells": [], "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    for stem in ("01-first", "02-second"):
        (examples / f"{stem}.ipynb").write_text(json.dumps(notebook), "utf-8")
    monkeypatch.setattr(kinerr_docs, "notebooks", lambda: sorted(examples.glob("*.ipynb")))
    docs = tmp_path / "docs"
    kinerr_docs.generate(docs)
    copies = docs / "_generated" / "examples"
    assert sorted(p.name for p in copies.glob("*.ipynb")) == ["01-first.ipynb", "02-second.ipynb"]
    toctree = (docs / "_generated" / "fragments" / "examples-toctree.md").read_text("utf-8")
    assert "_generated/examples/01-first\n_generated/examples/02-second\n" in toctree
    (examples / "02-second.ipynb").unlink()
    kinerr_docs.generate(docs)
    assert [p.name for p in copies.glob("*.ipynb")] == ["01-first.ipynb"]
    assert "02-second" not in (docs / "_generated" / "fragments" / "examples-toctree.md").read_text("utf-8")


def test_the_site_configuration_executes_the_notebooks_and_treats_warnings_as_errors():
    conf = (DOCS / "conf.py").read_text("utf-8")
    assert 'nb_execution_mode = "force"' in conf
    assert "nb_execution_raise_on_error = True" in conf
    ci = (ROOT / ".ci" / "run").read_text("utf-8")
    assert re.search(r"-m sphinx -W --keep-going -b html docs ", ci)


def test_the_picture_page_shows_a_picture_drawn_by_the_library():
    png = kinerr_docs.robot_picture_png()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    page = (DOCS / "topics" / "plot.md").read_text("utf-8")
    assert f"](../_generated/images/{kinerr_docs.PICTURE_ROBOT}.png)" in page
