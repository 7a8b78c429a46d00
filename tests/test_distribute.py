"""The force distribution with limits (runtime/c/prm_distribute.h, prm_sync.distribute).

The reference is clarabel, an interior-point QP solver independent of the code under test:
the same problem (minimise sum w (tau - p)^2 subject to J0^T tau = F, tau_min <= tau <= tau_max)
as a conic program, solved to tight tolerances, and its infeasibility certificates checked
from their definition. 10,000 random feasible problems in all: the built-in robot's own J0
at random poses (k = m - n = 1) with the closed form and with the active set forced, and
synthetic problems with k = 2, 3 and 4, for which prm_distribute.c is compiled alone
(-DPRM_DISTRIBUTE_ONLY) with those sizes. The problems of one kind go to C in one
prm_distribute_many call.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import random_poses

from prm_sync import Model, ModelError, Status
from prm_sync.distribute import distribute, distribute_at, distribution_params, iteration_bound

clarabel = pytest.importorskip("clarabel", reason="clarabel (the dev extra) not installed")
from scipy import sparse  # noqa: E402  (the dev extra, with clarabel)

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "runtime" / "c"
#: Agreement with clarabel, relative to the largest effort (and 1: absolute below it).
TOL = 1e-9
AUTO, ACTIVE_SET = 0, 1


@pytest.fixture(scope="module")
def model() -> Model:
    return Model()


# -- the reference ---------------------------------------------------------------------------

def clarabel_qp(J0, F, lo, hi, p, w):
    """clarabel's answer: ("solved", tau) or ("infeasible", None) with its certificate
    checked (A^T z = 0, b^T z < 0, z >= 0 on the inequalities: no tau satisfies A tau + s =
    b with s in the cones), else ("other", status).

    The problem is solved in units of its largest effort (the solution scales with F, the
    limits and p), to tolerances of 1e-13 with a static regularisation of 1e-10 (clarabel's
    defaults, 1e-8 each, leave it some 1e-8 from the optimum). An interior-point solution
    stays a little inside the limits it should meet (some 1e-9 of the efforts): it is then
    polished as OSQP polishes, from the KKT equations of the limits clarabel's multipliers
    mark active (z > s), and the polished point replaces it only if it satisfies every KKT
    condition (the limits, multipliers >= 0) to rounding."""
    m, n = J0.shape
    finite = [abs(v) for v in np.concatenate([lo, hi, p]) if np.isfinite(v)]
    unit = max([1.0] + finite)
    F, lo, hi, p = F / unit, lo / unit, hi / unit, p / unit
    rows, b = [J0.T], [F]
    for i in range(m):
        if np.isfinite(hi[i]):
            e = np.zeros(m)
            e[i] = 1.0
            rows.append(e[None])
            b.append([hi[i]])
        if np.isfinite(lo[i]):
            e = np.zeros(m)
            e[i] = -1.0
            rows.append(e[None])
            b.append([-lo[i]])
    A = np.vstack(rows)
    bv = np.concatenate([np.ravel(x) for x in b])
    P = sparse.csc_matrix(np.diag(2.0 * w))
    q = -2.0 * w * p
    cones = [clarabel.ZeroConeT(n), clarabel.NonnegativeConeT(len(bv) - n)]
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-13
    s.tol_ktratio = 1e-8
    s.static_regularization_constant = 1e-10
    s.presolve_enable = False  # keep the rows of the certificate
    s.max_iter = 400
    sol = clarabel.DefaultSolver(P, q, sparse.csc_matrix(A), bv, cones, s).solve()
    status = str(sol.status)
    if status in ("Solved", "AlmostSolved"):
        return "solved", unit * polished(np.array(sol.x), np.array(sol.z), np.array(sol.s),
                                         A, bv, n, w, p)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        z = np.array(sol.z)
        scale = np.abs(z).max()
        assert scale > 0
        z /= scale
        assert np.abs(A.T @ z).max() < 1e-6, "clarabel's certificate: A^T z != 0"
        assert bv @ z < 0, "clarabel's certificate: b^T z >= 0"
        assert z[n:].min() > -1e-9, "clarabel's certificate: z < 0 on an inequality"
        return "infeasible", None
    return "other", status


def polished(x, z, s, A, b, n, w, p):
    """The solution of the KKT equations min sum w (x - p)^2, A_a x = b_a, of the equality
    rows and the inequality rows with z > s; x itself if that point breaks a KKT condition."""
    act = np.arange(len(b)) < n
    act |= z > s
    Aa = A[act]
    m = len(x)
    K = np.block([[np.diag(2.0 * w), Aa.T], [Aa, np.zeros((len(Aa), len(Aa)))]])
    rhs = np.concatenate([2.0 * w * p, b[act]])
    try:
        sol = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        return x
    xp, nu = sol[:m], sol[m:]  # 2W (x - p) + Aa^T nu = 0
    ineq = nu[n:]  # the active inequality rows' multipliers
    scale = max(1.0, np.abs(xp).max())
    ok = (np.all(A[n:] @ xp <= b[n:] + 1e-12 * scale) and np.all(ineq >= -1e-9 * max(
        1.0, np.abs(nu).max())) and np.abs(xp - x).max() < 1e-6 * scale)
    return xp if ok else x


# -- random problems -------------------------------------------------------------------------

def random_limits(rng, count, m, scale):
    """Limits of count problems: two-sided around 0, or a positive lower limit (keep loaded),
    with a few infinite sides."""
    kind = rng.integers(0, 3, size=count)
    width = scale * rng.uniform(0.3, 2.0, size=(count, m))
    lo = np.where((kind == 2)[:, None], scale * rng.uniform(0.0, 0.5, (count, m)),
                  -width * rng.uniform(0.2, 1.0, (count, m)))
    hi = np.where((kind == 2)[:, None], lo + width, width * rng.uniform(0.2, 1.0, (count, m)))
    open_side = rng.uniform(size=(count, m)) < 0.05
    lo = np.where(open_side & (kind == 1)[:, None], -np.inf, lo)
    hi = np.where(open_side & (kind == 0)[:, None], np.inf, hi)
    return lo, hi


def feasible_problems(rng, J0, scale):
    """F = J0^T tau* for tau* inside the limits (feasible by construction), preloads that
    often pull the optimum onto limits, and weights 1 or random."""
    count, m, _ = J0.shape
    lo, hi = random_limits(rng, count, m, scale)
    a, b = np.where(np.isfinite(lo), lo, hi - 2 * scale), np.where(np.isfinite(hi), hi,
                                                                   lo + 2 * scale)
    tau_star = a + (b - a) * rng.uniform(0.05, 0.95, size=(count, m))
    F = np.einsum("cij,ci->cj", J0, tau_star)
    p = scale * rng.normal(0.0, 1.0, size=(count, m)) * (rng.uniform(size=(count, 1)) < 0.7)
    w = np.where(rng.uniform(size=(count, 1)) < 0.5, 1.0, rng.uniform(0.2, 5.0, (count, m)))
    return F, lo, hi, p, w


def infeasible_problems(rng, J0, scale):
    """Problems with finite limits and an F beyond what they allow along a random lambda:
    lambda . F > max over the box of lambda . J0^T tau (a certificate of infeasibility)."""
    F, lo, hi, p, w = feasible_problems(rng, J0, scale)
    lo = np.where(np.isfinite(lo), lo, -scale)
    hi = np.where(np.isfinite(hi), hi, scale)
    lam = rng.normal(size=(J0.shape[0], J0.shape[2]))
    c = np.einsum("cij,cj->ci", J0, lam)
    support = np.maximum(c * lo, c * hi).sum(axis=1)
    excess = support + 0.05 * scale * np.linalg.norm(lam, axis=1) - np.einsum("cj,cj->c", lam, F)
    F = F + (excess / np.einsum("cj,cj->c", lam, lam))[:, None] * lam
    return F, lo, hi, p, w


# -- the C under test, many problems per call -----------------------------------------------

def distribution_dtype(m: int) -> np.dtype:
    return np.dtype([("tau_min", "f8", m), ("tau_max", "f8", m), ("preload", "f8", m),
                     ("weight", "f8", m), ("max_iterations", "i4"), ("method", "i4")])


def solve_many(ffi, lib, J0, F, lo, hi, p, w, method, max_iterations=0):
    """prm_distribute_many over the problems: (tau, status, iterations, bound)."""
    count, m, n = J0.shape
    dt = distribution_dtype(m)
    assert dt.itemsize == ffi.sizeof("prm_distribution")
    dist = np.zeros(count, dtype=dt)
    dist["tau_min"], dist["tau_max"], dist["preload"], dist["weight"] = lo, hi, p, w
    dist["max_iterations"], dist["method"] = max_iterations, method
    info = np.zeros((count, 3), dtype=np.int32)
    assert info.itemsize * 3 == ffi.sizeof("prm_distribute_info")
    J = np.ascontiguousarray(J0, dtype=float)
    Fc = np.ascontiguousarray(F, dtype=float)
    tau = np.empty((count, m))
    status = np.empty(count, dtype=np.int32)
    rc = lib.prm_distribute_many(count, ffi.from_buffer("double[]", J),
                                 ffi.from_buffer("double[]", Fc),
                                 ffi.cast("prm_distribution *", ffi.from_buffer(dist)), 0,
                                 ffi.from_buffer("double[]", tau),
                                 ffi.from_buffer("int[]", status),
                                 ffi.cast("prm_distribute_info *", ffi.from_buffer(info)))
    assert rc == Status.OK
    return tau, status, info[:, 0], info[:, 1]


def compare(ffi, lib, J0, F, lo, hi, p, w, method):
    """Every problem solved by C and by clarabel: the largest relative difference and the
    most iterations."""
    tau, status, iterations, bound = solve_many(ffi, lib, J0, F, lo, hi, p, w, method)
    worst = 0.0
    for c in range(len(F)):
        kind, ref = clarabel_qp(J0[c], F[c], lo[c], hi[c], p[c], w[c])
        assert kind == "solved", f"problem {c}: clarabel {kind} {ref}"
        assert status[c] == Status.OK, f"problem {c}: status {Status(status[c]).name}"
        err = np.abs(tau[c] - ref).max() / max(1.0, np.abs(ref).max())
        worst = max(worst, err)
        assert err <= TOL, f"problem {c}: {tau[c]} vs clarabel {ref} (relative {err:.2e})"
    # within the limits exactly, and the task force to rounding
    assert np.all(tau >= lo) and np.all(tau <= hi)
    resid = np.abs(np.einsum("cij,ci->cj", J0, tau) - F).max(axis=1)
    assert np.all(resid <= 1e-10 * np.maximum(1.0, np.abs(tau).max(axis=1)))
    assert np.all(iterations <= bound)
    return worst, int(iterations.max())


# -- a solver compiled for other sizes ------------------------------------------------------

def _cdef(m: int, n: int) -> str:
    """prm_distribute.h's declarations for cffi, the sizes written in."""
    text = (C_DIR / "prm_distribute.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
    lines = [ln for ln in text.splitlines() if not ln.strip().startswith("#")]
    body = "\n".join(lines).replace("PRM_N_Q", str(m)).replace("PRM_N_X", str(n))
    body = re.sub(r"prm_status\s+prm_distribute_forces\(.*?\);", "", body, flags=re.S)
    return "typedef double prm_real;\ntypedef int... prm_status;\n" + body


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory, model):
    """compile(m, n) -> (ffi, lib): prm_distribute.c alone for m actuators, n coordinates."""
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        pytest.skip("gcc not found: the synthetic sizes need a C compiler")
    import cffi

    config = (ROOT / "generated" / "prm_config.h").read_text()
    made = {}

    def build(m: int, n: int):
        if (m, n) in made:
            return made[(m, n)]
        tmp = tmp_path_factory.mktemp(f"dist{m}x{n}")
        cfg = re.sub(r"#define PRM_N_X \d+", f"#define PRM_N_X {n}", config)
        cfg = re.sub(r"#define PRM_N_Q \d+", f"#define PRM_N_Q {m}", cfg)
        (tmp / "prm_config.h").write_text(cfg)
        ffi = cffi.FFI()
        ffi.cdef(_cdef(m, n))
        name = f"_dist_{m}x{n}"
        ffi.set_source(name, '#include "prm_distribute.h"',
                       sources=[str(C_DIR / "prm_distribute.c")],
                       include_dirs=[str(tmp), str(C_DIR)],
                       define_macros=[("PRM_DISTRIBUTE_ONLY", "1")],
                       extra_compile_args=["-O1", "-std=c99", "-Wall", "-Wextra", "-pedantic",
                                           "-Werror=implicit-function-declaration"],
                       libraries=["m"])
        so = ffi.compile(tmpdir=str(tmp), verbose=False)
        import importlib.util
        spec = importlib.util.spec_from_file_location(name, so)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        made[(m, n)] = (mod.ffi, mod.lib)
        return made[(m, n)]

    return build


def bound_formula(m: int, n: int) -> int:
    """(k + 1) (1 + sum_{j=1..k} C(m, j) 2^j), docs/redundancy.md."""
    k = m - n
    return (k + 1) * (1 + sum(math.comb(m, j) * 2**j for j in range(1, k + 1)))


# -- the comparisons -------------------------------------------------------------------------

def robot_jacobians(model, rng, count):
    X = random_poses(rng, count)
    return np.asarray(model.jacobian(X))


@pytest.mark.parametrize("method, count", [(AUTO, 3000), (ACTIVE_SET, 2000)])
def test_robot_equals_clarabel(model, method, count, capsys):
    """The built-in robot (m = 4, n = 3): its J0 at random poses, forces of the robot's
    size (scale 100 N)."""
    rng = np.random.default_rng(10 + method)
    J0 = robot_jacobians(model, rng, count)
    F, lo, hi, p, w = feasible_problems(rng, J0, 100.0)
    worst, most = compare(model.ffi, model.lib, J0, F, lo, hi, p, w, method)
    if method == AUTO:
        assert most == 0  # the closed form does not iterate
    assert most <= iteration_bound(model) == bound_formula(4, 3) == 18
    with capsys.disabled():
        print(f"\n2RPU-2SPR method {method}: {count} problems, worst relative difference "
              f"{worst:.1e}, most iterations {most} (bound {iteration_bound(model)})")


@pytest.mark.parametrize("m, n, count", [(5, 3, 2000), (6, 3, 2000), (7, 3, 1000)])
def test_general_path_equals_clarabel(synthetic, m, n, count, capsys):
    """Synthetic problems with a null space of k = 2, 3, 4 (no description in examples/robots
    has m - n > 1): Gaussian J0, the active-set method."""
    ffi, lib = synthetic(m, n)
    assert lib.prm_distribute_max_iterations() == bound_formula(m, n)
    rng = np.random.default_rng(100 * m + n)
    J0 = rng.normal(size=(count, m, n))
    F, lo, hi, p, w = feasible_problems(rng, J0, 1.0)
    worst, most = compare(ffi, lib, J0, F, lo, hi, p, w, AUTO)
    assert most >= 2  # the limits made it work
    with capsys.disabled():
        print(f"\nm = {m}, n = {n}: {count} problems, worst relative difference {worst:.1e}, "
              f"most iterations {most} (bound {bound_formula(m, n)})")


@pytest.mark.parametrize("m, n, method", [(4, 3, AUTO), (4, 3, ACTIVE_SET), (6, 3, AUTO)])
def test_infeasible_is_reported(model, synthetic, m, n, method):
    """Problems that clarabel certifies infeasible: PRM_ERR_INFEASIBLE, never a wrong tau."""
    rng = np.random.default_rng(7 * m + method)
    count = 300
    if m == model.n_q:
        ffi, lib = model.ffi, model.lib
        J0 = robot_jacobians(model, rng, count)
        scale = 100.0
    else:
        ffi, lib = synthetic(m, n)
        J0 = rng.normal(size=(count, m, n))
        scale = 1.0
    F, lo, hi, p, w = infeasible_problems(rng, J0, scale)
    tau, status, iterations, bound = solve_many(ffi, lib, J0, F, lo, hi, p, w, method)
    for c in range(count):
        kind, _ = clarabel_qp(J0[c], F[c], lo[c], hi[c], p[c], w[c])
        assert kind == "infeasible", f"problem {c}: clarabel {kind}"
    assert np.all(status == Status.ERR_INFEASIBLE), np.unique(status)
    assert np.all(iterations <= bound)


def test_iteration_limit_status(synthetic):
    """A max_iterations below what a problem needs: PRM_ERR_ITERATION_LIMIT, and the same
    problems solve with the bound."""
    ffi, lib = synthetic(6, 3)
    rng = np.random.default_rng(3)
    J0 = rng.normal(size=(400, 6, 3))
    F, lo, hi, p, w = feasible_problems(rng, J0, 1.0)
    _, status, iterations, _ = solve_many(ffi, lib, J0, F, lo, hi, p, w, AUTO)
    needs = (status == Status.OK) & (iterations >= 2)
    assert needs.sum() > 10
    _, limited, it1, bound1 = solve_many(ffi, lib, J0[needs], F[needs], lo[needs], hi[needs],
                                         p[needs], w[needs], AUTO, max_iterations=1)
    assert np.all(limited == Status.ERR_ITERATION_LIMIT) and np.all(bound1 == 1)
    assert np.all(it1 == 1)


def test_free_problem_is_the_pseudo_inverse(model, rng):
    """No limits, no preload, unit weights: the kernel's minimum-norm efforts."""
    X = random_poses(rng, 20)
    for x in X:
        F = rng.normal(scale=50.0, size=3)
        r = distribute_at(model, x, F, tau_min=-np.inf, tau_max=np.inf)
        ref = model.actuator_forces(x, F)
        assert np.abs(r.tau - ref).max() <= 1e-10 * max(1.0, np.abs(ref).max())
        assert r.active == 0 and r.iterations == 0


def test_preload_is_an_internal_force(model, rng):
    """The preload changes the efforts only along the null space of J0^T (same task force),
    and a lower limit above zero is met (keeps every actuator loaded)."""
    for x in random_poses(rng, 10):
        J0 = model.jacobian(x)
        F = model.gravity(x)
        base = distribute(model, J0, F, tau_min=-np.inf, tau_max=np.inf)
        pre = distribute(model, J0, F, tau_min=-np.inf, tau_max=np.inf,
                         preload=[-80.0, 80.0, -80.0, 80.0])
        d = pre.tau - base.tau
        assert np.abs(J0.T @ d).max() < 1e-9 * np.abs(d).max()
        assert np.abs(d).max() > 1.0
        loaded = distribute(model, J0, F, tau_min=5.0, tau_max=1e4,
                            preload=[-80.0, 80.0, -80.0, 80.0])
        assert loaded.tau.min() >= 5.0
        assert np.abs(J0.T @ loaded.tau - F).max() < 1e-9 * np.abs(loaded.tau).max()


def test_status_order_and_checks(model):
    """The checks of prm_distribute.h, in the order of prm.h."""
    J0 = model.jacobian([0.75, 0.0, 0.0])
    F = np.array([100.0, 0.0, 0.0])
    d = distribution_params(model, tau_min=-10.0, tau_max=10.0)
    ffi, lib = model.ffi, model.lib
    tau = ffi.new("prm_real[]", 4)
    J = ffi.new("prm_real[]", J0.ravel().tolist())
    f = ffi.new("prm_real[]", F.tolist())
    assert lib.prm_distribute(ffi.NULL, f, d, tau, ffi.NULL) == Status.ERR_NULL
    assert lib.prm_distribute(J, f, d, tau, ffi.NULL) == Status.ERR_INFEASIBLE
    d.tau_min[0] = 20.0  # above tau_max: a domain error before the NaN of F
    f[1] = math.nan
    assert lib.prm_distribute(J, f, d, tau, ffi.NULL) == Status.ERR_DOMAIN
    d.tau_min[0] = -10.0
    assert lib.prm_distribute(J, f, d, tau, ffi.NULL) == Status.ERR_NONFINITE
    f[1] = 0.0
    zero = ffi.new("prm_real[]", 12)  # rank 0
    assert lib.prm_distribute(zero, f, d, tau, ffi.NULL) == Status.ERR_ILL_CONDITIONED
    d.weight[2] = 0.0
    assert lib.prm_distribution_check(d) == Status.ERR_DOMAIN
    d.weight[2] = math.inf
    assert lib.prm_distribution_check(d) == Status.ERR_NONFINITE
    assert lib.prm_distribute_many(-1, J, f, d, 1, tau, ffi.new("int[]", 1), ffi.NULL) \
        == Status.ERR_DOMAIN
    assert model.status_text(Status.ERR_INFEASIBLE).startswith("no actuator efforts")


# -- the Python API's errors ------------------------------------------------------------------

@pytest.mark.parametrize("settings, words", [
    ({"tau_min": 10.0, "tau_max": 5.0}, "tau_min"),
    ({"weights": [1.0, 0.0, 1.0, 1.0]}, "weights must be positive"),
    ({"preload": [1.0, 2.0]}, "preload: expected one number or 4"),
    ({"preload": [0.0, math.nan, 0.0, 0.0]}, "preload not finite"),
    ({"tau_min": math.inf}, "tau_min = inf"),
    ({"method": "simplex"}, "method: expected one of auto, active_set"),
    ({"max_iterations": -1}, "max_iterations"),
    ({"tau_max": "big"}, "tau_max: expected one number"),
    ({"tau_max": ["a", 1, 2, 3]}, "tau_max: expected one number or 4"),
    ({"weights": [[1.0, 1.0], [1.0, 1.0]]}, "weights: expected one number or 4"),
])
def test_bad_settings_are_named(model, settings, words):
    with pytest.raises(ModelError, match=re.escape(words)):
        distribute(model, model.jacobian([0.75, 0.0, 0.0]), [1.0, 0.0, 0.0], **settings)


def test_bad_arguments_and_infeasible(model):
    J0 = model.jacobian([0.75, 0.0, 0.0])
    with pytest.raises(ModelError, match=r"J0: expected shape \(4, 3\)"):
        distribute(model, J0.T, [1.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="ERR_INFEASIBLE") as exc:
        distribute(model, J0, [1000.0, 0.0, 0.0], tau_min=-1.0, tau_max=1.0)
    assert exc.value.status == Status.ERR_INFEASIBLE
    with pytest.raises(ModelError, match=r"distribute_at X = \[0.75, 1.6, 0.0\]: .*alpha_max"):
        distribute_at(model, [0.75, 1.6, 0.0], [1.0, 0.0, 0.0])


@pytest.mark.parametrize("overrides, words", [
    ({"distribution": "lp"}, "distribution: expected one of pseudo-inverse, limits"),
    ({"preload": 5.0}, "preload: has no effect with distribution = 'pseudo-inverse'"),
    ({"distribution": "limits", "force_min": 2e5}, "force_min: actuator 0 (200000.0) above"),
    ({"distribution": "limits", "force_min": [1.0, 2.0]}, "force_min: expected a list of 4"),
    ({"distribution": "limits", "preload": [0.0, math.inf, 0, 0]},
     "preload: element 1 (inf) is not a finite number"),
])
def test_controller_settings_are_named(model, overrides, words):
    from prm_sync.simulation import controller_params

    with pytest.raises(ValueError, match=re.escape(words)):
        controller_params(model, **overrides)


def test_configuration_keys(tmp_path):
    """[controller] distribution, preload and force_min in a configuration: read, and bad
    values named by file and key."""
    from prm_sync import config

    base = (ROOT / "robotconfig" / "robot.toml").read_text()
    assert 'distribution = "pseudo-inverse"\n' in base  # its documented default, written
    base = base.replace('distribution = "pseudo-inverse"\n', "")

    def write(extra: str) -> Path:
        path = tmp_path / "robot.toml"
        path.write_text(base.replace("[simulation]", extra + "\n\n[simulation]", 1))
        return path

    cfg = config.load(write('distribution = "limits"\nforce_min = [5.0]\npreload = [1, 2, 3, 4]'))
    c = cfg.controller
    assert (c.distribution, c.force_min, c.preload) == ("limits", (5.0,) * 4, (1.0, 2.0, 3.0, 4.0))
    for extra, words in (('distribution = "qp"', "controller.distribution"),
                         ("preload = [1.0]", "has no effect with distribution"),
                         ('distribution = "limits"\nforce_min = [1e9]', "controller.force_min"),
                         ('distribution = "limits"\npreload = [1.0, 2.0]', "controller.preload")):
        with pytest.raises(config.ConfigError, match=re.escape(words)) as exc:
            config.load(write(extra))
        assert "robot.toml" in str(exc.value)


# -- the closed loop -------------------------------------------------------------------------

def test_closed_loop_keeps_limits_the_pseudo_inverse_would_not(model):
    """A run with force_min = -100 N (no actuator pulls harder): the pseudo-inverse's
    efforts go below it (limb 4 pulls with 157 N in the first period), the limits
    distribution's never do, and they still produce the controller's u (J0^T tau_a = u)."""
    from prm_sync import simulate

    force_min = -100.0
    run = {"duration": 0.3, "noise": 5.0, "initial_offset": [0.0, 0.0, 0.0]}
    free = simulate(model, **run)
    assert free.status == Status.OK and free.tau_a.min() < force_min - 20, free.tau_a.min()
    r = simulate(model, **run, distribution="limits", force_min=force_min)
    assert r.status == Status.OK, r.reason
    assert r.tau_a.min() >= force_min and r.tau_a.max() <= model.config.limits.force_limits[0]
    J0 = np.asarray(model.jacobian(r.X))
    u_of_tau = np.einsum("kij,ki->kj", J0, r.tau_a)
    assert np.abs(u_of_tau - r.u).max() <= 1e-9 * np.abs(r.tau_a).max()
    # it was in charge: somewhere at the limit
    assert np.isclose(r.tau_a.min(), force_min)
    # and the run is still a good run: tracking as with the pseudo-inverse
    assert np.abs(r.e[-1]).max() < 2 * np.abs(free.e[-1]).max() + 1e-4


def test_closed_loop_infeasible_stops_the_run(model):
    """Limits the controller's u cannot meet: the run stops with ERR_INFEASIBLE."""
    from prm_sync import simulate

    r = simulate(model, duration=0.05, distribution="limits", force_min=-1.0, force_max=1.0)
    assert r.status == Status.ERR_INFEASIBLE


def test_controller_step_matches_distribute(model):
    """Controller.step with "limits": its tau_a is prm_distribute's for the controller's u."""
    from prm_sync import Controller

    c = Controller(model, distribution="limits", force_min=35.0, preload=[0, 50.0, 0, 50.0])
    X = np.array([0.755, 0.02, -0.02])
    tau = c.step(X, np.zeros(3), X + [0.001, 0, 0], np.zeros(3), np.zeros(3))
    u = np.array(list(c.signals.u))
    ref = distribute(model, model.jacobian(X), u, tau_min=35.0,
                     tau_max=model.config.limits.force_limits[0], preload=[0, 50.0, 0, 50.0])
    assert np.abs(tau - ref.tau).max() <= 1e-12 * np.abs(ref.tau).max()
    assert tau.min() >= 35.0


def test_limits_defaults(model):
    """distribution = "limits" without force_min or preload: -force_max .. force_max (the
    configuration's limits.force_limits), preload 0, unit weights, the iteration bound."""
    from prm_sync.simulation import controller_params

    p = controller_params(model, distribution="limits")
    force = list(model.config.limits.force_limits)
    assert p.distribution == 1
    assert list(p.dist.tau_min) == [-f for f in force] and list(p.dist.tau_max) == force
    assert list(p.dist.preload) == [0.0] * 4 and list(p.dist.weight) == [1.0] * 4
    assert (p.dist.max_iterations, p.dist.method) == (0, 0)
    assert controller_params(model).distribution == 0  # the pseudo-inverse by default


@pytest.mark.parametrize("name", ["4rrr", "fivebar"])
def test_example_robots(name):
    """The example descriptions where it applies: the redundantly actuated 4-RRR (m = 4,
    n = 3, rotary actuators: efforts in N m) and the five-bar (m = n = 2: no freedom, the
    one solution or ERR_INFEASIBLE), with their own J0 at poses around their home, against
    clarabel; and a closed-loop run with limits that never bind equals the pseudo-inverse's."""
    from example_robots import robot

    from prm_sync import simulate

    cfg, m, _ = robot(name)
    rng = np.random.default_rng(5)
    home = np.asarray(cfg.trajectory.offset, dtype=float)
    J0 = []
    while len(J0) < 300:
        x = home + rng.normal(scale=0.01, size=home.size)
        try:
            J0.append(m.jacobian(x))
        except ModelError:
            continue
    J0 = np.array(J0)
    scale = 10.0
    if m.n_q > m.n_x:
        F, lo, hi, p, w = feasible_problems(rng, J0, scale)
        worst, most = compare(m.ffi, m.lib, J0, F, lo, hi, p, w, AUTO)
        assert most == 0 and worst <= TOL
        worst, most = compare(m.ffi, m.lib, J0, F, lo, hi, p, w, ACTIVE_SET)
        assert most <= iteration_bound(m) == bound_formula(m.n_q, m.n_x)
    else:
        assert iteration_bound(m) == 1
    F, lo, hi, p, w = infeasible_problems(rng, J0, scale)
    _, status, _, _ = solve_many(m.ffi, m.lib, J0, F, lo, hi, p, w, AUTO)
    assert np.all(status == Status.ERR_INFEASIBLE)
    free = simulate(m, duration=0.05)
    wide = simulate(m, duration=0.05, distribution="limits")
    assert free.status == wide.status == Status.OK
    assert np.abs(wide.tau_a - free.tau_a).max() <= 1e-8 * np.abs(free.tau_a).max()


def test_export_kit_selects_the_distribution(tmp_path):
    """A configuration with [controller] distribution = "limits": `prm-sync export` writes
    it into PRM_CONTROLLER_PARAMS_INIT, the kit compiles warning-free (-Werror) with
    prm_distribute.c, and its main.c (1 s of the scenario, prm_controller_step per tick)
    ends where the runtime's prm_simulate with that configuration ends, every printed
    effort within the limits."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    import subprocess

    from test_export import parse_main, runtime_closed_loop

    from prm_sync import config
    from prm_sync import export as kit_export

    base = (ROOT / "robotconfig" / "robot.toml").read_text()
    text = base.replace('distribution = "pseudo-inverse"',
                        'distribution = "limits"\nforce_min = [-100.0]\npreload = [0, 20, 0, 20]')
    text = re.sub(r"initial_offset = \[[^\]]*\]", "initial_offset = [0.0, 0.0, 0.0]", text)
    path = tmp_path / "limits.toml"
    path.write_text(text)
    cfg = config.load(path)
    kit = tmp_path / "kit"
    kit_export.export(kit, cfg=cfg)
    params = (kit / "prm_params.h").read_text()
    assert "PRM_DISTRIBUTION_LIMITS" in params
    assert "{PRM_LIT(-100.0), PRM_LIT(-100.0), PRM_LIT(-100.0), PRM_LIT(-100.0)} /* tau_min */" \
        in params
    exe = tmp_path / "main"
    sources = [str(kit / "main.c")] + [str(kit / s) for s in kit_export.LIBRARY_SOURCES]
    build = subprocess.run(["gcc", "-std=c99", "-O1", "-Wall", "-Wextra", "-pedantic", "-Werror",
                            f"-I{kit}", "-o", str(exe), *sources, "-lm"],
                           capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    out = parse_main(run.stdout)
    status, X, _, theta_hat = runtime_closed_loop(Model(cfg), 1.0)
    assert status == Status.OK
    np.testing.assert_allclose(out["X"], X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["theta_hat"], theta_hat, rtol=1e-10, atol=1e-14)
    taus = [[float(v) for v in line.split("tau")[1].split()] for line in run.stdout.splitlines()
            if line.startswith("t ") and " tau " in line]
    assert taus and min(min(t) for t in taus) >= -100.0


def test_lockstep_runs_equal_single_runs(model):
    """simulate_many (the lane kernels, prm_simulate's lockstep path) with the limits
    distribution: each run equals its single run."""
    from prm_sync import simulate, simulate_many

    runs = [dict(duration=0.05, initial_offset=[0.0, 0.0, 0.0], distribution="limits",
                 force_min=-100.0, variant=v) for v in ("smc", "high_gain", "high_frequency")]
    statuses = []
    for many, kw in zip(simulate_many(runs), runs, strict=True):
        single = simulate(model, **kw)
        assert many.status == single.status  # AS-High-Gain's first u is infeasible here
        assert many.stop_step == single.stop_step
        np.testing.assert_allclose(many.tau_a, single.tau_a, rtol=1e-9, atol=1e-9)
        assert many.tau_a.size == 0 or many.tau_a.min() >= -100.0
        statuses.append(int(many.status))
    assert statuses == [Status.OK, Status.ERR_INFEASIBLE, Status.OK]
