"""The library installs no signal handler and touches no file descriptor 0–2; the CLI may.

The library is run in a fresh interpreter in which installing a signal handler, masking
signals or duplicating, replacing or closing file descriptors 0–2 raises, from before
``import armdyn`` on. The command line (``armdyn.cli.main``) makes SIGTERM unwind with
status 143 and drops native code's writes to fd 2, both only while a command runs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from armdyn.cli import main

GUARD = """
import os, signal, sys

def _refuse(what):
    def refuse(*args, **kwargs):
        raise AssertionError(f"the library called {what}{args}")
    return refuse

_dup, _dup2, _close = os.dup, os.dup2, os.close
os.dup = lambda fd: _refuse("os.dup")(fd) if fd in (0, 1, 2) else _dup(fd)
os.dup2 = lambda fd, fd2, inheritable=True: (
    _refuse("os.dup2")(fd, fd2) if {fd, fd2} & {0, 1, 2} else _dup2(fd, fd2, inheritable)
)
os.close = lambda fd: _refuse("os.close")(fd) if fd in (0, 1, 2) else _close(fd)
for name in ("signal", "pthread_sigmask", "set_wakeup_fd", "siginterrupt"):
    setattr(signal, name, _refuse(f"signal.{name}"))
FDS = [(os.fstat(fd).st_dev, os.fstat(fd).st_ino) for fd in range(3)]
SIGNALS = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
"""

LIBRARY = """
import tempfile
from pathlib import Path

import numpy as np

import armdyn
from armdyn.files import atomic_write_bytes, atomic_write_text

out = Path(tempfile.mkdtemp())
robot = armdyn.load("erd:ur5")
armdyn.explicit_form(robot, np.zeros(robot.n), "pinocchio")
armdyn.explicit_form("erd:ur5", np.zeros((3, robot.n)), "pinocchio")
armdyn.explicit_form(None, [0.1, 0.2, 0.3])
robot.explicit(np.zeros(robot.n), "pinocchio")
robot.torques(np.zeros(robot.n), np.ones(robot.n), np.ones(robot.n))
bad = out / "bad.urdf"
bad.write_text('<robot name="r"><link name="a"/><link name="b"/>'
               '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>'
               '</robot>')
try:
    armdyn.load(str(bad))
except armdyn.ArmdynError as exc:
    assert "<limit>" in str(exc), exc
else:
    raise AssertionError("a joint without limits is refused")
armdyn.export(None, "c", out / "c")
armdyn.export(None, "numpy", out / "numpy")
atomic_write_text(out / "a.txt", "text")
atomic_write_bytes(out / "b.bin", b"bytes")
assert [(os.fstat(fd).st_dev, os.fstat(fd).st_ino) for fd in range(3)] == FDS, "fds 0-2"
assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == SIGNALS, "handlers"
print("untouched")
"""


def _python(code: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, **kwargs
    )


def test_the_library_leaves_signals_and_standard_descriptors_alone():
    result = _python(GUARD + textwrap.dedent(LIBRARY))
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().endswith("untouched"), result.stdout
    noise = [x for x in result.stderr.splitlines() if not x.startswith("armdyn: building")]
    assert noise == [], f"nothing but build notes on stderr: {result.stderr[-2000:]!r}"


def test_the_command_line_restores_what_it_changes(tmp_path, capsys, monkeypatch):
    """In a process whose stderr is captured, main changes no descriptor at all."""
    dup2 = os.dup2

    def no_standard_fds(fd, fd2, inheritable=True):
        assert fd2 > 2 and fd > 2, "no dup2 onto or from fds 0-2 under capture"
        return dup2(fd, fd2, inheritable)

    before = signal.getsignal(signal.SIGTERM)
    with monkeypatch.context() as patch:  # undone before pytest's own capture moves fds
        patch.setattr(os, "dup2", no_standard_fds)
        assert main(["explicit", "--q", "0,0,0"]) == 0
        assert main(["explicit", str(tmp_path / "absent.toml"), "--q", "0"]) == 2
    assert signal.getsignal(signal.SIGTERM) is before, "SIGTERM's handler restored"
    assert capsys.readouterr().err.count("\n") == 1, "one error line"


COMMAND = """
import os, sys, time
import armdyn.cli
from armdyn.cli import explicit_cmd

real_run = explicit_cmd.run

def run(args):
    os.write(2, b"native noise\\n")
    print("python line", file=sys.stderr)
    if os.environ.get("TERMINATE"):
        try:
            os.kill(os.getpid(), 15)
            time.sleep(30)
        finally:
            print("finally ran", file=sys.stderr)
    return real_run(args)

explicit_cmd.run = run
status = armdyn.cli.main(["explicit", "absent.toml", "--q", "0"])
os.write(2, b"after\\n")
sys.exit(status)
"""


@pytest.mark.parametrize("debug", ["", "1"])
def test_the_command_line_drops_native_writes_to_fd_2(tmp_path, debug):
    env = {**os.environ, "ARMDYN_DEBUG": debug}
    result = _python(COMMAND, cwd=tmp_path, env=env)
    assert result.returncode == 2, result.stderr
    lines = [
        line
        for line in result.stderr.splitlines()
        if not line.startswith(("Traceback", " ", "native noise"))
    ]
    assert lines[0] == "python line" and lines[-1] == "after", result.stderr
    assert any(line.startswith("armdyn: error: absent.toml") for line in lines), result.stderr
    assert ("native noise" in result.stderr) == bool(debug), "dropped unless ARMDYN_DEBUG"


def test_sigterm_during_a_command_unwinds_with_status_143(tmp_path):
    result = _python(COMMAND, cwd=tmp_path, env={**os.environ, "TERMINATE": "1"})
    assert result.returncode == 143, result.stderr
    assert "finally ran" in result.stderr and "Traceback" not in result.stderr, result.stderr
