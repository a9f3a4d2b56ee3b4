"""Per-robot functions that evaluate the explicit form at one configuration.

:class:`armdyn.batch.Work` binds ``single(q, qs)`` to one of these closures (``q`` a private
float array of shape (n,), ``qs`` its ``tolist()``). Every buffer, table and function they
use is a closure variable, read without attribute or module lookups: at a few µs per
call those lookups are a measurable share of what armdyn adds to the Pinocchio calls.
A Work rebuilds its function whenever what it binds changes (plan, closed form, gravity,
whether M must be mirrored).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armdyn.explicit import ExplicitForm

Single = Callable[[np.ndarray, list], ExplicitForm]


def pinocchio_single(work) -> Single:
    """Return single(q, qs): CRBA, the Coriolis calls of the work's plan, the gravity."""
    model, data, gravity, n, p = work.model, work.data, work.gravity, work.n, work.p
    crba, cor, grav = pin.crba, pin.computeCoriolisMatrix, pin.computeGeneralizedGravity
    concatenate, make = np.concatenate, ExplicitForm._make
    mirror, flat_l, flat_u = work.mirror, work.flat_l, work.flat_u
    plan = work.plan

    def mass(q: np.ndarray) -> np.ndarray:
        M = crba(model, data, q)
        if mirror:  # only the upper triangle was filled
            flat = M.reshape(-1)
            flat[flat_l] = flat[flat_u]
        return M

    if plan is None:  # C(q, 2 e_k), k ≥ 2: B one take, C one take and one multiply
        units, stack, calls = tuple(work.units), work.b, work.b_calls
        idx_b, idx_c, scale_c = work.idx_b, work.idx_c, work.scale_c

        def single(q: np.ndarray, _qs: list) -> ExplicitForm:
            M = mass(q) if mirror else crba(model, data, q)
            if units:
                concatenate([cor(model, data, q, e) for e in units], out=calls)
            C = stack.take(idx_c)
            C *= scale_c
            return make(q, M, stack.take(idx_b), C, grav(model, data, q), gravity)

        return single

    velocities, stack, flat = plan.velocities, work.plan_stack, work.plan_flat
    decode, split = plan.decode, n * p

    def planned(q: np.ndarray, _qs: list) -> ExplicitForm:
        M = mass(q) if mirror else crba(model, data, q)
        concatenate([cor(model, data, q, v) for v in velocities], out=stack)
        bc = decode(flat)
        return make(q, M, bc[:split].reshape(n, p), bc[split:].reshape(n, n),
                    grav(model, data, q), gravity)

    return planned


def closed_single(work) -> Single:
    """Return single(q, qs) from the work's generated closed form (scalar Python code)."""
    values, total, gravity = work.closed.values, work.total, work.gravity
    fromiter, make = np.fromiter, ExplicitForm._make
    n, p = work.n, work.p
    if n == 3:  # M, B, C are the three 3 × 3 blocks of one cube

        def cube(_q: np.ndarray, qs: list) -> ExplicitForm:
            out = fromiter(values(*qs), float, 30)
            c = out[:27].reshape(3, 3, 3)
            return make(_q, c[0], c[1], c[2], out[27:], gravity)

        return cube
    s1, s2, s3 = n * n, n * n + n * p, 2 * n * n + n * p

    def single(q: np.ndarray, qs: list) -> ExplicitForm:
        out = fromiter(values(*qs), float, total)
        return make(q, out[:s1].reshape(n, n), out[s1:s2].reshape(n, p),
                    out[s2:s3].reshape(n, n), out[s3:], gravity)

    return single
