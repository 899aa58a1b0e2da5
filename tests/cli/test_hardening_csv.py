"""CSV input and big files (issue 11, items 1, 4 and 10).

Every CSV reader (trajectory ``--csv``, ``compensate --csv``, measurement files,
``simulate-measurements --at`` poses) goes through one streamed reader
(:mod:`kinerr.analysis.csvdata`): a byte-order mark is accepted, a cell over the
``csv`` module's 128 KiB field limit is one message naming the file, the line and
the column, every number is finite and within 1e12, trajectory times increase by
at least ``MIN_TIME``, and the number of rows is bounded while reading. The
streamed (block by block) reading gives the same numbers and messages as one
row at a time. Also: the ``.mat`` file's expressions are the JSON workspace's
texts (SymEngine's printer, not SymPy's), ``kinerr show`` reads a workspace
without converting it to SymPy, and the trajectory's CSV output is the same in
pieces as in one text. (Speed is measured in benchmarks/big_files.py, not here.)
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
import symengine as se

import kinerr.analysis.csvdata as csvdata
import kinerr.analysis.trajectory.csv_io as trajectory_csv
import kinerr.analysis.trajectory.evaluation as trajectory_evaluation
import kinerr.analysis.trajectory.results_io as trajectory_results
import kinerr.analysis.trajectory.spline as trajectory_spline
import kinerr.limits
from kinerr.analysis import (
    Profile,
    contributions_csv,
    contributions_csv_blocks,
    evaluate_trajectory,
    read_joint_samples,
    read_trajectory_csv,
    results_csv,
    results_csv_blocks,
    spline_derivatives,
    trajectory_from_csv_text,
    waypoint_trajectory,
)
from kinerr.analysis.calibration import read_measurements, read_poses
from kinerr.analysis.csvdata import MAX_CELL_CHARS, csv_text, numeric_table, read_numeric_table
from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.limits import MIN_TIME
from kinerr.numeric import example_inputs
from kinerr.output import load_workspace, matlab_text
from kinerr.robot import load_robot, number_from_text, parse_printed_expression
from kinerr.symbolic import QUANTITIES, derive_model

FANUC = "fanuc-lr-mate-100ib"
HEADER = "t,q1,q2,q3,q4,q5\n"
POSES_HEADER = "q1,q2,q3,q4,q5\n"
MEASUREMENT_HEADER = "q1,q2,q3,q4,q5,x,y,z\n"
LONG = "1" * (MAX_CELL_CHARS + 10)  # a number, but a cell over the field limit


def _rows(count: int, dt: float = 0.01) -> str:
    """``count`` valid rows of a smooth FANUC trajectory."""
    return "".join(
        f"{k * dt!r},{10 * np.sin(k / 7):.6f},{5 * np.cos(k / 5):.6f},{k / 100:.4f},2,{-3 + k / 50:.4f}\n"
        for k in range(count)
    )


def _write(path, text: str):
    path.write_text(text)
    return path


def _fails(capsys, argv, *parts):
    """Exit 2 with one line ``kinerr: error: ...`` holding every one of ``parts``."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert status == 2, (out, err)
    assert err.startswith("kinerr: error: "), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    for part in parts:
        assert part in err, err
    return err


# ------------------------------------------------------------------ the byte-order mark


def test_a_byte_order_mark_is_accepted_by_every_csv_reader(tmp_path, capsys):
    robot = load_robot(FANUC)
    bom = "\ufeff"
    trajectory = tmp_path / "bom.csv"
    trajectory.write_text(bom + HEADER + _rows(8), encoding="utf-8")
    assert main(["trajectory", "--csv", str(trajectory), "-o", str(tmp_path / "out"), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == 8
    assert main(["compensate", "--csv", str(trajectory), "--format", "json"]) == 0
    capsys.readouterr()
    t, q = read_joint_samples(trajectory, 5)
    assert t[1] == 0.01
    assert q.shape == (8, 5)
    assert len(read_trajectory_csv(trajectory, 5)) == 8
    assert trajectory_from_csv_text(bom + HEADER + _rows(8), 5).q.shape == (8, 5)
    poses = tmp_path / "poses.csv"
    poses.write_text(bom + POSES_HEADER + "1,2,3,4,5\n6,7,8,9,10\n", encoding="utf-8")
    np.testing.assert_array_equal(read_poses(poses, robot), [[1, 2, 3, 4, 5], [6, 7, 8, 9, 10]])
    measured = tmp_path / "measured.csv"
    assert main(["simulate-measurements", FANUC, "--at", str(poses), "--seed", "1", "-o", str(measured)]) == 0
    capsys.readouterr()
    text = measured.read_text("utf-8")
    assert not text.startswith(bom)
    measured.write_text(bom + text, encoding="utf-8")
    assert len(read_measurements(measured, robot)) == 2


# ------------------------------------------------------------------ cells over the field limit


@pytest.mark.parametrize(
    ("content", "where"),
    [
        (HEADER + _rows(3) + f"0.5,1,{LONG},3,4,5\n", "line 5, column q2: a cell of more than 131,072 characters"),
        (HEADER + _rows(3) + f'0.5,1,2,"{LONG}",4,5\n', "line 5, column q3: a cell of more than 131,072 characters"),
        (HEADER.replace("q5", LONG), "line 1, column 6: a cell of more than 131,072 characters"),
    ],
)
def test_a_cell_over_the_field_limit_names_file_line_and_column(tmp_path, capsys, content, where):
    path = tmp_path / "long.csv"
    path.write_text(content)
    _fails(capsys, ["trajectory", "--csv", path, "-o", tmp_path / "out"], f"{path}, {where}")
    assert not (tmp_path / "out").exists()
    with pytest.raises(KinerrError, match="a cell of more than 131,072 characters"):
        read_trajectory_csv(path, 5)
    with pytest.raises(KinerrError, match=f"<text>, {where}"):
        trajectory_from_csv_text(content, 5, "<text>")


def test_a_long_cell_in_the_other_csv_readers(tmp_path, capsys):
    robot = load_robot(FANUC)
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "1,2,3,4,5\n" + f"1,2,3,{LONG},5\n")
    message = f"{poses}, line 3, column q4: a cell of more than 131,072 characters"
    _fails(capsys, ["simulate-measurements", FANUC, "--at", poses, "-o", tmp_path / "m.csv"], message)
    with pytest.raises(KinerrError, match="line 3, column q4: a cell of more than"):
        read_poses(poses, robot)
    measured = tmp_path / "measured.csv"
    measured.write_text(MEASUREMENT_HEADER + f"1,2,3,4,5,6,7,{LONG}\n")
    _fails(capsys, ["calibrate", FANUC, measured, "-o", tmp_path / "c.toml"], f"{measured}, line 2, column z:")
    trajectory = tmp_path / "t.csv"
    trajectory.write_text(HEADER + _rows(4) + f"{LONG},1,2,3,4,5\n")
    _fails(capsys, ["compensate", "--csv", trajectory], f"{trajectory}, line 6, column t: a cell of more than")


# ------------------------------------------------------------------ numbers and times


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ("0.05,1,1e308,3,4,5", "line 7, column q2: 1e+308 is out of range (|value| <= 1e+12)"),
        ("0.05,1,2,3,4,-1.5e12", "line 7, column q5: -1.5e+12 is out of range (|value| <= 1e+12)"),
        ("1e13,1,2,3,4,5", "line 7, column t: 1e+13 is out of range (|value| <= 1e+12)"),
        ("0.05,1,2,inf,4,5", "line 7, column q3: 'inf' is not a finite number"),
        ("0.05,1,2,1e400,4,5", "line 7, column q3: '1e400' is not a finite number"),
        ("0.05,nan,2,3,4,5", "line 7, column q1: 'nan' is not a finite number"),
        ("0.05,1,\u0663,3,4,5", "line 7, column q2: '\u0663' is not a number (write digits as ASCII 0-9)"),
        ("0.05,1,2,3,0x10,5", "line 7, column q4: '0x10' is not a number"),
        ("0.05,1,2,3,4", "line 7: expected 6 cells, got 5"),
        ("0.04,1,2,3,4,5", "line 7: time 0.04 s is not after the previous row's 0.04 s (t must increase strictly)"),
        (
            "0.04000000000000001,1,2,3,4,5",
            "line 7: time 0.04000000000000001 s is only 6.93889e-18 s after the previous row's 0.04 s "
            "(column t: the time step must be at least 1e-09 s)",
        ),
    ],
)
def test_every_number_is_checked_where_it_enters(tmp_path, capsys, row, message):
    content = HEADER + _rows(5) + row + "\n" + "9,1,2,3,4,5\n"  # and a good row after the bad one
    path = tmp_path / "bad.csv"
    path.write_text(content)
    _fails(capsys, ["trajectory", "--csv", path, "-o", tmp_path / "out"], f"{path}, {message}")
    with pytest.raises(KinerrError) as caught:
        trajectory_from_csv_text(content, 5, "bad.csv")
    assert str(caught.value).startswith(f"bad.csv, {message}")


def test_a_time_step_of_1e_300_is_refused_and_min_time_is_accepted(tmp_path, capsys):
    path = tmp_path / "dt.csv"
    path.write_text(HEADER + "0,0,0,0,0,0\n1e-300,1,1,1,1,1\n1,2,2,2,2,2\n2,3,3,3,3,3\n")
    _fails(capsys, ["trajectory", "--csv", path, "-o", tmp_path / "out"], "line 3: time 1e-300 s", "1e-09 s")
    times = [0.0, MIN_TIME, 3 * MIN_TIME, 5 * MIN_TIME, 7 * MIN_TIME]  # the first step exactly MIN_TIME
    ok = HEADER + "".join(f"{t!r},{k},{k},{k},{k},{k}\n" for k, t in enumerate(times))
    tr = trajectory_from_csv_text(ok, 5)
    assert np.all(np.isfinite(tr.qd))
    assert np.all(np.isfinite(tr.qdd))


def test_the_other_readers_check_the_numbers(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "1,2,3,4,5\n1,2,1e308,4,5\n")
    _fails(
        capsys,
        ["simulate-measurements", FANUC, "--at", poses, "-o", tmp_path / "m.csv"],
        f"{poses}, line 3, column q3: 1e+308 is out of range",
    )
    measured = tmp_path / "measured.csv"
    measured.write_text(MEASUREMENT_HEADER + "1,2,3,4,5,6,7,8\n" + "1,2,3,4,5,6,-1e13,8\n")
    _fails(
        capsys, ["calibrate", FANUC, measured, "-o", tmp_path / "c.toml"], "line 3, column y: -1e+13 is out of range"
    )
    trajectory = tmp_path / "t.csv"
    trajectory.write_text(HEADER + _rows(4) + "0.3,1,2,3,4,1e300\n")
    _fails(capsys, ["compensate", "--csv", trajectory], f"{trajectory}, line 6, column q5: 1e+300 is out of range")


def test_bad_utf8_is_one_message(tmp_path, capsys):
    path = tmp_path / "latin1.csv"
    path.write_bytes((HEADER + _rows(4)).encode() + b"0.5,\xe9,1,1,1,1\n")
    _fails(capsys, ["trajectory", "--csv", path, "-o", tmp_path / "out"], f"cannot read trajectory file '{path}'")


# ------------------------------------------------------------------ streaming


NASTY_CELLS = [
    "1",
    " 2.5 ",
    "+3",
    "-0",
    ".5",
    "5.",
    "1e5",
    "1E-5",
    "1_0",
    "1e-400",
    "1e12",
    "-1e12",
    "1.0000000001e12",
    "nan",
    "-inf",
    "Infinity",
    "0x10",
    "",
    " ",
    "\u0663",
    "\u22121",
    "1\u00a0",
    "1,5",
    "abc",
]


@pytest.mark.parametrize("cell", NASTY_CELLS)
def test_the_block_reader_accepts_exactly_what_number_from_text_accepts(cell, monkeypatch):
    try:
        expected = number_from_text(cell, "f.csv, line 3, column b")
    except KinerrError as exc:
        expected = str(exc)
    text = "a,b\n" + "1,2\n" + f"3,{cell}\n" + "4,5\n"
    if "," in cell:
        text = text.replace(f"3,{cell}", f'3,"{cell}"')
    for block in (1, 2, 4096):
        monkeypatch.setattr(csvdata, "BLOCK_ROWS", block)
        try:
            _, data, _ = numeric_table(text, "f.csv", {"a", "b"}, "a, b")
            got = data[1, 1]
        except KinerrError as exc:
            got = str(exc)
        assert got == expected or (isinstance(expected, float) and got == pytest.approx(expected, abs=0)), (
            block,
            got,
            expected,
        )


def test_blocks_give_the_same_numbers_and_lines(tmp_path, monkeypatch):
    # an empty line, a blank row, a quoted cell over two lines, spaces, a CRLF row, a blank line
    text = HEADER + _rows(6) + "\n,,,,,\n" + '0.5,"1\n",2,3,4,5\n' + "0.6, 1 ,2,3,4,5\r\n" + "  \n" + "0.7,1,2,3,4,5\n"
    path = tmp_path / "mixed.csv"
    path.write_text(text, newline="")
    allowed = {"t", "q1", "q2", "q3", "q4", "q5"}
    reference = numeric_table(text, "x", allowed, "-")
    assert reference[2].tolist() == [2, 3, 4, 5, 6, 7, 11, 12, 14]  # a record's line: where it ends
    np.testing.assert_array_equal(reference[1][6], [0.5, 1, 2, 3, 4, 5])
    for block in (1, 2, 3, 7):
        monkeypatch.setattr(csvdata, "BLOCK_ROWS", block)
        for names, data, lines in (numeric_table(text, "x", allowed, "-"), read_numeric_table(path, "f", allowed, "-")):
            assert names == reference[0]
            np.testing.assert_array_equal(data, reference[1])
            np.testing.assert_array_equal(lines, reference[2])
    bad = text + "0.8,1,2,3,x,5\n"
    for block in (1, 4, 4096):
        monkeypatch.setattr(csvdata, "BLOCK_ROWS", block)
        with pytest.raises(KinerrError, match=r"^b\.csv, line 15, column q4: 'x' is not a number$"):
            numeric_table(bad, "b.csv", allowed, "-")


def test_the_row_limit_is_checked_while_reading(tmp_path, capsys, monkeypatch):
    assert trajectory_csv.MAX_CSV_ROWS == csvdata.MAX_CSV_ROWS == kinerr.limits.MAX_TRAJECTORY_SAMPLES == 10_000_000
    path = tmp_path / "many.csv"
    path.write_text(HEADER + _rows(8) + "9,x,0,0,0,0\n")  # a bad cell after the limit: never parsed
    monkeypatch.setattr(trajectory_csv, "MAX_CSV_ROWS", 5)
    monkeypatch.setattr(csvdata, "BLOCK_ROWS", 2)
    message = f"{path}, line 7: more than 5 rows of data, the most kinerr reads from a CSV file"
    _fails(capsys, ["trajectory", "--csv", path, "-o", tmp_path / "out"], message)
    _fails(capsys, ["compensate", "--csv", path], message)
    monkeypatch.setattr(csvdata, "MAX_CSV_ROWS", 1)
    poses = tmp_path / "poses.csv"
    poses.write_text(POSES_HEADER + "1,2,3,4,5\n1,2,3,4,5\n")
    with pytest.raises(KinerrError, match="line 3: more than 1 rows of data"):
        read_poses(poses, load_robot(FANUC))
    monkeypatch.setattr(trajectory_csv, "MAX_CSV_ROWS", 8)
    assert len(read_trajectory_csv(_write(path, HEADER + _rows(8)), 5)) == 8  # at the limit: read


# ------------------------------------------------------------------ spline, evaluation and CSV output


def _thomas_on_rows(sub, diag, sup, rhs):
    """The Thomas algorithm as kinerr had it, on NumPy rows (the reference)."""
    size = len(diag)
    c = np.empty(size)
    d = np.empty_like(rhs)
    c[0] = sup[0] / diag[0]
    d[0] = rhs[0] / diag[0]
    for i in range(1, size):
        denom = diag[i] - sub[i] * c[i - 1]
        c[i] = sup[i] / denom if i < size - 1 else 0.0
        d[i] = (rhs[i] - sub[i] * d[i - 1]) / denom
    x = np.empty_like(rhs)
    x[-1] = d[-1]
    for i in range(size - 2, -1, -1):
        x[i] = d[i] - c[i] * x[i + 1]
    return x


def test_the_spline_solver_gives_the_same_numbers_as_before():
    rng = np.random.default_rng(4)
    for size in (2, 3, 10, 2000):
        sub, sup = rng.uniform(0, 1, size), rng.uniform(0, 1, size)
        diag = 2 + sub + sup
        rhs = rng.normal(size=(size, 3))
        np.testing.assert_array_equal(
            trajectory_spline._thomas(sub, diag, sup, rhs), _thomas_on_rows(sub, diag, sup, rhs)
        )
    t = np.cumsum(rng.uniform(0.01, 0.1, 50))
    qd, qdd = spline_derivatives(t, np.column_stack([t**3, t**2 - t]))
    np.testing.assert_allclose(qd, np.column_stack([3 * t**2, 2 * t - 1]), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(qdd, np.column_stack([6 * t, 2 + 0 * t]), rtol=1e-7, atol=1e-7)


def _reference_csv(header, columns, digits=None):
    """CSV text as kinerr wrote it before the block writer: csv.writer, one row at a time."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in np.column_stack(columns):
        writer.writerow([repr(float(x)) if digits is None else f"{x:.{digits}g}" for x in row])
    return out.getvalue()


def test_the_output_csv_is_the_same_in_blocks(monkeypatch):
    robot = load_robot(FANUC)
    tr = waypoint_trajectory([[0] * 5, [40, 20, -30, 10, 50]], Profile.TRAPEZOIDAL, 1.0, 0.01)
    model = derive_model(robot)
    whole = evaluate_trajectory(model, tr, example_inputs(robot))
    monkeypatch.setattr(trajectory_evaluation, "CHUNK", 7)  # evaluation in chunks of 7 samples
    chunked = evaluate_trajectory(model, tr, example_inputs(robot))
    for table in ("nominal", "real", "delta", "contributions"):
        for name, value in getattr(whole, table).items():
            np.testing.assert_array_equal(getattr(chunked, table)[name], value)
    monkeypatch.setattr(csvdata, "BLOCK_ROWS", 8)
    text = results_csv(whole)
    assert "".join(results_csv_blocks(whole)) == text
    assert "".join(contributions_csv_blocks(whole)) == contributions_csv(whole)
    header, columns = trajectory_results._results_table(whole)
    assert text == _reference_csv(header, columns, 12)
    rows = list(csv.reader(io.StringIO(text)))
    assert len(rows) == len(tr) + 1 == 102
    values = np.array([[1.5, -0.0, 1e-300, 123456789.123456789], [np.pi, -np.e, 1e12, 2.0**-1074]])
    for digits in (None, 12, 3):
        assert csv_text(["a", "b", "c", "d"], list(values.T), digits) == _reference_csv(
            ["a", "b", "c", "d"], list(values.T), digits
        )


# ------------------------------------------------------------------ .mat files and kinerr show


def test_mat_expressions_are_the_json_texts(tmp_path, capsys):
    json_path, mat_path = tmp_path / "w.json", tmp_path / "w.mat"
    for path in (json_path, mat_path):
        assert main(["derive", "--errors", "full", "--save", str(path)]) == 0
    capsys.readouterr()
    from scipy.io import loadmat

    saved = json.loads(json_path.read_text())["frame0"]
    data = loadmat(str(mat_path))
    short = {"position": "p", "rotation": "R", "v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}
    for name in QUANTITIES:
        texts = saved[name]
        flat = [t for row in texts for t in row] if name == "rotation" else texts
        cells = [str(c[0]) for c in data[f"{short[name]}_60_sym"].reshape(-1)]
        assert cells == [t.replace("**", "^") for t in flat]
    model = derive_model(load_robot(FANUC))
    expr = model.frame0["v_dot"][2]
    assert matlab_text(expr) == str(expr).replace("**", "^")
    assert matlab_text(parse_printed_expression("-(l1 + l2)**2/2")) == "(-1/2)*(l1 + l2)^2"
    assert isinstance(expr, se.Basic)


def test_show_reads_a_workspace_without_sympy(tmp_path, capsys, monkeypatch):
    import kinerr.output.workspace as workspace_module

    target = tmp_path / "w.json"
    assert main(["analyze", "--save", str(target)]) == 0
    capsys.readouterr()
    saved = json.loads(target.read_text())["frame0"]

    def no_sympy(expr):
        raise AssertionError("show converted an expression to SymPy")

    monkeypatch.setattr(workspace_module, "to_sympy", no_sympy)
    assert main(["show", "--equations", str(target)]) == 0
    out = capsys.readouterr().out
    for name in QUANTITIES:
        flat = [t for row in saved[name] for t in row] if name == "rotation" else saved[name]
        assert f"  {name}: {'3x3' if name == 'rotation' else '3x1'}, {sum(map(len, flat))} characters" in out
        for k, text in enumerate(flat):
            assert f"    {name}[{k}] = {text}\n" in out
    data = json.loads(target.read_text())
    data["frame0"]["position"][2] = "l1 +\n\t l2"  # any white space is read; printed on one line
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps(data))
    assert main(["show", "--equations", str(odd)]) == 0
    assert "    position[2] = l1 + l2\n" in capsys.readouterr().out
    monkeypatch.undo()
    light = load_workspace(target, keep_expressions=False)
    assert light.frame0_text["v"] == saved["v"]
    with pytest.raises(KinerrError, match="loaded without its expressions"):
        light.frame0["v"]
    ws = load_workspace(target)  # the SymPy matrices, converted when looked up
    model = derive_model(load_robot(FANUC))
    assert ws.frame0["v"].shape == (3, 1)
    assert str(ws.frame0_symengine["v"][1]) == saved["v"][1] == str(model.frame0["v"][1])
    assert ws.frame0["rotation"][0, 1].free_symbols == model.sympy("rotation")[0, 1].free_symbols
