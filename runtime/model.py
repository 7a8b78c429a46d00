"""`Model`: the compiled kinematics and dynamics, numpy in and out.

Every method takes one state (e.g. X of shape (3,)) or a batch (shape (n, 3)); a batch is
looped in C. Inputs are checked for shape and dtype here and for finiteness and validity in
C; any failure raises `ModelError` (a ValueError) naming the argument, the row and the value.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from prm_sync import config as configuration
from prm_sync.config import RobotConfig

from . import library as libraries
from .errors import ModelError, Status, status_name
from .library import BaseParameterMap


def _short(value: Any, limit: int = 120) -> str:
    """repr of a value, shortened for messages."""
    try:
        text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def _array(value: Any, name: str, shape: tuple[int, ...]) -> tuple[np.ndarray, int, bool]:
    """(C-contiguous float64 array of shape (n, *shape), n, was a single state).

    Checks shape and dtype (real numbers: float, int, unsigned; not bool, complex, strings
    or objects); finiteness is checked in C, and explained by Model._explain.
    """
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged lists and the like
        raise ModelError(f"{name}: expected an array of real numbers, got {_short(value)} "
                         f"({exc})") from None
    if a.dtype != np.float64:
        if a.dtype.kind not in "iuf":
            raise ModelError(f"{name}: expected real numbers, got dtype {a.dtype} "
                             f"({_short(value)})")
        a = a.astype(np.float64)
    if a.shape == shape:
        return np.ascontiguousarray(a).reshape((1,) + shape), 1, True
    if a.ndim == len(shape) + 1 and a.shape[1:] == shape:
        return np.ascontiguousarray(a), a.shape[0], False
    want = ", ".join(str(s) for s in shape)
    raise ModelError(f"{name}: expected shape ({want}) or (n, {want}), got {a.shape} "
                     f"({_short(value)})")


def _nonfinite(values: dict[str, Any]) -> str:
    """'name = value' for every entry with a NaN or an infinity, with the positions."""
    out = []
    for k, v in values.items():
        a = np.asarray(v, dtype=float)
        bad = np.argwhere(~np.isfinite(a))
        where = ", ".join(f"[{', '.join(map(str, i))}] = {float(a[tuple(i)])!r}"
                          for i in bad[:4])
        if bad.size:
            out.append(f"{k} = {_short(a)} (not finite at {where})")
    return "; ".join(out)


class Model:
    """The manipulator model compiled from a generation, with the parameters of a configuration.

    The geometry is compiled into the C code: Model(config) finds the compiled model of the
    configuration's geometry (the built-in one, or one made by `prm-sync generate`, see
    prm_sync.library), or takes the directory of a generated model as `library`. Inertial
    parameters and validity limits are taken from the configuration at run time.
    """

    def __init__(self, config: RobotConfig | str | Path | None = None, *,
                 library: str | Path | libraries.Library | None = None, theta: Any = None):
        """theta: inertial parameters (n_theta,; kg, kg m^2) instead of the configured ones,
        e.g. an identified, physically consistent estimate to simulate the plant with."""
        if not (config is None or isinstance(config, (RobotConfig, str, Path))):
            raise ModelError(f"config: expected a RobotConfig, a path or None, got "
                             f"{_short(config)}")
        cfg = config if isinstance(config, RobotConfig) else configuration.load(config)
        wanted = cfg.geometry_hash()
        if isinstance(library, libraries.Library):
            lib = library
        elif library is not None:
            lib = libraries.load(library)
        else:
            found = libraries.find(wanted)
            if found is None:
                raise configuration.ConfigError(
                    f"{cfg.source}: no compiled model for its geometry (hash {wanted}; the "
                    f"built-in model has {libraries.builtin().geometry_hash}): run "
                    f"`prm-sync generate --config {cfg.source}` (then Model() finds it), or "
                    "pass library=DIR for a model generated with --out DIR")
            lib = found
        if lib.geometry_hash != wanted:
            raise configuration.ConfigError(
                f"{cfg.source}: geometry hash {wanted} differs from that of the compiled model "
                f"({lib.origin}: {lib.geometry_hash}): run "
                f"`prm-sync generate --config {cfg.source}` and load that")
        if cfg.n_theta != lib.n_theta or cfg.n_task != lib.n_x:
            raise configuration.ConfigError(
                f"{cfg.source}: {cfg.n_theta} inertial parameters and {cfg.n_task} task "
                f"coordinates, the compiled model has {lib.n_theta} and {lib.n_x}")
        self.config = cfg
        self.library = lib
        self._ffi, self._lib, self._fast = lib.ffi, lib.lib, lib.fast
        # A description's robot has its inertial parameters in the description, compiled
        # into the model (prm_meta.THETA); the 2RPU-2SPR's are the configuration's [bodies].
        self.theta = (np.array(lib.meta.THETA, dtype=float) if cfg.facts is not None
                      else cfg.theta())
        if theta is not None:
            th = np.asarray(theta, dtype=float) if np.ndim(theta) == 1 else None
            if th is None or th.shape != (lib.n_theta,) or not np.all(np.isfinite(th)):
                raise ModelError(f"theta: expected {lib.n_theta} finite numbers, got "
                                 f"{_short(theta)}")
            self.theta = th.copy()
        self.theta.setflags(write=False)  # copied into C once: changing it would not reach C
        self._c = self._ffi.new("prm_model *")
        self._c[0] = self._lib.prm_model_default()  # the compiled workspace box, if any
        self._c.theta = list(self.theta)
        lim = cfg.limits
        if self.has_alpha_max:
            self._c.limits.alpha_max = lim.alpha_max
        self._c.limits.cond_max = lim.cond_max
        self._c.limits.stroke_min, self._c.limits.stroke_max = lim.stroke
        self._c.limits.fk_tolerance = lim.fk_tolerance
        self._c.limits.fk_residual_max = lim.fk_residual_max
        self._c.limits.fk_max_iterations = lim.fk_max_iterations

    def __repr__(self) -> str:
        return (f"Model({self.config.source!r}: n_x={self.n_x}, n_q={self.n_q}, "
                f"n_theta={self.n_theta}, n_base={self.n_base}; {self.library.origin})")

    # Sizes of the compiled model (from the code generator's metadata).
    @property
    def n_x(self) -> int:
        """Number of task coordinates."""
        return self.library.n_x

    @property
    def n_q(self) -> int:
        """Number of actuators."""
        return self.library.n_q

    @property
    def n_theta(self) -> int:
        """Number of standard inertial parameters."""
        return self.library.n_theta

    @property
    def n_base(self) -> int:
        """Number of base (identifiable) parameters."""
        return self.library.n_base

    @property
    def has_alpha_max(self) -> bool:
        """Whether the model bounds |alpha| by limits.alpha_max (the 2RPU-2SPR); a robot of a
        description is bounded by the box of its coordinate ranges instead."""
        return bool(getattr(self.library.meta, "HAS_ALPHA_MAX", True))

    @property
    def task_coordinates(self) -> tuple[str, ...]:
        """Names of the task coordinates (of the generated model)."""
        return tuple(getattr(self.library.meta, "TASK_COORDINATES",
                             configuration.TASK_COORDINATES))

    @property
    def coordinate_units(self) -> tuple[str, ...]:
        return tuple(getattr(self.library.meta, "COORDINATE_UNITS", ("m", "rad", "rad")))

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies in the order of theta (4 parameters each)."""
        return tuple(getattr(self.library.meta, "BODY_NAMES", configuration.BODY_NAMES))

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(X_min, X_max) of the workspace box (a robot of a description), else None."""
        if self.has_alpha_max:
            return None
        lim = self._c.limits
        return (np.array(self._ffi.unpack(lim.X_min, self.n_x)),
                np.array(self._ffi.unpack(lim.X_max, self.n_x)))

    @property
    def c_model(self) -> Any:
        """The cffi `prm_model *` (for callers of the C API through this binding)."""
        return self._c

    @property
    def ffi(self) -> Any:
        """The cffi FFI of the compiled model (for callers of its C API)."""
        return self._ffi

    @property
    def lib(self) -> Any:
        """The compiled C library (prm_* functions and constants)."""
        return self._lib

    # -- plumbing ------------------------------------------------------------------------

    def _rows(self, args: dict[str, tuple[Any, tuple[int, ...]]]):
        arrays, sizes = {}, {}
        for name, (value, shape) in args.items():
            a, m, one = _array(value, name, shape)
            arrays[name] = a
            if not one:
                sizes[name] = m
        if len(set(sizes.values())) > 1:
            raise ModelError(f"batch sizes differ: {sizes}")
        n = next(iter(sizes.values()), 1)
        for name, a in arrays.items():  # a single state broadcasts over a batch
            if a.shape[0] != n:
                arrays[name] = np.ascontiguousarray(np.broadcast_to(a, (n,) + a.shape[1:]))
        return arrays, n, not sizes

    def _shared(self, value: Any, name: str, shape: tuple[int, ...]):
        if value is None:
            return self._ffi.NULL, None
        if np.ndim(value) != len(shape):
            raise ModelError(f"{name}: expected shape {shape}, got {np.shape(value)}")
        a, n, one = _array(value, name, shape)
        if not one:
            raise ModelError(f"{name}: expected shape {shape}, got {np.shape(value)}")
        return self._ffi.from_buffer("double[]", a), a

    def _call(self, fname: str, rows: dict[str, np.ndarray], n: int, shared: list,
              outputs: list[np.ndarray], scalars: dict[str, np.ndarray] | None = None):
        ffi = self._ffi
        scalars = scalars or {}
        ptrs = [ffi.from_buffer("double[]", a) for a in rows.values()]
        ptrs += [ffi.from_buffer("double[]", s) for s in scalars.values()]
        ptrs += [p for p, _ in shared]
        ptrs += [ffi.from_buffer("double[]", o) for o in outputs]
        failed = ffi.new("long *")  # per call: concurrent calls must not share it
        status = getattr(self._lib, "prm_batch_" + fname)(self._c, n, *ptrs, failed)
        if status != 0:
            row = int(failed[0])
            values = {k: v[row] for k, v in rows.items()}
            values.update({k: v[row] for k, v in scalars.items()})
            values.update({k: v.reshape(-1) for k, (_, v) in zip(("theta", "wrench"), shared)
                           if v is not None})
            out_row = [o[row] for o in outputs] if row >= 0 else []
            raise ModelError(self._explain(fname, status, row, values, out_row), status, row)

    def status_text(self, status: int) -> str:
        """The C library's one-line description of a status."""
        return self._ffi.string(self._lib.prm_status_string(status)).decode()

    def _explain(self, fname: str, status: int, row: int, values: dict[str, Any],
                 outputs: list[np.ndarray] | None = None) -> str:
        """The message of a failed call: function, row, status and the values that caused it."""
        where = f"{fname}: row {row}: " if row >= 0 else f"{fname}: "
        text = self.status_text(status)
        lim = self.config.limits
        listed = ", ".join(f"{k} = {_short(np.asarray(v))}" for k, v in values.items())
        pose = next((k for k in ("X", "X0") if k in values), None)
        if status == Status.ERR_NONFINITE:
            detail = _nonfinite(values) or listed
        elif status == Status.ERR_SINGULAR_ALPHA and pose is not None:
            X = values[pose]
            detail = (f"{listed}: |alpha| of {pose} = {abs(float(X[1]))!r} >= "
                      f"alpha_max = {lim.alpha_max!r}")
        elif status == Status.ERR_SINGULAR_ALPHA:
            detail = f"{listed}: the resulting |alpha| >= alpha_max = {lim.alpha_max!r}"
        elif status == Status.ERR_WORKSPACE and pose is not None:
            detail = f"{listed}: {self.outside_workspace(values[pose])}"
        elif status == Status.ERR_STROKE:
            lo, hi = lim.stroke
            q = values.get("q")
            if q is None and outputs:  # inverse kinematics: the lengths it computed
                q = outputs[0]
            detail = listed
            if q is not None:
                out = [f"d_{i + 1} = {float(d):.6g} m" for i, d in enumerate(q)
                       if not lo <= d <= hi]
                detail += f"; limb lengths outside the stroke [{lo}, {hi}] m: {', '.join(out)}"
        elif status == Status.ERR_ILL_CONDITIONED and fname == "actuator_forces":
            cond = float(outputs[1][0]) if outputs else float("nan")
            detail = (f"{listed}; cond(J0^T J0) = {cond:.4g} > cond_max = {lim.cond_max:.4g} "
                      "(a singular or near-singular pose)")
        elif status == Status.ERR_ILL_CONDITIONED and fname == "forward_dynamics":
            detail = listed + "; " + self._mass_matrix_diagnosis(values)
        elif status == Status.ERR_DOMAIN and fname == "pose_from_rotation":
            detail = (f"{listed}: R must be a rotation Rx(alpha) Ry(beta) (orthonormal to 1e-6, "
                      "R[0, 1] = 0)")
        elif status == Status.ERR_DOMAIN and pose is not None:
            q = self.limb_lengths(values[pose])
            short = [f"d_{i + 1} = {d:.3g} m" for i, d in enumerate(q) if not d > 1e-6]
            detail = (f"{listed}: a limb of zero length ({', '.join(short)}): its direction is "
                      "undefined (a degenerate pose below the base)" if short else
                      f"{listed}: check the model's limits ({lim})")
        elif status == Status.ERR_DOMAIN:
            detail = f"{listed}: check the model's limits ({lim})"
        elif status == Status.ERR_NONFINITE_OUTPUT:
            detail = f"{listed}: the arithmetic overflowed for these finite inputs"
        else:
            detail = listed
        return f"{where}{text} ({status_name(status)}): {detail}"

    def outside_workspace(self, X: Any) -> str:
        """Which coordinates of X lie outside the workspace box, with the bounds."""
        box = self.workspace
        if box is None:
            return "no workspace box"
        X = np.asarray(X, dtype=float).reshape(-1)
        out = [f"{n} = {x:.6g} {u} not in [{lo:g}, {hi:g}]" for n, u, x, lo, hi in
               zip(self.task_coordinates, self.coordinate_units, X, *box)
               if not lo <= x <= hi]
        return ", ".join(out) + " (the workspace box of the description's coordinate ranges)"

    def limb_lengths(self, X: Any) -> np.ndarray:
        """d_i(X) (n_q,) for one pose, also outside the stroke (where inverse_kinematics
        raises); NaN where they cannot be evaluated."""
        ffi = self._ffi
        q, s = np.full(self.n_q, np.nan), np.empty(self.n_q * 3)
        self._lib.prm_batch_inverse_kinematics(
            self._c, 1, ffi.from_buffer("double[]", np.ascontiguousarray(X, dtype=float)),
            ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", s), ffi.new("long *"))
        return q

    def _mass_matrix_diagnosis(self, values: dict[str, Any]) -> str:
        """Why M(X, theta) cannot be solved with: its eigenvalues and condition."""
        theta = values.get("theta")
        try:
            M = self.mass_matrix(values["X"], theta)
        except ModelError:
            return "M(X, theta) could not be evaluated"
        ev = np.linalg.eigvalsh(M)
        cond_max = self.config.limits.cond_max
        what = ("is not positive definite" if ev[0] <= 0 else
                f"has condition {ev[-1] / ev[0]:.4g} (cond_max = {cond_max:.4g})")
        return f"M(X, theta) {what}: eigenvalues {ev.tolist()}"

    @staticmethod
    def _out(single: bool, *arrays: np.ndarray):
        res = tuple(a[0] if single else a for a in arrays)
        return res[0] if len(res) == 1 else res

    def _invoke(self, fname: str, *args: Any) -> Any:
        """Call prm_batch_<fname> with the arguments in the order of its signature (rows, then
        shared): the fast path for plain single states, else conversion, broadcasting and
        explained errors. Returns the output, or a tuple of outputs."""
        r = self._fast[fname](self._c, *args)
        if r is not None:
            return r
        sig = self.library.signature(fname)
        n_rows = len(sig["rows"])
        rows, n, single = self._rows({name: (v, tuple(shape)) for (name, shape), v
                                      in zip(sig["rows"], args[:n_rows])})
        shared = [self._shared(v, name, tuple(shape)) for (name, shape), v
                  in zip(sig["shared"], args[n_rows:])]
        outs = [np.empty((n, *shape)) for _, shape in sig["outputs"]]
        self._call(fname, rows, n, shared, outs)
        res = [o[0] for o in outs] if single else outs
        return res[0] if len(res) == 1 else tuple(res)

    # -- kinematics ----------------------------------------------------------------------

    def inverse_kinematics(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Limb lengths q (n_q,) and unit limb vectors s (n_q, 3) at pose X (n_x,)."""
        return self._invoke("inverse_kinematics", X)

    def jacobian(self, X: Any) -> np.ndarray:
        """J0 (n_q, n_x) with qdot = J0 Xdot."""
        return self._invoke("jacobian", X)

    def jacobian_dot_times_xdot(self, X: Any, Xdot: Any) -> np.ndarray:
        """Jdot0 Xdot (n_q,), so that qddot = J0 Xddot + Jdot0 Xdot."""
        return self._invoke("jacobian_dot_times_xdot", X, Xdot)

    def pose_from_rotation(self, R: Any, z: Any) -> np.ndarray:
        """X = [z, alpha, beta] from the platform rotation R = Rx(alpha) Ry(beta) (paper eq. 2).

        Only for a model generated with it (the 2RPU-2SPR; a description with [pose]
        from_rotation = true); otherwise ModelError with PRM_ERR_UNSUPPORTED."""
        if "pose_from_rotation" not in self.library.meta.SIGNATURES:
            raise ModelError(f"pose_from_rotation: the model of "
                             f"{getattr(self.library.meta, 'ROBOT', '?')} has no sensor map "
                             "X(R, z) (its description has no [pose] from_rotation = true): "
                             f"{self.status_text(Status.ERR_UNSUPPORTED)} "
                             "(PRM_ERR_UNSUPPORTED)", Status.ERR_UNSUPPORTED)
        rows, n, single = self._rows({"R": (R, (3, 3))})
        za, nz, one = _array(z, "z", ())
        za = za.reshape(-1)
        if one and not single:
            za = np.full(n, za[0])
        elif nz != n:
            raise ModelError(f"z: expected a scalar or {n} values, got shape {np.shape(z)}")
        X = np.empty((n, self.n_x))
        self._call("pose_from_rotation", rows, n, [], [X], scalars={"z": za})
        return self._out(single, X)

    def forward_kinematics(self, q: Any, X0: Any, *, return_info: bool = False):
        """X with q(X) = q, by Gauss-Newton from X0; raises ModelError if it does not converge.

        With return_info=True returns (X, iterations, residual) and does not raise on
        non-convergence of individual rows: check `residual` yourself.
        """
        ffi = self._ffi
        rows, n, single = self._rows({"q": (q, (self.n_q,)), "X0": (X0, (self.n_x,))})
        X = np.empty((n, self.n_x))
        iters = np.empty(n, dtype=np.intc)
        resid = np.empty(n)
        statuses = np.empty(n, dtype=np.intc)
        self._lib.prm_batch_forward_kinematics(
            self._c, n, ffi.from_buffer("double[]", rows["q"]),
            ffi.from_buffer("double[]", rows["X0"]), ffi.from_buffer("double[]", X),
            ffi.from_buffer("int[]", iters), ffi.from_buffer("double[]", resid),
            ffi.from_buffer("int[]", statuses))
        bad = np.flatnonzero(statuses)
        no_conv = Status.ERR_NO_CONVERGENCE
        if bad.size and not (return_info and np.all(statuses[bad] == no_conv)):
            row = int(bad[0])
            values = {"q": rows["q"][row], "X0": rows["X0"][row]}
            code = int(statuses[row])
            msg = self._explain("forward_kinematics", code, row, values)
            if code == no_conv:
                msg += (f"; {int(iters[row])} iterations, residual {resid[row]:.3g} m > "
                        f"fk_residual_max = {self.config.limits.fk_residual_max}, best "
                        f"X = {X[row].tolist()}")
            elif code == Status.ERR_ILL_CONDITIONED:
                msg += (f"; at the solution X = {X[row].tolist()} cond(J0^T J0) exceeds "
                        f"cond_max = {self.config.limits.cond_max:.4g}: not locally unique")
            raise ModelError(msg, code, row)
        if return_info:
            return self._out(single, X, iters, resid)
        return self._out(single, X)

    # -- dynamics ------------------------------------------------------------------------

    def mass_matrix(self, X: Any, theta: Any = None) -> np.ndarray:
        """M(X) (n_x, n_x); theta=None uses the configured parameters."""
        return self._invoke("mass_matrix", X, theta)

    def coriolis(self, X: Any, Xdot: Any, theta: Any = None) -> np.ndarray:
        """C(X, Xdot) (n_x, n_x), with Mdot - 2C skew-symmetric."""
        return self._invoke("coriolis", X, Xdot, theta)

    def gravity(self, X: Any, theta: Any = None, wrench: Any = None) -> np.ndarray:
        """N(X) (n_x,): gravity minus the external platform wrench [f_e, n_e] mapped by J_p^T."""
        return self._invoke("gravity", X, theta, wrench)

    def bias(self, X: Any, Xdot: Any, theta: Any = None, wrench: Any = None) -> np.ndarray:
        """C(X, Xdot) Xdot + N(X) (n_x,)."""
        return self._invoke("bias", X, Xdot, theta, wrench)

    def forward_dynamics(self, X: Any, Xdot: Any, F_X: Any, theta: Any = None,
                         wrench: Any = None) -> np.ndarray:
        """Xddot = M^-1 (F_X - C Xdot - N) (n_x,)."""
        return self._invoke("forward_dynamics", X, Xdot, F_X, theta, wrench)

    def regressor(self, X: Any, Xdot: Any, Xdot_r: Any, Xddot_r: Any) -> np.ndarray:
        """Y (n_x, n_theta) with Y Theta = M Xddot_r + C(X, Xdot) Xdot_r + N."""
        return self._invoke("regressor", X, Xdot, Xdot_r, Xddot_r)

    def base_regressor(self, X: Any, Xdot: Any, Xdot_r: Any, Xddot_r: Any) -> np.ndarray:
        """Y_b (n_x, n_base) with Y_b beta = Y theta (beta = base_parameters(theta))."""
        return self._invoke("base_regressor", X, Xdot, Xdot_r, Xddot_r)

    def base_parameters(self, theta: Any = None) -> np.ndarray:
        """beta = P theta (n_base,) of a parameter vector (n_theta,) or a batch (n, n_theta);
        theta=None: the configured parameters."""
        th = self.theta if theta is None else np.asarray(theta, float)
        return th @ self.base_map.P.T

    @property
    def base_map(self) -> BaseParameterMap:
        """The generated base parameters: names, defining indices and P (beta = P theta)."""
        return self.library.base_map

    def actuator_forces(self, X: Any, F_X: Any, *, return_cond: bool = False):
        """Minimum-norm tau_a (n_q,) with J0^T tau_a = F_X (optionally with cond(J0^T J0))."""
        tau, cond = self._invoke("actuator_forces", X, F_X)
        cond = cond[0] if cond.ndim == 1 else cond[:, 0]  # a scalar for one state
        return (tau, cond) if return_cond else tau
