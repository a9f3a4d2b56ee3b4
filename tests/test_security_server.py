"""``armdyn view --serve``: the real port, hostile WebSocket clients, the first Ctrl-C.

Every server is a process of its own (``python -m armdyn view`` of a one-link arm), and
stopped; nothing is left listening.
"""

from __future__ import annotations

import asyncio
import base64
import os
import re
import signal
import socket
import subprocess
import threading
import time

import pytest

from armdyn.errors import ConfigurationError
from armdyn.viz import server
from tests.helpers import assert_refused, popen_armdyn, run_armdyn_process

LINK = "[[links]]\nL = 1.0\nr = 0.5\nm = 1.0\nIzz = 0.1\n"


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("serve") / "one.toml"
    path.write_text('name = "one"\n' + LINK)
    return str(path)


_SPAWNED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _stop_what_was_started():
    yield
    while _SPAWNED:
        proc = _SPAWNED.pop()
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)


def _spawn(arm: str, port: int):
    proc = popen_armdyn(
        "view",
        arm,
        "--serve",
        "--port",
        str(port),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _SPAWNED.append(proc)
    return proc


def _start(arm: str, port: int, proc=None):
    proc = proc or _spawn(arm, port)
    line = proc.stdout.readline()
    match = re.search(r"http://127\.0\.0\.1:(\d+)/static/", line)
    if not match:
        proc.kill()
        _, err = proc.communicate(timeout=10)
        pytest.fail(f"--serve printed {line!r}; stderr {err[-800:]!r}")
    return proc, int(match.group(1))


def _stop(proc, sig=signal.SIGINT, within: float = 2.0):
    start = time.monotonic()
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=within + 8)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return time.monotonic() - start, out, err


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _handshake(port: int, origin: str) -> tuple[socket.socket, str]:
    key = base64.b64encode(os.urandom(16)).decode()
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            f"Sec-WebSocket-Version: 13\r\nOrigin: {origin}\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = s.recv(4096)
        if not chunk:
            break
        head += chunk
    return s, head.split(b"\r\n", 1)[0].decode()


def _text_frame(payload: bytes) -> bytes:
    mask = os.urandom(4)
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    return bytes([0x81, 0x80 | len(payload)]) + mask + masked


def test_the_port_really_listened_on_is_reported_and_busy_ports_skipped(arm):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        proc, used = _start(arm, port)
        assert used != port, f"busy port {port} reported as used"
        assert _listening(used), f"reported port {used} is not listening"
        elapsed, _, err = _stop(proc)
        assert proc.returncode == 0 and elapsed < 2.0, f"stop: {proc.returncode}, {elapsed:.1f}s"
        assert not _listening(used), f"port {used} still listening after the stop"
    finally:
        busy.close()


def test_the_last_port_busy_is_refused_not_65536(arm):
    """A process of its own too: the server's event loop cannot start inside this one's
    (Playwright's, once a browser test has run in this worker)."""
    busy = socket.socket()
    try:
        busy.bind(("127.0.0.1", 65535))
    except OSError:
        pytest.skip("port 65535 is taken on this machine")
    busy.listen()
    try:
        result = run_armdyn_process("view", arm, "--serve", "--port", "65535", timeout=60)
    finally:
        busy.close()
    assert "65536" not in result.stderr + result.stdout, f"65536 printed: {result.stderr}"
    assert result.stderr.splitlines()[0] == "meshcat: port 65535 busy", result.stderr
    result.stderr = result.stderr.split("\n", 1)[1]
    assert_refused(result, "no free port in 65535…65535", case="port 65535 busy")


def test_cross_origin_websockets_are_refused_and_bad_messages_logged_in_one_line(arm):
    proc, port = _start(arm, 23000)
    try:
        evil, status = _handshake(port, "http://evil.example")
        evil.close()
        assert " 403 " in status, f"cross-origin WebSocket: {status}"
        good, status = _handshake(port, f"http://127.0.0.1:{port}")
        assert " 101 " in status, f"same-origin WebSocket: {status}"
        for payload in (b"not json", b'{"data": 1}', b"[]"):
            good.sendall(_text_frame(payload))
        time.sleep(0.5)
        good.close()
    finally:
        elapsed, _, err = _stop(proc)
    assert "Traceback" not in err, f"bad message: traceback on the server: {err[-1500:]}"
    assert err.count("meshcat: ignored a bad WebSocket message") == 3, f"log: {err[-800:]}"
    assert proc.returncode == 0 and elapsed < 2.0, f"stop: {proc.returncode}, {elapsed:.1f} s"


def test_the_first_signal_stops_the_server_every_time(arm):
    """Ten servers, each a new interpreter (a server stopped by a signal ends its process
    with os._exit), five at a time: SIGINT, and SIGTERM for every fifth."""
    for batch in range(2):
        ports = [24000 + 35 * batch + 7 * k for k in range(5)]
        spawned = [_spawn(arm, port) for port in ports]
        started = [_start(arm, port, proc) for port, proc in zip(ports, spawned)]
        for k, (proc, port) in enumerate(started):
            i = 5 * batch + k
            sig = signal.SIGTERM if i % 5 == 4 else signal.SIGINT
            elapsed, _, err = _stop(proc, sig)
            case = f"try {i + 1} ({signal.Signals(sig).name})"
            assert elapsed < 2.0, f"{case}: stopped after {elapsed:.1f} s"
            assert proc.returncode == 0, f"{case}: exit {proc.returncode}: {err[-500:]}"
            assert "Traceback" not in err, f"{case}: traceback: {err[-800:]}"
            assert not _listening(port), f"{case}: port {port} still listening"
        _SPAWNED.clear()


def test_serve_inside_a_running_event_loop_is_one_error():
    """A notebook's running loop: a one-line ConfigurationError, not asyncio's traceback.

    Run on a thread of its own, which has no loop (a browser test may run one here)."""
    raised = []

    async def inside():
        try:
            server.serve(object(), 7000, print)
        except ConfigurationError as exc:
            raised.append(str(exc))

    thread = threading.Thread(target=lambda: asyncio.run(inside()))
    thread.start()
    thread.join(30)
    assert raised and "cannot run inside one already running" in raised[0], (
        f"serve in a running loop: {raised}"
    )
