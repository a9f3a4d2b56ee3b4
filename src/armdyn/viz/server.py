"""A scene served live with meshcat's web server on 127.0.0.1, until the first Ctrl-C.

:class:`StopRequest` takes SIGINT and SIGTERM from the start of ``armdyn view --serve``
(before the scene is built, while a signal raises so start-up ends at once; a signal
swallowed by a library's bare ``except`` is still remembered), and once serving it only
wakes the event loop, so the first signal always stops the server. WebSocket messages
from a client are handled without tracebacks (one log line for a bad one), and
cross-origin WebSockets are refused (tornado's same-origin check).
"""

from __future__ import annotations

import asyncio
import json
import signal
import sys
from collections.abc import Callable
from typing import Any

from armdyn.errors import ConfigurationError, ModelError

HOST = "127.0.0.1"
DEFAULT_PORT = 7000
MAX_PORT = 65535
MAX_PORT_TRIES = 100
MAX_MESSAGE_BYTES = 1 << 20  # [bytes] largest WebSocket message accepted from a client
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """SIGINT/SIGTERM handler: raises during start-up, wakes the loop while serving.

    Use as a context manager around start-up and serving; the previous handlers are
    restored on exit.
    """

    def __init__(self) -> None:
        """Create a request not yet signalled and not installed."""
        self.requested = False
        self._wake: Callable[[], None] | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopRequest:
        """Install the handler for SIGINT and SIGTERM."""
        self._previous = {sig: signal.signal(sig, self._handle) for sig in SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        """Restore the previous handlers."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: object) -> None:
        self.requested = True
        if self._wake is not None:
            self._wake()
            return
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + signum)

    def attach(self, wake: Callable[[], None] | None) -> None:
        """Wake with ``wake()`` on a signal from now on (``None``: raise again)."""
        self._wake = wake


def _application(bridge: Any, routes: tuple = ()):
    """Return meshcat's tornado application with a WebSocket handler that never raises.

    ``routes``: more (pattern, handler) rules served beside the viewer.
    """
    # meshcat and its server tornado: ~0.5 s to import, only to serve
    import tornado.web
    from meshcat.servers.zmqserver import (
        VIEWER_HTML,
        VIEWER_ROOT,
        StaticFileHandlerNoCache,
        WebSocketHandler,
    )

    class Handler(WebSocketHandler):
        def on_message(self, message: str | bytes) -> None:
            try:
                self.bridge.send_image(json.loads(message)["data"])
            except Exception as exc:  # noqa: BLE001 - a client's message is hostile
                print(
                    f"meshcat: ignored a bad WebSocket message ({type(exc).__name__})",
                    file=sys.stderr,
                    flush=True,
                )

    return tornado.web.Application(
        [
            (
                r"/static/(.*)",
                StaticFileHandlerNoCache,
                {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
            ),
            (r"/", Handler, {"bridge": bridge}),
            *routes,
        ],
        websocket_max_message_size=MAX_MESSAGE_BYTES,
    )


def check_port(port: int) -> None:
    """Refuse a port outside 1…65535.

    Raises:
        ConfigurationError: ``port`` is out of range.
    """
    if not 1 <= port <= MAX_PORT:
        raise ConfigurationError(
            f"--port {port}: 1…{MAX_PORT} is allowed", value=port, allowed=f"1..{MAX_PORT}"
        )


def serve(
    scene: Any,
    port: int = DEFAULT_PORT,
    ready: Callable[[str], None] = print,
    stop: StopRequest | None = None,
    routes: tuple = (),
) -> None:
    """Serve ``scene`` on 127.0.0.1 until the stop request (or KeyboardInterrupt).

    A busy port is skipped (the next ones up to 65535 are tried); ``ready`` gets the URL
    of the port really listened on. ``stop``: a :class:`StopRequest` the command line has
    installed; without one no signal handler is installed and Ctrl-C ends the server as
    a KeyboardInterrupt. ``routes``: more (pattern, tornado handler) rules served beside
    meshcat's viewer (the explorer's page).

    Raises:
        ModelError: No free port.
        ConfigurationError: Called where an event loop is already running.
    """
    check_port(port)
    try:
        asyncio.get_running_loop()
    except RuntimeError:  # none running here: serve on a loop of our own
        asyncio.run(_serve(scene, port, ready, stop or StopRequest(), routes))
        return
    raise ConfigurationError(
        "serve runs its own event loop and cannot run inside one already running (a "
        "notebook's); allowed: a script or a shell (armdyn view --serve), or "
        "armdyn.viz.view.notebook_view in a notebook",
        value="a running event loop",
        allowed="no running event loop",
    )


async def _serve(
    scene: Any, port: int, ready: Callable[[str], None], stop: StopRequest, routes: tuple
) -> None:
    bridge = scene.viewer.window.bridge
    loop = asyncio.get_running_loop()
    stopped = asyncio.Event()
    stop.attach(lambda: loop.call_soon_threadsafe(stopped.set))
    try:
        if stop.requested:
            return
        app = _application(bridge, routes)
        last = min(port + MAX_PORT_TRIES, MAX_PORT + 1)
        for p in range(port, last):
            try:
                server = app.listen(p, address=HOST)
                break
            except OSError:
                print(
                    f"meshcat: port {p} busy" + (f", trying {p + 1}" if p + 1 < last else ""),
                    file=sys.stderr,
                )
        else:
            raise ModelError(
                f"no free port in {port}…{last - 1} on {HOST}; choose another --port",
                value=port,
                allowed=f"1..{MAX_PORT}",
            )
        used = next(iter(server._sockets.values())).getsockname()[1]
        bridge.web_url = f"http://{HOST}:{used}/static/"
        try:
            ready(bridge.web_url)
            if not stop.requested:
                await stopped.wait()
        finally:
            server.stop()
            for ws in list(bridge.websocket_pool):
                ws.close()
    finally:
        stop.attach(None)
