"""armdyn: robot-arm dynamics in Khatib's explicit form, built on Pinocchio.

M(q) q̈ + B(q) [q̇q̇] + C(q) [q̇²] + G(q) = τ, with M from CRBA, B and C from the Christoffel
symbols and G from the generalized gravity of Pinocchio. :func:`explicit_form` evaluates
it with the engine asked for ("auto", "pinocchio" or "closed-form");
:func:`build_closed_form` builds a robot's closed-form engine.
"""

__version__ = "0.1.0"  # first, so that modules imported below may import it

from armdyn.codegen.engine import ClosedFormEngine
from armdyn.codegen.export import export
from armdyn.dynamics.base import Engine
from armdyn.dynamics.engines import build_closed_form, explicit_form
from armdyn.dynamics.form import ExplicitForm
from armdyn.dynamics.reference import PinocchioEngine
from armdyn.dynamics.torques import Torques, torques
from armdyn.errors import ArmdynError
from armdyn.identify.fit import identify
from armdyn.identify.regressor import regressor
from armdyn.opspace.space import operational_space
from armdyn.robot.model import Robot, load
from armdyn.robot.paramfile import read_params
from armdyn.robot.params import Arm, Link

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
    "identify",
    "load",
    "operational_space",
    "read_params",
    "regressor",
    "torques",
]
