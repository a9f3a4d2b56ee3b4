"""``armdyn identify`` outputs: -o FILE.urdf|.json|.toml, --plot, progress, refusals.

The measured torques are made here with pinocchio.rnea on a perturbed erd:ur5 (kept
physical) along a multi-sine motion; the URDF written by a consistent fit is checked with
``armdyn explicit`` against Pinocchio's crba and gravity of that true model (exact data
determine the base parameters, hence M and G).
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from tests.helpers import run_armdyn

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
Q = np.array([0.3, -1.1, 0.7, 0.2, -0.4, 0.9])


def perturbed(model: pin.Model) -> pin.Model:
    rng = np.random.default_rng(5)
    model = pin.Model(model)
    for i in range(1, model.njoints):
        old = model.inertias[i]
        model.inertias[i] = pin.Inertia(
            old.mass * rng.uniform(1.1, 1.3),
            old.lever + rng.uniform(-0.01, 0.01, 3),
            old.inertia * rng.uniform(1.1, 1.3) + 0.002 * np.eye(3),
        )
    return model


def write_motion(model: pin.Model, path, names=None):
    """Write t, q, qd, qdd, tau of a multi-sine motion of ``model`` (50 Hz, 8 s) as CSV."""
    t = np.arange(0.0, 8.0, 0.02)
    rng = np.random.default_rng(3)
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
    labels = [f"_{x}" for x in names] if names else [str(j + 1) for j in range(n)]
    header = ["t"] + [f"{k}{x}" for k in ("q", "qd", "qdd", "tau") for x in labels]
    table = np.column_stack([t, q, qd, qdd, tau])
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


@pytest.fixture(scope="module")
def motion_csv(tmp_path_factory):
    """A CSV of the perturbed UR5's motion, no friction."""
    model = perturbed(armdyn.load("erd:ur5").model)
    return write_motion(model, tmp_path_factory.mktemp("identify") / "motion.csv")


def identify(*args):
    return run_armdyn("identify", "erd:ur5", *map(str, args), "--friction", "none")


@pytest.fixture(scope="module")
def consistent(motion_csv, tmp_path_factory):
    """One consistent fit of the motion written as URDF and a plot (with progress)."""
    out = tmp_path_factory.mktemp("consistent")
    run = identify(
        motion_csv, "--method", "consistent", "-o", out / "ur5.urdf", "--plot", out / "fit.png"
    )
    return out, run


def test_consistent_urdf_loads_in_explicit_and_matches_the_truth(consistent):
    """M and G depend on the base parameters only, which exact data determine."""
    out, run = consistent
    assert run.returncode == 0, f"consistent: {run.stderr}"
    assert f"wrote {out / 'ur5.urdf'}" in run.stdout, "consistent: text names the file"
    assert "method: consistent" in run.stdout, "consistent: the text report"
    truth = perturbed(armdyn.load("erd:ur5").model)
    data = truth.createData()
    q = ",".join(map(repr, Q.tolist()))
    shown = run_armdyn("explicit", out / "ur5.urdf", "--q", q, "--engine", "pinocchio", "--json")
    assert shown.returncode == 0, f"explicit of the written URDF: {shown.stderr}"
    got = json.loads(shown.stdout)
    M = pin.crba(truth, data, Q)
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.computeGeneralizedGravity(truth, data, Q)
    for key, want in (("M", M), ("G", G)):
        have = np.array(got[key], dtype=float)
        assert np.allclose(have, want, rtol=0, atol=1e-6 * np.abs(want).max()), (
            f"consistent: {key} of the written URDF vs the true model"
        )
    direct = pin.buildModelFromXML((out / "ur5.urdf").read_text())
    for i in range(1, direct.njoints):
        inertia = direct.inertias[i]
        moments = np.linalg.eigvalsh(inertia.inertia)
        assert inertia.mass > 0 and moments[0] > 0, f"consistent: body {i} physical"
        assert moments[0] + moments[1] >= moments[2], f"consistent: body {i} triangle"


def test_plot_is_a_png(consistent):
    out, _ = consistent
    data = (out / "fit.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, "--plot: a PNG"


def test_progress_on_stderr(consistent):
    _, run = consistent
    lines = run.stderr.strip().splitlines()
    assert len(lines) >= 3, f"progress: {run.stderr}"
    assert all(line.startswith("armdyn: ") for line in lines), f"progress: {run.stderr}"
    assert any("regressor" in line for line in lines), f"progress: {run.stderr}"


def test_json_and_toml_outputs(motion_csv, tmp_path):
    for suffix in ("json", "toml"):
        run = identify(motion_csv, "-o", tmp_path / f"r.{suffix}", "--json", "--quiet")
        assert run.returncode == 0, f"-o .{suffix}: {run.stderr}"
        assert run.stderr == "", f"--quiet: {run.stderr}"
    printed = json.loads(run.stdout)
    written = json.loads((tmp_path / "r.json").read_text())
    assert list(written) == [*KEYS, "values", "nominal"], "-o .json: keys"
    assert {k: written[k] for k in KEYS} == printed, "-o .json: the --json object"
    assert list(written["values"]) == written["parameters"], "-o .json: values by name"
    nominal = armdyn.load("erd:ur5").model.inertias[3].toDynamicParameters()
    assert np.allclose([written["nominal"]["M3"], written["nominal"]["ZZ3"]], nominal[[0, 9]]), (
        "-o .json: nominal values"
    )
    toml = tomllib.loads((tmp_path / "r.toml").read_text(encoding="utf-8"))

    def without_none(x):
        if isinstance(x, dict):
            return {k: without_none(v) for k, v in x.items() if v is not None}
        if isinstance(x, list):
            return [without_none(v) for v in x]
        return x

    assert toml == without_none(written), "-o .toml: the JSON file's keys and values"


@pytest.mark.parametrize(
    "args, message",
    [
        (["-o", "r.yaml"], ".urdf, .toml, .json"),
        (["-o", "missing/r.urdf"], "does not exist"),
        (["--plot", "fit.svg"], ".png"),
        (["--plot", "missing/fit.png"], "does not exist"),
    ],
)
def test_outputs_are_checked_before_the_fit(args, message, tmp_path):
    args = [str(tmp_path / a) if "." in a and a != "-o" else a for a in args]
    run = identify(tmp_path / "no-such-data.csv", *args)
    assert run.returncode == 2, f"{args}: exit {run.returncode}"
    err = run.stderr.strip()
    assert err.startswith("armdyn: error: ") and "\n" not in err, f"{args}: {err}"
    assert message in err and "no-such-data" not in err, f"{args}: {err}"
    assert list(tmp_path.iterdir()) == [], f"{args}: nothing written"


def test_a_joint_left_out_is_written_moving_and_reproduced_with_the_lock(tmp_path):
    truth = perturbed(armdyn.load("erd:ur5").model)
    locked = pin.buildReducedModel(truth, [6], pin.neutral(truth))
    joints = list(armdyn.load("erd:ur5").joint_names[:5])
    path = write_motion(locked, tmp_path / "m.csv", names=joints)
    run = identify(path, "--method", "consistent", "-o", tmp_path / "ur5.urdf", "--quiet")
    assert run.returncode == 0, f"locked: {run.stderr}"
    assert "locked at 0 (not in DATA): wrist_3_joint" in run.stdout, "locked: report"
    text = (tmp_path / "ur5.urdf").read_text()
    assert pin.buildModelFromXML(text).nv == 6, "locked: the file keeps wrist_3_joint moving"
    q = ",".join(map(repr, Q[:5].tolist()))
    shown = run_armdyn(
        "explicit", tmp_path / "ur5.urdf", "--lock", "wrist_3_joint", "--q", q, "--json"
    )
    assert shown.returncode == 0, f"locked: explicit --lock: {shown.stderr}"
    data = locked.createData()
    M = pin.crba(locked, data, Q[:5])
    M = np.triu(M) + np.triu(M, 1).T
    have = np.array(json.loads(shown.stdout)["M"], dtype=float)
    assert np.allclose(have, M, rtol=0, atol=1e-6 * np.abs(M).max()), "locked: M vs the truth"


def test_an_unphysical_fit_is_not_written_as_urdf(motion_csv, tmp_path):
    """OLS's π (the nearest the nominal with the fitted base parameters) is not physical here."""
    run = identify(motion_csv, "-o", tmp_path / "ur5.urdf", "--quiet")
    assert run.returncode == 2, f"ols -o .urdf: exit {run.returncode} {run.stderr}"
    err = run.stderr.strip()
    assert err.startswith("armdyn: error: ") and "\n" not in err, f"ols -o .urdf: {err}"
    assert "body " in err and "--method consistent" in err, f"ols -o .urdf: {err}"
    assert list(tmp_path.iterdir()) == [], "ols -o .urdf: nothing written"


def test_lock_numbers_the_data_after_the_locked_joints(tmp_path):
    locked = armdyn.load("erd:ur5", lock={"elbow_joint": 1.0})
    path = write_motion(perturbed(locked.model), tmp_path / "locked.csv")
    out = run_armdyn("identify", "erd:ur5", "--lock", "elbow_joint=1.0", path, "--json")
    assert out.returncode == 0, f"--lock: {out.stderr}"
    assert max(json.loads(out.stdout)["nrmse_fit"]) <= 1e-6, "--lock: 5 joints fit exactly"
    unlocked = run_armdyn("identify", "erd:ur5", path, "--quiet")
    assert "locked at 0 (not in DATA): wrist_3_joint" in unlocked.stdout, (
        "without --lock, q1…q5 are the first five joints and the sixth is said to be locked"
    )


def test_a_model_worse_than_the_mean_is_warned_about(tmp_path):
    path = write_motion(armdyn.load("erd:ur5").model, tmp_path / "motion.csv")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    table[:, -6:] = np.random.default_rng(9).normal(size=(table.shape[0], 6))  # τ: noise
    header = path.read_text(encoding="utf-8").splitlines()[0]
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.17g")
    out = run_armdyn("identify", "erd:ur5", path, "--validate", "0.3", "--quiet")
    assert out.returncode == 0, out.stderr
    assert "NRMSE on held-out data" in out.stdout, "held-out data named"
    assert "warning: NRMSE above 1 on τ" in out.stdout, (
        "noise for τ: the fit is worse than the mean"
    )
