"""Numbers from sympy expressions by walking their trees with numpy; no code is generated.

The solution checker evaluates a user's entries this way, and the cross-check's symbolic
solver the derivation's entries: nothing is printed, compiled or executed, so an entry
costs time and memory in proportion to its (bounded) number of distinct nodes, and the
cross-check shares no code generator with the closed-form engine it checks. A subtree
that occurs several times is evaluated once, and each intermediate array is dropped after
its last use.

Supported nodes: symbols (the inputs), numbers, π and e, ``+``, ``*``, powers with a
numeric exponent, sin and cos, and Abs, cosh and sinh (which sympy makes of some allowed
solution text). A negative number to a fractional power is NaN (numpy's real power), a
division by zero ±inf, anything that overflows to ``inf - inf`` NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from armdyn.errors import ArmdynError

_CONST, _INPUT, _ADD, _MUL, _POW, _FUNCTION = range(6)
# sin and cos, and what sympy makes of allowed text: (x**2)**(1/2) is Abs(x) for a real
# x, cos(x*(-1)**(1/2)) is cosh(x)
_FUNCTIONS = {sp.sin: np.sin, sp.cos: np.cos, sp.Abs: np.abs, sp.cosh: np.cosh, sp.sinh: np.sinh}


class EvaluationError(ArmdynError):
    """An expression holds a node the evaluator does not know, or a symbol with no value."""


@dataclass(frozen=True)
class Program:
    """Expressions flattened into steps, each step's arguments earlier steps.

    Attributes:
        inputs: The symbols, in the order :meth:`__call__` takes their values.
        steps: (kind, payload, argument steps) per distinct node, arguments first.
        outputs: The step of each expression.
        drops: Per step, the earlier steps it is the last to read (not outputs): their
            values are dropped once it has run.
    """

    inputs: tuple[sp.Symbol, ...]
    steps: tuple[tuple[int, object, tuple[int, ...]], ...]
    outputs: tuple[int, ...]
    drops: tuple[tuple[int, ...], ...]

    def __call__(self, *values: object) -> list[np.ndarray]:
        """Return each expression's value at ``values`` (one array or number per input).

        The inputs broadcast with one another as numpy arrays do; each result has their
        broadcast shape.
        """
        if len(values) != len(self.inputs):
            names = ", ".join(str(s) for s in self.inputs)
            raise EvaluationError(
                f"{len(values)} values for {len(self.inputs)} inputs; one each for {names}",
                value=len(values),
                allowed=[str(s) for s in self.inputs],
            )
        arrays = [np.asarray(v, dtype=float) for v in values]
        shape = np.broadcast_shapes(*(a.shape for a in arrays)) if arrays else ()
        slots: list[object] = [None] * len(self.steps)
        with np.errstate(all="ignore"):
            for k, (kind, payload, args) in enumerate(self.steps):
                slots[k] = _step(kind, payload, [slots[a] for a in args], arrays)
                for done in self.drops[k]:
                    slots[done] = None
        return [np.broadcast_to(np.asarray(slots[k], dtype=float), shape) for k in self.outputs]


def _step(kind: int, payload: object, args: list, inputs: list[np.ndarray]) -> object:
    if kind == _CONST:
        return payload
    if kind == _INPUT:
        return inputs[payload]
    if kind == _ADD:
        total = args[0] + args[1]
        for a in args[2:]:
            total = total + a
        return total
    if kind == _MUL:
        product = args[0] * args[1]
        for a in args[2:]:
            product = product * a
        return product
    if kind == _POW:
        base = args[0]
        if payload == 2:
            return base * base
        if payload == -1:
            return 1.0 / base
        return np.power(base, payload)
    return payload(args[0])


def compile_program(exprs: Sequence[sp.Expr], inputs: Sequence[sp.Symbol]) -> Program:
    """Return the :class:`Program` evaluating ``exprs`` at values of ``inputs``.

    Raises:
        EvaluationError: A node other than the supported ones, a non-numeric exponent,
            or a symbol that is not among ``inputs``.
    """
    index: dict[sp.Basic, int] = {}
    steps: list[tuple[int, object, tuple[int, ...]]] = []
    for k, s in enumerate(inputs):
        index[s] = len(steps)
        steps.append((_INPUT, k, ()))
    outputs = []
    for expr in map(sp.sympify, exprs):
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in index:
                continue
            children = _children(node)
            if ready or not children:
                index[node] = len(steps)
                steps.append(_node_step(node, [index[c] for c in children]))
            else:
                stack.append((node, True))
                stack.extend((c, False) for c in children if c not in index)
        outputs.append(index[expr])
    last_use = list(range(len(steps)))
    for k, (_, _, args) in enumerate(steps):
        for a in args:
            last_use[a] = k
    drops: list[list[int]] = [[] for _ in steps]
    kept = set(outputs)
    for k, last in enumerate(last_use):
        if k not in kept:
            drops[last].append(k)
    return Program(tuple(inputs), tuple(steps), tuple(outputs), tuple(map(tuple, drops)))


def _children(node: sp.Basic) -> tuple[sp.Basic, ...]:
    if node.is_Pow:
        return (node.base,)
    if node.is_Add or node.is_Mul or node.func in _FUNCTIONS:
        return node.args
    return ()


def _node_step(node: sp.Basic, args: list[int]) -> tuple[int, object, tuple[int, ...]]:
    if node.is_Number or node.is_NumberSymbol:  # numpy scalars: 1/0 is inf, as for arrays
        return (_CONST, np.float64(float(node)), ())
    if node.is_Add:
        return (_ADD, None, tuple(args))
    if node.is_Mul:
        return (_MUL, None, tuple(args))
    if node.is_Pow:
        if not (node.exp.is_number and node.exp.is_real):
            raise EvaluationError(
                f"power {node} has the exponent {node.exp}, not a real number; allowed: "
                "numeric exponents",
                value=str(node.exp),
                allowed="numeric exponents",
            )
        exponent = float(node.exp)
        return (_POW, int(exponent) if exponent in (2.0, -1.0) else exponent, tuple(args))
    if node.func in _FUNCTIONS:
        return (_FUNCTION, _FUNCTIONS[node.func], tuple(args))
    if node.is_Symbol:
        raise EvaluationError(f"symbol '{node}' has no value; allowed: the inputs", value=str(node))
    allowed = ["symbols", "numbers", "pi", "E", "+", "*", "**", "sin", "cos", "Abs", "cosh", "sinh"]
    raise EvaluationError(
        f"cannot evaluate {type(node).__name__} nodes; allowed: {', '.join(allowed)}",
        value=type(node).__name__,
        allowed=allowed,
    )


def evaluate_derivation(derivation: object, q: object) -> tuple[np.ndarray, ...]:
    """Return (M, B, C, G) of a derivation at q (n,) or (N, n), at its parameter values.

    The shapes are those of :func:`armdyn.symbolic.derivation.numeric` (a leading N axis
    for a batch); the entries are evaluated by walking their trees.
    """
    d = derivation
    q = np.asarray(q, dtype=float)
    batch = q.reshape(-1, d.n)
    terms = (d.M, d.B, d.C, d.G)
    program = compile_program([e for t in terms for e in t], [*d.q, *d.parameters])
    values = program(*batch.T, *d.parameters.values())
    out, start = [], 0
    for t in terms:
        size = t.rows * t.cols
        block = (
            np.stack(values[start : start + size], axis=-1) if size else np.empty((len(batch), 0))
        )
        out.append(block.reshape(len(batch), t.rows, t.cols))
        start += size
    out[3] = out[3].reshape(len(batch), d.n)
    return tuple(a if q.ndim == 2 else a[0] for a in out)
