"""Runs in lockstep (prm_simulate_many, simulate_many): each run is the run prm_simulate makes,
to rounding, and a run's result does not depend on the runs in step with it.

The reference is the single-run loop (prm_simulate with the single-point kernels, itself
checked against the numpy loop in test_robot_loops.py); the lane kernels are the same
statements vectorised across runs, so the two agree to rounding (exactly in a build without
FMA contraction), and the statuses, stop steps and log lengths exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from prm_sync import Model, ModelError, Status, simulate, simulate_many
from prm_sync.simulation import Stop, lanes, plan, run_plans

#: Runs that differ in everything prm_simulate_many lets differ: controllers (the base
#: parameter set too), lengths (so lanes are refilled mid-way), seeds, disturbances, sensor
#: noise, log rates; two saturate, at different periods.
RUNS = [
    dict(variant="high_frequency", duration=0.30, seed=1, noise=10.0),
    dict(variant="high_gain", duration=0.12, seed=2, noise=20.0, log_every=3),
    dict(variant="high_frequency", duration=0.21, seed=3, noise=5.0, parameters="base"),
    dict(variant="high_gain", duration=0.25, seed=4, noise=1e5),  # saturates
    dict(variant="high_frequency", duration=0.05, seed=5, disturbance_space="joint",
         noise=8.0, disturbance_hold=0.002),
    dict(variant="high_gain", duration=0.18, seed=6, sensor_noise_X=1e-5,
         sensor_noise_Xdot=1e-4, sigma=2.0),
    dict(variant="high_frequency", duration=0.15, seed=7, theta_hat_scale=0.6,
         initial_offset=[0.004, 0.0, 0.0]),
    dict(variant="high_frequency", duration=0.30, seed=8, noise=40.0, force_max=120.0),
    dict(variant="smc", duration=0.10, seed=9, noise=3.0),
]
SERIES = ("t", "X", "Xdot", "e", "S", "u", "tau_a", "theta_hat", "Xddot", "F_X", "tau_d",
          "tau_a_d", "q")


def _close(a, b, what):
    assert a.status == b.status and a.stop_step == b.stop_step, what
    for k in SERIES:
        x, y = a.series[k], b.series[k]
        assert x.shape == y.shape, (what, k)
        scale = max(np.abs(y).max(initial=0.0), 1e-300)
        assert np.abs(x - y).max(initial=0.0) <= 1e-9 * scale, (what, k)
    np.testing.assert_allclose(a.stop_X, b.stop_X, rtol=0, atol=1e-12)


def test_each_run_equals_its_single_run():
    many = simulate_many(RUNS)
    stops = []
    for run, r in zip(RUNS, many):
        one = simulate(**run)
        _close(r, one, run)
        if not r.ok:
            stops.append((r.status_name, r.stop_step))
    # the set of runs exercises early stops, at different periods, besides completed runs
    assert len(stops) == 2 and len(set(stops)) == 2, stops
    assert all(name == "PRM_ERR_SATURATED" for name, _ in stops), stops


def test_a_run_does_not_depend_on_its_companions():
    """The same run alone, first, or among others at another position: identical bits."""
    alone = simulate_many([RUNS[2]])[0]
    first = simulate_many([RUNS[2], *RUNS[:2]])[0]
    later = simulate_many([*RUNS[3:], RUNS[2]])[-1]
    for r in (first, later):
        for k in SERIES:
            np.testing.assert_array_equal(r.series[k], alone.series[k], err_msg=k)
        assert r.status == alone.status and r.stop_step == alone.stop_step


def test_more_runs_than_lanes_and_empty():
    n = 3 * lanes() + 1
    runs = [dict(duration=0.02, seed=s, noise=15.0, variant="high_frequency")
            for s in range(n)]
    many = simulate_many(runs)
    assert len(many) == n and all(r.ok for r in many)
    # different seeds: different runs (the lanes do not share a generator)
    assert len({float(r.series["tau_d"][-1, 0]) for r in many}) == n
    assert simulate_many([]) == []


def test_plants_may_differ():
    """Each run's model is its plant: two plants of one compiled robot in step."""
    heavy = Model()
    theta = heavy.theta.copy()
    theta[0] *= 1.5
    heavy.theta = theta
    runs = [dict(model=Model(), duration=0.1, variant="high_frequency"),
            dict(model=heavy, duration=0.1, variant="high_frequency")]
    many = simulate_many(runs)
    for run, r in zip(runs, many):
        _close(r, simulate(**run), "plant")
    assert many[1].theta[0] == 1.5 * many[0].theta[0]
    assert not np.array_equal(many[0].series["X"], many[1].series["X"])


def test_bad_runs_are_named_and_nothing_runs():
    with pytest.raises(ModelError, match=r"runs\[1\]: .*noise"):
        simulate_many([dict(duration=0.02), dict(duration=0.02, noise=-1.0)])
    with pytest.raises(ValueError, match=r"runs\[0\]: expected a dict"):
        simulate_many([0.5])
    # a parameter only the C checks refuse (a negative mass, written past Model's checks):
    # the run is named, as simulate names it
    bad = Model()
    bad.c_model.theta[0] = -1.0
    with pytest.raises(ModelError, match=r"^runs\[1\]: .*PRM_ERR_DOMAIN") as err:
        simulate_many([dict(duration=0.01), dict(model=bad, duration=0.01)])
    assert err.value.status == Status.ERR_DOMAIN
    # one run's keywords, a string or nothing is not a list of runs (not taken apart)
    for runs, kind in ((dict(duration=0.02), "dict"), ("smc", "str"), (None, "NoneType")):
        with pytest.raises(ValueError, match=rf"^runs: expected a list of dicts .*got {kind}$"):
            simulate_many(runs)
    with pytest.raises(ValueError, match=r"stop: give one Stop"):
        simulate_many([dict(duration=0.02, stop=Stop())])
    with pytest.raises(ModelError, match=r"runs\[0\]: .*unknown setting|runs\[0\]: .*bogus"):
        simulate_many([dict(duration=0.02, bogus=1.0)])


def test_runs_of_another_robot_are_refused():
    from example_robots import robot

    other = robot("3rps")[1]
    with pytest.raises(ValueError, match=r"runs\[1\]: its model is of another compiled robot"):
        simulate_many([dict(duration=0.02), dict(model=other, duration=0.02)])


def test_a_stop_ends_every_run():
    stop = Stop()
    stop.set()
    many = simulate_many([dict(duration=0.5, seed=s) for s in range(lanes() + 1)], stop=stop)
    assert all(r.status == Status.ERR_INTERRUPTED and r.stop_step == 0 for r in many)


def test_c_arguments():
    """prm_simulate_many's own checks: n < 0, NULL runs, a NULL result (nothing runs)."""
    plans = [plan(duration=0.01, seed=s) for s in range(2)]
    model = plans[0].model
    ffi, lib = model.ffi, model.lib
    assert lib.prm_simulate_many(ffi.NULL, -1) == Status.ERR_DOMAIN
    assert lib.prm_simulate_many(ffi.NULL, 1) == Status.ERR_NULL
    assert lib.prm_simulate_many(ffi.NULL, 0) == Status.OK
    runs = ffi.new("prm_sim_run[]", 2)
    keep = []
    for c, p in zip(runs, plans):
        (c.model, c.params, c.state, c.traj, c.settings, x0, v0, c.log, c.result) = p.args()
        keep += [x0, v0]
        c.X0, c.Xdot0 = x0, v0
    runs[1].result = ffi.NULL
    plans[0].c_result.step = 12345
    assert lib.prm_simulate_many(runs, 2) == Status.ERR_NULL
    assert plans[0].c_result.step == 12345  # not started
    # a run C refuses (its plant's theta made non-physical behind Python's back) ends with
    # its status while the other runs
    bad = plan(duration=0.01)
    bad.model.c_model.theta[0] = -1.0
    good = plan(duration=0.01, seed=3)
    assert run_plans([bad, good]) == [Status.ERR_DOMAIN, Status.OK]
    assert good.c_result.step == 100
