"""Entries of B and C that vanish by the structure of a kinematic chain, whatever its values.

In a chain (or tree) whose joints are numbered parents first, as Pinocchio numbers them,
m_ij depends on q_k only for k > min(i, j): joint min(i, j) and the joints before it move
the bodies of both i and j rigidly. So D_ijk = ∂m_ij/∂q_k vanishes for k ≤ min(i, j), and
D_ijk = D_jik since M is symmetric. A Christoffel symbol
b_ijk = ½(D_ijk + D_ikj − D_jki) whose remaining terms cancel is identically zero: b_iii,
b_i00 for i = 0, b_101 (2b_212 in the entries' names) and more. Every engine writes these
entries as exactly 0.0; they are found from n alone, never from a derivation.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armdyn.dynamics.form import pair_index


def _zero(n: int, i: np.ndarray, j: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Return where b_ijk (0-based index arrays below ``n``) vanishes for every chain.

    b_ijk = ½ D_ijk + ½ D_ikj − ½ D_jki; D_abc stands for D_min(a,b),max(a,b),c and is
    structurally nonzero only for c > min(a, b). The symbol vanishes when the weights of
    its nonzero terms cancel on every D they name.
    """
    terms = []
    for (a, b, c), weight in (((i, j, k), 0.5), ((i, k, j), 0.5), ((j, k, i), -0.5)):
        low, high = np.minimum(a, b), np.maximum(a, b)
        terms.append(((low * n + high) * n + c, np.where(c > low, weight, 0.0)))
    zero = np.ones(np.broadcast_shapes(i.shape, j.shape, k.shape), dtype=bool)
    for key, weight in terms:
        net = sum(np.where(other == key, w, 0.0) for other, w in terms)
        zero &= (weight == 0.0) | (net == 0.0)
    return zero


@lru_cache(maxsize=None)
def zero_masks(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return boolean masks (n, n(n−1)/2) of B and (n, n) of C: True where always 0.0.

    The arrays are read-only and shared.
    """
    j, k = pair_index(n)
    i = np.arange(n)[:, None]
    b_mask = _zero(n, i, j[None, :], k[None, :]).reshape(n, len(j))
    c_mask = _zero(n, i, i.T, i.T).reshape(n, n)
    b_mask.setflags(write=False)
    c_mask.setflags(write=False)
    return b_mask, c_mask
