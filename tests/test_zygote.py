"""The tests' forked ``armdyn`` (conftest.ArmdynPopen, armdyn_zygote.py) is a fresh one.

Every CLI test runs ``python -m armdyn`` forked from a zygote that has imported armdyn's
libraries; these tests hold it to a fresh interpreter: the same output, error lines and
exit status, signals, sessions, memory caps, environment and folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from conftest import REPO, ArmdynPopen, run_armdyn, run_bounded


def fresh(*args: str, cwd=REPO, env=None) -> subprocess.CompletedProcess[str]:
    """Run ``python -m armdyn ARGS`` in a new interpreter."""
    return subprocess.run(
        [sys.executable, "-m", "armdyn", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


@pytest.mark.parametrize(
    "args",
    [
        ["--version"],
        ["explicit", "--q", "0.1,0.2,0.3", "--json"],
        ["explicit", "--q", "0.1,x"],
        ["explicit", "erd:nosuch", "--q", "1"],
        ["frobnicate"],
        ["derive", "urdf/rp_arm.toml", "--format", "markdown"],
        ["check", "--samples", "3"],
    ],
    ids=lambda a: " ".join(a),
)
def test_forked_armdyn_prints_what_a_fresh_one_prints(args, tmp_path):
    forked = run_armdyn(*args, env=dict(os.environ, ARMDYN_CACHE_DIR=str(tmp_path / "forked")))
    new = fresh(*args, env=dict(os.environ, ARMDYN_CACHE_DIR=str(tmp_path / "fresh")))
    case = f"armdyn {' '.join(args)}"
    assert forked.returncode == new.returncode, (
        f"{case}: exit {forked.returncode} vs {new.returncode}"
    )
    assert forked.stdout == new.stdout, f"{case}: stdout differs:\n{forked.stdout}\n{new.stdout}"
    assert forked.stderr == new.stderr, f"{case}: stderr differs:\n{forked.stderr}\n{new.stderr}"


def test_environment_and_folder_are_the_requests(tmp_path):
    env = dict(os.environ, ARMDYN_DEBUG="1")
    forked = run_armdyn("explicit", "--q", "1", cwd=tmp_path, env=env)
    new = fresh("explicit", "--q", "1", cwd=tmp_path, env=env)
    assert forked.returncode == new.returncode == 2, f"bad --q: exit {forked.returncode}"
    assert "Traceback" in forked.stderr, "ARMDYN_DEBUG=1 reached the forked armdyn"
    out = tmp_path / "arm.urdf"
    made = run_armdyn("urdf", "-o", "arm.urdf", cwd=tmp_path)
    assert made.returncode == 0 and out.exists(), f"urdf -o in the request's folder: {made.stderr}"


def test_a_signal_reaches_the_forked_server_in_its_own_session():
    proc = ArmdynPopen(
        ["view", "--serve"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, f"--serve printed {line!r}"
        assert os.getsid(proc.pid) == proc.pid, "start_new_session: a session of its own"
        assert proc.poll() is None, "the server runs"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0, f"SIGINT: exit {proc.returncode}"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def test_a_kill_is_reported_as_the_signal():
    proc = ArmdynPopen(["view", "--serve"], stdout=subprocess.PIPE, text=True)
    try:
        proc.stdout.readline()
        proc.kill()
        assert proc.wait(timeout=20) == -signal.SIGKILL, f"SIGKILL: exit {proc.returncode}"
    finally:
        proc.stdout.close()


def fresh_interpreter_size() -> int:
    """Return the address-space size of a new interpreter that imported armdyn.cli [bytes]."""
    code = (
        "import armdyn.cli\n"
        "print(next(int(l.split()[1]) * 1024 for l in open('/proc/self/status')"
        " if l.startswith('VmSize:')))"
    )
    return int(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout)


def test_the_memory_cap_is_applied():
    tight = fresh_interpreter_size() + (1 << 20)
    capped = run_bounded("explicit", "--q", "0.1,0.2,0.3", memory=tight)
    assert capped.returncode != 0 and "MemoryError" in capped.stderr, (
        f"1 MB above a fresh interpreter's size: exit {capped.returncode}, {capped.stderr}"
    )
    roomy = run_bounded("explicit", "--q", "0.1,0.2,0.3")
    assert roomy.returncode == 0, f"1 GB: exit {roomy.returncode}, {roomy.stderr}"
