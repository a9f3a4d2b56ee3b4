"""Base parameters (armdyn.identify.base): their number, their combinations, Y_base β = Y π.

Counts are the known ones (UR5: 36 rigid, 54 with viscous, Coulomb and offset friction;
Panda's 7-joint arm: 43; a planar 3R arm with gravity in its plane: 3 per link); the
identity Y_base β = Y π is checked at samples the base parameters were not found from,
with Y from Pinocchio's computeJointTorqueRegressor called here.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.identify.base import (
    BaseParameters,
    MissingDependencyError,
    base_parameters,
    combination,
)
from armdyn.identify.regressor import regressor
from tests.helpers import REPO

LOCK = {"panda_finger_joint1": None, "panda_finger_joint2": None}
FRICTION = "viscous,coulomb,offset"
STANFORD = str(REPO / "urdf" / "stanford.toml")


@pytest.fixture(scope="module")
def ur5():
    return armdyn.load("erd:ur5")


@pytest.fixture(scope="module")
def panda_arm():
    return armdyn.load("erd:panda", lock=LOCK)


@pytest.mark.parametrize(
    ("case", "friction", "count"),
    [("UR5 rigid", (), 36), ("UR5 with viscous, Coulomb and offset friction", FRICTION, 54)],
)
def test_ur5_has_36_rigid_base_parameters_and_54_with_friction(ur5, case, friction, count):
    base = base_parameters(ur5, friction)
    assert len(base.names) == count, f"{case}: {len(base.names)} base parameters"
    assert base.matrix.shape == (count, len(base.standard)), f"{case}: K is r × p"


def test_the_panda_arm_has_43_rigid_base_parameters(panda_arm):
    assert panda_arm.n == 7, "panda with both fingers locked: 7 joints"
    assert len(base_parameters(panda_arm).names) == 43, "panda arm: 43 base parameters"


def fresh_samples(robot, count, seed):
    rng = np.random.default_rng(seed)
    lower, upper = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    q = rng.uniform(np.maximum(lower, -3.0), np.minimum(upper, 3.0), (count, robot.n))
    return q, 2.0 * rng.normal(size=(count, robot.n)), 3.0 * rng.normal(size=(count, robot.n))


@pytest.mark.parametrize(
    "case", ["UR5", "UR5 with friction and armature", "panda arm", "stanford (prismatic joint)"]
)
def test_y_base_times_beta_is_y_times_pi_at_fresh_samples(ur5, panda_arm, case):
    robot = {"panda arm": panda_arm, "stanford (prismatic joint)": armdyn.load(STANFORD)}.get(
        case, ur5
    )
    friction, armature = (FRICTION, True) if "friction" in case else ((), False)
    base = base_parameters(robot, friction, armature)
    q, qd, qdd = fresh_samples(robot, 40, seed=11)
    Y = regressor(robot, q, qd, qdd, friction, armature).Y
    model, data = robot.model, robot.model.createData()
    rigid = np.vstack(
        [pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k]) for k in range(40)]
    )
    np.testing.assert_array_equal(Y[:, : rigid.shape[1]], rigid, err_msg=f"{case}: Y's rigid part")
    rng = np.random.default_rng(12)
    for trial, pi in enumerate(rng.normal(size=(3, Y.shape[1]))):
        tau = Y @ pi
        got = Y[:, list(base.independent)] @ (base.matrix @ pi)
        assert np.abs(got - tau).max() <= 1e-10 * np.abs(tau).max(), f"{case}: π #{trial}"
    assert np.allclose(
        base.columns(Y) @ base.values(pi), Y @ pi, rtol=0, atol=1e-9 * np.abs(Y @ pi).max()
    )


def test_a_planar_arm_regroups_the_outer_masses_into_each_link(ur5):
    robot = armdyn.load()  # 3R in the x–y plane, gravity (0, −9.81, 0): 3 per link
    base = base_parameters(robot)
    L1, L2 = (link.L for link in robot.arm.links[:2])
    assert (L1, L2) == (1.0, 0.8), "the default arm's link lengths"
    assert base.names == ("MX1R", "MY1", "ZZ1R", "MX2R", "MY2", "ZZ2R", "MX3", "MY3", "ZZ3"), (
        "Khalil's base parameters of a planar 3R arm"
    )
    text = dict(zip(base.names, base.combinations))
    assert text["ZZ1R"] == "ZZ1 + M2 + M3", "ZZ1R = ZZ1 + L1² (M2 + M3)"
    assert text["MX1R"] == "MX1 + M2 + M3", "MX1R = MX1 + L1 (M2 + M3)"
    assert text["ZZ2R"] == "ZZ2 + 0.64 M3", "ZZ2R = ZZ2 + L2² M3"
    assert text["MX2R"] == "MX2 + 0.8 M3", "MX2R = MX2 + L2 M3"
    assert text["ZZ3"] == "ZZ3", "nothing regroups into the last link"
    K = dict(zip(base.names, base.matrix))
    column = base.standard.index
    assert K["ZZ2R"][column("M3")] == pytest.approx(L2**2, abs=1e-12), "K entry of L2² M3"


def test_armature_of_the_first_joint_regroups_into_zz1(ur5):
    base = base_parameters(armdyn.load(), "viscous", armature=True)
    text = dict(zip(base.names, base.combinations))
    assert len(base.names) == 14, "planar 3R with Ia and Fv: 9 + Ia2, Ia3 + 3 Fv"
    assert text["ZZ1R"] == "ZZ1 + M2 + M3 + Ia1", "Ia1's column is ZZ1's (q̈1 on row 1)"
    assert {"Ia2", "Ia3", "Fv1", "Fv2", "Fv3"} <= set(base.names), "the other drives stay"


def test_combinations_round_exact_coefficients_and_drop_zeros():
    names = ("ZZ2", "MX3", "M3", "MY3", "ZZ3", "XX3")
    row = np.array([1.0, 0.42500000000000004, -0.180625, 1e-13, -1.0, 0.7071067811865476])
    assert combination(row, names, 0) == "ZZ2 + 0.425 MX3 - 0.180625 M3 - ZZ3 + 0.707106781187 XX3"


def test_base_parameters_are_frozen_and_checked(ur5):
    base = base_parameters(armdyn.load())
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.names = ()
    np.testing.assert_array_equal(base.matrix[:, list(base.independent)], np.eye(9))
    with pytest.raises(ValueError, match="identity"):
        BaseParameters(
            base.names, base.combinations, 2 * base.matrix, base.independent, base.standard
        )
    with pytest.raises(ValueError, match="matrix"):
        BaseParameters(
            base.names, base.combinations, base.matrix[:, :5], base.independent, base.standard
        )


def test_without_scipy_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.linalg", None)
    with pytest.raises(MissingDependencyError) as caught:
        base_parameters(armdyn.load())
    assert str(caught.value) == (
        "base parameters need scipy, which is not installed; "
        'install it with pip install "armdyn[identify]"'
    ), "one line naming scipy and the extra"
    assert isinstance(caught.value, armdyn.ArmdynError), "an ArmdynError (exit 2 on the CLI)"
