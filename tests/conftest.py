"""Shared test set-up: one kernel cache for the whole run, and common helpers."""

from __future__ import annotations

import fcntl
import io
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

# One fresh kernel cache for the run, never ~/.cache: xdist's workers inherit it from the
# controller (so a kernel compiled by one worker is loaded by the other), as do the CLI
# subprocesses. Tests that need an empty cache use the ``private_cache`` fixture.
os.environ.setdefault("ARMDYN_CACHE_DIR", tempfile.mkdtemp(prefix="armdyn-test-cache-"))
# Bytecode is kept even where the environment says not to (PYTHONDONTWRITEBYTECODE): the
# test modules pytest rewrites and armdyn's own modules are then compiled once, not in
# every worker and every armdyn subprocess. The files go to the __pycache__ folders git
# ignores.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

REPO = Path(__file__).resolve().parents[1]


ZYGOTE = REPO / "tests" / "armdyn_zygote.py"
_zygote: dict = {}


def _zygote_socket() -> socket.socket:
    """Return the control socket of this test process's zygote (armdyn_zygote.py), started once."""
    proc = _zygote.get("proc")
    if proc is None or proc.poll() is not None:
        mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        proc = subprocess.Popen(
            [sys.executable, str(ZYGOTE), str(theirs.fileno())],
            pass_fds=[theirs.fileno()],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            cwd=REPO,
        )
        theirs.close()
        _zygote.update(proc=proc, socket=mine)
    return _zygote["socket"]


def stop_zygote() -> None:
    """Stop this test process's zygote, if it runs (conftest's session fixture calls it)."""
    proc = _zygote.pop("proc", None)
    if proc is not None:
        _zygote.pop("socket").close()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class ArmdynPopen(subprocess.Popen):
    """``python -m armdyn ARGS`` as a ``subprocess.Popen``, forked from the test's zygote.

    The child is the zygote's, not ours: its pid, pipes, signals, session and exit status
    work as for any Popen (the zygote reports the wait status on a socket of its own).
    ``memory`` caps its address space [bytes] as RLIMIT_AS would a fresh interpreter's.
    """

    def __init__(self, args: Sequence[str], memory: int | None = None, **kwargs) -> None:  # noqa: D107
        self._memory = memory
        self._status = b""
        super().__init__([sys.executable, "-m", "armdyn", *args], **kwargs)

    def _execute_child(  # noqa: D102, PLR0913 - subprocess.Popen's own contract
        self,
        args,
        executable,
        preexec_fn,
        close_fds,
        pass_fds,
        cwd,
        env,
        startupinfo,
        creationflags,
        shell,
        p2cread,
        p2cwrite,
        c2pread,
        c2pwrite,
        errread,
        errwrite,
        restore_signals,
        gid,
        gids,
        uid,
        umask,
        start_new_session,
        process_group,
    ):
        if preexec_fn is not None or pass_fds or shell or executable:
            raise ValueError("ArmdynPopen takes no preexec_fn, pass_fds, shell or executable")
        mine, theirs = socket.socketpair()
        request = {
            "args": list(args[3:]),
            "cwd": os.fspath(cwd if cwd is not None else os.getcwd()),
            "env": dict(os.environ if env is None else env),
            "session": bool(start_new_session),
            "memory": self._memory,
        }
        fds = [theirs.fileno()] + [
            own if fd == -1 else fd for own, fd in enumerate((p2cread, c2pwrite, errwrite))
        ]
        socket.send_fds(_zygote_socket(), [json.dumps(request).encode()], fds)
        theirs.close()
        self._socket = mine
        self.pid = int(self._line(block=True))
        self._child_created = True
        self._close_pipe_fds(p2cread, p2cwrite, c2pread, c2pwrite, errread, errwrite)

    def _line(self, block: bool) -> bytes | None:
        """Return the next line the zygote wrote for this child, None if none is ready."""
        while b"\n" not in self._status:
            if not block and not select.select([self._socket], [], [], 0)[0]:
                return None
            chunk = self._socket.recv(64)
            if not chunk:
                return b"65280"  # the zygote is gone: exit status 255
            self._status += chunk
        line, self._status = self._status.split(b"\n", 1)
        return line

    def _try_wait(self, wait_flags):
        line = self._line(block=not wait_flags & os.WNOHANG)
        if line is None:
            return 0, 0
        self._socket.close()
        return self.pid, int(line)

    def _internal_poll(self, _deadstate=None, **_unused):
        if self.returncode is None and self._waitpid_lock.acquire(False):
            try:
                if self.returncode is None:
                    pid, status = self._try_wait(os.WNOHANG)
                    if pid == self.pid:
                        self._handle_exitstatus(status)
            finally:
                self._waitpid_lock.release()
        return self.returncode


def run_armdyn(
    *args: str,
    cwd: str | os.PathLike[str] | None = None,
    timeout: float = 300,
    memory: int | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run ``python -m armdyn ARGS`` (forked from the zygote); return the completed process.

    On a timeout the child is killed and ``subprocess.TimeoutExpired`` raised, as
    ``subprocess.run`` does.
    """
    with ArmdynPopen(
        args,
        memory=memory,
        cwd=cwd or REPO,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="session", autouse=True)
def _zygote_stopped():
    """Stop the zygote this test process started, at the end of the run."""
    yield
    stop_zygote()


def toml_text(data: dict) -> str:
    """Write a dict of (nested lists of) strings as TOML, for solution files in tests."""

    def arr(v):
        if isinstance(v, list):
            return "[" + ", ".join(arr(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'

    return "".join(f"{k} = {arr(v)}\n" for k, v in data.items())


def _rx(a: float):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tr(x: float, z: float):
    t = np.eye(4)
    t[0, 3], t[2, 3] = x, z
    return t


def dh_frames(arm, q):
    """Return frames 1…n of a DH arm at q (4 × 4, base frame), straight from the table."""
    frames = []
    t = np.eye(4)
    for link, qi in zip(arm.links, q):
        theta = link.theta + (0.0 if link.joint == "prismatic" else qi)
        d = link.d + (qi if link.joint == "prismatic" else 0.0)
        if arm.convention == "dh":
            t = t @ _rz(theta) @ _tr(0.0, d) @ _tr(link.a, 0.0) @ _rx(link.alpha)
        else:
            t = t @ _rx(link.alpha) @ _tr(link.a, 0.0) @ _rz(theta) @ _tr(0.0, d)
        frames.append(t)
    return frames


def dh_potential(arm, q, gravity):
    """Return the potential energy −Σ m gᵀ p_c of a DH arm at q [J]."""
    total = 0.0
    for f, link in zip(dh_frames(arm, q), arm.links):
        total -= link.m * float(np.dot(gravity, f[:3, :3] @ np.array(link.com) + f[:3, 3]))
    return total


def _cross(a, b):
    """Return the cross product of two 3-vectors (numpy's np.cross is slow on one pair)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def dh_reference(arm, q, gravity):
    """Return (M, B, C, G) of a DH arm by its own numpy kinematics, independent of Pinocchio.

    The frames come straight from the table's fields; M = Σ m Jvᵀ Jv + Jωᵀ R I Rᵀ Jω plus the
    armature on the diagonal, G = −Σ m Jvᵀ g, and the velocity terms h(q, q̇) =
    Σ m Jvᵀ J̇v q̇ + Jωᵀ (I α + ω × I ω) evaluated at q̇ = e_j and e_j + e_k give
    C[:, j] = h(e_j) and B[:, (j,k)] = h(e_j + e_k) − h(e_j) − h(e_k).
    """
    n = arm.n
    q = np.asarray(q, dtype=float)
    frames = dh_frames(arm, q)  # joint i's axis: z of frame i − 1 (dh) or of frame i (mdh)
    joints = frames if arm.convention == "mdh" else [np.eye(4), *frames[:-1]]
    axes, points = [f[:3, 2] for f in joints], [f[:3, 3] for f in joints]
    revolute = [link.joint == "revolute" for link in arm.links]
    coms = [f[:3, :3] @ np.array(link.com) + f[:3, 3] for f, link in zip(frames, arm.links)]
    inertias = [f[:3, :3] @ link.inertia @ f[:3, :3].T for f, link in zip(frames, arm.links)]

    def jv(point, upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            cols[:, j] = _cross(axes[j], point - points[j]) if revolute[j] else axes[j]
        return cols

    def jw(upto):
        cols = np.zeros((3, n))
        for j in range(upto + 1):
            if revolute[j]:
                cols[:, j] = axes[j]
        return cols

    jvs = [jv(c, k) for k, c in enumerate(coms)]
    jws = [jw(k) for k in range(n)]
    M = np.diag([link.Jm * link.gear**2 for link in arm.links])
    G = np.zeros(n)
    for link, jvk, jwk, ik in zip(arm.links, jvs, jws, inertias):
        M = M + link.m * jvk.T @ jvk + jwk.T @ ik @ jwk
        G -= link.m * jvk.T @ np.asarray(gravity, dtype=float)

    pjvs = [jv(points[j], j - 1) if j > 0 else np.zeros((3, n)) for j in range(n)]

    def h(qd):
        # per joint j: the rate of its axis (it turns with the links before it) and of
        # its origin; then each link's acceleration and angular acceleration at q̈ = 0
        udots = [_cross(jws[j - 1] @ qd, axes[j]) if j > 0 else np.zeros(3) for j in range(n)]
        pdots = [pjv @ qd for pjv in pjvs]
        out = np.zeros(n)
        for k, (link, c) in enumerate(zip(arm.links, coms)):
            omega = jws[k] @ qd
            cdot = jvs[k] @ qd
            acc = np.zeros(3)
            alpha = np.zeros(3)
            for j in range(k + 1):
                udot = udots[j]
                if revolute[j]:
                    arm_rate = _cross(udot, c - points[j]) + _cross(axes[j], cdot - pdots[j])
                    acc += arm_rate * qd[j]
                    alpha += udot * qd[j]
                else:
                    acc += udot * qd[j]
            out += link.m * jvs[k].T @ acc
            out += jws[k].T @ (inertias[k] @ alpha + _cross(omega, inertias[k] @ omega))
        return out

    eye = np.eye(n)
    C = np.column_stack([h(eye[j]) for j in range(n)])
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.zeros((n, len(pairs)))
    for p, (j, k) in enumerate(pairs):
        B[:, p] = h(eye[j] + eye[k]) - C[:, j] - C[:, k]
    return M, B, C, G


def run_bounded(
    *args: str,
    cwd: str | os.PathLike[str] | None = None,
    timeout: float = 60,
    memory: int = 1 << 30,
) -> subprocess.CompletedProcess[str]:
    """Run ``armdyn ARGS`` with its address space capped (RLIMIT_AS) and a timeout.

    For hostile-input tests: a regression then fails (MemoryError, timeout) instead of
    exhausting the machine.
    """
    return run_armdyn(*args, cwd=cwd, timeout=timeout, memory=memory)


def assert_refused(result: subprocess.CompletedProcess[str], *needles: str, case: str) -> None:
    """Assert exit 2 with one line ``armdyn: error: …`` holding every needle, no traceback."""
    lines = result.stderr.splitlines()
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), (
        f"{case}: not one error line: {result.stderr[:2000]!r}"
    )
    assert "Traceback" not in result.stderr, f"{case}: traceback"
    for needle in needles:
        assert needle in lines[0], f"{case}: {needle!r} not in {lines[0]!r}"


# Headless Chromium for the browser tests (test_browser.py, test_explore_browser.py).
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


class Pages:
    """New pages of one headless Chromium, all in one browser context.

    A blank page stays open for the session, so the context's renderer process lives on
    and each later page reuses the scripts it has compiled (meshcat's 850 kB): a page
    loads with about half the CPU a page of its own context takes. Each page is still a
    new document with its own JavaScript state, and the pages that route requests (every
    test's offline handler) bypass the shared HTTP cache: Playwright's routing disables it.
    """

    def __init__(self, chromium) -> None:  # noqa: D107
        self.context = chromium.new_context()
        self.anchor = self.context.new_page()

    def new_page(self, viewport: dict[str, int]):
        """Return a new page of ``viewport`` ({"width": …, "height": …} [px])."""
        page = self.context.new_page()
        page.set_viewport_size(viewport)
        return page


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


def tree_of(pid: int) -> list:
    """Return the process ``pid`` and its descendants (psutil), [] once it is gone."""
    import psutil

    try:
        root = psutil.Process(pid)
        return [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def listening_addresses(pid: int) -> list:
    """Return the addresses the process tree of ``pid`` listens on."""
    import psutil

    return [
        c.laddr
        for p in tree_of(pid)
        for c in p.net_connections("inet")
        if c.status == psutil.CONN_LISTEN
    ]


def start_armdyn(*args: str, path: str, stderr=subprocess.PIPE):
    """Start ``armdyn ARGS`` (a server) in a session of its own; return (proc, line, match).

    ``line`` is the first line it printed and ``match`` that of its URL
    ``http://127.0.0.1:PORT/PATH`` in it (None if there is none).
    """
    proc = ArmdynPopen(
        args,
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
        start_new_session=True,
    )
    line = proc.stdout.readline()
    return proc, line, re.search(rf"http://127\.0\.0\.1:(\d+)/{path}", line)


def stop_server(proc: subprocess.Popen, what: str) -> None:
    """Send SIGTERM; assert exit status 0 and that no process of its tree is left."""
    import psutil

    pids = [p.pid for p in tree_of(proc.pid)]
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=20)
    assert proc.returncode == 0, f"{what} after SIGTERM: exit {proc.returncode}"
    deadline = time.monotonic() + 5
    while any(psutil.pid_exists(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p in pids if psutil.pid_exists(p)]
    assert left == [], f"{what} left processes {left} after SIGTERM"


# Explorer pages in Chromium (test_explore_browser.py, test_explore_page.py).
# The default arm, a URDF robot and a DH arm; the Panda (7 joints) for the timing and size
# tests, whose page takes a minute to build. A robot's tests share one xdist worker
# (loadgroup), where open_explorers loads its page once.
DEFAULT_GROUP = pytest.mark.xdist_group("explore-default")
EXPLORE_ROBOTS = [
    pytest.param(None, id="default", marks=DEFAULT_GROUP),
    pytest.param("erd:ur5", id="ur5", marks=pytest.mark.xdist_group("explore-ur5")),
    pytest.param(
        "urdf/stanford.toml", id="dh-stanford", marks=pytest.mark.xdist_group("explore-stanford")
    ),
]
EXPLORE_PANDA = "erd:panda"
PANDA_GROUP = pytest.mark.xdist_group("explore-panda")


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory, worker_id) -> Path:
    """A folder shared by every test process of the run (xdist workers included)."""
    base = tmp_path_factory.getbasetemp()
    folder = (base if worker_id == "master" else base.parent) / "shared"
    folder.mkdir(exist_ok=True)
    return folder


def built_once(folder: Path, name: str, make) -> Path:
    """Return ``folder/name``, made by ``make(path)`` once for all test processes.

    A file lock serialises the processes that need it: the first makes it, the others
    wait and reuse it (expensive outputs such as explorer pages are built once a run).
    """
    path = folder / name
    with open(folder / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            make(path)
    return path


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


class ExplorerPage:
    """An explorer page open in Chromium, offline, its console errors collected."""

    def __init__(self, browser, url: str, viewport=(1280, 800)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.errors, self.remote = [], []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.route("**/*", self._offline)
        self.page.goto(url)
        self.page.wait_for_function("() => document.body.dataset.ready === '1'", timeout=120_000)

    def _offline(self, route):
        if route.request.url.startswith(("file:", "data:", "http://127.0.0.1", "ws://127.")):
            return route.continue_()
        self.remote.append(route.request.url)
        return route.abort()

    def set(self, attr: str, values) -> None:
        """Set the sliders ``[attr=K]`` to ``values`` (value, then an input event)."""
        self.page.evaluate(
            "([attr, values]) => values.forEach((v, k) => { const s = "
            'document.querySelector(`input[type=range][${attr}="${k + 1}"]`);'
            " s.value = String(v); s.dispatchEvent(new Event('input')); })",
            [attr, [float(v) for v in values]],
        )

    def values(self, attr: str):
        """Return the values of the sliders ``[attr]`` (clamped to their ranges), an array."""
        return np.array(
            self.page.evaluate(
                f"() => [...document.querySelectorAll('input[{attr}]')].map(s => s.valueAsNumber)"
            )
        )

    def read(self, selector: str, key: str) -> dict:
        return self.page.evaluate(
            "([sel, key]) => Object.fromEntries([...document."
            "querySelectorAll(sel)].map(e => [e.getAttribute(key), "
            "[e.textContent, e.dataset.value]]))",
            [selector, key],
        )

    def canvas(self):
        """Return the scene's canvas as an RGB array in [0, 1]."""

        from PIL import Image

        self.page.evaluate(
            "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"
        )
        png = self.page.locator("#meshcat-pane canvas").screenshot()
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0

    def assert_clean(self, case: str) -> None:
        """Assert that the page has logged no console error and asked the network nothing."""
        assert self.errors == [], f"{case}: console errors {self.errors[:5]}"
        assert self.remote == [], f"{case}: the page asked the network for {self.remote}"

    def close(self, case: str) -> None:
        self.page.close()
        self.assert_clean(case)


_SHARED_EXPLORERS: dict = {}  # robot -> its ExplorerPage, open while its group's tests run


def _close_shared_explorers() -> None:
    while _SHARED_EXPLORERS:
        robot, explorer = _SHARED_EXPLORERS.popitem()
        explorer.close(robot or "default")


def _group(item: pytest.Item | None) -> str | None:
    mark = item.get_closest_marker("xdist_group") if item is not None else None
    return (mark.args[0] if mark.args else mark.kwargs.get("name")) if mark else None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Run each xdist_group's tests one after another, where its first test stands.

    xdist's loadgroup does so on its worker; without xdist this order keeps a group's
    shared page open for all its tests too.
    """
    first: dict[str, int] = {}
    place = []
    for k, item in enumerate(items):
        group = _group(item)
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
    if _SHARED_EXPLORERS and _group(nextitem) != _group(item):
        _close_shared_explorers()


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
        if robot not in _SHARED_EXPLORERS:
            _SHARED_EXPLORERS[robot] = ExplorerPage(browser, explore_pages(robot).as_uri())
        return _SHARED_EXPLORERS[robot]

    yield page
    _close_shared_explorers()


def explicit_json(robot: str | None, q) -> dict:
    """Return ``armdyn explicit ROBOT --q … --json`` (a separate process)."""
    res = run_armdyn(
        "explicit",
        *([robot] if robot else []),
        "--q",
        ",".join(repr(float(x)) for x in q),
        "--json",
    )
    assert res.returncode == 0, f"explicit {robot}: {res.stderr}"
    return json.loads(res.stdout)


def entries_by_name(robot, ref: dict) -> dict:
    """Return {entry name: (term, value, scale of its term)} of ``explicit --json``."""
    from armdyn.dynamics.form import entry_name

    n, out = robot.n, {}
    for term in "MBCG":
        values = np.array(ref[term], dtype=float).reshape(n, -1)
        scale = max(np.max(np.abs(values), initial=0.0), 1e-300)
        for i in range(n):
            for c in range(values.shape[1]):
                out[entry_name(term, i, c, n)] = (term, float(values[i, c]), scale)
    return out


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


def configurations(robot, count, seed):
    """Return ``count`` reproducible configurations within the joint limits (and ±π)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


@pytest.fixture(scope="session")
def random_q():
    """:func:`configurations`: (robot, count, seed) → configurations within the limits."""
    return configurations


def close(got, expected, case, rtol=1e-10, scale=None):
    """Assert max|got − expected| ≤ rtol · scale, naming the case.

    ``scale`` defaults to max|expected| (the term's largest magnitude).
    """
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape, f"{case}: shape {got.shape} != {expected.shape}"
    if scale is None:
        scale = max(np.abs(expected).max(initial=0.0), 1e-300)
    err = np.abs(got - expected).max(initial=0.0)
    assert err <= rtol * scale, f"{case}: error {err:.3e} > {rtol:g} × scale {scale:.3e}"


def finite_difference_terms(robot, q, step=1e-6):
    """Return M (CRBA), B, C (Christoffel symbols of central differences of M) and G (RNEA).

    Independent of armdyn's engines: only ``pin.crba`` and ``pin.rnea`` at zero velocity.
    """
    import pinocchio as pin

    model, data, n = robot.model, robot.model.createData(), robot.n

    def mass(x):
        m = pin.crba(model, data, x)
        return np.triu(m) + np.triu(m, 1).T

    dM = np.empty((n, n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = step
        dM[:, :, k] = (mass(q + e) - mass(q - e)) / (2 * step)
    b = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 1, 0))
    pairs = [(j, k) for j in range(n) for k in range(j + 1, n)]
    B = np.array([[2 * b[i, j, k] for j, k in pairs] for i in range(n)]).reshape(n, len(pairs))
    C = np.array([[b[i, j, j] for j in range(n)] for i in range(n)])
    return mass(q), B, C, pin.rnea(model, data, q, np.zeros(n), np.zeros(n))
