"""Closed-loop simulation and the step-by-step controller, both running in C.

`simulate()` makes one call into C for a whole run (controller every period, RK4 plant with the
actuator forces held, seeded disturbance); `Controller` exposes `prm_controller_step` for a
loop of your own.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync import config
from prm_sync.config import DISTURBANCE_SPACES, SMC_NORMS, VARIANTS, RobotConfig
from prm_sync.config.settings import BOUNDS, MAX_STEPS, Bound

from . import _fastpath
from .errors import ModelError, Status, status_name
from .model import Model, _array, _checked_out, _nonfinite, _short
from .results import SimulationResult, series_widths

PARAMETER_SETS = config.PARAMETER_SETS  # order of prm_controller_params.parameters
#: Largest log simulate() allocates (bytes): beyond it, ask for a larger log_every.
MAX_LOG_BYTES = 1 << 30


def _fail(message: str) -> ModelError:
    """A bad setting (a keyword of simulate() or Controller), named with its value: a
    ModelError of status 0 (rejected in Python), a ValueError as before; the project's own
    exception, as the model's array arguments raise."""
    return ModelError(message)


def _setting(name: str, value: Any, bound: str | None = None, **changes: Any) -> Any:
    """A keyword setting checked against its entry of the one bounds table (config.settings);
    a ValueError naming it and its value."""
    b = BOUNDS[bound or name]
    if changes:
        b = _changed(b, tuple(sorted(changes.items())))
    return b.check(name, value)


@functools.lru_cache(maxsize=256)
def _changed(b: Bound, changes: tuple[tuple[str, Any], ...]) -> Bound:
    """A bound with some fields changed (e.g. the sizes of a vector), made once (a run
    asks for the same few ones some 10 times)."""
    return dataclasses.replace(b, **dict(changes))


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


def controller_params(model: Model, variant: str | None = None, **overrides: Any) -> Any:
    """The C controller parameters (``prm_controller_params``) of a configuration.

    Every value is checked here (ModelError naming the setting and its value): P, Q and
    Gamma non-negative, K and Lambda positive, rho and delta non-negative (delta > 0 for
    high_gain), s_min and dt positive, sigma (leakage of the adaptive law, 1/s) non-negative
    with sigma * dt <= 1, all finite; Gamma has 4 values (per body: m, Ixx, Iyy, Izz),
    n_theta, or n_base (with parameters="base").

    Parameters
    ----------
    model : Model
        The model whose configuration gives the defaults (``config.controller``).
    variant : {"smc", "high_gain", "high_frequency"}, optional
        The robust term (docs/model.md section 6); None: the configured one.
    **overrides
        Settings replacing the configured ones: P, Q, K, Lambda (3 values each, the
        diagonal gains), rho, delta, s_min, sigma (1/s), Gamma, dt (control period, s),
        epsddot ("backward_difference" or "zero"), parameters ("standard" or "base"),
        smc_norm ("euclidean" or "componentwise").

    Returns
    -------
    cffi object
        A ``prm_controller_params *`` for the model's C library.

    Raises
    ------
    ModelError
        For an unknown setting, or a value outside its bounds (the message names it; a
        ModelError is a ValueError).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.simulation import controller_params
    >>> p = controller_params(Model(), "high_gain", rho=20.0)
    >>> p.rho, p.variant
    (20.0, 1)
    """
    cfg = model.config
    c = cfg.controller
    n_theta, n_base = model.n_theta, model.n_base
    values = {"P": c.P, "Q": c.Q, "K": c.K, "Lambda": c.Lambda, "rho": c.rho,
              "delta": c.delta, "s_min": c.smc_s_min, "Gamma": c.Gamma,
              "dt": cfg.simulation.period, "variant": variant or c.variant,
              "epsddot": c.epsddot, "parameters": c.parameters, "sigma": c.sigma,
              "smc_norm": c.smc_norm}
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
    if not isinstance(values["smc_norm"], str) or values["smc_norm"] not in SMC_NORMS:
        raise _fail(f"smc_norm: expected one of {', '.join(SMC_NORMS)}, "
                    f"got {values['smc_norm']!r}")
    p = model.ffi.new("prm_controller_params *")
    for name in ("P", "Q", "K", "Lambda"):
        setattr(p, name, list(_setting(name, values[name], sizes=(model.n_x,))))
    gamma = np.array(_setting("Gamma", values["Gamma"], sizes=(4, n_base, n_theta)))
    if gamma.size == 4:
        gamma = np.tile(gamma, n_theta // 4)
    if values["parameters"] == "base":
        # Base mode: Gamma of each base parameter, by default that of the standard parameter
        # that defines it (beta_i = theta_{independent_i} + regrouped ones).
        if gamma.size == n_theta:
            gamma = gamma[list(model.base_map.independent)]
        gamma = np.concatenate([gamma, np.zeros(n_theta - n_base)])
    elif gamma.size != n_theta:
        raise _fail(f"Gamma: {n_base} values are for parameters = 'base'; expected 4 or "
                    f"{n_theta}, got {gamma.size}")
    p.Gamma = list(gamma)
    for name, bound in (("rho", "rho"), ("delta", "delta"), ("s_min", "smc_s_min"),
                        ("dt", "period"), ("sigma", "sigma")):
        setattr(p, name, _setting(name, values[name], bound))
    if p.sigma * p.dt > 1:
        raise _fail(f"sigma: sigma * period must not exceed 1 (the leakage step would "
                    f"overshoot), got sigma = {values['sigma']!r} with period {p.dt!r} "
                    f"(PRM_ERR_DOMAIN)")
    if values["variant"] == "high_gain" and not p.delta > 0:
        raise _fail(f"delta: must be positive for high_gain (it divides), got "
                    f"{values['delta']!r} (PRM_ERR_DOMAIN)")
    p.variant = VARIANTS.index(values["variant"])
    p.epsddot = 0 if values["epsddot"] == "backward_difference" else 1
    p.parameters = PARAMETER_SETS.index(values["parameters"])
    p.smc_norm = SMC_NORMS.index(values["smc_norm"])
    return p


def _status_error(model: Model, what: str, status: int) -> ModelError:
    return ModelError(f"{what}: {model.status_text(status)} ({status_name(status)})", status)


def _single(value: Any, name: str, size: int) -> np.ndarray:
    """One vector of `size` real numbers (not a batch), float64 and contiguous."""
    a, n, one = _array(value, name, (size,))
    if not one:
        raise ModelError(f"{name}: expected shape ({size},), got {np.shape(value)}")
    return a[0]


_STEP_INPUTS = ("X", "Xdot", "X_d", "Xdot_d", "Xddot_d")
_STEP_WHAT = tuple(f"the input {n}" for n in _STEP_INPUTS)  # for _checked_out's messages


class Controller:
    """One adaptive robust synchronous controller with its own state, stepped once per period.

    This is the controller of `simulate` for a loop of your own (a real robot, another
    plant): call `step` once every control period with the measured pose and velocity and the
    desired motion, and apply the returned actuator forces for that period. Each step runs
    ``prm_controller_step`` in C: the control law of docs/model.md section 6, then the
    forward-Euler update of the integral of eps and of the parameter estimate theta_hat.

    Parameters
    ----------
    model : Model
        The model the controller uses (its regressor, Jacobian and limits).
    variant : {"smc", "high_gain", "high_frequency"}, optional
        The robust term; None: the configured ``controller.variant``.
    theta_hat0 : array_like, shape (n_theta,), optional
        The initial parameter estimate; None: ``simulation.theta_hat_scale`` times the
        configured parameters.
    **overrides
        Controller settings, as for `controller_params`; ``dt`` (s) must be the period at
        which `step` is called.

    Attributes
    ----------
    model : Model
        The model.
    params : cffi object
        The ``prm_controller_params *`` in use.
    state : cffi object
        The ``prm_controller_state *`` (integral of eps, theta_hat, previous velocity).
    signals : cffi object
        The ``prm_controller_signals *`` of the last step: e, eps, e_star, S, u.

    Raises
    ------
    ModelError
        If model is not a Model, theta_hat0 has a bad shape or is not finite, or the C
        library rejects the parameters.
    ValueError
        For an unknown or out-of-bounds setting.

    See Also
    --------
    simulate : the whole closed loop in one C call.

    Examples
    --------
    A Python loop of 100 periods of 0.1 ms, with the model itself as the plant (explicit
    Euler, for brevity):

    >>> import numpy as np
    >>> from prm_sync import Controller, Model
    >>> model = Model()
    >>> ctrl = Controller(model, "high_frequency")
    >>> dt = model.config.simulation.period
    >>> X, Xdot = np.array([0.755, 0.02, 0.0]), np.zeros(3)
    >>> X_d, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    >>> for k in range(100):
    ...     tau_a = ctrl.step(X, Xdot, X_d, zero, zero)          # every control tick
    ...     F_X = model.jacobian(X).T @ tau_a
    ...     Xdot = Xdot + dt * model.forward_dynamics(X, Xdot, F_X)
    ...     X = X + dt * Xdot
    >>> bool(abs(X_d - X)[0] < 0.005)
    True
    >>> ctrl.theta_hat.shape
    (36,)
    """

    def __init__(self, model: Model, variant: str | None = None, theta_hat0: Any = None,
                 **overrides: Any):
        if not isinstance(model, Model):
            raise ModelError(f"model: expected a prm_sync.Model, got {_short(model)}")
        self.model = model
        ffi = self._ffi = model.ffi
        self._lib = model.lib
        self.params = controller_params(model, variant, **overrides)
        self.state = ffi.new("prm_controller_state *")
        n_theta, n_base = model.n_theta, model.n_base
        th0 = (model.config.simulation.theta_hat_scale * model.theta if theta_hat0 is None
               else _single(theta_hat0, "theta_hat0", n_theta))
        if not np.all(np.isfinite(th0)):
            raise ModelError(_nonfinite({"theta_hat0": th0}), Status.ERR_NONFINITE)
        self.base = self.params.parameters == PARAMETER_SETS.index("base")
        if self.base:  # estimate beta = P theta, held in the first n_base entries
            th0 = np.concatenate([model.base_parameters(th0), np.zeros(n_theta - n_base)])
        status = self._lib.prm_controller_init(self.params, ffi.from_buffer("double[]", th0),
                                               self.state)
        if status:
            raise _status_error(model, "controller parameters", status)
        self.signals = ffi.new("prm_controller_signals *")
        self._tau = np.empty(model.n_q)
        self._tau_ptr = ffi.from_buffer("double[]", self._tau)
        self._double_array = ffi.typeof("double[]")  # resolved once (see step)
        self._model_c = model.c_model
        # the lean path's buffers (step_inputs): rows X, Xdot, X_d, Xdot_d, Xddot_d
        self._inputs = np.zeros((len(_STEP_INPUTS), model.n_x))
        self._inputs_ptrs = tuple(ffi.from_buffer("double[]", row) for row in self._inputs)
        # step's plain calls (plain arrays), checked in C or in Python as the model's are
        fixed = (self._model_c, self.params, self.state), (self.signals,)
        step = {"rows": tuple((n, (model.n_x,)) for n in _STEP_INPUTS), "shared": (),
                "outputs": (("tau_a", (model.n_q,)),), "scalar_row": False}
        self._step_fast = _fastpath.caller(model.library, "controller_step", step, *fixed,
                                           use_c=model._fastcall)
        # step_inputs in C: every pointer fixed, nothing to check but the C function's own
        lean = {"rows": (), "shared": (), "outputs": (), "scalar_row": False}
        self._step_inputs_fast = (
            _fastpath.caller(model.library, "controller_step", lean,
                             (*fixed[0], *self._inputs_ptrs, self._tau_ptr), fixed[1])
            if model._fastcall else None)

    @property
    def theta_hat(self) -> np.ndarray:
        """The current parameter estimate, shape (n_theta,) (a copy); with parameters="base"
        the base parameters are its first n_base entries."""
        return np.array(self._ffi.unpack(self.state.theta_hat, self.model.n_theta))

    def step(self, X: ArrayLike, Xdot: ArrayLike, X_d: ArrayLike, Xdot_d: ArrayLike,
             Xddot_d: ArrayLike, *, out: NDArray[np.float64] | None = None
             ) -> NDArray[np.float64]:
        """The actuator forces for one control period; advances the controller state.

        Parameters
        ----------
        X : array_like, shape (n_x,)
            Measured pose [z, alpha, beta] (m, rad, rad).
        Xdot : array_like, shape (n_x,)
            Measured task velocity (m/s, rad/s, rad/s).
        X_d, Xdot_d, Xddot_d : array_like, shape (n_x,)
            Desired pose, velocity and acceleration at this period's time.
        out : ndarray, shape (n_q,), optional
            Where to write tau_a: a float64 array, C-contiguous, writeable, not overlapping
            the inputs; it is returned (no allocation per call). Unchanged on an error.

        Returns
        -------
        ndarray, shape (n_q,)
            tau_a, the actuator forces (N) to hold during the period (`out` if given).

        Raises
        ------
        ModelError
            For a bad shape or a non-finite input (``ERR_NONFINITE``), a pose X outside the
            workspace (abs(alpha) >= alpha_max: ``ERR_SINGULAR_ALPHA``; a limb outside the
            stroke: ``ERR_STROKE``), an ill-conditioned J0^T J0 (``ERR_ILL_CONDITIONED``) or
            a control that is not finite (``ERR_NONFINITE_OUTPUT``). The state is then
            unchanged.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Controller, Model
        >>> ctrl = Controller(Model())
        >>> X = np.array([0.75, 0.0, 0.0])
        >>> ctrl.step(X, np.zeros(3), X, np.zeros(3), np.zeros(3)).shape
        (4,)
        """
        tau = self._step_fast(X, Xdot, X_d, Xdot_d, Xddot_d, out)
        if tau is not None:
            return tau
        # The general path (anything but plain arrays, or a failing status): convert, check
        # `out`, call, explain. A failed call changed nothing, so calling again is safe.
        fb, d = self._ffi.from_buffer, self._double_array
        inputs = (X, Xdot, X_d, Xdot_d, Xddot_d)
        ptrs = tuple(fb(d, _single(a, n, self.model.n_x)) for a, n in zip(inputs, _STEP_INPUTS))
        if out is None:
            tau_ptr = self._tau_ptr
        else:
            _checked_out("step: out", out, self._tau.shape, zip(_STEP_WHAT, inputs))
            tau_ptr = fb(d, out)
        status = self._lib.prm_controller_step(self._model_c, self.params, self.state, *ptrs,
                                               tau_ptr, self.signals)
        if status:
            raise self._error(status, {n: np.frombuffer(self._ffi.buffer(p), dtype=float).copy()
                                       for n, p in zip(_STEP_INPUTS, ptrs)})
        return self._tau.copy() if out is None else out

    @property
    def inputs(self) -> NDArray[np.float64]:
        """The buffers of `step_inputs`, shape (5, n_x): rows X, Xdot, X_d, Xdot_d, Xddot_d
        (write into them; the array itself cannot be replaced)."""
        return self._inputs

    def step_inputs(self) -> NDArray[np.float64]:
        """`step` on the controller's own buffers: the lean path of a control loop.

        Write the measurements and the desired motion into the rows of `inputs` (X, Xdot,
        X_d, Xdot_d, Xddot_d, each shape (n_x,)), then call this: no argument is converted,
        checked in Python or allocated (the C function still checks every value).

        Returns
        -------
        ndarray, shape (n_q,)
            tau_a (N): the controller's own array, overwritten by the next call (copy it to
            keep it).

        Raises
        ------
        ModelError
            As `step`; the state is then unchanged.

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync import Controller, Model
        >>> ctrl = Controller(Model())
        >>> ctrl.inputs[:] = [[0.75, 0, 0], [0, 0, 0], [0.75, 0, 0], [0, 0, 0], [0, 0, 0]]
        >>> tau = ctrl.step_inputs()
        >>> bool(np.array_equal(tau, Controller(Model()).step(*ctrl.inputs)))
        True
        """
        fast = self._step_inputs_fast  # every pointer fixed: only the C checks remain
        if fast is not None and fast() is not None:
            return self._tau
        status = self._lib.prm_controller_step(self._model_c, self.params, self.state,
                                               *self._inputs_ptrs, self._tau_ptr,
                                               self.signals)
        if status:
            raise self._error(status, {n: self._inputs[i].copy()
                                       for i, n in enumerate(_STEP_INPUTS)})
        return self._tau

    def _error(self, status: int, args: dict[str, np.ndarray]) -> ModelError:
        text = self.model.status_text(status)
        detail = ", ".join(f"{k} = {v.tolist()}" for k, v in args.items())
        if status == Status.ERR_NONFINITE:
            detail = _nonfinite(args) or _nonfinite({"state.theta_hat": self.theta_hat}) or (
                "the controller state is not finite")
        elif status in (Status.ERR_SINGULAR_ALPHA, Status.ERR_STROKE):
            detail = _pose_detail(self.model, status, args["X"])
        elif status == Status.ERR_ILL_CONDITIONED:
            detail += f"; {_pose_detail(self.model, status, args['X'])}"
        elif status == Status.ERR_DOMAIN:
            try:
                self.model.inverse_kinematics(args["X_d"])
                why = "see the controller parameters"
            except ModelError as exc:
                why = str(exc).split(": ", 2)[-1]
            detail = (f"the desired pose X_d = {args['X_d'].tolist()} is outside the workspace "
                      f"({why})")
        return ModelError(f"controller_step: {text} ({status_name(status)}): {detail}", status)


def _cond(model: Model, X: np.ndarray) -> float:
    """The condition estimate of J0^T J0 at X (also where it exceeds cond_max)."""
    ffi = model.ffi
    tau, cond = np.empty(model.n_q), np.empty(1)
    model.lib.prm_batch_actuator_forces(
        model.c_model, 1, ffi.from_buffer("double[]", np.ascontiguousarray(X, dtype=float)),
        ffi.from_buffer("double[]", np.zeros(model.n_x)), ffi.from_buffer("double[]", tau),
        ffi.from_buffer("double[]", cond), ffi.new("long *"))
    return float(cond[0])


def _pose_detail(model: Model, status: int, X: np.ndarray, with_X: bool = True) -> str:
    """Why the pose X is outside the workspace (or ill-conditioned), with the numbers."""
    lim = model.config.limits
    X = np.ascontiguousarray(X, dtype=float)
    at = f"X = {X.tolist()}: " if with_X else ""
    if status == Status.ERR_SINGULAR_ALPHA:
        return f"{at}|alpha| = {abs(float(X[1])):.10g} >= alpha_max = {lim.alpha_max!r}"
    if status == Status.ERR_STROKE:
        q = model.limb_lengths(X)
        lo, hi = lim.stroke
        out = ", ".join(f"d_{i + 1} = {d:.10g} m" for i, d in enumerate(q)
                        if not lo <= d <= hi)
        return f"{at}limb lengths outside the stroke [{lo}, {hi}] m: {out}"
    if status == Status.ERR_ILL_CONDITIONED:
        return f"{at}cond(J0^T J0) = {_cond(model, X):.4g} > cond_max = {lim.cond_max:.4g}"
    return f"X = {X.tolist()}"


def _stop_detail(model: Model, status: int, result: Any, force_max: float, traj: Any) -> str:
    """The numbers behind a stop: which limb, which actuator, which value against which limit."""
    ffi = model.ffi
    X = np.array(ffi.unpack(result.X, model.n_x))
    Xdot = np.array(ffi.unpack(result.Xdot, model.n_x))
    if status in (Status.ERR_SINGULAR_ALPHA, Status.ERR_STROKE) and np.all(np.isfinite(X)):
        return _pose_detail(model, status, X, with_X=False)
    if status == Status.ERR_ILL_CONDITIONED:  # J0^T J0 at X, or (period 0 only) M(X0)
        if _cond(model, X) <= model.config.limits.cond_max:
            return ("M(X0) of the plant is not positive definite or is ill-conditioned: "
                    "check the plant's theta")
        return _pose_detail(model, status, X, with_X=False)
    if status == Status.ERR_SATURATED:
        tau = np.array(ffi.unpack(result.tau_a, model.n_q))
        over = ", ".join(f"tau_{i + 1} = {v:.6g} N" for i, v in enumerate(tau)
                         if not abs(v) <= force_max)
        return f"{over} beyond force_max = {force_max:g} N"
    if status == Status.ERR_INTERRUPTED:
        return "stopped on request (Ctrl-C / SIGINT); the samples logged until then are kept"
    if status == Status.ERR_NONFINITE_OUTPUT:
        bad = [k for k, v in (("X", X), ("Xdot", Xdot)) if not np.all(np.isfinite(v))]
        if bad:  # C reports the last finite state: an X or Xdot here is not expected
            return f"the run diverged: {' and '.join(bad)} not finite"
        return ("the run diverged in this period: the state after it, the control or the "
                "controller state is not finite")
    if status == Status.ERR_DOMAIN:
        Xd, Vd, Ad = (np.empty(model.n_x) for _ in range(3))
        model.lib.prm_trajectory_eval(traj, result.t, ffi.from_buffer("double[]", Xd),
                                      ffi.from_buffer("double[]", Vd),
                                      ffi.from_buffer("double[]", Ad))
        try:
            model.inverse_kinematics(Xd)
            why = "its velocity or acceleration is not finite"
        except ModelError as exc:
            why = str(exc).split(": ", 2)[-1]
        return f"the desired pose X_d(t) = {Xd.tolist()} is outside the workspace ({why})"
    return ""


def _resolve_trajectory(default: config.Trajectory, given: Any,
                        names: tuple[str, ...]) -> config.Trajectory:
    """simulate()'s trajectory argument: a Trajectory, a TOML file with [trajectory] (e.g. from
    python -m codegen.excitation), or a dict overriding keys of the configured one; of as
    many coordinates as the robot's task coordinates (names)."""
    n = len(names)  # one offset and one term list per task coordinate
    if given is None:
        return default
    if isinstance(given, config.Trajectory):
        if len(given.offset) != n or len(given.terms) != n:
            raise _fail(f"trajectory: {len(given.offset)} offsets and {len(given.terms)} term "
                        f"lists, the robot has {n} task coordinates ({', '.join(names)})")
        return given
    if isinstance(given, (str, Path)):
        return config.load_trajectory(given, n, names)
    if not isinstance(given, dict):
        raise _fail(f"trajectory: expected a dict, a Trajectory or a file, got {_short(given)}")
    known = {"offset", "amplitude", "omega", "terms"}
    unknown = set(given) - known
    if unknown:
        raise _fail(f"trajectory: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    offset = _vector("trajectory.offset", given.get("offset", default.offset), (n,))
    if "terms" in given:
        return config.trajectory_from_dict(
            {"offset": offset.tolist(), "terms": given["terms"]}, "trajectory", n, names)
    try:
        amplitude, omega = default.amplitude, default.omega
    except AttributeError:  # the configured trajectory is not a single sine per coordinate
        amplitude = omega = None
    amplitude = _vector("trajectory.amplitude", given.get("amplitude", amplitude), (n,))
    omega = _vector("trajectory.omega", given.get("omega", omega), (n,))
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


def _run_interruptibly(fn: Any, args: tuple, settings: Any, ffi: Any, n_steps: int,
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
            raise _fail(f"trajectory: {len(terms)} terms for coordinate {j}, at most "
                        f"{config.MAX_TRAJECTORY_TERMS}")
        traj.n_terms[j] = len(terms)
        for k, (sin_amp, cos_amp, w) in enumerate(terms):
            traj.s[j][k], traj.c[j][k], traj.w[j][k] = sin_amp, cos_amp, w
    return traj


def simulate(model: Model | RobotConfig | str | Path | None = None, *,
             scenario: str | None = None,
             variant: str | None = None, duration: float | None = None,
             period: float | None = None, noise: float | None = None, seed: int | None = None,
             log_every: int | None = None, theta_hat0: Any = None,
             theta_hat_scale: float | None = None, X0: Any = None,
             initial_offset: Any = None, Xdot0: Any = None, force_max: float | None = None,
             trajectory: dict | config.Trajectory | str | Path | None = None,
             disturbance_space: str | None = None, disturbance_hold: float | None = None,
             sensor_noise_X: Any = None, sensor_noise_Xdot: Any = None,
             stop: Stop | None = None,  # Stop.set() from another thread ends the run
             **controller_overrides: Any) -> SimulationResult:
    """Run a closed-loop simulation in C: the paper scenario (docs/model.md section 8) by default.

    Every period of ``period`` seconds the controller computes the actuator forces from the
    state (as the sensors report it); the plant (the model with its theta) is integrated by
    RK4 over the period with the forces held and F_X = J0(X)^T tau_a - tau_d, where the
    disturbance tau_d ~ U[-noise, noise]^3 is drawn from a generator seeded by ``seed``.
    Every argument defaults to the configuration (``model.config``), over which a
    `scenario` applies first.

    Parameters
    ----------
    model : Model, RobotConfig, str, Path or None, optional
        The model, or a configuration (or its TOML path) to make one; None: the paper's
        robot.
    scenario : str, optional
        A named set of settings (`prm_sync.scenarios.SCENARIOS`, e.g. "paper-estimates";
        None or "default": the configuration as it is); the keywords given here apply over
        it.
    variant : {"smc", "high_gain", "high_frequency"}, optional
        The controller's robust term (AS-SMC, AS-High-Gain, AS-High-Frequency).
    duration : float, optional
        Length of the run (s); a whole number of periods.
    period : float, optional
        Control period (s), 1e-4 (10 kHz) by default.
    noise : float, optional
        Disturbance amplitude, >= 0 (N, N m, N m; N on the actuators with
        ``disturbance_space="joint"``).
    seed : int, optional
        Seed of the disturbance and sensor-noise generators.
    log_every : int, optional
        Log one sample every this many periods; default: one per millisecond.
    theta_hat0 : array_like, shape (n_theta,), optional
        Initial parameter estimate; default ``theta_hat_scale`` x the plant's theta.
    theta_hat_scale : float, optional
        The default initial estimate's factor; default ``simulation.theta_hat_scale``.
    X0 : array_like, shape (n_x,), optional
        Initial pose (m, rad, rad); default X_d(0) + ``initial_offset``.
    initial_offset : array_like, shape (n_x,), optional
        Offset of the default X0 from X_d(0); default ``simulation.initial_offset``.
    Xdot0 : array_like, shape (n_x,), optional
        Initial velocity (m/s, rad/s, rad/s); default at rest.
    force_max : float, optional
        A run stops when some abs(tau_a) exceeds this (N); default ``limits.force_max``.
    trajectory : dict, Trajectory, str or Path, optional
        The desired motion: a `prm_sync.config.Trajectory`, a TOML file with a
        ``[trajectory]`` table (e.g. ``examples/excitation.toml``), or a dict of keys
        (offset, amplitude, omega, terms) overriding the configured trajectory.
    disturbance_space : {"task", "joint"}, optional
        Where the disturbance acts: "task" (tau_d, the paper's eq. 30) or "joint" (added to
        tau_a on the four actuators).
    disturbance_hold : float, optional
        How long a draw is held (s, a whole number of periods; 0: one period).
    sensor_noise_X, sensor_noise_Xdot : float or array_like, shape (n_x,), optional
        Standard deviations of the Gaussian noise on the X and Xdot the controller sees
        (three values, or one for all; m, rad and m/s, rad/s).
    **controller_overrides
        Controller settings (rho, delta, K, Gamma, sigma, smc_norm, parameters="base",
        ...), as for `controller_params`.

    Returns
    -------
    SimulationResult
        The logged series (``r.t``, ``r.e``, ``r.tau_a``, ...) and how the run ended:
        ``r.ok``, ``r.status``, ``r.reason``, ``r.stop_time``, ``r.stop_X``.

    Raises
    ------
    ModelError
        For a bad argument (named, with its value; a ModelError is a ValueError), an unknown
        scenario, a start X0 or a desired X_d(0) outside the workspace, or settings the C
        library rejects.

    Notes
    -----
    The open choices of the paper (docs/model.md section 8) are the arguments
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
    """
    plan = _plan_of(dict(
        controller_overrides, model=model, scenario=scenario, variant=variant,
        duration=duration, period=period, noise=noise, seed=seed, log_every=log_every,
        theta_hat0=theta_hat0, theta_hat_scale=theta_hat_scale, X0=X0,
        initial_offset=initial_offset, Xdot0=Xdot0, force_max=force_max, trajectory=trajectory,
        disturbance_space=disturbance_space, disturbance_hold=disturbance_hold,
        sensor_noise_X=sensor_noise_X, sensor_noise_Xdot=sensor_noise_Xdot))
    status = _run_interruptibly(plan.model.lib.prm_simulate, plan.args(), plan.settings,
                                plan.model.ffi, plan.n_steps, stop)
    return plan.result(status)


#: simulate's keyword arguments besides the controller settings (and stop).
_GIVEN = ("variant", "duration", "period", "noise", "seed", "log_every", "theta_hat0",
          "theta_hat_scale", "X0", "initial_offset", "Xdot0", "force_max", "trajectory",
          "disturbance_space", "disturbance_hold", "sensor_noise_X", "sensor_noise_Xdot")


def _plan_of(arguments: dict[str, Any]) -> _Plan:
    """The plan of one run from simulate's keyword arguments (model and scenario among them;
    the rest that is not one of _GIVEN is a controller setting)."""
    from .scenarios import scenario_settings

    arguments = dict(arguments)
    if "stop" in arguments:
        raise _fail("stop: give one Stop to simulate_many, not one per run")
    model = arguments.pop("model", None)
    scenario = arguments.pop("scenario", None)
    given = {k: arguments.pop(k, None) for k in _GIVEN}
    overrides = arguments  # controller settings
    preset = scenario_settings(scenario)
    for one in (("theta_hat0", "theta_hat_scale"), ("X0", "initial_offset")):
        if any(given[k] is not None for k in one):  # two ways of giving one setting
            for k in one:
                preset.pop(k, None)
    for key, value in preset.items():
        if key in given:
            given[key] = value if given[key] is None else given[key]
        else:  # a controller setting
            overrides.setdefault(key, value)
    return _plan(model, scenario or "default", overrides, **given)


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
    runs : iterable of dict
        Per run, the keyword arguments of `simulate` (``model``, ``scenario``, ``variant``,
        ``seed``, ..., controller settings), except ``stop``. The models must be of one
        compiled robot (their parameters may differ: each run's model is its plant).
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
        If `runs` is not an iterable of dicts (one run's dict, a string and None are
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
        raise _fail(f"runs: expected a list of dicts of simulate's keyword arguments, got "
                    f"{type(runs).__name__}")
    plans = []
    for i, arguments in enumerate(runs):
        if not isinstance(arguments, dict):
            raise _fail(f"runs[{i}]: expected a dict of simulate's keyword arguments, got "
                        f"{type(arguments).__name__}")
        try:
            plans.append(_plan_of(arguments))
        except ValueError as exc:  # ModelError, or a setting's own error
            raise ModelError(f"runs[{i}]: {exc}", getattr(exc, "status", 0)) from None
    statuses = _run_plans(plans, stop)
    results = []
    for i, (plan, status) in enumerate(zip(plans, statuses)):
        try:
            results.append(plan.result(status))
        except ModelError as exc:  # refused by the C checks before its first period
            raise ModelError(f"runs[{i}]: {exc}", exc.status) from None
    return results


def _run_plans(plans: list[_Plan], stop: Stop | None = None) -> list[int]:
    """prm_simulate_many over the plans (one compiled robot): each run's status."""
    if not plans:
        return []
    lib, ffi = plans[0].model.lib, plans[0].model.ffi
    for i, plan in enumerate(plans):
        if plan.model.lib is not lib:
            raise _fail(f"runs[{i}]: its model is of another compiled robot than runs[0]'s "
                        f"({plan.model.library.origin} against "
                        f"{plans[0].model.library.origin}): simulate them separately")
    runs = ffi.new("prm_sim_run[]", len(plans))
    keep = []
    for c, plan in zip(runs, plans):
        (c.model, c.params, c.state, c.traj, c.settings, x0, xdot0, c.log,
         c.result) = plan.args()
        keep += [x0, xdot0]
        c.X0, c.Xdot0 = x0, xdot0
    # The call's length is every run's periods over the lanes, not the longest run's: many
    # short runs are one long call, which must be interruptible too.
    periods = max(max(p.n_steps for p in plans), sum(p.n_steps for p in plans) // lanes())
    status = _run_interruptibly(lib.prm_simulate_many, (runs, len(plans)),
                                [p.settings for p in plans], ffi, periods, stop)
    if status:  # only for arguments the plans never make (NULL, n < 0)
        raise ModelError(f"simulate_many: {status_name(status)}", status)
    return [int(p.c_result.status) for p in plans]


def _sensor_noise(name: str, value: Any, n_x: int) -> tuple[float, ...]:
    """One standard deviation for every coordinate, or one per coordinate."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        value = [value] * n_x
    elif isinstance(value, (list, tuple, np.ndarray)) and np.ndim(value) == 1 and len(value) == 1:
        value = [value[0]] * n_x
    return _setting(name, value, sizes=(n_x,))


@dataclasses.dataclass
class _Plan:
    """One run, checked and ready for C: its C arguments, buffers and what its result
    needs."""

    model: Model
    controller: Controller
    traj: Any
    settings: Any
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
        """prm_simulate's arguments."""
        ffi = self.model.ffi
        return (self.model.c_model, self.controller.params, self.controller.state, self.traj,
                self.settings, ffi.from_buffer("double[]", self.X0),
                ffi.from_buffer("double[]", self.Xdot0), self.log, self.c_result)

    def result(self, status: int) -> SimulationResult:
        """The SimulationResult of the run, once C returned status."""
        model, ffi, result, m = self.model, self.model.ffi, self.c_result, self.meta
        n_x = model.n_x
        widths = series_widths(n_x, model.n_q, model.n_theta)
        if status in (Status.ERR_NULL, Status.ERR_NONFINITE, Status.ERR_DOMAIN) and \
                result.step == 0:
            # Rejected before the first period (everything checked above passed, so this
            # is what only C checks, e.g. a plant theta changed through model.c_model).
            raise _status_error(model, "simulate: invalid settings", status)
        count = self.log.count
        series = {k: (v[:count, 0] if widths[k] == 1 else v[:count])
                  for k, v in self.buffers.items()}
        detail = (_stop_detail(model, status, result, m["force_max"], self.traj)
                  if status else "")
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
            status_text=model.status_text(int(result.status)) if status else "",
            theta_names=tuple(model.library.meta.THETA_NAMES), base_names=base.names,
            base_independent=base.independent, base_P=base.P,
            task_coordinates=model.task_coordinates, coordinate_units=model.coordinate_units)


def _plan(model: Model | RobotConfig | str | Path | None, scenario: str,
          controller_overrides: dict[str, Any], *, variant: str | None,
          duration: float | None, period: float | None, noise: float | None,
          seed: int | None, log_every: int | None, theta_hat0: Any,
          theta_hat_scale: float | None, X0: Any, initial_offset: Any, Xdot0: Any,
          force_max: float | None,
          trajectory: Any, disturbance_space: str | None, disturbance_hold: float | None,
          sensor_noise_X: Any, sensor_noise_Xdot: Any) -> _Plan:
    model = model if isinstance(model, Model) else Model(model)
    ffi, lib, n_x = model.ffi, model.lib, model.n_x
    widths = series_widths(n_x, model.n_q, model.n_theta)
    cfg = model.config
    sim = cfg.simulation
    period = sim.period if period is None else _setting("period", period)
    duration = sim.duration if duration is None else _setting("duration", duration)
    noise = sim.noise if noise is None else _setting("noise", noise)
    seed = sim.seed if seed is None else _setting("seed", seed)
    force_max = cfg.limits.force_max if force_max is None else _setting("force_max", force_max)
    space = sim.disturbance_space if disturbance_space is None else disturbance_space
    if not isinstance(space, str) or space not in DISTURBANCE_SPACES:
        raise _fail(f"disturbance_space: expected one of {', '.join(DISTURBANCE_SPACES)}, "
                    f"got {space!r}")
    hold = (sim.disturbance_hold if disturbance_hold is None
            else _setting("disturbance_hold", disturbance_hold))
    why = config.hold_problem(hold, period)
    if why:
        raise _fail(f"disturbance_hold: {why}, got {hold!r}")
    noise_X = (sim.sensor_noise_X if sensor_noise_X is None
               else _sensor_noise("sensor_noise_X", sensor_noise_X, n_x))
    noise_Xdot = (sim.sensor_noise_Xdot if sensor_noise_Xdot is None
                  else _sensor_noise("sensor_noise_Xdot", sensor_noise_Xdot, n_x))
    if theta_hat_scale is not None:
        theta_hat_scale = _setting("theta_hat_scale", theta_hat_scale)
        if theta_hat0 is not None:
            raise _fail("theta_hat_scale: give theta_hat0 or theta_hat_scale, not both")
        theta_hat0 = theta_hat_scale * model.theta
    if duration < period:
        raise _fail(f"duration: must be at least one period ({period}), got {duration!r}")
    steps = duration / period
    if BOUNDS["steps"].problem(round(steps)):  # a run that would not end (period 1e-12 s)
        raise _fail(f"duration: {duration!r} s is {steps:.3g} periods of {period} s, more "
                    f"than the {MAX_STEPS} a run may have (period too small?)")
    n_steps = int(round(steps))
    if abs(steps - n_steps) > 1e-6:  # a fraction of a period would be rounded away silently
        raise _fail(f"duration: {duration!r} s is {steps:.6g} periods of {period} s; it must "
                    f"be a whole number of periods (e.g. {n_steps * period:.6g} s)")
    if log_every is None:
        log_every = max(1, round(1e-3 / period))
    log_every = _setting("log_every", log_every)
    capacity = (n_steps + log_every - 1) // log_every
    log_bytes = capacity * sum(widths.values()) * 8
    if log_bytes > MAX_LOG_BYTES:
        raise _fail(f"log_every: {log_every} logs {capacity} samples of {duration} s, "
                    f"{log_bytes / 2**30:.3g} GiB, more than the {MAX_LOG_BYTES / 2**30:g} GiB "
                    f"allowed: use log_every >= "
                    f"{math.ceil(n_steps * sum(widths.values()) * 8 / MAX_LOG_BYTES)}")

    controller = Controller(model, variant, theta_hat0, dt=period, **controller_overrides)
    tr = _resolve_trajectory(cfg.trajectory, trajectory, model.task_coordinates)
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
    if X0 is not None and initial_offset is not None:
        raise _fail("initial_offset: give X0 or initial_offset, not both")
    offset = (sim.initial_offset if initial_offset is None
              else _setting("initial_offset", initial_offset, sizes=(n_x,)))
    X0 = (Xd0 + np.asarray(offset) if X0 is None
          else _vector("X0", _single(X0, "X0", n_x), (n_x,)))
    Xdot0 = (np.zeros(n_x) if Xdot0 is None
             else _vector("Xdot0", _single(Xdot0, "Xdot0", n_x), (n_x,)))
    try:
        model.inverse_kinematics(X0)
    except ModelError as exc:
        raise ModelError(f"X0: the start {X0.tolist()} is outside the workspace: {exc}",
                         exc.status) from None

    settings = ffi.new("prm_sim_settings *")
    settings.n_steps, settings.noise, settings.seed = n_steps, noise, seed
    settings.force_max, settings.log_every = force_max, log_every
    settings.disturbance_space = DISTURBANCE_SPACES.index(space)
    settings.disturbance_hold = config.hold_periods(hold, period)
    settings.sensor_noise_X, settings.sensor_noise_Xdot = list(noise_X), list(noise_Xdot)
    buffers = {k: np.full((capacity, w), np.nan) for k, w in widths.items()}
    log = ffi.new("prm_log *")
    log.capacity = capacity
    keep = []  # keep the cffi buffers alive for the call
    for k, buf in buffers.items():
        ptr = ffi.from_buffer("double[]", buf)
        keep.append(ptr)
        setattr(log, k, ptr)
    meta = dict(variant=variant or cfg.controller.variant, period=period, noise=noise,
                seed=seed, force_max=force_max,
                settings=dict(duration=duration, log_every=log_every, force_max=force_max,
                              scenario=scenario, disturbance_space=space,
                              disturbance_hold=hold, sensor_noise_X=tuple(noise_X),
                              sensor_noise_Xdot=tuple(noise_Xdot), **controller_overrides))
    return _Plan(model=model, controller=controller, traj=traj, settings=settings, X0=X0,
                 Xdot0=Xdot0, log=log, c_result=ffi.new("prm_sim_result *"),
                 buffers=buffers, keep=keep, n_steps=n_steps, traj_config=tr, meta=meta)
