"""The plant of a run: the robot configuration of a spec (`config_of`) and its Model with the
bodies' masses and inertias scaled (`plant_model`), cached per process (a Dask worker builds
each plant once; reading a spec builds the nominal one to size its runs' logs).
"""

from __future__ import annotations

import dataclasses
import json
from functools import lru_cache
from typing import TYPE_CHECKING

from prm_sync import config
from prm_sync.config import RobotConfig

if TYPE_CHECKING:
    from ..model import Model


@lru_cache(maxsize=8)
def config_of(config_json: str) -> RobotConfig:
    """The robot configuration of a spec, from its canonical JSON (cached).

    Parameters
    ----------
    config_json : str
        The robot configuration as JSON (`prm_sync.sweep.spec.Spec.config`).

    Returns
    -------
    RobotConfig

    Raises
    ------
    prm_sync.config.ConfigError
        For an invalid configuration.

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec
    >>> from prm_sync.sweep.plant import config_of
    >>> config_of(parse_spec({}).config).platform.mass
    12.75
    """
    data = json.loads(config_json)
    return config.from_dict(data, "<sweep config>")


def _body(b: config.Body | None, mass: float, inertia: float, source: str) -> config.Body:
    if b is None:  # (parse_spec refuses such configurations first)
        raise ValueError(f"{source}: a sweep scales the bodies of [bodies]; a robot of a "
                         "description has none")
    ixx, iyy, izz = b.inertia
    return config.Body(b.mass * mass, (ixx * inertia, iyy * inertia, izz * inertia))


@lru_cache(maxsize=32)
def plant_model(config_json: str, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                platform_mass_scale: float = 1.0) -> Model:
    """The Model of a configuration with its bodies' masses and inertias scaled (the plant).

    Cached per process (a Dask worker builds each plant once).

    Parameters
    ----------
    config_json : str
        The robot configuration as JSON (`Spec.config`).
    mass_scale, inertia_scale : float, optional
        Factors on every body's mass and inertias.
    platform_mass_scale : float, optional
        A further factor on the platform mass (a payload).

    Returns
    -------
    Model
        The model with the scaled parameters (same geometry, same compiled library).

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec, plant_model
    >>> spec = parse_spec({})
    >>> float(plant_model(spec.config, platform_mass_scale=2.0).theta[0])   # platform mass
    25.5
    """
    from ..model import Model  # here: reading a spec needs no compiled library

    cfg = config_of(config_json)
    if (mass_scale, inertia_scale, platform_mass_scale) != (1.0, 1.0, 1.0):
        cfg = dataclasses.replace(
            cfg, platform=_body(cfg.platform, mass_scale * platform_mass_scale, inertia_scale,
                           cfg.source),
            lower=_body(cfg.lower, mass_scale, inertia_scale, cfg.source),
            upper=_body(cfg.upper, mass_scale, inertia_scale, cfg.source),
            source=f"{cfg.source} (plant: masses x {mass_scale}, inertias x {inertia_scale}, "
                   f"platform mass x {platform_mass_scale})")
    return Model(cfg)
