"""``armdyn derive ROBOT [--format …] [-o FILE]``: the symbolic closed form M, B, C, G."""

from __future__ import annotations

import argparse
import json
import sys

from armdyn.cli.common import add_robot, load_robot
from armdyn.codegen.numpy_ import derivation_module
from armdyn.files import atomic_write_text, check_target
from armdyn.limits import DERIVE_MAX_DOF, check_derive_size

HELP = "derive the closed form M, B, C, G of ROBOT symbolically (sympy)"
FORMATS = ("markdown", "latex", "python", "json", "toml")
EXAMPLES = f"""\
Arms from parameters files get symbolic L, r, m, Izz and g (the y-component of gravity);
URDF and erd: robots keep the URDF's numbers. A derivation is kept in memory for the
rest of the process (Python and notebooks: a second call is fast). Arms of more than
{DERIVE_MAX_DOF} joints need --force (the derivation takes minutes to hours).

examples:
  armdyn derive                                   the default 3-link arm, markdown
  armdyn derive urdf/three_link.toml --format json -o solution.json
  armdyn derive urdf/three_link.toml --format toml -o solution.toml
  armdyn derive erd:ur5 --format python -o ur5_explicit.py
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --gravity, --format, -o, --quiet and --force."""
    add_robot(parser)
    parser.add_argument(
        "--format", choices=FORMATS, default="markdown", help="output format (default: markdown)"
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        default=None,
        help="write to FILE (atomically) instead of standard output",
    )
    parser.add_argument(
        "--quiet", action="store_true", help="no progress messages on standard error"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help=f"derive even above {DERIVE_MAX_DOF} joints (slow: minutes to hours)",
    )


def run(args: argparse.Namespace) -> int:
    """Derive, render and print or write; return 0."""
    robot = load_robot(args)
    check_derive_size(robot.n, args.force)
    if args.output is not None:
        check_target(args.output)  # fail before a long derivation, not after; '' refused
    from armdyn.symbolic import formats  # sympy: ~1 s, once the input is valid
    from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

    def progress(message: str) -> None:
        print(f"armdyn: {message}", file=sys.stderr, flush=True)

    d = derive(robot, progress=None if args.quiet else progress)
    if args.format == "json":
        text = json.dumps(formats.to_json(d), indent=1) + "\n"
    else:
        render = {
            "markdown": formats.to_markdown,
            "latex": formats.to_latex,
            "python": derivation_module,
            "toml": formats.to_toml,
        }[args.format]
        text = render(d)
        text = text if text.endswith("\n") else text + "\n"
    if args.output is not None:
        path = atomic_write_text(args.output, text)
        print(f"wrote {path} ({args.format}, {d.robot_name}, n = {d.n})")
    else:
        sys.stdout.write(text)
    return 0
