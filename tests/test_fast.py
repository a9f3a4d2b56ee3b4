"""Generated closed-form code (armdyn.engine.fast) against plain Pinocchio calls, and its cache."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import run_armdyn

import armdyn
from armdyn.engine import batch, eligibility, fast
from armdyn.params import planar_arm, random_arm

GRAVITIES = [None, (0.0, 9.81, 0.0), (3.0, -7.0, 2.0), (0.0, 0.0, -9.81)]


def reference(robot, q):
    """M, B, C, G at one q from CRBA, C(q, e_k) and the gravity, written out plainly."""
    model, data, n = robot.model, robot.model.createData(), robot.n
    M = pin.crba(model, data, q).copy()
    for i in range(n):
        for j in range(i):
            M[i, j] = M[j, i]
    b = np.zeros((n, n, n))
    for k in range(n):
        v = np.zeros(n)
        v[k] = 1.0
        b[:, :, k] = pin.computeCoriolisMatrix(model, data, q, v)
    B = np.array([[2 * b[i, j, k] for j in range(n) for k in range(j + 1, n)]
                  for i in range(n)]).reshape(n, n * (n - 1) // 2)
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    return M, B, C, pin.computeGeneralizedGravity(model, data, q).copy()


def close(got, expected, case, rtol=1e-10):
    scale = max(np.abs(expected).max(initial=0.0), 1e-12)
    err = np.abs(np.asarray(got) - expected).max(initial=0.0)
    assert got.shape == expected.shape, f"{case}: shape {got.shape} != {expected.shape}"
    assert err <= rtol * scale, f"{case}: error {err:.3e} > {rtol:g} × {scale:.3e}"


def assert_matches_pinocchio(robot, form, Q, case):
    for s, q in enumerate(Q):
        for name, got, exp in zip("MBCG", (form.M[s], form.B[s], form.C[s], form.G[s]),
                                  reference(robot, q)):
            close(got, exp, f"{case}, sample {s}, {name}")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def compiled(robot):
    """The robot with its closed form built and in use (as a hot robot gets it)."""
    form = fast.closed_form(robot, build=True)
    assert form is not None, f"{robot.name}: closed form was not built"
    batch.work_of(robot).closed = form
    return robot


@pytest.mark.parametrize("gravity", GRAVITIES, ids=str)
def test_default_arm_batch_and_single_equal_pinocchio(gravity):
    robot = compiled(armdyn.load(gravity=gravity))
    Q = np.random.default_rng(4).uniform(-np.pi, np.pi, (40, 3))
    case = f"default arm, gravity {robot.gravity}"
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, f"{case}, batch")
    for s, q in enumerate(Q[:10]):
        one = armdyn.explicit_form(robot, q)
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(got, exp, f"{case}, single {s}, {name}")
        assert np.array_equal(one.gravity, robot.gravity), f"{case}: gravity reported"


@pytest.mark.parametrize("n", range(1, 7))
def test_random_arms_equal_pinocchio(n):
    gravity = tuple(float(x) for x in np.random.default_rng(n).uniform(-12, 12, 3))
    robot = compiled(armdyn.load(random_arm(n, seed=300 + n), gravity=gravity))
    Q = np.random.default_rng(n + 9).uniform(-np.pi, np.pi, (12, n))
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, f"random{n}, batch")
    for s, q in enumerate(Q[:4]):
        one = armdyn.explicit_form(robot, q)
        for name, got, exp in zip("MBCG", (one.M, one.B, one.C, one.G), reference(robot, q)):
            close(got, exp, f"random{n}, single {s}, {name}")


def test_code_is_cached_on_disk_and_reused_without_deriving(private_cache, monkeypatch):
    arm = random_arm(3, seed=7)
    first = fast.closed_form(armdyn.load(arm), build=True)
    files = list((private_cache / "fast").glob("*.py"))
    assert first is not None and len(files) == 1, f"one generated module on disk: {files}"

    def no_derivation(*_args, **_kwargs):
        raise AssertionError("derived again although the code was cached")

    monkeypatch.setattr("armdyn.symbolic.derivation.derive", no_derivation)
    again = fast.closed_form(armdyn.load(arm), build=False)  # a new Robot object
    assert again is not None and again.path == first.path, "the cached module is imported"


def test_gravity_and_parameters_key_the_cache():
    arm = random_arm(3, seed=8)
    keys = {fast.key(armdyn.load(arm)), fast.key(armdyn.load(arm, gravity=(0, 0, -9.81))),
            fast.key(armdyn.load(random_arm(3, seed=9)))}
    assert len(keys) == 3, "gravity and parameters give different keys"
    assert fast.key(armdyn.load(arm)) in keys, "the key is reproducible"


def test_a_form_that_differs_from_single_is_refused(private_cache):
    arm = random_arm(3, seed=12)
    form = fast.closed_form(armdyn.load(arm), build=True)
    text = form.path.read_text()
    assert '"B": _r[3:6]' in text, "form() slices B from rows 3–5"
    form.path.write_text(text.replace('"B": _r[3:6]', '"B": _r[6:9]', 1))
    assert fast.closed_form(armdyn.load(arm), build=False) is None, "form checked too"


def test_wrong_cached_code_is_refused_and_removed(private_cache):
    arm = random_arm(3, seed=10)
    form = fast.closed_form(armdyn.load(arm), build=True)
    text = form.path.read_text()
    form.path.write_text(text.replace("def single(q1, q2, q3):",
                                      "def single(q1, q2, q3):\n    q1 = q1 + 1e-3", 1))
    robot = armdyn.load(arm)
    assert fast.closed_form(robot, build=False) is None, "tampered code is not used"
    assert not form.path.exists(), "the wrong module is removed so it is generated again"
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, (6, 3))
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "after refusal")


def test_code_writable_by_others_is_never_imported(private_cache):
    arm = random_arm(3, seed=12)
    form = fast.closed_form(armdyn.load(arm), build=True)
    marker = private_cache / "ran"
    form.path.write_text(form.path.read_text() + f"\nopen({str(marker)!r}, 'w').close()\n")
    form.path.chmod(0o666)
    robot = armdyn.load(arm)
    assert fast.closed_form(robot, build=False) is None, "group/world-writable code unused"
    assert not marker.exists(), "the file was not executed"
    Q = np.random.default_rng(6).uniform(-np.pi, np.pi, (4, 3))
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "Pinocchio instead")


def test_generation_failure_falls_back_to_pinocchio(monkeypatch):
    def broken(*_args, **_kwargs):
        raise RuntimeError("generator broke")

    monkeypatch.setattr("armdyn.symbolic.codegen.batch_variants", broken)
    robot = armdyn.load(random_arm(2, seed=11))
    assert fast.closed_form(robot, build=True) is None, "no closed form when generation fails"
    monkeypatch.setattr(batch, "BATCH_BUILD_N", 1)
    Q = np.random.default_rng(6).uniform(-np.pi, np.pi, (5, 2))
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "fallback")


def test_only_arms_up_to_max_links_are_eligible():
    assert fast.closed_form(armdyn.load("erd:baxter"), build=True) is None, "19-joint URDF"
    big = armdyn.load(planar_arm(eligibility.MAX_LINKS + 1))
    assert fast.closed_form(big, build=True) is None, f"{eligibility.MAX_LINKS + 1} links"
    assert eligibility.eligible(armdyn.load(planar_arm(eligibility.MAX_LINKS))), "MAX_LINKS links"


def test_changed_model_gravity_is_noticed_by_a_batch():
    robot = compiled(armdyn.load(random_arm(3, seed=12)))
    robot.model.gravity.linear = np.array([1.0, -3.0, 0.5])
    assert not batch.work_of(robot).closed.gravity_matches(robot.model), "gravity changed"
    Q = np.random.default_rng(7).uniform(-np.pi, np.pi, (8, 3))
    assert_matches_pinocchio(robot, armdyn.explicit_form(robot, Q), Q, "changed gravity")


def test_cli_gravity_override_uses_the_code_built_for_that_gravity(private_cache):
    robot = armdyn.load(gravity=(1.0, -2.0, 3.0))
    assert fast.closed_form(robot, build=True) is not None, "built in this process"
    q = np.array([0.4, -1.1, 2.0])
    script = ("import json, sys, armdyn\nfrom armdyn.engine import batch\n"
              "r = armdyn.load(gravity=tuple(map(float, sys.argv[1].split(','))))\n"
              "f = armdyn.explicit_form(r, [0.4, -1.1, 2.0])\n"
              "print(json.dumps({'closed': batch.work_of(r).closed is not None,"
              " 'M': f.M.tolist(), 'B': f.B.tolist(), 'C': f.C.tolist(), 'G': f.G.tolist()}))")
    for gravity, cached in (("1,-2,3", True), ("0,-9.81,0", False)):
        run = subprocess.run([sys.executable, "-c", script, gravity], capture_output=True,
                             text=True, check=True)
        out = json.loads(run.stdout)
        assert out["closed"] is cached, f"gravity {gravity}: generated code used = {cached}"
        ref = reference(armdyn.load(gravity=tuple(map(float, gravity.split(",")))), q)
        for name, exp in zip("MBCG", ref):
            close(np.array(out[name]), exp, f"gravity {gravity}, {name}")
    cli = run_armdyn("explicit", "--q", "0.4,-1.1,2.0", "--gravity", "1,-2,3", "--json")
    assert cli.returncode == 0, cli.stderr
    got = json.loads(cli.stdout)
    for name, exp in zip("MBCG", reference(robot, q)):
        close(np.array(got[name]), exp, f"armdyn explicit --gravity 1,-2,3, {name}")
