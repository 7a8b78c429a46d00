"""Excitation design and identification for robots of a description: the 3-RPS (3 task
coordinates, 3 actuators, 13 base parameters) and the Gough-Stewart 6-UPS (6, 6, 34).

For each robot, through the command line as a user runs it: `prm-sync excitation` designs a
trajectory (small options, seconds), `prm-sync simulate --trajectory` runs it, and
`prm-sync identify --json` identifies the base parameters from the simulator's 1-ms log and
from a measured (noisy, control-rate) log. The references are independent of the code under
test: the configured parameters mapped by the generated base map (`Model.base_parameters`),
the Fourier series evaluated here from the file, the runtime's C kernels (inverse kinematics,
Jacobian, mass matrix, bias) for the bounds, and the physical conditions checked here from
the parameter names.
"""

import csv
import dataclasses
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from example_robots import robot
from identification_checks import worst_identifiable

from prm_sync import identification as idn
from prm_sync import simulate

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ("3rps", "6ups")
#: Small designs (seconds; the 6-UPS's IPOPT iterations cost 0.3 s each): one 2-s period,
#: so that a 2-s log holds all of it.
DESIGN = {"3rps": ["--harmonics", "3", "--samples", "40", "--max-iter", "40", "--period", "2"],
          "6ups": ["--harmonics", "3", "--samples", "20", "--max-iter", "10", "--period", "2"]}
#: The documented motion bounds of an excitation trajectory, by coordinate unit
#: (docs: prm_sync.codegen.excitation): velocity, acceleration.
MOTION = {"m": (0.2, 2.0), "rad": (1.0, 8.0)}


def cli(*argv):
    """`python -m prm_sync ARGV` in a subprocess: (exit code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "prm_sync", *map(str, argv)], capture_output=True,
                       text=True, cwd=ROOT, env=os.environ.copy(), timeout=600)
    return p.returncode, p.stdout, p.stderr


def fourier(path, t):
    """X, Xdot, Xddot of a trajectory file's [trajectory] table, evaluated here."""
    d = tomllib.loads(Path(path).read_text())["trajectory"]
    n = len(d["offset"])
    X = np.tile(np.array(d["offset"], float), (t.size, 1))
    V, A = np.zeros_like(X), np.zeros_like(X)
    assert len(d["terms"]) == n
    for j, row in enumerate(d["terms"]):
        for s, c, w in row:
            X[:, j] += s * np.sin(w * t) + c * np.cos(w * t)
            V[:, j] += w * (s * np.cos(w * t) - c * np.sin(w * t))
            A[:, j] -= w * w * (s * np.sin(w * t) + c * np.cos(w * t))
    return X, V, A


def physical(theta: dict):
    """Masses and principal inertias positive, and the triangle inequalities, per body."""
    bodies = [k[2:] for k in theta if k.startswith("m_")]
    assert bodies and 4 * len(bodies) == len(theta)
    for b in bodies:
        m = theta[f"m_{b}"]
        Ixx, Iyy, Izz = (theta[f"{ax}_{b}"] for ax in ("Ixx", "Iyy", "Izz"))
        if not (m > 0 and min(Ixx, Iyy, Izz) > 0 and Ixx <= Iyy + Izz + 1e-12
                and Iyy <= Ixx + Izz + 1e-12 and Izz <= Ixx + Iyy + 1e-12):
            return False
    return True


def relative_errors(report, truth):
    est = np.array([p["estimate"] for p in report["base_parameters"]])
    assert est.shape == truth.shape
    return np.abs(est - truth) / np.abs(truth)


@pytest.fixture(scope="module", params=ROBOTS)
def designed(request, tmp_path_factory):
    """(name, config, Model, trajectory file, folder): a trajectory designed by the CLI."""
    name = request.param
    cfg, model, _ = robot(name)
    tmp = tmp_path_factory.mktemp(name)
    traj = tmp / "excitation.toml"
    code, out, err = cli("excitation", "--config", cfg.source, "--out", traj, *DESIGN[name])
    assert code == 0, err
    assert f"wrote {traj}" in out
    return name, cfg, model, traj, tmp


def check_bounds(cfg, model, traj, t):
    """The trajectory file keeps every bound of the robot at times t: X, V, A, tau there."""
    n = model.n_x
    X, V, A = fourier(traj, t)
    assert X.shape[1] == n
    # Starts at rest at its offset.
    d = tomllib.loads(Path(traj).read_text())["trajectory"]
    np.testing.assert_allclose(X[0], d["offset"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(V[0], 0.0, atol=1e-12)
    lower, upper = model.workspace
    assert np.all((X >= lower) & (X <= upper))
    vmax = np.array([MOTION[u][0] for u in model.coordinate_units])
    amax = np.array([MOTION[u][1] for u in model.coordinate_units])
    assert np.all(np.abs(V) <= vmax) and np.all(np.abs(A) <= amax)
    q, _ = model.inverse_kinematics(X)
    stroke = np.array(cfg.limits.strokes, float)  # one [min, max] per actuator
    assert np.all((q >= stroke[:, 0]) & (q <= stroke[:, 1]))
    # The minimum-norm actuator forces of the configured parameters within force_max, and
    # the runtime's condition estimate of J0^T J0 within cond_max.
    F = np.einsum("nij,nj->ni", model.mass_matrix(X), A) + model.bias(X, V)
    J0 = model.jacobian(X)
    tau = np.stack([np.linalg.lstsq(J.T, f, rcond=None)[0] for J, f in zip(J0, F)])
    fmax = np.array(cfg.limits.force_limits, float)
    assert np.all(np.abs(tau) <= fmax)
    JtJ = np.einsum("nki,nkj->nij", J0, J0)
    cond = np.linalg.norm(JtJ, axis=(1, 2)) * np.linalg.norm(np.linalg.inv(JtJ), axis=(1, 2))
    assert np.all(cond <= cfg.limits.cond_max)
    return X, V, A, tau


def test_designed_trajectory_keeps_the_robots_bounds(designed):
    name, cfg, model, traj, _ = designed
    t = np.linspace(0.0, 2.0, 4001)
    X, V, A, _ = check_bounds(cfg, model, traj, t)
    # It excites the base parameters better than the configured trajectory (measured:
    # 3-RPS 1.1e4 against 1.5e6, 6-UPS 1.9e4 against 1.8e5).
    Yb = model.base_regressor(X, V, V, A)
    Xc, Vc, Ac = cfg.trajectory.evaluate(t)
    Yc = model.base_regressor(Xc, Vc, Vc, Ac)
    assert np.linalg.cond(Yb.reshape(-1, model.n_base)) < np.linalg.cond(
        Yc.reshape(-1, model.n_base))


@pytest.fixture(scope="module")
def exact_log(designed):
    """`prm-sync simulate --trajectory` along the design: its 1-ms log (smc.npz)."""
    name, cfg, model, traj, tmp = designed
    code, _, err = cli("simulate", "--config", cfg.source, "--library", model.library.origin,
                       "--trajectory", traj, "--duration", "2", "--controller", "smc",
                       "--out", tmp / "sim")
    assert code == 0, err
    return tmp / "sim" / "smc.npz"


def test_simulator_log_identifies_exactly_through_the_cli(designed, exact_log):
    name, cfg, model, _, tmp = designed
    code, out, err = cli("identify", exact_log, "--config", cfg.source, "--library",
                         model.library.origin, "--json", "--validate", exact_log,
                         "--figure", tmp / "validation.png", "--save", tmp / "theta.npz")
    assert code == 0, err
    report = json.loads(out)
    assert report["method"] == "exact" and report["n_samples"] == 2000  # 1 ms apart, 2 s
    v, = report["validation"]
    assert len(v["rms_ls"]) == model.n_x
    assert max(v["rms_ls"]) <= 1e-6 * max(v["measured_rms"])
    assert (tmp / "validation.png").stat().st_size > 10_000
    np.testing.assert_array_equal(idn.load_parameters(model, tmp / "theta.npz"),
                                  list(report["consistent"]["theta"].values()))
    truth = model.base_parameters()
    rel = relative_errors(report, truth)
    # measured: 3-RPS median 3.8e-13, worst 3.1e-12; 6-UPS median 6.6e-13, worst 7.3e-10
    assert np.median(rel) <= 1e-8 and rel.max() <= 1e-6, rel
    theta = report["consistent"]["theta"]
    assert list(theta) == list(model.library.meta.THETA_NAMES)
    assert physical(theta)
    # The consistent estimate reproduces the exact base parameters too (measured: 3-RPS
    # 4e-10; 6-UPS 5.3e-6, 8e-9 kg m^2 on the 1.5e-3 of a limb's axial inertias)
    beta_c = model.base_map.P @ np.array(list(theta.values()))
    assert np.max(np.abs(beta_c - truth) / np.abs(truth)) <= 3e-5
    assert report["consistent"]["distance_std_errors"] <= 1.0


@pytest.fixture(scope="module")
def control_rate_run(designed):
    """No disturbance, logged every control period (0.1 ms), 2 s along the design."""
    _, _, model, traj, _ = designed
    r = simulate(model, trajectory=traj, noise=0.0, duration=2.0, log_every=1)
    assert r.ok, r.reason
    return r


def write_csv(path, r, rng, position_noise, force_noise):
    """The CSV a robot writes: t, X_0..X_{n-1} (encoders), tau_a_0..tau_a_{m-1}."""
    n, m = r.X.shape[1], r.tau_a.shape[1]
    X = r.X + rng.normal(0.0, position_noise, r.X.shape)
    tau = r.tau_a + rng.normal(0.0, force_noise, r.tau_a.shape)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t"] + [f"X_{i}" for i in range(n)] + [f"tau_a_{i}" for i in range(m)])
        w.writerows(np.column_stack([r.t, X, tau]).tolist())


def test_measured_logs_identify_through_the_cli(designed, control_rate_run):
    """Encoder noise 1e-6 (the 2RPU-2SPR's test): within 2 % median. With 0.2 N of force
    noise too (the tutorial's): the errors are what the standard errors say."""
    name, cfg, model, _, tmp = designed
    truth = model.base_parameters()
    rng = np.random.default_rng(5)
    lib = ["--config", cfg.source, "--library", model.library.origin]
    # 20 Hz: about 13 x the 1.5-Hz content of the design (its 3 harmonics of 0.5 Hz).
    write_csv(tmp / "encoders.csv", control_rate_run, rng, 1e-6, 0.0)
    code, out, err = cli("identify", tmp / "encoders.csv", *lib, "--cutoff", "20", "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["method"] == "filtered"
    est = np.array([p["estimate"] for p in report["base_parameters"]])
    se = np.array([p["std_error"] for p in report["base_parameters"]])
    worst, n, z = worst_identifiable(est, truth, se)
    # measured: 3-RPS 13 identifiable, worst 1.4e-3, |z| 0.12; 6-UPS 16, worst 1.0e-2 (the
    # worst of all, 6.4, has a standard error of its size), |z| 0.36
    assert n >= 13 and worst <= 0.05 and z <= 3, (worst, n, z)
    assert physical(report["consistent"]["theta"])

    write_csv(tmp / "noisy.csv", control_rate_run, rng, 1e-6, 0.2)
    code, out, err = cli("identify", tmp / "noisy.csv", *lib, "--cutoff", "20", "--json")
    assert code == 0, err
    report = json.loads(out)
    est = np.array([p["estimate"] for p in report["base_parameters"]])
    se = np.array([p["std_error"] for p in report["base_parameters"]])
    # measured: the worst error 1.5 (3-RPS) and 1.8 (6-UPS) standard errors (2 s with 0.2 N
    # hardly see the limbs' masses and inertias of 1.5e-3 to 3.2e-2 kg m^2: few combinations
    # are identifiable, none of the 3-RPS's, two of the 6-UPS's, worst 6.7 %)
    worst, n, z = worst_identifiable(est, truth, se)
    assert z <= 4 and (n == 0 or worst <= 0.3), (worst, n, z)
    cons = report["consistent"]
    assert cons["converged"] and cons["largest_violation"] <= 1e-9
    assert physical(cons["theta"])


def test_a_log_of_another_robot_is_refused_by_name(designed, control_rate_run):
    name, cfg, model, _, tmp = designed
    other, = (r for r in ROBOTS if r != name)
    _, other_model, _ = robot(other)
    path = tmp / "mine.csv"
    write_csv(path, control_rate_run, np.random.default_rng(0), 0.0, 0.0)
    expect = ("has ['X_0', 'X_1', 'X_2'] but not ['X_3', 'X_4', 'X_5']" if name == "3rps"
              else "column X_3: the log has more X columns than X_0 .. X_2")
    with pytest.raises(ValueError, match="mine.csv: column X") as info:
        idn.load_log(other_model, path)
    assert expect in str(info.value) and f"{other_model.n_x} task coordinates" in str(
        info.value)
    np.savez(tmp / "mine.npz", t=control_rate_run.t, X=control_rate_run.X,
             tau_a=control_rate_run.tau_a)
    with pytest.raises(ValueError, match=rf"column X: expected shape \(n, {other_model.n_x}\)"):
        idn.load_log(other_model, tmp / "mine.npz")
    # The CLI's row weights: one per task coordinate of the loaded robot.
    code, _, err = cli("identify", path, "--config", cfg.source, "--library",
                       model.library.origin, "--weights", *["1"] * (model.n_x + 1))
    assert code == 2 and f"--weights: expected {model.n_x} values" in err, err
    assert "Traceback" not in err


def test_force_and_condition_limits_bound_the_design(tmp_path):
    """A force limit below the design's peak (34.6 N for the 3-RPS) is imposed; one below
    the robot's weight at the offset is refused by name (one value per actuator). The same
    for cond_max below the design's peak (142; 126 at the offset)."""
    from prm_sync.codegen import excitation

    cfg, model, _ = robot("3rps")
    low = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits,
                                                              force_limits=(30.0,) * 3))
    tr = excitation.design(low, harmonics=3, samples=40, max_iter=20, period=2.0)
    assert tr.info["added_bounds"] == ["force"]  # the first solve broke the limit
    (tmp_path / "low.toml").write_text(tr.to_toml())
    _, _, _, tau = check_bounds(low, model, tmp_path / "low.toml", np.linspace(0, 2, 4001))
    assert 25.0 < np.abs(tau).max() <= 30.0  # measured 27.9 N
    per = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits,
                                                              force_limits=(40.0, 25.0, 40.0)))
    with pytest.raises(excitation.ExcitationError, match="offset .* violates the force bound"):
        excitation.design(per, harmonics=1, samples=10, max_iter=1, period=2.0)
    tight = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits, cond_max=130.0))
    tr = excitation.design(tight, harmonics=3, samples=40, max_iter=20, period=2.0)
    assert tr.info["added_bounds"] == ["cond"]
    (tmp_path / "tight.toml").write_text(tr.to_toml())
    check_bounds(tight, model, tmp_path / "tight.toml", np.linspace(0, 2, 4001))  # 126.6
