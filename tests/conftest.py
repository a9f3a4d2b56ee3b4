"""Fixtures and hooks of the test run; the helpers tests import are in helpers.py,
reference.py (independent references) and pages.py (pages in Chromium).

At import: one kernel cache for the whole run, and bytecode always written.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import (
    built_once,
    close,
    configurations,
    run_armdyn,
    xdist_group_of,
)
from tests.pages import (
    CHROMIUM,
    CHROMIUM_ARGS,
    SHARED_EXPLORERS,
    ExplorerPage,
    Pages,
    close_shared_explorers,
)

# One fresh kernel cache for the run, never ~/.cache: xdist's workers inherit it from the
# controller (so a kernel compiled by one worker is loaded by the other), as do the few
# armdyn processes. Tests that need an empty cache use the ``private_cache`` fixture.
os.environ.setdefault("ARMDYN_CACHE_DIR", tempfile.mkdtemp(prefix="armdyn-test-cache-"))
# Bytecode is kept even where the environment says not to (PYTHONDONTWRITEBYTECODE): the
# test modules pytest rewrites and armdyn's own modules are then compiled once, not in
# every worker and every subprocess. The files go to the __pycache__ folders git ignores.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)


@pytest.fixture(scope="session")
def browser():
    """Return headless Chromium's :class:`Pages`, one Chromium per test process.

    Without Chromium or playwright the browser tests fail under ARMDYN_CI=1 and are
    skipped otherwise.
    """
    why = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        why = f"playwright is not installed ({exc})"
    if why is None and not os.path.exists(CHROMIUM):
        why = f"{CHROMIUM} is missing (apt-get install -y chromium)"
    if why is None:
        pw = sync_playwright().start()
        try:
            chromium = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        except Exception as exc:  # noqa: BLE001 - any launch failure means no browser
            pw.stop()
            why = f"chromium does not start: {str(exc).splitlines()[0]}"
    if why is not None:
        if os.environ.get("ARMDYN_CI") == "1":
            pytest.fail(f"browser tests need Chromium under ARMDYN_CI=1: {why}")
        pytest.skip(why)
    yield Pages(chromium)
    chromium.close()
    pw.stop()


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory, worker_id) -> Path:
    """A folder shared by every test process of the run (xdist workers included)."""
    base = tmp_path_factory.getbasetemp()
    folder = (base if worker_id == "master" else base.parent) / "shared"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def explore_pages(shared_dir):
    """Build each robot's explorer page once a run (``armdyn explore ROBOT --html``); a getter."""

    def make(robot: str | None, path: Path) -> None:
        res = run_armdyn("explore", *([robot] if robot else []), "--html", str(path), timeout=1500)
        assert res.returncode == 0, f"explore {robot}: {res.stderr[-2000:]}"

    def page(robot: str | None) -> Path:
        name = f"{(robot or 'default').replace(':', '_').replace('/', '_')}.html"
        return built_once(shared_dir, name, lambda path: make(robot, path))

    return page


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Run each xdist_group's tests one after another, where its first test stands.

    xdist's loadgroup does so on its worker; without xdist this order keeps a group's
    shared page open for all its tests too.
    """
    first: dict[str, int] = {}
    place = []
    for k, item in enumerate(items):
        group = xdist_group_of(item)
        place.append(k if group is None else first.setdefault(group, k))
    order = sorted(range(len(items)), key=place.__getitem__)
    items[:] = [items[k] for k in order]


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    """Close the shared explorer pages when the next test is of another xdist_group.

    An open meshcat page costs a tenth of a core while idle (its animation loop asks for
    every frame); a page needed again later is loaded again. It runs after pytest's own
    teardown, so a page that fails its close check fails this test only.
    """
    if SHARED_EXPLORERS and xdist_group_of(nextitem) != xdist_group_of(item):
        close_shared_explorers()


@pytest.fixture(scope="session")
def open_explorers(browser, explore_pages):
    """Open each robot's explorer page once per run of its tests; a getter by robot.

    For tests that set every slider they read (cells, torques, link frames, symbolic
    entries, the README screenshot) and leave the page as they found it otherwise: they
    share one loaded page (an explorer page takes seconds to load) and each checks it is
    clean. A robot's tests carry its xdist_group (DEFAULT_GROUP, EXPLORE_ROBOTS' marks),
    which runs them one after another on one worker; the page is closed after the last.
    """

    def page(robot: str | None) -> ExplorerPage:
        if robot not in SHARED_EXPLORERS:
            SHARED_EXPLORERS[robot] = ExplorerPage(browser, explore_pages(robot).as_uri())
        return SHARED_EXPLORERS[robot]

    yield page
    close_shared_explorers()


# -- engines and arrays (shared by the engine, codegen and check tests) -------------------
@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """A fresh, empty ``ARMDYN_CACHE_DIR`` (the kernel cache) for one test; returns its path."""
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


# planar arms of random parameters and gravity, DH arms with prismatic joints and armature
SAMPLE_ROBOTS = [*(f"planar{n}" for n in range(1, 8)), "urdf/rp_arm.toml", "urdf/stanford.toml"]
SAMPLE_ROBOTS += ["mdh-random4", "erd:ur5", "erd:panda"]


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """Run a test that takes ``sample_robot`` on every robot of SAMPLE_ROBOTS."""
    if "sample_robot" in metafunc.fixturenames:
        metafunc.parametrize("sample_robot", SAMPLE_ROBOTS, indirect=True, scope="session")


@pytest.fixture(scope="session")
def sample_robot(request):
    """The robot of SAMPLE_ROBOTS named by the test's parameter, loaded once a session."""
    import armdyn
    from armdyn.robot.dh import random_dh_arm
    from armdyn.robot.params import random_arm

    name = request.param
    if name.startswith("planar"):
        n = int(name[6:])
        gravity = tuple(np.random.default_rng(n).uniform(-12.0, 12.0, 3))
        return armdyn.load(random_arm(n, seed=300 + n), gravity=gravity)
    return armdyn.load(random_dh_arm(4, 2, "mdh") if name == "mdh-random4" else name)


@pytest.fixture(scope="session")
def assert_pinocchio():
    """Assert M, B, C, G at Q ((N, n) or (n,)) equal Pinocchio's to ``rtol`` of each term's
    largest magnitude (at least 1e-4 of all terms': a term of round-off), structural zeros
    exactly 0.0. Pinocchio is called here: crba, G, C[:, j] = rnea(q, e_j, 0) − G and
    B[:, (j,k)] = rnea(q, e_j + e_k, 0) − G − C[:, j] − C[:, k]."""
    import pinocchio as pin

    from armdyn.dynamics.form import pairs
    from armdyn.dynamics.structure import zero_masks

    def check(robot, Q, got, case: str, rtol: float = 1e-10) -> None:
        model, data, n = robot.model, robot.model.createData(), robot.n
        Q, eye, p = np.reshape(Q, (-1, n)), np.eye(n), len(pairs(n))
        want = np.zeros((len(Q), n, 2 * n + p + 1))  # M | B | C | G
        for s, q in enumerate(Q):
            g = pin.computeGeneralizedGravity(model, data, q).copy()
            velocities = [*eye, *(eye[j] + eye[k] for j, k in pairs(n))]
            h = [pin.rnea(model, data, q, v, 0 * v) - g for v in velocities]
            b = [h[n + c] - h[j] - h[k] for c, (j, k) in enumerate(pairs(n))]
            M = pin.crba(model, data, q)
            want[s] = np.column_stack([np.triu(M) + np.triu(M, 1).T, *b, *h[:n], g])
        cuts = np.split(want, np.cumsum([n, p, n]), axis=2)
        floor = max(1e-4 * float(np.abs(want).max(initial=0.0)), 1e-300)  # terms of round-off
        for term, a, b, zero in zip("MBCG", got, cuts, (None, *zero_masks(n), None)):
            a = np.reshape(a, b.shape)
            close(a, b, f"{case}: {term}", rtol, max(float(np.abs(b).max(initial=0.0)), floor))
            assert zero is None or np.all(a[:, zero] == 0.0), f"{case}: {term}'s structural zeros"

    return check


@pytest.fixture(scope="session")
def random_q():
    """:func:`configurations`: (robot, count, seed) → configurations within the limits."""
    return configurations


TWO_LINK = {  # a planar 2-link arm: the operational-space tests' square task (xy)
    "name": "two_link",
    "links": [
        {"L": 1.1, "r": 0.45, "m": 2.5, "Izz": 0.21},
        {"L": 0.7, "r": 0.3, "m": 1.2, "Izz": 0.07},
    ],
}


@pytest.fixture
def two_link(tmp_path) -> Path:
    """Return the path of a 2-link parameters file (:data:`TWO_LINK`) in ``tmp_path``."""
    path = tmp_path / "two_link.toml"
    links = "".join(
        "[[links]]\n" + "".join(f"{k} = {v!r}\n" for k, v in link.items())
        for link in TWO_LINK["links"]
    )
    path.write_text(f'name = "{TWO_LINK["name"]}"\n{links}', encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def perturbed():
    """Return ``perturb(model, friction, seed=7)``: a copy with other physical inertias, and π.

    Masses ×1.1…1.4, centres of mass moved up to 2 cm, rotational inertias ×1.1…1.5 plus
    1…10 g·m² (still physical); π is the copy's standard parameters, then per joint j the
    friction (Fv, Fc, Fo) × (j + 1) (identification's order).
    """

    def perturb(model, friction, seed: int = 7):
        import pinocchio as pin

        rng = np.random.default_rng(seed)
        model = pin.Model(model)
        pi = []
        for i in range(1, model.njoints):
            old = model.inertias[i]
            mass = old.mass * rng.uniform(1.1, 1.4)
            lever = old.lever + rng.uniform(-0.02, 0.02, 3)
            turned = old.inertia * rng.uniform(1.1, 1.5) + rng.uniform(0.001, 0.01) * np.eye(3)
            model.inertias[i] = pin.Inertia(mass, lever, turned)
            pi.append(model.inertias[i].toDynamicParameters())
        pi += [np.array(friction, dtype=float) * (j + 1) for j in range(model.nv)]
        return model, np.concatenate(pi)

    return perturb
