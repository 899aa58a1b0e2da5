"""A small, safe reader for the arithmetic expressions of robot files.

Robot files are data, never code. An origin coordinate may be written as a
string such as ``"l2 + 5"`` or ``"-l3/2"``; this module reads it with a
hand-written recursive-descent parser that knows only

    numbers, parameter names, + - * / **, parentheses and pi

and builds a SymEngine expression directly. Nothing is ever evaluated as
Python (no ``eval``, no ``sympify`` of the raw text).

Grammar (``**`` binds tighter than unary minus and is right-associative,
as in Python)::

    expr   := term (("+" | "-") term)*
    term   := unary (("*" | "/") unary)*
    unary  := ("+" | "-") unary | power
    power  := atom ("**" unary)?
    atom   := NUMBER | NAME | "(" expr ")"

>>> import symengine as se
>>> l2 = se.Symbol("l2")
>>> parse_expression("l2 + 5", {"l2": l2})
5 + l2
>>> parse_expression("-l2/2", {"l2": l2})
(-1/2)*l2
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from fractions import Fraction

import symengine as se
import sympy

from kinerr.errors import KinerrError

_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op>\*\*|[-+*/()]))"
)


def exact_number(value: float | int) -> se.Basic:
    """SymEngine number equal to ``value``: an Integer, or the Rational of its
    shortest decimal form (so ``0.1`` becomes ``1/10``, exactly what was written).

    >>> exact_number(2.0), exact_number(0.25), exact_number(-7)
    (2, 1/4, -7)
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KinerrError(f"{value!r} is not a number")
    if not math.isfinite(value):
        raise KinerrError(f"{value!r} is not a finite number")
    frac = Fraction(repr(value)) if isinstance(value, float) else Fraction(value)
    if frac.denominator == 1:
        return se.Integer(frac.numerator)
    return se.Rational(frac.numerator, frac.denominator)


def number_from_text(text: str, where: str) -> float:
    """A finite float from user text (a command-line value, a CSV cell).

    >>> number_from_text(" 2.5", "--g")
    2.5
    """
    try:
        value = float(text)
    except ValueError:
        raise KinerrError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise KinerrError(f"{where}: {text.strip()!r} is not a finite number")
    return value


def _tokenize(text: str) -> list[tuple[str, str]]:
    tokens = []
    pos = 0
    text = text.rstrip()
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None or match.end() == pos:
            bad = text[pos:].lstrip()[:1] or text[pos]
            raise KinerrError(
                f"expression {text!r}: character {bad!r} is not allowed "
                "(only numbers, parameter names, + - * / **, parentheses and pi)"
            )
        kind = match.lastgroup
        tokens.append((kind, match.group(kind)))
        pos = match.end()
    return tokens


class _Parser:
    def __init__(
        self, text: str, names: Mapping[str, se.Basic], functions: Mapping | None = None, any_symbol: bool = False
    ):
        self.text = text
        self.names = names
        self.functions = functions or {}
        self.any_symbol = any_symbol
        self.tokens = _tokenize(text)
        self.pos = 0

    def fail(self, why: str) -> KinerrError:
        return KinerrError(f"expression {self.text!r}: {why}")

    def peek(self) -> tuple[str, str] | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> tuple[str, str]:
        token = self.peek()
        if token is None:
            raise self.fail("ends too early")
        self.pos += 1
        return token

    def parse(self) -> se.Basic:
        if not self.tokens:
            raise self.fail("is empty")
        value = self.expr()
        if self.peek() is not None:
            raise self.fail(f"unexpected {self.peek()[1]!r}")
        return value

    def expr(self) -> se.Basic:
        value = self.term()
        while self.peek() in (("op", "+"), ("op", "-")):
            op = self.take()[1]
            rhs = self.term()
            value = value + rhs if op == "+" else value - rhs
        return value

    def term(self) -> se.Basic:
        value = self.unary()
        while self.peek() in (("op", "*"), ("op", "/")):
            op = self.take()[1]
            rhs = self.unary()
            if op == "/":
                if rhs == 0:
                    raise self.fail("division by zero")
                value = value / rhs
            else:
                value = value * rhs
        return value

    def unary(self) -> se.Basic:
        if self.peek() in (("op", "+"), ("op", "-")):
            op = self.take()[1]
            operand = self.unary()
            return -operand if op == "-" else operand
        return self.power()

    def power(self) -> se.Basic:
        base = self.atom()
        if self.peek() == ("op", "**"):
            self.take()
            return base ** self.unary()
        return base

    def atom(self) -> se.Basic:
        kind, text = self.take()
        if kind == "number":
            return exact_number(float(text) if any(c in text for c in ".eE") else int(text))
        if kind == "name":
            if text in self.functions and self.peek() == ("op", "("):
                self.take()
                argument = self.expr()
                if self.take() != ("op", ")"):
                    raise self.fail("missing ')'")
                return self.functions[text](argument)
            if text == "pi":
                return se.pi
            if self.any_symbol and text not in self.functions:
                return self.names.get(text) or se.Symbol(text)
            if text not in self.names:
                known = ", ".join(sorted(self.names)) or "none"
                raise self.fail(f"unknown parameter {text!r} (parameters: {known})")
            return self.names[text]
        if text == "(":
            value = self.expr()
            if self.take() != ("op", ")"):
                raise self.fail("missing ')'")
            return value
        raise self.fail(f"unexpected {text!r}")


def parse_expression(text: str, names: Mapping[str, se.Basic]) -> se.Basic:
    """Read ``text`` as an arithmetic expression in the symbols ``names``.

    Parameters
    ----------
    text : str
        The expression as written in the robot file.
    names : mapping of str to symengine.Symbol
        The parameter names the expression may use.

    Returns
    -------
    symengine.Basic
        The expression. Raises :class:`KinerrError` on anything outside the grammar.
    """
    return _Parser(text, names).parse()


#: Functions that appear in kinerr's own printed expressions.
PRINTED_FUNCTIONS = {"sin": se.sin, "cos": se.cos, "tan": se.tan, "sqrt": se.sqrt}


def parse_printed_expression(text: str) -> se.Basic:
    """Read back an expression that kinerr printed (a saved workspace), safely.

    Any identifier is a symbol, ``sin``, ``cos``, ``tan`` and ``sqrt`` are
    functions; the grammar is otherwise that of :func:`parse_expression`.

    >>> parse_printed_expression("2*sin(dq1 + q1)*l1**2")
    2*l1**2*sin(dq1 + q1)
    """
    return _Parser(text, {}, functions=PRINTED_FUNCTIONS, any_symbol=True).parse()


def to_sympy(expr) -> sympy.Basic:
    """A SymEngine, SymPy or numeric expression (or matrix) as SymPy, for display.

    Text is refused: kinerr reads text only with :func:`parse_expression` and
    :func:`parse_printed_expression`, never with SymPy's parser (it runs ``eval``).

    >>> to_sympy(se.Symbol("l1") * 2)
    2*l1
    >>> to_sympy("l1")
    Traceback (most recent call last):
    ...
    TypeError: to_sympy converts expressions, not text: 'l1'
    """
    if isinstance(expr, (str, bytes)):
        raise TypeError(f"to_sympy converts expressions, not text: {expr!r}")
    return sympy.sympify(expr, strict=True)  # noqa: TID251 (strict: no text, nor containers of text)


def to_symengine(expr) -> se.Basic:
    """A SymPy, SymEngine or numeric expression as SymEngine; text is refused
    (:func:`to_sympy`).

    >>> to_symengine(sympy.Symbol("l1") + 1)
    1 + l1
    """
    if isinstance(expr, (str, bytes)):
        raise TypeError(f"to_symengine converts expressions, not text: {expr!r}")
    return se.sympify(expr)  # noqa: TID251 (not text: checked above)
