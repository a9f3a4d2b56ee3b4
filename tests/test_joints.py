"""robot/joints.py: which joints have one axis, and the axis, against Pinocchio's own motion."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armdyn.robot.joints import ONE_AXIS, joint_axis, kind

TILTED = np.array([1.0, 2.0, 2.0])  # norm 3


@pytest.mark.parametrize(
    ("joint", "revolute", "index"),
    [
        (pin.JointModelRX(), True, 0),
        (pin.JointModelRY(), True, 1),
        (pin.JointModelRZ(), True, 2),
        (pin.JointModelPX(), False, 0),
        (pin.JointModelPY(), False, 1),
        (pin.JointModelPZ(), False, 2),
        (pin.JointModelRevoluteUnaligned(*TILTED), True, None),
        (pin.JointModelPrismaticUnaligned(*TILTED), False, None),
    ],
    ids=lambda x: kind(x) if hasattr(x, "shortname") else repr(x),
)
def test_the_axis_is_the_one_pinocchio_moves_along(joint, revolute, index):
    model = pin.Model()
    model.addJoint(0, joint, pin.SE3.Identity(), "j")
    for given in (joint, model.joints[1]):  # the concrete joint and the model's variant
        found = joint_axis(given)
        assert found is not None and kind(given) in ONE_AXIS, f"{kind(joint)}: one axis"
        assert found[0] is revolute and found[2] == index, f"{kind(joint)}: kind and index"
    motion = pin.Data(model)
    pin.computeJointJacobians(model, motion, np.zeros(model.nq))
    jacobian = pin.getJointJacobian(model, motion, 1, pin.ReferenceFrame.LOCAL)
    column = np.asarray(jacobian).reshape(6, -1)[:, 0]
    moved = column[3:] if revolute else column[:3]  # angular for revolute, linear for prismatic
    np.testing.assert_allclose(found[1], moved, atol=1e-15, err_msg=f"{kind(joint)}: axis")
    assert abs(np.linalg.norm(found[1]) - 1.0) <= 1e-15, f"{kind(joint)}: unit axis"


@pytest.mark.parametrize(
    "joint",
    [pin.JointModelRUBZ(), pin.JointModelFreeFlyer(), pin.JointModelSpherical()],
    ids=kind,
)
def test_other_joints_have_no_single_axis(joint):
    assert joint_axis(joint) is None and kind(joint) not in ONE_AXIS, kind(joint)
