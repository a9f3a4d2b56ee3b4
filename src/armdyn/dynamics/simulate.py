"""Forward dynamics from the explicit form, integrated with fixed-step RK4.

The explicit-form simulator solves q̈ = M⁻¹(τ − B[q̇q̇] − C[q̇²] − G) with M, B, C, G of
:func:`armdyn.dynamics.engines.explicit_form`; the ABA-based one uses ``pinocchio.aba`` with the
same stepping, so the two cross-check each other. Joint limits are not enforced in
dynamic motions. Motions (``--animate``): ``free-fall`` (released at rest, no torque),
``sweep`` (each joint in turn through its range, kinematic) and ``hold`` (τ = G(q),
gravity compensation).

A floating base (DESIGN.md, "Floating-base robots") has q of nq values and q̇, τ of nv
(its twist and wrench first): every RK4 stage and the step itself move q with
``pinocchio.integrate`` (never adding to the quaternion; :func:`integrate`).
``free-fall`` lets the whole robot fly, ``hold`` applies τ = G(q) (the base's wrench
included) and ``sweep`` moves the joints with the base held at q0. Its default method
is ``aba`` (the explicit form needs nv Coriolis matrices per stage).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from armdyn.dynamics.engines import explicit_form
from armdyn.dynamics.form import as_configuration
from armdyn.errors import ConfigurationError, near_names
from armdyn.robot.model import Robot, load

MOTIONS = ("free-fall", "sweep", "hold")
METHODS = ("explicit", "aba")
DEFAULT_DURATION = 5.0  # [s]
DEFAULT_DT = 1.0 / 240.0  # [s]
MAX_STEPS = 1_000_000

Torque = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A sampled motion of a robot.

    Attributes:
        t: Sample times (N,) [s].
        q: Joint positions (N, nq) [rad or m] (a floating base's pose first).
        qd: Joint velocities (N, nv) [rad/s or m/s] (a floating base's twist first).
        tau: Joint torques applied (or, for kinematic motions, required) (N, nv) [N·m or N].
        motion: The motion's name (one of MOTIONS, or "custom").
        method: "explicit", "aba" or "kinematic".
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    motion: str = "custom"
    method: str = "explicit"

    @property
    def n(self) -> int:
        """Number of velocities (nv; the joints for a fixed base)."""
        return self.qd.shape[1]

    @property
    def duration(self) -> float:
        """Time span [s]."""
        return float(self.t[-1] - self.t[0])

    def subsample(self, fps: float) -> Trajectory:
        """Return the samples nearest to a ``fps`` frame rate (first and last kept)."""
        frames = max(int(round(self.duration * fps)), 1) + 1
        idx = np.unique(np.searchsorted(self.t, np.linspace(self.t[0], self.t[-1], frames)))
        idx = np.minimum(idx, len(self.t) - 1)
        return Trajectory(
            self.t[idx], self.q[idx], self.qd[idx], self.tau[idx], self.motion, self.method
        )


def explicit_acceleration(
    robot: Robot, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> np.ndarray:
    """Return q̈ = M⁻¹(τ − B[q̇q̇] − C[q̇²] − G) from the explicit form [rad/s²]."""
    form = explicit_form(robot, q)
    return np.linalg.solve(form.M, tau - form.velocity_torques(qd) - form.G)


def aba_acceleration(robot: Robot, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Return q̈ of Pinocchio's articulated-body algorithm [rad/s²]."""
    return pin.aba(robot.model, robot.data, q, qd, tau).copy()


def _check_steps(duration: float, dt: float) -> int:
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigurationError(
            f"--duration {duration:g}: a positive number of seconds is allowed",
            value=duration,
            allowed="> 0",
        )
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise ConfigurationError(
            f"--dt {dt:g}: a positive step no longer than the duration ({duration:g} s) is allowed",
            value=dt,
            allowed=f"0 < dt <= {duration:g}",
        )
    steps = int(math.ceil(duration / dt - 1e-9))
    if steps > MAX_STEPS:
        raise ConfigurationError(
            f"--duration/--dt gives {steps} steps; at most {MAX_STEPS} are allowed",
            value=steps,
            allowed=MAX_STEPS,
        )
    return steps


def integrate(
    robot: Robot,
    q0: object,
    qd0: object | None = None,
    *,
    torque: Torque | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    method: str | None = None,
    motion: str = "custom",
) -> Trajectory:
    """Integrate the forward dynamics with fixed-step classical RK4.

    Positions move with ``pinocchio.integrate`` (the sum for a fixed base's joints): each
    stage at q ⊕ ξ, ξ = h/2 or h times the previous stage's rate, the step by h/6 times
    the weighted sum of the four rates (Runge–Kutta–Munthe-Kaas: a floating base's rate
    is ξ̇ = J(ξ)⁻¹ q̇ with J = ``pinocchio.dIntegrate`` in ξ, so the order stays 4).

    Args:
        robot: The robot.
        q0: Initial configuration (nq,).
        qd0: Initial velocity (nv,); zero if omitted.
        torque: τ(t, q, q̇) [N·m]; zero if omitted.
        duration: Time span [s]; the last step is shortened to end exactly there.
        dt: Step [s].
        method: "explicit" (the explicit form) or "aba" (pinocchio.aba); None: "aba" for
            a floating base, "explicit" otherwise.
        motion: Name stored in the result.
    """
    method = method or ("aba" if robot.base == "floating" else "explicit")
    if method not in METHODS:
        raise ConfigurationError(
            f"method '{method}' is unknown; allowed: " + ", ".join(METHODS),
            value=method,
            allowed=METHODS,
        )
    accel = explicit_acceleration if method == "explicit" else aba_acceleration
    steps = _check_steps(duration, dt)
    nq, nv, model = robot.model.nq, robot.n, robot.model
    q = as_configuration(robot, q0).reshape(nq).copy()
    qd = np.zeros(nv) if qd0 is None else _velocity(qd0, nv)
    zero = np.zeros(nv)
    tau_of = torque or (lambda t, q, qd: zero)
    floating = nq != nv
    move = (lambda q, dq: pin.integrate(model, q, dq)) if floating else np.add

    def f(t: float, q: np.ndarray, xi: np.ndarray | None, qd: np.ndarray):
        """Return (ξ̇, q̈) at q ⊕ ξ: ξ̇ = J(ξ)⁻¹ q̇, J = ∂ integrate(q, ξ)/∂ξ (dexp⁻¹)."""
        at = q if xi is None else move(q, xi)
        rate = qd
        if floating and xi is not None:
            rate = np.linalg.solve(pin.dIntegrate(model, q, xi, pin.ArgumentPosition.ARG1), qd)
        return rate, accel(robot, at, qd, np.asarray(tau_of(t, at, qd), dtype=float))

    t = np.minimum(np.arange(steps + 1) * dt, duration)
    Q, (QD, TAU) = np.empty((steps + 1, nq)), (np.empty((steps + 1, nv)) for _ in range(2))
    for s in range(steps + 1):
        Q[s], QD[s], TAU[s] = q, qd, tau_of(t[s], q, qd)
        if s == steps:
            break
        h = t[s + 1] - t[s]
        k1q, k1v = f(t[s], q, None, qd)
        k2q, k2v = f(t[s] + h / 2, q, h / 2 * k1q, qd + h / 2 * k1v)
        k3q, k3v = f(t[s] + h / 2, q, h / 2 * k2q, qd + h / 2 * k2v)
        k4q, k4v = f(t[s] + h, q, h * k3q, qd + h * k3v)
        q = move(q, h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q))
        qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return Trajectory(t, Q, QD, TAU, motion, method)


def _velocity(qd0: object, nv: int) -> np.ndarray:
    """Return an initial velocity as (nv,) floats, or raise ConfigurationError."""
    qd = np.array(qd0, dtype=float).reshape(-1)
    if qd.shape != (nv,) or not np.all(np.isfinite(qd)):
        raise ConfigurationError(f"qd0: {nv} finite velocities are allowed", value=qd0, allowed=nv)
    return qd


def joint_ranges(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Return (lower, upper) joint limits; unusable ones become ±π [rad].

    Unusable: missing, infinite, empty (lower >= upper, as in erd:double_pendulum) or
    placeholders beyond 1e6.
    """
    lo = np.array(robot.model.lowerPositionLimit, dtype=float)
    hi = np.array(robot.model.upperPositionLimit, dtype=float)
    with np.errstate(over="ignore"):  # a floating base's limits are ±DBL_MAX
        bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)) | (hi - lo > 1e6)
    bad |= (np.abs(lo) >= 1e6) | (np.abs(hi) >= 1e6)
    lo[bad], hi[bad] = -math.pi, math.pi
    return lo, hi


def default_pose(robot: Robot) -> np.ndarray:
    """Return the pose motions start from by default: zero, moved inside the limits."""
    lo, hi = joint_ranges(robot)
    q = np.zeros(robot.model.nq)
    if robot.base == "floating":  # the base at the origin, unrotated (quaternion x, y, z, w)
        q[6] = lo[6] = hi[6] = 1.0
    outside = (q < lo) | (q > hi)
    q[outside] = 0.5 * (lo + hi)[outside]
    return q


def sweep(
    robot: Robot, q0: object, *, duration: float = DEFAULT_DURATION, dt: float = DEFAULT_DT
) -> Trajectory:
    """Move each joint in turn from q0 to its upper limit, its lower limit and back.

    Joint i moves during the i-th n-th of ``duration`` along c + h sin(2π σ(u) + φ) (c, h:
    the middle and half-width of its range, u the segment's time fraction, σ the quintic
    smoothstep, so q̇ and q̈ are continuous); τ is what inverse dynamics (rnea) requires.
    A floating base stays at q0's pose (its twist 0; τ's first rows hold it there).
    """
    steps = _check_steps(duration, dt)
    lo, hi = joint_ranges(robot)
    nq, nv = robot.model.nq, robot.n
    q0 = as_configuration(robot, q0).reshape(nq)
    first_q, first_v = (7, 6) if nq != nv else (0, 0)  # the joints' first index in q and q̇
    q0 = np.concatenate([q0[:first_q], np.clip(q0[first_q:], lo[first_q:], hi[first_q:])])
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    n = nv - first_v  # joints that move
    seg = duration / n  # [s] per joint
    t = np.minimum(np.arange(steps + 1) * dt, duration)
    Q, QD, QDD = np.tile(q0, (len(t), 1)), np.zeros((len(t), nv)), np.zeros((len(t), nv))
    active = np.minimum((t // seg).astype(int), n - 1)
    for j in range(n):
        i, v, rows = first_q + j, first_v + j, active == j
        phase = np.arcsin(np.clip((q0[i] - c[i]) / h[i], -1.0, 1.0))
        u = (t[rows] - j * seg) / seg
        sig = 6 * u**5 - 15 * u**4 + 10 * u**3
        dsig = (30 * u**4 - 60 * u**3 + 30 * u**2) / seg  # [1/s]
        ddsig = (120 * u**3 - 180 * u**2 + 60 * u) / seg**2  # [1/s²]
        x = 2 * math.pi * sig + phase
        Q[rows, i] = c[i] + h[i] * np.sin(x)
        QD[rows, v] = h[i] * np.cos(x) * 2 * math.pi * dsig
        QDD[rows, v] = h[i] * (
            np.cos(x) * 2 * math.pi * ddsig - np.sin(x) * (2 * math.pi * dsig) ** 2
        )
    tau = np.array([pin.rnea(robot.model, robot.data, Q[s], QD[s], QDD[s]) for s in range(len(t))])
    return Trajectory(t, Q, QD, tau, "sweep", "kinematic")


def simulate(
    robot: object,
    motion: str = "free-fall",
    q0: object | None = None,
    *,
    duration: float = DEFAULT_DURATION,
    dt: float = DEFAULT_DT,
    method: str | None = None,
) -> Trajectory:
    """Return the trajectory of one of MOTIONS from ``q0`` (default_pose if None)."""
    robot = robot if isinstance(robot, Robot) else load(robot)
    if motion not in MOTIONS:
        raise ConfigurationError(
            f"motion '{motion}' is unknown{near_names(motion, MOTIONS)}; "
            "allowed: " + ", ".join(MOTIONS),
            value=motion,
            allowed=MOTIONS,
        )
    q0 = default_pose(robot) if q0 is None else as_configuration(robot, q0).reshape(-1)
    if motion == "sweep":
        return sweep(robot, q0, duration=duration, dt=dt)
    torque = None
    if motion == "hold":  # gravity compensation τ = G(q): q0 is then an equilibrium
        torque = lambda t, q, qd: explicit_form(robot, q).G  # noqa: E731
        if robot.base == "floating":  # G alone, not the nv Coriolis matrices of the form
            data = robot.model.createData()
            torque = lambda t, q, qd: pin.computeGeneralizedGravity(robot.model, data, q)  # noqa: E731
    return integrate(
        robot, q0, torque=torque, duration=duration, dt=dt, method=method, motion=motion
    )


def energy(robot: Robot, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return kinetic and potential energy along (N, nq), (N, nv) samples [J] (Pinocchio's)."""
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    model, data = robot.model, robot.data
    kin = np.array([pin.computeKineticEnergy(model, data, a, b) for a, b in zip(q, qd)])
    pot = np.array([pin.computePotentialEnergy(model, data, a) for a in q])
    return kin, pot
