"""The choices the paper leaves open, as settings: each changes the run as specified, the C loop
with each equals the numpy reference (tests/reference/numpy_loop.py), and they are accepted by
the configuration, simulate(), sweep specs and the command line."""

import dataclasses
import math

import numpy as np
import pytest
from reference.numpy_loop import closed_loop, normal_pairs, splitmix64

from prm_sync import Model, config, simulate, simulate_many
from prm_sync.library import builtin
from prm_sync.simulation import Controller

ffi, lib = builtin().ffi, builtin().lib
SHORT = 0.2  # s: the C loop against the numpy loop


@pytest.fixture(scope="module")
def model():
    return Model()


def same_run(a, b):
    """Every logged series of two results is identical (bit for bit)."""
    assert a.ok and b.ok, (a.reason, b.reason)
    assert set(a.series) == set(b.series)
    for k in a.series:
        np.testing.assert_array_equal(a.series[k], b.series[k], err_msg=k)


# -- each setting changes the run as specified ------------------------------------------------

def test_defaults_are_todays_run(model, cfg):
    s, c = cfg.simulation, cfg.controller
    assert (s.disturbance_space, s.disturbance_hold, c.smc_norm) == ("task", 0.0, "euclidean")
    assert s.sensor_noise_X == s.sensor_noise_Xdot == (0.0, 0.0, 0.0)
    today = simulate(model, variant="smc", duration=SHORT)
    same_run(simulate(model, variant="smc", duration=SHORT, disturbance_space="task",
                      disturbance_hold=0.0, sensor_noise_X=[0.0] * 3, sensor_noise_Xdot=0.0,
                      smc_norm="euclidean"), today)


def test_joint_disturbance_of_amplitude_zero_is_no_disturbance(model):
    none = simulate(model, variant="high_frequency", duration=SHORT, noise=0.0)
    joint = simulate(model, variant="high_frequency", duration=SHORT, noise=0.0,
                     disturbance_space="joint")
    same_run(joint, none)
    assert not np.any(none.tau_d)
    # ... and with an amplitude it is another run
    j5 = simulate(model, variant="high_frequency", duration=SHORT, disturbance_space="joint")
    assert np.max(np.abs(j5.X - none.X)) > 1e-7


def test_hold_of_one_period_is_todays_disturbance(model, cfg):
    today = simulate(model, variant="high_gain", duration=SHORT)
    same_run(simulate(model, variant="high_gain", duration=SHORT,
                      disturbance_hold=cfg.simulation.period), today)


def test_a_held_disturbance_changes_only_at_multiples_of_the_hold(model):
    r = simulate(model, variant="high_gain", duration=SHORT, disturbance_hold=0.01, log_every=1)
    changes = np.flatnonzero(np.any(np.diff(r.tau_d, axis=0) != 0, axis=1)) + 1
    np.testing.assert_array_equal(changes, np.arange(100, 2000, 100))
    # the draws are today's stream, consumed once per hold: the first three periods of today
    today = simulate(model, variant="high_gain", duration=SHORT, log_every=1)
    np.testing.assert_array_equal(r.tau_d[::100][:3], today.tau_d[:3])


def test_zero_sensor_noise_is_today(model):
    today = simulate(model, variant="smc", duration=SHORT)
    same_run(simulate(model, variant="smc", duration=SHORT, sensor_noise_X=[0, 0, 0],
                      sensor_noise_Xdot=[0, 0, 0]), today)


def test_sensor_noise_is_what_the_controller_sees(model, cfg):
    """The controller saw X + n_X (its e is X_d - (X + n_X)); n_X is the seeded Gaussian stream
    seeded with seed + 2^63; the plant's disturbance draws are unchanged."""
    std = np.array([1e-5, 2e-4, 3e-4])
    r = simulate(model, variant="high_frequency", duration=SHORT, log_every=1,
                 sensor_noise_X=std, sensor_noise_Xdot=[1e-3, 1e-2, 1e-2])
    today = simulate(model, variant="high_frequency", duration=SHORT, log_every=1)
    np.testing.assert_array_equal(r.tau_d, today.tau_d)  # the disturbance's own stream
    seen = r.X_d - r.e  # what the controller saw
    state = (cfg.simulation.seed + (1 << 63)) % (1 << 64)
    expected = []
    for _ in range(r.t.size):
        state, n = normal_pairs(state, 6)
        expected.append(n[:3])
    np.testing.assert_allclose(seen - r.X, std * np.array(expected), rtol=0, atol=1e-14)
    # ... Gaussian with the stated deviation
    z = (seen - r.X) / std
    assert abs(np.mean(z)) < 0.1 and abs(np.std(z) - 1) < 0.05
    # the true error is X_d - X, the controller's error e differs
    np.testing.assert_array_equal(r.tracking_error, r.X_d - r.X)
    assert np.max(np.abs(r.tracking_error - r.e)) > 1e-6


def test_normal_pairs_are_box_muller_of_splitmix64():
    state, n = normal_pairs(99, 2)
    s1, u1 = splitmix64(99)
    _, u2 = splitmix64(s1)
    r = math.sqrt(-2 * math.log(1 - u1))
    assert n == [r * math.cos(2 * math.pi * u2), r * math.sin(2 * math.pi * u2)]


def test_componentwise_smc_is_rho_sign_S(model):
    """u_aux = rho sign(S_i) per component (the Euclidean form gives rho S / |S|); the other
    controllers ignore the setting."""
    rng = np.random.default_rng(3)
    euclid, comp = Controller(model, "smc"), Controller(model, "smc", smc_norm="componentwise")
    X = np.array([0.75, 0.05, -0.03])
    J0 = model.jacobian(X)
    for _ in range(20):
        args = [X, rng.normal(size=3), X + 0.01 * rng.normal(size=3), rng.normal(size=3),
                rng.normal(size=3)]
        Fe, Fc = J0.T @ euclid.step(*args), J0.T @ comp.step(*args)
        S = euclid.signals.S
        S = np.array([S[0], S[1], S[2]])
        rho = model.config.controller.rho
        np.testing.assert_allclose(Fc - Fe, rho * np.sign(S) - rho * S / np.linalg.norm(S),
                                   rtol=1e-9, atol=1e-9)
    for v in ("high_gain", "high_frequency"):
        same_run(simulate(model, variant=v, duration=0.05, smc_norm="componentwise"),
                 simulate(model, variant=v, duration=0.05))


# -- the C loop with each setting against the numpy loop ---------------------------------------

CASES = {
    "joint": ("high_frequency", dict(disturbance_space="joint"), dict(disturbance_space="joint")),
    "hold": ("high_gain", dict(disturbance_hold=0.005), dict(hold_periods=50)),
    "sensor": ("smc", dict(sensor_noise_X=[1e-5, 1e-4, 1e-4], sensor_noise_Xdot=1e-3),
               dict(sensor_noise_X=[1e-5, 1e-4, 1e-4], sensor_noise_Xdot=1e-3)),
    "componentwise": ("smc", dict(smc_norm="componentwise"), {}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_c_loop_with_each_setting_equals_numpy_reference(sym, cfg, model, case):
    variant, kwargs, ref_kwargs = CASES[case]
    c = cfg
    if "smc_norm" in kwargs:
        c = dataclasses.replace(cfg, controller=dataclasses.replace(
            cfg.controller, smc_norm=kwargs["smc_norm"]))
    n = int(round(SHORT / cfg.simulation.period))
    ref = closed_loop(sym, c, n, variant=variant, **ref_kwargs)
    r = simulate(model, variant=variant, duration=SHORT, log_every=1, **kwargs)
    assert r.ok, r.reason
    assert np.max(np.abs(r.X - ref.log_X)) <= 1e-9
    assert np.max(np.abs(r.u - ref.log_u)) <= 1e-9 * np.max(np.abs(ref.log_u))
    assert np.max(np.abs(r.theta_hat - ref.log_theta_hat)) <= 1e-9 * np.max(
        np.abs(ref.log_theta_hat))
    # the identification pairs: F_X = J0^T tau_a - tau_d at every sample
    assert np.max(np.abs(r.tau_d - ref.log_tau_d)) <= 1e-9 * max(1.0, np.max(np.abs(
        ref.log_tau_d)))
    assert np.max(np.abs(r.F_X - ref.log_F_X)) <= 1e-9 * np.max(np.abs(ref.log_F_X))
    assert np.max(np.abs(r.Xddot - ref.log_Xddot)) <= 1e-7 * np.max(np.abs(ref.log_Xddot))
    # and the setting did change the run
    assert np.max(np.abs(r.u - simulate(model, variant=variant, duration=SHORT,
                                        log_every=1).u)) > 1e-6


def test_joint_disturbance_log_is_consistent(model):
    """With d on the actuators, the log keeps F_X = J0^T tau_a - tau_d at every sample (tau_d
    = -J0^T d, the task-space equivalent), so identification reads it as before."""
    r = simulate(model, variant="high_frequency", duration=SHORT, disturbance_space="joint")
    J0 = model.jacobian(r.X)
    np.testing.assert_allclose(r.F_X, np.einsum("nij,ni->nj", J0, r.tau_a) - r.tau_d,
                               rtol=0, atol=1e-9)
    assert np.std(r.tau_d[:, 0]) > 2.0  # four U[-5, 5] forces, mostly along z


# -- where the settings are given ----------------------------------------------------------------

def test_config_reads_and_checks_the_open_choices(tmp_path):
    raw = config.load_dict()
    raw["simulation"].update(disturbance_space="joint", disturbance_hold=0.01,
                             sensor_noise_X=[1e-6, 1e-5, 1e-5], sensor_noise_Xdot=[1e-3] * 3)
    raw["controller"]["smc_norm"] = "componentwise"
    cfg = config.from_dict(raw, "t.toml")
    assert (cfg.simulation.disturbance_space, cfg.simulation.disturbance_hold) == ("joint", 0.01)
    assert cfg.simulation.sensor_noise_X == (1e-6, 1e-5, 1e-5)
    assert cfg.controller.smc_norm == "componentwise"
    for section, key, value, match in (
            ("simulation", "disturbance_space", "actuators", "expected one of task, joint"),
            ("simulation", "disturbance_hold", 1.5e-4, "whole number of periods"),
            ("simulation", "disturbance_hold", -0.1, "must not be negative"),
            ("simulation", "sensor_noise_X", [0.0, -1.0, 0.0], "element 1"),
            ("simulation", "sensor_noise_Xdot", [0.0, 0.0], "expected a list of 3"),
            ("controller", "smc_norm", "sign", "expected one of euclidean, componentwise"),
            ("simulation", "sensor_noise", 0.0, "unknown key 'sensor_noise'")):
        bad = config.load_dict()
        bad[section][key] = value
        with pytest.raises(config.ConfigError, match=match) as err:
            config.from_dict(bad, "t.toml")
        assert "t.toml" in str(err.value)
    # an older configuration without them reads with today's defaults
    old = config.load_dict()
    for key in ("disturbance_space", "disturbance_hold", "sensor_noise_X", "sensor_noise_Xdot"):
        del old["simulation"][key]
    del old["controller"]["smc_norm"]
    assert config.from_dict(old) == dataclasses.replace(config.load(), source="<dict>")


def test_simulate_checks_the_open_choices(model):
    for kwargs, match in ((dict(disturbance_space="actuator"), "disturbance_space: expected"),
                          (dict(disturbance_hold=2.5e-4), "whole number of periods"),
                          (dict(disturbance_hold=math.nan), "disturbance_hold: must be finite"),
                          (dict(sensor_noise_X=-1.0), "sensor_noise_X: element 0"),
                          (dict(sensor_noise_Xdot=[1, 2]), "sensor_noise_Xdot: expected"),
                          (dict(smc_norm="l1"), "smc_norm: expected one of"),
                          (dict(theta_hat_scale=1.0, theta_hat0=model.theta), "not both"),
                          (dict(scenario="paper"), "scenario: expected one of")):
        with pytest.raises(ValueError, match=match):
            simulate(model, duration=0.01, **kwargs)


def test_c_refuses_bad_open_choices(model):
    c = Controller(model)
    traj = ffi.new("prm_trajectory *", {"offset": [0.75, 0, 0], "n_terms": [0, 0, 0]})
    X0 = ffi.new("double[]", [0.75, 0.0, 0.0])
    res = ffi.new("prm_sim_result *")
    good = {"n_steps": 10, "noise": 1.0, "seed": 1, "force_max": [1e5] * lib.PRM_N_Q,
            "log_every": 1}
    z = ffi.new("double[]", 3)
    s = ffi.new("prm_sim_settings *", good)
    assert lib.prm_simulate(model.c_model, c.params, c.state, traj, s, X0, z, ffi.NULL,
                            res) == lib.PRM_OK
    for field, value in (("disturbance_space", 2), ("disturbance_space", -1),
                         ("disturbance_hold", -1), ("sensor_noise_X", [0, math.nan, 0]),
                         ("sensor_noise_Xdot", [0, 0, -1e-3]),
                         ("sensor_noise_X", [math.inf, 0, 0])):
        s = ffi.new("prm_sim_settings *", dict(good, **{field: value}))
        assert lib.prm_simulate(model.c_model, c.params, c.state, traj, s, X0, z, ffi.NULL,
                                res) == lib.PRM_ERR_DOMAIN, (field, value)
    p = ffi.new("prm_controller_params *", c.params[0])
    p.smc_norm = 2
    th = ffi.new("double[]", list(model.theta))
    assert lib.prm_controller_init(p, th, ffi.new("prm_controller_state *")) == (
        lib.PRM_ERR_DOMAIN)


def test_sweep_specs_set_the_open_choices(tmp_path, model):
    from prm_sync import sweep
    from prm_sync.sweep.runs import simulate_task

    spec = tmp_path / "s.toml"
    spec.write_text("""
[fixed]
duration = 0.05
sensor_noise_X = [1e-6, 1e-5, 1e-5]
[grid]
disturbance_space = ["task", "joint"]
disturbance_hold = [0.0, 0.01]
smc_norm = ["euclidean", "componentwise"]
""")
    tasks = sweep.expand(sweep.load_spec(spec))
    assert len(tasks) == 8
    t = next(t for t in tasks if t["settings"]["disturbance_space"] == "joint"
             and t["settings"]["disturbance_hold"] == 0.01
             and t["settings"]["smc_norm"] == "componentwise")
    assert t["settings"]["sensor_noise_Xdot"] == [0.0, 0.0, 0.0]  # the configured default
    r = simulate_task(t)
    given = dict(model=model, variant="smc", duration=0.05, disturbance_space="joint",
                 disturbance_hold=0.01, smc_norm="componentwise",
                 sensor_noise_X=[1e-6, 1e-5, 1e-5], theta_hat_scale=0.7)
    # A sweep runs in lockstep: bit for bit the lockstep run, and the single run to rounding
    # (the lane kernels may contract to FMA where the single-point ones do not).
    same_run(r, simulate_many([given])[0])
    single = simulate(**given)
    for k in r.series:
        np.testing.assert_allclose(r.series[k], single.series[k], rtol=1e-9, atol=1e-12,
                                   err_msg=k)
    bad = tmp_path / "b.toml"
    bad.write_text('[grid]\ndisturbance_space = ["task", "legs"]\n')
    with pytest.raises(ValueError, match="disturbance_space"):
        sweep.load_spec(bad)


def test_command_line_passes_the_open_choices(tmp_path, model):
    from prm_sync.cli import main
    from prm_sync.results import SimulationResult

    assert main(["simulate", "--controller", "smc", "--duration", "0.05", "--out",
                 str(tmp_path), "--disturbance-space", "joint", "--disturbance-hold", "0.002",
                 "--sensor-noise-X", "1e-5", "--sensor-noise-Xdot", "1e-3", "1e-2", "1e-2",
                 "--smc-norm", "componentwise", "--theta-hat-scale", "0.9",
                 "--gamma", "1", "0.01", "0.01", "0.01"]) == 0
    saved = SimulationResult.load(tmp_path / "smc.npz")
    same_run(saved, simulate(model, variant="smc", duration=0.05, disturbance_space="joint",
                             disturbance_hold=0.002, sensor_noise_X=1e-5,
                             sensor_noise_Xdot=[1e-3, 1e-2, 1e-2], smc_norm="componentwise",
                             theta_hat_scale=0.9, Gamma=[1, 0.01, 0.01, 0.01]))
    assert main(["simulate", "--controller", "smc", "--duration", "0.05", "--out",
                 str(tmp_path), "--disturbance-hold", "0.00015"]) == 2


def test_the_example_sweep_of_the_open_choices_expands():
    from conftest import ROOT

    from prm_sync import sweep

    tasks = sweep.expand(sweep.load_spec(ROOT / "examples" / "sweep_open_choices.toml"))
    assert len(tasks) == 72
    assert {t["settings"]["disturbance_hold"] for t in tasks} == {0.0, 0.01, 0.1}
