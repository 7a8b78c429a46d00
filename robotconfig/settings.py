"""The bounds of every numeric setting, in one table.

The configuration reader (robot.toml), the keywords of `simulate()` and `Controller`, and the
sweep specs all check a value against the entry of this table, so a setting has the same
domain wherever it is given. Each entry is keyed by the short name used by the keywords and
sweep specs, and names its configuration key.

The errors of a bad value, `SettingError` (a value outside its domain) and its subclass
`ConfigError` (a configuration file's value, named by file and key), are defined in
`prm_sync.config.errors` and importable from here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError as ConfigError
from .errors import SettingError as SettingError


@dataclass(frozen=True)
class Bound:
    """The domain of one setting (an entry of `BOUNDS`).

    Parameters
    ----------
    key : str
        Its configuration key, e.g. "controller.K".
    kind : {"number", "integer", "vector"}
        What values it takes.
    unit : str, optional
        Its unit, for messages.
    lower : float, optional
        The smallest value (excluded if strict).
    strict : bool, optional
        Exclude the lower bound ("positive").
    upper : float, optional
        The largest value (included).
    allow_inf : bool, optional
        Accept +inf (a limit that may be switched off).
    sizes : tuple of int, optional
        The accepted lengths of a vector (empty: any).

    Examples
    --------
    >>> from prm_sync.config.settings import BOUNDS
    >>> BOUNDS["period"].describe(), BOUNDS["period"].check("period", 1e-4)
    ('positive', 0.0001)
    """

    key: str                      # configuration key, e.g. "controller.K"
    kind: str                     # "number", "integer" or "vector"
    unit: str = ""
    lower: float | None = None    # smallest value (excluded if strict)
    strict: bool = False          # lower bound excluded: "positive"
    upper: float | None = None    # largest value (included)
    allow_inf: bool = False       # +inf accepted (a limit that may be switched off)
    sizes: tuple[int, ...] = ()   # accepted lengths of a vector (empty: any)

    def describe(self) -> str:
        """The domain in words, e.g. 'positive', 'at least 1 and at most 2147483647'.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync.config.settings import BOUNDS
        >>> BOUNDS["cond_max"].describe()
        'above 1 or inf'
        """
        parts = []
        if self.lower == 0:
            parts.append("positive" if self.strict else "non-negative")
        elif self.lower is not None:
            parts.append(f"{'above' if self.strict else 'at least'} {self._num(self.lower)}")
        if self.upper is not None:
            parts.append(f"at most {self._num(self.upper)}")
        text = " and ".join(parts) or "finite"
        return text + (" or inf" if self.allow_inf else "")

    def _num(self, x: float) -> str:
        return str(int(x)) if self.kind == "integer" else f"{x:g}"

    def _scalar(self, v: Any) -> str | None:
        """Why the scalar v is outside the domain, or None."""
        integer = self.kind == "integer"
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                                 np.floating)):
            return "expected an integer" if integer else "expected a number"
        if integer and not isinstance(v, (int, np.integer)) and not (
                math.isfinite(v) and float(v).is_integer()):
            return "expected an integer"
        try:
            x = int(v) if integer else float(v)
        except OverflowError:  # an integer of hundreds of digits (TOML has no limit)
            return "is too large (beyond the largest float, about 1.8e308)"
        if not integer and (math.isnan(x) or (math.isinf(x) and not (self.allow_inf
                                                                       and x > 0))):
            return "must be finite" + (" or inf" if self.allow_inf else "")
        if self.lower is not None and (x < self.lower or (self.strict and x == self.lower)):
            if self.lower == 0 and not integer:
                return "must be positive" if self.strict else "must not be negative"
            return f"must be {'above' if self.strict else 'at least'} {self._num(self.lower)}"
        if self.upper is not None and x > self.upper and not (self.allow_inf and
                                                               math.isinf(x)):
            return f"must be at most {self._num(self.upper)}"
        return None

    def _fits(self, x: Any) -> bool:
        """Whether x, a float or an int of the setting's kind, is inside the domain (False
        for NaN). Only a quick yes: a False goes on to the full check, which has the words."""
        return ((self.lower is None or (x > self.lower if self.strict else x >= self.lower))
                and (self.upper is None or x <= self.upper)
                and (self.kind == "integer" or math.isfinite(x)))

    def _inside(self, value: Any) -> bool:
        """The common case, quickly: a plain float (int for an integer setting), or a list,
        tuple or 1-d float64 array of plain floats, inside the domain (a setting is checked
        some 18 times a run; the general path costs tens of microseconds). Anything else:
        False, and the general check decides."""
        t = type(value)
        if self.kind != "vector":
            return (t is int if self.kind == "integer" else t is float) and self._fits(value)
        if t is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
            value = value.tolist()  # floats, as problem() reads them
        elif t is not tuple and t is not list or set(map(type, value)) - {float}:
            return False
        if self.sizes and len(value) not in self.sizes:
            return False
        # a finite sum: no NaN or inf among them; then the extremes are inside or not
        return not value or (math.isfinite(sum(value)) and self._fits(min(value))
                             and self._fits(max(value)))

    def problem(self, value: Any) -> str | None:
        """Why a value is outside the domain, or None if it is inside.

        Parameters
        ----------
        value : object
            A number, or a sequence of numbers for a vector.

        Returns
        -------
        str or None

        Examples
        --------
        >>> from prm_sync.config.settings import BOUNDS
        >>> BOUNDS["stroke"].problem([0.5, 1.1]) is None, BOUNDS["stroke"].problem([0.5])
        (True, 'expected a list of 2 numbers')
        """
        return None if self._inside(value) else self._problem(value)

    def _problem(self, value: Any) -> str | None:
        """problem() without the quick path (what decides, and words, every other case)."""
        if self.kind != "vector":
            return self._scalar(value)
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            return f"expected a list of {self.sizes_text()} numbers"
        items = list(value) if not isinstance(value, np.ndarray) else value.tolist()
        if np.ndim(items) != 1 or (self.sizes and len(items) not in self.sizes):
            return f"expected a list of {self.sizes_text()} numbers"
        for i, v in enumerate(items):
            why = self._scalar(v)
            if why is not None:
                why = "is not a finite number" if why.startswith(("expected", "must be f")) \
                    else why
                return f"element {i} ({shown(v)}) {why}"
        return None

    def sizes_text(self) -> str:
        """The accepted lengths of a vector in words, for messages.

        Returns
        -------
        str
            E.g. "2", "4 or 36", "any number of".

        Examples
        --------
        >>> from prm_sync.config.settings import BOUNDS
        >>> BOUNDS["stroke"].sizes_text(), BOUNDS["K"].sizes_text()
        ('2', 'any number of')
        """
        return " or ".join(map(str, self.sizes)) if self.sizes else "any number of"

    def check(self, name: str, value: Any) -> Any:
        """Check a value and convert it to float, int or a tuple of floats.

        Parameters
        ----------
        name : str
            The name to give in the message.
        value : object
            The value.

        Returns
        -------
        float, int or tuple of float

        Raises
        ------
        SettingError
            If the value is outside the domain.

        Examples
        --------
        >>> from prm_sync.config.settings import BOUNDS
        >>> BOUNDS["fk_max_iterations"].check("fk_max_iterations", 50.0)
        50
        """
        why = self.problem(value)
        if why is not None:
            raise SettingError(f"{name}: {why}, got {shown(value)}")
        return self.convert(value)

    def convert(self, value: Any) -> Any:
        """Convert a value inside the domain to float, int or a tuple of floats (unchecked).

        Parameters
        ----------
        value : object
            The value.

        Returns
        -------
        float, int or tuple of float

        Examples
        --------
        >>> from prm_sync.config.settings import BOUNDS
        >>> BOUNDS["K"].convert([600, 300, 300])
        (600.0, 300.0, 300.0)
        """
        if self.kind == "vector":
            if type(value) is np.ndarray:
                value = value.tolist()  # Python numbers at C speed, not numpy scalars
            return tuple(map(float, value))
        return int(value) if self.kind == "integer" else float(value)


def shown(value: Any, limit: int = 60) -> str:
    """repr of a value for a message, shortened (a 400-digit integer, a long list).

    Parameters
    ----------
    value : object
        The value.
    limit : int, optional
        The most characters shown.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.config.settings import shown
    >>> shown(10**400)
    '10000000000000000000000000000000000000000000000000000000 ...'
    >>> shown([1.0, 2.0])
    '[1.0, 2.0]'
    """
    try:
        text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named by its type
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def finite_number(value: Any) -> bool:
    """Whether a value is a real number (not a bool) with a finite float value.

    An integer too large for a float (hundreds of digits) is not: ``math.isfinite`` would
    raise OverflowError on it.

    Parameters
    ----------
    value : object
        The value.

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.config.settings import finite_number
    >>> finite_number(2), finite_number(float("nan")), finite_number(10**400), finite_number(True)
    (True, False, False, False)
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


_POS: dict[str, Any] = {"lower": 0.0, "strict": True}
_NONNEG: dict[str, Any] = {"lower": 0.0}
#: The most control periods of one run (simulate, simulate_many, a configuration's
#: duration / period), and samples between two logged ones: 1e9 periods are 27.8 simulated
#: hours at 10 kHz and some 40 minutes of computing (2.3 us a period); more is a mistake of
#: the duration or the period (a period of 1e-12 s), refused before the run starts rather
#: than a run that would not end. Split a longer study into runs.
MAX_STEPS = 10**9
#: The most bytes the arrays of one .npz file (a result, a log, parameters) may declare
#: together: a file is refused before anything is allocated (a crafted header can declare
#: terabytes). Four times simulate's largest log (simulation.MAX_LOG_BYTES, 1 GiB).
MAX_NPZ_BYTES = 1 << 32
#: Terms per coordinate of a trajectory (PRM_TRAJ_MAX_TERMS in the C code).
MAX_TRAJECTORY_TERMS = 8
#: C's largest int (fk_max_iterations is an int).
C_INT_MAX = 2**31 - 1
#: A plant parameter or gain beyond this is a mistake (and overflows the float build).
LARGE = 1e30

BOUNDS: dict[str, Bound] = {
    # scenario
    "duration": Bound("simulation.duration", "number", "s", **_POS),
    "period": Bound("simulation.period", "number", "s", **_POS),
    "noise": Bound("simulation.noise", "number", "N, N m", **_NONNEG),
    "seed": Bound("simulation.seed", "integer", "", 0.0, upper=2**64 - 1),
    "log_every": Bound("simulate(log_every=...)", "integer", "periods", 1.0, upper=MAX_STEPS),
    # the control periods of one run, duration / period (checked where both are known)
    "steps": Bound("simulation.duration / simulation.period", "integer", "periods", 1.0,
                   upper=MAX_STEPS),
    "theta_hat_scale": Bound("simulation.theta_hat_scale", "number", "", **_POS),
    "initial_offset": Bound("simulation.initial_offset", "vector", "m, rad"),
    # the choices the paper leaves open (docs/model.md section 8): how long a disturbance draw
    # is held (0: one period, white), and the sensor noise the controller sees
    "disturbance_hold": Bound("simulation.disturbance_hold", "number", "s", **_NONNEG),
    "sensor_noise_X": Bound("simulation.sensor_noise_X", "vector", "m, rad", **_NONNEG),
    "sensor_noise_Xdot": Bound("simulation.sensor_noise_Xdot", "vector", "m/s, rad/s",
                               **_NONNEG),
    # controller gains (diagonal)
    # (vectors of one value per task coordinate: their length is the robot's, given by the
    # reader of a configuration or the model that runs them)
    "P": Bound("controller.P", "vector", "", **_NONNEG),
    "Q": Bound("controller.Q", "vector", "1/s", **_NONNEG),
    "K": Bound("controller.K", "vector", "N s/m, N m s/rad", **_POS),
    "Lambda": Bound("controller.Lambda", "vector", "1/s", **_POS),
    "rho": Bound("controller.rho", "number", "N, N m", **_NONNEG),
    "delta": Bound("controller.delta", "number", "", **_NONNEG),
    "smc_s_min": Bound("controller.smc_s_min", "number", "", **_POS),
    "Gamma": Bound("controller.Gamma", "vector", "", **_NONNEG),
    # the actuators' (Ia, Fv, Fc, Fo) and the passive joints' (Db, Dp) adaptation gains
    "Gamma_actuator": Bound("controller.Gamma_actuator", "vector", "", **_NONNEG),
    "Gamma_damping": Bound("controller.Gamma_damping", "vector", "", **_NONNEG),
    # leakage (sigma-modification) of the adaptive law; also sigma * period <= 1 (checked
    # where the period is known)
    "sigma": Bound("controller.sigma", "number", "1/s", **_NONNEG),
    # distribution = "limits" (docs/redundancy.md): the efforts the norm is measured from and
    # the lower limits, one value or one per actuator (lower <= force_max: checked in C)
    "preload": Bound("controller.preload", "vector", "N, N m"),
    "force_min": Bound("controller.force_min", "vector", "N, N m"),
    # limits
    "alpha_max": Bound("limits.alpha_max", "number", "rad", **_POS),  # and below pi/2
    "cond_max": Bound("limits.cond_max", "number", "", 1.0, True, allow_inf=True),
    "stroke": Bound("limits.stroke", "vector", "m", sizes=(2,), **_POS),
    # a rotary actuator's stroke: a crank angle range (may be negative) within (-pi, pi],
    # where its inverse kinematics puts q
    "stroke_angle": Bound("limits.stroke", "vector", "rad", -math.pi, upper=math.pi,
                          sizes=(2,)),
    "force_max": Bound("limits.force_max", "number", "N", allow_inf=True, **_POS),
    "fk_tolerance": Bound("limits.fk_tolerance", "number", "m", **_POS),
    "fk_residual_max": Bound("limits.fk_residual_max", "number", "m", **_POS),
    "fk_max_iterations": Bound("limits.fk_max_iterations", "integer", "", 1.0, upper=C_INT_MAX),
    # the smallest accepted singularity measure (prm_singularity, docs/design.md); 0: none
    "singularity_min": Bound("limits.singularity_min", "number", "", **_NONNEG),
    # geometry and bodies
    "r_a": Bound("geometry.r_a", "number", "m", **_POS),
    "r_b": Bound("geometry.r_b", "number", "m", **_POS),
    "e1": Bound("geometry.e1", "number", "m", **_POS),
    "e2": Bound("geometry.e2", "number", "m", **_POS),
    "gravity": Bound("geometry.gravity", "vector", "m/s^2", sizes=(3,)),
    "mass": Bound("bodies.*.mass", "number", "kg", 0.0, True, LARGE),
    "inertia": Bound("bodies.*.inertia", "vector", "kg m^2", 0.0, True, LARGE, sizes=(3,)),
    # sweep-only factors (prm_sync.sweep): gains and plant parameters relative to nominal
    "K_scale": Bound("sweep K_scale", "number", "", **_POS),
    "Lambda_scale": Bound("sweep Lambda_scale", "number", "", **_POS),
    "Gamma_scale": Bound("sweep Gamma_scale", "number", "", **_NONNEG),
    "mass_scale": Bound("sweep mass_scale", "number", "", **_POS),
    "inertia_scale": Bound("sweep inertia_scale", "number", "", **_POS),
    "platform_mass_scale": Bound("sweep platform_mass_scale", "number", "", **_POS),
    # prm-sync study: how many seeds (each is 5 runs per study point), and processes (0 or
    # 1: in the calling process)
    "study_seeds": Bound("study --seeds", "integer", "seeds", 1.0, upper=10_000),
    "study_workers": Bound("study --workers", "integer", "processes", 0.0, upper=1024),
    # prm-sync excitation: a harmonic is one [s, c, w] term per coordinate of the trajectory
    # it writes; the samples are the instants where IPOPT imposes the bounds (its cost)
    "excitation_harmonics": Bound("excitation --harmonics", "integer", "", 1.0,
                                  upper=MAX_TRAJECTORY_TERMS),
    "excitation_samples": Bound("excitation --samples", "integer", "", 10.0, upper=100_000),
    "excitation_period": Bound("excitation --period", "number", "s", **_POS),
    # IPOPT's iterations per solve of the design
    "excitation_max_iter": Bound("excitation --max-iter", "integer", "", 1.0, upper=100_000),
    # how a sweep runs (not part of a run's id): the wall-clock limit of one run (inf: none)
    "run_timeout": Bound("sweep --run-timeout", "number", "s", allow_inf=True, **_POS),
}
#: The configuration key of every bounded setting -> its entry.
BY_KEY: dict[str, Bound] = {b.key: b for b in BOUNDS.values()}


def check(name: str, value: Any) -> Any:
    """Check a setting given by its short name (a keyword of simulate(), a sweep setting).

    Parameters
    ----------
    name : str
        A key of `BOUNDS`.
    value : object
        The value.

    Returns
    -------
    float, int or tuple of float
        The converted value.

    Raises
    ------
    SettingError
        If the value is outside the domain.
    KeyError
        For an unknown name.

    Examples
    --------
    >>> from prm_sync.config.settings import check
    >>> check("duration", 2)
    2.0
    """
    return BOUNDS[name].check(name, value)
