"""One line, always (issue 11, item 7): messages with newlines or control characters in names
and paths stay on one line, and names from robot files are drawn as plain text in plots."""

from helpers import ROOT

from kinerr.cli import main, one_line

FANUC_TOML = (ROOT / "kinerr" / "robot" / "builtin" / "fanuc-lr-mate-100ib.toml").read_text()


def test_one_line_escapes_what_would_break_the_line():
    assert one_line("a\nb\r\tc\x1b[31md\u2028e") == "a\\nb\\r\\tc\\x1b[31md\\u2028e"
    assert one_line("σ1 = dq2 + q2 (mm)") == "σ1 = dq2 + q2 (mm)"


def test_a_path_with_a_newline_gives_one_line(tmp_path, capsys):
    path = tmp_path / "bad\nname\x1b.toml"
    path.write_text("name = [")
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("kinerr: error: ")
    assert "bad\\nname\\x1b.toml" in err


def test_a_title_that_is_bad_mathtext_is_drawn_as_text(tmp_path, capsys):
    robot = tmp_path / "r.toml"
    robot.write_text(FANUC_TOML.replace('title = "FANUC LR Mate 100iB"', 'title = "$\\\\frac{ \\\\foo $x^"'))
    assert "\\\\frac{" in robot.read_text()
    out = tmp_path / "out"
    status = main(["trajectory", str(robot), "--waypoints", "0,0,0,0,0;10,10,10,10,10", "--dt", "0.1", "-o", str(out)])
    assert status == 0, capsys.readouterr().err
    pngs = sorted(p.name for p in out.iterdir() if p.suffix == ".png")
    assert len(pngs) == 2
    for name in pngs:
        assert (out / name).read_bytes().startswith(b"\x89PNG")


CYCLE_URDF = """<robot name="cyc">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="c"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def _one_error_line(capsys, argv, message):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1, captured.err
    assert captured.err.startswith("kinerr: error: ")
    assert message in captured.err, captured.err


def test_a_urdf_joint_cycle_is_named_instead_of_followed_forever(tmp_path, capsys):
    urdf = tmp_path / "cycle.urdf"
    urdf.write_text(CYCLE_URDF)
    for extra in ([], ["--base", "a"], ["--base", "a", "--tip", "c"]):
        _one_error_line(
            capsys, ["import-urdf", str(urdf), *extra], "the joints form a cycle ('b' -> 'c' -> 'a' -> 'b')"
        )


def test_waypoint_sampling_is_bounded_before_allocation(tmp_path, capsys):
    out = tmp_path / "out"
    base = ["trajectory", "--waypoints", "0,0,0,0,0;1,1,1,1,1", "-o", str(out)]
    for extra in (["--dt", "1e-9"], ["--dt", "5e-324"], ["--segment-time", "1e12"]):
        _one_error_line(capsys, [*base, *extra], "samples; give a larger time step (--dt) or shorter segments")
    assert not out.exists()
