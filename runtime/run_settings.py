"""The settings of one closed-loop run, in one object: `RunSettings`.

Every setting of a run (`prm_sync.simulate`, `simulate_many`, the sweep, the study and the
command line) is a field of `RunSettings`, written once here with its help text, its entry of
the bounds table (`prm_sync.config.settings.BOUNDS`) and, for those the command line takes,
its option. A field left None takes the value of the run's configuration (``model.config``)
when the run is planned (`prm_sync.run_plan.plan`), after the named `scenario`'s settings.

A `RunSettings` is checked once, when it is made (also by `dataclasses.replace`): every
scalar against its bound, every choice against its names, the pairs that give one setting two
ways. What needs the robot (the lengths of the vectors, the duration against the period, X0
in the workspace) is checked when the run is planned.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from prm_sync import theta_layout
from prm_sync.config import DISTRIBUTIONS, DISTURBANCE_SPACES, PARAMETER_SETS, SMC_NORMS, VARIANTS
from prm_sync.config.settings import BOUNDS, Bound

from .errors import ModelError
from .scenarios import SCENARIOS, scenario_settings

if TYPE_CHECKING:
    from prm_sync.config import RobotConfig

__all__ = ["CLI_FIELDS", "CONTROLLER_FIELDS", "DISTRIBUTIONS", "FIELDS", "RunSettings",
           "check_setting"]

#: The ways of the estimate (epsddot) the controller takes.
EPSDDOT = ("backward_difference", "zero")
#: Pairs of fields that give one setting two ways: at most one of each may be given.
PAIRS = (("theta_hat0", "theta_hat_scale"), ("X0", "initial_offset"))


def check_setting(name: str, value: Any, bound: str | None = None, **changes: Any) -> Any:
    """A setting checked against its entry of the one bounds table.

    Parameters
    ----------
    name : str
        The setting's name, for the message.
    value : object
        Its value.
    bound : str, optional
        The key of `prm_sync.config.settings.BOUNDS` (default: `name`).
    **changes
        Fields of the bound replaced for this check (e.g. ``sizes=(3,)``).

    Returns
    -------
    float, int or tuple of float
        The value, converted.

    Raises
    ------
    prm_sync.config.errors.SettingError
        Naming the setting and its value (a ValueError).

    Examples
    --------
    >>> from prm_sync.run_settings import check_setting
    >>> check_setting("s_min", 1, "smc_s_min"), check_setting("K", [1, 2, 3], sizes=(3,))
    (1.0, (1.0, 2.0, 3.0))
    """
    b = BOUNDS[bound or name]
    if changes:
        b = _changed(b, tuple(sorted(changes.items())))
    return b.check(name, value)


@functools.lru_cache(maxsize=256)
def _changed(b: Bound, changes: tuple[tuple[str, Any], ...]) -> Bound:
    """A bound with some fields changed (e.g. the sizes of a vector), made once (a run
    asks for the same few ones some 10 times)."""
    return dataclasses.replace(b, **dict(changes))


def _field(help: str, *, bound: str | None = None, choices: tuple[str, ...] = (),
           controller: bool = False, option: str | None = None, kind: str | None = None,
           metavar: str | None = None, commands: str = "runs") -> Any:
    """A field of RunSettings (default None: the configuration's) and what it is: `help`,
    its `bound` (key of BOUNDS) or `choices`, whether it is a `controller` setting (of
    `controller_params`), and its command-line `option` of `kind` number, integer, numbers,
    periods, choice or path, on the run `commands` ("runs": simulate, figures, demo;
    "simulate": simulate only)."""
    meta = {"help": help, "bound": bound, "choices": choices, "controller": controller,
            "option": option, "kind": kind, "metavar": metavar, "commands": commands}
    return field(default=None, metadata=meta)


@dataclass(frozen=True)
class RunSettings:
    """Every setting of one closed-loop run; None: the configuration's (or the scenario's).

    Make one with keywords (``RunSettings(variant="smc", noise=10.0)``), `from_scenario`,
    `from_config`, or from the command line (`prm_sync.cli`); change one with
    `dataclasses.replace` (checked again) or `build`. `prm_sync.simulate`, `simulate_many`,
    `prm_sync.run_plan.plan`, the sweep and the study take it.

    Parameters
    ----------
    scenario : str, optional
        A named set of settings (`prm_sync.scenarios.SCENARIOS`); its settings fill the fields
        left None when the run is planned (`resolved`).
    variant : {"smc", "high_gain", "high_frequency"}, optional
        The controller's robust term (AS-SMC, AS-High-Gain, AS-High-Frequency).
    duration : float, optional
        Length of the run (s); a whole number of periods.
    period : float, optional
        Control period (s), 1e-4 (10 kHz) by default.
    noise : float, optional
        Disturbance amplitude, >= 0 (N, N m, N m; N on the actuators with
        ``disturbance_space="joint"``).
    seed : int, optional
        Seed of the disturbance and sensor-noise generators.
    log_every : int, optional
        Log one sample every this many periods; default: one per millisecond.
    theta_hat0 : array_like, shape (n_theta,), optional
        Initial parameter estimate; default ``theta_hat_scale`` x the plant's theta.
    theta_hat_scale : float, optional
        The default initial estimate's factor; default ``simulation.theta_hat_scale``.
    X0 : array_like, shape (n_x,), optional
        Initial pose (m, rad, rad); default X_d(0) + ``initial_offset``.
    initial_offset : array_like, shape (n_x,), optional
        Offset of the default X0 from X_d(0); default ``simulation.initial_offset``.
    Xdot0 : array_like, shape (n_x,), optional
        Initial velocity (m/s, rad/s, rad/s); default at rest.
    force_max : float, optional
        A run stops when some abs(tau_a) exceeds this (N; the same for every actuator);
        default the configuration's per-actuator ``limits.force_limits``.
    trajectory : dict, Trajectory, str or Path, optional
        The desired motion: a `prm_sync.config.Trajectory`, a TOML file with a
        ``[trajectory]`` table (e.g. ``examples/excitation.toml``), or a dict of keys
        (offset, amplitude, omega, terms) overriding the configured trajectory.
    disturbance_space : {"task", "joint"}, optional
        Where the disturbance acts: "task" (tau_d, the paper's eq. 30) or "joint" (added to
        tau_a, one component per actuator).
    disturbance_hold : float, optional
        How long a draw is held (s, a whole number of periods; 0: one period).
    sensor_noise_X, sensor_noise_Xdot : float or array_like, shape (n_x,), optional
        Standard deviations of the Gaussian noise on the X and Xdot the controller sees
        (n_x values, or one for all; in the task coordinates' units and their rates: for the
        2RPU-2SPR m, rad and m/s, rad/s).
    disturbance : array_like, optional
        A given disturbance, replayed instead of the draws: one row per period, shape
        (n_steps, n_x) for ``disturbance_space="task"`` (tau_d, with F_X = J0^T tau_a -
        tau_d) or (n_steps, n_q) for "joint" (d, added to tau_a); or, with a
        ``disturbance_hold`` of h > 1 periods, one row per draw, shape (ceil(n_steps / h),
        width), each held h periods. ``noise`` does not scale it; the sensor noise is drawn
        as without it. `prm_sync.closed_loop.Scenario.disturbance` gives a run's draws.
    P, Q, K, Lambda : array_like, shape (n_x,), optional
        The controller's diagonal gains (`prm_sync.simulation.controller_params`).
    rho, delta, s_min, sigma : float, optional
        The robust term's gain, AS-High-Gain's delta, AS-SMC's s_min, the adaptive law's
        leakage (1/s).
    Gamma : array_like, optional
        The adaptation gain: 4 values (per body: m, Ixx, Iyy, Izz), n_theta, or n_base.
    epsddot : {"backward_difference", "zero"}, optional
        How the controller estimates the second derivative of eps.
    parameters : {"standard", "base"}, optional
        Which parameters the adaptive law estimates.
    smc_norm : {"euclidean", "componentwise"}, optional
        AS-SMC's robust term: ``rho S / |S|`` or ``rho sign(S_i)``.
    actuator_parameters : {"adapt", "fixed", "none"}, optional
        A robot with actuator models: their parameters (and the passive joints') adapt, are
        held at the initial estimate, or are left out (initial estimate 0, no adaptation).
    distribution : {"pseudo-inverse", "limits"}, optional
        How the controller maps its task force u to actuator efforts: the minimum-norm
        pseudo-inverse (the default), or the efforts within ``force_min`` .. the run's
        ``force_max`` nearest ``preload`` (`prm_sync.distribute`; an infeasible period stops
        the run with ``ERR_INFEASIBLE``).
    preload : float or array_like, shape (n_q,), optional
        With ``distribution="limits"``: the efforts the norm is measured from (default 0).
    force_min : float or array_like, shape (n_q,), optional
        With ``distribution="limits"``: the lower limits (default -force_max).

    Raises
    ------
    ModelError, prm_sync.config.errors.SettingError
        For a value outside its bound or choices, or both of a pair (theta_hat0 and
        theta_hat_scale; X0 and initial_offset); the message names the field.

    Examples
    --------
    >>> import dataclasses
    >>> from prm_sync import simulate
    >>> from prm_sync.run_settings import RunSettings
    >>> s = RunSettings(variant="high_frequency", noise=10.0, duration=0.05)
    >>> simulate(settings=dataclasses.replace(s, seed=3)).seed
    3
    >>> RunSettings(noise=-1.0)
    Traceback (most recent call last):
    ...
    prm_sync.config.errors.SettingError: noise: must not be negative, got -1.0
    """

    scenario: str | None = _field(
        "a named set of settings (default: the configuration as it is); the options below "
        "apply over it", choices=tuple(SCENARIOS), option="--scenario", kind="choice")
    variant: str | None = _field("the controller's robust term", choices=VARIANTS)
    duration: float | None = _field("seconds (default: config)", bound="duration",
                                    option="--duration", kind="number")
    period: float | None = _field("control period (s)", bound="period")
    noise: float | None = _field("disturbance amplitude (default: config)", bound="noise",
                                 option="--noise", kind="number")
    seed: int | None = _field("disturbance seed (default: config)", bound="seed",
                              option="--seed", kind="integer")
    log_every: int | None = _field(
        "log one sample every N control periods (default: 1 ms); for long runs, e.g. 1001",
        bound="log_every", option="--log-every", kind="periods", metavar="N",
        commands="simulate")
    theta_hat0: Any = _field(
        "initial estimate of the adaptive law: theta of an .npz written by identify --save",
        option="--theta-hat0", kind="path", commands="simulate")
    theta_hat_scale: float | None = _field(
        "initial estimate theta_hat(0) = scale x the plant's theta (with actuator_parameters "
        "= none, 0 for the actuators' and joints' entries)", bound="theta_hat_scale",
        option="--theta-hat-scale", kind="number")
    X0: Any = _field("initial pose (n_x values, in the task coordinates' units)")
    initial_offset: Any = _field("offset of the default X0 from X_d(0)")
    Xdot0: Any = _field("initial velocity")
    force_max: float | None = _field("largest abs(tau_a) before the run stops (N; N m for a "
                                     "rotary actuator)", bound="force_max")
    trajectory: Any = _field("a trajectory file, e.g. examples/excitation.toml",
                             option="--trajectory", kind="path", commands="simulate")
    disturbance_space: str | None = _field(
        "task: tau_d in the task space (eq. 30); joint: d added to the actuator forces, one "
        "per actuator (default: config)", choices=DISTURBANCE_SPACES, option="--disturbance-space",
        kind="choice")
    disturbance_hold: float | None = _field(
        "hold each disturbance draw this long (a whole number of periods; 0: redrawn every "
        "period, the default)", bound="disturbance_hold", option="--disturbance-hold",
        kind="number", metavar="SECONDS")
    sensor_noise_X: Any = _field(
        "std of Gaussian noise on the X the controller sees, in the task coordinates' units "
        "(the 2RPU-2SPR: m, rad): one value, or one per task coordinate",
        option="--sensor-noise-X", kind="numbers", metavar="STD")
    sensor_noise_Xdot: Any = _field(
        "std of Gaussian noise on the Xdot it sees, in the coordinates' rates (the 2RPU-2SPR: "
        "m/s, rad/s): one value, or one per task coordinate",
        option="--sensor-noise-Xdot", kind="numbers", metavar="STD")
    disturbance: Any = _field(
        "a given disturbance, one row per period (or per draw of the hold), replayed")
    P: Any = _field("diagonal gain P", controller=True)
    Q: Any = _field("diagonal gain Q (1/s)", controller=True)
    K: Any = _field("diagonal gain K", controller=True)
    Lambda: Any = _field("diagonal gain Lambda (1/s)", controller=True)
    rho: float | None = _field("the robust term's gain", bound="rho", controller=True)
    delta: float | None = _field("AS-High-Gain's delta", bound="delta", controller=True)
    s_min: float | None = _field("AS-SMC's s_min", bound="smc_s_min", controller=True)
    Gamma: Any = _field("adaptation gain: 4 values [m, Ixx, Iyy, Izz] (for every body), n_theta "
                        "(one per inertial parameter) or, with parameters = base, n_base (the "
                        "2RPU-2SPR: 4, 36 or 18)", controller=True,
                        option="--gamma", kind="numbers")
    sigma: float | None = _field("leakage of the adaptive law (1/s): theta_hat_dot = Gamma "
                                 "Y^T S - sigma (theta_hat - theta_hat(0)); 0: the paper's law",
                                 bound="sigma", controller=True, option="--sigma",
                                 kind="number")
    epsddot: str | None = _field("the estimate of eps's second derivative", choices=EPSDDOT,
                                 controller=True)
    parameters: str | None = _field("the parameters the law adapts", choices=PARAMETER_SETS,
                                    controller=True)
    smc_norm: str | None = _field(
        "AS-SMC's robust term: rho S/|S| (euclidean) or rho sign(S_i) (componentwise)",
        choices=SMC_NORMS, controller=True, option="--smc-norm", kind="choice")
    actuator_parameters: str | None = _field(
        "the actuators' and passive joints' parameters (friction, rotor inertia): adapted, "
        "held at the initial estimate (fixed) or left out of the controller's model (none)",
        choices=theta_layout.ACTUATOR_MODES, controller=True,
        option="--actuator-parameters", kind="choice")
    distribution: str | None = _field(
        "how the task force u becomes actuator efforts: pseudo-inverse (minimum norm) or "
        "limits (within force_min..force_max, nearest the preload; docs/redundancy.md); "
        "default: config (robot.toml: pseudo-inverse)", choices=DISTRIBUTIONS, controller=True,
        option="--distribution", kind="choice")
    preload: Any = _field(
        "with distribution = limits: the efforts (N, N m; one value, or one per actuator) the "
        "weighted norm is measured from; its null-space part is an internal force (default: "
        "config, else 0)",
        controller=True, option="--preload", kind="numbers", metavar="EFFORT")
    force_min: Any = _field(
        "with distribution = limits: the lower limit of the efforts (one value, or one per "
        "actuator); > 0 keeps an actuator loaded (default: config, else -force_max)",
        controller=True,
        option="--force-min", kind="numbers", metavar="EFFORT")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            m = f.metadata
            if m["bound"] is not None:
                object.__setattr__(self, f.name, check_setting(f.name, value, m["bound"]))
            elif m["choices"] and (not isinstance(value, str) or value not in m["choices"]):
                raise ModelError(f"{f.name}: expected one of {', '.join(m['choices'])}, "
                                 f"got {value!r}")
        for first, second in PAIRS:
            if getattr(self, first) is not None and getattr(self, second) is not None:
                raise ModelError(f"{second}: give {first} or {second}, not both")

    @classmethod
    def build(cls, settings: RunSettings | None = None, **overrides: Any) -> RunSettings:
        """Settings from others (or the defaults) with some fields replaced, checked by name.

        Parameters
        ----------
        settings : RunSettings, optional
            The settings to start from; None: every field None.
        **overrides
            Fields of RunSettings.

        Returns
        -------
        RunSettings

        Raises
        ------
        ModelError
            For a keyword that is not a field (the message names it), or a bad value.

        Examples
        --------
        >>> from prm_sync.run_settings import RunSettings
        >>> RunSettings.build(RunSettings(noise=5.0), seed=2).seed
        2
        >>> try:
        ...     RunSettings.build(kappa=1.0)
        ... except ValueError as exc:
        ...     print(str(exc)[:45])
        unknown controller setting(s): ['kappa']; a r
        """
        if settings is not None and not isinstance(settings, RunSettings):
            raise ModelError(f"settings: expected a RunSettings, got {type(settings).__name__}")
        unknown = sorted(set(overrides) - set(FIELDS))
        if unknown:
            raise ModelError(f"unknown controller setting(s): {unknown}; a run's settings are "
                             f"the fields of RunSettings: {', '.join(FIELDS)}")
        if settings is None:
            return cls(**overrides)
        return dataclasses.replace(settings, **overrides) if overrides else settings

    @classmethod
    def from_scenario(cls, name: str, **overrides: Any) -> RunSettings:
        """The settings of a named scenario, with some fields given over it.

        Parameters
        ----------
        name : str
            A key of `prm_sync.scenarios.SCENARIOS`.
        **overrides
            Fields of RunSettings (they win over the scenario's).

        Returns
        -------
        RunSettings
            The scenario's settings filled in (`resolved`).

        Examples
        --------
        >>> from prm_sync.run_settings import RunSettings
        >>> s = RunSettings.from_scenario("paper-estimates", noise=10.0)
        >>> s.theta_hat_scale, s.Gamma, s.noise
        (1.0, [0.1, 0.001, 0.001, 0.001], 10.0)
        """
        return cls.build(scenario=name, **overrides).resolved()

    @classmethod
    def from_config(cls, cfg: RobotConfig, **overrides: Any) -> RunSettings:
        """The settings a configuration gives a run, every one explicit.

        Parameters
        ----------
        cfg : prm_sync.config.RobotConfig
            The configuration (``model.config``).
        **overrides
            Fields of RunSettings given over it.

        Returns
        -------
        RunSettings
            Its simulation, limits and controller sections (X0, Xdot0, theta_hat0 and
            log_every left None: they follow from the trajectory, the plant and the period).

        Examples
        --------
        >>> from prm_sync import Model, simulate
        >>> from prm_sync.run_settings import RunSettings
        >>> model = Model()
        >>> s = RunSettings.from_config(model.config, duration=0.05)
        >>> s.variant, s.period, s.noise
        ('smc', 0.0001, 5.0)
        >>> a, b = simulate(model, s), simulate(model, duration=0.05)
        >>> bool((a.e == b.e).all())
        True
        """
        sim, c = cfg.simulation, cfg.controller
        values: dict[str, Any] = dict(
            variant=c.variant, duration=sim.duration, period=sim.period, noise=sim.noise,
            seed=sim.seed,
            theta_hat_scale=sim.theta_hat_scale, initial_offset=sim.initial_offset,
            # per-actuator limits differ: None takes them from the configuration
            force_max=(cfg.limits.force_limits[0]
                       if len(set(cfg.limits.force_limits)) == 1 else None),
            trajectory=cfg.trajectory,
            disturbance_space=sim.disturbance_space, disturbance_hold=sim.disturbance_hold,
            sensor_noise_X=sim.sensor_noise_X, sensor_noise_Xdot=sim.sensor_noise_Xdot,
            P=c.P, Q=c.Q, K=c.K, Lambda=c.Lambda, rho=c.rho, delta=c.delta, s_min=c.smc_s_min,
            Gamma=c.Gamma, sigma=c.sigma, epsddot=c.epsddot, parameters=c.parameters,
            smc_norm=c.smc_norm, actuator_parameters=c.actuator_parameters,
            distribution=c.distribution, preload=c.preload, force_min=c.force_min)
        if overrides.get("distribution") == "pseudo-inverse":  # the limits go with "limits"
            values.update(preload=None, force_min=None)
        for pair in PAIRS:  # a pair given over it replaces the configuration's
            if any(k in overrides for k in pair):
                for k in pair:
                    values.pop(k, None)
        values.update(overrides)
        return cls.build(**values)

    @classmethod
    def from_args(cls, args: Any, **overrides: Any) -> RunSettings:
        """The settings the options of a run command give (`prm_sync.cli`).

        Parameters
        ----------
        args : argparse.Namespace
            The parsed arguments: an attribute per field with an option (`CLI_FIELDS`),
            None when not given.
        **overrides
            Fields given over them (e.g. theta_hat0, loaded from the file of --theta-hat0).

        Returns
        -------
        RunSettings

        Examples
        --------
        >>> from prm_sync.cli import build_parser
        >>> from prm_sync.run_settings import RunSettings
        >>> args = build_parser().parse_args(["simulate", "--noise", "10", "--gamma", "1", "0.1",
        ...                                   "0.1", "0.1"])
        >>> RunSettings.from_args(args).given()
        {'noise': 10.0, 'Gamma': [1.0, 0.1, 0.1, 0.1]}
        """
        values = {f.name: v for f in CLI_FIELDS if (v := getattr(args, f.name, None)) is not None}
        values.update(overrides)
        return cls.build(**values)

    def resolved(self) -> RunSettings:
        """These settings with their scenario's filling the fields left None.

        Of a pair (theta_hat0 / theta_hat_scale, X0 / initial_offset), a field given here
        drops the scenario's value of the other.

        Returns
        -------
        RunSettings

        Raises
        ------
        ModelError
            If the scenario names a setting that is not a field.

        Examples
        --------
        >>> from prm_sync.run_settings import RunSettings
        >>> s = RunSettings(scenario="paper-estimates", theta_hat0=[1.0] * 36).resolved()
        >>> s.theta_hat_scale, s.Gamma
        (None, [0.1, 0.001, 0.001, 0.001])
        """
        preset = scenario_settings(self.scenario)
        for pair in PAIRS:
            if any(getattr(self, k) is not None for k in pair):  # given here: the pair's own
                for k in pair:
                    preset.pop(k, None)
        unknown = sorted(set(preset) - set(FIELDS))
        if unknown:
            raise ModelError(f"scenario {self.scenario}: unknown setting(s) {unknown}")
        changes = {k: v for k, v in preset.items() if getattr(self, k) is None}
        return dataclasses.replace(self, **changes) if changes else self

    def given(self) -> dict[str, Any]:
        """The fields that are not None, by name (in field order).

        Returns
        -------
        dict

        Examples
        --------
        >>> from prm_sync.run_settings import RunSettings
        >>> RunSettings(seed=1, rho=20.0).given()
        {'seed': 1, 'rho': 20.0}
        """
        return {k: v for k in FIELDS if (v := getattr(self, k)) is not None}

    def controller_overrides(self) -> dict[str, Any]:
        """The controller settings given (keywords of `controller_params`).

        Returns
        -------
        dict

        Examples
        --------
        >>> from prm_sync.run_settings import RunSettings
        >>> RunSettings(seed=1, rho=20.0).controller_overrides()
        {'rho': 20.0}
        """
        return {k: v for k in CONTROLLER_FIELDS if (v := getattr(self, k)) is not None}


#: Every field of RunSettings, in order.
FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(RunSettings))
#: The fields that are controller settings (`controller_params`).
CONTROLLER_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(RunSettings) if f.metadata["controller"])
#: The fields the run commands of the command line take (their metadata: option, kind, ...).
CLI_FIELDS: tuple[dataclasses.Field[Any], ...] = tuple(
    f for f in dataclasses.fields(RunSettings) if f.metadata["option"] is not None)

