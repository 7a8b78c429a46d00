"""The adaptive robust synchronous controller, stepped from Python: `Controller`, and the C
parameters of a configuration's controller (`controller_params`).

This is the controller `prm_sync.simulate` runs in C for a whole run; `Controller` exposes
``prm_controller_step`` for a loop of your own (a real robot, another plant); its
`Controller.step` raises `prm_sync.errors.RunStopped` (carrying the `Status`) for what ends a
run, where `simulate` returns it as the result's status. The module also explains a
controller's or a run's stop (`pose_detail`, `stop_detail`): which pose, limb or actuator,
against which limit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from prm_sync import config, theta_layout
from prm_sync.config import SMC_NORMS, VARIANTS

from . import _fastpath
from .arrays import checked_out, nonfinite, short, single
from .distribute import distribution_defaults, set_distribution
from .errors import RUN_STOPS, ModelError, RunStopped, Status, status_name
from .model import Model
from .run_settings import check_setting

PARAMETER_SETS = config.PARAMETER_SETS  # order of prm_controller_params.parameters

__all__ = ["PARAMETER_SETS", "Controller", "controller_params"]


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
        smc_norm ("euclidean" or "componentwise"), distribution ("pseudo-inverse" or
        "limits") with its preload, force_min and force_max (`prm_sync.distribute`).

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
              "smc_norm": c.smc_norm, "actuator_parameters": c.actuator_parameters,
              **distribution_defaults(cfg)}
    if overrides.get("distribution") == "pseudo-inverse":  # the configuration's limits go
        values.update(preload=None, force_min=None)        # with its "limits"
    unknown = set(overrides) - set(values)
    if unknown:
        raise ModelError(f"unknown controller setting(s): {sorted(unknown)}; known: "
                    f"{sorted(values)}")
    values.update(overrides)
    if not isinstance(values["variant"], str) or values["variant"] not in VARIANTS:
        raise ModelError(f"variant: expected one of {', '.join(VARIANTS)}, "
                    f"got {values['variant']!r}")
    if not isinstance(values["epsddot"], str) or values["epsddot"] not in (
            "backward_difference", "zero"):
        raise ModelError(f"epsddot: expected backward_difference or zero, "
                    f"got {values['epsddot']!r}")
    if values["parameters"] not in PARAMETER_SETS:
        raise ModelError(f"parameters: expected one of {', '.join(PARAMETER_SETS)}, "
                    f"got {values['parameters']!r}")
    if not isinstance(values["smc_norm"], str) or values["smc_norm"] not in SMC_NORMS:
        raise ModelError(f"smc_norm: expected one of {', '.join(SMC_NORMS)}, "
                    f"got {values['smc_norm']!r}")
    p = model.ffi.new("prm_controller_params *")
    for name in ("P", "Q", "K", "Lambda"):
        setattr(p, name, list(check_setting(name, values[name], sizes=(model.n_x,))))
    mode = values["actuator_parameters"]
    if not isinstance(mode, str) or mode not in theta_layout.ACTUATOR_MODES:
        raise ModelError(f"actuator_parameters: expected one of "
                         f"{', '.join(theta_layout.ACTUATOR_MODES)}, got {mode!r}")
    if mode != "adapt" and all(k in theta_layout.BODY_KINDS for k in model.theta_kinds):
        raise ModelError(f"actuator_parameters: {mode!r} means nothing for this robot: it has "
                         "no actuator or passive-joint parameters (only 'adapt' applies)")
    gamma = np.array(check_setting("Gamma", values["Gamma"], sizes=(4, n_base, n_theta)))
    if gamma.size == 4 or (gamma.size == n_theta and mode != "adapt"):
        gamma = np.array(list(theta_layout.expand_gamma(
            gamma, model.theta_kinds, model.transmission_ratios,
            actuator=c.Gamma_actuator, damping=c.Gamma_damping, mode=mode)))
    if values["parameters"] == "base":
        # Base mode: Gamma of each base parameter, by default that of the standard parameter
        # that defines it (beta_i = theta_{independent_i} + regrouped ones).
        if gamma.size == n_theta:
            gamma = gamma[list(model.base_map.independent)]
        gamma = np.concatenate([gamma, np.zeros(n_theta - n_base)])
    elif gamma.size != n_theta:
        raise ModelError(f"Gamma: {n_base} values are for parameters = 'base'; expected 4 or "
                    f"{n_theta}, got {gamma.size}")
    p.Gamma = list(gamma)
    for name, bound in (("rho", "rho"), ("delta", "delta"), ("s_min", "smc_s_min"),
                        ("dt", "period"), ("sigma", "sigma")):
        setattr(p, name, check_setting(name, values[name], bound))
    if p.sigma * p.dt > 1:
        raise ModelError(f"sigma: sigma * period must not exceed 1 (the leakage step would "
                    f"overshoot), got sigma = {values['sigma']!r} with period {p.dt!r} "
                    f"(PRM_ERR_DOMAIN)")
    if values["variant"] == "high_gain" and not p.delta > 0:
        raise ModelError(f"delta: must be positive for high_gain (it divides), got "
                    f"{values['delta']!r} (PRM_ERR_DOMAIN)")
    p.variant = VARIANTS.index(values["variant"])
    p.epsddot = 0 if values["epsddot"] == "backward_difference" else 1
    p.parameters = PARAMETER_SETS.index(values["parameters"])
    p.smc_norm = SMC_NORMS.index(values["smc_norm"])
    set_distribution(model, p, values)
    return p


def status_error(model: Model, what: str, status: int) -> ModelError:
    return ModelError(f"{what}: {model.status_text(status)} ({status_name(status)})", status)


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
    prm_sync.drive : this controller around a plant of your own, with simulate's log,
        stop reasons and result (prm_sync.closed_loop).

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
            raise ModelError(f"model: expected a prm_sync.Model, got {short(model)}")
        self.model = model
        ffi = self._ffi = model.ffi
        self._lib = model.lib
        self.params = controller_params(model, variant, **overrides)
        self.state = ffi.new("prm_controller_state *")
        n_theta, n_base = model.n_theta, model.n_base
        mode = overrides.get("actuator_parameters",
                             model.config.controller.actuator_parameters)
        th0 = (theta_layout.initial_estimate(model.theta,
                                             model.config.simulation.theta_hat_scale,
                                             model.theta_kinds, mode)
               if theta_hat0 is None else single(theta_hat0, "theta_hat0", n_theta))
        if not np.all(np.isfinite(th0)):
            raise ModelError(nonfinite({"theta_hat0": th0}), Status.ERR_NONFINITE)
        self.base = self.params.parameters == PARAMETER_SETS.index("base")
        if self.base:  # estimate beta = P theta, held in the first n_base entries
            th0 = np.concatenate([model.base_parameters(th0), np.zeros(n_theta - n_base)])
        status = self._lib.prm_controller_init(self.params, ffi.from_buffer("double[]", th0),
                                               self.state)
        if status:
            raise status_error(model, "controller parameters", status)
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
        prm_sync.errors.RunStopped
            For what ends a run (`simulate` returns it as the result's status): a pose X
            outside the workspace (abs(alpha) >= alpha_max: ``ERR_SINGULAR_ALPHA``; a limb
            outside the stroke: ``ERR_STROKE``), a desired pose X_d outside it
            (``ERR_DOMAIN``), an ill-conditioned J0^T J0 (``ERR_ILL_CONDITIONED``) or a control
            that is not finite (``ERR_NONFINITE_OUTPUT``); ``exc.status`` is the `Status`. A
            RunStopped is a ModelError. The state is then unchanged.
        ModelError
            For a bad shape or a non-finite input (``ERR_NONFINITE``). The state is then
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
        tau: NDArray[np.float64] | None = self._step_fast(X, Xdot, X_d, Xdot_d, Xddot_d, out)
        if tau is not None:
            return tau
        # The general path (anything but plain arrays, or a failing status): convert, check
        # `out`, call, explain. A failed call changed nothing, so calling again is safe.
        fb, d = self._ffi.from_buffer, self._double_array
        inputs = (X, Xdot, X_d, Xdot_d, Xddot_d)
        ptrs = tuple(fb(d, single(a, n, self.model.n_x)) for a, n in zip(inputs, _STEP_INPUTS))
        if out is None:
            tau_ptr = self._tau_ptr
        else:
            checked_out("step: out", out, self._tau.shape, zip(_STEP_WHAT, inputs))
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
            detail = nonfinite(args) or nonfinite({"state.theta_hat": self.theta_hat}) or (
                "the controller state is not finite")
        elif status in (Status.ERR_SINGULAR_ALPHA, Status.ERR_STROKE, Status.ERR_WORKSPACE,
                        Status.ERR_NO_SOLUTION, Status.ERR_JOINT_LIMIT):
            detail = pose_detail(self.model, status, args["X"])
        elif status == Status.ERR_ILL_CONDITIONED:
            detail += f"; {pose_detail(self.model, status, args['X'])}"
        elif status == Status.ERR_DOMAIN:
            try:
                self.model.inverse_kinematics(args["X_d"])
                why = "see the controller parameters"
            except ModelError as exc:
                why = str(exc).split(": ", 2)[-1]
            detail = (f"the desired pose X_d = {args['X_d'].tolist()} is outside the workspace "
                      f"({why})")
        message = f"controller_step: {text} ({status_name(status)}): {detail}"
        if status in RUN_STOPS:  # what ends a run: simulate's stop reasons, documented
            return RunStopped(message, status)
        return ModelError(message, status)


def condition(model: Model, X: np.ndarray) -> float:
    """The condition estimate of J0^T J0 at X (also where it exceeds cond_max)."""
    ffi = model.ffi
    tau, cond = np.empty(model.n_q), np.empty(1)
    model.lib.prm_batch_actuator_forces(
        model.c_model, 1, ffi.from_buffer("double[]", np.ascontiguousarray(X, dtype=float)),
        ffi.from_buffer("double[]", np.zeros(model.n_x)), ffi.from_buffer("double[]", tau),
        ffi.from_buffer("double[]", cond), ffi.new("long *"))
    return float(cond[0])


def singularity_problem(model: Model, X: np.ndarray) -> str:
    """The singularity measures below limits.singularity_min at X, in words ("" if none, or
    if the bound is 0 or the model has no singularity kernel)."""
    bound = float(model.c_model.limits.singularity_min)
    if not bound > 0.0 or not getattr(model.lib, "PRM_HAS_SINGULARITY", 0):
        return ""
    ffi = model.ffi
    m = np.empty(3)
    if model.lib.prm_singularity(model.c_model,
                                 ffi.from_buffer("double[]", np.ascontiguousarray(X, float)),
                                 ffi.from_buffer("double[]", m)) != 0:
        return ""
    low = [f"{name} = {v:.4g}" for name, v in (("type2", m[0]), ("constraint", m[2]))
           if v >= 0.0 and not v >= bound]
    return (f"singularity measure {', '.join(low)} < singularity_min = {bound:g} "
            "(docs/design.md)") if low else ""


def pose_detail(model: Model, status: int, X: np.ndarray, with_X: bool = True) -> str:
    """Why the pose X is outside the workspace (or ill-conditioned), with the numbers."""
    lim = model.config.limits
    X = np.ascontiguousarray(X, dtype=float)
    at = f"X = {X.tolist()}: " if with_X else ""
    if status == Status.ERR_SINGULAR_ALPHA:
        return f"{at}|alpha| = {abs(float(X[1])):.10g} >= alpha_max = {lim.alpha_max!r}"
    if status == Status.ERR_STROKE:
        return at + lim.stroke_problem(model.limb_lengths(X), model.limb_names)
    if status == Status.ERR_ILL_CONDITIONED:
        cond = condition(model, X)
        why = singularity_problem(model, X)
        if why and cond <= lim.cond_max:
            return at + why
        return f"{at}cond(J0^T J0) = {cond:.4g} > cond_max = {lim.cond_max:.4g}"
    if status == Status.ERR_WORKSPACE:
        return at + model.outside_workspace(X)
    if status in (Status.ERR_NO_SOLUTION, Status.ERR_JOINT_LIMIT):
        return at + model.margin_problem(X, "real" if status == Status.ERR_NO_SOLUTION
                                         else "limit")
    return f"X = {X.tolist()}"


def stop_detail(model: Model, status: int, result: Any, force_max: float | Sequence[float],
                traj: Any) -> str:
    """The numbers behind a stop: which limb, which actuator, which value against which limit."""
    ffi = model.ffi
    X = np.array(ffi.unpack(result.X, model.n_x))
    Xdot = np.array(ffi.unpack(result.Xdot, model.n_x))
    if status in (Status.ERR_SINGULAR_ALPHA, Status.ERR_STROKE, Status.ERR_NO_SOLUTION,
                  Status.ERR_JOINT_LIMIT) and np.all(np.isfinite(X)):
        return pose_detail(model, status, X, with_X=False)
    if status == Status.ERR_ILL_CONDITIONED:  # J0^T J0 at X, or (period 0 only) M(X0)
        if condition(model, X) <= model.config.limits.cond_max:
            why = singularity_problem(model, X)
            if why:
                return why
            return ("M(X0) of the plant is not positive definite or is ill-conditioned: "
                    "check the plant's theta")
        return pose_detail(model, status, X, with_X=False)
    if status == Status.ERR_SATURATED:
        tau = np.array(ffi.unpack(result.tau_a, model.n_q))
        limits = dataclasses.replace(  # the run's force limits (a keyword may override them)
            model.config.limits, force_limits=tuple(np.broadcast_to(force_max, model.n_q)))
        return limits.force_problem(tau, model.limb_names)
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
