"""The plant of a run: the robot configuration of a spec (`config_of`) and its Model with the
bodies' masses and inertias scaled (`plant_model`), cached per process (a Dask worker builds
each plant once; reading a spec builds the nominal one to size its runs' logs).

The built-in 2RPU-2SPR's plant scales the configuration's [bodies]; a robot of a description
(whose inertial parameters are compiled into its model) has its model's parameters scaled:
the same numbers. The compiled model of a description's robot is found as `prm_sync.Model`
finds it (the model cache: ``prm-sync generate --config FILE`` puts it there).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from prm_sync import config
from prm_sync.config import RobotConfig
from prm_sync.library import Meta, builtin_meta

from .errors import SpecError

if TYPE_CHECKING:
    from ..model import Model


def _stamp(config_json: str) -> str:
    """What the configuration's JSON does not say: the bytes of the description it names
    (a digest), so that the caches below see a description changed on disk."""
    if '"description"' not in config_json:
        return ""
    path = json.loads(config_json).get("description")
    try:
        with open(path, "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    except (OSError, TypeError, ValueError):
        return "unreadable"  # from_dict says why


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
    return _config_of(config_json, _stamp(config_json))


@lru_cache(maxsize=8)
def _config_of(config_json: str, stamp: str) -> RobotConfig:
    data = json.loads(config_json)
    return config.from_dict(data, "<sweep config>")


def _body(b: config.Body | None, mass: float, inertia: float, source: str) -> config.Body:
    if b is None:  # (parse_spec refuses such configurations first)
        raise ValueError(f"{source}: a sweep scales the bodies of [bodies]; a robot of a "
                         "description has none")
    ixx, iyy, izz = b.inertia
    return config.Body(b.mass * mass, (ixx * inertia, iyy * inertia, izz * inertia))


def plant_model(config_json: str, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                platform_mass_scale: float = 1.0,
                scales: tuple[tuple[str, float], ...] = ()) -> Model:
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
    scales : tuple of (str, float), optional
        Further factors on single parameters, by the model's names (("m_lower_2", 1.5),
        ...; the sweep's ``<parameter>_scale`` settings).

    Returns
    -------
    Model
        The model with the scaled parameters (same geometry, same compiled library).

    Raises
    ------
    prm_sync.config.ConfigError
        If there is no compiled model of the configuration's geometry.
    SpecError
        If a name of `scales` is not one of the model's parameters.

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec, plant_model
    >>> spec = parse_spec({})
    >>> float(plant_model(spec.config, platform_mass_scale=2.0).theta[0])   # platform mass
    25.5
    """
    return _plant_model(config_json, _stamp(config_json), mass_scale, inertia_scale,
                        platform_mass_scale, tuple(scales))


@lru_cache(maxsize=32)
def _plant_model(config_json: str, stamp: str, mass_scale: float, inertia_scale: float,
                 platform_mass_scale: float, scales: tuple[tuple[str, float], ...]) -> Model:
    from ..model import Model  # here: reading a spec needs no compiled library

    cfg = _config_of(config_json, stamp)
    scaled = (mass_scale, inertia_scale, platform_mass_scale) != (1.0, 1.0, 1.0)
    if cfg.facts is not None:  # a description's robot: its parameters are its model's
        nominal = _nominal(config_json, stamp)
        if not scaled and not scales:
            return nominal
        theta = np.array(nominal.theta, dtype=float)
        if scaled:
            theta = scaled_theta(theta, nominal.library.meta, mass_scale, inertia_scale,
                                 platform_mass_scale)
        return _with_scales(nominal, cfg, theta, scales,
                            f"masses x {mass_scale}, inertias x {inertia_scale}, "
                            f"platform mass x {platform_mass_scale}")
    if scaled:
        cfg = dataclasses.replace(
            cfg, platform=_body(cfg.platform, mass_scale * platform_mass_scale, inertia_scale,
                           cfg.source),
            lower=_body(cfg.lower, mass_scale, inertia_scale, cfg.source),
            upper=_body(cfg.upper, mass_scale, inertia_scale, cfg.source),
            source=f"{cfg.source} (plant: masses x {mass_scale}, inertias x {inertia_scale}, "
                   f"platform mass x {platform_mass_scale})")
    model = Model(cfg)
    if not scales:
        return model
    return _with_scales(model, model.config, np.array(model.theta, dtype=float), scales, "")


def scaled_theta(theta: np.ndarray, meta: Meta, mass_scale: float, inertia_scale: float,
                 platform_mass_scale: float = 1.0) -> np.ndarray:
    """A description's theta with every body's mass and inertia about its centre of mass
    scaled (the sweep's mass_scale, inertia_scale, platform_mass_scale).

    A body of four parameters: m and its principal inertias times the factors, as `_body`
    scales the 2RPU-2SPR's bodies, product for product. A body of ten (m, h = m c, I_o about
    its frame's origin): the centre of mass c stays, so h scales with m, and
    I_o = I_c + S(h) / m (S(h) = h.h 1 - h h^T) becomes inertia_scale I_c + mass_scale S(h) / m,
    a body of the same shape (its pseudo-inertia stays positive definite). The actuators' and
    joints' parameters are not scaled.

    Parameters
    ----------
    theta : ndarray
        The nominal parameters.
    meta : prm_sync.library.Meta
        The model's metadata (THETA_BLOCKS).
    mass_scale, inertia_scale, platform_mass_scale : float
        The factors (platform_mass_scale on the platform's mass only, with mass_scale).

    Returns
    -------
    ndarray

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.library import builtin_meta
    >>> from prm_sync.sweep.plant import scaled_theta
    >>> th = scaled_theta(np.ones(36), builtin_meta(), 2.0, 3.0, 5.0)
    >>> th[:4].tolist(), th[4:8].tolist()
    ([10.0, 3.0, 3.0, 3.0], [2.0, 3.0, 3.0, 3.0])
    """
    out = np.array(theta, dtype=float)
    for name, kind, start, size in meta.THETA_BLOCKS:
        a = mass_scale * (platform_mass_scale if name == "platform" else 1.0)
        b = inertia_scale
        block = out[start:start + size]
        if kind == "principal":
            out[start:start + size] = block * np.array([a, b, b, b])
        elif kind == "full":
            m, h = block[0], block[1:4]
            xx, xy, yy, xz, yz, zz = block[4:]
            inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            shift = (h @ h * np.eye(3) - np.outer(h, h)) / m if m > 0 else np.zeros((3, 3))
            new = b * (inertia - shift) + a * shift
            out[start:start + size] = [a * m, *(a * h), new[0, 0], new[0, 1], new[1, 1],
                                       new[0, 2], new[1, 2], new[2, 2]]
    return out


@lru_cache(maxsize=8)
def _nominal(config_json: str, stamp: str) -> Model:
    """The Model of a configuration as configured (its compiled library found once)."""
    from ..model import Model

    return Model(_config_of(config_json, stamp))


def _with_scales(model: Model, cfg: RobotConfig, theta: np.ndarray,
                 scales: tuple[tuple[str, float], ...], what: str) -> Model:
    """The model with theta, times the factors of `scales` on the named parameters."""
    from ..model import Model

    names = list(model.library.meta.THETA_NAMES)
    for name, factor in scales:
        if name not in names:
            raise SpecError(f"{cfg.source}: no parameter {name!r}; the robot's are "
                             f"{', '.join(names)}")
        i = names.index(name)
        theta[i] = theta[i] * factor
    parts = [what] if what else []
    parts += [f"{name} x {factor}" for name, factor in scales]
    source = f"{cfg.source} (plant: {', '.join(parts)})" if parts else cfg.source
    return Model(dataclasses.replace(cfg, source=source), library=model.library, theta=theta)


def model_meta(config_json: str) -> Meta:
    """The generated metadata of a configuration's compiled model: its sizes and names.

    The built-in 2RPU-2SPR's without loading a library; a description's robot's from its
    compiled model (found as `prm_sync.Model` finds it: the model cache).

    Parameters
    ----------
    config_json : str
        The robot configuration as JSON (`Spec.config`).

    Returns
    -------
    prm_sync.library.Meta

    Raises
    ------
    prm_sync.config.ConfigError
        If the description's robot has no compiled model (``prm-sync generate --config``).

    Examples
    --------
    >>> from prm_sync.sweep import parse_spec
    >>> from prm_sync.sweep.plant import model_meta
    >>> model_meta(parse_spec({}).config).BODY_NAMES[:2]
    ('platform', 'lower_1')
    """
    stamp = _stamp(config_json)
    if _config_of(config_json, stamp).facts is None:
        return builtin_meta()
    return _nominal(config_json, stamp).library.meta
