"""The explicit form against the seed's closed form, Pinocchio's RNEA and the identities."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.check.planar3 import SeedParameters, seed_explicit
from armdyn.dynamics.form import ExplicitForm, assemble, christoffel_matrix, pairs, velocity_torques
from armdyn.robot.params import random_arm
from tests.helpers import run_armdyn

ARMS = [
    pytest.param(f"random{n}", random_arm(n, seed=200 + n), id=f"random{n}") for n in range(1, 9)
]
ERD = [
    pytest.param(name, f"erd:{name}", id=name)
    for name in ("ur5", "panda", "double_pendulum", "double_pendulum_continuous")
]


def close(got, expected, rtol, case):
    """Assert max|got − expected| <= rtol · max|expected| (the term's scale)."""
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape, f"{case}: shape {got.shape} != {expected.shape}"
    scale = max(np.abs(expected).max(initial=0.0), 1e-300)
    err = np.abs(got - expected).max(initial=0.0)
    assert err <= rtol * scale, f"{case}: max error {err:.3e} > {rtol:g} × scale {scale:.3e}"


def configurations(robot, count, seed):
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


def test_pairs_order():
    assert pairs(3) == ((0, 1), (0, 2), (1, 2)), "n = 3: q̇1q̇2, q̇1q̇3, q̇2q̇3"
    assert pairs(4) == ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)), "n = 4"
    assert pairs(1) == (), "n = 1: no pairs"


def test_default_arm_equals_the_seed_at_1000_configurations():
    robot = armdyn.load()
    Q = np.random.default_rng(1).uniform(-np.pi, np.pi, (1000, 3))
    form = armdyn.explicit_form(robot, Q)
    seed = seed_explicit(SeedParameters.from_arm(robot.arm), Q)
    for name, got, exp in zip("MBCG", (form.M, form.B, form.C, form.G), seed):
        for s in range(len(Q)):
            close(got[s], exp[s], 1e-12, f"default arm, sample {s}, {name}")


@pytest.mark.parametrize("seed", range(10))
def test_random_parameter_sets_equal_the_seed(seed):
    arm = random_arm(3, seed=seed)
    gravity = np.random.default_rng(seed).uniform(-15, 15, 3)
    robot = armdyn.load(arm, gravity=(0.0, gravity[1], 0.0))
    Q = np.random.default_rng(seed + 50).uniform(-np.pi, np.pi, (100, 3))
    form = armdyn.explicit_form(robot, Q)
    seed_terms = seed_explicit(SeedParameters.from_arm(arm, robot.gravity), Q)
    for name, got, exp in zip("MBCG", (form.M, form.B, form.C, form.G), seed_terms):
        for s in range(len(Q)):
            close(got[s], exp[s], 1e-12, f"parameter set {seed}, sample {s}, {name}")


def test_seed_g_is_the_y_component():
    robot = armdyn.load()
    G = armdyn.explicit_form(robot, np.zeros(3)).G
    assert np.all(G > 0), f"arm held horizontal under g = -9.81 ŷ: G(0) > 0, got {G}"
    flipped = armdyn.explicit_form(armdyn.load(gravity=(0, 9.81, 0)), np.zeros(3)).G
    close(flipped, -G, 1e-15, "G is linear in gravity")
    sideways = armdyn.explicit_form(armdyn.load(gravity=(0, 0, -9.81)), np.zeros(3)).G
    assert np.abs(sideways).max() <= 1e-15 * np.abs(G).max(), (
        "gravity along z does no work on a planar arm"
    )


@pytest.mark.parametrize(("case", "source"), ARMS + ERD)
def test_identities(case, source):
    robot = armdyn.load(source)
    model, data = robot.model, robot.model.createData()
    n = robot.n
    rng = np.random.default_rng(99)
    Q = configurations(robot, 20, seed=5)
    forms = armdyn.explicit_form(robot, Q)
    h = 1e-6
    for s, q in enumerate(Q):
        tag = f"{case}, sample {s}"
        M, B, C, G = forms.M[s], forms.B[s], forms.C[s], forms.G[s]
        assert B.shape == (n, n * (n - 1) // 2), f"{tag}: B shape"
        assert np.array_equal(M, M.T), f"{tag}: M symmetric"
        assert np.linalg.eigvalsh(M).min() > 0, f"{tag}: M positive definite"
        qd, qdd = rng.normal(size=n), rng.normal(size=n)
        vel = velocity_torques(B, C, qd)
        close(
            vel + G,
            pin.rnea(model, data, q, qd, np.zeros(n)),
            1e-10,
            f"{tag}: B[q̇q̇] + C[q̇²] + G = rnea(q, q̇, 0)",
        )
        close(
            M @ qdd + vel + G,
            pin.rnea(model, data, q, qd, qdd),
            1e-10,
            f"{tag}: M q̈ + B[q̇q̇] + C[q̇²] + G = rnea(q, q̇, q̈)",
        )
        close(
            G,
            pin.rnea(model, data, q, np.zeros(n), np.zeros(n)),
            1e-10,
            f"{tag}: G = rnea(q, 0, 0)",
        )
        revolute = [j.shortname().startswith("JointModelR") for j in model.joints[1:]]
        scale = max(np.abs(C).max(), 1e-300)
        for i in range(n):
            if revolute[i]:
                assert abs(C[i, i]) <= 1e-12 * scale + 1e-15, (
                    f"{tag}: b_{i + 1}{i + 1}{i + 1} = 0 for a revolute joint"
                )
        Cq = christoffel_matrix(B, C, qd)
        Mdot = (pin.crba(model, data, q + h * qd) - pin.crba(model, data, q - h * qd)) / (2 * h)
        Mdot = np.triu(Mdot) + np.triu(Mdot, 1).T
        S = Mdot - 2 * Cq
        skew = np.abs(S + S.T).max()
        fd_scale = max(np.abs(Mdot).max(), np.abs(M).max() * np.abs(qd).max())
        assert skew <= 1e-6 * fd_scale, (
            f"{tag}: Ṁ − 2C(q, q̇) skew-symmetric (|S + Sᵀ| = {skew:.2e})"
        )
        close(
            Cq,
            pin.computeCoriolisMatrix(model, data, q, qd),
            1e-10,
            f"{tag}: C(q, q̇) rebuilt from B and C equals Pinocchio's",
        )


@pytest.mark.parametrize(("case", "source"), [ARMS[2], ARMS[5], ERD[0], ERD[1]])
def test_batch_equals_one_by_one(case, source):
    robot = armdyn.load(source)
    Q = configurations(robot, 7, seed=3)
    batch = armdyn.explicit_form(robot, Q)
    assert batch.batched and batch.M.shape == (7, robot.n, robot.n), f"{case}: batch shapes"
    assert batch.G.shape == (7, robot.n), f"{case}: G batch shape"
    for s, q in enumerate(Q):
        one = armdyn.explicit_form(robot, q)
        assert not one.batched, f"{case}: single configuration has no batch axis"
        for name in "MBCG":
            close(getattr(batch, name)[s], getattr(one, name), 1e-12, f"{case}, {s}, {name}")


def test_explicit_form_accepts_robot_arguments():
    a = armdyn.explicit_form(None, [0.1, 0.2, 0.3])
    b = armdyn.explicit_form(armdyn.load(), [0.1, 0.2, 0.3])
    close(a.M, b.M, 0.0, "ROBOT None is the default arm")
    assert a.pairs == pairs(3) and np.array_equal(a.gravity, [0, -9.81, 0]), "metadata"


@pytest.mark.parametrize(
    ("q", "needle"),
    [
        ([0.1, 0.2], "q has shape (2,); three_link has 3 joints"),
        ([[0.1, 0.2, 0.3, 0.4]], "q has shape (1, 4)"),
        (np.zeros((2, 2, 3)), "q has shape (2, 2, 3)"),
        (["a", "b", "c"], "is not numeric"),
        ([0.0, np.nan, 0.0], "NaN or infinite"),
        ([True, 0.5, 0.0], "holds True/False"),
        (np.array([[True, False, True]]), "holds True/False"),
        ([(0.1, 0.2, False)], "holds True/False"),
    ],
)
def test_bad_configurations(q, needle):
    with pytest.raises(armdyn.ArmdynError) as info:
        armdyn.explicit_form(armdyn.load(), q)
    assert needle in str(info.value), f"{q!r}: {info.value}"


def test_assemble_makes_the_constructors_frozen_object():
    values = [np.zeros(2), np.eye(2), np.ones((2, 1)), np.full((2, 2), 3.0), np.ones(2)]
    made = assemble(*values, np.array([0.0, 0.0, -9.81]), "pinocchio")
    built = ExplicitForm(*values, np.array([0.0, 0.0, -9.81]), "pinocchio")
    assert type(made) is ExplicitForm, "an ExplicitForm"
    for field in dataclasses.fields(ExplicitForm):
        a, b = getattr(made, field.name), getattr(built, field.name)
        assert a is b or np.array_equal(a, b), f"field {field.name} as the constructor sets it"
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.M = np.zeros((2, 2))
    assert repr(made) == repr(built), "the same repr"


@pytest.mark.parametrize(
    ("args", "linear", "case"),
    [
        (["urdf/rp_arm.toml", "--q", "0.3,0.5"], "2", "prismatic joint 2"),
        (["erd:solo12", "--q", ",".join(["0"] * 6 + ["1"] + ["0"] * 12)], "1, 2, 3", "base"),
    ],
)
def test_text_units_name_the_linear_coordinates(args, linear, case):
    out = run_armdyn("explicit", *args)
    assert out.returncode == 0, f"{case}: {out.stderr}"
    assert f"[kg·m², kg·m or kg where indices are linear: {linear} (m)]" in out.stdout, case
    rows = "rows" if "," in linear else "row"
    assert f"G(q): gravity vector [N·m, N in {rows} {linear}]" in out.stdout, case
    plain = run_armdyn("explicit", "erd:ur5", "--q", "0,0,0,0,0,0").stdout
    assert "entries m_ij [kg·m²]" in plain and "gravity vector [N·m]" in plain, "revolute only"
