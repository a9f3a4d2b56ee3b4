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


def _perturbed(model: pin.Model) -> tuple[pin.Model, np.ndarray]:
    """Return a copy of the model with other (physical) inertias, and its π with friction."""
    rng = np.random.default_rng(7)
    model = pin.Model(model)
    pi = []
    for i in range(1, model.njoints):
        old = model.inertias[i]
        mass = old.mass * rng.uniform(1.1, 1.4)
        lever = old.lever + rng.uniform(-0.02, 0.02, 3)
        rotational = old.inertia * rng.uniform(1.1, 1.5) + rng.uniform(0.001, 0.01) * np.eye(3)
        model.inertias[i] = pin.Inertia(mass, lever, rotational)
        pi.append(model.inertias[i].toDynamicParameters())
    for j in range(model.nv):
        pi.append(np.array([FV, FC, FO]) * (j + 1))
    return model, np.concatenate(pi)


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
def truth(ur5):
    model, pi = _perturbed(ur5.model)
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
