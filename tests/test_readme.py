"""README.md: its two opening commands, CI running the test command verbatim, and every
example's printed output (```console blocks are run, ```pycon blocks are doctested)."""

from __future__ import annotations

import doctest
import os
import re
import shlex
import sys

import pytest
from conftest import REPO, run_armdyn

README = (REPO / "README.md").read_text()
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def test_readme_opens_with_the_two_commands():
    first, second = BLOCKS[0], BLOCKS[1]
    assert first[0] == "sh" and first[1].strip().endswith("&& armdyn"), (
        "first command sets up and runs the main job"
    )
    steps = [step.strip() for step in first[1].strip().split("&&")]
    assert steps.index(". .venv/bin/activate") < steps.index("pip install -e ."), (
        "the first command activates the venv, so the examples' bare `armdyn` works"
    )
    assert second[0] == "sh" and "pytest" in second[1], "second command runs the test suite"
    assert README.index(first[1]) < README.index("## "), "both come before any section"


def test_ci_runs_the_readme_test_command_verbatim():
    command = BLOCKS[1][1].strip()
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert command in ci, ".ci/run must run README's test command exactly"
    assert os.access(REPO / ".ci" / "run", os.X_OK), ".ci/run is executable"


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


CONSOLE = [body for lang, body in BLOCKS if lang == "console"]


@pytest.mark.parametrize("body", CONSOLE, ids=[b.splitlines()[0][2:40] for b in CONSOLE])
def test_console_examples_print_what_the_readme_says(body, tmp_path):
    lines = body.splitlines()
    command, expected = lines[0], "\n".join(lines[1:])
    assert command.startswith("$ armdyn"), f"{command}: console blocks start with $ armdyn"
    args = shlex.split(command[2:])[1:]
    result = run_armdyn(*args, timeout=600)
    assert result.returncode == 0, f"{command}: exit {result.returncode}: {result.stderr}"
    assert same_output(result.stdout, expected), (
        f"{command}: README shows\n{expected}\nbut it prints\n{result.stdout}"
    )


PYCON = [body for lang, body in BLOCKS if lang == "pycon"]


@pytest.mark.parametrize("body", PYCON, ids=[f"pycon{i}" for i in range(len(PYCON))])
def test_python_examples(body, monkeypatch):
    monkeypatch.chdir(REPO)
    test = doctest.DocTestParser().get_doctest(body, {}, "README", "README.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0, f"README Python example: {runner.failures} failures"


def test_same_output_can_fail():
    assert not same_output("m11 = 1.0", "m11 = 1.1"), "a different number"
    assert not same_output("m11 = 1.0", "m12 = 1.0"), "a different label"
    assert same_output("x = -4.440892099e-16", "x = -4.44089209e-16"), "rounding"
    assert same_output("b = 0    c = 1", "b = -2.6e-17  c = 1"), "round-off against zero"
    assert not same_output("b = 0.001", "b = 0"), "a real difference against zero"


OUTPUT_OPTION = re.compile(r"(?:^|\s)(?:-o|--output|--html)[ =](\S+)")
WRITES = re.compile(r"write_html\(\"([^\"]+)\"")


def test_examples_write_into_a_scratch_folder():
    """Every file an example writes lies in armdyn-out/ (the main job's folder) or /tmp."""
    targets = []
    for lang, body in BLOCKS[2:]:
        for line in body.splitlines():
            command = line.split("#")[0]
            if "armdyn" in command:
                targets += OUTPUT_OPTION.findall(command)
        targets += WRITES.findall(body)
    assert len(targets) >= 5, f"the examples' output files: {targets}"
    outside = [t for t in targets if not t.startswith(("armdyn-out/", "/tmp/"))]
    assert not outside, f"README examples write into the repository: {outside}"


def test_file_writing_examples_run(tmp_path):
    """The sh examples that write files run as written, with armdyn-out/ a fresh folder."""
    sh = "\n".join(body for lang, body in BLOCKS[2:] if lang == "sh")
    wanted = [
        line.split("#")[0].strip()
        for line in sh.splitlines()
        if line.startswith("armdyn ") and ("--format toml" in line or "arm.html" in line)
    ]
    assert len(wanted) == 2, f"the derive -o and view --html examples: {wanted}"
    for command in wanted:
        args = [a.replace("armdyn-out/", f"{tmp_path}/") for a in shlex.split(command)[1:]]
        result = run_armdyn(*args, timeout=600)
        assert result.returncode == 0, f"{command}: {result.stderr}"
    check = run_armdyn(
        "check", "urdf/three_link.toml", "--solution", str(tmp_path / "mine.toml"), "--samples", "5"
    )
    assert check.returncode == 0 and "verdict: ok" in check.stdout, (
        f"the derived solution file passes: {check.stdout}{check.stderr}"
    )
    assert (tmp_path / "arm.html").stat().st_size > 10_000, "arm.html written"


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
    import json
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
