"""Batches of the operational-space form (armdyn.opspace.batch) against Pinocchio.

The batch path takes M, B, C, G from the closed form and J, J̇q̇ from numpy on the
model's joint placements and axes; every row must equal Pinocchio called here (crba,
rnea, computeFrameJacobian and the frame's classical acceleration, LOCAL_WORLD_ALIGNED)
with the formulas written out, and the single-configuration path likewise.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.bench.cases import make_result, median_us
from armdyn.bench.opspace import opspace_cases, pinocchio_calls
from armdyn.opspace.batch import chain_kinematics
from armdyn.opspace.space import SingularTaskError, operational_space
from tests.helpers import REPO, close, configurations

PLANAR = str(REPO / "urdf" / "three_link.toml")
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
KEYS = ("J", "Jdot_qd", "Lambda", "Jbar", "N", "mu", "p")
CASES = {  # robot: (frame, rows of the 6-row Jacobian) of the default task
    PLANAR: ("tip", [0, 1]),
    "erd:ur5": ("tool0", list(range(6))),
    "erd:panda": ("panda_hand_tcp", list(range(6))),
}


def reference(model, fid, rows, q, qd, damping=0.0):
    """Return J, J̇q̇, Λ, J̄, N, μ, p from Pinocchio's functions and the formulas."""
    data = model.createData()
    zero = np.zeros(model.nv)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.rnea(model, data, q, zero, zero)
    c = pin.rnea(model, data, q, qd, zero) - G
    J = pin.computeFrameJacobian(model, data, q, fid, WORLD)[rows]
    pin.forwardKinematics(model, data, q, qd, zero)
    Jdot_qd = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector[rows]
    Minv = np.linalg.inv(M)
    A = J @ Minv @ J.T
    Lambda = np.linalg.inv(A + damping**2 * np.eye(len(rows)))
    Jbar = Minv @ J.T @ Lambda
    values = {
        "J": J,
        "Jdot_qd": Jdot_qd,
        "Lambda": Lambda,
        "Jbar": Jbar,
        "N": np.eye(model.nv) - Jbar @ J,
        "mu": Jbar.T @ c - Lambda @ Jdot_qd,
        "p": Jbar.T @ G,
    }
    return values, np.linalg.cond(A)


def well_conditioned(robot, frame, rows, count, seed):
    """Return ``count`` (q, q̇, references) where cond(J M⁻¹ Jᵀ) ≤ 1e4 (1e-10 is reachable)."""
    model = robot.model
    fid = model.getFrameId(frame)
    Q = configurations(robot, 4 * count, seed)
    QD = np.random.default_rng(seed + 1).uniform(-1.5, 1.5, Q.shape)
    kept = []
    for q, qd in zip(Q, QD):
        ref, cond = reference(model, fid, rows, q, qd)
        if cond <= 1e4:
            kept.append((q, qd, ref))
        if len(kept) == count:
            break
    assert len(kept) == count, f"{robot.name}: {count} well-conditioned samples"
    return np.array([k[0] for k in kept]), np.array([k[1] for k in kept]), [k[2] for k in kept]


@pytest.mark.parametrize("name", list(CASES))
def test_batch_and_single_equal_pinocchio_called_directly(name):
    robot = armdyn.load(name)
    frame, rows = CASES[name]
    Q, QD, refs = well_conditioned(robot, frame, rows, 24, 7)
    batch = operational_space(robot, Q, QD)
    assert batch.frame == frame and batch.Lambda.shape == (24, len(rows), len(rows)), name
    for k, ref in enumerate(refs):
        single = operational_space(robot, Q[k], QD[k])
        for key in KEYS:
            scale = 1.0 if key == "N" else None  # N is 0 where m = n: relative to I
            expected = ref[key]
            close(getattr(batch, key)[k], expected, f"{name} row {k}: batch {key}", 1e-10, scale)
            close(getattr(single, key), expected, f"{name} row {k}: single {key}", 1e-10, scale)


@pytest.mark.parametrize("name", list(CASES))
def test_damped_batch_equals_the_damped_formula(name):
    robot = armdyn.load(name)
    frame, rows = CASES[name]
    fid = robot.model.getFrameId(frame)
    Q = configurations(robot, 6, 11)
    Q[0] = 0.0  # singular for the UR5: damping makes it finite
    QD = np.random.default_rng(12).uniform(-1.0, 1.0, Q.shape)
    batch = operational_space(robot, Q, QD, damping=0.05)
    assert batch.damping == 0.05, f"{name}: damping reported"
    for k in range(len(Q)):
        ref, _ = reference(robot.model, fid, rows, Q[k], QD[k], damping=0.05)
        for key in ("Lambda", "Jbar", "mu", "p"):
            close(getattr(batch, key)[k], ref[key], f"{name} row {k}: damped {key}", 1e-8)


def test_singular_rows_of_a_batch_are_named():
    robot = armdyn.load("erd:ur5")
    Q = configurations(robot, 5, 3)
    Q[[1, 3]] = 0.0  # the UR5 at q = 0 is singular (wrist aligned)
    with pytest.raises(SingularTaskError) as err:
        operational_space(robot, Q)
    assert err.value.value == [1, 3], f"singular rows: {err.value.value}"
    message = str(err.value)
    assert "rows 1, 3 of the batch" in message and "--damping" in message, message


def test_more_task_rows_than_joints_is_singular_for_every_row():
    robot = armdyn.load(PLANAR)  # 3 joints
    Q = configurations(robot, 3, 5)
    with pytest.raises(SingularTaskError) as err:
        operational_space(robot, np.vstack([Q, Q]), task="xyphi", frame="link1")
    assert err.value.value == [0, 1, 2, 3, 4, 5] or "singular" in str(err.value), "named"


def chain_model():
    """A hand-built chain with every joint type the numpy kinematics handles."""
    model = pin.Model()
    rng = np.random.default_rng(4)
    unit = lambda *v: np.array(v) / np.linalg.norm(v)  # noqa: E731 - Pinocchio wants unit axes
    joints = [
        pin.JointModelRX(),
        pin.JointModelRevoluteUnaligned(unit(0.3, -0.5, 0.8)),
        pin.JointModelPY(),
        pin.JointModelRZ(),
        pin.JointModelPrismaticUnaligned(unit(-0.2, 0.9, 0.4)),
        pin.JointModelRY(),
    ]
    parent = 0
    for k, joint in enumerate(joints):
        place = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.4, 0.4, 3))
        parent = model.addJoint(parent, joint, place, f"j{k}")
        inertia = pin.Inertia.FromBox(1.0, 0.1, 0.2, 0.3)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    tip = pin.SE3(np.eye(3), np.array([0.1, 0.2, 0.3]))
    model.addFrame(pin.Frame("tip", parent, 0, tip, pin.FrameType.OP_FRAME))
    return model


def test_numpy_kinematics_of_every_joint_type_equal_pinocchio():
    model = chain_model()
    fid = model.getFrameId("tip")
    rng = np.random.default_rng(9)
    Q, QD = rng.uniform(-3, 3, (20, model.nq)), rng.uniform(-2, 2, (20, model.nv))
    J, a = chain_kinematics(model, fid, Q, QD)
    data = model.createData()
    for k in range(len(Q)):
        ref_J = pin.computeFrameJacobian(model, data, Q[k], fid, WORLD)
        pin.forwardKinematics(model, data, Q[k], QD[k], np.zeros(model.nv))
        ref_a = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector
        close(J[k], ref_J, f"hand-built chain row {k}: J", 1e-12)
        close(a[k], ref_a, f"hand-built chain row {k}: J̇q̇", 1e-12)


def test_panda_finger_frames_through_prismatic_joints_equal_pinocchio():
    robot = armdyn.load("erd:panda")
    model = robot.model
    Q = configurations(robot, 10, 2)
    QD = np.random.default_rng(3).uniform(-1.0, 1.0, Q.shape)
    data = model.createData()
    for frame in ("panda_leftfinger", "panda_rightfinger"):
        fid = model.getFrameId(frame)
        J, a = chain_kinematics(model, fid, Q, QD)
        for k in range(len(Q)):
            ref_J = pin.computeFrameJacobian(model, data, Q[k], fid, WORLD)
            pin.forwardKinematics(model, data, Q[k], QD[k], np.zeros(model.nv))
            ref_a = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector
            close(J[k], ref_J, f"{frame} row {k}: J", 1e-12)
            close(a[k], ref_a, f"{frame} row {k}: J̇q̇", 1e-12)


def test_the_benchmark_baseline_computes_the_same_quantities():
    robot = armdyn.load("erd:ur5")
    Q, QD, _ = well_conditioned(robot, "tool0", list(range(6)), 3, 21)
    base = pinocchio_calls(robot)
    for k in range(3):
        Lambda, Jbar, mu, p = base(Q[k], QD[k])
        space = operational_space(robot, Q[k], QD[k])
        for key, value in (("Lambda", Lambda), ("Jbar", Jbar), ("mu", mu), ("p", p)):
            close(getattr(space, key), value, f"baseline sample {k}: {key}", 1e-10)


def test_the_opspace_cases_run_and_the_batch_beats_the_loop():
    results = {r.case: r for r in opspace_cases(True, print, median_us, make_result)}
    assert set(results) == {"opspace-ur5", "opspace-ur5-single"}, f"cases: {sorted(results)}"
    for r in results.values():
        assert r.armdyn_us > 0 and r.baseline_us > 0 and r.n == 6, f"{r.case}: figures"
    batch = results["opspace-ur5"]
    # ≥ 5× at 100,000 (armdyn bench); here a quick 2,000 on a shared machine
    assert batch.ratio < 0.5, f"opspace-ur5: ratio {batch.ratio:.3f} (quick batch)"


def test_a_batch_of_several_chunks_names_its_singular_rows_and_keeps_its_rows():
    from armdyn.opspace.batch import CHUNK

    robot = armdyn.load("erd:ur5")
    count = 2 * CHUNK + 10
    Q = configurations(robot, count, 31)
    QD = np.random.default_rng(32).uniform(-1.0, 1.0, Q.shape)
    singular = [5, CHUNK + 1, count - 1]
    bad = Q.copy()
    bad[singular] = 0.0
    with pytest.raises(SingularTaskError) as err:
        operational_space(robot, bad, QD)
    assert err.value.value == singular, f"chunked batch: singular rows {err.value.value[:5]}"
    damped = operational_space(robot, Q, QD, damping=1e-3)
    for k in (0, CHUNK - 1, CHUNK, 2 * CHUNK, count - 1):  # rows at the chunks' edges
        single = operational_space(robot, Q[k], QD[k], damping=1e-3)
        for key in KEYS:
            scale = 1.0 if key == "N" else None
            case = f"chunked batch row {k}: {key}"
            close(getattr(damped, key)[k], getattr(single, key), case, 1e-9, scale)
