"""The kernel cache: compiled closed forms kept as data, one entry per robot model.

The folder is ``$ARMDYN_CACHE_DIR`` if set, else platformdirs' user cache
(``$XDG_CACHE_HOME/armdyn``), then ``kernels/`` in it; both are made with mode 0700 and
used only while they are directories (not links) owned by this user and closed to
others. An entry is three files named by the key (:func:`model_key`: a SHA-256 of the
model's numbers, the gravity, the kernel's lanes, the compiler and its flags, and
armdyn's version): ``KEY.c`` (the source, for reading), ``KEY.so`` and ``KEY.json`` (the
metadata, written last). An entry is used only when its metadata is well formed, names
this key, the joint count and the lanes asked for, lists the exactly-zero rows a kernel
of that size can have, and records the SHA-256 of the library as it is on disk; the
caller checks the kernel against Pinocchio before use. Anything else is ignored and
rebuilt: a file planted or altered by hand costs a build, never a wrong number.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
import tempfile
from pathlib import Path

from armdyn.codegen.runtime import Kernel, block_rows, load_library
from armdyn.digest import model_digest
from armdyn.errors import NativeError
from armdyn.model import Robot
from armdyn.util import cache_dir, clean_stale_temps

FORMAT = 1  # the layout of an entry
META_BYTES = 1 << 20  # [B], a metadata file larger than this is not read


def _private(folder: Path) -> bool:
    """Make ``folder`` (mode 0700) if missing; return whether it is this user's alone."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(folder)
    except OSError:
        return False
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid():
        return False
    if info.st_mode & 0o077:
        try:
            os.chmod(folder, 0o700)
        except OSError:
            return False
    return True


def folder() -> Path | None:
    """Return the kernel folder, or None where it is not private (module docstring)."""
    root = cache_dir()
    kernels = root / "kernels"
    if not (_private(root) and _private(kernels)):
        return None
    clean_stale_temps(kernels)
    return kernels


def model_key(robot: Robot, lanes: int, compiler: tuple[str, ...]) -> str:
    """Return the hex SHA-256 of what a robot's kernel is made from (module docstring)."""
    from armdyn import __version__

    return model_digest(
        robot, f"armdyn {__version__}", f"kernel {FORMAT}", f"lanes {lanes}", *compiler
    )


def _sha256(path: Path) -> str:
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def _owned_file(path: Path) -> bool:
    try:
        info = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(info.st_mode) and info.st_uid == os.getuid() and not info.st_mode & 0o022


def _unwritten(value: object, n: int) -> tuple[int, ...] | None:
    rows = block_rows(n)
    if not isinstance(value, list) or len(value) > rows:
        return None
    if not all(type(k) is int and n <= k < rows for k in value):
        return None
    return tuple(sorted(set(value)))


def load(key: str, n: int, lanes: int) -> Kernel | None:
    """Return the cached kernel of ``key`` (n joints, ``lanes``), or None (module docstring)."""
    where = folder()
    if where is None:
        return None
    meta_path, library = where / f"{key}.json", where / f"{key}.so"
    if not (_owned_file(meta_path) and _owned_file(library)):
        return None
    try:
        if os.path.getsize(meta_path) > META_BYTES:
            return None
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not (
        isinstance(meta, dict)
        and meta.get("format") == FORMAT
        and meta.get("key") == key
        and meta.get("n") == n
        and meta.get("lanes") == lanes
    ):
        return None
    unwritten = _unwritten(meta.get("unwritten"), n)
    try:
        if unwritten is None or meta.get("library_sha256") != _sha256(library):
            return None
        function, loaded = load_library(str(library))
    except (OSError, NativeError):
        return None
    return Kernel(None, n, lanes, unwritten, function, loaded)


def store(key: str, kernel: Kernel, source: str, library: str, robot_name: str) -> None:
    """Keep the compiled ``library`` (a temporary file) of ``kernel`` as the entry ``key``.

    The library is renamed into place (a process that loaded it keeps its mapping); the
    source and then the metadata are written through temporary files. Nothing is kept
    where the folder is not private; a failure to write leaves no entry.
    """
    where = folder()
    if where is None or os.path.dirname(library) != str(where):
        return
    meta = {
        "format": FORMAT,
        "key": key,
        "n": kernel.n,
        "lanes": kernel.lanes,
        "unwritten": list(kernel.unwritten),
        "library_sha256": _sha256(Path(library)),
        "robot": str(robot_name)[:200],
    }
    try:
        os.replace(library, where / f"{key}.so")
        for suffix, text in ((".c", source), (".json", json.dumps(meta, indent=1))):
            fd, tmp = tempfile.mkstemp(prefix=f".{key}{suffix}.armdyn-", suffix=".tmp", dir=where)
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text)
            os.replace(tmp, where / f"{key}{suffix}")
    except OSError:
        return


def discard(library: str) -> None:
    """Remove the temporary ``library`` if :func:`store` did not keep it (its mapping stays)."""
    with contextlib.suppress(FileNotFoundError):
        os.unlink(library)


def temporary_library(key: str) -> str:
    """Return a fresh path for a library compiled for ``key`` (in the folder, else /tmp).

    A name of its own, so that loading it never returns a library of the same name
    already loaded in this process.
    """
    where = folder()
    fd, path = tempfile.mkstemp(
        prefix=f".{key}.so.armdyn-", suffix=".tmp", dir=None if where is None else where
    )
    os.close(fd)
    os.unlink(path)
    return path
