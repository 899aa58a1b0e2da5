"""Derived symbolic results as documents: text, LaTeX, Markdown, JSON.

:func:`derivation` picks the quantities of one frame from a model and puts
each in its compact ``σ``-form (:mod:`kinerr.display.compact`); the
:class:`Derivation` prints them for a terminal, as a compilable LaTeX document
(or a fragment to paste into a paper), as Markdown, or as JSON, and displays
itself as LaTeX in a Jupyter notebook.

Frames (``frame`` argument): ``0`` is the end effector (tool frame
``{n+1}``) expressed in the base frame ``{0}``, ``model.frame0``; ``i`` in
``1..n+1`` is frame ``{i}`` itself: ``w_i, v_i, wd_i, vd_i`` expressed in
``{i}`` (``model.states[i]``) and its location in ``{0}``, ``position`` the
origin ``r(0,i)`` and ``rotation`` ``R(0,i)``. Angles are radians inside the
expressions; lengths mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import symengine as se
import sympy

from kinerr.errors import KinerrError
from kinerr.symbolic import QUANTITIES, DynamicModel, KinematicModel, rotation_part, translation_part
from kinerr.symbolic.cse import substitute_together

from .compact import CompactForm, align_environment, compact_form
from .printing import latex_of, printed_size_note, text_of

#: (description, unit, LaTeX symbol, short name) of each quantity.
QUANTITY_INFO = {
    "position": ("position", "mm", "p", "p"),
    "rotation": ("rotation", "1", "R", "R"),
    "v": ("linear velocity", "mm/s", "v", "v"),
    "omega": ("angular velocity", "rad/s", r"\omega", "w"),
    "v_dot": ("linear acceleration", "mm/s^2", r"\dot{v}", "vd"),
    "omega_dot": ("angular acceleration", "rad/s^2", r"\dot{\omega}", "wd"),
}

_STATE_FIELDS = {"v": "v", "omega": "w", "v_dot": "vd", "omega_dot": "wd"}


def parse_quantities(text: str | None) -> tuple[str, ...]:
    """``"v,omega"`` -> ``("v", "omega")``; None means all, in :data:`QUANTITIES` order."""
    if text is None:
        return QUANTITIES
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise KinerrError("--quantity: give at least one of " + ", ".join(QUANTITIES))
    for name in names:
        if name not in QUANTITIES:
            raise KinerrError(f"--quantity: unknown quantity {name!r} (known: {', '.join(QUANTITIES)})")
    return tuple(dict.fromkeys(names))


def frame_matrices(model: KinematicModel, frame: int = 0) -> dict:
    """The six quantities of ``frame`` (see the module docstring), SymEngine matrices."""
    n = model.robot.n
    if not isinstance(frame, int) or isinstance(frame, bool) or not 0 <= frame <= n + 1:
        raise KinerrError(f"--frame: {frame!r} is out of range (0 for the tool in {{0}}, or 1..{n + 1})")
    if frame == 0:
        return dict(model.frame0)
    state = model.states[frame]
    T = model.T_base[frame - 1]
    out = {"position": translation_part(T), "rotation": rotation_part(T)}
    out.update({name: getattr(state, field) for name, field in _STATE_FIELDS.items()})
    return out


def frame_labels(n: int, frame: int) -> tuple[str, str]:
    """(in which frame, which frame): ``("0", "6")`` for the FANUC's tool in ``{0}``."""
    if frame == 0:
        return "0", str(n + 1)
    return str(frame), str(frame)


def latex_name(quantity: str, n: int, frame: int) -> str:
    """``{}^{0}v_{6}``: quantity of frame ``{6}`` expressed in ``{0}``; for a
    frame's own location ``{}^{0}p_{i}``, ``{}^{0}R_{i}``."""
    expressed, which = frame_labels(n, frame)
    if quantity in ("position", "rotation"):
        expressed = "0"
    return f"{{}}^{{{expressed}}}{QUANTITY_INFO[quantity][2]}_{{{which}}}"


@dataclass(frozen=True)
class Derivation:
    """Selected quantities of one frame, each with its compact form.

    Attributes
    ----------
    title : str
        The robot's title and name, for headings.
    n : int
        Number of joints.
    frame : int
        0 (tool in ``{0}``) or ``i`` (frame ``{i}`` in itself).
    quantities : tuple of str
    matrices : dict of str to SymEngine matrix
        The full expressions.
    forms : dict of str to CompactForm
    """

    title: str
    n: int
    frame: int
    quantities: tuple
    matrices: dict
    forms: dict

    def heading(self, quantity: str) -> str:
        if quantity == TORQUES:
            return "joint torques [N m; N for a prismatic joint]"
        description, unit, _, _ = QUANTITY_INFO[quantity]
        expressed, which = frame_labels(self.n, self.frame)
        if quantity in ("position", "rotation"):
            where = f"of frame {{{which}}} in {{0}}"
        else:
            where = f"of frame {{{which}}}, expressed in {{{expressed}}}"
        return f"{description} {where}" + (f" [{unit}]" if unit != "1" else "")

    def frame_description(self) -> str:
        if self.quantities == (TORQUES,):
            return "joint torques (Newton-Euler, with gravity)"
        _, which = frame_labels(self.n, self.frame)
        return (
            f"tool frame {{{which}}} in frame {{0}}"
            if self.frame == 0
            else f"frame {{{which}}} in itself (its location in {{0}})"
        )

    def full_note(self) -> str | None:
        """None if the full expressions are within the printing budget
        (:data:`kinerr.display.printing.MAX_PRINTED_TREE_SIZE`), else one line
        saying that they are printed with their common subexpressions named."""
        reason = printed_size_note(e for q in self.quantities for e in self.matrices[q])
        if reason is None:
            return None
        return f"the full expressions are too large to print ({reason}); printed with common subexpressions named"

    def to_text(self, full: bool = False) -> str:
        """For a terminal: each quantity's compact form (or, with ``full``,
        the full expressions), with ``s = sin``, ``c = cos``. Full expressions
        beyond the printing budget (:meth:`full_note`) are printed as the
        compact form, which names their common subexpressions there."""
        lines = [
            f"{self.title}: {self.frame_description()}",
            "angles in rad inside the expressions; s(x) = sin(x), c(x) = cos(x)",
            "",
        ]
        full = full and self.full_note() is None
        for q in self.quantities:
            lines.append(self.heading(q) + ":")
            if full:
                M = self.matrices[q]
                for (label, _), e in zip(self.forms[q].components(q), M):
                    lines.append(f"  {label} = {e}")
            elif q == TORQUES:
                lines.extend("  " + line for line in _torque_text(self.forms[q]))
            else:
                lines.extend("  " + line for line in self.forms[q].to_text(q).splitlines())
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"

    def latex_body(self, intertext: bool = True) -> str:
        """The equations: one ``align*`` environment per quantity, preceded by a comment."""
        parts = []
        for q in self.quantities:
            rows = self._latex_rows(q)
            if not intertext:
                rows = _mathjax_rows(rows)
            parts.append(f"% {self.heading(q)}\n" + align_environment(rows))
        return "\n\n".join(parts) + "\n"

    def to_latex(self, fragment: bool = False) -> str:
        """A complete LaTeX document (``amsmath``), or with ``fragment`` only
        the equations, to paste into a document that loads ``amsmath``."""
        if fragment:
            return "% kinerr: " + _latex_comment(self.title) + "; needs \\usepackage{amsmath}\n" + self.latex_body()
        sections = []
        for q in self.quantities:
            rows = self._latex_rows(q)
            sections.append(
                f"\\subsection*{{{_latex_text(self.heading(q))}: ${self._latex_symbol(q)}$}}\n"
                + align_environment(rows)
            )
        return (
            "\\documentclass[10pt]{article}\n\\usepackage{amsmath}\n\\allowdisplaybreaks\n"
            "\\setlength{\\textwidth}{16cm}\\setlength{\\oddsidemargin}{0cm}\n"
            "\\begin{document}\n"
            f"\\section*{{{_latex_text(self.title)}: {_latex_text(self.frame_description())}}}\n"
            "Angles are in radians inside the expressions, lengths in mm; "
            "$\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$; "
            "$dq_{i}$ and $dl_{j}$ are the errors of $q_{i}$ and $l_{j}$.\n\n"
            + "\n\n".join(sections)
            + "\n\\end{document}\n"
        )

    def to_markdown(self) -> str:
        """Markdown: a heading per quantity, equations in ``$$...$$`` blocks."""
        parts = [
            f"# {self.title}: {self.frame_description()}",
            "Angles in rad inside the expressions; $\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$.",
        ]
        for q in self.quantities:
            parts.append(f"## {self.heading(q)}")
            if q == TORQUES:
                parts.append(_torque_markdown(self.forms[q]))
            else:
                parts.append(self.forms[q].to_markdown(latex_name(q, self.n, self.frame)))
        return "\n\n".join(parts) + "\n"

    @property
    def notes(self) -> dict:
        """``{quantity: note}`` for the quantities written with common
        subexpressions only, beyond the σ-form's size budget (:attr:`CompactForm.note`)."""
        return {q: self.forms[q].note for q in self.quantities if self.forms[q].note}

    def fallback_note(self) -> str | None:
        """One line that says which quantities are beyond the σ-form's size
        budget, and why, or None if there are none (for the command line to
        print once)."""
        notes = self.notes
        if not notes:
            return None
        reasons = "; ".join(dict.fromkeys(notes.values()))
        return f"{', '.join(notes)}: too large for the σ-form ({reasons}); only the common subexpressions are named"

    def compact_strings(self) -> dict:
        """``{quantity: {"expr": [...], "where": {"σ1": "...", ...}}}``."""
        return {q: self.forms[q].to_strings() for q in self.quantities}

    def full_strings(self) -> dict:
        out = {}
        for q in self.quantities:
            rows = [[str(e) for e in row] for row in self.matrices[q].tolist()]
            out[q] = rows if self.matrices[q].cols > 1 else [row[0] for row in rows]
        return out

    def _repr_latex_(self) -> str:
        """Jupyter: one ``align*`` environment (MathJax), a heading row per quantity."""
        rows = []
        for q in self.quantities:
            rows.append(rf"&\text{{{_latex_text(self.heading(q))}}}")
            rows.extend(_mathjax_rows(self._latex_rows(q)))
        return align_environment(rows)

    def _latex_symbol(self, quantity: str) -> str:
        return r"\tau" if quantity == TORQUES else latex_name(quantity, self.n, self.frame)

    def _latex_rows(self, quantity: str) -> list[str]:
        if quantity == TORQUES:
            return _torque_latex_rows(self.forms[quantity])
        return self.forms[quantity].latex_rows(latex_name(quantity, self.n, self.frame))


#: The joint torques' name as a quantity of a :class:`Derivation` (:func:`torque_derivation`).
TORQUES = "tau"


def _torque_labels(form: CompactForm) -> list[str]:
    return [f"tau_{k}" for k in range(1, form.expr.rows + 1)]


def _torque_text(form: CompactForm) -> list[str]:
    lines = [f"{label} = {text_of(e)}" for label, e in zip(_torque_labels(form), form.expr)]
    if form.where:
        lines.append("where:")
        lines.extend(f"  {sigma} = {text_of(d)}" for sigma, d in form.where)
    return lines


def _torque_latex_rows(form: CompactForm) -> list[str]:
    rows = [f"\\tau_{{{k}}} &= {latex_of(e, wrap=True)}" for k, e in enumerate(form.expr, start=1)]
    if form.where:
        rows.append(r"\intertext{where:}")
        rows.extend(f"{latex_of(sympy.Symbol(s))} &= {latex_of(d, wrap=True)}" for s, d in form.where)
    return rows


def _torque_markdown(form: CompactForm) -> str:
    parts = [f"$$\n\\tau_{{{k}}} = {latex_of(e)}\n$$" for k, e in enumerate(form.expr, start=1)]
    if form.where:
        parts.append("where:")
        parts.extend(f"$$\n{latex_of(sympy.Symbol(s))} = {latex_of(d)}\n$$" for s, d in form.where)
    return "\n\n".join(parts)


def _mathjax_rows(rows: list[str]) -> list[str]:
    return [r"&\text{where:}" if r == r"\intertext{where:}" else r for r in rows]


def _latex_text(text: str) -> str:
    """Text for LaTeX, with its special characters escaped."""
    replace = {
        "\\": r"\textbackslash{}",
        "{": r"\{",
        "}": r"\}",
        "$": r"\$",
        "&": r"\&",
        "#": r"\#",
        "_": r"\_",
        "%": r"\%",
        "^": r"\^{}",
        "~": r"\~{}",
    }
    return "".join(replace.get(c, c) for c in text).replace(r"\^{}2", "$^2$")


def _latex_comment(text: str) -> str:
    return text.replace("\n", " ")


def derivation(model: KinematicModel, frame: int = 0, quantities=QUANTITIES) -> Derivation:
    """The compact forms of ``quantities`` of ``frame`` (0: tool in ``{0}``).

    Parameters
    ----------
    model : KinematicModel
    frame : int
        0: the tool frame ``{n+1}`` in ``{0}`` (its location, and ``v``,
        ``omega``, ``v_dot``, ``omega_dot`` expressed in ``{0}``); ``i`` in
        1..n+1: frame ``{i}``'s location in ``{0}`` and its own velocities and
        accelerations expressed in ``{i}``.
    quantities : sequence of str
        Of :data:`kinerr.symbolic.QUANTITIES` (all by default).

    Returns
    -------
    Derivation
        The matrices and their σ-forms (:func:`compact_form`): lengths in mm,
        angles in rad, velocities in mm/s and rad/s, accelerations in mm/s^2
        and rad/s^2; printed as text, LaTeX, Markdown or JSON.

    Raises
    ------
    kinerr.errors.KinerrError
        ``frame`` out of range.
    """
    matrices = frame_matrices(model, frame)
    quantities = tuple(quantities)
    forms = {q: compact_form(matrices[q]) for q in quantities}
    return Derivation(
        title=f"{model.robot.title} ({model.robot.name})",
        n=model.robot.n,
        frame=frame,
        quantities=quantities,
        matrices={q: matrices[q] for q in quantities},
        forms=forms,
    )


def torque_derivation(model: DynamicModel, g=None) -> Derivation:
    """The joint torques ``tau_1..tau_n`` (N m; N for a prismatic joint) in
    their compact form, as a :class:`Derivation` of the one quantity
    :data:`TORQUES` (beyond the σ-form's budget, common subexpressions only);
    ``g`` (mm/s^2, a SymEngine number) is put in for the symbol ``g``."""
    tau = list(model.tau)
    if g is not None:
        tau = substitute_together(tau, {model.symbols.g: g})
    tau = se.Matrix(len(tau), 1, tau)
    return Derivation(
        title=f"{model.robot.title} ({model.robot.name})",
        n=model.robot.n,
        frame=0,
        quantities=(TORQUES,),
        matrices={TORQUES: tau},
        forms={TORQUES: compact_form(tau)},
    )


def model_latex(model: KinematicModel) -> str:
    """Jupyter's display of a model: its base-frame results in the compact σ-form."""
    return derivation(model)._repr_latex_()


# The symbolic layer below does not know this one; its result object gets its
# notebook display here, where the σ-form is (imported with kinerr itself).
KinematicModel._repr_latex_ = model_latex

__all__ = [
    "QUANTITY_INFO",
    "TORQUES",
    "CompactForm",
    "Derivation",
    "derivation",
    "frame_matrices",
    "model_latex",
    "parse_quantities",
    "torque_derivation",
]
