"""``armdyn excite`` and :func:`armdyn.identify.excite.excite`: exciting trajectories.

Checked on the CSV written, independently of the code under test: the rest and limit
constraints against the URDF's limits read by Pinocchio, the rates against finite
differences of q, the printed condition number against the base regressor built here with
Pinocchio's computeJointTorqueRegressor, the random baseline beaten 2×, and identification
from torques made with Pinocchio's rnea on a perturbed robot.
"""

from __future__ import annotations

import importlib
import os
import re
import stat
import sys

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.errors import ConfigurationError
from armdyn.identify.base import MissingDependencyError, base_parameters
from armdyn.identify.excite import excite
from armdyn.identify.fit import identify
from armdyn.identify.fourier_series import FourierSeries, soft_log_condition
from tests.helpers import assert_refused, run_armdyn

pytest.importorskip("scipy")
# the module (the name armdyn.identify may be the facade's function identify)
excite_module = importlib.import_module("armdyn.identify.excite")

FRICTION = ("viscous", "coulomb", "offset")
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")  # locked: the 7-joint arm
CASES = {  # robot: excite's arguments (fewer harmonics and a shorter period keep it fast)
    "three_link": (None, ["--harmonics", "3", "--period", "5"]),
    "ur5": ("erd:ur5", ["--harmonics", "3", "--period", "5"]),
    "panda": (
        "erd:panda",
        ["--harmonics", "3", "--period", "5", "--lock", FINGERS[0], "--lock", FINGERS[1]],
    ),
}
BUDGET = {"three_link": 2, "ur5": 2, "panda": 4}  # the optimiser's budget divided by this
_CONDITION = re.compile(r"condition number of the base regressor: (\S+) .*: (\S+)\)")


@pytest.fixture(scope="module", params=sorted(CASES))
def written(request, tmp_path_factory):
    """Run ``armdyn excite`` for a case; return (case, robot, result, table, header)."""
    robot, options = CASES[request.param]
    path = tmp_path_factory.mktemp("excite") / f"{request.param}.csv"
    with pytest.MonkeyPatch.context() as patch:  # part of the optimiser's budget: faster
        budget = excite_module.GRADIENTS // BUDGET[request.param]
        patch.setattr(excite_module, "GRADIENTS", budget)
        result = run_armdyn("excite", *([robot] if robot else []), *options, "-o", str(path))
    assert result.returncode == 0, f"{request.param}: exit {result.returncode}: {result.stderr}"
    header = path.read_text().splitlines()[0].split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    lock = {name: None for name in FINGERS} if request.param == "panda" else None
    return request.param, armdyn.load(robot, lock=lock), result, table, header


def case_path(result) -> str:
    """Return the -o argument of a run."""
    return result.args[result.args.index("-o") + 1]


def _split(table: np.ndarray, n: int):
    return table[:, 0], table[:, 1 : 1 + n], table[:, 1 + n : 1 + 2 * n], table[:, 1 + 2 * n :]


def test_header_and_grid(written):
    """Columns t, q1…, qd1…, qdd1… numbered; t from 0 to the period, uniform."""
    case, robot, result, table, header = written
    n = robot.n
    expected = ["t"] + [f"{k}{i}" for k in ("q", "qd", "qdd") for i in range(1, n + 1)]
    assert header == expected, f"{case}: header {header}"
    t = table[:, 0]
    assert table.shape == (501, 1 + 3 * n), f"{case}: shape {table.shape}"
    assert t[0] == 0 and abs(t[-1] - 5.0) < 1e-12, f"{case}: t from {t[0]} to {t[-1]}"
    assert np.allclose(np.diff(t), 0.01, rtol=0, atol=1e-12), f"{case}: t not uniform"
    assert f"wrote {case_path(result)}" in result.stdout, f"{case}: {result.stdout!r}"


def test_at_rest_and_within_limits(written):
    """Same pose at rest at both ends; within the URDF's position and velocity limits."""
    case, robot, _, table, _ = written
    model = robot.model
    _, q, qd, qdd = _split(table, robot.n)
    assert np.abs(q[-1] - q[0]).max() <= 1e-9, f"{case}: q(end) != q(0)"
    for name, row in (("qd(0)", qd[0]), ("qd(end)", qd[-1]), ("qdd(0)", qdd[0])):
        assert np.abs(row).max() <= 1e-9, f"{case}: {name} = {row}"
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    assert np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)), f"{case}: limits"
    assert np.all(q >= lower) and np.all(q <= upper), f"{case}: q outside the limits"
    assert np.all(np.abs(qd) <= model.velocityLimit), f"{case}: q̇ above the velocity limits"
    assert np.all(np.ptp(q, axis=0) > 0.1), f"{case}: a joint barely moves: {np.ptp(q, axis=0)}"


def _derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Fourth-order central differences of a periodic series whose last sample is its first."""
    x = x[:-1]
    ahead = np.roll(x, -1, axis=0), np.roll(x, -2, axis=0)
    behind = np.roll(x, 1, axis=0), np.roll(x, 2, axis=0)
    return (8 * (ahead[0] - behind[0]) - (ahead[1] - behind[1])) / (12 * dt)


def test_rates_are_derivatives_of_q(written):
    """q̇ and q̈ of the file equal finite differences of q and of q̇ (error ~ (ω K dt)⁴)."""
    case, robot, _, table, _ = written
    t, q, qd, qdd = _split(table, robot.n)
    dt = t[1] - t[0]
    for name, got, of in (("qd", qd, q), ("qdd", qdd, qd)):
        err = np.abs(_derivative(of, dt) - got[:-1]).max()
        scale = np.abs(got).max()
        assert err <= 1e-6 * scale, f"{case}: {name} vs differences: {err:.3e} of {scale:.3e}"


def _base_regressor(robot, q, qd, qdd) -> np.ndarray:
    """The base regressor built here: Pinocchio's rigid block, friction columns, base columns."""
    model, data = robot.model, robot.model.createData()
    rows = []
    for k in range(q.shape[0]):
        rigid = pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k])
        drive = np.zeros((robot.n, 3 * robot.n))
        for j in range(robot.n):
            drive[j, 3 * j : 3 * j + 3] = qd[k, j], np.sign(qd[k, j]), 1.0
        rows.append(np.hstack([rigid, drive]))
    Y = np.vstack(rows)
    return Y[:, list(base_parameters(robot, FRICTION).independent)]


def test_condition_printed_and_baseline_beaten(written):
    """The printed condition number is cond of the base regressor of the file; 2× the random."""
    case, robot, result, table, _ = written
    match = _CONDITION.search(result.stdout)
    assert match, f"{case}: no condition number in {result.stdout!r}"
    printed, baseline = float(match[1]), float(match[2])
    _, q, qd, qdd = _split(table, robot.n)
    expected = np.linalg.cond(_base_regressor(robot, q, qd, qdd))
    assert abs(printed - expected) <= 1e-8 * expected, f"{case}: {printed} != {expected}"
    assert baseline >= 2 * printed, f"{case}: {printed} not 2× better than random {baseline}"


def test_identify_recovers_parameters(written, tmp_path):
    """τ from Pinocchio's rnea on a perturbed robot plus friction: identify recovers it."""
    case, robot, _, table, _ = written
    model = pin.Model(robot.model)
    rng = np.random.default_rng(1)
    for i in range(1, model.njoints):  # scaled and shifted, still physical
        inertia = model.inertias[i]
        model.inertias[i] = pin.Inertia(
            inertia.mass * 1.3,
            inertia.lever + 0.01 * rng.standard_normal(3),
            inertia.inertia * 1.2 + 1e-4 * np.eye(3),
        )
    data = model.createData()
    t, q, qd, qdd = _split(table, robot.n)
    fv, fc, fo = rng.uniform(0.1, 1, (3, robot.n))
    tau = np.array([pin.rnea(model, data, *row) for row in zip(q, qd, qdd)])
    tau += fv * qd + fc * np.sign(qd) + fo
    path = tmp_path / "data.csv"
    columns = [f"{k}{i}" for k in ("q", "qd", "qdd", "tau") for i in range(1, robot.n + 1)]
    names = ",".join(["t", *columns])
    np.savetxt(path, np.column_stack([table, tau]), delimiter=",", header=names, comments="")
    fit = identify(robot, path, friction=FRICTION, validate=0.3)
    assert max(fit.nrmse_fit) < 1e-6, f"{case}: validation NRMSE {fit.nrmse_fit}"
    pi = np.concatenate(
        [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
        + [np.array([fv[j], fc[j], fo[j]]) for j in range(robot.n)]
    )
    truth = base_parameters(robot, FRICTION).values(pi)
    got = np.array([b["value"] for b in fit.base])
    scale = np.abs(truth).max()
    assert np.abs(got - truth).max() <= 1e-6 * scale, f"{case}: base parameters differ"


def test_python_deterministic_and_seeded(monkeypatch):
    """Same seed, same trajectory; another seed, another; the CSV text round-trips."""
    monkeypatch.setattr(excite_module, "GRADIENTS", 10)
    first = excite(None, harmonics=2, period=2.0, rate=50.0, seed=3, restarts=1)
    again = excite(None, harmonics=2, period=2.0, rate=50.0, seed=3, restarts=1)
    other = excite(None, harmonics=2, period=2.0, rate=50.0, seed=4, restarts=1)
    assert np.array_equal(first.q, again.q) and first.condition == again.condition, "same seed"
    assert not np.allclose(first.q, other.q), "another seed gives the same trajectory"
    table = np.loadtxt(first.csv().splitlines()[1:], delimiter=",")
    assert np.array_equal(table[:, 1:4], first.q), "CSV not at full precision"
    assert first.coefficients.shape == (2, 3, 2), f"coefficients {first.coefficients.shape}"
    a, b = first.coefficients
    assert np.abs(a.sum(axis=1)).max() < 1e-12, "Σ a_k != 0 (q̇(0))"
    assert np.abs(b @ np.arange(1, 3)).max() < 1e-12, "Σ k b_k != 0 (q̈(0))"


def test_soft_log_condition_bounds_and_weights():
    """The smooth objective bounds ½ log(λ_max / λ_min) within log(m) / p; weights = ∂f/∂log λ."""
    rng = np.random.default_rng(5)
    for case in range(5):
        values = np.exp(rng.uniform(-3, 6, 40))
        for p in (1.0, 10.0, 40.0):
            f, weights = soft_log_condition(values, p)
            exact = 0.5 * np.log(values.max() / values.min())
            assert exact <= f <= exact + np.log(values.size) / p, f"case {case} p {p}: {f}"
            z, h = np.log(values), 1e-6
            numeric = [
                (
                    soft_log_condition(np.exp(z + h * e), p)[0]
                    - soft_log_condition(np.exp(z - h * e), p)[0]
                )
                / (2 * h)
                for e in np.eye(z.size)
            ]
            err = np.abs(np.array(numeric) - weights).max()
            assert err < 1e-7, f"case {case} p {p}: weights vs differences {err:.2e}"


def test_objective_gradient_matches_differences(monkeypatch):
    """The optimiser's gradient (chain rule, eigenvalue perturbation) equals central
    differences of its objective, on the UR5 with friction at a random point."""
    import scipy.optimize

    captured = {}

    def capture(fun, x0, **_):
        captured["fun"], captured["x0"] = fun, x0
        raise excite_module._Spent

    monkeypatch.setattr(scipy.optimize, "minimize", capture)
    excite("erd:ur5", harmonics=3, period=5.0, rate=20.0, restarts=1)
    fun, x0 = captured["fun"], captured["x0"]
    rng = np.random.default_rng(3)
    x = x0 + 0.3 * rng.standard_normal(x0.size)
    _, gradient = fun(x)
    h, picked = 1e-5, rng.choice(x.size, 8, replace=False)  # shape and offset variables
    picked[-1] = x.size - 1
    directions = np.eye(x.size)[picked]
    numeric = np.array([(fun(x + h * e)[0] - fun(x - h * e)[0]) / (2 * h) for e in directions])
    err = np.abs(gradient[picked] - numeric).max() / np.abs(numeric).max()
    assert err < 1e-4, f"coordinates {picked}: gradient vs differences, relative {err:.2e}"


@pytest.mark.parametrize("u", [-30.0, -1.0, 0.0, 0.7, 30.0])
def test_offsets_keep_the_limits(u):
    """Any offset variable u keeps each joint within its range less the margins and its
    velocity budget (the Panda's limits read from Pinocchio here); u = 0 centres the motion,
    and a large |u| takes it to the edge of the range where it has room."""
    model = armdyn.load("erd:panda", lock={name: None for name in FINGERS}).model
    series = FourierSeries(model, 4, 5.0)
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.standard_normal(series.size), np.full(model.nv, u)])
    t = np.linspace(0.0, 5.0, 20001)
    a, b, offset = series.scaled(x, series.basis(t))
    dq, qd, qdd = series.evaluate(a, b, t)
    q = dq + offset
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    margin = 0.05 * (upper - lower)
    assert np.all(q >= lower + margin - 1e-12), f"u {u}: below the range"
    assert np.all(q <= upper - margin + 1e-12), f"u {u}: above the range"
    assert np.all(np.abs(qd) <= 0.9 * model.velocityLimit + 1e-12), f"u {u}: too fast"
    assert np.abs(qd[0]).max() < 1e-12 and np.abs(qdd[0]).max() < 1e-12, f"u {u}: not at rest"
    middle = (q.max(axis=0) + q.min(axis=0)) / 2
    room = (upper - lower) / 2 - margin - (q.max(axis=0) - q.min(axis=0)) / 2
    expected = (upper + lower) / 2 + room * np.tanh(u)
    assert np.allclose(middle, expected, rtol=0, atol=1e-9), f"u {u}: motion at {middle}"
    full = np.isclose(np.abs(qd).max(axis=0), 0.9 * model.velocityLimit, rtol=1e-9) | (room < 1e-9)
    assert np.all(full), f"u {u}: a joint neither at its velocity budget nor filling its range"


@pytest.mark.parametrize(
    "keywords, needle",
    [
        ({"harmonics": 1}, "harmonics 1"),
        ({"harmonics": 2.0}, "an integer"),
        ({"period": 0.0}, "period 0"),
        ({"period": float("inf")}, "period inf"),
        ({"rate": -1.0}, "rate -1"),
        ({"seed": -2}, "seed -2"),
        ({"period": 3600.0, "rate": 1000.0}, "3600000 sample intervals"),
        ({"friction": "sticky"}, "sticky"),
        ({"restarts": 0}, "restarts"),
    ],
)
def test_python_refuses(keywords, needle):
    """Out-of-range arguments are ConfigurationError, naming the value."""
    with pytest.raises(ConfigurationError, match=re.escape(needle)):
        excite(None, **keywords)


def test_python_without_scipy(monkeypatch):
    """Without scipy: MissingDependencyError saying how to install the extra."""
    monkeypatch.setitem(sys.modules, "scipy.optimize", None)
    with pytest.raises(MissingDependencyError, match=r"armdyn\[identify\]"):
        excite(None, harmonics=2, period=2.0, rate=50.0)


@pytest.mark.parametrize(
    "options, needle",
    [
        (["--harmonics", "1"], "--harmonics 1"),
        (["--harmonics", "21"], "--harmonics 21"),
        (["--harmonics", "2.5"], "--harmonics '2.5'"),
        (["--harmonics", "x"], "not a number"),
        (["--period", "0"], "--period 0"),
        (["--period", "-5"], "--period -5"),
        (["--period", "4000"], "--period 4000"),
        (["--period", "inf"], "not finite"),
        (["--rate", "0"], "--rate 0"),
        (["--rate", "20000"], "--rate 20000"),
        (["--seed", "-1"], "--seed -1"),
        (["--seed", "0.5"], "--seed '0.5'"),
        (["--period", "3600", "--rate", "100"], "360000 sample intervals"),
        (["--period", "0.1", "--rate", "10"], "gives 1 sample interval;"),
        (["--friction", "foo"], "'foo'"),
        (["erd:nothing_such"], "nothing_such"),
    ],
)
def test_cli_refuses(options, needle, tmp_path):
    """Bad input: exit 2, one line naming it, no file written."""
    path = tmp_path / "out.csv"
    result = run_armdyn("excite", *options, "-o", str(path))
    assert_refused(result, needle, case=" ".join(options))
    assert not path.exists() and not list(tmp_path.iterdir()), f"{options}: a file was written"


@pytest.mark.parametrize(
    "target, needle",
    [("missing/out.csv", "does not exist"), ("out.txt", ".csv"), ("", "empty output path")],
)
def test_cli_refuses_output(target, needle, tmp_path):
    """An output in a missing folder or not .csv: refused before any work."""
    result = run_armdyn("excite", "-o", str(tmp_path / target) if target else "")
    assert_refused(result, needle, case=repr(target))
    assert not list(tmp_path.iterdir()), f"{target}: something was written"


def test_cli_refuses_a_fifo(tmp_path):
    """An output that is a FIFO is refused and left as it was."""
    target = tmp_path / "out.csv"
    os.mkfifo(target)
    result = run_armdyn("excite", "-o", str(target))
    assert_refused(result, "a FIFO", case="onto a FIFO")
    assert stat.S_ISFIFO(os.lstat(target).st_mode), "the FIFO was replaced"


def test_cli_replaces_an_existing_file(tmp_path, monkeypatch):
    """An existing regular file is replaced whole (atomically)."""
    monkeypatch.setattr(excite_module, "GRADIENTS", 5)
    target = tmp_path / "old.csv"
    target.write_text("old\n")
    result = run_armdyn("excite", "--harmonics", "2", "--period", "1", "-o", str(target))
    assert result.returncode == 0, f"onto a file: {result.stderr}"
    assert target.read_text().startswith("t,q1,q2,q3,qd1,"), "not replaced"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"], "temporary files left"


def test_cli_help_lists_excite():
    """``armdyn --help`` lists the command; ``armdyn excite --help`` shows the options."""
    assert "excite" in run_armdyn("--help").stdout, "excite not in armdyn --help"
    out = run_armdyn("excite", "--help").stdout
    for option in ("--harmonics", "--period", "--rate", "--seed", "--friction", "-o"):
        assert option in out, f"{option} not in armdyn excite --help"
