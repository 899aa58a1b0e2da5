"""The recursive form as a document: its assignments and outputs, and their printers.

A :class:`RecursiveForm` (made by :func:`kinerr.display.recursive.recursive_form`
or :func:`kinerr.display.recursive_dynamics.recursive_dynamics`) prints itself as
text, LaTeX (a document, a fragment, Jupyter's ``_repr_latex_``), Markdown and
JSON; :func:`latex_variable` is the LaTeX of one of its variable names (the
names: :mod:`kinerr.display.recursive`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import symengine as se

from .compact import align_environment, latex_component_label
from .derivation import QUANTITY_INFO, frame_labels, latex_name
from .operation_counts import Operations
from .printing import latex_of, text_of


@dataclass(frozen=True)
class Assignment:
    """``name = expr``: ``expr`` in the model's symbols and earlier variables."""

    name: str
    expr: se.Basic
    section: str


@dataclass(frozen=True)
class RecursiveForm:
    """A model as its recursion: assignments link by link, then the outputs.

    Attributes
    ----------
    title : str
    n : int
        Number of joints.
    frame : int
        0 (tool in ``{0}``) or ``i`` (frame ``{i}`` in itself); 0 for the torques.
    quantities : tuple of str
        Of :data:`kinerr.symbolic.QUANTITIES`, or ``("tau",)``.
    assignments : tuple of Assignment
        In order: each uses only the model's symbols and earlier names.
    outputs : dict of str to list of (label, expression)
        Per quantity, its components (``v_x``, ``rotation_12``, ``tau_3``), in
        the assignments' names.
    operations, closed_operations : Operations
        Of this form, and of the closed form written out (module docstring).
    gravity : str or None
        How ``vd_0`` was seeded, for the header (None: ``vd_0 = 0``).
    """

    title: str
    n: int
    frame: int
    quantities: tuple
    assignments: tuple
    outputs: dict
    operations: Operations
    closed_operations: Operations
    gravity: str | None = None

    def heading(self, quantity: str) -> str:
        if quantity == "tau":
            return "joint torques [N m; N for a prismatic joint]"
        description, unit, _, _ = QUANTITY_INFO[quantity]
        expressed, which = frame_labels(self.n, self.frame)
        if quantity in ("position", "rotation"):
            where = f"of frame {{{which}}} in {{0}}"
        else:
            where = f"of frame {{{which}}}, expressed in {{{expressed}}}"
        return f"{description} {where}" + (f" [{unit}]" if unit != "1" else "")

    def _latex_output(self, quantity: str, label: str) -> str:
        if quantity == "tau":
            return rf"\tau_{{{label.split('_')[1]}}}"
        index = label.split("_", 1)[1] if "_" in label else ""
        return latex_component_label(latex_name(quantity, self.n, self.frame), index)

    def latex_names(self) -> dict:
        """``{variable: LaTeX}`` for the printers."""
        return {a.name: latex_variable(a.name) for a in self.assignments}

    def sections(self) -> list[tuple[str, list]]:
        """``[(section, [Assignment, ...]), ...]`` in order."""
        out = []
        for a in self.assignments:
            if not out or out[-1][0] != a.section:
                out.append((a.section, []))
            out[-1][1].append(a)
        return out

    def operations_text(self) -> str:
        return (
            f"recursive form: {self.operations.to_text()}; closed form written out: {self.closed_operations.to_text()}"
        )

    def header_lines(self) -> list[str]:
        what = "joint torques" if self.quantities == ("tau",) else self.frame_description()
        lines = [
            f"{self.title}: {what}, recursive form ({len(self.assignments)} assignments)",
            "angles in rad, lengths in mm; s(x) = sin(x), c(x) = cos(x)",
        ]
        if self.gravity:
            lines.append(self.gravity)
        return lines

    def frame_description(self) -> str:
        _, which = frame_labels(self.n, self.frame)
        return f"tool frame {{{which}}} in frame {{0}}" if self.frame == 0 else f"frame {{{which}}} in itself"

    def to_text(self) -> str:
        lines = [*self.header_lines(), "operations: " + self.operations_text(), ""]
        for section, assignments in self.sections():
            lines.append(section + ":")
            lines.extend(f"  {a.name} = {text_of(a.expr)}" for a in assignments)
            lines.append("")
        for q in self.quantities:
            lines.append(self.heading(q) + ":")
            lines.extend(f"  {label} = {text_of(e)}" for label, e in self.outputs[q])
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"

    def latex_blocks(self, wrap: bool = True) -> list[tuple[str, list[str]]]:
        """``[(title, rows), ...]``: one block per section, then one per quantity,
        each row ``lhs &= rhs`` in LaTeX (``wrap``: long right-hand sides broken)."""
        names = self.latex_names()  # once: every row is printed with the same names
        blocks = [
            (section, [f"{latex_variable(a.name)} &= {latex_of(a.expr, wrap=wrap, names=names)}" for a in assignments])
            for section, assignments in self.sections()
        ]
        for q in self.quantities:
            rows = [
                f"{self._latex_output(q, label)} &= {latex_of(e, wrap=wrap, names=names)}"
                for label, e in self.outputs[q]
            ]
            blocks.append((self.heading(q), rows))
        return blocks

    def latex_body(self) -> str:
        """The program as ``align*`` environments: one per section, then one per quantity."""
        parts = [f"% {title}\n" + align_environment(rows) for title, rows in self.latex_blocks()]
        return "\n\n".join(parts) + "\n"

    def to_latex(self, fragment: bool = False) -> str:
        """A complete LaTeX document (``amsmath``), or only the equations."""
        ops = _latex_text(self.operations_text())
        if fragment:
            return f"% kinerr: {self.title}, recursive form; {self.operations_text()}\n" + self.latex_body()
        body = [
            f"\\subsection*{{{_latex_text(title)}}}\n" + align_environment(rows) for title, rows in self.latex_blocks()
        ]
        header = self.header_lines()
        return (
            "\\documentclass[10pt]{article}\n\\usepackage{amsmath}\n\\allowdisplaybreaks\n"
            "\\setlength{\\textwidth}{16cm}\\setlength{\\oddsidemargin}{0cm}\n"
            "\\begin{document}\n"
            f"\\section*{{{_latex_text(header[0])}}}\n"
            "Angles are in radians, lengths in mm; $\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$; "
            "$dq_{i}$ and $dl_{j}$ are the errors of $q_{i}$ and $l_{j}$. "
            + "".join(_latex_text(line) + ". " for line in header[2:])
            + f"Operations: {ops}.\n\n"
            + "\n\n".join(body)
            + "\n\\end{document}\n"
        )

    def _repr_latex_(self) -> str:
        """Jupyter: one ``align*`` environment (MathJax), a heading row per link and per quantity."""
        rows = []
        for title, block in self.latex_blocks():
            rows.append(rf"&\text{{{_latex_text(title)}}}")
            rows.extend(block)
        return align_environment(rows)

    def to_markdown(self) -> str:
        parts = [
            f"# {self.header_lines()[0]}",
            "Angles in rad, lengths in mm; $\\mathrm{s}(x) = \\sin x$, $\\mathrm{c}(x) = \\cos x$.",
        ]
        parts.extend(self.header_lines()[2:])
        parts.append("Operations: " + self.operations_text() + ".")
        for title, rows in self.latex_blocks(wrap=False):
            parts.append(f"## {title}\n\n$$\n\\begin{{aligned}}\n" + " \\\\\n".join(rows) + "\n\\end{aligned}\n$$")
        return "\n\n".join(parts) + "\n"

    def to_dict(self) -> dict:
        """JSON-ready: the assignments ``[[name, expr], ...]`` in order (SymEngine's
        syntax), the outputs per quantity, and the operation counts."""
        return {
            "assignments": [[a.name, str(a.expr)] for a in self.assignments],
            "sections": [[section, len(items)] for section, items in self.sections()],
            "outputs": {q: {label: str(e) for label, e in self.outputs[q]} for q in self.quantities},
            "operations": {
                "recursive": self.operations.to_dict(),
                "closed_written_out": self.closed_operations.to_dict(),
            },
        }


_LATEX_STEMS = {"w": r"\omega", "wd": r"\dot{\omega}", "vd": r"\dot{v}", "tau": r"\tau"}
_VARIABLE = re.compile(r"^([A-Za-z]+)(\d.*)$")


def latex_variable(name: str) -> str:
    """LaTeX of a variable of the recursive form: ``wd3x`` -> ``\\dot{\\omega}_{3x}``,
    ``R0_3_12`` -> ``{}^{0}R_{3,12}``, ``U3_1`` -> ``U_{3,1}``; a trailing ``_`` is a prime.

    >>> latex_variable("wd3x"), latex_variable("R0_3_12"), latex_variable("U3_1")
    ('\\\\dot{\\\\omega}_{3x}', '{}^{0}R_{3,12}', 'U_{3,1}')
    """
    bare = name.rstrip("_")
    primes = "'" * (len(name) - len(bare))
    if bare.startswith(("R0_", "p0_")):
        _, rest = bare.split("_", 1)
        return f"{{}}^{{0}}{bare[0]}_{{{rest.replace('_', ',')}}}{primes}"
    match = _VARIABLE.match(bare)
    if match is None:
        return bare + primes
    stem, rest = match.groups()
    return f"{_LATEX_STEMS.get(stem, stem)}_{{{rest.replace('_', ',')}}}{primes}"


def _latex_text(text: str) -> str:
    replace = {"{": r"\{", "}": r"\}", "_": r"\_", "%": r"\%", "&": r"\&", "#": r"\#", "$": r"\$", "^": r"\^{}"}
    return "".join(replace.get(c, c) for c in text)
