"""What long runs need (README "Long runs"): controller.sigma, the leakage (sigma-modification)
of the adaptive law theta_hat_dot = Gamma Y^T S - sigma (theta_hat - theta_hat(0)), default 0
(the paper's law), checked by the bounds table, the config reader, the keywords and C, and the
C loop against the numpy reference; and `prm-sync simulate --log-every`.

The long runs themselves are benchmarks (benchmarks/soak.py, benchmarks/long_runs.py), not
tests."""

import copy
import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from reference.numpy_loop import closed_loop

from prm_sync import Model
from prm_sync.config import ConfigError, from_dict, load, load_dict
from prm_sync.errors import Status
from prm_sync.simulation import Controller, controller_params, simulate


@pytest.fixture(scope="module")
def model():
    return Model()


def with_sigma(cfg, sigma):
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, sigma=sigma))


def test_default_is_zero_and_the_key_is_optional():
    assert load().controller.sigma == 0.0
    raw = load_dict()
    assert "sigma" in raw["controller"]
    del raw["controller"]["sigma"]
    assert from_dict(raw).controller.sigma == 0.0
    raw["controller"]["sigma"] = 0.25
    assert from_dict(raw).controller.sigma == 0.25


@pytest.mark.parametrize(("value", "expect"), [
    (-0.1, "[controller.sigma] = -0.1: must not be negative"),
    ("0.1", "expected a number"),
    (float("inf"), "must be finite"),
    (2e4, "sigma * simulation.period must not exceed 1"),  # period 1e-4
])
def test_bad_sigma_in_the_configuration(value, expect):
    raw = copy.deepcopy(load_dict())
    raw["controller"]["sigma"] = value
    with pytest.raises(ConfigError, match="my_robot.toml: ") as err:
        from_dict(raw, "my_robot.toml")
    assert expect in str(err.value)


def test_bad_sigma_keywords(model):
    for value, expect in ((-1.0, "sigma: must not be negative"), (float("nan"), "must be finite"),
                          (1.5e4, "sigma \\* period must not exceed 1")):
        with pytest.raises(ValueError, match=expect):
            Controller(model, "smc", sigma=value)
    with pytest.raises(ValueError, match="sigma \\* period"):
        simulate(model, duration=0.01, period=1e-3, sigma=1001.0)
    assert controller_params(model, "smc", sigma=1e4).sigma == 1e4  # sigma dt = 1 accepted


def test_c_checks_sigma_and_the_leakage_target(model):
    ffi, lib = model.ffi, model.lib
    th0 = 0.7 * model.theta
    state = ffi.new("prm_controller_state *")
    for sigma, status in ((0.0, Status.OK), (1e4, Status.OK), (float("nan"), Status.ERR_NONFINITE),
                          (float("inf"), Status.ERR_NONFINITE), (-1e-3, Status.ERR_DOMAIN),
                          (1.0001e4, Status.ERR_DOMAIN)):
        p = controller_params(model, "smc")
        p.sigma = sigma
        assert lib.prm_controller_init(p, ffi.from_buffer("double[]", th0), state) == status, sigma
    # prm_controller_init keeps the initial estimate as the target of the leakage ...
    p = controller_params(model, "smc", sigma=1.0)
    assert lib.prm_controller_init(p, ffi.from_buffer("double[]", th0), state) == Status.OK
    np.testing.assert_array_equal(ffi.unpack(state.theta_hat0, model.n_theta), th0)
    # ... and a step refuses a state whose target is not finite (state unchanged).
    state.theta_hat0[3] = float("nan")
    X, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    tau = ffi.new("double[4]")
    args = [ffi.from_buffer("double[]", a) for a in (X, zero, X, zero, zero)]
    assert lib.prm_controller_step(model.c_model, p, state, *args, tau, ffi.NULL) == \
        Status.ERR_NONFINITE


def test_zero_sigma_is_the_papers_law_bit_for_bit(model):
    a = simulate(model, variant="smc", duration=0.3)
    b = simulate(model, variant="smc", duration=0.3, sigma=0.0)
    for k in a.series:
        np.testing.assert_array_equal(a.series[k], b.series[k], err_msg=k)


def test_leakage_without_adaptation_relaxes_to_the_initial_estimate(model):
    """Gamma = 0: theta_hat - theta_hat0 decays as (1 - sigma dt)^k, from a start away from it
    (a controller state continued with another target)."""
    c = Controller(model, "smc", Gamma=[0.0] * 4, sigma=50.0)
    th0 = c.theta_hat.copy()
    for j in range(model.n_theta):
        c.state.theta_hat[j] = th0[j] + 1.0
    X, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    for _ in range(10):
        c.step(X, zero, X, zero, zero)
    np.testing.assert_allclose(c.theta_hat - th0, (1 - 50.0 * 1e-4) ** 10, rtol=1e-12)


@pytest.mark.parametrize(("variant", "parameters"),
                         [("smc", "standard"), ("high_frequency", "base")])
def test_c_loop_with_leakage_equals_numpy_reference(sym, cfg, model, variant, parameters):
    sigma = 2.0  # 1/s: over 0.2 s the leakage removes a third of the adaptation
    n = int(round(0.2 / cfg.simulation.period))
    base = None
    if parameters == "base":
        from prm_sync.codegen import base_parameters as bp

        base = bp.compute(sym["regressor"])
        bp.add_functions(sym, base)
    ref = closed_loop(sym, with_sigma(cfg, sigma), n, variant=variant, noise=5.0,
                      seed=cfg.simulation.seed, base=base)
    r = simulate(model, variant=variant, duration=0.2, noise=5.0, log_every=1, sigma=sigma,
                 parameters=parameters)
    assert r.ok, r.reason
    n_est = ref.log_theta_hat.shape[1]
    est = r.theta_hat[:, :n_est]
    # achieved (2026-12-25): X 3.5e-18 m, u 9.2e-16 and theta_hat 4.0e-16 relative (as the
    # loop without leakage, tests/test_controller.py): the bounds are within 100 times of them
    assert np.max(np.abs(r.X - ref.log_X)) <= 1e-15
    assert np.max(np.abs(r.u - ref.log_u)) <= 2e-14 * max(1.0, np.max(np.abs(ref.log_u)))
    assert np.max(np.abs(est - ref.log_theta_hat)) <= 2e-14 * np.max(np.abs(ref.log_theta_hat))
    # The leakage is visible: far from the law without it, and toward the initial estimate.
    r0 = simulate(model, variant=variant, duration=0.2, noise=5.0, log_every=1,
                  parameters=parameters)
    moved0 = np.abs(r0.theta_hat[-1] - r0.theta_hat[0]).max()
    moved = np.abs(r.theta_hat[-1] - r.theta_hat[0]).max()
    assert np.abs(r.theta_hat[-1] - r0.theta_hat[-1]).max() > 1e-3 * moved0
    assert moved < moved0


def test_cli_log_every(tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "prm_sync", "simulate", "--controller",
                               "smc", "--out", str(tmp_path), *args], capture_output=True,
                              text=True, timeout=300)

    res = cli("--duration", "0.5", "--log-every", "101")
    assert res.returncode == 0, res.stderr
    from prm_sync.results import SimulationResult

    r = SimulationResult.load(tmp_path / "smc.npz")
    assert r.t.size == 50 and r.t[1] == pytest.approx(0.0101)
    for bad in ("0", "1.5", "x"):
        res = cli("--duration", "0.01", "--log-every", bad)
        assert res.returncode == 2 and "--log-every" in res.stderr, (bad, res.stderr)
        assert "Traceback" not in res.stderr
