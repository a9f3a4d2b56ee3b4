"""The closed form as one expression graph (codegen.closed), evaluated with numpy: Pinocchio's
M, B, C, G (called in the test), the structural zeros exactly 0.0, on robots of every kind."""

from __future__ import annotations

import numpy as np

import armdyn
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.engine import term_views
from armdyn.codegen.evaluate import evaluate
from armdyn.codegen.graph import ZERO
from armdyn.dynamics.structure import zero_masks


def terms(graph, Q):
    """Return M, B, C, G of ``graph`` at the rows of Q (N, n)."""
    return term_views(evaluate(graph, list(Q.T), (len(Q),)), Q.shape[1])


def check_graph(robot, Q, assert_pinocchio):
    """Assert the graph of ``robot`` is its closed form at Q, and is shaped as documented."""
    graph, n, case = closed_form_graph(robot), robot.n, f"{robot.name} (n = {robot.n})"
    assert graph.inputs == tuple(f"q{j + 1}" for j in range(n)), f"{case}: {graph.inputs}"
    assert all(op[0] != "pow" for op in graph.ops), f"{case}: no powers (the kernel has none)"
    outputs, (zero_b, zero_c) = np.array(graph.outputs), zero_masks(n)
    M, B, C, _ = np.split(outputs, np.cumsum([n * n, zero_b.size, n * n]))
    assert np.array_equal(M.reshape(n, n), M.reshape(n, n).T), f"{case}: M's nodes symmetric"
    assert np.all(B.reshape(zero_b.shape)[zero_b] == ZERO), f"{case}: B's zeros are ZERO"
    assert np.all(C.reshape(n, n)[zero_c] == ZERO), f"{case}: C's zeros are ZERO"
    assert_pinocchio(robot, Q, terms(graph, Q), case)


def test_the_graph_is_the_robots_closed_form(sample_robot, random_q, assert_pinocchio):
    Q = np.vstack([np.zeros(sample_robot.n), random_q(sample_robot, 8, sample_robot.n)])
    check_graph(sample_robot, Q, assert_pinocchio)


def test_tilted_axes_prismatic_joints_and_full_inertias(tmp_path, random_q, assert_pinocchio):
    """A URDF chain: revolute about z, prismatic along a tilted axis, two tilted revolutes;
    origins, rotations and centres of mass random, inertias full."""
    rng = np.random.default_rng(7)

    def vec(size):
        return " ".join(f"{x:.6f}" for x in rng.uniform(-size, size, 3))

    xml = ['<robot name="tilted"><link name="l0"/>']
    axes = [(0, 0, 1), (0.3, -0.5, 0.8), (1, 0, 0), (0.2, 0.9, -0.4)]
    for k, (kind, axis) in enumerate(zip(["revolute", "prismatic"] + ["revolute"] * 2, axes), 1):
        ixx, iyy, izz = rng.uniform(0.1, 0.15, 3)
        axis = " ".join(f"{a:.15f}" for a in np.array(axis) / np.linalg.norm(axis))
        xml += [
            f'<link name="l{k}"><inertial><origin xyz="{vec(0.2)}" rpy="{vec(1)}"/>'
            f'<mass value="{rng.uniform(1, 3):.6f}"/><inertia ixx="{ixx:.6f}" iyy="{iyy:.6f}"'
            f' izz="{izz:.6f}" ixy="0.01" ixz="-0.01" iyz="0.01"/></inertial></link>',
            f'<joint name="j{k}" type="{kind}"><parent link="l{k - 1}"/><child link="l{k}"/>'
            f'<origin xyz="{vec(0.3)}" rpy="{vec(1)}"/><axis xyz="{axis}"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>',
        ]
    (tmp_path / "tilted.urdf").write_text("".join(xml) + "</robot>")
    robot = armdyn.load(tmp_path / "tilted.urdf")
    kinds = [j.shortname() for j in robot.model.joints[1:]]
    assert "JointModelPrismaticUnaligned" in kinds, f"tilted: a tilted prismatic joint {kinds}"
    check_graph(robot, random_q(robot, 8, 4), assert_pinocchio)
