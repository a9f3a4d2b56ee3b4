"""Pinocchio's ∂M/∂q and the Christoffel symbols with the third term's sign flipped."""

from __future__ import annotations

import numpy as np
import pytest

import armdyn
from armdyn.check.flipped import flipped_christoffel, mass_derivatives
from armdyn.dynamics.form import christoffel_from_bc
from armdyn.robot.params import random_arm


@pytest.mark.parametrize("robot", [random_arm(3, 2), random_arm(5, 4), "erd:ur5"])
def test_mass_derivatives_give_pinocchios_christoffel_symbols(robot):
    """b_ijk from the derivatives equals the engine's B and C; the flipped one differs by
    ∂m_jk/∂q_i, checked against central differences of pin.crba."""
    import pinocchio as pin

    robot = armdyn.load(robot)
    q = np.random.default_rng(3).uniform(-1.5, 1.5, (4, robot.n))
    dM = mass_derivatives(robot, q)
    form = armdyn.explicit_form(robot, q)
    b = 0.5 * (dM + dM.transpose(0, 1, 3, 2) - dM.transpose(0, 3, 1, 2))
    assert np.allclose(b, christoffel_from_bc(form.B, form.C), rtol=0, atol=1e-12), (
        f"{robot.name}: Christoffel symbols from mass_derivatives"
    )
    h, data = 1e-6, robot.model.createData()
    for s, qs in enumerate(q):
        for k in range(robot.n):
            e = np.eye(robot.n)[k] * h
            plus = pin.crba(robot.model, data, qs + e).copy()
            minus = pin.crba(robot.model, data, qs - e).copy()
            fd = np.triu(plus - minus) / (2 * h)
            assert np.allclose(np.triu(dM[s, :, :, k]), fd, rtol=0, atol=1e-7), (
                f"{robot.name}: ∂M/∂q{k + 1} at sample {s}"
            )
    B, C = flipped_christoffel(dM)
    dmjk_dqi = dM.transpose(0, 3, 1, 2)
    assert np.allclose(christoffel_from_bc(B, C), b + dmjk_dqi, rtol=0, atol=1e-12), (
        f"{robot.name}: flipped symbols = b + ∂m_jk/∂q_i"
    )
