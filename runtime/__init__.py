"""Compiled runtime of the 2RPU-2SPR manipulator: model, controllers and simulation.

Imports neither casadi nor sympy: the symbolic side (codegen/) is for generation and tests.
"""

from .model import Model, ModelError

__all__ = ["Model", "ModelError"]
