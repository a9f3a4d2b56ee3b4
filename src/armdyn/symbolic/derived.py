"""The result of a derivation: the closed form M, B, C, G of one robot in sympy."""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from armdyn.symbolic.notation import symbol


@dataclass(frozen=True, eq=False)
class Derivation:
    """The closed form of one robot.

    Attributes:
        n: Number of joints.
        q: Joint symbols (q1, …, qn).
        M: Kinetic energy matrix, n × n.
        B: Coriolis matrix, n × n(n−1)/2, B[i, (j,k)] = 2 b_ijk (pairs of explicit.pairs).
        C: Centrifugal matrix, n × n, C[i, j] = b_ijj.
        G: Gravity vector, n × 1.
        parameters: {symbol: value} of the symbolic parameters ({} for URDF robots).
        symbolic: Whether the robot's parameters are symbols.
        robot_name: The robot's name.
        gravity: Gravity used [m/s²].
        source: Where the robot came from.
    """

    n: int
    q: tuple[sp.Symbol, ...]
    M: sp.Matrix
    B: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    parameters: dict
    symbolic: bool
    robot_name: str
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = ""

    @property
    def g_symbolic(self) -> bool:
        """Whether G is written with the solution set's symbol g (gravity along y)."""
        return symbol("g") in self.parameters
