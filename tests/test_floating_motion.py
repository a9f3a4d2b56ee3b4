"""Floating bases in motion: torques along trajectories, view's animations, regressor, opspace.

Every number is checked against Pinocchio called here directly (rnea, crba,
computeGeneralizedGravity, computeJointTorqueRegressor, computeFrameJacobian) or against
conservation laws of the free flight (energy; the centroidal momentum, whose linear part
gains m g t under gravity and whose angular part about the centre of mass stays put).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.bench.floating import pinocchio_loop, random_configurations
from armdyn.dynamics.simulate import energy, integrate, simulate
from armdyn.dynamics.trajectory_file import read_trajectory
from armdyn.identify.parameters import standard_parameters
from tests.helpers import assert_refused, run_armdyn


def _close(got, want, case: str, tol: float = 1e-10) -> None:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, f"{case}: shape {got.shape} != {want.shape}"
    scale = max(float(np.abs(want).max(initial=0.0)), 1e-300)
    err = float(np.abs(got - want).max(initial=0.0))
    assert err <= tol * scale, f"{case}: max error {err:.3g} > {tol:g} × {scale:.3g}"


@pytest.fixture(scope="module")
def solo():
    return armdyn.load("erd:solo12")


def _unit_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    quat = rng.normal(size=4)
    return np.concatenate(
        [rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat), rng.uniform(-1, 1, model.nq - 7)]
    )


def _write(path, table, header=None) -> None:
    head = "" if header is None else ",".join(header) + "\n"
    rows = "\n".join(",".join(f"{x:.17g}" for x in row) for row in table)
    path.write_text(head + rows + "\n")


def _rnea(model, Q, V, A) -> np.ndarray:
    data = model.createData()
    return np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, V, A)])


def test_torques_of_a_full_floating_trajectory_are_rnea(solo, tmp_path):
    model, rng = solo.model, np.random.default_rng(1)
    Q = np.array([_unit_q(model, rng) for _ in range(6)])
    V, A = rng.normal(size=(2, 6, model.nv))
    nq, nv = model.nq, model.nv
    header = [f"q{i}" for i in range(1, nq + 1)] + [f"qd{i}" for i in range(1, nv + 1)]
    header += [f"qdd{i}" for i in range(1, nv + 1)]
    table = np.hstack([Q, V, A])
    _write(tmp_path / "full.csv", table[:, ::-1], header[::-1])  # a header in any order
    out = tmp_path / "tau.csv"
    res = run_armdyn("torques", "erd:solo12", str(tmp_path / "full.csv"), "-o", str(out))
    assert res.returncode == 0, f"floating torques: {res.stderr}"
    assert "base floating" in res.stdout, f"states the base: {res.stdout}"
    got = np.loadtxt(out, delimiter=",", skiprows=1)
    assert got.shape == (6, 5 * nv), f"5 nv columns: {got.shape}"
    data = model.createData()
    _close(got[:, :nv], _rnea(model, Q, V, A), "floating τ = rnea")
    G = np.array([pin.computeGeneralizedGravity(model, data, q) for q in Q])
    _close(got[:, 4 * nv :], G, "floating G")
    MA = np.array([pin.crba(model, data, q) @ a for q, a in zip(Q, A)])
    _close(got[:, nv : 2 * nv], MA, "floating M q̈ = crba q̈")
    velocity = got[:, 2 * nv : 3 * nv] + got[:, 3 * nv : 4 * nv]
    _close(velocity, _rnea(model, Q, V, 0 * A) - G, "floating B[vv] + C[v²]")
    text = run_armdyn("torques", "erd:solo12", str(tmp_path / "full.csv")).stdout
    assert "base floating" in text and "base fx" in text and "HR_KFE" in text, text


def test_t_q_trajectories_are_differentiated_on_the_lie_group(solo, tmp_path):
    model, rng = solo.model, np.random.default_rng(2)
    q0, twist = _unit_q(model, rng), rng.normal(size=6)
    b, a = rng.normal(size=(2, model.nv - 6))
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.02, 24)])  # non-uniform steps [s]
    Q = []
    for ti in t:  # the base turns at a constant body twist; joints are quadratic in t
        q = pin.integrate(model, q0, np.concatenate([ti * twist, np.zeros(model.nv - 6)]))
        q[7:] = q0[7:] + b * ti + a * ti**2 / 2
        Q.append(q)
    Q = np.array(Q)
    _write(tmp_path / "tq.csv", np.column_stack([t, Q]))
    q, v, vdot = read_trajectory(tmp_path / "tq.csv", solo)
    want_v = np.hstack([np.tile(twist, (len(t), 1)), b + np.outer(t, a)])
    want_a = np.hstack([np.zeros((len(t), 6)), np.tile(a, (len(t), 1))])
    _close(q, Q, "t, q: positions as read", 0.0)
    _close(v, want_v, "t, q: v (constant body twist, linear joint rates)", 1e-9)
    _close(vdot, want_a, "t, q: v̇", 1e-7)
    assert np.all(np.isfinite(v)), "finite"
    out = tmp_path / "tau.npy"
    res = run_armdyn("torques", "erd:solo12", str(tmp_path / "tq.csv"), "-o", str(out))
    assert res.returncode == 0, res.stderr
    _close(np.load(out)[:, : model.nv], _rnea(model, Q, want_v, want_a), "t, q: τ = rnea", 1e-7)


def test_bad_floating_trajectories_are_one_line_exit_2(solo, tmp_path):
    rng = np.random.default_rng(3)
    Q = np.array([_unit_q(solo.model, rng) for _ in range(4)])
    _write(tmp_path / "short.csv", np.hstack([Q, np.zeros((4, 18))]))  # no accelerations
    refused = run_armdyn("torques", "erd:solo12", str(tmp_path / "short.csv"))
    assert_refused(
        refused,
        "37 columns",
        "55 (q, qd, qdd)",
        "20 (t, q)",
        "nq = 19",
        "nv = 18",
        "quaternion x, y, z, w",
        case="floating column count",
    )
    Q[2, 3:7] *= 1.001
    _write(tmp_path / "quat.csv", np.column_stack([np.arange(4.0), Q]))
    refused = run_armdyn("torques", "erd:solo12", str(tmp_path / "quat.csv"))
    assert_refused(refused, "sample 3", "quaternion", "norm 1.001", case="floating quaternion")
    Q[2, 3:7] /= 1.001
    Q[1, 3:7] *= 1 + 5e-7  # within 1e-6: allowed
    _write(tmp_path / "ok.csv", np.column_stack([np.arange(4.0), Q]))
    ok = run_armdyn("torques", "erd:solo12", str(tmp_path / "ok.csv"))
    assert ok.returncode == 0, f"quaternion within 1e-6: {ok.stderr}"


def _centroidal(model, Q, V) -> np.ndarray:
    data = model.createData()
    return np.array([pin.computeCentroidalMomentum(model, data, q, v).vector for q, v in zip(Q, V)])


def test_free_flight_conserves_energy_and_momentum(solo):
    model, rng = solo.model, np.random.default_rng(4)
    q0, v0 = _unit_q(model, rng), rng.normal(size=model.nv)
    traj = integrate(solo, q0, v0, duration=1.0, dt=1 / 240)
    assert traj.q.shape == (241, model.nq) and traj.qd.shape == (241, model.nv), "shapes"
    norms = np.linalg.norm(traj.q[:, 3:7], axis=1)
    assert np.abs(norms - 1.0).max() < 1e-12, f"quaternion norm: {np.abs(norms - 1).max():.3g}"
    kin, pot = energy(solo, traj.q, traj.qd)
    total = kin + pot
    drift = np.abs(total - total[0]).max() / kin.max()
    assert drift < 1e-7, f"free flight under gravity: energy drift {drift:.3g}"
    h = _centroidal(model, traj.q, traj.qd)
    mass = sum(inertia.mass for inertia in model.inertias)
    gained = mass * np.outer(traj.t, model.gravity.linear)  # m g t [N·s]
    rk4 = 1e-6  # RK4's truncation at dt = 1/240 s over 1 s (measured about 1e-7)
    _close(h[:, :3], h[0, :3] + gained, "linear momentum gains m g t", rk4)
    _close(h[:, 3:], np.tile(h[0, 3:], (len(h), 1)), "angular momentum about the CoM", rk4)
    weightless = armdyn.load("erd:solo12", gravity=(0.0, 0.0, 0.0))
    still = integrate(weightless, q0, v0, duration=0.5, dt=1 / 240)
    h = _centroidal(weightless.model, still.q, still.qd)
    _close(h, np.tile(h[0], (len(h), 1)), "gravity-free: momentum conserved", rk4)
    kin = energy(weightless, still.q, still.qd)[0]
    assert np.abs(kin - kin[0]).max() < 1e-7 * kin[0], "gravity-free: kinetic energy conserved"


def test_rk4_on_the_group_is_fourth_order(solo):
    rng = np.random.default_rng(5)
    q0, v0 = _unit_q(solo.model, rng), rng.normal(size=solo.n)
    drifts = []
    for dt in (1 / 100, 1 / 200):
        traj = integrate(solo, q0, v0, duration=0.5, dt=dt, method="aba")
        total = np.add(*energy(solo, traj.q, traj.qd))
        drifts.append(np.abs(total - total[0]).max())
    assert drifts[0] / drifts[1] > 10, f"halving dt: drift {drifts[0]:.3g} → {drifts[1]:.3g}"


def test_motions_of_a_floating_robot(solo):
    q0 = np.r_[0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0, np.full(12, 0.3)]
    fall = simulate(solo, "free-fall", q0, duration=0.5)
    assert fall.method == "aba", "floating: aba by default"
    com = [pin.centerOfMass(solo.model, solo.model.createData(), q) for q in fall.q]
    drop = com[0][2] - com[-1][2]
    _close(drop, 0.5 * 9.81 * 0.5**2, "free fall: the centre of mass drops g t²/2", 1e-9)
    hold = simulate(solo, "hold", q0, duration=0.5)
    _close(hold.q, np.tile(q0, (len(hold.q), 1)), "hold: τ = G keeps q0", 1e-9)
    sweep = simulate(solo, "sweep", q0, duration=1.2)
    _close(sweep.q[:, :7], np.tile(q0[:7], (len(sweep.q), 1)), "sweep: the base stays", 0.0)
    want = _rnea(solo.model, sweep.q, sweep.qd, np.gradient(sweep.qd, sweep.t, axis=0))
    assert np.abs(sweep.tau - want).max() < 1e-2 * np.abs(want).max(), "sweep: τ = rnea"
    explicit = simulate(solo, "free-fall", q0, duration=0.1, method="explicit")
    aba = simulate(solo, "free-fall", q0, duration=0.1, method="aba")
    _close(explicit.q, aba.q, "explicit form and aba agree", 1e-9)


@pytest.mark.parametrize("motion", ["free-fall", "sweep", "hold"])
def test_view_animates_a_floating_robot(motion, tmp_path):
    page = tmp_path / f"{motion}.html"
    res = run_armdyn(
        "view", "erd:solo12", "--html", str(page), "--animate", motion, "--duration", "0.5"
    )
    assert res.returncode == 0 and page.is_file(), f"view {motion}: {res.stderr[-500:]}"
    assert "base floating" in res.stdout, f"view {motion} states the base: {res.stdout}"


def test_regressor_of_a_floating_robot_is_pinocchios(solo):
    model, rng = solo.model, np.random.default_rng(6)
    q, v, a = _unit_q(model, rng), *rng.normal(size=(2, model.nv))
    args = [",".join(f"{x:.17g}" for x in x_) for x_ in (q, v, a)]
    res = run_armdyn(
        "regressor",
        "erd:solo12",
        "--q",
        args[0],
        "--qd",
        args[1],
        "--qdd",
        args[2],
        "--friction",
        "viscous",
        "--json",
    )
    assert res.returncode == 0, f"regressor floating: {res.stderr}"
    data = json.loads(res.stdout)
    assert (data["base"], data["nq"], data["nv"]) == ("floating", 19, 18), "json base"
    Y = np.array(data["Y"])
    rigid = pin.computeJointTorqueRegressor(model, model.createData(), q, v, a)
    _close(Y[:, : rigid.shape[1]], rigid, "floating Y = computeJointTorqueRegressor", 0.0)
    names = data["parameters"]
    drives = [x for x in names if x.startswith("Fv")]
    assert drives == [f"Fv{i}" for i in range(2, 14)], f"no drive parameter for the root: {drives}"
    assert names[:10] == ["M1", "MX1", "MY1", "MZ1", "XX1", "XY1", "YY1", "XZ1", "YZ1", "ZZ1"]
    pi = standard_parameters(solo, friction="viscous")
    _close(Y @ pi, pin.rnea(model, model.createData(), q, v, a), "Y π = rnea")
    _close(Y[6:, len(rigid[0]) :], np.diag(v[6:]), "viscous columns: q̇ of the joints", 0.0)
    text = run_armdyn(
        "regressor", "erd:solo12", "--q", args[0], "--qd", args[1], "--qdd", args[2]
    ).stdout
    assert "base floating, nq = 19, nv = 18" in text, text[:300]
    refused = run_armdyn("regressor", "erd:solo12", "--q", args[0], "--qd", "0,0", "--qdd", args[2])
    assert_refused(refused, "18 are required", "floating base", "twist", case="short --qd")


def test_opspace_of_a_floating_robot_is_pinocchios(solo):
    model, rng = solo.model, np.random.default_rng(7)
    q, v = _unit_q(model, rng), rng.normal(size=model.nv)
    res = run_armdyn(
        "opspace",
        "erd:solo12",
        "--q",
        ",".join(f"{x:.17g}" for x in q),
        "--qd",
        ",".join(f"{x:.17g}" for x in v),
        "--frame",
        "FL_FOOT",
        "--task",
        "position",
        "--json",
    )
    assert res.returncode == 0, f"opspace floating: {res.stderr}"
    data = json.loads(res.stdout)
    assert (data["base"], data["nv"]) == ("floating", 18), "json base"
    pdata = model.createData()
    fid = model.getFrameId("FL_FOOT")
    J = pin.computeFrameJacobian(model, pdata, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    M = pin.crba(model, pdata, q)
    M = np.triu(M) + np.triu(M, 1).T
    Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    _close(data["J"], J, "floating J (nv columns)", 1e-12)
    _close(data["Lambda"], Lambda, "floating Λ = (J M⁻¹ Jᵀ)⁻¹", 1e-9)
    G = pin.computeGeneralizedGravity(model, pdata, q)
    Jbar = np.linalg.solve(M, J.T) @ Lambda
    _close(data["p"], Jbar.T @ G, "floating p = J̄ᵀ G", 1e-9)
    text = run_armdyn("opspace", "erd:solo12", "--q", ",".join(f"{x:.17g}" for x in q)).stdout
    assert "base floating, nq = 19, nv = 18" in text, text[:300]


def test_talos_bench_loop_gives_the_explicit_form():
    robot = armdyn.load("erd:talos")
    Q = random_configurations(robot, 2)
    norms = np.linalg.norm(Q[:, 3:7], axis=1)
    assert np.abs(norms - 1).max() < 1e-15, "unit quaternions"
    form = armdyn.explicit_form(robot, Q)
    for s, (M, B, C, G) in enumerate(pinocchio_loop(robot, Q)()):
        for term, got, want in zip(
            "MBCG", (form.M[s], form.B[s], form.C[s], form.G[s]), (M, B, C, G)
        ):
            _close(got, want, f"talos row {s} {term}", 1e-12)
    data = robot.model.createData()
    v = np.random.default_rng(8).normal(size=robot.n)
    want = pin.rnea(robot.model, data, Q[0], v, np.zeros(robot.n))
    B, C, G = pinocchio_loop(robot, Q[:1])()[0][1:]
    j, k = np.triu_indices(robot.n, 1)
    _close(B @ (v[j] * v[k]) + C @ (v * v) + G, want, "loop's B[vv] + C[v²] + G = rnea")
