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

from robotconfig import N_THETA, VARIANTS, RobotConfig

from ._lib import ffi, lib
from .model import STATUS, Model, ModelError, _array

_F64 = np.dtype(np.float64)
_S3 = (3,)
STATUS_SATURATED = 9
STATUS[STATUS_SATURATED] = "PRM_ERR_SATURATED"

#: Logged series and their widths per sample.
SERIES = {"t": 1, "X": 3, "Xdot": 3, "X_d": 3, "e": 3, "eps": 3, "e_star": 3, "S": 3, "u": 3,
          "q": 4, "q_d": 4, "tau_a": 4, "tau_a_d": 4, "theta_hat": N_THETA}
LABELS = {"smc": "AS-SMC", "high_gain": "AS-High-Gain", "high_frequency": "AS-High-Frequency"}


def controller_params(cfg: RobotConfig, variant: str | None = None, **overrides: Any) -> Any:
    """A cffi `prm_controller_params` from the configuration (keyword overrides: rho, ...)."""
    c = cfg.controller
    values = {"P": c.P, "Q": c.Q, "K": c.K, "Lambda": c.Lambda, "rho": c.rho,
              "delta": c.delta, "s_min": c.smc_s_min, "Gamma": c.Gamma,
              "dt": cfg.simulation.period, "variant": variant or c.variant,
              "epsddot": c.epsddot}
    unknown = set(overrides) - set(values)
    if unknown:
        raise ValueError(f"unknown controller setting(s): {sorted(unknown)}")
    values.update(overrides)
    if values["variant"] not in VARIANTS:
        raise ValueError(f"variant: expected one of {', '.join(VARIANTS)}, "
                         f"got {values['variant']!r}")
    if values["epsddot"] not in ("backward_difference", "zero"):
        raise ValueError(f"epsddot: expected backward_difference or zero, "
                         f"got {values['epsddot']!r}")
    p = ffi.new("prm_controller_params *")
    for name in ("P", "Q", "K", "Lambda", "Gamma"):
        vec = np.asarray(values[name], dtype=float).ravel()
        want = N_THETA if name == "Gamma" else 3
        if vec.shape != (want,):
            raise ValueError(f"{name}: expected {want} values, got {vec.shape[0]}")
        setattr(p, name, list(vec))
    for name in ("rho", "delta", "s_min", "dt"):
        setattr(p, name, float(values[name]))
    p.variant = VARIANTS.index(values["variant"])
    p.epsddot = 0 if values["epsddot"] == "backward_difference" else 1
    return p


def _status_error(what: str, status: int) -> ModelError:
    text = ffi.string(lib.prm_status_string(status)).decode()
    return ModelError(f"{what}: {text} ({STATUS.get(status, status)})", status)


class Controller:
    """One adaptive robust synchronous controller with its own state (C `controller_step`)."""

    def __init__(self, model: Model, variant: str | None = None, theta_hat0: Any = None,
                 **overrides: Any):
        self.model = model
        self.params = controller_params(model.config, variant, **overrides)
        self.state = ffi.new("prm_controller_state *")
        th0 = (model.config.simulation.theta_hat_scale * model.theta if theta_hat0 is None
               else _array(theta_hat0, "theta_hat0", (N_THETA,))[0][0])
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
        """Actuator forces tau_a (4,) for one period; advances the controller state."""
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
            ptrs = [fb("double[]", _array(a, n, (3,))[0][0])
                    for a, n in zip((X, Xdot, X_d, Xdot_d, Xddot_d), names)]
        status = lib.prm_controller_step(self._model_c, self.params, self.state, *ptrs,
                                         self._tau_ptr, self.signals)
        if status:
            raise _status_error(f"controller_step at X = {np.asarray(X).tolist()}", status)
        return self._tau.copy()


@dataclass
class SimulationResult:
    """Time series of one closed-loop run, and how it ended."""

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
    def reason(self) -> str:
        """Why the run stopped, in words."""
        if self.ok:
            return "completed"
        text = ffi.string(lib.prm_status_string(self.status)).decode()
        return (f"{text} ({STATUS.get(self.status, self.status)}) at t = {self.stop_time:.4f} s "
                f"(period {self.stop_step}), X = {np.round(self.stop_X, 6).tolist()}, "
                f"Xdot = {np.round(self.stop_Xdot, 6).tolist()}")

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
            stop_time=self.stop_time, stop_X=self.stop_X, stop_Xdot=self.stop_Xdot).items()}
        np.savez_compressed(path, **meta, **self.series)

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        d = np.load(path)
        return cls(variant=str(d["variant"]), period=float(d["period"]), noise=float(d["noise"]),
                   seed=int(d["seed"]), theta=d["theta"],
                   series={k: d[k] for k in SERIES}, status=int(d["status"]),
                   stop_step=int(d["stop_step"]), stop_time=float(d["stop_time"]),
                   stop_X=d["stop_X"], stop_Xdot=d["stop_Xdot"])


def simulate(model: Model | RobotConfig | str | Path | None = None, *,
             variant: str | None = None, duration: float | None = None,
             period: float | None = None, noise: float | None = None, seed: int | None = None,
             log_every: int | None = None, theta_hat0: Any = None, X0: Any = None,
             Xdot0: Any = None, force_max: float = 1e5, trajectory: dict | None = None,
             **controller_overrides: Any) -> SimulationResult:
    """Run the paper scenario (MODEL.md section 8) in C; every argument defaults to the config.

    log_every defaults to one sample per millisecond. A run that leaves the workspace,
    saturates (|tau_a| > force_max) or diverges stops there; the result says why and keeps
    the samples logged until then.
    """
    model = model if isinstance(model, Model) else Model(model)
    cfg = model.config
    sim = cfg.simulation
    period = sim.period if period is None else float(period)
    duration = sim.duration if duration is None else float(duration)
    noise = sim.noise if noise is None else float(noise)
    seed = sim.seed if seed is None else int(seed)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period: must be a positive number of seconds, got {period!r}")
    if not (math.isfinite(duration) and duration >= period):
        raise ValueError(f"duration: must be at least one period ({period}), got {duration!r}")
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise: must be a non-negative number, got {noise!r}")
    if seed < 0:
        raise ValueError(f"seed: must be a non-negative integer, got {seed!r}")
    if log_every is None:
        log_every = max(1, round(1e-3 / period))
    if int(log_every) < 1:
        raise ValueError(f"log_every: must be at least 1, got {log_every!r}")
    n_steps = int(round(duration / period))

    controller = Controller(model, variant, theta_hat0, dt=period, **controller_overrides)
    traj_cfg = dict(offset=cfg.trajectory.offset, amplitude=cfg.trajectory.amplitude,
                    omega=cfg.trajectory.omega) | (trajectory or {})
    traj = ffi.new("prm_trajectory *")
    for name in ("offset", "amplitude", "omega"):
        setattr(traj, name, list(_array(traj_cfg[name], f"trajectory.{name}", (3,))[0][0]))
    Xd0 = np.asarray(traj_cfg["offset"], float)
    X0 = (Xd0 + np.asarray(sim.initial_offset) if X0 is None else _array(X0, "X0", (3,))[0][0])
    Xdot0 = np.zeros(3) if Xdot0 is None else _array(Xdot0, "Xdot0", (3,))[0][0]

    settings = ffi.new("prm_sim_settings *")
    settings.n_steps, settings.noise, settings.seed = n_steps, noise, seed
    settings.force_max, settings.log_every = float(force_max), int(log_every)
    capacity = (n_steps + log_every - 1) // log_every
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
    if status and result.step == 0 and log.count == 0 and status in (1, 2, 7):
        raise _status_error("simulate: invalid settings", status)
    count = log.count
    series = {k: (v[:count, 0] if SERIES[k] == 1 else v[:count]) for k, v in buffers.items()}
    return SimulationResult(
        variant=variant or cfg.controller.variant, period=period, noise=noise, seed=seed,
        theta=model.theta.copy(), series=series, status=int(result.status),
        stop_step=int(result.step), stop_time=float(result.t),
        stop_X=np.array(ffi.unpack(result.X, 3)), stop_Xdot=np.array(ffi.unpack(result.Xdot, 3)),
        settings=dict(duration=duration, log_every=log_every, force_max=force_max,
                      **controller_overrides))
