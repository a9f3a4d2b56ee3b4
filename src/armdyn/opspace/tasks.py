"""The tasks of the operational space: which rows of the frame's 6-row Jacobian are kept.

Pinocchio's frame Jacobian in LOCAL_WORLD_ALIGNED has rows (vx, vy, vz, ωx, ωy, ωz): the
velocity of the frame origin and the angular velocity, both in base axes. A task keeps
some of them: ``xy`` (vx, vy), ``xyphi`` (vx, vy, ωz: the rate of q1+…+qn of a planar
arm), ``position`` (vx, vy, vz) and ``pose`` (all six: linear then angular).
"""

from __future__ import annotations

from armdyn.errors import ArmdynError, near_names
from armdyn.robot.model import Robot

TASKS = {
    "xy": (0, 1),
    "xyphi": (0, 1, 5),
    "position": (0, 1, 2),
    "pose": (0, 1, 2, 3, 4, 5),
}
LABELS = ("x", "y", "z", "rx", "ry", "rz")  # the coordinate of each of the six rows
PLANAR_ONLY = ("xyphi",)

__all__ = ["LABELS", "TASKS", "TaskError", "default_task", "task_labels", "task_rows"]


class TaskError(ArmdynError):
    """A task that is unknown, or not defined for the robot (xyphi on a spatial robot)."""


def default_task(robot: Robot) -> str:
    """Return ``xy`` for planar parameter files, ``pose`` otherwise."""
    return "xy" if robot.arm is not None else "pose"


def task_rows(robot: Robot, task: str | None) -> tuple[str, tuple[int, ...]]:
    """Return (task name, rows of the 6-row frame Jacobian) of ``task`` (None: default).

    Raises:
        TaskError: An unknown task, or ``xyphi`` on a robot that is not a planar
            parameter file.
    """
    name = default_task(robot) if task is None else task
    if not isinstance(name, str) or name not in TASKS:
        raise TaskError(
            f"unknown task '{name}'{near_names(str(name), TASKS)}; allowed: {', '.join(TASKS)}",
            value=name,
            allowed=list(TASKS),
        )
    if name in PLANAR_ONLY and robot.arm is None:
        raise TaskError(
            f"{robot.source}: task '{name}' is for planar parameter files only; "
            "allowed here: xy, position, pose",
            value=name,
            allowed=["xy", "position", "pose"],
        )
    return name, TASKS[name]


def task_labels(task: str) -> tuple[str, ...]:
    """Return the row labels of ``task`` (x, y, φ for xyphi)."""
    if task == "xyphi":
        return ("x", "y", "φ")
    return tuple(LABELS[r] for r in TASKS[task])
