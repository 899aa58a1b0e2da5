"""What the tests share: independent oracles and helpers (no tests here).

Test modules import them as ``from helpers.oracles import numeric_recursion``
(``tests`` is on ``sys.path`` through ``pythonpath`` in pyproject.toml); no test
module imports from another test module. The shared models are fixtures of
``tests/conftest.py``.

* :mod:`helpers.oracles`: the plain NumPy recursion and Pinocchio, random robots;
* :mod:`helpers.chain_oracle`: numeric placements and Pinocchio for any chain form;
* :mod:`helpers.dynamics_oracle`: joint torques from Pinocchio, random mass properties;
* :mod:`helpers.analysis_fixtures`: the RPR robot of the analysis and report tests;
* :mod:`helpers.cli_strategies`: Hypothesis strategies and the runner of the CLI contract;
* :mod:`helpers.browser`: headless Chromium for the report and the plots' HTML view;
* :mod:`helpers.latex`: pdflatex for the LaTeX that kinerr writes;
* here: :data:`ROOT`, the built-in robot files as text and as data.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

#: The repository's root folder (the one holding pyproject.toml).
ROOT = Path(__file__).resolve().parents[2]


def builtin_text(name: str) -> str:
    """The TOML text of the built-in robot ``name``."""
    return resources.files("kinerr.robot.builtin").joinpath(f"{name}.toml").read_text("utf-8")


def builtin_data(name: str) -> dict:
    """The built-in robot file ``name`` as parsed TOML."""
    return tomllib.loads(builtin_text(name))


def puma_data() -> dict:
    """The built-in PUMA 560's robot file as parsed TOML (with its mass properties)."""
    return builtin_data("puma-560")
