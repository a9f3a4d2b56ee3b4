"""README.md: its two opening commands, CI running the test command verbatim, and every
example's printed output (```console blocks are run, ```pycon blocks are doctested)."""

from __future__ import annotations

import doctest
import os
import re
import shlex
import subprocess
import sys

import pytest
from conftest import REPO

README = (REPO / "README.md").read_text()
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def test_readme_opens_with_the_two_commands():
    first, second = BLOCKS[0], BLOCKS[1]
    assert first[0] == "sh" and first[1].strip().endswith(".venv/bin/armdyn"), (
        "first command sets up and runs the main job")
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
    result = subprocess.run([sys.executable, "-m", "armdyn", *args], capture_output=True,
                            text=True, cwd=REPO, timeout=600)
    assert result.returncode == 0, f"{command}: exit {result.returncode}: {result.stderr}"
    assert same_output(result.stdout, expected), (
        f"{command}: README shows\n{expected}\nbut it prints\n{result.stdout}")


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
