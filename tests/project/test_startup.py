"""Start-up (issue 23, item 2): ``import kinerr.cli`` loads none of the heavy libraries and none of
kinerr's calculating layers; ``kinerr --version`` and ``kinerr robots`` load only what they use.
Their speed is measured in benchmarks (docs/topics/speed.md), not here."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("symengine", "sympy", "scipy", "matplotlib", "plotly", "numpy", "yourdfpy", "lxml")
LAYERS = ("kinerr.symbolic", "kinerr.numeric", "kinerr.display", "kinerr.analysis", "kinerr.output.report")


def _modules_after(code: str) -> set[str]:
    script = f"{code}\nimport json, sys\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    return set(json.loads(out.splitlines()[-1]))


def _loaded(modules: set[str], names) -> list[str]:
    return sorted(n for n in names if n in modules or any(m.startswith(n + ".") for m in modules))


def test_importing_the_command_line_loads_nothing_heavy():
    modules = _modules_after("import kinerr.cli")
    assert _loaded(modules, HEAVY) == []
    assert _loaded(modules, (*LAYERS, "kinerr.robot", "kinerr.calibration", "kinerr.output")) == []


def test_importing_kinerr_loads_nothing_heavy_until_a_name_is_used():
    modules = _modules_after("import kinerr")
    assert _loaded(modules, HEAVY) == []
    modules = _modules_after("import kinerr\nkinerr.load_robot")
    assert "kinerr.robot" in modules
    assert _loaded(modules, ("scipy", "matplotlib", "plotly", "sympy", "kinerr.analysis")) == []


@pytest.mark.parametrize(
    ("argv", "absent"),
    [
        (["--version"], HEAVY + LAYERS),
        (["robots"], ("sympy", "scipy", "matplotlib", "plotly", *LAYERS)),
        # the main job: the model (SymEngine) and its numbers; no SymPy, SciPy, plots or other analyses
        (
            ["analyze"],
            (
                "sympy",
                "scipy",
                "matplotlib",
                "plotly",
                "kinerr.display",
                "kinerr.output.report",
                *(f"kinerr.analysis.{name}" for name in ("calibration", "sensitivity", "tolerance", "torque_errors")),
            ),
        ),
    ],
)
def test_the_quick_commands_load_only_what_they_use(argv, absent):
    code = "import contextlib, io\nfrom kinerr.cli import main\nwith contextlib.redirect_stdout(io.StringIO()):\n"
    code += f"    try:\n        main({argv!r})\n    except SystemExit:\n        pass"
    assert _loaded(_modules_after(code), absent) == []


def test_the_api_names_are_all_there():
    import kinerr

    for name in kinerr.__all__:
        assert getattr(kinerr, name) is not None, name
    assert set(kinerr.__all__) <= set(dir(kinerr))
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        kinerr.nope  # noqa: B018
    import kinerr.output

    for name in kinerr.output.__all__:
        assert getattr(kinerr.output, name) is not None, name
    import kinerr.analysis

    for name in kinerr.analysis.__all__:
        assert getattr(kinerr.analysis, name) is not None, name
