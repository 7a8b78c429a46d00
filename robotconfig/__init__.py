"""Robot, controller and scenario settings, read from TOML into frozen dataclasses.

This is the first stage of the data flow (config -> codegen -> generated -> runtime); it depends
on nothing but the standard library and numpy.

Your robot's dimensions: copy ``robotconfig/robot.toml`` (every key is commented, in SI
units), change [geometry] (r_a, r_b, e1, e2, gravity) and the [bodies] tables, and pass the
file to `load`, to ``Model(path)`` or to ``prm-sync generate --config``. The geometry is
compiled into the C code, so a new geometry needs ``prm-sync generate`` once; inertial
parameters, limits, gains and the scenario are read at run time.

Examples
--------
>>> from prm_sync import config
>>> cfg = config.load()                       # the paper's robot (robotconfig/robot.toml)
>>> cfg.geometry.r_a, cfg.platform.mass, cfg.limits.stroke
(0.2, 12.75, (0.5, 1.1))

Every name is importable from here (``config.load``, ``config.ConfigError``); the modules that
define them, lowest first:

- `prm_sync.config.errors`: the configuration's exceptions, `SettingError` and `ConfigError`;
- `prm_sync.config.settings`: the bounds of every numeric setting;
- `prm_sync.config.reader`: reading a TOML file (`read_toml`) and its keys (`Reader`);
- `prm_sync.config.geometry`: the dimensions (`Geometry`), the bodies (`Body`) and the names of
  the inertial parameters (`THETA_NAMES`);
- `prm_sync.config.limits`: the validity limits (`Limits`);
- `prm_sync.config.gains`: the controller's settings (`ControllerGains`);
- `prm_sync.config.scenario`: the simulated scenario (`Simulation`, `hold_periods`);
- `prm_sync.config.trajectory`: the desired motion (`Trajectory`, `load_trajectory`);
- `prm_sync.config.description`: what a configuration needs from the robot description it
  names (`DescriptionFacts`);
- `prm_sync.config.robot`: the configuration (`RobotConfig`) and `load`, `from_dict`,
  `load_dict`, `for_description`.
"""

from __future__ import annotations

from .description import DescriptionFacts
from .gains import DISTRIBUTIONS as DISTRIBUTIONS
from .gains import EPSDDOT_MODES, PARAMETER_SETS, SMC_NORMS, VARIANTS, ControllerGains
from .geometry import (
    BODY_NAMES,
    N_TASK,
    N_THETA,
    PARAMS_PER_BODY,
    TASK_COORDINATES,
    THETA_NAMES,
    Body,
    Geometry,
)
from .limits import Limits
from .reader import read_toml
from .robot import DEFAULT_CONFIG, RobotConfig, for_description, from_dict, load, load_dict
from .scenario import DISTURBANCE_SPACES, Simulation, hold_periods, hold_problem
from .settings import BOUNDS as BOUNDS
from .settings import MAX_TRAJECTORY_TERMS, ConfigError
from .settings import Bound as Bound
from .settings import SettingError as SettingError
from .settings import finite_number as finite_number
from .settings import shown as shown
from .trajectory import Trajectory, load_trajectory, trajectory_from_dict
from .trajectory import TrajectorySample as TrajectorySample

__all__ = [
    "BODY_NAMES", "PARAMS_PER_BODY", "TASK_COORDINATES", "N_TASK", "N_THETA", "THETA_NAMES",
    "VARIANTS", "EPSDDOT_MODES", "DISTURBANCE_SPACES", "SMC_NORMS", "hold_periods",
    "hold_problem",
    "PARAMETER_SETS", "ConfigError", "Body", "Geometry", "Limits", "ControllerGains",
    "DescriptionFacts",
    "Simulation", "Trajectory",
    "RobotConfig", "DEFAULT_CONFIG", "from_dict", "load", "load_dict", "load_trajectory",
    "trajectory_from_dict", "MAX_TRAJECTORY_TERMS", "read_toml", "for_description",
]
