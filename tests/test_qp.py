"""The dependency-free QP (prm_sync.qp.solve_qp) of the consistent estimate against clarabel,
an interior-point conic solver: on the identification problems of tests/test_identification.py
(an exact simulator log, and the commanded force of disturbed logs, whose least-squares
estimate is not physical so that constraints are active) and on random well-posed QPs.

The consistent-parameter QP is ill-conditioned (the information matrix spans many decades,
the prior term weighs 1e-9): its minimiser is determined only to about 1e-5 along the
directions the data hardly see, so the solutions are compared where they are determined: the
objective (12 digits), the distance in the objective's own metric (H-norm), the base
parameters in standard errors, and the active constraints with their multipliers.
"""

from pathlib import Path

import numpy as np
import pytest

from prm_sync import Model, simulate
from prm_sync import identification as idn
from prm_sync.qp import solve_qp

clarabel = pytest.importorskip("clarabel")
sparse = pytest.importorskip("scipy.sparse")

EXCITATION = Path(__file__).resolve().parent.parent / "examples" / "excitation.toml"


def reference(H, g, G, h):
    """clarabel on min 0.5 x^T H x + g^T x, G x <= h (G x + s = h, s >= 0), tight tolerances."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        setattr(settings, name, 1e-12)
    settings.max_iter = 400
    Hs = sparse.csc_matrix(np.triu(0.5 * (H + H.T)))
    solver = clarabel.DefaultSolver(Hs, np.asarray(g, float), sparse.csc_matrix(G),
                                    np.asarray(h, float), [clarabel.NonnegativeConeT(len(h))],
                                    settings)
    sol = solver.solve()
    # AlmostSolved: the tolerances at 1e-12 are below what the exact log's QP (information
    # ~1e18) lets clarabel reach; its residuals are then ~1e-12, and the comparisons below
    # judge the solution.
    assert str(sol.status) in ("Solved", "AlmostSolved"), sol.status
    assert sol.r_prim < 1e-10 and sol.r_dual < 1e-10, (sol.r_prim, sol.r_dual)
    return np.array(sol.x), np.array(sol.z), float(sol.obj_val), str(sol.status)


def compare(H, g, G, h, ours):
    x, z, obj_ref, status = reference(H, g, G, h)
    assert ours.converged
    scale = max(1.0, abs(obj_ref))
    # achieved: 1.1e-13 (exact log), 5e-15 and 1.2e-13 (disturbed), 7e-15 to 1.5e-13 (random)
    assert abs(ours.objective - obj_ref) <= 1e-12 * scale, (ours.objective, obj_ref)
    # Ours is a KKT point on its own: stationarity with its multipliers, to rounding.
    assert np.max(np.abs(H @ ours.x + g + G.T @ ours.z)) <= 1e-12 * max(1.0, np.abs(g).max())
    d = ours.x - x
    # achieved: 3.7e-13 (exact log, clarabel almost solved), 2e-16 and 5e-15, <6e-21 (random)
    assert d @ H @ d <= 1e-11 * scale
    assert np.max(G @ ours.x - h) <= 1e-9 and np.all(ours.z >= 0)
    # The active constraints: a multiplier above 1e-9 (the objective is normalised to
    # O(1); `consistent_parameters` counts them so), and those multipliers. Off that set both
    # solvers leave multipliers below 2e-10 (an interior-point method does not zero them).
    active, active_ref = ours.z > 1e-9, z > 1e-9
    np.testing.assert_array_equal(active, active_ref)
    zmax = max(float(np.max(z)), 1e-9)
    # (The dual is ill-conditioned too: clarabel's own small multipliers move by 1e-3 when its
    # tolerance goes from 1e-14 to 1e-12.)
    np.testing.assert_allclose(ours.z[active], z[active], rtol=0, atol=1e-2 * zmax)
    return x, status


@pytest.fixture(scope="module")
def model():
    return Model()


def consistent_qp(model, ls, prior_weight=1e-9):
    """The QP of consistent_parameters, written from its docstring: variables theta / scale,
    objective (P theta - beta)^T I (P theta - beta) / lambda_max + w norm((theta - prior) /
    scale)^2, scaled to 0.5 x^T H x + g^T x."""
    P, info, theta0 = model.base_map.P, ls.information, model.theta
    scale = np.where(np.abs(theta0) > 0, np.abs(theta0), 1.0)
    Ps = P * scale
    lam = float(np.linalg.eigvalsh(Ps.T @ info @ Ps)[-1])
    H = 2 * (Ps.T @ info @ Ps / lam + prior_weight * np.eye(model.n_theta))
    g = -2 * (Ps.T @ info @ ls.beta / lam + prior_weight * theta0 / scale)
    G, h, _ = idn.physical_constraints(model)
    return H, g, G * scale, h, scale


def _exact(model):
    r = simulate(model, duration=0.5)
    return idn.least_squares(model, *_wf(idn.prepare(model, idn.Log.from_result(r))),
                             weights="auto")


def _disturbed(model, seed):
    r = simulate(model, trajectory=EXCITATION, noise=5.0, seed=seed, log_every=1, duration=4.0)
    reg = idn.prepare(model, idn.Log.from_result(r), force="commanded")
    return idn.least_squares(model, *_wf(reg), weights="auto")


def _wf(reg):
    return reg.W, reg.F


@pytest.mark.parametrize("case", ["exact", "disturbed-1000", "disturbed-1001"])
def test_consistent_qp_against_clarabel(model, case):
    ls = _exact(model) if case == "exact" else _disturbed(model, int(case.split("-")[1]))
    if case != "exact":  # the case that needs the constraints
        assert any("not physical" in w for w in ls.warnings)
    H, g, G, h, scale = consistent_qp(model, ls)
    ours = solve_qp(H, g, G, h, tol=1e-14)
    x, status = compare(H, g, G, h, ours)
    cons = idn.consistent_parameters(model, ls)
    np.testing.assert_allclose(cons.theta, ours.x * scale, rtol=1e-12, atol=0)  # the same QP
    # The base parameters: ours at least as close to the least-squares estimate (in its
    # standard errors) as clarabel's; and, where clarabel reaches its tolerance, the two the
    # same to 1e-3 standard errors. (On the exact log, whose standard errors are 1e-9 of the
    # values, clarabel stops "almost solved" some 5e3 standard errors away; ours at 0.)
    P, info = model.base_map.P, ls.information
    d_ref = P @ (x * scale) - ls.beta
    assert cons.distance <= np.sqrt(d_ref @ info @ d_ref) * (1 + 1e-6) + 1e-6
    if status == "Solved":
        db = P @ (x * scale) - cons.beta
        assert np.sqrt(db @ info @ db) < 1e-3  # achieved 1.8e-6 and 2.4e-4
    assert cons.active == int(np.sum(ours.z > 1e-9))  # what identify reports
    if case != "exact":
        assert cons.active > 0


@pytest.mark.parametrize("seed", range(4))
def test_random_strictly_convex_qps_against_clarabel(seed):
    rng = np.random.default_rng(seed)
    n, m = 12, 20
    A = rng.normal(size=(n, n))
    H, g = A @ A.T + 0.1 * np.eye(n), rng.normal(size=n) * 5
    G, h = rng.normal(size=(m, n)), rng.uniform(0.1, 1.0, m)  # x = 0 strictly feasible
    ours = solve_qp(H, g, G, h)
    x, _ = compare(H, g, G, h, ours)
    np.testing.assert_allclose(ours.x, x, rtol=0, atol=1e-8)  # strictly convex: unique


def test_semidefinite_qp_with_bounds_against_clarabel():
    """H of rank 3 in 8 variables, bounded by a box: the minimiser's H-part is unique."""
    rng = np.random.default_rng(11)
    n = 8
    B = rng.normal(size=(3, n))
    H, g = B.T @ B, rng.normal(size=n)
    G = np.vstack([np.eye(n), -np.eye(n), rng.normal(size=(4, n))])
    h = np.concatenate([np.ones(n), np.ones(n), rng.uniform(0.5, 1.0, 4)])
    compare(H, g, G, h, solve_qp(H, g, G, h))
