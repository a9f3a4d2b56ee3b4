"""The error tree of armdyn: one root, subclasses that carry the bad value.

Every error raised on bad input is an :class:`ArmdynError`, which is also a
:class:`ValueError` (``except ValueError`` catches it). The command line prints its
message as one line ``armdyn: error: …`` and exits with status 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class ArmdynError(ValueError):
    """Root of every error armdyn raises on bad input; a :class:`ValueError` as well.

    Attributes:
        value: The offending value (a file name, a field value, a robot name …), if any.
        allowed: What would have been accepted, in words or as a list.
    """

    def __init__(self, message: str, *, value: Any = None, allowed: Any = None) -> None:
        """Create the error.

        Args:
            message: One line saying what was wrong and what is allowed.
            value: The offending value.
            allowed: What would have been accepted.
        """
        super().__init__(message)
        self.value = value
        self.allowed = allowed


class InputFileError(ArmdynError):
    """A file that is missing, unreadable, of an unknown kind or malformed."""


class ParameterError(ArmdynError):
    """A robot parameter that is missing, unknown, of the wrong type or out of range.

    Attributes:
        source: The file (or ``"<python>"``) the parameters came from.
        link: The 1-based link number, or ``None`` for top-level fields.
        field: The field name.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str = "<python>",
        link: int | None = None,
        field: str | None = None,
        value: Any = None,
        allowed: Any = None,
    ) -> None:
        """Create the error; the message is prefixed with where the field is."""
        where = source
        if link is not None:
            where += f": link {link}"
        if field is not None:
            where += f": field '{field}'"
        super().__init__(f"{where}: {message}", value=value, allowed=allowed)
        self.source = source
        self.link = link
        self.field = field


class RobotNotFoundError(ArmdynError):
    """A ROBOT argument that names no known robot."""


class ModelError(ArmdynError):
    """A robot model armdyn cannot use (malformed URDF, floating base, entities …)."""


class ConfigurationError(ArmdynError):
    """A joint configuration (or velocity, motion …) of the wrong size or not numeric."""


class NativeError(ArmdynError):
    """A C compiler that failed, or a compiled kernel that does not load or is of another robot."""


class SolutionError(ArmdynError):
    """A solution file that cannot be read as expressions (syntax, shape, symbols)."""


def near_names(name: str, allowed: Iterable[str]) -> str:
    """Return a hint like ``" (did you mean 'Izz'?)"`` for a misspelt name, or ``""``."""
    close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.5)
    if not close:
        lowered = {a.lower(): a for a in allowed}
        if name.lower() in lowered:
            close = [lowered[name.lower()]]
    return f" (did you mean '{close[0]}'?)" if close else ""
