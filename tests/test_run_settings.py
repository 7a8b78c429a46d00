"""RunSettings: one object per run (issue 26): built from keywords, a scenario, the
configuration or the command line, checked once where it is made, and the same run whichever
way it is given."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prm_sync import Model, simulate
from prm_sync.cli import build_parser
from prm_sync.config.settings import SettingError
from prm_sync.errors import ModelError
from prm_sync.run_plan import plan, run_plans
from prm_sync.run_settings import CLI_FIELDS, FIELDS, RunSettings
from prm_sync.simulation import simulate_many


@pytest.fixture(scope="module")
def model() -> Model:
    return Model()


def test_unknown_keyword_is_refused_by_name(model: Model) -> None:
    with pytest.raises(ModelError, match=r"\['kappa'\]"):
        simulate(model, duration=0.01, kappa=1.0)
    with pytest.raises(ModelError, match=r"\['dt'\]"):  # the period is `period`
        simulate(model, duration=0.01, dt=1e-4)


def test_checked_where_made_and_on_replace() -> None:
    with pytest.raises(SettingError, match="noise: must not be negative, got -1.0"):
        RunSettings(noise=-1.0)
    s = RunSettings(noise=1.0)
    with pytest.raises(SettingError, match="period: must be positive"):
        dataclasses.replace(s, period=0.0)
    with pytest.raises(ModelError, match="variant: expected one of"):
        dataclasses.replace(s, variant="pid")
    with pytest.raises(ModelError, match="theta_hat_scale: give theta_hat0 or"):
        RunSettings(theta_hat0=np.ones(36), theta_hat_scale=1.0)


def test_every_way_gives_the_same_run(model: Model) -> None:
    kw = dict(variant="smc", duration=0.05, noise=10.0, seed=7, rho=20.0)
    a = simulate(model, **kw)
    b = simulate(model, RunSettings(**kw))
    c = simulate(model, RunSettings.from_config(model.config, **kw))
    d = simulate(model, dataclasses.replace(RunSettings(variant="smc", duration=0.05), noise=10.0,
                                            seed=7, rho=20.0))
    for r in (b, c, d):
        assert np.array_equal(a.e, r.e) and np.array_equal(a.tau_a, r.tau_a)


def test_scenario_fields_fill_what_is_not_given(model: Model) -> None:
    s = RunSettings.from_scenario("paper-estimates")
    assert s.theta_hat_scale == 1.0 and s.Gamma == [0.1, 0.001, 0.001, 0.001]
    # theta_hat0 given drops the scenario's theta_hat_scale (one setting, two ways)
    s = RunSettings(scenario="paper-estimates", theta_hat0=model.theta).resolved()
    assert s.theta_hat_scale is None and s.Gamma == [0.1, 0.001, 0.001, 0.001]
    a = simulate(model, scenario="paper-estimates", duration=0.02)
    b = simulate(model, theta_hat_scale=1.0, Gamma=[0.1, 0.001, 0.001, 0.001], duration=0.02)
    assert np.array_equal(a.theta_hat, b.theta_hat)


def test_command_line_options_are_the_fields() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    dests = {a.dest for a in sub.choices["simulate"]._actions}
    assert {f.name for f in CLI_FIELDS} <= dests
    args = parser.parse_args(["simulate", "--gamma", "1", "2", "3", "4", "--disturbance-hold",
                              "0.01", "--seed", "3"])
    assert RunSettings.from_args(args) == RunSettings(Gamma=[1.0, 2.0, 3.0, 4.0],
                                                      disturbance_hold=0.01, seed=3)
    demo = {a.dest for a in sub.choices["demo"]._actions}
    assert "trajectory" not in demo and "duration" in demo  # simulate-only options
    assert set(FIELDS) >= dests & set(FIELDS)


def test_plans_in_lockstep_match_simulate_many(model: Model) -> None:
    plans = [plan(model, RunSettings(duration=0.02, seed=s)) for s in range(3)]
    statuses = run_plans(plans)
    many = simulate_many([RunSettings(duration=0.02, seed=s) for s in range(3)])
    for p, st, r in zip(plans, statuses, many):
        assert np.array_equal(p.result(st).e, r.e)
    with pytest.raises(ModelError, match=r"runs\[1\]: .*\['bogus'\]"):
        simulate_many([dict(duration=0.02), dict(duration=0.02, bogus=1)])


def test_the_leakage_reaches_the_run_from_the_command_line(model: Model, tmp_path) -> None:
    """`prm-sync simulate --sigma 0.5` is simulate(sigma=0.5): the same estimates, and not
    those of the paper's law (sigma = 0)."""
    from prm_sync import SimulationResult
    from prm_sync.cli import main

    assert main(["simulate", "--controller", "smc", "--sigma", "0.5", "--duration", "0.3",
                 "--out", str(tmp_path)]) == 0
    cli = SimulationResult.load(tmp_path / "smc.npz")
    np.testing.assert_array_equal(cli.theta_hat,
                                  simulate(model, variant="smc", sigma=0.5,
                                           duration=0.3).theta_hat)
    assert not np.array_equal(cli.theta_hat,
                              simulate(model, variant="smc", duration=0.3).theta_hat)
