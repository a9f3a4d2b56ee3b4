"""``armdyn bench [--json] [--quick]``: the benchmark, as ratios against in-process baselines."""

from __future__ import annotations

import argparse
import json
import sys

HELP = "benchmark armdyn against Pinocchio called directly and other baselines"
EXAMPLES = """\
examples:
  armdyn bench                 the full benchmark as a table (a few minutes)
  armdyn bench --quick --json  small sizes, one JSON list of {case, n, armdyn_us, ...}
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --json and --quick."""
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
        "--quick", action="store_true", help="smaller batches and fewer repetitions (for tests)"
    )


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print a table (or JSON); return 0."""
    from armdyn.apps import bench_batch
    from armdyn.apps.bench import machine, markdown, run_all, table

    def progress(message: str) -> None:
        if not (args.json or args.markdown):
            print(f"  {message} …", file=sys.stderr, flush=True)

    results = run_all(quick=args.quick, progress=progress)
    results += bench_batch.run(args.quick, progress)
    if args.json:
        print(json.dumps([r.as_dict() for r in results]))
    elif args.markdown:
        print(markdown(results))
    else:
        print(f"machine: {machine()}")
        print("figures per configuration, medians; ratio = armdyn / baseline (same process)")
        print(table(results))
    return 0
