"""Numeric CSV files with a header row: the reader shared by trajectory and
measurement files.

Blank lines are skipped, a UTF-8 byte-order mark is ignored, every cell must be
a finite number, and every message names the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Collection
from pathlib import Path

import numpy as np

from kinerr.errors import KinerrError
from kinerr.robot import number_from_text, read_bounded_text

#: Largest CSV file read (bytes); larger ones are refused before reading.
MAX_BYTES = 512 * 1024 * 1024


def read_text(path: str | Path, what: str) -> str:
    """The text of the CSV file at ``path``; ``what`` names it in messages ("trajectory file").

    Only regular files of at most :data:`MAX_BYTES` are read (not ``/dev/zero``, a FIFO, ...).
    """
    return read_bounded_text(path, what, MAX_BYTES, "utf-8-sig")


def numeric_table(
    text: str, source: str, allowed: Collection[str], columns_help: str
) -> tuple[list[str], np.ndarray, list[int]]:
    """Header and numbers of a CSV text.

    Returns the column names (in file order), the numbers as an array
    (rows, columns) and the line number of each row. A column not in
    ``allowed`` is an error whose message lists ``columns_help``.
    """
    reader = csv.reader(io.StringIO(text.removeprefix("\ufeff")))
    rows = [(number, row) for number, row in enumerate(reader, start=1) if any(c.strip() for c in row)]
    if not rows:
        raise KinerrError(f"{source}: the file is empty (expected a header row {columns_help})")
    header_line, header = rows[0]
    names = [c.strip() for c in header]
    for name in names:
        if name not in allowed:
            raise KinerrError(f"{source}, line {header_line}: unknown column {name!r} (columns: {columns_help})")
        if names.count(name) > 1:
            raise KinerrError(f"{source}, line {header_line}: column {name!r} appears twice")
    data = np.empty((len(rows) - 1, len(names)))
    for k, (line, row) in enumerate(rows[1:]):
        if len(row) != len(names):
            raise KinerrError(f"{source}, line {line}: expected {len(names)} cells, got {len(row)}")
        data[k] = [number_from_text(c, f"{source}, line {line}, column {name}") for c, name in zip(row, names)]
    return names, data, [line for line, _ in rows[1:]]


def csv_text(header: list[str], columns: list[np.ndarray], digits: int | None = None) -> str:
    """CSV text of equal-length numeric columns: ``digits`` significant digits,
    or (None) the shortest text that reads back to the same float."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in np.column_stack(columns):
        writer.writerow([repr(float(x)) if digits is None else f"{x:.{digits}g}" for x in row])
    return out.getvalue()
