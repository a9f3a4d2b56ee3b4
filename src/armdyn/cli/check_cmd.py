"""``armdyn check ROBOT [--solution FILE] [--samples N] [--seed S] [--json]``: the cross-check.

Without ``--solution``: every independent solver against Pinocchio (a table of solver,
term, max abs error, max rel error, tolerance, verdict). With it: every entry of the
solution file against Pinocchio, each wrong entry named. Exit 0 all agree, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from armdyn.cli.common import add_robot, load_robot

HELP = "cross-check the explicit form of ROBOT: independent solvers or a solution file"
DEFAULT_SAMPLES = 100  # the default of --samples: keeps the default arm's check fast
SEED_SOLUTION = Path(__file__).resolve().parents[1] / "data" / "seed_three_link.toml"
EXAMPLES = """\
examples:
  armdyn check                                   every solver vs Pinocchio, default arm
  armdyn check erd:ur5 --samples 50 --seed 1
  armdyn check urdf/three_link.toml --solution solutions/seed_three_link.toml
  armdyn check --solution                        the shipped seed solution, default arm
  armdyn check arm.toml --solution mine.toml --json

A solution file is TOML with keys M, B, C, G: arrays of expression strings (G flat),
in the names q1…qn, L1…, r1…, m1…, Izz1…, g, pi, c12/s123 shorthands, sin, cos.
exit status: 0 all agree, 1 a mismatch, 2 bad input.
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --gravity, --solution, --samples, --seed and --json."""
    add_robot(parser)
    parser.add_argument("--solution", nargs="?", const=str(SEED_SOLUTION), metavar="FILE",
                        help="check this solution file (TOML); without FILE, the shipped "
                        "seed solution of the 3-link arm")
    parser.add_argument("--samples", type=_count, default=None, metavar="N",
                        help=f"random configurations (default {DEFAULT_SAMPLES}; zero and "
                        "±π/2 per joint are always added)")
    parser.add_argument("--seed", type=_count, default=0, metavar="S",
                        help="seed of the random configurations (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer; 0 or more is "
                                         "allowed") from None
    if not 0 <= value <= 1_000_000:
        raise argparse.ArgumentTypeError(f"{value} is out of range; 0 to 1000000 is allowed")
    return value


def _num(x: float) -> str:
    return f"{x:.3g}"


def _header(result: Any) -> list[str]:
    s = result.samples
    return [f"robot: {result.robot} ({result.source}), n = {result.n}",
            f"samples: {s.random} random (seed {s.seed}) + {s.special} special "
            f"(zero, ±π/2) = {s.random + s.special} configurations",
            "gravity = (" + ", ".join(f"{g:g}" for g in result.gravity) + ") m/s²"]


def crosscheck_text(result: Any) -> str:
    """Return the table of a :class:`armdyn.apps.crosscheck.CrossCheck` and its verdict line."""
    head = ("solver", "term", "max abs error", "max rel error", "tolerance", "verdict")
    cells = [(r.solver, r.term, _num(r.max_abs), _num(r.max_rel),
              "λmin > 0" if r.term == "M positive definite" else _num(r.tolerance),
              "ok" if r.ok else "MISMATCH") for r in result.rows]
    widths = [max(len(row[c]) for row in [head, *cells]) for c in range(len(head))]
    lines = _header(result) + [""]
    lines += ["  ".join(f"{x:<{w}}" for x, w in zip(row, widths)).rstrip()
              for row in [head, *cells]]
    lines += [f"note: {r.solver} {r.term}: {r.note}" for r in result.rows
              if r.term == "M positive definite" or (r.note and not r.ok)]
    lines += [f"note: {note}" for note in result.notes]
    lines.append(crosscheck_verdict(result))
    return "\n".join(lines)


def crosscheck_verdict(result: Any) -> str:
    """Return the one-line verdict of an engine cross-check."""
    solvers = result.solver_verdicts()
    if result.ok:
        return (f"verdict: ok: {len(solvers)} solvers ({', '.join(solvers)}) agree with "
                f"Pinocchio in {len(result.rows)} checks")
    bad = [f"{r.solver} {r.term}" for r in result.rows if not r.ok]
    return f"verdict: MISMATCH: {len(bad)} of {len(result.rows)} checks: {'; '.join(bad)}"


def _position(e: Any) -> str:
    return e.term + "[" + ",".join(str(p) for p in e.position) + "]"


def solution_text(result: Any) -> str:
    """Return the report of a :class:`armdyn.apps.solution_check.SolutionCheck`."""
    from armdyn.apps.solution_check import SOLUTION_TOL

    lines = _header(result) + [f"solution: {result.solution}",
                               f"tolerance: {SOLUTION_TOL:g} relative to the largest value "
                               "of each term over the samples", ""]
    wrong = result.wrong
    if wrong:
        lines.append(f"wrong ({len(wrong)}):")
    for e in wrong:
        q = ", ".join(f"{x:.4g}" for x in e.q)
        lines.append(f"  {e.entry} ({_position(e)}): at q = ({q}): yours = {e.yours:.10g}, "
                     f"expected = {e.expected:.10g}")
        if e.difference is not None:
            lines.append(f"      {e.entry}: yours − expected = {e.difference}")
    right = [e for e in result.entries if e.ok]
    lines.append(f"right ({len(right)}): " + (", ".join(e.entry for e in right) or "none"))
    lines += [f"note: {note}" for note in result.notes]
    if result.ok:
        lines.append(f"verdict: ok: all {len(result.entries)} entries agree with Pinocchio")
    else:
        lines.append(f"verdict: MISMATCH: {len(wrong)} of {len(result.entries)} entries "
                     f"wrong: {', '.join(e.entry for e in wrong)}")
    return "\n".join(lines)


def _json_head(result: Any) -> dict[str, Any]:
    s = result.samples
    return {"robot": result.robot, "source": result.source, "n": result.n,
            "gravity": list(result.gravity),
            "samples": {"random": s.random, "special": s.special, "seed": s.seed}}


def _finite(x: float) -> float | None:
    return x if x == x and abs(x) != float("inf") else None


def crosscheck_json(result: Any) -> dict[str, Any]:
    """Return the JSON object of an engine cross-check."""
    out = _json_head(result)
    out["checks"] = [{"solver": r.solver, "term": r.term, "max_abs_error": _finite(r.max_abs),
                      "max_rel_error": _finite(r.max_rel), "tolerance": r.tolerance,
                      "ok": r.ok, "note": r.note} for r in result.rows]
    out["solvers"] = result.solver_verdicts()
    out["notes"] = list(result.notes)
    out["ok"] = result.ok
    return out


def solution_json(result: Any) -> dict[str, Any]:
    """Return the JSON object of a solution check."""
    out = _json_head(result)
    out["solution"] = result.solution
    out["entries"] = [{"entry": e.entry, "position": list(e.position), "term": e.term,
                       "ok": e.ok, "yours": _finite(e.yours), "expected": e.expected,
                       "q": list(e.q), "difference": e.difference} for e in result.entries]
    out["notes"] = list(result.notes)
    out["ok"] = result.ok
    return out


def run(args: argparse.Namespace) -> int:
    """Run the check; return 0 when everything agrees, 1 otherwise."""
    from armdyn.apps import crosscheck
    from armdyn.limits import check_work

    robot = load_robot(args)
    samples = DEFAULT_SAMPLES if args.samples is None else args.samples
    check_work(robot.n, samples)
    if args.solution is not None:
        from armdyn.apps.solution_check import check_solution
        from armdyn.apps.solutionfile import read_solution

        solution = read_solution(args.solution, robot.n)
        result = check_solution(robot, solution, samples=samples, seed=args.seed)
        text = solution_text(result) if not args.json else json.dumps(solution_json(result))
    else:
        result = crosscheck.cross_check(robot, samples=samples, seed=args.seed)
        text = crosscheck_text(result) if not args.json else json.dumps(crosscheck_json(result))
    print(text)
    return 0 if result.ok else 1
