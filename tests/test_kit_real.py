"""Everything around the model for a robot with real actuators (issue 28): the geared 3-RPS of
examples/robots/3rps_geared.toml (88 parameters: every body ten, geared actuators with rotor
inertia, friction and offsets, damped passive joints).

The export kit compiles warning-free (C99, -Wall -Wextra -pedantic -Werror) and its main.c ends
0.1 s of the scenario where `prm_sync.simulate` does; its initializers (Gamma, theta_hat0) are
what the runtime sets up, for every actuator_parameters mode, against gains and estimates
written here from docs/robots.md section 1.1; its guide says what tau_a is (the joint force,
the motor torque tau_a / k) and which Coulomb friction each side uses. A sweep over Fc_1_scale
and actuator_parameters has those columns, plants with Fc_1 scaled and controllers with the
actuators' gains and estimates zero under "none" (each row equals the same run made here). The
driver around the model's plant is simulate, for every mode. `prm-sync demo` and `prm-sync
study` complete for the robot (short runs). Needs gcc: skipped with the reason where it is
missing, a failure under CI.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from example_robots import CONFIGS, robot
from test_export import STRICT, dump_params, need, runtime_closed_loop

from prm_sync import Model, ModelPlant, Scenario, config, library, simulate, study, sweep
from prm_sync import export as kit_export
from prm_sync.cli import main
from prm_sync.report import metrics
from prm_sync.simulation import Controller, controller_params, simulate_many

NAME = "3rps_geared"
DURATION = 0.02  # s of the sweep's and driver's runs
#: the description's actuator (examples/robots/3rps_geared.toml): gear ratio k, rotor
#: inertia, viscous, Coulomb and constant friction
RATIO, ROTOR, FV, FC, FO = 300.0, 4e-5, 25.0, 6.0, 0.5
#: the configuration's [controller] Gamma per body
G_M, G_I = 2.0, 0.002
ACTUATOR_PREFIXES = ("Ia_", "Fv_", "Fc_", "Fo_", "Db_", "Dp_")


@pytest.fixture(scope="module")
def geared(tmp_path_factory):
    """(config, Model) of the geared 3-RPS, registered in a model cache of this module (the
    sweep's spec and `prm-sync demo` find it there, as after `prm-sync generate`)."""
    cfg, model, _ = robot(NAME)
    cache = tmp_path_factory.mktemp("model-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PRM_SYNC_CACHE", str(cache))
        library.register(Path(model.library.origin), model.library.geometry_hash)
        yield cfg, model


def mode_config(mode: str) -> config.RobotConfig:
    """The robot's configuration with [controller] actuator_parameters = mode."""
    data = config.load_dict(CONFIGS[NAME])
    data["controller"]["actuator_parameters"] = mode
    return config.from_dict(data, str(CONFIGS[NAME]))


def expected_gamma(names, mode: str) -> np.ndarray:
    """Gamma from the configuration's four per-body values, by docs/robots.md section 1.1:
    a ten-parameter body m: g_m, first moments sqrt(g_m g_I), inertias g_I; an actuator
    (g_m / k^4, g_m, g_m, g_m); the joints (g_I, g_I); zero for them unless adapted."""
    out = []
    for n in names:
        p = n.split("_")[0]
        if p == "m":
            out.append(G_M)
        elif p in ("mx", "my", "mz"):
            out.append(math.sqrt(G_M * G_I))
        elif p in ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz", "Db", "Dp"):
            out.append(G_I)
        elif p == "Ia":
            out.append(G_M / RATIO ** 4)
        else:  # Fv, Fc, Fo
            out.append(G_M)
        if mode != "adapt" and n.startswith(ACTUATOR_PREFIXES):
            out[-1] = 0.0
    return np.array(out)


def expected_estimate(model: Model, scale: float, mode: str) -> np.ndarray:
    """theta_hat(0): scale x theta, the actuators' and joints' zero under "none"."""
    keep = [not (mode == "none" and n.startswith(ACTUATOR_PREFIXES))
            for n in model.library.meta.THETA_NAMES]
    return np.where(keep, scale * np.asarray(model.theta), 0.0)


def test_the_model_has_the_descriptions_actuators(geared):
    """The parameters the tests below rely on, from the description file."""
    _, model = geared
    names = list(model.library.meta.THETA_NAMES)
    assert model.n_theta == 88 and names[70:74] == ["Ia_1", "Fv_1", "Fc_1", "Fo_1"]
    assert np.array_equal(model.theta[70:82], [ROTOR, FV, FC, FO] * 3)
    assert np.array_equal(model.transmission_ratios, [RATIO] * 3)


# -- the export kit ----------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["adapt", "none"])
def test_the_kits_initializers_are_the_runtimes(geared, tmp_path, mode):
    """PRM_GAMMA_INIT and PRM_THETA_HAT0_INIT: the gains and the first estimate that the
    runtime's controller gets, and those written here from the documented expansion."""
    need("gcc")
    _, model = geared
    cfg = mode_config(mode)
    kit_export.export(tmp_path / "kit", Path(model.library.origin), cfg=cfg)
    got = dump_params(tmp_path / "kit", tmp_path)
    run_model = Model(cfg, library=model.library)
    p = controller_params(run_model)
    gamma = np.array(got["Gamma"][0])
    assert gamma.tolist() == list(run_model.ffi.unpack(p.Gamma, model.n_theta))
    names = model.library.meta.THETA_NAMES
    np.testing.assert_allclose(gamma, expected_gamma(names, mode), rtol=1e-14, atol=0)
    theta_hat0 = np.array(got["theta_hat0"][0])
    assert theta_hat0.tolist() == Controller(run_model).theta_hat.tolist()
    np.testing.assert_array_equal(theta_hat0, expected_estimate(model, 0.7, mode))
    guide = (tmp_path / "kit" / "EMBEDDING.md").read_text()
    assert f'this kit\'s: "{mode}"' in guide


def test_the_kit_compiles_strictly_and_main_is_simulate(geared, tmp_path):
    """main.c of the kit (C99, strict warnings as errors) ends 0.1 s of the scenario where
    `prm_sync.simulate` does; the guide says what tau_a is for these actuators."""
    need("gcc")
    cfg, model = geared
    kit = tmp_path / "kit"
    kit_export.export(kit, Path(model.library.origin), cfg=cfg)
    sources = sorted(str(p) for p in kit.glob("*.c"))
    exe = tmp_path / "main"
    res = subprocess.run([shutil.which("gcc"), "-std=c99", *STRICT, "-O2",
                          "-DPRM_MAIN_SECONDS=0.1", *sources, "-o", str(exe), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:]
    rows = {line.split()[0]: line.split()[1:] for line in out.stdout.splitlines()}
    assert rows["final"][:4] == ["step", "1000", "status", "0"]
    r = simulate(model, duration=0.1)
    assert r.ok
    np.testing.assert_allclose(np.array(rows["X"], float), r.stop_X, rtol=0, atol=1e-12)
    # the estimate after the last period: the runtime's closed loop (prm_simulate) has it
    status, X, Xdot, theta_hat = runtime_closed_loop(model, 0.1)
    assert status == 0 and np.array_equal(X, r.stop_X)
    np.testing.assert_allclose(np.array(rows["Xdot"], float), Xdot, rtol=0, atol=1e-10)
    np.testing.assert_allclose(np.array(rows["theta_hat"], float), theta_hat,
                               rtol=1e-10, atol=1e-14)
    guide = (kit / "EMBEDDING.md").read_text()
    text = re.sub(r"\s+", " ", guide)
    assert "`theta`: 88 parameters" in text
    assert "`tau_a[i]` is the force at limb i's actuated joint (N)" in text
    assert "The motor torque is `tau_a[i] / k_i`" in text and "k = [300, 300, 300]" in text
    assert "`Fc tanh(qdot / w)`, w = 0.002 m/s" in text and "`Fc sign(qdot)`" in text
    # the configuration's four values, and what they expand to for the actuators and joints
    assert "`[2, 0.002, 0.002, 0.002]` per body, `[Ia, Fv, Fc, Fo]` = `[2.469e-10, 2, 2, 2]` " \
           "per limb, `[Db, Dp]` = `[0.002, 0.002]` per limb" in text


# -- the sweep ---------------------------------------------------------------------------------

def test_a_sweep_over_friction_and_actuator_parameters(geared, tmp_path):
    cfg, model = geared
    spec = sweep.parse_spec({"sweep": {"config": str(CONFIGS[NAME])},
                             "fixed": {"duration": DURATION},
                             "grid": {"Fc_1_scale": [1.0, 2.0],
                                      "actuator_parameters": ["adapt", "none"]}})
    table = tmp_path / "sweep.csv"
    sweep.run_sweep(spec, table, workers=0, log=None)
    header, rows = sweep.read_table(table)
    settings = header[1:header.index("seed")]
    assert settings == [*sweep.SETTINGS, "actuator_parameters", "Fc_1_scale"]
    assert sweep.layout_of(header) is not None  # a table the sweep reads back
    for c in model.task_coordinates:
        assert f"e_{c}_rms_all" in header
    assert len(rows) == 4 and {r["status"] for r in rows} == {"completed"}
    assert {(r["actuator_parameters"], float(r["Fc_1_scale"])) for r in rows} == {
        (m, f) for m in ("adapt", "none") for f in (1.0, 2.0)}
    assert json.loads(rows[0]["Gamma"]) == [G_M, G_I, G_I, G_I]  # shown as the four given
    names = model.library.meta.THETA_NAMES
    i_fc = names.index("Fc_1")
    for row in rows:
        mode, factor = row["actuator_parameters"], float(row["Fc_1_scale"])
        plant = np.array(model.theta)
        plant[i_fc] *= factor
        run = dict(model=Model(cfg, library=model.library, theta=plant), duration=DURATION,
                   seed=int(row["seed"]), Gamma=expected_gamma(names, mode),
                   theta_hat0=expected_estimate(model, 0.7, mode), actuator_parameters=mode)
        r = simulate_many([run])[0]
        assert r.ok and float(row["stop_time"]) == r.stop_time
        want = {f"{m['quantity']}_{m['component']}_{s}_{m['window']}": m[s]
                for m in metrics(r) for s in ("rms", "max")}
        assert {k: float(row[k]) for k in want} == want, (mode, factor)
    by = {(r["actuator_parameters"], float(r["Fc_1_scale"])): float(r["force_error_1_rms_all"])
          for r in rows}
    assert by[("adapt", 1.0)] != by[("adapt", 2.0)]   # the plant's friction reaches the run
    assert by[("adapt", 1.0)] != by[("none", 1.0)]    # and the controller's model does


def test_full_bodies_scale_about_their_centre_of_mass(geared):
    """mass_scale and inertia_scale on a ten-parameter body scale m and I_c with the centre
    of mass fixed (h = m c and I_o = I_c + m (|c|^2 1 - c c^T) follow); friction stays."""
    from prm_sync.sweep.plant import scaled_theta

    _, model = geared
    theta = np.asarray(model.theta)
    got = scaled_theta(theta, model.library.meta, 1.5, 0.8, 2.0)
    m, h = theta[0], theta[1:4]
    xx, xy, yy, xz, yz, zz = theta[4:10]
    I_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    c = h / m
    I_c = I_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    m2 = 3.0 * m  # mass_scale x platform_mass_scale
    I2 = 0.8 * I_c + m2 * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(got[0:4], [m2, *(m2 * c)], rtol=1e-14)
    np.testing.assert_allclose(got[4:10], [I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2],
                                           I2[2, 2]], rtol=1e-12, atol=1e-15)
    assert got[10] == 1.5 * theta[10]  # a limb's body: mass_scale only
    assert np.array_equal(got[70:], theta[70:])


# -- the driver, the demo and the study --------------------------------------------------------

@pytest.mark.parametrize("mode", ["adapt", "fixed", "none"])
def test_the_driver_around_the_model_plant_is_simulate(geared, mode):
    from test_closed_loop import VARIANTS, assert_same_run

    _, model = geared
    for variant in VARIANTS:
        kw = dict(duration=DURATION, variant=variant, noise=10.0, seed=3,
                  actuator_parameters=mode)
        sc = Scenario(model, **kw)
        np.testing.assert_array_equal(sc.theta_hat0, expected_estimate(model, 0.7, mode))
        assert np.array_equal(sc.controller().theta_hat, sc.theta_hat0)
        got = sc.drive(ModelPlant(model))
        want = simulate(model, **kw)
        assert want.ok and len(want.t) > 0, (variant, mode)
        assert_same_run(got, want)


def test_demo_and_study_complete_for_the_robot(geared, tmp_path, capsys):
    _, model = geared
    lib = str(model.library.origin)
    assert main(["demo", "--config", str(CONFIGS[NAME]), "--library", lib, "--duration", "0.1",
                 "--actuator-parameters", "fixed", "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "generic metrics" in out and (tmp_path / "demo" / "summary.csv").is_file()
    assert main(["study", "--config", str(CONFIGS[NAME]), "--library", lib, "--seeds", "1",
                 "--duration", "0.1", "--workers", "1", "--point", "default",
                 "--point", "actuator parameters none", "--out", str(tmp_path / "study")]) == 0
    rows = (tmp_path / "study" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * len(study.RUNS)
    assert "actuator parameters none" in rows[-1]
