"""Redundancy resolution with actuator limits and a preload, in C (``prm_distribute.h``).

For a robot with m actuators and n task coordinates (m >= n), `distribute` gives the
actuator efforts tau that produce a task force F = J0^T tau (J0 = dq/dX, the Jacobian of
`Model.jacobian`, the matrix of the minimum-norm `Model.actuator_forces`), within the limits
tau_min <= tau <= tau_max, nearest to a preload p in the weighted norm:

    minimise sum_i w_i (tau_i - p_i)^2  subject to  J0^T tau = F,  tau_min <= tau <= tau_max.

The preload is the effort each actuator should carry where the task needs none: its
projection onto the null space of J0^T is an internal (antagonistic) force; a positive
``tau_min`` keeps an actuator loaded. For a one-dimensional null space (the paper's robot:
4 actuators, 3 coordinates) the solution is in closed form; for more, a dual active-set
method with a proven iteration bound (`iteration_bound`). docs/redundancy.md explains it.
The controllers use it with the run setting ``distribution = "limits"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .arrays import single
from .errors import ModelError, Status, status_name
from .model import Model
from .run_settings import DISTRIBUTIONS, check_setting

if TYPE_CHECKING:
    from prm_sync.config import RobotConfig

__all__ = ["DISTRIBUTIONS", "METHODS", "Distribution", "distribute", "distribute_at",
           "distribution_defaults", "distribution_params", "iteration_bound", "set_distribution"]

#: ``method``: the closed form for a null space of dimension <= 1 and the active set
#: otherwise ("auto"), or the active-set method always ("active_set", for cross-checks);
#: the order of PRM_DISTRIBUTE_AUTO, PRM_DISTRIBUTE_ACTIVE_SET.
METHODS = ("auto", "active_set")


@dataclass(frozen=True)
class Distribution:
    """The efforts of one `distribute` call and what the solver did.

    Attributes
    ----------
    tau : ndarray, shape (m,)
        The actuator efforts (N, or N m for a rotary actuator).
    iterations : int
        Active-set steps taken (0 for the closed form).
    bound : int
        The iteration bound that applied (`iteration_bound`, or a smaller max_iterations).
    active : int
        Actuators at one of their limits.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.distribute import distribute_at
    >>> model = Model()
    >>> X = [0.75, 0.0, 0.0]
    >>> r = distribute_at(model, X, model.gravity(X), tau_min=0.0, preload=[-100.0, 100.0,
    ...                                                                    -100.0, 100.0])
    >>> r.tau.round(2).tolist(), r.active, r.iterations, r.bound
    ([0.0, 85.53, 0.0, 85.53], 2, 0, 18)
    """

    tau: NDArray[np.float64]
    iterations: int
    bound: int
    active: int


def _per_actuator(name: str, value: Any, n: int) -> Any:
    """One number for every actuator: n copies; a sequence of one: n copies; else as given
    (checked by the caller)."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return [value] * n
    if isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) == 1 and len(value) == 1:
        return [value[0]] * n
    return value


def _broadcast(value: Any, name: str, n: int, default: float) -> NDArray[np.float64]:
    """One value for every actuator or one per actuator, as floats (None: `default`)."""
    if value is None:
        return np.full(n, default)
    a = None
    if not isinstance(value, (str, bytes, bool)):
        try:
            a = np.asarray(value, dtype=float)
        except (ValueError, TypeError):  # words, ragged lists, objects
            a = None
    if a is None or a.ndim > 1 or a.size not in (1, n):
        raise ModelError(f"{name}: expected one number or {n} (one per actuator), got "
                         f"{value!r}")
    return np.broadcast_to(a.reshape(-1), (n,)).astype(float)


def distribution_params(model: Model, *, tau_min: ArrayLike | None = None,
                        tau_max: ArrayLike | None = None, preload: ArrayLike = 0.0,
                        weights: ArrayLike = 1.0, max_iterations: int = 0,
                        method: str = "auto") -> Any:
    """The C settings (``prm_distribution``) of a distribution, checked.

    Parameters
    ----------
    model : Model
        The model (its C library and sizes; its force limits are the default limits).
    tau_min, tau_max : float or array_like, shape (m,), optional
        The limits (N, N m); -inf / inf for none. Default: -force_max and force_max of
        ``model.config.limits.force_limits``.
    preload : float or array_like, shape (m,), optional
        The efforts p the norm is measured from (0: the minimum-norm efforts).
    weights : float or array_like, shape (m,), optional
        The weights w > 0 of the norm.
    max_iterations : int, optional
        A smaller iteration limit of the active-set method (0: `iteration_bound`).
    method : {"auto", "active_set"}, optional
        The closed form where the null space is one-dimensional, or the active set always.

    Returns
    -------
    cffi object
        A ``prm_distribution *``.

    Raises
    ------
    ModelError
        For a bad shape or value (the C checks: tau_min > tau_max, a weight not > 0, ...),
        the message naming it.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.distribute import distribution_params
    >>> d = distribution_params(Model(), tau_max=500.0, tau_min=-500.0, preload=100.0)
    >>> d.tau_max[0], d.preload[3], d.weight[1]
    (500.0, 100.0, 1.0)
    """
    n = model.n_q
    force = np.asarray(model.config.limits.force_limits, dtype=float)
    lo = -force if tau_min is None else _broadcast(tau_min, "tau_min", n, 0.0)
    hi = force if tau_max is None else _broadcast(tau_max, "tau_max", n, 0.0)
    values = {"tau_min": lo, "tau_max": hi, "preload": _broadcast(preload, "preload", n, 0.0),
              "weight": _broadcast(weights, "weights", n, 1.0)}
    if method not in METHODS:
        raise ModelError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) \
            or not 0 <= max_iterations <= 2**31 - 1:
        raise ModelError(f"max_iterations: expected an integer >= 0, got {max_iterations!r}")
    d = model.ffi.new("prm_distribution *")
    for name, v in values.items():
        setattr(d, name, v.tolist())
    d.max_iterations = int(max_iterations)
    d.method = METHODS.index(method)
    status = model.lib.prm_distribution_check(d)
    if status:
        raise ModelError(f"distribution: {model.status_text(status)} ({status_name(status)}): "
                         + _problem(values), status)
    return d


def _problem(v: dict[str, NDArray[np.float64]]) -> str:
    """Which setting the C check refused, with its values."""
    if np.any(v["tau_min"] == np.inf) or np.any(v["tau_max"] == -np.inf):
        return (f"tau_min = inf or tau_max = -inf (tau_min = {v['tau_min'].tolist()}, "
                f"tau_max = {v['tau_max'].tolist()})")
    if np.any(v["tau_min"] > v["tau_max"]):
        return f"tau_min = {v['tau_min'].tolist()} above tau_max = {v['tau_max'].tolist()}"
    if not np.all(v["weight"] > 0):
        return f"weights must be positive, got {v['weight'].tolist()}"
    bad = [k for k, a in v.items() if np.any(np.isnan(a)) or
           (k in ("preload", "weight") and not np.all(np.isfinite(a)))]
    return f"{', '.join(bad)} not finite" if bad else "see prm_distribute.h"


def _result(model: Model, status: int, tau: NDArray[np.float64], info: Any,
            what: str) -> Distribution:
    if status:
        raise ModelError(f"{what}: {model.status_text(status)} ({status_name(status)})", status)
    return Distribution(tau, int(info.iterations), int(info.bound), int(info.active))


def distribute(model: Model, J0: ArrayLike, F: ArrayLike, **settings: Any) -> Distribution:
    """The actuator efforts within the limits that produce F = J0^T tau (``prm_distribute``).

    Parameters
    ----------
    model : Model
        The model whose C library solves (its sizes n_q, n_x).
    J0 : array_like, shape (m, n)
        The Jacobian dq/dX (`Model.jacobian`), m = n_q rows, n = n_x columns.
    F : array_like, shape (n_x,)
        The task force (N, N m).
    **settings
        tau_min, tau_max, preload, weights, max_iterations, method: as for
        `distribution_params`.

    Returns
    -------
    Distribution
        tau and the solver's iterations, bound and active limits.

    Raises
    ------
    ModelError
        For bad settings or arguments; ``status`` ``ERR_INFEASIBLE`` if no efforts within the
        limits produce F, ``ERR_ITERATION_LIMIT`` if max_iterations was too small,
        ``ERR_ILL_CONDITIONED`` for a rank-deficient J0.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.distribute import distribute
    >>> model = Model()
    >>> X = np.array([0.75, 0.05, -0.02]); J0 = model.jacobian(X); F = model.gravity(X)
    >>> free = distribute(model, J0, F, tau_min=-np.inf, tau_max=np.inf)
    >>> bool(np.allclose(free.tau, model.actuator_forces(X, F)))   # the pseudo-inverse
    True
    >>> tight = distribute(model, J0, F, tau_max=0.95 * free.tau.max())
    >>> bool(np.allclose(J0.T @ tight.tau, F)), bool(tight.tau.max() <= 0.95 * free.tau.max())
    (True, True)
    """
    d = distribution_params(model, **settings)
    ffi = model.ffi
    J = np.ascontiguousarray(J0, dtype=float)
    if J.shape != (model.n_q, model.n_x):
        raise ModelError(f"J0: expected shape ({model.n_q}, {model.n_x}), got {J.shape}")
    f = single(F, "F", model.n_x)
    tau = np.empty(model.n_q)
    info = ffi.new("prm_distribute_info *")
    status = model.lib.prm_distribute(ffi.from_buffer("double[]", J),
                                      ffi.from_buffer("double[]", f),
                                      d, ffi.from_buffer("double[]", tau), info)
    return _result(model, status, tau, info, "distribute")


def distribute_at(model: Model, X: ArrayLike, F: ArrayLike, **settings: Any) -> Distribution:
    """`distribute` at a pose X, J0 = J0(X), with the checks of `Model.actuator_forces`
    (``prm_distribute_forces``).

    Parameters
    ----------
    model : Model
        The model.
    X : array_like, shape (n_x,)
        The pose.
    F : array_like, shape (n_x,)
        The task force.
    **settings
        As for `distribution_params`.

    Returns
    -------
    Distribution

    Raises
    ------
    ModelError
        As `distribute`, and for a pose outside the workspace or an ill-conditioned J0^T J0.

    Examples
    --------
    The 2RPU-2SPR's null space pairs limbs 1, 3 against 2, 4: a preload of limbs 2 and 4
    pushing against 1 and 3 is an internal force; a lower limit of 0 keeps every limb pushing.

    >>> from prm_sync import Model
    >>> from prm_sync.distribute import distribute_at
    >>> model = Model()
    >>> X = [0.75, 0.0, 0.0]; F = model.gravity(X)
    >>> model.actuator_forces(X, F).round(2)
    array([42.77, 42.77, 42.77, 42.77])
    >>> distribute_at(model, X, F, preload=[-100.0, 100.0, -100.0, 100.0]).tau.round(2)
    array([-57.23, 142.77, -57.23, 142.77])
    >>> r = distribute_at(model, X, F, preload=[-100.0, 100.0, -100.0, 100.0], tau_min=0.0)
    >>> r.tau.round(2), r.active
    (array([ 0.  , 85.53,  0.  , 85.53]), 2)
    """
    d = distribution_params(model, **settings)
    ffi = model.ffi
    x, f = single(X, "X", model.n_x), single(F, "F", model.n_x)
    tau = np.empty(model.n_q)
    info = ffi.new("prm_distribute_info *")
    status = model.lib.prm_distribute_forces(model.c_model, ffi.from_buffer("double[]", x),
                                             ffi.from_buffer("double[]", f), d,
                                             ffi.from_buffer("double[]", tau), info)
    return _result(model, status, tau, info, f"distribute_at X = {x.tolist()}")


def iteration_bound(model: Model) -> int:
    """The active-set method's iteration bound for the robot: (k + 1) (1 + sum_{j=1..k}
    C(m, j) 2^j) with m actuators and k = m - n (``prm_distribute_max_iterations``).

    Parameters
    ----------
    model : Model
        The model.

    Returns
    -------
    int

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.distribute import iteration_bound
    >>> iteration_bound(Model())            # m = 4, k = 1: 2 (1 + 4 * 2)
    18
    """
    return int(model.lib.prm_distribute_max_iterations())


def distribution_defaults(cfg: RobotConfig) -> dict[str, Any]:
    """The distribution settings of `prm_sync.simulation.controller_params` a configuration
    gives (its ``[controller]`` distribution, preload and force_min; the pseudo-inverse
    where it has none).

    Parameters
    ----------
    cfg : RobotConfig
        The configuration.

    Returns
    -------
    dict
        distribution, preload, force_min and force_max (None: the configuration's limits).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.distribute import distribution_defaults
    >>> distribution_defaults(config.load())["distribution"]
    'pseudo-inverse'
    """
    c = cfg.controller
    return {"distribution": c.distribution, "preload": c.preload, "force_min": c.force_min,
            "force_max": None}


def set_distribution(model: Model, params: Any, values: dict[str, Any]) -> None:
    """Fill a ``prm_controller_params``'s distribution and dist from controller settings.

    Parameters
    ----------
    model : Model
        The model.
    params : cffi object
        The ``prm_controller_params *`` to fill.
    values : dict
        distribution ("pseudo-inverse" or "limits"), preload, force_min and force_max (None:
        0, -force_max and the configured force limits).

    Raises
    ------
    ModelError
        For an unknown distribution, a preload or force_min given with the pseudo-inverse
        (it would have no effect), or limits the C check refuses (named).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.simulation import controller_params
    >>> p = controller_params(Model(), distribution="limits", force_min=0.0, preload=50.0)
    >>> p.distribution, p.dist.tau_min[0], p.dist.tau_max[0], p.dist.preload[0]
    (1, 0.0, 100000.0, 50.0)
    """
    mode = values["distribution"]
    if not isinstance(mode, str) or mode not in DISTRIBUTIONS:
        raise ModelError(f"distribution: expected one of {', '.join(DISTRIBUTIONS)}, "
                         f"got {mode!r}")
    params.distribution = DISTRIBUTIONS.index(mode)
    if mode == "pseudo-inverse":
        for key in ("preload", "force_min"):
            if values[key] is not None:
                raise ModelError(f"{key}: has no effect with distribution = 'pseudo-inverse' "
                                 f"(give distribution = 'limits'), got {values[key]!r}")
        return
    n = model.n_q
    if values["force_max"] is None:
        hi = np.asarray(model.config.limits.force_limits, dtype=float)
    else:
        given = _per_actuator("force_max", values["force_max"], n)
        if np.ndim(given) != 1 or len(given) != n:
            raise ModelError(f"force_max: expected one number or {n} (one per actuator), got "
                             f"{given!r}")
        hi = np.array([check_setting("force_max", v) for v in given])
    lo = -hi if values["force_min"] is None else np.array(
        check_setting("force_min", _per_actuator("force_min", values["force_min"], n),
                      sizes=(n,)))
    preload = np.zeros(n) if values["preload"] is None else np.array(
        check_setting("preload", _per_actuator("preload", values["preload"], n), sizes=(n,)))
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ModelError(f"force_min: actuator {i} ({float(lo[i])!r}) above its force_max "
                         f"({float(hi[i])!r}); force_min = {lo.tolist()}, force_max = "
                         f"{hi.tolist()}", Status.ERR_DOMAIN)
    d = distribution_params(model, tau_min=lo, tau_max=hi, preload=preload)
    params.dist = d[0]
