"""``armdyn identify --plot FILE.png``: measured, identified and nominal torque per joint.

One axis per joint over time: the measured torque, the torque of the identified
parameters and that of the robot's own (nominal) parameters; the validation part is
shaded and each title gives the NRMSE of the fit and of the nominal model. Drawn with
matplotlib's object API on an Agg canvas (no pyplot, no global state) and written
atomically.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.files import atomic_write_bytes, check_target
from armdyn.identify.base import INSTALL, MissingDependencyError

WIDTH = 9.0  # [inch]
ROW = 1.9  # [inch] height of one joint's axis
DPI = 100


def check_plot(path: str | os.PathLike[str]) -> Path:
    """Refuse now (before a fit) a plot path that cannot be written.

    Raises:
        ConfigurationError: The suffix is not .png.
        MissingDependencyError: matplotlib is not installed.
        InputFileError: The folder is missing or the target is not a regular file.
    """
    if Path(path).suffix.lower() != ".png":
        raise ConfigurationError(
            f"--plot {path}: a .png file is required", value=str(path), allowed=[".png"]
        )
    try:
        import matplotlib  # noqa: F401 - only whether it imports
    except ImportError:
        raise MissingDependencyError(
            f"--plot {path}: matplotlib is not installed; install it with {INSTALL}",
            value=str(path),
            allowed="matplotlib",
        ) from None
    return check_target(path)


def plot(result: Any, path: str | os.PathLike[str]) -> Path:
    """Write the torque plot of an identification result to ``path`` (.png).

    Args:
        result: An :class:`~armdyn.identify.fit.Identification` (its ``series``,
            ``nrmse_fit``, ``nrmse_nominal``, ``model_robot``).
        path: The PNG file to write.

    Raises:
        ConfigurationError: ``path`` is not a .png file.
        MissingDependencyError: matplotlib is not installed.
        InputFileError: The folder is missing or not writable.
    """
    path = check_plot(path)
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # heavy: only to plot
    from matplotlib.figure import Figure

    series = result.series
    t = np.asarray(series.t, dtype=float)
    n = series.measured.shape[1]
    robot = result.model_robot
    joints = list(robot.joint_names)
    kinds = [joint.shortname() for joint in robot.model.joints[1:]]
    units = ["N" if k.startswith("JointModelP") and "Planar" not in k else "N·m" for k in kinds]
    if len(joints) != n or len(units) != n:  # not one 1-dof joint per torque column
        joints, units = [f"joint {i}" for i in range(1, n + 1)], ["N·m or N"] * n
    height = ROW * n + 0.6  # [inch]
    figure = Figure(figsize=(WIDTH, height), dpi=DPI)
    FigureCanvasAgg(figure)
    axes = figure.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    # fixed margins [inch]: matplotlib's automatic layouts cost a second or more
    figure.subplots_adjust(
        left=0.8 / WIDTH,
        right=1 - 0.2 / WIDTH,
        top=1 - 0.3 / height,
        bottom=0.5 / height,
        hspace=0.45,
    )
    start = series.validation_start
    for j, ax in enumerate(axes):
        if start is not None and start < t.shape[0]:
            ax.axvspan(t[start], t[-1], color="0.9", label="validation", zorder=0)
        ax.plot(t, series.measured[:, j], color="0.55", linewidth=2.4, label="measured")
        ax.plot(t, series.fitted[:, j], color="tab:blue", linewidth=1.0, label="identified")
        ax.plot(
            t,
            series.nominal[:, j],
            color="tab:orange",
            linewidth=1.0,
            linestyle="--",
            label="nominal",
        )
        ax.set_title(
            f"τ{j + 1} ({joints[j]}): NRMSE identified {result.nrmse_fit[j]:.3g}, "
            f"nominal {result.nrmse_nominal[j]:.3g}",
            fontsize=9,
        )
        ax.set_ylabel(f"τ{j + 1} [{units[j]}]", fontsize=8)
        ax.tick_params(labelsize=8)
    axes[0].legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel("t [s]", fontsize=8)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return atomic_write_bytes(path, buffer.getvalue())
