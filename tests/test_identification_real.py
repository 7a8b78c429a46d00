"""Identification of a robot with real actuators (issue 28): the geared 3-RPS of
examples/robots/3rps_geared.toml (88 standard parameters: seven ten-parameter bodies, per limb
a geared actuator's rotor inertia, viscous, Coulomb and constant friction, and the passive
joints' damping; 43 base parameters).

References independent of the code under test: the configured parameters mapped by the
generated base map (`Model.base_parameters`); the pseudo-inertias' eigenvalues by numpy's
eigvalsh of `theta_layout.pseudo_inertia`, the signs of the friction coefficients read here
from the parameter names; the designed trajectory's velocity reversals from the Fourier series
evaluated here.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from example_robots import robot
from identification_checks import worst_identifiable

from prm_sync import identification as idn
from prm_sync import simulate, theta_layout

ROOT = Path(__file__).resolve().parent.parent
#: The friction, actuator and damping parameters, by their names' prefixes.
ACTUATOR = ("Ia_", "Fv_", "Fc_", "Fo_", "Db_", "Dp_")
NON_NEGATIVE = ("Ia_", "Fv_", "Fc_", "Db_", "Dp_")


def cli(*argv):
    p = subprocess.run([sys.executable, "-m", "prm_sync", *map(str, argv)], capture_output=True,
                       text=True, cwd=ROOT, env=os.environ.copy(), timeout=600)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture(scope="module")
def geared():
    cfg, model, _ = robot("3rps_geared")
    assert model.n_theta == 88 and model.n_base == 43
    return cfg, model


@pytest.fixture(scope="module")
def design(geared, tmp_path_factory):
    """A small design (3 harmonics of 0.125 Hz, seconds) written as a trajectory file. Slow:
    the measured log's filter then cuts off at 12 Hz, and the samples about its velocity
    reversals (3 / 12 s each side) leave most of it."""
    from prm_sync.codegen import excitation

    cfg, _ = geared
    tr = excitation.design(cfg, harmonics=3, samples=40, max_iter=40, period=8.0)
    path = tmp_path_factory.mktemp("geared") / "excitation.toml"
    path.write_text(tr.to_toml())
    return tr, path


def nonzero(model, truth):
    """The base parameters the configuration gives a value (the limb bodies' transverse first
    moments are 0: their base values are the base map's rounding, ~1e-11)."""
    return np.abs(truth) > 1e-8


def names_of(model):
    return list(model.library.meta.THETA_NAMES)


def check_physical(model, theta):
    """Pseudo-inertias positive semidefinite, friction, damping and rotor inertia >= 0."""
    names = names_of(model)
    fulls = [start for _, kind, start, size in model.theta_blocks if kind == "full"]
    assert len(fulls) == 7
    for start in fulls:
        assert names[start].startswith("m_")
        J = theta_layout.pseudo_inertia(theta[start:start + 10])
        assert np.linalg.eigvalsh(J)[0] >= -1e-12, (names[start], np.linalg.eigvalsh(J))
    for i, n in enumerate(names):
        if n.startswith(NON_NEGATIVE):
            assert theta[i] >= -1e-12, (n, theta[i])


def test_design_reverses_every_actuator(geared, design):
    """The excitation keeps the force and conditioning bounds, excites the base parameters
    (unit columns) better than the configured trajectory, and every actuator's velocity
    changes sign within a period, with time on both sides (Coulomb against the offset)."""
    cfg, model = geared
    tr, _ = design
    info = tr.info
    assert info["bounds_used"]["force"] <= 1.0 and info["bounds_used"]["cond"] <= 1.0
    t = np.linspace(0.0, 8.0, 4001)[:-1]
    X, V, A = tr.evaluate(t)
    Yb = model.base_regressor(X, V, V, A).reshape(-1, model.n_base)
    Xc, Vc, Ac = cfg.trajectory.evaluate(np.linspace(0, 8, 4000))
    Yc = model.base_regressor(Xc, Vc, Vc, Ac).reshape(-1, model.n_base)

    def cond(Y):
        return np.linalg.cond(Y / np.linalg.norm(Y, axis=0))
    # measured: 6.4e4 against 1.5e7
    assert cond(Yb) < cond(Yc)
    qdot = np.einsum("nij,nj->ni", model.jacobian(X), V)
    for i in range(model.n_q):
        positive = np.mean(qdot[:, i] > 0)
        assert 0.2 < positive < 0.8, (i, positive)


@pytest.fixture(scope="module")
def exact(geared, design, tmp_path_factory):
    """The simulator's 1-ms logs along the design: one to identify, one held out."""
    _, model = geared
    _, traj = design
    tmp = tmp_path_factory.mktemp("exact")
    r = simulate(model, trajectory=traj, duration=8.0)
    assert r.ok, r.reason
    r.save(tmp / "run.npz")
    held = simulate(model, trajectory=traj, duration=4.0, seed=7, noise=8.0)
    assert held.ok, held.reason
    held.save(tmp / "held.npz")
    return tmp / "run.npz", tmp / "held.npz"


def test_the_simulators_log_identifies_every_parameter_exactly(geared, exact):
    _, model = geared
    path, held = exact
    result = idn.identify_log(model, path)
    assert result.method == "exact"
    truth = model.base_parameters()
    big = nonzero(model, truth)
    rel = np.abs(result.beta - truth) / np.abs(truth)
    # measured: median 2.2e-10, worst 1.3e-9 (friction and actuators 1.2e-9)
    assert np.median(rel[big]) <= 1e-8, rel
    assert rel[big].max() <= 1e-7, rel
    names = model.base_map.names
    friction = [i for i, n in enumerate(names) if n.startswith(ACTUATOR)]
    assert len(friction) == 18
    assert rel[friction].max() <= 1e-7, {names[i][:5]: rel[i] for i in friction}
    # the zero ones within rounding of the largest parameter of their unit
    assert np.all(np.abs(result.beta - truth)[~big] <= 1e-6 * np.abs(truth).max())
    units = dict(zip(names, result.units))
    assert units["Ia_1"] == "kg m^2" and units[names[friction[1]]] == "N s/m"

    c = result.consistent
    assert c.converged
    check_physical(model, c.theta)
    # It reproduces the least-squares base parameters within their standard errors
    # (measured: 0.06 of them at most; Mahalanobis distance 0.17).
    assert np.all(np.abs(c.beta - result.beta) <= result.std_error), (
        (c.beta - result.beta) / result.std_error)
    v = idn.validate(model, result, held)
    assert max(v.rms_ls) <= 1e-6 * max(v.measured_rms)
    assert max(v.rms_consistent) <= 1e-6 * max(v.measured_rms)


def test_an_inconsistent_estimate_is_projected_onto_physical_bodies(geared, exact):
    """A base estimate no physical robot has (the platform's Ixx above Iyy + Izz, its
    pseudo-inertia indefinite; a negative viscous friction) is mapped by the semidefinite
    program (clarabel) to parameters with positive semidefinite pseudo-inertias, closer to
    it (in the information's metric) than the configured physical parameters are."""
    pytest.importorskip("clarabel")
    _, model = geared
    path, _ = exact
    result = idn.identify_log(model, path, consistent=False)
    names = names_of(model)
    bad = model.theta.copy()
    i_xx, i_yy, i_zz = (names.index(f"{a}_platform") for a in ("Ixx", "Iyy", "Izz"))
    bad[i_xx] = 1.5 * (bad[i_yy] + bad[i_zz])
    bad[names.index("Fv_2")] = -3.0
    assert np.linalg.eigvalsh(theta_layout.pseudo_inertia(bad[:10]))[0] < 0
    result.beta = model.base_parameters(bad)
    c = idn.consistent_parameters(model, result)
    assert c.solver == "clarabel" and c.converged
    check_physical(model, c.theta)

    def dist(beta):
        d = beta - result.beta
        return d @ result.information @ d
    assert dist(c.beta) < dist(model.base_parameters())
    assert c.violation <= 1e-9


def test_without_clarabel_the_error_names_the_extra(geared, exact, monkeypatch):
    _, model = geared
    path, _ = exact
    result = idn.identify_log(model, path, consistent=False)
    result.beta = result.beta.copy()
    result.beta[0] = -1.0  # the platform's mass: no physical body, so the SDP must run
    monkeypatch.setitem(sys.modules, "clarabel", None)
    with pytest.raises(ValueError, match=r"pip install 'prm-sync\[identify\]'"):
        idn.consistent_parameters(model, result)


@pytest.fixture(scope="module")
def control_rate(geared, design):
    """No disturbance, every control period (0.1 ms), 16 s (two periods) of the design."""
    _, model = geared
    _, traj = design
    r = simulate(model, trajectory=traj, noise=0.0, duration=16.0, log_every=1)
    assert r.ok, r.reason
    return r


def measured(r, rng, position_noise, force_noise):
    X = r.X + rng.normal(0.0, position_noise, r.X.shape)
    tau = r.tau_a + rng.normal(0.0, force_noise, r.tau_a.shape)
    return idn.Log("encoders.csv", {"t": r.t, "X": X, "tau_a": tau})


def test_a_measured_log_identifies_friction_and_actuators(geared, control_rate):
    """Encoders with 1e-6 m of noise, exact forces, 12-Hz cut-off: the friction and the rotor
    inertias within 1 %, the median over the friction and actuator parameters (with the
    offsets and the joints' damping) within 2 % (measured 0.30 %), the median over the 43
    base parameters within 5 % (measured 2.9 %),
    not 2 %: the weakly excited ones (the passive joints' damping of 0.01-0.03 N m s/rad, the
    offsets of 0.5 N against 80 N of weight, the limb bodies' inertias) see the encoders'
    noise through the acceleration, and are what the standard errors say they are. With 0.2
    N of force noise too the friction still comes out within 5 %, and the rest within its
    standard errors (most of them large)."""
    _, model = geared
    truth = model.base_parameters()
    big = nonzero(model, truth)
    names = model.base_map.names
    friction = [i for i, n in enumerate(names) if n.startswith(("Fv_", "Fc_"))]
    rotor = [i for i, n in enumerate(names) if n.startswith("Ia_")]
    # every friction and actuator parameter: Ia, Fv, Fc, Fo and the joints' Db, Dp
    actuators = [i for i, n in enumerate(names) if n.startswith(
        ("Ia_", "Fv_", "Fc_", "Fo_", "Db_", "Dp_")) and big[i]]
    for force_noise in (0.0, 0.2):
        log = measured(control_rate, np.random.default_rng(3), 1e-6, force_noise)
        reg = idn.prepare(model, log, cutoff=12.0)
        assert reg.method == "filtered"
        assert any("velocity reversal" in n for n in reg.notes)
        result = idn.least_squares(model, reg.W, reg.F, weights="auto")
        rel = np.abs(result.beta - truth) / np.abs(truth)
        worst, n, z = worst_identifiable(result.beta[big], truth[big], result.std_error[big])
        if force_noise == 0:
            # measured: 15 identifiable, worst 3.8 %; of all, worst 52 % (Ixx_lower_2 +
            # Ixx_upper_2, weakly excited: its standard error says so); Fv, Fc worst
            # 1.7e-4, Ia 0.4 %; the offsets and the joints' damping worst 47 %
            assert n >= 15 and worst <= 0.1, (worst, n)
            assert rel[friction + rotor].max() <= 0.01, rel[friction + rotor]
            assert len(actuators) == 18
        else:
            # measured: 6 identifiable, worst 1.7 %; Fv, Fc worst 1.7 %, Ia 26 %; of all,
            # worst Db_3 at 89 times its 0.03; the consistent estimate by clarabel (7
            # constraints active)
            assert n >= 4 and worst <= 0.1, (worst, n)
            assert rel[friction].max() <= 0.05, rel[friction]
        # measured: the worst error 0.73 (exact forces) and 1.8 (0.2 N) standard errors
        assert z <= 4, (force_noise, z)
        cons = idn.consistent_parameters(model, result)
        check_physical(model, cons.theta)
        assert np.all(np.abs(cons.beta - result.beta)[big] <= 3 * result.std_error[big])


def test_the_cli_identifies_and_writes_the_friction(geared, exact, tmp_path):
    cfg, model = geared
    path, held = exact
    lib = ["--config", cfg.source, "--library", model.library.origin]
    code, out, err = cli("identify", path, *lib, "--validate", held, "--save",
                         tmp_path / "theta.npz")
    assert code == 0, err
    # The table's columns: the base parameter's definition (56 characters, a longer one
    # wrapped onto further lines), unit (11: "N m s/rad" fits), LS estimate (12), ...
    rows = {line.split()[0]: (line[56:67].strip(), line[67:79]) for line in out.splitlines()
            if line.strip()}
    for limb in ("1", "2", "3"):
        assert rows[f"Fc_{limb}"][0] == "N"
        assert float(rows[f"Fc_{limb}"][1]) == pytest.approx(6.0, rel=1e-4)
        assert rows[f"Fv_{limb}"][0] == "N s/m"
        assert float(rows[f"Fv_{limb}"][1]) == pytest.approx(25.0, rel=1e-4)
        assert rows[f"Ia_{limb}"][0] == "kg m^2"
    assert "validation on" in out
    saved = np.load(tmp_path / "theta.npz")
    theta = dict(zip(saved["theta_names"].tolist(), saved["theta"]))
    assert theta["Fv_1"] == pytest.approx(25.0, rel=1e-6)
    assert theta["Fc_3"] == pytest.approx(6.0, rel=1e-6)
    code, out, err = cli("identify", path, *lib, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["consistent"]["solver"] in ("qp", "clarabel")
    assert d["consistent"]["theta"]["Db_2"] == pytest.approx(0.03, rel=1e-5)


def test_the_semidefinite_program_finds_the_minimum(geared, exact):
    """An independent solution of the same problem: each pseudo-inertia J = L L^T (its
    Cholesky factor's ten entries), the non-negative parameters squared, the objective of
    `consistent_parameters` minimised by scipy's least squares from the configured
    parameters. It finds no lower objective than clarabel's."""
    pytest.importorskip("clarabel")
    optimize = pytest.importorskip("scipy.optimize")
    _, model = geared
    path, _ = exact
    result = idn.identify_log(model, path, consistent=False)
    names = names_of(model)
    bad = model.theta.copy()
    i_xx, i_yy, i_zz = (names.index(f"{a}_platform") for a in ("Ixx", "Iyy", "Izz"))
    bad[i_xx] = 1.5 * (bad[i_yy] + bad[i_zz])
    upper = names.index("m_upper_2")
    bad[upper + 1:upper + 4] *= 3.0  # its centre of mass far out: J indefinite
    assert np.linalg.eigvalsh(theta_layout.pseudo_inertia(bad[upper:upper + 10]))[0] < 0
    result.beta = model.base_parameters(bad)
    # A noisy estimate's information (the exact log's spans 1e18: no reference reaches it).
    result.information = result.information / result.information.max() * 1e6
    c = idn.consistent_parameters(model, result)
    assert c.solver == "clarabel"

    P, info, theta0 = model.base_map.P, result.information, model.theta
    scale = np.where(theta0 != 0, np.abs(theta0), 1.0)
    Ps = P * scale
    lam = np.linalg.eigvalsh(Ps.T @ info @ Ps)[-1]
    e, V = np.linalg.eigh(info)
    R = np.sqrt(np.clip(e, 0, None))[:, None] * V.T
    fulls = [start for _, kind, start, _ in model.theta_blocks if kind == "full"]
    square = [i for i, n in enumerate(names) if n.startswith(NON_NEGATIVE)]
    tril = np.tril_indices(4)

    def pi_of(J):
        S = J[:3, :3]
        inertia = np.trace(S) * np.eye(3) - S
        return np.array([J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                         inertia[0, 2], inertia[1, 2], inertia[2, 2]])

    def theta_of(p):
        th = p.copy()
        for start in fulls:
            L = np.zeros((4, 4))
            L[tril] = p[start:start + 10]
            th[start:start + 10] = pi_of(L @ L.T + 1e-9 * np.eye(4))
        th[square] = p[square] ** 2
        return th

    def dtheta(p):
        """d theta / d p (pi is linear in J, J = L L^T + 1e-9 I)."""
        D = np.eye(p.size)
        for start in fulls:
            L = np.zeros((4, 4))
            L[tril] = p[start:start + 10]
            for k, (a, b) in enumerate(zip(*tril)):
                E = np.zeros((4, 4))
                E[a, b] = 1.0
                D[start:start + 10, start + k] = pi_of(E @ L.T + L @ E.T)
        D[square, square] = 2 * p[square]
        return D

    A = np.vstack([R @ P / np.sqrt(lam), np.sqrt(1e-9) * np.diag(1 / scale)])

    def residual(p):
        th = theta_of(p)
        return np.concatenate([R @ (P @ th - result.beta) / np.sqrt(lam),
                               np.sqrt(1e-9) * (th - theta0) / scale])

    p0 = theta0.copy()
    for start in fulls:
        J = theta_layout.pseudo_inertia(theta0[start:start + 10]) - 1e-9 * np.eye(4)
        p0[start:start + 10] = np.linalg.cholesky(J)[tril]
    p0[square] = np.sqrt(theta0[square])
    assert np.allclose(theta_of(p0), theta0, rtol=1e-9, atol=1e-12)
    def refine(start):
        return theta_of(optimize.least_squares(residual, start, jac=lambda p: A @ dtheta(p),
                                               method="lm", xtol=1e-15, ftol=1e-15,
                                               gtol=1e-15, max_nfev=400).x)

    def objective(th):
        return float(np.sum(np.concatenate([R @ (P @ th - result.beta) / np.sqrt(lam),
                                            np.sqrt(1e-9) * (th - theta0) / scale]) ** 2))
    check_physical(model, c.theta)
    # From the configured parameters the reference descends far (measured: to 1.0e-6 from
    # 8.1e-3), not below clarabel's 1.7e-7; from clarabel's solution it finds no descent.
    from_configured = objective(refine(p0))
    assert from_configured <= 1e-3 * objective(theta0)
    assert objective(c.theta) <= from_configured
    pc = c.theta.copy()
    for start in fulls:
        e, V = np.linalg.eigh(theta_layout.pseudo_inertia(c.theta[start:start + 10]))
        J = (V * np.clip(e - 1e-9, 1e-15, None)) @ V.T
        pc[start:start + 10] = np.linalg.cholesky(J)[tril]
    pc[square] = np.sqrt(np.clip(c.theta[square], 0, None))
    assert objective(refine(pc)) >= objective(c.theta) * (1 - 1e-3)
