"""``armdyn`` with no subcommand: the main job on the default arm.

Writes the default arm's URDF, prints M, B, C, G at a sample configuration, and (as the
other subsystems land) runs the cross-check and writes the visualisation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from armdyn.check.crosscheck import cross_check
from armdyn.check.report import crosscheck_text, explicit_text
from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.reference import gravity_scale
from armdyn.errors import InputFileError
from armdyn.robot.model import load
from armdyn.viz.view import write_free_fall

SAMPLE_Q = (0.5, -0.4, 0.8)  # [rad], the sample configuration of the default arm
DEFAULT_OUT = "armdyn-out"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the main job's options to the top-level parser."""
    parser.add_argument(
        "--out-dir",
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"where the main job writes its files (default: {DEFAULT_OUT})",
    )


def sample_configuration(n: int) -> list[float]:
    """Return the main job's sample configuration for an n-joint arm [rad]."""
    return [SAMPLE_Q[i % len(SAMPLE_Q)] for i in range(n)]


def run(args: argparse.Namespace) -> int:
    """Run the main job; return its exit status."""
    from armdyn.robot.urdf import write_urdf  # imports yourdfpy (~1.5 s), only to write a URDF

    out = Path(args.out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(
            f"--out-dir {out}: cannot create ({exc.strerror})", value=str(out)
        ) from None
    robot = load(None)
    urdf_path = write_urdf(robot.arm, out / f"{robot.name}.urdf")
    print(f"URDF: wrote {urdf_path}")
    print()

    form = explicit_form(robot, sample_configuration(robot.n))
    scale = gravity_scale(robot, form.q)
    print(
        explicit_text(
            form,
            robot=robot.name,
            source=robot.source,
            joints=robot.joint_names,
            gravity_scale=scale,
        )
    )

    check = cross_check(robot, samples=50)  # every independent solver vs Pinocchio
    print()
    print("cross-check (armdyn check):")
    print(crosscheck_text(check))

    print(
        f"visualisation: wrote {write_free_fall(robot, out)} (free fall from rest, 5 s; "
        "open it in a browser, no server needed)"
    )
    return 0 if check.ok else 1
