"""``armdyn bench [ROBOT ...] [--json] [--quick]``: ratios against in-process baselines."""

from __future__ import annotations

import argparse
import json
import sys

from armdyn.bench import batch as bench_batch
from armdyn.bench import floating as bench_floating
from armdyn.bench import identify as bench_identify
from armdyn.bench.cases import reference_cases, run_all
from armdyn.bench.report import machine, markdown, table
from armdyn.dynamics.eligibility import eligible, why_not
from armdyn.errors import ConfigurationError
from armdyn.robot.model import load

HELP = "benchmark armdyn against Pinocchio called directly and other baselines"
EXAMPLES = """\
Without ROBOT: every case (the 3-link arm, planar arms, erd:ur5, erd:panda, the PUMA 560
of urdf/puma560.toml, derivations, the main job). With ROBOTs: for each, the Pinocchio
engine against direct Pinocchio calls and the robot's closed form against the Pinocchio
loop, sympy.lambdify of its derivation and the memory-write bound of its output.

examples:
  armdyn bench                    the full benchmark as a table (about eight minutes)
  armdyn bench urdf/scara.toml    the cases of one robot
  armdyn bench --quick --json     small sizes, one JSON list of {case, n, armdyn_us, ...}
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT (any number), --json, --markdown and --quick."""
    parser.add_argument(
        "robots",
        nargs="*",
        metavar="ROBOT",
        help="parameters file, .urdf file or erd:NAME to benchmark (default: every case)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON list of {case, n, armdyn_us, baseline, baseline_us, ratio}",
    )
    parser.add_argument(
        "--markdown",
        action="store_true",
        help="print a Markdown table with the machine line (for README.md)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smaller batches, fewer repetitions, a 4-link derivation (for tests)",
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print a table (or JSON); return 0."""

    def progress(message: str) -> None:
        if not (args.json or args.markdown):
            print(f"  {message} …", file=sys.stderr, flush=True)

    robots = [load(name) for name in args.robots]
    for name, robot in zip(args.robots, robots):
        if not eligible(robot):
            raise ConfigurationError(
                f"ROBOT {name}: no closed form to benchmark ({why_not(robot)}); "
                "robots the closed form admits are allowed",
                value=name,
            )
    if robots:
        results = []
        for robot in robots:
            tag = bench_batch.short(robot.name)
            progress(f"{tag}-single")
            results += reference_cases(robot, tag, args.quick)
        results += bench_batch.run(args.quick, progress, robots, extras=False)
    else:
        results = run_all(quick=args.quick, progress=progress)
        results += bench_batch.run(args.quick, progress)
        results += bench_identify.run(args.quick, progress)
        results += bench_floating.run(args.quick, progress)
    if args.json:
        print(json.dumps([r.as_dict() for r in results]))
    elif args.markdown:
        print(markdown(results))
    else:
        print(f"machine: {machine()}")
        print("figures per configuration, medians; ratio = armdyn / baseline (same process)")
        print(table(results))
    return 0
