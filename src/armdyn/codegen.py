"""Python source of a robot's closed form: one scalar and one vectorised function.

From a :class:`~armdyn.symbolic.Derivation` (its parameters substituted by their values)
the entries of M, B, C, G go through one common-subexpression elimination and are printed
twice: ``single(q1, …, qn)`` with :mod:`math` returns the flat tuple
(M row-major, B, C, G); ``batch(q, M, B, C, G)`` with numpy fills the given zero-filled
(m, …) arrays for the rows of q (m, n), writing each entry's last operation straight into
its place and skipping entries that are identically 0. Symmetric M entries are computed
once. The module also states ``N_TEMPS`` (the number of temporaries, which bounds a
chunk's memory) and ``N_JOINTS``.
The source is made only from sympy expressions of a derivation, never from user text.
"""

from __future__ import annotations

import re

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from armdyn.fast import FORMAT


class _Printer(PythonCodePrinter):
    """Prints ``cos(x)``, ``x*x`` and floats with all 17 significant digits."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": False, "standard": "python3"})

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return repr(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        return repr(float(expr))

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.args
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 200)
            return "*".join([b] * int(exp))
        return super()._print_Pow(expr, rational=rational)


def entries(derivation: object) -> list[sp.Expr]:
    """Return the flat list M (row-major), B, C, G with the parameters substituted."""
    d = derivation
    subs = {s: sp.Float(v) for s, v in d.parameters.items()}
    exprs = list(d.M) + list(d.B) + list(d.C) + list(d.G)
    return [sp.sympify(e).xreplace(subs) if subs else sp.sympify(e) for e in exprs]


def _reduced(derivation: object, prepare: object = None) -> tuple[list, list]:
    """Return sympy.cse of the entries (the lower triangle of M repeating the upper).

    ``prepare``, if given, maps the list of entries to a new list before the elimination.
    """
    n = derivation.n
    exprs = entries(derivation)
    for i in range(n):
        for j in range(i):
            exprs[i * n + j] = exprs[j * n + i]
    if prepare is not None:
        exprs = prepare(exprs)
    return sp.cse(exprs, symbols=sp.numbered_symbols("x"), order="none")


def single_lines(derivation: object) -> list[str]:
    """Return the lines of ``single(q1, …, qn)`` (math, flat tuple M, B, C, G)."""
    temps, reduced = _reduced(derivation)
    pr = _Printer()
    names = ", ".join(str(s) for s in derivation.q)
    lines = [f"def single({names}):",
             '    """Return the flat tuple M, B, C, G at one configuration."""']
    lines += [f"    {s} = {pr.doprint(e)}" for s, e in temps]
    lines.append("    return (" + ", ".join(pr.doprint(e) for e in reduced) + ",)")
    return lines


def _angle_sums(exprs: list, q: tuple, half_angle: bool = False) -> tuple[list, list[str]]:
    """Replace cos/sin of sums of joint angles by products of per-joint sines and cosines.

    A vectorised cos or sin costs about ten times an addition, so ``cos(q1 + q2 + q3)`` is
    computed as ``c12*c3 - s12*s3`` from ``c12``, ``s12`` (made the same way) and the
    per-joint ``c3 = cos(q3)``, ``s3 = sin(q3)``: 2n trigonometric calls at most, whatever
    the number of sums. With ``half_angle`` the per-joint pair comes from one tangent,
    t = tan(q/2): cos q = (1 − t²)/(1 + t²), sin q = 2t/(1 + t²) (numpy's float64 tan is
    SIMD-vectorised where its sin and cos are not, so this is several times faster).
    Returns the entries with symbols ``_c12``, ``_s3`` … in place of cos/sin, and the lines
    that compute those symbols.
    """
    found: dict[sp.Expr, sp.Symbol] = {}
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.cos, sp.sin):
            terms = sp.Add.make_args(f.args[0])
            if all(t in q for t in terms) and len(set(terms)) == len(terms):
                key = "".join(str(q.index(t) + 1) for t in sorted(terms, key=q.index))
                found[f] = sp.Symbol(("_c" if isinstance(f, sp.cos) else "_s") + key)
    lines: list[str] = []
    made: set[str] = set()

    def make(key: str) -> None:  # both _c<key> and _s<key>
        if key in made:
            return
        made.add(key)
        if len(key) == 1:
            name = str(q[int(key) - 1])
            if not half_angle:
                lines.extend([f"    _c{key} = cos({name})", f"    _s{key} = sin({name})"])
                return
            lines.extend([f"    _t{key} = tan(0.5*{name})", f"    _tt{key} = _t{key}*_t{key}",
                          f"    _r{key} = 1.0/(1.0 + _tt{key})",
                          f"    _c{key} = (1.0 - _tt{key})*_r{key}",
                          f"    _s{key} = (_t{key} + _t{key})*_r{key}"])
            return
        head, last = key[:-1], key[-1]
        make(head)
        make(last)
        lines.extend([f"    _c{key} = _c{head}*_c{last} - _s{head}*_s{last}",
                      f"    _s{key} = _s{head}*_c{last} + _c{head}*_s{last}"])

    for symbol in sorted(found.values(), key=lambda s: (len(s.name), s.name)):
        make(symbol.name[2:])
    used = {s.name for s in found.values()}
    kept = []
    for line in reversed(lines):  # drop what nothing uses (e.g. s123 when only c123 is)
        target, rhs = line.split(" = ")
        if target.strip() in used:
            kept.append(line)
            used.update(re.findall(r"_(?:[csr]|tt?)\d+", rhs))
    return [sp.sympify(e).xreplace(found) for e in exprs], kept[::-1]


def batch_lines(derivation: object, half_angle: bool = False) -> tuple[list[str], int]:
    """Return the lines of ``batch(q, M, B, C, G)`` and its number of temporaries.

    The arrays M, B, C, G are zero-filled by the caller. Sines and cosines of joint-angle
    sums are built from the per-joint ones (:func:`_angle_sums`, which also says what
    ``half_angle`` does).
    """
    n = derivation.n
    npairs = n * (n - 1) // 2
    trig: list[str] = []

    def prepare(exprs: list) -> list:
        new, lines = _angle_sums(exprs, tuple(derivation.q), half_angle)
        trig.extend(lines)
        return new

    temps, reduced = _reduced(derivation, prepare)
    pr = _Printer()
    lines = ["def batch(q, M, B, C, G):",
             '    """Fill M, B, C, G (m, ...; zero-filled) at the rows of q (m, n)."""',
             "    cos, sin, tan, sqrt = _np.cos, _np.sin, _np.tan, _np.sqrt",
             "    qt = q.T.copy()"]
    lines += [f"    {s} = qt[{k}]" for k, s in enumerate(derivation.q)]
    lines += trig
    lines += [f"    {s} = {pr.doprint(e)}" for s, e in temps]
    targets = ([f"M[:, {i}, {j}]" for i in range(n) for j in range(n)]
               + [f"B[:, {i}, {p}]" for i in range(n) for p in range(npairs)]
               + [f"C[:, {i}, {j}]" for i in range(n) for j in range(n)]
               + [f"G[:, {i}]" for i in range(n)])
    for t, e in zip(targets, reduced):
        if e.is_Number and e == 0:
            continue  # the caller's arrays are zero-filled
        if e.is_Add or e.is_Mul:  # the last operation writes into the target directly
            ufunc = "_np.add" if e.is_Add else "_np.multiply"
            head = e.func(*e.args[:-1])
            lines.append(f"    {ufunc}({pr.doprint(head)}, {pr.doprint(e.args[-1])}, out={t})")
        else:
            lines.append(f"    {t} = {pr.doprint(e)}")
    return lines, len(temps) + len(trig)


def module_source(name: str, n: int, single: list[str], batch: tuple[list[str], int],
                  header: str = "") -> str:
    """Return the module: docstring, imports, N_JOINTS, N_TEMPS, FORMAT, single, batch."""
    lines = [f'"""Closed form of {name} (generated by armdyn; do not edit).', "", header,
             '"""', "", "from math import cos, sin, sqrt", "", "import numpy as _np", "",
             f"N_JOINTS = {n}", f"N_TEMPS = {batch[1]}", f"FORMAT = {FORMAT}", "", ""]
    return "\n".join(lines + single + ["", ""] + batch[0]) + "\n"


def generate(derivation: object, header: str = "") -> str:
    """Return the source of the module described in the module docstring."""
    return module_source(derivation.robot_name, derivation.n, single_lines(derivation),
                         batch_lines(derivation), header)
