"""A ``python -m armdyn`` that has already imported armdyn's libraries: one fork per command.

conftest.py starts one per test process (``python armdyn_zygote.py FD``, FD a Unix
SOCK_SEQPACKET socket) instead of a fresh interpreter for every command: a fresh one spends
0.5–1.5 s importing numpy, Pinocchio, yourdfpy, sympy and meshcat before armdyn starts.

A request is one message: JSON (``args``, ``cwd``, ``env``, ``session``, ``memory``) and
the fds of a status socket, stdin, stdout and stderr. The zygote forks;
the child takes those fds as 0, 1 and 2, the request's folder, environment and session, and
runs ``python -m armdyn ARGS`` (``runpy``) to its end: exit status, uncaught exceptions,
non-daemon threads, atexit handlers and stream flushing as in a fresh interpreter, whose
module teardown (0.4 s with these libraries, and invisible to a command) it skips. The
zygote writes the child's pid, then its wait status, one line each, to the status socket.
It never runs a command itself, so every child starts from the same state, and it exits
when the test process closes its end of the socket.

``memory`` caps the child's address space (RLIMIT_AS) with the same headroom a fresh
interpreter would have: the cap minus this process's size once it had imported armdyn.cli
alone (where a fresh ``python -m armdyn`` starts), above its size with every library.
"""

from __future__ import annotations

import json
import os
import resource
import runpy
import select
import signal
import socket
import sys

PRELOAD = ("yourdfpy", "sympy", "meshcat", "pinocchio.visualize")  # after armdyn.cli


def vm_size() -> int:
    """Return this process's address-space size [bytes]."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")


def reap(children: dict[int, socket.socket]) -> None:
    """Write the wait status of every child that has exited to its status socket."""
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        sock = children.pop(pid, None)
        if sock is not None:
            try:
                sock.sendall(f"{status}\n".encode())
            except OSError:
                pass
            sock.close()


def serve(control: socket.socket) -> tuple[dict, list[int]]:
    """Fork a child per request; return (request, fds) in the child, exit when told to."""
    children: dict[int, socket.socket] = {}
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda signum, frame: None)
    while True:
        ready, _, _ = select.select([control, wake_r], [], [])
        if wake_r in ready:
            os.read(wake_r, 4096)
        reap(children)
        if control not in ready:
            continue
        data, fds, _, _ = socket.recv_fds(control, 1 << 20, 4)
        if not data:
            sys.exit(0)
        request = json.loads(data)
        status = socket.socket(fileno=fds[0])
        pid = os.fork()
        if pid == 0:
            signal.set_wakeup_fd(-1)
            signal.signal(signal.SIGCHLD, signal.SIG_DFL)
            for fd in (wake_r, wake_w):
                os.close(fd)
            control.close()
            status.close()
            return request, fds[1:]
        for fd in fds[1:]:
            os.close(fd)
        status.sendall(f"{pid}\n".encode())
        children[pid] = status


def become(request: dict, fds: list[int], preloaded: int) -> None:
    """Turn this child into ``python -m armdyn ARGS`` as the request describes it.

    ``preloaded``: the bytes of address space the libraries beyond armdyn.cli take here.
    """
    if request["session"]:
        os.setsid()
    if request["memory"] is not None:
        cap = request["memory"] + preloaded
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
    for fd in set(fds) - {0, 1, 2}:
        os.close(fd)
    sys.path[0] = os.getcwd()
    sys.argv = ["armdyn", *request["args"]]


def main() -> None:
    """Preload, then serve; a child leaves ``serve`` and runs armdyn to the end."""
    import importlib

    importlib.import_module("armdyn.cli")  # numpy and Pinocchio with it
    fresh = vm_size()
    for name in PRELOAD:
        importlib.import_module(name)
    sys.stdout.flush()
    sys.stderr.flush()
    preloaded = vm_size() - fresh
    request, fds = serve(socket.socket(fileno=int(sys.argv[1])))
    become(request, fds, preloaded)
    os._exit(run_armdyn())


def run_armdyn() -> int:
    """Run ``python -m armdyn`` and the interpreter's exit steps; return the exit status."""
    import atexit
    import threading

    code = 0
    try:
        runpy.run_module("armdyn", run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        if exc.code is None or isinstance(exc.code, int):
            code = exc.code or 0
        else:
            print(exc.code, file=sys.stderr)
            code = 1
    except BaseException:  # noqa: BLE001 - what the interpreter does with an uncaught one
        sys.excepthook(*sys.exc_info())
        code = -signal.SIGINT if isinstance(sys.exc_info()[1], KeyboardInterrupt) else 1
    threading._shutdown()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            code = code or 120
    if code == -signal.SIGINT:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    return code & 0xFF


if __name__ == "__main__":
    main()
