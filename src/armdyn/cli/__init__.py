"""The ``armdyn`` command line (DESIGN.md): one module per subcommand.

Each subcommand module has ``HELP`` (one line), ``EXAMPLES`` (for ``--help``),
``add_arguments(parser)`` and ``run(args) -> int``; heavy imports happen inside ``run``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import re
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Sequence
from typing import Any

from armdyn import __version__
from armdyn.cli import main_job
from armdyn.errors import ArmdynError, near_names

COMMANDS = (
    "urdf",
    "explicit",
    "derive",
    "check",
    "view",
    "explore",
    "torques",
    "export",
    "bench",
    "robots",
    "regressor",
    "opspace",
    "identify",
    "excite",
)
_MODULES = {
    "urdf": "urdf_cmd",
    "explicit": "explicit_cmd",
    "derive": "derive_cmd",
    "check": "check_cmd",
    "view": "view_cmd",
    "explore": "explore_cmd",
    "torques": "torques_cmd",
    "export": "export_cmd",
    "bench": "bench_cmd",
    "robots": "robots_cmd",
    "regressor": "regressor_cmd",
    "opspace": "opspace_cmd",
    "identify": "identify_cmd",
    "excite": "excite_cmd",
}
EPILOG = """\
ROBOT is a parameters file (.toml/.yaml/.yml/.json), a .urdf file or erd:NAME
(example-robot-data, e.g. erd:ur5, erd:panda, erd:double_pendulum); omitted, the
default 3-link arm. Every output states the gravity used.

examples:
  armdyn                                  the main job on the default arm
  armdyn urdf urdf/three_link.toml -o arm.urdf
  armdyn explicit --q 0.1,0.2,0.3
  armdyn explicit erd:ur5 --q 0,0,0,0,0,0 --json
  armdyn explicit arm.toml --q 0,1.57 --gravity 0,0,-9.81
  armdyn explicit erd:panda --q 0,0,0,-1,0,1,0 --lock panda_finger_joint1 \\
      --lock panda_finger_joint2=0.02
  armdyn export erd:ur5 --format c -o out  out/ur5.h, out/ur5.c (also numpy, jax, casadi)
  armdyn robots                           the erd: robots with their joint counts

ARMDYN_DEBUG=1 adds the traceback to every error.
"""
_CHOICE = re.compile(r"invalid choice: '(?P<got>[^']*)' \(choose from (?P<choices>.*)\)$")


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line ``armdyn: error: …`` and exit 2.

    Values such as ``-1,0,0`` (``--q -1,0,0``, ``--gravity -9.81,0,0``) are values, not
    options: armdyn has no option that starts with ``-`` and a digit.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # noqa: D107
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # noqa: D102 - argparse's own contract
        if os.environ.get("ARMDYN_DEBUG"):
            traceback.print_stack(file=sys.stderr)
        match = _CHOICE.search(message)
        if match:
            choices = re.findall(r"'([^']*)'", match["choices"])
            message += near_names(match["got"], choices)
        self.exit(2, f"armdyn: error: {message}\n")

    def unknown_options(self, extras: list[str], args: argparse.Namespace) -> None:
        """Refuse arguments no parser took, with "did you mean" from the subcommand's options."""
        parser = self._subparser(args)
        options = [o for a in parser._actions for o in a.option_strings]
        word = next((x.split("=")[0] for x in extras if x.startswith("-")), extras[0])
        hint = near_names(word, options) if word.startswith("-") else ""
        command = f" for 'armdyn {args.command}'" if args.command else ""
        self.error(f"unrecognized arguments{command}: {' '.join(extras)}{hint}")

    def _subparser(self, args: argparse.Namespace) -> argparse.ArgumentParser:
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction) and args.command:
                return action.choices[args.command]
        return self


def _module(name: str):
    return importlib.import_module(f"armdyn.cli.{_MODULES[name]}")


def available_commands() -> list[str]:
    """Return the subcommands whose modules are installed (all of COMMANDS when complete)."""
    return [
        name
        for name in COMMANDS
        if importlib.util.find_spec(f"armdyn.cli.{_MODULES[name]}") is not None
    ]


def build_parser() -> argparse.ArgumentParser:
    """Return the parser of ``armdyn`` and all its subcommands."""
    parser = _Parser(
        prog="armdyn",
        description="Robot-arm dynamics in Khatib's explicit "
        "form: M(q) q̈ + B(q)[q̇q̇] + C(q)[q̇²] + G(q) = τ, on Pinocchio.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"armdyn {__version__}")
    main_job.add_arguments(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in available_commands():
        mod = _module(name)
        p = sub.add_parser(
            name,
            help=mod.HELP,
            description=mod.HELP,
            epilog=getattr(mod, "EXAMPLES", None),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _terminated(signum: int, frame: object) -> None:
    """SIGTERM handler of the command line: unwind (``finally`` clauses run), exit 143."""
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def _sigterm_exits() -> Iterator[None]:
    """Make SIGTERM raise SystemExit(143) for the block (main thread only); restored after.

    So a command killed with SIGTERM runs every ``finally`` clause on its way out: the
    temporary file of an atomic write is removed. The library itself installs no handler.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


@contextlib.contextmanager
def _native_stderr_silenced() -> Iterator[None]:
    """Drop what native code writes to file descriptor 2 for the block; restored after.

    C++ libraries (urdfdom's parser) print their own complaints there; armdyn refuses such
    input itself with one line (``armdyn: error: …``). Only when ``sys.stderr`` is the
    process's own on fd 2 (not under a test's capture): fd 2 is copied, ``sys.stderr``
    writes to the copy, and fd 2 points at /dev/null until the block ends.
    """
    stream = sys.stderr
    try:
        own = stream is sys.__stderr__ and stream.fileno() == 2
    except (AttributeError, OSError, ValueError):
        own = False
    if not own:
        yield
        return
    stream.flush()
    try:
        copy = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY | os.O_CLOEXEC)
    except OSError:
        yield
        return
    writer = os.fdopen(copy, "w", encoding=stream.encoding, errors=stream.errors, buffering=1)
    os.dup2(null, 2)
    os.close(null)
    sys.stderr = writer
    try:
        yield
    finally:
        writer.flush()
        sys.stderr = stream
        os.dup2(writer.fileno(), 2)
        writer.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``armdyn``; return the exit status (0 ok, 1 mismatch, 2 bad input).

    While the command runs, SIGTERM raises SystemExit(143) and native code's writes to
    file descriptor 2 are dropped (unless ARMDYN_DEBUG is set); both are restored after.
    """
    parser = build_parser()
    args, extras = parser.parse_known_args(argv)
    if extras:
        parser.unknown_options(extras, args)
    debug = bool(os.environ.get("ARMDYN_DEBUG"))
    with _sigterm_exits(), contextlib.nullcontext() if debug else _native_stderr_silenced():
        return _run(args, debug)


def _run(args: argparse.Namespace, debug: bool) -> int:
    """Run the parsed command; print an error as one line and return its status."""
    try:
        if args.command is None:
            return main_job.run(args)
        return args._run(args)
    except ArmdynError as exc:
        if debug:
            traceback.print_exc(file=sys.stderr)
        print(f"armdyn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    except (ArithmeticError, ValueError, RecursionError, MemoryError, OSError) as exc:
        if debug:
            traceback.print_exc(file=sys.stderr)
        detail = " ".join(str(exc).split())[:300]
        hint = "" if debug else "; set ARMDYN_DEBUG=1 for the traceback"
        print(
            f"armdyn: error: cannot compute this input ({type(exc).__name__}: {detail})" + hint,
            file=sys.stderr,
        )
        return 2
