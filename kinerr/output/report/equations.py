"""The equations section: the model of the end effector in frame ``{0}`` as
MathML, in one of three forms (``kinerr report --equations``):

* ``"recursive"`` (the default): the recursion link by link
  (:mod:`kinerr.display.recursive`, ``kinerr derive --form recursive``): a few
  hundred short assignments for a 6-joint robot, computed in milliseconds;
* ``"compact"``: the closed form with its repeated subexpressions named
  ``σ_k`` (docs/concepts.md#the-compact-sigma-form): thousands of ``σ``
  definitions for a 6-joint robot, and seconds to minutes to compute;
* ``"full"``: the closed expressions written out (those longer than
  :data:`MAX_FULL_CHARACTERS` named with their length only).

Every form is collapsed behind ``<details>`` elements: the page opens on the
tables. The markup is MathML Core (``<math>`` in the MathML namespace, display
style from the style sheet; ``<msub><mi>σ</mi><mn>6</mn></msub>``, ``<mfrac>``, no
``<mfenced>``),
which current Chromium (109 and later) and Firefox lay out natively, with no
script and no network: a subscript sits below the baseline of its base (the
headless-Chromium test of tests/output/test_report.py measures it)."""

from __future__ import annotations

import re

import sympy
from sympy.printing.mathml import MathMLPresentationPrinter

from kinerr.display import RecursiveForm
from kinerr.robot import to_sympy

from .content import Report
from .markup import escape

#: Longest full expression (characters of its plain text) shown as MathML; longer
#: ones are named with their length (``kinerr derive`` prints them).
MAX_FULL_CHARACTERS = 20_000

#: The opening tag of every formula: MathML Core in its namespace; each formula in a
#: ``<div class="eq">`` of its own, left-aligned, laid out in display style by the style
#: sheet (``math-style: normal``) rather than ``display="block"`` (which centres it).
MATH_OPEN = '<math xmlns="http://www.w3.org/1998/Math/MathML">'

_SYMBOL_LABELS = {
    "position": ("p", ""),
    "rotation": ("R", ""),
    "v": ("v", ""),
    "omega": ("ω", ""),
    "v_dot": ("v", "\u0307"),
    "omega_dot": ("ω", "\u0307"),
}


def _display_symbols(expr: sympy.Basic) -> sympy.Basic:
    """``q_dot_1`` -> ``q̇1``, ``q_ddot_1`` -> ``q̈1`` for printing (names only)."""
    mapping = {}
    for s in expr.free_symbols:
        m = re.fullmatch(r"q_(dot|ddot)_(\d+)", s.name)
        if m:
            mapping[s] = sympy.Symbol(("q\u0307" if m.group(1) == "dot" else "q\u0308") + "_" + m.group(2))
    return expr.xreplace(mapping) if mapping else expr


class _Printer(MathMLPresentationPrinter):
    """SymPy's presentation printer, with the recursive form's variables printed
    under their display names (the expressions keep their own symbols)."""

    def __init__(self, names: dict):
        super().__init__({})
        self._names = names

    def _print_Symbol(self, sym, style="plain"):
        shown = self._names.get(sym.name)
        return super()._print_Symbol(sympy.Symbol(shown) if shown else sym, style)


#: A rational number of the expressions with a larger denominator is shown as a decimal
#: (:data:`DECIMAL_DIGITS` significant digits): ``1.13402996864``, not ``567014984321/500000000000``.
MAX_DENOMINATOR = 10_000
DECIMAL_DIGITS = 12


def _decimals(expr: sympy.Basic) -> sympy.Basic:
    big = {r: sympy.Float(r, DECIMAL_DIGITS) for r in expr.atoms(sympy.Rational) if r.q > MAX_DENOMINATOR}
    return expr.xreplace(big) if big else expr


def _mathml(expr, names: dict | None = None) -> str:
    expr = _decimals(_display_symbols(to_sympy(expr)))
    return _Printer(names).doprint(expr) if names else _Printer({}).doprint(expr)


def _math(lhs: str, expr, names: dict | None = None) -> str:
    text = str(expr)
    if len(text) > MAX_FULL_CHARACTERS:
        return (
            f'<div class="eq">{MATH_OPEN}<mrow>{lhs}<mo>=</mo><mtext>(an expression of {len(text)} characters, '
            "not shown: see kinerr derive)</mtext></mrow></math></div>"
        )
    return f'<div class="eq">{MATH_OPEN}<mrow>{lhs}<mo>=</mo>{_mathml(expr, names)}</mrow></math></div>'


def _lhs(quantity: str, component: str) -> str:
    letter, accent = _SYMBOL_LABELS[quantity]
    base = f"<mi>{letter}</mi>" if not accent else f'<mover accent="true"><mi>{letter}</mi><mo>{accent}</mo></mover>'
    return f"<mmultiscripts>{base}<mi>{escape(component)}</mi><none/><mprescripts/><none/><mn>0</mn></mmultiscripts>"


def _where_lhs(name: str) -> str:
    m = re.fullmatch(r"(\D+)(\d+)", name)
    return f"<msub><mi>{escape(m.group(1))}</mi><mn>{m.group(2)}</mn></msub>" if m else f"<mi>{escape(name)}</mi>"


_STEMS = {"w": "ω", "wd": "ω\u0307", "vd": "v\u0307", "tau": "τ"}
_VARIABLE = re.compile(r"^([A-Za-z]+)(\d.*)$")


def display_name(name: str) -> str:
    """The name SymPy's printer shows for a variable of the recursive form, its
    subscripts after ``_`` (as :func:`kinerr.display.recursive.latex_variable`):
    ``wd3x`` -> ``ω̇_3x``, ``R0_3_12`` -> ``R_0,3,12``, ``U3_1`` -> ``U_3,1``; a
    trailing ``_`` is a prime.

    >>> display_name("wd3x"), display_name("R0_3_12"), display_name("U3_1"), display_name("C1_")
    ('ω̇_3x', 'R_0,3,12', 'U_3,1', 'C\u2032_1')
    """
    bare = name.rstrip("_")
    primes = "\u2032" * (len(name) - len(bare))
    match = _VARIABLE.match(bare)
    if match is None:
        return bare + primes
    stem, rest = match.groups()
    return f"{_STEMS.get(stem, stem)}{primes}_{rest.replace('_', ',')}"


def _variable(name: str) -> str:
    """MathML of a recursive form's variable (or output) name."""
    return _Printer({}).doprint(sympy.Symbol(display_name(name)))


def _output_lhs(form: RecursiveForm, quantity: str, label: str) -> str:
    if quantity == "tau":
        return _variable(label.replace("_", ""))
    component = label.split("_", 1)[1] if "_" in label else ""
    if form.frame == 0:
        return _lhs(quantity, component)
    return f"<msub><mi>{escape(quantity)}</mi><mi>{escape(component)}</mi></msub>"


def recursive_mathml(form: RecursiveForm) -> str:
    """The recursive form as MathML, one ``<details>`` (collapsed) per link and
    one for the outputs."""
    names = {a.name: display_name(a.name) for a in form.assignments}
    parts = []
    for section, assignments in form.sections():
        body = "".join(_math(_variable(a.name), a.expr, names) for a in assignments)
        parts.append(f"<details><summary>{escape(section)} ({len(assignments)})</summary>{body}</details>")
    for q in form.quantities:
        body = "".join(_math(_output_lhs(form, q, label), e, names) for label, e in form.outputs[q])
        parts.append(f"<details><summary>{escape(form.heading(q))}</summary>{body}</details>")
    return "".join(parts)


def equations_section(report: Report) -> str:
    form = report.equation_form
    if form == "recursive":
        return ""  # the recursive section holds the equations (recursive_section.py)
    parts = [
        '<section id="equations"><h2>Equations of the end effector in frame {0}</h2>',
        '<p class="note">Angles in radians inside the expressions, lengths in mm; every joint and '
        "length appears at its real value (q + dq, l + dl); the nominal model is the same with every "
        "error 0. "
        + (
            "Compact form: repeated subexpressions named σ<sub>k</sub> (defined under “where”), as in the seed study."
            if form == "compact"
            else "Full expressions (open each quantity)."
        )
        + "</p>",
    ]
    for eq in report.equations:
        body = "".join(_math(_lhs(eq.quantity, label), expr) for label, expr in eq.components)
        if eq.where:
            body += (
                '<p class="where">where:</p><div class="where">'
                + "".join(_math(_where_lhs(name), expr) for name, expr in eq.where)
                + "</div>"
            )
        title = f"{escape(eq.quantity)}" + (f" ({len(eq.where)} σ definitions)" if eq.where else "")
        parts.append(f"<details><summary>{title}</summary>{body}</details>")
    parts.append("</section>")
    return "".join(parts)
