"""Controllers and closed loop: C against an independent numpy loop over the CasADi Functions."""

import numpy as np
import pytest
from conftest import random_poses
from reference.numpy_loop import closed_loop, splitmix64

from prm_sync import Model
from prm_sync.config import VARIANTS
from prm_sync.library import builtin
from prm_sync.simulation import Controller, simulate

ffi, lib = builtin().ffi, builtin().lib


@pytest.fixture(scope="module")
def model():
    return Model()


def test_random_generator_is_splitmix64():
    state_c = ffi.new("unsigned long long *", 12345)
    state_py = 12345
    for _ in range(1000):
        state_py, u = splitmix64(state_py)
        assert lib.prm_random_uniform(state_c) == u
    assert state_c[0] == state_py


def reference_loop(sym, cfg, variant, n_steps, noise, seed, parameters="standard",
                   with_log=False):
    """The numpy loop of tests/reference (kernels from the CasADi Functions): X, u and the
    estimate used in each period (with_log: also the exact pairs Xddot, F_X and tau_d).
    parameters="base" adapts beta = P theta with Y_b."""
    base = None
    if parameters == "base":
        from prm_sync.codegen import base_parameters as bp

        base = bp.compute(sym["regressor"])
        bp.add_functions(sym, base)
    r = closed_loop(sym, cfg, n_steps, variant=variant, noise=noise, seed=seed, base=base)
    if with_log:
        return r.log_X, r.log_u, r.log_theta_hat, [r.log_Xddot, r.log_F_X, r.log_tau_d]
    return r.log_X, r.log_u, r.log_theta_hat


@pytest.mark.parametrize("variant", VARIANTS)
def test_c_loop_equals_numpy_reference(sym, cfg, model, variant):
    n = int(round(0.2 / cfg.simulation.period))
    X_ref, u_ref, th_ref, (A_ref, F_ref, d_ref) = reference_loop(
        sym, cfg, variant, n, noise=5.0, seed=cfg.simulation.seed, with_log=True)
    r = simulate(model, variant=variant, duration=0.2, noise=5.0, log_every=1)
    assert r.ok, r.reason
    assert r.X.shape == X_ref.shape
    # Achieved over the 2000 periods (2026-12-15, worst of the three controllers): X 6.9e-18 m
    # (z ~ 0.75 m), u 9.7e-16, theta_hat 3.7e-17, F_X 9.6e-16, Xddot 3.8e-16 relative.
    assert np.max(np.abs(r.X - X_ref)) <= 1e-15
    assert np.max(np.abs(r.u - u_ref)) <= 2e-14 * max(1.0, np.max(np.abs(u_ref)))
    assert np.max(np.abs(r.theta_hat - th_ref)) <= 1e-15 * np.max(np.abs(th_ref))
    # The logged exact pair and the disturbance of each period.
    np.testing.assert_array_equal(r.tau_d, d_ref)  # the same splitmix64 draws
    assert np.max(np.abs(r.F_X - F_ref)) <= 2e-14 * np.max(np.abs(F_ref))
    assert np.max(np.abs(r.Xddot - A_ref)) <= 1e-14 * np.max(np.abs(A_ref))


def test_c_loop_with_base_parameters_equals_numpy_reference(sym, cfg, model):
    n = int(round(0.2 / cfg.simulation.period))
    X_ref, u_ref, beta_ref = reference_loop(sym, cfg, "high_frequency", n, noise=5.0,
                                            seed=cfg.simulation.seed, parameters="base")
    r = simulate(model, variant="high_frequency", duration=0.2, noise=5.0, log_every=1,
                 parameters="base")
    assert r.ok and r.parameters == "base"
    # achieved (2026-12-15): X 8.7e-19 m, u 2.6e-16, beta_hat 1.2e-17 relative
    assert np.max(np.abs(r.X - X_ref)) <= 1e-15
    assert np.max(np.abs(r.u - u_ref)) <= 1e-14 * max(1.0, np.max(np.abs(u_ref)))
    assert np.max(np.abs(r.beta_hat - beta_ref)) <= 1e-15 * np.max(np.abs(beta_ref))
    np.testing.assert_array_equal(r.theta_hat[:, 18:], 0.0)  # unused in base mode


def test_high_frequency_with_zero_delta_is_smc(model):
    rng = np.random.default_rng(8)
    smc = Controller(model, "smc")
    hf = Controller(model, "high_frequency", delta=0.0)
    for x in random_poses(rng, 200):
        args = [x, rng.normal(size=3), x + 0.01 * rng.normal(size=3), rng.normal(size=3),
                rng.normal(size=3)]
        # achieved: equal bit for bit (2026-12-15); a few eps allowed
        np.testing.assert_allclose(hf.step(*args), smc.step(*args), rtol=1e-14, atol=0)
    a = simulate(model, variant="smc", duration=0.5)
    b = simulate(model, variant="high_frequency", duration=0.5, delta=0.0)
    # achieved: max |du| = 2.8e-14 N with |u| up to 435 N (6.5e-17 of it)
    assert np.max(np.abs(b.u - a.u)) <= 5e-15 * np.max(np.abs(a.u))


@pytest.mark.parametrize("variant", VARIANTS)
def test_default_scenario_converges(model, variant):
    r = simulate(model, variant=variant)
    assert r.ok, r.reason
    assert r.t[-1] == pytest.approx(8.0 - 1e-3)
    for name, series in r.series.items():
        assert np.all(np.isfinite(series)), name
    initial = np.abs(r.e[0])
    last = np.abs(r.e[r.t >= 4.0]).max(axis=0)
    # achieved (2026-12-15) initial / last, z alpha beta: SMC 144 296 770, HG 133 261 814,
    # HF 128 242 742
    assert np.all(last < initial / 100), (initial / last)


@pytest.mark.parametrize("parameters", ["standard", "base"])
def test_adaptation_identifies_the_base_combinations(model, theta, parameters):
    """No disturbance, persistently exciting trajectory: Y_stack (theta_hat - theta) shrinks;
    with the base-parameter law, Y_b,stack (beta_hat - beta), the same quantity."""
    from prm_sync.identification import base_regressor

    rng = np.random.default_rng(0)
    X = random_poses(rng, 60)
    args = [rng.normal(size=(60, 3)) for _ in range(3)]
    Y_stack = model.regressor(X, *args).reshape(-1, 36)
    Yb_stack = base_regressor(model, X, *args).reshape(-1, 18)
    r = simulate(model, variant="high_frequency", noise=0.0, parameters=parameters,
                 trajectory=dict(amplitude=[0.05, 0.2, 0.2], omega=[2.1, 3.3, 4.7]))
    assert r.ok, r.reason
    beta = model.base_parameters(theta)
    if parameters == "standard":
        before = np.linalg.norm(Y_stack @ (r.theta_hat[0] - theta))
        after = np.linalg.norm(Y_stack @ (r.theta_hat[-1] - theta))
        # The same identifiable error seen through the base parameters.
        np.testing.assert_allclose(np.linalg.norm(Yb_stack @ (r.beta_hat[-1] - beta)), after,
                                   rtol=1e-12)  # achieved: equal
    else:
        before = np.linalg.norm(Yb_stack @ (r.beta_hat[0] - beta))
        after = np.linalg.norm(Yb_stack @ (r.beta_hat[-1] - beta))
    # achieved (2026-12-15): 386.9 -> 16.48 (23.5x, standard law), -> 16.42 (23.6x, base law)
    assert after < before / 20, (before, after, before / after)


def test_bad_controller_settings_are_rejected(model):
    with pytest.raises(ValueError, match="variant: expected one of"):
        Controller(model, "pid")
    with pytest.raises(ValueError, match="PRM_ERR_DOMAIN"):
        Controller(model, "high_gain", delta=0.0)
    with pytest.raises(ValueError, match="unknown controller setting"):
        Controller(model, "smc", kappa=1.0)
    with pytest.raises(ValueError, match="period: must be positive"):
        simulate(model, period=-1e-4)


def test_duration_must_be_a_whole_number_of_periods(model):
    with pytest.raises(ValueError, match="whole number of periods"):
        simulate(model, duration=0.00025)
    assert simulate(model, duration=0.0003).stop_step == 3


def test_c_checks_the_settings_with_the_bounds_table(model):
    """prm_controller_init refuses what the one bounds table refuses (Python rejects the same
    values before C sees them): a negative K, a zero Lambda, a negative Gamma."""
    from prm_sync.config.settings import BOUNDS

    params = Controller(model).params
    theta0 = ffi.new("double[]", list(model.theta))
    state = ffi.new("prm_controller_state *")
    assert lib.prm_controller_init(params, theta0, state) == 0
    for field, index, value in (("K", 1, -300.0), ("Lambda", 0, 0.0), ("Gamma", 5, -1e-3),
                                ("rho", None, -1.0), ("s_min", None, 0.0)):
        bad = ffi.new("prm_controller_params *", params[0])
        if index is None:
            setattr(bad, field, value)
        else:
            getattr(bad, field)[index] = value
        assert lib.prm_controller_init(bad, theta0, state) == lib.PRM_ERR_DOMAIN, field
        name = {"s_min": "smc_s_min"}.get(field, field)
        assert BOUNDS[name].problem([value] if index is not None else value) is not None
        with pytest.raises(ValueError, match=f"{field}: "):
            vec = list(getattr(params, field)) if index is not None else None
            if vec is not None:
                vec[index] = value
            Controller(model, **{field: vec if vec is not None else value})


def test_controller_step_checks_the_desired_pose(model):
    c = Controller(model)
    X = np.array([0.75, 0.0, 0.0])
    z = np.zeros(3)
    with pytest.raises(ValueError, match="desired pose X_d .* outside the workspace") as err:
        c.step(X, z, np.array([0.75, 1.45, 0.0]), z, z)  # |alpha_d| > alpha_max
    assert err.value.status == lib.PRM_ERR_DOMAIN
    before = c.theta_hat
    with pytest.raises(ValueError, match="stroke"):
        c.step(X, z, np.array([3.0, 0.0, 0.0]), z, z)  # X_d far outside the stroke
    np.testing.assert_array_equal(c.theta_hat, before)  # the state is unchanged
    assert c.step(X, z, X, z, z).shape == (model.n_q,)


def test_high_frequency_without_robust_gain(model, sym, cfg):
    """rho = 0 and delta = 0: AS-High-Frequency's robust term is off (it was 0/0 = NaN);
    the C loop equals the numpy reference with the same settings."""
    import dataclasses

    from reference.numpy_loop import closed_loop

    r = simulate(model, variant="high_frequency", duration=0.02, rho=0.0, delta=0.0)
    assert r.ok, r.reason
    c0 = dataclasses.replace(cfg.controller, rho=0.0, delta=0.0)
    ref = closed_loop(sym, dataclasses.replace(cfg, controller=c0), 200,
                      variant="high_frequency")
    np.testing.assert_allclose(r.stop_X, ref.X, rtol=0, atol=1e-15)  # achieved: equal


def test_epsddot_zero_is_what_it_says(model, sym, cfg):
    """epsddot = "zero" drops the acceleration estimate: the C loop equals the numpy reference
    with the same setting, and differs from the backward-difference run."""
    import dataclasses

    from reference.numpy_loop import closed_loop

    n = 2000
    zero = simulate(model, duration=n * cfg.simulation.period, epsddot="zero")
    backward = simulate(model, duration=n * cfg.simulation.period)
    assert zero.ok and backward.ok
    c0 = dataclasses.replace(cfg.controller, epsddot="zero")
    ref = closed_loop(sym, dataclasses.replace(cfg, controller=c0), n)
    np.testing.assert_allclose(zero.stop_X, ref.X, rtol=0, atol=1e-15)  # achieved: equal
    np.testing.assert_allclose(zero.stop_Xdot, ref.Xdot, rtol=0, atol=1e-15)  # achieved: equal
    assert np.abs(zero.stop_Xdot - backward.stop_Xdot).max() > 1e-6
