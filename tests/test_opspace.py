"""The operational-space form (armdyn.opspace): Λ ẍ + μ + p = F of one task frame.

Every quantity is checked against Pinocchio called here (crba, rnea, computeFrameJacobian,
the frame's classical acceleration in LOCAL_WORLD_ALIGNED) with the formulas written out
in the test, against the identities of the form, and in closed loop through pinocchio.aba.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.errors import ArmdynError
from armdyn.opspace.space import OperationalSpace, SingularTaskError, operational_space
from tests.helpers import REPO, close, configurations

PLANAR = str(REPO / "urdf" / "three_link.toml")
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CASES = {  # robot: (default frame, default task, rows of the 6-row Jacobian)
    PLANAR: ("tip", "xy", [0, 1]),
    "erd:ur5": ("tool0", "pose", list(range(6))),
    "erd:panda": ("panda_hand_tcp", "pose", list(range(6))),
}


def reference(robot, frame, rows, q, qd, damping=0.0):
    """Return J, J̇q̇, Λ, J̄, N, μ, p computed here from Pinocchio's own functions."""
    model = robot.model
    data = model.createData()
    fid = model.getFrameId(frame)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv))
    c = pin.rnea(model, data, q, qd, np.zeros(model.nv)) - G
    J = pin.computeFrameJacobian(model, data, q, fid, WORLD)[rows]
    pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
    Jdot_qd = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector[rows]
    Minv = np.linalg.inv(M)
    Lambda = np.linalg.inv(J @ Minv @ J.T + damping**2 * np.eye(len(rows)))
    Jbar = Minv @ J.T @ Lambda
    N = np.eye(model.nv) - Jbar @ J
    return {
        "J": J,
        "Jdot_qd": Jdot_qd,
        "Lambda": Lambda,
        "Jbar": Jbar,
        "N": N,
        "mu": Jbar.T @ c - Lambda @ Jdot_qd,
        "p": Jbar.T @ G,
        "M": M,
    }


def sample(robot, seed):
    q = configurations(robot, 1, seed)[0]
    qd = np.random.default_rng(seed + 1).uniform(-1.0, 1.0, robot.n)
    return q, qd


@pytest.mark.parametrize("name", list(CASES))
def test_quantities_equal_pinocchio_called_directly(name):
    robot = armdyn.load(name)
    frame, task, rows = CASES[name]
    for seed in (1, 2):
        q, qd = sample(robot, seed)
        space = operational_space(robot, q, qd)
        assert (space.frame, space.task) == (frame, task), f"{name}: default frame and task"
        ref = reference(robot, frame, rows, q, qd)
        for key in ("J", "Jdot_qd", "Lambda", "Jbar", "N", "mu", "p"):
            scale = 1.0 if key == "N" else None  # N is 0 where m = n: relative to I
            case = f"{name} seed {seed}: {key}"
            close(getattr(space, key), ref[key], case, rtol=1e-8, scale=scale)


@pytest.mark.parametrize("name", list(CASES))
def test_identities_of_the_form_hold(name):
    robot = armdyn.load(name)
    q, qd = sample(robot, 7)
    s = operational_space(robot, q, qd)
    M = reference(robot, s.frame, CASES[name][2], q, qd)["M"]
    m = len(CASES[name][2])
    close(s.J @ s.Jbar, np.eye(m), f"{name}: J Jbar = I", rtol=1e-8, scale=1.0)
    close(s.N @ s.N, s.N, f"{name}: N N = N", rtol=1e-8, scale=1.0)
    close(s.N @ s.Jbar, np.zeros_like(s.Jbar), f"{name}: N Jbar = 0", rtol=1e-8, scale=1.0)
    close(s.Jbar.T @ M @ s.Jbar, s.Lambda, f"{name}: Jbarᵀ M Jbar = Λ", rtol=1e-8)


@pytest.mark.parametrize("name", list(CASES))
def test_closed_loop_through_aba_tracks_the_task_acceleration(name):
    robot = armdyn.load(name)
    q, qd = sample(robot, 11)
    s = operational_space(robot, q, qd)
    xdd = np.random.default_rng(3).uniform(-2.0, 2.0, len(s.p))
    tau = s.J.T @ (s.Lambda @ xdd + s.mu + s.p)
    qdd = pin.aba(robot.model, robot.model.createData(), q, qd, tau)
    close(s.J @ qdd + s.Jdot_qd, xdd, f"{name}: J q̈ + J̇ q̇ = ẍd", rtol=1e-7)


def test_singular_ur5_is_refused_and_damping_gives_the_damped_formula():
    robot = armdyn.load("erd:ur5")
    q = np.zeros(6)
    with pytest.raises(SingularTaskError, match="damping") as caught:
        operational_space(robot, q)
    assert isinstance(caught.value, ArmdynError), "singular: an ArmdynError"
    assert "q = (0, 0, 0, 0, 0, 0)" in str(caught.value), "singular: the configuration named"
    s = operational_space(robot, q, damping=0.05)
    ref = reference(robot, "tool0", list(range(6)), q, np.zeros(6), damping=0.05)
    for key in ("Lambda", "Jbar", "N", "mu", "p"):
        close(getattr(s, key), ref[key], f"damped ur5 at 0: {key}", rtol=1e-8)
    assert s.damping == 0.05, "damped ur5: damping kept"


def test_batch_equals_stacked_single_configurations():
    robot = armdyn.load("erd:ur5")
    Q = configurations(robot, 4, 5)
    QD = np.random.default_rng(6).uniform(-1, 1, Q.shape)
    batch = operational_space(robot, Q, QD, task="position")
    singles = [operational_space(robot, q, qd, task="position") for q, qd in zip(Q, QD)]
    for field in dataclasses.fields(OperationalSpace):
        if field.name in ("robot", "frame", "task", "damping", "gravity"):
            continue
        stacked = np.stack([getattr(s, field.name) for s in singles])
        close(getattr(batch, field.name), stacked, f"batch: {field.name}", rtol=1e-12)


def test_batch_names_the_singular_rows():
    robot = armdyn.load("erd:ur5")
    Q = configurations(robot, 3, 8)
    Q[1] = 0.0
    with pytest.raises(SingularTaskError, match=r"rows 1 of the batch"):
        operational_space(robot, Q)


def test_default_planar_tip_is_the_end_of_the_last_link():
    robot = armdyn.load(PLANAR)
    q = np.array([0.3, -0.4, 0.9])
    s = robot.operational_space(q)
    assert s.frame == "tip", "planar: default frame tip"
    L = [link.L for link in robot.arm.links]
    angles = np.cumsum(q)
    tip = np.array([np.dot(L, np.cos(angles)), np.dot(L, np.sin(angles))])
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    got = data.oMf[robot.model.getFrameId("tip")].translation[:2]
    close(got, tip, "planar: tip at the end of the last link", rtol=1e-12)
    # the planar J written out: ∂x/∂q_i = −Σ_{k≥i} L_k sin(q1+…+q_k)
    J = np.array(
        [
            [-np.dot(L[i:], np.sin(angles[i:])) for i in range(3)],
            [np.dot(L[i:], np.cos(angles[i:])) for i in range(3)],
        ]
    )
    close(s.J, J, "planar: J of xy written out", rtol=1e-12)
    phi = operational_space(robot, q, task="xyphi")
    close(phi.J[2], np.ones(3), "planar xyphi: the angle row is (1, 1, 1)", rtol=1e-12)


def test_robot_method_and_facade_are_the_verb():
    robot = armdyn.load("erd:ur5")
    q, qd = sample(robot, 4)
    a, b = robot.operational_space(q, qd), armdyn.operational_space(robot, q, qd)
    close(a.Lambda, b.Lambda, "method = function: Lambda", rtol=0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"damping": -1.0}, "damping -1.0 is not allowed; a finite number ≥ 0 is allowed"),
        ({"task": "pos"}, "unknown task 'pos' (did you mean 'pose'?); allowed: xy, xyphi,"),
        ({"task": "xyphi"}, "task 'xyphi' is for planar parameter files only"),
        ({"qd": [0.0] * 5}, "qd has shape (5,); (6,) or (N, 6) is allowed"),
        ({"frame": "tool"}, "no frame or link 'tool' (did you mean 'tool0'?)"),
    ],
)
def test_bad_input_is_refused_with_its_message(kwargs, message):
    with pytest.raises(ArmdynError) as caught:
        operational_space("erd:ur5", np.full(6, 0.4), **kwargs)
    assert isinstance(caught.value, ValueError), f"{kwargs}: a ValueError"
    assert message in str(caught.value), f"{kwargs}: {str(caught.value)!r}"


def test_batch_shapes_that_do_not_fit_are_refused():
    with pytest.raises(ArmdynError, match=r"no configuration"):
        operational_space("erd:ur5", np.zeros((0, 6)))
    with pytest.raises(ArmdynError, match=r"qd has shape \(6,\); q has shape \(2, 6\)"):
        operational_space("erd:ur5", np.full((2, 6), 0.4), np.zeros(6))
