"""armdyn: robot-arm dynamics in Khatib's explicit form, built on Pinocchio.

M(q) q̈ + B(q) [q̇q̇] + C(q) [q̇²] + G(q) = τ, with M from CRBA, B and C from the Christoffel
symbols and G from the generalized gravity of Pinocchio. :func:`explicit_form` evaluates
it with the engine asked for ("auto", "pinocchio" or "closed-form");
:func:`compile` builds a robot's closed-form engine.
"""

from armdyn.apps.engines import build_closed_form, explicit_form
from armdyn.apps.torques import Torques, torques
from armdyn.codegen.engine import ClosedFormEngine
from armdyn.codegen.export import export
from armdyn.engine.base import Engine
from armdyn.engine.reference import PinocchioEngine
from armdyn.errors import ArmdynError
from armdyn.form import ExplicitForm
from armdyn.model import Robot, load
from armdyn.paramfile import read_params
from armdyn.params import Arm, Link

__version__ = "0.1.0"

__all__ = [
    "Arm",
    "ArmdynError",
    "ClosedFormEngine",
    "Engine",
    "ExplicitForm",
    "Link",
    "PinocchioEngine",
    "Robot",
    "Torques",
    "__version__",
    "build_closed_form",
    "explicit_form",
    "export",
    "load",
    "read_params",
    "torques",
]
