"""examples/control_loop.c and embedded_loop.c: the controller in a fixed-step C loop, as
firmware would run it; sized from the generated header, so they build and run for any robot
(the built-in 2RPU-2SPR, and the 3-RPS from its `prm-sync export` kit)."""

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from example_robots import robot

from prm_sync import Model, simulate
from prm_sync.export import export

ROOT = Path(__file__).resolve().parent.parent


def needs_c() -> None:
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("gcc or make is not installed")


def make(out: Path, *args: str) -> None:
    res = subprocess.run(["make", "-s", "-C", str(ROOT / "examples"), f"OUT={out}", *args],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.fixture(scope="module")
def programs(tmp_path_factory):
    needs_c()
    out = tmp_path_factory.mktemp("examples")
    make(out)
    return out


@pytest.fixture(scope="module")
def programs_3rps(tmp_path_factory):
    """Both examples built against the 3-RPS's kit (its generated C, its prm_params.h), with
    AS-High-Frequency (its configuration has AS-SMC, whose switching term turns rounding
    differences between two plants into 1e-9 differences of e after 0.8 s)."""
    needs_c()
    cfg, model, _ = robot("3rps")
    cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller,
                                                                  variant="high_frequency"))
    tmp = tmp_path_factory.mktemp("examples_3rps")
    export(tmp / "kit", model.library.origin, cfg=cfg)
    make(tmp / "bin", f"KIT={tmp / 'kit'}")
    return cfg, model, tmp / "bin"


def run(path: Path, n_x: int, n_q: int) -> np.ndarray:
    """Rows [t, e (n_x), tau (n_q)] of control_loop's output."""
    text = subprocess.run([str(path)], check=True, capture_output=True, text=True).stdout
    rows = []
    for line in text.splitlines():
        f = line.split()
        assert f[0] == "t" and f[2] == "e" and f[3 + n_x] == "tau", line
        assert len(f) == 4 + n_x + n_q, line
        rows.append([float(v) for v in f[1:2] + f[3:3 + n_x] + f[4 + n_x:]])
    return np.array(rows)


def test_control_loop_example_matches_the_simulator(programs):
    model = Model()
    n = model.n_x
    out = run(programs / "control_loop", model.n_x, model.n_q)
    r = simulate(model, variant="high_frequency", noise=0.0, duration=1.0, log_every=1000)
    assert r.ok
    k = r.t.size  # the example also prints the last period
    # achieved (2026-12-15): t and e equal, tau_a 6.4e-14 N (1.2e-15 relative)
    np.testing.assert_allclose(out[:k, 0], r.t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[:k, 1:1 + n], r.e, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[:k, 1 + n:], r.tau_a, rtol=2e-14, atol=1e-12)
    assert np.all(np.abs(out[-1, 1:1 + n]) < np.abs(out[0, 1:1 + n]) / 10)  # it converges


def test_control_loop_float_build_tracks_the_double_build(programs):
    model = Model()
    n = model.n_x
    double = run(programs / "control_loop", model.n_x, model.n_q)
    single = run(programs / "control_loop_float", model.n_x, model.n_q)
    # 10,000 closed-loop periods in float: errors stay at the micrometre/microradian level and
    # forces within 0.1 % (the loop is stable, so rounding does not accumulate).
    np.testing.assert_allclose(single[:, 1:1 + n], double[:, 1:1 + n], rtol=0, atol=2e-6)
    np.testing.assert_allclose(single[:, 1 + n:], double[:, 1 + n:], rtol=1e-3, atol=1e-2)


def test_control_loop_example_runs_the_3rps_scenario(programs_3rps):
    """Built on the 3-RPS's kit: its sizes (3 coordinates, 3 actuators, 28 parameters), its
    configured scenario (gains, trajectory, start, estimate) from prm_params.h, the same
    numbers as the simulator's run of that configuration without disturbance."""
    cfg, model, bin_ = programs_3rps
    n = model.n_x
    out = run(bin_ / "control_loop", model.n_x, model.n_q)
    periods = 10000  # the example's length
    r = simulate(model, variant="high_frequency", noise=0.0,
                 duration=periods * cfg.simulation.period, log_every=1000)
    assert r.ok, r.reason
    k = r.t.size
    assert k >= 10 and out.shape == (k + 1, 1 + model.n_x + model.n_q)
    # achieved (2026-12-24): t and e equal, tau_a 5.7e-14 N of 514 N
    np.testing.assert_allclose(out[:k, 0], r.t, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[:k, 1:1 + n], r.e, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out[:k, 1 + n:], r.tau_a, rtol=2e-14, atol=1e-12)
    assert np.all(np.abs(out[-1, 1:1 + n]) < np.abs(out[0, 1:1 + n]) / 10)  # it converges
    single = run(bin_ / "control_loop_float", model.n_x, model.n_q)
    # achieved 6.0e-7 (m, rad)
    np.testing.assert_allclose(single[:, 1:1 + n], out[:, 1:1 + n], rtol=0, atol=2e-6)


def test_embedded_loop_example_computes_the_3rps(programs_3rps):
    """The 3-RPS's kinematics and dynamics per tick along its configured trajectory, checked
    against the trajectory's formula and the runtime model of the same generation."""
    cfg, model, bin_ = programs_3rps
    text = subprocess.run([str(bin_ / "embedded_loop")], check=True, capture_output=True,
                          text=True).stdout
    ticks: dict[int, dict[str, np.ndarray]] = {}
    for line in text.splitlines():
        _, tick, name, *values = line.split()
        ticks.setdefault(int(tick), {})[name] = np.array([float(v) for v in values])
    assert sorted(ticks) == [0, 250, 500, 999]
    tr = cfg.trajectory
    off, amp, om = (np.array(v, float) for v in (tr.offset, tr.amplitude, tr.omega))
    for tick, v in ticks.items():
        (t,) = v["t"]
        X = off + amp * np.sin(om * t)  # the [trajectory] of 3rps_config.toml, by hand
        Xdot, Xddot = amp * om * np.cos(om * t), -amp * om**2 * np.sin(om * t)
        np.testing.assert_allclose(v["X"], X, rtol=1e-15, atol=1e-16)
        want = {"q": model.inverse_kinematics(X)[0], "J0": model.jacobian(X).ravel(),
                "M": model.mass_matrix(X).ravel(),
                "Y": model.regressor(X, Xdot, Xdot, Xddot).ravel()}
        assert v["q"].size == model.n_q and v["Y"].size == model.n_x * model.n_theta
        for name, w in want.items():
            np.testing.assert_allclose(v[name], w, rtol=1e-13, atol=1e-13 * np.abs(w).max(),
                                       err_msg=f"tick {tick} {name}")
