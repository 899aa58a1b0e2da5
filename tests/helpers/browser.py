"""Headless Chromium for the tests of the HTML report and of the plots' HTML view.

* :func:`chromium`: the browser's path (skipped outside CI when it is not
  installed; CI installs the Debian package ``chromium``);
* :func:`watch_in_chromium`: open a page with a watcher of script errors and
  Plotly's figures, and read the watcher's record back from ``--dump-dom``;
* :func:`run_browser`: one browser command, its output captured;
* :func:`html_tags`: the start tags of an HTML text with their attributes;
* :data:`LAYOUT_CHECK`: a script that measures a report's layout (MathML included).
"""

import json
import os
import shutil
import subprocess
from html.parser import HTMLParser

import pytest


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def html_tags(text: str) -> list:
    """``[(tag, {attribute: value})]`` of every start tag of ``text``."""
    parser = _Tags()
    parser.feed(text)
    return parser.tags


def chromium() -> str:
    """The path of headless Chromium (skipped outside CI when it is not installed)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CI"):
        pytest.fail("Chromium is not installed (CI installs the Debian package 'chromium')")
    pytest.skip("Chromium is not installed")


#: Recorded from the first line of <head>: every script error, rejected promise
#: and console.error, then (after the page has loaded and drawn) whether Plotly
#: drew the figure; written into the DOM for --dump-dom.
_WATCH = """<script>
window.kinerrErrors = [];
window.addEventListener("error", function (e) { window.kinerrErrors.push(String(e.message)); });
window.addEventListener("unhandledrejection", function (e) { window.kinerrErrors.push(String(e.reason)); });
(function () { var original = console.error; console.error = function () {
  window.kinerrErrors.push(Array.from(arguments).join(" ")); original.apply(console, arguments); }; })();
window.addEventListener("load", function () { setTimeout(function () {
  var plots = document.querySelectorAll(".js-plotly-plot");
  var out = document.createElement("pre"); out.id = "kinerr-watch";
  out.textContent = JSON.stringify({errors: window.kinerrErrors, plots: plots.length,
    canvases: document.querySelectorAll(".js-plotly-plot canvas").length,
    traces: plots.length ? plots[0].data.length : 0});
  document.body.appendChild(out); }, 500); });
</script>"""

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",  # software WebGL for plotly's 3D scene, without a deprecation message
    "--enable-logging=stderr",
    "--v=0",
]


def watch_in_chromium(page, tmp_path, name: str) -> tuple[dict, list[str]]:
    """Open ``page`` (HTML text) with the watcher in headless Chromium: the watcher's
    record and Chromium's logged console lines that report an uncaught error."""
    browser = chromium()
    probe = tmp_path / f"{name}.html"
    probe.write_text(page.replace("<head>", "<head>" + _WATCH, 1), "utf-8")
    result = subprocess.run(
        [
            browser,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={tmp_path / ('profile-' + name)}",
            "--virtual-time-budget=15000",
            "--dump-dom",
            probe.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert 'id="kinerr-watch">{' in result.stdout, result.stderr[-2000:]
    record = json.loads(result.stdout.split('id="kinerr-watch">', 1)[1].split("</pre>", 1)[0])
    console = [line for line in result.stderr.splitlines() if "CONSOLE" in line and "Uncaught" in line]
    return record, console


def run_browser(command: list[str]) -> subprocess.CompletedProcess:
    """Run a browser command with its output captured (two minutes at most)."""
    return subprocess.run(command, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


#: Appended to a report (before ``</body>``): opens every ``<details>`` and measures the
#: layout inside the browser (MathML subscripts below their base's baseline and in a
#: smaller size, fractions stacked, maths, images and table rows laid out), written as
#: JSON into ``<pre id="kinerr-check">`` for ``--dump-dom``.
LAYOUT_CHECK = """<pre id="kinerr-check"></pre><script>
window.addEventListener("load", function () {
  document.querySelectorAll("details").forEach(function (d) { d.open = true; });
  var shifted = 0, smaller = 0, subs = document.querySelectorAll("msub");
  subs.forEach(function (s) {
    var base = s.children[0].getBoundingClientRect(), sub = s.children[1].getBoundingClientRect();
    if (sub.bottom > base.bottom + 1 && sub.height > 0) shifted++;  // below the base's baseline
    var size = function (e) { return parseFloat(getComputedStyle(e).fontSize); };
    if (size(s.children[1]) < 0.9 * size(s.children[0])) smaller++;  // in a smaller script size
  });
  var fractions = document.querySelectorAll("mfrac"), stacked = 0;
  fractions.forEach(function (f) {  // the numerator above the denominator, not beside it
    var top = f.children[0].getBoundingClientRect(), bottom = f.children[1].getBoundingClientRect();
    if (top.height > 0 && top.bottom <= bottom.top + 1) stacked++;
  });
  var images = Array.from(document.images);
  var maths = Array.from(document.querySelectorAll("math"));
  var rows = Array.from(document.querySelectorAll("table tr")).filter(function (r) {
    return r.getBoundingClientRect().height > 0; });
  document.getElementById("kinerr-check").textContent = JSON.stringify({
    msub: subs.length, msub_shifted: shifted, msub_smaller: smaller,
    mfrac: fractions.length, mfrac_stacked: stacked,
    math: maths.length, math_laid_out: maths.filter(function (m) {
      var b = m.getBoundingClientRect(); return b.width > 0 && b.height > 0; }).length,
    images: images.length, images_decoded: images.filter(function (i) {
      return i.complete && i.naturalWidth > 100 && i.getBoundingClientRect().width > 100; }).length,
    table_rows: rows.length, height: document.documentElement.scrollHeight});
});
</script></body>"""
