"""Least-squares identification of the base parameters from a measured motion.

τ = Y_b β with Y_b the base regressor (the independent columns of Y,
:meth:`~armdyn.identify.base.BaseParameters.columns`), stacked over the samples. ``ols``:
β = argmin |Y_b β − τ|², residual variance σ² = |r|² / (N − r), covariance
σ² (Y_bᵀ Y_b)⁻¹, relative standard deviation 100 σ_β / |β| %. ``wls``: each joint's rows
weighted by 1 / σ_j, σ_j² its residual variance after an OLS pass (Swevers, Gautier).
NRMSE per joint: RMS(τ̂ − τ) / std(τ), of the fit and of the robot's own parameters, on the
held-out data (``validate``, ``validate_with``) or on the fitted data. ``consistent``
(physically consistent fits) is not in this version.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.identify.base import base_parameters
from armdyn.identify.data import Data, DataError, read_data
from armdyn.identify.filtering import prepare
from armdyn.identify.parameters import friction_kinds, standard_parameters
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

METHODS = ("ols", "wls")
ILL_CONDITIONED = 1e5  # a base regressor's condition number above this is reported
WORST = 3  # worst-determined parameters named when ill-conditioned


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`; its fields are the JSON of ``armdyn identify --json``.

    Attributes:
        robot: The robot's name.
        samples: Samples used in the fit.
        locked: Joints the data leaves out, locked at 0.
        parameters: The standard parameters' names.
        base: Per base parameter {name, combination, value, std_percent}; std_percent is
            None where the data does not determine the parameter (or β = 0).
        condition: The base regressor's condition number (None: singular).
        nrmse_fit: Per joint, NRMSE of the fitted parameters (validation data if any).
        nrmse_nominal: Per joint, NRMSE of the robot's own parameters.
        method: "ols" or "wls".
    """

    robot: str
    samples: int
    locked: list[str]
    parameters: list[str]
    base: list[dict[str, Any]]
    condition: float | None
    nrmse_fit: list[float]
    nrmse_nominal: list[float]
    method: str

    @property
    def ill_conditioned(self) -> bool:
        """Whether the condition number is above :data:`ILL_CONDITIONED`."""
        return self.condition is None or self.condition > ILL_CONDITIONED

    def worst(self, count: int = WORST) -> list[str]:
        """Return the names of the ``count`` base parameters with the largest σ %."""
        key = [
            (-(b["std_percent"] if b["std_percent"] is not None else np.inf), k)
            for k, b in enumerate(self.base)
        ]
        return [self.base[k]["name"] for _, k in sorted(key)[:count]]

    def as_dict(self) -> dict[str, Any]:
        """Return the JSON object (DESIGN's keys, in order)."""
        keys = (
            "robot",
            "samples",
            "locked",
            "parameters",
            "base",
            "condition",
            "nrmse_fit",
            "nrmse_nominal",
            "method",
        )
        return {k: getattr(self, k) for k in keys}


def _rows(robot: Robot, data: Data, friction, armature: bool, cutoff) -> tuple:
    """Return (Y, τ) of ``data``, filtered in parallel and trimmed: (count, n, p), (count, n)."""
    motion = prepare(data, cutoff)
    Y = regressor(robot, motion.q, motion.qd, motion.qdd, friction, armature).Y
    Y = motion.filter(Y.reshape(motion.q.shape[0], robot.n, -1))
    return Y[motion.keep], motion.tau[motion.keep]


def _deviations(Yw: np.ndarray, variance: float) -> np.ndarray:
    """Return σ_β, sqrt of diag(σ² (Y_wᵀ Y_w)⁻¹): inf for a parameter in Y_w's null space."""
    _, s, Vt = np.linalg.svd(Yw, full_matrices=False)
    determined = s > s[0] * max(Yw.shape) * np.finfo(float).eps
    V = Vt[determined].T / s[determined]
    std = np.sqrt(variance * np.sum(V**2, axis=1))
    null = Vt[~determined]
    std[np.any(np.abs(null) > 1e-8, axis=0)] = np.inf
    return std


def _finite(x: float) -> float | None:
    return x if np.isfinite(x) else None


def nrmse(predicted: np.ndarray, measured: np.ndarray) -> list[float]:
    """Return per joint RMS(predicted − measured) / std(measured) of (count, n) arrays."""
    rms = np.sqrt(np.mean((predicted - measured) ** 2, axis=0))
    return [float(x) for x in rms / np.maximum(np.std(measured, axis=0), 1e-300)]


def identify(
    robot: Any,
    data: Any,
    friction: Any = ("viscous", "coulomb", "offset"),
    armature: bool = False,
    method: str = "ols",
    validate: float | None = None,
    validate_with: Any = None,
    cutoff: float | None = None,
) -> Identification:
    """Identify the base parameters of ``robot`` from DATA (module docstring).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        data: A DATA file's path (CSV or .npz) or a :class:`~armdyn.identify.data.Data`.
        friction: Friction kinds (see :func:`~armdyn.identify.parameters.friction_kinds`).
        armature: Whether the armature Ia is a parameter.
        method: "ols" or "wls".
        validate: The fraction of the series held out at its end for validation.
        validate_with: A second DATA file (or Data) for validation.
        cutoff: The low-pass cutoff [Hz] (see :func:`~armdyn.identify.filtering.prepare`).

    Raises:
        ConfigurationError: An unknown method, a bad fraction, both validations.
        DataError: Bad data, or too few samples for the base parameters.
    """
    friction = friction_kinds(friction)
    if method not in METHODS:
        why = "is not in this version" if method == "consistent" else "is not a method"
        raise ConfigurationError(
            f"method '{method}' {why}; ols or wls", value=method, allowed=list(METHODS)
        )
    if validate is not None and validate_with is not None:
        raise ConfigurationError("validate and validate_with: give one", value=validate)
    if validate is not None and not 0 < validate < 1:
        raise ConfigurationError(f"validate {validate}: a fraction in (0, 1)", value=validate)
    robot = robot if isinstance(robot, Robot) else load(robot)
    joints = robot.joint_names
    data = data if isinstance(data, Data) else read_data(data, joints)
    if data.locked:
        from armdyn.robot.lock import lock_joints

        robot = lock_joints(robot, dict.fromkeys(data.locked, 0.0))
    base = base_parameters(robot, friction, armature)
    Y, tau = _rows(robot, data, friction, armature, cutoff)
    if validate_with is not None:
        check = (
            validate_with if isinstance(validate_with, Data) else read_data(validate_with, joints)
        )
        if check.joints != data.joints:
            raise DataError(f"{check.source}: joints {check.joints}; {data.joints} are measured")
        Yv, tauv = _rows(robot, check, friction, armature, cutoff)
    elif validate is not None:
        split = int(round(Y.shape[0] * (1 - validate)))
        Y, Yv, tau, tauv = Y[:split], Y[split:], tau[:split], tau[split:]
    else:
        Yv, tauv = Y, tau
    count, n, r = Y.shape[0], robot.n, len(base.names)
    if count * n <= r or Yv.shape[0] < 1:
        raise DataError(
            f"{data.source}: {count} samples give {count * n} equations; the {r} base "
            f"parameters need more than {r}",
            value=count,
        )
    Yb, b = base.columns(Y.reshape(count * n, -1)), tau.reshape(-1)
    weights = np.ones(count * n)
    beta = np.linalg.lstsq(Yb, b, rcond=None)[0]
    if method == "wls":
        residual = (b - Yb @ beta).reshape(count, n)
        sigma = np.sqrt(np.maximum(np.sum(residual**2, axis=0) / max(count - 1, 1), 1e-300))
        weights = np.tile(1.0 / sigma, count)
        beta = np.linalg.lstsq(Yb * weights[:, None], b * weights, rcond=None)[0]
    Yw, bw = Yb * weights[:, None], b * weights
    variance = float(np.sum((bw - Yw @ beta) ** 2)) / (count * n - r)
    std = _deviations(Yw, variance)
    entries = [
        {
            "name": name,
            "combination": text,
            "value": float(v),
            "std_percent": float(100 * s / abs(v)) if v != 0 and np.isfinite(s) else None,
        }
        for name, text, v, s in zip(base.names, base.combinations, beta, std)
    ]
    Yvb = base.columns(Yv.reshape(-1, Yv.shape[-1]))
    nominal = standard_parameters(robot, friction, armature)
    fitted = (Yvb @ beta).reshape(tauv.shape)
    own = (Yv.reshape(-1, Yv.shape[-1]) @ nominal).reshape(tauv.shape)
    return Identification(
        robot=robot.name,
        samples=count,
        locked=list(data.locked),
        parameters=list(base.standard),
        base=entries,
        condition=_finite(float(np.linalg.cond(Yb))),
        nrmse_fit=nrmse(fitted, tauv),
        nrmse_nominal=nrmse(own, tauv),
        method=method,
    )
