"""Python source of a robot's closed form: one scalar and one vectorised function.

From a :class:`~armdyn.symbolic.derivation.Derivation` (its parameters substituted by their values)
the entries of M, B, C, G go through one common-subexpression elimination and are printed
twice: ``single(q1, …, qn)`` with :mod:`math` returns the flat tuple
(M row-major, B, C, G) and ``form(q, qs)`` the same as an ExplicitForm in one call;
``batch(q, M, B, C, G, W)`` with numpy fills the given zero-filled
(m, …) arrays for the rows of q (m, n), every operation a ufunc writing into a row of the
workspace W or straight into its output entry (:mod:`armdyn.symbolic.vectorcode`), skipping
entries that are identically 0. Symmetric M entries are computed once. The module also
states ``N_ROWS`` (the workspace rows batch needs, which bound a chunk's memory) and
``N_JOINTS``.
The source is made only from sympy expressions of a derivation, never from user text.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from armdyn.engine.fast import FORMAT

_UNPACK = 200  # workspace rows named per unpacking statement of the batch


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
    Entries that are polynomials in cos q_j, sin q_j and q_j (a numeric derivation) are
    eliminated by :func:`armdyn.symbolic.treecode.nested` instead: far fewer operations, in
    a fraction of the time.
    """
    from armdyn.symbolic.treecode import nested

    n = derivation.n
    exprs = entries(derivation)
    try:
        return nested(exprs, derivation.q)
    except NotImplementedError:  # not such polynomials (e.g. angle sums): sympy's cse below
        pass
    for i in range(n):
        for j in range(i):
            exprs[i * n + j] = exprs[j * n + i]
    if prepare is not None:
        exprs = prepare(exprs)
    return sp.cse(exprs, symbols=sp.numbered_symbols("x"), order="none")


def single_lines(derivation: object) -> list[str]:
    """Return the lines of ``single(q1, …, qn)`` and of ``form(q, qs)`` (both with math).

    ``single`` returns the flat tuple M, B, C, G. ``form`` returns the ExplicitForm at q
    (``qs`` = q.tolist()) in one frame: its names ``_fromiter``, ``_new``, ``_Form``,
    ``_setdict`` and ``_gravity`` are bound by armdyn (:func:`armdyn.engine.singles.closed_single`).
    """
    temps, reduced = _reduced(derivation)
    pr = _Printer()
    n, p = derivation.n, derivation.n * (derivation.n - 1) // 2
    names = ", ".join(str(s) for s in derivation.q)
    body = [f"    {s} = {pr.doprint(e)}" for s, e in temps]
    values = ", ".join(pr.doprint(e) for e in reduced)
    lines = [f"def single({names}):",
             '    """Return the flat tuple M, B, C, G at one configuration."""']
    lines += body + [f"    return ({values},)", "", ""]
    total = 2 * n * n + n * p + n
    if n == 3:  # rows 0–2, 3–5, 6–8 and 9 of one 10 × 3 array
        parts = {"M": "_r[0:3]", "B": "_r[3:6]", "C": "_r[6:9]", "G": "_r[9]"}
        shape = ".reshape(10, 3)"
    else:
        a, b, c = n * n, n * n + n * p, 2 * n * n + n * p
        parts = {"M": f"_r[:{a}].reshape({n}, {n})", "B": f"_r[{a}:{b}].reshape({n}, {p})",
                 "C": f"_r[{b}:{c}].reshape({n}, {n})", "G": f"_r[{c}:]"}
        shape = ""
    fields = ", ".join(f'"{k}": {v}' for k, v in parts.items())
    lines += ["def form(q, qs):",
              '    """Return the explicit form at q (qs = q.tolist()); _… bound by armdyn."""',
              f"    {names}, = qs"] + body
    lines += [f"    _r = _fromiter(({values},), float, {total}){shape}",
              "    _f = _new(_Form)",
              f'    _setdict(_f, "__dict__", {{"q": q, {fields}, "gravity": _gravity}})',
              "    return _f"]
    return lines


def _angle_sums(exprs: list, q: tuple) -> tuple[list, list[sp.Symbol]]:
    """Replace cos/sin of sums of joint angles by symbols ``_c12``, ``_s3`` ….

    A vectorised cos or sin costs about ten times an addition, so ``cos(q1 + q2 + q3)`` is
    computed as ``c12*c3 - s12*s3`` from ``c12``, ``s12`` (made the same way) and the
    per-joint ``c3``, ``s3`` (:func:`_trig_definitions`): 2n trigonometric calls at most,
    whatever the number of sums. Returns the entries with the symbols in place of cos/sin,
    and the symbols used.
    """
    found: dict[sp.Expr, sp.Symbol] = {}
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.cos, sp.sin):
            terms = sp.Add.make_args(f.args[0])
            if all(t in q for t in terms) and len(set(terms)) == len(terms):
                key = "".join(str(q.index(t) + 1) for t in sorted(terms, key=q.index))
                found[f] = sp.Symbol(("_c" if isinstance(f, sp.cos) else "_s") + key)
    return [sp.sympify(e).xreplace(found) for e in exprs], list(found.values())


def _trig_definitions(used: list[sp.Symbol], q: tuple, half_angle: bool) -> list:
    """Return the definitions (symbol, expression) of ``used`` in evaluation order.

    Per joint ``_c3 = cos(q3)``, ``_s3 = sin(q3)``, or with ``half_angle`` from one tangent,
    t = tan(q/2): cos q = (1 − t²)/(1 + t²), sin q = 2t/(1 + t²) (numpy's float64 tan is
    SIMD-vectorised where its sin and cos are not, so this can be several times faster).
    Sums by the angle-sum identities; what nothing uses is dropped.
    """
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    made: set[str] = set()
    sym = sp.Symbol

    def make(key: str) -> None:  # both _c<key> and _s<key>
        if key in made:
            return
        made.add(key)
        c, s = sym(f"_c{key}"), sym(f"_s{key}")
        if len(key) == 1:
            angle = q[int(key) - 1]
            if not half_angle:
                defs.extend([(c, sp.cos(angle)), (s, sp.sin(angle))])
                return
            t, tt, r = sym(f"_t{key}"), sym(f"_tt{key}"), sym(f"_r{key}")
            defs.extend([(t, sp.tan(angle / 2)), (tt, t * t), (r, 1 / (1 + tt)),
                         (c, (1 - tt) * r), (s, 2 * t * r)])
            return
        head, last = key[:-1], key[-1]
        make(head)
        make(last)
        ch, sh, cl, sl = sym(f"_c{head}"), sym(f"_s{head}"), sym(f"_c{last}"), sym(f"_s{last}")
        defs.extend([(c, ch * cl - sh * sl), (s, sh * cl + ch * sl)])

    for symbol in sorted(used, key=lambda s: (len(s.name), s.name)):
        make(symbol.name[2:])
    needed, kept = set(used), []
    for target, expr in reversed(defs):  # drop what nothing uses (e.g. s123 when only c123 is)
        if target in needed:
            kept.append((target, expr))
            needed.update(expr.free_symbols)
    return kept[::-1]


def batch_variants(derivation: object, modes: tuple[bool, ...] = (False, True)) -> dict:
    """Return {half_angle: (lines, rows)} of :func:`batch_lines` for ``modes``, one CSE."""
    n = derivation.n
    npairs = n * (n - 1) // 2
    used: list = []

    def prepare(exprs: list) -> list:
        new, symbols = _angle_sums(exprs, tuple(derivation.q))
        used.extend(symbols)
        return new

    temps, reduced = _reduced(derivation, prepare)
    targets = ([f"M[:, {i}, {j}]" for i in range(n) for j in range(n)]
               + [f"B[:, {i}, {p}]" for i in range(n) for p in range(npairs)]
               + [f"C[:, {i}, {j}]" for i in range(n) for j in range(n)]
               + [f"G[:, {i}]" for i in range(n)])
    outputs = [(t, e) for t, e in zip(targets, reduced) if not (e.is_Number and e == 0)]
    return {half: _program(derivation, _trig_definitions(used, tuple(derivation.q), half)
                           + list(temps), outputs) for half in modes}


def _program(derivation: object, definitions: list, outputs: list) -> tuple[list[str], int]:
    """Return the lines of ``batch`` evaluating ``definitions`` then ``outputs``."""
    from armdyn.symbolic.vectorcode import Program

    n = derivation.n
    statements = [(s, sp.sympify(e)) for s, e in definitions]
    last: dict[sp.Symbol, int] = {}
    for k, (_, e) in enumerate(statements + [(None, sp.sympify(e)) for _, e in outputs]):
        for s in e.free_symbols:
            last[s] = k
    prog = Program()
    for s in derivation.q:
        prog.input(s)  # rows 0 … n−1 hold the joint angles
    for s in [s for s in derivation.q if s not in last]:
        prog.release(s)
    for k, (target, e) in enumerate(statements + outputs):
        if isinstance(target, str):
            prog.output(target, e)
        elif target in last:  # a definition nothing reads is not evaluated
            prog.define(target, e)
        for s in [s for s in prog.names if last.get(s, -1) == k]:
            prog.release(s)  # read for the last time: its row is free again
    names = [f"w{k}" for k in range(prog.rows)]
    lines = ["def batch(q, M, B, C, G, W=None):",
             '    """Fill M, B, C, G (m, ...; zero-filled) at the rows of q (m, n)."""',
             "    if W is None:",
             f"        W = _np.empty(({prog.rows}, len(q)))",
             f"    W[:{n}] = q.T"]
    for start in range(0, len(names), _UNPACK):  # Python unpacks at most 256 names at once
        group = names[start:start + _UNPACK]
        lines.append(f"    {', '.join(group)}, *_ = W[{start}:{start + len(group)}]")
    lines += [f"    {line}" for line in prog.lines]
    return lines, prog.rows


def batch_lines(derivation: object, half_angle: bool = False) -> tuple[list[str], int]:
    """Return the lines of ``batch(q, M, B, C, G, W=None)`` and its number of workspace rows.

    The arrays M, B, C, G are zero-filled by the caller (entries that are identically 0 are
    skipped); ``W`` is a workspace of at least that many rows of len(q) (made when not
    given). Every operation is a ufunc writing into a row of W or into its output entry
    (:mod:`armdyn.symbolic.vectorcode`). Sines and cosines of joint-angle sums are built from the
    per-joint ones (:func:`_angle_sums`; ``half_angle``: see :func:`_trig_definitions`).
    """
    return batch_variants(derivation, (half_angle,))[half_angle]


def module_source(name: str, n: int, single: list[str], batch: tuple[list[str], int],
                  header: str = "") -> str:
    """Return the module: docstring, imports, N_JOINTS, N_ROWS, FORMAT, single, batch."""
    lines = [f'"""Closed form of {name} (generated by armdyn; do not edit).', "", header,
             '"""', "", "from math import cos, sin, sqrt", "", "import numpy as _np", "",
             f"N_JOINTS = {n}", f"N_ROWS = {batch[1]}", f"FORMAT = {FORMAT}", "", ""]
    return "\n".join(lines + single + ["", ""] + batch[0]) + "\n"


def generate(derivation: object, header: str = "") -> str:
    """Return the source of the module described in the module docstring."""
    return module_source(derivation.robot_name, derivation.n, single_lines(derivation),
                         batch_lines(derivation), header)
