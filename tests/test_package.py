"""Package hygiene: the public names, the version, lint, formatting and lazy imports."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest
from conftest import REPO

import armdyn


def test_all_is_small_sorted_and_importable():
    assert armdyn.__all__ == sorted(armdyn.__all__), "__all__ is sorted"
    assert len(armdyn.__all__) <= 16, "__all__ stays small"
    for name in armdyn.__all__:
        assert hasattr(armdyn, name), f"armdyn.{name} exists"


def test_version_matches_pyproject():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert armdyn.__version__ == project["version"], "one version"


def test_ruff_is_clean():
    result = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "src", "tests"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert result.returncode == 0, f"ruff check src tests:\n{result.stdout}{result.stderr}"


@pytest.mark.format
def test_ruff_format_is_applied():
    result = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--check", "src", "tests"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert result.returncode == 0, f"ruff format --check src tests:\n{result.stdout[-2000:]}"


def test_explicit_starts_without_heavy_imports():
    code = (
        "import sys\nfrom armdyn.cli import main\n"
        "assert main(['explicit', '--q', '0,0,0']) == 0\n"
        "print(sorted(m for m in ('sympy', 'meshcat', 'yourdfpy', 'trimesh', 'matplotlib')"
        " if m in sys.modules))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]", (
        f"armdyn explicit imported heavy modules: {result.stdout.splitlines()[-1]}"
    )
