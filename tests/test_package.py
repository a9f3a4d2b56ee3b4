"""Package hygiene: the public names, the version, lint, formatting and lazy imports."""

from __future__ import annotations

import json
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


HEAVY = ("sympy", "meshcat", "yourdfpy", "trimesh", "matplotlib")


def _heavy_imports(argv: list[str], status: int, cwd) -> list[str]:
    """Run ``main(argv)`` in a fresh interpreter; return the heavy modules it imported."""
    code = (
        "import json, sys\nfrom armdyn.cli import main\n"
        f"assert main({argv!r}) == {status}\n"
        f"print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd)
    assert result.returncode == 0, f"{argv}: {result.stderr[-1500:]}"
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_explicit_starts_without_heavy_imports():
    imported = _heavy_imports(["explicit", "--q", "0,0,0"], 0, REPO)
    assert imported == [], f"armdyn explicit imported heavy modules: {imported}"


@pytest.mark.parametrize(
    "argv",
    [
        ["urdf", "bad.toml", "-o", "out.urdf"],
        ["derive", "bad.toml"],
        ["derive", "bad.toml", "--format", "latex", "-o", "out.tex"],
        ["view", "bad.toml", "--html", "out.html"],
        ["explore", "bad.toml", "--html", "out.html"],
        ["check", "bad.toml"],
        ["torques", "bad.toml", "traj.csv"],
        ["bench", "bad.toml"],
    ],
    ids=lambda argv: argv[0] + (" -o" if "-o" in argv else ""),
)
def test_a_refused_file_is_refused_before_any_heavy_import(tmp_path, argv):
    """A bad parameters file costs no second of sympy, yourdfpy or meshcat imports."""
    (tmp_path / "bad.toml").write_text('[[links]]\nL = "x"\n')
    imported = _heavy_imports(argv, 2, tmp_path)
    assert imported == [], f"armdyn {' '.join(argv)} imported {imported} before refusing"
