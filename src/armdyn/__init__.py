"""armdyn: robot-arm dynamics in Khatib's explicit form, built on Pinocchio.

M(q) q̈ + B(q) [q̇q̇] + C(q) [q̇²] + G(q) = τ, with M from CRBA, B and C from the Christoffel
symbols and G from the generalized gravity of Pinocchio.
"""

from armdyn.apps.torques import Torques, torques
from armdyn.engine.explicit import explicit_form
from armdyn.errors import ArmdynError
from armdyn.form import ExplicitForm
from armdyn.model import Robot, load
from armdyn.paramfile import read_params
from armdyn.params import Arm, Link

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "ArmdynError",
    "ExplicitForm",
    "Link",
    "Robot",
    "Torques",
    "__version__",
    "explicit_form",
    "load",
    "read_params",
    "torques",
]
