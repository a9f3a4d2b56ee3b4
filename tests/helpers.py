"""What the tests share besides fixtures (those are in conftest.py).

Running the command line:

- :func:`run_armdyn` runs ``armdyn ARGS`` in this process (``armdyn.cli.main``) and
  returns its exit status and what it printed: the way almost every CLI test runs it;
- :func:`run_armdyn_process` runs ``python -m armdyn ARGS`` (or the installed ``armdyn``)
  in a new interpreter, :func:`popen_armdyn` starts one and :func:`start_armdyn` starts a
  server that way: only for the few tests that need a process of their own (signals,
  servers, the entry point itself).

Assertions and small tools: :func:`assert_refused`, :func:`close`, :func:`toml_text`,
:func:`configurations`, :func:`built_once`, and the process-tree helpers of the servers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
ENTRY_POINT = Path(sys.executable).parent / "armdyn"  # the installed `armdyn` command


@dataclasses.dataclass
class Result:
    """What a command did: its exit status and the text it wrote to stdout and stderr."""

    args: list[str]
    returncode: int
    stdout: str
    stderr: str


class CommandTimeout(BaseException):
    """A command of :func:`run_armdyn` ran past its timeout.

    A BaseException, so that no ``except Exception`` of armdyn's turns it into an error line.
    """


@contextlib.contextmanager
def _environment(overrides: Mapping[str, str | None]) -> Iterator[None]:
    """Set (or, for None, remove) the variables ``overrides`` for the block; then restore all."""
    saved = dict(os.environ)
    for name, value in overrides.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


@contextlib.contextmanager
def _deadline(seconds: float, what: str) -> Iterator[None]:
    """Raise :class:`CommandTimeout` in the block once it has run ``seconds`` (SIGALRM).

    The alarm interrupts blocking system calls too (opening a FIFO, a wait). Only the main
    thread receives signals; elsewhere the block runs without a deadline.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def ring(signum: int, frame: object) -> None:
        raise CommandTimeout(f"{what}: still running after {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def run_armdyn(
    *args: str,
    env: Mapping[str, str | None] | None = None,
    cwd: str | os.PathLike[str] | None = None,
    timeout: float = 300,
) -> Result:
    """Run ``armdyn ARGS`` in this process; return its exit status, stdout and stderr.

    It calls ``armdyn.cli.main(args)`` as the ``armdyn`` command does, with ``sys.stdout``
    and ``sys.stderr`` captured, in the folder ``cwd`` (default: the repository, so that
    ``urdf/three_link.toml`` is found) and with the environment variables ``env`` set (a
    value None removes one); both are restored afterwards. Like a process it ends with an
    exit status: ``main``'s return value, a ``SystemExit``'s code (``--help``, argparse's
    errors) or 1 with the traceback on stderr for an uncaught exception.

    Raises:
        CommandTimeout: The command ran longer than ``timeout`` seconds.
    """
    from armdyn.cli import main

    argv = [os.fspath(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with (
        _environment(env or {}),
        contextlib.chdir(cwd if cwd is not None else REPO),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        _deadline(timeout, f"armdyn {' '.join(argv)}"),
    ):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        except Exception:  # noqa: BLE001 - what the interpreter does with an uncaught one
            traceback.print_exc(file=sys.stderr)
            code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):  # sys.exit("message")
        err.write(f"{code}\n")
        code = 1
    return Result(argv, code, out.getvalue(), err.getvalue())


def run_armdyn_process(
    *args: str,
    env: Mapping[str, str | None] | None = None,
    cwd: str | os.PathLike[str] | None = None,
    timeout: float = 300,
    entry_point: bool = False,
) -> Result:
    """Run ``python -m armdyn ARGS`` in a new interpreter (``entry_point``: the installed
    ``armdyn`` command); return its exit status, stdout and stderr.

    ``env`` and ``cwd`` as for :func:`run_armdyn`; stdin is empty. On a timeout the process
    is killed and ``subprocess.TimeoutExpired`` raised.
    """
    command = [str(ENTRY_POINT)] if entry_point else [sys.executable, "-m", "armdyn"]
    environment = dict(os.environ)
    for name, value in (env or {}).items():
        if value is None:
            environment.pop(name, None)
        else:
            environment[name] = value
    done = subprocess.run(
        [*command, *args],
        cwd=cwd if cwd is not None else REPO,
        env=environment,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return Result([os.fspath(a) for a in args], done.returncode, done.stdout, done.stderr)


def popen_armdyn(*args: str, **kwargs) -> subprocess.Popen:
    """Start ``python -m armdyn ARGS`` in a new interpreter, in the repository's folder.

    ``kwargs`` go to ``subprocess.Popen`` (stdout, stderr, text, start_new_session, …).
    """
    kwargs.setdefault("cwd", REPO)
    kwargs.setdefault("stdin", subprocess.DEVNULL)
    return subprocess.Popen([sys.executable, "-m", "armdyn", *args], **kwargs)


def start_armdyn(*args: str, path: str, stderr=subprocess.PIPE):
    """Start ``armdyn ARGS`` (a server) in a process and session of its own.

    Returns (proc, line, match): ``line`` is the first line it printed and ``match`` that
    of its URL ``http://127.0.0.1:PORT/PATH`` in it (None if there is none).
    """
    proc = popen_armdyn(
        *args, stdout=subprocess.PIPE, stderr=stderr, text=True, start_new_session=True
    )
    line = proc.stdout.readline()
    return proc, line, re.search(rf"http://127\.0\.0\.1:(\d+)/{path}", line)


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


def explicit_json(robot: str | None, q) -> dict:
    """Return the output of ``armdyn explicit ROBOT --q … --json``, read."""
    res = run_armdyn(
        "explicit",
        *([robot] if robot else []),
        "--q",
        ",".join(repr(float(x)) for x in q),
        "--json",
    )
    assert res.returncode == 0, f"explicit {robot}: {res.stderr}"
    return json.loads(res.stdout)


def assert_refused(result: Result, *needles: str, case: str) -> None:
    """Assert exit 2 with one line ``armdyn: error: …`` holding every needle, no traceback."""
    lines = result.stderr.splitlines()
    assert result.returncode == 2, f"{case}: exit {result.returncode}, stderr {result.stderr!r}"
    assert len(lines) == 1 and lines[0].startswith("armdyn: error: "), (
        f"{case}: not one error line: {result.stderr[:2000]!r}"
    )
    assert "Traceback" not in result.stderr, f"{case}: traceback"
    for needle in needles:
        assert needle in lines[0], f"{case}: {needle!r} not in {lines[0]!r}"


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


def toml_text(data: dict) -> str:
    """Write a dict of (nested lists of) strings as TOML, for solution files in tests."""

    def arr(v):
        if isinstance(v, list):
            return "[" + ", ".join(arr(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'

    return "".join(f"{k} = {arr(v)}\n" for k, v in data.items())


def configurations(robot, count, seed):
    """Return ``count`` reproducible configurations within the joint limits (and ±π)."""
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.model.lowerPositionLimit, -np.pi)
    hi = np.minimum(robot.model.upperPositionLimit, np.pi)
    return rng.uniform(lo, hi, (count, robot.n))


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


def xdist_group_of(item: pytest.Item | None) -> str | None:
    """Return the name of the item's ``xdist_group`` mark, None if it has none."""
    mark = item.get_closest_marker("xdist_group") if item is not None else None
    return (mark.args[0] if mark.args else mark.kwargs.get("name")) if mark else None
