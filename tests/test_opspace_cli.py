"""``armdyn opspace``: the JSON keys, the text, the singular refusal and bad input.

The JSON values are checked against Pinocchio called here (crba, computeFrameJacobian).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

import armdyn
from tests.helpers import assert_refused, close, run_armdyn

KEYS = {
    "robot", "frame", "task", "q", "qd", "gravity", "damping",
    "J", "Jdot_qd", "Lambda", "Jbar", "N", "mu", "p",
}  # fmt: skip
UR5_Q = "0.1,-1.2,1.4,-0.3,0.8,0.2"


def numbers(text):
    return np.array([float(x) for x in text.split(",")])


def test_json_has_exactly_the_keys_and_full_precision():
    res = run_armdyn("opspace", "erd:ur5", "--q", UR5_Q, "--qd", "0.5,0,0,0,0,0", "--json")
    assert res.returncode == 0, f"opspace --json: {res.stderr}"
    data = json.loads(res.stdout)
    assert set(data) == KEYS, f"opspace --json keys: {sorted(data)}"
    assert (data["frame"], data["task"], data["damping"]) == ("tool0", "pose", 0.0), "defaults"
    robot = armdyn.load("erd:ur5")
    q = numbers(UR5_Q)
    model = robot.model
    d = model.createData()
    J = pin.computeFrameJacobian(model, d, q, model.getFrameId("tool0"), pin.LOCAL_WORLD_ALIGNED)
    close(data["J"], J, "opspace --json: J", rtol=1e-14)
    M = pin.crba(model, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    close(data["Lambda"], np.linalg.inv(J @ np.linalg.solve(M, J.T)), "json Lambda", rtol=1e-8)
    assert data["gravity"] == [0.0, 0.0, -9.81], "opspace --json: gravity"


def test_text_names_frame_task_and_condition_number():
    res = run_armdyn("opspace", "urdf/three_link.toml", "--q", "0.1,0.2,0.3")
    assert res.returncode == 0, f"opspace text: {res.stderr}"
    for needle in ("frame: tip", "task: xy", "condition number of J M⁻¹ Jᵀ", "Lambda", "mu"):
        assert needle in res.stdout, f"opspace text: {needle!r} missing"


def test_singular_ur5_exits_2_suggesting_damping_and_damping_computes():
    res = run_armdyn("opspace", "erd:ur5", "--q", "0,0,0,0,0,0")
    assert_refused(res, "singular", "q = (0, 0, 0, 0, 0, 0)", "--damping", case="singular ur5")
    res = run_armdyn("opspace", "erd:ur5", "--q", "0,0,0,0,0,0", "--damping", "0.1", "--json")
    assert res.returncode == 0, f"damped ur5: {res.stderr}"
    data = json.loads(res.stdout)
    robot = armdyn.load("erd:ur5")
    model, q = robot.model, np.zeros(6)
    d = model.createData()
    J = pin.computeFrameJacobian(model, d, q, model.getFrameId("tool0"), pin.LOCAL_WORLD_ALIGNED)
    M = pin.crba(model, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    damped = np.linalg.inv(J @ np.linalg.solve(M, J.T) + 0.01 * np.eye(6))
    close(data["Lambda"], damped, "damped ur5: Lambda = (J M⁻¹ Jᵀ + λ² I)⁻¹", rtol=1e-8)
    assert data["damping"] == 0.1, "damped ur5: damping in the output"


def test_bad_input_exits_2_with_one_line():
    cases = {
        "negative damping": (["--damping", "-1"], "damping -1.0 is not allowed"),
        "unknown task": (["--task", "posture"], "allowed: xy, xyphi, position, pose"),
        "xyphi spatial": (["--task", "xyphi"], "planar parameter files only"),
        "unknown frame": (["--frame", "tool1"], "did you mean 'tool0'?"),
        "short qd": (["--qd", "1,2"], "--qd '1,2' has 2 values; 6 are required"),
    }
    for case, (extra, needle) in cases.items():
        res = run_armdyn("opspace", "erd:ur5", "--q", UR5_Q, *extra)
        assert_refused(res, needle, case=case)


def test_a_task_the_frame_can_never_follow_is_named_not_damped():
    out = run_armdyn("opspace", "urdf/three_link.toml", "--q", "0.1,0.2,0.3", "--task", "pose")
    assert_refused(
        out, "at most 3 of the task's 6 directions", "a task of at most 3 rows", case="pose"
    )
    assert "--damping" not in out.stderr, "damping would not help: the rank is 3 everywhere"
