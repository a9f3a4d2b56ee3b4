"""``armdyn identify ROBOT DATA [--method M] [--validate F] [-o FILE] [--plot FILE.png]``.

Progress goes to standard error, one short line a step (``armdyn: building the
regressor …``), as ``armdyn derive`` does, whatever stdout is (``--json`` keeps stdout one
JSON object, and the "wrote FILE" lines go to stderr too); ``--quiet`` turns both off.
The outputs are checked before the fit (suffix, folder) and written before the report is
printed, so a refusal (a .urdf of a fit that is not physically consistent) prints one
error line only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from armdyn.cli.common import add_base, add_drive, add_gravity, add_lock

HELP = "identify the base parameters of a robot from measured q, (q̇, q̈) and τ"
EXAMPLES = """\
DATA is a CSV file with a header (t, q1…, optional qd1… and qdd1…, tau1…; joint names may
replace the numbers: q_panda_joint1) or an .npz file (arrays t, q, tau, optional qd, qdd),
in SI units, numbered in the order of the robot's joints (after --lock). Joints the data
leaves out are locked at 0. When a rate is missing, the
series is resampled, low-pass filtered (--cutoff, 10 Hz) and differentiated; the
regressor is filtered the same way. --method consistent fits every standard parameter
with each body physically consistent; -o FILE.urdf writes the robot's URDF with the
identified inertials (every body must be physically consistent), -o FILE.json or .toml
the result with every standard parameter's value. --plot needs matplotlib.

examples:
  armdyn identify erd:ur5 motion.csv
  armdyn identify erd:ur5 motion.csv --friction viscous,coulomb --validate 0.3 --json
  armdyn identify erd:panda motion.npz --method wls --validate-with other.npz
  armdyn identify erd:ur5 motion.csv --method consistent -o ur5_identified.urdf --plot fit.png
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, DATA, --gravity, --friction, --armature, --method, validation, outputs."""
    parser.add_argument("robot", metavar="ROBOT", help="parameters file, .urdf file or erd:NAME")
    parser.add_argument("data", metavar="DATA", help="the measured motion (.csv or .npz)")
    add_gravity(parser)
    add_base(parser)
    add_lock(parser)
    add_drive(parser, "viscous,coulomb,offset")
    parser.add_argument(
        "--method",
        choices=("ols", "wls", "consistent"),
        default="ols",
        help="least squares, weighted, or physically consistent (default ols)",
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--validate",
        type=float,
        metavar="FRACTION",
        help="hold out this fraction at the end of DATA for validation",
    )
    group.add_argument("--validate-with", metavar="DATA2", help="validate on a second motion")
    parser.add_argument(
        "--cutoff",
        type=float,
        metavar="HZ",
        help="low-pass cutoff [Hz] (default 10 when a rate is missing)",
    )
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        help="write the identified robot (.urdf) or the result (.toml, .json)",
    )
    parser.add_argument(
        "--plot", metavar="FILE.png", help="plot measured and predicted torques (matplotlib)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress messages on standard error"
    )


def _cell(x: float | None, spec: str) -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, spec)


def _text(robot, result) -> str:
    from armdyn.check.report import wrap

    lines = [f"robot: {robot.name} ({robot.source}), n = {robot.n}"]
    condition = "infinite (singular)" if result.condition is None else f"{result.condition:.4g}"
    lines.append(f"gravity = {robot.gravity_text()}")
    if result.locked:
        lines += wrap("locked at 0 (not in DATA): " + ", ".join(result.locked))
    lines += [
        f"method: {result.method}, {result.samples} samples, "
        f"{len(result.base)} base parameters of {len(result.parameters)}",
        f"condition number of the base regressor: {condition}",
    ]
    if result.ill_conditioned:
        lines.append(
            "ill-conditioned: the data excites some parameters poorly; worst determined: "
            + ", ".join(result.worst())
        )
    lines += ["", f"{'name':<10}{'value':>14}{'σ %':>10}  combination"]
    for b in result.base:
        value, std = _cell(b["value"], ".6g"), _cell(b["std_percent"], ".3g")
        lines.append(f"{b['name']:<10}{value:>14}{std:>10}  {b['combination']}")
    held_out = result.series is not None and result.series.validation_start is not None
    where = "held-out data" if held_out else "the fitted data"
    lines += ["", f"NRMSE on {where}: RMS error / std of τ, identified and nominal (the robot's)"]
    lines.append(f"{'':<10}{'identified':>12}{'nominal':>10}")
    for i, (fit, own) in enumerate(zip(result.nrmse_fit, result.nrmse_nominal), start=1):
        lines.append(f"{'τ' + str(i):<10}{fit:>12.4g}{own:>10.4g}")
    poor = [f"τ{i}" for i, fit in enumerate(result.nrmse_fit, start=1) if fit > 1]
    if poor:
        lines += wrap(
            f"warning: NRMSE above 1 on {', '.join(poor)}: the model predicts worse than "
            "the mean torque; is DATA of this robot, its columns in q's order (--lock)?"
        )
    return "\n".join(lines)


def _progress(message: str) -> None:
    print(f"armdyn: {message}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """Identify; write the outputs; print the result; return 0."""
    from armdyn.cli.common import load_robot
    from armdyn.identify.fit import identify
    from armdyn.identify.parameters import friction_kinds
    from armdyn.identify.plot import check_plot, plot
    from armdyn.identify.results import check_output, write

    friction = friction_kinds(args.friction, what="--friction")
    output = check_output(args.output) if args.output is not None else None
    figure = check_plot(args.plot) if args.plot is not None else None
    robot = load_robot(args, fixed_base=True)  # fixed bases only, in this version
    result = identify(
        robot,
        args.data,
        friction=friction,
        armature=args.armature,
        method=args.method,
        validate=args.validate,
        validate_with=args.validate_with,
        cutoff=args.cutoff,
        progress=None if args.quiet else _progress,
    )
    wrote = []
    if output is not None:
        write(output, result, robot)
        wrote.append(f"wrote {output}")
    if figure is not None:
        plot(result, figure)
        wrote.append(f"wrote {figure}")
    if args.json:
        print(json.dumps(result.as_dict()))
        for line in wrote if not args.quiet else ():
            print(f"armdyn: {line}", file=sys.stderr)
    else:
        print(_text(result.model_robot, result))
        for line in wrote:
            print(line)
    return 0
