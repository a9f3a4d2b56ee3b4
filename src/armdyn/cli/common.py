"""Arguments and parsing shared by the subcommands (ROBOT, --gravity, --q, --json)."""

from __future__ import annotations

import argparse
import math
import re

from armdyn.errors import ConfigurationError

_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^[-+]?(inf|nan)$", re.I | re.A)


def add_robot(parser: argparse.ArgumentParser) -> None:
    """Add the optional positional ROBOT and ``--gravity``."""
    parser.add_argument("robot", nargs="?", default=None, metavar="ROBOT",
                        help="parameters file, .urdf file or erd:NAME (default: the 3-link "
                        "arm)")
    add_gravity(parser)


def add_gravity(parser: argparse.ArgumentParser) -> None:
    """Add ``--gravity GX,GY,GZ``."""
    parser.add_argument("--gravity", metavar="GX,GY,GZ", default=None,
                        help="gravity in the base frame [m/s²] (default (0,-9.81,0) for "
                        "parameter files, (0,0,-9.81) for URDF and erd:)")


def parse_numbers(text: str, *, what: str, count: int | None = None) -> list[float]:
    """Parse ``"1,2.5,-3"`` into floats; raise ConfigurationError naming ``what``."""
    parts = [p.strip() for p in text.split(",")] if text.strip() else []
    values = []
    for part in parts:
        try:
            if not _NUMBER.match(part):
                raise ValueError(part)
            value = float(part)
        except ValueError:
            raise ConfigurationError(f"{what} '{text}': '{part}' is not a number; "
                                     "comma-separated numbers are allowed",
                                     value=part) from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{what} '{text}': '{part}' is not finite; finite "
                                     "numbers are allowed", value=part)
        values.append(value)
    if count is not None and len(values) != count:
        raise ConfigurationError(f"{what} '{text}' has {len(values)} values; {count} are "
                                 "required", value=text, allowed=count)
    return values


def gravity_of(args: argparse.Namespace) -> tuple[float, float, float] | None:
    """Return ``--gravity`` as a 3-tuple, or ``None`` when not given."""
    if getattr(args, "gravity", None) is None:
        return None
    return tuple(parse_numbers(args.gravity, what="--gravity", count=3))


def load_robot(args: argparse.Namespace):
    """Load ROBOT with ``--gravity`` applied."""
    from armdyn.model import load

    return load(args.robot, gravity=gravity_of(args))


def q_of(args: argparse.Namespace, n: int, *, option: str = "--q") -> list[float]:
    """Return ``--q`` as n floats."""
    return parse_numbers(getattr(args, option.lstrip("-").replace("-", "_")), what=option,
                         count=n)
