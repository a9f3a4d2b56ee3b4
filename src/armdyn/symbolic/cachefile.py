"""The cache's files: private to this user, size-bounded and authenticated.

Folder: ``$ARMDYN_CACHE_DIR``, else ``$XDG_CACHE_HOME/armdyn``, else ``~/.cache/armdyn``.
A file is read only when it is a regular file owned by this user, opened without
following a symlink, in folders owned by this user that no one else can write, and of
at most :data:`MAX_BYTES`; a cache root that others can write is refused (one line on
stderr, then no cache).

Every entry is sealed with an HMAC-SHA256 under the folder's own key (:data:`KEY_FILE`,
32 random bytes made on first use, readable by this user only). An entry's first line is
``armdyn-hmac-sha256 <hex>``, the MAC of its name, a newline and the JSON text that
follows; an entry without its MAC (copied from another cache, renamed, or with any byte
changed) is ignored and made again. A key that is not this user's private regular file
disables the cache (one line on stderr); one whose content is not a key is made again.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import re
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

from armdyn.util import TEMP_MARK, TEMP_SUFFIX, atomic_write_text, cache_dir, signals_held

MAX_BYTES = 16 * 2**20  # [B], size of one file (a 9-joint robot's derivation: 3 MB)
KEY_LIMIT = 128  # [B], size of the key file (64 hex digits)
KEY_FILE = "key"
MAC_HEAD = "armdyn-hmac-sha256 "
_FILE = re.compile(r"[0-9a-f]{64}(?:-[a-z]{1,8}[0-9]{0,3}(?:-[0-9a-z]{1,8})*)?")
_ERRORS = (OSError, ValueError, TypeError, UnicodeError, RecursionError)
_WARNED: set[str] = set()


def _warn_once(what: str, message: str) -> None:
    if what not in _WARNED:
        _WARNED.add(what)
        print(f"armdyn: warning: {message}; working without the cache", file=sys.stderr)


def _ours(info: os.stat_result, group_other: int) -> bool:
    """Return whether ``info`` is this user's, with none of the ``group_other`` mode bits."""
    return not info.st_mode & group_other and (
        not hasattr(os, "getuid") or info.st_uid == os.getuid()
    )


def _safe_folder(folder: Any) -> bool:
    """Return whether ``folder`` is ours and writable by no one else (no symlink)."""
    try:
        info = os.lstat(folder)
    except OSError:
        return False
    return stat.S_ISDIR(info.st_mode) and _ours(info, 0o022)


def usable_root() -> Path | None:
    """Return the cache root if it may be used, else None (a refused root says so once)."""
    root = cache_dir()
    if not os.path.lexists(root) or _safe_folder(root):
        return root
    _warn_once(str(root), f"cache folder {root} is not this user's own or others can write it")
    return None


def _read(path: Any, group_other: int = 0o022, limit: int = MAX_BYTES) -> str:
    """Return a cache file's text: a regular file of ours, without ``group_other`` bits."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or not _ours(info, group_other):
            raise ValueError("cache file refused")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, 1 << 22)
            if not chunk:
                return b"".join(chunks).decode("utf-8")
            chunks.append(chunk)
            size += len(chunk)
        raise ValueError("cache file too large")
    finally:
        os.close(fd)


def _key(root: Path, create: bool) -> bytes | None:
    """Return the folder's key, or None (missing, or refused: said once on stderr).

    With ``create`` (a writer), a missing key is made, and one that is this user's
    private file but not 64 hex digits is made again.
    """
    path = root / KEY_FILE
    for _ in range(3):
        try:
            text = _read(path, group_other=0o077, limit=KEY_LIMIT)
        except FileNotFoundError:
            if not create:
                return None
            _new_key(path, replace=False)
            continue
        except _ERRORS:
            break
        try:
            key = bytes.fromhex(text.strip())
        except ValueError:
            key = b""
        if len(key) == 32:
            return key
        if not create:
            return None
        _new_key(path, replace=True)
    _warn_once(str(path), f"cache key {path} is not a private regular file of this user's")
    return None


def _new_key(path: Path, replace: bool) -> None:
    """Write a new random key at ``path`` whole (``replace``: over the one there)."""
    with signals_held():  # no signal between the temporary file's creation and its removal
        fd, temp = tempfile.mkstemp(
            prefix=f".{path.name}{TEMP_MARK}", suffix=TEMP_SUFFIX, dir=path.parent
        )
        try:
            with os.fdopen(fd, "w") as out:
                out.write(os.urandom(32).hex())
                out.flush()
                os.fsync(out.fileno())
            if replace:
                os.replace(temp, path)
            else:
                os.link(temp, path)  # whole or not at all; another process's key wins
        except FileExistsError:
            pass
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temp)


def _mac(key: bytes, name: str, body: str) -> str:
    return hmac.new(key, f"{name}\n{body}".encode(), hashlib.sha256).hexdigest()


def read(name: str) -> Any:
    """Return the JSON data of the cache entry ``name``, or None (missing or refused)."""
    root = usable_root()
    if root is None or not _safe_folder(root) or not _FILE.fullmatch(name):
        return None
    try:
        head, _, body = _read(root / f"{name}.json").partition("\n")
        key = _key(root, create=False)
        seal = (MAC_HEAD + _mac(key, name, body)).encode() if key is not None else b""
        if not seal or not hmac.compare_digest(head.encode(), seal):
            return None
        return json.loads(body)
    except _ERRORS:
        return None


def _clear(path: Path) -> None:
    """Remove what is at ``path`` if it is no regular file, so that an entry fits there.

    A symlink, FIFO, socket or device node loses its name only (a link's target stays);
    a folder is removed when empty. ``path`` is in the cache root, this user's own.
    """
    with contextlib.suppress(OSError):
        mode = os.lstat(path).st_mode
        if stat.S_ISDIR(mode):
            os.rmdir(path)
        elif not stat.S_ISREG(mode):
            os.unlink(path)


def write(name: str, data: Any) -> None:
    """Write ``data`` as the sealed cache entry ``name`` (silently skipped when it cannot)."""
    try:
        folder = usable_root()
        if folder is None or not _FILE.fullmatch(name):
            return
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not _safe_folder(folder):
            return
        key = _key(folder, create=True)
        if key is not None:
            body = json.dumps(data)
            path = folder / f"{name}.json"
            _clear(path)
            atomic_write_text(path, f"{MAC_HEAD}{_mac(key, name, body)}\n{body}")
    except Exception:  # noqa: BLE001 - the cache is best effort, never an error
        return
