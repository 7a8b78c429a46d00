"""Closed-loop simulation in C: `simulate` (one run, one C call) and `simulate_many` (runs in
lockstep, one C call).

A run's settings are one `RunSettings` (prm_sync.run_settings); its plan, checked against
the robot and laid out for C, is a `RunPlan` (prm_sync.run_plan); the controller is
`Controller` (prm_sync.controller). Their names are importable from here as before
(``from prm_sync.simulation import Controller, Stop, c_trajectory, ...``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from prm_sync.config import RobotConfig

from .controller import PARAMETER_SETS, Controller, controller_params
from .errors import ModelError
from .model import Model
from .results import SimulationResult
from .run_plan import (
    INTERRUPTIBLE_FROM,
    MAX_LOG_BYTES,
    RunPlan,
    Stop,
    c_trajectory,
    lanes,
    plan,
    run_plans,
)
from .run_settings import RunSettings

__all__ = ["INTERRUPTIBLE_FROM", "MAX_LOG_BYTES", "PARAMETER_SETS", "Controller", "RunPlan",
           "RunSettings", "SimulationResult", "Stop", "c_trajectory", "controller_params",
           "lanes", "plan", "run_plans", "simulate", "simulate_many"]


def simulate(model: Model | RobotConfig | str | Path | None = None,
             settings: RunSettings | None = None, *, stop: Stop | None = None,
             **overrides: Any) -> SimulationResult:
    """Run a closed-loop simulation in C: the paper scenario (docs/model.md section 8) by default.

    Every period of ``period`` seconds the controller computes the actuator forces from the
    state (as the sensors report it); the plant (the model with its theta) is integrated by
    RK4 over the period with the forces held and F_X = J0(X)^T tau_a - tau_d, where the
    disturbance tau_d ~ U[-noise, noise]^3 is drawn from a generator seeded by ``seed``.
    Every setting defaults to the configuration (``model.config``), over which a
    `scenario` applies first.

    Parameters
    ----------
    model : Model, RobotConfig, str, Path or None, optional
        The model, or a configuration (or its TOML path) to make one; None: the paper's
        robot.
    settings : RunSettings, optional
        The run's settings (`prm_sync.run_settings.RunSettings`: every field, with its
        meaning); None: the configuration's.
    stop : Stop, optional
        ``stop.set()`` from another thread ends the run (``ERR_INTERRUPTED``).
    **overrides
        Fields of `RunSettings` replacing those of `settings`: ``scenario``, ``variant``,
        ``duration``, ``period``, ``noise``, ``seed``, ``log_every``, ``theta_hat0``,
        ``theta_hat_scale``, ``X0``, ``initial_offset``, ``Xdot0``, ``force_max``,
        ``trajectory``, ``disturbance_space``, ``disturbance_hold``, ``sensor_noise_X``,
        ``sensor_noise_Xdot``, ``disturbance`` (a given disturbance sequence, replayed:
        see `RunSettings`) and the controller settings ``P``, ``Q``, ``K``, ``Lambda``,
        ``rho``, ``delta``, ``s_min``, ``Gamma``, ``sigma``, ``epsddot``, ``parameters``,
        ``smc_norm`` (as for `controller_params`). Another keyword is refused, named.

    Returns
    -------
    SimulationResult
        The logged series (``r.t``, ``r.e``, ``r.tau_a``, ...) and how the run ended:
        ``r.ok``, ``r.status``, ``r.reason``, ``r.stop_time``, ``r.stop_X``.

    Raises
    ------
    ModelError
        For a bad or unknown setting (named, with its value; a ModelError is a ValueError),
        an unknown scenario, a start X0 or a desired X_d(0) outside the workspace, or
        settings the C library rejects.

    Notes
    -----
    The open choices of the paper (docs/model.md section 8) are the settings
    `disturbance_space`, `disturbance_hold`, `sensor_noise_X`, `sensor_noise_Xdot` and the
    controller setting ``smc_norm``. A run that leaves the workspace (abs(alpha) >=
    alpha_max, a limb outside ``limits.stroke``), saturates (abs(tau_a) > force_max),
    becomes ill-conditioned or diverges is not an exception: it stops at that period, and
    the result says why, when and where, and keeps the samples logged until then (``r.ok``
    is False). Ctrl-C stops a run with status ``ERR_INTERRUPTED``.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> r = simulate(variant="high_frequency", noise=10.0, duration=0.5)
    >>> r.ok, r.reason, r.t.shape, r.e.shape, r.tau_a.shape
    (True, 'completed', (500,), (500, 3), (500, 4))
    >>> bool(abs(r.e[-1, 0]) < abs(r.e[0, 0]))       # the z error shrinks
    True

    With a `RunSettings`, changed with `dataclasses.replace` or keywords:

    >>> from prm_sync.run_settings import RunSettings
    >>> s = RunSettings(variant="smc", duration=0.05)
    >>> simulate(settings=s, noise=0.0).noise
    0.0
    """
    p = plan(model, settings, **overrides)
    return p.result(p.run(stop))


def simulate_many(runs: Any, *, stop: Stop | None = None) -> list[SimulationResult]:
    """Several closed-loop simulations in one C call, advanced in lockstep.

    Each run is exactly the run `simulate` makes with the same arguments (the same checks,
    statuses, logs and results, to rounding: the same operations on each run's values), but
    up to `lanes()` runs advance together, one control period at a time, and the plant,
    regressor and actuator-force kernels of a period are evaluated for all of them in one
    call of vectorised lane kernels. A run that ends frees its lane for the next one. For
    a study of many runs this is faster than one `simulate` call per run (``make bench``).

    A run does not depend on the runs in step with it (bit for bit). "To rounding": the lane
    kernels are compiled apart from the single-point ones and may round the last bit
    differently (FMA contraction), which AS-SMC's switching term can amplify over a long run
    (the 8-s scenario without disturbance: 2.8e-4 relative in u, 1.1e-9 in X).

    Parameters
    ----------
    runs : iterable of dict, RunSettings or RunPlan
        Per run, the keyword arguments of `simulate` (``model``, ``settings``, and fields of
        `RunSettings`), except ``stop``; or a `RunSettings` (of the paper's robot); or a
        `RunPlan` (`plan`). The models must be of one compiled robot (their parameters may
        differ: each run's model is its plant).
    stop : Stop, optional
        Set from another thread to stop every run still going (``ERR_INTERRUPTED``).

    Returns
    -------
    list of SimulationResult
        One per run, in order.

    Raises
    ------
    ModelError
        For a run's bad argument, as `simulate` raises it, with the run's index
        (``runs[2]: ...``); then no run is made.
    ValueError
        If `runs` is not an iterable of runs (one run's dict, a string and None are
        refused whole), or a run's setting is bad (named as above).

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.simulation import simulate_many
    >>> runs = [dict(duration=0.05, seed=s, noise=10.0) for s in range(6)]
    >>> many = simulate_many(runs)
    >>> [r.ok for r in many]
    [True, True, True, True, True, True]
    >>> one = simulate(duration=0.05, seed=4, noise=10.0)
    >>> bool(abs(many[4].e - one.e).max() <= 1e-12)
    True
    """
    if isinstance(runs, (str, bytes, dict)) or not isinstance(runs, Iterable):
        raise ModelError(f"runs: expected a list of dicts of simulate's keyword arguments, got "
                         f"{type(runs).__name__}")
    plans = []
    for i, run in enumerate(runs):
        try:
            plans.append(_plan_of(run))
        except ValueError as exc:  # ModelError, or a setting's own error
            raise ModelError(f"runs[{i}]: {exc}", getattr(exc, "status", 0)) from None
    statuses = run_plans(plans, stop)
    results = []
    for i, (p, status) in enumerate(zip(plans, statuses)):
        try:
            results.append(p.result(status))
        except ModelError as exc:  # refused by the C checks before its first period
            raise ModelError(f"runs[{i}]: {exc}", exc.status) from None
    return results


def _plan_of(run: Any) -> RunPlan:
    """The plan of one of simulate_many's runs: a dict of simulate's keywords, a RunSettings or
    a RunPlan."""
    if isinstance(run, RunPlan):
        return run
    if isinstance(run, RunSettings):
        return plan(None, run)
    if not isinstance(run, dict):
        raise ModelError(f"expected a dict of simulate's keyword arguments, got "
                         f"{type(run).__name__}")
    if "stop" in run:
        raise ModelError("stop: give one Stop to simulate_many, not one per run")
    return plan(**run)
