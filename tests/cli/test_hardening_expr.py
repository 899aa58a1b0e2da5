"""Bounded expression parsing (issue 11, item 2): limits on length, nesting,
literals and exponents, checked before any symbolic work; every robot-file cell
finite and real at the nominal parameters; the same limits for saved
workspaces. Each case through the library and, for robot files, the CLI: exit
status 2 and exactly one ``kinerr: error:`` line, never a traceback."""

import json
import math
import re
import time
from fractions import Fraction

import pytest
import symengine as se
from helpers import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinerr.cli import main
from kinerr.errors import KinerrError
from kinerr.robot import expr as expr_module
from kinerr.robot import number_from_text, parse_expression, parse_printed_expression, robot_from_toml_text
from kinerr.robot.expr import MAX_EXPONENT, MAX_EXPRESSION_LENGTH, MAX_LITERAL_DIGITS, MAX_NESTING_DEPTH, nominal_value

FANUC_TOML = (ROOT / "kinerr" / "robot" / "builtin" / "fanuc-lr-mate-100ib.toml").read_text()
#: The FANUC's parameters: l0 = 350, l1 = 150, l2 = 250, l3 = 220, l4 = 225 (mm).
NOMINAL = {"l0": 350.0, "l1": 150.0, "l2": 250.0, "l3": 220.0, "l4": 225.0}
SYMBOLS = {name: se.Symbol(name) for name in NOMINAL}
#: Each example must be answered within this many seconds.
TIME_BOUND = 2.0

NESTING = rf"nested deeper than {MAX_NESTING_DEPTH} levels"
EXPONENT = rf"is too large \(powers are limited to \|exponent\| <= {MAX_EXPONENT}\)"
NOT_FINITE = r"is not finite at the nominal parameters"
NOT_REAL = r"is not real"

# (label, cell text, message); the cell is origin[1] of joint 2 of the FANUC (l1 = 150).
CELL_CASES = [
    ("tower 9**9**9**9", "9**9**9**9", r"the exponent 387420489 " + EXPONENT),
    ("tower 2**2**2**2**2**2", "2**2**2**2**2**2", r"the exponent 65536 " + EXPONENT),
    ("300 parentheses", "(" * 300 + "l1" + ")" * 300, NESTING),
    ("2000 unary minuses", "-" * 2000 + "l1", NESTING),
    ("2000 powers", "**".join(["2"] * 2000), NESTING),
    ("2000 powers of 1", "**".join(["1"] * 2000), NESTING),
    ("5000-digit literal", "1" * 5000, rf"has more than {MAX_LITERAL_DIGITS} digits"),
    ("long text", "l1" + "+0" * 5000, rf"longer than {MAX_EXPRESSION_LENGTH:,} characters"),
    ("10**400", "10**400", r"the exponent 400 " + EXPONENT),
    ("l0**100000", "l0**100000", r"the exponent 100000 " + EXPONENT),
    ("power of a power", "(l1**8)**16", r"the power l1\*\*128 " + EXPONENT),
    ("huge exact power", "(10**30)**64", r"the power makes a number of more than 1,000 digits"),
    ("1e308*10", "1e308*10", NOT_FINITE + r" \(a value beyond the float range, 1.8e308\)"),
    ("(10**60)**6", "(10**60)**6", NOT_FINITE + r" \(a value beyond the float range"),
    ("(l1*1000)**64", "(l1*1000)**64", NOT_FINITE + r" \(a value beyond the float range"),
    ("1e400 literal", "1e400", r"the number '1e400' is too large for a float"),
    ("1e-400 literal", "1e-400", r"the number '1e-400' is too small for a float"),
    ("division by a zero parameter", "l0/(l1-150)", NOT_FINITE + r" \(division by zero\)"),
    ("0**-1", "0**-1", r"division by zero"),
    (
        "complex at nominal",
        "(l0-1000)**0.5",
        NOT_REAL + r" at the nominal parameters \(a non-integer power of .* = -650",
    ),
    ("(-1)**0.5", "(-1)**0.5", r"a non-integer power of -1 is not real"),
    ("(-2)**l0", "(-2)**l0", r"a non-integer power of -2 is not real"),
    ("fullwidth digits", "\uff13\uff15\uff10", r"'\uff13' is not an ASCII digit"),
    ("Arabic-Indic digits", "\u0663\u0665\u0660", r"'\u0663' is not an ASCII digit"),
    ("fullwidth digit in a sum", "l1 + \uff11", r"'\uff11' is not an ASCII digit"),
]


def _fanuc_with(old: str, new: str) -> str:
    assert old in FANUC_TOML
    return FANUC_TOML.replace(old, new, 1)


def _cell_file(text: str) -> str:
    return _fanuc_with('origin = [0, "l1", 0]', f"origin = [0, {json.dumps(text)}, 0]")


def _run_cli(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def _assert_one_error_line(status, out, err, message):
    assert status == 2
    assert out == ""
    assert err.startswith("kinerr: error: ")
    assert err.count("\n") == 1
    assert err.endswith("\n")
    assert "Traceback" not in err
    assert re.search(message, err), err


# ------------------------------------------------------------------ library


@pytest.mark.parametrize(("label", "text", "message"), CELL_CASES, ids=[c[0] for c in CELL_CASES])
def test_cell_cases_through_the_library(label, text, message):
    start = time.perf_counter()
    with pytest.raises(KinerrError, match=message) as info:
        robot_from_toml_text(_cell_file(text), "robot.toml")
    assert time.perf_counter() - start < TIME_BOUND
    assert str(info.value).startswith("robot.toml: joint 2.origin[1]: expression ")
    assert "\n" not in str(info.value)
    assert len(str(info.value)) < 400  # long texts are cut in the message


def test_the_named_messages():
    with pytest.raises(KinerrError) as info:
        robot_from_toml_text(_cell_file("l0/(l1-150)"), "robot.toml")
    assert str(info.value) == (
        "robot.toml: joint 2.origin[1]: expression 'l0/(l1-150)' is not finite at the nominal parameters"
        " (division by zero)"
    )
    with pytest.raises(KinerrError) as info:
        robot_from_toml_text(_cell_file("(l0-1000)**0.5"), "robot.toml")
    assert str(info.value) == (
        "robot.toml: joint 2.origin[1]: expression '(l0-1000)**0.5' is not real at the nominal parameters"
        " (a non-integer power of -1000 + l0 = -650; non-integer powers need a positive base)"
    )


def test_non_integer_power_of_a_negative_parameter():
    text = _fanuc_with("l1 = 150.0", "l1 = -150.0")
    text = text.replace('origin = [0, "l1", 0]', 'origin = [0, "l1**(1/2)", 0]', 1)
    with pytest.raises(KinerrError, match=r"joint 2.origin\[1\]: expression 'l1\*\*\(1/2\)' is not real at the"):
        robot_from_toml_text(text, "robot.toml")
    # the same power of a positive parameter is fine, and so are integer powers of negative ones
    robot_from_toml_text(_cell_file("l1**(1/2)"), "robot.toml")
    negative = _fanuc_with("l1 = 150.0", "l1 = -150.0").replace('origin = [0, "l1", 0]', 'origin = [0, "l1**3", 0]', 1)
    robot_from_toml_text(negative, "robot.toml")


def test_tool_origin_is_checked_at_the_nominal_parameters():
    text = _fanuc_with('origin = [0, "l4", 0]', 'origin = [0, "l4/(l4-225)", 0]')
    with pytest.raises(KinerrError, match=r"tool.origin\[1\]: expression .* \(division by zero\)"):
        robot_from_toml_text(text, "robot.toml")


def test_limits_admit_ordinary_expressions():
    names = SYMBOLS
    assert parse_expression("(" * MAX_NESTING_DEPTH + "l1" + ")" * MAX_NESTING_DEPTH, names) == names["l1"]
    assert parse_expression("-" * MAX_NESTING_DEPTH + "l1", names) == names["l1"]
    assert parse_expression("**".join(["1"] * MAX_NESTING_DEPTH), names) == 1
    assert parse_expression("2**3**2", names) == 512
    assert parse_expression("2**-2**2", names) == se.Rational(1, 16)  # as in Python: 2**(-(2**2))
    assert parse_expression("l1**64 + l1**-64", names) == names["l1"] ** 64 + names["l1"] ** -64
    assert parse_expression("9" * MAX_LITERAL_DIGITS, names) == int("9" * MAX_LITERAL_DIGITS)
    assert parse_expression("0" * 100 + "7", names) == 7  # leading zeros are not digits that count
    assert parse_expression("8**(1/3)", names) == 2
    assert parse_expression("10**64", names) == 10**64
    assert nominal_value(parse_expression("2**l0", names), NOMINAL, "2**l0") == 2.0**350
    assert nominal_value(parse_expression("l0**0.5", names), NOMINAL, "l0**0.5") == math.sqrt(350)
    assert nominal_value(parse_expression("1e308", names), NOMINAL, "1e308") == 1e308


def test_nesting_never_reaches_the_recursion_limit():
    for text in ["(" * 10_000, "-" * 9_999 + "1", "2**" * 3_000 + "2", "(-" * 4_000 + "1"]:
        with pytest.raises(KinerrError, match=NESTING):
            parse_expression(text[:MAX_EXPRESSION_LENGTH], SYMBOLS)


def test_non_ascii_numbers_are_refused_by_number_from_text():
    for text in ["\uff13\uff15\uff10", "\u0663\u0665\u0660", "1\u0662", "\u0969"]:
        with pytest.raises(KinerrError, match=r"--g: .* is not a number \(write digits as ASCII 0-9\)"):
            number_from_text(text, "--g")
    assert number_from_text(" 350 ", "--g") == 350.0


def test_non_finite_integers_from_toml_are_refused():
    digits = "1" * 5000
    with pytest.raises(KinerrError, match=r"robot.toml: malformed TOML: a number of more than \d+ digits \(line 13\)"):
        robot_from_toml_text(_fanuc_with("l0 = 350.0", f"l0 = {digits}"), "robot.toml")
    with pytest.raises(KinerrError, match=r"parameters.l0: the integer is not a finite number"):
        robot_from_toml_text(_fanuc_with("l0 = 350.0", "l0 = 1" + "0" * 400), "robot.toml")
    with pytest.raises(KinerrError, match=r"joint 2.origin\[1\]: the integer is not a finite number"):
        robot_from_toml_text(_fanuc_with('origin = [0, "l1", 0]', "origin = [0, 1" + "0" * 400 + ", 0]"), "r.toml")
    with pytest.raises(KinerrError, match=r"an integer of \d+ bits is not a finite number"):
        expr_module.exact_number(10**400)


DH_ROBOT = """
name = "dh-test"
[parameters]
t1 = 30.0
t2 = 10.0
t3 = 5.0
t4 = 2.0
t5 = 1.0
a1 = 5.0
[[dh]]
theta = THETA
d = D
a = "a1"
alpha = 90
[[dh]]
theta = 0
d = 0
a = 100
alpha = 0
"""


def _dh(theta='"t1 + t2 + t3 + t4 + t5"', d="0"):
    return DH_ROBOT.replace("THETA", theta).replace("D", d)


DH_CASES = [
    ("division by zero in d", '"1/(a1-5)"', r"dh row 1: d: expression '1/\(a1-5\)' " + NOT_FINITE),
    ("bomb in d", '"9**9**9**9"', r"dh row 1: d: expression .*" + EXPONENT),
    ("huge integer in d", "1" + "0" * 400, r"dh row 1: d: the integer is not a finite number"),
]


@pytest.mark.parametrize(("label", "d", "message"), DH_CASES, ids=[c[0] for c in DH_CASES])
def test_dh_length_cells(label, d, message):
    with pytest.raises(KinerrError, match=message):
        robot_from_toml_text(_dh(d=d), "dh.toml")


def test_dh_angle_cells():
    robot_from_toml_text(_dh(), "dh.toml")
    with pytest.raises(KinerrError, match=r"dh row 1: theta: expression '\(t1-90\)\*\*0.5' is not real at the nominal"):
        robot_from_toml_text(_dh(theta='"(t1-90)**0.5"'), "dh.toml")
    start = time.perf_counter()
    with pytest.raises(KinerrError, match=r"dh row 1: theta: .* too large once expanded \(more than 10,000 terms\)"):
        robot_from_toml_text(_dh(theta='"(t1 + t2 + t3 + t4 + t5)**64 / 10**40"'), "dh.toml")
    assert time.perf_counter() - start < TIME_BOUND


PRINTED_CASES = [
    ("tower", "9**9**9**9*q1", r"the exponent 387420489 " + EXPONENT),
    ("tower 2", "2**2**2**2**2**2", r"the exponent 65536 " + EXPONENT),
    ("1000 parentheses", "(" * 1000 + "q1" + ")" * 1000, NESTING),
    ("nested calls", "sin(" * 300 + "q1" + ")" * 300, NESTING),
    ("2000 unary minuses", "-" * 2000 + "q1", NESTING),
    ("2000 powers", "**".join(["q1"] * 2000), NESTING),
    ("5000-digit literal", "1" * 5000 + "*q1", rf"has more than {MAX_LITERAL_DIGITS} digits"),
    ("power of a power", "(q1**8)**16", EXPONENT),
    ("sqrt(-1)", "sqrt(-1)*q1", r"a non-integer power of -1 is not real"),
    ("(-1)**0.5", "(-1)**0.5", r"a non-integer power of -1 is not real"),
    ("tan(pi/2)", "l1/tan(pi/2)", r"tan\(\(1/2\)\*pi\) is not a finite real number"),
    ("fullwidth", "\uff13*q1", r"is not an ASCII digit"),
    ("division by zero", "q1/(l1 - l1)", r"division by zero"),
]


@pytest.mark.parametrize(("label", "text", "message"), PRINTED_CASES, ids=[c[0] for c in PRINTED_CASES])
def test_printed_expressions_have_the_same_limits(label, text, message):
    with pytest.raises(KinerrError, match=message):
        parse_printed_expression(text)


def test_printed_expressions_may_be_long():
    text = " + ".join(f"l{k % 5}*sin(q1 + dq1)**2" for k in range(2000))
    assert len(text) > MAX_EXPRESSION_LENGTH
    term = se.sin(se.Symbol("q1") + se.Symbol("dq1")) ** 2
    assert parse_printed_expression(text) == se.expand(400 * sum(se.Symbol(f"l{k}") * term for k in range(5)))


# ------------------------------------------------------------------ CLI


@pytest.mark.parametrize(("label", "text", "message"), CELL_CASES, ids=[c[0] for c in CELL_CASES])
def test_cell_cases_through_the_cli(tmp_path, capsys, monkeypatch, label, text, message):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "robot.toml"
    path.write_text(_cell_file(text), encoding="utf-8")
    out_file = tmp_path / "out.json"
    status, out, err = _run_cli(capsys, "analyze", str(path), "--save", str(out_file))
    _assert_one_error_line(status, out, err, message)
    assert f"{path}: joint 2.origin[1]: " in err
    assert not out_file.exists()


CLI_FILE_CASES = [
    (
        "l1**(1/2) with l1 < 0",
        _fanuc_with("l1 = 150.0", "l1 = -150.0").replace('origin = [0, "l1", 0]', 'origin = [0, "l1**(1/2)", 0]', 1),
        r"joint 2.origin\[1\]: expression 'l1\*\*\(1/2\)' is not real at the nominal parameters",
    ),
    (
        "5000-digit TOML integer",
        _fanuc_with("l0 = 350.0", "l0 = " + "7" * 5000),
        r"malformed TOML: a number of more than \d+ digits \(line 13\)",
    ),
    ("400-digit TOML integer", _fanuc_with("l0 = 350.0", "l0 = 1" + "0" * 400), r"parameters.l0: the integer is not"),
    ("DH division by zero", _dh(d='"1/(a1-5)"'), r"dh row 1: d: expression '1/\(a1-5\)' " + NOT_FINITE),
    ("DH expansion", _dh(theta='"(t1+t2+t3+t4+t5)**64/10**40"'), r"dh row 1: theta: .* too large once expanded"),
]


@pytest.mark.parametrize(("label", "text", "message"), CLI_FILE_CASES, ids=[c[0] for c in CLI_FILE_CASES])
def test_robot_files_through_the_cli(tmp_path, capsys, label, text, message):
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    status, out, err = _run_cli(capsys, "analyze", str(path))
    _assert_one_error_line(status, out, err, message)


@pytest.mark.parametrize("digits", ["\uff13\uff15\uff10", "\u0663\u0665\u0660"])
def test_non_ascii_digits_on_the_command_line(capsys, digits):
    status, out, err = _run_cli(capsys, "analyze", "--param", f"l1={digits}")
    _assert_one_error_line(status, out, err, r"--param l1: .* is not a number \(write digits as ASCII 0-9\)")


@pytest.mark.parametrize(
    ("text", "message"),
    [("(" * 1000 + "l1" + ")" * 1000, NESTING), ("9**9**9**9*l1", EXPONENT), ("sqrt(-1)*l1", NOT_REAL)],
    ids=["1000 parentheses", "tower", "sqrt(-1)"],
)
def test_saved_workspace_expressions_through_the_cli(tmp_path, capsys, text, message):
    saved = tmp_path / "ws.json"
    status, _, _ = _run_cli(capsys, "derive", "--save", str(saved))
    assert status == 0
    data = json.loads(saved.read_text())
    data["frame0"]["position"][0] = text
    saved.write_text(json.dumps(data))
    status, out, err = _run_cli(capsys, "show", str(saved))
    _assert_one_error_line(status, out, err, message)


# ------------------------------------------------------------------ property-based

#: Derandomized: the same 200 examples on every run (CI is deterministic).
PROPERTY = settings(
    derandomize=True,
    database=None,
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

_LEAVES = ["l0", "l1", "l2", "0", "1", "2", "3", "7", "0.5", "2.5", "1e3", "1e-3", "pi", "150"]
_EXPONENTS = ["-2", "-1", "0", "1", "2", "3", "0.5", "(1/3)", "l1"]


@st.composite
def valid_texts(draw, depth=0):
    """A text of the grammar: numbers, parameters, pi, + - * /, powers, signs, parentheses."""
    if depth >= 5 or draw(st.integers(0, 2)) == 0:
        return draw(st.sampled_from(_LEAVES))
    kind = draw(st.sampled_from(["binary", "power", "parentheses", "sign"]))
    child = draw(valid_texts(depth + 1))
    if kind == "binary":
        return f"{child} {draw(st.sampled_from(['+', '-', '*', '/']))} {draw(valid_texts(depth + 1))}"
    if kind == "power":
        return f"({child})**{draw(st.sampled_from(_EXPONENTS))}"
    return f"({child})" if kind == "parentheses" else f"-{child}"


VALID_TEXTS = valid_texts()

_NASTY = [
    "**",
    "9**9**9",
    "(",
    ")",
    "-",
    "+",
    "/0",
    "/(l1-150)",
    "**0.5",
    "**-1",
    "**99",
    "1e400",
    "1e-400",
    "1e308",
    "9" * 40,
    "\uff10",
    "\u0663",
    "l9",
    ".",
    "e",
    " ",
    "\n",
    "sqrt(",
    "__import__",
    "'",
    "**(1/2)",
    "(l0-1000)",
]


@st.composite
def perturbed_texts(draw):
    """A valid text with a few edits: nasty fragments, random characters, deletions,
    or a long repetition of a prefix (deep nesting, sign and power chains)."""
    text = draw(VALID_TEXTS)
    for _ in range(draw(st.integers(0, 4))):
        where = draw(st.integers(0, len(text)))
        edit = draw(st.sampled_from(["nasty", "char", "delete", "repeat"]))
        if edit == "nasty":
            text = text[:where] + draw(st.sampled_from(_NASTY)) + text[where:]
        elif edit == "char":
            text = text[:where] + draw(st.characters(codec="utf-8")) + text[where:]
        elif edit == "delete":
            text = text[:where] + text[where + draw(st.integers(1, 3)) :]
        else:
            prefix = draw(st.sampled_from(["(", "-", "2**", "+", "(-", "l0**"]))
            count = draw(st.integers(1, 3000))
            closing = ")" * prefix.count("(") * count if draw(st.booleans()) else ""
            text = text[:where] + prefix * count + text[where:] + closing
    return text


def _outcome(text, printed=False):
    """'value' with a finite float, or 'error' with a one-line KinerrError; nothing else."""
    start = time.perf_counter()
    message, value = None, 0.0
    try:
        if printed:
            parse_printed_expression(text)
        else:
            value = nominal_value(parse_expression(text, SYMBOLS), NOMINAL, text)
    except KinerrError as exc:
        message = str(exc)
    assert time.perf_counter() - start < TIME_BOUND, text[:80]
    if message is not None:
        assert "\n" not in message
        return "error"
    assert isinstance(value, float)
    assert math.isfinite(value)
    return "value"


OUTCOMES = {"valid": {}, "exact": {}, "perturbed": {}, "printed": {}, "robot file": {}}


def _count(kind, result):
    OUTCOMES[kind][result] = OUTCOMES[kind].get(result, 0) + 1


@PROPERTY
@given(VALID_TEXTS)
def test_property_valid_texts_parse_to_a_finite_value_or_a_kinerr_error(text):
    _count("valid", _outcome(text))


@PROPERTY
@given(perturbed_texts())
def test_property_perturbed_texts_give_a_finite_value_or_a_kinerr_error(text):
    _count("perturbed", _outcome(text))


@PROPERTY
@given(perturbed_texts())
def test_property_printed_expressions_parse_or_give_a_kinerr_error(text):
    _count("printed", _outcome(text, printed=True))


@PROPERTY
@given(perturbed_texts())
def test_property_robot_file_cells_build_a_robot_or_give_one_error(text):
    start = time.perf_counter()
    message = None
    try:
        robot_from_toml_text(_cell_file(text), "robot.toml")
    except KinerrError as exc:
        message = str(exc)
    assert time.perf_counter() - start < TIME_BOUND
    if message is not None:
        assert message.startswith("robot.toml: ")
        assert "\n" not in message
    _count("robot file", "value" if message is None else "error")


# Exact reference semantics: small integers, + - * / and integer powers, the
# parameters at integer values. Where the reference divides by zero, kinerr may
# refuse the text or (SymEngine simplifying l1/l1 to 1 first) give a value.
_VALUES = {"l0": 3, "l1": 2, "l2": -1}


@st.composite
def exact_trees(draw, depth=0):
    if depth >= 4 or draw(st.integers(0, 2)) == 0:
        leaf = draw(st.sampled_from(["l0", "l1", "l2", "0", "1", "2", "3", "5"]))
        return leaf, Fraction(_VALUES[leaf] if leaf in _VALUES else int(leaf))
    kind = draw(st.sampled_from(["+", "-", "*", "/", "**", "neg"]))
    left_text, left = draw(exact_trees(depth + 1))
    if kind == "neg":
        return f"-({left_text})", None if left is None else -left
    if kind == "**":
        k = draw(st.integers(-2, 2))
        if left is None or (left == 0 and k < 0):
            return f"({left_text})**{k}", None
        return f"({left_text})**{k}", left**k
    right_text, right = draw(exact_trees(depth + 1))
    text = f"({left_text}) {kind} ({right_text})"
    if left is None or right is None:
        return text, None
    if kind == "/":
        return text, None if right == 0 else left / right
    return text, {"+": left + right, "-": left - right, "*": left * right}[kind]


@PROPERTY
@given(exact_trees())
def test_property_exact_values_match_a_reference(tree):
    text, expected = tree
    symbols = {name: se.Symbol(name) for name in _VALUES}
    values = {name: float(v) for name, v in _VALUES.items()}
    try:
        parsed = parse_expression(text, symbols)
        value = nominal_value(parsed, values, text)
    except KinerrError:
        assert expected is None, text
        _count("exact", "error")
        return
    if expected is not None:
        exact = parsed.subs({symbols[n]: se.Integer(v) for n, v in _VALUES.items()})
        assert exact == se.Rational(expected.numerator, expected.denominator), text
        assert math.isclose(value, float(expected), rel_tol=1e-9, abs_tol=1e-12), text
    _count("exact", "value")


def test_property_outcomes_are_reported(capsys):
    """Not a check: prints how the generated cases ended (run with -s to see it)."""
    with capsys.disabled():
        counts = {kind: dict(sorted(c.items())) for kind, c in OUTCOMES.items() if c}
        if counts:
            print(f"\nproperty outcomes: {counts}")
