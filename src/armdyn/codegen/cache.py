"""The kernel cache: compiled closed forms kept as data, one entry per robot model.

The folder is ``$ARMDYN_CACHE_DIR`` if set, else platformdirs' user cache
(``$XDG_CACHE_HOME/armdyn``), then ``kernels/`` in it; both are made with mode 0700 and
used only while they are directories (not links) owned by this user that no one else can
write. An entry is three files named by the key (:func:`model_key`: a SHA-256 of the
model's numbers, the gravity, the kernel's lanes, the compiler and its flags, and
armdyn's version): ``KEY.c`` (the source, for reading), ``KEY.so`` and ``KEY.json`` (the
metadata, written last). An entry is used only when its files are this user's and closed
to others, its metadata names this key, the joint count and the lanes, the library's
SHA-256 as it is on disk matches it, the library is a whole ELF file, and the library's
own ``armdyn_key`` and ``armdyn_shape`` match (:func:`armdyn.codegen.runtime.load_library`);
the engine then checks it against Pinocchio before use and builds it again if it
disagrees. Anything else is ignored and rebuilt: a file planted or altered by hand costs
a build, never a wrong number. What the cache cannot stop is code planted by someone
who can write as this user, who could as well change the user's shell start-up files.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
import struct
import tempfile
from pathlib import Path

from armdyn import __version__
from armdyn.codegen.runtime import Kernel, load_library
from armdyn.errors import NativeError
from armdyn.files import cache_dir, clean_stale_temps
from armdyn.robot.digest import model_digest
from armdyn.robot.model import Robot

FORMAT = 2  # the layout of an entry
META_BYTES = 1 << 16  # [B], a metadata file larger than this is not read


def _private(folder: Path) -> bool:
    """Make ``folder`` (mode 0700) if missing; return whether it is this user's alone."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(folder)
    except OSError:
        return False
    return stat.S_ISDIR(info.st_mode) and info.st_uid == os.getuid() and not info.st_mode & 0o022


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
    return model_digest(
        robot, f"armdyn {__version__}", f"kernel {FORMAT}", f"lanes {lanes}", *compiler
    )


def _owned_file(path: Path) -> bool:
    try:
        info = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(info.st_mode) and info.st_uid == os.getuid() and not info.st_mode & 0o022


def _whole_elf(data: bytes) -> bool:
    """Return whether ``data`` is a 64-bit little-endian ELF file that holds all it lists.

    Every segment and the section header table must lie inside the file: a truncated
    library would crash the process that maps it.
    """
    if len(data) < 64 or data[:6] != b"\x7fELF\x02\x01":
        return False
    phoff, shoff = struct.unpack_from("<QQ", data, 32)
    phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", data, 54)
    if phentsize < 56 or phoff + phnum * phentsize > len(data):
        return False
    if shoff + shnum * shentsize > len(data):
        return False
    for k in range(phnum):
        entry = phoff + k * phentsize  # p_offset at +8, p_filesz at +32
        offset = struct.unpack_from("<Q", data, entry + 8)[0]
        filesz = struct.unpack_from("<Q", data, entry + 32)[0]
        if offset + filesz > len(data):
            return False
    return True


def verified_library(key: str, n: int, lanes: int) -> Path | None:
    """Return the cached library of ``key`` if its entry passes the checks, else None.

    The checks of the module docstring: both files owned by this user and private, the
    metadata small and of this format, key, n and lanes, the library's SHA-256 and a whole
    ELF file. The library's own key and shape are checked when it is loaded.
    """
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
        data = library.read_bytes()
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not (
        isinstance(meta, dict)
        and meta.get("format") == FORMAT
        and meta.get("key") == key
        and meta.get("n") == n
        and meta.get("lanes") == lanes
        and meta.get("library_sha256") == hashlib.sha256(data).hexdigest()
        and _whole_elf(data)
    ):
        return None
    return library


def load(key: str, n: int, lanes: int) -> Kernel | None:
    """Return the cached kernel of ``key`` (n joints, ``lanes``), or None (module docstring)."""
    library = verified_library(key, n, lanes)
    if library is None:
        return None
    try:
        function, loaded = load_library(str(library), key, n, lanes)
    except NativeError:
        return None
    return Kernel(None, n, lanes, function, loaded)


def store(key: str, kernel: Kernel, source: str, library: str, robot_name: str) -> None:
    """Keep the compiled ``library`` (a temporary file) of ``kernel`` as the entry ``key``.

    The library is renamed into place (a process that loaded it keeps its mapping); the
    source and then the metadata are written through temporary files. Nothing is kept
    where the folder is not private; a failure to write leaves no entry.
    """
    where = folder()
    if where is None or os.path.dirname(library) != str(where):
        return
    with open(library, "rb") as handle:
        digest = hashlib.file_digest(handle, "sha256").hexdigest()
    meta = {
        "format": FORMAT,
        "key": key,
        "n": kernel.n,
        "lanes": kernel.lanes,
        "library_sha256": digest,
        "robot": str(robot_name)[:200],
    }
    with contextlib.suppress(OSError):
        os.replace(library, where / f"{key}.so")
        for suffix, text in ((".c", source), (".json", json.dumps(meta, indent=1))):
            fd, tmp = tempfile.mkstemp(prefix=f".{key}{suffix}.armdyn-", suffix=".tmp", dir=where)
            with os.fdopen(fd, "w", encoding="utf-8") as handle:
                handle.write(text)
            os.replace(tmp, where / f"{key}{suffix}")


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
