"""``armdyn excite ROBOT [--harmonics K] [--period T] [--rate HZ] [--seed S] -o FILE.csv``."""

from __future__ import annotations

import argparse

from armdyn.cli.common import add_drive, add_robot, load_robot, parse_numbers
from armdyn.errors import ConfigurationError

HELP = "write an exciting trajectory for identification (a Fourier series) as DATA CSV"
EXAMPLES = """\
A periodic finite Fourier series per joint (Swevers), at rest in the same pose at its
start and end, within the URDF's position and velocity limits (with a margin), its shape
and each joint's offset optimised for the condition number of the base regressor (the
friction and armature columns as given). Prints its condition number and that of a
random Fourier trajectory with the same harmonics and budgets, centred in the range. The
CSV has columns t, q1…, qd1…, qdd1…; add measured tau1… to identify from it.

examples:
  armdyn excite -o three_link.csv
  armdyn excite erd:ur5 --harmonics 5 --period 10 --rate 200 -o ur5_excite.csv
  armdyn excite erd:panda --lock panda_finger_joint1 --lock panda_finger_joint2 -o panda.csv
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --harmonics, --period, --rate, --seed, --friction, --armature and -o."""
    add_robot(parser)
    parser.add_argument(
        "--harmonics", default="5", metavar="K", help="harmonics of the series, 2 to 20 (5)"
    )
    parser.add_argument(
        "--period", default="10", metavar="T", help="period and duration [s], ≤ 3600 (10)"
    )
    parser.add_argument(
        "--rate", default="100", metavar="HZ", help="sampling rate [Hz], ≤ 10000 (100)"
    )
    parser.add_argument("--seed", default="0", metavar="S", help="random seed, ≥ 0 (0)")
    add_drive(parser, "viscous,coulomb,offset")
    parser.add_argument(
        "-o", "--output", required=True, metavar="FILE.csv", help="the CSV file to write"
    )


def _integer(text: str, option: str) -> int:
    value = parse_numbers(text, what=option, count=1)[0]
    if value != int(value):
        raise ConfigurationError(f"{option} '{text}': an integer is required", value=text)
    return int(value)


def run(args: argparse.Namespace) -> int:
    """Write the trajectory; print its condition number; return 0."""
    from armdyn.files import check_target
    from armdyn.identify.excite import check_arguments, excite
    from armdyn.identify.parameters import friction_kinds

    harmonics = _integer(args.harmonics, "--harmonics")
    period = parse_numbers(args.period, what="--period", count=1)[0]
    rate = parse_numbers(args.rate, what="--rate", count=1)[0]
    seed = _integer(args.seed, "--seed")
    friction = friction_kinds(args.friction, what="--friction")
    try:
        check_arguments(harmonics, period, rate, seed)
    except ConfigurationError as exc:  # the same message, naming the option
        raise ConfigurationError(f"--{exc}", value=exc.value, allowed=exc.allowed) from None
    check_target(args.output)
    if not str(args.output).lower().endswith(".csv"):
        raise ConfigurationError(
            f"-o {args.output}: a .csv file is written", value=args.output, allowed=".csv"
        )
    robot = load_robot(args, fixed_base=True)  # fixed bases only, in this version
    result = excite(robot, harmonics, period, rate, seed, friction, args.armature)
    path = result.write_csv(args.output)
    print(
        f"condition number of the base regressor: {result.condition:.10g} "
        f"(random Fourier trajectory, same harmonics and budgets: {result.baseline:.10g})"
    )
    print(f"wrote {path} ({result.t.size} samples, {robot.n} joints, {period:g} s)")
    return 0
