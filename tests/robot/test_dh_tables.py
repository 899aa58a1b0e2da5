"""DH and modified DH tables against independently multiplied textbook DH
matrices, the error models' symbols and units, and every bad input."""

import math

import numpy as np
import pytest
import symengine as se
from helpers.chain_oracle import dh_matrix_modified, dh_matrix_standard
from helpers.oracles import rpy_matrix

from kinerr.errors import KinerrError
from kinerr.numeric import analyze, error_symbols, example_inputs, with_overrides
from kinerr.robot import load_robot, robot_from_dict, robot_from_toml_text
from kinerr.symbolic import derive_model

DEG = math.pi / 180


def _random_table(rng, modified: bool) -> dict:
    n = int(rng.integers(1, 8))
    params = {f"p{k}": float(rng.uniform(20, 300)) for k in range(3)}
    rows = []
    for _ in range(n):

        def length():
            return str(rng.choice(list(params))) if rng.random() < 0.4 else float(rng.uniform(-200, 200))

        alpha = float(rng.choice([0, 90, -90, 180])) if rng.random() < 0.5 else float(rng.uniform(-180, 180))
        rows.append(
            {
                "type": "revolute" if rng.random() < 0.75 else "prismatic",
                "theta": float(rng.uniform(-180, 180)),
                "d": length(),
                "a": length(),
                "alpha": alpha,
            }
        )
    data = {
        "name": "random-dh",
        "parameters": params,
        ("modified_dh" if modified else "dh"): rows,
        "tool": {
            "origin": [float(c) for c in rng.uniform(-100, 100, 3)],
            "rpy": [float(c) for c in rng.uniform(-180, 180, 3)],
        },
    }
    return data


def _cell(value, params):
    return params[value] if isinstance(value, str) else value


def _textbook_T0_tool(data, q, dq, errors=None, modified=False):
    """Product of the textbook matrices, joint values added to theta or d, then the tool."""
    errors = errors or {}
    params = data["parameters"]
    T = np.eye(4)
    for i, row in enumerate(data["modified_dh" if modified else "dh"], start=1):
        revolute = row["type"] == "revolute"
        theta = (row["theta"] + (q[i - 1] + dq[i - 1] if revolute else 0)) * DEG + errors.get(f"dtheta{i}", 0) * DEG
        d = _cell(row["d"], params) + (0 if revolute else q[i - 1] + dq[i - 1]) + errors.get(f"dd{i}", 0)
        a = _cell(row["a"], params) + errors.get(f"da{i}", 0)
        alpha = row["alpha"] * DEG + errors.get(f"dalpha{i}", 0) * DEG
        if modified:
            T = T @ dh_matrix_modified(alpha, a, theta, d, errors.get(f"dbeta{i}", 0) * DEG)
        else:
            T = T @ dh_matrix_standard(theta, d, a, alpha)
    tool = np.eye(4)
    tool[:3, :3] = rpy_matrix(np.radians(data["tool"]["rpy"]))
    tool[:3, 3] = data["tool"]["origin"]
    return T @ tool


def _kinerr_T0_tool(robot, q, dq, errors=None):
    values = dict(dict.fromkeys(robot.error_names, 0.0), **(errors or {}))
    inputs = with_overrides(robot, example_inputs(robot), q=q, dq=dq, values=values)
    real = analyze(derive_model(robot), inputs).real
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = real["rotation"], real["position"]
    return T


@pytest.mark.parametrize("modified", [False, True])
@pytest.mark.parametrize("seed", range(15))
def test_dh_conversion_matches_textbook_matrices(seed, modified):
    rng = np.random.default_rng(seed + (100 if modified else 0))
    data = _random_table(rng, modified)
    n = len(data["modified_dh" if modified else "dh"])
    q, dq = list(rng.uniform(-180, 180, n)), list(rng.uniform(-0.5, 0.5, n))
    robot = robot_from_dict(data, "random-dh")
    expected = _textbook_T0_tool(data, q, dq, modified=modified)
    np.testing.assert_allclose(_kinerr_T0_tool(robot, q, dq), expected, rtol=0, atol=1e-9 * np.abs(expected).max())
    # the "dh" error model: each cell's error added to the textbook cell
    robot = robot_from_dict(dict(data, errors="dh"), "random-dh")
    errors = {name: float(rng.uniform(-0.5, 0.5)) for name in robot.error_names}
    expected = _textbook_T0_tool(data, q, dq, errors, modified=modified)
    np.testing.assert_allclose(
        _kinerr_T0_tool(robot, q, dq, errors), expected, rtol=0, atol=1e-9 * np.abs(expected).max()
    )


def test_builtin_tables_match_textbook_matrices():
    """PUMA 560 (standard) and Panda (modified) against the published numbers, typed in again."""
    puma = [(0, 0, 0, 90), (0, 0, 431.8, 0), (0, 150.05, 20.3, -90), (0, 431.8, 0, 90), (0, 0, 0, -90), (0, 0, 0, 0)]
    q = [10, 45, 170, -20, 45, 30]
    T = np.eye(4)
    for (theta, d, a, alpha), qi in zip(puma, q):
        T = T @ dh_matrix_standard((theta + qi) * DEG, d, a, alpha * DEG)
    np.testing.assert_allclose(_kinerr_T0_tool(load_robot("puma-560"), q, [0] * 6), T, atol=1e-9)
    panda = [(0, 0, 333), (-90, 0, 0), (90, 0, 316), (90, 82.5, 0), (-90, -82.5, 384), (90, 0, 0), (90, 88, 0)]
    q = [5, -40, 10, -130, 20, 95, 40]
    T = np.eye(4)
    for (alpha, a, d), qi in zip(panda, q):
        T = T @ dh_matrix_modified(alpha * DEG, a, qi * DEG, d)
    T = T @ dh_matrix_modified(0, 0, 0, 107)
    np.testing.assert_allclose(_kinerr_T0_tool(load_robot("franka-panda"), q, [0] * 7), T, atol=1e-9)


def test_zero_poses_of_the_library():
    """Hand-checkable zero poses (mm) from the data sheets' dimensions."""
    expected = {
        "puma-560": [452.1, -150.05, 431.8],
        "ur5": [-817.25, -191.45, -5.491],
        "franka-panda": [88, 0, 926],
        "fanuc-lr-mate-200id": [50 + 335 + 80, 0, 330 + 330 + 35],
        "adept-cobra-s600": [600, 0, 387],
        "stanford-arm": [0, 154, 412 + 263],
    }
    for name, position in expected.items():
        robot = load_robot(name)
        inputs = with_overrides(robot, example_inputs(robot), q=[0] * robot.n, dq=[0] * robot.n)
        np.testing.assert_allclose(analyze(derive_model(robot), inputs).nominal["position"], position, atol=1e-9)


def test_angle_parameters_in_dh_cells_are_degrees_outside_and_radians_inside():
    data = {
        "name": "angles",
        "parameters": {"th": 30.0, "al": -60.0, "l": 100.0},
        "dh": [{"theta": "th + 5", "d": "l", "a": 50, "alpha": "al"}, {"theta": 0, "d": 0, "a": "2*l", "alpha": 0}],
    }
    robot = robot_from_dict(data, "angles")
    assert robot.angle_parameters == {"th", "al"}
    assert dict(robot.error_units) == {"dth": "deg", "dal": "deg", "dl": "mm"}
    errors = {"dth": 0.3, "dal": -0.2, "dl": 0.1}
    q = [20, -35]
    T = dh_matrix_standard((30.3 + 5 + 20) * DEG, 100.1, 50, -60.2 * DEG) @ dh_matrix_standard(-35 * DEG, 0, 200.2, 0)
    np.testing.assert_allclose(_kinerr_T0_tool(robot, q, [0, 0], errors), T, atol=1e-9)
    model = derive_model(robot)
    assert [(e.name, e.unit) for e in error_symbols(model)][2:] == [("dth", "deg"), ("dal", "deg"), ("dl", "mm")]


def test_error_models_carry_exactly_their_symbols():
    puma = load_robot("puma-560")
    assert puma.error_model == "dh"
    assert puma.error_names == (
        "dd1",
        "da1",
        "dalpha1",
        "dd2",
        "da2",
        "dalpha2",
        "dd3",
        "da3",
        "dalpha3",
        "dd4",
        "da4",
        "dalpha4",
        "dd5",
        "da5",
        "dalpha5",
        "dd6",
        "da6",
        "dalpha6",
    )
    stanford = load_robot("stanford-arm")
    assert stanford.error_names[6:9] == ("dtheta3", "da3", "dalpha3")  # prismatic: d is the joint's
    panda = load_robot("franka-panda")
    assert "dbeta1" in panda.error_names
    assert sum(e.startswith("dbeta") for e in panda.error_names) == 1
    full = load_robot("fanuc-lr-mate-100ib", "full")
    assert len(full.error_names) == 6 * (full.n + 1)
    assert full.error_names[:6] == ("dtx1", "dty1", "dtz1", "drx1", "dry1", "drz1")
    for name, model in (("puma-560", "dh"), ("franka-panda", "full"), ("ur5", "parameters")):
        robot = load_robot(name, model)
        kinematic = derive_model(robot)
        symbols = set().union(*(e.free_symbols for M in kinematic.frame0.values() for e in M))
        errors = set(kinematic.symbols.errors)
        assert errors == {se.Symbol(f"dq{i}") for i in range(1, robot.n + 1)} | set(kinematic.symbols.dparams)
        assert symbols - errors <= set(
            kinematic.symbols.q + kinematic.symbols.qd + kinematic.symbols.qdd + kinematic.symbols.params
        )
        assert [str(s) for s in kinematic.symbols.errors] == [e.name for e in error_symbols(kinematic)]


def test_exclude_errors_removes_the_symbols():
    text = load_text("ur5").replace('errors = "dh"', 'errors = "dh"\nexclude_errors = ["dd1", "dalpha6"]')
    text = text.replace("dd1 = 0.05\n", "")
    robot = robot_from_toml_text(text, "ur5-less")
    assert "dd1" not in robot.error_names
    assert "dalpha6" not in robot.error_names
    assert len(robot.error_names) == 16
    symbols = set().union(*(e.free_symbols for e in derive_model(robot).frame0["position"]))
    assert se.Symbol("dd1") not in symbols
    assert se.Symbol("da2") in symbols


def load_text(name):
    from importlib import resources

    return resources.files("kinerr.robot.builtin").joinpath(name + ".toml").read_text("utf-8")


@pytest.mark.parametrize(("name", "model"), [("ur5", "dh"), ("franka-panda", "full"), ("stanford-arm", "parameters")])
def test_error_units_match_finite_differences(name, model):
    """error_symbols' factor turns an interface-unit step (mm or deg) into the
    internal one: d(position)/d(error in interface unit) from the symbolic
    derivative equals the central difference of analyze()."""
    robot = load_robot(name, model)
    kinematic = derive_model(robot)
    inputs = example_inputs(robot)
    errors = dict(inputs.errors)
    h = 1e-4
    for spec in error_symbols(kinematic)[robot.n :: 3]:

        def position(step, name=spec.name):
            values = {name: errors[name] + step}
            return analyze(kinematic, with_overrides(robot, inputs, values=values)).real["position"]

        numeric = (position(h) - position(-h)) / (2 * h)
        derivative = [
            float(e.diff(spec.symbol).subs(_all_values(kinematic, robot, inputs))) * spec.to_internal
            for e in kinematic.frame0["position"]
        ]
        np.testing.assert_allclose(numeric, derivative, rtol=1e-6, atol=1e-8)


def _all_values(kinematic, robot, inputs):
    s = kinematic.symbols
    scale = [DEG if r else 1.0 for r in robot.joint_is_revolute()]
    out = {sym: v * k for sym, v, k in zip(s.q, inputs.q, scale)}
    out.update({sym: v * k for sym, v, k in zip(s.dq, inputs.dq, scale)})
    out.update({sym: v for sym, (_, v) in zip(s.params, inputs.parameters)})
    units = dict(robot.error_units)
    named = dict(inputs.errors)
    out.update({sym: named[str(sym)] * (DEG if units[str(sym)] == "deg" else 1.0) for sym in s.dparams})
    return out


BASE = {"name": "bad", "parameters": {"l": 100.0}}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (dict(BASE, dh=[{"theta": 0, "d": 0, "a": "l"}]), r"dh row 1: column 'alpha' is missing"),
        (
            dict(BASE, modified_dh=[{"alpha": 0, "a": 0, "theta": 0, "d": 1}, {"alpha": 0, "a": 0, "d": 1}]),
            r"modified_dh row 2: column 'theta' is missing",
        ),
        (
            dict(BASE, dh=[{"theta": 0, "d": True, "a": 0, "alpha": 0}]),
            r"dh row 1: d: True is not a number or an expression",
        ),
        (dict(BASE, dh=[{"theta": 0, "d": [1], "a": 0, "alpha": 0}]), r"dh row 1: d: \[1\] is not a number"),
        (dict(BASE, dh=[{"theta": 0, "d": "l + $", "a": 0, "alpha": 0}]), r"dh row 1: d: expression 'l \+ \$'"),
        (dict(BASE, dh=[{"theta": 0, "d": "m", "a": 0, "alpha": 0}]), r"dh row 1: d: .*unknown parameter 'm'"),
        (dict(BASE, dh=[{"theta": 0, "d": 0, "a": 0, "alpha": 0, "offset": 1}]), r"dh row 1: unknown key 'offset'"),
        (
            dict(BASE, dh=[{"type": "spherical", "theta": 0, "d": 0, "a": 0, "alpha": 0}]),
            r"unknown joint type 'spherical'",
        ),
        (
            dict(BASE, dh=[{"theta": "l", "d": "l", "a": 0, "alpha": 0}]),
            r"parameters.l: used both as an angle and as a length",
        ),
        (dict(BASE, dh=[]), r"dh: expected at least one \[\[dh\]\] row table"),
        (
            dict(BASE, dh=[{"theta": 0, "d": 0, "a": 0, "alpha": 0}], joints=[{"type": "revolute", "axis": "z"}]),
            r"both \[\[dh\]\] and \[\[joints\]\]",
        ),
        (
            dict(
                BASE,
                dh=[{"theta": 0, "d": 0, "a": 0, "alpha": 0}],
                modified_dh=[{"theta": 0, "d": 0, "a": 0, "alpha": 0}],
            ),
            r"both \[\[dh\]\] and \[\[modified_dh\]\]",
        ),
        (
            dict(BASE, errors="hayati", joints=[{"type": "revolute", "axis": "z"}]),
            r"errors: unknown error model 'hayati' \(use parameters, dh or full\)",
        ),
        (
            dict(BASE, errors="dh", joints=[{"type": "revolute", "axis": "z"}]),
            r"the 'dh' error model needs a \[\[dh\]\]",
        ),
        (
            dict(BASE, exclude_errors=["dx"], joints=[{"type": "revolute", "axis": "z"}]),
            r"exclude_errors: 'dx' is not an error of the 'parameters' model \(its errors: dl\)",
        ),
        (dict(BASE, exclude_errors=["dq1"], joints=[{"type": "revolute", "axis": "z"}]), r"'dq1' is a joint error"),
        (
            dict(BASE, exclude_errors="dl", joints=[{"type": "revolute", "axis": "z"}]),
            r"exclude_errors: expected a list",
        ),
        (
            dict(BASE, errors="full", parameters={"dtx1": 1.0}, joints=[{"type": "revolute", "axis": "z"}]),
            r"the error 'dtx1' of the error model has the name of a parameter",
        ),
        (
            dict(BASE, errors="dh", dh=[{"theta": 0, "d": 0, "a": 0, "alpha": 0}], example={"errors": {"dl": 0.1}}),
            r"example.errors: unknown key 'dl'",
        ),
    ],
)
def test_bad_tables_and_error_models(data, message):
    with pytest.raises(KinerrError, match=message):
        robot_from_dict(data, "bad")


def test_bad_input_on_the_command_line(tmp_path, capsys):
    from kinerr.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[[dh]]\ntheta = 0\nd = 0\na = 0\n')
    assert main(["analyze", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert "column 'alpha' is missing" in err
    path.write_text('name = "bad"\nerrors = "nope"\n[[dh]]\ntheta = 0\nd = 0\na = 0\nalpha = 0\n')
    assert main(["derive", str(path)]) == 2
    assert "unknown error model 'nope'" in capsys.readouterr().err
