"""Sweeps of robots of a description (the 3-RPS and the 6-UPS of examples/robots/): a spec
naming their configuration runs on a local Dask cluster through `prm-sync sweep`, with the
robot's sizes (its coordinates, actuators, bodies), plant perturbations per named body
parameter, the robot's metric columns in CSV and SQLite, resumes that give the uninterrupted
table bit for bit, and figures; bad names are errors naming the spec, key and the names that
exist.

The compiled models are the shared test models (tests/example_robots.py), registered in a
model cache of this module (PRM_SYNC_CACHE), as `prm-sync generate --config` registers one:
the sweep and its Dask workers find them there.
"""

import itertools
import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from example_robots import ROBOTS, robot

from prm_sync import Model, library, sweep
from prm_sync.cli import main
from prm_sync.report import metrics
from prm_sync.simulation import simulate_many

ROBOT_NAMES = ("3rps", "6ups")
PARAMETERS = ("m", "Ixx", "Iyy", "Izz")
DURATION = 0.1
PLATFORM = [1.0, 1.5]
LIMB = [1.0, 2.0]


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """The example robots' compiled models, in a model cache of this module's own."""
    cache = tmp_path_factory.mktemp("model-cache")
    built = {name: robot(name) for name in ROBOT_NAMES}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PRM_SYNC_CACHE", str(cache))
        for _, model, _ in built.values():
            library.register(Path(model.library.origin), model.library.geometry_hash)
        yield built


@pytest.fixture(scope="module")
def client(models):
    distributed = pytest.importorskip("distributed")
    cluster = sweep.local_cluster(2)  # its workers inherit PRM_SYNC_CACHE
    c = distributed.Client(cluster)
    c.wait_for_workers(2)
    yield c
    c.close()
    cluster.close()


def description(name):
    with open(ROBOTS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def true_theta(name):
    """The robot's inertial parameters from its description file (platform, then lower and
    upper body of each limb; [m, Ixx, Iyy, Izz] each), with their names."""
    d = description(name)
    bodies = [("platform", d["platform"])]
    for limb in d["limbs"]:
        for part in ("lower", "upper"):
            bodies.append((f"{part}_{limb['name']}", limb.get(part, d["limb_defaults"][part])))
    names = [f"{p}_{b}" for b, _ in bodies for p in PARAMETERS]
    theta = np.array([v for _, body in bodies for v in (body["mass"], *body["inertia"])])
    return names, theta


def write_spec(folder, name, out_name="spec.toml", extra=""):
    spec = folder / out_name
    spec.write_text(f'[sweep]\nconfig = "{ROBOTS / (name + "_config.toml")}"\nseeds = 2\n'
                    f'[fixed]\nduration = {DURATION}\n'
                    f'[grid]\nplatform_mass_scale = {PLATFORM}\nm_lower_1_scale = {LIMB}\n'
                    + extra)
    return spec


def _expected(r):
    return {f"{m['quantity']}_{m['component']}_{stat}_{m['window']}": m[stat]
            for m in metrics(r) for stat in ("rms", "max")}


def _cells(rows):
    """Every row's cells but elapsed_s (the wall time), by run id."""
    return {r["run_id"]: {k: v for k, v in r.items() if k != "elapsed_s"} for r in rows}


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_a_sweep_of_a_robot_runs_its_plant_perturbations(name, models, client, tmp_path):
    cfg, model, _ = models[name]
    names, theta = true_theta(name)
    assert names == list(model.library.meta.THETA_NAMES)  # <m|Ixx|Iyy|Izz>_<body>
    assert np.array_equal(theta, model.theta)
    spec = write_spec(tmp_path, name)
    out = tmp_path / "sweep.csv"
    assert main(["sweep", str(spec), "--out", str(out),
                 "--scheduler", client.scheduler.address]) == 0
    header, rows = sweep.read_table(out)
    # the robot's columns: its coordinates' errors, its actuators' force errors
    n_q = len(description(name)["limbs"])
    for c in model.task_coordinates:
        assert f"e_{c}_rms_all" in header
    assert [k for k in header if k.startswith("force_error_") and k.endswith("_rms_all")] == \
        [f"force_error_{i}_rms_all" for i in range(1, n_q + 1)]
    assert "m_lower_1_scale" in header and "m_upper_1_scale" not in header
    assert len(rows) == 8 and len({r["run_id"] for r in rows}) == 8
    got = {(float(r["platform_mass_scale"]), float(r["m_lower_1_scale"]), int(r["seed"]))
           for r in rows}
    assert got == set(itertools.product(PLATFORM, LIMB, [1, 2]))
    i_platform, i_lower = names.index("m_platform"), names.index("m_lower_1")
    i_upper = names.index("m_upper_1")
    nominal = Model(cfg, library=model.library)
    for row in rows:
        assert row["status"] == "completed", row["reason"]
        assert json.loads(row["K"]) == list(cfg.controller.K)  # the robot's n_x gains
        plant = theta.copy()
        plant[i_platform] *= float(row["platform_mass_scale"])
        plant[i_lower] *= float(row["m_lower_1_scale"])
        assert float(row["m_platform_true"]) == plant[i_platform]
        assert float(row["m_lower_1_true"]) == plant[i_lower]
        assert float(row["m_upper_1_true"]) == theta[i_upper]  # not perturbed
        # The same run, made here with a plant of these parameters and the controller
        # starting from the nominal ones: the row's metrics exactly (the lane kernels).
        run = dict(model=Model(cfg, library=model.library, theta=plant), duration=DURATION,
                   seed=int(row["seed"]),
                   theta_hat0=cfg.simulation.theta_hat_scale * nominal.theta)
        r = simulate_many([run])[0]
        assert float(row["stop_time"]) == r.stop_time
        expected = _expected(r)
        assert {k: float(row[k]) for k in expected} == expected
        assert float(row["m_platform_hat"]) == r.theta_hat[-1, i_platform]
    # the plant's masses do reach the dynamics: the force errors differ with them
    by_setting = {(float(r["platform_mass_scale"]), float(r["m_lower_1_scale"]),
                   int(r["seed"])): float(r["force_error_1_rms_all"]) for r in rows}
    assert by_setting[(1.0, 1.0, 1)] != by_setting[(1.5, 1.0, 1)]
    assert by_setting[(1.0, 1.0, 1)] != by_setting[(1.0, 2.0, 1)]


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_a_resumed_sweep_equals_an_uninterrupted_one(name, models, client, tmp_path):
    spec_path = write_spec(tmp_path, name)
    spec = sweep.load_spec(spec_path)
    whole = tmp_path / "whole.csv"
    assert sweep.run_sweep(spec, whole, client=client, log=None)["submitted"] == 8
    _, reference = sweep.read_table(whole)
    want = _cells(reference)
    assert len(want) == 8
    # CSV: killed while writing its fourth row; the same command runs the missing runs
    cut = tmp_path / "cut.csv"
    lines = whole.read_text().splitlines(keepends=True)
    cut.write_text("".join(lines[:4]) + lines[4][:40])
    assert main(["sweep", str(spec_path), "--out", str(cut),
                 "--scheduler", client.scheduler.address]) == 0
    assert cut.read_text().startswith("".join(lines[:4]))
    _, rows = sweep.read_table(cut)
    assert len(rows) == 8 and _cells(rows) == want  # every cell, bit for bit
    # SQLite: stopped after three runs (the first tasks only), then resumed
    db = tmp_path / "part.sqlite"
    tasks = sweep.expand(spec)
    assert sweep.run_tasks(tasks[:3], db, client=client, log=None)["submitted"] == 3
    summary = sweep.run_sweep(spec, db, client=client, log=None)
    assert (summary["skipped"], summary["submitted"]) == (3, 5)
    _, rows = sweep.read_table(db)
    assert len(rows) == 8 and _cells(rows) == want
    assert sweep.run_sweep(spec, db, client=client, log=None)["submitted"] == 0


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_runs_of_a_robot_are_made_in_lockstep(name, models, monkeypatch):
    """The sweep's groups of runs go through the batch runner together (one C call of
    several lanes), as for the built-in robot."""
    from prm_sync import run_plan
    from prm_sync.simulation import lanes

    spec = sweep.parse_spec({"sweep": {"config": str(ROBOTS / f"{name}_config.toml"),
                                       "seeds": 2},
                             "fixed": {"duration": 0.01},
                             "grid": {"m_platform_scale": [1.0, 1.25, 1.5]}})
    calls = []
    real = run_plan.run_plans

    def counting(plans, stop=None):
        calls.append(len(plans))
        return real(plans, stop)

    monkeypatch.setattr(run_plan, "run_plans", counting)
    rows = sweep.run_chunk(sweep.expand(spec))
    assert [r["status"] for r in rows] == ["completed"] * 6
    assert sum(calls) == 6 and max(calls) == min(6, lanes()) and lanes() > 1
    masses = sorted({float(r["m_platform_true"]) for r in rows})
    platform = description(name)["platform"]["mass"]
    assert masses == [platform * f for f in (1.0, 1.25, 1.5)]


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_sweep_figures_of_a_robot_use_its_coordinates(name, models, tmp_path, capsys):
    _, model, _ = models[name]
    spec = sweep.parse_spec({"sweep": {"config": str(ROBOTS / f"{name}_config.toml")},
                             "fixed": {"duration": 0.01},
                             "grid": {"m_platform_scale": [1.0, 1.5],
                                      "Izz_upper_2_scale": [1.0, 3.0]}})
    for fmt in ("csv", "sqlite"):
        table = tmp_path / f"t.{fmt}"
        sweep.run_sweep(spec, table, workers=0, log=None)
        figs = sweep.sweep_figures(table)
        assert sorted(figs) == ["sweep_Izz_upper_2_scale", "sweep_m_platform_scale"]
        first, second = model.task_coordinates[:2]
        labels = [ax.get_ylabel() for ax in figs["sweep_m_platform_scale"].axes
                  if ax.get_visible()]
        assert len(labels) == 4
        for c, label in ((first, labels[0]), (second, labels[1])):  # (e)_x, $(e)_{\alpha}$
            assert any(f in label for f in (f"_{c},", f"_{{{c}}}", f"_{{\\{c}}}")), label
        xlabel = figs["sweep_Izz_upper_2_scale"].axes[0].get_xlabel()
        assert "Izz_upper_2" in xlabel
        out = tmp_path / f"figs-{fmt}"
        if fmt == "sqlite":  # the command (drawing the files is the slow part: once)
            assert main(["sweep-figures", str(table), "--out", str(out), "--format", "svg"]) == 0
            assert sorted(p.name for p in out.iterdir()) == [
                "sweep_Izz_upper_2_scale.svg", "sweep_m_platform_scale.svg"]
        assert main(["sweep-figures", str(table), "--out", str(out),
                     "--metric", "e_alpha_rms_all" if name == "6ups" else "e_x_rms_all"]) == 2
        assert "not a column of the sweep table" in capsys.readouterr().err
        exported = tmp_path / f"export-{fmt}.csv"
        assert sweep.export_table(table, exported) == 4
        assert sweep.read_table(exported) == sweep.read_table(table)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_bad_names_and_sizes_of_a_robot_are_errors(name, models, tmp_path, capsys):
    _, model, _ = models[name]
    n_x = model.n_x
    cases = [
        ('m_hand_scale = [1.0, 2.0]\n', ["m_hand", "lower_1", "upper_1", "platform"]),
        ('Ixy_platform_scale = [1.0, 2.0]\n', ["Ixy_platform_scale", "Ixx_platform"]),
        (f'K = [{", ".join(["1.0"] * (n_x + 1))}]\n', ["K", str(n_x)]),
        ('Gamma = [[1.0, 2.0, 3.0]]\n', ["Gamma", "4", str(model.n_theta)]),
        ('m_platform_scale = [0.0]\n', ["m_platform_scale"]),
    ]
    for k, (line, words) in enumerate(cases):
        spec = write_spec(tmp_path, name, f"bad{k}.toml", line)
        with pytest.raises(sweep.SpecError) as err:
            sweep.load_spec(spec)
        for w in [str(spec), *words]:
            assert w in str(err.value), (line, w, str(err.value))
        assert main(["sweep", str(spec), "--out", str(tmp_path / "x.csv"),
                     "--workers", "0"]) == 2
        assert "error:" in capsys.readouterr().err
    # another robot's table is not appended to (CSV, SQLite: unchanged), nor one with
    # other scale columns
    ok = sweep.load_spec(write_spec(tmp_path, name))
    other_scale = tmp_path / "other_scale.toml"  # m_upper_1_scale for m_lower_1_scale
    other_scale.write_text(write_spec(tmp_path, name).read_text().replace("m_lower_1_scale",
                                                                         "m_upper_1_scale"))
    fewer = sweep.load_spec(other_scale)
    for suffix in ("csv", "sqlite"):
        table = tmp_path / f"builtin.{suffix}"
        sweep.run_sweep(sweep.parse_spec({"fixed": {"duration": 0.01}}), table, workers=0,
                        log=None)
        mine = tmp_path / f"mine.{suffix}"
        sweep.run_tasks(sweep.expand(ok)[:1], mine, workers=0, log=None)
        for spec, other in ((ok, table), (fewer, mine)):
            before = other.read_bytes()
            with pytest.raises(sweep.TableError, match="columns differ"):
                sweep.run_sweep(spec, other, workers=0, log=None)
            assert other.read_bytes() == before


def test_a_description_without_a_compiled_model_is_an_error(tmp_path, monkeypatch):
    """The spec names its file and key; the message says how to compile the model."""
    monkeypatch.setenv("PRM_SYNC_CACHE", str(tmp_path / "empty-cache"))
    for f in ("3rps.toml", "3rps_config.toml"):
        shutil.copy(ROBOTS / f, tmp_path / f)
    spec = tmp_path / "spec.toml"
    spec.write_text('[sweep]\nconfig = "3rps_config.toml"\n[grid]\nm_platform_scale = [1.0]\n')
    with pytest.raises(sweep.SpecError) as err:
        sweep.load_spec(spec)
    for w in (str(spec), "[sweep] config", "prm-sync generate"):
        assert w in str(err.value)


def test_run_ids_do_not_depend_on_where_the_description_is(models, tmp_path):
    """Moved with its configuration, a description keeps its sweep's run ids; changed (its
    platform mass), its configuration digest (part of every run id) changes, and its sweep
    wants the model compiled again."""
    spec = {"fixed": {"duration": 0.01}, "grid": {"m_platform_scale": [1.0, 2.0]}}
    ids, specs = {}, {}
    for where in ("a", "b"):
        folder = tmp_path / where
        folder.mkdir()
        for f in ("3rps.toml", "3rps_config.toml"):
            shutil.copy(ROBOTS / f, folder / f)
        s = specs[where] = sweep.parse_spec(dict(spec, sweep={"config": "3rps_config.toml"}),
                                            "spec", folder)
        ids[where] = [t["run_id"] for t in sweep.expand(s)]
    assert ids["a"] == ids["b"] and len(set(ids["a"])) == 2
    before = sweep.config_digest(specs["b"].config)
    text = (tmp_path / "b" / "3rps.toml").read_text()
    assert "mass = 6.0" in text
    (tmp_path / "b" / "3rps.toml").write_text(text.replace("mass = 6.0", "mass = 6.5", 1))
    assert sweep.config_digest(specs["b"].config) != before
    with pytest.raises(sweep.SpecError, match="prm-sync generate"):
        sweep.parse_spec(dict(spec, sweep={"config": "3rps_config.toml"}), "spec",
                         tmp_path / "b")


def test_the_example_specs_of_the_robots_parse(models, tmp_path, capsys):
    for name in ROBOT_NAMES:
        path = ROBOTS / f"{name}_sweep.toml"
        spec = sweep.load_spec(path)
        assert sweep.count_runs(spec) >= 8 and spec.extra
        assert main(["sweep", str(path), "--dry-run", "--out", str(tmp_path / "t.csv"),
                     "--workers", "0"]) == 0
        assert "nothing is run" in capsys.readouterr().out


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_gains_have_the_robots_sizes(name, models):
    """K of n_x values; Gamma of one body's [m, Ixx, Iyy, Izz] is the same for every body of
    the description (the platform and two per limb), or n_theta values."""
    cfg, model, _ = models[name]
    n_bodies = 1 + 2 * len(description(name)["limbs"])
    n_x = len(description(name)["coordinates"])
    per_body = [3.0, 0.01, 0.02, 0.03]
    full = list(np.linspace(1.0, 2.0, 4 * n_bodies))
    spec = sweep.parse_spec({"sweep": {"config": str(ROBOTS / f"{name}_config.toml")},
                             "fixed": {"K": [7.0] * n_x, "duration": 0.01},
                             "grid": {"Gamma": [per_body, full]}})
    tasks = sweep.expand(spec)
    a, b = (sweep.runs.task_arguments(t) for t in tasks)
    assert np.array_equal(a["Gamma"], np.tile(per_body, n_bodies))
    assert np.array_equal(b["Gamma"], full)
    assert np.array_equal(a["K"], [7.0] * n_x)
    row = sweep.run_one(tasks[0])
    assert row["status"] == "completed" and row["K"] == [7.0] * n_x


def test_the_builtin_robot_takes_per_parameter_scales_too():
    """The 2RPU-2SPR's plant: its configured [bodies] (cfg.theta()), one parameter scaled by
    name on top of mass_scale; its table gets the scale's column after the settings."""
    from prm_sync import config

    cfg = config.load()
    names = list(config.THETA_NAMES)
    spec = sweep.parse_spec({"fixed": {"duration": 0.01, "mass_scale": 1.1},
                             "grid": {"Izz_upper_3_scale": [1.0, 3.0]}})
    assert spec.extra == ("Izz_upper_3_scale",)
    plants = [sweep.runs.task_arguments(t)["model"].theta for t in sweep.expand(spec)]
    for factor, theta in zip([1.0, 3.0], plants):
        want = cfg.theta().copy()
        for i, n in enumerate(names):
            want[i] *= 1.1 if n.startswith("m_") else 1.0
        want[names.index("Izz_upper_3")] *= factor
        assert np.array_equal(theta, want)
    layout = sweep.task_layout(sweep.expand(spec)[0])
    assert layout.columns == (*sweep.COLUMNS[:sweep.COLUMNS.index("seed")], "Izz_upper_3_scale",
                              *sweep.COLUMNS[sweep.COLUMNS.index("seed"):])


def test_a_killed_sweep_of_a_robot_resumes_to_the_uninterrupted_table(models, tmp_path):
    """`prm-sync sweep` of the 6-UPS killed (SIGKILL) while it writes its rows, then run
    again: the table equals the one of an uninterrupted sweep, cell for cell."""
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "spec.toml"
    spec.write_text(f'[sweep]\nconfig = "{ROBOTS / "6ups_config.toml"}"\nseeds = 30\n'
                    '[fixed]\nduration = 0.05\n[grid]\nm_platform_scale = [1.0, 1.5]\n')
    reference = tmp_path / "reference.csv"
    sweep.run_sweep(sweep.load_spec(spec), reference, workers=0, log=None)
    out = tmp_path / "t.csv"
    cmd = [sys.executable, "-m", "prm_sync", "sweep", str(spec), "--out", str(out),
           "--workers", "0", "--chunk", "1"]  # the model cache: this module's (environment)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.read_bytes().count(b"\n") > 5:
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    written = out.read_bytes().count(b"\n") - 1
    assert 0 < written < 60, "the sweep was not killed while writing"
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"{written} already in {out}, {60 - written} to run" in res.stderr, res.stderr
    _, rows = sweep.read_table(out)
    _, want = sweep.read_table(reference)
    assert len(rows) == 60 and _cells(rows) == _cells(want)
