"""Nested trigonometric code (armdyn.symbolic.treecode) and the URDF robots' closed forms.

Every closed-form batch is compared with Pinocchio's own CRBA, Coriolis matrices and gravity
(computed here, not by armdyn), per term to 1e-12 relative, with the same exact zeros.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
import yourdfpy

import armdyn
from armdyn.engine import eligibility
from armdyn.form import pairs
from armdyn.params import random_arm
from armdyn.symbolic import treecode
from armdyn.symbolic.derivation import derive

RTOL = 1e-12


def _evaluate(definitions: list, outputs: list, q: tuple, values: np.ndarray) -> np.ndarray:
    """Evaluate the nested form at the configurations ``values`` (N, n) with numpy."""
    env = {s: values[:, k] for k, s in enumerate(q)}
    for sym, expr in definitions:
        env[sym] = sp.lambdify(list(env), expr, "numpy")(*env.values())
    f = sp.lambdify(list(env), outputs, "numpy")
    return np.array([np.broadcast_to(v, len(values)) for v in f(*env.values())])


def test_polynomial_reads_cos_sin_and_prismatic_powers() -> None:
    q1, q2 = sp.symbols("q1 q2")
    terms = treecode.polynomial(2.5 * sp.cos(q1) ** 2 * sp.sin(q2) - q2**3 + 4, (q1, q2))
    assert terms == {(2, 0, 0, 0, 1, 0): 2.5, (0, 0, 0, 0, 0, 3): -1.0, (0, 0, 0, 0, 0, 0): 4.0}, (
        "exponents (c, s, q) per joint"
    )


def test_polynomial_refuses_angle_sums() -> None:
    q1, q2 = sp.symbols("q1 q2")
    with pytest.raises(NotImplementedError, match="not a polynomial"):
        treecode.polynomial(sp.cos(q1 + q2), (q1, q2))


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_nested_equals_the_entries(n: int) -> None:
    d = derive(armdyn.load(random_arm(n, seed=n)), symbolic=False)
    exprs = [sp.sympify(e) for e in list(d.M) + list(d.B) + list(d.C) + list(d.G)]
    definitions, outputs = treecode.nested(exprs, d.q)
    values = np.random.default_rng(n).uniform(-np.pi, np.pi, (7, n))
    got = _evaluate(definitions, outputs, d.q, values)
    want = _evaluate([], exprs, d.q, values)
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-13 * scale, f"n={n}: nested form differs"
    for k, e in enumerate(exprs):
        if e == 0:
            assert outputs[k] == 0, f"n={n}: entry {k} is identically 0"


def test_nested_again_returns_the_same_form_in_new_lists() -> None:
    d = derive(armdyn.load(random_arm(2, seed=5)), symbolic=False)
    exprs = [sp.sympify(e) for e in list(d.M) + list(d.B) + list(d.C) + list(d.G)]
    first = treecode.nested(exprs, d.q)
    first[0].clear()
    again = treecode.nested(exprs, d.q)
    assert again[0] and again == treecode._nested(exprs, d.q), "the remembered form, intact"


def test_nested_shares_m_symmetric_entries() -> None:
    d = derive(armdyn.load(random_arm(3, seed=4)), symbolic=False)
    exprs = [sp.sympify(e) for e in list(d.M) + list(d.B) + list(d.C) + list(d.G)]
    _, outputs = treecode.nested(exprs, d.q)
    for i in range(3):
        for j in range(i):
            assert outputs[i * 3 + j] == outputs[j * 3 + i], f"m{i + 1}{j + 1} is m{j + 1}{i + 1}"


def _tilted_prismatic_urdf() -> str:
    """A 4-joint chain: revolute z, prismatic along a tilted axis, two tilted revolutes."""
    from lxml import etree

    def origin(xyz, rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
        t[:3, 3] = xyz
        return t

    rng = np.random.default_rng(7)
    links = [yourdfpy.Link(name="base_link")]
    joints = []
    kinds = ["revolute", "prismatic", "revolute", "revolute"]
    axes = [(0, 0, 1), (0.3, -0.5, 0.8), (1, 0, 0), (0.2, 0.9, -0.4)]
    for k, (kind, axis) in enumerate(zip(kinds, axes)):
        a = rng.uniform(0.5, 1.5, 3)
        inertia = np.diag(a) * 0.1 + 0.01 * np.ones((3, 3))
        links.append(
            yourdfpy.Link(
                name=f"l{k + 1}",
                inertial=yourdfpy.Inertial(
                    origin=origin(rng.uniform(-0.2, 0.2, 3)),
                    mass=float(rng.uniform(1, 3)),
                    inertia=inertia,
                ),
            )
        )
        joints.append(
            yourdfpy.Joint(
                name=f"j{k + 1}",
                type=kind,
                parent="base_link" if k == 0 else f"l{k}",
                child=f"l{k + 1}",
                origin=origin(rng.uniform(-0.3, 0.3, 3), rng.uniform(-1, 1, 3)),
                axis=np.array(axis, dtype=float) / np.linalg.norm(axis),
                limit=yourdfpy.Limit(effort=10.0, velocity=1.0, lower=-1.0, upper=1.0),
            )
        )
    robot = yourdfpy.Robot(name="tilted", links=links, joints=joints)
    xml = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False).write_xml()
    return etree.tostring(xml, encoding="unicode")


def _reference(model: pin.Model, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """M, B, C, G at q from Pinocchio's CRBA, Coriolis matrices C(q, e_k) and gravity."""
    data, n = model.createData(), model.nv
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = np.stack([pin.computeCoriolisMatrix(model, data, q, e) for e in np.eye(n)], -1)
    B = np.array([[2 * b[i, j, k] for j, k in pairs(n)] for i in range(n)]).reshape(n, -1)
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    return M, B, C, pin.computeGeneralizedGravity(model, data, q)


def _robots() -> list:
    slow = ["erd:kinova", "erd:z1", "erd:panda"]  # erd:xarm7: a 2-minute build
    return ["erd:ur5", "erd:ur10", "tilted"] + [
        pytest.param(r, marks=pytest.mark.slow) for r in slow
    ]


@pytest.fixture(scope="module")
def tilted_path(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("tilted") / "tilted.urdf"
    path.write_text(_tilted_prismatic_urdf())
    return str(path)


@pytest.mark.parametrize("name", _robots())
def test_closed_form_batch_equals_pinocchio(name: str, tilted_path: str) -> None:
    robot = armdyn.load(tilted_path if name == "tilted" else name)
    assert eligibility.eligible(robot), f"{name}: eligible by its structure"
    engine = armdyn.compile(robot)
    n = robot.n
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    Q = np.random.default_rng(3).uniform(lo, hi, (40, n))
    form = engine.batch(Q)
    assert form.engine == "closed-form", f"{name}: closed form used"
    M, B, C, G = form.M, form.B, form.C, form.G
    refs = [_reference(robot.model, q) for q in Q]
    for t, (term, got) in enumerate(zip("MBCG", (M, B, C, G))):
        want = np.array([r[t] for r in refs])
        scale = np.abs(want).max(axis=0, initial=0.0).max()
        err = np.abs(got - want).max(initial=0.0)
        assert err <= RTOL * max(scale, 1e-300), f"{name}: {term} differs by {err / scale:.1e}"
        zeros = np.all(got == 0.0, axis=0)
        tiny = np.all(np.abs(want) <= 1e-14 * max(scale, 1e-300), axis=0)
        assert np.array_equal(zeros, tiny), f"{name}: {term}'s exact zeros are Pinocchio's"


def test_single_configurations_stay_on_pinocchio() -> None:
    robot = armdyn.load("erd:ur5")
    closed = armdyn.compile(robot)
    q = np.linspace(-1, 1, robot.n)
    one = armdyn.explicit_form(robot, q)
    assert one.engine == "pinocchio", "ur5: one configuration under auto is Pinocchio's"
    other = closed.single(q)
    assert math.isclose(np.abs(other.M - one.M).max() + 1.0, 1.0, abs_tol=1e-12), (
        "ur5: the closed form's single agrees with Pinocchio"
    )


def test_batch_memory_is_its_result_plus_bounded_workspaces() -> None:
    """One worker, whose result and workspaces numpy allocates where tracemalloc sees them
    (several workers map their memory with mmap, which tracemalloc does not trace)."""
    import tracemalloc

    robot = armdyn.load("erd:ur5")
    armdyn.compile(robot)
    Q = np.random.default_rng(9).uniform(-np.pi, np.pi, (60_000, robot.n))
    tracemalloc.start()
    try:
        form = armdyn.explicit_form(robot, Q, engine="closed-form", workers=1)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    result = sum(getattr(form, t).nbytes for t in "qMBCG")
    assert peak >= result, f"ur5, N = 60,000: the result ({result} B) is traced (peak {peak} B)"
    assert peak - result <= 16 * 2**20, (
        f"ur5, N = 60,000: {(peak - result) / 2**20:.1f} MiB beyond the result (workspaces of "
        "a few chunks, whatever N)"
    )
