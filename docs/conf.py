"""Sphinx configuration of kinerr's documentation site.

Build (warnings are errors, as in CI)::

    .venv/bin/python -m sphinx -W --keep-going -b html docs docs/_build/html

The robot file reference, the built-in robots, the command table, the API
pages and the copies of the notebooks are generated at build time by
``docs/_ext/kinerr_docs.py`` into ``docs/_generated/`` (git-ignored).
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))  # kinerr from this source tree, installed or not

import kinerr  # noqa: E402

project = "kinerr"
author = "The kinerr developers"
copyright = "The kinerr developers, MIT licence"
release = kinerr.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",
    "myst_nb",  # Markdown pages (it includes myst-parser) and the notebooks
    "kinerr_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "_generated/fragments", "jupyter_execute", "**.ipynb_checkpoints"]

html_theme = "furo"
html_title = f"kinerr {release}"

# Markdown (MyST): $...$ and $$...$$ for MathJax, headings as link targets.
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# The docstrings are numpy-style.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"show-inheritance": False}
autosummary_generate = False

# The notebooks of examples/ are executed at every build: a broken example fails it.
nb_execution_mode = "force"
nb_execution_raise_on_error = True
nb_execution_timeout = 300  # s per cell
nb_execution_in_temp = True  # the notebooks write only into a temporary folder
nb_kernel_rgx_aliases = {".*": "python3"}  # the kernel of this environment (ipykernel)
nb_merge_streams = True
