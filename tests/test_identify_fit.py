"""Identification (armdyn.identify.fit and ``armdyn identify``): exact recovery, noise, CLI.

The measured torques are made here, independently of the code under test: pinocchio.rnea
on a perturbed erd:ur5 (masses, centres of mass and inertias changed, kept physical) along
a smooth multi-sine trajectory, plus viscous, Coulomb and offset friction computed here.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import armdyn
import armdyn.cli
from armdyn.errors import ArmdynError, ConfigurationError
from armdyn.identify.base import base_parameters
from armdyn.identify.data import Data, DataError
from armdyn.identify.fit import Identification, identify

FRICTION = ("viscous", "coulomb", "offset")
KEYS = [
    "robot",
    "samples",
    "locked",
    "parameters",
    "base",
    "condition",
    "nrmse_fit",
    "nrmse_nominal",
    "method",
]
FV, FC, FO = 0.3, 0.8, -0.2  # friction of joint j: FV (j + 1), FC (j + 1), FO (j + 1)


@pytest.fixture(scope="module")
def ur5():
    return armdyn.load("erd:ur5")


def _motion(model: pin.Model, rate: float, seconds: float, noise: float = 0.0, seed: int = 3):
    """Return t, q, qd, qdd, tau of a multi-sine motion of the perturbed model."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    rng = np.random.default_rng(seed)
    n = model.nv
    q, qd, qdd = (np.zeros((t.size, n)) for _ in range(3))
    for j in range(n):
        for k in range(1, 6):
            a, w, phase = 0.6 * rng.normal() / k, 2 * np.pi * 0.1 * k, rng.uniform(0, 2 * np.pi)
            q[:, j] += a * np.sin(w * t + phase)
            qd[:, j] += a * w * np.cos(w * t + phase)
            qdd[:, j] -= a * w * w * np.sin(w * t + phase)
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(t.size)])
    scale = np.arange(1, n + 1)
    tau += FV * scale * qd + FC * scale * np.sign(qd) + FO * scale
    tau += noise * rng.standard_normal(tau.shape)
    return t, q, qd, qdd, tau


@pytest.fixture(scope="module")
def truth(ur5, perturbed):
    model, pi = perturbed(ur5.model, (FV, FC, FO))
    return model, pi, base_parameters(ur5, FRICTION).values(pi)


@pytest.fixture(scope="module")
def motion(truth):
    return _motion(truth[0], rate=250.0, seconds=16.0)


def _data(ur5, t, q, qd, qdd, tau, rates=True):
    joints = ur5.joint_names
    return Data("test", joints, (), t, q, qd if rates else None, qdd if rates else None, tau)


def test_rates_given_recover_the_true_base_parameters_exactly(ur5, truth, motion):
    result = identify(ur5, _data(ur5, *motion), validate=0.25)
    assert isinstance(result, Identification) and len(result.base) == 54
    assert max(result.nrmse_fit) <= 1e-6
    assert min(result.nrmse_nominal) > 1e-3
    values = np.array([b["value"] for b in result.base])
    np.testing.assert_allclose(values, truth[2], rtol=1e-6, atol=1e-7)
    assert result.samples == round(motion[0].size * 0.75)


def test_t_q_tau_alone_at_1_khz_are_filtered_and_fit_within_two_percent(ur5, truth):
    motion = _motion(truth[0], rate=1000.0, seconds=12.0)
    result = identify(ur5, _data(ur5, *motion, rates=False), validate=0.25)
    assert max(result.nrmse_fit) <= 0.02
    assert result.samples < motion[0].size * 0.75  # the filter's edges left out


def test_wls_recovers_the_same_parameters(ur5, truth, motion):
    result = identify(ur5, _data(ur5, *motion), method="wls")
    values = np.array([b["value"] for b in result.base])
    np.testing.assert_allclose(values, truth[2], rtol=1e-5, atol=1e-6)
    assert result.method == "wls"


def test_noise_grows_sigma_and_the_truth_lies_within_three_sigma(ur5, truth):
    spreads = []
    for noise in (0.05, 0.5):
        t, q, qd, qdd, tau = _motion(truth[0], rate=200.0, seconds=16.0, noise=noise)
        result = identify(ur5, _data(ur5, t, q, qd, qdd, tau))
        values = np.array([b["value"] for b in result.base])
        std = np.array([b["std_percent"] for b in result.base]) / 100 * np.abs(values)
        assert np.all(np.abs(values - truth[2]) <= 3 * std)
        spreads.append(np.median([b["std_percent"] for b in result.base]))
    assert 5 < spreads[1] / spreads[0] < 20


def test_unknown_methods_and_bad_fractions_are_refused(ur5, motion):
    data = _data(ur5, *motion)
    with pytest.raises(ConfigurationError, match="'lsq' is not a method; ols, wls, consistent"):
        identify(ur5, data, method="lsq")
    with pytest.raises(ConfigurationError, match="validate 1.5"):
        identify(ur5, data, validate=1.5)


def test_fewer_samples_than_base_parameters_are_refused(ur5, motion):
    t, q, qd, qdd, tau = (a[:8] for a in motion)
    with pytest.raises(DataError, match="8 samples give 48 equations; the 54 base"):
        identify(ur5, _data(ur5, t, q, qd, qdd, tau))


def _write_csv(path, t, q, qd, qdd, tau, names=None):
    n = q.shape[1]
    labels = names or [str(j + 1) for j in range(n)]
    sep = "_" if names else ""
    header = ["t"] + [f"{k}{sep}{x}" for k in ("q", "qd", "qdd", "tau") for x in labels]
    table = np.column_stack([t, q, qd, qdd, tau])
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


def test_the_command_prints_designs_json_keys(ur5, truth, tmp_path, capsys):
    t, q, qd, qdd, tau = _motion(truth[0], rate=100.0, seconds=16.0)
    path = _write_csv(tmp_path / "m.csv", t, q, qd, qdd, tau)
    assert armdyn.cli.main(["identify", "erd:ur5", str(path), "--validate", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert list(out) == KEYS and len(out["base"]) == 54 and out["locked"] == []
    assert list(out["base"][0]) == ["name", "combination", "value", "std_percent"]
    assert max(out["nrmse_fit"]) <= 1e-6 and out["method"] == "ols"


def test_a_joint_left_out_is_locked_and_the_text_report_says_so(ur5, truth, tmp_path, capsys):
    locked = pin.buildReducedModel(truth[0], [6], pin.neutral(truth[0]))
    t, q, qd, qdd, tau = _motion(locked, rate=100.0, seconds=16.0)
    names = list(ur5.joint_names[:5])
    path = _write_csv(tmp_path / "m.csv", t, q, qd, qdd, tau, names=names)
    assert armdyn.cli.main(["identify", "erd:ur5", str(path), "--friction", "none"]) == 1 - 1
    text = capsys.readouterr().out
    assert "locked at 0 (not in DATA): wrist_3_joint" in text
    assert "condition number of the base regressor" in text and "NRMSE" in text


def test_the_command_refuses_bad_data_in_one_line(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,q1,tau1\n0,1,nan\n", encoding="utf-8")
    assert armdyn.cli.main(["identify", "erd:ur5", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("armdyn: error: ") and "bad.csv: row 2" in err and "\n" not in err
    assert issubclass(DataError, ArmdynError)


def test_a_joint_that_never_moves_makes_the_fit_ill_conditioned_and_named(ur5, truth, capsys):
    t, q, qd, qdd, tau = _motion(truth[0], rate=100.0, seconds=16.0)
    q[:, 5] = qd[:, 5] = qdd[:, 5] = 0.0
    data = truth[0].createData()
    tau = np.array([pin.rnea(truth[0], data, q[k], qd[k], qdd[k]) for k in range(t.size)])
    tau += FV * qd + FC * np.sign(qd) + FO
    result = identify(ur5, _data(ur5, t, q, qd, qdd, tau))
    assert result.ill_conditioned
    assert result.as_dict()["base"][-2]["std_percent"] is None  # Fc6: never excited
    assert {"Fv6", "Fc6"} <= set(result.worst(3))


def test_the_command_validates_with_a_second_npz_motion(ur5, truth, tmp_path, capsys):
    paths = []
    for seed in (3, 4):
        t, q, qd, qdd, tau = _motion(truth[0], rate=100.0, seconds=16.0, seed=seed)
        paths.append(tmp_path / f"m{seed}.npz")
        np.savez(paths[-1], t=t, q=q, qd=qd, qdd=qdd, tau=tau)
    argv = ["identify", "erd:ur5", str(paths[0]), "--validate-with", str(paths[1]), "--json"]
    assert armdyn.cli.main([*argv, "--method", "wls"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 1600 and max(out["nrmse_fit"]) <= 1e-6 and out["method"] == "wls"


def _three_link_motion(moving: tuple[float, float, float], count: int = 300):
    """Return t, q, qd, qdd, tau of urdf/three_link.urdf: joint j a sine of moving[j] rad/s.

    Torques from pinocchio.rnea plus viscous 0.3, Coulomb 0.5 and offset 0.1 friction on
    every joint; a joint of frequency 0 stays at 0.
    """
    model = armdyn.load("urdf/three_link.urdf").model
    t = np.arange(count) / 50.0
    w = np.array(moving)
    q, qd, qdd = np.sin(np.outer(t, w)), np.cos(np.outer(t, w)) * w, -np.sin(np.outer(t, w)) * w**2
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(count)])
    return t, q, qd, qdd, tau + 0.3 * qd + 0.5 * np.sign(qd) + 0.1


def _base_regressor(out: dict, q, qd, qdd) -> np.ndarray:
    """Return Y_b built here: Pinocchio's regressor, friction columns, the JSON's names."""
    model = armdyn.load("urdf/three_link.urdf").model
    data, n = model.createData(), model.nv
    rows = []
    for k in range(q.shape[0]):
        rigid = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
        drive = np.zeros((n, 3 * n))
        for j in range(n):
            drive[j, 3 * j : 3 * j + 3] = qd[k, j], np.sign(qd[k, j]), 1.0
        rows.append(np.hstack([rigid, drive]))
    Y = np.vstack(rows)
    names = out["parameters"]
    assert names[10 * n :] == [f"{k}{j}" for j in range(1, n + 1) for k in ("Fv", "Fc", "Fo")]
    columns = [names.index(b["name"].removesuffix("R")) for b in out["base"]]
    return Y[:, columns]


def test_an_ill_conditioned_fit_says_so_in_text_and_json_naming_the_worst(tmp_path):
    from tests.helpers import run_armdyn

    for case, moving in (("joint 3 still", (1.1, 1.7, 0.0)), ("all moving", (1.1, 1.7, 2.3))):
        t, q, qd, qdd, tau = _three_link_motion(moving)
        path = tmp_path / "m.npz"
        np.savez(path, t=t, q=q, qd=qd, qdd=qdd, tau=tau)
        argv = ("identify", "urdf/three_link.urdf", str(path), "--quiet")
        text, out = run_armdyn(*argv).stdout, json.loads(run_armdyn(*argv, "--json").stdout)
        base = {b["name"]: b for b in out["base"]}
        if case == "all moving":
            expected = float(np.linalg.cond(_base_regressor(out, q, qd, qdd)))
            assert out["condition"] == pytest.approx(expected, rel=1e-6), case
            assert out["condition"] < 1e5 and "ill-conditioned" not in text, case
            assert all(b["std_percent"] is not None for b in out["base"]), case
            continue
        # qd3 = 0: the columns of Fv3 and Fc3 are zero, the base regressor singular
        assert out["condition"] is None, f"{case}: {out['condition']}"
        assert "condition number of the base regressor: infinite (singular)" in text, case
        line = next(x for x in text.splitlines() if x.startswith("ill-conditioned"))
        assert line.endswith("worst determined: Fv3, Fc3, MX3"), f"{case}: {line}"
        assert base["Fv3"]["std_percent"] is None and base["Fc3"]["std_percent"] is None, case
        rows = {x.split()[0]: x.split() for x in text.splitlines() if x[:3] in ("Fv3", "Fc3")}
        assert rows["Fv3"][2] == "-" and rows["Fc3"][2] == "-", f"{case}: σ % of {rows}"
        # the next worst: the largest inflation |y_k| sqrt((YᵀY)⁻¹_kk) of the rest, here
        Y = _base_regressor(out, q, qd, qdd)
        rest = [k for k, b in enumerate(out["base"]) if b["name"] not in ("Fv3", "Fc3")]
        Yr = Y[:, rest]
        inflation = np.linalg.norm(Yr, axis=0) * np.sqrt(np.diag(np.linalg.inv(Yr.T @ Yr)))
        assert out["base"][rest[int(np.argmax(inflation))]]["name"] == "MX3", case
        # what the data does determine is still right: the friction of joints 1 and 2
        for name, true in (("Fv1", 0.3), ("Fc2", 0.5), ("Fo3", 0.1)):
            assert base[name]["value"] == pytest.approx(true, rel=1e-9), f"{case}: {name}"


@pytest.mark.parametrize("method", ["ols", "wls"])
def test_the_fit_from_small_factors_equals_lstsq_of_the_whole_regressor(method):
    # 300 samples: the R-factors are accumulated over several blocks of rows
    t, q, qd, qdd, tau = _three_link_motion((1.1, 1.7, 2.3))
    tau = tau + 0.01 * np.random.default_rng(5).standard_normal(tau.shape) * [1, 2, 3]
    robot = armdyn.load("urdf/three_link.urdf")
    data = Data("noisy", robot.joint_names, (), t, q, qd, qdd, tau)
    result = identify(robot, data, method=method)
    out = result.as_dict()
    Y, b = _base_regressor(out, q, qd, qdd), tau.reshape(-1)  # rows sample by sample
    count, n, r = t.size, 3, Y.shape[1]
    w = np.ones(n * count)
    beta = np.linalg.lstsq(Y, b, rcond=None)[0]
    if method == "wls":  # joint j's rows weighted by 1 / σ_j, σ_j² its OLS residual variance
        residual = (b - Y @ beta).reshape(count, n)
        w = np.tile(1 / np.sqrt(np.sum(residual**2, axis=0) / (count - 1)), count)
        beta = np.linalg.lstsq(Y * w[:, None], b * w, rcond=None)[0]
    variance = np.sum((w * (b - Y @ beta)) ** 2) / (count * n - r)
    Yw = Y * w[:, None]
    std = np.sqrt(variance * np.diag(np.linalg.inv(Yw.T @ Yw)))
    values = np.array([x["value"] for x in out["base"]])
    np.testing.assert_allclose(values, beta, rtol=1e-9, atol=1e-12, err_msg=f"{method}: β")
    percent = np.array([x["std_percent"] for x in out["base"]])
    np.testing.assert_allclose(percent, 100 * std / np.abs(beta), rtol=1e-7, err_msg=method)
    assert out["condition"] == pytest.approx(np.linalg.cond(Y), rel=1e-8), f"{method}: cond"
