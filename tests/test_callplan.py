"""Call plans (armdyn.engine.callplan): fewer Coriolis matrices, same B and C as all n of them."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_batch import SLIDER_URDF
from test_fast import assert_matches_pinocchio, close, reference

import armdyn
from armdyn.engine import batch, callplan
from armdyn.params import random_arm

# (robot, calls of its plan): n − 1 = 5 and 8 unit-velocity matrices without one
EXPECTED = [pytest.param("erd:ur5", 4, id="ur5"), pytest.param("erd:panda", 7, id="panda")]


def configurations(robot, count, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, robot.n))


@pytest.mark.parametrize(("source", "calls"), EXPECTED)
def test_plan_needs_fewer_calls_and_decodes_every_term(source, calls):
    robot = armdyn.load(source)
    plan = callplan.find_plan(robot.model)
    assert plan is not None, f"{robot.name}: a plan"
    assert len(plan.velocities) == calls, f"{robot.name}: {len(plan.velocities)} calls"
    model, data, n = robot.model, robot.model.createData(), robot.n
    for s, q in enumerate(configurations(robot, 20, 3)):
        stack = np.concatenate([pin.computeCoriolisMatrix(model, data, q, v).ravel()
                                for v in plan.velocities])
        bc = plan.decode(stack).reshape(n, -1)  # [B | C], row by row
        _, B, C, _ = reference(robot, q)
        close(bc[:, : B.shape[1]], B, f"{robot.name} sample {s}, B")
        close(bc[:, B.shape[1] :], C, f"{robot.name} sample {s}, C")


@pytest.mark.parametrize(("source", "calls"), EXPECTED)
def test_explicit_form_uses_the_plan_when_hot(source, calls, monkeypatch):
    monkeypatch.setattr(batch, "PLAN_AFTER", 3)
    robot = armdyn.load(source)
    work = batch.work_of(robot)
    Q = configurations(robot, 6, 4)
    forms = [armdyn.explicit_form(robot, q) for q in Q]
    assert work.plan is not None and len(work.plan.velocities) == calls, "plan after 3 calls"
    for s, (q, one) in enumerate(zip(Q, forms)):
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(got, exp, f"{robot.name} call {s} (before/after the plan), {name}")
    monkeypatch.setattr(batch, "PIN_CHUNK", 4)
    Q = configurations(robot, 10, 5)
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "batch with the plan")


def test_batches_build_the_plan(monkeypatch):
    monkeypatch.setattr(batch, "PLAN_AFTER", 8)
    robot = armdyn.load("erd:ur5")
    armdyn.explicit_form(robot, configurations(robot, 7, 6))
    assert batch.work_of(robot).plan is None, "7 rows: no plan yet"
    Q = configurations(robot, 8, 7)
    form = armdyn.explicit_form(robot, Q)
    assert batch.work_of(robot).plan is not None, "8 rows build it"
    assert_matches_pinocchio(robot, form, Q, "first batch with the plan")


@pytest.mark.parametrize("source", [random_arm(n, seed=500 + n) for n in (3, 5)]
                         + ["erd:double_pendulum"], ids=["random3", "random5", "pendulum"])
def test_arms_without_spare_calls_get_no_plan(source):
    robot = armdyn.load(source)
    assert callplan.find_plan(robot.model) is None, f"{robot.name}: n − 1 calls are needed"


def test_prismatic_and_tilted_axes():
    from armdyn.model import robot_from_urdf

    robot = robot_from_urdf(SLIDER_URDF, source="slider_arm.urdf")
    plan = callplan.find_plan(robot.model)
    work = batch.work_of(robot)
    work.use_plan(plan)
    Q = configurations(robot, 5, 8)
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "slider arm, plan")
    for s, q in enumerate(Q):
        got = armdyn.explicit_form(robot, q)
        for name, a, e in zip("MBCG", (got.M, got.B, got.C, got.G), reference(robot, q)):
            close(a, e, f"slider arm single {s}, {name}")


def test_a_plan_that_misreads_the_zeros_is_refused(monkeypatch):
    monkeypatch.setattr(callplan, "ZERO", 0.05)  # real derivatives taken for zeros
    assert callplan.find_plan(armdyn.load("erd:ur5").model) is None, "check at 3 samples"


def test_too_many_joints_are_not_searched():
    big = armdyn.load(random_arm(callplan.MAX_JOINTS + 1, seed=1))
    assert callplan.find_plan(big.model) is None, f"{big.n} joints"


@pytest.mark.parametrize(("name", "calls"), [("ur3", 4), ("kinova", None), ("talos_arm", None),
                                             ("xarm7", None), ("finger_edu", None)])
def test_more_robots_plan_or_not_and_stay_exact(name, calls):
    robot = armdyn.load(f"erd:{name}")
    plan = callplan.find_plan(robot.model)
    got = None if plan is None else len(plan.velocities)
    assert got == calls, f"{name}: plan with {got} calls, expected {calls}"
    batch.work_of(robot).use_plan(plan)
    Q = configurations(robot, 6, 13)
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, f"{name} batch")
    for s, q in enumerate(Q[:3]):
        one = armdyn.explicit_form(robot, q)
        for term, a, e in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(a, e, f"{name} single {s}, {term}")
