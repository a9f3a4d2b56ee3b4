"""README.md: its two opening commands, CI running the test command verbatim, and every
example run and compared.

- The ```python block followed by "prints" and a ```text block is run in this process;
  what it prints must be that text.
- Each ```console block is ``$ armdyn ARGS`` and its output: run in-process through
  ``armdyn.cli.main`` (``tests.helpers.run_armdyn``) and compared.
- Each ``armdyn`` line of the other ```sh blocks is run the same way, in order, with
  ``armdyn-out/`` (the main job's scratch folder) replaced by a fresh folder.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import sys

import pytest

from tests.helpers import REPO, run_armdyn

README = (REPO / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")

MAIN_JOB = "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && armdyn"
TEST_COMMAND = (
    "apt-get update && apt-get install -y chromium gcc && python3 -m venv .venv && "
    ".venv/bin/pip install -e '.[test,export,identify]' && .venv/bin/python -m pytest -n 2"
)


def test_readme_opens_with_the_two_commands():
    first, second = BLOCKS[0], BLOCKS[1]
    assert first == ("sh", MAIN_JOB + "\n"), "the first block is the main job, exactly"
    assert second == ("sh", TEST_COMMAND + "\n"), "the second block is the test suite, exactly"
    head = README.splitlines()[:30]
    assert MAIN_JOB in head and TEST_COMMAND in head, "both within the first 30 lines"
    assert README.index(TEST_COMMAND) < README.index("\n## "), "both before any section"


def test_ci_runs_the_readme_test_command_verbatim():
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert TEST_COMMAND in ci, ".ci/run must run README's test command exactly"
    assert os.access(REPO / ".ci" / "run", os.X_OK), ".ci/run is executable"


def test_readme_is_short_and_names_things_by_what_they_are():
    assert len(README.splitlines()) <= 300, "README.md is at most 300 lines"
    assert not re.search(r"\bthe seed\b|\bseed's\b", README, re.I), (
        "the arm is the CS223A solution set's planar 3-link arm, not 'the seed'"
    )
    assert "Khatib's explicit form" in README.split("\n## ")[0], "the intro names the form"


def test_the_command_table_lists_every_command():
    from armdyn.cli import COMMANDS

    table = README.split("## Commands", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in table.splitlines() if line.startswith("| `armdyn")]
    named = [re.match(r"\| `armdyn ?(\w*)", row)[1] for row in rows]
    assert named == ["", *COMMANDS], f"the table's commands, in the parser's order: {named}"


def same_output(got: str, expected: str) -> bool:
    """Equal text up to spacing; numbers equal to 1e-9 relative, or 1e-9 absolute below 1
    (last-digit rounding, and round-off such as 1e-17 printed where another path gives 0)."""
    g_lines, e_lines = got.rstrip().splitlines(), expected.rstrip().splitlines()
    if len(g_lines) != len(e_lines):
        return False
    for g, e in zip(g_lines, e_lines):
        if NUMBER.sub("#", g).split() != NUMBER.sub("#", e).split():
            return False
        for a, b in zip(NUMBER.findall(g), NUMBER.findall(e)):
            x, y = float(a), float(b)
            if abs(x - y) > 1e-9 * max(1.0, abs(y)):
                return False
    return True


def test_same_output_can_fail():
    assert not same_output("m11 = 1.0", "m11 = 1.1"), "a different number"
    assert not same_output("m11 = 1.0", "m12 = 1.0"), "a different label"
    assert not same_output("a\nb", "a"), "a missing line"
    assert same_output("x = -4.440892099e-16", "x = -4.44089209e-16"), "rounding"
    assert same_output("b = 0    c = 1", "b = -2.6e-17  c = 1"), "round-off against zero"
    assert not same_output("b = 0.001", "b = 0"), "a real difference against zero"


PYTHON = re.findall(r"^```python\n(.*?)^```\n\nprints\n\n```text\n(.*?)^```", README, re.S | re.M)


def test_there_is_one_ten_line_python_example():
    assert len(PYTHON) == 1, "one ```python block, then 'prints' and its output"
    assert len(PYTHON[0][0].rstrip().splitlines()) <= 10, "the example is at most 10 lines"


@pytest.mark.parametrize("code, expected", PYTHON, ids=["python"])
def test_the_python_example_prints_what_the_readme_says(code, expected):
    out = io.StringIO()
    with contextlib.chdir(REPO), contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})  # noqa: S102 - ours
    assert same_output(out.getvalue(), expected), (
        f"README shows\n{expected}\nbut the example prints\n{out.getvalue()}"
    )


CONSOLE = [body for lang, body in BLOCKS if lang == "console"]


@pytest.mark.parametrize("body", CONSOLE, ids=[b.splitlines()[0][2:40] for b in CONSOLE])
def test_console_examples_print_what_the_readme_says(body):
    lines = body.splitlines()
    command, expected = lines[0], "\n".join(lines[1:])
    assert command.startswith("$ armdyn"), f"{command}: console blocks start with $ armdyn"
    result = run_armdyn(*shlex.split(command[2:])[1:], timeout=600)
    assert result.returncode == 0, f"{command}: exit {result.returncode}: {result.stderr}"
    assert same_output(result.stdout, expected), (
        f"{command}: README shows\n{expected}\nbut it prints\n{result.stdout}"
    )


def test_console_examples_cover_both_students_commands():
    commands = [body.splitlines()[0] for body in CONSOLE]
    assert any(c.startswith("$ armdyn explicit") for c in commands), commands
    assert any(c.startswith("$ armdyn check") and "--solution" in c for c in commands), commands


def sh_commands(body: str) -> list[list[str]]:
    """Return the ``armdyn`` lines of an sh block as argument lists (comments dropped)."""
    return [
        shlex.split(line, comments=True)[1:]
        for line in body.splitlines()
        if line.startswith("armdyn ")
    ]


SH = [body for lang, body in BLOCKS[2:] if lang == "sh" and sh_commands(body)]
OUTPUT_OPTION = ("-o", "--output", "--html")


def test_examples_write_into_a_scratch_folder():
    """Every file an example writes lies in armdyn-out/ (the main job's folder) or /tmp."""
    targets = []
    for body in SH:
        for args in sh_commands(body):
            targets += [b for a, b in zip(args, args[1:]) if a in OUTPUT_OPTION]
    assert len(targets) >= 5, f"the examples' output files: {targets}"
    outside = [t for t in targets if not t.startswith(("armdyn-out/", "/tmp/"))]
    assert not outside, f"README examples write into the repository: {outside}"


@pytest.mark.parametrize("body", SH, ids=[f"sh{i}" for i in range(len(SH))])
def test_sh_examples_run(body, tmp_path):
    """Each block's armdyn lines run in order, sharing one fresh armdyn-out/."""
    for args in sh_commands(body):
        assert "--serve" not in args, "a server example would never end: use --html"
        args = [a.replace("armdyn-out/", f"{tmp_path}/") for a in args]
        result = run_armdyn(*args, timeout=600)
        assert result.returncode == 0, f"armdyn {shlex.join(args)}: {result.stderr}"
        if "--json" in args:
            assert json.loads(result.stdout)["engine"], "--json prints one object"
        for a, b in zip(args, args[1:]):
            if a in OUTPUT_OPTION:
                assert os.path.exists(b), f"armdyn {shlex.join(args)} wrote {b}"


def _requirements(dist: str, extra: str | None = None) -> set[str]:
    """The distributions ``dist`` (with ``extra``) needs, transitively, lower-case."""
    from importlib.metadata import PackageNotFoundError, requires

    from packaging.requirements import Requirement

    seen: set[str] = set()
    todo = [(dist, extra)]
    while todo:
        name, ext = todo.pop()
        try:
            reqs = requires(name) or []
        except PackageNotFoundError:
            continue
        for text in reqs:
            req = Requirement(text)
            env = {"extra": ext or ""}
            if req.marker is not None and not req.marker.evaluate(env):
                continue
            key = req.name.lower().replace("_", "-")
            if key not in seen:
                seen.add(key)
                todo.append((req.name, None))
    return seen


def _files(dist: str) -> list:
    from importlib.metadata import PackageNotFoundError, files

    try:
        return list(files(dist) or [])
    except PackageNotFoundError:  # not installed here (jupyterlab is not in the test extra)
        return []


def test_notebooks_need_only_the_documented_extra():
    """Every module a notebook imports comes with `pip install -e '.[notebooks]'`."""
    from importlib.metadata import packages_distributions
    from pathlib import Path

    assert "pip install -e '.[notebooks]'" in README, "README documents the notebooks extra"
    provided = {"armdyn"} | _requirements("armdyn", "notebooks")
    assert {"matplotlib", "jupyterlab"} <= provided, f"notebooks extra: {provided}"
    owners = packages_distributions()
    imported = set()
    for path in (REPO / "notebooks").glob("*.ipynb"):
        for cell in json.loads(path.read_text())["cells"]:
            if cell["cell_type"] == "code":
                text = "".join(cell["source"])
                imported |= set(re.findall(r"^\s*(?:import|from)\s+(\w+)", text, re.M))
    third_party = sorted(m for m in imported if m not in sys.stdlib_module_names)
    assert "matplotlib" in third_party, f"the notebooks' imports: {third_party}"
    for module in third_party:
        dists = {d.lower().replace("_", "-") for d in owners.get(module, [])}
        if not dists:  # cmeel wheels (pin) install their modules under a prefix
            dists = {d for d in provided if any(module in Path(str(f)).parts for f in _files(d))}
        assert dists & provided, (
            f"notebooks import {module} ({dists}), not installed by "
            "README's set-up and the notebooks extra"
        )
