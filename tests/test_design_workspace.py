"""prm_sync.design against references written here from the equations, not from the code:

- the workspace volume of the 2RPU-2SPR and of the 3-RPS against a brute-force sampling in
  numpy of their limbs' inverse kinematics (docs/model.md section 2; examples/robots/3rps.toml),
  within the stated sampling errors;
- the Type II measure against the SVD of a finite-difference Jacobian of those limb lengths,
  scaled as docs/design.md states; zero at a singular pose found by bisection on det(J) and
  positive inside; the constraint measure against the 3-RPS's constraint forces in numpy;
- the largest axis forces against an independent LP (clarabel) and the zonotope's facets;
- ``prm-sync workspace``'s files and its ``error:`` exit 2, and limits.singularity_min's guard
  in the C (prm_actuator_forces, prm_batch_workspace).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from example_robots import robot

from prm_sync import Controller, Model, Status, config, simulate
from prm_sync.cli import main
from prm_sync.config import ConfigError
from prm_sync.design import force_capability, singularity, workspace
from prm_sync.errors import ModelError

#: The characteristic lengths L of docs/design.md (the platform joints' radius), written here
#: from the geometry: the 2RPU-2SPR's r_a (docs/model.md), the 3-RPS's platform radius.
L_PAPER, L_RPS = 0.2, 0.15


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


def paper_lengths(X: np.ndarray) -> np.ndarray:
    """2RPU-2SPR: p = [0, -z tan(alpha), z], R = Rx(alpha) Ry(beta) (docs/model.md)."""
    z, al, be = X.T
    p = np.column_stack([0 * z, -z * np.tan(al), z])
    R = _rot("x", al) @ _rot("y", be)
    return _lengths(p, R, 0.339, 0.2, [0.0, np.pi / 2, np.pi, 3 * np.pi / 2])


def paper_inside(X: np.ndarray) -> np.ndarray:
    """Strokes [0.5, 1.1] and abs(alpha) < alpha_max = 1.4."""
    d = paper_lengths(X)
    return np.all((d >= 0.5) & (d <= 1.1), axis=1) & (np.abs(X[:, 1]) < 1.4)


def rps_pose(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """3-RPS of examples/robots/3rps.toml: its closed-form parasitic motion (p, R)."""
    z, al, be = X.T
    r_a = L_RPS
    ga = np.arctan2(-np.sin(al) * np.sin(be), np.cos(al) + np.cos(be))
    x = r_a / 2 * (np.sin(al) * np.sin(be) * np.sin(ga) + (np.cos(be) - np.cos(al)) * np.cos(ga))
    y = r_a * np.sin(ga) * np.cos(be)
    return np.column_stack([x, y, z]), _rot("x", al) @ _rot("y", be) @ _rot("z", ga)


RPS_PHI = list(np.radians([0.0, 120.0, 240.0]))


def rps_lengths(X: np.ndarray) -> np.ndarray:
    p, R = rps_pose(X)
    return _lengths(p, R, 0.3, L_RPS, RPS_PHI)


def rps_inside(X: np.ndarray) -> np.ndarray:
    """Strokes [0.4, 1.0]."""
    d = rps_lengths(X)
    return np.all((d >= 0.4) & (d <= 1.0), axis=1)


def fd_jacobian(lengths: object, X: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d(lengths)/dX by central differences, one (n_q, n_x) matrix per row of X."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    cols = [(lengths(X + h * e) - lengths(X - h * e)) / (2 * h)  # type: ignore[operator]
            for e in np.eye(X.shape[1])]
    return np.stack(cols, axis=-1)


def scaled_sv(J: np.ndarray, L: float) -> np.ndarray:
    """Singular values of J diag(1, 1/L, 1/L): [z, alpha, beta], prismatic actuators."""
    return np.linalg.svd(J @ np.diag([1.0, 1.0 / L, 1.0 / L]), compute_uv=False)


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
    # ranges wider than the description's box (lifted), so that the strokes cut them, and
    # no conditioning bound: the strokes alone (a few poses near the Type II surface have
    # cond(J0^T J0) above the description's 1e8; test_progress_and_bounds checks it)
    lo, hi = np.array([0.05, -1.0, -1.0]), np.array([1.1, 1.0, 1.0])
    m.c_model.limits.cond_max = np.inf
    try:
        w = workspace(m, samples=20000, seed=2, box=False,
                      ranges={c: (a, b) for c, a, b in zip(m.task_coordinates, lo, hi)})
    finally:
        m.c_model.limits.cond_max = m.config.limits.cond_max
    assert m.workspace is not None and m.workspace[1][0] == 0.7  # the box restored
    assert ("workspace box", "lifted") in w.table()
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


# -- singularity measures -----------------------------------------------------------------------

@pytest.mark.parametrize("name,lengths,L", [("2rpu_2spr", paper_lengths, L_PAPER),
                                            ("3rps", rps_lengths, L_RPS)])
def test_type2_measure_matches_fd_svd_and_is_positive_inside(name, lengths, L) -> None:
    """measure[0] = sigma_min and measure[1] = sigma_min / sigma_max of the scaled inverse
    Jacobian (docs/design.md), here of central differences of the numpy limb lengths."""
    _, m, _ = robot(name)
    w = workspace(m, samples=1500, seed=4)
    X = w.X[w.inside][:150]
    assert len(X) > 50
    sv = np.array([scaled_sv(J, L) for J in fd_jacobian(lengths, X)])
    assert np.allclose(w.measure[w.inside][:150, 0], sv[:, -1], rtol=1e-6, atol=1e-8)
    assert np.allclose(w.measure[w.inside][:150, 1], sv[:, -1] / sv[:, 0], rtol=1e-6,
                       atol=1e-8)
    # positive inside the workspace (the strokes keep the robot off its Type II surfaces)
    assert np.min(w.measure[w.inside, 0]) > 1e-3


def test_type2_measure_zero_at_constructed_singular_poses() -> None:
    """The 3-RPS: det of the numpy Jacobian changes sign along alpha (z = 0.3 m, beta = 0.3):
    bisection finds the singular pose, where the kernel's measure vanishes. The 2RPU-2SPR:
    with the platform in the base plane (z = 0, no tilt) every limb is horizontal, so no
    limb length changes with z to first order: J0's z column is zero."""
    _, m, _ = robot("3rps")

    def det(alpha: float) -> float:
        return float(np.linalg.det(fd_jacobian(rps_lengths, [0.3, alpha, 0.3])[0]))

    lo, hi = 1.0, 1.25
    assert det(lo) * det(hi) < 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if det(lo) * det(mid) > 0 else (lo, mid)
    root = [0.3, 0.5 * (lo + hi), 0.3]
    measure = singularity(m, root)
    assert measure[0] < 1e-6 and measure[1] < 1e-6
    # a step away it is positive, and grows like the distance (a simple zero)
    away = [singularity(m, [0.3, root[1] - d, 0.3])[0] for d in (1e-3, 2e-3)]
    assert away[0] > 1e3 * measure[0] and away[1] == pytest.approx(2 * away[0], rel=0.05)

    paper = Model()
    assert np.abs(fd_jacobian(paper_lengths, [0.0, 0.0, 0.0])[0][:, 0]).max() < 1e-9
    assert singularity(paper, [0.0, 0.0, 0.0])[0] == pytest.approx(0.0, abs=1e-12)
    assert singularity(paper, [0.75, 0.0, 0.0])[0] > 1.0


def test_constraint_measure_matches_numpy_wrenches() -> None:
    """The 3-RPS: each limb resists a force along its base revolute axis t_i through its
    spherical joint c_i = p + R a_i; rows [t_i, ((c_i - p) x t_i) / L] of unit norm, rank 3:
    the measure is their third singular value."""
    _, m, _ = robot("3rps")
    X = np.random.default_rng(5).uniform([0.5, -0.3, -0.3], [0.7, 0.3, 0.3], (40, 3))
    _, R = rps_pose(X)
    ref = []
    for k in range(len(X)):
        rows = []
        for phi in RPS_PHI:
            t = np.array([-np.sin(phi), np.cos(phi), 0.0])  # base_axis angle phi + 90 deg
            a = R[k] @ (L_RPS * np.array([np.cos(phi), np.sin(phi), 0.0]))
            row = np.concatenate([t, np.cross(a, t) / L_RPS])
            rows.append(row / np.linalg.norm(row))
        ref.append(np.linalg.svd(np.array(rows), compute_uv=False)[2])
    assert np.allclose(singularity(m, X)[:, 2], ref, rtol=1e-9, atol=1e-12)


# -- force capability ---------------------------------------------------------------------------

def _clarabel_axis_max(J0: np.ndarray, fm: np.ndarray, k: int) -> float:
    """max t: J0^T tau = t e_k, |tau_i| <= fm_i, by clarabel (an interior-point LP)."""
    clarabel = pytest.importorskip("clarabel", reason="clarabel: the independent LP")
    sparse = pytest.importorskip("scipy.sparse", reason="scipy: clarabel's sparse input")
    n_q, n_x = J0.shape
    e = np.eye(n_x)[k]
    A = np.block([[J0.T, -e[:, None]], [np.eye(n_q), np.zeros((n_q, 1))],
                  [-np.eye(n_q), np.zeros((n_q, 1))]])
    b = np.concatenate([np.zeros(n_x), fm, fm])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        setattr(settings, name, 1e-11)
    q = np.zeros(n_q + 1)
    q[-1] = -1.0
    sol = clarabel.DefaultSolver(sparse.csc_matrix((n_q + 1, n_q + 1)), q,
                                 sparse.csc_matrix(A), b,
                                 [clarabel.ZeroConeT(n_x), clarabel.NonnegativeConeT(2 * n_q)],
                                 settings).solve()
    assert str(sol.status) in ("Solved", "AlmostSolved"), sol.status
    return float(sol.x[-1])


@pytest.mark.parametrize("name", ["2rpu_2spr", "3rps"])
def test_axis_forces_equal_an_independent_lp(name: str) -> None:
    pytest.importorskip("scipy", reason="the design extra (scipy) computes the capability")
    _, m, _ = robot(name)
    w = workspace(m, samples=400, seed=6)
    fm = np.array([900.0, 1200.0, 1000.0, 800.0][:m.n_q])
    for X in w.X[w.inside][:6]:
        fc = force_capability(m, X, force_max=fm)
        J0 = m.jacobian(X)
        for k in range(m.n_x):
            assert fc.axis_max[k] == pytest.approx(_clarabel_axis_max(J0, fm, k), rel=1e-7)


# -- the C guard: limits.singularity_min ----------------------------------------------------------

def test_singularity_min_guard_refuses_a_near_singular_pose() -> None:
    _, m, _ = robot("3rps")
    near = np.array([0.3, 1.12, 0.3])  # near the 3-RPS's singular pose above (alpha ~ 1.15)
    regular = np.array([0.6, 0.1, -0.1])
    sv_near = scaled_sv(fd_jacobian(rps_lengths, near)[0], L_RPS)
    assert 1e-3 < sv_near[-1] < 0.05  # near-singular, yet cond(J0^T J0) far below cond_max
    assert (sv_near[0] / sv_near[-1]) ** 2 < 1e-3 * m.config.limits.cond_max
    lim = m.c_model.limits
    lo, hi, smin = list(lim.X_min), list(lim.X_max), list(lim.stroke_min)
    # a box and strokes that admit the pose (its limbs are shorter than the 0.4 m stroke)
    lim.X_min, lim.X_max, lim.stroke_min = [0.05, -1.4, -1.4], [1.1, 1.4, 1.4], [0.1] * 3
    try:
        assert np.all(np.isfinite(m.actuator_forces(near, [1.0, 0.0, 0.0])))  # no bound: 0
        lim.singularity_min = 0.05
        with pytest.raises(ModelError, match="ILL_CONDITIONED") as exc:
            m.actuator_forces(near, [1.0, 0.0, 0.0])
        assert exc.value.status == Status.ERR_ILL_CONDITIONED
        assert np.all(np.isfinite(m.actuator_forces(regular, [1.0, 0.0, 0.0])))
        # the batch workspace call applies the same guard
        wmap = workspace(m, ranges={"z": (0.29, 0.31), "alpha": (1.11, 1.13),
                                    "beta": (0.29, 0.31)}, grid=2)
        assert set(wmap.status.tolist()) == {int(Status.ERR_ILL_CONDITIONED)}
        lim.singularity_min = 0.0
        assert set(workspace(m, ranges=wmap_ranges(wmap), grid=2).status.tolist()) == {0}
    finally:
        lim.singularity_min = 0.0
        lim.X_min, lim.X_max, lim.stroke_min = lo, hi, smin


def test_singularity_min_guard_in_the_controller_and_the_closed_loop() -> None:
    """The controller's step and prm_simulate (its lanes) apply the same guard at the
    measured pose: a bound above the 3-RPS's measures everywhere (type2 <= 1.19 in its box)
    stops the run at period 0, and the message names the measure."""
    _, m, _ = robot("3rps")
    X = [0.6, 0.0, 0.0]
    home = [X, [0.0] * 3, X, [0.0] * 3, [0.0] * 3]
    tau0 = Controller(m).step(*home)
    assert simulate(m, duration=0.005).ok
    m.c_model.limits.singularity_min = 10.0
    try:
        with pytest.raises(ModelError) as exc:
            Controller(m).step(*home)
        assert exc.value.status == Status.ERR_ILL_CONDITIONED
        assert "type2 = 1.188" in str(exc.value) and "singularity_min = 10" in str(exc.value)
        run = simulate(m, duration=0.005)
        assert run.status == Status.ERR_ILL_CONDITIONED and "singularity_min = 10" in run.reason
    finally:
        m.c_model.limits.singularity_min = 0.0
    assert np.array_equal(Controller(m).step(*home), tau0)  # the bound off: as before


def wmap_ranges(wmap) -> dict[str, tuple[float, float]]:
    return {a: (float(lo), float(hi)) for a, (lo, hi) in zip(wmap.axes, wmap.ranges)}


def test_singularity_min_from_the_configuration(tmp_path: Path) -> None:
    text = (Path(config.__file__).with_name("robot.toml")).read_text()
    line = re.search(r"^singularity_min = 0\.0\b.*$", text, re.M)
    assert line is not None  # robot.toml writes the default
    good = tmp_path / "good.toml"
    good.write_text(text.replace(line.group(0), "singularity_min = 0.25"))
    assert Model(config.load(good)).c_model.limits.singularity_min == 0.25
    assert Model().c_model.limits.singularity_min == 0.0  # the default: no bound
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(line.group(0), "singularity_min = -0.1"))
    with pytest.raises(ConfigError, match=r"limits.singularity_min\] = -0.1"):
        config.load(bad)


# -- prm-sync workspace ---------------------------------------------------------------------------

def test_cli_writes_figures_and_table(tmp_path: Path, capsys) -> None:
    out = tmp_path / "ws"
    assert main(["workspace", "--axes", "alpha", "beta", "--grid", "12", "10",
                 "--fix", "z=0.75", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["slice.png", "view3d.png",
                                                     "workspace.csv", "workspace.md",
                                                     "workspace.npz"]
    for png in ("slice.png", "view3d.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "workspace.md").read_text()
    assert "| sampling | grid 12x10 |" in md and "| fixed | z = 0.75 |" in md
    printed = capsys.readouterr()
    # the table on stdout, alone; the progress on stderr (prm_sync.reporting), none with -q
    assert printed.out == md and "workspace: 120 of 120 poses\n" in printed.err
    assert main(["workspace", "--axes", "alpha", "beta", "--grid", "12", "10",
                 "--fix", "z=0.75", "-q", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert printed.out == md and printed.err == ""
    rows = (out / "workspace.csv").read_text().splitlines()
    assert len(rows) == 1 + 120 and rows[0].startswith("z,alpha,beta,status,inside,cond")
    data = np.load(out / "workspace.npz")
    # the table's volume is the grid's: the fraction inside times the box, in rad^2
    box = 2 * 1.4 * 2 * 1.4
    assert f"| volume | {box * data['inside'].mean():.6g} +- " in md


@pytest.mark.parametrize("args,needle", [
    (["--axes", "gamma"], "'gamma' is not a task coordinate"),
    (["--range", "z=1.0:0.5"], "z = [1.0, 0.5]: expected finite lower < upper"),
    (["--samples", "0"], "--samples: expected an integer in [1, 10000000], got 0"),
    (["--grid", "400", "400", "400"], "grid: 400x400x400 = 64000000 poses, more than"),
    (["--grid", "3", "4"], "grid: expected 3 counts"),
    (["--fix", "z"], "expected NAME=VALUE"),
    (["--singularity-min", "nan"], "expected a finite number"),
])
def test_cli_bad_input_is_named(tmp_path: Path, args: list[str], needle: str) -> None:
    res = subprocess.run([sys.executable, "-m", "prm_sync", "workspace", *args, "--out",
                          str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "error: " in res.stderr and needle in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "o" / "workspace.md").exists()
