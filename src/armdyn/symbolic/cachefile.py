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
changed) is ignored and made again. A key that is not this user's private file disables
the cache (one line on stderr).
"""

from __future__ import annotations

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

from armdyn.util import atomic_write_text, cache_dir

MAX_BYTES = 32 * 2**20  # [B], size of one file (a 9-joint robot's derivation: 3 MB)
KEY_FILE = "key"
MAC_HEAD = "armdyn-hmac-sha256 "
_FILE = re.compile(r"[0-9a-f]{64}(?:-[a-z]{1,8}[0-9]{0,3}(?:-[0-9a-z]{1,8})*)?")
_ERRORS = (OSError, ValueError, UnicodeDecodeError, RecursionError)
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
    """Return the folder's key (made when missing and ``create``), or None if refused."""
    path = root / KEY_FILE
    for _ in range(2):
        try:
            key = bytes.fromhex(_read(path, group_other=0o077, limit=64).strip())
        except FileNotFoundError:
            if not create:
                return None
            fd, temp = tempfile.mkstemp(dir=root, prefix=".key-")  # mode 0600
            try:
                with os.fdopen(fd, "w") as out:
                    out.write(os.urandom(32).hex())
                os.link(temp, path)  # whole or not at all; another process's key wins
            except FileExistsError:
                pass
            finally:
                os.unlink(temp)
            continue
        except _ERRORS:
            key = b""
        if len(key) == 32:
            return key
        break
    _warn_once(str(path), f"cache key {path} is not a private file of this user's")
    return None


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
        if key is None or not hmac.compare_digest(head, MAC_HEAD + _mac(key, name, body)):
            return None
        return json.loads(body)
    except _ERRORS:
        return None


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
            atomic_write_text(folder / f"{name}.json", f"{MAC_HEAD}{_mac(key, name, body)}\n{body}")
    except Exception:  # noqa: BLE001 - the cache is best effort, never an error
        return
