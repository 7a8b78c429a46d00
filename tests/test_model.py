"""The compiled runtime (runtime.Model) against the hand-written reference model's Functions.

1. Every output of every Model method equals its casadi.Function to 1e-14 (norm-wise relative)
   at >= 1000 random workspace states, including the box faces and corners; batch calls and
   single-state calls agree bit for bit.
2. A single-precision build (-DPRM_SINGLE, loaded with cffi ABI mode) agrees with the double
   build to a few float eps per output, about 5x what it achieves (the error analysis that
   explains the level is beside the bounds).
3. Four threads give exactly the results of one thread.
4. Invalid input raises runtime.ModelError naming the argument (and the row of a batch).
"""

from __future__ import annotations

import itertools
import re
import shutil
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import C_INCLUDES, C_SOURCES, GENERATED
from reference.handwritten_model import build_model

import prm_sync as runtime
from prm_sync import ModelError, config
from prm_sync.build_ffi import header_cdef

ROOT = Path(__file__).resolve().parent.parent

# Runtime vs CasADi. The C kernels are emitted instruction by instruction from the very
# Functions they are compared with, so both sides perform the same operations in the same order
# and differ only by libm last-bit differences and compiler contraction: a few eps (2.2e-16)
# relative to the magnitude of the intermediate terms. The magnitude that matters is therefore
# the output's as a whole (norm-wise, not element-wise: single entries that cancel to ~0, like
# J0 entries at alpha = 0, carry the absolute rounding error of their O(|b|) terms), with a
# floor of 1 because every quantity here is in SI units whose intermediate terms are O(1)
# (lengths ~0.2-1 m, angles < 1 rad, parameters 1e-4..13) even when an output is near zero.
# Per state and output:  max|a - b| <= RTOL * max(1, max|b|).
# Achieved (2026-12-15, 1208 states): 0 (bit for bit) for every output except the checked
# forward dynamics, which solves with M by Cholesky where CasADi uses the adjugate: 8.1e-16
# (3.7 eps). RTOL = 1e-14 is 45 eps, 12x the worst.
RTOL = 1e-14

Z_RANGE = (0.65, 0.85)
ANGLE_RANGE = (-0.25, 0.25)
N_RANDOM = 1200
N_CHUNKS = 4  # the batch is split into chunks, each with its own random theta (and wrench)


# -- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cfg():
    return config.load()


@pytest.fixture(scope="module")
def sym(cfg):
    return build_model(cfg)


@pytest.fixture(scope="module")
def rt(cfg):
    return runtime.Model(cfg)


def workspace_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    """n random poses in the workspace box, a third of them on a face, plus the 8 corners."""
    lo = np.array([Z_RANGE[0], ANGLE_RANGE[0], ANGLE_RANGE[0]])
    hi = np.array([Z_RANGE[1], ANGLE_RANGE[1], ANGLE_RANGE[1]])
    X = rng.uniform(lo, hi, size=(n, 3))
    on_face = np.arange(n) % 3 == 0
    axis = rng.integers(0, 3, size=n)
    side = rng.integers(0, 2, size=n)
    ax = axis[on_face]
    X[on_face, ax] = np.where(side[on_face] == 1, hi[ax], lo[ax])
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    return np.vstack([corners, X])


@dataclass
class States:
    X: np.ndarray
    Xdot: np.ndarray
    Xdot_r: np.ndarray
    Xddot_r: np.ndarray
    F_X: np.ndarray
    R: np.ndarray  # Rx(alpha) Ry(beta) of each X
    X0: np.ndarray  # forward kinematics start: X + 0.05 N(0, 1)
    thetas: list[np.ndarray]  # one per chunk
    wrenches: list[np.ndarray | None]  # one per chunk; None = no wrench
    chunks: list[slice]

    @property
    def n(self) -> int:
        return self.X.shape[0]


def rotation(X: np.ndarray) -> np.ndarray:
    """R = Rx(alpha) Ry(beta) for each row of X, built independently of the model code."""
    a, b = X[:, 1], X[:, 2]
    ca_, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    one, zero = np.ones_like(a), np.zeros_like(a)
    Rx = np.stack([one, zero, zero, zero, ca_, -sa, zero, sa, ca_], -1).reshape(-1, 3, 3)
    Ry = np.stack([cb, zero, sb, zero, one, zero, -sb, zero, cb], -1).reshape(-1, 3, 3)
    return Rx @ Ry


@pytest.fixture(scope="module")
def states(cfg) -> States:
    rng = np.random.default_rng(20240611)
    X = workspace_poses(rng, N_RANDOM)
    n = X.shape[0]
    bounds = np.linspace(0, n, N_CHUNKS + 1).astype(int)
    thetas = [cfg.theta() * rng.uniform(0.5, 1.5, cfg.theta().size) for _ in range(N_CHUNKS)]
    wrenches = [np.concatenate([50 * rng.normal(size=3), 5 * rng.normal(size=3)])
                if k % 2 == 0 else None for k in range(N_CHUNKS)]
    return States(
        X=X, Xdot=rng.normal(size=(n, 3)), Xdot_r=rng.normal(size=(n, 3)),
        Xddot_r=rng.normal(size=(n, 3)), F_X=100 * rng.normal(size=(n, 3)), R=rotation(X),
        X0=X + 0.05 * rng.normal(size=(n, 3)), thetas=thetas, wrenches=wrenches,
        chunks=[slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])],
    )


# -- helpers -------------------------------------------------------------------------------

def casadi_batch(f: ca.Function, *inputs: np.ndarray, n: int) -> list[np.ndarray]:
    """Evaluate f at n states: each input has shape (n, *shape_i) or shape_i (shared)."""
    args = []
    for i, a in enumerate(inputs):
        r, c = f.size_in(i)
        a = np.broadcast_to(np.asarray(a, dtype=float).reshape(-1, r, c), (n, r, c))
        args.append(a.transpose(1, 0, 2).reshape(r, n * c))  # horzcat of the n states
    outs = f.map(n).call(args)
    res = []
    for j in range(f.n_out()):
        r, c = f.size_out(j)
        res.append(outs[j].full().reshape(r, n, c).transpose(1, 0, 2))
    return res


def rel_err(got: np.ndarray, want: np.ndarray, floor: float = 1.0) -> np.ndarray:
    """Per state (first axis): max|got - want| / max(floor, max|want|)."""
    n = want.shape[0]
    got, want = np.reshape(got, (n, -1)), np.reshape(want, (n, -1))
    return np.abs(got - want).max(axis=1) / np.maximum(floor, np.abs(want).max(axis=1))


def assert_close(label: str, got: np.ndarray, want: np.ndarray, tol: float = RTOL) -> None:
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, f"{label}: shape {got.shape} != {want.shape}"
    assert np.all(np.isfinite(got)), f"{label}: non-finite output"
    err = rel_err(got, want)
    worst = int(np.argmax(err))
    assert err[worst] <= tol, (
        f"{label}: relative error {err[worst]:.3g} > {tol:g} at state {worst}:\n"
        f"got  {got[worst].ravel()}\nwant {want[worst].ravel()}")


# Each case: the Model method, the CasADi Function, the per-row inputs (States attributes),
# whether theta / wrench are passed, and the Model's outputs in the Function's output order.
@dataclass(frozen=True)
class Case:
    method: str
    function: str
    rows: tuple[str, ...]
    theta: bool = False
    wrench: bool = False
    kwargs: tuple[tuple[str, object], ...] = ()


CASES = {
    "inverse_kinematics": Case("inverse_kinematics", "inverse_kinematics", ("X",)),
    "jacobian": Case("jacobian", "jacobian", ("X",)),
    "jacobian_dot_times_xdot": Case("jacobian_dot_times_xdot", "jacobian_dot_times_xdot",
                                    ("X", "Xdot")),
    "mass_matrix": Case("mass_matrix", "mass_matrix", ("X",), theta=True),
    "coriolis": Case("coriolis", "coriolis", ("X", "Xdot"), theta=True),
    "gravity": Case("gravity", "gravity", ("X",), theta=True, wrench=True),
    "bias": Case("bias", "bias", ("X", "Xdot"), theta=True, wrench=True),
    "forward_dynamics": Case("forward_dynamics", "forward_dynamics", ("X", "Xdot", "F_X"),
                             theta=True, wrench=True),
    "regressor": Case("regressor", "regressor", ("X", "Xdot", "Xdot_r", "Xddot_r")),
    "actuator_forces": Case("actuator_forces", "actuator_forces", ("X", "F_X"),
                            kwargs=(("return_cond", True),)),
}


def call_runtime(rt, case: Case, rows: list, theta, wrench):
    args = list(rows)
    kwargs = dict(case.kwargs)
    if case.theta:
        kwargs["theta"] = theta
    if case.wrench:
        kwargs["wrench"] = wrench
    out = getattr(rt, case.method)(*args, **kwargs)
    return out if isinstance(out, tuple) else (out,)


def call_casadi(sym, case: Case, rows: list, theta, wrench, n: int):
    ins = list(rows)
    if case.theta:
        ins.append(theta)
    if case.wrench:
        ins.append(np.zeros(6) if wrench is None else wrench)
    return casadi_batch(sym[case.function], *ins, n=n)


# -- 1. runtime vs CasADi ------------------------------------------------------------------

@pytest.mark.parametrize("name", list(CASES))
def test_runtime_matches_casadi(name, cfg, sym, rt, states):
    case = CASES[name]
    # (rows, theta, wrench): the whole batch with the configured theta and no wrench, then each
    # chunk with its own random theta and, in every other chunk, a random wrench.
    runs = [(slice(None), None, None)]
    runs += list(zip(states.chunks, states.thetas, states.wrenches))
    for k, (sl, theta, wrench) in enumerate(runs):
        rows = [getattr(states, r)[sl] for r in case.rows]
        n = rows[0].shape[0]
        got = call_runtime(rt, case, rows, theta, wrench)
        want = call_casadi(sym, case, rows, cfg.theta() if theta is None else theta,
                           wrench, n)
        assert len(got) == len(want) == sym[case.function].n_out()
        for j, (g, w) in enumerate(zip(got, want)):
            label = f"{name}[{sym[case.function].name_out(j)}] run {k}"
            assert_close(label, g, w.reshape(g.shape))


def test_gravity_wrench_changes_the_result(rt, states):
    """The wrench is really used (guards the comparison above against a NULL mix-up)."""
    theta, wrench = states.thetas[0], states.wrenches[0]
    X = states.X[states.chunks[0]]
    assert wrench is not None
    diff = rt.gravity(X, theta, wrench) - rt.gravity(X, theta)
    assert np.abs(diff).min() > 1e-6


@pytest.mark.parametrize("name", list(CASES))
def test_single_state_calls_equal_batch_rows(name, rt, states):
    case = CASES[name]
    sl, theta, wrench = states.chunks[0], states.thetas[0], states.wrenches[0]
    rows = [getattr(states, r)[sl] for r in case.rows]
    batch = call_runtime(rt, case, rows, theta, wrench)
    for i in list(range(8)) + list(range(8, rows[0].shape[0], 23)):  # corners + a sample
        single = call_runtime(rt, case, [r[i] for r in rows], theta, wrench)
        for b, s in zip(batch, single):
            assert np.shape(s) == np.shape(b[i])
            assert np.array_equal(s, b[i]), f"{name}: state {i} single != batch row"


def test_pose_from_rotation(sym, rt, states):
    X, R = states.X, states.R
    got = rt.pose_from_rotation(R, X[:, 0])
    (want,) = casadi_batch(sym["pose_from_rotation"], R, X[:, 0], n=states.n)
    assert_close("pose_from_rotation vs casadi", got, want.reshape(got.shape))
    assert_close("pose_from_rotation vs true X", got, X, tol=1e-15)  # achieved 2.8e-17
    # A scalar z broadcasts over a batch of R; single calls equal batch rows.
    assert np.array_equal(rt.pose_from_rotation(R[:5], 0.75)[:, 0], np.full(5, 0.75))
    for i in range(0, states.n, 97):
        assert np.array_equal(rt.pose_from_rotation(R[i], X[i, 0]), got[i])


def test_forward_kinematics(sym, rt, states):
    X, X0 = states.X, states.X0
    q, _ = rt.inverse_kinematics(X)
    got = rt.forward_kinematics(q, X0)
    (want,) = casadi_batch(sym["forward_kinematics"], q, X0, n=states.n)
    assert_close("forward_kinematics vs casadi", got, want.reshape(got.shape))
    # Consistent data (q from X): Gauss-Newton converges to X itself, to rounding.
    assert_close("forward_kinematics vs true X", got, X, tol=2e-14)  # achieved 9.2e-16
    Xi, iters, resid = rt.forward_kinematics(q, X0, return_info=True)
    assert np.array_equal(Xi, got)
    assert np.all(iters >= 1) and np.all(resid <= 1e-14)  # achieved 3.3e-16
    for i in range(0, states.n, 97):
        assert np.array_equal(rt.forward_kinematics(q[i], X0[i]), got[i])


# -- 2. float build vs double build --------------------------------------------------------

# The single-precision API, declared from generated/'s headers like the double binding.
FLOAT_CDEF = header_cdef(GENERATED, "float") + """
unsigned long prm_test_sizeof_model(void);
unsigned long prm_test_offsetof_limits(void);
"""

# Compiled with the library to check that the float struct layout cffi sees is right.
LAYOUT_C = """
#include <stddef.h>
#include "prm.h"
unsigned long prm_test_sizeof_model(void) { return (unsigned long)sizeof(prm_model); }
unsigned long prm_test_offsetof_limits(void)
{ return (unsigned long)offsetof(prm_model, limits); }
"""

EPS_F = float(np.finfo(np.float32).eps)  # 1.19e-7


@pytest.fixture(scope="module")
def float_lib(tmp_path_factory):
    cffi = pytest.importorskip("cffi")
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found: cannot build the single-precision library")
    tmp = tmp_path_factory.mktemp("prm_single")
    (tmp / "layout.c").write_text(LAYOUT_C)
    sources = [str(p) for p in C_SOURCES] + [str(tmp / "layout.c")]
    so = tmp / "libprm_single.so"
    cmd = [gcc, "-shared", "-fPIC", "-O2", "-std=c99", "-DPRM_SINGLE", *C_INCLUDES,
           "-o", str(so), *sources, "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr}"
    ffi = cffi.FFI()
    ffi.cdef(FLOAT_CDEF)
    lib = ffi.dlopen(str(so))
    assert lib.prm_test_sizeof_model() == ffi.sizeof("prm_model")
    assert lib.prm_test_offsetof_limits() == ffi.offsetof("prm_model", "limits")
    return ffi, lib


class FloatModel:
    """Single-state calls into the -DPRM_SINGLE library, float64 numpy in and out."""

    def __init__(self, ffi, lib):
        self.ffi, self.lib = ffi, lib
        self.model = ffi.new("prm_model *", lib.prm_model_default())

    def _in(self, a):
        return self.ffi.new("prm_real[]", [float(v) for v in np.ravel(a)])

    def _run(self, fname, ins, out_sizes, *, trailing=()):
        outs = [self.ffi.new("prm_real[]", k) for k in out_sizes]
        status = getattr(self.lib, fname)(self.model, *ins, *outs, *trailing)
        if status != 0:
            text = self.ffi.string(self.lib.prm_status_string(status)).decode()
            raise AssertionError(f"float {fname}: status {status} ({text})")
        return [np.array(list(o), dtype=float) for o in outs]

    def call(self, name: str, **a):
        f, i, null = self._in, self._run, self.ffi.NULL
        th = f(a["theta"]) if "theta" in a else null
        wr = f(a["wrench"]) if a.get("wrench") is not None else null
        if name == "inverse_kinematics":
            return i("prm_inverse_kinematics", [f(a["X"])], [4, 12])
        if name == "jacobian":
            return i("prm_jacobian", [f(a["X"])], [12])
        if name == "jacobian_dot_times_xdot":
            return i("prm_jacobian_dot_times_xdot", [f(a["X"]), f(a["Xdot"])], [4])
        if name == "pose_from_rotation":
            return i("prm_pose_from_rotation", [f(a["R"]), float(a["z"])], [3])
        if name == "forward_kinematics":
            return i("prm_forward_kinematics", [f(a["q"]), f(a["X0"])], [3], trailing=(null,))
        if name == "mass_matrix":
            return i("prm_mass_matrix", [f(a["X"]), th], [9])
        if name == "coriolis":
            return i("prm_coriolis", [f(a["X"]), f(a["Xdot"]), th], [9])
        if name == "gravity":
            return i("prm_gravity", [f(a["X"]), th, wr], [3])
        if name == "bias":
            return i("prm_bias", [f(a["X"]), f(a["Xdot"]), th, wr], [3])
        if name == "forward_dynamics":
            return i("prm_forward_dynamics", [f(a["X"]), f(a["Xdot"]), f(a["F_X"]), th, wr],
                     [3])
        if name == "regressor":
            return i("prm_regressor", [f(a["X"]), f(a["Xdot"]), f(a["Xdot_r"]),
                                       f(a["Xddot_r"])], [108])
        if name == "actuator_forces":
            cond = self.ffi.new("prm_real *")
            (tau,) = i("prm_actuator_forces", [f(a["X"]), f(a["F_X"])], [4],
                       trailing=(cond,))
            return [tau, np.array([cond[0]])]
        raise KeyError(name)


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_float_default_model(cfg, float_lib):
    ffi, lib = float_lib
    m = lib.prm_model_default()
    np.testing.assert_array_equal(np.array(list(m.theta)), cfg.theta().astype(np.float32))
    assert m.limits.alpha_max == np.float32(cfg.limits.alpha_max)
    assert m.limits.fk_max_iterations == cfg.limits.fk_max_iterations


def jacobi_scaled_cond(A: np.ndarray) -> np.ndarray:
    """2-norm condition number of D^-1/2 A D^-1/2, D = diag(A), for each SPD matrix A."""
    d = 1.0 / np.sqrt(np.einsum("nii->ni", A))
    return np.linalg.cond(A * d[:, :, None] * d[:, None, :])


def _float_kernel_ops() -> dict[str, int]:
    text = (GENERATED / "prm_kernels.h").read_text()
    return {m[1].lower(): int(m[2]) for m in re.finditer(r"#define PRM_K_(\w+)_OPS (\d+)", text)}


# Per output: the bound on max|float - double| / max(1, max|double|) in float eps, about 5x the
# achieved maximum over the 200 states of the test (2026-12-15), which is in the comment.
BOUNDS_EPS = {
    "inverse_kinematics.q": 4.0,  # achieved 0.74
    "inverse_kinematics.s": 4.0,  # 0.87
    "jacobian": 6.0,  # 1.21
    "jacobian_dot_times_xdot": 50.0,  # 10.37 (pure relative 62: a quadratic form in Xdot)
    "pose_from_rotation": 2.0,  # 0.11
    "forward_kinematics": 12.0,  # 2.44
    "mass_matrix": 9.0,  # 1.82
    "coriolis": 16.0,  # 3.27
    "gravity": 9.0,  # 1.84
    "bias": 10.0,  # 1.89
    "forward_dynamics": 14.0,  # 2.74
    "regressor": 13.0,  # 2.51
    "actuator_forces.tau_a": 21.0,  # 4.28
    "actuator_forces.cond": 18.0,  # 3.48
}


def test_float_build_vs_double_build(cfg, rt, float_lib):
    ffi, lib = float_lib
    fm = FloatModel(ffi, lib)
    rng = np.random.default_rng(7)
    n = 200
    f32 = np.float32

    def r32(a):  # inputs representable in float: only the arithmetic is measured, not the
        return np.asarray(a, dtype=f32).astype(float)  # rounding of the inputs themselves

    X = r32(workspace_poses(rng, n - 8))
    Xdot, Xdot_r, Xddot_r = (r32(rng.normal(size=(n, 3))) for _ in range(3))
    F_X = r32(100 * rng.normal(size=(n, 3)))
    theta = r32(cfg.theta() * rng.uniform(0.5, 1.5, cfg.theta().size))
    wrench = r32(np.concatenate([50 * rng.normal(size=3), 5 * rng.normal(size=3)]))
    R = r32(rotation(X))
    q = r32(rt.inverse_kinematics(X)[0])
    X0 = r32(X + 0.05 * rng.normal(size=(n, 3)))

    double = {
        "inverse_kinematics": rt.inverse_kinematics(X),
        "jacobian": (rt.jacobian(X),),
        "jacobian_dot_times_xdot": (rt.jacobian_dot_times_xdot(X, Xdot),),
        "pose_from_rotation": (rt.pose_from_rotation(R, X[:, 0]),),
        "forward_kinematics": (rt.forward_kinematics(q, X0),),
        "mass_matrix": (rt.mass_matrix(X, theta),),
        "coriolis": (rt.coriolis(X, Xdot, theta),),
        "gravity": (rt.gravity(X, theta, wrench),),
        "bias": (rt.bias(X, Xdot, theta, wrench),),
        "forward_dynamics": (rt.forward_dynamics(X, Xdot, F_X, theta, wrench),),
        "regressor": (rt.regressor(X, Xdot, Xdot_r, Xddot_r),),
        "actuator_forces": rt.actuator_forces(X, F_X, return_cond=True),
    }
    out_names = {"inverse_kinematics": ("q", "s"), "actuator_forces": ("tau_a", "cond")}
    M = rt.mass_matrix(X, theta)
    J0 = rt.jacobian(X)
    G = np.transpose(J0, (0, 2, 1)) @ J0
    kappa = {"M": np.linalg.cond(M).max(), "G": np.linalg.cond(G).max()}
    kappa_eq = {"M": jacobi_scaled_cond(M).max(), "G": jacobi_scaled_cond(G).max()}
    pinv_norm = (1.0 / np.linalg.svd(J0, compute_uv=False)[:, -1]).max()  # max |J0^+|_2
    ops = _float_kernel_ops()

    # Error measure: as in the double comparison, max|a - b| / max(1, max|b|) per state (the
    # intermediate terms are O(1) in SI units, so an output that cancels to near zero carries
    # an O(eps) absolute error; e.g. Jdot0 Xdot, a quadratic form in Xdot, is sometimes 1% of
    # its terms' size). The pure norm-wise relative error (no floor) is printed alongside.
    #
    # The level, in units of float eps. A straight-line kernel of n_ops operations has a
    # worst-case relative error of about n_ops * eps; rounding errors that behave like
    # independent random variables give a typical one of about sqrt(n_ops) * eps (Higham,
    # Accuracy and Stability of Numerical Algorithms, 2nd ed., secs. 2.8 and 3.1), and far fewer
    # operations than n_ops feed each single output. Solves amplify the error of their data by
    # a condition number. The 2-norm condition numbers, kappa(M) ~ 100-140 and
    # kappa(J0^T J0) ~ 60, are almost entirely a units effect (the z row is in kg, the angle
    # rows in kg m^2): the rounding errors of the assembled matrices are relative to the scale
    # of their rows and columns, and for such errors the amplification is the condition number
    # after Jacobi scaling D^-1/2 A D^-1/2, kappa_eq (van der Sluis 1969: within a factor n = 3
    # of the best diagonal scaling), here 1.7 for M and 5.3 for J0^T J0. Forward kinematics,
    # iterated to the float residual, is exact for limb lengths perturbed by the float error
    # of q(X): |dX| <= |J0^+|_2 |dq|.
    # What that analysis allows, max(32, 8 sqrt(n_ops)) eps times kappa_eq for the solves
    # (32-813 eps), is 15-290x above what the build achieves (0.1-10.4 eps), so the test asserts
    # the achieved level instead: BOUNDS_EPS, about 5x the largest error over these 200 states
    # (measured 2026-12-15; the achieved maximum beside each), at least 2 eps. A float
    # regression (a double constant or libm call in the float path, a cancellation the emitter
    # introduced, a pivot-free solve) moves an output by more than that.
    bounds = BOUNDS_EPS

    errors: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, want in double.items():
        got = [np.empty((n, np.asarray(w[0]).size)) for w in want]
        for i in range(n):
            a = {"X": X[i], "Xdot": Xdot[i], "Xdot_r": Xdot_r[i], "Xddot_r": Xddot_r[i],
                 "F_X": F_X[i], "theta": theta, "wrench": wrench, "R": R[i], "z": X[i, 0],
                 "q": q[i], "X0": X0[i]}
            for j, o in enumerate(fm.call(name, **a)):
                got[j][i] = o
        for j, w in enumerate(want):
            label = f"{name}.{out_names.get(name, ('',))[j]}".rstrip(".")
            w = np.reshape(w, (n, -1))
            errors[label] = (rel_err(got[j], w) / EPS_F,
                             rel_err(got[j], w, floor=1e-300) / EPS_F)

    lines = [f"float (-DPRM_SINGLE) vs double build at {n} states, error in units of "
             f"eps_f = {EPS_F:.3g}",
             f"kappa_2: M <= {kappa['M']:.0f}, J0^T J0 <= {kappa['G']:.0f}; Jacobi-scaled: "
             f"M <= {kappa_eq['M']:.2f}, J0^T J0 <= {kappa_eq['G']:.2f}; "
             f"|J0^+|_2 <= {pinv_norm:.2f}",
             f"{'output':28s} {'ops':>5s} {'median':>7s} {'p99':>7s} {'max':>7s} "
             f"{'bound':>6s}   {'max, pure relative':>18s}"]
    failures = []
    assert set(errors) == set(bounds), sorted(set(errors) ^ set(bounds))
    for label, (err, pure) in errors.items():
        name = label.split(".")[0]
        bound = bounds[label]
        n_ops = str(ops[name]) if name in ops else "-"
        lines.append(f"{label:28s} {n_ops:>5s} {np.median(err):7.2f} "
                     f"{np.percentile(err, 99):7.2f} {err.max():7.2f} {bound:6.1f}   "
                     f"{pure.max():18.2f}")
        if not err.max() <= bound:
            failures.append(f"{label}: {err.max():.1f} eps > bound {bound:.0f} eps")
    print("\n" + "\n".join(lines))
    assert not failures, "\n".join(failures)


# -- 3. threads ----------------------------------------------------------------------------

def _thread_work(rt, seed: int) -> list[np.ndarray]:
    """A mix of large batches and many single calls, from its own inputs."""
    rng = np.random.default_rng(seed)
    n = 8000
    X = workspace_poses(rng, n)
    Xdot, Xr, Xrr = (rng.normal(size=(len(X), 3)) for _ in range(3))
    F = 100 * rng.normal(size=(len(X), 3))
    theta = rt.theta * rng.uniform(0.5, 1.5, rt.theta.size)
    out = []
    for _ in range(2):
        out.append(rt.regressor(X, Xdot, Xr, Xrr))
        out.append(rt.forward_dynamics(X, Xdot, F, theta))
        out.append(rt.coriolis(X, Xdot, theta))
        q = rt.inverse_kinematics(X)[0]
        out.append(rt.forward_kinematics(q, X + 0.01))
        out.append(rt.actuator_forces(X, F, return_cond=True)[1])
    out.append(np.array([rt.mass_matrix(x, theta) for x in X[:500]]))
    out.append(np.array([rt.bias(x, xd, theta) for x, xd in zip(X[:500], Xdot[:500])]))
    return out


def test_threads_give_the_results_of_one_thread(rt):
    seeds = [101, 102, 103, 104]
    expected = [_thread_work(rt, s) for s in seeds]
    results: dict[int, list[np.ndarray]] = {}
    spans: dict[int, tuple[float, float]] = {}
    errors: list[BaseException] = []
    barrier = threading.Barrier(len(seeds))

    def worker(k):
        try:
            barrier.wait()
            start = time.perf_counter()
            results[k] = _thread_work(rt, seeds[k])
            spans[k] = (start, time.perf_counter())
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(len(seeds))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    # The four threads were all running at one moment (so the calls really overlapped).
    assert max(a for a, _ in spans.values()) < min(b for _, b in spans.values()), spans
    for k in range(len(seeds)):
        assert len(results[k]) == len(expected[k])
        for j, (got, want) in enumerate(zip(results[k], expected[k])):
            assert np.array_equal(got, want), f"thread {k}, result {j} differs"


def test_concurrent_errors_report_their_own_row(rt):
    """A failing batch call names its own failing row while other threads call the model.

    The batch wrappers write the failing row into a C cell the Model reads after the call;
    if that cell is shared by concurrent calls, the row (and the detail) can be another
    call's (e.g. -1 from a call that succeeded in the meantime).
    """
    rng = np.random.default_rng(5)
    good = workspace_poses(rng, 200)
    bad = good[:50].copy()
    bad[37, 1] = np.nan
    stop = threading.Event()
    wrong: list[tuple[int | None, str]] = []

    def victim():
        try:
            for _ in range(2000):
                try:
                    rt.mass_matrix(bad)
                except ModelError as exc:
                    if exc.row != 37 or "row 37" not in str(exc) or "X" not in str(exc):
                        wrong.append((exc.row, str(exc)))
        finally:
            stop.set()

    def other():
        while not stop.is_set():
            rt.mass_matrix(good[:3])

    threads = [threading.Thread(target=victim)] + [threading.Thread(target=other)
                                                   for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not wrong, f"{len(wrong)} of 2000 errors named the wrong row, e.g. {wrong[0]}"


# -- 4. input validation -------------------------------------------------------------------

X_OK = np.array([0.75, 0.05, -0.05])


def raises_naming(arg: str, fn, *args, row: int | None = None, **kwargs) -> ModelError:
    with pytest.raises(ModelError) as info:
        fn(*args, **kwargs)
    msg = str(info.value)
    assert isinstance(info.value, ValueError)
    assert re.search(rf"\b{re.escape(arg)}\b", msg), f"message does not name {arg}: {msg}"
    if row is not None:
        assert info.value.row == row, msg
        assert f"row {row}" in msg, f"message does not name row {row}: {msg}"
    return info.value


@pytest.mark.parametrize("bad", [np.zeros(2), np.zeros(4), np.zeros((5, 4)), np.zeros((2, 3, 1)),
                                 np.zeros((1, 1, 3)), 0.75])
def test_wrong_shape(rt, bad):
    raises_naming("X", rt.jacobian, bad)


def test_wrong_shape_other_arguments(rt):
    raises_naming("Xdot", rt.coriolis, X_OK, np.zeros(2))
    raises_naming("F_X", rt.forward_dynamics, X_OK, np.zeros(3), np.zeros((3, 1)))
    raises_naming("R", rt.pose_from_rotation, np.eye(2), 0.75)
    raises_naming("z", rt.pose_from_rotation, np.stack([np.eye(3)] * 3), [0.7, 0.8])
    raises_naming("q", rt.forward_kinematics, np.ones(3), X_OK)
    raises_naming("Xddot_r", rt.regressor, X_OK, X_OK, X_OK, np.zeros(5))
    raises_naming("wrench", rt.gravity, X_OK, None, np.zeros(3))
    raises_naming("wrench", rt.bias, X_OK, np.zeros(3), None, np.zeros((2, 6)))
    # batch sizes that differ name both arguments
    e = raises_naming("X", rt.coriolis, np.tile(X_OK, (4, 1)), np.zeros((5, 3)))
    assert "Xdot" in str(e)


@pytest.mark.parametrize("bad", [["a", "b", "c"], "abc", np.array([1 + 2j, 0, 0]),
                                 np.array([[0.7, 0, 0]], dtype=complex), [None, None, None]])
def test_wrong_dtype(rt, bad):
    raises_naming("X", rt.mass_matrix, bad)


def test_wrong_dtype_other_arguments(rt):
    raises_naming("theta", rt.mass_matrix, X_OK, theta=np.array(["1"] * 36))
    raises_naming("Xdot", rt.coriolis, X_OK, np.zeros(3, dtype=complex))
    raises_naming("z", rt.pose_from_rotation, np.eye(3), "0.75")


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_nonfinite_batch_row(rt, value):
    rng = np.random.default_rng(3)
    X = workspace_poses(rng, 12)
    Xdot = rng.normal(size=X.shape)
    bad = X.copy()
    bad[7, 0] = value
    raises_naming("X", rt.mass_matrix, bad, row=7)
    raises_naming("X", rt.inverse_kinematics, bad, row=7)
    bad = Xdot.copy()
    bad[4, 2] = value
    raises_naming("Xdot", rt.coriolis, X, bad, row=4)
    raises_naming("Xdot", rt.regressor, X, bad, Xdot, Xdot, row=4)
    raises_naming("Xdot_r", rt.regressor, X, Xdot, bad, Xdot, row=4)
    raises_naming("F_X", rt.actuator_forces, X, bad, row=4)
    raises_naming("F_X", rt.forward_dynamics, X, Xdot, bad, row=4)
    q = rt.inverse_kinematics(X)[0]
    q[9, 1] = value
    raises_naming("q", rt.forward_kinematics, q, X, row=9)
    R = rotation(X)
    R[2, 1, 1] = value
    raises_naming("R", rt.pose_from_rotation, R, X[:, 0], row=2)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_nonfinite_z_of_pose_from_rotation(rt, value):
    """z is a per-row argument like R: its message must name it and the row."""
    X = workspace_poses(np.random.default_rng(4), 4)
    z = X[:, 0].copy()
    z[5] = value
    raises_naming("z", rt.pose_from_rotation, rotation(X), z, row=5)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_nonfinite_shared_arguments(rt, value):
    theta = rt.theta.copy()
    theta[11] = value
    raises_naming("theta", rt.mass_matrix, X_OK, theta)
    wrench = np.zeros(6)
    wrench[4] = value
    raises_naming("wrench", rt.gravity, X_OK, None, wrench)


@pytest.mark.parametrize("alpha_factor", [1.0, -1.0, 1.2])
def test_alpha_at_or_beyond_alpha_max(cfg, rt, alpha_factor):
    alpha = alpha_factor * cfg.limits.alpha_max
    X = np.tile(X_OK, (6, 1))
    X[3, 1] = alpha
    e = raises_naming("X", rt.jacobian, X, row=3)
    assert e.status_name == "PRM_ERR_SINGULAR_ALPHA"
    assert "alpha" in str(e)
    raises_naming("X", rt.regressor, X[3], X_OK, X_OK, X_OK, row=0)
    raises_naming("X0", rt.forward_kinematics, rt.inverse_kinematics(X_OK)[0], X[3], row=0)
    # just below the limit the pose itself is accepted
    X[3, 1] = np.nextafter(cfg.limits.alpha_max, 0) * np.sign(alpha_factor)
    assert np.all(np.isfinite(rt.jacobian(X)))


@pytest.mark.parametrize("size", [0, 35, 37, 4])
def test_theta_of_wrong_length(rt, size):
    raises_naming("theta", rt.mass_matrix, X_OK, np.ones(size))
    raises_naming("theta", rt.forward_dynamics, X_OK, X_OK, X_OK, np.ones(size))


def test_theta_batch_is_rejected(rt):
    raises_naming("theta", rt.coriolis, X_OK, X_OK, np.tile(rt.theta, (2, 1)))


def test_model_theta_is_read_only():
    m = runtime.Model()
    with pytest.raises(ValueError, match="read-only"):
        m.theta *= 2


def test_actuator_forces_condition_is_a_scalar_for_one_state():
    m = runtime.Model()
    X = np.array([0.75, 0.1, -0.05])
    fast = m.actuator_forces(X, np.ones(3), return_cond=True)[1]
    general = m.actuator_forces([0.75, 0.1, -0.05], [1, 1, 1], return_cond=True)[1]
    assert np.ndim(fast) == 0 and np.ndim(general) == 0 and fast == general
    assert m.actuator_forces(np.tile(X, (5, 1)), np.ones(3), return_cond=True)[1].shape == (5,)
