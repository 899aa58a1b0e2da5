"""The documentation site's generated pages agree with the code, without building the site.

The generators of ``docs/_ext/kinerr_docs.py`` are run directly: the robot file
reference lists every key the reader accepts (and its defaults are the
reader's), the CLI page every subcommand, the robots page every built-in robot,
the API pages every public module, and the Getting started page shows what
``kinerr analyze`` prints. The limits table is built from every constant of
:mod:`kinerr.limits`. Every reference to the equations in the tree,
``docs/concepts.md#<anchor>``, names a heading the concepts page has. The full
build (``sphinx -W``, notebooks executed) runs in ``.ci/run``.
"""

from __future__ import annotations

import argparse
import inspect
import json
import re
import subprocess

import kinerr_docs  # docs/_ext, on sys.path through pythonpath in pyproject.toml
import pytest
from helpers import ROOT

from kinerr.cli import build_parser, main
from kinerr.robot import builtin_robot_names, dh, inertial, load_robot, robot_from_toml_text, schema

DOCS = ROOT / "docs"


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
        "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest -n auto",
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


# --------------------------------------------------------------------------
# References to the equations: docs/concepts.md#<anchor>

#: A reference to a section of the concepts page, from anywhere in the tree
#: (``docs/concepts.md#units`` in code, ``../concepts.md#units`` in a page's link).
CONCEPTS_REFERENCE = re.compile(r"concepts\.md#([A-Za-z0-9_-]+)")
_HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*#*[ \t]*$")
_FENCE = re.compile(r"^[ \t]*(`{3,}|~{3,}|:{3,})")


def heading_slug(title: str) -> str:
    """The anchor MyST (``myst_heading_anchors``) and GitHub give a heading:
    its text (code spans and link texts as shown), lowercase, every character
    but letters, digits, ``_``, ``-`` and spaces removed, spaces to ``-``."""
    text = re.sub(r"`([^`]*)`", r"\1", title)
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def heading_anchors(markdown: str, depth: int) -> set[str]:
    """The anchors of the headings of levels 1 to ``depth`` of a Markdown page
    (headings inside fenced blocks are not headings; a repeated slug gets
    ``-1``, ``-2``, ... as on GitHub and in MyST)."""
    anchors: set[str] = set()
    fence = None
    for line in markdown.splitlines():
        opened = _FENCE.match(line)
        if opened:
            mark = opened.group(1)
            if fence is None:
                fence = mark
            elif mark[0] == fence[0] and len(mark) >= len(fence):
                fence = None
            continue
        match = _HEADING.match(line)
        if fence is None and match and len(match.group(1)) <= depth:
            slug = base = heading_slug(match.group(2))
            k = 0
            while slug in anchors:
                k += 1
                slug = f"{base}-{k}"
            anchors.add(slug)
    return anchors


def _myst_anchor_depth() -> int:
    conf = (DOCS / "conf.py").read_text("utf-8")
    return int(re.search(r"^myst_heading_anchors\s*=\s*(\d+)", conf, re.M).group(1))


def _tree_text_files() -> dict[str, str]:
    """Every text file git knows in the checkout (tracked, or new and not
    ignored), by its path: the tree the references live in."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    out = {}
    for name in sorted(set(listed.decode("utf-8").split("\0")) - {""}):
        path = ROOT / name
        if not path.is_file():
            continue  # deleted in the work tree
        try:
            out[name] = path.read_text("utf-8")
        except UnicodeDecodeError:
            continue  # binary
    return out


def broken_concepts_references(files: dict[str, str], anchors: set[str]) -> list[str]:
    """``path:line: reference`` of every reference to the concepts page whose anchor is not in ``anchors``."""
    out = []
    for name, text in files.items():
        for number, line in enumerate(text.splitlines(), 1):
            for match in CONCEPTS_REFERENCE.finditer(line):
                if match.group(1) not in anchors:
                    out.append(f"{name}:{number}: {match.group(0)}")
    return out


@pytest.mark.parametrize(
    ("heading", "anchor"),
    [
        ("The inverse dynamic model (Newton-Euler)", "the-inverse-dynamic-model-newton-euler"),
        ("Calibration: the measurement model", "calibration-the-measurement-model"),
        ("Nominal, real and delta", "nominal-real-and-delta"),
        ("The reference robot: FANUC LR Mate 100iB", "the-reference-robot-fanuc-lr-mate-100ib"),
        ("The `[example]` table_data", "the-example-table_data"),
        ("See [Units](units.md) again", "see-units-again"),
    ],
)
def test_heading_slugs_are_myst_s_and_github_s(heading, anchor):
    assert heading_slug(heading) == anchor


def test_heading_anchors_skip_code_blocks_and_number_repeats():
    page = "# Top\n\n## Units\n\n```sh\n## not a heading\n```\n\n## Units\n\n#### Too deep\n"
    assert heading_anchors(page, 3) == {"top", "units", "units-1"}


#: The sections of the concepts page that code and tests cite (docs/concepts.md#frames and the others).
CITED_SECTIONS = (
    "frames",
    "units",
    "nominal-real-and-delta",
    "the-direct-geometric-model",
    "the-direct-kinematic-model",
    "the-inverse-dynamic-model-newton-euler",
    "the-reference-robot-fanuc-lr-mate-100ib",
    "the-compact-sigma-form",
    "calibration-the-measurement-model",
    "calibration-identifiability-and-the-fit",
    "compensation",
)


def test_every_reference_to_the_equations_names_a_section_of_the_concepts_page():
    anchors = heading_anchors((DOCS / "concepts.md").read_text("utf-8"), _myst_anchor_depth())
    assert set(CITED_SECTIONS) <= anchors, sorted(set(CITED_SECTIONS) - anchors)
    files = _tree_text_files()
    assert "docs/concepts.md" in files
    assert "kinerr/limits.py" in files
    references = sum(len(CONCEPTS_REFERENCE.findall(text)) for text in files.values())
    assert references >= 20  # the scan sees the tree's references
    broken = broken_concepts_references(files, anchors)
    assert not broken, "references to headings docs/concepts.md does not have:\n" + "\n".join(broken)


def test_a_reference_to_a_missing_section_is_reported():
    anchors = {"units", "frames"}
    files = {"a.py": "x = 1  # docs/concepts" + ".md#units\n\n# see docs/concepts" + ".md#unit-s\n"}
    assert broken_concepts_references(files, anchors) == ["a.py:3: concepts" + ".md#unit-s"]


def test_no_file_of_the_tree_points_to_the_old_specification():
    """The equations live in docs/concepts.md; nothing cites the external file they came from."""
    old = "SPEC" + ".md"
    mentions = [name for name, text in _tree_text_files().items() if old in text]
    assert not mentions, f"{old} is mentioned in: {', '.join(mentions)}"


# --------------------------------------------------------------------------
# The limits table


def _limit_spellings(value) -> set[str]:
    """The ways the limits table may write a constant's value."""
    if isinstance(value, int):
        out = {str(value), f"{value:,}"}
        if value % 2**20 == 0:
            out.add(f"{value // 2**20} MiB")
        bits = value.bit_length()
        if value == 2**bits - 1:
            out.add(f"2\\*\\*{bits} - 1")
        return out
    mantissa, exponent = f"{value:e}".split("e")
    return {f"{value:g}", f"{mantissa.rstrip('0').rstrip('.')}e{int(exponent)}"}


def _written_in(value, table: str) -> bool:
    """Whether ``table`` writes ``value`` as a number of its own (not a part of a longer one)."""
    return any(re.search(rf"(?<![\w.,]){re.escape(s)}(?![\w]|[.,]\d)", table) for s in _limit_spellings(value))


def test_the_limits_table_is_built_from_every_limit_of_kinerr_limits(monkeypatch):
    import kinerr.limits as limits

    constants = {
        name: value
        for name, value in vars(limits).items()
        if name.isupper() and not name.startswith("_") and isinstance(value, (int, float))
    }
    assert {"MAX_MAGNITUDE", "MAX_SEED", "MIN_TIME", "MAX_JOINTS", "MAX_CSV_BYTES"} <= set(constants)
    table = kinerr_docs.limits_table()
    assert table.startswith("| input | limit |\n|---|---|\n")
    missing = [f"{name} = {value!r}" for name, value in constants.items() if not _written_in(value, table)]
    assert not missing, f"limits missing from the table: {missing}"
    monkeypatch.setattr(limits, "MAX_JOINTS", 123)
    assert "| joints | 123 |" in kinerr_docs.limits_table()


def test_the_limits_page_includes_the_generated_table():
    page = (DOCS / "topics" / "limits.md").read_text("utf-8")
    assert "```{include} ../_generated/fragments/limits.md\n```" in page
    assert "| input | limit |" not in page  # no hand-written copy beside it
    assert '"limits.md", limits_table()' in inspect.getsource(kinerr_docs.generate)
