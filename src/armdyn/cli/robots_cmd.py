"""``armdyn robots [--json]``: the robots of example-robot-data, with their joint counts."""

from __future__ import annotations

import argparse
import json

from armdyn.robot.erd import erd_robots

HELP = "list the example-robot-data robots (erd:NAME) with their joint counts"
EXAMPLES = """\
examples:
  armdyn robots                  name, joints and whether armdyn can load it
  armdyn robots --json           one JSON list of {name, joints, supported, note}
  armdyn explicit erd:ur5 --q 0,0,0,0,0,0
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --json."""
    parser.add_argument("--json", action="store_true", help="print one JSON list")


def run(args: argparse.Namespace) -> int:
    """Print the robots; return 0."""
    robots = erd_robots()
    if args.json:
        print(
            json.dumps(
                [
                    {"name": r.name, "joints": r.joints, "supported": r.supported, "note": r.note}
                    for r in robots
                ]
            )
        )
        return 0
    width = max(len(r.name) for r in robots) + 4
    print(f"{'ROBOT':<{width}}joints  note")
    for r in robots:
        note = "" if r.supported else f"not supported: {r.note}"
        joints = str(r.joints) if r.joints else "-"
        print(f"{'erd:' + r.name:<{width}}{joints:>6}  {note}".rstrip())
    supported = sum(r.supported for r in robots)
    print(f"{supported} of {len(robots)} robots can be loaded (fixed base, URDF)")
    return 0
