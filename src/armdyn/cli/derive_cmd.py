"""``armdyn derive ROBOT [--format …] [-o FILE] [--opspace [--task xy|xyphi]]``: symbolic forms.

M, B, C, G by default; with ``--opspace`` the operational space J, Lambda, p of the tip of
a planar parameter arm (:mod:`armdyn.symbolic.opspace`).
"""

from __future__ import annotations

import argparse
import json
import sys

from armdyn.cli.common import add_robot, load_robot
from armdyn.codegen.numpy_ import derivation_module
from armdyn.errors import ArmdynError
from armdyn.files import atomic_write_text, check_target
from armdyn.limits import DERIVE_MAX_DOF, check_derive_size

HELP = "derive the closed form M, B, C, G (--opspace: J, Lambda, p) of ROBOT symbolically (sympy)"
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
  armdyn derive --opspace                         J, Lambda, p of the tip (task xy)
  armdyn derive --opspace --task xyphi --format json -o opspace.json
  armdyn check --solution opspace.json            J, Lambda, p checked (task from the file)
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --gravity, --format, -o, --quiet, --force, --opspace and --task."""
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
    parser.add_argument(
        "--opspace",
        action="store_true",
        help="derive the operational space J, Lambda, p of the tip instead (planar "
        "parameter files; Lambda in closed form when the task has as many rows as joints)",
    )
    parser.add_argument(
        "--task",
        default=None,
        metavar="TASK",
        help="with --opspace: xy (default: x, y of the tip) or xyphi (and q1+…+qn)",
    )


def run(args: argparse.Namespace) -> int:
    """Derive, render and print or write; return 0."""
    robot = load_robot(args, fixed_base=True)  # no closed form of a floating base
    check_derive_size(robot.n, args.force)
    if args.task is not None and not args.opspace:
        raise ArmdynError(
            "--task is for --opspace only; allowed: derive --opspace --task xy|xyphi",
            value="--task",
            allowed="--opspace",
        )
    if args.opspace:
        from armdyn.symbolic.opspace import opspace_task  # sympy: once the input is valid

        opspace_task(robot, args.task)  # refused before any work or progress line
    if args.output is not None:
        check_target(args.output)  # fail before a long derivation, not after; '' refused
    from armdyn.symbolic import formats  # sympy: ~1 s, once the input is valid
    from armdyn.symbolic.derivation import derive  # imports sympy (~1 s), only for derivations

    def progress(message: str) -> None:
        print(f"armdyn: {message}", file=sys.stderr, flush=True)

    if args.opspace:
        text = _opspace_text(robot, args, progress)
        if args.output is not None:
            path = atomic_write_text(args.output, text)
            print(f"wrote {path} ({args.format}, opspace {args.task or 'xy'}, n = {robot.n})")
        else:
            sys.stdout.write(text)
        return 0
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


def _opspace_text(robot, args: argparse.Namespace, progress) -> str:
    """Return the rendering of the symbolic operational space of ``robot`` (``--opspace``)."""
    from armdyn.symbolic import opspace_formats as fmt
    from armdyn.symbolic.opspace import derive_opspace

    if not args.quiet:
        progress(f"deriving the operational space of the tip (task {args.task or 'xy'})")
    od = derive_opspace(robot, args.task)
    if args.format == "json":
        return json.dumps(fmt.to_json(od), indent=1) + "\n"
    render = {
        "markdown": fmt.to_markdown,
        "latex": fmt.to_latex,
        "python": fmt.to_python,
        "toml": fmt.to_toml,
    }[args.format]
    text = render(od)
    return text if text.endswith("\n") else text + "\n"
