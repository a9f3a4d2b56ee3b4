"""Torques along trajectories: armdyn.torques, the trajectory reader and ``armdyn torques``.

τ is compared with ``pinocchio.rnea`` (Newton–Euler, independent of the explicit form) sample
by sample, and each part of the split with its own RNEA identity.
"""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.cli import main
from armdyn.dynamics import torques as torques_app
from armdyn.dynamics import trajectory_file
from armdyn.dynamics.engines import AUTO_BATCH_N, auto_reason
from armdyn.errors import ConfigurationError, InputFileError
from armdyn.robot.params import random_arm
from tests.helpers import REPO, run_armdyn

RTOL = 1e-10
THREE_LINK = str(REPO / "urdf" / "three_link.toml")


def _motion(n: int, samples: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(-2, 2, (samples, n)) for _ in range(3))


def _rnea(robot, q, qd, qdd) -> np.ndarray:
    model, data = robot.model, robot.model.createData()
    return np.array([pin.rnea(model, data, *s).copy() for s in zip(q, qd, qdd)])


def _close(got: np.ndarray, want: np.ndarray, case: str) -> None:
    scale = np.abs(want).max(axis=-1, keepdims=True)
    err = np.abs(got - want) / np.maximum(scale, 1e-300)
    assert err.max(initial=0.0) <= RTOL, f"{case}: relative error {err.max():.2e}"


ROBOTS = [random_arm(n, seed=20 + n) for n in range(1, 7)] + ["erd:ur5", "erd:double_pendulum"]


@pytest.mark.parametrize("spec", ROBOTS, ids=lambda s: s if isinstance(s, str) else f"arm{s.n}")
def test_tau_is_rnea_and_the_split_its_identities(spec) -> None:
    robot = armdyn.load(spec)
    q, qd, qdd = _motion(robot.n, 25, robot.n)
    result = armdyn.torques(robot, q, qd, qdd)
    case = robot.name
    _close(result.tau, _rnea(robot, q, qd, qdd), f"{case}: τ")
    zero = np.zeros_like(q)
    g = _rnea(robot, q, zero, zero)
    _close(result.gravity_torque, g, f"{case}: G = rnea(q, 0, 0)")
    _close(result.inertial, _rnea(robot, q, zero, qdd) - g, f"{case}: M q̈")
    _close(
        result.coriolis + result.centrifugal,
        _rnea(robot, q, qd, zero) - g,
        f"{case}: B[q̇q̇] + C[q̇²]",
    )
    one_axis = np.zeros_like(qd)
    one_axis[:, 0] = qd[:, 0]  # one joint moving: [q̇q̇] = 0, only C[q̇²] remains
    only_c = armdyn.torques(robot, q, one_axis, zero)
    assert np.all(only_c.coriolis == 0.0), f"{case}: B[q̇q̇] = 0 with one joint moving"
    total = result.inertial + result.coriolis + result.centrifugal + result.gravity_torque
    assert np.array_equal(total, result.tau), f"{case}: the split sums to τ"


def test_one_sample_keeps_its_shape() -> None:
    robot = armdyn.load(random_arm(3, seed=1))
    q, qd, qdd = (a[0] for a in _motion(3, 1, 2))
    result = armdyn.torques(robot, q, qd, qdd)
    assert result.tau.shape == (3,), "one sample: shape (n,)"
    _close(result.tau[None], _rnea(robot, [q], [qd], [qdd]), "one sample")


@pytest.mark.parametrize(
    "q,qd,message",
    [
        (np.zeros((4, 3)), np.zeros((4, 2)), r"qd has shape \(4, 2\); \(3,\) or \(N, 3\)"),
        (np.zeros((4, 3)), np.zeros((5, 3)), "the same shape is required"),
        (np.full((2, 3), np.nan), np.zeros((2, 3)), "q holds a value that is not finite"),
    ],
)
def test_bad_arrays_are_refused(q, qd, message) -> None:
    robot = armdyn.load(random_arm(3, seed=1))
    with pytest.raises(ConfigurationError, match=message):
        armdyn.torques(robot, q, qd, np.zeros_like(qd))


def _header(n: int) -> list[str]:
    return (
        [f"q{i}" for i in range(1, n + 1)]
        + [f"qd{i}" for i in range(1, n + 1)]
        + [f"qdd{i}" for i in range(1, n + 1)]
    )


def _write_csv(path, names, table) -> None:
    lines = [",".join(names)] if names else []
    lines += [",".join(repr(float(x)) for x in row) for row in table]
    path.write_text("\n".join(lines) + "\n")


def test_cli_writes_csv_from_a_shuffled_header(tmp_path) -> None:
    robot = armdyn.load("erd:ur5")
    q, qd, qdd = _motion(6, 30, 5)
    names = _header(6)
    order = np.random.default_rng(0).permutation(len(names))
    table = np.hstack([q, qd, qdd])[:, order]
    _write_csv(tmp_path / "traj.csv", [names[k] for k in order], table)
    out = tmp_path / "tau.csv"
    proc = run_armdyn("torques", "erd:ur5", str(tmp_path / "traj.csv"), "-o", str(out))
    assert proc.returncode == 0, f"ur5 csv: {proc.stderr}"
    assert "gravity [0.0, 0.0, -9.81]" in proc.stdout, "ur5 csv: the gravity used is stated"
    # the rule reads the robot and q's shape only; Pinocchio says why not at a large batch
    engine, why = auto_reason(robot, (30, 6))[0], auto_reason(robot, (AUTO_BATCH_N, 6))[1]
    want = "engine: closed form" if engine == "closed-form" else f"engine: Pinocchio ({why})"
    assert proc.stdout.rstrip().endswith(want), (
        f"ur5 csv: {want!r}, the engine and why it is not the closed form: {proc.stdout}"
    )
    header = out.read_text().splitlines()[0].split(",")
    assert header[:2] == ["tau1", "tau2"] and header[-1] == "G6", f"ur5 csv: header {header}"
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    _close(written[:, :6], _rnea(robot, q, qd, qdd), "ur5 csv: τ column")
    parts = written[:, 6:].reshape(30, 4, 6).sum(axis=1)
    _close(parts, written[:, :6], "ur5 csv: the four parts sum to τ")


def test_cli_npy_and_plot(tmp_path) -> None:
    arm = THREE_LINK
    robot = armdyn.load(arm)
    q, qd, qdd = _motion(3, 12, 6)
    np.save(tmp_path / "traj.npy", np.hstack([q, qd, qdd]))
    code = main(
        [
            "torques",
            str(arm),
            str(tmp_path / "traj.npy"),
            "-o",
            str(tmp_path / "tau.npy"),
            "--plot",
            str(tmp_path / "tau.png"),
        ]
    )
    assert code == 0, "npy: exit 0"
    _close(np.load(tmp_path / "tau.npy")[:, :3], _rnea(robot, q, qd, qdd), "npy: τ columns")
    assert (tmp_path / "tau.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", "plot: a PNG"


def test_t_and_q_are_differentiated_to_second_order(tmp_path) -> None:
    robot = armdyn.load(random_arm(3, seed=8))
    t = np.cumsum(np.random.default_rng(1).uniform(0.01, 0.02, 40))  # uneven steps
    a, b, c = np.random.default_rng(2).uniform(-1, 1, (3, 3))
    q = a + np.outer(t, b) + np.outer(t * t, c)  # quadratic: second-order differences exact
    qd, qdd = b + 2 * np.outer(t, c), np.broadcast_to(2 * c, q.shape)
    _write_csv(tmp_path / "tq.csv", ["t", "q1", "q2", "q3"], np.column_stack([t, q]))
    got_q, got_qd, got_qdd = torques_app.read_trajectory(tmp_path / "tq.csv", 3)
    assert np.abs(got_qd - qd).max() <= 1e-9 * np.abs(qd).max(), "t, q: q̇"
    assert np.abs(got_qdd - qdd).max() <= 1e-6 * np.abs(qdd).max(), "t, q: q̈"
    result = armdyn.torques(robot, got_q, got_qd, got_qdd)
    _close(result.tau, _rnea(robot, got_q, got_qd, got_qdd), "t, q: τ")


BAD = [
    ("cols.csv", "q1,q2\n0,1\n", "2 columns; 9 (q, qd, qdd) or 4 (t, q) are allowed"),
    ("nan.csv", "t,q1,q2,q3\n0,0,0,0\n1,nan,0,0\n2,0,0,0\n", "sample 2, column 2 is nan"),
    (
        "typo.csv",
        "t,q1,q2,qq3\n0,0,0,0\n1,0,0,0\n2,0,0,0\n",
        "column 'qq3' is not allowed (did you mean 'q3'?)",
    ),
    (
        "time.csv",
        "t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n1,0,0,0\n",
        "t is not strictly increasing at sample 3",
    ),
    ("ragged.csv", "0,0,0,0\n1,0,0\n", "line 2 has 3 columns, the first row 4"),
    ("word.csv", "0,0,0,0\n1,x,0,0\n", "line 2: 'x' is not a number"),
    ("two.csv", "t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n", "2 samples of t and q; at least 3"),
    ("traj.txt", "0,0,0,0\n", "'.txt' files are not read; .csv or .npy is allowed"),
]


@pytest.mark.parametrize("name,text,message", BAD, ids=[b[0] for b in BAD])
def test_bad_trajectory_files_are_one_line_exit_2(tmp_path, capsys, name, text, message) -> None:
    (tmp_path / name).write_text(text)
    out = tmp_path / "out.csv"
    code = main(["torques", THREE_LINK, str(tmp_path / name), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, f"{name}: exit 2"
    assert err.startswith("armdyn: error: ") and err.count("\n") == 1, f"{name}: one line"
    assert message in err, f"{name}: message names the problem: {err}"
    assert not out.exists(), f"{name}: no output file"


def test_npy_of_objects_is_not_unpickled(tmp_path) -> None:
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(InputFileError, match="not a numpy array file"):
        torques_app.read_trajectory(tmp_path / "obj.npy", 3)


def test_files_over_the_cap_are_refused(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(trajectory_file, "MAX_BYTES", 64)
    _write_csv(tmp_path / "big.csv", None, np.zeros((10, 9)))
    with pytest.raises(InputFileError, match="larger than 64"):
        torques_app.read_trajectory(tmp_path / "big.csv", 3)


def test_bad_output_suffix_and_workers(tmp_path, capsys) -> None:
    _write_csv(tmp_path / "ok.csv", None, np.zeros((3, 9)))
    for extra, message in (
        (["-o", str(tmp_path / "tau.json")], "'.json' is not allowed"),
        (["--plot", str(tmp_path / "p.jpg")], "'.jpg' is not allowed"),
        (["--workers", "0"], "workers=0 is not allowed"),
    ):
        code = main(["torques", THREE_LINK, str(tmp_path / "ok.csv"), *extra])
        err = capsys.readouterr().err
        assert code == 2 and message in err, f"{extra}: {err}"


def test_torques_checks_its_shapes_on_construction() -> None:
    a, b = np.zeros((4, 3)), np.zeros((4, 2))
    with pytest.raises(ValueError, match=r"tau has shape \(4, 2\), q \(4, 3\)"):
        armdyn.Torques(a, a, a, a, a, a, a, b, gravity=(0.0, 0.0, -9.81), engine="pinocchio")
    with pytest.raises(ValueError, match="engine 'numba'; allowed: pinocchio, closed-form"):
        armdyn.Torques(a, a, a, a, a, a, a, a, gravity=(0.0, 0.0, -9.81), engine="numba")


def test_plot_without_matplotlib_is_one_line_exit_2(tmp_path, capsys, monkeypatch) -> None:
    _write_csv(tmp_path / "traj.csv", None, np.zeros((3, 9)))
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` raises
    plot, out = tmp_path / "tau.png", tmp_path / "tau.csv"
    code = main(["torques", str(tmp_path / "traj.csv"), "-o", str(out), "--plot", str(plot)])
    assert code == 2, "no matplotlib: exit 2"
    assert capsys.readouterr().err == (
        f"armdyn: error: --plot {plot}: matplotlib is not installed; install it with "
        'pip install matplotlib (or pip install "armdyn[notebooks]")\n'
    ), "no matplotlib: one line saying what to install"
    assert not out.exists() and not plot.exists(), "no matplotlib: nothing written"


def test_robot_is_optional_and_units_are_printed(tmp_path, capsys) -> None:
    _write_csv(tmp_path / "traj.csv", None, np.zeros((3, 9)))
    assert main(["torques", str(tmp_path / "traj.csv")]) == 0, "default arm: exit 0"
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(
        "three_link: 3 samples; base fixed; gravity [0.0, -9.81, 0.0] m/s²; "
    ), lines
    assert lines[1] == "  joint   max |τ|  max |M q̈|  max |B[q̇q̇]|  max |C[q̇²]|  max |G|  unit", (
        f"the header row: {lines}"
    )
    assert [line.split()[0] for line in lines[2:]] == ["joint1", "joint2", "joint3"], lines
    assert all(line.endswith("  N·m") for line in lines[2:]), f"revolute joints: N·m: {lines}"
    _write_csv(tmp_path / "rp.csv", None, np.zeros((3, 6)))
    out = tmp_path / "tau.csv"
    assert main(["torques", str(REPO / "urdf" / "rp_arm.toml"), str(tmp_path / "rp.csv")]) == 0, (
        "rp_arm: exit 0"
    )
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].endswith("  N·m") and lines[3].endswith("  N"), f"prismatic joint 2: N: {lines}"
    assert (
        main(
            [
                "torques",
                str(REPO / "urdf" / "rp_arm.toml"),
                str(tmp_path / "rp.csv"),
                "-o",
                str(out),
            ]
        )
        == 0
    ), "rp_arm -o: exit 0"
    assert "(τ, M q̈, B[q̇q̇], C[q̇²], G; N·m, or N for prismatic joints) of rp_arm" in (
        capsys.readouterr().out
    ), "-o: the units of the columns"


def test_lock_leaves_joints_out_of_the_trajectory(tmp_path, capsys) -> None:
    _write_csv(tmp_path / "traj.csv", None, np.zeros((2, 21)))
    fingers = ["--lock", "panda_finger_joint1", "--lock", "panda_finger_joint2"]
    assert main(["torques", "erd:panda", str(tmp_path / "traj.csv"), *fingers]) == 0, (
        "panda, fingers locked: exit 0"
    )
    lines = capsys.readouterr().out.splitlines()
    joints = [line.split()[0] for line in lines[2:]]
    assert joints == [f"panda_joint{k}" for k in range(1, 8)], f"locked fingers: {lines}"
    assert main(["torques", "erd:panda", str(tmp_path / "traj.csv")]) == 2, "panda, 21 columns"
    err = capsys.readouterr().err
    assert "21 columns; 27 (q, qd, qdd) or 10 (t, q) are allowed" in err, f"21 columns: {err}"
