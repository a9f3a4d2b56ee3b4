"""JAX rules of the printer: the numpy module's text on ``jax.numpy``.

:func:`module_text` is :func:`armdyn.codegen.numpy_.module_source` with ``jnp`` for the
array library and only jax imported: a module defining ``N_JOINTS``, ``GRAVITY``,
``PAIRS`` (1-based), ``explicit(q)`` → (M, B, C, G) for q of shape (n,) or (count, n) and
``torques(q, qd, qdd)`` (DESIGN.md "Code export"). The functions are pure and their
control flow depends on shapes alone, so they work under ``jax.jit``, ``jax.vmap`` and
``jax.grad``. JAX computes in float32 unless ``jax_enable_x64`` is set by the user; the
module says so in its docstring and never sets it itself.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from armdyn.codegen.graph import Graph
from armdyn.codegen.numpy_ import module_source

FILE = "{}_jax.py"  # the module's file name, NAME as {}
IMPORTS = ("import jax", "import jax.numpy as jnp")
NOTES = (
    "",
    "Usable under jax.jit, jax.vmap and jax.grad. JAX computes in float32 by default:",
    'for float64 call jax.config.update("jax_enable_x64", True) before the first jax',
    "computation (this module does not set it).",
)


def module_text(
    graph: Graph, n: int, gravity: tuple[float, float, float], header: Sequence[str]
) -> str:
    """Return the JAX module's text of the closed form ``graph``.

    Args:
        graph: Inputs q1…qn; outputs M (row-major), B, C, G flat.
        n: Number of joints.
        gravity: The gravity the graph was made for [m/s²].
        header: Lines of the module docstring (made comment-safe by module_source).
    """
    return module_source(
        graph, n, gravity, list(header), module="jnp", imports=IMPORTS, notes=NOTES
    )


def writers(
    graph: Graph, name: str, header: Sequence[str], gravity: tuple[float, float, float]
) -> dict[str, Callable[[str], None]]:
    """Return {file name: function writing it at a path} for the JAX export of ``graph``."""
    text = module_text(graph, len(graph.inputs), gravity, [*header, "Needs only jax."])
    return {FILE.format(name): lambda path: Path(path).write_text(text, encoding="utf-8")}
