"""prm_sync.design: the workspace volume of the 2RPU-2SPR and of the 3-RPS against an
independent brute-force sampling written in numpy from their equations (docs/model.md
section 2; examples/robots/3rps.toml), and the force capability against an independent
vertex enumeration (the zonotope's facets and its support function)."""

from __future__ import annotations

import numpy as np
import pytest
from example_robots import robot

from prm_sync import Model
from prm_sync.design import force_capability, workspace
from prm_sync.errors import ModelError


def _rot(axis: str, a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    m = {"x": [[o, z, z], [z, c, -s], [z, s, c]], "y": [[c, z, s], [z, o, z], [-s, z, c]],
         "z": [[c, -s, z], [s, c, z], [z, z, o]]}[axis]
    return np.moveaxis(np.array(m), [0, 1], [-2, -1])


def _lengths(p: np.ndarray, R: np.ndarray, r_b: float, r_a: float, phis: list[float]
             ) -> np.ndarray:
    d = []
    for phi in phis:
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        d.append(np.linalg.norm(p + R @ (r_a * u) - r_b * u, axis=1))
    return np.column_stack(d)


def paper_inside(X: np.ndarray) -> np.ndarray:
    """2RPU-2SPR: p = [0, -z tan(alpha), z], R = Rx(alpha) Ry(beta), strokes [0.5, 1.1]."""
    z, al, be = X.T
    p = np.column_stack([0 * z, -z * np.tan(al), z])
    R = _rot("x", al) @ _rot("y", be)
    d = _lengths(p, R, 0.339, 0.2, [0.0, np.pi / 2, np.pi, 3 * np.pi / 2])
    return np.all((d >= 0.5) & (d <= 1.1), axis=1) & (np.abs(al) < 1.4)


def rps_inside(X: np.ndarray) -> np.ndarray:
    """3-RPS of examples/robots/3rps.toml: its closed-form parasitic motion, strokes
    [0.4, 1.0]."""
    z, al, be = X.T
    r_a = 0.15
    ga = np.arctan2(-np.sin(al) * np.sin(be), np.cos(al) + np.cos(be))
    x = r_a / 2 * (np.sin(al) * np.sin(be) * np.sin(ga) + (np.cos(be) - np.cos(al)) * np.cos(ga))
    y = r_a * np.sin(ga) * np.cos(be)
    R = _rot("x", al) @ _rot("y", be) @ _rot("z", ga)
    d = _lengths(np.column_stack([x, y, z]), R, 0.3, r_a, list(np.radians([0, 120, 240])))
    return np.all((d >= 0.4) & (d <= 1.0), axis=1)


def brute_volume(inside: object, lo: np.ndarray, hi: np.ndarray, n: int, seed: int
                 ) -> tuple[float, float]:
    X = lo + np.random.default_rng(seed).random((n, len(lo))) * (hi - lo)
    p = float(np.mean(inside(X)))  # type: ignore[operator]
    box = float(np.prod(hi - lo))
    return box * p, box * np.sqrt(p * (1 - p) / n)


def test_paper_volume_matches_brute_force() -> None:
    m = Model()
    w = workspace(m, samples=20000, seed=1)
    # the same poses: the C decides as the equations do (the cond bound 1e8 is not active)
    assert np.array_equal(w.inside, paper_inside(w.X))
    lo, hi = w.ranges[:, 0], w.ranges[:, 1]
    v_ref, e_ref = brute_volume(paper_inside, lo, hi, 400_000, seed=7)
    assert 0.05 < w.fraction < 0.95  # the strokes cut the box: not a trivial count
    assert abs(w.volume - v_ref) <= 4 * np.hypot(w.volume_error, e_ref)
    # the grid's estimate and its boundary error bound
    g = workspace(m, grid=24)
    assert abs(g.volume - v_ref) <= g.volume_error + 4 * e_ref


def test_rps_volume_matches_brute_force() -> None:
    _, m, _ = robot("3rps")
    # a box wider than the description's, so that the strokes cut it
    lo, hi = np.array([0.05, -1.0, -1.0]), np.array([1.1, 1.0, 1.0])
    m.c_model.limits.X_min = list(lo)
    m.c_model.limits.X_max = list(hi)
    try:
        w = workspace(m, samples=20000, seed=2)
    finally:
        box = Model(m.config, library=m.library).workspace
        assert box is not None
        m.c_model.limits.X_min, m.c_model.limits.X_max = list(box[0]), list(box[1])
    assert np.array_equal(w.inside, rps_inside(w.X))
    assert 0.05 < w.fraction < 0.95
    v_ref, e_ref = brute_volume(rps_inside, lo, hi, 400_000, seed=8)
    assert abs(w.volume - v_ref) <= 4 * np.hypot(w.volume_error, e_ref)


def test_slices_fixed_and_errors() -> None:
    m = Model()
    w = workspace(m, ["alpha", "beta"], grid=(9, 7), fixed={"z": 0.75})
    assert w.shape == (9, 7) and np.all(w.X[:, 0] == 0.75)
    assert w.volume_unit == "rad^2"
    with pytest.raises(ModelError, match="'gamma' is not a task coordinate"):
        workspace(m, ["gamma"])
    with pytest.raises(ModelError, match="fixed: 'alpha' is mapped"):
        workspace(m, ["alpha"], fixed={"alpha": 0.0})
    with pytest.raises(ModelError, match="ranges: z"):
        workspace(m, ranges={"z": (1.0, 0.5)})
    with pytest.raises(ModelError, match="grid: expected 2 counts"):
        workspace(m, ["alpha", "beta"], grid=(3,))


def test_progress_and_bounds() -> None:
    m = Model()
    calls: list[tuple[int, int]] = []
    w = workspace(m, samples=5000, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (5000, 5000) and len(calls) == 2  # two batches of CHUNK = 4096
    tight = workspace(m, samples=5000, cond_max=50.0, singularity_min=0.5)
    assert tight.inside.sum() < w.inside.sum()
    cond_ok = w.cond <= 50.0
    type2_ok = w.measure[:, 0] >= 0.5
    assert np.array_equal(tight.inside, w.inside & cond_ok & type2_ok)


def _support(G: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Support function of the zonotope sum_i [-1, 1] g_i along the rows of d."""
    return np.abs(d @ G.T).sum(axis=1)


@pytest.mark.parametrize("X", [[0.75, 0.0, 0.0], [0.8, 0.3, -0.2], [0.6, -0.4, 0.5]])
def test_force_capability_against_vertex_enumeration(X: list[float]) -> None:
    pytest.importorskip("scipy", reason="the design extra (scipy) computes the capability")
    from scipy.spatial import ConvexHull

    m = Model()
    fm = np.array([900.0, 1200.0, 1000.0, 800.0])
    fc = force_capability(m, X, force_max=fm)
    J0 = m.jacobian(X)
    G = fm[:, None] * J0
    # independent: every sign pattern, its hull, and the axis ray's exit through the facets
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T
    hull = ConvexHull(signs @ G)
    for k in range(3):
        e = np.eye(3)[k]
        nrm, off = hull.equations[:, :3], hull.equations[:, 3]
        den = nrm @ e
        t_ref = np.min(-off[den > 1e-12] / den[den > 1e-12])
        assert fc.axis_max[k] == pytest.approx(t_ref, rel=1e-7)
        # the LP's efforts are within the limits and give the pure axis force
        tau = fc.axis_efforts[k]
        assert np.all(np.abs(tau) <= fm * (1 + 1e-9))
        assert np.allclose(J0.T @ tau, fc.axis_max[k] * e, atol=1e-6 * fm.max())
    # the vertices: the support function of the zonotope along random directions
    d = np.random.default_rng(3).normal(size=(200, 3))
    assert np.allclose((d @ fc.vertices.T).max(axis=1), _support(G, d), rtol=1e-9)
    # the transmission index is the scaled J0's inverse condition number
    L = 0.2
    sv = np.linalg.svd(J0 @ np.diag([1.0, 1 / L, 1 / L]), compute_uv=False)
    assert fc.transmission == pytest.approx(sv[-1] / sv[0], rel=1e-9)


def test_force_capability_square_closed_form() -> None:
    """A non-redundant robot: tau = t J0^-T e_k, so t = min_i f_i / |(J0^-T e_k)_i|."""
    pytest.importorskip("scipy", reason="the design extra (scipy) computes the capability")
    _, m, _ = robot("3rps")
    X = [0.6, 0.1, -0.05]
    fc = force_capability(m, X, force_max=500.0)
    Jinv_t = np.linalg.inv(m.jacobian(X).T)
    for k in range(3):
        col = Jinv_t[:, k]
        assert fc.axis_max[k] == pytest.approx(np.min(500.0 / np.abs(col)), rel=1e-8)
    with pytest.raises(ModelError, match="force_max"):
        force_capability(m, X, force_max=-1.0)
