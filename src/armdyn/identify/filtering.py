"""Filtering of measured motions before the fit (DESIGN.md, Identification, Filtering).

When a rate is missing, the series goes on a uniform grid (repeated timestamps merged by
averaging, linear interpolation at the median sampling interval), then q, the rates given
and every τ column pass through one zero-phase 4th-order Butterworth low-pass filter
(``scipy.signal.butter`` + ``sosfiltfilt``, cutoff :data:`CUTOFF` unless given), and the
missing rates are differentiated from the filtered signals (``np.gradient``). The
regressor built from the filtered q and rates goes through the same filter
(:meth:`Filtered.filter`: parallel filtering, which keeps Y π = τ consistent for the
discontinuous Coulomb columns), and :data:`EDGE` filter time constants are left out at
either end (:attr:`Filtered.keep`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.identify.data import Data, DataError

CUTOFF = 10.0  # [Hz] default cutoff of the low-pass filter
ORDER = 4
EDGE = 24.0  # filter time constants 1 / (2π cutoff) left out at either end (0.38 s at 10 Hz)


@dataclass(frozen=True, eq=False)
class Filtered:
    """A motion ready for the regressor: q, q̇, q̈ and τ on the same samples.

    Attributes:
        q: Positions, (count, m); qd, qdd: velocities and accelerations; tau: torques.
        sos: The filter's second-order sections, or None when nothing is filtered.
        keep: The slice of samples used in the fit (edges left out when filtered).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    sos: np.ndarray | None
    keep: slice

    def filter(self, series: np.ndarray) -> np.ndarray:
        """Return ``series`` (count, …) through the same zero-phase filter (or as it is)."""
        if self.sos is None:
            return series
        from scipy.signal import sosfiltfilt

        return sosfiltfilt(self.sos, series, axis=0)


def uniform(t: np.ndarray, columns: np.ndarray) -> tuple[float, np.ndarray]:
    """Return (dt, columns on the grid t0, t0 + dt, …): repeats merged, linear interpolation.

    Args:
        t: Non-decreasing times, (count,) [s].
        columns: Values, (count, k).
    """
    unique, inverse = np.unique(t, return_inverse=True)
    sums = np.zeros((unique.size, columns.shape[1]))
    np.add.at(sums, inverse, columns)
    merged = sums / np.bincount(inverse)[:, None]
    dt = float(np.median(np.diff(unique)))
    grid = unique[0] + dt * np.arange(int(math.floor((unique[-1] - unique[0]) / dt + 1e-9)) + 1)
    out = np.column_stack([np.interp(grid, unique, merged[:, k]) for k in range(merged.shape[1])])
    return dt, out


def prepare(data: Data, cutoff: float | None = None) -> Filtered:
    """Return the motion of ``data`` filtered as DESIGN says (module docstring).

    Args:
        data: The measured motion.
        cutoff: The low-pass cutoff [Hz]; None: :data:`CUTOFF` when a rate is missing, no
            filter when q, q̇ and q̈ are all given.

    Raises:
        ConfigurationError: A cutoff that is not positive or not below the Nyquist rate.
        DataError: Too few samples for the filter's edges.
    """
    rates = (data.qd, data.qdd)
    if cutoff is None and all(r is not None for r in rates):
        count = data.count
        return Filtered(data.q, data.qd, data.qdd, data.tau, None, slice(0, count))
    from scipy.signal import butter

    cutoff = CUTOFF if cutoff is None else float(cutoff)
    m = data.q.shape[1]
    given = [a for a in (data.q, data.qd, data.qdd, data.tau) if a is not None]
    dt, grid = uniform(data.t, np.hstack(given))
    nyquist = 0.5 / dt
    if not (math.isfinite(cutoff) and 0 < cutoff < nyquist):
        raise ConfigurationError(
            f"--cutoff {cutoff:g} Hz: must be above 0 and below the Nyquist rate "
            f"{nyquist:g} Hz of {data.source}",
            value=cutoff,
            allowed=f"(0, {nyquist:g})",
        )
    sos = butter(ORDER, cutoff, btype="low", fs=1.0 / dt, output="sos")
    edge = int(math.ceil(EDGE / (2 * math.pi * cutoff) / dt))
    count = grid.shape[0]
    if count - 2 * edge < 10:
        raise DataError(
            f"{data.source}: {count} samples on the grid of {dt:g} s; filtering at {cutoff:g} "
            f"Hz leaves out {edge} at either end, so more than {2 * edge + 10} are needed",
            value=count,
        )
    from scipy.signal import sosfiltfilt

    smooth = sosfiltfilt(sos, grid, axis=0)
    parts = iter(np.split(smooth, smooth.shape[1] // m, axis=1))
    q = next(parts)
    qd = next(parts) if data.qd is not None else np.gradient(q, dt, axis=0)
    qdd = next(parts) if data.qdd is not None else np.gradient(qd, dt, axis=0)
    tau = next(parts)
    return Filtered(q, qd, qdd, tau, sos, slice(edge, count - edge))
