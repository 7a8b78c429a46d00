"""What a sweep may set per run (besides the seed): the settings, their validation, defaults.

Settings not given in a spec take the configuration's value; the scale factors default to 1.
The plant perturbations (mass_scale, inertia_scale, platform_mass_scale) change the simulated
plant only: the controller starts from theta_hat_scale times the *nominal* parameters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from prm_sync.config import (
    DISTURBANCE_SPACES,
    EPSDDOT_MODES,
    N_TASK,
    N_THETA,
    SMC_NORMS,
    VARIANTS,
    RobotConfig,
)
from prm_sync.config.settings import BOUNDS, Bound
from prm_sync.errors import BadValue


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
        b = BOUNDS[key]
        return dataclasses.replace(b, sizes=self.sizes) if self.sizes else b


_GAINS = (N_TASK,)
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
    "Gamma": Setting("vector", r"$\Gamma$ ([m, Ixx, Iyy, Izz] or 36 values)",
                     sizes=(4, N_THETA)),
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


def canonical(key: str, v: Any) -> Any:
    """The validated canonical value of a setting.

    Parameters
    ----------
    key : str
        A key of `SETTINGS`.
    v : object
        The value, as given in a spec.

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
    s = SETTINGS[key]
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


def defaults(cfg: RobotConfig) -> dict[str, Any]:
    """Every setting at its configured value (the scale factors at 1).

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.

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
    gamma = [float(g) for g in c.Gamma]
    if gamma == gamma[:4] * (N_THETA // 4):
        gamma = gamma[:4]
    out = dict(variant=c.variant, noise=s.noise, rho=c.rho, delta=c.delta, duration=s.duration,
               period=s.period, theta_hat_scale=s.theta_hat_scale, epsddot=c.epsddot,
               K=list(c.K), Lambda=list(c.Lambda), P=list(c.P), Q=list(c.Q), Gamma=gamma,
               disturbance_space=s.disturbance_space, disturbance_hold=s.disturbance_hold,
               sensor_noise_X=list(s.sensor_noise_X), sensor_noise_Xdot=list(s.sensor_noise_Xdot),
               smc_norm=c.smc_norm, sigma=c.sigma)
    out.update(dict.fromkeys(SCALES, 1.0))
    return {k: canonical(k, out[k]) for k in SETTINGS}
