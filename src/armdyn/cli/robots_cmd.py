"""``armdyn robots [--json]``: the robots of example-robot-data, with base and joint count."""

from __future__ import annotations

import argparse
import json

from armdyn.robot.erd import erd_robots

HELP = "list the example-robot-data robots (erd:NAME) with their base and joint counts"
EXAMPLES = """\
examples:
  armdyn robots                  name, base, joints and whether armdyn can load it
  armdyn robots --json           one JSON list of {name, base, joints, supported, note}
  armdyn explicit erd:ur5 --q 0,0,0,0,0,0
  armdyn explicit erd:so100 --base fixed --q 0,0,0,0,0,0
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --json."""
    parser.add_argument("--json", action="store_true", help="print one JSON list")


def run(args: argparse.Namespace) -> int:
    """Print the robots; return 0."""
    robots = erd_robots()
    if args.json:
        rows = [
            {
                "name": r.name,
                "base": r.base,
                "joints": r.joints,
                "supported": r.supported,
                "note": r.note,
            }
            for r in robots
        ]
        print(json.dumps(rows))
        return 0
    width = max(len(r.name) for r in robots) + 4
    print(f"{'ROBOT':<{width}}{'base':<10}joints  note")
    for r in robots:
        note = "" if r.supported else f"not supported: {r.note}"
        if r.supported and r.joints == 0:
            note = "no joints: floating base only"
        joints = str(r.joints) if r.joints or r.supported else "-"
        print(f"{'erd:' + r.name:<{width}}{r.base:<10}{joints:>6}  {note}".rstrip())
    supported = sum(r.supported for r in robots)
    print(
        f"{supported} of {len(robots)} robots can be loaded (--base fixed|floating; "
        "default: as example-robot-data ships them)"
    )
    return 0
