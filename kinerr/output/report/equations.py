"""The equations section: the base-frame quantities of the end effector as
MathML (SymPy's presentation printer, rendered natively by browsers), in the
compact sigma form (docs/concepts.md#the-compact-sigma-form) or in full."""

from __future__ import annotations

import re

import sympy
from sympy.printing.mathml import mathml

from kinerr.robot import to_sympy

from .content import Report
from .markup import escape

#: Longest full expression (characters of its plain text) shown as MathML; longer
#: ones are named with their length (``kinerr derive`` prints them).
MAX_FULL_CHARACTERS = 20_000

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


def _math(lhs: str, expr) -> str:
    text = str(expr)
    if len(text) > MAX_FULL_CHARACTERS:
        return (
            f'<div class="eq"><math><mrow>{lhs}<mo>=</mo><mtext>(an expression of {len(text)} characters, '
            "not shown: see kinerr derive)</mtext></mrow></math></div>"
        )
    body = mathml(_display_symbols(to_sympy(expr)), printer="presentation")
    return f'<div class="eq"><math><mrow>{lhs}<mo>=</mo>{body}</mrow></math></div>'


def _lhs(quantity: str, component: str) -> str:
    letter, accent = _SYMBOL_LABELS[quantity]
    base = f"<mi>{letter}</mi>" if not accent else f'<mover accent="true"><mi>{letter}</mi><mo>{accent}</mo></mover>'
    return f"<mmultiscripts>{base}<mi>{escape(component)}</mi><none/><mprescripts/><none/><mn>0</mn></mmultiscripts>"


def _where_lhs(name: str) -> str:
    m = re.fullmatch(r"(\D+)(\d+)", name)
    return f"<msub><mi>{escape(m.group(1))}</mi><mn>{m.group(2)}</mn></msub>" if m else f"<mi>{escape(name)}</mi>"


def equations_section(report: Report) -> str:
    form = report.equation_form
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
        if form == "compact":
            parts.append(f"<h3>{title}</h3>{body}")
        else:
            parts.append(f"<details><summary>{title}</summary>{body}</details>")
    parts.append("</section>")
    return "".join(parts)
