"""Per-robot functions that evaluate the explicit form at one configuration.

:class:`armdyn.engine.batch.Work` binds ``single(q, qs)`` to one of these functions (``q`` a
private float array of shape (n,), ``qs`` its ``tolist()``). Every buffer, table and
function they use is bound in advance (closure or global of a function compiled for the
robot), read without attribute or module lookups, and the Coriolis calls are written out:
at a few µs per call those lookups are a measurable share of what armdyn adds to the
Pinocchio calls. A Work rebuilds its function whenever what it binds changes (plan,
closed form, gravity, whether M must be mirrored).
"""

from __future__ import annotations

import threading
import types
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armdyn.form import ExplicitForm

Single = Callable[[np.ndarray, list], ExplicitForm]


def pinocchio_single(work) -> Single:
    """Return single(q, qs): CRBA, the Coriolis calls of the work's plan, the gravity.

    The calls are written out one by one (each result copied into its rows of a stack:
    the function's own for the thread that made it, a fresh one for any other thread):
    the source is made here from a fixed template and the number of calls, nothing else,
    and compiled once per robot and plan.
    """
    n, p, plan = work.n, work.p, work.plan
    names = {"model": work.model, "data": work.data, "gravity": work.gravity,
             "crba": pin.crba, "cor": pin.computeCoriolisMatrix,
             "grav": pin.computeGeneralizedGravity, "make": ExplicitForm._make,
             "flat_l": work.flat_l, "flat_u": work.flat_u}
    if plan is None:  # C(q, 2 e_k), k ≥ 2: B one take, C one take and one multiply
        velocities, shape = work.units, work.stack_shape
        names.update(idx_b=work.idx_b, idx_c=work.idx_c, scale_c=work.scale_c)
        tail = ["    C = stack.take(idx_c)", "    C *= scale_c",
                "    return make(q, M, stack.take(idx_b), C, grav(model, data, q), gravity)"]
    else:  # plan.decode inline; its entries come row by row, [B_i | C_i]
        velocities, shape = plan.velocities, (len(plan.velocities) * n, n)
        names.update(index=plan.index, weight=plan.weight, rows=plan.rows, n=n, p=p,
                     width=p + n, size=n * (p + n), bincount=np.bincount)
        tail = ["    bc = stack.take(index)", "    bc *= weight"]
        if not plan.single:
            tail.append("    bc = bincount(rows, bc, size)")
        tail += ["    bc = bc.reshape(n, width)",
                 "    return make(q, M, bc[:, :p], bc[:, p:], grav(model, data, q), gravity)"]
    # The thread that made the function uses one stack for all its calls; any other
    # thread gets a fresh one per call, so threads sharing a robot never share a buffer.
    shared = np.zeros(shape)
    names.update(zeros=np.zeros, shape=shape, shared=shared, ident=threading.get_ident,
                 owner=threading.get_ident())
    lines = ["def single(q, _qs):", "    M = crba(model, data, q)"]
    if work.mirror:  # only the upper triangle was filled
        lines += ["    Mf = M.reshape(-1)", "    Mf[flat_l] = Mf[flat_u]"]
    lines += ["    if ident() == owner:", "        stack = shared"]
    for k, v in enumerate(velocities):
        names[f"v{k}"], names[f"s{k}"] = v, shared[k * n:(k + 1) * n]
        lines.append(f"        s{k}[...] = cor(model, data, q, v{k})")
    lines += ["    else:", "        stack = zeros(shape)"]
    lines += [f"        stack[{k * n}:{(k + 1) * n}] = cor(model, data, q, v{k})"
              for k in range(len(velocities))]
    if not velocities:
        lines += ["        pass"]
    exec(compile("\n".join(lines + tail), "<armdyn single>", "exec"), names)  # our own code
    return names["single"]


def bind_form(module, gravity: np.ndarray) -> Single:
    """Return the generated ``form(q, qs)`` of ``module`` with the names it expects bound.

    The function runs with globals of its own (the module's plus those names), so that
    robots sharing a generated module never share a gravity.
    """
    names = dict(vars(module), _fromiter=np.fromiter, _new=object.__new__, _Form=ExplicitForm,
                 _setdict=object.__setattr__, _gravity=gravity)
    form = module.form
    return types.FunctionType(form.__code__, names, form.__name__, form.__defaults__,
                              form.__closure__)


def closed_single(work) -> Single:
    """Return single(q, qs) from the work's generated closed form (:func:`bind_form`)."""
    return bind_form(work.closed.module, work.gravity)
