"""The recursive form section: the models as their recursion, link by link
(``kinerr derive --form recursive``) as MathML, collapsed behind ``<details>``,
beside the closed form's operations. With the default ``--equations recursive``
it is the report's equations section (``id="equations"``)."""

from __future__ import annotations

from kinerr.display import RecursiveForm

from .content import Report
from .equations import recursive_mathml
from .markup import escape, table


def _what(form: RecursiveForm) -> str:
    return "joint torques" if form.quantities == ("tau",) else "end effector in {0} (all six quantities)"


def recursive_section(report: Report) -> str:
    """The models as their recursion (``kinerr derive --form recursive``), with
    the operations each needs beside those of the closed form written out."""
    forms: tuple[RecursiveForm, ...] = report.recursive
    if not forms:
        return ""
    rows = [
        [
            _what(f),
            f"{len(f.assignments):,}",
            f"{f.operations.multiplications:,}",
            f"{f.operations.additions:,}",
            f"{f.closed_operations.multiplications:,}",
            f"{f.closed_operations.additions:,}",
        ]
        for f in forms
    ]
    equations = report.equation_form == "recursive"
    title = "Equations: the recursive form" if equations else "Recursive form"
    parts = [
        f'<section id="{"equations" if equations else "recursive"}"><h2>{title}</h2>',
        "<p>The models as their recursion, link by link: named intermediate variables, every product "
        "by 0 or 1 and every vanishing term removed (the customized symbolic model of SYMORO), as "
        "<code>kinerr derive --form recursive</code> prints it. Angles in rad, lengths in mm; every joint and "
        "length at its real value (q + dq, l + dl), the nominal model the same with every error 0; "
        "S<sub>i</sub>, C<sub>i</sub> the sine and cosine of joint i, R<sub>i,ab</sub> the rotation of {i} in "
        "{i−1}, r<sub>ic</sub> its origin, ω<sub>ic</sub>, v<sub>ic</sub> the velocities of {i} in {i}, "
        "U<sub>i,k</sub> shared subexpressions. Open a link to read its equations.</p>",
        table(
            [
                "model",
                "assignments",
                "multiplications",
                "additions",
                "closed form written out: multiplications",
                "additions",
            ],
            rows,
        ),
    ]
    if equations:
        parts.append(
            '<p class="note">The closed form with its σ definitions (thousands for a 6-joint robot, and '
            "minutes to compute): <code>kinerr report --equations compact</code>; written out: "
            "<code>--equations full</code>.</p>"
        )
    for form in forms:
        parts.append(
            f'<details class="model"><summary>{escape(_what(form))}: {len(form.assignments):,} assignments'
            f"</summary>{recursive_mathml(form)}</details>"
        )
    parts.append("</section>")
    return "".join(parts)
