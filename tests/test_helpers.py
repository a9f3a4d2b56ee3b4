"""The tests' way of running the command line (helpers.run_armdyn) is the real command's.

run_armdyn calls ``armdyn.cli.main`` in the test's own process; these tests hold it to the
installed ``armdyn`` command (a new process): the same output, error lines and exit
status. It sets the environment and folder it is given for the call only.
"""

from __future__ import annotations

import os
import time

import pytest

import armdyn.cli.robots_cmd
from tests.helpers import CommandTimeout, run_armdyn, run_armdyn_process

# argparse's SystemExit(0) and its error, SystemExit(2); armdyn's error line, exit 2; a
# result on stdout, exit 0
COMMANDS = [
    ["--version"],
    ["frobnicate"],
    ["explicit", "--q", "0.1,x"],
    ["explicit", "--q", "0.1,0.2,0.3", "--json"],
]


def test_in_process_armdyn_prints_what_the_installed_command_prints(tmp_path):
    for k, args in enumerate(COMMANDS):
        inside = run_armdyn(*args, env={"ARMDYN_CACHE_DIR": str(tmp_path / f"inside{k}")})
        command = run_armdyn_process(
            *args, env={"ARMDYN_CACHE_DIR": str(tmp_path / f"command{k}")}, entry_point=True
        )
        case = f"armdyn {' '.join(args)}"
        assert inside.returncode == command.returncode, (
            f"{case}: exit {inside.returncode} vs {command.returncode}"
        )
        assert inside.stdout == command.stdout, (
            f"{case}: stdout:\n{inside.stdout}\n{command.stdout}"
        )
        assert inside.stderr == command.stderr, (
            f"{case}: stderr:\n{inside.stderr}\n{command.stderr}"
        )


def test_environment_and_folder_are_the_calls_and_restored(tmp_path):
    before = (dict(os.environ), os.getcwd())
    debug = run_armdyn("explicit", "--q", "1", cwd=tmp_path, env={"ARMDYN_DEBUG": "1"})
    assert debug.returncode == 2, f"bad --q: exit {debug.returncode}"
    assert "Traceback" in debug.stderr, "ARMDYN_DEBUG=1 reached the command"
    assert (dict(os.environ), os.getcwd()) == before, "ARMDYN_DEBUG: environment, folder restored"
    made = run_armdyn("urdf", "-o", "arm.urdf", cwd=tmp_path)
    assert made.returncode == 0, f"urdf -o arm.urdf in tmp_path: {made.stderr}"
    assert (tmp_path / "arm.urdf").is_file(), "urdf -o arm.urdf: written into the call's folder"
    assert (dict(os.environ), os.getcwd()) == before, "urdf: environment, folder restored"


def test_an_uncaught_exception_is_exit_1_with_its_traceback(monkeypatch):
    def broken(args):
        raise TypeError("a bug")

    monkeypatch.setattr(armdyn.cli.robots_cmd, "run", broken)
    result = run_armdyn("robots")
    assert result.returncode == 1, f"uncaught TypeError: exit {result.returncode}"
    err = result.stderr
    assert err.startswith("Traceback") and err.endswith("TypeError: a bug\n"), (
        f"uncaught TypeError: stderr {err!r}"
    )


def test_a_command_past_its_timeout_is_stopped(monkeypatch):
    def slow(args):
        time.sleep(30)
        return 0

    monkeypatch.setattr(armdyn.cli.robots_cmd, "run", slow)
    start = time.monotonic()
    with pytest.raises(CommandTimeout, match="armdyn robots: still running after 0.5 s"):
        run_armdyn("robots", timeout=0.5)
    assert time.monotonic() - start < 5, "timeout 0.5 s: stopped within 5 s"
