"""``armdyn opspace ROBOT --q … [--qd …] [--frame NAME] [--task TASK] [--damping λ] [--json]``."""

from __future__ import annotations

import argparse
import json

import numpy as np

from armdyn.cli.common import (
    add_robot,
    configuration_of,
    load_robot,
    parse_numbers,
    velocity_names,
    velocity_of,
)

HELP = "print Khatib's operational-space form Λ ẍ + μ + p = F of a task frame of ROBOT"
EXAMPLES = """\
Λ = (J M⁻¹ Jᵀ)⁻¹, J̄ = M⁻¹ Jᵀ Λ, N = I − J̄ J, μ = J̄ᵀ (B[q̇q̇] + C[q̇²]) − Λ J̇q̇,
p = J̄ᵀ G; rows in base axes at the frame origin (Pinocchio's LOCAL_WORLD_ALIGNED).
Tasks: xy (default for planar parameter files), xyphi (planar only), position, pose
(default otherwise). Where J M⁻¹ Jᵀ is singular, --damping λ gives (J M⁻¹ Jᵀ + λ² I)⁻¹.
A floating base: --q has nq values (base x, y, z, quaternion x, y, z, w, then the
joints), --qd nv (the base's twist, then the joints); J has nv columns, M is nv × nv.

examples:
  armdyn opspace --q 0.1,0.2,0.3
  armdyn opspace urdf/three_link.toml --q 0.1,0.2,0.3 --qd 1,0,0 --task xyphi --json
  armdyn opspace erd:ur5 --q 0,-1.57,1.57,0,0,0 --frame tool0
  armdyn opspace erd:ur5 --q 0,0,0,0,0,0 --damping 0.01
"""
CELL = 13  # [characters] of a column of the text matrices


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT, --q, --qd, --frame, --task, --damping, --gravity, --lock and --json."""
    add_robot(parser)
    parser.add_argument(
        "--q",
        required=True,
        metavar="Q1,Q2,…",
        help="joint positions, one per joint [rad or m] (a floating base: x, y, z, quaternion "
        "x, y, z, w first)",
    )
    parser.add_argument(
        "--qd",
        default=None,
        metavar="V1,V2,…",
        help="joint velocities [rad/s or m/s] (default 0; a floating base: its twist first)",
    )
    parser.add_argument(
        "--frame",
        default=None,
        metavar="NAME",
        help="task frame: a frame or link name "
        "(default the tip: 'tip' for parameter files, else the tool frame)",
    )
    parser.add_argument(
        "--task",
        default=None,
        metavar="TASK",
        help="xy, xyphi (planar only), position or pose "
        "(default xy for planar parameter files, pose otherwise)",
    )
    parser.add_argument(
        "--damping",
        default="0",
        metavar="λ",
        help="damping λ ≥ 0 of Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹ "
        "(default 0: singular configurations are refused)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _number(x: float) -> str:
    return "0" if x == 0 else f"{x:.6g}"


def _matrix(title: str, A: np.ndarray, rows: list[str], columns: list[str]) -> list[str]:
    lines = ["", title, " " * 6 + "".join(f"{c:>{CELL}}" for c in columns)]
    for label, row in zip(rows, np.atleast_2d(A)):
        lines.append(f"{label:<6}" + "".join(f"{_number(x):>{CELL}}" for x in row))
    return lines


def _text(robot, space, condition: float) -> str:
    from armdyn.check.report import wrap
    from armdyn.opspace.tasks import task_labels

    labels = list(task_labels(space.task))
    joints = [f"q{i + 1}" for i in range(robot.n)]
    sizes = f"nq = {robot.nq}, nv = {robot.n}" if robot.floating else f"n = {robot.n}"
    lines = [f"robot: {robot.name} ({robot.source}), base {robot.base}, {sizes}"]
    if robot.floating:  # J's columns: the base's twist, then the joints
        joints = [f"v{i + 1}" for i in range(robot.n)]
        lines += wrap("velocities (q̇'s order, v1…): " + ", ".join(velocity_names(robot)))
    lines += wrap("joints (q's order): " + ", ".join(robot.joint_names))
    for label, values in (("q", space.q), ("q̇", space.qd)):
        lines += wrap(f"{label} = (" + ", ".join(f"{x:g}" for x in values) + ")")
    lines += [
        f"gravity = {robot.gravity_text()}",
        f"frame: {space.frame}; task: {space.task} ({len(labels)} rows: {', '.join(labels)}; "
        "base axes at the frame origin)",
        f"damping λ = {space.damping:g}",
        f"condition number of J M⁻¹ Jᵀ: {condition:.6g}",
    ]
    lines += _matrix("J (ẋ = J q̇)", space.J, labels, joints)
    lines += _matrix("J̇q̇", space.Jdot_qd[:, None], labels, [""])
    lines += _matrix("Lambda", space.Lambda, labels, labels)
    lines += _matrix("Jbar", space.Jbar, joints, labels)
    lines += _matrix("N (τ = Jᵀ F + Nᵀ τ₀)", space.N, joints, joints)
    lines += _matrix("mu", space.mu[:, None], labels, [""])
    lines += _matrix("p", space.p[:, None], labels, [""])
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the operational-space form; return 0."""
    import pinocchio as pin

    from armdyn.opspace.space import operational_space

    robot = load_robot(args)
    q = configuration_of(args, robot)
    qd = None if args.qd is None else velocity_of(args, robot, "--qd")
    damping = parse_numbers(args.damping, what="--damping", count=1)[0]
    space = operational_space(robot, q, qd, args.frame, args.task, damping)
    if args.json:
        keys = ("q", "qd", "gravity", "J", "Jdot_qd", "Lambda", "Jbar", "N", "mu", "p")
        data = {"robot": robot.name, "frame": space.frame, "task": space.task}
        if robot.floating:  # J's columns: velocity_names (the base's twist first)
            data.update(base="floating", nq=robot.nq, nv=robot.n, columns=velocity_names(robot))
        data.update({k: np.asarray(getattr(space, k)).tolist() for k in keys[:3]})
        data["damping"] = space.damping
        data.update({k: np.asarray(getattr(space, k)).tolist() for k in keys[3:]})
        print(json.dumps(data))
        return 0
    M = pin.crba(robot.model, robot.model.createData(), np.asarray(q, dtype=float))
    M = np.triu(M) + np.triu(M, 1).T
    condition = float(np.linalg.cond(space.J @ np.linalg.solve(M, space.J.T)))
    print(_text(robot, space, condition))
    return 0
