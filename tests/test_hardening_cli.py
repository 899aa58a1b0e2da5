"""One line, always (issue 11, item 7): messages with newlines or control characters in names
and paths stay on one line, and names from robot files are drawn as plain text in plots."""

from pathlib import Path

from kinerr.cli import main, one_line

FANUC_TOML = (Path(__file__).parent.parent / "kinerr" / "robot" / "builtin" / "fanuc-lr-mate-100ib.toml").read_text()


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
