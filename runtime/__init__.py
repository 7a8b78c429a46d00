"""Compiled runtime of the 2RPU-2SPR manipulator: model, controllers and simulation.

Imports neither casadi nor sympy: the symbolic side (codegen/) is for generation and tests.
Exports are loaded on first use, so `python -m runtime.build_ffi` can run before the
extension exists.
"""

from importlib import import_module
from typing import Any

_EXPORTS = {"Model": "model", "ModelError": "model", "Controller": "simulation",
            "SimulationResult": "simulation", "simulate": "simulation"}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'runtime' has no attribute {name!r}")
