"""Small shared helpers: the one reader of user files, atomic writing, the cache folder.

Every user file (robot files of every kind, solution files, meshes) is read by
:func:`read_user_bytes`: a regular file only (after resolving symlinks), read up to a byte
cap while reading. Outputs are written by :func:`atomic_write_bytes`: never onto anything
but a regular file, through a temporary file and a rename; the temporary file is removed
in a ``finally`` clause (on any error, KeyboardInterrupt or SystemExit; the command line
turns SIGTERM into SystemExit), and one left by a killed process is removed by a later
write into the same folder (:func:`clean_stale_temps`). Nothing here installs a signal
handler or touches file descriptors 0–2.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import stat
import time
from pathlib import Path

import platformdirs

from armdyn.errors import InputFileError
from armdyn.limits import MAX_ROBOT_FILE_BYTES

TEMP_MARK = ".armdyn-"  # temporary files are ".NAME.armdyn-XXXXXXXX.tmp"
TEMP_SUFFIX = ".tmp"
STALE_SECONDS = 86_400  # [s] temporary files older than this are left by a killed run
_TEMP_NAME = re.compile(r"^\..+\.armdyn-[A-Za-z0-9_]{8}\.tmp$", re.S)
_CHUNK = 1 << 20  # [bytes]


def _kind(mode: int) -> str:
    """Return what a non-regular file is, in words."""
    for test, word in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return word
    return "not a regular file"


def read_user_bytes(
    path: str | os.PathLike[str], *, max_bytes: int = MAX_ROBOT_FILE_BYTES
) -> bytes:
    """Read a user's file: a regular file after resolving symlinks, at most ``max_bytes``.

    The cap is enforced while reading (``st_size`` is not trusted), and a FIFO is opened
    without blocking, so a symlink to /dev/zero or a named pipe is refused at once.

    Raises:
        InputFileError: The file is missing, not a regular file, unreadable or too large.
    """
    path = Path(path)
    try:
        real = path.resolve(strict=True)
        fd = os.open(real, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file", value=str(path)) from None
    except (OSError, RuntimeError) as exc:
        reason = getattr(exc, "strerror", None) or "symlink loop"
        raise InputFileError(f"{path}: cannot be read ({reason})", value=str(path)) from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise InputFileError(
            f"{path}: is {_kind(mode)}; only a regular file is read",
            value=str(path),
            allowed="a regular file",
        )
    with os.fdopen(fd, "rb") as handle:
        chunks, size = [], 0
        try:
            while size <= max_bytes and (chunk := handle.read(min(_CHUNK, max_bytes + 1 - size))):
                chunks.append(chunk)
                size += len(chunk)
        except OSError as exc:
            raise InputFileError(
                f"{path}: cannot be read ({exc.strerror})", value=str(path)
            ) from None
    if size > max_bytes:
        raise InputFileError(
            f"{path}: larger than {max_bytes:,} bytes; a smaller file is required",
            value=str(path),
            allowed=f"<= {max_bytes} bytes",
        )
    return b"".join(chunks)


def read_user_text(path: str | os.PathLike[str], *, max_bytes: int = MAX_ROBOT_FILE_BYTES) -> str:
    """Read a user's UTF-8 text file through :func:`read_user_bytes`, decoding strictly.

    Raises:
        InputFileError: As :func:`read_user_bytes`, or the file is not UTF-8.
    """
    data = read_user_bytes(path, max_bytes=max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(
            f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})",
            value=str(path),
            allowed="UTF-8 text",
        ) from None


def check_target(path: str | os.PathLike[str]) -> Path:
    """Raise InputFileError now if ``path`` cannot be written (before long work is done).

    Allowed: a new file in an existing writable folder, or an existing regular file (or a
    symlink to one, which is replaced). Never a folder, FIFO, device or socket.
    """
    if not os.fspath(path).strip():
        raise InputFileError(
            "empty output path; a file path is required", value=str(path), allowed="a file path"
        )
    path = Path(path)
    folder = path.parent
    with contextlib.suppress(OSError):
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise InputFileError(
                f"{path}: is {_kind(mode)}; only a regular file (or a new file) is written",
                value=str(path),
                allowed="a regular file",
            )
    if not folder.is_dir():
        raise InputFileError(f"{path}: folder '{folder}' does not exist", value=str(path))
    if not os.access(folder, os.W_OK):
        raise InputFileError(f"{path}: folder '{folder}' is not writable", value=str(path))
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    No half-written file is ever left at ``path``: either the old contents (or nothing)
    or the whole new text.

    Raises:
        InputFileError: The target is not a regular file, or the folder does not exist or
            is not writable.
    """
    return atomic_write_bytes(path, text.encode("utf-8"))


def temp_name(target: Path) -> Path:
    """Return a temporary file name beside ``target``: ``.NAME.armdyn-XXXXXXXX.tmp``.

    The name is chosen before the file exists, so that a ``finally`` clause can remove it
    whatever instant an exception (KeyboardInterrupt) arrives at; :func:`create_temp`
    creates it.
    """
    return target.parent / f".{target.name}{TEMP_MARK}{secrets.token_hex(4)}{TEMP_SUFFIX}"


def create_temp(tmp: Path) -> int:
    """Create the new file ``tmp`` (mode 0600, never an existing one); return its descriptor.

    Raises:
        OSError: The file exists (a name drawn twice in 2³²) or cannot be made.
    """
    return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write_text`).

    Stale temporary files of killed runs are removed from the folder first
    (:func:`clean_stale_temps`). The temporary file is removed in a ``finally`` clause,
    so an exception of any kind (KeyboardInterrupt, SystemExit) leaves none behind.
    """
    path = check_target(path)
    clean_stale_temps(path.parent)
    tmp, done = temp_name(path), False
    try:
        try:
            with os.fdopen(create_temp(tmp), "wb") as handle:
                handle.write(data)
            os.chmod(tmp, 0o644)
            check_target(path)
            os.replace(tmp, path)
            done = True
        finally:
            if not done:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
    except OSError as exc:
        raise InputFileError(f"{path}: cannot write ({exc.strerror})", value=str(path)) from None
    return path


def clean_stale_temps(folder: str | os.PathLike[str], max_age: float = STALE_SECONDS) -> int:
    """Remove armdyn's temporary files older than ``max_age`` seconds from ``folder``.

    Only regular files owned by this user whose names carry armdyn's exact temporary
    pattern (``.NAME.armdyn-XXXXXXXX.tmp``) are removed, through a descriptor of the
    folder and without following symlinks. Returns how many were removed.
    """
    try:
        dir_fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return 0
    removed, now, uid = 0, time.time(), os.geteuid()
    try:
        for name in os.listdir(dir_fd):
            if not _TEMP_NAME.match(name):
                continue
            with contextlib.suppress(OSError):
                st = os.stat(name, dir_fd=dir_fd, follow_symlinks=False)
                if stat.S_ISREG(st.st_mode) and st.st_uid == uid and now - st.st_mtime > max_age:
                    os.unlink(name, dir_fd=dir_fd)
                    removed += 1
    finally:
        os.close(dir_fd)
    return removed


def cache_dir() -> Path:
    """Return armdyn's cache folder (not created).

    ``$ARMDYN_CACHE_DIR``, else platformdirs' user cache folder of armdyn
    (``$XDG_CACHE_HOME/armdyn``, else ``~/.cache/armdyn`` on Linux).
    """
    if os.environ.get("ARMDYN_CACHE_DIR"):
        return Path(os.environ["ARMDYN_CACHE_DIR"])
    return Path(platformdirs.user_cache_dir("armdyn", appauthor=False))


def plural(count: int, word: str, many: str | None = None) -> str:
    """Return ``"1 value"``, ``"2 values"`` (``many`` for irregular plurals: entry/entries)."""
    return f"{count} {word if count == 1 else (many or word + 's')}"
