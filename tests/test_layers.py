"""Imports point down the layers only, and no module imports itself back (ast, lazy too).

Layers, bottom up (docs/architecture.md): core ``armdyn/*.py`` → ``robot/`` →
``dynamics/`` → ``symbolic/`` → ``codegen/`` → ``check/`` → ``viz/`` → ``bench/`` →
``cli/``; the facade ``armdyn/__init__.py`` may import
anything, and nothing imports it except for ``__version__``. The one exception: the verb
methods of ``Robot`` (``robot.export(…)`` = ``armdyn.export(robot, …)``) import their verb
inside the method, a thin call up to the layer that defines it.
"""

from __future__ import annotations

import ast
import functools

import pytest

from tests.helpers import REPO

PACKAGE = REPO / "src" / "armdyn"
LAYERS = (
    "core",
    "robot",
    "dynamics",
    "symbolic",
    "codegen",
    "check",
    "identify",
    "opspace",
    "viz",
    "bench",
    "cli",
)


def module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(name):
    parts = name.split(".")
    if len(parts) >= 2 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return 0


def verb_methods(tree):
    """Return the nodes inside the methods of a class named Robot (its verb methods)."""
    inside = set()
    for cls in ast.walk(tree):
        if isinstance(cls, ast.ClassDef) and cls.name == "Robot":
            for method in cls.body:
                if isinstance(method, ast.FunctionDef):
                    inside.update(map(id, ast.walk(method)))
    return inside


def imports_of(path):
    """Return {imported armdyn module: [names]} of every import in the file, lazy ones too."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    exempt = verb_methods(tree)
    found = {}
    for node in ast.walk(tree):
        if id(node) in exempt:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("armdyn"):
                    found.setdefault(alias.name, [])
        elif (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.startswith("armdyn")
            and node.level == 0
        ):
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                target = (
                    sub
                    if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists()
                    else node.module
                )
                found.setdefault(target, []).append(alias.name)
    return found


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


@functools.cache
def graph() -> dict:
    """Return {module: imports_of(its file)} for every module (parsed once, when first used)."""
    return {name: imports_of(path) for name, path in MODULES.items()}


ENTRY_POINTS = ("armdyn", "armdyn.__main__")  # the facade and ``python -m armdyn``


@pytest.mark.parametrize("name", [n for n in MODULES if n not in ENTRY_POINTS])
def test_imports_point_down(name):
    for target, names in graph()[name].items():
        if target == "armdyn":
            assert names == ["__version__"], f"{name} imports the facade for {names}"
            continue
        assert target in MODULES or target.rsplit(".", 1)[0] in MODULES, (
            f"{name} imports {target}, which does not exist"
        )
        assert layer(target) <= layer(name), (
            f"{name} (layer {LAYERS[layer(name)]}) imports {target} "
            f"(layer {LAYERS[layer(target)]}), which is above it"
        )


def test_no_import_cycles():
    edges = {
        name: {t for t in targets if t in MODULES and t != "armdyn" and t != name}
        for name, targets in graph().items()
        if name not in ENTRY_POINTS
    }
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                cycle = stack[stack.index(nxt) :] + [nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node)


def test_the_check_has_a_known_layer_for_every_folder():
    folders = {p.parent.name for p in PACKAGE.rglob("*.py")} - {"armdyn"}
    assert folders <= set(LAYERS), f"folders without a layer: {folders - set(LAYERS)}"
