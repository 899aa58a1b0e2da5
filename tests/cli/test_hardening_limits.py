"""Validate at the edge, once (issue 11, items 1 and 3): every number from the user is
checked finite and in range where it enters (kinerr.limits), and what the CLI prints
or saves is checked finite before anything is printed or saved."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.limits import MAX_MAGNITUDE, MAX_SEED, check_count, check_number, check_seed, check_time, require_finite
from kinerr.numeric import example_inputs, with_overrides
from kinerr.robot import load_robot, robot_from_toml_text

FANUC_TOML = (ROOT / "kinerr" / "robot" / "builtin" / "fanuc-lr-mate-100ib.toml").read_text()


def _fanuc_with(old: str, new: str) -> str:
    assert old in FANUC_TOML
    return FANUC_TOML.replace(old, new, 1)


def _one_error_line(capsys, argv, message):
    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    assert status == 2, captured
    assert captured.out == ""
    assert captured.err.count("\n") == 1, captured.err
    assert captured.err.startswith("kinerr: error: ")
    assert message in captured.err, captured.err
    return captured.err


# --- the shared checks -------------------------------------------------------------------


def test_check_number_admits_the_range_and_refuses_what_is_beyond():
    assert check_number(MAX_MAGNITUDE, "x") == MAX_MAGNITUDE
    assert check_number(-MAX_MAGNITUDE, "x") == -MAX_MAGNITUDE
    assert check_number(np.float32(2.5), "x") == 2.5
    assert check_number(7, "x") == 7.0
    for bad, rule in [
        (MAX_MAGNITUDE * 1.0000001, "out of range"),
        (-1e200, "out of range"),
        (math.inf, "not a finite number"),
        (math.nan, "not a finite number"),
        (10**400, "not a finite number"),
        (True, "not a number"),
        ("3", "not a number"),
        (None, "not a number"),
    ]:
        with pytest.raises(KinerrError, match=f"^--opt: .*{rule}"):
            check_number(bad, "--opt")
    with pytest.raises(KinerrError, match=r"out of range \(from 0 to 5\)"):
        check_number(6, "--x", low=0, high=5)


def test_counts_seeds_and_times():
    assert check_count(3.0, "--n", 1, 10) == 3
    with pytest.raises(KinerrError, match="not a whole number"):
        check_count(2.5, "--n", 1, 10)
    with pytest.raises(KinerrError, match=r"--n: 11 is out of range \(a whole number from 1 to 10\)"):
        check_count(11, "--n", 1, 10)
    assert check_seed(0) == 0
    assert check_seed(MAX_SEED) == MAX_SEED
    for bad in (-1, MAX_SEED + 1, 1.5, math.nan):
        with pytest.raises(KinerrError, match="--seed"):
            check_seed(bad)
    assert check_time(1e-9, "--dt") == 1e-9
    for bad in (0.0, 1e-10, -1.0, 5e-324, 1e13):
        with pytest.raises(KinerrError, match=r"--dt: .* out of range"):
            check_time(bad, "--dt")


def test_require_finite_names_the_first_bad_number():
    require_finite({"a": [1.0, 2.0], "b": {"c": np.zeros((2, 2))}, "name": "x", "n": None}, "the thing")
    cases = [
        ({"a": [1.0, math.nan]}, "a[1] = nan"),
        ({"a": {"b": np.array([[0.0, 1.0], [math.inf, 0.0]])}}, "a.b[1][0] = inf"),
        ([0.0, (1.0, -math.inf)], "[1][1] = -inf"),
        ({"z": complex(1, 1)}, "z = (1+1j)"),
        (math.nan, "the value = nan"),
    ]
    for data, where in cases:
        with pytest.raises(KinerrError, match=r"^the thing is not finite: ") as info:
            require_finite(data, "the thing")
        assert where in str(info.value)


# --- option values -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["analyze", "--qd", "1e200,0,0,0,0", "--format", "json"], "--qd: 1e+200 is out of range (|value| <= 1e+12)"),
        (["analyze", "--q", "0,0,0,0,1e13"], "--q: 1e+13 is out of range"),
        (["analyze", "--param", "l1=1e308", "--format", "json"], "--param l1: 1e+308 is out of range"),
        (["analyze", "--param", "dl1=-1e300"], "--param dl1: -1e+300 is out of range"),
        (["analyze", "--g", "1e300"], "--g: 1e+300 is out of range"),
        (["tolerance", "--tol", "dl1=1e300", "--samples", "10"], "--tol dl1: 1e+300 is out of range"),
        (["tolerance", "--sigma", "dl1=1e300", "--samples", "10"], "--sigma dl1: 1e+300 is out of range"),
        (["tolerance", "--seed", "-1", "--samples", "10"], "--seed: '-1' is not a seed"),
        (["tolerance", "--seed", "2.5", "--samples", "10"], "--seed: '2.5' is not a seed"),
        (["tolerance", "--seed", str(2**64), "--samples", "10"], "--seed: 18446744073709551616 is out of range"),
        (["tolerance", "--seed", "1" * 40, "--samples", "10"], "--seed: a number of 40 digits is not a seed"),
        (["sensitivity", "--top", "1e30"], "--top: 1e+30 is out of range"),
        (["simulate-measurements", "--poses", "3", "--seed", "-5"], "--seed: '-5' is not a seed"),
        (["identifiability", "--poses", "1e300"], "--poses: 1e+300 is out of range"),
    ],
)
def test_option_values_are_checked_where_they_enter(argv, message, capsys):
    _one_error_line(capsys, argv, message)


def test_large_seeds_and_values_within_range_give_finite_results(capsys):
    assert main(["tolerance", "--seed", str(MAX_SEED), "--samples", "50", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["samples"] == 50
    assert main(["analyze", "--qd", "1e11,0,0,0,0", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    v = data["nominal"]["v"]
    assert all(math.isfinite(c) for c in v)
    assert max(abs(c) for c in v) > 1e11  # |v| ~ qd * reach


def test_table_cells_keep_their_width_for_large_values(capsys):
    assert main(["analyze", "--qd", "1e11,0,0,0,0"]) == 0
    table = [line for line in capsys.readouterr().out.splitlines() if line[32:35].strip() in {"x", "y", "z"}]
    assert len(table) == 15
    assert {len(line) for line in table} == {36 + 3 * 18}
    assert any("e+11" in line for line in table)  # the exponent form where fixed-point would not fit


# --- robot cells at the values the user gives ---------------------------------------------


def test_a_cell_that_divides_by_zero_at_a_given_parameter_value(tmp_path, capsys):
    robot = tmp_path / "div.toml"
    robot.write_text(_fanuc_with('origin = [0, "l1", 0]', 'origin = [0, "l0/(l1 - 151)", 0]'))
    assert main(["analyze", str(robot), "--format", "json"]) == 0  # l1 = 150 at its nominal value
    capsys.readouterr()
    _one_error_line(
        capsys,
        ["analyze", robot, "--param", "l1=151"],
        "joint 2 origin[1]: expression 'l0/(-151 + l1)' is not finite at the parameter values (division by zero)",
    )
    _one_error_line(capsys, ["analyze", robot, "--param", "dl1=1"], "plus their errors (the real geometry)")
    _one_error_line(capsys, ["sensitivity", robot, "--param", "l1=151"], "division by zero")


def test_with_overrides_checks_the_cells_in_the_library():
    robot = robot_from_toml_text(_fanuc_with('origin = [0, 0, "l2"]', 'origin = [0, 0, "l2**2"]'), "sq.toml")
    inputs = example_inputs(robot)
    assert with_overrides(robot, inputs, values={"l2": 1e5}).parameters[2] == ("l2", 1e5)
    with pytest.raises(KinerrError, match=r"joint 3 origin\[2\]: .* out of range at the parameter values"):
        with_overrides(robot, inputs, values={"l2": 1e7})  # l2**2 = 1e14 mm
    with pytest.raises(KinerrError, match=r"qd: 1e\+200 is out of range"):
        with_overrides(robot, inputs, qd=[1e200, 0, 0, 0, 0])


@pytest.mark.parametrize(
    ("cell", "message"),
    [
        ("l1**4", "expression 'l1**4' is out of range at the nominal parameters: 5.0625e+08"),
        ("1e308*10", "is not finite at the nominal parameters"),
        ("10**400", "10**400"),
        ("(l0 - 1000)**0.5", "is not real at the nominal parameters"),
    ],
)
def test_cells_out_of_range_or_not_finite_are_refused_when_read(cell, message, tmp_path, capsys):
    text = _fanuc_with('origin = [0, "l1", 0]', f'origin = [0, "{cell}", 0]')
    if cell == "l1**4":  # 150**4 = 5.06e8 is in range; make it 10**4 times larger
        text = text.replace("l1 = 150.0", "l1 = 1500.0")
        message = "expression 'l1**4' is out of range at the nominal parameters: 5.0625e+12"
    robot = tmp_path / "cell.toml"
    robot.write_text(text)
    _one_error_line(capsys, ["analyze", robot], message)


def test_file_numbers_beyond_the_range(tmp_path, capsys):
    robot = tmp_path / "big.toml"
    robot.write_text(FANUC_TOML.replace("l0 = 350.0", "l0 = 1e300"))
    _one_error_line(capsys, ["analyze", robot], "parameters.l0: 1e+300 is out of range (|value| <= 1e+12)")
    robot.write_text(FANUC_TOML.replace("dl0 = 0.1", "dl0 = -2e12"))
    _one_error_line(capsys, ["analyze", robot], "example.errors.dl0: -2e+12 is out of range")


def test_a_tiny_axis_is_said_to_be_not_unit_rather_than_zero(tmp_path, capsys):
    robot = tmp_path / "axis.toml"
    robot.write_text(_fanuc_with('axis = "x"', "axis = [1e-200, 0, 0]"))
    _one_error_line(capsys, ["analyze", robot], "is not a unit vector (norm 1e-200)")


# --- what is printed or saved is finite ----------------------------------------------------


def test_a_non_finite_result_is_an_error_before_anything_is_printed_or_saved(tmp_path, capsys, monkeypatch):
    import kinerr.cli.analyze as command

    real = command.analyze

    def overflowing(model, inputs):
        result = real(model, inputs)
        result.delta["v"][1] = math.inf
        return result

    monkeypatch.setattr(command, "analyze", overflowing)
    saved = tmp_path / "w.json"
    for fmt in ("table", "json"):
        err = _one_error_line(capsys, ["analyze", "--format", fmt, "--save", saved], "the analysis is not finite:")
        assert "delta.v[1] = inf" in err
    assert list(tmp_path.iterdir()) == []


def test_the_json_printer_refuses_what_is_not_finite(capsys):
    from kinerr.cli._common import print_json

    with pytest.raises(KinerrError, match=r"the result is not finite: a\[0\] = nan"):
        print_json({"a": [math.nan]})
    assert capsys.readouterr().out == ""


# --- files that are read -------------------------------------------------------------------


def test_deeply_nested_toml_is_one_line(tmp_path, capsys):
    robot = tmp_path / "deep.toml"
    for value in ("[" * 3000 + "]" * 3000, "{a = " * 3000 + "1" + "}" * 3000):
        robot.write_text(f'name = "x"\nv = {value}\n')
        _one_error_line(capsys, ["analyze", robot], "malformed TOML: arrays or inline tables nested too deeply")


URDF = """<robot NAME>
 <link name="base"/><link name="l1"/><link name="l2"/>
 <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
  <origin xyz="ORIGIN" rpy="0 0 0"/><axis xyz="AXIS"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
 <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
  <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def _urdf(tmp_path, name='name="r"', origin="0 0 0.1", axis="0 0 1"):
    path = tmp_path / "r.urdf"
    path.write_text(URDF.replace("NAME", name).replace("ORIGIN", origin).replace("AXIS", axis))
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"axis": "nan 0 0"}, "joint 'j1': the axis must be three finite numbers"),
        ({"axis": "inf 0 0"}, "joint 'j1': the axis must be three finite numbers"),
        ({"origin": "0 0 1e300"}, "joint 'j1': the origin is out of range (|xyz| <= 1e+09 m)"),
        ({"origin": "0 0 1e400"}, "joint 'j1': the origin holds a number that is not finite"),
        ({"name": ""}, "malformed URDF: the <robot> element has no name attribute"),
    ],
)
def test_urdf_numbers_and_names(change, message, tmp_path, capsys):
    path = _urdf(tmp_path, **change)
    out = tmp_path / "r.toml"
    err = _one_error_line(capsys, ["import-urdf", path, "-o", out], message)
    assert "r.urdf" in err
    assert not out.exists()


def test_a_tiny_or_huge_urdf_axis_is_a_direction(tmp_path, capsys):
    for axis in ("1e-200 0 0", "1e300 0 0"):
        out = tmp_path / "r.toml"
        assert main(["import-urdf", str(_urdf(tmp_path, axis=axis)), "-o", str(out)]) == 0, capsys.readouterr()
        assert 'axis = "x"' in out.read_text()
        assert load_robot(out).joints[0].axis == load_robot("fanuc-lr-mate-100ib").joints[1].axis


def test_a_chain_without_a_moving_joint_names_its_links(tmp_path, capsys):
    path = tmp_path / "fixed.urdf"
    path.write_text(
        '<robot name="f"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    err = _one_error_line(capsys, ["import-urdf", path], "the chain from link 'a' to link 'b' has no moving joint")
    assert "None" not in err


def test_no_warning_is_printed_before_the_error_line(tmp_path):
    """NumPy's overflow warnings inside the URDF reader (yourdfpy) stay quiet: one line."""
    path = _urdf(tmp_path, origin="0 0 1e400")
    run = subprocess.run(
        [sys.executable, "-m", "kinerr", "import-urdf", str(path)], capture_output=True, text=True, check=False
    )
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith("kinerr: error: ")


def test_the_joint_count_is_bounded_before_any_work(tmp_path, capsys):
    from kinerr.limits import MAX_JOINTS

    joint = '[[joints]]\ntype = "revolute"\naxis = "z"\norigin = [0, 0, 1]\n'
    robot = tmp_path / "long.toml"
    robot.write_text('name = "long"\n' + joint * (MAX_JOINTS + 1))
    _one_error_line(capsys, ["analyze", robot], f"joints: {MAX_JOINTS + 1} joints; kinerr takes at most {MAX_JOINTS}")


def test_running_out_of_memory_is_one_line(capsys, monkeypatch):
    import kinerr.cli.analyze as command

    def exhausted(model, inputs):
        raise MemoryError

    monkeypatch.setattr(command, "analyze", exhausted)
    _one_error_line(capsys, ["analyze"], "not enough memory for this run")
