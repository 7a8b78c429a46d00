"""Closed-loop simulation and the step-by-step controller, both running in C.

`simulate()` makes one call into C for a whole run (controller every period, RK4 plant with the
actuator forces held, seeded disturbance); `Controller` exposes `prm_controller_step` for a
loop of your own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import robotconfig
from robotconfig import N_BASE, N_THETA, THETA_NAMES, VARIANTS, RobotConfig

from ._lib import ffi, lib
from .identification import base_parameter_map, base_parameters
from .model import STATUS, Model, ModelError, _array, _nonfinite, _short

_F64 = np.dtype(np.float64)
PARAMETER_SETS = robotconfig.PARAMETER_SETS  # order of prm_controller_params.parameters
_S3 = (3,)
STATUS_SATURATED = 9
STATUS_DOMAIN = 7
#: Largest log simulate() allocates (bytes): beyond it, ask for a larger log_every.
MAX_LOG_BYTES = 1 << 30
#: Largest number of control periods of one run (C long; about 29 years at 10 kHz).
MAX_STEPS = 1 << 62

#: Logged series and their widths per sample.
SERIES = {"t": 1, "X": 3, "Xdot": 3, "X_d": 3, "e": 3, "eps": 3, "e_star": 3, "S": 3, "u": 3,
          "q": 4, "q_d": 4, "tau_a": 4, "tau_a_d": 4, "theta_hat": N_THETA}
LABELS = {"smc": "AS-SMC", "high_gain": "AS-High-Gain", "high_frequency": "AS-High-Frequency"}


def _fail(message: str) -> ValueError:
    """A bad setting (a keyword of simulate() or Controller): a plain ValueError naming it and
    its value (array arguments of the model raise ModelError, a ValueError too)."""
    return ValueError(message)


def _real(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
          allow_inf: bool = False) -> float:
    """A real number setting, or ModelError naming it and its value."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                     np.floating)):
        raise _fail(f"{name}: expected a real number, got {_short(value)}")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not (allow_inf and x > 0)):
        raise _fail(f"{name}: must be finite{' or inf' if allow_inf else ''}, got {value!r}")
    if positive and not x > 0:
        raise _fail(f"{name}: must be a positive number, got {value!r}")
    if nonnegative and not x >= 0:
        raise _fail(f"{name}: must not be negative, got {value!r}")
    return x


def _integer(name: str, value: Any, *, minimum: int, maximum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise _fail(f"{name}: expected an integer, got {_short(value)}")
    if not minimum <= int(value) <= maximum:
        raise _fail(f"{name}: must be in [{minimum}, {maximum}], got {value!r}")
    return int(value)


def _vector(name: str, value: Any, sizes: tuple[int, ...], *, positive: bool = False,
            nonnegative: bool = False) -> np.ndarray:
    """A finite real vector of one of the given lengths, or ModelError naming it."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError):
        a = np.asarray(None, dtype=object)
    if a.dtype.kind not in "iuf" or a.ndim != 1 or a.shape[0] not in sizes:
        want = " or ".join(map(str, sizes))
        raise _fail(f"{name}: expected {want} real numbers, got {_short(value)}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise _fail(_nonfinite({name: a}))
    for i, v in enumerate(a):
        if (positive and not v > 0) or (nonnegative and not v >= 0):
            what = "positive" if positive else "non-negative"
            raise _fail(f"{name}: element {i} ({float(v)!r}) must be {what}, got {a.tolist()}")
    return a


def controller_params(cfg: RobotConfig, variant: str | None = None, **overrides: Any) -> Any:
    """A cffi `prm_controller_params` from the configuration (keyword overrides: rho, ...).

    Every value is checked here (ModelError naming the setting and its value): P, Q and
    Gamma non-negative, K and Lambda positive, rho and delta non-negative (delta > 0 for
    high_gain), s_min and dt positive, all finite; Gamma has 4 values (per body) or 36.
    """
    c = cfg.controller
    values = {"P": c.P, "Q": c.Q, "K": c.K, "Lambda": c.Lambda, "rho": c.rho,
              "delta": c.delta, "s_min": c.smc_s_min, "Gamma": c.Gamma,
              "dt": cfg.simulation.period, "variant": variant or c.variant,
              "epsddot": c.epsddot, "parameters": c.parameters}
    unknown = set(overrides) - set(values)
    if unknown:
        raise _fail(f"unknown controller setting(s): {sorted(unknown)}; known: "
                    f"{sorted(values)}")
    values.update(overrides)
    if not isinstance(values["variant"], str) or values["variant"] not in VARIANTS:
        raise _fail(f"variant: expected one of {', '.join(VARIANTS)}, "
                    f"got {values['variant']!r}")
    if not isinstance(values["epsddot"], str) or values["epsddot"] not in (
            "backward_difference", "zero"):
        raise _fail(f"epsddot: expected backward_difference or zero, "
                    f"got {values['epsddot']!r}")
    if values["parameters"] not in PARAMETER_SETS:
        raise _fail(f"parameters: expected one of {', '.join(PARAMETER_SETS)}, "
                    f"got {values['parameters']!r}")
    p = ffi.new("prm_controller_params *")
    for name, positive in (("P", False), ("Q", False), ("K", True), ("Lambda", True)):
        setattr(p, name, list(_vector(name, values[name], (3,), positive=positive,
                                      nonnegative=not positive)))
    gamma = _vector("Gamma", values["Gamma"], (4, N_BASE, N_THETA), nonnegative=True)
    if gamma.size == 4:
        gamma = np.tile(gamma, N_THETA // 4)
    if values["parameters"] == "base":
        # Base mode: Gamma of each base parameter, by default that of the standard parameter
        # that defines it (beta_i = theta_{independent_i} + regrouped ones).
        if gamma.size == N_THETA:
            gamma = gamma[list(base_parameter_map().independent)]
        gamma = np.concatenate([gamma, np.zeros(N_THETA - N_BASE)])
    elif gamma.size != N_THETA:
        raise _fail(f"Gamma: {N_BASE} values are for parameters = 'base'; expected 4 or "
                    f"{N_THETA}, got {gamma.size}")
    p.Gamma = list(gamma)
    for name, kw in (("rho", "nonnegative"), ("delta", "nonnegative"), ("s_min", "positive"),
                     ("dt", "positive")):
        setattr(p, name, _real(name, values[name], **{kw: True}))
    if values["variant"] == "high_gain" and not p.delta > 0:
        raise _fail(f"delta: must be positive for high_gain (it divides), got "
                    f"{values['delta']!r} (PRM_ERR_DOMAIN)")
    p.variant = VARIANTS.index(values["variant"])
    p.epsddot = 0 if values["epsddot"] == "backward_difference" else 1
    p.parameters = PARAMETER_SETS.index(values["parameters"])
    return p


def _status_error(what: str, status: int) -> ModelError:
    text = ffi.string(lib.prm_status_string(status)).decode()
    return ModelError(f"{what}: {text} ({STATUS.get(status, status)})", status)


def _single(value: Any, name: str, size: int) -> np.ndarray:
    """One vector of `size` real numbers (not a batch), float64 and contiguous."""
    a, n, one = _array(value, name, (size,))
    if not one:
        raise ModelError(f"{name}: expected shape ({size},), got {np.shape(value)}")
    return a[0]


class Controller:
    """One adaptive robust synchronous controller with its own state (C `controller_step`)."""

    def __init__(self, model: Model, variant: str | None = None, theta_hat0: Any = None,
                 **overrides: Any):
        if not isinstance(model, Model):
            raise ModelError(f"model: expected a runtime.Model, got {_short(model)}")
        self.model = model
        self.params = controller_params(model.config, variant, **overrides)
        self.state = ffi.new("prm_controller_state *")
        th0 = (model.config.simulation.theta_hat_scale * model.theta if theta_hat0 is None
               else _single(theta_hat0, "theta_hat0", N_THETA))
        if not np.all(np.isfinite(th0)):
            raise ModelError(_nonfinite({"theta_hat0": th0}), 2)
        self.base = self.params.parameters == PARAMETER_SETS.index("base")
        if self.base:  # estimate beta = P theta, held in the first N_BASE entries
            th0 = np.concatenate([base_parameters(th0), np.zeros(N_THETA - N_BASE)])
        status = lib.prm_controller_init(self.params, ffi.from_buffer("double[]", th0),
                                         self.state)
        if status:
            raise _status_error("controller parameters", status)
        self.signals = ffi.new("prm_controller_signals *")
        self._tau = np.empty(4)
        self._tau_ptr = ffi.from_buffer("double[]", self._tau)
        self._model_c = model.c_model

    @property
    def theta_hat(self) -> np.ndarray:
        return np.array(ffi.unpack(self.state.theta_hat, N_THETA))

    def step(self, X: Any, Xdot: Any, X_d: Any, Xdot_d: Any, Xddot_d: Any) -> np.ndarray:
        """Actuator forces tau_a (4,) for one period; advances the controller state.

        Raises ModelError (the state is then unchanged) for a non-finite input, a pose X
        outside the workspace (|alpha| >= alpha_max, a limb outside the stroke), an
        ill-conditioned J0^T J0, or a control that is not finite.
        """
        # Fast path for float64 (3,) arrays (unrolled: this is called every control period);
        # from_buffer refuses non-contiguous arrays, which take the converting path.
        nd, fb = np.ndarray, ffi.from_buffer
        try:
            if not (type(X) is nd and X.dtype is _F64 and X.shape == _S3
                    and type(Xdot) is nd and Xdot.dtype is _F64 and Xdot.shape == _S3
                    and type(X_d) is nd and X_d.dtype is _F64 and X_d.shape == _S3
                    and type(Xdot_d) is nd and Xdot_d.dtype is _F64 and Xdot_d.shape == _S3
                    and type(Xddot_d) is nd and Xddot_d.dtype is _F64
                    and Xddot_d.shape == _S3):
                raise ValueError
            ptrs = (fb("double[]", X), fb("double[]", Xdot), fb("double[]", X_d),
                    fb("double[]", Xdot_d), fb("double[]", Xddot_d))
        except ValueError:
            names = ("X", "Xdot", "X_d", "Xdot_d", "Xddot_d")
            ptrs = [fb("double[]", _single(a, n, 3))
                    for a, n in zip((X, Xdot, X_d, Xdot_d, Xddot_d), names)]
        status = lib.prm_controller_step(self._model_c, self.params, self.state, *ptrs,
                                         self._tau_ptr, self.signals)
        if status:
            args = {n: np.frombuffer(ffi.buffer(p), dtype=float).copy()
                    for n, p in zip(("X", "Xdot", "X_d", "Xdot_d", "Xddot_d"), ptrs)}
            raise self._error(status, args)
        return self._tau.copy()

    def _error(self, status: int, args: dict[str, np.ndarray]) -> ModelError:
        text = ffi.string(lib.prm_status_string(status)).decode()
        detail = ", ".join(f"{k} = {v.tolist()}" for k, v in args.items())
        if status == 2:
            th = np.array(ffi.unpack(self.state.theta_hat, N_THETA))
            detail = _nonfinite(args) or _nonfinite({"state.theta_hat": th}) or (
                "the controller state is not finite")
        elif status in (3, 6):
            detail = _pose_detail(self.model, status, args["X"])
        elif status == 4:
            detail += f"; {_pose_detail(self.model, status, args['X'])}"
        return ModelError(f"controller_step: {text} ({STATUS.get(status, status)}): {detail}",
                          status)


def _pose_detail(model: Model, status: int, X: np.ndarray, with_X: bool = True) -> str:
    """Why the pose X is outside the workspace (or ill-conditioned), with the numbers."""
    lim = model.config.limits
    X = np.ascontiguousarray(X, dtype=float)
    at = f"X = {X.tolist()}: " if with_X else ""
    if status == 3:
        return f"{at}|alpha| = {abs(float(X[1])):.10g} >= alpha_max = {lim.alpha_max!r}"
    if status == 6:
        q, s = np.empty(4), np.empty(12)
        lib.prm_batch_inverse_kinematics(model.c_model, 1, ffi.from_buffer("double[]", X),
                                         ffi.from_buffer("double[]", q),
                                         ffi.from_buffer("double[]", s), ffi.new("long *"))
        lo, hi = lim.stroke
        out = ", ".join(f"d_{i + 1} = {d:.10g} m" for i, d in enumerate(q)
                        if not lo <= d <= hi)
        return f"{at}limb lengths outside the stroke [{lo}, {hi}] m: {out}"
    if status == 4:
        tau, cond = np.empty(4), np.empty(1)
        lib.prm_batch_actuator_forces(model.c_model, 1, ffi.from_buffer("double[]", X),
                                      ffi.from_buffer("double[]", np.zeros(3)),
                                      ffi.from_buffer("double[]", tau),
                                      ffi.from_buffer("double[]", cond), ffi.new("long *"))
        return f"{at}cond(J0^T J0) = {cond[0]:.4g} > cond_max = {lim.cond_max:.4g}"
    return f"X = {X.tolist()}"


@dataclass
class SimulationResult:
    """Time series of one closed-loop run, and how it ended.

    status is the C status (0: completed); stop_step, stop_time, stop_X, stop_Xdot say when
    and where the run stopped, stop_tau_a the forces of the last period computed (those that
    saturated, for PRM_ERR_SATURATED) and detail the numbers behind the reason. The series
    hold every sample logged before the stop (all finite).
    """

    variant: str
    period: float
    noise: float
    seed: int
    theta: np.ndarray
    series: dict[str, np.ndarray]
    status: int
    stop_step: int
    stop_time: float
    stop_X: np.ndarray
    stop_Xdot: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)
    stop_tau_a: np.ndarray = field(default_factory=lambda: np.zeros(4))
    detail: str = ""
    parameters: str = "standard"  # what adapted: the 36 standard or the 18 base parameters

    @property
    def beta_hat(self) -> np.ndarray:
        """Estimates of the base parameters (n, 18): adapted directly, or P theta_hat."""
        th = self.series["theta_hat"]
        return th[:, :N_BASE] if self.parameters == "base" else base_parameters(th)

    def estimate(self, name: str) -> tuple[str, np.ndarray, float]:
        """(label, estimate over time, true value) of a parameter, by its standard name.

        Standard law: theta_hat of that parameter. Base law: the base parameter that the name
        defines (e.g. 'Ixx_platform' -> 'Ixx_platform + Ixx_lower_1 + ...') against its true
        value; KeyError for a parameter that is regrouped into another one.
        """
        i = THETA_NAMES.index(name)
        th = self.series["theta_hat"]
        if self.parameters == "standard":
            return name, th[:, i], float(self.theta[i])
        base = base_parameter_map()
        if i not in base.independent:
            raise KeyError(f"{name} is regrouped into other base parameters (no estimate of "
                           "its own with parameters = 'base')")
        j = base.independent.index(i)
        return base.names[j], th[:, j], float(base_parameters(self.theta)[j])

    def __getattr__(self, name: str) -> np.ndarray:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def label(self) -> str:
        return LABELS[self.variant]

    @property
    def status_name(self) -> str:
        return STATUS.get(self.status, str(self.status))

    @property
    def reason(self) -> str:
        """Why the run stopped, in words: what, when (time, period) and where (state)."""
        if self.ok:
            return "completed"
        text = ffi.string(lib.prm_status_string(self.status)).decode()
        why = f"{text} ({self.status_name}) at t = {self.stop_time:.4f} s " \
              f"(period {self.stop_step}), X = {np.round(self.stop_X, 6).tolist()}, " \
              f"Xdot = {np.round(self.stop_Xdot, 6).tolist()}"
        return f"{why}: {self.detail}" if self.detail else why

    @property
    def joint_error(self) -> np.ndarray:
        return self.series["q_d"] - self.series["q"]

    @property
    def force_error(self) -> np.ndarray:
        return self.series["tau_a"] - self.series["tau_a_d"]

    def save(self, path: str | Path) -> None:
        meta = {k: np.asarray(v) for k, v in dict(
            variant=self.variant, period=self.period, noise=self.noise, seed=self.seed,
            theta=self.theta, status=self.status, stop_step=self.stop_step,
            stop_time=self.stop_time, stop_X=self.stop_X, stop_Xdot=self.stop_Xdot,
            stop_tau_a=self.stop_tau_a, detail=self.detail,
            parameters=self.parameters).items()}
        np.savez_compressed(path, **meta, **self.series)

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by save(); ModelError naming the file and the bad entry."""
        try:
            with np.load(path, allow_pickle=False) as d:
                data = {k: d[k] for k in d.files}
        except OSError as exc:
            raise ModelError(f"{path}: cannot read a simulation result: "
                             f"{exc.strerror or exc}") from None
        except Exception as exc:  # noqa: BLE001 - not an .npz of plain arrays
            raise ModelError(f"{path}: not a simulation result (.npz written by "
                             f"SimulationResult.save): {exc}") from None
        if not isinstance(data, dict):
            raise ModelError(f"{path}: not a simulation result (.npz written by "
                             "SimulationResult.save)")
        return cls._from_arrays(data, str(path))

    @classmethod
    def _from_arrays(cls, d: dict[str, np.ndarray], where: str) -> SimulationResult:
        def get(key: str, shape: tuple[int, ...] | None = None, kind: str = "iuf"):
            if key not in d:
                raise ModelError(f"{where}: missing entry {key!r}")
            a = d[key]
            if a.dtype.kind not in kind or (shape is not None and a.shape != shape):
                raise ModelError(f"{where}: entry {key!r}: expected "
                                 f"{'shape ' + str(shape) if shape is not None else 'numbers'}"
                                 f" of kind {kind!r}, got shape {a.shape} dtype {a.dtype}")
            return a

        def number(key: str, integer: bool = False, finite: bool = True):
            a = get(key, (), "iu" if integer else "iuf")
            if finite and not np.isfinite(a):
                raise ModelError(f"{where}: entry {key!r} = {float(a)!r} is not finite")
            return int(a) if integer else float(a)

        variant = str(get("variant", (), "U"))
        if variant not in VARIANTS:
            raise ModelError(f"{where}: entry 'variant' = {variant!r}: expected one of "
                             f"{', '.join(VARIANTS)}")
        series = {}
        for k, w in SERIES.items():
            a = get(k)
            if a.ndim != (1 if w == 1 else 2) or (w > 1 and a.shape[1] != w):
                want = "(n,)" if w == 1 else f"(n, {w})"
                raise ModelError(f"{where}: entry {k!r}: expected shape {want}, got {a.shape}")
            series[k] = a.astype(float)
        n = {k: v.shape[0] for k, v in series.items()}
        if len(set(n.values())) > 1:
            raise ModelError(f"{where}: the series have different lengths: {n}")
        detail = str(get("detail", (), "U")) if "detail" in d else ""
        parameters = str(get("parameters", (), "U")) if "parameters" in d else "standard"
        if parameters not in PARAMETER_SETS:
            raise ModelError(f"{where}: entry 'parameters' = {parameters!r}: expected one of "
                             f"{', '.join(PARAMETER_SETS)}")
        stop_tau = get("stop_tau_a", (4,)).astype(float) if "stop_tau_a" in d else np.zeros(4)
        return cls(variant=variant, period=number("period"), noise=number("noise"),
                   seed=number("seed", integer=True), theta=get("theta", (N_THETA,)),
                   series=series, status=number("status", integer=True),
                   stop_step=number("stop_step", integer=True),
                   stop_time=number("stop_time", finite=False),
                   stop_X=get("stop_X", (3,)).astype(float),
                   stop_Xdot=get("stop_Xdot", (3,)).astype(float),
                   stop_tau_a=stop_tau, detail=detail, parameters=parameters)


def _stop_detail(model: Model, status: int, result: Any, force_max: float, traj: Any,
                 period: float) -> str:
    """The numbers behind a stop: which limb, which actuator, which value against which limit."""
    X = np.array(ffi.unpack(result.X, 3))
    Xdot = np.array(ffi.unpack(result.Xdot, 3))
    if status in (3, 6) and np.all(np.isfinite(X)):
        return _pose_detail(model, status, X, with_X=False)
    if status == 4:  # J0^T J0 at X, or (period 0 only) the plant's M(X0)
        cond = _pose_detail(model, status, X, with_X=False)
        tau, c = np.empty(4), np.empty(1)
        lib.prm_batch_actuator_forces(model.c_model, 1, ffi.from_buffer("double[]", X),
                                      ffi.from_buffer("double[]", np.zeros(3)),
                                      ffi.from_buffer("double[]", tau),
                                      ffi.from_buffer("double[]", c), ffi.new("long *"))
        if c[0] <= model.config.limits.cond_max:
            return ("M(X0) of the plant is not positive definite or is ill-conditioned: "
                    "check the plant's theta")
        return cond
    if status == STATUS_SATURATED:
        tau = np.array(ffi.unpack(result.tau_a, 4))
        over = ", ".join(f"tau_{i + 1} = {v:.6g} N" for i, v in enumerate(tau)
                         if not abs(v) <= force_max)
        return f"{over} beyond force_max = {force_max:g} N"
    if status == 8:
        bad = [k for k, v in (("X", X), ("Xdot", Xdot)) if not np.all(np.isfinite(v))]
        if bad:  # C reports the last finite state: an X or Xdot here is not expected
            return f"the run diverged: {' and '.join(bad)} not finite"
        return ("the run diverged in this period: the state after it, the control or the "
                "controller state is not finite")
    if status == STATUS_DOMAIN:
        Xd, Vd, Ad = np.empty(3), np.empty(3), np.empty(3)
        lib.prm_trajectory_eval(traj, result.t, ffi.from_buffer("double[]", Xd),
                                ffi.from_buffer("double[]", Vd), ffi.from_buffer("double[]", Ad))
        try:
            model.inverse_kinematics(Xd)
            why = "its velocity or acceleration is not finite"
        except ModelError as exc:
            why = str(exc).split(": ", 2)[-1]
        return f"the desired pose X_d(t) = {Xd.tolist()} is outside the workspace ({why})"
    return ""


def _resolve_trajectory(default: robotconfig.Trajectory, given: Any) -> robotconfig.Trajectory:
    """simulate()'s trajectory argument: a Trajectory, a TOML file with [trajectory] (e.g. from
    python -m codegen.excitation), or a dict overriding keys of the configured one."""
    if given is None:
        return default
    if isinstance(given, robotconfig.Trajectory):
        return given
    if isinstance(given, (str, Path)):
        return robotconfig.load_trajectory(given)
    if not isinstance(given, dict):
        raise _fail(f"trajectory: expected a dict, a Trajectory or a file, got {_short(given)}")
    known = {"offset", "amplitude", "omega", "terms"}
    unknown = set(given) - known
    if unknown:
        raise _fail(f"trajectory: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    offset = _vector("trajectory.offset", given.get("offset", default.offset), (3,))
    if "terms" in given:
        return robotconfig.trajectory_from_dict(
            {"offset": offset.tolist(), "terms": given["terms"]}, "trajectory")
    try:
        amplitude, omega = default.amplitude, default.omega
    except AttributeError:  # the configured trajectory is not a single sine per coordinate
        amplitude = omega = None
    amplitude = _vector("trajectory.amplitude", given.get("amplitude", amplitude), (3,))
    omega = _vector("trajectory.omega", given.get("omega", omega), (3,))
    return robotconfig.trajectory_from_dict(
        {"offset": offset.tolist(), "amplitude": amplitude.tolist(), "omega": omega.tolist()},
        "trajectory")


def c_trajectory(tr: robotconfig.Trajectory) -> Any:
    """The cffi prm_trajectory of a Trajectory."""
    traj = ffi.new("prm_trajectory *")
    traj.offset = list(tr.offset)
    for j, terms in enumerate(tr.terms):
        if len(terms) > robotconfig.MAX_TRAJECTORY_TERMS:
            raise _fail(f"trajectory: {len(terms)} terms for coordinate {j}, at most "
                        f"{robotconfig.MAX_TRAJECTORY_TERMS}")
        traj.n_terms[j] = len(terms)
        for k, (sin_amp, cos_amp, w) in enumerate(terms):
            traj.s[j][k], traj.c[j][k], traj.w[j][k] = sin_amp, cos_amp, w
    return traj


def simulate(model: Model | RobotConfig | str | Path | None = None, *,
             variant: str | None = None, duration: float | None = None,
             period: float | None = None, noise: float | None = None, seed: int | None = None,
             log_every: int | None = None, theta_hat0: Any = None, X0: Any = None,
             Xdot0: Any = None, force_max: float | None = None,
             trajectory: dict | robotconfig.Trajectory | str | Path | None = None,
             **controller_overrides: Any) -> SimulationResult:
    """Run the paper scenario (MODEL.md section 8) in C; every argument defaults to the config.

    log_every defaults to one sample per millisecond; force_max to limits.force_max. Bad
    arguments raise ModelError (a ValueError) naming the argument and its value, also a
    start X0 or a desired trajectory X_d(0) outside the workspace. A run that leaves the
    workspace (|alpha| >= alpha_max, a limb outside limits.stroke), saturates (|tau_a| >
    force_max), becomes ill-conditioned or diverges stops at that period; the result says
    why, when and where (status, reason, stop_time, stop_X, ...) and keeps the samples
    logged until then.
    """
    model = model if isinstance(model, Model) else Model(model)
    cfg = model.config
    sim = cfg.simulation
    period = sim.period if period is None else _real("period", period, positive=True)
    duration = sim.duration if duration is None else _real("duration", duration,
                                                              positive=True)
    noise = sim.noise if noise is None else _real("noise", noise, nonnegative=True)
    seed = sim.seed if seed is None else _integer("seed", seed, minimum=0,
                                                   maximum=(1 << 64) - 1)
    force_max = cfg.limits.force_max if force_max is None else _real(
        "force_max", force_max, positive=True, allow_inf=True)
    if duration < period:
        raise _fail(f"duration: must be at least one period ({period}), got {duration!r}")
    steps = duration / period
    if not steps <= MAX_STEPS:
        raise _fail(f"duration: {duration!r} s is {steps:.3g} periods of {period} s, more "
                    f"than the {MAX_STEPS} a run can have")
    n_steps = int(round(steps))
    if abs(steps - n_steps) > 1e-6:  # a fraction of a period would be rounded away silently
        raise _fail(f"duration: {duration!r} s is {steps:.6g} periods of {period} s; it must "
                    f"be a whole number of periods (e.g. {n_steps * period:.6g} s)")
    if log_every is None:
        log_every = max(1, round(1e-3 / period))
    log_every = _integer("log_every", log_every, minimum=1, maximum=MAX_STEPS)
    capacity = (n_steps + log_every - 1) // log_every
    log_bytes = capacity * sum(SERIES.values()) * 8
    if log_bytes > MAX_LOG_BYTES:
        raise _fail(f"log_every: {log_every} logs {capacity} samples of {duration} s, "
                    f"{log_bytes / 2**30:.3g} GiB, more than the {MAX_LOG_BYTES / 2**30:g} GiB "
                    f"allowed: use log_every >= "
                    f"{math.ceil(n_steps * sum(SERIES.values()) * 8 / MAX_LOG_BYTES)}")

    controller = Controller(model, variant, theta_hat0, dt=period, **controller_overrides)
    tr = _resolve_trajectory(cfg.trajectory, trajectory)
    traj = c_trajectory(tr)
    Xd0, Vd0, Ad0 = np.empty(3), np.empty(3), np.empty(3)
    st = lib.prm_trajectory_eval(traj, 0.0, ffi.from_buffer("double[]", Xd0),
                                 ffi.from_buffer("double[]", Vd0),
                                 ffi.from_buffer("double[]", Ad0))
    if st:
        raise ModelError(f"trajectory: {tr}: the desired velocity or acceleration "
                         f"overflows ({STATUS.get(st, st)})", st)
    try:
        model.inverse_kinematics(Xd0)
    except ModelError as exc:
        raise ModelError(f"trajectory.offset: the desired pose X_d(0) = {Xd0.tolist()} is "
                         f"outside the workspace: {exc}", exc.status) from None
    X0 = (Xd0 + np.asarray(sim.initial_offset) if X0 is None
          else _vector("X0", _single(X0, "X0", 3), (3,)))
    Xdot0 = np.zeros(3) if Xdot0 is None else _vector("Xdot0", _single(Xdot0, "Xdot0", 3),
                                                      (3,))
    try:
        model.inverse_kinematics(X0)
    except ModelError as exc:
        raise ModelError(f"X0: the start {X0.tolist()} is outside the workspace: {exc}",
                         exc.status) from None

    settings = ffi.new("prm_sim_settings *")
    settings.n_steps, settings.noise, settings.seed = n_steps, noise, seed
    settings.force_max, settings.log_every = force_max, log_every
    buffers = {k: np.full((capacity, w), np.nan) for k, w in SERIES.items()}
    log = ffi.new("prm_log *")
    log.capacity = capacity
    keep = []  # keep the cffi buffers alive for the call
    for k, buf in buffers.items():
        ptr = ffi.from_buffer("double[]", buf)
        keep.append(ptr)
        setattr(log, k, ptr)
    result = ffi.new("prm_sim_result *")
    status = lib.prm_simulate(model.c_model, controller.params, controller.state, traj,
                              settings, ffi.from_buffer("double[]", X0),
                              ffi.from_buffer("double[]", Xdot0), log, result)
    if status in (1, 2, STATUS_DOMAIN) and result.step == 0:
        # Rejected before the first period (everything checked above passed, so this is
        # what only C checks, e.g. a plant theta changed through model.c_model).
        raise _status_error("simulate: invalid settings", status)
    count = log.count
    series = {k: (v[:count, 0] if SERIES[k] == 1 else v[:count]) for k, v in buffers.items()}
    detail = _stop_detail(model, status, result, force_max, traj, period) if status else ""
    return SimulationResult(
        variant=variant or cfg.controller.variant, period=period, noise=noise, seed=seed,
        theta=model.theta.copy(), series=series, status=int(result.status),
        stop_step=int(result.step), stop_time=float(result.t),
        stop_X=np.array(ffi.unpack(result.X, 3)), stop_Xdot=np.array(ffi.unpack(result.Xdot, 3)),
        settings=dict(duration=duration, log_every=log_every, force_max=force_max,
                      **controller_overrides),
        stop_tau_a=np.array(ffi.unpack(result.tau_a, 4)), detail=detail,
        parameters=PARAMETER_SETS[controller.params.parameters])
