"""prm_sync: symbolic dynamics, code generation and adaptive robust synchronous control of
parallel robots (here the 2RPU-2SPR of Zhang et al., Complexity 2020; see docs/model.md).

The names most scripts need are exported here:

- `Model`: the compiled kinematics and dynamics (numpy in and out);
- `Controller`: one controller, stepped once per control period;
- `simulate`: a whole closed-loop run in C, returning a `SimulationResult`;
- `simulate_many`: several runs in one C call, advanced in lockstep (vectorised across runs);
- `Scenario`, `drive`, `ModelPlant`: a run's scenario (start, desired motion, disturbance,
  sensor noise) and the controller around a plant of your own (prm_sync.closed_loop);
- `ModelError`, `LibraryError`, `Status`: errors and the C status codes;
- `BaseParameterMap`: the identifiable (base) parameters of a generation.

The runtime imports neither casadi nor sympy: the symbolic side (prm_sync.codegen) is for
generation. Exports are loaded on first use, so that importing the package, reading saved
results or building the extension needs no compiled library.

Examples
--------
>>> import prm_sync
>>> model = prm_sync.Model()
>>> model.n_x, model.n_q, model.n_theta
(3, 4, 36)
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the lazy exports are, for type checkers and editors
    __version__: str
    from .closed_loop import ModelPlant, Scenario, drive
    from .errors import LibraryError, ModelError, Status
    from .library import BaseParameterMap
    from .model import Model
    from .results import SimulationResult
    from .run_settings import RunSettings
    from .simulation import Controller, simulate, simulate_many

_EXPORTS = {"Model": "model", "BaseParameterMap": "library", "ModelError": "errors",
            "Status": "errors", "LibraryError": "errors", "Controller": "simulation",
            "simulate": "simulation", "simulate_many": "simulation",
            "SimulationResult": "results", "RunSettings": "run_settings",
            "Scenario": "closed_loop", "ModelPlant": "closed_loop", "drive": "closed_loop"}

__all__ = ["BaseParameterMap", "Controller", "LibraryError", "Model", "ModelError", "ModelPlant",
           "RunSettings", "Scenario", "SimulationResult", "Status", "__version__", "drive",
           "simulate", "simulate_many"]


def _version() -> str:
    # importlib.metadata costs a command's start ~50 ms: read on first use only
    from importlib import metadata
    try:
        return metadata.version("prm-sync")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from an unbuilt tree
        return "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()["__version__"] = version = _version()
        return version
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module 'prm_sync' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
