"""robust_planner: robust minimum-effort point-to-point motion planning.

The numerical core (models, sensitivity augmentation, Pontryagin conditions,
boundary-condition analysis, solver, evaluation) is pure numpy/scipy/sympy.
"""
from .errors import ConfigError, InfeasibleError, ModelError, PlanFileError, PlanInputError, PlannerError

__version__ = "0.1.0"
__all__ = [
    "ConfigError",
    "InfeasibleError",
    "ModelError",
    "PlanFileError",
    "PlanInputError",
    "PlannerError",
]
