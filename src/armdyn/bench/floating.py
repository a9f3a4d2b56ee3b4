"""The floating-base cases of ``armdyn bench``: a batch of erd:talos, and its CLI.

``talos-batch``: :func:`armdyn.explicit_form` of 1,000 configurations of erd:talos (a
floating base, 38 velocities; random unit quaternions; 20 with ``quick``) against the
single-process Pinocchio loop that gives the same information: per configuration
``crba``, ``computeCoriolisMatrix`` at each of the nv unit velocities and
``computeGeneralizedGravity``, with M, B (B[i, (j,k)] = C(q, e_k)[i, j] + C(q, e_j)[i, k])
and C (C[i, j] = C(q, e_j)[i, j]) written into fresh arrays. Goal (issue 29): ratio ≤ 1.5.
Figures per configuration [µs].

``talos-explicit-cli``: the wall time of ``armdyn explicit erd:talos --q Q --json`` (Q
the neutral pose) in a new process, end to end (after one untimed run), against the goal
of 2 s (armdyn_us the command's time, baseline_us the goal's, so a ratio below 1 meets
it).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armdyn.bench.cases import Result, _wall_us, make_result, median_us
from armdyn.dynamics.engines import explicit_form
from armdyn.robot.model import Robot, load

COUNT = 1000  # configurations of the batch (issue 29)
QUICK_COUNT = 20
CLI_GOAL = 2.0  # [s], issue 29's "Must reach"


def random_configurations(robot: Robot, count: int, seed: int = 0) -> np.ndarray:
    """Return (count, nq) floating configurations: a position, a unit quaternion, joints."""
    rng = np.random.default_rng(seed)
    quat = rng.normal(size=(count, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    position = rng.uniform(-1.0, 1.0, (count, 3))
    joints = rng.uniform(-1.0, 1.0, (count, robot.model.nq - 7))
    return np.hstack([position, quat, joints])


def pinocchio_loop(robot: Robot, Q: np.ndarray) -> Callable[[], list]:
    """Return the loop a user would write with Pinocchio alone (module docstring)."""
    model, data, nv = robot.model, robot.model.createData(), robot.n
    eye = [np.ascontiguousarray(e) for e in np.eye(nv)]
    j, k = np.triu_indices(nv, 1)
    d = np.arange(nv)

    def loop() -> list:
        out = []
        for q in Q:
            M = pin.crba(model, data, q).copy()
            Cs = np.empty((nv, nv, nv))
            for kk in range(nv):
                Cs[kk] = pin.computeCoriolisMatrix(model, data, q, eye[kk])
            B = Cs[k, :, j].T + Cs[j, :, k].T
            C = Cs[d, :, d].T.copy()
            G = pin.computeGeneralizedGravity(model, data, q).copy()
            out.append((M, B, C, G))
        return out

    return loop


def batch_case(count: int, reps: int) -> Result:
    """``talos-batch``: armdyn's batch against the Pinocchio loop, per configuration."""
    robot = load("erd:talos")
    Q = random_configurations(robot, count)
    us, base_us = median_us(lambda: explicit_form(robot, Q), 1, reps, pinocchio_loop(robot, Q), 1)
    name = "crba + nv computeCoriolisMatrix + gravity, Python loop (goal ratio ≤ 1.5)"
    return make_result("talos-batch", robot.n, us / count, name, base_us / count)


def cli_case(reps: int) -> Result:
    """``talos-explicit-cli``: ``armdyn explicit erd:talos --json`` end to end [µs]."""
    q = ",".join(["0"] * 6 + ["1"] + ["0"] * (load("erd:talos").model.nq - 7))
    argv = [sys.executable, "-m", "armdyn", "explicit", "erd:talos", "--q", q, "--json"]
    first = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=600)
    if first.returncode != 0:  # a failing command would time its error message
        raise RuntimeError(f"talos-explicit-cli: exit {first.returncode}: {first.stderr[-300:]}")
    us = _wall_us(argv, reps)
    name = f"goal < {CLI_GOAL:g} s (new process, end to end)"
    return make_result("talos-explicit-cli", 38, us, name, CLI_GOAL * 1e6)


def run(quick: bool = False, progress: Callable[[str], None] | None = None) -> list[Result]:
    """Return the floating-base cases (module docstring); ``quick``: 20 configurations."""
    say = progress or (lambda _msg: None)
    say("talos-batch")
    results = [batch_case(QUICK_COUNT if quick else COUNT, 3 if quick else 5)]
    say("talos-explicit-cli")
    results.append(cli_case(1 if quick else 3))
    return results
