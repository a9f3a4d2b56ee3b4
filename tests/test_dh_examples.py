"""The shipped DH arms in urdf/: their URDFs are current, M, B, C, G equal an independent
evaluation, the two PUMA 560 tables are the same robot, the DH 3-link arm is the planar one,
the physical fixes move M as their comments say, and the commands work on them.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import armdyn
from armdyn.robot.paramfile import read_params
from armdyn.robot.urdf import urdf_string
from tests.helpers import REPO, run_armdyn
from tests.reference import dh_reference

DH_ARMS = ("rp_arm", "stanford", "scara", "puma560", "puma560_mdh", "three_link_dh")


def path_of(name: str):
    return REPO / "urdf" / f"{name}.toml"


def within_limits(arm, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = np.array([link.limits.lower for link in arm.links])
    hi = np.array([link.limits.upper for link in arm.links])
    return lo + (hi - lo) * rng.random((count, arm.n))


def relative_errors(a, b) -> dict[str, float]:
    """Return max |a − b| / max |b| of each term (a, b: explicit forms of a batch)."""
    return {
        t: float(
            np.max(np.abs(getattr(a, t) - getattr(b, t)))
            / max(float(np.max(np.abs(getattr(b, t)))), 1e-300)
        )
        for t in "MBCG"
    }


@pytest.mark.parametrize("name", DH_ARMS)
def test_shipped_urdf_is_what_the_generator_writes_now(name):
    committed = (REPO / "urdf" / f"{name}.urdf").read_text()
    assert committed == urdf_string(read_params(path_of(name))), (
        f"urdf/{name}.urdf is stale: regenerate with "
        f"armdyn urdf urdf/{name}.toml -o urdf/{name}.urdf"
    )


@pytest.mark.parametrize("name", DH_ARMS)
def test_shipped_arm_equals_an_independent_evaluation(name):
    arm = read_params(path_of(name))
    robot = armdyn.load(path_of(name))
    for q in within_limits(arm, 10):
        got = armdyn.explicit_form(robot, q)
        ref = dh_reference(arm, q, robot.gravity)
        floor = 1e-15 * float(np.max(np.abs(ref[0])))
        for term, value, expected in zip("MBCG", (got.M, got.B, got.C, got.G), ref):
            scale = float(np.max(np.abs(expected))) if expected.size else 0.0
            err = float(np.max(np.abs(value - expected))) if expected.size else 0.0
            assert err <= 1e-12 * scale + floor, f"{name} q={q}: {term} off by {err:.3g}"


@pytest.mark.parametrize("name", DH_ARMS)
def test_shipped_urdf_gives_the_same_dynamics(name):
    robot = armdyn.load(path_of(name))
    from_urdf = armdyn.load(REPO / "urdf" / f"{name}.urdf", gravity=robot.gravity)
    q = within_limits(robot.dh, 20, seed=1)
    errors = relative_errors(armdyn.explicit_form(from_urdf, q), armdyn.explicit_form(robot, q))
    assert max(errors.values()) < 1e-12, f"{name}: the .urdf and the .toml differ: {errors}"


def test_puma_standard_and_modified_dh_are_the_same_robot():
    dh, mdh = armdyn.load(path_of("puma560")), armdyn.load(path_of("puma560_mdh"))
    q = within_limits(dh.dh, 200, seed=2)
    errors = relative_errors(armdyn.explicit_form(mdh, q), armdyn.explicit_form(dh, q))
    assert max(errors.values()) < 1e-12, f"PUMA 560 dh vs mdh: {errors}"
    tip = [dh.model.getFrameId("tip"), mdh.model.getFrameId("tip")]
    for qi in q[:10]:
        placements = []
        for robot, frame in zip((dh, mdh), tip):
            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, qi)
            placements.append(data.oMf[frame].translation.copy())
        assert np.allclose(*placements, rtol=0, atol=1e-12), f"same wrist centre at {qi}"


def test_three_link_dh_is_the_planar_seed_arm():
    dh, planar = (
        armdyn.load(path_of("three_link_dh")),
        armdyn.load(REPO / "urdf" / "three_link.toml"),
    )
    assert np.array_equal(dh.gravity, planar.gravity), "gravity [0, -9.81, 0]"
    q = np.random.default_rng(3).uniform(-3, 3, (200, 3))
    errors = relative_errors(armdyn.explicit_form(dh, q), armdyn.explicit_form(planar, q))
    assert max(errors.values()) < 1e-12, f"DH table vs planar file: {errors}"


def patched(robot, link: int, mass: float | None, moments):
    """Return a copy of a loaded DH robot holding a published (refused) inertia of one link.

    The copy is a plain Pinocchio robot (no DH table), so every engine evaluates it as is.
    """
    arm = robot.dh
    com, _ = arm.body_inertia(link - 1)
    rot = arm.frame_offset(link - 1)[:3, :3]
    model = robot.model.copy()
    body = model.inertias[link]
    model.inertias[link] = pin.Inertia(
        body.mass if mass is None else mass, com, rot @ np.diag(moments) @ rot.T
    )
    return dataclasses.replace(robot, model=model, dh=None, urdf_text="")


def test_puma_physical_fixes_move_m_as_the_file_says():
    shipped = armdyn.load(path_of("puma560"))
    q = within_limits(shipped.dh, 2000)
    ours = armdyn.explicit_form(shipped, q)
    link1 = patched(shipped, 1, 0.0, [0.0, 0.35, 0.0])
    errors = relative_errors(ours, armdyn.explicit_form(link1, q))
    assert max(errors.values()) < 1e-14, f"link 1: M, B, C, G unchanged: {errors}"
    link3 = patched(shipped, 3, None, [0.066, 0.086, 0.0125])
    published = armdyn.explicit_form(link3, q)
    change = np.zeros((6, 6))
    change[0, 0] = 0.0025
    change[1, 1] = change[1, 2] = change[2, 1] = change[2, 2] = -0.0025
    assert np.allclose(ours.M - published.M, change, rtol=0, atol=1e-13), "link 3: ΔM"
    share = 0.0025 / np.max(np.abs(published.M))
    assert 0.0005 < share < 0.0007, f"link 3: 0.06 % of M's largest entry, got {share:.2%}"
    for term in "BCG":
        assert np.allclose(getattr(ours, term), getattr(published, term), rtol=0, atol=1e-13), (
            f"link 3: {term} unchanged"
        )


def test_stanford_physical_fix_moves_m_as_the_file_says():
    shipped = armdyn.load(path_of("stanford"))
    published = patched(shipped, 5, None, [0.003, 0.0004, 0.0])
    q = within_limits(shipped.dh, 2000)
    ours, theirs = armdyn.explicit_form(shipped, q), armdyn.explicit_form(published, q)
    bounds = {"M": (8.7e-4, 5.2e-6), "B": (2.6e-3, 1.6e-5), "C": (8.7e-4, 1.1e-5)}
    for term, (absolute, relative) in bounds.items():
        diff = float(np.max(np.abs(getattr(ours, term) - getattr(theirs, term))))
        largest = float(np.max(np.abs(getattr(theirs, term))))
        assert 0.9 * absolute < diff <= 1.01 * absolute, f"link 5: {term} moves {diff:.3g}"
        assert diff / largest <= 1.01 * relative, f"link 5: {term} moves {diff / largest:.3g}"
    assert np.array_equal(ours.G, theirs.G), "link 5: G unchanged"


@pytest.mark.parametrize("name", ["scara", "stanford"])
def test_commands_work_on_shipped_arms(tmp_path, name):
    robot = armdyn.load(path_of(name))
    q = within_limits(robot.dh, 1, seed=5)[0]
    text = ",".join(repr(float(x)) for x in q)
    result = run_armdyn("explicit", str(path_of(name)), "--q", text, "--json")
    assert result.returncode == 0, f"{name}: explicit: {result.stderr}"
    out = json.loads(result.stdout)
    expected = armdyn.explicit_form(robot, q)
    assert np.allclose(out["M"], expected.M, rtol=1e-14, atol=0), f"{name}: explicit --json M"
    urdf = tmp_path / f"{name}.urdf"
    result = run_armdyn("urdf", str(path_of(name)), "-o", str(urdf))
    assert result.returncode == 0 and urdf.read_text() == robot.urdf, f"{name}: urdf"
    html = tmp_path / f"{name}.html"
    result = run_armdyn("view", str(path_of(name)), "--html", str(html))
    assert result.returncode == 0 and html.stat().st_size > 1000, f"{name}: view: {result.stderr}"


def test_the_benchmarks_puma_is_the_shipped_file():
    from armdyn.bench.batch import PUMA560

    assert (REPO / "urdf" / "puma560.toml").read_text() == Path(PUMA560).read_text(), (
        "urdf/puma560.toml and src/armdyn/data/puma560.toml (armdyn bench's PUMA 560) "
        "must be identical"
    )
