"""The closed loop of prm_simulate written out in numpy: the one Python reference.

docs/model.md section 6 (control law) and sections 7-8 (scenario), independent of the C runtime:
the kernels come from callables such as the casadi.Functions of prm_sync.codegen (anything
returning arrays, e.g. casadi DMs), the rest is here:

- `splitmix64`: the disturbance generator (prm_random_uniform in C), and `normal_pairs`, the
  sensor noise's Box-Muller on its draws;
- `rk4_step`: one classical RK4 step of X'' = accel(X, X') (the plant, control held);
- `control_law`: one period of the adaptive robust synchronous controller;
- `closed_loop`: prm_simulate's loop (same law, gains, seed and noise draws), without its
  per-period workspace (stroke) check and its logging.

Sizes follow the configuration: n task coordinates (its trajectory and initial offset) and
m >= n actuators (the Jacobian's rows); H = I - 1 1^T / n.

Used by the tests (C loop against this) and by benchmarks/bench.py (the Python/CasADi loop
that `simulate()` is timed against). Imports numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

MASK64 = (1 << 64) - 1
VARIANTS = ("smc", "high_gain", "high_frequency")  # = prm_sync.config.VARIANTS


def splitmix64(state: int) -> tuple[int, float]:
    """splitmix64 (Steele, Lea, Flood 2014): (new state, uniform in [0, 1)), 53-bit mantissa."""
    state = (state + 0x9E3779B97F4A7C15) & MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    z ^= z >> 31
    return state, (z >> 11) * 2.0**-53


def normal_pairs(state: int, n: int) -> tuple[int, list[float]]:
    """n Gaussian numbers (n even) from splitmix64 draws by Box-Muller, pair by pair:
    sqrt(-2 ln(1 - u1)) cos(2 pi u2), then the same with sin (random_normal in C)."""
    out = []
    for _ in range(n // 2):
        state, u1 = splitmix64(state)
        state, u2 = splitmix64(state)
        r, a = math.sqrt(-2.0 * math.log(1.0 - u1)), 6.283185307179586 * u2
        out += [r * math.cos(a), r * math.sin(a)]
    return state, out


def rk4_step(accel: Callable[[Any, Any], Any], X: Any, V: Any, h: float) -> tuple[Any, Any]:
    """One RK4 step of X'' = accel(X, V), V = X' (as rk4() in prm_control.c).

    Works on anything with + and * (numpy arrays, casadi SX/DM slices)."""
    kx1, kv1 = V, accel(X, V)
    kx2 = V + 0.5 * h * kv1
    kv2 = accel(X + 0.5 * h * kx1, kx2)
    kx3 = V + 0.5 * h * kv2
    kv3 = accel(X + 0.5 * h * kx2, kx3)
    kx4 = V + h * kv3
    kv4 = accel(X + h * kx3, kx4)
    return (X + h / 6 * (kx1 + 2 * kx2 + 2 * kx3 + kx4),
            V + h / 6 * (kv1 + 2 * kv2 + 2 * kv3 + kv4))


class Desired:
    """X_d, Xdot_d, Xddot_d of a configuration's trajectory (offset + sum of s sin + c cos),
    term by term as trajectory_at() in prm_control.c."""

    def __init__(self, trajectory: Any):
        terms = trajectory.terms
        k = max(1, max(len(t) for t in terms))
        # Padded with zero terms, which add exact zeros.
        self.s, self.c, self.w = (np.zeros((len(terms), k)) for _ in range(3))
        for j, row in enumerate(terms):
            for i, (s, c, w) in enumerate(row):
                self.s[j, i], self.c[j, i], self.w[j, i] = s, c, w
        if k == 1:  # one term per coordinate (the paper's sines): no sums
            self.s, self.c, self.w = self.s[:, 0], self.c[:, 0], self.w[:, 0]
        self.offset = np.asarray(trajectory.offset, float)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c, w = self.s, self.c, self.w
        sn, cs = np.sin(w * t), np.cos(w * t)
        pos, vel, acc = s * sn + c * cs, w * (s * cs - c * sn), -(w * w) * (s * sn + c * cs)
        if pos.ndim == 2:
            pos, vel, acc = pos.sum(axis=1), vel.sum(axis=1), acc.sum(axis=1)
        return self.offset + pos, vel, acc


@dataclass
class ControllerState:
    theta_hat: np.ndarray           # estimate (theta, or beta in base mode)
    int_eps: np.ndarray             # integral of the synchronisation error
    Xdot_prev: np.ndarray | None    # measured velocity of the previous period
    theta_hat0: np.ndarray | None = None  # the initial estimate (target of the leakage)


@dataclass(frozen=True)
class Gains:
    P: np.ndarray
    Q: np.ndarray
    K: np.ndarray
    Lambda: np.ndarray
    Gamma: np.ndarray  # one per adapted parameter
    rho: float
    delta: float
    s_min: float
    dt: float
    variant: str
    zero_epsddot: bool
    sigma: float = 0.0  # leakage of the adaptive law (1/s)
    componentwise_smc: bool = False  # AS-SMC: rho sign(S_i) instead of rho S/|S|

    @classmethod
    def of(cls, cfg: Any, variant: str | None = None, independent: Any = None) -> Gains:
        """The configuration's gains; independent: the base parameters' standard indices
        (base-parameter law: Gamma of each base parameter is that of its standard one)."""
        c = cfg.controller
        P, Q, K, Lam, Gamma = (np.asarray(v, float) for v in (c.P, c.Q, c.K, c.Lambda, c.Gamma))
        n_theta = cfg.n_theta  # a description's robot: no cfg.theta(), its sizes
        if Gamma.size == 4:  # per body
            Gamma = np.tile(Gamma, n_theta // 4)
        if independent is not None and Gamma.size == n_theta:
            Gamma = Gamma[list(independent)]
        variant = variant or c.variant
        if variant not in VARIANTS:
            raise ValueError(f"variant: {variant!r}")
        return cls(P, Q, K, Lam, Gamma, float(c.rho), float(c.delta), float(c.smc_s_min),
                   float(cfg.simulation.period), variant, c.epsddot == "zero",
                   float(getattr(c, "sigma", 0.0)),
                   getattr(c, "smc_norm", "euclidean") == "componentwise")


def sync(v: np.ndarray) -> np.ndarray:
    """Synchronisation error H v = (I - 1 1^T / n) v: v minus its mean."""
    return v - v.sum() / float(v.size)


def control_law(fns: Mapping[str, Callable], g: Gains, st: ControllerState, X: np.ndarray,
                Xdot: np.ndarray, X_d: np.ndarray, Xdot_d: np.ndarray, Xddot_d: np.ndarray,
                regressor: str = "regressor") -> tuple[np.ndarray, np.ndarray, float,
                                                       ControllerState]:
    """One period: (tau_a, u, cond(J0^T J0), the next state). fns[regressor] is Y (or Y_b)."""
    e, edot = X_d - X, Xdot_d - Xdot
    eddot = Xddot_d if st.Xdot_prev is None else Xddot_d - (Xdot - st.Xdot_prev) / g.dt
    eps, epsdot = sync(e), sync(edot)
    epsddot = np.zeros(X.size) if g.zero_epsddot else sync(eddot)
    e_star = e + g.P * eps + g.Q * st.int_eps
    edot_star = edot + g.P * epsdot + g.Q * eps
    Xdot_r = Xdot_d + g.P * epsdot + g.Q * eps + g.Lambda * e_star
    Xddot_r = Xddot_d + g.P * epsddot + g.Q * epsdot + g.Lambda * edot_star
    S = Xdot_r - Xdot
    Y = np.asarray(fns[regressor](X, Xdot, Xdot_r, Xddot_r), dtype=float)
    norm_S = math.sqrt(S @ S)
    if g.variant == "high_gain":
        gain = g.rho * g.rho / g.delta
    elif g.variant == "high_frequency":
        # rho = 0 switches the robust term off (also with delta = 0, where the formula is 0/0)
        gain = g.rho * g.rho / max(g.rho * norm_S + g.delta, g.rho * g.s_min) if g.rho else 0.0
    elif g.componentwise_smc:  # per component: rho S_i / max(|S_i|, s_min)
        gain = g.rho / np.maximum(np.abs(S), g.s_min)
    else:
        gain = g.rho / max(norm_S, g.s_min)
    u = Y @ st.theta_hat + g.K * S + gain * S
    tau, cond = fns["actuator_forces"](X, u)
    # theta_hat_dot = Gamma Y^T S - sigma (theta_hat - theta_hat0), forward Euler.
    theta_hat0 = st.theta_hat if st.theta_hat0 is None else st.theta_hat0
    theta_hat = st.theta_hat + g.dt * g.Gamma * (Y.T @ S)
    if g.sigma:
        theta_hat = theta_hat - g.dt * g.sigma * (st.theta_hat - theta_hat0)
    nxt = ControllerState(theta_hat, st.int_eps + g.dt * eps, Xdot, theta_hat0)
    return np.asarray(tau, dtype=float).ravel(), u, float(cond), nxt


@dataclass
class LoopResult:
    X: np.ndarray      # state after the last period
    Xdot: np.ndarray
    log_X: np.ndarray | None = None          # (n_steps, 3): X at the start of each period
    log_u: np.ndarray | None = None          # (n_steps, 3): u of each period
    log_theta_hat: np.ndarray | None = None  # (n_steps, n): the estimate used in each period
    # The exact pair of each period's start (the simulator's identification log): the plant's
    # acceleration there (the first RK4 stage) and the task force behind it, and tau_d.
    log_Xddot: np.ndarray | None = None
    log_F_X: np.ndarray | None = None
    log_tau_d: np.ndarray | None = None


#: The sensor-noise stream's state: the disturbance's seed plus 2^63 (prm_simulate).
SENSOR_STREAM_OFFSET = 1 << 63


def closed_loop(fns: Mapping[str, Callable], cfg: Any, n_steps: int, *,
                variant: str | None = None, noise: float | None = None,
                seed: int | None = None, theta: Any = None, base: Any = None,
                log: bool = True, disturbance_space: str | None = None,
                hold_periods: int = 1, sensor_noise_X: Any = None,
                sensor_noise_Xdot: Any = None) -> LoopResult:
    """prm_simulate's loop for n_steps periods; arguments default to the configuration.

    disturbance_space "task" (tau_d, n draws) or "joint" (d added to tau_a, m draws), redrawn
    every hold_periods periods; sensor_noise_X, sensor_noise_Xdot: standard deviations of the
    Gaussian noise on what the controller sees (6 draws per period from a second splitmix64
    stream, seeded with seed + 2^63). The controller's state keeps the velocity it saw.

    fns: "regressor", "actuator_forces" (tau_a, cond), "jacobian" (J0) and
    "forward_dynamics" (X, Xdot, F_X, theta, wrench), and "base_regressor" with base.
    theta: the plant's parameters (cfg.theta(); required for a configuration that names a
    description, e.g. Model(cfg).theta); the estimate starts at
    simulation.theta_hat_scale * theta. base: an object with P (beta = P theta) and
    independent (codegen.base_parameters.BaseParameters): adapt beta with Y_b.
    The plant: RK4 over each period, control held, F_X = J0^T tau_a - tau_d with tau_d ~
    U[-noise, noise]^3 drawn by splitmix64 after the control. Raises RuntimeError where the
    C run would stop for conditioning (cond > limits.cond_max).
    """
    sim = cfg.simulation
    theta = cfg.theta() if theta is None else np.asarray(theta, float)
    noise = sim.noise if noise is None else noise
    rng = sim.seed if seed is None else seed
    rng_sensor = (rng + SENSOR_STREAM_OFFSET) & MASK64
    space = disturbance_space or getattr(sim, "disturbance_space", "task")
    n_x = len(sim.initial_offset)
    X0 = np.asarray(cfg.trajectory.offset, float)
    n_q = np.asarray(fns["jacobian"](X0), dtype=float).shape[0]
    n_X = np.asarray(getattr(sim, "sensor_noise_X", np.zeros(n_x)) if sensor_noise_X is None
                     else sensor_noise_X, float) * np.ones(n_x)
    n_Xdot = np.asarray(getattr(sim, "sensor_noise_Xdot", np.zeros(n_x)) if sensor_noise_Xdot
                        is None else sensor_noise_Xdot, float) * np.ones(n_x)
    sensed = bool(np.any(n_X > 0) or np.any(n_Xdot > 0))
    tau_d, d = np.zeros(n_x), np.zeros(n_q)
    g = Gains.of(cfg, variant, None if base is None else base.independent)
    regressor = "regressor" if base is None else "base_regressor"
    cond_max = cfg.limits.cond_max
    jacobian, forward_dynamics = fns["jacobian"], fns["forward_dynamics"]
    wrench = np.zeros(6)
    desired = Desired(cfg.trajectory)
    dt = g.dt

    theta_hat = sim.theta_hat_scale * theta
    if base is not None:
        theta_hat = np.asarray(base.P) @ theta_hat
    st = ControllerState(theta_hat, np.zeros(n_x), None, theta_hat.copy())
    X = desired(0.0)[0] + np.asarray(sim.initial_offset, float)
    Xdot = np.zeros(n_x)
    logs: tuple[list, ...] = ([], [], [], [], [], [])
    for k in range(n_steps):
        X_d, Xdot_d, Xddot_d = desired(k * dt)
        X_seen, Xdot_seen = X, Xdot
        if sensed:
            rng_sensor, n = normal_pairs(rng_sensor, 2 * n_x)
            X_seen = X + n_X * np.array(n[:n_x])
            Xdot_seen = Xdot + n_Xdot * np.array(n[n_x:])
        tau_a, u, cond, nxt = control_law(fns, g, st, X_seen, Xdot_seen, X_d, Xdot_d, Xddot_d,
                                          regressor)
        if not cond <= cond_max:
            raise RuntimeError(f"reference loop: cond {cond:g} > cond_max at period {k}")
        theta_hat_used = st.theta_hat
        st = nxt
        if hold_periods <= 1 or k % hold_periods == 0:
            draws = []
            for _ in range(n_q if space == "joint" else n_x):
                rng, r = splitmix64(rng)
                draws.append(noise * (2.0 * r - 1.0))
            if space == "joint":
                d = np.array(draws)
            else:
                tau_d = np.array(draws)
        tau_plant = tau_a + d  # d = 0 in the task space

        def force(Xs, tau_plant=tau_plant, tau_d=tau_d):
            return np.asarray(jacobian(Xs), dtype=float).T @ tau_plant - tau_d

        def plant(Xs, Vs, force=force):
            return np.asarray(forward_dynamics(Xs, Vs, force(Xs), theta, wrench),
                              dtype=float).ravel()

        if log:  # tau_d logged: the task-space disturbance, or -J0^T d in the joint space
            J0 = np.asarray(jacobian(X), dtype=float)
            logged_d = -J0.T @ d if space == "joint" else tau_d
            for series, value in zip(logs, (X, u, theta_hat_used, plant(X, Xdot), force(X),
                                            logged_d)):
                series.append(value)

        X, Xdot = rk4_step(plant, X, Xdot, dt)
    if not log:
        return LoopResult(X, Xdot)
    return LoopResult(X, Xdot, *(np.array(series) for series in logs))
