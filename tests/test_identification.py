"""Identification that can be trusted: exact simulator logs, measured (filtered) logs,
calibrated standard errors, physically consistent estimates, validation and bad logs."""

import json
from pathlib import Path

import numpy as np
import pytest
from identification_checks import worst_identifiable

from prm_sync import Model, simulate
from prm_sync import identification as idn
from prm_sync.cli import main
from prm_sync.qp import solve_qp

ROOT = Path(__file__).resolve().parent.parent
EXCITATION = ROOT / "examples" / "excitation.toml"


@pytest.fixture(scope="module")
def model():
    return Model()


@pytest.fixture(scope="module")
def beta_true(model):
    # The configured parameters mapped to the base parameters: the plant's truth.
    return model.theta @ np.array(model.library.meta.BASE_P).T


@pytest.fixture(scope="module")
def control_rate_run(model):
    """No disturbance, logged at the control rate (10 kHz) along the excitation trajectory."""
    r = simulate(model, trajectory=EXCITATION, noise=0.0, log_every=1)
    assert r.ok, r.reason
    return r


@pytest.fixture(scope="module")
def disturbed_runs(model):
    """Disturbance 5, 4-s runs at the control rate, 40 seeds (for the calibration test)."""
    runs = []
    for seed in range(40):
        r = simulate(model, trajectory=EXCITATION, noise=5.0, seed=1000 + seed, log_every=1,
                     duration=4.0)
        assert r.ok, r.reason
        runs.append(r)
    return runs


def physical(theta, tol=0.0):
    """Independent check of a standard parameter vector: per body [m, Ixx, Iyy, Izz]."""
    b = np.asarray(theta).reshape(-1, 4)
    m, I = b[:, 0], b[:, 1:]
    tri = [I[:, 0] + I[:, 1] - I[:, 2], I[:, 1] + I[:, 2] - I[:, 0], I[:, 0] + I[:, 2] - I[:, 1]]
    return bool(np.all(m > 0) and np.all(I > 0) and np.all(np.array(tri) >= -tol))


def test_logged_pair_satisfies_the_dynamics(model):
    r = simulate(model, trajectory=EXCITATION, noise=5.0, duration=0.5)
    # M Xddot + C Xdot + N, from the model's own kernels, against the logged force.
    lhs = np.einsum("nij,nj->ni", model.mass_matrix(r.X), r.Xddot) + model.bias(r.X, r.Xdot)
    assert np.max(np.abs(lhs - r.F_X)) <= 1e-14 * np.max(np.abs(r.F_X))  # achieved 2.1e-16
    commanded = np.einsum("nij,ni->nj", model.jacobian(r.X), r.tau_a)
    # achieved 8.5e-14 N with |F_X| up to 403 N
    np.testing.assert_allclose(r.F_X, commanded - r.tau_d, rtol=0, atol=2e-12)
    assert np.all(np.abs(r.tau_d) <= 5.0) and np.std(r.tau_d) > 2.0  # U[-5, 5]: std 2.89


def test_default_simulator_log_identifies_exactly_through_the_cli(model, beta_true, tmp_path,
                                                                  capsys):
    r = simulate(model, trajectory=EXCITATION, noise=0.0)  # 1-ms log, 10-kHz control
    assert r.ok and r.settings["log_every"] == 10
    r.save(tmp_path / "run.npz")
    assert main(["identify", str(tmp_path / "run.npz"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    est = np.array([p["estimate"] for p in out["base_parameters"]])
    # achieved 8.5e-11 (2026-12-15; condition number 1.3e4)
    assert np.max(np.abs(est - beta_true) / np.abs(beta_true)) <= 1e-9
    assert out["method"] == "exact" and out["n_samples"] == 8000
    theta = np.array(list(out["consistent"]["theta"].values()))
    assert physical(theta)
    # The consistent estimate reproduces the exact base parameters too.
    assert np.max(np.abs(theta @ np.array(model.library.meta.BASE_P).T - beta_true)
                  / np.abs(beta_true)) <= 1e-8  # achieved 7.0e-10
    assert [p["unit"] for p in out["base_parameters"]][:2] == ["kg", "kg m^2"]


def test_measured_log_at_the_control_rate_is_below_two_percent(model, beta_true,
                                                               control_rate_run, tmp_path):
    r = control_rate_run
    rng = np.random.default_rng(5)
    np.savez(tmp_path / "measured.npz", t=r.t, X=r.X + rng.normal(scale=1e-6, size=r.X.shape),
             Xdot=r.Xdot + rng.normal(scale=1e-3, size=r.X.shape), tau_a=r.tau_a)
    res = idn.identify_log(model, tmp_path / "measured.npz")
    assert res.method == "filtered"
    worst, n, z = worst_identifiable(res.beta, beta_true, res.std_error)
    # achieved: all 18 identifiable, worst 3.7e-3 (Izz_lower_3 - Ixx_lower_3 - ...), |z| 0.09
    assert n == 18 and worst <= 0.02 and z <= 3, (worst, n, z)
    # The default cut-off follows the motion's bandwidth: 0.75 Hz x 20 = 15 Hz.
    assert any("cut-off 15 Hz" in n for n in res.notes), res.notes
    # From the noisy logged velocity instead, it is worse but still usable: the errors are
    # what the standard errors say (the worst combination is only 1.3 standard errors wide).
    vel = idn.identify_log(model, tmp_path / "measured.npz", velocity_from="velocity")
    rel = np.abs(vel.beta - beta_true) / np.abs(beta_true)
    z = worst_identifiable(vel.beta, beta_true, vel.std_error)[2]
    assert rel.max() <= 1.0 and z <= 3, (rel.max(), z)  # achieved: worst 0.19, |z| 0.15


def test_standard_errors_are_calibrated_with_disturbance_5(model, beta_true, disturbed_runs):
    """The disturbance unknown (commanded force J0^T tau_a): over 40 seeds at least 95 % of
    the estimates lie within three standard errors of the truth, and z = error / std err has
    roughly unit spread."""
    z = []
    for r in disturbed_runs:
        res = idn.least_squares(model, *_regression(model, r), weights="auto")
        z.append((res.beta - beta_true) / res.std_error)
    z = np.array(z)
    assert np.mean(np.abs(z) <= 3) >= 0.95, np.mean(np.abs(z) <= 3)
    spread = np.median(z.std(axis=0))
    assert 0.6 < spread < 1.5, z.std(axis=0)


def _regression(model, r):
    reg = idn.prepare(model, idn.Log.from_result(r), force="commanded")
    assert reg.method == "filtered" and reg.force == "commanded"
    return reg.W, reg.F


def test_consistent_estimate_of_a_non_physical_least_squares(model, disturbed_runs):
    """Least squares gives a negative mass or inertia on a short noisy log; the consistent
    estimate satisfies every constraint and predicts a held-out log about as well."""
    fit = next(r for r in disturbed_runs[:10] if _ls_not_physical(model, r))
    reg = idn.prepare(model, idn.Log.from_result(fit), force="commanded")
    ls = idn.least_squares(model, reg.W, reg.F, weights="auto")
    assert any("not physical" in w for w in ls.warnings)
    cons = idn.consistent_parameters(model, ls)
    assert physical(cons.theta, tol=1e-12)
    np.testing.assert_allclose(cons.beta, model.base_map.P @ cons.theta, rtol=1e-12)
    held = disturbed_runs[-1]
    hreg = idn.prepare(model, idn.Log.from_result(held), force="commanded")
    err_ls = np.sqrt(np.mean((hreg.W @ ls.beta - hreg.F) ** 2))
    err_c = np.sqrt(np.mean((hreg.W @ cons.beta - hreg.F) ** 2))
    assert abs(err_c - err_ls) <= 0.1 * err_ls, (err_c, err_ls)


def _ls_not_physical(model, r):
    reg = idn.prepare(model, idn.Log.from_result(r), force="commanded")
    ls = idn.least_squares(model, reg.W, reg.F, weights="auto")
    P = model.base_map.P
    positive = np.all(P >= 0, axis=1)
    return bool(np.any(ls.beta[positive] <= 0))


def test_qp_against_ipopt(model, disturbed_runs):
    """The numpy QP against IPOPT (casadi) on the consistent-parameter problem and on random
    strictly convex problems."""
    ca = pytest.importorskip("casadi")
    reg = idn.prepare(model, idn.Log.from_result(disturbed_runs[0]), force="commanded")
    ls = idn.least_squares(model, reg.W, reg.F, weights="auto")
    P, info, theta0 = model.base_map.P, ls.information, model.theta
    G, h, _ = idn.physical_constraints(model)
    lam = float(np.linalg.eigvalsh((P * theta0).T @ info @ (P * theta0))[-1])
    x = ca.SX.sym("x", model.n_theta)
    d = ca.mtimes(P, x) - ls.beta
    f = ca.mtimes([d.T, info / lam, d]) + 1e-9 * ca.sumsqr((x - theta0) / theta0)
    S = ca.nlpsol("s", "ipopt", {"x": x, "f": f, "g": ca.mtimes(G, x)},
                  {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-14,
                   "ipopt.bound_relax_factor": 0.0})
    ref = np.array(S(x0=theta0, lbg=-np.inf, ubg=h)["x"]).ravel()
    cons = idn.consistent_parameters(model, ls)
    obj = lambda th: (P @ th - ls.beta) @ info @ (P @ th - ls.beta) / lam + 1e-9 * np.sum(  # noqa: E731
        ((th - theta0) / theta0) ** 2)
    assert obj(cons.theta) <= obj(ref) * (1 + 1e-6) + 1e-12
    np.testing.assert_allclose(P @ cons.theta, P @ ref, rtol=1e-4, atol=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(5):
        n, m = 12, 20
        A = rng.normal(size=(n, n))
        Hq, g = A @ A.T + 0.1 * np.eye(n), rng.normal(size=n)
        Gq, hq = rng.normal(size=(m, n)), rng.uniform(0.1, 1.0, m)
        res = solve_qp(Hq, g, Gq, hq)
        assert res.converged
        xs = ca.SX.sym("x", n)
        Sq = ca.nlpsol("q", "ipopt", {"x": xs, "f": 0.5 * ca.mtimes([xs.T, Hq, xs])
                                      + ca.dot(g, xs), "g": ca.mtimes(Gq, xs)},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-12,
                        "ipopt.bound_relax_factor": 0.0})
        xr = np.array(Sq(lbg=-np.inf, ubg=hq)["x"]).ravel()
        np.testing.assert_allclose(res.x, xr, atol=5e-10)  # achieved 9.0e-12
        assert np.all(Gq @ res.x <= hq + 1e-12) and np.all(res.z >= 0)
        # KKT: stationarity and complementarity.
        assert np.max(np.abs(Hq @ res.x + g + Gq.T @ res.z)) <= 1e-8
        assert np.max(np.abs(res.z * (hq - Gq @ res.x))) <= 1e-8


def test_validation_and_figure_through_the_cli(model, tmp_path, capsys):
    a = simulate(model, trajectory=EXCITATION, noise=0.0, duration=4.0)
    b = simulate(model, trajectory=EXCITATION, noise=5.0, seed=9, duration=4.0)
    a.save(tmp_path / "a.npz")
    b.save(tmp_path / "b.npz")
    fig = tmp_path / "validation.png"
    assert main(["identify", str(tmp_path / "a.npz"), "--validate", str(tmp_path / "b.npz"),
                 "--figure", str(fig), "--json", "--save", str(tmp_path / "p.npz")]) == 0
    out = json.loads(capsys.readouterr().out)
    v = out["validation"][0]
    # Independent: the received force of b against M Xddot + C Xdot + N with the configured
    # parameters (exact) -> the estimates predict it as well as the configured ones.
    lhs = np.einsum("nij,nj->ni", model.mass_matrix(b.X), b.Xddot) + model.bias(b.X, b.Xdot)
    np.testing.assert_allclose(v["measured_rms"], np.sqrt(np.mean(lhs**2, axis=0)),
                               rtol=1e-13)  # achieved: equal
    assert max(v["rms_ls"]) <= 1e-6 * max(v["measured_rms"])
    assert max(v["rms_consistent"]) <= 1e-5 * max(v["measured_rms"])
    assert fig.stat().st_size > 10_000 and out["figures"] == [str(fig)]
    # The saved consistent estimate seeds the adaptive law and the plant.
    theta = idn.load_parameters(model, tmp_path / "p.npz")
    plant = Model(theta=theta)
    r = simulate(plant, trajectory=EXCITATION, noise=0.0, duration=0.05, theta_hat0=theta)
    assert r.ok and np.allclose(r.theta_hat[0], theta)
    assert main(["simulate", "--controller", "smc", "--duration", "0.05", "--plant",
                 str(tmp_path / "p.npz"), "--theta-hat0", str(tmp_path / "p.npz"), "--out",
                 str(tmp_path / "sim")]) == 0


def _write_csv(path, t, X, V, tau):
    cols = (["t"] + [f"X_{i}" for i in range(3)] + [f"Xdot_{i}" for i in range(3)]
            + [f"tau_a_{i}" for i in range(4)])
    np.savetxt(path, np.column_stack([t, X, V, tau]), delimiter=",", header=",".join(cols),
               comments="")


def test_bad_logs_give_named_errors_and_exit_2(model, tmp_path, capsys):
    r = simulate(model, trajectory=EXCITATION, noise=0.0, duration=0.5)
    r.save(tmp_path / "good.npz")
    cols = {k: v for k, v in r.series.items() if k in idn.COLUMNS}

    def run(path):
        code = main(["identify", str(path)])
        return code, capsys.readouterr().err

    # NaN / Inf in tau_a: file, column and row.
    for bad in (np.nan, np.inf):
        tau = cols["tau_a"].copy()
        tau[17, 2] = bad
        np.savez(tmp_path / "nan.npz", **{**cols, "tau_a": tau})
        code, err = run(tmp_path / "nan.npz")
        assert code == 2 and "nan.npz: column tau_a[2], row 17" in err, err
    _write_csv(tmp_path / "nan.csv", r.t, r.X, r.Xdot, r.tau_a)
    lines = (tmp_path / "nan.csv").read_text().splitlines()
    fields = lines[5].split(",")
    fields[4] = "nan"
    lines[5] = ",".join(fields)
    (tmp_path / "nan.csv").write_text("\n".join(lines) + "\n")
    code, err = run(tmp_path / "nan.csv")
    assert code == 2 and "nan.csv: column Xdot_0, row 4 (line 6)" in err, err
    # One sample.
    np.savez(tmp_path / "one.npz", **{k: v[:1] for k, v in cols.items()})
    code, err = run(tmp_path / "one.npz")
    assert code == 2 and "one.npz: too few samples: 1" in err, err
    # Truncated files.
    data = (tmp_path / "good.npz").read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    code, err = run(tmp_path / "cut.npz")
    assert code == 2 and "cut.npz: cannot read the log (truncated" in err, err
    _write_csv(tmp_path / "cut.csv", r.t, r.X, r.Xdot, r.tau_a)
    text = (tmp_path / "cut.csv").read_text()
    (tmp_path / "cut.csv").write_text(text[: len(text) // 2].rsplit(",", 2)[0] + "\n")
    code, err = run(tmp_path / "cut.csv")
    assert code == 2 and "cut.csv: row" in err and "truncated" in err, err
    # Rank deficient: the robot at rest only sees gravity; the error names combinations.
    n = 200
    rest = {"t": np.arange(n) * 1e-3, "X": np.tile([0.75, 0.0, 0.0], (n, 1)),
            "Xdot": np.zeros((n, 3)), "Xddot": np.zeros((n, 3)),
            "F_X": np.tile(model.gravity([0.75, 0.0, 0.0]), (n, 1))}
    np.savez(tmp_path / "rest.npz", **rest)
    code, err = run(tmp_path / "rest.npz")
    assert code == 2 and "rest.npz: rank-deficient log" in err, err
    assert "[Iyy_platform]" in err  # no rotation: the platform's inertias are not excited


def test_warnings_condition_and_residual(model, tmp_path):
    """The default trajectory is poorly exciting (warning on the condition number), and a
    force offset the model cannot explain trips the residual-vs-noise check."""
    r = simulate(model, noise=0.0, duration=2.0)
    log = idn.Log.from_result(r)
    reg = idn.prepare(model, log)
    ls = idn.least_squares(model, reg.W, reg.F, noise_std=reg.noise_std)
    assert any("condition number" in w for w in ls.warnings), ls.warnings
    assert ls.poorly_determined
    off = log.with_columns(F_X=log.columns["F_X"] + [0.0, 0.0, 3.0])
    reg = idn.prepare(model, off)
    ls = idn.least_squares(model, reg.W, reg.F, noise_std=reg.noise_std)
    assert any("far above the stated noise" in w for w in ls.warnings), ls.warnings


def test_a_log_slower_than_the_control_is_not_read_as_held(model, beta_true, tmp_path):
    """tau_a logged every 1 ms of a 10-kHz loop changed ten times per sample: the default
    reads it as sampled (not zero-order held) and says why; forcing --hold is worse and says
    so too."""
    r = simulate(model, trajectory=EXCITATION, noise=0.0, duration=2.0)
    assert r.settings["log_every"] == 10
    np.savez(tmp_path / "slow.npz", t=r.t, X=r.X, tau_a=r.tau_a)
    default = idn.identify_log(model, tmp_path / "slow.npz")
    held = idn.identify_log(model, tmp_path / "slow.npz", hold=True)
    assert any("force taken as sampled, not held" in n for n in default.notes), default.notes
    assert any("--no-hold is right" in n for n in held.notes), held.notes
    err = [np.max(np.abs(e.beta - beta_true) / np.abs(beta_true)) for e in (default, held)]
    assert err[0] < err[1], err  # measured: worst 28 against 175 (2 s; a poor log either way)


def test_automatic_weights_shrink_errors_with_unequal_noise_per_component(model, beta_true):
    """Force noise of 0.05 N on z and 1 N m on each moment (20 seeds, the exact 8-s log):
    Gautier's weights (1 / each component's residual RMS) find the ratio of the noises and
    shrink every standard error and every actual error against the unweighted fit; their
    standard errors are calibrated (the RMS error over the seeds is what they say)."""
    r = simulate(model, trajectory=EXCITATION, noise=0.0)
    reg = idn.prepare(model, idn.Log.from_result(r))
    assert reg.method == "exact"
    sigma = np.array([0.05, 1.0, 1.0])
    err = {"unweighted": [], "auto": []}
    se = {"unweighted": [], "auto": []}
    for seed in range(20):
        F = reg.F + np.random.default_rng(seed).normal(size=reg.F.shape) * sigma
        for kind, weights in (("unweighted", None), ("auto", "auto")):
            res = idn.least_squares(model, reg.W, F, weights=weights)
            err[kind].append(res.beta - beta_true)
            se[kind].append(res.std_error)
        # the weights' ratio is the noises' (achieved 0.053, 0.052 against 0.05)
        np.testing.assert_allclose(res.weights / res.weights[0], sigma[0] / sigma, rtol=0.15)
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in err.items()}
    mean_se = {k: np.mean(v, axis=0) for k, v in se.items()}
    # achieved: standard errors 0.09-0.27 times, RMS errors 0.12-0.34 times the unweighted
    assert np.all(mean_se["auto"] <= 0.5 * mean_se["unweighted"]), mean_se
    assert np.all(rms["auto"] <= 0.6 * rms["unweighted"]), rms
    # achieved: RMS error / standard error 0.58-1.23 for every base parameter
    ratio = rms["auto"] / mean_se["auto"]
    assert np.all((ratio > 0.4) & (ratio < 2.0)), ratio
