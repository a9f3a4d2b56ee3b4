"""Output files through the command line: never onto a FIFO or device, no temp left behind.

Targets are FIFOs, symlinks to a device and folders made in a temp dir (never the real
/dev/null); every command runs with a timeout.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import time

import pytest

from armdyn.files import STALE_SECONDS
from tests.helpers import assert_refused, popen_armdyn, run_armdyn

COMMANDS = {
    "urdf": ("urdf", "-o"),
    "derive": ("derive", "--quiet", "-o"),
    "view": ("view", "--html"),
}


def _target(tmp_path, kind: str):
    target = tmp_path / f"out-{kind}"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        target.symlink_to("/dev/zero")
    elif kind == "folder":
        target.mkdir()
    return target


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize(
    "kind, word", [("fifo", "a FIFO"), ("device", "a character device"), ("folder", "a folder")]
)
def test_an_output_that_is_not_a_regular_file_is_refused(tmp_path, command, kind, word):
    target = _target(tmp_path, kind)
    before = os.lstat(target)
    result = run_armdyn(*COMMANDS[command], str(target), timeout=60)
    assert_refused(result, word, "only a regular file", case=f"{command} onto {kind}")
    after = os.lstat(target)
    assert (stat.S_IFMT(after.st_mode), after.st_ino) == (
        stat.S_IFMT(before.st_mode),
        before.st_ino,
    ), f"{command} onto {kind}: the target was replaced"
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name], (
        f"{command} onto {kind}: files left: {list(tmp_path.iterdir())}"
    )


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_empty_output_path_is_refused(command):
    result = run_armdyn(*COMMANDS[command], "", timeout=60)
    assert_refused(result, "empty output path", case=f"{command} ''")


def test_an_existing_regular_file_is_replaced(tmp_path):
    target = tmp_path / "arm.urdf"
    target.write_text("old")
    result = run_armdyn("urdf", "-o", str(target), timeout=60)
    assert result.returncode == 0, f"urdf onto a regular file: {result.stderr}"
    assert target.read_text().lstrip().startswith("<?xml"), "urdf: not replaced"


def _temps(folder):
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_during_a_long_view_html_leaves_no_temp_file(tmp_path, sig, code):
    """A process of its own: the signal is sent to it while its temporary file exists."""
    target = tmp_path / "ur5.html"
    caught = 0
    for attempt in range(4):
        proc = popen_armdyn(
            "view",
            "erd:ur5",
            "--html",
            str(target),
            "--animate",
            "sweep",
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 90
        while proc.poll() is None and time.monotonic() < deadline:
            if _temps(tmp_path):
                proc.send_signal(sig)
                caught += 1
                break
            time.sleep(0.0005)  # the temp file lives for milliseconds; no core spent spinning
        _, err = proc.communicate(timeout=30)
        case = f"signal {sig} (try {attempt + 1}, {'sent' if caught else 'not sent'})"
        assert "Traceback" not in err, f"{case}: traceback: {err[-800:]}"
        want = code if caught else 0  # stopped by the signal, or left to finish the page
        assert proc.returncode == want, f"{case}: exit {proc.returncode}, not {want}: {err}"
        assert not _temps(tmp_path), f"signal {sig}: temp files left: {_temps(tmp_path)}"
        if caught:
            break
        target.unlink(missing_ok=True)
    assert caught, f"signal {sig}: the write was never caught in progress (4 tries)"


def test_stale_temp_files_are_cleaned_only_when_ours(tmp_path):
    old = time.time() - STALE_SECONDS - 60
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    names = {
        "stale": ".arm.urdf.armdyn-abcd1234.tmp",
        "fresh": ".arm.urdf.armdyn-efgh5678.tmp",
        "symlink": ".x.armdyn-ijkl9012.tmp",
        "foreign pattern": ".arm.urdf.abcd1234.tmp",
        "folder": ".y.armdyn-mnop3456.tmp",
        "other owner": ".z.armdyn-qrst7890.tmp",
    }
    for what, name in names.items():
        path = tmp_path / name
        if what == "symlink":
            path.symlink_to(victim)
        elif what == "folder":
            path.mkdir()
        else:
            path.write_text(what)
        if what == "other owner" and os.geteuid() == 0:
            os.chown(path, 12345, 12345)
        if what != "fresh":
            os.utime(path, (old, old), follow_symlinks=False)
    os.utime(victim, (old, old))
    result = run_armdyn("urdf", "-o", str(tmp_path / "arm.urdf"), timeout=60)
    assert result.returncode == 0, f"urdf: {result.stderr}"
    left = {p.name for p in tmp_path.iterdir()}
    assert names["stale"] not in left, "stale: our old temp file was not removed"
    for what in ("fresh", "symlink", "foreign pattern", "folder"):
        assert names[what] in left, f"{what}: removed although not a stale temp of ours"
    if os.geteuid() == 0:
        assert names["other owner"] in left, "other owner: removed another user's file"
    assert victim.read_text() == "keep me", "symlink: its target was touched"
