"""The controller around any plant: a run's scenario (`Scenario`) and a closed-loop driver
(`drive`, `Scenario.drive`) that steps a plant of your own (a numpy model, MuJoCo, hardware
through your own loop) at the control period, with the log, stop reasons and result of
`prm_sync.simulate`.

A `Scenario` is made from the same arguments as `simulate` (a model or configuration, a
`RunSettings`, and its fields as keywords) and planned by the same code
(`prm_sync.run_plan.plan`): it gives the start ``X0``, ``Xdot0``, the initial estimate
``theta_hat0``, the desired motion at any time (`Scenario.desired`), the disturbance of every
period and the sensor noise, drawn by the C simulator's own generator (``prm_sim_draws``), so
that a run of the driver around the model's own plant (`ModelPlant`) is the run `simulate`
makes, bit for bit.

The plant protocol: a callable ``plant(X, Xdot, tau, tau_d, dt) -> (X_next, Xdot_next)``, or
an object with that ``step`` method and optionally ``reset(X0, Xdot0)`` (called once before
the first period; e.g. to set a MuJoCo state). Each period it receives

- ``X``, ``Xdot``, shape (n_x,): the state at the start of the period (X0, Xdot0 first, then
  what it returned), noise-free;
- ``tau``, shape (n_q,): the actuator forces to hold over the period: the controller's tau_a,
  plus the disturbance d when ``disturbance_space="joint"``;
- ``tau_d``, shape (n_x,): the task-space disturbance to hold over the period, acting as
  ``F_X = J0(X)^T tau - tau_d`` (zeros with ``disturbance_space="joint"``);
- ``dt``: the control period (s),

and returns the state after the period. A state that is not finite ends the run
(``ERR_NONFINITE_OUTPUT``, as a diverged `simulate`); a `prm_sync.errors.RunStopped` raised
by the plant (e.g. a limit of the hardware) ends it with its status at that period (whose
sample is logged), or at period 0 from ``reset``: a result, never an exception, whatever
the status (any `Status` but OK; a RunStopped with OK or another number is a `ModelError`),
whose reason says so and carries the plant's message: ``r.status_text`` is "stopped by the
plant" (or "stopped by the plant's reset") and ``r.detail`` the message, e.g. "stopped by
the plant (PRM_ERR_STROKE) at t = 0.0049 s (period 49), X = [...], Xdot = [...]: hardware
limit switch". Any other exception of the plant (a ValueError, a KeyboardInterrupt aside)
propagates unchanged, and the run is lost: catch it in the plant and raise RunStopped to
keep the log.

How a run stops: `drive` returns a `SimulationResult` with the status, step, time and state
of the stop (never raises for a stop), as `simulate` does; `Controller.step` raises
`prm_sync.errors.RunStopped` carrying the same status for the conditions it sees.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync import theta_layout
from prm_sync.config import RobotConfig

from .arrays import short, single
from .controller import Controller
from .errors import ModelError, RunStopped, Status, status_name
from .model import Model
from .results import SimulationResult
from .run_plan import RunPlan, Stop, plan
from .run_settings import RunSettings

__all__ = ["Desired", "ModelPlant", "Plant", "Scenario", "drive"]

FloatArray = NDArray[np.float64]


class Desired(NamedTuple):
    """The desired motion at some times: X_d, Xdot_d, Xddot_d, each (n_x,) for a scalar time
    or (len(t), n_x) for a vector of times (`Scenario.desired`).

    Examples
    --------
    >>> from prm_sync.closed_loop import Scenario
    >>> X_d, Xdot_d, Xddot_d = Scenario(duration=0.01).desired([0.0, 0.5])
    >>> X_d.shape, Xddot_d.shape
    ((2, 3), (2, 3))
    """

    X_d: FloatArray
    Xdot_d: FloatArray
    Xddot_d: FloatArray


@runtime_checkable
class Plant(Protocol):
    """A plant the driver steps: ``step(X, Xdot, tau, tau_d, dt) -> (X_next, Xdot_next)``
    (the module's docstring gives the protocol); ``reset(X0, Xdot0)`` is optional.

    Either may raise ``prm_sync.errors.RunStopped(message, status)`` to end the run: the
    driver's result then has that status, stops at that period (0 from ``reset``) and its
    reason is "stopped by the plant" (or "... the plant's reset") with the message. Any other
    exception propagates out of the driver unchanged.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.closed_loop import ModelPlant, Plant
    >>> isinstance(ModelPlant(Model()), Plant)
    True
    """

    def step(self, X: FloatArray, Xdot: FloatArray, tau: FloatArray, tau_d: FloatArray,
             dt: float) -> tuple[ArrayLike, ArrayLike]:
        """The state after one period with tau and tau_d held.

        Parameters
        ----------
        X, Xdot : ndarray, shape (n_x,)
            The state at the period's start (noise-free).
        tau : ndarray, shape (n_q,)
            The actuator forces to hold (N): tau_a, plus d in the joint space.
        tau_d : ndarray, shape (n_x,)
            The task disturbance to hold: F_X = J0(X)^T tau - tau_d.
        dt : float
            The control period (s).

        Returns
        -------
        X_next, Xdot_next : array_like, shape (n_x,)
            The state after the period.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> from prm_sync.closed_loop import ModelPlant
        >>> X, Xdot = ModelPlant(Model()).step(np.array([0.75, 0, 0]), np.zeros(3),
        ...                                    np.zeros(4), np.zeros(3), 1e-4)
        >>> X.shape
        (3,)
        """


class ModelPlant:
    """The model's own plant, as `simulate` integrates it: one RK4 step of the forward
    dynamics of ``model.theta`` per period, with tau and tau_d held (``prm_plant_step``).

    Parameters
    ----------
    model : Model
        The plant's model (its theta is the plant's parameters).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.closed_loop import ModelPlant
    >>> plant = ModelPlant(Model())
    >>> X, Xdot = plant.step(np.array([0.75, 0, 0]), np.zeros(3), np.zeros(4), np.zeros(3),
    ...                      1e-4)
    >>> bool(Xdot[0] < 0)                      # no force: it falls
    True
    """

    def __init__(self, model: Model):
        if not isinstance(model, Model):
            raise ModelError(f"model: expected a prm_sync.Model, got {short(model)}")
        self.model = model
        ffi = model.ffi
        self._X, self._V = np.empty(model.n_x), np.empty(model.n_x)
        self._out = (ffi.from_buffer("double[]", self._X), ffi.from_buffer("double[]", self._V))

    def reset(self, X0: FloatArray, Xdot0: FloatArray) -> None:
        """Check the start as `simulate` does: M(X0) of the plant must be usable.

        Parameters
        ----------
        X0, Xdot0 : ndarray, shape (n_x,)
            The start.

        Raises
        ------
        prm_sync.errors.RunStopped
            ``ERR_ILL_CONDITIONED`` if M(X0) is not positive definite or is ill-conditioned.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> from prm_sync.closed_loop import ModelPlant
        >>> ModelPlant(Model()).reset(np.array([0.75, 0, 0]), np.zeros(3))
        """
        m = self.model
        ffi = m.ffi
        A = np.empty(m.n_x)
        fb = ffi.from_buffer
        st = m.lib.prm_forward_dynamics(
            m.c_model, fb("double[]", np.ascontiguousarray(X0, dtype=float)),
            fb("double[]", np.ascontiguousarray(Xdot0, dtype=float)),
            fb("double[]", np.zeros(m.n_x)), ffi.NULL, ffi.NULL, fb("double[]", A))
        if st == Status.ERR_ILL_CONDITIONED:
            raise RunStopped("plant: M(X0) is not positive definite or is ill-conditioned",
                             st)

    def step(self, X: FloatArray, Xdot: FloatArray, tau: FloatArray, tau_d: FloatArray,
             dt: float) -> tuple[FloatArray, FloatArray]:
        """One period of the plant (the protocol's step).

        Parameters
        ----------
        X, Xdot : ndarray, shape (n_x,)
            The state at the period's start.
        tau : ndarray, shape (n_q,)
            The actuator forces held over the period (N).
        tau_d : ndarray, shape (n_x,)
            The task-space disturbance held over the period.
        dt : float
            The period (s).

        Returns
        -------
        X_next, Xdot_next : ndarray, shape (n_x,)
            The state after the period; NaN if it is not finite (the plant diverged).

        Raises
        ------
        ModelError
            For a bad shape, a non-finite input or dt not > 0.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> from prm_sync.closed_loop import ModelPlant
        >>> X, Xdot = ModelPlant(Model()).step([0.75, 0, 0], [0, 0, 0], [0] * 4, [0] * 3, 1e-4)
        >>> X.shape, Xdot.shape
        ((3,), (3,))
        """
        m = self.model
        fb = m.ffi.from_buffer
        args = [fb("double[]", single(v, n, size)) for v, n, size in
                ((X, "X", m.n_x), (Xdot, "Xdot", m.n_x), (tau, "tau", m.n_q),
                 (tau_d, "tau_d", m.n_x))]
        st = m.lib.prm_plant_step(m.c_model, *args, float(dt), *self._out, m.ffi.NULL)
        if st == Status.ERR_NONFINITE_OUTPUT:
            nan = np.full(m.n_x, np.nan)
            return nan, nan.copy()
        if st:
            raise ModelError(f"plant_step: {m.status_text(st)} ({status_name(st)}): X = "
                             f"{np.asarray(X).tolist()}, tau = {np.asarray(tau).tolist()}, "
                             f"dt = {dt!r}", st)
        return self._X.copy(), self._V.copy()


class Scenario:
    """One run's scenario, for a loop of your own: its start, initial estimate, desired
    motion, disturbance and sensor noise, exactly as `simulate` makes the run.

    Parameters
    ----------
    model : Model, RobotConfig, str, Path or None, optional
        As for `simulate`: the model (its theta is `ModelPlant`'s), a configuration or its
        TOML path; None: the paper's robot.
    settings : RunSettings, optional
        The run's settings; None: the configuration's.
    **overrides
        Fields of `RunSettings` (the keywords of `simulate`: variant, duration, seed, noise,
        disturbance_space, disturbance_hold, sensor_noise_X, initial_offset, theta_hat0,
        disturbance, ...).

    Attributes
    ----------
    model : Model
        The model.
    settings : RunSettings
        The settings, the named scenario's filled in.
    period : float
        The control period dt (s).
    n_steps : int
        The run's periods.
    t : ndarray
        The periods' start times k dt, shape (n_steps,).
    X0 : ndarray
        The start pose, shape (n_x,): X_d(0) + initial_offset, or the one given.
    Xdot0 : ndarray
        The start velocity, shape (n_x,): at rest by default.
    theta_hat0 : ndarray
        The controller's initial estimate (standard parameters), shape (n_theta,).
    disturbance_space : str
        "task" or "joint".
    disturbance_hold : int
        Periods a draw is held (0 or 1: every period).
    force_max : ndarray
        The largest abs(tau_a[i]) before the run stops (N), shape (n_q,): one per actuator.
    log_every : int
        Periods between logged samples.

    Raises
    ------
    ModelError
        As `simulate` for a bad setting.

    Examples
    --------
    >>> from prm_sync.closed_loop import Scenario
    >>> sc = Scenario(duration=0.01, seed=3, noise=10.0)
    >>> sc.n_steps, sc.X0.shape, sc.disturbance().shape
    (100, (3,), (100, 3))
    >>> sc.desired(0.0).X_d.shape, sc.desired(sc.t).X_d.shape
    ((3,), (100, 3))
    """

    def __init__(self, model: Model | RobotConfig | str | Path | None = None,
                 settings: RunSettings | None = None, **overrides: Any):
        self._given = (RunSettings.build(settings, **overrides).resolved())
        p = plan(model, self._given)
        self._plan0 = p
        self.model: Model = p.model
        self.settings: RunSettings = p.settings
        self.period: float = float(p.meta["period"])
        self.n_steps: int = p.n_steps
        self.t: FloatArray = np.arange(p.n_steps, dtype=float) * self.period
        self.X0: FloatArray = p.X0.copy()
        self.Xdot0: FloatArray = p.Xdot0.copy()
        s = p.settings
        # as the run's controller starts (run_plan.plan, Controller): the actuators' and
        # joints' entries zero under actuator_parameters = "none"
        mode = s.actuator_parameters or self.model.config.controller.actuator_parameters
        scale = s.theta_hat_scale
        if scale is None and s.theta_hat0 is None:
            scale = self.model.config.simulation.theta_hat_scale
        self.theta_hat0: FloatArray = (
            theta_layout.initial_estimate(self.model.theta, scale, self.model.theta_kinds, mode)
            if scale is not None else np.array(s.theta_hat0, dtype=float))
        self.disturbance_space: str = str(p.meta["settings"]["disturbance_space"])
        self.disturbance_hold: int = int(p.c_settings.disturbance_hold)
        self.force_max: FloatArray = np.array(list(p.c_settings.force_max), dtype=float)
        self.log_every: int = int(p.c_settings.log_every)
        self._sensed = bool(np.any(np.array(p.meta["settings"]["sensor_noise_X"]) > 0) or
                            np.any(np.array(p.meta["settings"]["sensor_noise_Xdot"]) > 0))

    def __repr__(self) -> str:
        return (f"Scenario({self.model.config.source}, {self.n_steps} periods of "
                f"{self.period} s, disturbance {self.disturbance_space})")

    def plan(self) -> RunPlan:
        """A fresh plan of the run (its own controller state, log and result).

        Returns
        -------
        RunPlan

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> Scenario(duration=0.01).plan().n_steps
        100
        """
        return plan(self.model, self._given)

    def controller(self) -> Controller:
        """A new controller of the run, its state initialised (theta_hat0, the gains).

        Returns
        -------
        Controller

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> sc = Scenario(duration=0.01)
        >>> bool((sc.controller().theta_hat == sc.theta_hat0).all())
        True
        """
        return self.plan().controller

    def desired(self, t: ArrayLike) -> Desired:
        """The desired motion at time t, as the C simulator evaluates it.

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Time (s), or times.

        Returns
        -------
        Desired
            (X_d, Xdot_d, Xddot_d): each shape (n_x,) for a scalar t, (m, n_x) for a vector.

        Raises
        ------
        ModelError
            For a time that is not a finite number, or a trajectory that overflows there.

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> sc = Scenario(duration=0.01)
        >>> sc.desired(0.0).X_d.tolist()
        [0.75, 0.0, 0.0]
        """
        try:
            times = np.asarray(t, dtype=float)
        except (TypeError, ValueError):
            raise ModelError(f"t: expected a time or a vector of times, got {short(t)}") from None
        if times.ndim > 1:
            raise ModelError(f"t: expected a time or a vector of times, got shape {times.shape}")
        flat = np.atleast_1d(times)
        n_x, ffi, lib = self.model.n_x, self.model.ffi, self.model.lib
        out = np.empty((3, flat.size, n_x))
        traj = self._plan0.traj
        for i, ti in enumerate(flat):
            st = lib.prm_trajectory_eval(traj, float(ti), ffi.from_buffer("double[]", out[0, i]),
                                         ffi.from_buffer("double[]", out[1, i]),
                                         ffi.from_buffer("double[]", out[2, i]))
            if st:
                raise ModelError(f"t: the desired motion at t = {float(ti)!r}: "
                                 f"{self.model.status_text(st)} ({status_name(st)})", st)
        if times.ndim == 0:
            return Desired(out[0, 0], out[1, 0], out[2, 0])
        return Desired(out[0], out[1], out[2])

    def disturbance(self, per_draw: bool = False) -> FloatArray:
        """The disturbance of every period, as the C simulator draws it (or the given one).

        Parameters
        ----------
        per_draw : bool, optional
            True: one row per draw (the periods k with k % disturbance_hold == 0), the form
            ``simulate(disturbance=...)`` also takes with a hold.

        Returns
        -------
        ndarray, shape (n_steps, width) or (n_draws, width)
            tau_d (width n_x; F_X = J0^T tau_a - tau_d) in the task space, d (width n_q,
            added to tau_a) in the joint space; U[-noise, noise] per component from the
            splitmix64 stream seeded with ``seed``.

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> sc = Scenario(duration=0.01, noise=10.0, disturbance_hold=0.001)
        >>> sc.disturbance().shape, sc.disturbance(per_draw=True).shape
        ((100, 3), (10, 3))
        """
        d, _, _ = self._draws(sensor=False)
        return d[::max(self.disturbance_hold, 1)].copy() if per_draw else d

    def sensor_noise(self) -> tuple[FloatArray, FloatArray]:
        """What the sensor noise adds to the X and Xdot the controller sees, every period.

        Returns
        -------
        noise_X, noise_Xdot : ndarray, shape (n_steps, n_x)
            Gaussian (Box-Muller on the splitmix64 stream seeded with seed + 2^63) times the
            standard deviations; zeros without sensor noise.

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> nX, nV = Scenario(duration=0.01, sensor_noise_X=1e-5).sensor_noise()
        >>> nX.shape, bool(abs(nX).max() < 1e-4), bool((nV == 0).all())
        ((100, 3), True, True)
        """
        _, nX, nV = self._draws(sensor=True)
        return nX, nV

    def _draws(self, sensor: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
        m, p = self.model, self._plan0
        width = m.n_q if self.disturbance_space == "joint" else m.n_x
        d = np.zeros((self.n_steps, width))
        nX, nV = np.zeros((self.n_steps, m.n_x)), np.zeros((self.n_steps, m.n_x))
        fb, null = m.ffi.from_buffer, m.ffi.NULL
        st = m.lib.prm_sim_draws(p.c_settings, self.n_steps, fb("double[]", d),
                                 fb("double[]", nX) if sensor else null,
                                 fb("double[]", nV) if sensor else null)
        if st:  # the plan checked every setting: not expected
            raise ModelError(f"sim_draws: {status_name(st)}", st)
        return d, nX, nV

    def simulate(self, stop: Stop | None = None) -> SimulationResult:
        """The run in the C simulator (`prm_sync.simulate` with the same arguments).

        Parameters
        ----------
        stop : Stop, optional
            Set from another thread to end the run.

        Returns
        -------
        SimulationResult

        Examples
        --------
        >>> from prm_sync.closed_loop import Scenario
        >>> Scenario(duration=0.01).simulate().ok
        True
        """
        p = self.plan()
        return p.result(p.run(stop))

    def drive(self, plant: Plant | Callable[..., Any], stop: Stop | None = None
              ) -> SimulationResult:
        """The run with the controller around a plant of your own (the module's protocol).

        Every period k, as `simulate`'s loop: the state's checks (finite, in the workspace),
        the desired motion at k dt, the sensor noise, ``Controller.step``, the saturation
        check against force_max, the disturbance, the log sample, then the plant's step.

        Parameters
        ----------
        plant : callable or object with ``step``
            ``plant(X, Xdot, tau, tau_d, dt) -> (X_next, Xdot_next)`` or an object with that
            ``step`` method (and optionally ``reset(X0, Xdot0)``); `ModelPlant` is the
            model's own, with which the run is `simulate`'s bit for bit.
        stop : Stop, optional
            ``stop.set()`` ends the run (``ERR_INTERRUPTED``), as does Ctrl-C.

        Returns
        -------
        SimulationResult
            The series and the stop (status, stop_step, stop_time, stop_X, reason) as
            `simulate` gives them. Xddot and tau_a_d are the model's (its forward dynamics
            at the logged state and force; its ideal forces): with another plant they are
            what the model predicts, not the plant's.

        Raises
        ------
        ModelError
            If the plant is neither callable nor has ``step``, returns a state of another
            shape than (n_x,) each, or raises a RunStopped whose status is not a stop (OK or
            not a `Status`). A RunStopped of the plant with a stop's status (any, ERR_DOMAIN
            too) is a result: its status, stop_step the period (0 from ``reset``),
            status_text "stopped by the plant" ("stopped by the plant's reset") and detail
            the plant's message. Any other exception of the plant propagates unchanged.

        Notes
        -----
        Differences from `simulate` in what only a stop shows: ``Controller.step`` checks the
        measured (noisy) pose too, and its state is committed before the saturation check.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import simulate
        >>> from prm_sync.closed_loop import ModelPlant, Scenario
        >>> sc = Scenario(duration=0.01, noise=10.0)
        >>> r = sc.drive(ModelPlant(sc.model))
        >>> r.ok, bool(np.array_equal(r.e, simulate(duration=0.01, noise=10.0).e))
        (True, True)
        """
        return _drive(self, plant, stop)


def drive(plant: Plant | Callable[..., Any], model: Model | RobotConfig | str | Path |
          None = None, settings: RunSettings | None = None, *, stop: Stop | None = None,
          **overrides: Any) -> SimulationResult:
    """The controller around a plant of your own: ``Scenario(model, settings,
    **overrides).drive(plant)``.

    Parameters
    ----------
    plant : callable or object with ``step``
        The plant (`Scenario.drive`; the protocol is the module's).
    model, settings, **overrides
        As for `simulate` (and `Scenario`).
    stop : Stop, optional
        ``stop.set()`` ends the run (``ERR_INTERRUPTED``).

    Returns
    -------
    SimulationResult
        A stop, the plant's too: a ``RunStopped(message, status)`` raised by its ``step`` or
        ``reset`` ends the run with that status at that period, and the reason is "stopped
        by the plant" with the message (`Scenario.drive`).

    Raises
    ------
    ModelError
        As `Scenario.drive`; any other exception of the plant propagates unchanged.

    Examples
    --------
    A point mass per coordinate instead of the robot (20 kg; 10 and 0.2 kg m^2), pushed by
    the task force J0^T tau - tau_d:

    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.closed_loop import drive
    >>> model = Model()
    >>> mass = np.array([20.0, 10.0, 0.2])
    >>> def plant(X, Xdot, tau, tau_d, dt):
    ...     a = (model.jacobian(X).T @ tau - tau_d) / mass - [9.81, 0, 0]
    ...     return X + dt * Xdot + 0.5 * dt**2 * a, Xdot + dt * a
    >>> r = drive(plant, model, duration=0.05, noise=1.0)
    >>> r.ok, r.t.shape
    (True, (50,))

    A plant that stops the run itself (a limit switch at period 30):

    >>> from prm_sync.errors import RunStopped, Status
    >>> def limited(X, Xdot, tau, tau_d, dt):
    ...     if limited.k == 30:
    ...         raise RunStopped("hardware limit switch", Status.ERR_STROKE)
    ...     limited.k += 1
    ...     return plant(X, Xdot, tau, tau_d, dt)
    >>> limited.k = 0
    >>> r = drive(limited, model, duration=0.05)
    >>> r.status_name, r.stop_step, r.status_text, r.detail
    ('PRM_ERR_STROKE', 30, 'stopped by the plant', 'hardware limit switch')
    """
    return Scenario(model, settings, **overrides).drive(plant, stop)


def _plant_step(plant: Any) -> Callable[..., Any]:
    step = getattr(plant, "step", None)
    if callable(step):
        return step  # type: ignore[no-any-return]
    if callable(plant):
        return plant  # type: ignore[no-any-return]
    raise ModelError(f"plant: expected a callable plant(X, Xdot, tau, tau_d, dt) or an object "
                     f"with such a step method, got {short(plant)}")


def _plant_stop(exc: RunStopped, where: str, own: bool) -> tuple[int, tuple[str, str] | None]:
    """The status and reason of a RunStopped raised by the plant (in ``where``)."""
    status = exc.status
    if status not in set(Status) or status == Status.OK:
        raise ModelError(f"plant: {where}: RunStopped({str(exc)!r}) carries status "
                         f"{status_name(status)}, which is not a stop: expected a "
                         f"prm_sync.errors.Status other than OK") from exc
    if own:
        return int(status), None
    by = "the plant's reset" if where == "reset" else "the plant"
    return int(status), (f"stopped by {by}", str(exc))


def _state(value: Any, n_x: int, k: int) -> tuple[FloatArray, FloatArray]:
    """The plant's returned (X, Xdot), checked for shape (not for finiteness)."""
    try:
        X, Xdot = value
        X, Xdot = np.array(X, dtype=float), np.array(Xdot, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"plant: period {k}: expected (X, Xdot) back, got {short(value)}") \
            from None
    if X.shape != (n_x,) or Xdot.shape != (n_x,):
        raise ModelError(f"plant: period {k}: expected X and Xdot of shape ({n_x},), got "
                         f"{X.shape} and {Xdot.shape}")
    return X, Xdot


def _drive(sc: Scenario, plant: Any, stop: Stop | None) -> SimulationResult:
    """simulate's loop (prm_control.c: lane_begin, lane_commit, the plant), in Python around
    the plant; it fills a plan's log and result, which reads them as it reads C's."""
    step = _plant_step(plant)
    m = sc.model
    n_x, n_q = m.n_x, m.n_q
    ffi, lib, cm = m.ffi, m.lib, m.c_model
    fb = ffi.from_buffer
    p = sc.plan()
    ctrl, buf, dt = p.controller, p.buffers, sc.period
    joint = sc.disturbance_space == "joint"
    draws, sX, sV = sc._draws(sensor=sc._sensed)
    zeros_x = np.zeros(n_x)
    q, qd, s9 = np.empty(n_q), np.empty(n_q), np.empty(3 * n_q)
    Xd, Vd, Ad = np.empty(n_x), np.empty(n_x), np.empty(n_x)
    tad, Xdd, F_X, tdl = np.empty(n_q), np.empty(n_x), np.empty(n_x), np.empty(n_x)
    ptr = {k: fb("double[]", v) for k, v in (("q", q), ("qd", qd), ("s", s9), ("Xd", Xd),
                                             ("Vd", Vd), ("Ad", Ad), ("tad", tad),
                                             ("Xdd", Xdd), ("F_X", F_X), ("tdl", tdl))}
    X, Xdot = p.X0.copy(), p.Xdot0.copy()
    capacity, count = p.log.capacity, 0
    status, k, tau_last = int(Status.OK), 0, None
    # who stopped the run and why, for a stop raised by the plant; None: the reason is
    # worked out from the status. The model's own plant (not a subclass that may raise its
    # own stops) stops as simulate does, with simulate's reasons.
    stopped_by: tuple[str, str] | None = None
    own = type(plant) is ModelPlant

    def pose(x: FloatArray, out: Any) -> int:
        st = int(lib.prm_inverse_kinematics(cm, fb("double[]", x), out, ptr["s"]))
        return int(Status.ERR_STROKE) if st == Status.ERR_NONFINITE_OUTPUT else st

    def state_status(x: FloatArray, v: FloatArray) -> int:
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            return int(Status.ERR_NONFINITE_OUTPUT)
        return pose(x, ptr["q"])

    try:
        reset = getattr(plant, "reset", None)
        if callable(reset):
            try:
                reset(X.copy(), Xdot.copy())
            except RunStopped as exc:
                status, stopped_by = _plant_stop(exc, "reset", own)
        while status == Status.OK and k < sc.n_steps:
            if stop is not None and stop.requested:
                status = int(Status.ERR_INTERRUPTED)
                break
            status = state_status(X, Xdot)
            if status:
                break
            t = float(k) * dt
            st = lib.prm_trajectory_eval(p.traj, t, ptr["Xd"], ptr["Vd"], ptr["Ad"])
            if st or pose(Xd, ptr["qd"]):
                status = int(Status.ERR_DOMAIN)
                break
            Xm, Vm = (X + sX[k], Xdot + sV[k]) if sc._sensed else (X, Xdot)
            logging = k % sc.log_every == 0 and count < capacity
            theta_used = ctrl.theta_hat if logging else None
            try:
                tau = ctrl.step(Xm, Vm, Xd, Vd, Ad)
            except RunStopped as exc:
                status = exc.status
                break
            tau_last = tau
            if not np.all(np.abs(tau) <= sc.force_max):
                status = int(Status.ERR_SATURATED)
                break
            d = draws[k]
            tau_p, tau_d = (tau + d, zeros_x) if joint else (tau, d)
            if logging:
                st = lib.prm_sim_sample(cm, fb("double[]", X), fb("double[]", Xdot), ptr["Xd"],
                                        ptr["Vd"], ptr["Ad"], fb("double[]", tau_p),
                                        fb("double[]", np.ascontiguousarray(tau_d)),
                                        fb("double[]", d) if joint else ffi.NULL, ptr["q"],
                                        ptr["qd"], ptr["tad"], ptr["Xdd"], ptr["F_X"],
                                        ptr["tdl"])
                if st:
                    status = int(Status.ERR_NONFINITE_OUTPUT)
                    break
                sig = ctrl.signals
                row = {"t": [t], "X": X, "Xdot": Xdot, "X_d": Xd, "q": q, "q_d": qd,
                       "tau_a": tau, "tau_a_d": tad, "theta_hat": theta_used, "Xddot": Xdd,
                       "F_X": F_X, "tau_d": tdl}
                for name in ("e", "eps", "e_star", "S", "u"):
                    row[name] = ffi.unpack(getattr(sig, name), n_x)
                for name, values in row.items():
                    if name in buf:
                        buf[name][count] = values
                count += 1
            try:
                returned = step(X.copy(), Xdot.copy(), tau_p.copy(),
                                np.array(tau_d, dtype=float), dt)
            except RunStopped as exc:  # the plant's own stop (e.g. a hardware limit)
                status, stopped_by = _plant_stop(exc, f"period {k}", own)
                break
            X_new, Xdot_new = _state(returned, n_x, k)
            if not (np.all(np.isfinite(X_new)) and np.all(np.isfinite(Xdot_new))):
                status = int(Status.ERR_NONFINITE_OUTPUT)  # diverged in period k: stop there
                break
            X, Xdot = X_new, Xdot_new
            k += 1
        else:
            if status == Status.OK:
                status = state_status(X, Xdot)
    except KeyboardInterrupt:
        status = int(Status.ERR_INTERRUPTED)
    p.log.count = count
    r = p.c_result
    r.status, r.step, r.t = status, k, float(k) * dt
    r.X, r.Xdot = list(X), list(Xdot)
    r.tau_a = list(tau_last) if tau_last is not None else [0.0] * n_q
    return p.result(status, stopped_by)
