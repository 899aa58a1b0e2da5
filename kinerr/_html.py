"""HTML tables for Jupyter's display of results (``_repr_html_``).

Layer 0: plain strings and numbers in, HTML out, so that a result class of
any layer can give itself a notebook view without importing upward. The
output is well-formed XML (no void elements, no HTML-only entities), every
text escaped, and the numbers formatted as the command line's tables format
them:

* :func:`fixed`: six decimals, the exponent form from 10^9 up (the
  nominal / real / delta tables of ``kinerr analyze`` and ``kinerr dynamics``);
* :func:`general`: six significant digits (the statistics of ``kinerr
  tolerance``, the sensitivities of ``kinerr dynamics --sensitivity``).

>>> html = table(["quantity", "value"], [["a < b", 1.5]], units=["", "mm"])
>>> "<th>value (mm)</th>" in html, "a &lt; b" in html, ">1.500000</td>" in html
(True, True, True)
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from numbers import Integral, Real

#: Numbers from this magnitude up are written in exponent form by :func:`fixed` (as the CLI's tables).
EXPONENT_FROM = 1e9


def escape(text) -> str:
    """``text`` (any object, by ``str``) with ``& < > " '`` escaped for HTML and XML."""
    return html.escape(str(text), quote=True)


def _nonfinite(value: float) -> str | None:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return None


def fixed(value) -> str:
    """``value`` with six decimals, or ``%.9e`` from :data:`EXPONENT_FROM` up (``kinerr analyze``'s cells)."""
    value = float(value)
    special = _nonfinite(value)
    if special:
        return special
    return f"{value:.6f}" if abs(value) < EXPONENT_FROM else f"{value:.9e}"


def general(value) -> str:
    """``value`` with six significant digits (``%.6g``)."""
    value = float(value)
    return _nonfinite(value) or f"{value:.6g}"


def vector(values, unit: str = "") -> str:
    """``[a, b, c]`` with ``%g`` numbers (the CLI's input lines), and the unit after it."""
    text = "[" + ", ".join(f"{float(v):g}" for v in values) + "]"
    return f"{text} {unit}" if unit else text


class Raw(str):
    """A cell already written in HTML (not escaped again); build it from escaped parts only."""


def _cell(value, number) -> str:
    if isinstance(value, Raw):
        return f'<td style="text-align:left">{value}</td>'
    if value is None:
        return "<td></td>"
    if isinstance(value, bool) or isinstance(value, str):
        return f'<td style="text-align:left">{escape(value)}</td>'
    if isinstance(value, Integral):
        return f'<td style="text-align:right">{int(value)}</td>'
    if isinstance(value, Real):
        return f'<td style="text-align:right">{number(value)}</td>'
    return f'<td style="text-align:left">{escape(value)}</td>'


def table(
    header: Sequence[str],
    rows: Sequence[Sequence],
    units: Sequence[str] | None = None,
    caption: str | None = None,
    number=fixed,
) -> str:
    """One ``<table>``: ``header`` titles (with ``units[k]`` in parentheses where
    given and not empty), then one ``<tr>`` per row.

    A cell is text (escaped, left-aligned), an integer (as is), a real number
    (``number``: :func:`fixed` or :func:`general`, right-aligned), None (empty)
    or :class:`Raw` HTML.
    """
    titles = []
    for k, title in enumerate(header):
        unit = units[k] if units is not None and k < len(units) else ""
        titles.append(f"<th>{escape(title)}{f' ({escape(unit)})' if unit else ''}</th>")
    parts = ['<table class="kinerr">']
    if caption:
        parts.append(f"<caption>{escape(caption)}</caption>")
    parts.append("<thead><tr>" + "".join(titles) + "</tr></thead><tbody>")
    parts.extend("<tr>" + "".join(_cell(v, number) for v in row) + "</tr>" for row in rows)
    parts.append("</tbody></table>")
    return "".join(parts)


def configuration(q, qd, qdd, dq=None, extra: Sequence[tuple[str, str, str]] = ()) -> str:
    """The inputs of a result as a table of ``(input, values, unit)`` rows: ``q``
    (deg | mm), ``qd`` (deg/s | mm/s), ``qdd`` (deg/s^2 | mm/s^2), ``dq`` (deg | mm)
    when given, then the ``extra`` rows (already text)."""
    rows = [["q", vector(q), "deg | mm"], ["qd", vector(qd), "deg/s | mm/s"], ["qdd", vector(qdd), "deg/s^2 | mm/s^2"]]
    if dq is not None:
        rows.append(["dq", vector(dq), "deg | mm"])
    rows.extend([list(row) for row in extra])
    return table(["input", "values", "unit"], rows)


def named(pairs) -> str:
    """``name = value, ...`` of ``(name, value)`` pairs (``%g``), or ``none``."""
    return ", ".join(f"{k} = {float(v):g}" for k, v in pairs) or "none"


def paragraph(text: str) -> str:
    """``<p>`` with ``text`` escaped."""
    return f"<p>{escape(text)}</p>"


def block(title: str, *parts: str, notes: Sequence[str] = ()) -> str:
    """A result's view: a bold title, the HTML ``parts`` (tables, paragraphs),
    then ``notes`` as small paragraphs (escaped), in one ``<div>``."""
    body = "".join(parts)
    foot = "".join(f'<p style="font-size:smaller">{escape(n)}</p>' for n in notes)
    return f'<div class="kinerr-result"><p><strong>{escape(title)}</strong></p>{body}{foot}</div>'


__all__ = [
    "EXPONENT_FROM",
    "Raw",
    "block",
    "configuration",
    "escape",
    "fixed",
    "general",
    "named",
    "paragraph",
    "table",
    "vector",
]
