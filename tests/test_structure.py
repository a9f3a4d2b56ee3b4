"""Structural zeros of B and C: from the chain's numbering alone, confirmed by sympy."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from armdyn.dynamics.form import entry_name
from armdyn.dynamics.structure import zero_masks


def generic_christoffel(n):
    """b[i][j][k] of a symmetric M whose m_ij is an unknown function of q_k, k > min(i, j)."""
    q = sp.symbols(f"q1:{n + 1}")
    m = {}
    for i in range(n):
        for j in range(i, n):
            m[i, j] = m[j, i] = (
                sp.Function(f"m{i}{j}")(*q[i + 1 :]) if i + 1 < n else sp.Symbol(f"c{i}{j}")
            )

    def b(i, j, k):
        return sp.simplify(
            (sp.diff(m[i, j], q[k]) + sp.diff(m[i, k], q[j]) - sp.diff(m[j, k], q[i])) / 2
        )

    return b


@pytest.mark.parametrize("n", range(1, 6))
def test_masks_are_the_symbols_that_vanish_for_every_chain(n):
    b = generic_christoffel(n)
    zero_b, zero_c = zero_masks(n)
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    for i in range(n):
        for col, (j, k) in enumerate(pairs):
            name = entry_name("B", i, col, n)
            assert zero_b[i, col] == (b(i, j, k) == 0), f"n = {n}: {name}"
        for j in range(n):
            assert zero_c[i, j] == (b(i, j, j) == 0), f"n = {n}: {entry_name('C', i, j, n)}"


def test_the_seed_arms_zeros():
    names = {entry_name("B", i, c, 3) for i, c in zip(*np.nonzero(zero_masks(3)[0]))}
    names |= {entry_name("C", i, c, 3) for i, c in zip(*np.nonzero(zero_masks(3)[1]))}
    assert names == {"b_111", "b_222", "b_333", "2b_212", "2b_313", "2b_323"}, names
    zero_b, zero_c = zero_masks(3)
    assert zero_c[0, 0] and not zero_c[0, 1], "b_111 vanishes, b_122 does not"


def _vanishes(i, j, k):
    """b_ijk's terms ½D_ijk + ½D_ikj − ½D_jki summed per D (D_abc = 0 unless c > min(a, b))."""
    weights = {}
    for (a, b, c), w in (((i, j, k), 0.5), ((i, k, j), 0.5), ((j, k, i), -0.5)):
        if c > min(a, b):
            key = (min(a, b), max(a, b), c)
            weights[key] = weights.get(key, 0.0) + w
    return all(w == 0.0 for w in weights.values())


@pytest.mark.parametrize("n", [6, 9, 13])
def test_masks_of_longer_chains_follow_the_rule_term_by_term(n):
    zero_b, zero_c = zero_masks(n)
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    for i in range(n):
        for col, (j, k) in enumerate(pairs):
            assert zero_b[i, col] == _vanishes(i, j, k), f"n = {n}: {entry_name('B', i, col, n)}"
        for j in range(n):
            assert zero_c[i, j] == _vanishes(i, j, j), f"n = {n}: {entry_name('C', i, j, n)}"


def test_masks_are_read_only():
    zero_b, _ = zero_masks(4)
    with pytest.raises(ValueError):
        zero_b[0, 0] = True
