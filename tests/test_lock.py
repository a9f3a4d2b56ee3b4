"""--lock NAME[=VALUE]: joints fixed through Pinocchio's reduced model, consistent with the
full model at the locked values and with the URDF whose joints are made fixed."""

from __future__ import annotations

import json

import numpy as np
import pytest

import armdyn
from armdyn.errors import ModelError
from armdyn.robot.build import robot_from_urdf
from armdyn.robot.lock import lock_joints
from armdyn.robot.params import random_arm
from tests.helpers import run_armdyn

CASES = [  # robot, {joint: value or None}
    ("erd:panda", {"panda_finger_joint1": None, "panda_finger_joint2": 0.02}),
    ("erd:ur5", {"shoulder_pan_joint": 0.3, "wrist_3_joint": -1.1}),
    (random_arm(4, 3), {"joint2": 0.7}),
    (random_arm(1 + 5, 9), {"joint1": -0.4, "joint6": None}),
]


@pytest.mark.parametrize("robot, lock", CASES, ids=["panda", "ur5", "random4", "random6"])
def test_locked_robot_is_the_full_one_with_those_joints_still(robot, lock):
    """M, G, B, C of the free joints equal the full model's at the locked values."""
    full = armdyn.load(robot)
    locked = armdyn.load(robot, lock=lock)
    names = list(full.joint_names)
    free = [i for i, name in enumerate(names) if name not in lock]
    assert list(locked.joint_names) == [names[i] for i in free], f"{full.name}: joint order"
    assert np.array_equal(locked.gravity, full.gravity), f"{full.name}: gravity"
    rng = np.random.default_rng(5)
    q = rng.uniform(-1.0, 1.0, (6, full.n))
    for name, value in lock.items():
        i = names.index(name)
        lo, hi = full.model.lowerPositionLimit[i], full.model.upperPositionLimit[i]
        q[:, i] = min(max(0.0, lo), hi) if value is None else value
    a, b = armdyn.explicit_form(locked, q[:, free]), armdyn.explicit_form(full, q)
    pair_index = {p: c for c, p in enumerate(b.pairs)}
    free_pairs = [pair_index[(free[j], free[k])] for j, k in a.pairs]
    tol = 1e-12
    for term, mine, theirs in (
        ("M", a.M, b.M[:, free][:, :, free]),
        ("G", a.G, b.G[:, free]),
        ("C", a.C, b.C[:, free][:, :, free]),
        ("B", a.B, b.B[:, free][:, :, free_pairs]),
    ):
        scale = max(1.0, float(np.abs(theirs).max()))
        err = float(np.abs(mine - theirs).max())
        assert err <= tol * scale, f"{full.name} locked {lock}: {term} error {err:.2e}"
    again = robot_from_urdf(locked.urdf, source="fixed.urdf", gravity=full.gravity.tolist())
    c = armdyn.explicit_form(again, q[:, free])
    for term in "MBCG":
        err = float(np.abs(getattr(c, term) - getattr(a, term)).max())
        assert err <= 1e-12, f"{full.name}: the fixed-joint URDF gives {term} off by {err:.2e}"


def test_lock_errors_name_the_joint_and_the_allowed_ones():
    ur5 = armdyn.load("erd:ur5")
    with pytest.raises(ModelError) as info:
        lock_joints(ur5, {"shoulder_pan": 0.0})
    assert (
        "--lock shoulder_pan: no such joint (did you mean 'shoulder_pan_joint'?); "
        "joints: shoulder_pan_joint," in str(info.value)
    ), f"unknown joint: {info.value}"
    arm = armdyn.load(random_arm(2, 1))
    with pytest.raises(ModelError, match="at least one must stay free"):
        lock_joints(arm, {"joint1": 0.0, "joint2": 0.0})


def test_lock_on_the_command_line():
    out = run_armdyn(
        "explicit",
        "erd:panda",
        "--q",
        "0,0,0,-1,0,1,0",
        "--lock",
        "panda_finger_joint1",
        "--lock",
        "panda_finger_joint2=0.02",
        "--json",
    )
    assert out.returncode == 0, f"panda locked: {out.stderr}"
    data = json.loads(out.stdout)
    assert data["joints"] == [f"panda_joint{i}" for i in range(1, 8)], "panda: joints"
    assert len(data["M"]) == 7 and len(data["B"][0]) == 21, "panda locked: 7 joints"
    for args, message in (
        (["--lock", "=1"], "--lock '=1': no joint name; NAME or NAME=VALUE is allowed"),
        (["--lock", "joint1=x"], "--lock joint1= 'x': 'x' is not a number"),
        (["--lock", "joint1", "--lock", "joint1"], "--lock joint1: given twice"),
        (["--lock", "joint9"], "--lock joint9: no such joint"),
    ):
        bad = run_armdyn("explicit", "--q", "0,0", *args)
        assert bad.returncode == 2 and message in bad.stderr, f"{args}: {bad.stderr}"
        assert "Traceback" not in bad.stderr, f"{args}: traceback"
    text = run_armdyn("check", "--lock", "joint3=0.2", "--samples", "3")
    assert text.returncode == 0, f"check with --lock: {text.stdout}{text.stderr}"
    assert "locked joint3 = 0.2), n = 2" in text.stdout, f"check names the lock:\n{text.stdout}"
