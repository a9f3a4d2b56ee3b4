"""Package hygiene: the public names, the version, lint, formatting and lazy imports."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import pytest

import armdyn
from tests.helpers import REPO


def test_all_is_small_sorted_and_importable():
    assert armdyn.__all__ == sorted(armdyn.__all__), "__all__ is sorted"
    assert len(armdyn.__all__) <= 20, "__all__ stays small"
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
# Run commands one after another in a fresh interpreter: (argv, exit status, the heavy
# modules imported so far) a line each. It stops after the first command that fails or
# imports a heavy module, so each command it reports on started with none imported.
CHILD = """
import contextlib, io, json, os, sys
from armdyn.cli import main
heavy, commands = json.loads(sys.argv[1])
for argv, cwd in commands:
    os.chdir(cwd)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        status = main(argv)
    imported = sorted(m for m in heavy if m in sys.modules)
    print(json.dumps([argv, status, imported]), flush=True)
    if imported:
        break
"""


def _heavy_imports(commands: list[tuple[list[str], object]]) -> list[tuple[list[str], int, list]]:
    """Run ``main(argv)`` in ``cwd`` for each (argv, cwd) in one fresh interpreter, in turn;
    return (argv, exit status, heavy modules imported) for each command it ran."""
    request = json.dumps([HEAVY, [(argv, str(cwd)) for argv, cwd in commands]])
    result = subprocess.run(
        [sys.executable, "-c", CHILD, request], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, f"{commands}: {result.stderr[-1500:]}"
    return [tuple(json.loads(line)) for line in result.stdout.splitlines()]


REFUSED = [
    ["urdf", "bad.toml", "-o", "out.urdf"],
    ["derive", "bad.toml"],
    ["derive", "bad.toml", "--format", "latex", "-o", "out.tex"],
    ["view", "bad.toml", "--html", "out.html"],
    ["explore", "bad.toml", "--html", "out.html"],
    ["check", "bad.toml"],
    ["torques", "bad.toml", "traj.csv"],
    ["bench", "bad.toml"],
]


def test_explicit_and_refused_files_start_without_heavy_imports(tmp_path):
    """``armdyn explicit`` imports no sympy, yourdfpy or meshcat, and a bad parameters file
    costs no second of them in any command of REFUSED: all in one fresh interpreter."""
    (tmp_path / "bad.toml").write_text('[[links]]\nL = "x"\n')
    explicit = ["explicit", "--q", "0,0,0"]
    results = _heavy_imports([(explicit, REPO), *((argv, tmp_path) for argv in REFUSED)])
    for argv, status, imported in results:
        want = 0 if argv == explicit else 2
        assert status == want, f"armdyn {' '.join(argv)}: exit {status}, not {want}"
        assert imported == [], f"armdyn {' '.join(argv)} imported heavy modules: {imported}"
    assert [argv for argv, _, _ in results] == [explicit, *REFUSED], "every command ran"
