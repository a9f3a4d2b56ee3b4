"""URDF generator: the committed default URDF, parsers, frames, visuals, and dynamics."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import armdyn
from armdyn.robot.model import DEFAULT_PARAMS
from armdyn.robot.paramfile import read_params
from armdyn.robot.params import random_arm
from armdyn.robot.urdf import link_color, urdf_string, write_urdf

REPO = Path(__file__).resolve().parents[1]
ARMS = [pytest.param(random_arm(n, seed=100 + n), id=f"random{n}") for n in range(1, 7)]


def parse(text: str) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=True, load_meshes=False)


def test_committed_urdf_is_what_the_generator_writes_now():
    committed = (REPO / "urdf" / "three_link.urdf").read_text()
    arm = read_params(REPO / "urdf" / "three_link.toml")
    assert committed == urdf_string(arm), (
        "urdf/three_link.urdf is stale: regenerate with "
        "armdyn urdf urdf/three_link.toml -o "
        "urdf/three_link.urdf"
    )


def test_shipped_parameters_match_the_package_copy():
    assert (REPO / "urdf" / "three_link.toml").read_text() == DEFAULT_PARAMS.read_text(), (
        "urdf/three_link.toml and src/armdyn/data/three_link.toml must be identical"
    )


@pytest.mark.parametrize("arm", ARMS)
def test_structure_in_yourdfpy(arm):
    urdf = parse(urdf_string(arm))
    case = arm.name
    assert urdf.actuated_joint_names == [f"joint{i}" for i in range(1, arm.n + 1)], case
    for i, (link, joint) in enumerate(zip(arm.links, urdf.robot.joints)):
        assert joint.type == "revolute", f"{case}: joint {i + 1} revolute, not continuous"
        assert np.array_equal(joint.axis, [0, 0, 1]), f"{case}: joint {i + 1} about z"
        offset = 0.0 if i == 0 else arm.links[i - 1].L
        assert np.allclose(joint.origin[:3, 3], [offset, 0, 0], atol=0, rtol=0), (
            f"{case}: joint {i + 1} at (L_{i}, 0, 0) of the previous link"
        )
        assert joint.limit.lower == link.limits.lower, f"{case}: joint {i + 1} lower limit"
        body = urdf.link_map[f"link{i + 1}"]
        assert body.inertial.mass == link.m, f"{case}: link {i + 1} mass"
        assert body.inertial.origin[0, 3] == link.r, f"{case}: link {i + 1} COM at r"
        assert body.inertial.inertia[2, 2] == link.Izz, f"{case}: link {i + 1} Izz"
        visual = body.visuals[0]
        assert np.allclose(visual.geometry.box.size[0], link.L), f"{case}: box of length L"
        assert np.allclose(visual.material.color.rgba, link_color(i)), f"{case}: colour"
    assert urdf.link_map["base_link"].visuals, f"{case}: base marker"
    colors = {tuple(link_color(i)) for i in range(arm.n)}
    assert len(colors) == arm.n, f"{case}: distinct colours"


def test_many_distinct_colors():
    colors = [tuple(np.round(link_color(i), 3)) for i in range(30)]
    assert len(set(colors)) == 30, "30 links, 30 colours"


def independent_dynamics(urdf: yourdfpy.URDF, q: np.ndarray, gravity: np.ndarray):
    """M and G from yourdfpy's kinematics and the textbook Jacobian sums (no Pinocchio)."""
    urdf.update_cfg(q)
    joints = [j for j in urdf.robot.joints if j.type == "revolute"]
    n = len(joints)
    M = np.zeros((n, n))
    G = np.zeros(n)
    frames = [urdf.get_transform(j.child, "base_link") for j in joints]
    for i, joint in enumerate(joints):
        inertial = urdf.link_map[joint.child].inertial
        T = frames[i] @ inertial.origin
        pc, R = T[:3, 3], T[:3, :3]
        Jv = np.zeros((3, n))
        Jw = np.zeros((3, n))
        for k in range(i + 1):
            z = frames[k][:3, :3] @ joints[k].axis
            Jv[:, k] = np.cross(z, pc - frames[k][:3, 3])
            Jw[:, k] = z
        M += inertial.mass * Jv.T @ Jv + Jw.T @ R @ inertial.inertia @ R.T @ Jw
        G -= inertial.mass * Jv.T @ gravity
    return M, G


@pytest.mark.parametrize("arm", [pytest.param(read_params(DEFAULT_PARAMS), id="default"), *ARMS])
def test_second_parser_gives_the_same_dynamics(arm):
    """yourdfpy's reading of the URDF, with no Pinocchio, gives Pinocchio's M, G, B, C."""
    urdf = parse(urdf_string(arm))
    robot = armdyn.load(arm)
    rng = np.random.default_rng(7)
    h = 1e-6
    for s in range(5):
        q = rng.uniform(-np.pi, np.pi, arm.n)
        form = armdyn.explicit_form(robot, q)
        M, G = independent_dynamics(urdf, q, robot.gravity)
        case = f"{arm.name} sample {s}"
        assert np.allclose(form.M, M, rtol=1e-12, atol=1e-12 * np.abs(M).max()), f"{case}: M"
        assert np.allclose(form.G, G, rtol=1e-12, atol=1e-12 * np.abs(G).max() + 1e-12), (
            f"{case}: G"
        )
        # Christoffel symbols from central differences of the independent M.
        dM = np.stack(
            [
                (
                    independent_dynamics(urdf, q + h * e, robot.gravity)[0]
                    - independent_dynamics(urdf, q - h * e, robot.gravity)[0]
                )
                / (2 * h)
                for e in np.eye(arm.n)
            ],
            axis=-1,
        )  # dM[i, j, k] = ∂m_ij/∂q_k
        b = 0.5 * (dM + np.einsum("ikj->ijk", dM) - np.einsum("jki->ijk", dM))
        scale = max(np.abs(M).max(), 1.0)
        assert np.allclose(form.christoffel(), b, atol=1e-7 * scale), f"{case}: b_ijk"


def test_parses_in_pinocchio_from_file(tmp_path):
    arm = random_arm(4, seed=3)
    path = write_urdf(arm, tmp_path / "arm.urdf")
    model = pin.buildModelFromUrdf(str(path))
    assert (model.nq, model.nv) == (4, 4), "revolute joints: nq == nv == n"
    assert [model.names[i] for i in range(1, 5)] == ["joint1", "joint2", "joint3", "joint4"], (
        f"joint names: {list(model.names)}"
    )
    assert model.existFrame("tip"), "tip frame"
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(4))
    tip = data.oMf[model.getFrameId("tip")].translation
    assert np.allclose(tip, [sum(link.L for link in arm.links), 0, 0], rtol=1e-14), (
        "tip at the sum of the lengths at q = 0"
    )


def test_write_is_atomic_and_exact(tmp_path):
    arm = random_arm(2, seed=1)
    path = write_urdf(arm, tmp_path / "a.urdf")
    assert path.read_text() == urdf_string(arm), "file holds exactly the generated text"
    assert [p.name for p in tmp_path.iterdir()] == ["a.urdf"], "no temporary file left"
