"""Writing output files so that a failed run leaves no partial file.

Every file kinerr writes goes to a temporary file in the target's folder,
then is renamed over the target (an atomic step on POSIX file systems): a
reader sees the old file or the complete new one, never a part.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from kinerr.errors import KinerrError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomically(path: str | Path, text: str | bytes) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    mode = "wb" if isinstance(text, bytes) else "w"
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise KinerrError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give what open() would
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp)
        raise KinerrError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    except BaseException:
        os.unlink(tmp)
        raise
