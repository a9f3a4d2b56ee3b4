"""The documentation stays true: docs/cli.md is what the parser gives, every relative link
of README.md and docs/*.md resolves inside the repository, the pages name what exists
(packages, tests, limits), and the licence and metadata agree."""

from __future__ import annotations

import importlib.util
import re
import tomllib

import pytest

from tests.helpers import REPO

DOCS = REPO / "docs"
PAGES = [REPO / "README.md", *sorted(DOCS.glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def make_cli():
    """Return the module docs/make_cli.py (the generator of docs/cli.md)."""
    spec = importlib.util.spec_from_file_location("make_cli", DOCS / "make_cli.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cli_md_is_what_the_parser_gives():
    expected = make_cli().render()
    got = (DOCS / "cli.md").read_text(encoding="utf-8")
    assert got == expected, (
        "docs/cli.md differs from armdyn.cli.build_parser(); regenerate it with "
        "`.venv/bin/python docs/make_cli.py`"
    )


def test_cli_md_holds_every_command_and_option():
    import argparse

    from armdyn.cli import COMMANDS, build_parser

    text = make_cli().render()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == list(COMMANDS)
    for name, child in sub.choices.items():
        section = text.split(f"## `armdyn {name}`\n", 1)[1].split("\n## ", 1)[0]
        for action in child._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}`" in section, f"armdyn {name} {option} in docs/cli.md"


def anchors(text: str) -> set[str]:
    """Return the GitHub anchors of a page's headings."""
    found = set()
    for heading in re.findall(r"^#+ (.+)$", FENCE.sub("", text), re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.lower()).replace(" ", "-")
        found.add(slug)
    return found


def links(page):
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_relative_link_resolves_inside_the_repository(page):
    for target in links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        assert file.is_relative_to(REPO), f"{page.name}: {target} leaves the repository"
        assert file.exists(), f"{page.name}: {target} does not exist"
        if anchor and file.suffix == ".md":
            assert anchor in anchors(file.read_text(encoding="utf-8")), (
                f"{page.name}: {target}: no heading #{anchor}"
            )


def test_the_pages_link_checker_sees_links():
    assert "docs/cli.md" in links(REPO / "README.md")
    assert "#armdyn-explicit" in links(DOCS / "cli.md")
    assert "armdyn-the-main-job" in anchors((DOCS / "cli.md").read_text(encoding="utf-8"))


def test_readme_links_every_docs_page():
    readme = links(REPO / "README.md")
    for page in sorted(DOCS.glob("*.md")):
        assert f"docs/{page.name}" in readme, f"README.md links docs/{page.name}"


def test_architecture_names_every_package_and_the_layer_order():
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    for folder in sorted(p.parent for p in (REPO / "src" / "armdyn").glob("*/__init__.py")):
        assert f"`{folder.name}/`" in text, f"docs/architecture.md describes {folder.name}/"
    layers = (REPO / "tests" / "test_layers.py").read_text(encoding="utf-8")
    order = re.search(r"^LAYERS = \((.*?)\)", layers, re.M | re.S)[1]
    names = re.findall(r'"(\w+)"', order)
    assert " → ".join(names) in text, "docs/architecture.md states the layers of test_layers"


def test_security_names_tests_and_limits_that_exist():
    text = (DOCS / "security.md").read_text(encoding="utf-8")
    tests = "\n".join(p.read_text(encoding="utf-8") for p in (REPO / "tests").glob("test_*.py"))
    named = {n for n in re.findall(r"`(test_\w+)`", text)}
    assert len(named) >= 20, named
    for name in named:
        assert re.search(rf"^def {name}\b", tests, re.M), f"docs/security.md names {name}"
    for path in sorted((REPO / "tests").glob("test_security*.py")):
        assert path.name in text, f"docs/security.md covers {path.name}"
    import armdyn.limits as limits

    shown = {
        "MAX_ROBOT_FILE_BYTES": "8 MB",
        "MAX_SOLUTION_FILE_BYTES": "4 MB",
        "MAX_MESH_BYTES": "64 MB",
        "MAX_JOINTS": "128",
        "MAX_URDF_ELEMENTS": "1,024",
        "MAX_SAMPLES": "10,000",
        "MAX_CHECK_WORK": "16,000,000",
        "DERIVE_MAX_DOF": "9",
        "MAX_SHOWN_CHARS": "80",
    }
    for name, value in shown.items():
        row = next(line for line in text.splitlines() if f"`{name}`" in line)
        assert row.rstrip().endswith(f"| {value} |"), f"docs/security.md: {row}"
        number = float(value.split()[0].replace(",", "")) * (1e6 if "MB" in value else 1)
        assert getattr(limits, name) == number, f"{name} is {getattr(limits, name)}, not {value}"


def test_benchmarks_say_when_where_and_with_what():
    text = (DOCS / "benchmarks.md").read_text(encoding="utf-8")
    line = next(x for x in text.splitlines() if x.startswith("Measured with `armdyn bench`"))
    assert re.search(r"\b20\d\d-\d\d-\d\d\b", line), f"a date: {line}"
    for needle in ("armdyn 0.", "cores", "Python 3.", "pin ", "numpy "):
        assert needle in line, f"{needle!r} in {line}"
    assert "| case | n | armdyn µs | baseline | baseline µs | ratio |" in text


def test_design_is_the_repository_copy_of_the_contract():
    text = (DOCS / "DESIGN.md").read_text(encoding="utf-8")
    assert text.startswith("# armdyn: design and contracts\n")
    for section in ("Conventions (exact)", "Solution file", "Engines", "Code export"):
        assert f"\n## {section}" in text, section
    for gone in ("loader", "ctranslate", "native.py", "HMAC", "batch_parts", "jscode", "zygote"):
        assert gone not in text, f"docs/DESIGN.md still describes {gone}, which was removed"


def test_license_and_metadata_agree():
    license_text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert license_text.startswith("BSD 3-Clause License\n")
    assert "Copyright (c) 2026, the armdyn developers" in license_text
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"] == "BSD-3-Clause"
    assert project["license-files"] == ["LICENSE"]
    classifiers = project["classifiers"]
    assert "Programming Language :: Python :: 3.11" in classifiers
    assert "Operating System :: POSIX :: Linux" in classifiers
    assert not [c for c in classifiers if c.startswith("License ::")], (
        "the SPDX license expression replaces License :: classifiers (setuptools refuses both)"
    )
