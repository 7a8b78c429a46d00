"""The independent model checks over the whole reachable workspace, for a second geometry, and
the plant kernel on its own.

tests/test_lagrange.py and tests/test_symbolic.py check the model around the paper's trajectory
(z 0.65-0.85 m, angles within 0.25 rad). The robot reaches much more inside its stroke: here
the states are drawn from z 0.50-1.05 m, |alpha| <= 0.9, |beta| <= 1.4 and kept where every
limb length lies in the stroke and cond(J0^T J0) <= cond_max (conftest.reachable_poses; the
condition estimate reaches ~2e3 there, against 60 near the home pose). The references are
independent of the CasADi model: the SymPy derivation from Lagrange's equations, finite
differences of the inverse kinematics and of the potential, energy conservation, the
skew-symmetry of Mdot - 2C, and numpy's least squares for the minimum-norm forces.

Every tolerance is 10-50x the level achieved on 2026-12-15 (in the comment beside it).
"""

from __future__ import annotations

import casadi as ca
import cffi
import lagrange_reference
import numpy as np
import pytest
from conftest import pose_acceptor, reachable_poses
from reference.handwritten_model import build_model
from reference.numpy_loop import rk4_step

from prm_sync import Model, config
from prm_sync.library import builtin

N_STATES = 200


def num(x):
    return np.array(x, dtype=float)


def rel_err(a, b, floor=1.0):
    """Norm-wise: max |a - b| / max(floor, max |b|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(floor, np.max(np.abs(b))))


@pytest.fixture(scope="module")
def reach():
    """200 reachable states of the built-in robot: poses, velocities, accelerations, thetas."""
    rng = np.random.default_rng(20261215)
    X = reachable_poses(rng, N_STATES)
    return X, rng.normal(size=(N_STATES, 3)), rng.normal(size=(N_STATES, 3)), rng


def test_the_sample_covers_the_reachable_workspace(reach, cfg):
    """The sample spans the box the robot reaches, not the paper's neighbourhood only."""
    X = reach[0]
    assert X[:, 0].min() < 0.55 and X[:, 0].max() > 1.0
    assert np.abs(X[:, 1]).max() > 0.8 and np.abs(X[:, 2]).max() > 1.3
    model = Model(cfg)
    q = model.inverse_kinematics(X)[0]
    lo, hi = cfg.limits.stroke
    assert np.all((q >= lo) & (q <= hi))
    cond = model.actuator_forces(X, np.zeros(3), return_cond=True)[1]
    assert cond.max() > 1e3 and cond.max() <= cfg.limits.cond_max  # far from the home pose's 53


# -- Lagrange -------------------------------------------------------------------------------

def lagrange_errors(sym, ref, X, Xdot, theta) -> dict[str, float]:
    worst = dict.fromkeys(("M", "C Xdot", "N", "T", "V"), 0.0)
    for x, v in zip(X, Xdot):
        M = num(sym["mass_matrix"](x, theta))
        c = num(sym["coriolis"](x, v, theta)) @ v
        N = num(sym["gravity"](x, theta, np.zeros(6))).ravel()
        T, V = (float(o) for o in sym["energy"](x, v, theta))
        worst["M"] = max(worst["M"], rel_err(M, ref.mass_matrix(x, theta), 1e-300))
        worst["C Xdot"] = max(worst["C Xdot"],
                              rel_err(c, ref.coriolis_times_xdot(x, v, theta), 1e-300))
        worst["N"] = max(worst["N"], rel_err(N, ref.gravity(x, theta), 1e-300))
        worst["T"] = max(worst["T"], rel_err(T, ref.kinetic_energy(x, v, theta), 1e-300))
        worst["V"] = max(worst["V"], rel_err(V, ref.potential_energy(x, theta), 1e-300))
    return worst


# achieved 2026-12-15 over the reachable workspace (worst of true and random theta): M 6.2e-16,
# C Xdot 9.6e-15, N 3.5e-16, T 7.2e-16, V 4.7e-16 (built-in robot); second geometry below.
LAGRANGE_TOL = {"M": 1e-14, "C Xdot": 1e-13, "N": 1e-14, "T": 1e-14, "V": 1e-14}


@pytest.mark.parametrize("random_theta", [False, True])
def test_casadi_equals_lagrange_over_the_reachable_workspace(sym, cfg, theta, reach,
                                                             random_theta):
    X, Xdot, _, rng = reach
    th = theta * np.random.default_rng(3).uniform(0.5, 1.5, theta.size) if random_theta \
        else theta
    worst = lagrange_errors(sym, lagrange_reference.build(cfg), X, Xdot, th)
    print("CasADi vs Lagrange over the reachable workspace:", worst)
    assert all(worst[k] <= LAGRANGE_TOL[k] for k in worst), worst


@pytest.fixture(scope="module")
def second():
    """Another geometry (r_a = 0.21, e1 = 0.25; the rest as configured): its configuration,
    CasADi model, SymPy/Lagrange reference and 100 of its reachable states."""
    raw = config.load_dict()
    raw["geometry"].update(r_a=0.21, e1=0.25)
    cfg2 = config.from_dict(raw, "<second geometry>")
    assert cfg2.geometry_hash() != config.load().geometry_hash()
    sym2 = build_model(cfg2)
    rng = np.random.default_rng(77)
    X = reachable_poses(rng, 100, pose_acceptor(sym=sym2, cfg=cfg2))
    return cfg2, sym2, lagrange_reference.build(cfg2), X, rng.normal(size=(100, 3))


def test_a_second_geometry_equals_its_lagrange_reference(second):
    """The model regenerated for another geometry, not only its limb lengths: M, C Xdot, N and
    the energies against the Lagrange reference derived for that geometry."""
    cfg2, sym2, ref2, X, Xdot = second
    th = cfg2.theta() * np.random.default_rng(5).uniform(0.5, 1.5, cfg2.theta().size)
    worst = lagrange_errors(sym2, ref2, X, Xdot, th)
    print("second geometry, CasADi vs Lagrange:", worst)
    # achieved 2026-12-15: M 5.1e-16, C Xdot 3.2e-15, N 2.8e-16, T 6.8e-16, V 4.5e-16
    assert all(worst[k] <= LAGRANGE_TOL[k] for k in worst), worst
    # ... and it is another robot: the built-in model differs there by far more than that
    sym1 = build_model(config.load())
    x = X[0]
    assert rel_err(num(sym1["mass_matrix"](x, th)), ref2.mass_matrix(x, th)) > 1e-3
    # its kinematics: limb lengths from the definition, J0 by finite differences
    g = cfg2.geometry
    kin = {"q": 0.0, "qdot": 0.0}
    for x, v in zip(X[:20], Xdot[:20]):
        q = num(sym2["inverse_kinematics"](x)[0]).ravel()
        kin["q"] = max(kin["q"], rel_err(q, limb_lengths(g, x)))
        h = 1e-5
        fd = (limb_lengths(g, x + h * v) - limb_lengths(g, x - h * v)) / (2 * h)
        kin["qdot"] = max(kin["qdot"], rel_err(num(sym2["jacobian"](x)) @ v, fd))
    print("second geometry, kinematics:", kin)
    assert kin["q"] <= 5e-15 and kin["qdot"] <= 1e-8, kin  # achieved 2.1e-16, 2.9e-10


def limb_lengths(g: config.Geometry, X: np.ndarray) -> np.ndarray:
    """docs/model.md section 2 in numpy: d_i = |p + R a_i - b_i|."""
    z, a, b = X
    ca_, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    R = np.array([[1, 0, 0], [0, ca_, -sa], [0, sa, ca_]]) @ np.array(
        [[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    p = np.array([0.0, -z * np.tan(a), z])
    out = []
    for phi in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        out.append(np.linalg.norm(p + R @ (g.r_a * u) - g.r_b * u))
    return np.array(out)


# -- finite differences, energy, skew-symmetry ---------------------------------------------------

def test_kinematics_by_finite_differences_over_the_reachable_workspace(sym, cfg, theta, reach):
    """J0 Xdot and J0 Xddot + Jdot0 Xdot against central differences of the limb lengths
    (computed in numpy from the definition), N against the gradient of the potential."""
    X, Xdot, Xddot, _ = reach
    g = cfg.geometry
    worst = {"qdot": 0.0, "qddot": 0.0, "grad V": 0.0}
    V = sym["energy"]
    for x, v, acc in zip(X[:60], Xdot[:60], Xddot[:60]):
        def q(t, x=x, v=v, acc=acc):
            return limb_lengths(g, x + v * t + 0.5 * acc * t * t)

        h = 1e-5
        J0 = num(sym["jacobian"](x))
        worst["qdot"] = max(worst["qdot"], rel_err(J0 @ v, (q(h) - q(-h)) / (2 * h)))
        h = 1e-4
        qddot = J0 @ acc + num(sym["jacobian_dot_times_xdot"](x, v)).ravel()
        worst["qddot"] = max(worst["qddot"], rel_err(qddot, (q(h) - 2 * q(0) + q(-h)) / h**2))
        h = 1e-6
        grad = [(float(V(x + h * e, np.zeros(3), theta)[1])
                 - float(V(x - h * e, np.zeros(3), theta)[1])) / (2 * h) for e in np.eye(3)]
        worst["grad V"] = max(worst["grad V"],
                              rel_err(num(sym["gravity"](x, theta, np.zeros(6))).ravel(), grad))
    print("finite differences over the reachable workspace:", worst)
    # achieved 2026-12-15: qdot 2.6e-10, qddot 2.3e-7, grad V 1.8e-10 (truncation and rounding)
    assert worst["qdot"] <= 1e-8 and worst["qddot"] <= 5e-6 and worst["grad V"] <= 5e-9, worst


def test_mdot_minus_2c_is_skew_over_the_reachable_workspace(sym, theta, reach):
    X, Xdot, _, _ = reach
    Mdot = ca.reshape(ca.jtimes(ca.vec(sym.M), sym.X, sym.Xdot), 3, 3)
    f = ca.Function("skew", [sym.X, sym.Xdot, sym.theta], [Mdot - 2 * sym.C, Mdot])
    worst = 0.0
    for x, v in zip(X, Xdot):
        A, Md = (num(o) for o in f(x, v, theta))
        worst = max(worst, np.max(np.abs(A + A.T)) / max(1.0, np.max(np.abs(Md))))
    print("Mdot - 2C skew over the reachable workspace:", worst)
    assert worst <= 3e-14, worst  # achieved 1.4e-15


def test_power_balance_over_the_reachable_workspace(sym, theta, reach):
    """Energy, instantaneously: along the forward dynamics d(T + V)/dt = Xdot . F_X, with T and
    V from the bodies (energy Function) differentiated exactly (AD)."""
    X, Xdot, Xddot, _ = reach
    T, V = sym["energy"](sym.X, sym.Xdot, sym.theta)
    Xddot_s = ca.SX.sym("Xddot", 3)
    E = T + V
    dE = ca.jtimes(E, ca.vertcat(sym.X, sym.Xdot), ca.vertcat(sym.Xdot, Xddot_s))
    power = ca.Function("dE", [sym.X, sym.Xdot, Xddot_s, sym.theta], [dE])
    worst = 0.0
    for x, v, f in zip(X, Xdot, 100 * Xddot):
        acc = num(sym["forward_dynamics"](x, v, f, theta, np.zeros(6))).ravel()
        worst = max(worst, abs(float(power(x, v, acc, theta)) - v @ f) / max(1.0, abs(v @ f)))
    print("power balance over the reachable workspace:", worst)
    assert worst <= 1e-13, worst  # achieved 1.1e-14


def _energy_drift(sym, theta, X0, V0, duration=0.1, dt=1e-4):
    """RK4 with F_X = -K (X - X0), a conservative spring centred at the start: the largest
    change of the energy T + V + spring, relative to |E| at the start and to the largest
    kinetic energy of the run."""
    K = np.array([3000.0, 300.0, 30.0])
    s = ca.SX.sym("s", 6)
    n = int(round(duration / dt))
    step = rk4_step(lambda X, V: sym["forward_dynamics"](X, V, -K * (X - X0), theta,
                                                          ca.DM.zeros(6)), s[:3], s[3:], dt)
    traj = num(ca.Function("rk4", [s], [ca.vertcat(*step)]).mapaccum(n)(np.r_[X0, V0]))
    traj = np.hstack([np.r_[X0, V0][:, None], traj])
    energy = sym["energy"]
    T = np.array([float(energy(traj[:3, k], traj[3:, k], theta)[0]) for k in range(0, n + 1, 10)])
    V = np.array([float(energy(traj[:3, k], traj[3:, k], theta)[1]) for k in range(0, n + 1, 10)])
    spring = [0.5 * np.sum(K * (traj[:3, k] - X0) ** 2) for k in range(0, n + 1, 10)]
    E = T + V + np.array(spring)
    drift = np.max(np.abs(E - E[0]))
    return drift / abs(E[0]), drift / T.max()


def test_energy_is_conserved_from_the_edges_of_the_workspace(sym, theta, reach, cfg):
    """0.1-s RK4 runs, held by a conservative spring, from the three reachable states with the
    lowest, the highest and the most tilted pose."""
    X = reach[0]
    starts = [X[np.argmin(X[:, 0])], X[np.argmax(X[:, 0])],
              X[np.argmax(np.abs(X[:, 1]) + np.abs(X[:, 2]))]]
    accept = pose_acceptor()
    for x0 in starts:
        of_E, of_T = _energy_drift(sym, theta, x0, np.array([0.2, -0.5, 0.5]))
        print("energy drift from", x0, ": of E0", of_E, "of max T", of_T)
        # achieved 2026-12-15: at most 4.1e-15 of E0 and 1.3e-13 of the largest T
        assert of_E <= 1e-13 and of_T <= 2e-12, (x0, of_E, of_T)
        assert accept(x0)


# -- the minimum-norm forces, M positive definite ------------------------------------------------

def test_minimum_norm_forces_over_the_reachable_workspace(sym, reach):
    X, _, F, _ = reach
    worst = {"J0^T tau - F": 0.0, "tau vs lstsq": 0.0}
    for x, f in zip(X, 100 * F):
        tau, cond = (num(o).ravel() for o in sym["actuator_forces"](x, f))
        J0 = num(sym["jacobian"](x))
        worst["J0^T tau - F"] = max(worst["J0^T tau - F"], rel_err(J0.T @ tau, f, 1e-300))
        ref = np.linalg.lstsq(J0.T, f, rcond=None)[0]
        worst["tau vs lstsq"] = max(worst["tau vs lstsq"], rel_err(tau, ref, 1e-300))
        assert cond[0] >= np.linalg.cond(J0.T @ J0) * (1 - 1e-12)  # an upper bound
    print("minimum-norm forces over the reachable workspace:", worst)
    # achieved 2026-12-15: 5.5e-14 and 8.9e-15 (cond(J0^T J0) up to 2e3 here)
    assert worst["J0^T tau - F"] <= 1e-12 and worst["tau vs lstsq"] <= 1e-13, worst


def test_mass_matrix_is_positive_definite_over_the_reachable_workspace(sym, theta, reach):
    smallest = min(np.linalg.eigvalsh(num(sym["mass_matrix"](x, theta))).min()
                   for x in reach[0])
    print("smallest eigenvalue of M over the reachable workspace:", smallest)
    # a regression pin: 0.1712 kg m^2 over this sample (2026-12-15), 0.19 near the home pose
    assert smallest == pytest.approx(0.1712, rel=0.01)


# -- the plant kernel on its own -----------------------------------------------------------------

PLANT_CDEF = """
void prm_k_plant_acceleration(const double *X, const double *Xdot, const double *tau_a,
                              const double *tau_d, const double *theta, double *Xddot);
"""


@pytest.fixture(scope="module")
def plant_kernel():
    """prm_k_plant_acceleration of the compiled extension (the kernel prm_simulate's RK4
    calls), through an ABI-mode binding of the already loaded library."""
    import prm_sync._prm as ext

    assert builtin().lib is ext.lib
    ffi = cffi.FFI()
    ffi.cdef(PLANT_CDEF)
    lib = ffi.dlopen(ext.__file__)

    def plant(X, Xdot, tau_a, tau_d, theta):
        out = ffi.new("double[3]")
        args = [ffi.new("double[]", [float(v) for v in np.ravel(a)])
                for a in (X, Xdot, tau_a, tau_d, theta)]
        lib.prm_k_plant_acceleration(*args, out)
        return np.array(list(out))

    return plant


def test_the_plant_kernel_against_the_lagrange_dynamics(plant_kernel, sym, cfg, theta, reach):
    """Xddot = M^-1 (J0^T tau_a - tau_d - C Xdot - N) with M, C Xdot and N of the Lagrange
    reference (and J0 of the model, checked above by finite differences), for random theta,
    actuator forces and disturbances over the reachable workspace."""
    X, Xdot, _, _ = reach
    ref = lagrange_reference.build(cfg)
    rng = np.random.default_rng(9)
    worst = 0.0
    for k, (x, v) in enumerate(zip(X, Xdot)):
        th = theta * rng.uniform(0.5, 1.5, theta.size) if k % 2 else theta
        tau_a, tau_d = 200 * rng.normal(size=4), 5 * rng.uniform(-1, 1, 3)
        got = plant_kernel(x, v, tau_a, tau_d, th)
        J0 = num(sym["jacobian"](x))
        rhs = J0.T @ tau_a - tau_d - ref.coriolis_times_xdot(x, v, th) - ref.gravity(x, th)
        want = np.linalg.solve(ref.mass_matrix(x, th), rhs)
        worst = max(worst, rel_err(got, want))
    print("plant kernel vs Lagrange:", worst)
    assert worst <= 3e-14, worst  # achieved 1.2e-15
