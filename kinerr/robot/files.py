"""Reading the files a user names: robot files, URDF, CSV data, saved workspaces.

Only a regular file is read (not ``/dev/zero``, a FIFO or a directory), and
only up to a size given by the caller, both checked before and while reading,
so that no input makes kinerr read without end.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from kinerr.errors import KinerrError


def read_bounded(path: str | Path, what: str, max_bytes: int) -> bytes:
    """The bytes of the file at ``path``, a regular file of at most ``max_bytes``.

    ``what`` names the file in messages ("robot file", "workspace", ...).
    """
    path = Path(path)
    name = repr(str(path))
    try:
        info = path.stat()
    except FileNotFoundError:
        raise KinerrError(f"{what} {name} not found") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise KinerrError(f"cannot read {what} {name}: {getattr(exc, 'strerror', None) or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        raise KinerrError(f"cannot read {what} {name}: not a regular file")
    if info.st_size > max_bytes:
        raise KinerrError(f"{what} {name} has {info.st_size} bytes, more than the {max_bytes} kinerr reads")
    try:
        # O_NONBLOCK: should the path have become a FIFO since stat, opening it does not wait.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        with os.fdopen(fd, "rb") as file:
            if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
                raise KinerrError(f"cannot read {what} {name}: not a regular file")
            content = file.read(max_bytes + 1)
    except FileNotFoundError:
        raise KinerrError(f"{what} {name} not found") from None
    except OSError as exc:
        raise KinerrError(f"cannot read {what} {name}: {exc.strerror or exc}") from None
    if len(content) > max_bytes:
        raise KinerrError(f"{what} {name} has more than the {max_bytes} bytes kinerr reads")
    return content


def read_bounded_text(path: str | Path, what: str, max_bytes: int, encoding: str = "utf-8") -> str:
    """:func:`read_bounded`, decoded (``"utf-8-sig"`` also drops a byte-order mark)."""
    data = read_bounded(path, what, max_bytes)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise KinerrError(f"cannot read {what} {str(path)!r}: {exc}") from None
