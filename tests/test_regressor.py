"""The regressor τ = Y(q, q̇, q̈) π (armdyn.identify.regressor) and ``armdyn regressor``.

Every value is checked against Pinocchio called here (computeJointTorqueRegressor, rnea,
the model's inertias) and friction and armature terms written out in the test.
"""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.cli import main
from armdyn.errors import ArmdynError, ConfigurationError
from armdyn.identify.regressor import Regressor, regressor, standard_parameters
from tests.helpers import REPO

LOCK = {"panda_finger_joint1": None, "panda_finger_joint2": None}
ROBOTS = {
    "erd:ur5": lambda: armdyn.load("erd:ur5"),
    "erd:panda": lambda: armdyn.load("erd:panda"),
    "erd:panda (fingers locked)": lambda: armdyn.load("erd:panda", lock=LOCK),
    "default arm": lambda: armdyn.load(),
    "stanford (DH, prismatic joint 3)": lambda: armdyn.load(str(REPO / "urdf" / "stanford.toml")),
}
KHALIL = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")


@pytest.fixture(scope="module")
def robots():
    loaded = {}

    def get(name):
        if name not in loaded:
            loaded[name] = ROBOTS[name]()
        return loaded[name]

    return get


@pytest.fixture(scope="module")
def geared_stanford(tmp_path_factory):
    """The Stanford arm with motor inertias Jm and gears: armature Jm·gear² on M's diagonal."""
    text = (REPO / "urdf" / "stanford.toml").read_text(encoding="utf-8")
    parts = text.split("[[links]]\n")
    geared = [parts[0]] + [
        f"Jm = {0.01 * (k + 1)}\ngear = {k + 2.0}\n" + part for k, part in enumerate(parts[1:])
    ]
    path = tmp_path_factory.mktemp("geared") / "geared_stanford.toml"
    path.write_text("[[links]]\n".join(geared), encoding="utf-8")
    robot = armdyn.load(str(path))
    assert np.all(robot.model.armature > 0), "geared stanford: every joint has an armature"
    return robot


def samples(robot, count, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, robot.model.nq))
    return q, rng.normal(size=(count, robot.n)), rng.normal(size=(count, robot.n))


@pytest.mark.parametrize("name", list(ROBOTS))
def test_the_rigid_block_is_pinocchios_joint_torque_regressor(robots, name):
    robot = robots(name)
    model, data = robot.model, robot.model.createData()
    q, qd, qdd = samples(robot, 4, seed=1)
    result = regressor(robot, q, qd, qdd, friction=("viscous", "coulomb", "offset"), armature=True)
    rigid = 10 * (model.njoints - 1)
    expected = np.vstack(
        [pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k]) for k in range(4)]
    )
    assert result.Y.shape == (4 * robot.n, rigid + 4 * robot.n), f"{name}: Y's shape"
    np.testing.assert_allclose(
        result.Y[:, :rigid], expected, rtol=1e-12, atol=1e-12, err_msg=f"{name}: rigid block"
    )
    names = [f"{k}{i}" for i in range(1, model.njoints) for k in KHALIL]
    assert list(result.parameters[:rigid]) == names, f"{name}: Khalil's names, body by body"


def reference_torque(robot, q, qd, qdd, friction):
    """rnea without armature, plus armature·q̈ and Fv q̇ + Fc sign(q̇) + Fo, per sample."""
    bare = robot.model.copy()
    armature = np.array(bare.armature)
    bare.armature = np.zeros(bare.nv)
    data = bare.createData()
    fv, fc, fo = friction
    return np.array(
        [
            pin.rnea(bare, data, q[k], qd[k], qdd[k])
            + armature * qdd[k]
            + fv * qd[k]
            + fc * np.sign(qd[k])
            + fo
            for k in range(len(q))
        ]
    )


def own_parameters(robot, friction):
    """π written out from the model: each body's inertia, then Ia, Fv, Fc, Fo per joint."""
    model = robot.model
    inertial = [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
    drives = [
        [model.armature[v], friction[0][v], friction[1][v], friction[2][v]] for v in range(model.nv)
    ]
    return np.concatenate([np.concatenate(inertial), np.ravel(drives)])


@pytest.mark.parametrize("name", [*ROBOTS, "geared stanford"])
def test_y_times_pi_is_rnea_with_armature_and_friction(robots, geared_stanford, name):
    robot = geared_stanford if name == "geared stanford" else robots(name)
    q, qd, qdd = samples(robot, 5, seed=2)
    rng = np.random.default_rng(3)
    friction = tuple(rng.uniform(0.1, 2.0, robot.n) for _ in range(3))
    result = regressor(robot, q, qd, qdd, friction="viscous,coulomb,offset", armature=True)
    expected = reference_torque(robot, q, qd, qdd, friction)
    got = result.tau(own_parameters(robot, friction))
    scale = np.abs(expected).max()
    assert np.abs(got - expected).max() <= 1e-10 * scale, f"{name}: Y π against rnea + drives"


@pytest.mark.parametrize("name", ["erd:ur5", "default arm"])
def test_standard_parameters_are_the_models_own(robots, geared_stanford, name):
    for robot, case in ((robots(name), name), (geared_stanford, "geared stanford")):
        zeros = (np.zeros(robot.n),) * 3
        pi = standard_parameters(robot, friction="viscous,coulomb,offset", armature=True)
        np.testing.assert_array_equal(pi, own_parameters(robot, zeros), err_msg=case)
        q, qd, qdd = samples(robot, 3, seed=4)
        tau = regressor(robot, q, qd, qdd).tau(standard_parameters(robot))
        expected = reference_torque(robot, q, qd, qdd, zeros) - robot.model.armature * qdd
        assert np.abs(tau - expected).max() <= 1e-10 * np.abs(expected).max(), (
            f"{case}: the rigid Y π with the model's π is rnea without armature"
        )


def test_planar_link_parameters_are_m_r_and_izz_plus_m_r_squared(robots):
    robot = robots("default arm")
    pi = dict(
        zip(
            regressor(robot, [0.0] * 3, [0.0] * 3, [0.0] * 3).parameters, standard_parameters(robot)
        )
    )
    for i, link in enumerate(robot.arm.links, start=1):
        assert pi[f"M{i}"] == pytest.approx(link.m), f"link {i}: M = m"
        assert pi[f"MX{i}"] == pytest.approx(link.m * link.r), f"link {i}: MX = m r"
        assert pi[f"ZZ{i}"] == pytest.approx(link.Izz + link.m * link.r**2), (
            f"link {i}: ZZ = Izz + m r²"
        )


@pytest.mark.parametrize("name", ["erd:panda (fingers locked)", "stanford (DH, prismatic joint 3)"])
def test_a_batch_is_the_singles_stacked(robots, name):
    robot = robots(name)
    q, qd, qdd = samples(robot, 6, seed=5)
    qd[2, 1] = 0.0  # a Coulomb column at rest is sign(0) = 0
    batch = regressor(robot, q, qd, qdd, friction=["coulomb", "offset"], armature=True)
    singles = [regressor(robot, q[k], qd[k], qdd[k], "coulomb,offset", True) for k in range(6)]
    assert all(s.Y.shape == (robot.n, batch.Y.shape[1]) for s in singles), f"{name}: (n, p)"
    np.testing.assert_array_equal(batch.Y, np.vstack([s.Y for s in singles]), err_msg=name)
    assert batch.parameters == singles[0].parameters, f"{name}: the same parameters"
    coulomb = batch.parameters.index("Fc2")
    assert batch.Y[2 * robot.n + 1, coulomb] == 0.0, f"{name}: sign(q̇) is 0 at q̇ = 0"


def test_drive_parameters_come_joint_by_joint_in_a_fixed_order(robots):
    robot = robots("default arm")
    zero = [0.0] * 3
    result = regressor(robot, zero, zero, zero, friction="offset,viscous,coulomb", armature=True)
    assert result.parameters[30:] == tuple(
        f"{kind}{i}" for i in (1, 2, 3) for kind in ("Ia", "Fv", "Fc", "Fo")
    ), "Ia, Fv, Fc, Fo, joint by joint, whatever the order asked"
    for friction in ((), None, "none", "", []):
        assert len(regressor(robot, zero, zero, zero, friction=friction).parameters) == 30, (
            f"friction {friction!r}: no friction parameter"
        )


@pytest.mark.parametrize(
    ("friction", "message"),
    [
        (
            "viscous,stiction",
            "friction 'viscous,stiction': 'stiction' is not a friction kind; "
            "viscous, coulomb, offset or none are allowed",
        ),
        (
            ["viscos"],
            "friction 'viscos': 'viscos' is not a friction kind (did you mean 'viscous'?); "
            "viscous, coulomb, offset or none are allowed",
        ),
        (
            "none,offset",
            "friction 'none,offset': 'none' cannot be combined with a kind; "
            "viscous, coulomb, offset or none are allowed",
        ),
        ("offset,offset", "friction 'offset,offset': 'offset' is given twice; each kind once"),
    ],
)
def test_an_unknown_friction_kind_is_refused_with_the_allowed_ones(robots, friction, message):
    zero = [0.0] * 3
    with pytest.raises(ConfigurationError) as caught:
        regressor(robots("default arm"), zero, zero, zero, friction=friction)
    assert str(caught.value) == message, f"friction {friction!r}"
    assert isinstance(caught.value, ArmdynError) and isinstance(caught.value, ValueError)


def test_samples_of_the_wrong_shape_or_not_finite_are_refused(robots):
    robot = robots("default arm")
    cases = {
        "q too short": (
            ([0.0, 0.0], [0.0] * 3, [0.0] * 3),
            "q has shape (2,); three_link has 3 joints, so (nq,) = (3,) or (N, 3) is allowed",
        ),
        "non-finite qd": (
            ([0.0] * 3, [0.0, np.nan, 0.0], [0.0] * 3),
            "qd holds a value that is not finite; finite numbers are allowed",
        ),
        "counts differ": (
            (np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3))),
            "q, qd and qdd have shapes (2, 3), (3, 3), (3, 3); "
            "as many samples of each are required",
        ),
        "not numbers": (
            (["a", "b", "c"], [0.0] * 3, [0.0] * 3),
            "q ['a', 'b', 'c'] is not numeric; 3 numbers are allowed",
        ),
    }
    for case, (args, message) in cases.items():
        with pytest.raises(ConfigurationError) as caught:
            regressor(robot, *args)
        assert str(caught.value) == message, case


def test_the_result_is_frozen_and_checked(robots):
    robot = robots("default arm")
    result = regressor(robot, [0.1] * 3, [0.2] * 3, [0.3] * 3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.Y = None
    with pytest.raises(ValueError, match="Y has shape"):
        Regressor(result.Y[:2], result.parameters, result.q, result.qd, result.qdd)
    with pytest.raises(ValueError, match="repeat"):
        Regressor(result.Y[:, :2], ("M1", "M1"), result.q, result.qd, result.qdd)
    assert armdyn.regressor is regressor and "regressor" in armdyn.__all__, "armdyn.regressor"
    assert armdyn.regressor(None, [0.1] * 3, [0.2] * 3, [0.3] * 3).parameters == result.parameters


def test_cli_json_is_the_python_result(capsys):
    args = [
        "erd:ur5",
        "--q",
        "0.1,-1,1.2,0,0.5,0",
        "--qd",
        "0.1,0,0,-0.2,0,0",
        "--qdd",
        "1,0,0,0,0,2",
    ]
    assert main(["regressor", *args, "--friction", "viscous,coulomb", "--armature", "--json"]) == 0
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert list(data) == ["robot", "q", "qd", "qdd", "parameters", "Y"], "the JSON keys, in order"
    assert out.err == "", "nothing on stderr"
    q, qd, qdd = [0.1, -1, 1.2, 0, 0.5, 0], [0.1, 0, 0, -0.2, 0, 0], [1, 0, 0, 0, 0, 2]
    expected = regressor("erd:ur5", q, qd, qdd, friction="viscous,coulomb", armature=True)
    assert data["robot"] == "ur5" and (data["q"], data["qd"], data["qdd"]) == (q, qd, qdd)
    assert data["parameters"] == list(expected.parameters), "parameters"
    np.testing.assert_array_equal(np.array(data["Y"]), expected.Y, err_msg="Y at full precision")


def test_cli_text_has_the_names_as_columns_and_a_row_per_joint(capsys):
    assert main(["regressor", "--q", "0.1,0.2,0.3", "--qd", "0,0,0", "--qdd", "1,0,0"]) == 0
    text = capsys.readouterr().out
    assert "gravity = (0, -9.81, 0) m/s²" in text, "the gravity used"
    assert "Y has 3 rows (τ1…τ3) and 30 columns" in text, "the sizes"
    headers = [line.split() for line in text.splitlines() if line.strip().startswith("M1")]
    assert headers and headers[0][:3] == ["M1", "MX1", "MY1"], "parameter names as headers"
    rows = [line for line in text.splitlines() if re.match(r"τ\d", line)]
    assert [r.split()[0] for r in rows[:3]] == ["τ1", "τ2", "τ3"], "one row per joint"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--q", "0,0"], "armdyn: error: --q '0,0' has 2 values; 3 are required"),
        (
            ["--q", "0,x,0"],
            "armdyn: error: --q '0,x,0': 'x' is not a number; comma-separated numbers are allowed",
        ),
        (
            ["--q", "0,0,0", "--friction", "viscous,dry"],
            "armdyn: error: --friction 'viscous,dry': 'dry' is not a friction kind; "
            "viscous, coulomb, offset or none are allowed",
        ),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(capsys, extra, message):
    argv = ["regressor", "--qd", "0,0,0", "--qdd", "0,0,0", *extra]
    if "--q" not in extra:
        argv += ["--q", "0,0,0"]
    assert main(argv) == 2, f"{extra}: exit 2"
    out = capsys.readouterr()
    assert out.err == message + "\n" and out.out == "", f"{extra}: one line on stderr only"
