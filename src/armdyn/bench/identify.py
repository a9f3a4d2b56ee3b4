"""The identification cases of ``armdyn bench``: the regressor of a batch, and whole fits.

``regressor-panda``: :func:`armdyn.identify.regressor.regressor` of 20,000 samples of the
7-joint Panda (its fingers locked; 4,096 with ``quick``, the smallest batch that takes
the compiled kernel) against the Python loop a user would write over
``pinocchio.computeJointTorqueRegressor``, the rows stacked into one array; both get the
same prepared arrays and the kernel is built before timing. Figures per sample [µs].

``identify-panda-ols`` (and, without ``quick``, ``identify-panda-consistent``): the
whole :func:`armdyn.identify.fit.identify` of a synthetic motion (a Fourier trajectory
at 1 kHz with its exact rates, torques from ``pinocchio.rnea`` plus viscous and Coulomb
friction and Gaussian noise) of 20,000 samples, in wall-clock seconds against the goal
of issue 27 (≤ 10 s for ols, ≤ 60 s for consistent): armdyn_us is the fit's time [µs],
baseline_us the goal's, so a ratio below 1 meets it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armdyn.bench.cases import Result, make_result, median_us
from armdyn.identify.data import Data
from armdyn.identify.fit import METHODS, identify
from armdyn.identify.kernel import MIN_BATCH, kernel_for
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

SAMPLES = 20_000  # the batch
GOALS = {"ols": 10.0, "consistent": 60.0}  # [s], issue 27's "Must reach"
LOCK = {"panda_finger_joint1": None, "panda_finger_joint2": None}
RATE = 1000.0  # [Hz] of the synthetic motion
HARMONICS = 5  # of the synthetic Fourier trajectory, base frequency 0.1 Hz


def panda() -> Robot:
    """Return erd:panda with its fingers locked: the 7-joint arm."""
    return load("erd:panda", lock=LOCK)


def synthetic_motion(robot: Robot, count: int, seed: int = 0) -> Data:
    """Return ``count`` samples of a Fourier motion with rnea torques, friction and noise.

    Amplitudes 0.1 rad per harmonic around q = 0, viscous 0.3 N·m·s/rad and Coulomb
    0.5 N·m friction on every joint, torque noise of 0.01 N·m.
    """
    rng = np.random.default_rng(seed)
    n = robot.n
    t = np.arange(count) / RATE
    w = 2 * np.pi * 0.1 * np.arange(1, HARMONICS + 1)  # [rad/s]
    a, b = rng.normal(scale=0.1, size=(2, HARMONICS, n))
    s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    q = s @ a + c @ b
    qd = (c * w) @ a - (s * w) @ b
    qdd = -(s * w**2) @ a - (c * w**2) @ b
    model, data = robot.model, robot.model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(count)])
    tau += 0.3 * qd + 0.5 * np.sign(qd) + rng.normal(scale=0.01, size=tau.shape)
    return Data("synthetic", tuple(robot.joint_names), (), t, q, qd, qdd, tau)


def regressor_case(robot: Robot, count: int, reps: int) -> Result:
    """``regressor-panda``: armdyn's regressor of a batch against the Pinocchio loop."""
    rng = np.random.default_rng(7)
    n = robot.n
    Q = rng.uniform(-np.pi, np.pi, (count, n))
    QD, QDD = rng.normal(size=(2, count, n))
    model, data = robot.model, robot.model.createData()
    kernel_for(robot)  # built (or read from the cache) before timing

    def loop() -> np.ndarray:
        rows = [
            pin.computeJointTorqueRegressor(model, data, Q[k], QD[k], QDD[k]) for k in range(count)
        ]
        return np.vstack(rows)

    us, base_us = median_us(lambda: regressor(robot, Q, QD, QDD), 1, reps, loop, 1)
    name = "computeJointTorqueRegressor, Python loop + vstack"
    return make_result("regressor-panda", n, us / count, name, base_us / count)


def identify_case(robot: Robot, method: str, count: int, reps: int) -> Result:
    """``identify-panda-METHOD``: a whole fit of ``count`` samples against the goal [s]."""
    motion = synthetic_motion(robot, count)
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        identify(robot, motion, friction=("viscous", "coulomb"), method=method)
        times.append(time.perf_counter() - start)
    goal = GOALS[method]
    seconds = float(np.median(times))
    name = f"goal ≤ {goal:g} s ({count} samples)"
    return make_result(f"identify-panda-{method}", robot.n, seconds * 1e6, name, goal * 1e6)


def run(quick: bool = False, progress: Callable[[str], None] | None = None) -> list[Result]:
    """Return the identification cases (module docstring); ``quick``: small counts."""
    say = progress or (lambda _msg: None)
    robot = panda()
    say("regressor-panda")
    results = [regressor_case(robot, MIN_BATCH if quick else SAMPLES, 3 if quick else 7)]
    say("identify-panda-ols")
    results.append(identify_case(robot, "ols", 500 if quick else SAMPLES, 1 if quick else 3))
    if not quick and "consistent" in METHODS:
        say("identify-panda-consistent")
        results.append(identify_case(robot, "consistent", SAMPLES, 1))
    return results
