"""legsea_core: the paper's mathematics, standard library only.

Layer 1 of the project (see docs/architecture.md). Everything here is plain
Python on ``math`` so that the FMUs that bundle this package need nothing
but a Python interpreter on the importing machine.

Paper: Luu, Duong, Nguyen, Kim, Nguyen, "Hybrid Adaptive Control for Series
Elastic Actuator of Humanoid Robot" -- equation numbers (1)-(58) are cited in
every docstring.
"""
from .errors import ParameterError
from .params import PlantParams, ControllerParams, ReferenceParams
from . import geometry, plant, controller, reference

__all__ = [
    "ParameterError", "PlantParams", "ControllerParams", "ReferenceParams",
    "geometry", "plant", "controller", "reference",
]
__version__ = "0.1.0"
