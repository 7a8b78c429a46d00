"""Excitation trajectory design for identification (finite Fourier series, IPOPT).

Each of the robot's n task coordinates follows X_j(t) = offset_j + sum_l a_jl sin(l w t) +
b_jl cos(l w t), l = 1..L, w = 2 pi / period. The coefficients minimise the condition of the
stacked base regressor A = sum_k Y_b(t_k)^T Y_b(t_k) through the smooth surrogate
log tr(A) + log tr(A^-1) (>= 2 log n_base, with equality iff cond(A) = 1), subject to, at
every sample: the workspace box (`workspace_box`), each actuator's stroke (the description's
per-limb strokes), the velocity and acceleration bounds (`motion_bounds`), and a start at rest
at the offset. The actuator force limits (the minimum-norm actuator forces of the configured
parameters along the trajectory, within ``limits.force_max``) and the conditioning bound
(the runtime's condition estimate of J0^T J0 within ``limits.cond_max``) are added to the
problem when the design without them violates them (they are inactive for most limits, and
costly for a large robot). Finally the whole trajectory is checked on a dense grid, and its
oscillation about the offset scaled down until every bound holds there too.

`prm-sync excitation --config C --out traj.toml` writes a trajectory file that
``prm-sync simulate --config C --trajectory traj.toml`` and `simulate(..., trajectory=...)`
read.
"""

from __future__ import annotations

import contextlib
import logging
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync import config, reporting
from prm_sync.config import RobotConfig

from . import description, pipeline
from .errors import ExcitationError as ExcitationError

#: The Functions the excitation design uses (the base regressor is added from the regressor).
_NEEDED = ("regressor", "inverse_kinematics", "jacobian")
#: The built-in 2RPU-2SPR's box (docs/model.md section 8; descriptions use their coordinate
#: ranges, `workspace_box`).
WORKSPACE: dict[str, Any] = {"z": (0.70, 0.80), "angle_max": 0.25}
#: Velocity and acceleration bounds per unit of a task coordinate (m/s and rad/s; m/s^2 and
#: rad/s^2). A coordinate of another unit gets RANGE_RATES times its range per second
#: (per second squared): what the metre and radian bounds are for the 2RPU-2SPR's box.
VELOCITY_MAX: dict[str, float] = {"m": 0.2, "rad": 1.0}
ACCELERATION_MAX: dict[str, float] = {"m": 2.0, "rad": 8.0}
RANGE_RATES = (2.0, 16.0)



@dataclass
class FourierTrajectory:
    """A designed excitation trajectory: offset plus a Fourier series per coordinate.

    X_j(t) = offset_j + sum_k a_jk sin(k w t) + b_jk cos(k w t), k = 1..L, j = 1..n.

    Parameters
    ----------
    offset : ndarray, shape (n,)
        The constant part (in the coordinates' units, e.g. m, rad).
    omega : float
        The base angular frequency w = 2 pi / period (rad/s).
    a, b : ndarray, shape (n, L)
        Sine and cosine coefficients.
    info : dict
        The design's metrics (IPOPT status, condition number, ...).
    names : tuple of str, optional
        The task coordinates' names (for the file's comment).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.codegen.excitation import FourierTrajectory
    >>> tr = FourierTrajectory(np.array([0.75, 0, 0]), 1.0, np.full((3, 1), 0.01),
    ...                        np.zeros((3, 1)), {})
    >>> tr.evaluate([0.0]).X_d
    array([[0.75, 0.  , 0.  ]])
    """
    offset: np.ndarray  # (n,)
    omega: float  # base angular frequency w = 2 pi / period
    a: np.ndarray  # (n, L) sine coefficients
    b: np.ndarray  # (n, L) cosine coefficients
    info: dict[str, Any] = field(default_factory=dict)
    names: tuple[str, ...] = ()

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
        n, L = self.a.shape
        terms = tuple(tuple((float(self.a[j, k]), float(self.b[j, k]), self.omega * (k + 1))
                            for k in range(L)) for j in range(n))
        return config.Trajectory(tuple(float(v) for v in self.offset), terms)  # type: ignore[arg-type]

    def evaluate(self, t: ArrayLike) -> config.TrajectorySample:
        """The pose, velocity and acceleration at some times.

        Parameters
        ----------
        t : array_like, shape (k,)
            Times (s).

        Returns
        -------
        prm_sync.config.TrajectorySample
            ``(X_d, Xdot_d, Xddot_d)``, each of shape (k, n).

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
        names = self.names or tuple(f"X_{j}" for j in range(self.a.shape[0]))
        lines = ["# Excitation trajectory (prm-sync excitation):",
                 "# X_j(t) = offset_j + sum_k s_k sin(w_k t) + c_k cos(w_k t)",
                 f"# terms: per coordinate [{', '.join(names)}], a list of [s_k, c_k, w_k].",
                 *(f"# {k}: {v}" for k, v in self.info.items()),
                 "[trajectory]", f"offset = {[float(v) for v in self.offset]}", "terms = ["]
        for row in self.trajectory().terms:
            lines.append("    [" + ", ".join(f"[{s!r}, {c!r}, {w!r}]" for s, c, w in row) + "],")
        lines.append("]")
        return "\n".join(lines) + "\n"


def stacked_condition(base_regressor: ca.Function, X: NDArray[np.float64],
                      V: NDArray[np.float64], A: NDArray[np.float64], *,
                      unit_columns: bool = False) -> float:
    """The condition number of Y_b stacked along samples (Xdot_r = Xdot, Xddot_r = Xddot).

    Parameters
    ----------
    base_regressor : casadi.Function
        Y_b(X, Xdot, Xdot_r, Xddot_r).
    X, V, A : ndarray, shape (k, n)
        Poses, velocities and accelerations along the trajectory.
    unit_columns : bool, optional
        Of the stacked matrix with its columns scaled to unit norm (what
        `prm_sync.identification` reports as cond_scaled).

    Returns
    -------
    float
        cond of the (n k, n_base) stacked matrix.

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
    Y = np.array(base_regressor.map(n)(X.T, V.T, V.T, A.T))  # n_x x (n_base n)
    nb = Y.shape[1] // n
    stacked = np.vstack([Y[:, nb * k: nb * (k + 1)] for k in range(n)])
    if unit_columns:
        norms = np.linalg.norm(stacked, axis=0)
        stacked = stacked / np.where(norms > 0, norms, 1.0)
    return float(np.linalg.cond(stacked))


@dataclass(frozen=True)
class Bounds:
    """What an excitation trajectory must stay within (`bounds`).

    Parameters
    ----------
    lower, upper : ndarray, shape (n,)
        The workspace box (`workspace_box`).
    velocity, acceleration : ndarray, shape (n,)
        The largest absolute velocity and acceleration per coordinate (`motion_bounds`).
    stroke : ndarray, shape (m, 2)
        Each actuator's [min, max] (m).
    force_max : ndarray, shape (m,)
        Each actuator's force limit (N; inf: none).
    cond_max : float
        The largest condition estimate ||A||_F ||A^-1||_F of A = J0^T J0.
    names : tuple of str
        The task coordinates.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import excitation
    >>> b = excitation.bounds(config.load())
    >>> b.lower.tolist(), b.stroke.shape, b.force_max.shape
    ([0.7, -0.25, -0.25], (4, 2), (4,))
    """
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    stroke: np.ndarray
    force_max: np.ndarray
    cond_max: float
    names: tuple[str, ...]


def workspace_box(cfg: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """The box an excitation trajectory stays in: the description's coordinate ranges; for
    the built-in 2RPU-2SPR `WORKSPACE` (z in [0.70, 0.80] m, abs(alpha) and abs(beta) <= 0.25 rad).

    Parameters
    ----------
    cfg : RobotConfig
        The robot.

    Returns
    -------
    tuple of (ndarray, ndarray)
        Lower and upper bounds, shape (n,) each.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.excitation import workspace_box
    >>> [v.tolist() for v in workspace_box(config.load())]       # the built-in robot's
    [[0.7, -0.25, -0.25], [0.8, 0.25, 0.25]]
    """
    if cfg.description is None:
        z, amax = WORKSPACE["z"], WORKSPACE["angle_max"]
        return np.array([z[0], -amax, -amax]), np.array([z[1], amax, amax])
    coords = description.for_config(cfg).coordinates
    return (np.array([c.lower for c in coords], float),
            np.array([c.upper for c in coords], float))


def motion_bounds(coordinates: tuple[description.Coordinate, ...]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The velocity and acceleration bounds of task coordinates, by unit.

    `VELOCITY_MAX` and `ACCELERATION_MAX` for a coordinate in m or rad; otherwise
    `RANGE_RATES` times its range per second and per second squared.

    Parameters
    ----------
    coordinates : tuple of Coordinate
        The description's task coordinates.

    Returns
    -------
    tuple of (ndarray, ndarray)
        The largest absolute velocity and acceleration, shape (n,) each.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.excitation import motion_bounds
    >>> v, a = motion_bounds(description.from_config(config.load()).coordinates)
    >>> v.tolist(), a.tolist()
    ([0.2, 1.0, 1.0], [2.0, 8.0, 8.0])
    """
    vel = [VELOCITY_MAX.get(c.unit, RANGE_RATES[0] * (c.upper - c.lower)) for c in coordinates]
    acc = [ACCELERATION_MAX.get(c.unit, RANGE_RATES[1] * (c.upper - c.lower))
           for c in coordinates]
    return np.array(vel, float), np.array(acc, float)


def bounds(cfg: RobotConfig) -> Bounds:
    """Every bound of an excitation trajectory of a robot.

    The box (`workspace_box`), the motion bounds (`motion_bounds`), the per-limb strokes of
    the description, ``limits.force_limits`` (one per actuator) and ``limits.cond_max``.

    Parameters
    ----------
    cfg : RobotConfig
        The robot.

    Returns
    -------
    Bounds

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import excitation
    >>> b = excitation.bounds(config.load())
    >>> b.names, b.stroke[0].tolist(), b.velocity.tolist()
    (('z', 'alpha', 'beta'), [0.5, 1.1], [0.2, 1.0, 1.0])
    """
    desc = description.for_config(cfg)
    lower, upper = workspace_box(cfg)
    vel, acc = motion_bounds(desc.coordinates)
    # One force limit per actuator: `Limits` holds as many as strokes, one per limb.
    fmax = np.array(cfg.limits.force_limits, float)
    return Bounds(lower, upper, vel, acc, np.array([lb.stroke for lb in desc.limbs], float),
                  fmax, float(cfg.limits.cond_max), desc.coordinate_names)


_MODELS: dict[str, tuple[Any, Any]] = {}


def _symbolic(cfg: RobotConfig) -> tuple[Any, Any]:
    """The symbolic model (regressor, inverse kinematics, Jacobian, base regressor) and the
    base parameters of a robot, built once per geometry (design and the default trajectory's
    condition share it)."""
    from . import base_parameters

    key = cfg.geometry_hash()
    if key not in _MODELS:
        desc = description.for_config(cfg)
        model = pipeline.build(desc, only=_NEEDED)
        if cfg.description is None:  # the built-in 2RPU-2SPR's, exactly as generate's
            base = base_parameters.compute(model["regressor"])
        else:
            base = base_parameters.compute(model["regressor"], sample=pipeline.sampler(desc),
                                           theta_names=desc.theta_names)
        base_parameters.add_functions(model, base)
        _MODELS[key] = (model, base)
    return _MODELS[key]


def _smooth_base_regressor(model: Any, base: Any) -> ca.Function:
    """Y_b with the smooth Coulomb friction (``regressor_smooth``'s base columns)."""
    f = model["regressor_smooth"]
    ins = f.sx_in()
    return ca.Function("base_regressor_smooth", ins, [f(*ins)[:, list(base.independent)]])


def _limits_function(model: Any, theta: np.ndarray) -> ca.Function:
    """(X, Xdot, Xddot) -> (tau_a, cond): the minimum-norm actuator forces of the parameters
    theta, tau_a = J0 (J0^T J0)^-1 F_X with F_X = Y(X, Xdot, Xdot, Xddot) theta, and the
    runtime's condition estimate ||A||_F ||A^-1||_F of A = J0^T J0 (prm.c, solve_spd)."""
    reg, jac = model["regressor"], model["jacobian"]
    n = reg.size1_in(0)
    X, V, A = (ca.SX.sym(s, n) for s in ("X", "V", "A"))
    F = reg(X, V, V, A) @ ca.DM(theta)
    J = jac(X)
    M = J.T @ J
    Minv = ca.inv(M)
    tau = J @ (Minv @ F)
    cond = ca.sqrt(ca.sumsqr(M) * ca.sumsqr(Minv))
    return ca.Function("excitation_limits", [X, V, A], [tau, cond])


def _violations(traj: FourierTrajectory, b: Bounds, ik: ca.Function, limits: ca.Function,
                t: np.ndarray) -> dict[str, float]:
    """The worst ratio of each bound along the trajectory at times t (<= 1: it holds)."""
    X, V, A = traj.evaluate(t)
    k = t.size
    q = np.array(ik.map(k)(X.T)[0]).T  # (k, m)
    tau_c = limits.map(k)(X.T, V.T, A.T)
    tau, cond = np.array(tau_c[0]).T, np.array(tau_c[1]).ravel()
    lo, hi = b.stroke[:, 0], b.stroke[:, 1]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    bmid, bhalf = 0.5 * (b.lower + b.upper), 0.5 * (b.upper - b.lower)
    with np.errstate(divide="ignore", invalid="ignore"):
        force = np.where(np.isfinite(b.force_max), np.abs(tau) / b.force_max, 0.0)
    return {"box": float(np.max(np.abs(X - bmid) / bhalf)),
            "stroke": float(np.max(np.abs(q - mid) / half)),
            "velocity": float(np.max(np.abs(V) / b.velocity)),
            "acceleration": float(np.max(np.abs(A) / b.acceleration)),
            "force": float(np.max(force)) if np.all(np.isfinite(tau)) else math.inf,
            "cond": float(np.max(cond) / b.cond_max) if np.all(np.isfinite(cond)) else math.inf}


_log = logging.getLogger(__name__)


class _Iterations(ca.Callback):
    """IPOPT's iteration callback: counts the iterations and reports them as progress."""

    def __init__(self, n_x: int, n_g: int, max_iter: int, progress: reporting.Progress
                 ) -> None:
        ca.Callback.__init__(self)
        self.n_x, self.n_g, self.max_iter, self.progress = n_x, n_g, max_iter, progress
        self.k, self.f = 0, math.nan
        self.construct("excitation_iterations", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> Any:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[Any]) -> list[Any]:
        self.f = float(arg[ca.nlpsol_out().index("f")])
        self.progress.update(self.k, f"iteration {self.k} (at most {self.max_iter}), "
                             f"objective {self.f:.6g}, {self.progress.elapsed:.0f} s")
        self.k += 1
        return [0]


def design(cfg: RobotConfig, *, harmonics: int = 5, period: float = 8.0, samples: int = 120,
           seed: int = 1, offset: ArrayLike | None = None, max_iter: int = 200,
           margin: float = 0.02, column_scaling: bool | None = None,
           verbose: bool = False) -> FourierTrajectory:
    """Optimise the Fourier coefficients with IPOPT; returns the trajectory and its metrics.

    The bounds (`bounds`) are imposed at `samples` instants, shrunk by `margin` (a fraction
    of each range) so that the motion between the instants stays inside the true bounds;
    the result is then checked on a dense grid and its oscillation scaled down where needed.

    It minimises log tr(A) + log tr(A^-1) of the stacked base information matrix, within
    the workspace, the strokes, the velocity and acceleration bounds, the actuator force
    limits and the conditioning bound, starting at rest.

    Parameters
    ----------
    cfg : RobotConfig
        The robot (the built-in 2RPU-2SPR or a configuration naming a description).
    harmonics : int, optional
        Harmonics per coordinate.
    period : float, optional
        Period of the trajectory (s).
    samples : int, optional
        Instants at which the bounds and the information matrix are evaluated.
    seed : int, optional
        Seed of the starting coefficients.
    offset : array_like, shape (n,), optional
        The constant part; default the configured trajectory's offset (clipped into the box).
    max_iter : int, optional
        IPOPT iterations (per solve: a second one runs if the force or conditioning bound
        had to be added).
    margin : float, optional
        Fraction of each bound kept free.
    column_scaling : bool, optional
        Minimise the condition of the information matrix with unit diagonal (D A D, D =
        diag(A)^-1/2: the regressor with unit columns, the condition the identification
        warns about) instead of A's own. Default: for a robot with actuator, damping or
        ten-parameter bodies' parameters, whose columns differ by many decades in size (a
        gear's reflected inertia k^2 Ia against a first moment) so that A's own condition is
        their ratio, not the motion's; the robots of principal bodies keep the design of A
        they always had.
    verbose : bool, optional
        Print IPOPT's log, on stderr. Without it each solve's iterations are reported as
        progress (`prm_sync.reporting.Progress`) to this module's logger at INFO: shown by
        ``prm-sync excitation``, silent in a program that does not show INFO records.

    Returns
    -------
    FourierTrajectory
        With ``info``: harmonics, period_s, samples, ipopt_status, condition_number, then
        the peak actuator force (N) and Jacobian condition estimate along the trajectory,
        the worst ratio to each bound ("bounds_used"), the condition number with unit
        columns ("condition_number_unit_columns"), the bounds added to the problem
        because the first design broke them ("added_bounds", if any) and the scale applied
        to fit the bounds between the samples ("scaled_to_fit", if any).

    Raises
    ------
    ExcitationError
        For a bad option, an offset of another length or outside the strokes or force
        limits, or force limits of another length than the actuators.

    Examples
    --------
    A tiny design (the default one takes about 30 s):

    >>> from prm_sync import config
    >>> from prm_sync.codegen import excitation
    >>> tr = excitation.design(config.load(), harmonics=1, samples=10, max_iter=3)
    >>> tr.a.shape, sorted(tr.info)[0]
    ((3, 1), 'actuator_force_peak_N')
    """
    from prm_sync.config.settings import BOUNDS, shown

    for option, value in (("harmonics", harmonics), ("samples", samples), ("period", period),
                          ("max_iter", max_iter)):
        why = BOUNDS[f"excitation_{option}"].problem(value)
        if why is not None:
            raise ExcitationError(f"{option}: {why}, got {shown(value)}")
    if not (isinstance(margin, (int, float)) and 0 <= margin < 1):
        raise ExcitationError(f"margin: expected a number in [0, 1), got {shown(margin)}")
    b = bounds(cfg)
    n = b.lower.size
    given = offset
    try:
        offset = np.array(cfg.trajectory.offset if given is None else given, float).ravel()
    except (TypeError, ValueError):
        offset = np.zeros(0)
    if offset.shape != (n,) or not np.all(np.isfinite(offset)):
        raise ExcitationError(f"offset: expected {n} finite numbers (one per coordinate: "
                              f"{', '.join(b.names)}), got {shown(given)}")
    model, base = _symbolic(cfg)  # after the checks: it takes seconds
    Yb_f, ik = model["base_regressor"], model["inverse_kinematics"]
    offset = np.clip(offset, b.lower, b.upper)
    limits = _limits_function(model, description.for_config(cfg).theta())
    at_rest = _violations(FourierTrajectory(offset, 1.0, np.zeros((n, 1)), np.zeros((n, 1))),
                          b, ik, limits, np.zeros(1))
    bad = {k: v for k, v in at_rest.items() if not v <= 1.0}
    if bad:
        raise ExcitationError(f"{cfg.source}: the offset {offset.tolist()} itself violates "
                              + ", ".join(f"the {k} bound ({v:.3g} x its limit)"
                                          for k, v in bad.items())
                              + "; move the offset of the configured [trajectory] (or "
                              "give design(offset=...))")
    L = harmonics
    w0 = 2 * np.pi / period
    t = np.linspace(0.0, period, samples, endpoint=False)
    w = w0 * np.arange(1, L + 1)
    S, Cm = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))

    c = ca.MX.sym("c", 2 * n * L)
    a = ca.reshape(c[: n * L], L, n).T  # (n, L)
    bc = ca.reshape(c[n * L:], L, n).T
    X = ca.repmat(ca.DM(offset).T, samples, 1) + ca.DM(S) @ a.T + ca.DM(Cm) @ bc.T
    V = ca.DM(Cm * w) @ a.T - ca.DM(S * w) @ bc.T
    Acc = -ca.DM(S * w**2) @ a.T - ca.DM(Cm * w**2) @ bc.T

    kinds = description.for_config(cfg).theta_kinds
    if column_scaling is None:
        column_scaling = any(k not in ("mass", "inertia") for k in kinds)
    # The smooth Coulomb friction (the controllers', tanh(qdot / width)) in the objective:
    # sign(qdot) has no derivative, so IPOPT would not see what a reversal adds.
    Yd_f = (_smooth_base_regressor(model, base) if "regressor_smooth" in model.functions
            else Yb_f)
    Yb = Yd_f.map(samples)(X.T, V.T, V.T, Acc.T)  # n x (n_base samples)
    nb = base.n_base
    info = ca.MX.zeros(nb, nb)
    for k in range(samples):
        Yk = Yb[:, nb * k: nb * (k + 1)]
        info += Yk.T @ Yk
    info = info / samples
    if column_scaling:
        d = 1.0 / ca.sqrt(ca.diag(info) + 1e-300)
        info = info * (d @ d.T)
    info = info + 1e-12 * ca.DM.eye(nb)
    objective = ca.log(ca.trace(info)) + ca.log(ca.trace(ca.inv(info)))

    q = ik.map(samples)(X.T)[0]  # m x samples
    shrink = 1.0 - margin
    lo, hi = b.stroke[:, 0], b.stroke[:, 1]
    lo, hi = lo + margin * (hi - lo) / 2, hi - margin * (hi - lo) / 2
    x_lo = b.lower + margin * (b.upper - b.lower) / 2
    x_hi = b.upper - margin * (b.upper - b.lower) / 2
    vmax, accmax = shrink * b.velocity, shrink * b.acceleration
    g = [ca.vec(X), ca.vec(V), ca.vec(Acc), ca.vec(q),
         ca.sum2(bc), (ca.DM(w).T @ a.T).T]  # start at rest at the offset
    lbg = [np.repeat(x_lo, samples), np.repeat(-vmax, samples), np.repeat(-accmax, samples),
           np.tile(lo, samples), np.zeros(2 * n)]
    ubg = [np.repeat(x_hi, samples), np.repeat(vmax, samples), np.repeat(accmax, samples),
           np.tile(hi, samples), np.zeros(2 * n)]
    rng = np.random.default_rng(seed)
    c0 = 0.01 * rng.normal(size=c.shape[0]) / np.tile(np.arange(1, L + 1), 2 * n)

    solves = [0]

    def solve(g: list[Any], lbg: list[np.ndarray], ubg: list[np.ndarray]
              ) -> tuple[np.ndarray, str]:
        solves[0] += 1
        what = "excitation: IPOPT" + (" (with the force and conditioning bounds)"
                                      if solves[0] > 1 else "")
        progress = reporting.Progress(what, max_iter, logger=_log)
        g_all = ca.vertcat(*g)
        monitor = _Iterations(c.shape[0], g_all.shape[0], max_iter, progress)
        solver = ca.nlpsol("excitation", "ipopt",
                           {"x": c, "f": objective, "g": g_all},
                           {"ipopt.print_level": 5 if verbose else 0, "print_time": verbose,
                            "ipopt.max_iter": max_iter, "ipopt.sb": "yes",
                            "iteration_callback": monitor})
        # IPOPT's own log (verbose) goes where casadi prints, Python's stdout: sent to stderr,
        # so that stdout holds the command's results only.
        with contextlib.redirect_stdout(sys.stderr):
            sol = solver(x0=c0, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
        stats = solver.stats()
        status = str(stats["return_status"])
        progress.finish(f"{status} after {stats.get('iter_count', monitor.k)} iterations, "
                        f"objective {float(sol['f']):.6g}, {progress.elapsed:.1f} s")
        return np.array(sol["x"]).ravel(), status

    def split(cs: np.ndarray) -> FourierTrajectory:
        return FourierTrajectory(offset, w0, cs[: n * L].reshape(n, L),
                                 cs[n * L:].reshape(n, L), names=b.names)

    cs, status = solve(g, lbg, ubg)
    # The force and conditioning bounds, only if the design without them breaks them.
    seen = _violations(split(cs), b, ik, limits, t)
    added = [k for k in ("force", "cond") if not seen[k] <= shrink]
    if added:
        tau_cond = limits.map(samples)(X.T, V.T, Acc.T)
        g += [ca.vec(tau_cond[0]), ca.vec(tau_cond[1])]
        finite_f = np.where(np.isfinite(b.force_max), shrink * b.force_max, np.inf)
        lbg += [np.tile(-finite_f, samples), np.zeros(samples)]
        ubg += [np.tile(finite_f, samples), np.full(samples, shrink * b.cond_max)]
        cs, status = solve(g, lbg, ubg)
    a_opt, b_opt = split(cs).a, split(cs).b
    # The bounds hold at the samples only, and IPOPT may stop early (max_iter): scale each
    # coordinate's oscillation about the offset so that the box holds between samples too
    # (1e-4 below the box: the dense grid's own gaps are below 1e-5 relative).
    dense_t = np.linspace(0, period, max(4000, 50 * samples), endpoint=False)
    dense = FourierTrajectory(offset, w0, a_opt, b_opt).evaluate(dense_t)[0] - offset
    lower, upper = b.lower, b.upper
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.minimum(np.where(dense.max(0) > 0, (upper - offset) / dense.max(0), np.inf),
                          np.where(dense.min(0) < 0, (lower - offset) / dense.min(0), np.inf))
    scale = np.minimum(1.0, (1.0 - 1e-4) * room)[:, None]
    traj = FourierTrajectory(offset, w0, a_opt * scale, b_opt * scale, names=b.names)
    # The other bounds between the samples: the whole oscillation scaled down (bisection;
    # the offset at rest satisfies them) until they hold on the dense grid.
    common = 1.0
    if max(_violations(traj, b, ik, limits, dense_t).values()) > 1.0:
        low, high = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (low + high)
            trial = FourierTrajectory(offset, w0, traj.a * mid, traj.b * mid)
            if max(_violations(trial, b, ik, limits, dense_t).values()) <= 1.0 - 1e-4:
                low = mid
            else:
                high = mid
        common = low
        traj = FourierTrajectory(offset, w0, traj.a * common, traj.b * common, names=b.names)
    final = _violations(traj, b, ik, limits, dense_t)
    Xs, Vs, As = traj.evaluate(np.linspace(0, period, 400, endpoint=False))
    tau_c = limits.map(dense_t.size)(*(v.T for v in traj.evaluate(dense_t)))
    traj.info = {"harmonics": L, "period_s": period, "samples": samples,
                 "ipopt_status": status,
                 "condition_number": stacked_condition(Yb_f, Xs, Vs, As),
                 "condition_number_unit_columns": stacked_condition(Yb_f, Xs, Vs, As,
                                                                    unit_columns=True),
                 "actuator_force_peak_N": float(np.max(np.abs(np.array(tau_c[0])))),
                 "jacobian_condition_peak": float(np.max(np.array(tau_c[1]))),
                 "bounds_used": {k: float(f"{v:.4g}") for k, v in final.items()}}
    if added:
        traj.info["added_bounds"] = added
    if common < 1.0:
        traj.info["scaled_to_fit"] = common
    return traj


def default_trajectory_condition(cfg: RobotConfig, duration: float = 8.0, n: int = 400, *,
                                 unit_columns: bool = False) -> float:
    """The condition number of `stacked_condition` along the configured trajectory.

    Parameters
    ----------
    cfg : RobotConfig
        The robot and its trajectory.
    duration : float, optional
        Time span sampled (s).
    n : int, optional
        Samples.
    unit_columns : bool, optional
        With the columns scaled to unit norm (`stacked_condition`).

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
    model, _ = _symbolic(cfg)
    X, V, A = cfg.trajectory.evaluate(np.linspace(0, duration, n, endpoint=False))
    return stacked_condition(model["base_regressor"], X, V, A, unit_columns=unit_columns)
