"""The package's folders are its layers; imports point down the layers only.

Every module of ``kinerr`` is found on disk, imported, and parsed; every
``import`` in it (at the top or inside a function: a late import is still a
dependency) becomes an edge of the module graph. The test fails when an edge
points up the layer order below, when the graph has a cycle, or when a folder
or module is in no declared layer.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import kinerr

PACKAGE = Path(kinerr.__file__).parent

#: The declared layer order, lowest first: a module may import from its own
#: layer and the layers before it. ``kinerr`` itself (the user-facing API),
#: ``kinerr.calibration`` (its calibration part) and ``kinerr.__main__`` stand above them all.
LAYERS = (
    (
        "kinerr.errors",
        "kinerr._version",
        "kinerr.limits",
        "kinerr.units",
        "kinerr._html",
        "kinerr._lazy",
        "kinerr._blas",
    ),
    ("kinerr.robot",),
    ("kinerr.symbolic",),
    ("kinerr.numeric",),
    ("kinerr.display",),
    ("kinerr.analysis",),
    ("kinerr.output",),
    ("kinerr.cli",),
    ("kinerr", "kinerr.__main__", "kinerr.calibration"),
)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer_of(module: str) -> int:
    """Index in :data:`LAYERS` of the longest declared prefix of ``module``."""
    best, best_length = None, -1
    for index, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_length:
                if prefix == "kinerr" and module != "kinerr":
                    continue  # the top package is a layer of its own, not a prefix of all
                best, best_length = index, len(prefix)
    if best is None:
        raise AssertionError(f"{module} is in no declared layer: add its folder to LAYERS")
    return best


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module
    package = module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]
    for _ in range(node.level - 1):
        package = package.rsplit(".", 1)[0]
    return f"{package}.{node.module}" if node.module else package


def imports_of(module: str) -> set[str]:
    """The kinerr modules that ``module`` imports, anywhere in its text."""
    out = set()
    for node in ast.walk(ast.parse(MODULES[module].read_text("utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            # ``from pkg import name``: the module pkg.name where it is one, else pkg
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in MODULES and t != module)
    return out


GRAPH = {module: imports_of(module) for module in MODULES}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports(module):
    assert importlib.import_module(module).__name__ == module


def test_every_module_is_in_a_declared_layer():
    for module in MODULES:
        layer_of(module)
    folders = {module_name(p.parent) for p in PACKAGE.rglob("__init__.py")} - {"kinerr"}
    declared = {prefix for prefixes in LAYERS for prefix in prefixes}
    top_folders = {f for f in folders if f.count(".") == 1}
    assert top_folders <= declared, f"undeclared subpackages: {sorted(top_folders - declared)}"


def upward_edges(graph: dict) -> list[tuple[str, str]]:
    return [(a, b) for a, targets in sorted(graph.items()) for b in sorted(targets) if layer_of(b) > layer_of(a)]


def find_cycles(graph: dict) -> list[list[str]]:
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                cycles.append([*path[path.index(target) :], target])
            elif target not in state:
                visit(target, [*path, target])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    return cycles


def test_imports_point_down_the_layers():
    upward = upward_edges(GRAPH)
    assert upward == [], "imports up the layer order: " + ", ".join(f"{a} -> {b}" for a, b in upward)


def test_the_import_graph_has_no_cycle():
    cycles = find_cycles(GRAPH)
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_no_module_imports_the_facade():
    # the facade itself (kinerr/__init__.py) imports its names lazily (kinerr._EXPORTS), so no module at all
    importers = sorted(a for a, targets in GRAPH.items() if {"kinerr", "kinerr.calibration"} & targets - {a})
    assert importers == [], f"modules importing the top-level API: {importers}"


def test_the_lazy_names_of_the_facades_come_from_declared_layers():
    import kinerr
    import kinerr.output

    for facade in (kinerr, kinerr.output):
        for name, module in facade._EXPORTS.items():
            layer_of(module or f"{facade.__name__}.{name}")  # raises for a module in no layer
            assert getattr(facade, name) is not None, name


def test_every_subpackage_says_what_it_holds_and_may_import():
    for init in PACKAGE.rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text("utf-8")))
        assert doc, f"{init} has no docstring"
        if init.parent.parent == PACKAGE and init.parent.name != "cli":
            assert "Imports:" in doc, f"{init}: the docstring does not say what the layer may import"


def test_the_checker_finds_an_upward_import_and_a_cycle():
    """The checks themselves: the two cycles this layout removed, and an upward edge, are reported."""
    old = {"kinerr.model": {"kinerr.derivation"}, "kinerr.derivation": {"kinerr.model"}}
    assert find_cycles(old) == [["kinerr.derivation", "kinerr.model", "kinerr.derivation"]]
    graph = dict(GRAPH, **{"kinerr.symbolic.geometry": GRAPH["kinerr.symbolic.geometry"] | {"kinerr.display.compact"}})
    assert upward_edges(graph) == [("kinerr.symbolic.geometry", "kinerr.display.compact")]
    assert layer_of("kinerr.robot.schema") < layer_of("kinerr.symbolic.model") < layer_of("kinerr.cli.analyze")
    assert layer_of("kinerr") > layer_of("kinerr.cli")
    assert (
        _resolve("kinerr.robot.schema", ast.parse("from ..symbolic import derive_model").body[0]) == "kinerr.symbolic"
    )
    assert _resolve("kinerr.robot.schema", ast.parse("from . import dh").body[0]) == "kinerr.robot"
    assert "kinerr.robot.dh" in GRAPH["kinerr.robot.schema"]
