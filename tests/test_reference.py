"""PinocchioEngine against finite differences and RNEA (nothing of armdyn's engines)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.dynamics.form import velocity_torques
from armdyn.dynamics.reference import PinocchioEngine, pinocchio_terms
from armdyn.dynamics.structure import zero_masks
from armdyn.robot.build import robot_from_urdf
from armdyn.robot.params import random_arm
from tests.helpers import close, configurations
from tests.reference import finite_difference_terms

SLIDER_URDF = """<robot name="slider_arm">
  <link name="base"/>
  <link name="cart"><inertial><origin xyz="0.1 0.05 0"/><mass value="2.0"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.4 0 0.1"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.05" iyz="0" izz="0.06"/></inertial></link>
  <link name="tip"><inertial><origin xyz="0.2 0.1 0"/><mass value="0.5"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.002"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="cart"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="cart"/><child link="arm"/>
    <origin xyz="0.2 0 0" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.8 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""

ROBOTS = [pytest.param(f"erd:{name}", id=name) for name in ("ur5", "panda", "double_pendulum")]
ROBOTS += [pytest.param(random_arm(n, seed=400 + n), id=f"random{n}") for n in range(1, 7)]


def load(source, gravity=None):
    if source == "slider":
        return robot_from_urdf(SLIDER_URDF, source="slider_arm.urdf", gravity=(0.5, -2, -9))
    return armdyn.load(source, gravity=gravity)


@pytest.mark.parametrize("gravity", [None, (1.5, -4.0, 8.0)], ids=["default", "override"])
@pytest.mark.parametrize("source", [*ROBOTS, pytest.param("slider", id="slider")])
def test_single_and_batch_match_finite_differences_and_rnea(source, gravity):
    robot = load(source, gravity)
    engine = PinocchioEngine(robot)
    Q = configurations(robot, 4, 1)
    batch = engine.batch(Q)
    assert batch.engine == "pinocchio", f"{robot.name}: engine named"
    model, data, n = robot.model, robot.model.createData(), robot.n
    rng = np.random.default_rng(3)
    for s, q in enumerate(Q):
        case = f"{robot.name} (gravity {robot.gravity}), sample {s}"
        one = engine.single(q)
        M, B, C, G = finite_difference_terms(robot, q)
        size = np.abs(M).max()  # [kg·m²]: B and C of a planar pendulum are close to 0
        for name, exp, rtol, scale in (
            ("M", M, 1e-12, None),
            ("B", B, 1e-6, size),
            ("C", C, 1e-6, size),
            ("G", G, 1e-12, None),
        ):
            close(getattr(one, name), exp, f"{case}, single {name}", rtol, scale)
            assert np.array_equal(getattr(batch, name)[s], getattr(one, name)), (
                f"{case}: batch {name} equals single exactly"
            )
        qd = rng.uniform(-2, 2, n)
        close(
            velocity_torques(one.B, one.C, qd) + one.G,
            pin.rnea(model, data, q, qd, 0 * qd),
            f"{case}, B[q̇q̇] + C[q̇²] + G = rnea(q, q̇, 0)",
            1e-11,
        )
        assert np.array_equal(one.M, one.M.T), f"{case}: M symmetric exactly"


@pytest.mark.parametrize("source", ROBOTS)
def test_structural_zeros_are_exactly_zero(source):
    robot = load(source)
    zero_b, zero_c = zero_masks(robot.n)
    form = PinocchioEngine(robot).batch(configurations(robot, 5, 2))
    assert np.all(form.B[:, zero_b] == 0.0), f"{robot.name}: structural zeros of B are 0.0"
    assert np.all(form.C[:, zero_c] == 0.0), f"{robot.name}: structural zeros of C are 0.0"
    assert np.all(np.signbit(form.C[:, zero_c]) == 0), f"{robot.name}: +0.0, not -0.0"


def test_mirrored_mass_matrix_when_only_the_upper_triangle_is_filled():
    robot = armdyn.load("erd:ur5")
    engine = PinocchioEngine(robot)
    engine.mirror = True  # what a Pinocchio whose crba leaves the lower triangle gets
    q = configurations(robot, 1, 12)[0]
    close(engine.single(q).M, finite_difference_terms(robot, q)[0], "mirrored M", 1e-12)


def test_results_do_not_share_buffers():
    robot = armdyn.load("erd:ur5")
    engine = PinocchioEngine(robot)
    Q = configurations(robot, 2, 2)
    a, b = engine.single(Q[0]), engine.single(Q[1])
    for name in "MBCGq":
        assert not np.shares_memory(getattr(a, name), getattr(b, name)), f"{name} reused"
    q = Q[0].copy()
    form = engine.single(q)
    q[:] = 0.0
    assert np.array_equal(form.q, Q[0]), "the result keeps its own copy of q"


def test_pinocchio_terms_is_the_engine():
    robot = armdyn.load(random_arm(4, seed=3))
    Q = configurations(robot, 3, 4)
    form = PinocchioEngine(robot).batch(Q)
    for name, got in zip("MBCG", pinocchio_terms(robot, Q)):
        assert np.array_equal(got, getattr(form, name)), f"pinocchio_terms {name} (batch)"
    for name, got in zip("MBCG", pinocchio_terms(robot, Q[0])):
        assert np.array_equal(got, getattr(form, name)[0]), f"pinocchio_terms {name} (single)"


def test_reported_gravity_follows_the_model_and_is_read_only():
    robot = armdyn.load(random_arm(2, seed=17))
    engine = PinocchioEngine(robot)
    before = robot.gravity
    first = engine.single(np.zeros(2)).gravity
    assert np.array_equal(first, before), "the model's gravity"
    assert not first.flags.writeable, "read-only (results share it)"
    robot.model.gravity.linear = np.array([1.0, -2.0, 0.5])
    later = engine.single(np.zeros(2))
    assert np.array_equal(later.gravity, [1.0, -2.0, 0.5]), "a changed gravity is reported"
    assert np.array_equal(first, before), "the earlier result keeps its gravity"
    want = pinocchio_terms(robot, np.zeros(2))[3]
    assert np.array_equal(later.G, want), "G of the changed gravity"


@pytest.mark.parametrize("source", ["erd:ur5", "erd:solo12"])
def test_floating_tables_read_the_quadratic_form_of_the_coriolis_matrices(source):
    """B, C from all nv matrices C(q, e_k), checked against rnea at unit and pair velocities."""
    from armdyn.dynamics.reference import floating_tables

    robot = armdyn.load(source)
    model, data = robot.model, robot.model.createData()
    n = robot.n
    q = pin.neutral(model)
    start = 7 if robot.base == "floating" else 0
    q[start:] = np.linspace(-0.8, 0.9, model.nq - start)
    stack = np.concatenate(
        [pin.computeCoriolisMatrix(model, data, q, e).ravel() for e in np.eye(n)]
    )
    idx_b1, idx_b2, idx_c = floating_tables(n)
    B, C = stack.take(idx_b1) + stack.take(idx_b2), stack.take(idx_c)
    zero, eye = np.zeros(n), np.eye(n)
    G = pin.rnea(model, data, q, zero, zero)
    unit = [pin.rnea(model, data, q, e, zero) - G for e in eye]
    close(C, np.column_stack(unit), f"{source}: C[:, j] = rnea(q, e_j, 0) − G", rtol=1e-12)
    for p, (j, k) in enumerate((j, k) for j in range(n) for k in range(j + 1, n)):
        both = pin.rnea(model, data, q, eye[j] + eye[k], zero) - G - unit[j] - unit[k]
        close(B[:, p], both, f"{source}: B column ({j}, {k})", rtol=1e-12, scale=np.abs(B).max())
    engine = PinocchioEngine(robot)
    if robot.base == "fixed":  # the fast path (Christoffel symmetry, n − 1 matrices) agrees
        M1, B1, C1, _ = engine.terms(q)
        close(B1, B, f"{source}: fast path B", rtol=1e-12)
        close(C1, C, f"{source}: fast path C", rtol=1e-12, scale=np.abs(B).max())
