"""`Model`: the compiled kinematics and dynamics, numpy in and out.

Every method takes one state (e.g. X of shape (3,)) or a batch (shape (n, 3)); a batch is
looped in C. Inputs are checked for shape and dtype here and for finiteness and validity in
C; any failure raises `ModelError` (a ValueError) naming the argument, the row and the value.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import robotconfig
from robotconfig import N_THETA, RobotConfig

from ._fastpath import FAST
from ._lib import ffi, lib

STATUS = {
    0: "PRM_OK", 1: "PRM_ERR_NULL", 2: "PRM_ERR_NONFINITE", 3: "PRM_ERR_SINGULAR_ALPHA",
    4: "PRM_ERR_ILL_CONDITIONED", 5: "PRM_ERR_NO_CONVERGENCE", 6: "PRM_ERR_STROKE",
    7: "PRM_ERR_DOMAIN", 8: "PRM_ERR_NONFINITE_OUTPUT", 9: "PRM_ERR_SATURATED",
}


class ModelError(ValueError):
    """A runtime call failed: `status` is the C status code, `row` the failing batch row."""

    def __init__(self, message: str, status: int = 0, row: int | None = None):
        super().__init__(message)
        self.status = status
        # status 0: rejected in Python (shape, dtype, a setting) before any C call
        self.status_name = STATUS.get(status, "unknown") if status else "ARGUMENT"
        self.row = row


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
    """The manipulator model compiled from generated/, with the parameters of a configuration.

    The geometry is compiled into the C code; the configuration passed here must have the
    same geometry (regenerate with `make generate CONFIG=...` otherwise). Inertial parameters
    and validity limits are taken from the configuration at run time.
    """

    def __init__(self, config: RobotConfig | str | Path | None = None):
        if not (config is None or isinstance(config, (RobotConfig, str, Path))):
            raise ModelError(f"config: expected a RobotConfig, a path or None, got "
                             f"{_short(config)}")
        cfg = config if isinstance(config, RobotConfig) else robotconfig.load(config)
        compiled = ffi.string(lib.prm_binding_geometry_hash()).decode()
        if compiled != cfg.geometry_hash():
            raise robotconfig.ConfigError(
                f"{cfg.source}: geometry hash {cfg.geometry_hash()} differs from the compiled "
                f"runtime's {compiled}: run `make generate CONFIG={cfg.source}`"
            )
        self.config = cfg
        self.theta = cfg.theta()
        self.theta.setflags(write=False)  # copied into C once: changing it would not reach C
        self._c = ffi.new("prm_model *")
        self._c.theta = list(self.theta)
        lim = cfg.limits
        self._c.limits.alpha_max = lim.alpha_max
        self._c.limits.cond_max = lim.cond_max
        self._c.limits.stroke_min, self._c.limits.stroke_max = lim.stroke
        self._c.limits.fk_tolerance = lim.fk_tolerance
        self._c.limits.fk_residual_max = lim.fk_residual_max
        self._c.limits.fk_max_iterations = lim.fk_max_iterations

    @property
    def c_model(self) -> Any:
        """The cffi `prm_model *` (for callers of the C API through this binding)."""
        return self._c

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

    def _shared(self, value: Any, name: str, size: int):
        if value is None:
            return ffi.NULL, None
        if np.ndim(value) != 1:
            raise ModelError(f"{name}: expected shape ({size},), got {np.shape(value)}")
        a, n, one = _array(value, name, (size,))
        if not one:
            raise ModelError(f"{name}: expected shape ({size},), got {np.shape(value)}")
        return ffi.from_buffer("double[]", a), a

    def _call(self, fname: str, rows: dict[str, np.ndarray], n: int, shared: list,
              outputs: list[np.ndarray], scalars: dict[str, np.ndarray] | None = None):
        scalars = scalars or {}
        ptrs = [ffi.from_buffer("double[]", a) for a in rows.values()]
        ptrs += [ffi.from_buffer("double[]", s) for s in scalars.values()]
        ptrs += [p for p, _ in shared]
        ptrs += [ffi.from_buffer("double[]", o) for o in outputs]
        failed = ffi.new("long *")  # per call: concurrent calls must not share it
        status = getattr(lib, "prm_batch_" + fname)(self._c, n, *ptrs, failed)
        if status != 0:
            row = int(failed[0])
            values = {k: v[row] for k, v in rows.items()}
            values.update({k: v[row] for k, v in scalars.items()})
            values.update({k: v.reshape(-1) for k, (_, v) in zip(("theta", "wrench"), shared)
                           if v is not None})
            out_row = [o[row] for o in outputs] if row >= 0 else []
            raise ModelError(self._explain(fname, status, row, values, out_row), status, row)

    def _explain(self, fname: str, status: int, row: int, values: dict[str, Any],
                 outputs: list[np.ndarray] | None = None) -> str:
        """The message of a failed call: function, row, status and the values that caused it."""
        where = f"{fname}: row {row}: " if row >= 0 else f"{fname}: "
        text = ffi.string(lib.prm_status_string(status)).decode()
        lim = self.config.limits
        listed = ", ".join(f"{k} = {_short(np.asarray(v))}" for k, v in values.items())
        pose = next((k for k in ("X", "X0") if k in values), None)
        if status == 2:
            detail = _nonfinite(values) or listed
        elif status == 3 and pose is not None:
            X = values[pose]
            detail = (f"{listed}: |alpha| of {pose} = {abs(float(X[1]))!r} >= "
                      f"alpha_max = {lim.alpha_max!r}")
        elif status == 3:
            detail = f"{listed}: the resulting |alpha| >= alpha_max = {lim.alpha_max!r}"
        elif status == 6:
            lo, hi = lim.stroke
            q = values.get("q")
            if q is None and outputs:  # inverse kinematics: the lengths it computed
                q = outputs[0]
            detail = listed
            if q is not None:
                out = [f"d_{i + 1} = {float(d):.6g} m" for i, d in enumerate(q)
                       if not lo <= d <= hi]
                detail += f"; limb lengths outside the stroke [{lo}, {hi}] m: {', '.join(out)}"
        elif status == 4 and fname == "actuator_forces":
            cond = float(outputs[1][0]) if outputs else float("nan")
            detail = (f"{listed}; cond(J0^T J0) = {cond:.4g} > cond_max = {lim.cond_max:.4g} "
                      "(a singular or near-singular pose)")
        elif status == 4 and fname == "forward_dynamics":
            detail = listed + "; " + self._mass_matrix_diagnosis(values)
        elif status == 7 and fname == "pose_from_rotation":
            detail = (f"{listed}: R must be a rotation Rx(alpha) Ry(beta) (orthonormal to 1e-6, "
                      "R[0, 1] = 0)")
        elif status == 7 and pose is not None:
            q = self._limb_lengths(values[pose])
            short = [f"d_{i + 1} = {d:.3g} m" for i, d in enumerate(q) if not d > 1e-6]
            detail = (f"{listed}: a limb of zero length ({', '.join(short)}): its direction is "
                      "undefined (a degenerate pose below the base)" if short else
                      f"{listed}: check the model's limits ({lim})")
        elif status == 7:
            detail = f"{listed}: check the model's limits ({lim})"
        elif status == 8:
            detail = f"{listed}: the arithmetic overflowed for these finite inputs"
        else:
            detail = listed
        return f"{where}{text} ({STATUS.get(status, status)}): {detail}"

    def _limb_lengths(self, X: np.ndarray) -> np.ndarray:
        """d_i(X), also outside the stroke (the C inverse kinematics fills q then)."""
        q, s = np.full(4, np.nan), np.empty(12)
        lib.prm_batch_inverse_kinematics(
            self._c, 1, ffi.from_buffer("double[]", np.ascontiguousarray(X, dtype=float)),
            ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", s), ffi.new("long *"))
        return q

    def _mass_matrix_diagnosis(self, values: dict[str, Any]) -> str:
        """Why M(X, theta) cannot be solved with: its eigenvalues and condition."""
        theta = values.get("theta")
        M = np.empty(9)
        st = lib.prm_batch_mass_matrix(
            self._c, 1, ffi.from_buffer("double[]", np.ascontiguousarray(values["X"])),
            ffi.NULL if theta is None else ffi.from_buffer("double[]", np.asarray(theta)),
            ffi.from_buffer("double[]", M), ffi.new("long *"))
        if st != 0 or not np.all(np.isfinite(M)):
            return "M(X, theta) could not be evaluated"
        ev = np.linalg.eigvalsh(M.reshape(3, 3))
        cond_max = self.config.limits.cond_max
        what = ("is not positive definite" if ev[0] <= 0 else
                f"has condition {ev[-1] / ev[0]:.4g} (cond_max = {cond_max:.4g})")
        return f"M(X, theta) {what}: eigenvalues {ev.tolist()}"

    @staticmethod
    def _out(single: bool, *arrays: np.ndarray):
        res = tuple(a[0] if single else a for a in arrays)
        return res[0] if len(res) == 1 else res

    def _run(self, fname: str, inputs: tuple, shared: tuple, outputs: tuple) -> list:
        """Call prm_batch_<fname> with conversion and explained errors (single states that need
        neither take the fast paths of _fastpath first). inputs: (name, value, shape) per row;
        shared: (name, value or None, size); outputs: per-row shapes."""
        rows, n, single = self._rows({name: (v, shape) for name, v, shape in inputs})
        shared_ptrs = [self._shared(v, name, size) for name, v, size in shared]
        outs = [np.empty((n,) + shape) for shape in outputs]
        self._call(fname, rows, n, shared_ptrs, outs)
        return [o[0] for o in outs] if single else outs

    # -- kinematics ----------------------------------------------------------------------

    def inverse_kinematics(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Limb lengths q (4,) and unit limb vectors s (4, 3) at pose X = [z, alpha, beta]."""
        r = FAST["inverse_kinematics"](self._c, X)
        if r is not None:
            return r
        q, s = self._run("inverse_kinematics", (("X", X, (3,)),), (), ((4,), (4, 3)))
        return q, s
    def jacobian(self, X: Any) -> np.ndarray:
        """J0 (4, 3) with qdot = J0 Xdot."""
        r = FAST["jacobian"](self._c, X)
        if r is not None:
            return r
        return self._run("jacobian", (("X", X, (3,)),), (), ((4, 3),))[0]
    def jacobian_dot_times_xdot(self, X: Any, Xdot: Any) -> np.ndarray:
        """Jdot0 Xdot (4,), so that qddot = J0 Xddot + Jdot0 Xdot."""
        r = FAST["jacobian_dot_times_xdot"](self._c, X, Xdot)
        if r is not None:
            return r
        return self._run("jacobian_dot_times_xdot", (("X", X, (3,)), ("Xdot", Xdot, (3,))), (),
                         ((4,),))[0]
    def pose_from_rotation(self, R: Any, z: Any) -> np.ndarray:
        """X = [z, alpha, beta] from the platform rotation R = Rx(alpha) Ry(beta) (paper eq. 2)."""
        rows, n, single = self._rows({"R": (R, (3, 3))})
        za, nz, one = _array(z, "z", ())
        za = za.reshape(-1)
        if one and not single:
            za = np.full(n, za[0])
        elif nz != n:
            raise ModelError(f"z: expected a scalar or {n} values, got shape {np.shape(z)}")
        X = np.empty((n, 3))
        self._call("pose_from_rotation", rows, n, [], [X], scalars={"z": za})
        return self._out(single, X)

    def forward_kinematics(self, q: Any, X0: Any, *, return_info: bool = False):
        """X with q(X) = q, by Gauss-Newton from X0; raises ModelError if it does not converge.

        With return_info=True returns (X, iterations, residual) and does not raise on
        non-convergence of individual rows: check `residual` yourself.
        """
        rows, n, single = self._rows({"q": (q, (4,)), "X0": (X0, (3,))})
        X = np.empty((n, 3))
        iters = np.empty(n, dtype=np.intc)
        resid = np.empty(n)
        statuses = np.empty(n, dtype=np.intc)
        lib.prm_batch_forward_kinematics(
            self._c, n, ffi.from_buffer("double[]", rows["q"]),
            ffi.from_buffer("double[]", rows["X0"]), ffi.from_buffer("double[]", X),
            ffi.from_buffer("int[]", iters), ffi.from_buffer("double[]", resid),
            ffi.from_buffer("int[]", statuses))
        bad = np.flatnonzero(statuses)
        if bad.size and not (return_info and np.all(statuses[bad] == 5)):
            row = int(bad[0])
            values = {"q": rows["q"][row], "X0": rows["X0"][row]}
            code = int(statuses[row])
            msg = self._explain("forward_kinematics", code, row, values)
            if code == 5:
                msg += (f"; {int(iters[row])} iterations, residual {resid[row]:.3g} m > "
                        f"fk_residual_max = {self.config.limits.fk_residual_max}, best "
                        f"X = {X[row].tolist()}")
            elif code == 4:
                msg += (f"; at the solution X = {X[row].tolist()} cond(J0^T J0) exceeds "
                        f"cond_max = {self.config.limits.cond_max:.4g}: not locally unique")
            raise ModelError(msg, code, row)
        if return_info:
            return self._out(single, X, iters, resid)
        return self._out(single, X)

    # -- dynamics ------------------------------------------------------------------------

    def mass_matrix(self, X: Any, theta: Any = None) -> np.ndarray:
        """M(X) (3, 3); theta=None uses the configured parameters."""
        r = FAST["mass_matrix"](self._c, X, theta)
        if r is not None:
            return r
        return self._run("mass_matrix", (("X", X, (3,)),), (("theta", theta, N_THETA),),
                         ((3, 3),))[0]
    def coriolis(self, X: Any, Xdot: Any, theta: Any = None) -> np.ndarray:
        """C(X, Xdot) (3, 3), with Mdot - 2C skew-symmetric."""
        r = FAST["coriolis"](self._c, X, Xdot, theta)
        if r is not None:
            return r
        return self._run("coriolis", (("X", X, (3,)), ("Xdot", Xdot, (3,))),
                         (("theta", theta, N_THETA),), ((3, 3),))[0]
    def gravity(self, X: Any, theta: Any = None, wrench: Any = None) -> np.ndarray:
        """N(X) (3,): gravity minus the external platform wrench [f_e, n_e] mapped by J_p^T."""
        r = FAST["gravity"](self._c, X, theta, wrench)
        if r is not None:
            return r
        return self._run("gravity", (("X", X, (3,)),),
                         (("theta", theta, N_THETA), ("wrench", wrench, 6)), ((3,),))[0]
    def bias(self, X: Any, Xdot: Any, theta: Any = None, wrench: Any = None) -> np.ndarray:
        """C(X, Xdot) Xdot + N(X) (3,)."""
        r = FAST["bias"](self._c, X, Xdot, theta, wrench)
        if r is not None:
            return r
        return self._run("bias", (("X", X, (3,)), ("Xdot", Xdot, (3,))),
                         (("theta", theta, N_THETA), ("wrench", wrench, 6)), ((3,),))[0]
    def forward_dynamics(self, X: Any, Xdot: Any, F_X: Any, theta: Any = None,
                         wrench: Any = None) -> np.ndarray:
        """Xddot = M^-1 (F_X - C Xdot - N)."""
        r = FAST["forward_dynamics"](self._c, X, Xdot, F_X, theta, wrench)
        if r is not None:
            return r
        return self._run("forward_dynamics",
                         (("X", X, (3,)), ("Xdot", Xdot, (3,)), ("F_X", F_X, (3,))),
                         (("theta", theta, N_THETA), ("wrench", wrench, 6)), ((3,),))[0]
    def regressor(self, X: Any, Xdot: Any, Xdot_r: Any, Xddot_r: Any) -> np.ndarray:
        """Y (3, 36) with Y Theta = M Xddot_r + C(X, Xdot) Xdot_r + N."""
        r = FAST["regressor"](self._c, X, Xdot, Xdot_r, Xddot_r)
        if r is not None:
            return r
        return self._run("regressor", (("X", X, (3,)), ("Xdot", Xdot, (3,)),
                                       ("Xdot_r", Xdot_r, (3,)), ("Xddot_r", Xddot_r, (3,))),
                         (), ((3, N_THETA),))[0]
    def actuator_forces(self, X: Any, F_X: Any, *, return_cond: bool = False):
        """Minimum-norm tau_a (4,) with J0^T tau_a = F_X (optionally with cond(J0^T J0))."""
        r = FAST["actuator_forces"](self._c, X, F_X)
        if r is not None:
            return (r[0], r[1][0]) if return_cond else r[0]
        tau, cond = self._run("actuator_forces", (("X", X, (3,)), ("F_X", F_X, (3,))), (),
                              ((4,), (1,)))
        cond = cond[..., 0] if cond.ndim > 1 else cond[0]  # a scalar for one state, as above
        return (tau, cond) if return_cond else tau
