"""The evaluation paths of armdyn.engine.batch (Pinocchio with buffers, chunks, switching)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from test_fast import assert_matches_pinocchio, close, reference

import armdyn
from armdyn.engine import batch, fast
from armdyn.params import random_arm

ROBOTS = [pytest.param("erd:ur5", id="ur5"), pytest.param("erd:panda", id="panda"),
          pytest.param("erd:double_pendulum", id="double_pendulum")]
ROBOTS += [pytest.param(random_arm(n, seed=400 + n), id=f"random{n}") for n in range(1, 7)]


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))


def configurations(robot, count, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, (count, robot.n))


@pytest.mark.parametrize("gravity", [None, (1.5, -4.0, 8.0)], ids=["default", "override"])
@pytest.mark.parametrize("source", ROBOTS)
def test_pinocchio_path_equals_plain_calls(source, gravity, monkeypatch):
    monkeypatch.setattr(batch, "PIN_CHUNK", 7)  # 20 rows: chunks of 7, 7 and 6
    robot = armdyn.load(source, gravity=gravity)
    assert batch.work_of(robot).closed is None, f"{robot.name}: Pinocchio path"
    Q = configurations(robot, 20, 1)
    form = armdyn.explicit_form(robot, Q)
    assert_matches_pinocchio(robot, form, Q, f"{robot.name} batch, gravity {robot.gravity}")
    for s, q in enumerate(Q[:3]):
        one = armdyn.explicit_form(robot, q)
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(got, exp, f"{robot.name} single {s}, {name}")


def test_mass_matrix_mirrored_when_pinocchio_fills_only_the_upper_triangle():
    robot = armdyn.load("erd:ur5")
    work = batch.work_of(robot)
    work.mirror = True  # what a Pinocchio whose crba leaves the lower triangle gets
    Q = configurations(robot, 3, 12)
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "mirrored batch")
    one = armdyn.explicit_form(robot, Q[0])
    close(one.M, reference(robot, Q[0])[0], "mirrored single M")


def test_results_do_not_share_buffers():
    robot = armdyn.load("erd:ur5")
    Q = configurations(robot, 2, 2)
    a, b = armdyn.explicit_form(robot, Q[0]), armdyn.explicit_form(robot, Q[1])
    for name in "MBCG":
        assert not np.shares_memory(getattr(a, name), getattr(b, name)), f"{name} reused"
    q = Q[0].copy()
    form = armdyn.explicit_form(robot, q)
    q[:] = 0.0
    assert np.array_equal(form.q, Q[0]), "the result keeps its own copy of q"


def test_work_buffers_go_with_their_robot():
    import gc
    import weakref

    works = []
    for seed in range(5):
        robot = armdyn.load(random_arm(3, seed=seed))
        armdyn.explicit_form(robot, np.zeros(3))
        works.append(weakref.ref(batch.work_of(robot)))
    del robot
    gc.collect()
    alive = [k for k, ref in enumerate(works) if ref() is not None]
    assert not alive, f"buffers of dropped robots {alive} are still alive"


def test_closed_form_batch_in_several_chunks(monkeypatch):
    monkeypatch.setattr(batch, "TEMP_BYTES", 1)  # the smallest chunk: 256 rows
    robot = armdyn.load(random_arm(3, seed=5))
    batch.work_of(robot).closed = fast.closed_form(robot, build=True)
    Q = configurations(robot, 600, 3)
    form = armdyn.explicit_form(robot, Q)
    pick = [0, 255, 256, 511, 512, 599]
    got = armdyn.ExplicitForm(Q[pick], form.M[pick], form.B[pick], form.C[pick],
                              form.G[pick], form.gravity)
    assert_matches_pinocchio(robot, got, Q[pick], "chunk edges")


def test_hot_single_calls_and_big_batches_switch_to_the_closed_form(monkeypatch):
    monkeypatch.setattr(batch, "HOT_SINGLE_CALLS", 3)
    monkeypatch.setattr(batch, "BATCH_BUILD_N", 50)
    hot = armdyn.load(random_arm(2, seed=6))
    Q = configurations(hot, 5, 4)
    forms = [armdyn.explicit_form(hot, q) for q in Q]
    assert batch.work_of(hot).closed is not None, "closed form after 3 single calls"
    for s, (q, one) in enumerate(zip(Q, forms)):
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(hot, q)):
            close(got, exp, f"hot arm, call {s} (before/after the switch), {name}")
    big = armdyn.load(random_arm(2, seed=7))
    armdyn.explicit_form(big, configurations(big, 49, 5))
    assert batch.work_of(big).closed is None, "49 rows stay on Pinocchio"
    Q = configurations(big, 50, 6)
    form = armdyn.explicit_form(big, Q)
    assert batch.work_of(big).closed is not None, "50 rows build the closed form"
    assert_matches_pinocchio(big, form, Q[:10], "big batch")
    one_robot = armdyn.load("erd:ur5")
    armdyn.explicit_form(one_robot, configurations(one_robot, 60, 7))
    assert batch.work_of(one_robot).closed is None, "URDF robots stay on Pinocchio"


def _peak_beyond_output(robot, N):
    Q = configurations(robot, N, 8)
    tracemalloc.start()
    form = armdyn.explicit_form(robot, Q)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out = sum(getattr(form, name).nbytes for name in ("q", "M", "B", "C", "G"))
    return peak - out, out


def test_temporaries_are_bounded_by_the_chunks(monkeypatch):
    robot = armdyn.load(random_arm(3, seed=9))
    batch.work_of(robot).closed = fast.closed_form(robot, build=True)
    extra, out = _peak_beyond_output(robot, 300_000)
    assert extra <= 40 * 2**20, f"closed form: {extra / 2**20:.1f} MiB beyond {out / 2**20:.0f}"
    monkeypatch.setattr(batch, "PIN_CHUNK", 512)
    extra, out = _peak_beyond_output(armdyn.load("erd:ur5"), 3000)
    chunk = 512 * 6 ** 3 * 8
    assert extra <= 2 * chunk + 2**20, f"Pinocchio path: {extra} B beyond the output"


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


def test_prismatic_first_joint_and_tilted_axes():
    from armdyn.model import robot_from_urdf

    robot = robot_from_urdf(SLIDER_URDF, source="slider_arm.urdf", gravity=(0.5, -2.0, -9.0))
    Q = configurations(robot, 6, 11)
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "slider arm batch")
    for s, q in enumerate(Q[:3]):
        one = armdyn.explicit_form(robot, q)
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(got, exp, f"slider arm single {s}, {name}")
