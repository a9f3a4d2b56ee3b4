"""The one generator of closed-form code: a numpy module of a derivation.

From a :class:`~armdyn.symbolic.derivation.Derivation` the entries of M, B, C, G go
through one common-subexpression elimination and are printed as:

- ``single(q1, …, qn, P=PARAMETERS)`` with :mod:`math`: the flat tuple M (row-major), B,
  C, G at one configuration;
- ``batch(q, M, B, C, G, W=None, P=PARAMETERS)`` with numpy: fills the zero-filled
  (m, …) arrays at the rows of q (m, n), every operation a ufunc writing into a row of
  the workspace W or straight into its output entry (:mod:`armdyn.symbolic.vectorcode`),
  entries that are identically 0 skipped; sines and cosines of joint-angle sums built
  from one tangent of the half angle per joint, or from each joint's cos and sin for
  compiled code (:func:`_trig_definitions`);
- ``explicit_form(q, **overrides)``: (M, B, C, G) at q of shape (n,) or (N, n), a fixed
  template around ``batch``.

Symmetric M entries are computed once. The module states ``N_JOINTS``, ``N_ROWS`` (the
workspace rows of ``batch``), ``GRAVITY``, ``PAIRS``, ``PARAMETERS`` and ``FORMAT``.
With ``numbers=True`` the parameters' values are substituted before the elimination
(:class:`~armdyn.engine.closed.ClosedFormEngine`'s code, ``PARAMETERS`` empty); with
``numbers=False`` they stay names read from ``P`` (``armdyn derive --format python``).

The source is made only from numbers, the fixed symbol names of DESIGN.md (checked
against :data:`SYMBOL_NAME`) and, as a ``repr`` literal, a robot name that matches
:data:`armdyn.params.NAME`; never from other user text. It is loaded by
:func:`armdyn.engine.loader.load_closed_form`.
"""

from __future__ import annotations

import keyword
import re

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from armdyn.errors import ModelError
from armdyn.form import pairs
from armdyn.params import NAME
from armdyn.symbolic.exprdata import symbols_of

FORMAT = 5  # of the generated source; bump when it changes
TRIG = ("tangent", "sincos")  # how ``batch`` makes the joints' cosines and sines
SYMBOL_NAME = re.compile(r"[A-Za-z]{1,4}[0-9]{0,3}")  # q1, L2, Izz3, g, rx1, Ixy2
# the eliminations' names: x12 (sympy.cse, products), treecode's _n3, _c2, _s2, _p2_1_0_0
TEMP_NAME = re.compile(r"x[0-9]{1,7}|_n[0-9]{1,7}|_[cs][0-9]{1,2}|_p[0-9]{1,2}(?:_[0-9]{1,2}){3}")

_UNPACK = 200  # workspace rows named per unpacking statement of the batch


class _Printer(PythonCodePrinter):
    """Prints ``cos(x)``, ``x*x`` and floats with all 17 significant digits."""

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": False, "standard": "python3", "order": "none"})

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


def _checked_name(symbol: sp.Symbol) -> str:
    """Return a symbol's name, or raise ModelError when it is not a fixed symbol name."""
    name = symbol.name
    if not SYMBOL_NAME.fullmatch(name) or keyword.iskeyword(name):
        raise ModelError(
            f"symbol {name[:40]!r} is not one of armdyn's symbol names; "
            "no code is generated for it",
            value=name[:40],
            allowed=SYMBOL_NAME.pattern,
        )
    return name


def entries(derivation: object, numbers: bool = True, check: bool = True) -> list[sp.Expr]:
    """Return the flat list M (row-major), B, C, G (parameters substituted if ``numbers``).

    ``check``: refuse a symbol other than the joint variables (and parameters).
    """
    d = derivation
    subs = {s: sp.Float(v) for s, v in d.parameters.items()} if numbers else {}
    exprs = [sp.sympify(e) for e in list(d.M) + list(d.B) + list(d.C) + list(d.G)]
    exprs = [e.xreplace(subs) if subs else e for e in exprs]
    allowed = set(d.q) | (set() if numbers else set(d.parameters))
    for s in sorted(symbols_of(exprs) - allowed, key=str) if check else ():
        raise ModelError(
            f"entry holds the unknown symbol {str(s)[:40]!r}",
            value=str(s)[:40],
            allowed=sorted(map(str, allowed)),
        )
    for s in allowed:
        _checked_name(s)
    return exprs


def _monomials(exprs: list) -> tuple[list, list]:
    """Return (definitions, entries) with each distinct product of a sum's terms defined once.

    The elimination of an expanded polynomial (a URDF robot's derivation: thousands of
    terms c·cos(q2)·sin(q3)², …): linear in the number of terms, where sympy.cse takes
    tens of seconds.
    """
    symbols = sp.numbered_symbols("x")
    names: dict[sp.Expr, sp.Symbol] = {}
    temps, reduced = [], []
    for expr in exprs:
        terms = []
        for term in sp.Add.make_args(expr):
            coeff, rest = term.as_coeff_Mul()
            if rest == 1 or rest.is_Symbol:
                terms.append(term)
                continue
            if rest not in names:
                names[rest] = next(symbols)
                temps.append((names[rest], rest))
            terms.append(sp.Mul._from_args((coeff, names[rest])) if coeff != 1 else names[rest])
        reduced.append(sp.Add._from_args(terms) if len(terms) > 1 else sp.Add(*terms))
    return temps, reduced


def reduced(
    derivation: object, numbers: bool = True, nest: bool = True, use_cache: bool = True
) -> tuple[list, list]:
    """Return the eliminated entries (the lower triangle of M repeating the upper).

    Cached by the derivation's :func:`armdyn.symbolic.cache.fingerprint` (the elimination
    of a 9-joint URDF robot takes seconds); cached definitions must be named by
    :data:`TEMP_NAME`.

    sympy.cse for a derivation with symbolic parameters (an arm's: compact expressions
    of angle sums); for one without (a URDF robot's expanded polynomials in cos q_j,
    sin q_j and q_j) :func:`armdyn.symbolic.treecode.nested`'s shared nested form (far
    fewer operations, in a fraction of the time), else :func:`_monomials`.
    """
    from armdyn.symbolic import cache

    name = f"{cache.fingerprint(derivation)}-code{FORMAT}-{int(numbers)}{int(nest)}"
    own = [*derivation.q, *([] if numbers else derivation.parameters)]
    names = {_checked_name(s): s for s in own}
    found = cache.load_parts(name, TEMP_NAME, names) if use_cache else None
    if found is not None and _well_formed(*found, derivation, own):
        return found
    temps, exprs = _eliminated(derivation, numbers, nest)
    cache.store_parts(name, temps, exprs)
    return temps, exprs


def _well_formed(temps: list, exprs: list, derivation: object, own: list) -> bool:
    """Return whether cached eliminated entries can be those of ``derivation``.

    One output per entry; definitions named once, each reading only ``own`` symbols and
    earlier definitions; treecode's ``_cK``/``_sK`` exactly cos/sin of joint K (the batch
    code defines those names too, from tangents).
    """
    n, q = derivation.n, tuple(derivation.q)
    if len(exprs) != 2 * n * n + n * len(pairs(n)) + n:
        return False
    if len({s for s, _ in temps}) != len(temps):
        return False
    known = set(own)
    for symbol, expr in temps:
        if symbol.name[:2] in ("_c", "_s"):
            k = int(symbol.name[2:]) - 1
            func = sp.cos if symbol.name[1] == "c" else sp.sin
            if not (0 <= k < n and expr == func(q[k])):
                return False
        if not symbols_of([expr]) <= known:
            return False
        known.add(symbol)
    return symbols_of(exprs) <= known


def _eliminated(derivation: object, numbers: bool, nest: bool) -> tuple[list, list]:
    from armdyn.symbolic.treecode import nested

    n = derivation.n
    exprs = entries(derivation, numbers)
    for i in range(n):
        for j in range(i):
            exprs[i * n + j] = exprs[j * n + i]
    if not derivation.parameters:
        if not nest:
            return _monomials(exprs)
        try:
            return nested(exprs, derivation.q)
        except NotImplementedError:  # not such polynomials: one name per distinct product
            return _monomials(exprs)
    return sp.cse(exprs, symbols=sp.numbered_symbols("x"), order="none")


def _parameter_lines(derivation: object, numbers: bool) -> list[str]:
    if numbers:
        return []
    return [f"    {_checked_name(s)} = P[{s.name!r}]" for s in derivation.parameters]


def single_lines(
    derivation: object, numbers: bool = True, eliminated: tuple[list, list] | None = None
) -> list[str]:
    """Return the lines of ``single(q1, …, qn, P=PARAMETERS)`` (flat tuple M, B, C, G).

    ``eliminated``: :func:`reduced` of the derivation, when already computed.
    """
    temps, exprs = eliminated or reduced(derivation, numbers)
    pr = _Printer()
    names = ", ".join(_checked_name(s) for s in derivation.q)
    lines = [
        f"def single({names}, P=PARAMETERS):",
        '    """Return the flat tuple M (row-major), B, C, G at one configuration."""',
    ]
    lines += _parameter_lines(derivation, numbers)
    lines += [f"    {s} = {pr.doprint(e)}" for s, e in temps]
    lines.append(f"    return ({', '.join(pr.doprint(e) for e in exprs)},)")
    return lines


def _angle_sums(exprs: list, q: tuple) -> tuple[list, list[sp.Symbol]]:
    """Replace cos/sin of sums of joint angles by symbols ``_c12``, ``_s3`` ….

    A vectorised cos or sin costs about ten times an addition, so ``cos(q1 + q2 + q3)`` is
    computed as ``c12*c3 - s12*s3`` from ``c12``, ``s12`` (made the same way) and the
    per-joint ``c3``, ``s3`` (:func:`_trig_definitions`): one tangent per joint, whatever
    the number of sums. Returns the entries with the symbols in place of cos/sin, and
    the symbols used.
    """
    found: dict[sp.Expr, sp.Symbol] = {}
    for e in exprs:
        for f in sp.sympify(e).atoms(sp.cos, sp.sin):
            terms = sp.Add.make_args(f.args[0])
            if all(t in q for t in terms) and len(set(terms)) == len(terms):
                key = "".join(str(q.index(t) + 1) for t in sorted(terms, key=q.index))
                found[f] = sp.Symbol(("_c" if isinstance(f, sp.cos) else "_s") + key)
    return [sp.sympify(e).xreplace(found) for e in exprs], list(found.values())


def _trig_definitions(used: list[sp.Symbol], q: tuple, trig: str = "tangent") -> list:
    """Return the definitions (symbol, expression) of ``used`` in evaluation order.

    ``trig`` (:data:`TRIG`) "tangent": per joint one tangent t = tan(q/2),
    cos q = (1 − t²)/(1 + t²), sin q = 2t/(1 + t²) (numpy's float64 tan is
    SIMD-vectorised where its sin and cos are not); "sincos": cos q and sin q (compiled
    code, where a libm tan costs more than a sin and a cos). Sums by the angle-sum
    identities; what nothing uses is dropped.
    """
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    made: set[str] = set()
    sym = sp.Symbol

    def make(key: str) -> None:  # both _c<key> and _s<key>
        if key in made:
            return
        made.add(key)
        c, s = sym(f"_c{key}"), sym(f"_s{key}")
        if len(key) == 1 and trig == "sincos":
            defs.extend([(c, sp.cos(q[int(key) - 1])), (s, sp.sin(q[int(key) - 1]))])
            return
        if len(key) == 1:
            t, tt, r = sym(f"_t{key}"), sym(f"_tt{key}"), sym(f"_r{key}")
            defs.extend(
                [
                    (t, sp.tan(q[int(key) - 1] / 2)),
                    (tt, t * t),
                    (r, 1 / (1 + tt)),
                    (c, (1 - tt) * r),
                    (s, 2 * t * r),
                ]
            )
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


def _inline_angle_sums(temps: list, exprs: list, q: tuple) -> tuple[list, list]:
    """Put back the eliminated sums of joint angles (x1 = q1 + q2).

    So cos(x1) reads as the angle sum cos(q1 + q2) that :func:`_angle_sums` computes from
    the per-joint tangents.
    """
    sums: dict[sp.Symbol, sp.Expr] = {}
    kept = []
    for symbol, value in temps:
        value = sp.sympify(value).xreplace(sums)
        terms = sp.Add.make_args(value)
        if len(terms) > 1 and all(t in q for t in terms) and len(set(terms)) == len(terms):
            sums[symbol] = value
        else:
            kept.append((symbol, value))
    if not sums:
        return temps, exprs
    return kept, [sp.sympify(e).xreplace(sums) for e in exprs]


def batch_parts(
    derivation: object,
    numbers: bool = True,
    eliminated: tuple[list, list] | None = None,
    nest: bool = True,
    trig: str = "tangent",
) -> tuple[list, list]:
    """Return (definitions, outputs) that ``batch`` is printed from (one CSE).

    ``definitions`` are (symbol, expression) in evaluation order (sines and cosines, then
    the common subexpressions); ``outputs`` are (target, expression) with targets
    ``"M[:, i, j]"``, ``"B[:, i, p]"``, ``"C[:, i, j]"``, ``"G[:, i]"`` (0-based), entries
    that are identically 0 left out. ``eliminated``: :func:`reduced` of the derivation,
    when already computed. Cos/sin of joint-angle sums are replaced (:func:`_angle_sums`),
    the joints' own made as ``trig`` says (:func:`_trig_definitions`).
    The JavaScript printer (:mod:`armdyn.symbolic.jscode`) prints the same parts.
    """
    n, q = derivation.n, tuple(derivation.q)
    npairs = len(pairs(n))
    temps, exprs = eliminated or reduced(derivation, numbers, nest)
    temps, exprs = _inline_angle_sums(temps, exprs, q)
    used: list = []
    if n <= 9:
        values, used = _angle_sums([e for _, e in temps] + list(exprs), q)
        temps = [(s, v) for (s, _), v in zip(temps, values)]
        exprs = values[len(temps) :]
    targets = (
        [f"M[:, {i}, {j}]" for i in range(n) for j in range(n)]
        + [f"B[:, {i}, {p}]" for i in range(n) for p in range(npairs)]
        + [f"C[:, {i}, {j}]" for i in range(n) for j in range(n)]
        + [f"G[:, {i}]" for i in range(n)]
    )
    outputs = [(t, e) for t, e in zip(targets, exprs) if not (e.is_Number and e == 0)]
    return _trig_definitions(used, q, trig) + list(temps), outputs


def batch_lines(
    derivation: object,
    numbers: bool = True,
    eliminated: tuple[list, list] | None = None,
    trig: str = "tangent",
) -> tuple[list[str], int]:
    """Return the lines of ``batch`` and its number of workspace rows (:func:`batch_parts`)."""
    from armdyn.symbolic.vectorcode import Program

    n, q = derivation.n, tuple(derivation.q)
    definitions, outputs = batch_parts(derivation, numbers, eliminated, trig=trig)
    statements = [(s, sp.sympify(e)) for s, e in definitions]
    last: dict[sp.Symbol, int] = {}
    for k, (_, e) in enumerate(statements + [(None, sp.sympify(e)) for _, e in outputs]):
        for s in e.free_symbols:
            last[s] = k
    prog = Program()
    for s in q:
        prog.input(s)  # rows 0 … n−1 hold the joint angles
    if not numbers:
        for s in derivation.parameters:
            prog.scalar(s, _checked_name(s))
    for s in [s for s in q if s not in last]:
        prog.release(s)
    for k, (target, e) in enumerate(statements + outputs):
        if isinstance(target, str):
            prog.output(target, e)
        elif target in last:  # a definition nothing reads is not evaluated
            prog.define(target, e)
        for s in [s for s in prog.names if last.get(s, -1) == k]:
            prog.release(s)  # read for the last time: its row is free again
    names = [f"w{k}" for k in range(prog.rows)]
    lines = [
        "def batch(q, M, B, C, G, W=None, P=PARAMETERS):",
        '    """Fill M, B, C, G (m, ...; zero-filled) at the rows of q (m, n)."""',
        "    if W is None:",
        f"        W = _np.empty(({prog.rows}, len(q)))",
        f"    W[:{n}] = q.T",
    ]
    lines += _parameter_lines(derivation, numbers)
    if len(names) <= 200:  # one unpacking (Python allows at most 256 targets in one)
        lines += [f"    {', '.join(names)}, *_ = W"]
    else:
        lines += [f"    {name} = W[{k}]" for k, name in enumerate(names)]
    lines += [f"    {line}" for line in prog.lines]
    return lines, prog.rows


_TEMPLATE = '''

def explicit_form(q, **overrides):
    """Return (M, B, C, G) at q of shape (N_JOINTS,) or (count, N_JOINTS).

    ``overrides`` replace PARAMETERS values by name.
    """
    unknown = sorted(set(overrides) - set(PARAMETERS))
    if unknown:
        raise TypeError(f"unknown parameters {unknown}; allowed: {sorted(PARAMETERS)}")
    P = dict(PARAMETERS, **overrides)
    q = _np.asarray(q, dtype=_np.float64)
    if q.ndim not in (1, 2) or q.shape[-1] != N_JOINTS:
        raise ValueError(f"q has shape {q.shape}; ({N_JOINTS},) or (count, {N_JOINTS}) is allowed")
    Q = q.reshape(-1, N_JOINTS)
    count = len(Q)
    M = _np.zeros((count, N_JOINTS, N_JOINTS))
    B = _np.zeros((count, N_JOINTS, len(PAIRS)))
    C = _np.zeros((count, N_JOINTS, N_JOINTS))
    G = _np.zeros((count, N_JOINTS))
    batch(Q, M, B, C, G, None, P)
    if q.ndim == 1:
        return M[0], B[0], C[0], G[0]
    return M, B, C, G
'''


def module_source(
    derivation: object, numbers: bool = True, use_cache: bool = True, trig: str = "tangent"
) -> str:
    """Return the module described in the module docstring.

    Args:
        derivation: The derivation.
        numbers: Parameter values substituted (True) or read from ``P`` by name.
        use_cache: Read and write :func:`reduced`'s elimination in the cache.
        trig: How ``batch`` makes each joint's cosine and sine (:data:`TRIG`).

    Raises:
        ValueError: ``trig`` is not one of :data:`TRIG`.
    """
    if trig not in TRIG:
        raise ValueError(f"trig={trig!r}; allowed: {', '.join(TRIG)}")
    d = derivation
    name = d.robot_name if isinstance(d.robot_name, str) and NAME.match(d.robot_name) else None
    params = {} if numbers else {_checked_name(s): float(v) for s, v in d.parameters.items()}
    gravity = tuple(float(x) for x in d.gravity)
    eliminated = reduced(d, numbers, use_cache=use_cache)
    batch, rows = batch_lines(d, numbers, eliminated, trig)
    body = single_lines(d, numbers, eliminated) + ["", ""] + batch
    lines = [
        '"""Khatib\'s explicit form M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ.',
        "",
        "Generated by armdyn (do not edit); needs only numpy. ROBOT names the robot,",
        "GRAVITY the gravity used [m/s²], PAIRS the 1-based (j, k) of B's columns.",
        '"""',
        "",
        "from math import cos, sin, sqrt, tan",
        "",
        "import numpy as _np",
        "",
        f"ROBOT = {name!r}",
        f"N_JOINTS = {int(d.n)}",
        f"N = {int(d.n)}",
        f"N_ROWS = {rows}",
        f"FORMAT = {FORMAT}",
        f"GRAVITY = {gravity!r}",
        f"PAIRS = {tuple((j + 1, k + 1) for j, k in pairs(d.n))!r}",
        f"PARAMETERS = {params!r}",
        "",
        "",
    ]
    return "\n".join(lines + body) + "\n" + _TEMPLATE
