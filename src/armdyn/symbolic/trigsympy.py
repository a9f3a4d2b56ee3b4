"""TrigPoly polynomials as sympy expressions, built in sympy's canonical order."""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp
from sympy.core.basic import Basic, ordering_of_classes

from armdyn.symbolic.trigpoly import TrigPoly

_RANK = {name: i for i, name in enumerate(ordering_of_classes)}
_UNKNOWN = len(ordering_of_classes) + 1


def compare_key(expr: Basic, memo: dict) -> tuple:
    """Return a sort key that orders expressions as sympy's ``Basic.compare`` does.

    ``compare`` ranks the class (by ``ordering_of_classes``, else by name), then the
    length of the hashable content, then its items in turn; the key is that triple as a
    tuple, so one key per argument replaces the comparisons of ``_addsort`` and
    ``_mulsort`` (the canonical order of a sum's terms and of a product's factors).
    ``memo`` keeps the keys of subexpressions (shared factors).
    """
    key = memo.get(expr)
    if key is None:
        name = type(expr).__name__
        rank = _RANK.get(name, _UNKNOWN)
        content = expr._hashable_content()
        items = tuple(compare_key(x, memo) if isinstance(x, Basic) else x for x in content)
        key = ((rank, name if rank == _UNKNOWN else ""), len(content), items)
        memo[expr] = key
    return key


def to_sympy(poly: TrigPoly, q: Sequence[sp.Symbol]) -> sp.Expr:
    """Return the sympy expression in cos(q_i), sin(q_i) and q_i.

    Built directly in sympy's canonical form (the argument order sympy itself would
    choose), which is many times faster than evaluating Add and Mul on large sums.
    """
    space = poly.space
    factors = []
    for j, slots in enumerate(space.slots):
        if len(slots) == 2:
            factors += [(slots[0], sp.cos(q[j])), (slots[1], sp.sin(q[j]))]
        else:
            factors.append((slots[0], q[j]))
    terms = []
    cache = space.factor_cache
    for mono, coef in poly.terms.items():
        if coef == 0.0:
            continue
        if mono not in cache:
            exps = space.exponents(mono)
            args = [f if exps[s] == 1 else sp.Pow(f, exps[s]) for s, f in factors if exps[s]]
            args.sort(key=lambda f: compare_key(f, space.factor_keys))
            cache[mono] = args
        args = list(cache[mono])
        coef = float(coef)
        number = sp.Integer(int(coef)) if float(coef).is_integer() else sp.Float(coef)
        if number != 1 or not args:
            args.insert(0, number)
        terms.append(args[0] if len(args) == 1 else sp.Mul._from_args(args))
    if not terms:
        return sp.Integer(0)
    memo: dict[sp.Basic, tuple] = {}
    terms.sort(key=lambda t: compare_key(t, memo))
    return terms[0] if len(terms) == 1 else sp.Add._from_args(terms)
