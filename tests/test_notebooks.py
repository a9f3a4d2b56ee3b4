"""The teaching notebooks: stored without outputs, and each executes top to bottom offline.

Each notebook asserts (in its own code cells) the facts it shows, so executing it tests
them; any error in any cell fails the test. The kernel is this interpreter's ipykernel
(jupyter_client starts a kernelspec whose argv[0] is ``python`` with ``sys.executable``),
run with the notebooks folder as working directory, a private ARMDYN_CACHE_DIR (set by
conftest.py) and MPLBACKEND=Agg; the notebooks write only into temporary folders.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

from tests.helpers import REPO

NOTEBOOKS = REPO / "notebooks"
NAMES = (
    "01_three_link.ipynb",
    "02_check_your_solution.ipynb",
    "03_your_own_arm.ipynb",
    "04_real_robots.ipynb",
    "05_dh_arms.ipynb",
    "06_identification.ipynb",
    "07_operational_space.ipynb",
)
MAX_BYTES = 1_000_000  # a stored notebook is text and code only
CELL_TIMEOUT = 600  # [s] per cell; the whole notebook takes well under a minute


def _read(name: str) -> nbformat.NotebookNode:
    return nbformat.read(NOTEBOOKS / name, as_version=4)


def test_every_notebook_is_listed() -> None:
    found = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
    assert found == sorted(NAMES), f"notebooks/ holds {found}, the tests run {sorted(NAMES)}"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_stored_without_outputs(name: str) -> None:
    size = (NOTEBOOKS / name).stat().st_size
    assert size < MAX_BYTES, f"{name}: {size} bytes, more than {MAX_BYTES}"
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{name}: no code cells"
    for i, cell in enumerate(code):
        assert cell.outputs == [], f"{name}: code cell {i} is stored with outputs"
        assert cell.execution_count is None, f"{name}: code cell {i} has an execution count"
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3", (
        f"{name}: kernelspec is {nb.metadata.get('kernelspec')}, python3 is required"
    )


@pytest.mark.parametrize("name", NAMES)
def test_notebook_explains_in_the_seed_notation(name: str) -> None:
    text = "\n".join(c.source for c in _read(name).cells if c.cell_type == "markdown")
    assert text.lstrip().startswith("# "), f"{name}: does not open with a title"
    for needle in ("N·m", "rad", r"\dot q"):
        assert needle in text, f"{name}: the explanations never mention {needle!r}"
    code = "\n".join(c.source for c in _read(name).cells if c.cell_type == "code")
    assert "assert" in code, f"{name}: no code cell asserts what it shows"


class _ThisPythonKernel(KernelManager):
    """A kernel manager that always starts ipykernel with this test's interpreter."""

    def format_kernel_cmd(self, extra_arguments: list[str] | None = None) -> list[str]:
        cmd = super().format_kernel_cmd(extra_arguments)
        return [sys.executable, *cmd[1:]]


def _files(folder: Path) -> set[str]:
    return {
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if ".ipynb_checkpoints" not in p.parts and "__pycache__" not in p.parts
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_notebook_executes(name: str) -> None:
    nb = _read(name)
    env = dict(os.environ, MPLBACKEND="Agg", PYDEVD_DISABLE_FILE_VALIDATION="1")
    assert env.get("ARMDYN_CACHE_DIR"), "conftest.py did not set ARMDYN_CACHE_DIR"
    spec = KernelSpecManager().get_kernel_spec("python3")
    assert spec.argv[1:3] == ["-m", "ipykernel_launcher"], f"python3 kernel is {spec.argv}"
    km = _ThisPythonKernel(kernel_name="python3")
    before = {d: _files(d) for d in (NOTEBOOKS, REPO / "urdf", REPO / "solutions")}
    client = NotebookClient(
        nb,
        km=km,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    start = time.perf_counter()
    client.execute(env=env)
    print(f"{name}: executed in {time.perf_counter() - start:.1f} s")
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code), f"{name}: not every code cell ran"
    errors = [f"{o.ename}: {o.evalue}" for c in code for o in c.outputs if o.output_type == "error"]
    assert not errors, f"{name}: {errors}"
    for folder, files in before.items():
        new = _files(folder) - files
        assert not new, f"{name} wrote {sorted(new)} into {folder}"
