"""DH arms as Pinocchio models: the direct model equals the URDF's, and M, B, C, G equal an
independent evaluation (the test's own kinematics), finite differences and energy gradients.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.robot.dh import random_dh_arm
from armdyn.robot.urdf import urdf_string
from tests.reference import dh_potential, dh_reference

ARMS = [(c, n, s) for c in ("dh", "mdh") for n in range(1, 10) for s in (0, 1, 2)]
TOL = 1e-12


def configurations(arm, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([max(link.limits.lower, -3.0) for link in arm.links])
    hi = np.array([min(link.limits.upper, 3.0) for link in arm.links])
    return lo + (hi - lo) * rng.random((count, arm.n))


def no_armature(arm):
    return dataclasses.replace(
        arm, links=tuple(dataclasses.replace(link, Jm=0.0) for link in arm.links)
    )


@pytest.mark.parametrize(("convention", "n", "seed"), ARMS)
def test_direct_model_equals_the_urdf_frame_for_frame(convention, n, seed):
    arm = random_dh_arm(n, seed, convention)
    case = f"{convention} n={n} seed={seed}"
    direct = armdyn.load(arm).model
    parsed = pin.buildModelFromXML(urdf_string(arm))
    assert list(direct.names) == list(parsed.names), f"{case}: joint names"
    assert [f.name for f in direct.frames] == [f.name for f in parsed.frames], f"{case}: frames"
    for a, b in zip(direct.frames, parsed.frames):
        assert (a.parentJoint, a.type) == (b.parentJoint, b.type), f"{case}: frame {a.name}"
        assert np.allclose(a.placement.homogeneous, b.placement.homogeneous, rtol=0, atol=1e-15), (
            f"{case}: placement of frame {a.name}"
        )
    for k, (a, b) in enumerate(zip(direct.jointPlacements, parsed.jointPlacements)):
        assert np.allclose(a.homogeneous, b.homogeneous, rtol=0, atol=1e-15), (
            f"{case}: placement of joint {k}"
        )
    for k, (a, b) in enumerate(zip(direct.inertias, parsed.inertias)):
        assert np.allclose(a.matrix(), b.matrix(), rtol=1e-15, atol=1e-15), (
            f"{case}: inertia of body {k}"
        )
    assert [j.shortname() for j in direct.joints] == [j.shortname() for j in parsed.joints], (
        f"{case}: joint types"
    )
    for name in ("lowerPositionLimit", "upperPositionLimit", "effortLimit", "velocityLimit"):
        assert np.array_equal(getattr(direct, name), getattr(parsed, name)), f"{case}: {name}"
    expected = [link.Jm * link.gear**2 for link in arm.links]
    assert np.allclose(direct.armature, expected, rtol=1e-15, atol=0), f"{case}: armature"


@pytest.mark.parametrize(("convention", "n", "seed"), ARMS)
def test_explicit_form_equals_an_independent_evaluation(convention, n, seed):
    arm = random_dh_arm(n, seed, convention)
    robot = armdyn.load(arm)
    for q in configurations(arm, 3, seed):
        got = armdyn.explicit_form(robot, q)
        ref = dh_reference(arm, q, robot.gravity)
        floor = 1e-15 * float(np.max(np.abs(ref[0])))  # terms that are zero by structure
        for name, value, expected in zip("MBCG", (got.M, got.B, got.C, got.G), ref):
            if not expected.size:
                continue
            scale = float(np.max(np.abs(expected)))
            err = float(np.max(np.abs(value - expected)))
            assert err <= TOL * scale + floor, (
                f"{convention} n={n} seed={seed} q={q}: {name} differs by {err:.3g} "
                f"(largest {scale:.3g})"
            )


@pytest.mark.parametrize("convention", ["dh", "mdh"])
@pytest.mark.parametrize("seed", range(6))
def test_prismatic_b_and_c_against_finite_differences_of_m(convention, seed):
    arm = random_dh_arm(5, seed + 20, convention)
    robot = armdyn.load(arm)
    q = configurations(arm, 1, seed)[0]
    n, h = arm.n, 1e-6
    dm = []
    for k in range(n):
        step = np.zeros(n)
        step[k] = h
        dm.append(
            (armdyn.explicit_form(robot, q + step).M - armdyn.explicit_form(robot, q - step).M)
            / (2 * h)
        )
    got = armdyn.explicit_form(robot, q)
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    for i in range(n):
        for j in range(n):
            b_ijj = dm[j][i, j] - dm[i][j, j] / 2
            assert abs(got.C[i, j] - b_ijj) < 1e-7 * np.max(np.abs(got.M)), (
                f"{convention} seed={seed} ({[lk.joint for lk in arm.links]}): C[{i},{j}]"
            )
        for p, (j, k) in enumerate(pairs):
            b2 = dm[k][i, j] + dm[j][i, k] - dm[i][j, k]
            assert abs(got.B[i, p] - b2) < 1e-7 * np.max(np.abs(got.M)), (
                f"{convention} seed={seed}: B[{i},({j},{k})]"
            )


@pytest.mark.parametrize("convention", ["dh", "mdh"])
@pytest.mark.parametrize("seed", range(6))
def test_g_is_the_gradient_of_the_potential_energy(convention, seed):
    arm = random_dh_arm(6, seed + 40, convention)
    gravity = (1.5, -2.0, -9.81)
    robot = armdyn.load(arm, gravity=gravity)
    q = configurations(arm, 1, seed)[0]
    h = 1e-6
    grad = np.zeros(arm.n)
    for k in range(arm.n):
        step = np.zeros(arm.n)
        step[k] = h
        grad[k] = (dh_potential(arm, q + step, gravity) - dh_potential(arm, q - step, gravity)) / (
            2 * h
        )
    got = armdyn.explicit_form(robot, q).G
    assert np.allclose(got, grad, rtol=0, atol=1e-7 * np.max(np.abs(grad))), (
        f"{convention} seed={seed}: G = dV/dq"
    )


def test_armature_adds_jm_gear_squared_to_the_diagonal():
    arm = random_dh_arm(6, 3, "dh")
    arm = dataclasses.replace(
        arm,
        links=tuple(
            dataclasses.replace(link, Jm=1e-4 * (i + 1), gear=10.0 + i)
            for i, link in enumerate(arm.links)
        ),
    )
    q = configurations(arm, 1, 0)[0]
    with_motors = armdyn.explicit_form(armdyn.load(arm), q)
    without = armdyn.explicit_form(armdyn.load(no_armature(arm)), q)
    expected = np.diag([1e-4 * (i + 1) * (10.0 + i) ** 2 for i in range(6)])
    assert np.allclose(with_motors.M - without.M, expected, rtol=0, atol=1e-14), "Jm·gear²"
    for name in "BCG":
        assert np.allclose(
            getattr(with_motors, name), getattr(without, name), rtol=0, atol=1e-14
        ), f"armature leaves {name} alone"


@pytest.mark.parametrize("convention", ["dh", "mdh"])
def test_urdf_structure_and_visuals(convention):
    """yourdfpy reads the URDF back: joint types and limits, an axis cylinder per link and a
    cylinder per nonzero offset, of the offset's length."""
    import yourdfpy
    from lxml import etree

    arm = random_dh_arm(6, 5, convention)
    xml = etree.fromstring(urdf_string(arm).encode())
    robot = yourdfpy.URDF._parse_robot(xml)
    joints = {j.name: j for j in robot.joints}
    links = {lk.name: lk for lk in robot.links}
    for i, (link, name) in enumerate(zip(arm.links, arm.link_names()), start=1):
        joint = joints[f"joint{i}"]
        assert joint.type == link.joint and np.array_equal(joint.axis, [0, 0, 1]), (
            f"{convention} joint {i}: {link.joint} about z"
        )
        assert (joint.limit.lower, joint.limit.upper) == (link.limits.lower, link.limits.upper), (
            f"limits {i}"
        )
        visuals = {v.name: v for v in links[name].visuals}
        assert f"{name}_axis" in visuals, f"{convention} link {i}: axis cylinder"
        if convention == "dh":
            lengths = [abs(link.d), abs(link.a)]
        else:
            nxt = arm.links[i] if i < arm.n else None
            lengths = [abs(nxt.a), abs(nxt.d)] if nxt else []
        expected = sorted(x for x in lengths if x > 1e-9)
        got = sorted(v.geometry.cylinder.length for k, v in visuals.items() if "_offset" in k)
        assert np.allclose(got, expected, rtol=1e-12), f"{convention} link {i}: offsets"
    assert joints["tip_joint"].type == "fixed", "tip frame"
