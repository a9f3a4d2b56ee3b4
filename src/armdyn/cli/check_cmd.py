"""``armdyn check ROBOT [--solution FILE] [--samples N] [--seed S] [--json]``: the cross-check.

Without ``--solution``: every independent solver against Pinocchio (a table of solver,
term, max abs error, max rel error, tolerance, verdict). With it: every entry of the
solution file against Pinocchio, each wrong entry named, then the likely cause of the
wrong entries of each term when one explains them (check/diagnose.py). Exit 0 all agree,
1 otherwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from armdyn.check import crosscheck, report
from armdyn.cli.common import add_robot, load_robot
from armdyn.errors import ArmdynError
from armdyn.limits import DEFAULT_SAMPLES, check_work

HELP = "cross-check the explicit form of ROBOT: independent solvers or a solution file"
DEFAULT_SOLUTION = Path(__file__).resolve().parents[1] / "data" / "three_link_solution.toml"
EXAMPLES = """\
examples:
  armdyn check                                   every solver vs Pinocchio, default arm
  armdyn check erd:ur5 --samples 50 --seed 1
  armdyn check urdf/three_link.toml --solution solutions/three_link.toml
  armdyn check --solution                        the shipped solution of the default arm
  armdyn check arm.toml --solution mine.toml --json

A solution file is TOML (or JSON) with any of the keys M, B, C, G, J, Lambda, p:
arrays of expression strings (G and p flat; J, Lambda, p of the tip for --task), in the
names q1…qn, L1…, r1…, m1…, Izz1…, g, pi, c12/s123 shorthands, sin, cos.
exit status: 0 all agree, 1 a mismatch, 2 bad input.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --gravity, --solution, --samples, --seed and --json."""
    add_robot(parser)
    parser.add_argument(
        "--solution",
        nargs="?",
        const=str(DEFAULT_SOLUTION),
        metavar="FILE",
        help="check this solution file (TOML or JSON); without FILE, the shipped "
        "solution of the default 3-link arm (the CS223A solution set's, entry by entry)",
    )
    parser.add_argument(
        "--samples",
        type=_count,
        default=None,
        metavar="N",
        help=f"random configurations (default {DEFAULT_SAMPLES}, fewer if the work budget "
        f"asks, at least {crosscheck.MIN_SAMPLES}; zero and "
        "±π/2 per joint are always added)",
    )
    parser.add_argument(
        "--seed",
        type=_count,
        default=0,
        metavar="S",
        help="seed of the random configurations (default 0)",
    )
    parser.add_argument(
        "--task",
        default=None,
        metavar="TASK",
        help="with --solution: the task of its J, Lambda, p: xy (x, y of the tip) or xyphi "
        "(and q1+…+qn); default: the file's task key, else xy",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'{text}' is not an integer; 0 or more is allowed"
        ) from None
    if not 0 <= value <= 1_000_000:
        raise argparse.ArgumentTypeError(f"{value} is out of range; 0 to 1000000 is allowed")
    return value


def run(args: argparse.Namespace) -> int:
    """Run the check; return 0 when everything agrees, 1 otherwise."""
    robot = load_robot(args, fixed_base=args.solution is not None)  # solutions: fixed bases
    if args.samples is None:  # the default is fitted to the work budget
        samples = crosscheck.fitted_samples(robot.n)
    else:
        samples = args.samples
        check_work(robot.n, samples)
    if args.task is not None and args.solution is None:
        raise ArmdynError(
            "--task is for --solution only; allowed: check ROBOT --solution FILE --task xy|xyphi",
            value="--task",
            allowed="--solution",
        )
    if args.solution is not None:
        # both import sympy (~1 s), only to check a solution
        from armdyn.check.solution_check import check_solution
        from armdyn.check.solutionfile import read_solution

        solution = read_solution(args.solution, robot.n, task=args.task)
        result = check_solution(robot, solution, samples=samples, seed=args.seed)
        text = (
            report.solution_text(result)
            if not args.json
            else json.dumps(report.solution_json(result))
        )
    else:
        result = crosscheck.cross_check(robot, samples=samples, seed=args.seed)
        text = (
            report.crosscheck_text(result)
            if not args.json
            else json.dumps(report.crosscheck_json(result))
        )
    print(text)
    return 0 if result.ok else 1
