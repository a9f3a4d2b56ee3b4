"""Floating bases (``--base fixed|floating``) and every robot of example-robot-data.

Every number is checked against Pinocchio called here directly: models built from the
same URDF (without a root joint for ``--base fixed``), or example-robot-data's own model;
B and C recovered from rnea at the unit and pair velocities.
"""

from __future__ import annotations

import json
import time

import example_robot_data
import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.robot.erd import erd_robots
from armdyn.robot.model import erd_urdf_path
from tests.helpers import assert_refused, run_armdyn

TOL = 1e-12  # relative to the term's largest magnitude


def _close(got, expected, case: str, tol: float = TOL, floor: float = 1e-300) -> None:
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape, f"{case}: shape {got.shape} != {expected.shape}"
    scale = max(float(np.abs(expected).max(initial=0.0)), floor)
    err = float(np.abs(got - expected).max(initial=0.0))
    assert err <= tol * scale, f"{case}: max error {err:.3g} > {tol:g} × {scale:.3g}"


def _rnea_terms(model: pin.Model, q: np.ndarray):
    """M, B, C, G from Pinocchio's rnea alone (unit and pair velocities, unit accelerations)."""
    data = model.createData()
    nv = model.nv
    zero, eye = np.zeros(nv), np.eye(nv)
    G = pin.rnea(model, data, q, zero, zero).copy()
    M = np.column_stack([pin.rnea(model, data, q, zero, e) - G for e in eye])
    unit = np.array([pin.rnea(model, data, q, e, zero) - G for e in eye])  # (nv, nv): row j
    pairs = [(j, k) for j in range(nv) for k in range(j + 1, nv)]
    B = np.empty((nv, len(pairs)))
    for p, (j, k) in enumerate(pairs):
        B[:, p] = pin.rnea(model, data, q, eye[j] + eye[k], zero) - G - unit[j] - unit[k]
    return M, B, unit.T, G


def _random_floating_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    quat = rng.normal(size=4)
    joints = rng.uniform(-1.0, 1.0, model.nq - 7)
    return np.concatenate([rng.uniform(-1.0, 1.0, 3), quat / np.linalg.norm(quat), joints])


@pytest.mark.parametrize("name", ["so100", "talos"])
def test_fixed_base_equals_the_urdf_without_a_root_joint(name):
    robot = armdyn.load(f"erd:{name}", base="fixed")
    path, _ = erd_urdf_path(name)
    model = pin.buildModelFromUrdf(str(path))  # no root joint: welded to the world
    assert robot.base == "fixed" and robot.n == robot.nq == model.nv, f"{name}: sizes"
    assert list(robot.model.names) == list(model.names), f"{name}: joints"
    q = np.random.default_rng(7).uniform(-1.0, 1.0, model.nq)
    form = armdyn.explicit_form(robot, q, engine="pinocchio")
    M, B, C, G = _rnea_terms(model, q)
    for term, got, want in zip("MBCG", (form.M, form.B, form.C, form.G), (M, B, C, G)):
        _close(got, want, f"{name} fixed {term}")
    data = model.createData()
    _close(form.G, pin.computeGeneralizedGravity(model, data, q), f"{name} fixed G, gravity")


@pytest.mark.parametrize("name", ["solo12", "go2", "talos"])
def test_floating_base_equals_example_robot_datas_model(name):
    robot = armdyn.load(f"erd:{name}")
    model = example_robot_data.load(name).model
    model.armature[:] = 0.0  # armdyn's M is the URDF's bodies (talos's SRDF adds rotors)
    assert robot.base == "floating", f"{name}: erd ships it floating"
    assert (robot.nq, robot.n) == (model.nq, model.nv), f"{name}: nq, nv"
    assert list(robot.model.names) == list(model.names), f"{name}: joint order"
    rng = np.random.default_rng(11)
    data = model.createData()
    for trial in range(2):
        q = _random_floating_q(model, rng)
        case = f"{name} trial {trial}"
        form = armdyn.explicit_form(robot, q, engine="pinocchio")
        M, B, C, G = _rnea_terms(model, q)
        _close(form.M, pin.crba(model, data, q), f"{case}: M = crba")
        _close(form.M, M, f"{case}: M = rnea columns")
        _close(form.B, B, f"{case}: B from rnea at pair velocities")
        _close(form.C, C, f"{case}: C from rnea at unit velocities")
        _close(form.G, pin.computeGeneralizedGravity(model, data, q), f"{case}: G")
        assert np.array_equal(form.M, form.M.T), f"{case}: M symmetric"
        assert np.linalg.eigvalsh(form.M).min() > 0.0, f"{case}: M positive definite"
        v = rng.normal(size=model.nv)
        lhs = form.velocity_torques(v) + form.G
        _close(lhs, pin.rnea(model, data, q, v, np.zeros(model.nv)), f"{case}: B[vv]+C[v²]+G")


def test_floating_batch_equals_one_configuration_at_a_time():
    robot = armdyn.load("erd:solo12")
    rng = np.random.default_rng(3)
    Q = np.array([_random_floating_q(robot.model, rng) for _ in range(3)])
    batch = armdyn.explicit_form(robot, Q, engine="pinocchio")
    for s, q in enumerate(Q):
        one = armdyn.explicit_form(robot, q, engine="pinocchio")
        for term in "MBCG":
            _close(getattr(batch, term)[s], getattr(one, term), f"row {s} {term}", 0.0)


def test_explicit_json_states_nq_nv_and_base():
    q = ",".join(["0", "0", "0.5", "0", "0", "0", "1"] + ["0.1"] * 12)
    out = run_armdyn("explicit", "erd:solo12", "--q", q, "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert (data["nq"], data["nv"], data["base"]) == (19, 18, "floating"), "solo12 json"
    model = example_robot_data.load("solo12").model
    qa = np.array([float(x) for x in q.split(",")])
    _close(data["G"], pin.computeGeneralizedGravity(model, model.createData(), qa), "json G")
    args = ("explicit", "erd:so100", "--base", "fixed", "--q", "0,0,0,0,0,0", "--json")
    fixed = json.loads(run_armdyn(*args).stdout)
    assert (fixed["nq"], fixed["nv"], fixed["base"]) == (6, 6, "fixed"), "so100 fixed json"
    text = run_armdyn("explicit", "erd:ur5", "--q", "0,0,0,0,0,0").stdout
    assert "base: fixed" in text, "the text states the base"


def test_floating_arm_from_parameters_adds_a_free_flyer():
    robot = armdyn.load(None, base="floating")
    assert (robot.base, robot.nq, robot.n) == ("floating", 10, 9), "3-link arm, floating"
    q = np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0, 0.4, 0.5, 0.6])
    form = armdyn.explicit_form(robot, q)
    v = np.linspace(-1.0, 1.0, 9)
    data = robot.model.createData()
    want = pin.rnea(robot.model, data, q, v, np.zeros(9))
    _close(form.velocity_torques(v) + form.G, want, "floating arm: B[vv]+C[v²]+G")
    fixed = armdyn.explicit_form(armdyn.load(None), q[7:])
    _close(form.M[6:, 6:], fixed.M, "the joints' block of M equals the fixed arm's M")


@pytest.mark.parametrize(
    ("args", "needles", "case"),
    [
        (
            ["explicit", "erd:solo12", "--q", ",".join(["0"] * 6 + ["2"] + ["0"] * 12)],
            ["quaternion", "(0, 0, 0, 2)"],
            "quaternion of norm 2",
        ),
        (
            ["explicit", "erd:solo12", "--q", "0,0,0"],
            ["19 are required", "floating base", "7 for the base", "quaternion"],
            "short q",
        ),
        (["explicit", "erd:ur5", "--base", "wobbly", "--q", "0"], ["fixed, floating"], "base"),
        (["explicit", "erd:hector", "--base", "fixed", "--q", "0"], ["no movable"], "hector"),
        (["explicit", "erd:iris", "--base", "fixed", "--q", "0"], ["no movable"], "iris"),
        (["derive", "erd:so100"], ["floating base", "--base fixed"], "derive floating"),
        (
            ["check", "erd:solo12", "--solution"],
            ["floating base", "--base fixed"],
            "check --solution floating",
        ),
        (["explicit", "erd:so10", "--q", "0"], ["did you mean 'so10"], "misspelt"),
        (
            ["regressor", "erd:so100", "--q", "0", "--qd", "0", "--qdd", "0"],
            ["13 are required", "floating base", "7 for the base", "--base fixed"],
            "regressor floating, short q",
        ),
        (["opspace", "erd:so100", "--q", "0"], ["13 are required", "floating base"], "opspace"),
        (["excite", "erd:so100", "-o", "x.csv"], ["floating base", "--base fixed"], "excite"),
        (["identify", "erd:so100", "x.csv"], ["floating base", "--base fixed"], "identify"),
    ],
)
def test_bad_floating_input_is_one_line_exit_2(args, needles, case):
    assert_refused(run_armdyn(*args), *needles, case=case)


def test_python_api_refuses_a_bad_base_and_quaternion():
    with pytest.raises(armdyn.ArmdynError, match="allowed: fixed, floating"):
        armdyn.load("erd:ur5", base="welded")
    robot = armdyn.load("erd:solo12")
    q = np.zeros(19)
    q[6] = 1.0 + 1e-5
    with pytest.raises(armdyn.ArmdynError, match="quaternion"):
        armdyn.explicit_form(robot, q)
    q[6] = 1.0 + 1e-7  # within 1e-6 of 1: allowed
    assert armdyn.explicit_form(robot, q).M.shape == (18, 18), "norm within tolerance"


def test_kept_robots_are_keyed_by_their_base():
    fixed, floating = armdyn.load("erd:so100", base="fixed"), armdyn.load("erd:so100")
    assert (fixed.base, floating.base) == ("fixed", "floating"), "each base its own robot"
    assert armdyn.load("erd:so100", base="fixed") is fixed, "kept: the same robot"


def test_check_works_on_a_floating_robot():
    out = run_armdyn("check", "erd:solo12", "--samples", "3", "--json")
    assert out.returncode == 0, out.stdout[-2000:]
    data = json.loads(out.stdout)
    terms = {row["term"] for row in data["checks"]}
    assert any("Mdot" in t for t in terms) and any("pair" in t for t in terms), terms


@pytest.mark.slow
def test_every_urdf_robot_of_example_robot_data_loads():
    start = time.monotonic()
    listed = [r for r in erd_robots() if r.supported]
    assert len(listed) == 71, f"71 URDF robots, not {len(listed)}"
    for entry in listed:
        robot = armdyn.load(f"erd:{entry.name}")
        assert robot.base == entry.base, f"{entry.name}: base as listed"
        assert robot.n == entry.joints + 6 * (entry.base == "floating"), f"{entry.name}: nv"
        if robot.n <= 12:
            q = pin.neutral(robot.model)
            form = armdyn.explicit_form(robot, q, engine="pinocchio")
            data = robot.model.createData()
            v = np.linspace(-1.0, 1.0, robot.n)
            want = pin.rnea(robot.model, data, q, v, np.zeros(robot.n))
            _close(form.velocity_torques(v) + form.G, want, f"{entry.name}: identity", 1e-10, 1.0)
    assert time.monotonic() - start < 60, "loading every robot takes under a minute"


def _legs_of_talos() -> pin.Model:
    """Talos's root and first 12 joints with their bodies, as example-robot-data's talos_legs.

    Built here from erd's full talos model, joint by joint (erd's own talos_legs also adds
    its frames with append_inertia, which counts the 0.01 kg sole links twice).
    """
    full = example_robot_data.load("talos").model
    legs = pin.Model()
    for jid in range(1, 14):
        joint = full.joints[jid]
        new = legs.addJoint(
            full.parents[jid],
            getattr(pin, joint.shortname())(),
            full.jointPlacements[jid],
            full.names[jid],
        )
        legs.appendBodyToJoint(new, full.inertias[jid], pin.SE3.Identity())
    return legs


@pytest.mark.parametrize("base", ["floating", "fixed"])
def test_talos_legs_keeps_the_joints_example_robot_data_keeps(base):
    robot = armdyn.load("erd:talos_legs", base=base)
    model = _legs_of_talos()
    erd_names = list(example_robot_data.load("talos_legs").model.names)
    assert list(model.names) == erd_names, "the reference has erd's joints"
    rng = np.random.default_rng(5)
    q = _random_floating_q(model, rng)
    if base == "fixed":  # the same legs welded: the reference at the identity base pose
        q[:7] = [0, 0, 0, 0, 0, 0, 1]
    names = erd_names[2:] if base == "fixed" else erd_names[1:]
    assert list(robot.joint_names) == names, f"talos_legs {base}: joints"
    form = armdyn.explicit_form(robot, q[7:] if base == "fixed" else q, engine="pinocchio")
    M = pin.crba(model, model.createData(), q)
    want = M[6:, 6:] if base == "fixed" else M
    _close(form.M, want, f"talos_legs {base}: M")


def test_view_places_a_floating_base(tmp_path):
    q = ",".join(["0", "0", "0.3", "0", "0", "0.6", "0.8"] + ["0.2"] * 12)
    page = tmp_path / "solo.html"
    out = run_armdyn("view", "erd:solo12", "--html", str(page), "--q", q)
    assert out.returncode == 0 and page.is_file(), f"view floating: {out.stderr[-500:]}"


def test_default_check_samples_fit_the_work_budget():
    from armdyn.check.crosscheck import MIN_SAMPLES, fitted_samples
    from armdyn.limits import DEFAULT_SAMPLES, MAX_CHECK_WORK, check_cost

    assert fitted_samples(6) == DEFAULT_SAMPLES, "small robots: the default"
    room = MAX_CHECK_WORK // check_cost(39) - (3 + 2 * 39)
    assert fitted_samples(39) == room == 81, "alex_psyonic_hands: as many as fit"
    assert fitted_samples(101) == MIN_SAMPLES, "tiago_dual: never below the minimum"
    refused = run_armdyn("check", "erd:alex_psyonic_hands", "--samples", "500")
    assert_refused(refused, "--samples 81 or fewer fits", case="explicit samples over budget")


@pytest.mark.slow
def test_default_check_of_a_large_robot_runs():
    out = run_armdyn("check", "erd:alex_psyonic_hands", "--json")
    assert out.returncode == 0, out.stdout[-1000:]
    data = json.loads(out.stdout)
    assert data["samples"]["random"] == 81, data["samples"]


@pytest.mark.parametrize("verb", ["operational_space", "regressor"])
def test_python_verbs_refuse_a_bad_quaternion_in_one_configuration(verb):
    robot = armdyn.load("erd:solo12")
    q = np.zeros(robot.model.nq)
    q[6] = 2.0  # quaternion (0, 0, 0, 2)
    v = np.zeros(robot.n)
    args = (robot, q) if verb == "operational_space" else (robot, q, v, v)
    with pytest.raises(armdyn.ArmdynError, match=r"quaternion.*\(0, 0, 0, 2\)"):
        getattr(armdyn, verb)(*args)
