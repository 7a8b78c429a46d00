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
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync.names import problem as names_problem

from .settings import (
    BOUNDS,
    MAX_TRAJECTORY_TERMS,
    Bound,
    SettingError,
    finite_number,
    shown,
)

DEFAULT_CONFIG = Path(__file__).with_name("robot.toml")

#: Bodies in the order that fixes the parameter vector Theta (docs/model.md section 3).
BODY_NAMES = (
    "platform",
    "lower_1", "upper_1", "lower_2", "upper_2",
    "lower_3", "upper_3", "lower_4", "upper_4",
)
PARAMS_PER_BODY = ("m", "Ixx", "Iyy", "Izz")
#: Task coordinates of the mechanism (docs/model.md section 1).
TASK_COORDINATES = ("z", "alpha", "beta")
N_TASK = len(TASK_COORDINATES)
N_THETA = len(BODY_NAMES) * len(PARAMS_PER_BODY)
THETA_NAMES = tuple(f"{p}_{b}" for b in BODY_NAMES for p in PARAMS_PER_BODY)

VARIANTS = ("smc", "high_gain", "high_frequency")
EPSDDOT_MODES = ("backward_difference", "zero")
PARAMETER_SETS = ("standard", "base")
#: Where the disturbance acts: the task space (tau_d, eq. 30) or the four actuators (tau_a + d).
DISTURBANCE_SPACES = ("task", "joint")
#: AS-SMC's robust term: rho S/norm(S) (Euclidean norm) or rho sign(S_i) per component.
SMC_NORMS = ("euclidean", "componentwise")


class ConfigError(SettingError):
    """A configuration value is missing or invalid; the message names file, key and value.

    Examples
    --------
    >>> from prm_sync import config
    >>> data = config.load_dict()
    >>> data["geometry"]["r_a"] = -1.0
    >>> try:
    ...     config.from_dict(data, "my_robot.toml")
    ... except config.ConfigError as exc:
    ...     print(exc)
    my_robot.toml: [geometry.r_a] = -1.0: must be positive
    """


@dataclass(frozen=True)
class Body:
    """The inertial parameters of one rigid body.

    Parameters
    ----------
    mass : float
        Mass (kg).
    inertia : tuple of 3 floats
        Principal moments of inertia Ixx, Iyy, Izz at the centre of mass, in the body's own
        frame (kg m^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.platform
    Body(mass=12.75, inertia=(0.077, 0.107, 0.183))
    """

    mass: float
    inertia: tuple[float, float, float]  # principal Ixx, Iyy, Izz at the centre of mass


@dataclass(frozen=True)
class Geometry:
    """The robot's dimensions (docs/model.md section 2); compiled into the generated C.

    Parameters
    ----------
    r_a : float
        Radius of the circle of the platform joints (m).
    r_b : float
        Radius of the circle of the base joints (m).
    e1 : float
        Distance from a base joint to the centre of mass of its lower sublimb (m).
    e2 : float
        Distance from a platform joint to the centre of mass of its upper sublimb (m).
    gravity : tuple of 3 floats
        Gravitational acceleration in the fixed frame (m/s^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.geometry
    Geometry(r_a=0.2, r_b=0.339, e1=0.23, e2=0.22, gravity=(0.0, 0.0, -9.81))
    """

    r_a: float
    r_b: float
    e1: float
    e2: float
    gravity: tuple[float, float, float]


@dataclass(frozen=True)
class Limits:
    """Validity limits, checked by the C code on every call (the C ``prm_limits``).

    Parameters
    ----------
    alpha_max : float or None
        abs(alpha) must stay below this (rad, < pi/2); None for a robot of a description
        (its coordinate ranges bound it).
    cond_max : float
        Largest accepted condition estimate of J0^T J0 and of M.
    stroke : tuple of 2 floats
        Accepted limb lengths [min, max] (m).
    fk_tolerance : float
        Forward kinematics stops when its step norm is below this (m).
    fk_residual_max : float
        ... and succeeds only if norm(q(X) - q) is below this (m).
    fk_max_iterations : int
        Largest number of Gauss-Newton steps.
    force_max : float, optional
        A simulation stops when some abs(tau_a) exceeds this (N); inf: no limit.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.limits.alpha_max, cfg.limits.force_max
    (1.4, 100000.0)
    """

    alpha_max: float | None  # None for a robot of a description (its coordinate ranges bound it)
    cond_max: float
    stroke: tuple[float, float]  # actuator stroke: limb length range (m)
    fk_tolerance: float
    fk_residual_max: float
    fk_max_iterations: int
    force_max: float = 1e5  # |tau_a| above this stops a simulation (N); inf: no limit


@dataclass(frozen=True)
class ControllerGains:
    """The controller's settings (docs/model.md section 6).

    Parameters
    ----------
    variant : {"smc", "high_gain", "high_frequency"}
        The robust term: AS-SMC, AS-High-Gain, AS-High-Frequency.
    P, Q : tuple of 3 floats
        Synchronization gains (diagonal; Q in 1/s).
    K : tuple of 3 floats
        Feedback gain on S (diagonal; N s/m, N m s/rad).
    Lambda : tuple of 3 floats
        Sliding-surface gain (diagonal; 1/s).
    rho : float
        Robust gain (N, N m).
    delta : float
        Boundary term of AS-High-Gain and AS-High-Frequency.
    Gamma : tuple of floats
        Adaptation gain (diagonal), 36 values in the order of `THETA_NAMES`.
    epsddot : {"backward_difference", "zero"}
        How the second derivative of eps is estimated.
    smc_s_min : float
        Guard of the AS-SMC switching term at S = 0.
    parameters : {"standard", "base"}, optional
        Adapt the 36 standard or the 18 base parameters.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.controller.variant, cfg.controller.K, len(cfg.controller.Gamma)
    ('smc', (600.0, 300.0, 300.0), 36)
    """

    variant: str
    P: tuple[float, float, float]
    Q: tuple[float, float, float]
    K: tuple[float, float, float]
    Lambda: tuple[float, float, float]
    rho: float
    delta: float
    Gamma: tuple[float, ...]  # 36 values, parameter order of THETA_NAMES
    epsddot: str
    smc_s_min: float
    parameters: str = "standard"  # adapt the 36 standard or the 18 base parameters
    #: Leakage of the adaptive law (1/s): theta_hat_dot = Gamma Y^T S - sigma (theta_hat -
    #: theta_hat(0)); 0 is the paper's law.
    sigma: float = 0.0
    smc_norm: str = "euclidean"   # AS-SMC: S/|S| ("euclidean") or sign(S_i) ("componentwise")


@dataclass(frozen=True)
class Simulation:
    """The simulated scenario (docs/model.md section 8); `prm_sync.simulate`'s defaults.

    Parameters
    ----------
    duration : float
        Length of a run (s).
    period : float
        Control period (s); the plant is integrated by RK4 over each period.
    noise : float
        Disturbance amplitude: tau_d ~ U[-noise, noise] per component (N, N m).
    seed : int
        Seed of the disturbance generator.
    initial_offset : tuple of 3 floats
        X(0) - X_d(0) (m, rad, rad).
    theta_hat_scale : float
        The initial estimate is this times the true parameters.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.simulation.duration, cfg.simulation.period
    (8.0, 0.0001)
    """

    duration: float
    period: float
    noise: float
    seed: int
    initial_offset: tuple[float, float, float]
    theta_hat_scale: float
    # The choices the paper leaves open (optional keys; these defaults are the paper's eq. 30
    # as read in docs/model.md: a task-space disturbance redrawn every period, exact sensors).
    disturbance_space: str = "task"       # "task" (tau_d) or "joint" (tau_a + d)
    disturbance_hold: float = 0.0         # s a draw is held; 0: one period
    sensor_noise_X: tuple[float, ...] = (0.0, 0.0, 0.0)     # std (m, rad), per coordinate
    sensor_noise_Xdot: tuple[float, ...] = (0.0, 0.0, 0.0)  # std (m/s, rad/s)


class TrajectorySample(NamedTuple):
    """What `Trajectory.evaluate` returns (a tuple: ``X_d, Xdot_d, Xddot_d = ...``).

    Attributes
    ----------
    X_d : ndarray
        Desired pose [z, alpha, beta] (m, rad, rad), shape (n, 3).
    Xdot_d : ndarray
        Its velocity (m/s, rad/s), shape (n, 3).
    Xddot_d : ndarray
        Its acceleration (m/s^2, rad/s^2), shape (n, 3).

    Examples
    --------
    >>> from prm_sync import config
    >>> config.load().trajectory.evaluate(0.0).X_d
    array([[0.75, 0.  , 0.  ]])
    """

    X_d: NDArray[np.float64]
    Xdot_d: NDArray[np.float64]
    Xddot_d: NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """X_d,j(t) = offset_j + sum_k s_jk sin(w_jk t) + c_jk cos(w_jk t), j = z, alpha, beta.

    In TOML either ``amplitude`` and ``omega`` (one sine per coordinate, the paper's form) or
    ``terms``: per coordinate a list of [s, c, w] (e.g. a designed excitation trajectory).

    Parameters
    ----------
    offset : tuple of 3 floats
        The constant part (m, rad, rad).
    terms : tuple of 3 tuples of (s, c, w)
        Per coordinate, the sine amplitude, cosine amplitude and angular frequency (rad/s)
        of each term.

    Examples
    --------
    >>> from prm_sync import config
    >>> tr = config.trajectory_from_dict({"offset": [0.75, 0, 0], "amplitude": [0.01, 0, 0],
    ...                                   "omega": [1.0, 1.0, 1.0]})
    >>> tr.amplitude, tr.terms[0]
    ((0.01, 0.0, 0.0), ((0.01, 0.0, 1.0),))
    """

    offset: tuple[float, float, float]
    terms: tuple[tuple[tuple[float, float, float], ...], ...]  # 3 lists of (s, c, w)

    @property
    def amplitude(self) -> tuple[float, ...]:
        """The sine amplitude per coordinate (AttributeError unless one sine term each)."""
        return tuple(self._single_sine()[0])

    @property
    def omega(self) -> tuple[float, ...]:
        """The angular frequency per coordinate, rad/s (one sine term each, as amplitude)."""
        return tuple(self._single_sine()[1])

    def _single_sine(self) -> tuple[list[float], list[float]]:
        if any(len(t) != 1 or t[0][1] != 0.0 for t in self.terms):
            raise AttributeError("amplitude/omega exist only for one sine term per coordinate; "
                                 "use terms or evaluate()")
        return [t[0][0] for t in self.terms], [t[0][2] for t in self.terms]

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """The desired pose, velocity and acceleration at some times.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Times (s).

        Returns
        -------
        TrajectorySample
            ``(X_d, Xdot_d, Xddot_d)``, each of shape (n, 3) (m, rad; per s; per s^2).

        Examples
        --------
        >>> from prm_sync import config
        >>> X_d, Xdot_d, Xddot_d = config.load().trajectory.evaluate([0.0, 1.0])
        >>> X_d.round(4)
        array([[0.75  , 0.    , 0.    ],
               [0.79  , 0.12  , 0.0849]])
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.tile(np.asarray(self.offset, float), (t.size, 1))
        V, A = np.zeros_like(X), np.zeros_like(X)
        for j, terms in enumerate(self.terms):
            for s, c, w in terms:
                sn, cs = np.sin(w * t), np.cos(w * t)
                X[:, j] += s * sn + c * cs
                V[:, j] += w * (s * cs - c * sn)
                A[:, j] -= w * w * (s * sn + c * cs)
        return TrajectorySample(X, V, A)


@dataclass(frozen=True)
class DescriptionFacts:
    """What the configuration needs from the robot description it names (read from the TOML
    alone: the description itself is checked by prm_sync.codegen.description).

    Examples
    --------
    >>> from prm_sync import config
    >>> facts = config.DescriptionFacts("my_robot.toml", "0" * 16, ("z", "alpha", "beta"),
    ...                                 3, (0.5, 0.9), 1e8)
    >>> facts.n_theta                   # platform and two bodies per limb, 4 parameters each
    28
    """

    path: str
    digest: str  # of the file's bytes: the geometry hash of the generated model
    coordinates: tuple[str, ...]
    n_limbs: int
    stroke: tuple[float, float]
    cond_max: float  # the description's [limits] cond_max (default 1e8)

    @property
    def n_theta(self) -> int:
        """Number of inertial parameters: 4 per body, the platform and two per limb."""
        return len(PARAMS_PER_BODY) * (1 + 2 * self.n_limbs)  # platform, two bodies per limb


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


class _Reader:
    """Reads typed values out of the parsed TOML, with errors naming file, key and value."""

    def __init__(self, data: dict[str, Any], source: str):
        self.data = data
        self.source = source
        self.read: set[str] = set()  # every key looked up, for reject_unknown()

    def fail(self, key: str, value: Any, why: str) -> ConfigError:
        return ConfigError(f"{self.source}: [{key}] = {shown(value)}: {why}")

    def raw(self, key: str) -> Any:
        node: Any = self.data
        parts = key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                close = difflib.get_close_matches(part, list(node), n=1, cutoff=0.6) \
                    if isinstance(node, dict) else []
                hint = f" (the file has {close[0]!r}: misspelt?)" if close else ""
                raise ConfigError(f"{self.source}: missing key [{key}]{hint}")
            self.read.add(".".join(parts[: i + 1]))
            node = node[part]
        return node

    def has(self, key: str) -> bool:
        """Whether an optional key is given (either way it is a known key)."""
        self.read.add(key)
        try:
            self.raw(key)
        except ConfigError:
            return False
        return True

    def reject_unknown(self, node: Any = None, prefix: str = "") -> None:
        """ConfigError for the first key that was never read: a misspelt or unknown setting
        must not be ignored silently. Names the section, the key and the closest known key."""
        node = self.data if node is None else node
        for key, value in node.items():
            path = f"{prefix}{key}"
            if path not in self.read:
                section = prefix.rstrip(".") or "the top level"
                known = sorted(k[len(prefix):] for k in self.read
                               if k.startswith(prefix) and "." not in k[len(prefix):])
                close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ConfigError(f"{self.source}: [{section}] unknown key {key!r}{hint} "
                                  f"(known: {', '.join(known)})")
            if isinstance(value, dict) and not path.startswith("trajectory."):
                self.reject_unknown(value, path + ".")

    def setting(self, name: str, key: str | None = None, **changes: Any) -> Any:
        """The value of a bounded setting (settings.BOUNDS[name], with changes such as other
        sizes), read at its configuration key or at `key`."""
        bound = BOUNDS[name] if not changes else dataclasses.replace(BOUNDS[name], **changes)
        return self.bounded(bound, key or bound.key)

    def bounded(self, bound: Bound, key: str) -> Any:
        value = self.raw(key)
        why = bound.problem(value)
        if why is not None or (bound.kind == "vector" and not isinstance(value, list)):
            raise self.fail(key, value, why or f"expected a list of {bound._sizes()} numbers")
        return bound.convert(value)

    def vector(self, key: str, n: int, *, nonnegative: bool = False) -> tuple[float, ...]:
        """An unnamed vector setting (the trajectory's), finite numbers."""
        extra: dict[str, Any] = {"lower": 0.0} if nonnegative else {}
        value: tuple[float, ...] = self.bounded(Bound(key, "vector", sizes=(n,), **extra), key)
        return value

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        value = self.raw(key)
        if value not in options:
            raise self.fail(key, value, f"expected one of {', '.join(options)}")
        return str(value)


def hold_periods(hold: float, period: float) -> int:
    """The control periods a disturbance draw is held.

    Parameters
    ----------
    hold : float
        ``simulation.disturbance_hold`` (s); 0: one period.
    period : float
        The control period (s).

    Returns
    -------
    int
        At least 1.

    Examples
    --------
    >>> from prm_sync.config import hold_periods
    >>> hold_periods(0.0, 1e-4), hold_periods(0.01, 1e-4)
    (1, 100)
    """
    return max(1, round(hold / period))


def hold_problem(hold: float, period: float) -> str | None:
    """Why a disturbance hold is not 0 or a whole number of control periods, or None.

    Parameters
    ----------
    hold : float
        ``simulation.disturbance_hold`` (s).
    period : float
        The control period (s).

    Returns
    -------
    str or None
        The problem, for a message; None if the hold is valid.

    Examples
    --------
    >>> from prm_sync.config import hold_problem
    >>> hold_problem(0.01, 1e-4) is None, hold_problem(1.5e-4, 1e-4)[:7]
    (True, 'must be')
    """
    n = hold / period
    if hold != 0 and (n < 1 - 1e-6 or abs(n - round(n)) > 1e-6 * max(1.0, n)):
        return (f"must be 0 (redrawn every period) or a whole number of periods of "
                f"{period} s ({n:.6g} periods)")
    return None


def _body(r: _Reader, name: str) -> Body:
    key = f"bodies.{name}"
    mass = r.setting("mass", f"{key}.mass")
    inertia = r.setting("inertia", f"{key}.inertia")
    a, b, c = inertia
    # Principal inertias of a real body satisfy the triangle inequality.
    if a + b < c or b + c < a or a + c < b:
        raise r.fail(f"{key}.inertia", list(inertia),
                     "principal inertias violate the triangle inequality")
    return Body(mass, inertia)




def _trajectory(r: _Reader, n: int = N_TASK,
                names: tuple[str, ...] = TASK_COORDINATES) -> Trajectory:
    given = r.raw("trajectory.offset")
    if isinstance(given, list) and len(given) != n:  # another robot's trajectory
        raise r.fail("trajectory.offset", given, f"{len(given)} coordinates, the robot has "
                     f"{n} ({', '.join(names)})")
    offset = r.vector("trajectory.offset", n)
    section = r.raw("trajectory")
    if "terms" in section:
        for key in ("amplitude", "omega"):
            if key in section:
                raise r.fail(f"trajectory.{key}", section[key], "give either terms or "
                             "amplitude and omega, not both")
        terms = r.raw("trajectory.terms")
        if not isinstance(terms, list) or len(terms) != n:
            raise r.fail("trajectory.terms", terms, f"expected {n} lists ({', '.join(names)}) "
                         "of [s, c, w] terms")
        out = []
        for j, row in enumerate(terms):
            key = f"trajectory.terms[{j}]"
            if not isinstance(row, list) or len(row) > MAX_TRAJECTORY_TERMS:
                raise r.fail(key, row, f"expected a list of at most {MAX_TRAJECTORY_TERMS} "
                             "[s, c, w] terms")
            parsed = []
            for k, term in enumerate(row):
                ok = (isinstance(term, list) and len(term) == 3
                      and all(finite_number(v) for v in term))
                if not ok or term[2] < 0:
                    raise r.fail(f"{key}[{k}]", term, "expected [s, c, w]: finite numbers, w >= 0")
                parsed.append(tuple(float(v) for v in term))
            out.append(tuple(parsed))
        return Trajectory(offset, tuple(out))  # type: ignore[arg-type]
    amplitude = r.vector("trajectory.amplitude", n)
    omega = r.vector("trajectory.omega", n, nonnegative=True)
    return Trajectory(offset, tuple(((a, 0.0, w),) for a, w in zip(amplitude, omega)))  # type: ignore[arg-type]


def trajectory_from_dict(data: dict[str, Any], source: str = "<trajectory>",
                         n: int | None = None,
                         names: tuple[str, ...] | None = None) -> Trajectory:
    """A Trajectory from a [trajectory] table (offset with amplitude/omega, or with terms).

    Parameters
    ----------
    data : dict
        ``{"offset": [3], "amplitude": [3], "omega": [3]}`` or ``{"offset": [3], "terms":
        [[[s, c, w], ...] per coordinate]}``.
    source : str, optional
        Its name, for messages.
    n : int, optional
        The number of task coordinates (default: as many as the offset has).
    names : tuple of str, optional
        Their names, for messages (default: z, alpha, beta for 3, else X_0, X_1, ...).

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        For a missing, unknown or invalid key (too many terms, non-finite values, ...).

    Examples
    --------
    >>> from prm_sync import config
    >>> tr = config.trajectory_from_dict({"offset": [0.75, 0, 0],
    ...                                   "terms": [[[0.01, 0, 2.0]], [], []]})
    >>> tr.terms
    (((0.01, 0.0, 2.0),), (), ())
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: [trajectory]: expected a table, got {shown(data)}")
    r = _Reader({"trajectory": data}, source)
    if n is None:
        offset = data.get("offset")
        n = len(offset) if isinstance(offset, list) and offset else N_TASK
    if names is None or len(names) != n:
        names = tuple(f"X_{k}" for k in range(n)) if n != N_TASK else TASK_COORDINATES
    trajectory = _trajectory(r, n, names)
    r.reject_unknown()
    return trajectory


def read_toml(path: str | Path, what: str,
              error: type[ValueError] = ConfigError) -> dict[str, Any]:
    """Parse a TOML file, with errors that name the file and what it should be.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it is, for messages ("the configuration", "the sweep spec", ...).
    error : type of Exception, optional
        The exception to raise.

    Returns
    -------
    dict
        The parsed data.

    Raises
    ------
    ConfigError (or `error`)
        If the file cannot be read or is not valid TOML.

    Examples
    --------
    >>> from prm_sync import config
    >>> config.read_toml(config.DEFAULT_CONFIG, "the configuration")["geometry"]["r_a"]
    0.2
    """
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"{what}: expected the path of a TOML file, got {shown(path)}")
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot read {what}: not UTF-8 text (byte {exc.start}: "
                    f"{exc.object[exc.start:exc.start + 1]!r})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


def load_trajectory(path: str | Path, n: int | None = None,
                    names: tuple[str, ...] | None = None) -> Trajectory:
    """The [trajectory] table of a TOML file (a configuration or a designed trajectory).

    Parameters
    ----------
    path : str or Path
        E.g. ``examples/excitation.toml`` or a configuration.
    n : int, optional
        The robot's number of task coordinates: a trajectory of another number is refused
        (default: as many as its offset has).
    names : tuple of str, optional
        The robot's task coordinates, for messages.

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        If the file cannot be read, has no [trajectory] table, it is invalid, or it has
        another number of coordinates than `n`.

    Examples
    --------
    >>> from prm_sync import config
    >>> config.load_trajectory(config.DEFAULT_CONFIG, 3).offset
    (0.75, 0.0, 0.0)
    """
    data = read_toml(path, "trajectory")
    path = Path(path)
    if not isinstance(data.get("trajectory"), dict):
        raise ConfigError(f"{path}: missing table [trajectory]" + (
            " (the file is empty)" if not data else ""))
    return trajectory_from_dict(data["trajectory"], str(path), n, names)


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
    r = _Reader(data, source)
    description, facts = _description(r, source)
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
    limits = Limits(
        alpha_max=r.setting("alpha_max") if facts is None else None,
        cond_max=r.setting("cond_max") if facts is None else facts.cond_max,
        stroke=r.setting("stroke") if facts is None else facts.stroke,
        fk_tolerance=r.setting("fk_tolerance"),
        fk_residual_max=r.setting("fk_residual_max"),
        fk_max_iterations=r.setting("fk_max_iterations"),
        # Optional (older configurations lack it): the actuator force limit.
        force_max=(r.setting("force_max") if r.has("limits.force_max") else Limits.force_max),
    )
    if limits.alpha_max is not None and limits.alpha_max >= math.pi / 2:
        raise r.fail("limits.alpha_max", limits.alpha_max, "must be below pi/2")
    if limits.stroke[0] >= limits.stroke[1]:
        raise r.fail("limits.stroke", list(limits.stroke), "expected [min, max] with min < max")

    parameters = (r.choice("controller.parameters", PARAMETER_SETS)
                  if r.has("controller.parameters") else "standard")
    # With parameters = "base", Gamma may also give one value per base parameter; how many
    # there are is a result of code generation, checked when a Controller is made.
    raw_gamma = r.raw("controller.Gamma")
    sizes: tuple[int, ...] = (4, n_theta)
    if parameters == "base" and isinstance(raw_gamma, list) and 0 < len(raw_gamma) < n_theta:
        sizes = (len(raw_gamma),)
    gamma = r.setting("Gamma", sizes=sizes)
    if len(gamma) == 4:
        gamma = gamma * (n_theta // 4)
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
    trajectory = _trajectory(r, n_task, facts.coordinates if facts else TASK_COORDINATES)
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


#: Settings a configuration that names a description must not give: the description does.
_FROM_DESCRIPTION = ("geometry", "bodies", "limits.alpha_max", "limits.stroke",
                     "limits.cond_max")


def _description(r: _Reader, source: str) -> tuple[str | None, DescriptionFacts | None]:
    """The robot description a configuration names (its key `description`), and the facts
    the configuration needs from it; (None, None) for the built-in 2RPU-2SPR."""
    if not r.has("description"):
        return None, None
    raw = r.raw("description")
    if not isinstance(raw, str) or not raw:
        raise r.fail("description", raw, "expected the path of a robot description file")
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in raw):  # NUL, newline: not a file name
        raise r.fail("description", raw, "a path without control characters (NUL, newline)")
    path = Path(raw)
    if not path.is_absolute() and Path(source).is_file():
        path = Path(source).resolve().parent / path
    try:
        found = path.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise r.fail("description", raw[:200], f"not a usable path ({exc.strerror})") from None
    if not found:
        raise r.fail("description", raw[:200], f"no such file ({str(path)[:200]})")
    for key in _FROM_DESCRIPTION:
        if key in r.data if "." not in key else (
                isinstance(r.data.get("limits"), dict) and key.split(".")[1] in r.data["limits"]):
            raise ConfigError(f"{source}: [{key}] is given by the description {raw} (the "
                              "mechanism, its bodies, its workspace, its strokes and cond_max): "
                              "remove it")
    data = read_toml(path, "robot description")
    where = f"{source}: description {path}"
    coords = data.get("coordinates")
    if not isinstance(coords, list) or not coords or not all(
            isinstance(c, dict) and isinstance(c.get("name"), str) for c in coords):
        raise ConfigError(f"{where}: expected [[coordinates]] tables with names")
    for k, c in enumerate(coords):
        why = names_problem("coordinate", c["name"])
        if why is not None:  # before the names reach a message, a trajectory, C comments
            raise ConfigError(f"{where}: [coordinates[{k}].name] = {c['name'][:80]!r}: {why}")
    limbs = data.get("limbs")
    if not isinstance(limbs, list) or not limbs or not all(isinstance(x, dict) for x in limbs):
        raise ConfigError(f"{where}: expected [[limbs]] tables")
    defaults = data.get("limb_defaults", {})
    shared = (data.get("limits") or {}).get("stroke") if isinstance(data.get("limits"),
                                                                      dict) else None
    strokes = []
    for k, limb in enumerate(limbs):
        st = limb.get("stroke", defaults.get("stroke", shared) if isinstance(defaults, dict)
                      else shared)
        why = BOUNDS["stroke"].problem(st) if st is not None else "missing"
        if why is not None or not isinstance(st, list) or not st[0] < st[1]:
            raise ConfigError(f"{where}: limb {limb.get('name', k + 1)!r}: stroke = {st!r}: "
                              f"{why or 'expected [min, max] with min < max'}")
        strokes.append((float(st[0]), float(st[1])))
    if len(set(strokes)) != 1:
        raise ConfigError(f"{where}: the limbs have different strokes {sorted(set(strokes))}: "
                          "the runtime checks one stroke [stroke_min, stroke_max] for every "
                          "actuator")
    cond_max = (data.get("limits") or {}).get("cond_max", 1e8) if isinstance(
        data.get("limits"), dict) else 1e8
    why = BOUNDS["cond_max"].problem(cond_max)
    if why is not None:
        raise ConfigError(f"{where}: [limits] cond_max = {cond_max!r}: {why}")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    return str(path), DescriptionFacts(str(path), digest, tuple(c["name"] for c in coords),
                                       len(limbs), strokes[0], float(cond_max))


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
        (e.g. different strokes per actuator).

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
    _, facts = _description(_Reader(data, str(path)), str(path))
    assert facts is not None
    return dataclasses.replace(
        default, geometry=None, platform=None, lower=None, upper=None,
        limits=dataclasses.replace(default.limits, alpha_max=None, stroke=facts.stroke,
                                   cond_max=facts.cond_max),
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
