"""A small bounded memo, safe across threads: the values last asked for, by a key of content.

Used where one piece of work is a function of a robot's model alone (its polynomials, its
closed-form graph, its derivation): kept by :func:`armdyn.robot.digest.model_digest`, so
the value never depends on which call made it, only on the inputs.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any


class Memo:
    """The ``size`` values last asked for by :meth:`get`; the least recently used goes first.

    Args:
        size: How many values are kept.
    """

    def __init__(self, size: int) -> None:
        """Start empty."""
        self.size = size
        self._values: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable, make: Callable[[], Any], reuse: bool = True) -> Any:
        """Return the value kept for ``key``, or ``make()`` kept (always made if not ``reuse``).

        ``make`` runs outside the lock: two threads may make one value at once, and the
        later one is kept (both are the same function of the key).
        """
        if reuse:
            with self._lock:
                if key in self._values:
                    self._values.move_to_end(key)
                    return self._values[key]
        value = make()
        with self._lock:
            self._values[key] = value
            self._values.move_to_end(key)
            while len(self._values) > self.size:
                self._values.popitem(last=False)
        return value

    def __contains__(self, key: Hashable) -> bool:
        """Return whether a value is kept for ``key``."""
        with self._lock:
            return key in self._values

    def clear(self) -> None:
        """Drop every kept value."""
        with self._lock:
            self._values.clear()
