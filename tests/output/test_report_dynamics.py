"""The HTML report's dynamics section: present, with the numbers of
analyze_dynamics and trajectory_torques, for a robot with inertial data
(puma-560); absent, without an error, for one without (fanuc-lr-mate-200id)."""

from __future__ import annotations

import base64
import json
import re
from dataclasses import replace
from html.parser import HTMLParser

import numpy as np
import pytest

from kinerr.analysis import Profile, waypoint_trajectory
from kinerr.analysis.trajectory import trajectory_torques
from kinerr.cli import main
from kinerr.numeric import analyze_dynamics, example_inputs
from kinerr.output import make_report, report_html
from kinerr.robot import load_robot
from kinerr.symbolic import derive_dynamics, derive_model

DT = "0.05"


class _Section(HTMLParser):
    """The rows (cell texts) of every table, and the images, in one ``<section id=...>``."""

    def __init__(self, section: str):
        super().__init__()
        self.section, self.depth = section, 0
        self.tables, self.images, self._cell = [], [], None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            if self.depth or attrs.get("id") == self.section:
                self.depth += 1
            return
        if not self.depth:
            return
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "img":
            self.images.append(attrs)

    def handle_endtag(self, tag):
        if tag == "section" and self.depth:
            self.depth -= 1
        elif tag in ("td", "th") and self._cell is not None and self.depth:
            self.tables[-1][-1].append(self._cell)
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def section(text: str, name: str) -> _Section:
    parser = _Section(name)
    parser.feed(text)
    return parser


def run_report(tmp_path, capsys, robot: str, *extra):
    out = tmp_path / f"{robot}.html"
    argv = ["report", robot, "-o", str(out), "--equations", "full", "--samples", "200", "--dt", DT]
    status = main([*argv, *extra, "--format", "json"])
    printed, err = capsys.readouterr()
    assert status == 0
    assert re.fullmatch(rf"wrote {re.escape(str(out))} \(HTML report, [0-9.]+ [kM]B\)\n", err), err  # JSON on stdout
    return out.read_text("utf-8"), json.loads(printed)


def test_puma_report_has_the_torques(tmp_path, capsys):
    robot = load_robot("puma-560")
    text, summary = run_report(tmp_path, capsys, "puma-560")
    assert '<a href="#dynamics">Dynamics</a>' in text
    assert text.index('id="trajectory"') < text.index('id="dynamics"')
    s = section(text, "dynamics")
    model = derive_dynamics(robot)
    inputs = example_inputs(robot)
    expected = analyze_dynamics(model, inputs)
    # at the example: one row per joint, as analyze_dynamics gives them
    header, *rows = s.tables[0]
    assert header == ["joint", "unit", "tau nominal", "tau real", "delta tau"]
    assert len(rows) == robot.n
    for i, row in enumerate(rows):
        assert row[:2] == [str(i + 1), "N m"]
        assert row[2] == f"{expected.nominal['tau'][i]:.6f}"
        assert row[3] == f"{expected.real['tau'][i]:.6f}"
        assert float(row[4]) == pytest.approx(expected.delta["tau"][i], rel=1e-5, abs=1e-300)
    assert abs(float(rows[1][4])) > 1e-3  # the example errors move tau2 (about 0.013 N m)
    # along the report's default trajectory: zero pose -> example -> zero pose, quintic, 1 s each
    trajectory = waypoint_trajectory(
        [[0.0] * robot.n, list(inputs.q), [0.0] * robot.n], Profile.QUINTIC, [1.0], float(DT)
    )
    torques = trajectory_torques(model, trajectory, inputs)
    header, *rows = s.tables[1]
    assert header[:5] == ["joint", "unit", "max |tau nominal|", "at t (s)", "max |delta tau|"]
    for i, row in enumerate(rows):
        assert float(row[2]) == pytest.approx(np.abs(torques.nominal[:, i]).max(), rel=1e-5, abs=1e-12)
        assert float(row[4]) == pytest.approx(np.abs(torques.delta[:, i]).max(), rel=1e-5, abs=1e-300)
    (image,) = s.images
    assert image["id"] == "plot-torques"
    assert base64.b64decode(image["src"].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    # the printed summary holds the same numbers
    np.testing.assert_allclose(summary["dynamics"]["real"]["tau"], expected.real["tau"], rtol=1e-13)
    np.testing.assert_allclose(summary["dynamics"]["delta"]["tau"], expected.delta["tau"], rtol=1e-12, atol=1e-15)
    assert summary["dynamics"]["inputs"]["g"] == pytest.approx(9.80665)
    assert summary["dynamics"]["trajectory"]["2"]["max_abs_delta_tau"] == pytest.approx(
        np.abs(torques.delta[:, 1]).max(), rel=1e-12
    )


def test_fanuc_report_has_no_dynamics_section(tmp_path, capsys):
    text, summary = run_report(tmp_path, capsys, "fanuc-lr-mate-200id")
    assert 'id="dynamics"' not in text
    assert "#dynamics" not in text
    assert "plot-torques" not in text
    assert "dynamics" not in summary
    assert 'id="trajectory"' in text  # the rest of the report is there


@pytest.mark.slow
def test_report_without_trajectory_and_with_other_gravity():
    """make_report: the section at the example only when there is no trajectory;
    the report's gravity (mm/s^2) is the torques' gravity."""
    robot = load_robot("puma-560")
    model = derive_model(robot)  # without gravity: the dynamics derives its own
    inputs = replace(example_inputs(robot), g=0.0)
    report = make_report(model, inputs, None, 10, 0, None, equation_form="full")
    assert report.torques is None
    assert "torques" not in report.plots
    expected = analyze_dynamics(derive_dynamics(robot), inputs)
    np.testing.assert_array_equal(report.dynamics.real["tau"], expected.real["tau"])
    s = section(report_html(report), "dynamics")
    assert len(s.tables) == 1
    assert s.images == []
    text = report_html(report)
    assert re.search(r"gravity 0 m/s² along −z of \{0\}", text)
    # the gravity is used: joint 2 holds about 32 N m less without it (41.97 N m at 9.80665 m/s^2)
    with_gravity = analyze_dynamics(derive_dynamics(robot), example_inputs(robot))
    assert with_gravity.real["tau"][1] - report.dynamics.real["tau"][1] > 20.0


@pytest.mark.slow
def test_report_shows_the_recursive_forms_and_their_operation_counts(tmp_path, capsys):
    """The report's recursive form section: the kinematic recursion and, for a
    robot with inertial data, the torques', with the counts `derive --form
    recursive` gives (the same function), and the recursion's text."""
    from kinerr.display import recursive_form

    robot = load_robot("puma-560")
    text, summary = run_report(tmp_path, capsys, "puma-560")
    assert '<a href="#recursive">Recursive form</a>' in text
    assert text.index('id="example"') < text.index('id="equations"') < text.index('id="recursive"')
    s = section(text, "recursive")
    header, *rows = s.tables[0]
    assert header[:4] == ["model", "assignments", "multiplications", "additions"]
    expected = [recursive_form(derive_model(robot)), recursive_form(derive_dynamics(robot))]
    assert len(rows) == 2
    for row, form in zip(rows, expected):
        assert row[1:] == [
            f"{len(form.assignments):,}",
            f"{form.operations.multiplications:,}",
            f"{form.operations.additions:,}",
            f"{form.closed_operations.multiplications:,}",
            f"{form.closed_operations.additions:,}",
        ]
        # the recursion needs far fewer operations than the closed form written out
        assert form.operations.multiplications * 10 < form.closed_operations.multiplications
    assert [r["assignments"] for r in summary["recursive_form"]] == [len(f.assignments) for f in expected]
    assert summary["recursive_form"][1]["quantities"] == ["tau"]
    # the recursion as MathML: tau_2 = ..., w_2x = ... (its variables' subscripts)
    assert "<msub><mi>&#964;</mi><mi>2</mi></msub><mo>=</mo>" in text
    assert "<msub><mi>&#969;</mi><mi>2x</mi></msub><mo>=</mo>" in text
    fanuc, _ = run_report(tmp_path, capsys, "fanuc-lr-mate-200id")
    (only,) = section(fanuc, "recursive").tables[0][1:]
    assert only[0].startswith("end effector")
