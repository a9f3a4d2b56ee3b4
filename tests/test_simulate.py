"""Simulator: energy conservation, explicit form vs ABA, hold, sweep, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.simulate import (
    MOTIONS,
    aba_acceleration,
    default_pose,
    energy,
    explicit_acceleration,
    joint_ranges,
    simulate,
)
from armdyn.errors import ConfigurationError
from armdyn.robot.params import random_arm

ROBOTS = [None, "erd:ur5", "erd:panda", "erd:double_pendulum"] + [
    f"random:{n}" for n in range(1, 7)
]
ENERGY_DT = 1.0 / 480.0  # [s]
ENERGY_TOL = 1e-3  # |ΔE| / max kinetic energy over 5 s of free fall at ENERGY_DT


def robot_of(case):
    if isinstance(case, str) and case.startswith("random:"):
        n = int(case.split(":")[1])
        return armdyn.load(random_arm(n, seed=100 + n))
    return armdyn.load(case)


def independent_energy(robot, q, qd):
    """T = ½ q̇ᵀ M q̇ with Pinocchio's CRBA, V = −Σ m_i g·c_i over the moving bodies."""
    model, data = robot.model, robot.model.createData()
    g = robot.gravity
    T = np.empty(len(q))
    V = np.empty(len(q))
    for s, (a, b) in enumerate(zip(q, qd)):
        M = pin.crba(model, data, a)
        M = np.triu(M) + np.triu(M, 1).T
        T[s] = 0.5 * b @ M @ b
        pin.forwardKinematics(model, data, a)
        V[s] = -sum(
            model.inertias[j].mass * g @ data.oMi[j].act(model.inertias[j].lever)
            for j in range(1, model.njoints)
        )
    return T, V


@pytest.mark.parametrize("case", ROBOTS)
def test_free_fall_conserves_energy(case):
    robot = robot_of(case)
    q0 = default_pose(robot) + 0.3
    traj = simulate(robot, "free-fall", q0, duration=5.0, dt=ENERGY_DT)
    T, V = independent_energy(robot, traj.q, traj.qd)
    E = T + V
    scale = max(T.max(), 1e-9)
    assert T.max() > 1e-3 * abs(V).max(), f"{case}: the arm barely moves (T max {T.max()})"
    drift = np.abs(E - E[0]).max() / scale
    assert drift < ENERGY_TOL, f"{case}: energy drift {drift:.2e} of max T over 5 s"
    kin, pot = energy(robot, traj.q, traj.qd)
    assert np.allclose(kin, T, rtol=1e-10, atol=1e-10 * scale), f"{case}: energy() T"
    assert np.allclose(pot - pot[0], V - V[0], rtol=1e-10, atol=1e-10 * scale), (
        f"{case}: energy() V"
    )


@pytest.mark.parametrize("case", ROBOTS)
def test_explicit_simulation_agrees_with_aba(case):
    robot = robot_of(case)
    q0 = default_pose(robot) + 0.2
    a = simulate(robot, "free-fall", q0, duration=1.0, method="explicit")
    b = simulate(robot, "free-fall", q0, duration=1.0, method="aba")
    assert np.array_equal(a.t, b.t), f"{case}: same stepping"
    assert np.abs(a.q - b.q).max() < 1e-8, f"{case}: q differs by {np.abs(a.q - b.q).max()}"
    assert np.abs(a.qd - b.qd).max() < 1e-7, f"{case}: q̇ differs"
    rng = np.random.default_rng(7)
    for s in range(0, len(a.t), 40):  # accelerations at visited states, random torques
        tau = rng.normal(size=robot.n)
        x = explicit_acceleration(robot, a.q[s], a.qd[s], tau)
        y = aba_acceleration(robot, a.q[s], a.qd[s], tau)
        assert np.allclose(x, y, rtol=1e-9, atol=1e-9 * np.abs(y).max()), (
            f"{case}: q̈ at t={a.t[s]:.3f}"
        )


def test_default_arm_agrees_with_aba_over_five_seconds():
    robot = armdyn.load(None)
    a = simulate(robot, "free-fall")
    b = simulate(robot, "free-fall", method="aba")
    assert a.duration == pytest.approx(5.0) and len(a.t) == 5 * 240 + 1, "default arm: steps"
    assert np.abs(a.q - b.q).max() < 1e-9, "default arm: 5 s of free fall, explicit vs ABA"


@pytest.mark.parametrize("case", ["erd:ur5", "erd:double_pendulum", "random:3", "random:6"])
@pytest.mark.parametrize("method", ["explicit", "aba"])
def test_hold_stays_put(case, method):
    robot = robot_of(case)
    lo, hi = joint_ranges(robot)
    q0 = lo + (hi - lo) * np.random.default_rng(3).uniform(0.3, 0.7, robot.n)
    traj = simulate(robot, "hold", q0, method=method)
    assert np.abs(traj.q - q0).max() < 1e-9, f"{case} {method}: hold moved the arm"
    assert np.allclose(
        traj.tau[0], pin.rnea(robot.model, robot.data, q0, 0 * q0, 0 * q0), rtol=1e-10, atol=1e-10
    ), f"{case}: hold torque is G(q0)"


@pytest.mark.parametrize("case", ["erd:ur5", "erd:panda", "random:4"])
def test_sweep_moves_each_joint_through_its_range(case):
    robot = robot_of(case)
    lo, hi = joint_ranges(robot)
    q0 = 0.5 * (lo + hi)
    traj = simulate(robot, "sweep", q0, duration=4.0, dt=1 / 480)
    assert traj.method == "kinematic", f"{case}: sweep is kinematic"
    assert np.allclose(traj.q[0], q0) and np.allclose(traj.q[-1], q0, atol=1e-9), (
        f"{case}: starts and ends at q0"
    )
    for i in range(robot.n):
        moving = np.abs(traj.q[:, i] - q0[i]) > 1e-9
        span = traj.t[moving]
        assert span.min() >= i * 4.0 / robot.n - 1e-9, f"{case}: joint {i + 1} moves early"
        assert span.max() <= (i + 1) * 4.0 / robot.n + 1e-9, f"{case}: joint {i + 1} late"
        width = hi[i] - lo[i]
        assert traj.q[:, i].max() == pytest.approx(hi[i], abs=1e-3 * width), (
            f"{case}: joint {i + 1} reaches its upper limit"
        )
        assert traj.q[:, i].min() == pytest.approx(lo[i], abs=1e-3 * width), (
            f"{case}: joint {i + 1} reaches its lower limit"
        )
    dt = traj.t[1] - traj.t[0]
    qd_fd = (traj.q[2:] - traj.q[:-2]) / (2 * dt)
    assert np.allclose(qd_fd, traj.qd[1:-1], atol=1e-3 * np.abs(traj.qd).max()), (
        f"{case}: q̇ is the derivative of q"
    )
    qdd_fd = (traj.qd[2:] - traj.qd[:-2]) / (2 * dt)
    seg = 4.0 / robot.n  # [s]; the jerk jumps where one joint hands over to the next
    inner = np.floor((traj.t[1:-1] - 1.5 * dt) / seg) == np.floor((traj.t[1:-1] + 1.5 * dt) / seg)
    form = explicit_form(robot, traj.q[1:-1][inner])
    tau = (
        np.einsum("sij,sj->si", form.M, qdd_fd[inner])
        + form.velocity_torques(traj.qd[1:-1][inner])
        + form.G
    )
    assert np.allclose(tau, traj.tau[1:-1][inner], rtol=1e-3, atol=1e-3 * np.abs(traj.tau).max()), (
        f"{case}: sweep torques equal the explicit form's M q̈ + B[q̇q̇] + C[q̇²] + G"
    )


def test_trajectory_is_frozen_and_subsamples():
    traj = simulate(None, "free-fall", duration=2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.q = None
    sub = traj.subsample(30)
    assert len(sub.t) == 61, f"subsample: {len(sub.t)} frames for 2 s at 30 fps"
    assert sub.t[0] == 0.0 and sub.t[-1] == pytest.approx(2.0), "subsample keeps both ends"
    assert np.all(np.diff(sub.t) > 0), "subsample: increasing times"
    assert MOTIONS == ("free-fall", "sweep", "hold"), "motions"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            {"motion": "fre-fall"},
            "motion 'fre-fall' is unknown (did you mean 'free-fall'?); "
            "allowed: free-fall, sweep, hold",
        ),
        ({"dt": 0.0}, "--dt 0: a positive step no longer than the duration (5 s) is allowed"),
        ({"duration": -1.0}, "--duration -1: a positive number of seconds is allowed"),
        ({"q0": [0.0, 0.0]}, "q has shape (2,); three_link has 3 joints"),
        ({"method": "euler"}, "method 'euler' is unknown; allowed: explicit, aba"),
    ],
)
def test_bad_input_is_refused(kwargs, message):
    with pytest.raises(ConfigurationError) as err:
        simulate(None, **kwargs)
    assert message in str(err.value), f"{kwargs}: {err.value}"
