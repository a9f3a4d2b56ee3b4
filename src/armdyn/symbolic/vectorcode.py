"""Straight-line numpy code for sympy expressions, every temporary a row of one workspace.

:class:`Program` turns a sequence of definitions ``symbol = expression`` and of outputs
``target = expression`` into ufunc calls that each write ``out=`` either a row ``wK`` of
the caller's workspace ``W`` or the output itself. Rows are reused as soon as nothing
reads them any more, so a chunk of a batch allocates no memory at all (fresh temporaries
would cost a page fault per 4 KiB each time the allocator hands memory back to the
system). Subtractions are printed as ``subtract`` (not ``add`` of a negated term), integer
powers as products, ``1/x`` as ``divide``. Only the node types sympy produces for the
explicit form are accepted (numbers, symbols, +, ×, powers, cos/sin/tan, sqrt); anything
else raises :class:`NotImplementedError`.
"""

from __future__ import annotations

import sympy as sp

_FUNCTIONS = {sp.cos: "cos", sp.sin: "sin", sp.tan: "tan"}


class Program:
    """Lines of numpy code evaluating definitions and outputs into workspace rows."""

    def __init__(self) -> None:
        """Start an empty program with no workspace rows in use."""
        self.lines: list[str] = []
        self.names: dict[sp.Symbol, str] = {}  # a defined symbol -> its row
        self.scalars: dict[sp.Symbol, str] = {}  # a parameter -> its Python float's name
        self.free: list[str] = []
        self.rows = 0

    # -- workspace rows ------------------------------------------------------------------
    def row(self) -> str:
        """Return a free workspace row (a new one when none is free)."""
        if self.free:
            return self.free.pop()
        self.rows += 1
        return f"w{self.rows - 1}"

    def input(self, symbol: sp.Symbol) -> str:
        """Give ``symbol`` a row of its own (filled by the caller) and return it."""
        self.names[symbol] = name = self.row()
        return name

    def scalar(self, symbol: sp.Symbol, name: str) -> None:
        """Read ``symbol`` as the Python number ``name`` (a parameter, not a row)."""
        self.scalars[symbol] = name

    def release(self, symbol: sp.Symbol) -> None:
        """Hand the row of ``symbol`` back: nothing reads it after this point."""
        self.free.append(self.names.pop(symbol))

    # -- statements ----------------------------------------------------------------------
    def define(self, symbol: sp.Symbol, expr: sp.Expr) -> None:
        """Emit ``symbol = expr`` into a row of its own."""
        operand, owned = self._value(sp.sympify(expr), None)
        if not owned:  # a plain copy of another symbol or a number
            name = self.row()
            self.lines.append(f"_np.copyto({name}, {operand})")
            operand = name
        self.names[symbol] = operand

    def output(self, target: str, expr: sp.Expr) -> None:
        """Emit ``target = expr`` (``target`` an array view such as ``M[:, 0, 1]``)."""
        expr = sp.sympify(expr)
        if expr.is_Number or expr.is_Symbol:
            self.lines.append(f"{target} = {self._value(expr, None)[0]}")
        else:
            self._value(expr, target)

    # -- expressions ---------------------------------------------------------------------
    def _value(self, e: sp.Expr, out: str | None) -> tuple[str, bool]:
        """Emit e (into ``out`` if given); return (operand, whether it is a row we own)."""
        if e.is_Number:
            return repr(float(e)), False
        if e.is_Symbol:
            return (self.names[e] if e in self.names else self.scalars[e]), False
        if e.is_Add:
            return self._add(e, out)
        if e.is_Mul:
            return self._mul(e, out)
        if e.is_Pow:
            return self._pow(e, out)
        if type(e) in _FUNCTIONS and len(e.args) == 1:
            return self._call(_FUNCTIONS[type(e)], [self._value(e.args[0], None)], out)
        raise NotImplementedError(f"no vectorised form for {type(e).__name__}")

    def _call(
        self,
        ufunc: str,
        operands: list[tuple[str, bool]],
        out: str | None,
    ) -> tuple[str, bool]:
        """Emit one ufunc call; its result goes to ``out``, an owned operand or a new row."""
        dest = out
        if dest is None:
            dest = next((name for name, owned in operands if owned), None) or self.row()
        args = ", ".join(name for name, _ in operands)
        self.lines.append(f"_np.{ufunc}({args}, out={dest})")
        for name, owned in operands:
            if owned and name != dest:
                self.free.append(name)
        return dest, out is None

    def _add(self, e: sp.Expr, out: str | None) -> tuple[str, bool]:
        terms = [(-a, False) if a.could_extract_minus_sign() else (a, True) for a in e.args]
        terms.sort(key=lambda t: not t[1])  # a positive term first, where there is one
        first, positive = terms[0]
        acc = self._value(first, None)
        if not positive:  # every term is negative
            acc = self._call("negative", [acc], None)
        for k, (term, plus) in enumerate(terms[1:], start=2):
            operand = self._value(term, None)
            last = k == len(terms)
            acc = self._call("add" if plus else "subtract", [acc, operand], out if last else None)
        return acc

    def _mul(self, e: sp.Expr, out: str | None) -> tuple[str, bool]:
        coeff, rest = e.as_coeff_Mul()
        factors = list(sp.Mul.make_args(rest))
        if coeff == -1:
            inner = sp.Mul(*factors)
            return self._call("negative", [self._value(inner, None)], out)
        operands = [self._value(f, None) for f in factors]
        if coeff != 1:
            operands.insert(0, (repr(float(coeff)), False))
        acc = operands[0]
        for k, operand in enumerate(operands[1:], start=2):
            acc = self._call("multiply", [acc, operand], out if k == len(operands) else None)
        return acc

    def _pow(self, e: sp.Expr, out: str | None) -> tuple[str, bool]:
        base, exp = e.args
        if exp == sp.Rational(1, 2):
            return self._call("sqrt", [self._value(base, None)], out)
        if exp.is_Integer and int(exp) < 0:
            positive = base if exp == -1 else sp.Pow(base, -exp, evaluate=False)
            return self._call("divide", [("1.0", False), self._value(positive, None)], out)
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b, owned = self._value(base, None)
            acc = (b, False)  # the base is read by every product: never overwritten
            for k in range(2, int(exp) + 1):
                acc = self._call("multiply", [acc, (b, False)], out if k == int(exp) else None)
            if owned:
                self.free.append(b)
            return acc
        return self._call("power", [self._value(base, None), (repr(float(exp)), False)], out)
