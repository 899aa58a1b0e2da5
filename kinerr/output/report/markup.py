"""The HTML of the report's pages, apart from their content: the style sheet,
escaped text, numbers, tables, embedded PNG images."""

from __future__ import annotations

import base64
import html

STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 2em auto; max-width: 72em; padding: 0 1em;
       color: #222; line-height: 1.4; font-variant-ligatures: none; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #bbb; margin-top: 2em; } h3 { margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
th { background: #f0f0f0; } td.text, th.text { text-align: left; }
.eq { overflow-x: auto; padding: 0.25em 0; } .eq math { math-style: normal; font-size: 1.1em; }
.where { margin-left: 2em; color: #333; }
img { max-width: 100%; border: 1px solid #ddd; } .note { color: #555; font-size: 0.92em; }
details summary { cursor: pointer; font-weight: bold; margin: 0.5em 0; }
.row { display: flex; flex-wrap: wrap; gap: 0 2em; align-items: flex-start; }
table.dh-calibrated td:nth-child(3) { text-align: left; color: #555; }
@page { size: A4; margin: 15mm; }
@media print { body { margin: 0; max-width: none; } nav { display: none; } h2, h3 { break-after: avoid; }
               table, img { break-inside: avoid; } }
"""


def escape(text) -> str:
    """``text`` (any value, as ``str``) escaped for HTML."""
    return html.escape(str(text))


def number(x: float, digits: int = 6) -> str:
    """``x`` to ``digits`` significant digits (``%g``)."""
    return f"{x:.{digits}g}"


def optional(value, digits: int = 6) -> str:
    """:func:`number`, or ``–`` for None."""
    return "–" if value is None else number(value, digits)


def _cells(tag: str, values, text: set) -> str:
    """``<tag>`` cells of ``values``; those of the indices in ``text`` left-aligned."""
    return "".join(
        f'<{tag} class="text">{escape(v)}</{tag}>' if k in text else f"<{tag}>{escape(v)}</{tag}>"
        for k, v in enumerate(values)
    )


def table(header: list[str], rows: list[list], text_columns: int | tuple = 1) -> str:
    """An HTML table; ``text_columns`` the number of leading text (left-aligned)
    columns, or a tuple of their indices."""
    text = set(range(text_columns)) if isinstance(text_columns, int) else set(text_columns)
    body = "".join(f"<tr>{_cells('td', row, text)}</tr>" for row in rows)
    return f"<table><thead><tr>{_cells('th', header, text)}</tr></thead><tbody>{body}</tbody></table>"


def image(name: str, png: bytes, alt: str) -> str:
    """A PNG image inline (a ``data:`` URI), ``id="plot-<name>"``, with its ``alt`` text."""
    data = base64.b64encode(png).decode("ascii")
    return f'<p><img id="plot-{name}" alt="{escape(alt)}" src="data:image/png;base64,{data}"></p>'
