"""The plan of a closed-loop run: its settings checked against the robot and laid out for C.

`plan` makes a `RunPlan` from a model and a `RunSettings` (every check that needs the robot
happens here: the lengths of the vectors, the duration against the period, the start and
the desired motion in the workspace, the size of the log); `RunPlan.run` makes its one C
call (``prm_simulate``), `run_plans` makes the C call of several in lockstep
(``prm_simulate_many``, `prm_sync.simulate_many` and the sweep use it), and
`RunPlan.result` reads the result. `prm_sync.simulate` is ``plan(...).result(plan.run())``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync import config, theta_layout
from prm_sync.config import DISTURBANCE_SPACES, RobotConfig
from prm_sync.config.settings import BOUNDS, MAX_STEPS

from .arrays import short, single, vector
from .controller import PARAMETER_SETS, Controller, status_error, stop_detail
from .errors import ModelError, Status, status_name
from .model import Model
from .results import SimulationResult, series_widths
from .run_settings import RunSettings, check_setting

#: Largest log simulate() allocates (bytes): beyond it, ask for a larger log_every.
MAX_LOG_BYTES = 1 << 30

__all__ = ["INTERRUPTIBLE_FROM", "MAX_LOG_BYTES", "RunPlan", "Stop", "c_trajectory", "lanes",
           "plan", "run_plans"]


def resolve_trajectory(default: config.Trajectory, given: Any,
                        names: tuple[str, ...]) -> config.Trajectory:
    """simulate()'s trajectory argument: a Trajectory, a TOML file with [trajectory] (e.g. from
    python -m codegen.excitation), or a dict overriding keys of the configured one; of as
    many coordinates as the robot's task coordinates (names)."""
    n = len(names)  # one offset and one term list per task coordinate
    if given is None:
        return default
    if isinstance(given, config.Trajectory):
        if len(given.offset) != n or len(given.terms) != n:
            raise ModelError(f"trajectory: {len(given.offset)} offsets and {len(given.terms)} term "
                        f"lists, the robot has {n} task coordinates ({', '.join(names)})")
        return given
    if isinstance(given, (str, Path)):
        return config.load_trajectory(given, n, names)
    if not isinstance(given, dict):
        raise ModelError(f"trajectory: expected a dict, a Trajectory or a file, got {short(given)}")
    known = {"offset", "amplitude", "omega", "terms"}
    unknown = set(given) - known
    if unknown:
        raise ModelError(f"trajectory: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    offset = vector("trajectory.offset", given.get("offset", default.offset), (n,))
    if "terms" in given:
        return config.trajectory_from_dict(
            {"offset": offset.tolist(), "terms": given["terms"]}, "trajectory", n, names)
    configured: tuple[Any, Any]
    try:
        configured = default.amplitude, default.omega
    except AttributeError:  # the configured trajectory is not a single sine per coordinate
        configured = None, None
    amplitude = vector("trajectory.amplitude", given.get("amplitude", configured[0]), (n,))
    omega = vector("trajectory.omega", given.get("omega", configured[1]), (n,))
    return config.trajectory_from_dict(
        {"offset": offset.tolist(), "amplitude": amplitude.tolist(), "omega": omega.tolist()},
        "trajectory", n, names)


#: Runs of fewer periods take well under 0.2 s and run in the calling thread.
INTERRUPTIBLE_FROM = 20_000


class Stop:
    """A request, from another thread, that a running simulation stop: `simulate(...,
    stop=s)`, then `s.set()` makes the C loop return within one period with
    PRM_ERR_INTERRUPTED and the samples logged so far (set before the run starts: it stops
    at its first period). The sweep's wall-clock limit per run uses it.

    Examples
    --------
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.simulation import Stop
    >>> s = Stop()
    >>> s.set()                       # before the run: it stops at its first period
    >>> r = simulate(Model(), duration=1.0, stop=s)
    >>> r.stop_time, len(r.t)        # stopped at t = 0, nothing logged
    (0.0, 0)
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._flags: list[Any] = []
        self.requested = False

    def set(self) -> None:
        """Ask the simulations given this Stop to end (thread-safe; idempotent).

        Examples
        --------
        >>> from prm_sync.simulation import Stop
        >>> s = Stop()
        >>> s.set(); s.requested
        True
        """
        with self._lock:
            self.requested = True
            for flag in self._flags:
                flag[0] = 1

    def _attach(self, flag: Any) -> None:
        with self._lock:
            self._flags.append(flag)
            if self.requested:
                flag[0] = 1


def _run_interruptibly(fn: Any, args: tuple[Any, ...], settings: Any, ffi: Any, n_steps: int,
                       stop: Stop | None = None) -> int:
    """fn(*args) (prm_simulate or prm_simulate_many), stoppable with Ctrl-C: a long run goes
    to a worker thread while the main thread waits; SIGINT (KeyboardInterrupt) sets the
    runs' interrupt flag (of settings: one prm_sim_settings or a list), which the C loop
    reads every period, so it returns within one period with PRM_ERR_INTERRUPTED and the
    samples logged so far."""
    flag = ffi.new("int *")
    for s in settings if isinstance(settings, list) else [settings]:
        s.interrupt = flag
    if stop is not None:
        stop._attach(flag)
    if n_steps < INTERRUPTIBLE_FROM or threading.current_thread() is not threading.main_thread():
        return int(fn(*args))
    out: list[int] = []
    done = threading.Event()  # (an interrupted Thread.join may not wait again: an Event does)

    def work() -> None:
        try:
            out.append(int(fn(*args)))
        finally:
            done.set()

    threading.Thread(target=work, daemon=True, name="prm_simulate").start()
    try:
        while not done.wait(0.05):
            pass
    except KeyboardInterrupt:
        flag[0] = 1
        done.wait()
    return out[0]


def c_trajectory(model: Model, tr: config.Trajectory) -> Any:
    """The C desired trajectory (``prm_trajectory``) of a `prm_sync.config.Trajectory`.

    Parameters
    ----------
    model : Model
        The model whose C library the trajectory is for.
    tr : prm_sync.config.Trajectory
        The trajectory: an offset and sine/cosine terms per coordinate.

    Returns
    -------
    cffi object
        A ``prm_trajectory *``.

    Raises
    ------
    ValueError
        If a coordinate has more than ``config.MAX_TRAJECTORY_TERMS`` terms.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.simulation import c_trajectory
    >>> model = Model()
    >>> traj = c_trajectory(model, model.config.trajectory)
    >>> list(traj.n_terms)
    [1, 1, 1]
    """
    traj = model.ffi.new("prm_trajectory *")
    traj.offset = list(tr.offset)
    for j, terms in enumerate(tr.terms):
        if len(terms) > config.MAX_TRAJECTORY_TERMS:
            raise ModelError(f"trajectory: {len(terms)} terms for coordinate {j}, at most "
                             f"{config.MAX_TRAJECTORY_TERMS}")
        traj.n_terms[j] = len(terms)
        for k, (sin_amp, cos_amp, w) in enumerate(terms):
            traj.s[j][k], traj.c[j][k], traj.w[j][k] = sin_amp, cos_amp, w
    return traj


@functools.lru_cache(maxsize=1)
def lanes() -> int:
    """How many runs `simulate_many` advances at once (PRM_LANES of the compiled library).

    Returns
    -------
    int
        4 on x86-64 and AArch64 (a vector register of doubles), 1 elsewhere.

    Examples
    --------
    >>> from prm_sync.simulation import lanes
    >>> lanes() >= 1
    True
    """
    return int(Model().lib.PRM_LANES)


def given_disturbance(value: Any, n_steps: int, hold: int, space: str, n_x: int,
                      n_q: int) -> np.ndarray:
    """A given disturbance (the setting ``disturbance``) as one row per period, shape
    (n_steps, width): width n_x in the task space, n_q in the joint space; rows per draw
    (with a hold of h > 1 periods, ceil(n_steps / h) of them) are repeated h times.

    Parameters
    ----------
    value : array_like
        The setting's value.
    n_steps : int
        The run's periods.
    hold : int
        Periods a draw is held (0 or 1: every period).
    space : {"task", "joint"}
        Where the disturbance acts.
    n_x, n_q : int
        The robot's task coordinates and actuators.

    Returns
    -------
    ndarray, shape (n_steps, width)
        A C-contiguous float64 copy.

    Raises
    ------
    ModelError
        Naming the setting, for a value that is not a 2-D array of numbers of one of the
        accepted shapes, or a value that is not finite (its row and column).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.run_plan import given_disturbance
    >>> given_disturbance(np.ones((2, 3)), 4, 2, "task", 3, 4).shape   # per draw, held 2
    (4, 3)
    """
    width = n_q if space == "joint" else n_x
    h = max(int(hold), 1)
    n_draws = -(-n_steps // h)
    shapes = f"({n_steps}, {width}) (one row per period)"
    if h > 1:
        shapes += f" or ({n_draws}, {width}) (one row per draw, held {h} periods)"
    try:
        a = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise ModelError(f"disturbance: expected an array of numbers of shape {shapes} for "
                         f"disturbance_space = {space!r}, got {short(value)}") from None
    if a.ndim != 2 or a.shape[1] != width or a.shape[0] not in (n_steps, n_draws):
        raise ModelError(f"disturbance: expected shape {shapes} for disturbance_space = "
                         f"{space!r}, got shape {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise ModelError(f"disturbance: row {i}, column {j} is {a[i, j]!r}: every value must be "
                         f"finite", Status.ERR_NONFINITE)
    if a.shape[0] != n_steps:
        a = np.repeat(a, h, axis=0)[:n_steps]
    return np.ascontiguousarray(a)


def _sensor_noise(name: str, value: Any, n_x: int) -> tuple[float, ...]:
    """One standard deviation for every coordinate, or one per coordinate."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = [value] * n_x
    elif isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) == 1 and len(value) == 1:
        value = [value[0]] * n_x
    return check_setting(name, value, sizes=(n_x,))  # type: ignore[no-any-return]


@dataclasses.dataclass
class RunPlan:
    """One run, checked against its robot and ready for C (made by `plan`).

    Its C arguments and buffers are made once; `run` (one run) or `run_plans` (several in
    lockstep) makes the C call, `result` reads the samples and how the run ended.

    Parameters
    ----------
    model : Model
        The plant (and the controller's model).
    settings : RunSettings
        The run's settings, its scenario's filled in (`RunSettings.resolved`).
    controller : Controller
        The controller, its state initialised.
    traj : cffi object
        The C desired trajectory (``prm_trajectory *``).
    c_settings : cffi object
        The C run settings (``prm_sim_settings *``).
    X0, Xdot0 : ndarray, shape (n_x,)
        The start.
    log : cffi object
        The C log (``prm_log *``) over `buffers`.
    c_result : cffi object
        Where C writes how the run ended (``prm_sim_result *``).
    buffers : dict of ndarray
        The logged series, by name.
    keep : list
        The cffi buffers to keep alive for the call.
    n_steps : int
        The run's control periods.
    traj_config : prm_sync.config.Trajectory
        The desired motion.
    meta : dict
        What the result records (variant, period, noise, seed, force_max, settings).

    Examples
    --------
    >>> from prm_sync.run_plan import plan
    >>> p = plan(duration=0.05, noise=10.0)
    >>> p.n_steps, p.settings.noise
    (500, 10.0)
    >>> p.result(p.run()).ok
    True
    """

    model: Model
    settings: RunSettings
    controller: Controller
    traj: Any
    c_settings: Any
    X0: np.ndarray
    Xdot0: np.ndarray
    log: Any
    c_result: Any
    buffers: dict[str, np.ndarray]
    keep: list[Any]
    n_steps: int
    traj_config: Any
    meta: dict[str, Any]

    def args(self) -> tuple[Any, ...]:
        """The arguments of ``prm_simulate`` for this run.

        Returns
        -------
        tuple
            (model, params, state, trajectory, settings, X0, Xdot0, log, result) as cffi
            objects.

        Examples
        --------
        >>> from prm_sync.run_plan import plan
        >>> len(plan(duration=0.05).args())
        9
        """
        ffi = self.model.ffi
        return (self.model.c_model, self.controller.params, self.controller.state, self.traj,
                self.c_settings, ffi.from_buffer("double[]", self.X0),
                ffi.from_buffer("double[]", self.Xdot0), self.log, self.c_result)

    def run(self, stop: Stop | None = None) -> int:
        """Make the run: one call of ``prm_simulate`` (stoppable with Ctrl-C or `stop`).

        Parameters
        ----------
        stop : Stop, optional
            Set from another thread to end the run (``ERR_INTERRUPTED``).

        Returns
        -------
        int
            The C status (0: completed); `result` reads the run.

        Examples
        --------
        >>> from prm_sync.run_plan import plan
        >>> plan(duration=0.05).run()
        0
        """
        return _run_interruptibly(self.model.lib.prm_simulate, self.args(), self.c_settings,
                                  self.model.ffi, self.n_steps, stop)

    def result(self, status: int, stopped_by: tuple[str, str] | None = None
               ) -> SimulationResult:
        """The SimulationResult of the run, once C returned `status`.

        Parameters
        ----------
        status : int
            What `run` (or `run_plans`) returned for this plan.
        stopped_by : (str, str), optional
            Who stopped the run and their message, for a stop the caller saw (the closed-loop
            driver: a RunStopped raised by the user's plant): the result's status_text and
            detail instead of the status's description and `~prm_sync.controller.stop_detail`.
            The status is then a stop of the run, never a rejection of its settings.

        Returns
        -------
        SimulationResult

        Raises
        ------
        ModelError
            If C refused the run before its first period (what only C checks, e.g. a plant
            theta changed through ``model.c_model``).

        Examples
        --------
        >>> from prm_sync.run_plan import plan
        >>> p = plan(duration=0.05)
        >>> p.result(p.run()).t.shape
        (50,)
        """
        model, ffi, result, m = self.model, self.model.ffi, self.c_result, self.meta
        n_x = model.n_x
        widths = series_widths(n_x, model.n_q, model.n_theta)
        if stopped_by is None and result.step == 0 and \
                status in (Status.ERR_NULL, Status.ERR_NONFINITE, Status.ERR_DOMAIN):
            # Rejected before the first period (everything checked above passed, so this
            # is what only C checks, e.g. a plant theta changed through model.c_model).
            raise status_error(model, "simulate: invalid settings", status)
        count = self.log.count
        series = {k: (v[:count, 0] if widths[k] == 1 else v[:count])
                  for k, v in self.buffers.items()}
        if stopped_by is not None:
            text, detail = stopped_by
        elif status:
            text = model.status_text(int(result.status))
            detail = stop_detail(model, status, result, m["force_max"], self.traj)
        else:
            text, detail = "", ""
        base = model.base_map
        return SimulationResult(
            variant=m["variant"], period=m["period"], noise=m["noise"], seed=m["seed"],
            theta=model.theta.copy(), series=series, status=int(result.status),
            stop_step=int(result.step), stop_time=float(result.t),
            stop_X=np.array(ffi.unpack(result.X, n_x)),
            stop_Xdot=np.array(ffi.unpack(result.Xdot, n_x)),
            settings=m["settings"],
            stop_tau_a=np.array(ffi.unpack(result.tau_a, model.n_q)), detail=detail,
            parameters=PARAMETER_SETS[self.controller.params.parameters],
            status_text=text,
            theta_names=tuple(model.library.meta.THETA_NAMES), base_names=base.names,
            base_independent=base.independent, base_P=base.P,
            task_coordinates=model.task_coordinates, coordinate_units=model.coordinate_units,
            actuator_units=model.actuator_units, theta_units=_theta_units(model))


def _theta_units(model: Model) -> tuple[str, ...]:
    """The units of the model's standard parameters, saved with each result (its table's
    column names: `prm_sync.result_data`)."""
    from .identification.regression import parameter_units

    return parameter_units(model)[0]


def run_plans(plans: list[RunPlan], stop: Stop | None = None) -> list[int]:
    """Make several planned runs in one C call (``prm_simulate_many``), in lockstep.

    Up to `lanes` runs advance together, one control period at a time; a run that ends
    frees its lane for the next. Each run is the run `RunPlan.run` makes, to rounding (see
    `prm_sync.simulation.simulate_many`).

    Parameters
    ----------
    plans : list of RunPlan
        The runs, of one compiled robot (their plants' parameters may differ).
    stop : Stop, optional
        Set from another thread to stop every run still going (``ERR_INTERRUPTED``).

    Returns
    -------
    list of int
        Each run's C status, in order; ``plans[i].result(status)`` reads it.

    Raises
    ------
    ModelError
        If the plans' models are of different compiled robots (``runs[i]: ...``).

    Examples
    --------
    >>> from prm_sync.run_plan import plan, run_plans
    >>> plans = [plan(duration=0.05, seed=s) for s in range(3)]
    >>> run_plans(plans)
    [0, 0, 0]
    >>> [p.result(0).seed for p in plans]
    [0, 1, 2]
    """
    if not plans:
        return []
    lib, ffi = plans[0].model.lib, plans[0].model.ffi
    for i, p in enumerate(plans):
        if p.model.lib is not lib:
            raise ModelError(f"runs[{i}]: its model is of another compiled robot than "
                             f"runs[0]'s ({p.model.library.origin} against "
                             f"{plans[0].model.library.origin}): simulate them separately")
    runs = ffi.new("prm_sim_run[]", len(plans))
    keep = []
    for c, p in zip(runs, plans):
        (c.model, c.params, c.state, c.traj, c.settings, x0, xdot0, c.log,
         c.result) = p.args()
        keep += [x0, xdot0]
        c.X0, c.Xdot0 = x0, xdot0
    # The call's length is every run's periods over the lanes, not the longest run's: many
    # short runs are one long call, which must be interruptible too.
    periods = max(max(p.n_steps for p in plans), sum(p.n_steps for p in plans) // lanes())
    status = _run_interruptibly(lib.prm_simulate_many, (runs, len(plans)),
                                [p.c_settings for p in plans], ffi, periods, stop)
    if status:  # only for arguments the plans never make (NULL, n < 0)
        raise ModelError(f"simulate_many: {status_name(status)}", status)
    return [int(p.c_result.status) for p in plans]


def plan(model: Model | RobotConfig | str | Path | None = None,
         settings: RunSettings | None = None, **overrides: Any) -> RunPlan:
    """The plan of one run: its settings checked against the robot, its C arguments made.

    Parameters
    ----------
    model : Model, RobotConfig, str, Path or None, optional
        The plant, or a configuration (or its TOML path) to make one; None: the paper's
        robot.
    settings : RunSettings, optional
        The run's settings; None: the configuration's.
    **overrides
        Fields of `RunSettings` replacing those of `settings` (checked by name).

    Returns
    -------
    RunPlan

    Raises
    ------
    ModelError
        For a bad setting (named, with its value), a start X0 or a desired X_d(0) outside
        the workspace, or a log too large.

    Examples
    --------
    >>> from prm_sync.run_plan import plan
    >>> from prm_sync.run_settings import RunSettings
    >>> p = plan(None, RunSettings(scenario="paper-estimates"), duration=0.1)
    >>> p.n_steps, p.meta["settings"]["Gamma"]
    (1000, [0.1, 0.001, 0.001, 0.001])
    """
    s = RunSettings.build(settings, **overrides).resolved()
    model = model if isinstance(model, Model) else Model(model)
    ffi, lib, n_x = model.ffi, model.lib, model.n_x
    widths = series_widths(n_x, model.n_q, model.n_theta)
    cfg = model.config
    sim = cfg.simulation
    # RunSettings checked every scalar against its bound; None takes the configuration's.
    period = sim.period if s.period is None else s.period
    duration = sim.duration if s.duration is None else s.duration
    noise = sim.noise if s.noise is None else s.noise
    seed = sim.seed if s.seed is None else s.seed
    # One limit per actuator; recorded as one number where they are all equal (as before).
    force_limits = (cfg.limits.force_limits if s.force_max is None
                    else (s.force_max,) * model.n_q)
    force_max: float | list[float] = (force_limits[0] if len(set(force_limits)) == 1
                                      else list(force_limits))
    space = sim.disturbance_space if s.disturbance_space is None else s.disturbance_space
    hold = sim.disturbance_hold if s.disturbance_hold is None else s.disturbance_hold
    why = config.hold_problem(hold, period)
    if why:
        raise ModelError(f"disturbance_hold: {why}, got {hold!r}")
    noise_X = (sim.sensor_noise_X if s.sensor_noise_X is None
               else _sensor_noise("sensor_noise_X", s.sensor_noise_X, n_x))
    noise_Xdot = (sim.sensor_noise_Xdot if s.sensor_noise_Xdot is None
                  else _sensor_noise("sensor_noise_Xdot", s.sensor_noise_Xdot, n_x))
    theta_hat0 = s.theta_hat0
    mode = s.actuator_parameters or cfg.controller.actuator_parameters
    if s.theta_hat_scale is not None:
        theta_hat0 = theta_layout.initial_estimate(model.theta, s.theta_hat_scale,
                                                   model.theta_kinds, mode)
    if duration < period:
        raise ModelError(f"duration: must be at least one period ({period}), got {duration!r}")
    steps = duration / period
    if BOUNDS["steps"].problem(round(steps)):  # a run that would not end (period 1e-12 s)
        raise ModelError(f"duration: {duration!r} s is {steps:.3g} periods of {period} s, more "
                         f"than the {MAX_STEPS} a run may have (period too small?)")
    n_steps = int(round(steps))
    if abs(steps - n_steps) > 1e-6:  # a fraction of a period would be rounded away silently
        raise ModelError(f"duration: {duration!r} s is {steps:.6g} periods of {period} s; it "
                         f"must be a whole number of periods (e.g. {n_steps * period:.6g} s)")
    log_every = max(1, round(1e-3 / period)) if s.log_every is None else s.log_every
    log_every = check_setting("log_every", log_every)
    capacity = (n_steps + log_every - 1) // log_every
    log_bytes = capacity * sum(widths.values()) * 8
    if log_bytes > MAX_LOG_BYTES:
        raise ModelError(
            f"log_every: {log_every} logs {capacity} samples of {duration} s, "
            f"{log_bytes / 2**30:.3g} GiB, more than the {MAX_LOG_BYTES / 2**30:g} GiB "
            f"allowed: use log_every >= "
            f"{math.ceil(n_steps * sum(widths.values()) * 8 / MAX_LOG_BYTES)}")

    controller_overrides = s.controller_overrides()
    # the run's force limits are also the upper limits of distribution = "limits"
    controller = Controller(model, s.variant, theta_hat0, dt=period, **controller_overrides,
                            force_max=list(force_limits))
    tr = resolve_trajectory(cfg.trajectory, s.trajectory, model.task_coordinates)
    traj = c_trajectory(model, tr)
    Xd0, Vd0, Ad0 = np.empty(n_x), np.empty(n_x), np.empty(n_x)
    st = lib.prm_trajectory_eval(traj, 0.0, ffi.from_buffer("double[]", Xd0),
                                 ffi.from_buffer("double[]", Vd0),
                                 ffi.from_buffer("double[]", Ad0))
    if st:
        raise ModelError(f"trajectory: {tr}: the desired velocity or acceleration "
                         f"overflows ({status_name(st)})", st)
    try:
        model.inverse_kinematics(Xd0)
    except ModelError as exc:
        raise ModelError(f"trajectory.offset: the desired pose X_d(0) = {Xd0.tolist()} is "
                         f"outside the workspace: {exc}", exc.status) from None
    offset = (sim.initial_offset if s.initial_offset is None
              else check_setting("initial_offset", s.initial_offset, sizes=(n_x,)))
    X0 = (Xd0 + np.asarray(offset) if s.X0 is None
          else vector("X0", single(s.X0, "X0", n_x), (n_x,)))
    Xdot0 = (np.zeros(n_x) if s.Xdot0 is None
             else vector("Xdot0", single(s.Xdot0, "Xdot0", n_x), (n_x,)))
    try:
        model.inverse_kinematics(X0)
    except ModelError as exc:
        raise ModelError(f"X0: the start {X0.tolist()} is outside the workspace: {exc}",
                         exc.status) from None

    c_settings = ffi.new("prm_sim_settings *")
    c_settings.n_steps, c_settings.noise, c_settings.seed = n_steps, noise, seed
    c_settings.force_max, c_settings.log_every = list(force_limits), log_every
    c_settings.disturbance_space = DISTURBANCE_SPACES.index(space)
    c_settings.disturbance_hold = config.hold_periods(hold, period)
    c_settings.sensor_noise_X = list(noise_X)
    c_settings.sensor_noise_Xdot = list(noise_Xdot)
    keep = []  # keep the cffi buffers alive for the call
    if s.disturbance is not None:
        given = given_disturbance(s.disturbance, n_steps, c_settings.disturbance_hold, space,
                                  n_x, model.n_q)
        ptr = ffi.from_buffer("double[]", given)
        keep += [given, ptr]
        c_settings.disturbance, c_settings.disturbance_rows = ptr, n_steps
    buffers = {k: np.full((capacity, w), np.nan) for k, w in widths.items()}
    log = ffi.new("prm_log *")
    log.capacity = capacity
    for k, buf in buffers.items():
        ptr = ffi.from_buffer("double[]", buf)
        keep.append(ptr)
        setattr(log, k, ptr)
    recorded: dict[str, Any] = dict(
        duration=duration, log_every=log_every, force_max=force_max,
        scenario=s.scenario or "default", disturbance_space=space, disturbance_hold=hold,
        sensor_noise_X=tuple(noise_X), sensor_noise_Xdot=tuple(noise_Xdot),
        **controller_overrides)
    if s.disturbance is not None:  # the sequence itself is the caller's; record that it was
        recorded["disturbance"] = "given"
    meta = dict(variant=s.variant or cfg.controller.variant, period=period, noise=noise,
                seed=seed, force_max=force_max, settings=recorded)
    return RunPlan(model=model, settings=s, controller=controller, traj=traj,
                   c_settings=c_settings, X0=X0, Xdot0=Xdot0, log=log,
                   c_result=ffi.new("prm_sim_result *"), buffers=buffers, keep=keep,
                   n_steps=n_steps, traj_config=tr, meta=meta)
