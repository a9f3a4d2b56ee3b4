"""Small shared helpers: atomic file writing and silencing of C-level stderr."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from armdyn.errors import InputFileError


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    No half-written file is ever left at ``path``: either the old contents (or nothing)
    or the whole new text.

    Raises:
        InputFileError: The folder does not exist or is not writable.
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


def check_target(path: str | os.PathLike[str]) -> Path:
    """Raise InputFileError now if ``path`` cannot be written (before long work is done)."""
    path = Path(path)
    folder = path.parent
    if path.is_dir():
        raise InputFileError(f"{path}: is a folder; a file path is required", value=str(path))
    if not folder.is_dir():
        raise InputFileError(f"{path}: folder '{folder}' does not exist", value=str(path))
    if not os.access(folder, os.W_OK):
        raise InputFileError(f"{path}: folder '{folder}' is not writable", value=str(path))
    return path


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write_text`)."""
    path = check_target(path)
    folder = path.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputFileError(f"{path}: cannot write ({exc.strerror})", value=str(path)) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise InputFileError(f"{path}: cannot write ({exc.strerror})",
                                 value=str(path)) from None
        raise
    return path


def cache_dir() -> Path:
    """Return armdyn's cache folder (not created).

    ``$ARMDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/armdyn``, else ``~/.cache/armdyn``.
    """
    if os.environ.get("ARMDYN_CACHE_DIR"):
        return Path(os.environ["ARMDYN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache")
    return Path(base) / "armdyn"


def read_user_text(path: Path, *, max_bytes: int | None = None) -> str:
    """Read a user's UTF-8 text file, or raise an InputFileError naming it.

    Args:
        path: The file.
        max_bytes: Refuse files larger than this (``None``: no limit).
    """
    try:
        if max_bytes is not None and (size := path.stat().st_size) > max_bytes:
            raise InputFileError(f"{path}: {size} bytes is larger than {max_bytes}; a "
                                 "smaller file is required", value=str(path),
                                 allowed=f"<= {max_bytes} bytes")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file", value=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot be read ({exc})", value=str(path)) from None


def read_user_bytes(path: str | os.PathLike[str], *, max_bytes: int) -> bytes:
    """Read a user's file as bytes, or raise an InputFileError naming it.

    Args:
        path: The file.
        max_bytes: Refuse files larger than this.
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            data = handle.read(max_bytes + 1)
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file", value=str(path)) from None
    except OSError as exc:
        raise InputFileError(f"{path}: cannot be read ({exc.strerror})", value=str(path)) from None
    if len(data) > max_bytes:
        raise InputFileError(f"{path}: larger than {max_bytes:,} bytes; a smaller file is "
                             "required", value=str(path), allowed=f"<= {max_bytes} bytes")
    return data


@contextlib.contextmanager
def captured_stderr_fd() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (e.g. urdfdom's parser noise).

    Yields a list that holds the captured text once the block has ended.
    """
    out: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            saved = os.dup(2)
        except OSError:  # no stderr at all
            yield out
            return
        try:
            os.dup2(sink.fileno(), 2)
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            out.append(sink.read().decode("utf-8", "replace"))
