"""The README's Python examples run, in order, as a reader would paste them."""

from __future__ import annotations

import re

from helpers import ROOT

README = (ROOT / "README.md").read_text("utf-8")
BLOCKS = re.findall(r"^```python\n(.*?)^```", README, re.S | re.M)


def test_readme_python_examples_run():
    assert len(BLOCKS) >= 3
    namespace: dict = {}
    for k, block in enumerate(BLOCKS):
        try:
            exec(compile(block, f"README.md python block {k + 1}", "exec"), namespace)
        except Exception as exc:  # the block's number in the message
            raise AssertionError(f"README python block {k + 1} fails: {type(exc).__name__}: {exc}") from exc


def test_readme_examples_import_from_the_top_level_api():
    imports = [
        line for block in BLOCKS for line in block.splitlines() if line.startswith(("from kinerr", "import kinerr"))
    ]
    assert imports
    assert all(line.startswith(("from kinerr import", "import kinerr")) for line in imports), imports
