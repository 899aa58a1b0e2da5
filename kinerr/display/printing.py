"""Printing kinerr's expressions: Unicode text, LaTeX, MATLAB syntax.

Symbols are named as in the seed study (:mod:`kinerr.symbolic.symbols`); the printers
show them as a reader expects:

=============  ==============  ====================  ==========
symbol         text            LaTeX                 MATLAB
=============  ==============  ====================  ==========
``q1``         ``q1``          ``q_{1}``             ``q1``
``dq1``        ``dq1``         ``dq_{1}``            ``dq1``
``q_dot_1``    ``q̇1``          ``\\dot{q}_{1}``       ``q_dot_1``
``q_ddot_1``   ``q̈1``          ``\\ddot{q}_{1}``      ``q_ddot_1``
``σ1``         ``σ1``          ``\\sigma_{1}``        ``sigma1``
``sin(x)``     ``s(x)``        ``\\mathrm{s}(x)``     ``sin(x)``
``cos(x)``     ``c(x)``        ``\\mathrm{c}(x)``     ``cos(x)``
=============  ==============  ====================  ==========

The text and LaTeX forms use the study's abbreviations ``s = sin`` and
``c = cos``; the MATLAB form is read by MATLAB's ``str2sym``.

>>> import sympy
>>> x = sympy.Symbol("q_dot_1") * sympy.sin(sympy.Symbol("q2"))
>>> text_of(x), latex_of(x), matlab_of(x)
('q̇1 s(q2)', '\\\\dot{q}_{1} \\\\mathrm{s}\\\\left(q_{2}\\\\right)', 'q_dot_1*sin(q2)')
"""

from __future__ import annotations

import re

import sympy
from sympy.printing.latex import LatexPrinter
from sympy.printing.precedence import PRECEDENCE, precedence
from sympy.printing.str import StrPrinter

from kinerr.errors import KinerrError
from kinerr.robot import to_sympy
from kinerr.symbolic.cse import tree_size

#: Full expressions of more than this many nodes written out as trees
#: (:func:`kinerr.symbolic.cse.tree_size`, measured on the graph in linear
#: time) are not printed whole: printing walks them as trees, and a long
#: chain's are exponential in the number of joints (a 30-joint chain's did not
#: finish). Printed, a node takes about 3.5 characters (the largest of a
#: built-in robot, the Franka Panda's six base-frame quantities with the "full"
#: error model and gravity: 44,899,705 nodes, 160 MB), so a workspace file
#: beyond it would come near the 256 MB that
#: :func:`kinerr.output.workspace.load_workspace` reads back.
MAX_PRINTED_TREE_SIZE = 7 * 10**7

_JOINT = re.compile(r"^(q_dot_|q_ddot_)(\d+)$")
_INDEXED = re.compile(r"^([A-Za-z]+)(\d+)$")
_SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")
_DOT, _DDOT = "\u0307", "\u0308"


def text_symbol(name: str) -> str:
    """``q_dot_1`` -> ``q̇1``, ``q_ddot_1`` -> ``q̈1``; other names unchanged."""
    match = _JOINT.match(name)
    if match:
        return "q" + (_DOT if match.group(1) == "q_dot_" else _DDOT) + match.group(2)
    return name


def latex_symbol(name: str) -> str:
    """``q_dot_1`` -> ``\\dot{q}_{1}``, ``dl2`` -> ``dl_{2}``, ``σ3`` -> ``\\sigma_{3}``."""
    match = _JOINT.match(name)
    if match:
        accent = r"\dot" if match.group(1) == "q_dot_" else r"\ddot"
        return f"{accent}{{q}}_{{{match.group(2)}}}"
    if name.startswith("σ") and name[1:].isdigit():
        return rf"\sigma_{{{name[1:]}}}"
    match = _INDEXED.match(name)
    if match:
        return f"{match.group(1)}_{{{match.group(2)}}}"
    return LatexPrinter()._print(sympy.Symbol(name))


class _TextPrinter(StrPrinter):
    """Unicode text: products by juxtaposition, ``s``/``c``, superscript powers."""

    def _print_Symbol(self, expr):
        return text_symbol(expr.name)

    def _print_sin(self, expr):
        return f"s({self._print(expr.args[0])})"

    def _print_cos(self, expr):
        return f"c({self._print(expr.args[0])})"

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp.is_Integer and 1 < exp < 10:
            return self.parenthesize(base, PRECEDENCE["Pow"], strict=True) + str(exp).translate(_SUPERSCRIPTS)
        return super()._print_Pow(expr)

    def _print_Mul(self, expr):
        coeff, rest = expr.as_coeff_Mul()
        sign = ""
        if coeff < 0:
            sign, coeff = "-", -coeff
        factors = [self.parenthesize(f, PRECEDENCE["Mul"], strict=False) for f in rest.as_ordered_factors()]
        if coeff != 1:
            factors.insert(0, self._print(coeff) if coeff.is_Integer else f"({self._print(coeff)})")
        return sign + " ".join(factors)


class _LatexPrinter(LatexPrinter):
    def __init__(self, settings=None, names=None):
        super().__init__(settings)
        self._names = names or {}

    def _print_Symbol(self, expr, style="plain"):
        return self._names.get(expr.name) or latex_symbol(expr.name)

    def _print_sin(self, expr, exp=None):
        return self._trig("s", expr, exp)

    def _print_cos(self, expr, exp=None):
        return self._trig("c", expr, exp)

    def _trig(self, letter, expr, exp):
        out = rf"\mathrm{{{letter}}}\left({self._print(expr.args[0])}\right)"
        return f"{out}^{{{exp}}}" if exp is not None else out


class _MatlabPrinter(StrPrinter):
    """MATLAB expression syntax: ``^`` for powers, ``sigmaK`` for ``σK``."""

    def _print_Symbol(self, expr):
        return expr.name.replace("σ", "sigma")

    def _print_Pow(self, expr):
        base, exp = expr.args
        if exp == sympy.Rational(1, 2):
            return f"sqrt({self._print(base)})"
        return (
            self.parenthesize(base, PRECEDENCE["Pow"], strict=True)
            + "^"
            + self.parenthesize(exp, PRECEDENCE["Pow"], strict=True)
        )

    def _print_Pi(self, expr):
        return "pi"


def text_of(expr) -> str:
    """Unicode text of a SymPy expression."""
    return _TextPrinter({"order": "lex"})._print(to_sympy(expr))


def latex_of(expr, wrap: bool = False, width: int = 230, names: dict | None = None) -> str:
    """LaTeX of a SymPy expression (or matrix).

    With ``wrap``, a long top-level sum is broken into lines of about
    ``width`` characters for an ``align*`` row (``\\\\ &\\quad``).
    ``names`` maps a symbol's name to its LaTeX, before the rules above
    (the variables of :mod:`kinerr.display.recursive`).
    """
    expr = to_sympy(expr)
    printer = _LatexPrinter({"order": "lex"}, names=names)
    if not wrap or not isinstance(expr, sympy.Add):
        return printer.doprint(expr)
    lines, current = [], ""
    for k, term in enumerate(expr.as_ordered_terms(order="lex")):
        coeff, _ = term.as_coeff_Mul()
        text = printer.doprint(-term if coeff < 0 else term)
        if precedence(-term if coeff < 0 else term) < PRECEDENCE["Mul"]:
            text = rf"\left({text}\right)"
        piece = ("- " if coeff < 0 else ("+ " if k else "")) + text
        if current and len(current) + len(piece) > width:
            lines.append(current)
            current = "{}" + piece
        else:
            current = f"{current} {piece}" if current else piece
    lines.append(current)
    return " \\\\\n  &\\quad ".join(lines)


def matlab_of(expr) -> str:
    """MATLAB syntax of an expression, or of a matrix as ``[a, b; c, d]``."""
    printer = _MatlabPrinter({"order": "lex"})
    if isinstance(expr, sympy.MatrixBase):
        return "[" + "; ".join(", ".join(printer.doprint(e) for e in row) for row in expr.tolist()) + "]"
    return printer.doprint(to_sympy(expr))


def printed_size_note(expressions) -> str | None:
    """None if ``expressions`` (SymEngine) are within :data:`MAX_PRINTED_TREE_SIZE`
    written out as trees, else why they are not printed whole."""
    size = tree_size(list(expressions), cap=MAX_PRINTED_TREE_SIZE + 1)
    if size > MAX_PRINTED_TREE_SIZE:
        return f"more than {MAX_PRINTED_TREE_SIZE:,} nodes written out as trees"
    return None


def require_printable(expressions, what: str) -> None:
    """Refuse (:class:`kinerr.errors.KinerrError`, before any work) to print or
    save ``what`` whole beyond :data:`MAX_PRINTED_TREE_SIZE`."""
    reason = printed_size_note(expressions)
    if reason is not None:
        raise KinerrError(
            f"{what} are too large to write out whole ({reason}); "
            "kinerr derive --form recursive prints them exactly as the recursion"
        )
