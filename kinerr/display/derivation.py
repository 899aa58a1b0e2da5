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

from kinerr.errors import KinerrError
from kinerr.symbolic import QUANTITIES, KinematicModel, rotation_part, translation_part

from .compact import CompactForm, align_environment, compact_form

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
        description, unit, _, _ = QUANTITY_INFO[quantity]
        expressed, which = frame_labels(self.n, self.frame)
        if quantity in ("position", "rotation"):
            where = f"of frame {{{which}}} in {{0}}"
        else:
            where = f"of frame {{{which}}}, expressed in {{{expressed}}}"
        return f"{description} {where}" + (f" [{unit}]" if unit != "1" else "")

    def frame_description(self) -> str:
        _, which = frame_labels(self.n, self.frame)
        return (
            f"tool frame {{{which}}} in frame {{0}}"
            if self.frame == 0
            else f"frame {{{which}}} in itself (its location in {{0}})"
        )

    def to_text(self, full: bool = False) -> str:
        """For a terminal: each quantity's compact form (or, with ``full``,
        the full expressions), with ``s = sin``, ``c = cos``."""
        lines = [
            f"{self.title}: {self.frame_description()}",
            "angles in rad inside the expressions; s(x) = sin(x), c(x) = cos(x)",
            "",
        ]
        for q in self.quantities:
            lines.append(self.heading(q) + ":")
            if full:
                M = self.matrices[q]
                for (label, _), e in zip(self.forms[q].components(q), M):
                    lines.append(f"  {label} = {e}")
            else:
                lines.extend("  " + line for line in self.forms[q].to_text(q).splitlines())
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"

    def latex_body(self, intertext: bool = True) -> str:
        """The equations: one ``align*`` environment per quantity, preceded by a comment."""
        parts = []
        for q in self.quantities:
            rows = self.forms[q].latex_rows(latex_name(q, self.n, self.frame))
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
            rows = self.forms[q].latex_rows(latex_name(q, self.n, self.frame))
            sections.append(
                f"\\subsection*{{{_latex_text(self.heading(q))}: ${latex_name(q, self.n, self.frame)}$}}\n"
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
            rows.extend(_mathjax_rows(self.forms[q].latex_rows(latex_name(q, self.n, self.frame))))
        return align_environment(rows)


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
    """The compact forms of ``quantities`` of ``frame`` (0: tool in ``{0}``)."""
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


def model_latex(model: KinematicModel) -> str:
    """Jupyter's display of a model: its base-frame results in the compact σ-form."""
    return derivation(model)._repr_latex_()


# The symbolic layer below does not know this one; its result object gets its
# notebook display here, where the σ-form is (imported with kinerr itself).
KinematicModel._repr_latex_ = model_latex

__all__ = [
    "QUANTITY_INFO",
    "CompactForm",
    "Derivation",
    "derivation",
    "frame_matrices",
    "model_latex",
    "parse_quantities",
]
