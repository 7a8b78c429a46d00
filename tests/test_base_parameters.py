"""Base parameters, offline identification and excitation design (issue 6)."""

import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import random_poses

from prm_sync import Model
from prm_sync import identification as idn
from prm_sync.codegen import base_parameters as bp
from prm_sync.codegen import excitation
from prm_sync.config import N_THETA

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def model():
    return Model()


@pytest.fixture(scope="module")
def base(sym):
    b = bp.compute(sym["regressor"])
    bp.add_functions(sym, b)
    return b


def test_pivoted_qr_factorises(rng):
    A = rng.normal(size=(30, 8)) @ np.diag([1, 1e3, 1e-3, 1, 1, 1, 1, 1])
    A[:, 5] = A[:, 1] + 2 * A[:, 2]  # rank 7
    Q, R, perm = bp.pivoted_qr(A)
    # achieved (2026-12-15): 1.1e-12 = 5.4e-16 of max|A| = 2.1e3, and 8.9e-16
    np.testing.assert_allclose(Q @ R, A[:, perm], rtol=0, atol=1e-14 * np.abs(A).max())
    np.testing.assert_allclose(Q.T @ Q, np.eye(30), rtol=0, atol=2e-14)
    d = np.abs(np.diag(R))
    assert np.all(d[:-1] >= d[1:] * (1 - 1e-12))  # pivoting orders the diagonal
    assert d[-1] < 1e-9 * d[0]


def test_base_regressor_reproduces_the_full_one(sym, base, theta):
    rng = np.random.default_rng(31)
    X = random_poses(rng, 200)
    args = [rng.normal(size=(200, 3)) for _ in range(3)]
    for k in range(200):
        th = theta * rng.uniform(0.5, 1.5, N_THETA)
        Y = np.array(sym["regressor"](X[k], *(a[k] for a in args)))
        Yb = np.array(sym["base_regressor"](X[k], *(a[k] for a in args)))
        beta = np.array(sym["base_parameters"](th)).ravel()
        ref = Y @ th
        assert np.max(np.abs(Yb @ beta - ref)) <= 1e-12 * max(1.0, np.max(np.abs(ref)))


def test_base_regressor_has_full_column_rank_18(sym, base):
    assert base.n_base == 18 and len(base.zero) == 8
    stacked = bp.stacked_regressor(sym["base_regressor"], 50, seed=3)
    assert stacked.shape[1] == 18
    assert np.linalg.matrix_rank(stacked) == 18


def test_runtime_base_kernels_match_casadi(sym, base, model, theta):
    rng = np.random.default_rng(32)
    X = random_poses(rng, 300)
    args = [rng.normal(size=(300, 3)) for _ in range(3)]
    Yb = idn.base_regressor(model, X, *args)
    ref = np.array(sym["base_regressor"].map(300)(X.T, *(a.T for a in args)))
    ref = np.stack([ref[:, 18 * k: 18 * (k + 1)] for k in range(300)])
    # achieved: bit for bit (2026-12-15); a few eps of the largest entry allowed
    np.testing.assert_allclose(Yb, ref, rtol=0, atol=1e-15 * np.abs(ref).max())
    np.testing.assert_allclose(idn.base_regressor(model, X[0], *(a[0] for a in args)), ref[0],
                               rtol=0, atol=1e-15 * np.abs(ref).max())
    np.testing.assert_allclose(model.base_parameters(theta),
                               np.array(sym["base_parameters"](theta)).ravel(), rtol=1e-15)


def test_generated_map_is_the_computed_one(base):
    from prm_sync.library import builtin_meta

    prm_meta = builtin_meta()

    assert tuple(prm_meta.BASE_INDEPENDENT) == base.independent
    np.testing.assert_array_equal(np.array(prm_meta.BASE_P), base.P)
    assert prm_meta.BASE_NAMES[1].startswith("Ixx_platform + Ixx_lower_1")


def test_op_count_of_the_base_regressor_is_below_the_full_one():
    text = (ROOT / "generated" / "prm_kernels.h").read_text()
    ops = {name: int(text.split(f"#define PRM_K_{name.upper()}_OPS ")[1].split()[0])
           for name in ("regressor", "base_regressor")}
    assert ops["base_regressor"] < ops["regressor"]


def _log_along(model, traj_toml: Path, dt=1e-3):
    d = tomllib.loads(traj_toml.read_text())["trajectory"]
    t = np.arange(0.0, 8.0, dt)
    X = np.tile(np.array(d["offset"], float), (t.size, 1))
    V, A = np.zeros_like(X), np.zeros_like(X)
    for j, row in enumerate(d["terms"]):
        for s, c, w in row:
            X[:, j] += s * np.sin(w * t) + c * np.cos(w * t)
            V[:, j] += w * (s * np.cos(w * t) - c * np.sin(w * t))
            A[:, j] -= w * w * (s * np.sin(w * t) + c * np.cos(w * t))
    F = np.einsum("nij,nj->ni", model.mass_matrix(X), A) + model.bias(X, V)
    return t, X, V, A, F


EXCITATION = ROOT / "examples" / "excitation.toml"


def test_identification_noise_free_is_exact(model, theta):
    _, X, V, A, F = _log_along(model, EXCITATION)
    beta_true = model.base_parameters(theta)
    r = idn.identify(model, X, V, A, F)
    # achieved 3.4e-10 (2026-12-15): condition number 1.3e4, smallest |beta| ~ 1e-3
    assert np.max(np.abs(r.beta - beta_true) / np.abs(beta_true)) <= 1e-8


def test_identification_with_noise_within_three_standard_errors(model, theta, tmp_path):
    """Over 40 noise realisations the estimates fall within 3 standard errors as often as a
    correct, calibrated estimator should (99.7 %), and z = error / std error has unit spread."""
    t, X, V, A, F = _log_along(model, EXCITATION)
    beta_true = model.base_parameters(theta)
    z = []
    for seed in range(40):
        noisy = F + np.random.default_rng(seed).normal(scale=0.5, size=F.shape)
        log = tmp_path / "log.npz"
        np.savez(log, t=t, X=X, Xdot=V, Xddot=A, F_X=noisy)
        r = idn.identify_log(model, log)
        z.append((r.beta - beta_true) / r.std_error)
        np.testing.assert_allclose(r.residual_rms, 0.5, rtol=0.05)  # the noise level
    z = np.array(z)
    assert np.mean(np.abs(z) <= 3) >= 0.98
    assert np.all((z.std(axis=0) > 0.6) & (z.std(axis=0) < 1.5)), z.std(axis=0)


def test_identification_from_a_csv_with_tau_a_and_no_xddot(model, theta, tmp_path):
    t, X, V, A, F = _log_along(model, EXCITATION, dt=2e-4)
    tau = model.actuator_forces(X, F)
    log = tmp_path / "log.csv"
    cols = (["t"] + [f"X_{i}" for i in range(3)] + [f"Xdot_{i}" for i in range(3)]
            + [f"tau_a_{i}" for i in range(4)])
    np.savetxt(log, np.column_stack([t, X, V, tau]), delimiter=",", header=",".join(cols),
               comments="")
    # The forces are those of the sample instants (not held over the interval): hold=False.
    r = idn.identify_log(model, log, hold=False)
    assert any("central differences of the filtered pose" in n for n in r.notes)
    beta_true = model.base_parameters(theta)
    # Filtered and differentiated: close, not exact (the worst, poorly determined combination
    # amplifies the filter's 1e-5 pass-band ripple by the condition number).
    assert np.max(np.abs(r.beta - beta_true) / np.abs(beta_true)) <= 3e-3
    assert np.median(np.abs(r.beta - beta_true) / np.abs(beta_true)) <= 1e-3


def test_identification_rejects_bad_logs(model, tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, X=np.zeros((10, 3)))
    with pytest.raises(ValueError, match="bad.npz: the log has no t"):
        idn.identify_log(model, bad)
    with pytest.raises(ValueError, match="weights: expected 3 positive numbers"):
        idn.identify(model, *(np.zeros((10, 3)) + [0.75, 0, 0],) * 4, weights=[1, -1, 1])


def _check_limits(cfg, model, text: str, margin_free=True):
    d = tomllib.loads(text)["trajectory"]
    t = np.linspace(0.0, 8.0, 8001)
    X = np.tile(np.array(d["offset"], float), (t.size, 1))
    for j, row in enumerate(d["terms"]):
        for s, c, w in row:
            X[:, j] += s * np.sin(w * t) + c * np.cos(w * t)
    z_lo, z_hi = excitation.WORKSPACE["z"]
    assert np.all((X[:, 0] >= z_lo) & (X[:, 0] <= z_hi))
    assert np.all(np.abs(X[:, 1:]) <= excitation.WORKSPACE["angle_max"])
    q, _ = model.inverse_kinematics(X)  # raises on a stroke violation
    lo, hi = cfg.limits.stroke
    assert np.all((q >= lo) & (q <= hi))
    return X


def _stacked_condition(model, trajectory, duration: float = 8.0, n: int = 400) -> float:
    """cond of Y_b(X, Xdot, Xdot, Xddot) stacked along a trajectory, with the runtime."""
    X, V, A = trajectory.evaluate(np.linspace(0.0, duration, n, endpoint=False))
    Yb = model.base_regressor(X, V, V, A)
    return float(np.linalg.cond(Yb.reshape(-1, Yb.shape[-1])))


def test_committed_excitation_trajectory_is_feasible_and_better(cfg, model):
    """Computed from the trajectory itself (not from the comment the designer wrote)."""
    from prm_sync import config as robotconfig

    _check_limits(cfg, model, EXCITATION.read_text())
    cond = _stacked_condition(model, robotconfig.load_trajectory(EXCITATION))
    default = _stacked_condition(model, cfg.trajectory)
    # Measured: 1.0e4 along the committed trajectory, 2.0e6 along the default one.
    assert cond < 2e4 and cond < default / 50, (cond, default)
    info = EXCITATION.read_text()  # and the file's own comment tells the truth
    stated = float(info.split("# condition_number: ")[1].split()[0])
    assert abs(stated - cond) < 0.1 * cond, (stated, cond)


def test_excitation_design_runs_and_beats_the_default(cfg, model):
    traj = excitation.design(cfg, harmonics=3, samples=40, max_iter=40)
    _check_limits(cfg, model, traj.to_toml())
    X, V, A = traj.evaluate(np.array([0.0]))
    # starts at rest at the offset; achieved 1.1e-16 and 3.5e-18 (2026-12-15)
    np.testing.assert_allclose(X[0], traj.offset, rtol=0, atol=1e-14)
    np.testing.assert_allclose(V[0], 0, atol=1e-14)
    assert traj.info["condition_number"] < excitation.default_trajectory_condition(cfg)


def test_c_trajectory_equals_the_configured_fourier_series(cfg):
    from prm_sync import config as robotconfig
    from prm_sync.simulation import c_trajectory

    model = Model(cfg)
    ffi, lib = model.ffi, model.lib
    for tr in (cfg.trajectory, robotconfig.load_trajectory(EXCITATION)):
        c = c_trajectory(model, tr)
        t = np.random.default_rng(4).uniform(0, 20, 50)
        X, V, A = tr.evaluate(t)
        out = [np.empty(3) for _ in range(3)]
        for k, tk in enumerate(t):
            assert lib.prm_trajectory_eval(c, tk, *(ffi.from_buffer("double[]", o)
                                                    for o in out)) == 0
            for o, ref in zip(out, (X[k], V[k], A[k])):
                np.testing.assert_allclose(o, ref, rtol=1e-13, atol=1e-15)


def test_simulation_follows_the_designed_trajectory(model):
    from prm_sync import simulate

    r = simulate(model, variant="high_frequency", noise=0.0, trajectory=EXCITATION)
    assert r.ok, r.reason
    assert np.abs(r.e[r.t >= 4.0]).max() < 1e-3
    assert np.ptp(r.X_d[:, 1]) > 0.3  # it really moves along the excitation, not the default


def test_estimates_are_named_right_under_both_laws(model):
    from prm_sync import simulate
    from prm_sync.report import final_masses

    std = simulate(model, variant="smc", duration=0.01, parameters="standard")
    base = simulate(model, variant="smc", duration=0.01, parameters="base")
    for r in (std, base):
        label, series, true = r.estimate("m_upper_1")
        assert label == "m_upper_1" and true == pytest.approx(1.1)
        assert series[0] == pytest.approx(0.7 * 1.1)  # theta_hat(0) = 0.7 theta
        assert final_masses(r)["m_upper_1"] == (pytest.approx(series[-1]), pytest.approx(1.1))
    label, _, true = base.estimate("Ixx_platform")
    assert label.startswith("Ixx_platform + Ixx_lower_1")
    assert true == pytest.approx(model.base_parameters(model.theta)[1])
    with pytest.raises(KeyError, match="regrouped"):
        base.estimate("Ixx_lower_1")
    assert std.estimate("Ixx_lower_1")[0] == "Ixx_lower_1"


def test_identify_names_a_missing_or_unreadable_log(model, tmp_path):
    with pytest.raises(ValueError, match="nope.npz: cannot read the log"):
        idn.identify_log(model, tmp_path / "nope.npz")
    bad = tmp_path / "bad.csv"
    bad.write_text("t,X_0,X_1,X_2,Xdot_0,Xdot_1,Xdot_2\n0,a,b,c,0,0,0\n")
    with pytest.raises(ValueError, match="bad.csv: column X"):
        idn.identify_log(model, bad)
