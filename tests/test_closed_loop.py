"""The controller around any plant (issue 27, part 2): the scenario object (prm_sync.Scenario),
the closed-loop driver (prm_sync.drive) and simulate(disturbance=...), each against an
independent reference: simulate itself for the driver around the model's own plant, a numpy
splitmix64 and Box-Muller written from their definitions for the draws, the configuration's
numpy trajectory for the desired motion."""

from __future__ import annotations

import numpy as np
import pytest
from example_robots import robot

from prm_sync import Controller, Model, ModelPlant, Scenario, Status, drive, simulate
from prm_sync.errors import ModelError, RunStopped
from prm_sync.simulation import Stop, simulate_many

VARIANTS = ("smc", "high_gain", "high_frequency")
#: The disturbance settings the driver must reproduce (0.02 s: 200 periods).
SETTINGS = {
    "task": dict(noise=10.0, seed=3),
    "joint": dict(noise=10.0, seed=4, disturbance_space="joint"),
    "hold": dict(noise=10.0, seed=5, disturbance_hold=0.0007),
    "sensor": dict(noise=5.0, seed=6, sensor_noise_X=1e-5, sensor_noise_Xdot=1e-4),
}
MASK = (1 << 64) - 1


def splitmix64(seed: int, n: int) -> np.ndarray:
    """n uniform draws in [0, 1) of splitmix64 (Steele, Lea, Flood 2014), 53-bit mantissa."""
    out, state = np.empty(n), seed & MASK
    for i in range(n):
        state = (state + 0x9E3779B97F4A7C15) & MASK
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        z ^= z >> 31
        out[i] = (z >> 11) / 2.0**53
    return out


def assert_same_run(a, b) -> None:
    assert set(a.series) == set(b.series)
    for k in b.series:
        assert np.array_equal(a.series[k], b.series[k]), k
    assert (a.status, a.stop_step, a.stop_time) == (b.status, b.stop_step, b.stop_time)
    assert np.array_equal(a.stop_X, b.stop_X) and np.array_equal(a.stop_Xdot, b.stop_Xdot)
    assert np.array_equal(a.stop_tau_a, b.stop_tau_a)
    assert a.reason == b.reason


@pytest.mark.parametrize("name", ["2rpu_2spr", "3rps", "6ups"])
def test_driver_around_the_model_plant_is_simulate(name: str) -> None:
    _, model, _ = robot(name)
    for variant in VARIANTS:
        for label, kw in SETTINGS.items():
            sc = Scenario(model, duration=0.02, variant=variant, **kw)
            got = sc.drive(ModelPlant(model))
            want = simulate(model, duration=0.02, variant=variant, **kw)
            assert want.ok and len(want.t) > 0, (variant, label)
            assert_same_run(got, want)


def test_disturbance_draws_are_splitmix64() -> None:
    model = Model()
    sc = Scenario(model, duration=0.01, noise=7.0, seed=11)
    u = splitmix64(11, sc.n_steps * model.n_x).reshape(sc.n_steps, model.n_x)
    assert np.array_equal(sc.disturbance(), 7.0 * (2.0 * u - 1.0))
    sc = Scenario(model, duration=0.01, noise=7.0, seed=12, disturbance_space="joint")
    u = splitmix64(12, sc.n_steps * model.n_q).reshape(sc.n_steps, model.n_q)
    assert np.array_equal(sc.disturbance(), 7.0 * (2.0 * u - 1.0))
    # held 4 periods: a draw at k = 0, 4, 8, ... and kept in between
    sc = Scenario(model, duration=0.01, noise=7.0, seed=13, disturbance_hold=0.0004)
    n_draws = -(-sc.n_steps // 4)
    u = 7.0 * (2.0 * splitmix64(13, n_draws * model.n_x).reshape(n_draws, model.n_x) - 1.0)
    assert np.array_equal(sc.disturbance(per_draw=True), u)
    assert np.array_equal(sc.disturbance(), np.repeat(u, 4, axis=0)[:sc.n_steps])


def test_sensor_noise_is_box_muller_of_the_second_stream() -> None:
    sx, sv = np.array([1e-5, 2e-5, 3e-5]), np.array([1e-4, 2e-4, 3e-4])
    sc = Scenario(duration=0.005, seed=9, sensor_noise_X=sx, sensor_noise_Xdot=sv)
    nX, nV = sc.sensor_noise()
    u = splitmix64(9 + 2**63, sc.n_steps * 6).reshape(sc.n_steps, 3, 2)  # 3 pairs a period
    r = np.sqrt(-2.0 * np.log(1.0 - u[..., 0]))
    a = 2.0 * np.pi * u[..., 1]
    n = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1).reshape(sc.n_steps, 6)
    np.testing.assert_allclose(nX, sx * n[:, :3], rtol=1e-14, atol=0)
    np.testing.assert_allclose(nV, sv * n[:, 3:], rtol=1e-14, atol=0)
    # the disturbance stream is not touched by the sensor noise
    assert np.array_equal(sc.disturbance(), Scenario(duration=0.005, seed=9).disturbance())


def test_replayed_disturbance_reproduces_and_changes_the_run() -> None:
    for kw in (SETTINGS["task"], SETTINGS["joint"], SETTINGS["sensor"]):
        sc = Scenario(duration=0.03, **kw)
        d = sc.disturbance()
        ref = simulate(duration=0.03, **kw)
        assert_same_run(simulate(duration=0.03, disturbance=d, **kw), ref)
        changed = d.copy()
        changed[150] += 1.0
        other = simulate(duration=0.03, disturbance=changed, **kw)
        assert other.settings["disturbance"] == "given"
        # the same until the changed period (sample 15 logs period 150: its force differs)
        assert np.array_equal(other.e[:16], ref.e[:16])
        assert np.array_equal(other.tau_d[:15], ref.tau_d[:15])
        assert not np.array_equal(other.tau_d[15], ref.tau_d[15])
        assert not np.array_equal(other.e[16:], ref.e[16:])
    # per draw with the hold, and through simulate_many's lanes
    kw = SETTINGS["hold"]
    sc = Scenario(duration=0.03, **kw)
    ref = simulate(duration=0.03, **kw)
    assert_same_run(simulate(duration=0.03, disturbance=sc.disturbance(per_draw=True), **kw), ref)
    many = simulate_many([dict(duration=0.03, **kw),
                          dict(duration=0.03, disturbance=sc.disturbance(), **kw)])
    assert_same_run(many[1], many[0])
    # the noise amplitude does not scale a given disturbance
    assert_same_run(simulate(duration=0.03, disturbance=sc.disturbance(), **dict(kw, noise=0.0)),
                    ref)


def test_replayed_disturbance_in_the_driver() -> None:
    model = Model()
    d = np.zeros((200, model.n_q))
    d[:, 0] = 25.0  # a constant push on the first actuator, against none
    kw = dict(duration=0.02, disturbance_space="joint")
    pushed = drive(ModelPlant(model), model, disturbance=d, **kw)
    assert_same_run(pushed, simulate(model, disturbance=d, **kw))
    assert not np.array_equal(pushed.e, simulate(model, noise=0.0, **kw).e)


def test_desired_motion_is_the_c_trajectory() -> None:
    for name in ("2rpu_2spr", "3rps"):
        _, model, _ = robot(name)
        sc = Scenario(model, duration=0.01)
        ffi, lib = model.ffi, model.lib
        t = np.array([0.0, 0.123, 1.5, 7.9])
        got = sc.desired(t)
        assert got.X_d.shape == (4, model.n_x)
        ref = model.config.trajectory.evaluate(t)  # numpy, from the configuration
        for i, ti in enumerate(t):
            want = [np.empty(model.n_x) for _ in range(3)]
            assert lib.prm_trajectory_eval(sc.plan().traj, ti,
                                           *(ffi.from_buffer("double[]", w) for w in want)) == 0
            one = sc.desired(float(ti))
            for j in range(3):
                assert one[j].shape == (model.n_x,)
                assert np.array_equal(one[j], want[j]) and np.array_equal(got[j][i], want[j])
                np.testing.assert_allclose(got[j][i], ref[j][i], rtol=1e-14, atol=1e-14)
    assert np.array_equal(sc.X0, sc.desired(0.0).X_d + model.config.simulation.initial_offset)


def test_scenario_start_and_estimate() -> None:
    model = Model()
    sc = Scenario(model, duration=0.01, initial_offset=[0.001, 0.002, -0.003],
                  theta_hat_scale=0.5)
    assert np.array_equal(sc.X0, np.array([0.75, 0, 0]) + [0.001, 0.002, -0.003])
    assert np.array_equal(sc.Xdot0, np.zeros(3))
    assert np.array_equal(sc.theta_hat0, 0.5 * model.config.theta())
    assert np.array_equal(sc.controller().theta_hat, sc.theta_hat0)
    assert sc.n_steps == 100 and np.array_equal(sc.t, np.arange(100) * 1e-4)


def test_stops_are_those_of_simulate() -> None:
    model = Model()
    cases = {
        Status.ERR_SATURATED: dict(force_max=50.0),
        Status.ERR_SINGULAR_ALPHA: dict(Xdot0=[0.0, 30.0, 0.0], force_max=1e12),
        # a controller too weak to hold the platform: it falls out of the stroke
        Status.ERR_STROKE: dict(K=[1e-3] * 3, rho=0.0, Lambda=[1e-3] * 3, Gamma=[0, 0, 0, 0],
                                theta_hat_scale=1e-6, duration=0.3),
    }
    for status, kw in cases.items():
        kw = dict(dict(duration=0.05), **kw)
        want = simulate(model, **kw)
        assert want.status == status, (status, want.reason)
        got = drive(ModelPlant(model), model, **kw)
        assert_same_run(got, want)
        assert got.status == status and not got.ok
    sc = Scenario(model, duration=0.05)
    stop = Stop()
    stop.set()
    r = sc.drive(ModelPlant(model), stop)
    assert r.status == Status.ERR_INTERRUPTED and r.stop_step == 0 and len(r.t) == 0
    assert_same_run(r, sc.simulate(stop))


def test_per_actuator_force_limits_stop_the_driver_as_simulate() -> None:
    """A configuration with one force limit per actuator: the driver stops at the period
    where actuator 1 exceeds its own limit (53 N), as simulate does, and not where the
    others pass 53 N."""
    from prm_sync import config

    data = config.load_dict()
    data["limits"]["force_max"] = [53.0, 1e5, 1e5, 1e5]
    model = Model(config.from_dict(data, "four.toml"))
    kw = dict(duration=0.05, noise=0.0, initial_offset=[0.0, 0.0, 0.0], log_every=1)
    sc = Scenario(model, **kw)
    np.testing.assert_array_equal(sc.force_max, [53.0, 1e5, 1e5, 1e5])
    want = simulate(model, **kw)
    assert want.status == Status.ERR_SATURATED
    assert np.abs(want.tau_a[:, 1:]).max() > 53.0  # the others passed 53 N before
    got = drive(ModelPlant(model), model, **kw)
    assert_same_run(got, want)


def test_a_diverging_plant_stops_where_it_diverged() -> None:
    model = Model()
    calls = []

    def plant(X, Xdot, tau, tau_d, dt):
        calls.append(1)
        if len(calls) == 37:
            return X * np.nan, Xdot
        return ModelPlant(model).step(X, Xdot, tau, tau_d, dt)

    r = drive(plant, model, duration=0.01)
    ref = simulate(model, duration=0.01)
    assert r.status == Status.ERR_NONFINITE_OUTPUT and r.stop_step == 36
    # where period 36 started: the state simulate reaches after 36 periods
    assert np.array_equal(r.stop_X, simulate(model, duration=0.0036).stop_X)
    assert "diverged" in r.reason
    assert np.array_equal(r.e, ref.e[:4])  # logged at periods 0, 10, 20, 30


def test_the_plant_receives_the_documented_arguments() -> None:
    model = Model()
    seen = []

    class Recorder:
        def reset(self, X0, Xdot0):
            seen.append(("reset", X0, Xdot0))

        def step(self, X, Xdot, tau, tau_d, dt):
            seen.append((X, Xdot, tau, tau_d, dt))
            return ModelPlant(model).step(X, Xdot, tau, tau_d, dt)

    for space in ("task", "joint"):
        seen.clear()
        sc = Scenario(model, duration=0.002, noise=10.0, disturbance_space=space)
        r = sc.drive(Recorder())
        assert seen[0][0] == "reset" and np.array_equal(seen[0][1], sc.X0)
        steps = seen[1:]
        assert len(steps) == sc.n_steps and all(s[4] == sc.period for s in steps)
        d = sc.disturbance()
        for k in (0, 10):  # the logged samples: tau_a of the log, the draws of the scenario
            X, Xdot, tau, tau_d, _ = steps[k]
            assert np.array_equal(X, r.X[k // 10]) and np.array_equal(Xdot, r.Xdot[k // 10])
            if space == "task":
                assert np.array_equal(tau, r.tau_a[k // 10]) and np.array_equal(tau_d, d[k])
            else:
                assert np.array_equal(tau, r.tau_a[k // 10] + d[k])
                assert np.array_equal(tau_d, np.zeros(3))
            # the logged F_X is the task force the plant was given, J0^T tau - tau_d
            np.testing.assert_allclose(r.F_X[k // 10], model.jacobian(X).T @ tau - tau_d,
                                       rtol=1e-12, atol=1e-9)


def test_controller_step_raises_run_stopped_with_simulate_statuses() -> None:
    model = Model()
    ctrl = Controller(model)
    X, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    with pytest.raises(RunStopped) as exc:
        ctrl.step([0.75, 1.5, 0.0], zero, X, zero, zero)
    assert exc.value.status == Status.ERR_SINGULAR_ALPHA
    with pytest.raises(RunStopped) as exc:
        ctrl.step(X, zero, [0.75, 1.5, 0.0], zero, zero)
    assert exc.value.status == Status.ERR_DOMAIN and "desired pose" in str(exc.value)
    with pytest.raises(RunStopped) as exc:
        ctrl.step([5.0, 0.0, 0.0], zero, X, zero, zero)
    assert exc.value.status == Status.ERR_STROKE
    with pytest.raises(ModelError) as exc:  # bad input is not a stop
        ctrl.step([np.nan, 0.0, 0.0], zero, X, zero, zero)
    assert not isinstance(exc.value, RunStopped) and exc.value.status == Status.ERR_NONFINITE
    assert isinstance(RunStopped("x", 3), ModelError)  # existing `except ModelError` still holds


def test_c_functions_check_their_arguments() -> None:
    model = Model()
    ffi, lib = model.ffi, model.lib
    sc = Scenario(model, duration=0.01)
    s = sc.plan().c_settings
    buf = np.zeros((200, 3))
    assert lib.prm_sim_draws(ffi.NULL, 1, ffi.NULL, ffi.NULL, ffi.NULL) == Status.ERR_NULL
    assert lib.prm_sim_draws(s, -1, ffi.NULL, ffi.NULL, ffi.NULL) == Status.ERR_DOMAIN
    given = np.zeros((100, 3))
    s.disturbance, s.disturbance_rows = ffi.from_buffer("double[]", given), 100
    assert lib.prm_sim_draws(s, 101, ffi.NULL, ffi.NULL, ffi.NULL) == Status.ERR_DOMAIN
    given[5, 1] = np.inf
    assert lib.prm_sim_draws(s, 100, ffi.from_buffer("double[]", buf), ffi.NULL,
                             ffi.NULL) == Status.ERR_NONFINITE
    p = sc.plan()
    p.c_settings.disturbance, p.c_settings.disturbance_rows = ffi.from_buffer("double[]",
                                                                              given), 99
    assert p.run() == Status.ERR_DOMAIN  # fewer rows than periods: refused before period 0
    p = sc.plan()
    p.c_settings.disturbance, p.c_settings.disturbance_rows = ffi.from_buffer("double[]",
                                                                              given), 100
    assert p.run() == Status.ERR_NONFINITE
    X, Xn, V = np.array([0.75, 0, 0]), np.zeros(3), np.zeros(3)
    args = [ffi.from_buffer("double[]", a) for a in (X, V, np.zeros(4), V)]
    out = [ffi.from_buffer("double[]", a) for a in (Xn, np.zeros(3))]
    assert lib.prm_plant_step(model.c_model, *args, 0.0, *out, ffi.NULL) == Status.ERR_DOMAIN
    assert lib.prm_plant_step(model.c_model, *args, float("nan"), *out,
                              ffi.NULL) == Status.ERR_NONFINITE
    assert lib.prm_plant_step(ffi.NULL, *args, 1e-4, *out, ffi.NULL) == Status.ERR_NULL
    huge = [ffi.from_buffer("double[]", a) for a in (X, V, np.full(4, 1e300), V)]
    assert lib.prm_plant_step(model.c_model, *huge, 1e-4, *out,
                              ffi.NULL) == Status.ERR_NONFINITE_OUTPUT
    assert np.array_equal(Xn, np.zeros(3))  # unchanged on an error
    # the plant step: the free fall of the model's forward dynamics, RK4 to O(dt^5)
    nxt = ModelPlant(model).step(X, V, np.zeros(4), V, 1e-4)
    a0 = model.forward_dynamics(X, V, np.zeros(3))
    np.testing.assert_allclose(nxt[1], 1e-4 * a0, rtol=1e-6, atol=1e-15)
    with pytest.raises(ModelError, match="tau"):
        ModelPlant(model).step(X, V, np.zeros(3), V, 1e-4)


def test_the_controller_options_in_the_driver() -> None:
    """Base parameters, leakage, the componentwise AS-SMC, no epsddot: the same run."""
    model = Model()
    for kw in (dict(parameters="base", variant="high_gain"), dict(sigma=2.0, variant="smc"),
               dict(smc_norm="componentwise", variant="smc", epsddot="zero"),
               dict(log_every=1, theta_hat_scale=1.0, initial_offset=[0.0, 0.01, 0.0])):
        kw = dict(kw, duration=0.02, noise=10.0)
        assert_same_run(drive(ModelPlant(model), model, **kw), simulate(model, **kw))


def test_a_plant_may_stop_the_run() -> None:
    model = Model()

    class Limited:
        def step(self, X, Xdot, tau, tau_d, dt):
            if abs(Xdot[0]) > 0.05:
                raise RunStopped("plant: z velocity limit", Status.ERR_STROKE)
            return ModelPlant(model).step(X, Xdot, tau, tau_d, dt)

    r = drive(Limited(), model, duration=0.05, Xdot0=[0.06, 0.0, 0.0])
    assert r.status == Status.ERR_STROKE and r.stop_step == 0 and not r.ok
    assert len(r.t) == 1  # period 0 was computed and logged before the plant refused it

    class NoStart:
        def reset(self, X0, Xdot0):
            raise RunStopped("plant: not homed", Status.ERR_ILL_CONDITIONED)

        def step(self, *args):
            raise AssertionError("never stepped")

    r = drive(NoStart(), model, duration=0.05)
    assert r.status == Status.ERR_ILL_CONDITIONED and r.stop_step == 0 and len(r.t) == 0


#: Statuses a plant may stop with, including ERR_DOMAIN, which at period 0 of simulate
#: would be "invalid settings", and those with a computed detail (stroke, force, M(X0)).
PLANT_STOPS = (Status.ERR_DOMAIN, Status.ERR_ILL_CONDITIONED, Status.ERR_STROKE,
               Status.ERR_SATURATED)


@pytest.mark.parametrize("status", PLANT_STOPS, ids=lambda s: s.name)
def test_a_plant_stop_is_a_result_with_the_plants_message(status: Status) -> None:
    """reset and step raising RunStopped: a result with that status at that period (the
    run until then is simulate's), whose reason names the plant and carries its message,
    never the reason worked out from the status (e.g. the M(X0) or the stroke text)."""
    model = Model()
    kw = dict(duration=0.006, log_every=1, noise=10.0)
    want = simulate(model, **kw)
    assert want.ok

    class NotHomed:
        def reset(self, X0, Xdot0):
            raise RunStopped("not homed", status)

        def step(self, *args):
            raise AssertionError("never stepped")

    r = drive(NotHomed(), model, **kw)
    assert (r.status, r.stop_step, r.stop_time, len(r.t)) == (status, 0, 0.0, 0) and not r.ok
    assert np.array_equal(r.stop_X, want.X[0]) and np.array_equal(r.stop_Xdot, want.Xdot[0])
    assert r.reason.startswith(f"stopped by the plant's reset (PRM_{status.name}) at t = 0")
    assert r.reason.endswith(": not homed"), r.reason

    class Switch:
        def __init__(self) -> None:
            self.plant, self.k = ModelPlant(model), 0

        def step(self, *args):
            if self.k == 49:
                raise RunStopped("hardware limit switch", status)
            self.k += 1
            return self.plant.step(*args)

    r = drive(Switch(), model, **kw)
    assert (r.status, r.stop_step, len(r.t)) == (status, 49, 50) and not r.ok
    assert r.stop_time == pytest.approx(49 * 1e-4, rel=1e-12)
    for name in ("X", "Xdot", "tau_a", "theta_hat"):  # period 49 was computed and logged
        assert np.array_equal(r.series[name], want.series[name][:50]), name
    assert np.array_equal(r.stop_X, want.X[49]) and np.array_equal(r.stop_tau_a, want.tau_a[49])
    assert r.status_text == "stopped by the plant" and r.detail == "hardware limit switch"
    assert r.reason.startswith(f"stopped by the plant (PRM_{status.name}) at t = 0.0049 s "
                               f"(period 49)"), r.reason
    assert model.status_text(status) not in r.reason
    assert r.reason.endswith(": hardware limit switch")


def test_a_plant_stop_must_be_a_stop_and_other_exceptions_propagate() -> None:
    model = Model()

    def ok_is_no_stop(X, Xdot, tau, tau_d, dt):
        raise RunStopped("go on", Status.OK)

    with pytest.raises(ModelError, match=r"plant: period 0: RunStopped\('go on'\) carries "
                                         r"status PRM_OK, which is not a stop") as exc:
        drive(ok_is_no_stop, model, duration=0.002)
    assert not isinstance(exc.value, RunStopped)

    class Unknown:
        def reset(self, X0, Xdot0):
            raise RunStopped("odd", 999)

        def step(self, *args):
            raise AssertionError("never stepped")

    with pytest.raises(ModelError, match=r"plant: reset: .* status PRM_STATUS_999,"):
        drive(Unknown(), model, duration=0.002)

    def broken(X, Xdot, tau, tau_d, dt):
        raise ValueError("the plant's own bug")

    with pytest.raises(ValueError, match="^the plant's own bug$") as exc2:
        drive(broken, model, duration=0.002)
    assert type(exc2.value) is ValueError  # unchanged, not wrapped


def test_the_model_plants_own_stop_keeps_simulates_reason(monkeypatch) -> None:
    """ModelPlant's own stop (its reset's M(X0) check) keeps simulate's reason; a subclass
    of it is a user's plant, whose stops are the plant's. (C refuses a plant theta that
    would make M(X0) fail, so the check is made to fail here.)"""
    model = Model()

    def refuse(self, X0, Xdot0):
        raise RunStopped("plant: M(X0) is not positive definite", Status.ERR_ILL_CONDITIONED)

    monkeypatch.setattr(ModelPlant, "reset", refuse)
    r = drive(ModelPlant(model), model, duration=0.002)
    assert (r.status, r.stop_step) == (Status.ERR_ILL_CONDITIONED, 0)
    assert r.status_text == model.status_text(Status.ERR_ILL_CONDITIONED)
    assert r.detail.startswith("M(X0) of the plant is not positive definite")

    class Mine(ModelPlant):
        pass

    r = drive(Mine(model), model, duration=0.002)
    assert (r.status, r.stop_step) == (Status.ERR_ILL_CONDITIONED, 0)
    assert r.status_text == "stopped by the plant's reset"
    assert r.detail == "plant: M(X0) is not positive definite"


def test_a_pose_outside_the_workspace_box_is_named_by_controller_step() -> None:
    """Controller.step of the 3-RPS at a pose above its box: RunStopped(ERR_WORKSPACE) whose
    message names the coordinate, its value and the box, as the desired-pose message does."""
    cfg, model, _ = robot("3rps")
    lo, hi = model.workspace
    X = np.array(model.library.meta.HOME, dtype=float)
    X[0] = hi[0] + 0.01
    ctrl = Controller(model)
    zero = np.zeros(model.n_x)
    with pytest.raises(RunStopped) as err:
        ctrl.step(X, zero, np.array(model.library.meta.HOME), zero, zero)
    assert err.value.status == Status.ERR_WORKSPACE
    name, unit = model.task_coordinates[0], model.coordinate_units[0]
    assert f"{name} = {X[0]:.6g} {unit} not in [{lo[0]:g}, {hi[0]:g}]" in str(err.value)
