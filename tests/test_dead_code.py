"""No dead code: every top-level function and class of the package is used or documented.

A definition counts as used when another module of ``src/armdyn`` (the facade included)
or a notebook names it, or README.md or docs/DESIGN.md document it. Tests alone do not
keep code alive.
"""

from __future__ import annotations

import ast
import re

from tests.helpers import REPO

PACKAGE = REPO / "src" / "armdyn"
SOURCES = {path: path.read_text(encoding="utf-8") for path in sorted(PACKAGE.rglob("*.py"))}
ELSEWHERE = "\n".join(
    [
        *(p.read_text(encoding="utf-8") for p in sorted((REPO / "notebooks").glob("*.ipynb"))),
        (REPO / "README.md").read_text(encoding="utf-8"),
        (REPO / "docs" / "DESIGN.md").read_text(encoding="utf-8"),
    ]
)


def definitions():
    for path, text in SOURCES.items():
        for node in ast.parse(text).body:
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                yield path, node.name


def test_every_public_definition_is_used_or_documented():
    unused = []
    for path, name in definitions():
        word = re.compile(rf"\b{re.escape(name)}\b")
        others = [t for p, t in SOURCES.items() if p != path]
        own = len(word.findall(SOURCES[path]))
        if own < 2 and not any(word.search(t) for t in others) and not word.search(ELSEWHERE):
            unused.append(f"{path.relative_to(REPO)}: {name}")
    assert not unused, "defined, never used, documented nowhere: " + ", ".join(unused)
