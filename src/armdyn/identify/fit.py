"""Least-squares identification of the base parameters from a measured motion.

τ = Y_b β with Y_b the base regressor (the independent columns of Y,
:meth:`~armdyn.identify.base.BaseParameters.columns`), stacked over the samples. ``ols``:
β = argmin |Y_b β − τ|², residual variance σ² = |r|² / (N − r), covariance
σ² (Y_bᵀ Y_b)⁻¹, relative standard deviation 100 σ_β / |β| %. ``wls``: each joint's rows
weighted by 1 / σ_j, σ_j² its residual variance after an OLS pass (Swevers, Gautier).
NRMSE per joint: RMS(τ̂ − τ) / std(τ), of the fit and of the robot's own parameters, on the
held-out data (``validate``, ``validate_with``) or on the fitted data.

``consistent`` (:func:`~armdyn.identify.consistent.consistent_fit`) fits every standard
parameter π with each body physically consistent; its base parameters are β = K π, their
σ % the same OLS formula at that point (σ² = |τ − Y_b β|² / (N − r), covariance
σ² (Y_bᵀ Y_b)⁻¹: the spread an unconstrained fit would have there), its NRMSE that of π.
For ols and wls, π is the standard vector nearest the robot's own π0 (Euclidean) that has
the fitted base parameters: π0 + K⁺ (β − K π0), so K π = β and Y π = Y_b β.

The tall regressor is decomposed once, joint by joint, into small R-factors
(:mod:`armdyn.identify.factors`); β, σ², σ_β, the wls weights, the condition number and
the consistent fit's data term all come from those. A condition number above
:data:`ILL_CONDITIONED` (or a singular base regressor) is reported with the
:data:`WORST` worst-determined parameters, ranked by ``Identification.inflation``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from armdyn.errors import ConfigurationError
from armdyn.identify.base import base_parameters
from armdyn.identify.consistent import consistent_fit
from armdyn.identify.data import Data, DataError, read_data
from armdyn.identify.factors import condition_number, deviations, factors, nrmse, squares, stacked
from armdyn.identify.filtering import prepare, uniform
from armdyn.identify.parameters import friction_kinds, standard_parameters
from armdyn.identify.regressor import regressor
from armdyn.robot.model import Robot, load

METHODS = ("ols", "wls", "consistent")
ILL_CONDITIONED = 1e5  # a base regressor's condition number above this is reported
WORST = 3  # worst-determined parameters named when ill-conditioned


@dataclass(frozen=True, eq=False)
class Series:
    """The torques along the motion fitted, then the validation motion, for plotting.

    Attributes:
        t: Times, (count,) [s]; a second file's (``validate_with``) shifted to start one
            sampling interval after the first's end.
        measured: The measured torques, (count, n) [N·m or N] (filtered where the fit was).
        fitted: Those of the identified parameters, (count, n).
        nominal: Those of the robot's own parameters, (count, n).
        validation_start: The index of the first validation sample; None: no validation.
    """

    t: np.ndarray
    measured: np.ndarray
    fitted: np.ndarray
    nominal: np.ndarray
    validation_start: int | None

    def __post_init__(self) -> None:
        """Check that the series have a row per time and the same shape."""
        shape = self.measured.shape
        if self.t.shape != shape[:1] or self.fitted.shape != shape or self.nominal.shape != shape:
            raise ValueError(
                f"t {self.t.shape}, measured {shape}, fitted {self.fitted.shape}, nominal "
                f"{self.nominal.shape} differ"
            )
        if self.validation_start is not None and not 0 < self.validation_start < shape[0]:
            raise ValueError(f"validation_start {self.validation_start} is outside (0, {shape[0]})")


@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify`; its fields are the JSON of ``armdyn identify --json``.

    Attributes:
        robot_name: The robot's name (the JSON's "robot"; ``robot`` is the identified Robot).
        samples: Samples used in the fit.
        locked: Joints the data leaves out, locked at 0.
        parameters: The standard parameters' names.
        base: Per base parameter {name, combination, value, std_percent}; std_percent is
            None where the data does not determine the parameter (or β = 0).
        condition: The base regressor's condition number (None: singular).
        nrmse_fit: Per joint, NRMSE of the fitted parameters (validation data if any).
        nrmse_nominal: Per joint, NRMSE of the robot's own parameters.
        method: "ols", "wls" or "consistent".
        values: π, the p standard parameters identified, in the order of ``parameters``
            (module docstring); not in the JSON.
        nominal: π0, the robot's own standard parameters; not in the JSON.
        model_robot: The Robot the fit used (joints the data leaves out locked).
        series: The torques along the data, measured and predicted (:class:`Series`).
        inflation: Per base parameter, how badly the data determines it, whatever its
            value and the noise: |y_k| sqrt((Y_wᵀ Y_w)⁻¹_kk), 1 for a column orthogonal to
            the others, the larger the nearer it is to their span, inf where the data
            does not determine it at all (a standard-deviation inflation factor); not in
            the JSON.
    """

    robot_name: str
    samples: int
    locked: list[str]
    parameters: list[str]
    base: list[dict[str, Any]]
    condition: float | None
    nrmse_fit: list[float]
    nrmse_nominal: list[float]
    method: str
    values: np.ndarray
    nominal: np.ndarray
    model_robot: Robot
    series: Series
    inflation: tuple[float, ...] = ()

    @functools.cached_property
    def robot(self) -> Robot:
        """The identified robot: ``model_robot`` with the inertias and drive of ``values``."""
        from armdyn.identify.physical import identified_robot

        return identified_robot(self.model_robot, self.parameters, self.values)

    @property
    def ill_conditioned(self) -> bool:
        """Whether the condition number is above :data:`ILL_CONDITIONED`."""
        return self.condition is None or self.condition > ILL_CONDITIONED

    def worst(self, count: int = WORST) -> list[str]:
        """Return the names of the ``count`` worst-determined base parameters.

        Ranked by :attr:`inflation` (not by σ %, which is large for any parameter whose
        value is near 0, however well determined); by σ % where that is not known.
        """
        if len(self.inflation) == len(self.base):
            badness = list(self.inflation)
        else:
            badness = [b["std_percent"] for b in self.base]
        key = [(-(x if x is not None else np.inf), k) for k, x in enumerate(badness)]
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
        return {k: getattr(self, "robot_name" if k == "robot" else k) for k in keys}


def _rows(robot: Robot, data: Data, friction, armature: bool, cutoff) -> tuple:
    """Return (t, Y, τ) of ``data``, filtered in parallel and trimmed (count rows each)."""
    motion = prepare(data, cutoff)
    Y = regressor(robot, motion.q, motion.qd, motion.qdd, friction, armature).Y
    Y = motion.filter(Y.reshape(motion.q.shape[0], robot.n, -1))
    t = data.t if motion.sos is None else uniform(data.t, data.t[:, None])[1][:, 0]
    return t[motion.keep], Y[motion.keep], motion.tau[motion.keep]


def identify(
    robot: Any,
    data: Any,
    friction: Any = ("viscous", "coulomb", "offset"),
    armature: bool = False,
    method: str = "ols",
    validate: float | None = None,
    validate_with: Any = None,
    cutoff: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> Identification:
    """Identify the base parameters of ``robot`` from DATA (module docstring).

    Args:
        robot: A Robot or anything :func:`armdyn.load` takes.
        data: A DATA file's path (CSV or .npz) or a :class:`~armdyn.identify.data.Data`.
        friction: Friction kinds (see :func:`~armdyn.identify.parameters.friction_kinds`).
        armature: Whether the armature Ia is a parameter.
        method: "ols", "wls" or "consistent" (module docstring).
        validate: The fraction of the series held out at its end for validation.
        validate_with: A second DATA file (or Data) for validation.
        cutoff: The low-pass cutoff [Hz] (see :func:`~armdyn.identify.filtering.prepare`).
        progress: Called with a short message at each stage of long work (None: silent).

    Raises:
        ConfigurationError: An unknown method, a bad fraction, both validations.
        DataError: Bad data, or too few samples for the base parameters.
        MissingDependencyError: scipy (or, for consistent, cvxpy) is not installed.
        SolverError: The consistent fit's solver failed.
    """
    friction = friction_kinds(friction)
    if method not in METHODS:
        allowed = {"value": method, "allowed": list(METHODS)}
        raise ConfigurationError(
            f"method '{method}' is not a method; {', '.join(METHODS)}", **allowed
        )
    if validate is not None and validate_with is not None:
        raise ConfigurationError("validate and validate_with: give one", value=validate)
    if validate is not None and not 0 < validate < 1:
        raise ConfigurationError(f"validate {validate}: a fraction in (0, 1)", value=validate)
    say = progress or (lambda message: None)
    robot = robot if isinstance(robot, Robot) else load(robot)
    joints = robot.joint_names
    data = data if isinstance(data, Data) else read_data(data, joints)
    if data.locked:
        from armdyn.robot.lock import lock_joints

        robot = lock_joints(robot, dict.fromkeys(data.locked, 0.0))
    say("finding the base parameters")
    base = base_parameters(robot, friction, armature)
    say(f"building the regressor of {data.count} samples")
    t, Y, tau = _rows(robot, data, friction, armature, cutoff)
    start = None
    if validate_with is not None:
        check = (
            validate_with if isinstance(validate_with, Data) else read_data(validate_with, joints)
        )
        if check.joints != data.joints:
            raise DataError(f"{check.source}: joints {check.joints}; {data.joints} are measured")
        say(f"building the regressor of {check.count} validation samples")
        tv, Yv, tauv = _rows(robot, check, friction, armature, cutoff)
        step = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        shown = np.concatenate([t, tv - tv[0] + t[-1] + step])
        start = t.size
    elif validate is not None:
        split = int(round(Y.shape[0] * (1 - validate)))
        Y, Yv, tau, tauv = Y[:split], Y[split:], tau[:split], tau[split:]
        shown, start = t, split
    else:
        Yv, tauv, shown = Y, tau, t
    count, n, r = Y.shape[0], robot.n, len(base.names)
    if count * n <= r or Yv.shape[0] < 1:
        raise DataError(
            f"{data.source}: {count} samples give {count * n} equations; the {r} base "
            f"parameters need more than {r}",
            value=count,
        )
    F = factors(Y, tau)  # the one pass over the tall regressor
    nominal = standard_parameters(robot, friction, armature)
    weights = np.ones(n)
    independent = list(base.independent)
    say(f"fitting {r} base parameters ({method}) to {count * n} equations")
    if method == "consistent":
        R, c = stacked(F, list(range(nominal.size)), weights)
        Rb = Rw = stacked(F, independent, weights)[0]
        torque = float(np.sqrt(np.mean(tau**2)))
        bodies = robot.model.njoints - 1
        floor = float(np.sqrt(np.sum(squares(F, np.linalg.lstsq(R, c, rcond=None)[0]))))
        values = consistent_fit(R, c, nominal, base.standard, bodies, count, torque, floor)
        beta = base.values(values)
    else:
        Rb, cb = stacked(F, independent, weights)
        Rw = Rb
        beta = np.linalg.lstsq(Rb, cb, rcond=None)[0]
        if method == "wls":
            pick = np.zeros(nominal.size)
            pick[independent] = beta
            sigma = np.sqrt(np.maximum(squares(F, pick) / max(count - 1, 1), 1e-300))
            weights = 1.0 / sigma
            Rw, cw = stacked(F, independent, weights)
            beta = np.linalg.lstsq(Rw, cw, rcond=None)[0]
        K = base.matrix
        # K⁺ = Kᵀ (K Kᵀ)⁻¹, K having full row rank (the identity on the independent columns)
        values = nominal + K.T @ np.linalg.solve(K @ K.T, beta - K @ nominal)
    variance = float(np.sum(weights**2 * squares(F, values))) / (count * n - r)
    unit, singular = deviations(Rw, count * n)
    std = np.where(np.isinf(unit), np.inf, np.sqrt(variance) * unit)
    with np.errstate(invalid="ignore"):  # 0 · inf: a column of zeros, not determined
        inflation = np.linalg.norm(Rw, axis=0) * unit
    inflation[~np.isfinite(inflation)] = np.inf
    if Rw is not Rb:
        singular = np.linalg.svd(Rb, compute_uv=False)
    entries = [
        {
            "name": name,
            "combination": text,
            "value": float(v),
            "std_percent": float(100 * s / abs(v)) if v != 0 and np.isfinite(s) else None,
        }
        for name, text, v, s in zip(base.names, base.combinations, beta, std)
    ]
    parts = [(Y, tau)] if start is None else [(Y, tau), (Yv, tauv)]
    measured = np.vstack([torques for _, torques in parts])
    fitted, own = (
        np.vstack([(Z.reshape(-1, Z.shape[-1]) @ pi).reshape(Z.shape[:2]) for Z, _ in parts])
        for pi in (values, nominal)
    )
    held = slice(start or 0, None)  # the validation rows (all when there are none)
    return Identification(
        robot_name=robot.name,
        samples=count,
        locked=list(data.locked),
        parameters=list(base.standard),
        base=entries,
        condition=condition_number(singular),
        nrmse_fit=nrmse(fitted[held], measured[held]),
        nrmse_nominal=nrmse(own[held], measured[held]),
        method=method,
        values=values,
        nominal=nominal,
        model_robot=robot,
        series=Series(shown, measured, fitted, own, start),
        inflation=tuple(float(x) for x in inflation),
    )
