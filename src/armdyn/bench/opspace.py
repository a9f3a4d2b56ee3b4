"""The operational-space cases of ``armdyn bench``: ``opspace-ur5`` batch and single.

The baseline is what a user writes with Pinocchio (DESIGN.md, Operational space): CRBA,
the nonlinear effects and the gravity, the frame Jacobian in LOCAL_WORLD_ALIGNED, the
frame's classical acceleration at q̈ = 0, then Λ, J̄, μ, p with numpy; per configuration
called directly, and for the batch in a Python loop (timed on a tenth of the batch).
:func:`armdyn.bench.cases.run_all` runs them with its timer and result maker (passed in,
since that module imports this one).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from armdyn.opspace.frames import frame_id
from armdyn.opspace.space import SingularTaskError, operational_space
from armdyn.robot.model import Robot, load

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
BASELINE = "crba + nle + gravity + frame J, J̇q̇ (pin) + Λ, J̄, μ, p (numpy)"

__all__ = ["opspace_cases", "pinocchio_calls", "samples"]


def pinocchio_calls(robot: Robot, frame: str | None = None) -> Callable[..., tuple]:
    """Return f(q, q̇) → (Λ, J̄, μ, p) of the pose task: the Pinocchio calls a user writes."""
    model = robot.model
    data = model.createData()
    fid = frame_id(robot, frame)[1]
    zero = np.zeros(model.nv)

    def calls(q: np.ndarray, qd: np.ndarray) -> tuple:
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(model, data, q, qd)
        G = pin.computeGeneralizedGravity(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, fid, WORLD)
        pin.forwardKinematics(model, data, q, qd, zero)
        a = pin.getFrameClassicalAcceleration(model, data, fid, WORLD).vector
        Minv = np.linalg.inv(M)
        Lambda = np.linalg.inv(J @ Minv @ J.T)
        Jbar = Minv @ J.T @ Lambda
        return Lambda, Jbar, Jbar.T @ (nle - G) - Lambda @ a, Jbar.T @ G

    return calls


def samples(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return ``count`` (q, q̇) pairs of the pose task, none singular.

    q is uniform in [−π, π] [rad], q̇ in [−1, 1] [rad/s]; the few singular draws (about
    one in 10,000 for the UR5) are drawn again.
    """
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (count, robot.n))
    QD = rng.uniform(-1.0, 1.0, (count, robot.n))
    for _ in range(100):
        try:
            operational_space(robot, Q, QD)
            break
        except SingularTaskError as err:
            bad = np.asarray(err.value, dtype=int)
            Q[bad] = rng.uniform(-np.pi, np.pi, (len(bad), robot.n))
    return Q, QD


def opspace_cases(
    quick: bool,
    progress: Callable[[str], None],
    median_us: Callable[..., tuple[float, float]],
    make_result: Callable[..., Any],
) -> list[Any]:
    """Return ``opspace-ur5`` (a batch, 100,000 or 2,000 with ``quick``) and its single case.

    Args:
        quick: A small batch and few repetitions.
        progress: Told the case's name before it runs.
        median_us: The benchmark's timer (:func:`armdyn.bench.cases.median_us`).
        make_result: The benchmark's result maker (:func:`armdyn.bench.cases.make_result`).
    """
    progress("opspace-ur5")
    robot = load("erd:ur5")
    base = pinocchio_calls(robot)
    N, breps = (2000, 3) if quick else (100_000, 5)
    count, reps = (200, 3) if quick else (500, 51)
    Q, QD = samples(robot, N, 4)
    loop_q, loop_qd = Q[: max(1, N // 10)], QD[: max(1, N // 10)]

    def loop() -> None:
        for q, qd in zip(loop_q, loop_qd):
            base(q, qd)

    operational_space(robot, Q[:10], QD[:10])  # the closed form built before timing
    us, loop_us = median_us(lambda: operational_space(robot, Q, QD), 1, breps, loop, 1)
    batch = make_result(
        "opspace-ur5", robot.n, us / N, BASELINE + ", Python loop", loop_us / len(loop_q)
    )
    q, qd = Q[0], QD[0]
    us, base_us = median_us(
        lambda: operational_space(robot, q, qd), count, reps, lambda: base(q, qd), count
    )
    single = make_result("opspace-ur5-single", robot.n, us, BASELINE + " (direct)", base_us)
    return [batch, single]
