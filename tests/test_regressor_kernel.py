"""The compiled regressor (armdyn.identify.kernel) against Pinocchio's, called here.

Every Y is compared with ``pinocchio.computeJointTorqueRegressor`` at the same samples, to
1e-10 of each sample's largest entry: the C kernel, its numpy evaluation (no compiler),
the kernel read back from the cache, and ``armdyn.regressor`` on a batch large enough to
use it. Robots: planar arms of 1…7 links with random parameters and gravity, DH arms with
prismatic joints and tilted frames, erd:ur5 and erd:panda (with and without its fingers).
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.codegen import cache
from armdyn.codegen.compiler import compile_flags, compiler, vector_lanes
from armdyn.identify.regressor import regressor
from armdyn.robot.params import planar_arm

kernels = sys.modules["armdyn.identify.kernel"]  # armdyn.identify is also a function
LOCK = {"panda_finger_joint1": None, "panda_finger_joint2": None}
needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def inputs(robot, count, seed):
    rng = np.random.default_rng(seed)
    n = robot.n
    return np.hstack([rng.uniform(-np.pi, np.pi, (count, n)), rng.normal(size=(count, 2 * n))])


def pinocchio_y(robot, X):
    model, data, n = robot.model, robot.model.createData(), robot.n
    rows = [
        pin.computeJointTorqueRegressor(model, data, x[:n], x[n : 2 * n], x[2 * n :]) for x in X
    ]
    return np.array(rows).reshape(len(X), n, -1)  # one joint: Pinocchio returns (10,)


def assert_pinocchio_y(robot, X, Y, case):
    want = pinocchio_y(robot, X)
    assert Y.shape == want.shape, f"{case}: Y's shape"
    for k in range(len(X)):
        scale = max(float(np.abs(want[k]).max()), 1e-300)
        error = float(np.abs(Y[k] - want[k]).max()) / scale
        assert error <= 1e-10, f"{case}: sample {k} differs from Pinocchio by {error:.2e}"


def filled(kernel, X, workers=1):
    Y = np.zeros((len(X), kernel.n, kernel.rigid))
    kernel.fill(Y, np.ascontiguousarray(X), workers)
    return Y


@needs_cc
def test_the_compiled_regressor_is_pinocchios(sample_robot):
    kernel = kernels.kernel_for(sample_robot)
    assert kernel is not None and kernel.native, f"{sample_robot.name}: a compiled kernel"
    X = inputs(sample_robot, 2 * kernel.lanes + 3, seed=1)  # full lanes and a tail
    assert_pinocchio_y(sample_robot, X, filled(kernel, X), f"{sample_robot.name} (C)")


def test_the_numpy_regressor_is_pinocchios(sample_robot):
    kernel = kernels.numpy_kernel(sample_robot)
    assert not kernel.native, f"{sample_robot.name}: numpy"
    X = inputs(sample_robot, 7, seed=2)
    assert_pinocchio_y(sample_robot, X, filled(kernel, X), f"{sample_robot.name} (numpy)")


@pytest.mark.parametrize("n", range(1, 8))
def test_planar_arms_of_uniform_rods(n):
    robot = armdyn.load(planar_arm(n))
    X = inputs(robot, 9, seed=n)
    assert_pinocchio_y(robot, X, filled(kernels.numpy_kernel(robot), X), f"planar_{n} (numpy)")
    kernel = kernels.kernel_for(robot)
    assert kernel is not None, f"planar_{n}: a kernel"
    assert_pinocchio_y(robot, X, filled(kernel, X), f"planar_{n} (kernel)")


@needs_cc
def test_panda_with_fingers_locked_and_batches_on_threads():
    robot = armdyn.load("erd:panda", lock=LOCK)
    assert robot.n == 7, "panda without fingers: 7 joints"
    kernel = kernels.kernel_for(robot)
    X = inputs(robot, 1000, seed=3)  # several chunks and a tail
    one, two = filled(kernel, X, 1), filled(kernel, X, 2)
    assert np.array_equal(one, two), "panda: the same bits on 1 and 2 threads"
    assert_pinocchio_y(robot, X[::37], one[::37], "panda, 7 joints")


def test_regressor_of_a_large_batch_uses_the_kernel_and_equals_pinocchio():
    robot = armdyn.load("erd:ur5")
    count = kernels.MIN_BATCH
    X = inputs(robot, count, seed=4)
    n = robot.n
    result = regressor(robot, X[:, :n], X[:, n : 2 * n], X[:, 2 * n :], friction="viscous")
    assert kernels.kernel_for(robot) is not None, "ur5: the batch had a kernel"
    Y = result.Y.reshape(count, n, -1)
    assert_pinocchio_y(robot, X, Y[:, :, :60], "ur5 batch of MIN_BATCH")
    assert np.array_equal(Y[:, :, 60:], np.stack([np.diag(x[n : 2 * n]) for x in X])), (
        "ur5 batch: the viscous columns are q̇_i on the diagonal"
    )


def test_without_a_compiler_the_numpy_graph_is_used(monkeypatch, private_cache):
    monkeypatch.setenv("PATH", str(private_cache))  # no compiler on it
    kernels.forget()
    try:
        robot = armdyn.load(planar_arm(3))
        kernel = kernels.kernel_for(robot)
        assert kernel is not None and not kernel.native, "no compiler: the numpy kernel"
        X = inputs(robot, 5, seed=5)
        assert_pinocchio_y(robot, X, filled(kernel, X), "planar_3 without a compiler")
    finally:
        kernels.forget()


@needs_cc
def test_the_kernel_is_cached_under_a_key_of_its_own(private_cache):
    robot = armdyn.load(planar_arm(2, L=0.7))
    kernels.forget()
    try:
        built = kernels.kernel_for(robot)
        assert built is not None and built.graph is not None, "planar_2: compiled"
        cc, lanes = compiler(), vector_lanes()
        closed = cache.model_key(robot, lanes, (cc, *compile_flags(cc, lanes)))
        names = {p.name for p in (private_cache / "kernels").iterdir()}
        assert any(name.endswith(".so") for name in names), "planar_2: a kernel kept"
        assert f"{closed}.so" not in names, "the regressor's key is not the closed form's"
        kernels.forget()
        again = kernels.kernel_for(robot)
        assert again is not None and again.graph is None, "planar_2: read from the cache"
        X = inputs(robot, 6, seed=6)
        assert_pinocchio_y(robot, X, filled(again, X), "planar_2 from the cache")
        (library,) = (private_cache / "kernels").glob("*.so")
        library.write_bytes(b"\x7fELF" + bytes(100))  # altered by hand
        kernels.forget()
        rebuilt = kernels.kernel_for(robot)
        assert rebuilt is not None and rebuilt.graph is not None, "planar_2: compiled again"
        assert_pinocchio_y(robot, X, filled(rebuilt, X), "planar_2 rebuilt")
    finally:
        kernels.forget()


def test_robots_without_one_axis_joints_have_no_kernel():
    model = pin.buildSampleModelHumanoidRandom()  # a free-flyer base, spherical-free tree
    robot = SimpleNamespace(model=model, name="humanoid")
    reason = kernels.why_not(robot)
    assert reason is not None and "JointModelFreeFlyer" not in reason, "humanoid: a reason"
    assert "FreeFlyer" in reason and "revolute and prismatic" in reason, f"humanoid: {reason}"
    assert kernels.kernel_for(robot) is None, "humanoid: no kernel (the Pinocchio loop)"
    assert kernels.why_not(armdyn.load("erd:ur5")) is None, "ur5 has a kernel"


def test_the_kernel_is_asked_for_from_min_batch_samples_on(monkeypatch):
    module = sys.modules["armdyn.identify.regressor"]
    asked = []
    monkeypatch.setattr(module, "kernel_for", lambda robot: asked.append(robot.n))  # → None
    robot = armdyn.load(planar_arm(2))
    for count in (1, kernels.MIN_BATCH - 1, kernels.MIN_BATCH):
        X = inputs(robot, count, seed=count)
        result = regressor(robot, X[:, :2], X[:, 2:4], X[:, 4:])
        if count in (1, kernels.MIN_BATCH):  # the Pinocchio loop, as the kernel gave None
            Y = result.Y.reshape(count, 2, -1)
            assert_pinocchio_y(robot, X[-3:], Y[-3:], f"planar_2, {count} samples")
    assert asked == [2], f"the kernel is asked for at MIN_BATCH samples only: {asked}"


def test_robots_differing_in_inertias_only_share_a_kernel():
    light, heavy = armdyn.load(planar_arm(3)), armdyn.load(planar_arm(3, m=2.5, r=0.3))
    kernel = kernels.kernel_for(light)
    assert kernels.kernel_for(heavy) is kernel, "planar_3: one kernel for both masses"
    longer = armdyn.load(planar_arm(3, L=1.2))
    assert kernels.kernel_for(longer) is not kernel, "planar_3 of other lengths: its own"
    X = inputs(heavy, 6, seed=8)
    assert_pinocchio_y(heavy, X, filled(kernel, X), "heavy planar_3 on the shared kernel")
