"""The physically consistent fit (``identify(..., method="consistent")``) and the result's extras.

The measured torques are made here, independently of the code under test: pinocchio.rnea
on a perturbed erd:ur5 (masses, centres of mass and inertias changed, kept physical) along
a multi-sine motion, plus viscous, Coulomb and offset friction computed here. Physical
consistency is checked here from the parameters alone: m > 0, the inertia about the centre
of mass positive definite, the triangle inequalities.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.identify.base import MissingDependencyError, base_parameters
from armdyn.identify.consistent import SolverError
from armdyn.identify.data import Data
from armdyn.identify.fit import Series, identify
from armdyn.identify.parameters import standard_parameters

FRICTION = ("viscous", "coulomb", "offset")


@pytest.fixture(scope="module")
def ur5():
    return armdyn.load("erd:ur5")


def motion(model, friction, rate=125.0, seconds=8.0, amplitude=0.6, noise=0.0, seed=3):
    """Return t, q, qd, qdd, tau of a multi-sine motion of the model, friction added."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    rng = np.random.default_rng(seed)
    n = model.nv
    q, qd, qdd = (np.zeros((t.size, n)) for _ in range(3))
    for j in range(n):
        for k in range(1, 6):
            a, w, phase = amplitude * rng.normal() / k, 2 * np.pi * 0.1 * k, rng.uniform(0, 7)
            q[:, j] += a * np.sin(w * t + phase)
            qd[:, j] += a * w * np.cos(w * t + phase)
            qdd[:, j] -= a * w * w * np.sin(w * t + phase)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(t.size)])
    fv, fc, fo = (np.arange(1, n + 1) * f for f in friction)
    tau += fv * qd + fc * np.sign(qd) + fo + noise * rng.standard_normal(tau.shape)
    return t, q, qd, qdd, tau


def as_data(robot, t, q, qd, qdd, tau, source="test"):
    return Data(source, robot.joint_names, (), t, q, qd, qdd, tau)


def unphysical(pi: np.ndarray, bodies: int) -> list[str]:
    """Return why each body of π is not physically consistent (empty: all are)."""
    why = []
    for b in range(bodies):
        m, hx, hy, hz, xx, xy, yy, xz, yz, zz = pi[10 * b : 10 * b + 10]
        if m <= 0:
            why.append(f"body {b + 1}: mass {m}")
            continue
        c = np.array([hx, hy, hz]) / m
        about_origin = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        about_com = about_origin - m * (c @ c * np.eye(3) - np.outer(c, c))
        e = np.linalg.eigvalsh(about_com)
        if e[0] <= 0:
            why.append(f"body {b + 1}: inertia about the COM has eigenvalue {e[0]}")
        elif e[0] + e[1] < e[2]:
            why.append(f"body {b + 1}: triangle inequality {e}")
    return why


def rigid_and_friction_regressor(model, q, qd, qdd):
    """Return Y (count·n, 10 bodies + 3 n) from Pinocchio's regressor and friction columns."""
    data, n = model.createData(), model.nv
    rows = []
    for k in range(q.shape[0]):
        rigid = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
        drive = np.zeros((n, 3 * n))
        for j in range(n):
            drive[j, 3 * j : 3 * j + 3] = (qd[k, j], np.sign(qd[k, j]), 1.0)
        rows.append(np.hstack([rigid, drive]))
    return np.vstack(rows)


@pytest.fixture(scope="module")
def exact(ur5, perturbed):
    model, pi = perturbed(ur5.model, (0.3, 0.8, -0.2))
    samples = motion(model, (0.3, 0.8, -0.2))
    result = identify(ur5, as_data(ur5, *samples), method="consistent", validate=0.25)
    return pi, samples, result


def test_consistent_recovers_the_true_base_parameters_of_a_physical_robot(ur5, exact):
    pi, samples, result = exact
    truth = base_parameters(ur5, FRICTION).values(pi)
    values = np.array([b["value"] for b in result.base])
    assert result.method == "consistent" and len(result.base) == 54, "consistent: 54 base"
    assert max(result.nrmse_fit) <= 1e-6, f"validation NRMSE {max(result.nrmse_fit)}"
    assert min(result.nrmse_nominal) > 1e-3, "the nominal model is off"
    np.testing.assert_allclose(values, truth, rtol=2e-6, atol=1e-8, err_msg="β = K π_true")
    assert unphysical(result.values, 6) == [], "every body of π̂ physical"
    assert np.all(result.values[60:][0::3] >= 0) and np.all(result.values[60:][1::3] >= 0)


def test_consistent_stays_physical_where_ols_is_not_and_keeps_friction_nonnegative(ur5, perturbed):
    model, _ = perturbed(ur5.model, (0.0, 0.0, 0.0))
    samples = motion(model, (0.0, 0.0, 0.0), rate=100.0, seconds=3.0, amplitude=0.1, noise=2.0)
    data = as_data(ur5, *samples)
    ols = identify(ur5, data)
    fit = identify(ur5, data, method="consistent")
    assert unphysical(ols.values, 6), "ols: some body unphysical on poor, noisy data"
    friction = ols.values[60:].reshape(6, 3)[:, :2]
    assert np.any(friction < 0), "ols: some Fv or Fc negative when the truth is 0"
    assert unphysical(fit.values, 6) == [], "consistent: every body physical"
    friction = fit.values[60:].reshape(6, 3)[:, :2]
    assert np.all(friction >= -1e-9), f"consistent: Fv, Fc ≥ 0: {friction}"
    K = base_parameters(ur5, FRICTION).matrix
    np.testing.assert_allclose(
        [b["value"] for b in fit.base], K @ fit.values, rtol=1e-12, atol=1e-12, err_msg="β = K π̂"
    )


def test_an_ill_conditioned_fit_still_returns_and_keeps_what_the_data_never_sees(ur5, perturbed):
    model, pi = perturbed(ur5.model, (0.3, 0.8, -0.2))
    t, q, qd, qdd, _ = motion(model, (0.0, 0.0, 0.0), rate=100.0, seconds=4.0)
    q[:, 5] = qd[:, 5] = qdd[:, 5] = 0.0  # the last joint never moves
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(t.size)])
    tau += (
        np.array([0.3, 0.8, -0.2])
        @ np.array([qd, np.sign(qd), np.ones_like(qd)]).transpose(1, 0, 2)
        * np.arange(1, 7)
    )
    result = identify(ur5, as_data(ur5, t, q, qd, qdd, tau), method="consistent")
    assert result.ill_conditioned, "joint 6 never moves: ill-conditioned"
    assert unphysical(result.values, 6) == [], "ill-conditioned: every body physical"
    fv6, fc6 = result.values[60 + 15 : 60 + 17]
    # the robot's own 0, to the interior-point solver's precision (true: 1.8 and 4.8)
    assert abs(fv6) < 1e-3 and abs(fc6) < 1e-3, f"Fv6, Fc6 never seen stay at 0: {fv6}, {fc6}"
    assert max(result.nrmse_fit) < 1e-4, f"the torques are still fitted: {result.nrmse_fit}"


def test_ols_values_reproduce_the_fitted_base_parameters(ur5, exact):
    _, (t, q, qd, qdd, tau), _ = exact
    noisy = tau + 0.3 * np.random.default_rng(1).standard_normal(tau.shape)
    result = identify(ur5, as_data(ur5, t, q, qd, qdd, noisy))
    base = base_parameters(ur5, FRICTION)
    beta = np.array([b["value"] for b in result.base])
    Y = rigid_and_friction_regressor(ur5.model, q[::10], qd[::10], qdd[::10])
    Yb = Y[:, list(base.independent)]
    scale = np.max(np.abs(Yb @ beta))
    np.testing.assert_allclose(Y @ result.values, Yb @ beta, atol=1e-9 * scale, err_msg="Yπ=Ybβ")
    assert np.allclose(result.nominal, standard_parameters(ur5, FRICTION))
    assert result.model_robot is ur5 or result.model_robot.name == ur5.name, "model_robot"


def test_series_cover_the_fit_then_the_validation(ur5, exact):
    _, (t, q, qd, qdd, tau), result = exact
    series = result.series
    assert isinstance(series, Series) and series.measured.shape == tau.shape, "validate: all"
    assert series.validation_start == result.samples == 750, "validate: start"
    np.testing.assert_array_equal(series.t, t, err_msg="validate: t")
    np.testing.assert_array_equal(series.measured, tau, err_msg="validate: measured is τ")
    np.testing.assert_allclose(series.fitted, tau, atol=1e-6 * np.abs(tau).max())
    first, second = (
        as_data(ur5, t[:300], q[:300], qd[:300], qdd[:300], tau[:300]),
        as_data(ur5, t[300:600], q[300:600], qd[300:600], qdd[300:600], tau[300:600], "second"),
    )
    other = identify(ur5, first, validate_with=second)
    s = other.series
    assert s.measured.shape == (600, 6) and s.validation_start == 300, "validate_with: shape"
    assert np.all(np.diff(s.t) > 0) and s.t[300] == pytest.approx(t[299] + t[1]), "shifted t"
    plain = identify(ur5, first).series
    assert plain.validation_start is None and plain.measured.shape == (300, 6), "no validation"


def test_the_identified_robot_has_the_consistent_inertias(ur5, exact):
    _, (t, q, qd, qdd, _), result = exact
    model = result.robot.model
    data = model.createData()
    Y = rigid_and_friction_regressor(ur5.model, q[:20], qd[:20], qdd[:20])
    rigid = Y[:, :60] @ result.values[:60]
    rnea = np.concatenate([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(20)])
    np.testing.assert_allclose(rnea, rigid, atol=1e-9 * np.abs(rigid).max(), err_msg="rnea")


def test_progress_is_reported_at_each_stage(ur5, exact):
    _, (t, q, qd, qdd, tau), _ = exact
    messages = []
    identify(
        ur5,
        as_data(ur5, t[:200], q[:200], qd[:200], qdd[:200], tau[:200]),
        progress=messages.append,
    )
    assert any("regressor" in m for m in messages) and any("fitting" in m for m in messages)


def test_missing_cvxpy_and_a_failed_solver_are_errors_that_say_so(ur5, exact, monkeypatch):
    _, (t, q, qd, qdd, tau), _ = exact
    data = as_data(ur5, t[:200], q[:200], qd[:200], qdd[:200], tau[:200])
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(MissingDependencyError, match=r'cvxpy.*pip install "armdyn\[identify\]"'):
        identify(ur5, data, method="consistent")
    monkeypatch.undo()
    import cvxpy

    monkeypatch.setattr(cvxpy, "installed_solvers", lambda: [])
    with pytest.raises(SolverError, match="solver status 'no solver'"):
        identify(ur5, data, method="consistent")


def test_scs_alone_gives_the_same_physical_fit(ur5, exact, monkeypatch):
    import cvxpy

    pi, samples, _ = exact
    monkeypatch.setattr(cvxpy, "installed_solvers", lambda: ["SCS"])
    result = identify(ur5, as_data(ur5, *samples), method="consistent", validate=0.25)
    truth = base_parameters(ur5, FRICTION).values(pi)
    values = np.array([b["value"] for b in result.base])
    np.testing.assert_allclose(values, truth, rtol=1e-5, atol=1e-7, err_msg="SCS: β = K π_true")
    assert unphysical(result.values, 6) == [], "SCS: every body physical"


def test_on_measured_torques_the_masses_the_data_hardly_see_stay_near_the_urdfs():
    """The TX40's measured torques (notebooks/data): the fit as good as ols, masses plausible."""
    from tests.helpers import REPO

    data = REPO / "notebooks" / "data"
    args = (data / "staubli_tx40.urdf", data / "tx40_excitation.csv")
    ols = identify(*args, armature=True, validate=0.3)
    fit = identify(*args, armature=True, validate=0.3, method="consistent")
    assert unphysical(fit.values, 6) == [], "TX40: every body physical"
    assert max(np.array(fit.nrmse_fit) / np.array(ols.nrmse_fit)) <= 1.02, (
        f"TX40: held-out NRMSE {fit.nrmse_fit} within 2 % of ols {ols.nrmse_fit}"
    )
    masses, nominal = fit.values[0:60:10], fit.nominal[0:60:10]
    assert abs(masses[0] - nominal[0]) <= 1e-4 * nominal[0], (
        f"TX40: body 1's mass {masses[0]} (no torque depends on it) stays {nominal[0]}"
    )
    ratio = masses / nominal
    assert np.all((ratio > 0.5) & (ratio < 2.0)), f"TX40: masses {masses} near the URDF's {nominal}"
