"""Excitation trajectory design for identification (finite Fourier series, IPOPT).

Each task coordinate follows X_j(t) = offset_j + sum_l a_jl sin(l w t) + b_jl cos(l w t),
l = 1..L, w = 2 pi / period. The coefficients minimise the condition of the stacked base
regressor A = sum_k Y_b(t_k)^T Y_b(t_k) through the smooth surrogate
log tr(A) + log tr(A^-1) (>= 2 log n, with equality iff cond(A) = 1), subject to the
workspace, the actuator stroke, velocity and acceleration bounds at every sample, and a start
at rest at the offset. `prm-sync excitation --out traj.toml` writes a trajectory
file that `simulate(..., trajectory=...)` and `identify` can use.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync import config
from prm_sync.config import RobotConfig

from . import description, pipeline

#: The Functions the excitation design uses (the base regressor is added from the regressor).
_NEEDED = ("regressor", "inverse_kinematics")
#: Defaults: the workspace of docs/model.md section 8 and moderate motion bounds.
WORKSPACE: dict[str, Any] = {"z": (0.70, 0.80), "angle_max": 0.25}
VELOCITY_MAX = (0.2, 1.0, 1.0)  # m/s, rad/s, rad/s
ACCELERATION_MAX = (2.0, 8.0, 8.0)  # m/s^2, rad/s^2, rad/s^2


@dataclass
class FourierTrajectory:
    """A designed excitation trajectory: offset plus a Fourier series per coordinate.

    X_j(t) = offset_j + sum_k a_jk sin(k w t) + b_jk cos(k w t), k = 1..L.

    Parameters
    ----------
    offset : ndarray, shape (3,)
        The constant part (m, rad, rad).
    omega : float
        The base angular frequency w = 2 pi / period (rad/s).
    a, b : ndarray, shape (3, L)
        Sine and cosine coefficients.
    info : dict
        The design's metrics (IPOPT status, condition number, ...).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.codegen.excitation import FourierTrajectory
    >>> tr = FourierTrajectory(np.array([0.75, 0, 0]), 1.0, np.full((3, 1), 0.01),
    ...                        np.zeros((3, 1)), {})
    >>> tr.evaluate([0.0]).X_d
    array([[0.75, 0.  , 0.  ]])
    """
    offset: np.ndarray  # (3,)
    omega: float  # base angular frequency w = 2 pi / period
    a: np.ndarray  # (3, L) sine coefficients
    b: np.ndarray  # (3, L) cosine coefficients
    info: dict[str, Any] = field(default_factory=dict)

    def trajectory(self) -> config.Trajectory:
        """The same trajectory as a configuration Trajectory (one evaluator for all).

        Returns
        -------
        prm_sync.config.Trajectory
            One [s, c, w] term per harmonic and coordinate.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen.excitation import FourierTrajectory
        >>> tr = FourierTrajectory(np.zeros(3), 2.0, np.ones((3, 2)), np.zeros((3, 2)), {})
        >>> tr.trajectory().terms[0]
        ((1.0, 0.0, 2.0), (1.0, 0.0, 4.0))
        """
        L = self.a.shape[1]
        terms = tuple(tuple((float(self.a[j, k]), float(self.b[j, k]), self.omega * (k + 1))
                            for k in range(L)) for j in range(3))
        return config.Trajectory(tuple(float(v) for v in self.offset), terms)  # type: ignore[arg-type]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pose, velocity and acceleration at some times.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times (s).

        Returns
        -------
        prm_sync.config.TrajectorySample
            ``(X_d, Xdot_d, Xddot_d)``, each of shape (n, 3).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen.excitation import FourierTrajectory
        >>> tr = FourierTrajectory(np.zeros(3), 1.0, np.ones((3, 1)), np.zeros((3, 1)), {})
        >>> tr.evaluate([0.0]).Xdot_d
        array([[1., 1., 1.]])
        """
        return self.trajectory().evaluate(t)

    def to_toml(self) -> str:
        """The trajectory as a TOML trajectory file (``simulate(trajectory=...)`` reads it).

        Returns
        -------
        str
            Comments with the design's metrics, then a [trajectory] table with terms.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen.excitation import FourierTrajectory
        >>> tr = FourierTrajectory(np.zeros(3), 1.0, np.ones((3, 1)), np.zeros((3, 1)), {})
        >>> "[trajectory]" in tr.to_toml()
        True
        """
        lines = ["# Excitation trajectory (prm-sync excitation):",
                 "# X_j(t) = offset_j + sum_k s_k sin(w_k t) + c_k cos(w_k t)",
                 "# terms: per coordinate [z, alpha, beta], a list of [s_k, c_k, w_k].",
                 *(f"# {k}: {v}" for k, v in self.info.items()),
                 "[trajectory]", f"offset = {[float(v) for v in self.offset]}", "terms = ["]
        for row in self.trajectory().terms:
            lines.append("    [" + ", ".join(f"[{s!r}, {c!r}, {w!r}]" for s, c, w in row) + "],")
        lines.append("]")
        return "\n".join(lines) + "\n"


def stacked_condition(base_regressor: ca.Function, X: NDArray[np.float64],
                      V: NDArray[np.float64], A: NDArray[np.float64]) -> float:
    """The condition number of Y_b stacked along samples (Xdot_r = Xdot, Xddot_r = Xddot).

    Parameters
    ----------
    base_regressor : casadi.Function
        Y_b(X, Xdot, Xdot_r, Xddot_r).
    X, V, A : ndarray, shape (n, 3)
        Poses, velocities and accelerations along the trajectory.

    Returns
    -------
    float
        cond of the (3 n, n_base) stacked matrix, columns scaled to unit norm.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import base_parameters
    >>> from prm_sync.codegen.excitation import stacked_condition
    >>> from prm_sync.codegen import description, pipeline
    >>> m = pipeline.build(description.from_config(config.load()), only=("regressor",))
    >>> base_parameters.add_functions(m, base_parameters.compute(m["regressor"]))
    >>> X, V, A = config.load().trajectory.evaluate(np.linspace(0, 8, 50))
    >>> stacked_condition(m["base_regressor"], X, V, A) > 1
    True
    """
    n = X.shape[0]
    Y = np.array(base_regressor.map(n)(X.T, V.T, V.T, A.T))  # 3 x (n_base n)
    nb = Y.shape[1] // n
    stacked = np.vstack([Y[:, nb * k: nb * (k + 1)] for k in range(n)])
    return float(np.linalg.cond(stacked))


def design(cfg: RobotConfig, *, harmonics: int = 5, period: float = 8.0, samples: int = 120,
           seed: int = 1, offset: ArrayLike | None = None, max_iter: int = 200,
           margin: float = 0.02,
           verbose: bool = False) -> FourierTrajectory:
    """Optimise the Fourier coefficients with IPOPT; returns the trajectory and its metrics.

    The bounds are imposed at `samples` instants, shrunk by `margin` (a fraction of each
    range) so that the motion between the instants stays inside the true bounds.

    It minimises log tr(A) + log tr(A^-1) of the stacked base information matrix, within
    the workspace, the stroke and the velocity and acceleration bounds, starting at rest.

    Parameters
    ----------
    cfg : RobotConfig
        The robot.
    harmonics : int, optional
        Harmonics per coordinate.
    period : float, optional
        Period of the trajectory (s).
    samples : int, optional
        Instants at which the bounds and the information matrix are evaluated.
    seed : int, optional
        Seed of the starting coefficients.
    offset : array_like, shape (3,), optional
        The constant part; default the configured trajectory's offset.
    max_iter : int, optional
        IPOPT iterations.
    margin : float, optional
        Fraction of each bound kept free.
    verbose : bool, optional
        Print IPOPT's log.

    Returns
    -------
    FourierTrajectory
        With ``info``: harmonics, period_s, samples, ipopt_status, condition_number.

    Examples
    --------
    A tiny design (the default one takes about 30 s):

    >>> from prm_sync import config
    >>> from prm_sync.codegen import excitation
    >>> tr = excitation.design(config.load(), harmonics=1, samples=10, max_iter=3)
    >>> tr.a.shape, sorted(tr.info)[0]
    ((3, 1), 'condition_number')
    """
    from . import base_parameters

    model = pipeline.build(description.for_config(cfg), only=_NEEDED)
    base = base_parameters.compute(model["regressor"])
    base_parameters.add_functions(model, base)
    Yb_f, ik = model["base_regressor"], model["inverse_kinematics"]
    offset = np.array(cfg.trajectory.offset if offset is None else offset, float)
    offset[0] = np.clip(offset[0], *WORKSPACE["z"])
    L = harmonics
    w0 = 2 * np.pi / period
    t = np.linspace(0.0, period, samples, endpoint=False)
    w = w0 * np.arange(1, L + 1)
    S, Cm = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))

    c = ca.MX.sym("c", 2 * 3 * L)
    a = ca.reshape(c[: 3 * L], L, 3).T  # (3, L)
    b = ca.reshape(c[3 * L:], L, 3).T
    X = ca.repmat(ca.DM(offset).T, samples, 1) + ca.DM(S) @ a.T + ca.DM(Cm) @ b.T
    V = ca.DM(Cm * w) @ a.T - ca.DM(S * w) @ b.T
    Acc = -ca.DM(S * w**2) @ a.T - ca.DM(Cm * w**2) @ b.T

    Yb = Yb_f.map(samples)(X.T, V.T, V.T, Acc.T)  # 3 x (n_base samples)
    nb = base.n_base
    info = ca.MX.zeros(nb, nb)
    for k in range(samples):
        Yk = Yb[:, nb * k: nb * (k + 1)]
        info += Yk.T @ Yk
    info = info / samples + 1e-12 * ca.DM.eye(nb)
    objective = ca.log(ca.trace(info)) + ca.log(ca.trace(ca.inv(info)))

    q = ik.map(samples)(X.T)[0]  # 4 x samples
    shrink = 1.0 - margin
    lo, hi = cfg.limits.stroke
    lo, hi = lo + margin * (hi - lo) / 2, hi - margin * (hi - lo) / 2
    amax = WORKSPACE["angle_max"] * shrink
    z_lo, z_hi = WORKSPACE["z"]
    z_lo, z_hi = z_lo + margin * (z_hi - z_lo) / 2, z_hi - margin * (z_hi - z_lo) / 2
    vmax, accmax = shrink * np.array(VELOCITY_MAX), shrink * np.array(ACCELERATION_MAX)
    g = [ca.vec(X), ca.vec(V), ca.vec(Acc), ca.vec(q),
         ca.sum2(b), (ca.DM(w).T @ a.T).T]  # start at rest at the offset
    lbg = np.concatenate([np.repeat([z_lo, -amax, -amax], samples), np.repeat(-vmax, samples),
                          np.repeat(-accmax, samples), np.full(4 * samples, lo), np.zeros(6)])
    ubg = np.concatenate([np.repeat([z_hi, amax, amax], samples), np.repeat(vmax, samples),
                          np.repeat(accmax, samples), np.full(4 * samples, hi), np.zeros(6)])
    solver = ca.nlpsol("excitation", "ipopt", {"x": c, "f": objective, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 5 if verbose else 0, "print_time": verbose,
                        "ipopt.max_iter": max_iter, "ipopt.sb": "yes"})
    rng = np.random.default_rng(seed)
    c0 = 0.01 * rng.normal(size=c.shape[0]) / np.tile(np.repeat(np.arange(1, L + 1), 1), 6)
    sol = solver(x0=c0, lbg=lbg, ubg=ubg)
    cs = np.array(sol["x"]).ravel()
    a_opt, b_opt = cs[: 3 * L].reshape(3, L), cs[3 * L:].reshape(3, L)
    # The bounds hold at the samples only, and IPOPT may stop early (max_iter): scale each
    # coordinate's oscillation about the offset so that the box holds between samples too
    # (1e-4 below the box: the dense grid's own gaps are below 1e-5 relative).
    dense = FourierTrajectory(offset, w0, a_opt, b_opt).evaluate(
        np.linspace(0, period, max(4000, 50 * samples), endpoint=False))[0] - offset
    lower = np.array([WORKSPACE["z"][0], -WORKSPACE["angle_max"], -WORKSPACE["angle_max"]])
    upper = np.array([WORKSPACE["z"][1], WORKSPACE["angle_max"], WORKSPACE["angle_max"]])
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.minimum(np.where(dense.max(0) > 0, (upper - offset) / dense.max(0), np.inf),
                          np.where(dense.min(0) < 0, (lower - offset) / dense.min(0), np.inf))
    scale = np.minimum(1.0, (1.0 - 1e-4) * room)[:, None]
    traj = FourierTrajectory(offset, w0, a_opt * scale, b_opt * scale)
    Xs, Vs, As = traj.evaluate(np.linspace(0, period, 400, endpoint=False))
    traj.info = {"harmonics": L, "period_s": period, "samples": samples,
                 "ipopt_status": solver.stats()["return_status"],
                 "condition_number": stacked_condition(Yb_f, Xs, Vs, As)}
    return traj


def default_trajectory_condition(cfg: RobotConfig, duration: float = 8.0, n: int = 400) -> float:
    """The condition number of `stacked_condition` along the configured trajectory.

    Parameters
    ----------
    cfg : RobotConfig
        The robot and its trajectory.
    duration : float, optional
        Time span sampled (s).
    n : int, optional
        Samples.

    Returns
    -------
    float

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.excitation import default_trajectory_condition
    >>> default_trajectory_condition(config.load(), n=50) > 1e3
    True
    """
    from . import base_parameters

    model = pipeline.build(description.for_config(cfg), only=_NEEDED)
    base_parameters.add_functions(model, base_parameters.compute(model["regressor"]))
    X, V, A = cfg.trajectory.evaluate(np.linspace(0, duration, n, endpoint=False))
    return stacked_condition(model["base_regressor"], X, V, A)
