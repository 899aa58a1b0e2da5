"""The sections of the error analyses: the first-order sensitivity ranking,
the Monte Carlo tolerance statistics and the trajectory."""

from __future__ import annotations

import numpy as np

from kinerr.numeric import DELTA_QUANTITIES, DELTA_UNITS, LABELS

from .content import Report
from .markup import escape, image, number, table

#: Rows of the sensitivity ranking shown per quantity.
RANKING_ROWS = 10


def sensitivity_section(report: Report) -> str:
    s = report.sensitivity
    contributions, linear, difference = s.contributions, s.linear, s.difference
    parts = [
        '<section id="sensitivity"><h2>Sensitivity: which error matters most</h2>',
        '<p class="note">First-order model: delta ≈ Σ<sub>j</sub> S<sub>j</sub> e<sub>j</sub> with '
        "S<sub>j</sub> = ∂(nominal − real)/∂e<sub>j</sub> at e = 0 (symbolic derivatives); errors ranked "
        "by |S<sub>j</sub> e<sub>j</sub>| at the example configuration and errors.</p>",
    ]
    for name in DELTA_QUANTITIES:
        unit = DELTA_UNITS[name]
        ranking = s.ranking(name)
        rows = []
        for rank, j in enumerate(ranking[:RANKING_ROWS], start=1):
            e, c = s.errors[j], contributions[name][:, j]
            rows.append(
                [
                    str(rank),
                    e.name,
                    f"{number(s.values[j])} {e.unit}",
                    *(f"{x:.6f}" for x in c),
                    f"{np.linalg.norm(c):.6f}",
                ]
            )
        for label, vec in (
            ("linear prediction", linear[name]),
            ("exact delta", s.exact[name]),
            ("exact − linear", difference[name]),
        ):
            rows.append(["", label, "", *(f"{x:.6f}" for x in vec), f"{np.linalg.norm(vec):.6f}"])
        more = len(ranking) - RANKING_ROWS
        parts.append(
            f"<h3>{escape(LABELS[name])} ({escape(unit)})</h3>"
            + table(["rank", "error", "value", "x", "y", "z", "|S_j e_j|"], rows, 3)
            + (f'<p class="note">… and {more} smaller contributions.</p>' if more > 0 else "")
        )
    parts.append(image("sensitivity_v", report.plots["sensitivity_v"], "contributions to |delta v|"))
    parts.append("</section>")
    return "".join(parts)


def tolerance_section(report: Report) -> str:
    t = report.tolerance
    if t is None:
        return (
            '<section id="tolerance"><h2>Tolerance analysis</h2><p>No tolerances: the robot file has no '
            "[tolerances] table and none were given.</p></section>"
        )
    rows = []
    for name in DELTA_QUANTITIES:
        st, bound = t.statistics[name], t.worst_case[name]
        rows.append(
            [
                LABELS[name],
                DELTA_UNITS[name],
                *(number(x) for x in (st.mean, st.std, st.p95, st.p99, st.max)),
                number(bound),
                f"{bound / st.max:.3f}" if st.max > 0 else "–",
            ]
        )
    described = ", ".join(f"{name} {tolerance}" for name, tolerance, _ in t.tolerances.given())
    strict = "" if t.tolerances.strict else " Normal tolerances enter the bound at 3 σ, so it is not strict."
    return "".join(
        [
            '<section id="tolerance"><h2>Tolerance analysis (Monte Carlo)</h2>',
            f"<p>{t.samples} samples, seed {t.seed}; tolerances: {escape(described)}. "
            "Errors without a tolerance are 0.</p>",
            table(["|delta|", "unit", "mean", "std", "p95", "p99", "max", "worst case", "worst case / max"], rows, 2),
            f'<p class="note">Worst case: ‖Σ<sub>j</sub> |S<sub>j</sub>| h<sub>j</sub>‖ from the first-order model, '
            f"h<sub>j</sub> the bound of error j.{strict}</p>",
            image("tolerance", report.plots["tolerance"], "tolerance statistics"),
            "</section>",
        ]
    )


def trajectory_section(report: Report) -> str:
    r = report.trajectory
    if r is None:
        return ""
    summary = r.summary()
    rows = [
        [
            LABELS[name],
            DELTA_UNITS[name],
            number(s["max"]),
            number(s["t_at_max"], 4),
            number(s["rms"]),
            ", ".join(f"{x['error']} ({x['max_contribution']:.4g})" for x in s["top_sources"]),
        ]
        for name, s in summary.items()
    ]
    tr = r.trajectory
    return "".join(
        [
            '<section id="trajectory"><h2>Trajectory</h2>',
            f"<p>{len(tr)} samples, t = {tr.t[0]:g} … {tr.t[-1]:g} s; {escape(tr.source)}; the example's errors.</p>",
            table(["|delta|", "unit", "max", "at t (s)", "rms", "top sources (max |S_j e_j|)"], rows, 2),
            image("delta_norms", report.plots["delta_norms"], "|delta| along the trajectory"),
            image("contributions", report.plots["contributions"], "top error sources along the trajectory"),
            "</section>",
        ]
    )
