"""The report as a PDF (``kinerr report -o report.pdf``): the page of
:func:`~kinerr.output.report.page.report_html` printed by headless Chromium
(``--print-to-pdf``), the browser that lays out its MathML natively, so the
PDF is the report as a browser shows it (the static page: the picture of the
robot as its PNG; ``<details>`` collapsed, as on screen).

The browser: ``$KINERR_BROWSER`` if set, else the first of :data:`BROWSERS` on
the ``PATH``; without one, a one-line :class:`~kinerr.errors.KinerrError`."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from kinerr.errors import KinerrError

#: The browsers looked for on the PATH, in this order.
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")

#: The environment variable naming the browser (a path or a name on the PATH).
BROWSER_ENV = "KINERR_BROWSER"

#: Seconds the browser may take to print the page.
PRINT_TIMEOUT = 300


def find_browser() -> str:
    """The path of headless Chromium (or Chrome), or a :class:`KinerrError` of one line."""
    named = os.environ.get(BROWSER_ENV, "").strip()
    if named:
        path = shutil.which(named)
        if path is None:
            raise KinerrError(f"cannot write a PDF: {BROWSER_ENV}={named!r} is not a program on this machine")
        return path
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    raise KinerrError(
        "cannot write a PDF: no Chromium or Chrome on this machine (looked for "
        + ", ".join(BROWSERS)
        + f" and ${BROWSER_ENV}); install one (Debian: apt-get install chromium) "
        "or write the HTML report (-o report.html)"
    )


def pdf_from_html(html: str, browser: str | None = None) -> bytes:
    """``html`` (a self-contained page) printed to PDF by headless Chromium: the PDF's bytes.

    Raises
    ------
    KinerrError
        No browser (:func:`find_browser`), or the browser failed or wrote no PDF
        (its last line of output in the message).
    """
    browser = browser or find_browser()
    with tempfile.TemporaryDirectory(prefix="kinerr-pdf-") as folder:
        page = Path(folder) / "report.html"
        out = Path(folder) / "report.pdf"
        page.write_text(html, "utf-8")
        command = [
            browser,
            "--headless",
            "--no-sandbox",  # as root (CI, containers) Chromium refuses to start with its sandbox
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-pdf-header-footer",
            f"--user-data-dir={Path(folder) / 'profile'}",
            f"--print-to-pdf={out}",
            page.as_uri(),
        ]
        try:
            result = subprocess.run(
                command, capture_output=True, text=True, timeout=PRINT_TIMEOUT, stdin=subprocess.DEVNULL
            )
        except subprocess.TimeoutExpired:
            raise KinerrError(
                f"cannot write a PDF: {browser} did not print the page within {PRINT_TIMEOUT} s"
            ) from None
        except OSError as e:
            raise KinerrError(f"cannot write a PDF: {browser} did not start ({e.strerror or e})") from None
        data = out.read_bytes() if out.exists() else b""
        if not data.startswith(b"%PDF"):
            lines = [line for line in (result.stderr or "").splitlines() if line.strip()]
            last = lines[-1].strip() if lines else f"exit status {result.returncode}"
            raise KinerrError(f"cannot write a PDF: {browser} wrote none ({last[:300]})")
        return data
