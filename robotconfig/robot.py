"""A robot configuration (`RobotConfig`) and the functions that make one: `load` (a file),
`from_dict` (parsed data), `for_description` (a robot description, for code generation).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from prm_sync import theta_layout

from .description import DescriptionFacts, description_facts
from .gains import (
    DISTRIBUTIONS,
    EPSDDOT_MODES,
    PARAMETER_SETS,
    SMC_NORMS,
    VARIANTS,
    ControllerGains,
)
from .geometry import BODY_NAMES, N_TASK, N_THETA, TASK_COORDINATES, Body, Geometry
from .limits import FORCE_MAX_DEFAULT, Limits
from .reader import Reader, read_toml
from .scenario import DISTURBANCE_SPACES, Simulation, hold_problem
from .settings import BOUNDS, ConfigError
from .trajectory import Trajectory, read_trajectory

#: Actuated limbs of the built-in 2RPU-2SPR (the platform, then two bodies per limb).
N_LIMBS = (len(BODY_NAMES) - 1) // 2

DEFAULT_CONFIG = Path(__file__).with_name("robot.toml")


@dataclass(frozen=True)
class RobotConfig:
    """A robot configuration: what a TOML file like ``robotconfig/robot.toml`` holds.

    Make one with `load` (a file) or `from_dict` (parsed data); it is frozen, so change it
    with ``dataclasses.replace``.

    Parameters
    ----------
    geometry : Geometry or None
        Dimensions and gravity (None when the mechanism is a description's).
    platform, lower, upper : Body or None
        The platform, and the lower and upper sublimb (the same for the four limbs); None
        when the mechanism is a description's.
    limits : Limits
        Validity limits.
    controller : ControllerGains
        Controller settings.
    simulation : Simulation
        The scenario.
    trajectory : Trajectory
        The desired motion.
    source : str, optional
        Where it was read from (for messages).

    Examples
    --------
    >>> import dataclasses
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> heavier = dataclasses.replace(cfg, platform=config.Body(20.0, cfg.platform.inertia))
    >>> float(heavier.theta()[0]), heavier.geometry_hash() == cfg.geometry_hash()
    (20.0, True)
    """

    geometry: Geometry | None  # None when the mechanism is a description's (`description`)
    platform: Body | None
    lower: Body | None
    upper: Body | None
    limits: Limits
    controller: ControllerGains
    simulation: Simulation
    trajectory: Trajectory
    source: str = "<defaults>"
    #: Optional robot description (codegen.description) of the mechanism: the file given by
    #: the top-level key `description`, resolved against the configuration's folder. None:
    #: the 2RPU-2SPR of [geometry] and [bodies] (prm_sync.codegen.description.from_config).
    description: str | None = None
    #: The sizes and names of the description's robot (None: the 2RPU-2SPR of [geometry]).
    facts: DescriptionFacts | None = None

    @property
    def task_coordinates(self) -> tuple[str, ...]:
        """Names of the task coordinates (the description's, or z, alpha, beta)."""
        return self.facts.coordinates if self.facts is not None else TASK_COORDINATES

    @property
    def n_task(self) -> int:
        """Number of task coordinates."""
        return len(self.task_coordinates)

    @property
    def n_theta(self) -> int:
        """Number of inertial parameters of the robot."""
        return self.facts.n_theta if self.facts is not None else N_THETA

    def bodies(self) -> tuple[Body, ...]:
        """The nine bodies in the order of `BODY_NAMES`.

        Returns
        -------
        tuple of Body
            platform, lower, upper, lower, upper, ... (four limbs).

        Raises
        ------
        ConfigError
            For a configuration that names a description (its bodies are the description's).

        Examples
        --------
        >>> from prm_sync import config
        >>> len(config.load().bodies())
        9
        """
        if self.facts is not None:
            raise ConfigError(f"{self.source}: the bodies are those of its description "
                              f"{self.description}")
        if self.platform is None or self.lower is None or self.upper is None:
            raise ConfigError(f"{self.source}: no [bodies]")
        return (self.platform,) + (self.lower, self.upper) * 4

    def theta(self) -> NDArray[np.float64]:
        """The true inertial parameters Theta, in the order of `THETA_NAMES`.

        Returns
        -------
        ndarray, shape (36,)
            Per body [m, Ixx, Iyy, Izz] (kg, kg m^2).

        Raises
        ------
        ConfigError
            For a configuration that names a description: its parameters are in the
            description, and ``Model(config).theta`` has them.

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().theta()[:4]
        array([12.75 ,  0.077,  0.107,  0.183])
        """
        if self.facts is not None:
            raise ConfigError(f"{self.source}: the inertial parameters are in its description "
                              f"{self.description}; Model(config).theta has them")
        return np.array([v for b in self.bodies() for v in (b.mass, *b.inertia)], dtype=float)

    def geometry_hash(self) -> str:
        """The digest of everything the generated C bakes in (geometry and gravity; for a
        configuration naming a description, the description file's, which holds the inertial
        parameters too).

        `prm_sync.Model` finds the compiled model of a configuration by this hash.

        Returns
        -------
        str
            16 hexadecimal digits.

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().geometry_hash()
        '5d4a052a3338a870'
        """
        if self.facts is not None:
            return self.facts.digest
        g = self.geometry
        assert g is not None
        text = repr((g.r_a, g.r_b, g.e1, g.e2, g.gravity))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def model_hash(self) -> str:
        """The digest of the geometry and the inertial parameters (the dynamic model).

        Returns
        -------
        str
            16 hexadecimal digits.

        Examples
        --------
        >>> from prm_sync import config
        >>> len(config.load().model_hash())
        16
        """
        if self.facts is not None:
            return self.facts.digest
        text = repr((self.geometry_hash(), tuple(self.theta())))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _body(r: Reader, name: str) -> Body:
    key = f"bodies.{name}"
    mass = r.setting("mass", f"{key}.mass")
    inertia = r.setting("inertia", f"{key}.inertia")
    a, b, c = inertia
    # Principal inertias of a real body satisfy the triangle inequality.
    if a + b < c or b + c < a or a + c < b:
        raise r.fail(f"{key}.inertia", list(inertia),
                     "principal inertias violate the triangle inequality")
    return Body(mass, inertia)


def _distribution(r: Reader, force_limits: tuple[float, ...]) -> tuple[
        str, tuple[float, ...] | None, tuple[float, ...] | None]:
    """[controller] distribution, preload and force_min (optional; one value or one per
    actuator), the last two only with distribution = "limits"; force_min <= force_limits."""
    n_q = len(force_limits)
    mode = (r.choice("controller.distribution", DISTRIBUTIONS)
            if r.has("controller.distribution") else DISTRIBUTIONS[0])
    values: list[tuple[float, ...] | None] = []
    for name in ("preload", "force_min"):
        if not r.has(f"controller.{name}"):
            values.append(None)
            continue
        v = r.setting(name, sizes=(1, n_q))
        if mode != "limits":
            raise r.fail(f"controller.{name}", list(v), "has no effect with distribution = "
                         f"{mode!r} (give distribution = \"limits\")")
        values.append(v * n_q if len(v) == 1 else v)
    if values[1] is not None and any(lo > hi for lo, hi in zip(values[1], force_limits)):
        raise r.fail("controller.force_min", list(values[1]), "must not exceed the force "
                     f"limits {list(force_limits)}")
    return mode, values[0], values[1]


def _force_limits(r: Reader, n_q: int, facts: DescriptionFacts | None) -> tuple[float, ...]:
    """The actuators' force limits: [limits] force_max, one number for all or a list of one
    per actuator (optional: older configurations lack it), else the description's limbs'."""
    if facts is not None and facts.force_limits is not None:
        return facts.force_limits  # (description_facts refused a [limits] force_max beside)
    if not r.has("limits.force_max"):
        return (FORCE_MAX_DEFAULT,) * n_q
    if isinstance(r.raw("limits.force_max"), list):
        return tuple(r.setting("force_max", kind="vector", sizes=(n_q,)))
    return (r.setting("force_max"),) * n_q


def from_dict(data: dict[str, Any], source: str = "<dict>") -> RobotConfig:
    """Build and validate a RobotConfig from parsed TOML data.

    Parameters
    ----------
    data : dict
        The parsed TOML (as `load_dict` returns it).
    source : str, optional
        Its name, for messages.

    Returns
    -------
    RobotConfig

    Raises
    ------
    ConfigError
        For a missing, unknown (with a suggestion) or invalid key; the message names the
        source, the key and the value.

    Examples
    --------
    >>> from prm_sync import config
    >>> data = config.load_dict()
    >>> data["geometry"]["r_a"] = 0.21                  # another robot's dimensions
    >>> cfg = config.from_dict(data, "my_robot.toml")
    >>> cfg.geometry.r_a, cfg.source
    (0.21, 'my_robot.toml')
    """
    r = Reader(data, source)
    description, facts = description_facts(r, source)
    geometry = None
    if facts is None:
        geometry = Geometry(
            r_a=r.setting("r_a"), r_b=r.setting("r_b"), e1=r.setting("e1"), e2=r.setting("e2"),
            gravity=r.setting("gravity"),
        )
        if geometry.r_a >= geometry.r_b:
            raise r.fail("geometry.r_a", geometry.r_a,
                         f"must be smaller than geometry.r_b = {geometry.r_b}")
    n_task = len(facts.coordinates) if facts is not None else N_TASK
    n_theta = facts.n_theta if facts is not None else N_THETA
    n_q = facts.n_limbs if facts is not None else N_LIMBS
    if facts is None:
        stroke = r.setting("stroke")
        if stroke[0] >= stroke[1]:
            raise r.fail("limits.stroke", list(stroke), "expected [min, max] with min < max")
        strokes = (stroke,) * n_q
    else:
        strokes = facts.strokes
    limits = Limits(
        alpha_max=r.setting("alpha_max") if facts is None else None,
        cond_max=r.setting("cond_max") if facts is None else facts.cond_max,
        strokes=strokes,
        fk_tolerance=r.setting("fk_tolerance"),
        fk_residual_max=r.setting("fk_residual_max"),
        fk_max_iterations=r.setting("fk_max_iterations"),
        force_limits=_force_limits(r, n_q, facts),
        units=facts.actuator_units if facts is not None else (),
        singularity_min=(r.setting("singularity_min") if r.has("limits.singularity_min")
                         else 0.0),
    )
    if limits.alpha_max is not None and limits.alpha_max >= math.pi / 2:
        raise r.fail("limits.alpha_max", limits.alpha_max, "must be below pi/2")

    parameters = (r.choice("controller.parameters", PARAMETER_SETS)
                  if r.has("controller.parameters") else "standard")
    # With parameters = "base", Gamma may also give one value per base parameter; how many
    # there are is a result of code generation, checked when a Controller is made.
    raw_gamma = r.raw("controller.Gamma")
    sizes: tuple[int, ...] = (4, n_theta)
    if parameters == "base" and isinstance(raw_gamma, list) and 0 < len(raw_gamma) < n_theta:
        sizes = (len(raw_gamma),)
    gamma = r.setting("Gamma", sizes=sizes)
    kinds = facts.kinds if facts is not None else tuple(
        k for _, k in theta_layout.PRINCIPAL) * len(BODY_NAMES)
    mode = (r.choice("controller.actuator_parameters", theta_layout.ACTUATOR_MODES)
            if r.has("controller.actuator_parameters") else "adapt")
    gamma_act = (r.setting("Gamma_actuator", sizes=(len(theta_layout.ACTUATOR),))
                 if r.has("controller.Gamma_actuator") else None)
    gamma_damp = (r.setting("Gamma_damping", sizes=(len(theta_layout.DAMPING),))
                  if r.has("controller.Gamma_damping") else None)
    for key, given, kind, what in (
            ("Gamma_actuator", gamma_act, "actuator_inertia", "no actuator models"),
            ("Gamma_damping", gamma_damp, "damping", "no passive-joint damping")):
        if given is not None and kind not in kinds:
            raise r.fail(f"controller.{key}", list(given), f"the robot has no such parameters "
                         f"(its description gives {what})")
        if given is not None and mode != "adapt":
            raise r.fail(f"controller.{key}", list(given), f"has no effect with "
                         f"actuator_parameters = {mode!r} (those parameters do not adapt)")
    if mode != "adapt" and all(k in theta_layout.BODY_KINDS for k in kinds):
        raise r.fail("controller.actuator_parameters", mode, "the robot has no actuator or "
                     "passive-joint parameters (its description gives no actuator models or "
                     "joint damping): only \"adapt\" applies")
    # Stored for "adapt": the mode's zeros are the controller's (a run may change the mode).
    if len(gamma) != len(kinds):
        gamma = theta_layout.expand_gamma(
            gamma, kinds, (facts.ratios or ()) if facts is not None else (),
            actuator=gamma_act, damping=gamma_damp)
    distribution, preload, force_min = _distribution(r, limits.force_limits)
    controller = ControllerGains(
        variant=r.choice("controller.variant", VARIANTS),
        P=r.setting("P", sizes=(n_task,)), Q=r.setting("Q", sizes=(n_task,)),
        K=r.setting("K", sizes=(n_task,)), Lambda=r.setting("Lambda", sizes=(n_task,)),
        rho=r.setting("rho"),
        delta=r.setting("delta"),
        Gamma=gamma,
        epsddot=r.choice("controller.epsddot", EPSDDOT_MODES),
        smc_s_min=r.setting("smc_s_min"),
        parameters=parameters,
        # Optional (older configurations lack it): the leakage of the adaptive law.
        sigma=r.setting("sigma") if r.has("controller.sigma") else ControllerGains.sigma,
        smc_norm=(r.choice("controller.smc_norm", SMC_NORMS) if r.has("controller.smc_norm")
                  else "euclidean"),
        actuator_parameters=mode, Gamma_actuator=gamma_act, Gamma_damping=gamma_damp,
        distribution=distribution, preload=preload, force_min=force_min,
    )
    simulation = Simulation(
        duration=r.setting("duration"),
        period=r.setting("period"),
        noise=r.setting("noise"),
        seed=r.setting("seed"),
        initial_offset=r.setting("initial_offset", sizes=(n_task,)),
        theta_hat_scale=r.setting("theta_hat_scale"),
        # Optional (older configurations lack them): the open choices, at today's defaults.
        disturbance_space=(r.choice("simulation.disturbance_space", DISTURBANCE_SPACES)
                           if r.has("simulation.disturbance_space") else "task"),
        disturbance_hold=(r.setting("disturbance_hold")
                          if r.has("simulation.disturbance_hold") else 0.0),
        sensor_noise_X=(r.setting("sensor_noise_X", sizes=(n_task,))
                        if r.has("simulation.sensor_noise_X") else (0.0,) * n_task),
        sensor_noise_Xdot=(r.setting("sensor_noise_Xdot", sizes=(n_task,))
                           if r.has("simulation.sensor_noise_Xdot") else (0.0,) * n_task),
    )
    if simulation.period > simulation.duration:
        raise r.fail("simulation.period", simulation.period,
                     f"must not exceed simulation.duration = {simulation.duration}")
    steps = simulation.duration / simulation.period
    if BOUNDS["steps"].problem(round(steps)):  # a run that would not end (period 1e-12 s)
        raise r.fail("simulation.period", simulation.period,
                     f"simulation.duration = {simulation.duration} s would be {steps:.3g} "
                     f"periods, more than the {BOUNDS['steps'].upper:.0f} a run may have")
    if abs(steps - round(steps)) > 1e-6:  # a fraction of a period would be dropped silently
        raise r.fail("simulation.duration", simulation.duration,
                     f"must be a whole number of periods of simulation.period = "
                     f"{simulation.period} s ({steps:.6g} periods)")
    if controller.sigma * simulation.period > 1:
        raise r.fail("controller.sigma", controller.sigma,
                     f"sigma * simulation.period must not exceed 1 (the leakage step would "
                     f"overshoot), here {controller.sigma * simulation.period:g}")
    why = hold_problem(simulation.disturbance_hold, simulation.period)
    if why:
        raise r.fail("simulation.disturbance_hold", simulation.disturbance_hold, why)
    trajectory = read_trajectory(r, n_task, facts.coordinates if facts else TASK_COORDINATES)
    bodies: dict[str, Body | None] = (
        {name: _body(r, name) for name in ("platform", "lower", "upper")} if facts is None
        else dict.fromkeys(("platform", "lower", "upper")))
    r.reject_unknown()
    return RobotConfig(
        geometry=geometry,
        platform=bodies["platform"],
        lower=bodies["lower"],
        upper=bodies["upper"],
        limits=limits,
        controller=controller,
        simulation=simulation,
        trajectory=trajectory,
        source=source,
        description=description,
        facts=facts,
    )


def for_description(path: str | Path) -> RobotConfig:
    """A configuration naming a description, for code generation only.

    What `prm-sync generate --description` uses: the description at path with robot.toml's
    limits; its controller, scenario and trajectory are robot.toml's and are not used (nor
    valid for this robot: name the description from a configuration of its own to run it).

    Parameters
    ----------
    path : str or Path
        A robot description (TOML; docs/robots.md).

    Returns
    -------
    RobotConfig

    Raises
    ------
    ConfigError
        If there is no such file, or the description is not one the configuration accepts
        (e.g. a limb without a stroke).

    Examples
    --------
    >>> from prm_sync import config
    >>> try:
    ...     config.for_description("no_such_robot.toml")
    ... except config.ConfigError as exc:
    ...     print(exc)
    no_such_robot.toml: no such robot description
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such robot description")
    default = load()
    data = {"description": str(path.resolve())}
    _, facts = description_facts(Reader(data, str(path)), str(path))
    assert facts is not None
    return dataclasses.replace(
        default, geometry=None, platform=None, lower=None, upper=None,
        limits=dataclasses.replace(
            default.limits, alpha_max=None, strokes=facts.strokes, cond_max=facts.cond_max,
            force_limits=facts.force_limits or (default.limits.force_max,) * facts.n_limbs),
        source=str(path), description=str(path.resolve()), facts=facts)


def load(path: str | Path | None = None) -> RobotConfig:
    """Load and validate a TOML configuration.

    Parameters
    ----------
    path : str or Path, optional
        The file (a copy of ``robotconfig/robot.toml``); None: the paper's robot.

    Returns
    -------
    RobotConfig

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, or a value is missing or invalid.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.controller.variant, cfg.trajectory.offset
    ('smc', (0.75, 0.0, 0.0))
    """
    path = path if path is not None else DEFAULT_CONFIG
    data = read_toml(path, "configuration")
    if not data:
        raise ConfigError(f"{path}: the configuration is empty (copy robotconfig/robot.toml)")
    if "geometry" not in data and "description" not in data and (
            "limbs" in data or "pose" in data):
        # A description given where a configuration belongs: say so, not "missing [geometry]".
        raise ConfigError(f"{path}: this is a robot description; a configuration names it "
                          'with description = "..." (docs/robots.md)')
    return from_dict(data, str(path))


def load_dict(path: str | Path | None = None) -> dict[str, Any]:
    """The raw parsed TOML of a configuration file (for tools that edit it).

    Parameters
    ----------
    path : str or Path, optional
        The file; None: the paper's robot.

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        If the file cannot be read or is not TOML.

    Examples
    --------
    >>> from prm_sync import config
    >>> sorted(config.load_dict())[:3]
    ['bodies', 'controller', 'geometry']
    """
    return read_toml(path if path is not None else DEFAULT_CONFIG, "configuration")
