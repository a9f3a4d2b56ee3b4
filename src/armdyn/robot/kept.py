"""Robots loaded from strings, kept once per process and reused while their file is unchanged.

:func:`load_once` keeps a robot loaded from a string, a path or ``None`` (with its gravity,
locks and base) in a least-recently-used table of :data:`CACHE_SIZE`; a file's robot is
checked at each call by ``os.stat`` (device, inode, size, mtime_ns) and loaded again when
those change; a file younger than :data:`RACY_NS` also has its bytes compared, since a
second edit within one timestamp tick can keep its size and mtime. ``erd:`` robots and
the default arm are installed data and are not checked. A failed load is not kept.
"""

from __future__ import annotations

import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any

import numpy as np

from armdyn.errors import ArmdynError
from armdyn.files import read_user_bytes

CACHE_SIZE = 32  # robots loaded from strings kept in memory (least recently used dropped)
RACY_NS = 2_000_000_000  # [ns] a file younger than this may change again within its mtime


def load_once(
    robot: Any,
    gravity: Any,
    lock: Mapping[str, float | None] | None,
    base: str | None,
    load: Callable,
) -> Any:
    """Return ``load(robot, gravity, lock, base)``, kept for a string, path or None.

    The key holds the string and the gravity, locks and base (module docstring).
    """
    if gravity is None and lock is None and type(robot) is str:
        key: tuple | None = (robot, None, None, base)  # the common cases, kept quick
    elif gravity is None and lock is None and isinstance(robot, PurePath):
        key = (os.fspath(robot), None, None, base)
    else:
        key = _cache_key(robot, gravity, lock, base)
    if key is None:
        return load(robot, gravity, lock, base)
    found = _recall(key)
    if found is not None:
        return found
    text = key[0]
    if text is None or text.startswith("erd:"):  # installed data
        loaded = load(robot, gravity, lock, base)
        _remember(key, _Kept(loaded, None, None, None))
        return loaded
    started = time.time_ns()
    before, content = _stamp(text), None
    if before is not None and started - before[3] < RACY_NS:
        try:
            content = read_user_bytes(text)  # read before loading: a change means a reload
        except ArmdynError:
            before = None
    loaded = load(robot, gravity, lock, base)
    if before is not None and _stamp(text) == before:
        _remember(key, _Kept(loaded, text, before, content))
    return loaded


@dataclass(frozen=True)
class _Kept:
    """A robot loaded from a string, and how to tell that its file is unchanged.

    Attributes:
        robot: The robot.
        path: The file checked at each call, or None (installed data: never checked).
        stamp: (st_dev, st_ino, st_size, st_mtime_ns) of the file when it was loaded.
        content: The file's bytes while its mtime is less than RACY_NS old, else None.
    """

    robot: Any
    path: str | None
    stamp: tuple[int, int, int, int] | None
    content: bytes | None


_KEPT: OrderedDict[tuple, _Kept] = OrderedDict()
_KEPT_LOCK = threading.Lock()


def _plain(value: Any) -> float | None:
    """Return a number as a float for a cache key; raise TypeError for anything else."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(value)
    return float(value)


def _cache_key(robot: Any, gravity: Any, lock: Any, base: str | None = None) -> tuple | None:
    """Return the cache key of a string (or path, or None) robot, or None: not cached."""
    if robot is None:
        text = None
    elif isinstance(robot, str):
        text = robot
    elif isinstance(robot, os.PathLike):
        text = os.fspath(robot)
        if not isinstance(text, str):
            return None
    else:
        return None
    if gravity is not None and not isinstance(gravity, (list, tuple, np.ndarray)):
        return None
    try:
        g = None if gravity is None else tuple(_plain(v) for v in gravity)
        if not lock:
            locked = None
        elif isinstance(lock, Mapping) and all(isinstance(k, str) for k in lock):
            locked = tuple((k, None if v is None else _plain(v)) for k, v in lock.items())
        else:
            return None
    except TypeError:
        return None
    return (text, g, locked, base)


def _stamp(path: str) -> tuple[int, int, int, int] | None:
    """Return (st_dev, st_ino, st_size, st_mtime_ns) of ``path``, or None if it cannot be."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _recall(key: tuple) -> Any:
    """Return the kept robot of ``key`` if its file is unchanged; else forget it."""
    kept = _KEPT.get(key)  # reads need no lock: each OrderedDict operation is atomic
    if kept is None:
        return None
    try:
        _KEPT.move_to_end(key)
    except KeyError:  # dropped by another thread meanwhile
        pass
    if kept.path is None:
        return kept.robot
    stamp = _stamp(kept.path)
    if stamp == kept.stamp and kept.content is not None:  # young file: compare its bytes
        started = time.time_ns()
        try:
            same = read_user_bytes(kept.path) == kept.content
        except ArmdynError:
            same = False
        if same and _stamp(kept.path) == stamp and started - stamp[3] >= RACY_NS:
            _remember(key, _Kept(kept.robot, kept.path, stamp, None))  # old enough now
        elif not same:
            stamp = None
    if stamp != kept.stamp:
        with _KEPT_LOCK:
            if _KEPT.get(key) is kept:
                del _KEPT[key]
        return None
    return kept.robot


def _remember(key: tuple, kept: _Kept) -> None:
    with _KEPT_LOCK:
        _KEPT[key] = kept
        _KEPT.move_to_end(key)
        while len(_KEPT) > CACHE_SIZE:
            _KEPT.popitem(last=False)
