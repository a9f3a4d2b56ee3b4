"""``armdyn torques [ROBOT] TRAJ [-o FILE] [--plot FILE.png]``: τ and its split along a motion."""

from __future__ import annotations

import argparse
import io
import unicodedata
from pathlib import Path

import numpy as np

from armdyn.cli.common import add_robot, load_robot
from armdyn.dynamics.engines import AUTO_BATCH_N, auto_reason
from armdyn.dynamics.torques import PARTS, read_trajectory, torques
from armdyn.errors import ArmdynError
from armdyn.files import atomic_write_bytes, atomic_write_text

HELP = "joint torques τ = M q̈ + B[q̇q̇] + C[q̇²] + G along a trajectory file"
EXAMPLES = """\
TRAJ is a .csv or .npy table, one row per sample, with either
  3n columns  q1..qn, qd1..qdn, qdd1..qdn   (positions, velocities, accelerations), or
  n+1 columns t, q1..qn                      (time [s], strictly increasing; positions):
              qd and qdd are numpy.gradient(., t, edge_order=2) applied once and twice
              (second-order central differences, second-order one-sided at the ends).
A .csv may start with a header naming these columns (any order); otherwise, and in a
.npy, the columns are in the order above. Units: rad (m for prismatic joints), s.
A floating base (--base floating, or erd: robots shipped so) has nq position columns
(base x, y, z, quaternion x, y, z, w of norm 1, then the joints) and nv velocity and
acceleration columns (base twist in the base frame, linear then angular, then the
joints); with t, q the rates come from pinocchio.difference between samples.

-o FILE.csv|.npy writes one row per sample: tau1..n, M_qdd1..n, B_qdqd1..n, C_qdsq1..n,
G1..n (τ, M q̈, B[q̇q̇], C[q̇²], G; N·m for revolute, N for prismatic joints; a
floating base's n = nv rows start with its wrench: force N, then moment N·m). Without -o
a summary is printed. ROBOT omitted: the default 3-link arm. --plot needs matplotlib
(pip install matplotlib).

examples:
  armdyn torques traj.csv                              the default arm, a summary
  armdyn torques erd:ur5 traj.csv -o torques.csv
  armdyn torques urdf/three_link.toml traj.npy --plot torques.png
  armdyn torques erd:panda traj.csv --lock panda_finger_joint1 --lock panda_finger_joint2
"""
OUTPUTS = (".csv", ".npy")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ROBOT (optional), TRAJ, --gravity, --lock, -o, --plot and --workers."""
    add_robot(parser)
    parser.add_argument("trajectory", metavar="TRAJ", help="the trajectory (.csv or .npy)")
    parser.add_argument(
        "-o",
        "--output",
        metavar="FILE",
        default=None,
        help="write τ and its split per sample (.csv or .npy)",
    )
    parser.add_argument(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="plot τ and its split per joint (PNG, matplotlib)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="workers of a closed-form batch (default: all available cores)",
    )


def _suffix(path: str, allowed: tuple[str, ...], option: str) -> Path:
    out = Path(path)
    if out.suffix.lower() not in allowed:
        raise ArmdynError(
            f"{option} {path}: '{out.suffix or out.name}' is not allowed; "
            f"{' or '.join(allowed)} is",
            value=path,
            allowed=list(allowed),
        )
    return out


MATPLOTLIB = "matplotlib"  # the library of --plot; in the extras notebooks and test
INSTALL_MATPLOTLIB = 'pip install matplotlib (or pip install "armdyn[notebooks]")'


def _require_matplotlib(plot: Path) -> None:
    """Refuse ``--plot`` before any work when matplotlib cannot be imported."""
    try:
        import matplotlib  # noqa: F401 - only whether it imports
    except ImportError:
        raise ArmdynError(
            f"--plot {plot}: matplotlib is not installed; install it with {INSTALL_MATPLOTLIB}",
            value=str(plot),
            allowed=MATPLOTLIB,
        ) from None


BASE_ROWS = ("base fx", "base fy", "base fz", "base mx", "base my", "base mz")


def units(robot) -> list[str]:
    """Return the unit of each row of τ (nv): N·m (revolute) or N (prismatic, base force)."""
    kinds = [joint.shortname().removeprefix("JointModel") for joint in robot.model.joints[1:]]
    out = []
    for kind in kinds:
        if kind == "FreeFlyer":
            out += ["N"] * 3 + ["N·m"] * 3
        else:
            out.append("N" if kind.startswith("P") and not kind.startswith("Planar") else "N·m")
    return out


def row_names(robot) -> list[str]:
    """Return the name of each row of τ: a floating base's wrench, then the joints."""
    if robot.base == "floating":
        return list(BASE_ROWS) + list(robot.joint_names[1:])
    return list(robot.joint_names)


def _unit_text(unit: list[str], floating: bool = False) -> str:
    if floating:
        return "the base's force N and moment N·m, then N·m, or N for prismatic joints"
    kinds = set(unit)
    return unit[0] if len(kinds) == 1 else "N·m, or N for prismatic joints"


def _table(rows: list[tuple[str, ...]]) -> list[str]:
    """Return rows as lines of left-aligned columns (combining dots over q take no column)."""

    def width(text: str) -> int:
        return sum(not unicodedata.combining(ch) for ch in text)

    widths = [max(width(row[c]) for row in rows) for c in range(len(rows[0]))]
    return [
        "  " + "  ".join(x + " " * (w - width(x)) for x, w in zip(row, widths)).rstrip()
        for row in rows
    ]


def _columns(n: int) -> list[str]:
    return [f"{part}{i}" for part in PARTS for i in range(1, n + 1)]


def _write(result, path: Path) -> None:
    table = result.table()
    if path.suffix.lower() == ".npy":
        buffer = io.BytesIO()
        np.save(buffer, table, allow_pickle=False)
        atomic_write_bytes(path, buffer.getvalue())
        return
    text = io.StringIO()
    header = ",".join(_columns(result.qd.shape[-1]))
    np.savetxt(text, table, fmt="%.17g", delimiter=",", header=header, comments="")
    atomic_write_text(path, text.getvalue())


def _plot(result, path: Path, robot_name: str, unit: list[str], names: list[str]) -> None:
    import matplotlib  # matplotlib: heavy and optional, only for plots

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = result.qd.shape[-1]
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(8, 1.8 * n + 1), squeeze=False)
    parts = (
        (result.tau, "τ", "k"),
        (result.inertial, "M q̈", "C0"),
        (result.coriolis, "B[q̇q̇]", "C1"),
        (result.centrifugal, "C[q̇²]", "C2"),
        (result.gravity_torque, "G", "C3"),
    )
    for i, ax in enumerate(axes[:, 0]):
        for values, label, color in parts:
            ax.plot(values[:, i], label=label, color=color, lw=1.5 if label == "τ" else 1.0)
        ax.set_ylabel(f"{names[i]} [{unit[i]}]", fontsize="small")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(ncol=5, fontsize="small", loc="upper right")
    axes[0, 0].set_title(f"{robot_name}: torques, gravity {list(result.gravity)} m/s²")
    axes[-1, 0].set_xlabel("sample")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def _engine(robot, engine: str) -> str:
    """Return which engine computed the batch, and why not the closed form if it is not."""
    if engine == "closed-form":
        return "engine: closed form"
    if robot.floating:
        return "engine: Pinocchio (a floating base has no closed form)"
    reason = auto_reason(robot, (AUTO_BATCH_N, robot.n))[1]
    return f"engine: Pinocchio ({reason})"


def run(args: argparse.Namespace) -> int:
    """Evaluate the torques; write or print them; return 0."""
    output = _suffix(args.output, OUTPUTS, "-o") if args.output else None
    plot = _suffix(args.plot, (".png",), "--plot") if args.plot else None
    if plot is not None:
        _require_matplotlib(plot)
    robot = load_robot(args)
    unit = units(robot)
    q, qd, qdd = read_trajectory(args.trajectory, robot)
    result = torques(robot, q, qd, qdd, workers=args.workers)
    base = f"base {robot.base}" + (
        " (τ rows: its wrench, then the joints)" if robot.floating else ""
    )
    gravity = f"{base}; gravity {list(result.gravity)} m/s²; {_engine(robot, result.engine)}"
    if output is not None:
        _write(result, output)
        print(
            f"wrote {output}: {len(q)} samples × {5 * robot.n} columns (τ, M q̈, B[q̇q̇], "
            f"C[q̇²], G; {_unit_text(unit, robot.floating)}) of {robot.name}; {gravity}"
        )
    if plot is not None:
        _plot(result, plot, robot.name, unit, row_names(robot))
        print(f"wrote {plot}")
    if output is None:
        print(f"{robot.name}: {len(q)} samples; {gravity}")
        parts = (result.tau, result.inertial, result.coriolis, result.centrifugal)
        parts += (result.gravity_torque,)
        rows = [
            (
                "row" if robot.floating else "joint",
                "max |τ|",
                "max |M q̈|",
                "max |B[q̇q̇]|",
                "max |C[q̇²]|",
                "max |G|",
                "unit",
            )
        ]
        rows += [
            (name, *(f"{np.abs(x[:, i]).max():.6g}" for x in parts), unit[i])
            for i, name in enumerate(row_names(robot))
        ]
        print("\n".join(_table(rows)))
    return 0
