"""The recursive form section: the models as their recursion, link by link
(``kinerr derive --form recursive``), beside the closed form's operations."""

from __future__ import annotations

from kinerr.display import RecursiveForm

from .content import Report
from .markup import escape, table


def recursive_section(report: Report) -> str:
    """The models as their recursion (``kinerr derive --form recursive``), with
    the operations each needs beside those of the closed form written out."""
    forms: tuple[RecursiveForm, ...] = report.recursive
    if not forms:
        return ""

    def what(form: RecursiveForm) -> str:
        return "joint torques" if form.quantities == ("tau",) else "end effector in {0} (all six quantities)"

    rows = [
        [
            what(f),
            f"{len(f.assignments):,}",
            f"{f.operations.multiplications:,}",
            f"{f.operations.additions:,}",
            f"{f.closed_operations.multiplications:,}",
            f"{f.closed_operations.additions:,}",
        ]
        for f in forms
    ]
    parts = [
        '<section id="recursive"><h2>Recursive form</h2>',
        "<p>The same models as their recursion, link by link: named intermediate variables, every product "
        "by 0 or 1 and every vanishing term removed (the customized symbolic model of SYMORO), as "
        "<code>kinerr derive --form recursive</code> prints it. Angles in rad, lengths in mm; "
        "s(x) = sin(x), c(x) = cos(x).</p>",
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
    for form in forms:
        parts.append(f"<details><summary>{escape(what(form))}</summary><pre>{escape(form.to_text())}</pre></details>")
    parts.append("</section>")
    return "".join(parts)
