"""The identified robot, its URDF and the result files (identify.physical, results, plot).

Checked against Pinocchio called here (its regressor, rnea and crba on models built from
the written files with ``pinocchio.buildModelFromXML``), numpy on every written
<inertial>, and tomllib / json reading the result files back.
"""

from __future__ import annotations

import json
import tomllib
import types

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import armdyn
from armdyn.errors import ArmdynError, ConfigurationError, InputFileError
from armdyn.identify.parameters import parameter_names, standard_parameters
from armdyn.identify.physical import identified_robot, identified_urdf, problems
from armdyn.identify.plot import plot
from armdyn.identify.results import toml_text, write

FINGERS = ("panda_finger_joint1", "panda_finger_joint2")


def perturbed(robot, seed: int, drive: int = 0) -> np.ndarray:
    """Return π of ``robot`` with every body changed but kept physical, then ``drive`` values.

    Mass × (1 + 0.3 u), centre of mass moved by ~2 cm, a random positive semidefinite
    inertia added about it: tr(S) 1 − S of a random second moment S ⪰ 0 (physical, and a
    sum of physical inertias is physical).
    """
    rng = np.random.default_rng(seed)
    model, values = robot.model, []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        A = rng.standard_normal((3, 3))
        second = 1e-3 * max(inertia.mass, 0.1) * A @ A.T / 9
        added = np.trace(second) * np.eye(3) - second
        body = pin.Inertia(
            inertia.mass * (1 + 0.3 * rng.random()) + 0.05,
            inertia.lever + 0.02 * rng.standard_normal(3),
            inertia.inertia + added,
        )
        values.append(body.toDynamicParameters())
    values.append(0.1 + rng.random(drive))
    return np.concatenate(values)


def samples(robot, seed: int, count: int = 4):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.5, 1.5, (3, robot.n)) for _ in range(count)]


def consistent_inertials(text: str, case: str) -> int:
    """Assert every <inertial> of a URDF is physical; return how many there are."""
    root = etree.fromstring(text.encode())
    count = 0
    for link in root.iterfind("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        count += 1
        mass = float(inertial.find("mass").get("value"))
        i = {
            k: float(inertial.find("inertia").get(k))
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        }
        inertia = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        moments = np.linalg.eigvalsh(inertia)
        name = link.get("name")
        if mass == 0 and not inertia.any():
            continue
        assert mass > 0, f"{case}: link {name} mass {mass}"
        assert moments[0] > 0, f"{case}: link {name} moments {moments}"
        assert moments[0] + moments[1] >= moments[2] * (1 - 1e-12), f"{case}: {name} {moments}"
    return count


def assert_same_dynamics(model_a, model_b, robot, case: str, seed: int = 3) -> None:
    """Assert crba and rnea of two models agree to 1e-12 relative at random states."""
    da, db = model_a.createData(), model_b.createData()
    for q, v, a in samples(robot, seed):
        Ma, Mb = pin.crba(model_a, da, q), pin.crba(model_b, db, q)
        scale = np.abs(Ma).max()
        assert np.allclose(Ma, Mb, rtol=0, atol=1e-12 * scale), f"{case}: crba"
        ta, tb = pin.rnea(model_a, da, q, v, a), pin.rnea(model_b, db, q, v, a)
        scale = np.abs(ta).max()
        assert np.allclose(ta, tb, rtol=0, atol=1e-12 * scale), f"{case}: rnea"


@pytest.fixture(scope="module")
def ur5():
    return armdyn.load("erd:ur5")


@pytest.fixture(scope="module")
def panda():
    return armdyn.load("erd:panda")


def test_standard_parameters_round_trip(ur5):
    names = parameter_names(ur5.model, ("viscous", "coulomb"), True)
    pi = perturbed(ur5, 1, drive=3 * ur5.n)
    robot = identified_robot(ur5, names, pi)
    got = standard_parameters(robot, ("viscous", "coulomb"), True)
    rigid_ia = [k for k, name in enumerate(names) if not name.startswith(("Fv", "Fc"))]
    assert np.allclose(got[rigid_ia], pi[rigid_ia], rtol=1e-13, atol=1e-15), "ur5: π round trip"
    assert robot.name == "ur5 (identified)", "ur5: name"
    assert ur5.model.inertias[1].mass != robot.model.inertias[1].mass, "ur5: the original kept"


def test_rnea_equals_regressor_times_values(ur5):
    names = parameter_names(ur5.model, (), True)
    pi = perturbed(ur5, 2, drive=ur5.n)
    robot = identified_robot(ur5, names, pi)
    model, data = ur5.model, ur5.model.createData()
    rigid = 10 * (model.njoints - 1)
    for q, v, a in samples(ur5, 5):
        Y = pin.computeJointTorqueRegressor(model, data, q, v, a)
        expected = Y @ pi[:rigid] + pi[rigid:] * a
        got = pin.rnea(robot.model, robot.model.createData(), q, v, a)
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12), "ur5: rnea = Y π̂"


@pytest.mark.parametrize("name", [None, "erd:ur5", "erd:panda"])
def test_urdf_reproduces_the_identified_model(name, tmp_path):
    """The default arm (from parameters: a generated URDF), UR5 and Panda (fixed links)."""
    original = armdyn.load(name)
    names = parameter_names(original.model)
    pi = perturbed(original, 7)
    robot = identified_robot(original, names, pi)
    path = tmp_path / "identified.urdf"
    path.write_text(robot.urdf)
    direct = pin.buildModelFromXML(path.read_text())
    direct.gravity.linear = original.gravity  # the default arm's gravity is along −y
    loaded = armdyn.load(str(path), gravity=original.gravity)
    for i in range(1, direct.njoints):
        got = direct.inertias[i].toDynamicParameters()
        want = pi[10 * (i - 1) : 10 * i]
        assert np.allclose(got, want, rtol=1e-12, atol=1e-14 * np.abs(want).max()), (
            f"{name}: body {i} of the written URDF"
        )
    assert_same_dynamics(direct, robot.model, original, f"{name}: pinocchio direct")
    assert_same_dynamics(loaded.model, robot.model, original, f"{name}: armdyn.load")
    assert consistent_inertials(robot.urdf, name) >= original.n, f"{name}: inertials written"
    q = samples(original, 9)[0][0]
    M = pin.crba(direct, direct.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    got = robot.explicit(q, engine="pinocchio").M
    assert np.allclose(got, M, rtol=0, atol=1e-12 * np.abs(M).max()), f"{name}: robot.explicit"


def test_panda_hand_is_split_among_its_links(panda):
    names = parameter_names(panda.model)
    pi = perturbed(panda, 11)
    text = identified_urdf(panda, panda, names, pi)
    root = etree.fromstring(text.encode())
    links = {link.get("name"): link for link in root.iterfind("link")}
    merged = [
        f.name for f in panda.model.frames if f.type == pin.FrameType.BODY and f.parentJoint == 7
    ]
    assert {"panda_link7", "panda_hand"} <= set(merged), "panda: link7 and hand merged"
    with_mass = [n for n in merged if links[n].find("inertial") is not None]
    assert "panda_hand" in with_mass and "panda_link7" in with_mass, "panda: both carry mass"
    consistent_inertials(text, "panda split")


def test_locked_joints_written_into_the_original(panda, tmp_path):
    lock = dict.fromkeys(FINGERS, 0.0)
    locked = armdyn.load("erd:panda", lock=lock)
    assert locked.n == 7, "panda locked: 7 joints"
    names = parameter_names(locked.model)
    pi = perturbed(locked, 13)
    text = identified_urdf(locked, panda, names, pi)
    path = tmp_path / "panda.urdf"
    path.write_text(text)
    assert pin.buildModelFromXML(text).nv == 9, "panda locked: the file keeps its fingers"
    again = armdyn.load(str(path), lock=lock)
    for i in range(1, again.model.njoints):
        got = again.model.inertias[i].toDynamicParameters()
        want = pi[10 * (i - 1) : 10 * i]
        assert np.allclose(got, want, rtol=1e-12, atol=1e-14 * np.abs(want).max()), (
            f"panda locked: body {i} reloaded with the lock"
        )
    root = etree.fromstring(text.encode())
    fingers = [k for k in root.iterfind("link") if "finger" in k.get("name")]
    assert all(f.find("inertial") is not None for f in fingers), "panda locked: fingers split"
    consistent_inertials(text, "panda locked")


def test_problems_name_the_body_and_numbers(ur5):
    names = parameter_names(ur5.model)
    good = standard_parameters(ur5)
    assert problems(names, good) == [], "ur5: nominal consistent"
    bad = good.copy()
    bad[10] = -1.5  # M2
    bad[20 + 4 : 20 + 10] = [1.0, 0, 1.0, 0, 0, 3.0]  # body 3: XX YY ZZ about the origin
    out = problems(names, bad, ur5.joint_names)
    assert len(out) == 2, f"ur5 bad: {out}"
    assert "body 2" in out[0] and "shoulder_lift_joint" in out[0] and "-1.5" in out[0], out[0]
    assert "body 3" in out[1] and "elbow_joint" in out[1], out[1]
    flat = good.copy()
    m, c = good[20], good[21:24] / good[20]
    shift = m * (c @ c * np.eye(3) - np.outer(c, c))
    com = np.diag([1.0, 1.0, -0.5])  # not positive definite about the centre of mass
    total = com + shift
    flat[24:30] = [total[0, 0], total[0, 1], total[1, 1], total[0, 2], total[1, 2], total[2, 2]]
    assert "not positive definite" in problems(names, flat)[0], "ur5: non-PD body 3"


def fake_result(robot, pi, names):
    """A stand-in for Identification with the fields write() reads."""
    obj = {
        "robot": 'ur5 "quoted" é\n\x7f',
        "samples": 100,
        "locked": [],
        "parameters": list(names),
        "base": [
            {"name": "b1", "combination": "ZZ1 + 0.5 M2", "value": 1.25, "std_percent": None},
            {"name": "b2", "combination": "MX2", "value": -1e-300, "std_percent": 3.5},
        ],
        "condition": None,
        "nrmse_fit": [0.1, 1e-7],
        "nrmse_nominal": [0.3, 2.0],
        "method": "consistent",
    }
    return types.SimpleNamespace(
        as_dict=lambda: obj,
        parameters=list(names),
        values=pi,
        nominal=standard_parameters(robot),
        model_robot=robot,
        **{k: v for k, v in obj.items() if k != "parameters"},
    )


def without_none(x):
    if isinstance(x, dict):
        return {k: without_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [without_none(v) for v in x]
    return x


def test_write_json_toml_urdf(ur5, tmp_path):
    names = parameter_names(ur5.model)
    pi = perturbed(ur5, 17)
    result = fake_result(ur5, pi, names)
    values = dict(zip(names, pi.tolist()))
    data = json.loads(write(tmp_path / "r.json", result).read_text())
    assert data["values"] == values, "json: values"
    assert data["nominal"] == dict(zip(names, standard_parameters(ur5).tolist())), "json: nominal"
    assert data["robot"] == result.robot and data["condition"] is None, "json: keys"
    back = tomllib.loads(write(tmp_path / "r.toml", result).read_text(encoding="utf-8"))
    assert back == without_none(data), "toml: read back equal (None left out)"
    text = write(tmp_path / "r.urdf", result).read_text()
    assert np.allclose([pin.buildModelFromXML(text).inertias[2].mass], [pi[10]], rtol=1e-15), (
        "urdf: mass of body 2"
    )


def test_toml_text_escapes():
    obj = {"a b": 'x"\\\t\u2603\U0001f600', "n": [1, 2.5, float("inf")], "t": {"k-1": -0.0}}
    assert tomllib.loads(toml_text(obj)) == obj, "toml: escapes and floats"


def test_write_refusals(ur5, tmp_path):
    names = parameter_names(ur5.model)
    bad = standard_parameters(ur5)
    bad[10] = -1.0
    result = fake_result(ur5, bad, names)
    with pytest.raises(ArmdynError, match=r"body 2.*--method consistent"):
        write(tmp_path / "bad.urdf", result)
    with pytest.raises(ConfigurationError, match=r"\.urdf, \.toml, \.json"):
        write(tmp_path / "r.yaml", result)
    with pytest.raises(InputFileError, match="does not exist"):
        write(tmp_path / "missing" / "r.json", result)
    assert list(tmp_path.iterdir()) == [], "refusals: nothing written"


def test_plot_png(ur5, tmp_path):
    t = np.linspace(0, 2, 400)
    measured = np.sin(np.outer(t, np.arange(1, ur5.n + 1)))
    series = types.SimpleNamespace(
        t=t, measured=measured, fitted=measured + 0.01, nominal=1.2 * measured, validation_start=300
    )
    result = types.SimpleNamespace(
        series=series, nrmse_fit=[0.01] * ur5.n, nrmse_nominal=[0.2] * ur5.n, model_robot=ur5
    )
    path = plot(result, tmp_path / "fit.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "plot: a PNG"
    assert 20_000 < len(data) < 2_000_000, f"plot: {len(data)} bytes"
    with pytest.raises(ConfigurationError, match="png"):
        plot(result, tmp_path / "fit.svg")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.png"], "plot: nothing else"
