"""Entries of B and C that vanish by the structure of a kinematic chain, whatever its values.

In a chain (or tree) whose joints are numbered parents first, as Pinocchio numbers them,
m_ij depends on q_k only for k > min(i, j): joint min(i, j) and the joints before it move
the bodies of both i and j rigidly. So D_ijk = ∂m_ij/∂q_k vanishes for k ≤ min(i, j), and
D_ijk = D_jik since M is symmetric. A Christoffel symbol
b_ijk = ½(D_ijk + D_ikj − D_jki) whose remaining terms cancel is identically zero: b_iii,
b_i00 for i = 0, b_101 (2b_212 in the seed's names) and more. Every engine writes these
entries as exactly 0.0; they are found from n alone, never from a derivation.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armdyn.form import pairs


def _christoffel_terms(i: int, j: int, k: int) -> dict[tuple[int, int, int], float]:
    """Return b_ijk as {(a, b, c): weight} over the structurally nonzero D_abc, a ≤ b."""
    terms: dict[tuple[int, int, int], float] = {}
    for (a, b, c), w in (((i, j, k), 0.5), ((i, k, j), 0.5), ((j, k, i), -0.5)):
        a, b = min(a, b), max(a, b)
        if c > a:  # D_abc can be nonzero only for c > min(a, b)
            terms[(a, b, c)] = terms.get((a, b, c), 0.0) + w
    return {key: w for key, w in terms.items() if w != 0.0}


def structural_zero(i: int, j: int, k: int) -> bool:
    """Return whether b_ijk (0-based) vanishes for every chain with these joint numbers."""
    return not _christoffel_terms(i, j, k)


@lru_cache(maxsize=None)
def zero_masks(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return boolean masks (n, n(n−1)/2) of B and (n, n) of C: True where always 0.0.

    The arrays are read-only and shared.
    """
    b_mask = np.array(
        [[structural_zero(i, j, k) for j, k in pairs(n)] for i in range(n)], dtype=bool
    ).reshape(n, len(pairs(n)))
    c_mask = np.array(
        [[structural_zero(i, j, j) for j in range(n)] for i in range(n)], dtype=bool
    ).reshape(n, n)
    b_mask.setflags(write=False)
    c_mask.setflags(write=False)
    return b_mask, c_mask
