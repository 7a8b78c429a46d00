"""What a sweep may set per run (besides the seed): the settings, their validation, defaults.

Settings not given in a spec take the configuration's value; the scale factors default to 1.
The plant perturbations (mass_scale, inertia_scale, platform_mass_scale, and the factor on one
inertial parameter of one body, ``<parameter>_scale`` such as m_platform_scale or
Ixx_lower_2_scale: `parameter_scales`) change the simulated plant only: the controller starts
from theta_hat_scale times the *nominal* parameters.

`SETTINGS` has the vector sizes of the built-in 2RPU-2SPR (from its generated metadata);
`robot_settings` gives the table of any compiled model (a robot of a description: K of
n_x values, Gamma of 4 per body or n_theta values, and its parameters' scale settings: of
every parameter, a ten-parameter body's first moments, an actuator's Fv_1, Ia_2, ... too). A
robot with actuator models or joint damping may also set ``actuator_parameters`` ("adapt",
"fixed", "none": `prm_sync.theta_layout.ACTUATOR_MODES`), a column of the table where the
spec gives it. Gamma of 4 values is expanded by theta's layout
(`prm_sync.theta_layout.expand_gamma`, with the configuration's Gamma_actuator and
Gamma_damping and the run's actuator_parameters).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from prm_sync import theta_layout
from prm_sync.config import (
    DISTURBANCE_SPACES,
    EPSDDOT_MODES,
    SMC_NORMS,
    VARIANTS,
    RobotConfig,
)
from prm_sync.config.settings import BOUNDS, Bound
from prm_sync.errors import BadValue
from prm_sync.library import Meta, builtin_meta


@dataclass(frozen=True)
class Setting:
    """One setting a sweep may vary: its kind, its axis label and its accepted values.

    Parameters
    ----------
    kind : {"number", "choice", "vector"}
        What values it takes.
    label : str
        Axis label of its figures, with the unit.
    options : tuple of str, optional
        The accepted values of a choice.
    sizes : tuple of int, optional
        The accepted lengths of a vector.
    domain : str, optional
        The key of ``config.settings.BOUNDS`` of its domain, when it is not the setting's
        name (the per-parameter scales take mass_scale's or inertia_scale's).

    Examples
    --------
    >>> from prm_sync.sweep import SETTINGS
    >>> SETTINGS["noise"].kind, SETTINGS["variant"].options
    ('number', ('smc', 'high_gain', 'high_frequency'))
    """

    kind: str                      # "number", "choice" or "vector"
    label: str                     # axis label, with unit
    options: tuple[str, ...] = ()  # accepted values of a choice
    sizes: tuple[int, ...] = ()    # accepted lengths of a vector (the robot's)
    domain: str = ""               # its BOUNDS key, if not its name

    def bound(self, key: str) -> Bound:
        """The domain of a number or vector setting: its entry of the one bounds table.

        Parameters
        ----------
        key : str
            The setting's name (a key of `SETTINGS` and of ``config.settings.BOUNDS``).

        Returns
        -------
        prm_sync.config.settings.Bound
            Its bounds, with this setting's vector sizes.

        Examples
        --------
        >>> from prm_sync.sweep import SETTINGS
        >>> SETTINGS["noise"].bound("noise").problem(-1.0) is not None
        True
        """
        b = BOUNDS[self.domain or key]
        return dataclasses.replace(b, sizes=self.sizes) if self.sizes else b


_BUILTIN = builtin_meta()
_GAINS = (_BUILTIN.N_X,)
#: Gamma's values per body ([m, Ixx, Iyy, Izz]): a Gamma of that many values is expanded by
#: theta's layout (`prm_sync.theta_layout.expand_gamma`).
PER_BODY = len(theta_layout.PRINCIPAL)
#: What a spec may set per run (besides the seed), in the column order of the table; the
#: domains come from prm_sync.config.settings.BOUNDS.
SETTINGS: dict[str, Setting] = {
    "variant": Setting("choice", "controller", options=VARIANTS),
    "noise": Setting("number", r"disturbance amplitude noise (N, N m)"),
    "rho": Setting("number", r"robust gain $\rho$ (N, N m)"),
    "delta": Setting("number", r"$\delta$ of AS-High-Gain / AS-High-Frequency"),
    "duration": Setting("number", "duration (s)"),
    "period": Setting("number", "control period (s)"),
    "theta_hat_scale": Setting("number", r"initial estimate $\hat\Theta(0)$ / nominal $\Theta$"),
    "epsddot": Setting("choice", r"$\ddot\varepsilon$ estimate", options=EPSDDOT_MODES),
    "K": Setting("vector", "K (diagonal; N s/m, N m s/rad)", sizes=_GAINS),
    "Lambda": Setting("vector", r"$\Lambda$ (diagonal, 1/s)", sizes=_GAINS),
    "P": Setting("vector", "P (diagonal)", sizes=_GAINS),
    "Q": Setting("vector", "Q (diagonal, 1/s)", sizes=_GAINS),
    "Gamma": Setting("vector", r"$\Gamma$ ([m, Ixx, Iyy, Izz] per body, or n_theta values)",
                     sizes=(PER_BODY, _BUILTIN.N_THETA)),
    "sigma": Setting("number", r"leakage $\sigma$ of the adaptive law (1/s)"),
    "K_scale": Setting("number", "K / configured K"),
    "Lambda_scale": Setting("number", r"$\Lambda$ / configured $\Lambda$"),
    "Gamma_scale": Setting("number", r"$\Gamma$ / configured $\Gamma$"),
    "mass_scale": Setting("number", "plant masses / nominal (all bodies)"),
    "inertia_scale": Setting("number", "plant inertias / nominal (all bodies)"),
    "platform_mass_scale": Setting("number", "plant platform mass / nominal (payload)"),
    # the choices the paper leaves open (docs/model.md section 8)
    "disturbance_space": Setting("choice", "where the disturbance acts",
                                 options=DISTURBANCE_SPACES),
    "disturbance_hold": Setting("number", "disturbance hold time (s; 0: one period)"),
    "sensor_noise_X": Setting("vector", "sensor noise on X (std; m, rad)", sizes=_GAINS),
    "sensor_noise_Xdot": Setting("vector", r"sensor noise on $\dot X$ (std; m/s, rad/s)",
                                 sizes=_GAINS),
    "smc_norm": Setting("choice", "AS-SMC robust term", options=SMC_NORMS),
}
SCALES = ("K_scale", "Lambda_scale", "Gamma_scale", "mass_scale", "inertia_scale",
          "platform_mass_scale")
#: A robot with actuator models or joint damping may also set this (a column after `SETTINGS`
#: where a spec gives it: the runs of other robots keep their ids and columns).
ACTUATOR_SETTING = "actuator_parameters"
ACTUATOR = Setting("choice", "actuators' and joints' parameters in the controller",
                   options=theta_layout.ACTUATOR_MODES)
#: The parameter names' prefixes (`prm_sync.theta_layout`): <prefix>_<body or limb>.
PARAMETER_PREFIXES = tuple(dict.fromkeys(name for entries in theta_layout.BLOCKS.values()
                                         for name, _ in entries))


def per_body_gamma(gamma: Any, kinds: Any, ratios: Any, *, actuator: Any = None,
                   damping: Any = None, mode: str = "adapt") -> list[float] | None:
    """The four values ``[m, Ixx, Iyy, Izz]`` whose expansion by theta's layout is `gamma`,
    or None if it is no such expansion (gains given one per parameter).

    A configuration's Gamma is expanded when it is read (`prm_sync.theta_layout.expand_gamma`);
    this gives back the per-body values that it came from, to show and to sweep.

    Parameters
    ----------
    gamma : sequence of float
        4 values, or one per entry of theta.
    kinds : sequence of str
        THETA_KINDS.
    ratios : sequence of float
        The actuators' transmission ratios.
    actuator, damping : sequence of float, optional
        ``[controller] Gamma_actuator`` and ``Gamma_damping`` (None: the defaults).
    mode : {"adapt", "fixed", "none"}, optional
        ``actuator_parameters``.

    Returns
    -------
    list of float or None

    Examples
    --------
    >>> from prm_sync.sweep.settings import per_body_gamma
    >>> kinds = ["mass", "inertia", "inertia", "inertia", "actuator_inertia", "viscous",
    ...          "coulomb", "offset"]
    >>> per_body_gamma([2.0, 0.02, 0.02, 0.02, 2e-4, 2.0, 2.0, 2.0], kinds, [10.0])
    [2.0, 0.02, 0.02, 0.02]
    >>> per_body_gamma([2.0, 0.02, 0.02, 0.02, 1.0, 2.0, 2.0, 2.0], kinds, [10.0]) is None
    True
    """
    values = [float(g) for g in gamma]
    if len(values) == PER_BODY:
        return values
    kinds = list(kinds)
    if len(values) != len(kinds):
        return None
    found = theta_layout.blocks(kinds)
    first = next((b for b in found if b[0] == "principal"),
                 next((b for b in found if b[0] == "full"), None))
    if first is None:
        return None
    start = first[1]
    # a ten-parameter body keeps m's gain and the mean of the three inertias' (all equal)
    candidate = (values[start:start + PER_BODY] if first[0] == "principal"
                 else [values[start]] + [values[start + 4]] * 3)
    expanded = theta_layout.expand_gamma(candidate, kinds, ratios, actuator=actuator,
                                         damping=damping, mode=mode)
    return candidate if np.allclose(expanded, values, rtol=1e-12, atol=0.0) else None


def has_actuator_parameters(meta: Meta) -> bool:
    """Whether the robot's theta has actuator or passive-joint parameters.

    Parameters
    ----------
    meta : prm_sync.library.Meta

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.library import builtin_meta
    >>> from prm_sync.sweep.settings import has_actuator_parameters
    >>> has_actuator_parameters(builtin_meta())
    False
    """
    return any(k not in theta_layout.BODY_KINDS for k in meta.THETA_KINDS)


def canonical(key: str, v: Any, settings: dict[str, Setting] | None = None) -> Any:
    """The validated canonical value of a setting.

    Parameters
    ----------
    key : str
        A key of `settings`.
    v : object
        The value, as given in a spec.
    settings : dict of str to Setting, optional
        The robot's settings (`robot_settings`; default `SETTINGS`, the 2RPU-2SPR's).

    Returns
    -------
    float, list of float or str
        The value as it is stored in tasks and the table.

    Raises
    ------
    BadValue
        If the value is outside the setting's domain (the message says why).

    Examples
    --------
    >>> from prm_sync.sweep import canonical
    >>> canonical("noise", 5), canonical("K", (1, 2, 3))
    (5.0, [1.0, 2.0, 3.0])
    """
    s = (SETTINGS if settings is None else settings)[key]
    if s.kind == "choice":
        if v not in s.options:
            raise BadValue(f"expected one of {', '.join(s.options)}")
        return v
    if isinstance(v, tuple):
        v = list(v)
    bound = s.bound(key)
    try:
        why = bound.problem(v)
    except OverflowError:  # an integer beyond the range of a float (400 digits in TOML)
        why = "is beyond the range of a float" if s.kind != "vector" else \
            "has an element beyond the range of a float"
    if why is None and s.kind == "vector" and not isinstance(v, list):
        why = f"expected a list of {' or '.join(map(str, s.sizes))} numbers"
    if why is not None:
        raise BadValue(why)
    value = bound.convert(v)
    return list(value) if s.kind == "vector" else value


def defaults(cfg: RobotConfig, meta: Meta | None = None,
             extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every setting at its configured value (the scale factors at 1).

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.
    meta : prm_sync.library.Meta, optional
        Its compiled model's metadata, for the sizes (``model.library.meta``; default: the
        built-in 2RPU-2SPR's).
    extra : tuple of str, optional
        Per-parameter scale settings (`parameter_scales`) to include, at 1, and
        ``actuator_parameters`` (at the configuration's).

    Returns
    -------
    dict
        A canonical value for every key of `SETTINGS`.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.sweep import defaults
    >>> d = defaults(config.load())
    >>> d["variant"], d["mass_scale"], d["Gamma"]
    ('smc', 1.0, [2.0, 0.02, 0.02, 0.02])
    """
    c, s = cfg.controller, cfg.simulation
    table = SETTINGS if meta is None else robot_settings(meta, c.parameters)
    gamma = [float(g) for g in c.Gamma]
    kinds = (meta or _BUILTIN).THETA_KINDS
    ratios = [r for _, r in (meta or _BUILTIN).TRANSMISSIONS]
    compact = per_body_gamma(gamma, kinds, ratios, actuator=c.Gamma_actuator,
                             damping=c.Gamma_damping, mode=c.actuator_parameters)
    if compact is not None:
        gamma = compact  # expanded from one body's values: shown (and swept) as those
    out = dict(variant=c.variant, noise=s.noise, rho=c.rho, delta=c.delta, duration=s.duration,
               period=s.period, theta_hat_scale=s.theta_hat_scale, epsddot=c.epsddot,
               K=list(c.K), Lambda=list(c.Lambda), P=list(c.P), Q=list(c.Q), Gamma=gamma,
               disturbance_space=s.disturbance_space, disturbance_hold=s.disturbance_hold,
               sensor_noise_X=list(s.sensor_noise_X), sensor_noise_Xdot=list(s.sensor_noise_Xdot),
               smc_norm=c.smc_norm, sigma=c.sigma)
    out.update(dict.fromkeys(SCALES, 1.0))
    out.update(dict.fromkeys(extra, 1.0))
    if ACTUATOR_SETTING in extra:
        out[ACTUATOR_SETTING] = c.actuator_parameters
    return {k: canonical(k, out[k], table) for k in (*SETTINGS, *extra)}


#: The suffix of a per-parameter scale setting: m_platform_scale scales m_platform.
SCALE_SUFFIX = "_scale"


def parameter_scales(meta: Meta) -> dict[str, Setting]:
    """The plant perturbations of one inertial parameter each, by the model's parameter names.

    ``<parameter>_scale`` (m_platform_scale, Izz_upper_3_scale, mx_platform_scale,
    Fc_1_scale, ...) multiplies that parameter of the plant (after mass_scale, inertia_scale
    and platform_mass_scale); masses and first moments take the domain of mass_scale, the
    others that of inertia_scale.

    Parameters
    ----------
    meta : prm_sync.library.Meta
        The compiled model's metadata (``model.library.meta``): its generated parameter
        names, ``<m|Ixx|Iyy|Izz>_<body>`` (and ``mx_<body>``, ``Fv_<limb>``, ...: THETA_KINDS).

    Returns
    -------
    dict of str to Setting
        In the order of the model's parameters.

    Examples
    --------
    >>> from prm_sync.library import builtin_meta
    >>> from prm_sync.sweep.settings import parameter_scales
    >>> list(parameter_scales(builtin_meta()))[:2]
    ['m_platform_scale', 'Ixx_platform_scale']
    """
    out = {}
    for name, kind in zip(meta.THETA_NAMES, meta.THETA_KINDS):
        mass = kind in ("mass", "first_moment")
        out[name + SCALE_SUFFIX] = Setting(
            "number", f"plant {name} / nominal", domain="mass_scale" if mass else "inertia_scale")
    return out


def robot_settings(meta: Meta, parameters: str = "standard") -> dict[str, Setting]:
    """The settings a sweep of a robot may set: `SETTINGS` with its model's vector sizes, and
    its per-parameter plant scales (`parameter_scales`).

    Parameters
    ----------
    meta : prm_sync.library.Meta
        The compiled model's metadata (``model.library.meta``): K, Lambda, P, Q and the
        sensor noises take N_X values, Gamma 4 per body (the same for every body) or
        N_THETA; a robot with actuator or joint parameters also ``actuator_parameters``.
    parameters : {"standard", "base"}, optional
        The adaptation law's parameters (``[controller] parameters``): under "base", Gamma
        may also take N_BASE values.

    Returns
    -------
    dict of str to Setting

    Examples
    --------
    >>> from prm_sync.library import builtin_meta
    >>> from prm_sync.sweep.settings import robot_settings
    >>> table = robot_settings(builtin_meta())
    >>> table["K"].sizes, table["Gamma"].sizes, "m_lower_1_scale" in table
    ((3,), (4, 36), True)
    """
    gamma: tuple[int, ...] = (PER_BODY, meta.N_THETA)
    if parameters == "base":
        gamma = (*gamma, meta.N_BASE)
    out = {}
    for key, s in SETTINGS.items():
        if s.kind == "vector":
            s = dataclasses.replace(s, sizes=gamma if key == "Gamma" else (meta.N_X,))
        out[key] = s
    if has_actuator_parameters(meta):
        out[ACTUATOR_SETTING] = ACTUATOR
    return out | parameter_scales(meta)
