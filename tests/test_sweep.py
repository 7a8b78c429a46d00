"""Sweeps on Dask (prm_sync.sweep): cluster runs equal in-process runs, failed runs are rows,
resume runs only the missing rows, spec errors name key and value, no dask -> install hint."""

import builtins
import itertools
import json
import pickle
import subprocess
import sys

import numpy as np
import pytest

from prm_sync import sweep
from prm_sync.cli import main
from prm_sync.model import Model
from prm_sync.report import metrics
from prm_sync.simulation import simulate, simulate_many

SMALL = {"sweep": {"seeds": 2}, "fixed": {"duration": 1.0},
         "grid": {"variant": ["smc", "high_frequency"], "noise": [5.0, 20.0]}}


def _write_spec(path, text):
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = sweep.local_cluster(2)
    c = distributed.Client(cluster)
    c.wait_for_workers(2)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def small_table(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "small.csv"
    summary = sweep.run_sweep(sweep.parse_spec(SMALL), out, client=client, log=None)
    assert summary["submitted"] == 8
    return out


def _expected(r):
    return {f"{m['quantity']}_{m['component']}_{stat}_{m['window']}": m[stat]
            for m in metrics(r) for stat in ("rms", "max")}


def test_local_cluster_is_loopback_one_thread_per_worker(client):
    info = client.scheduler_info()
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    assert len(info["workers"]) == 2
    for address, w in info["workers"].items():
        assert address.startswith("tcp://127.0.0.1:")
        assert w["nthreads"] == 1


def test_cluster_sweep_equals_in_process_runs(small_table, tmp_path):
    header, rows = sweep.read_table(small_table)
    assert header == list(sweep.COLUMNS)
    assert len(rows) == 8 and len({r["run_id"] for r in rows}) == 8
    got = {(r["variant"], float(r["noise"]), int(r["seed"])) for r in rows}
    assert got == set(itertools.product(["smc", "high_frequency"], [5.0, 20.0], [1, 2]))
    model = Model()
    for row in rows:
        run = dict(model=model, variant=row["variant"], noise=float(row["noise"]),
                   seed=int(row["seed"]), duration=1.0)
        # The sweep runs in lockstep (simulate_many's lane kernels): the same run alone
        # through them gives the row exactly, whatever runs were in step with it ...
        r = simulate_many([run])[0]
        expected = _expected(r)
        assert {k: float(row[k]) for k in expected} == expected  # exactly
        assert row["status"] == "completed" and float(row["stop_time"]) == r.stop_time
        assert float(row["m_platform_hat"]) == r.theta_hat[-1, 0]
        assert float(row["m_platform_true"]) == r.theta[0]
        # ... and simulate (the single-point kernels) to rounding.
        alone = _expected(simulate(**run))
        for k, v in alone.items():
            assert float(row[k]) == pytest.approx(v, rel=1e-9, abs=1e-15), k
    # ... and the same table, cell for cell, from the in-process path (no Dask)
    out = tmp_path / "seq.csv"
    sweep.run_sweep(sweep.parse_spec(SMALL), out, workers=0, log=None)
    _, seq = sweep.read_table(out)
    by_id = {r["run_id"]: r for r in seq}
    for row in rows:
        other = by_id[row["run_id"]]
        assert {k: v for k, v in row.items() if k != "elapsed_s"} == \
            {k: v for k, v in other.items() if k != "elapsed_s"}


def far_config(folder):
    """A configuration whose trajectory starts outside the workspace: every run of it raises
    (a spec whose runs fail by its settings is refused before it runs)."""
    from prm_sync import config

    text = config.DEFAULT_CONFIG.read_text()
    assert "offset = [0.75, 0.0, 0.0]" in text
    path = folder / "far.toml"
    path.write_text(text.replace("offset = [0.75, 0.0, 0.0]", "offset = [5.0, 0.0, 0.0]"))
    return path


def test_failed_runs_and_task_errors_are_rows(client, tmp_path, capsys):
    diverge = sweep.parse_spec({"fixed": {"duration": 0.5}, "grid": {"noise": [5.0, 1e5]}})
    gamma = sweep.parse_spec({"fixed": {"duration": 0.5, "Gamma_scale": 1e7}})
    raises = sweep.parse_spec({"sweep": {"config": str(far_config(tmp_path))},  # simulate raises
                               "fixed": {"duration": 0.5, "noise": 6.0}})
    tasks = sweep.expand(diverge) + sweep.expand(gamma) + sweep.expand(raises)
    out = tmp_path / "fail.csv"
    summary = sweep.run_tasks(tasks, out, client=client)
    assert summary["statuses"] == {"completed": 1, "PRM_ERR_SATURATED": 2, "error": 1}
    assert "force_max" in capsys.readouterr().err  # the progress line says why
    _, rows = sweep.read_table(out)
    assert len(rows) == 4
    by = {(float(r["noise"]), float(r["Gamma_scale"]), float(r["period"])): r for r in rows}
    ok = by[(5.0, 1.0, 1e-4)]
    assert ok["status"] == "completed" and ok["reason"] == "completed"
    for key in [(1e5, 1.0, 1e-4), (5.0, 1e7, 1e-4)]:
        r = by[key]
        assert r["status"] == "PRM_ERR_SATURATED" and r["status_code"] == "9"
        assert "force_max" in r["reason"] and float(r["stop_time"]) < 0.5
        assert r["e_z_rms_all"] != ""  # metrics of the samples logged until the stop
    err = by[(6.0, 1.0, 1e-4)]
    assert err["status"] == "error" and err["status_code"] == "-1"
    assert err["reason"].startswith("ModelError: trajectory.offset") and err["e_z_rms_all"] == ""
    # resuming skips every row, failed ones included; --retry-errors runs the "error" one again
    assert sweep.run_tasks(tasks, out, client=client, log=None)["submitted"] == 0
    again = sweep.run_tasks(tasks, out, client=client, log=None, retry_errors=True)
    assert again["submitted"] == 1 and again["statuses"] == {"error": 1}
    _, rows = sweep.read_table(out)
    assert len(rows) == 5 and len(sweep.latest_rows(rows)) == 4


def test_a_foreign_table_is_not_appended_to(tmp_path):
    out = tmp_path / "other.csv"
    out.write_text("a,b\n1,2\n")
    with pytest.raises(sweep.SpecError, match="not a sweep table"):
        sweep.run_sweep(sweep.parse_spec({"fixed": {"duration": 0.2}}), out, workers=0)
    assert out.read_text() == "a,b\n1,2\n"


def test_cli_exit_status_of_task_errors(tmp_path):
    far_config(tmp_path)
    spec = _write_spec(tmp_path / "bad.toml", '[sweep]\nconfig = "far.toml"\n'
                       "[fixed]\nduration = 0.05\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "t.csv"), "--workers", "0"]) == 1


def test_resume_runs_only_missing_rows(client, tmp_path, monkeypatch):
    spec = sweep.parse_spec({"sweep": {"seeds": 3}, "fixed": {"duration": 0.5},
                             "grid": {"noise": [5.0, 10.0]}})
    out = tmp_path / "resume.csv"
    sweep.run_sweep(spec, out, client=client, log=None)
    lines = out.read_text().splitlines(keepends=True)
    assert len(lines) == 7
    # interrupted: the header, two rows and half of a third one
    out.write_text("".join(lines[:3]) + lines[3][:50])
    kept = {line.split(",")[0] for line in lines[1:3]}
    submitted = []
    real_submit = client.submit

    def counting_submit(func, chunk, **kwargs):  # one Dask task runs a chunk of runs
        submitted.extend(t["run_id"] for t in pickle.loads(chunk))  # sent pickled
        return real_submit(func, chunk, **kwargs)

    monkeypatch.setattr(client, "submit", counting_submit)
    summary = sweep.run_sweep(spec, out, client=client, log=None)
    all_ids = {t["run_id"] for t in sweep.expand(spec)}
    assert len(submitted) == 4 and set(submitted) == all_ids - kept
    assert (summary["skipped"], summary["submitted"]) == (2, 4)
    text = out.read_text()
    assert text.startswith("".join(lines[:3]))  # the rows already there are untouched
    _, rows = sweep.read_table(out)
    assert sorted(r["run_id"] for r in rows) == sorted(all_ids)
    submitted.clear()
    assert sweep.run_sweep(spec, out, client=client, log=None)["submitted"] == 0
    assert submitted == [] and out.read_text() == text


def test_cli_on_an_existing_scheduler_and_on_its_own_cluster(client, tmp_path, capsys):
    spec = _write_spec(tmp_path / "s.toml", '[fixed]\nduration = 0.5\n'
                       '[grid]\nvariant = ["smc", "high_gain"]\n')
    out = tmp_path / "cli.csv"
    assert main(["sweep", str(spec), "--out", str(out),
                 "--scheduler", client.scheduler.address]) == 0
    err = capsys.readouterr().err
    assert "[2/2]" in err and "2 to run" in err
    out2 = tmp_path / "own.csv"
    assert main(["sweep", str(spec), "--out", str(out2), "--workers", "1"]) == 0
    rows1 = {r["run_id"]: r["e_z_rms_all"] for r in sweep.read_table(out)[1]}
    rows2 = {r["run_id"]: r["e_z_rms_all"] for r in sweep.read_table(out2)[1]}
    assert rows1 == rows2 and len(rows1) == 2


def test_plant_perturbation_and_initial_estimate(tmp_path):
    spec = sweep.parse_spec({"fixed": {"duration": 0.5, "mass_scale": 1.2,
                                       "theta_hat_scale": 0.9, "K_scale": 0.5}})
    out = tmp_path / "plant.csv"
    sweep.run_sweep(spec, out, workers=0, log=None)
    (row,) = sweep.read_table(out)[1]
    import dataclasses

    from prm_sync import config

    cfg = config.load()
    plant = dataclasses.replace(
        cfg, platform=config.Body(cfg.platform.mass * 1.2, cfg.platform.inertia),
        lower=config.Body(cfg.lower.mass * 1.2, cfg.lower.inertia),
        upper=config.Body(cfg.upper.mass * 1.2, cfg.upper.inertia))
    r = simulate_many([dict(model=Model(plant), duration=0.5, theta_hat0=0.9 * cfg.theta(),
                            K=np.array(cfg.controller.K) * 0.5)])[0]  # as the sweep runs it
    assert {k: float(row[k]) for k in _expected(r)} == _expected(r)
    assert float(row["m_platform_true"]) == 12.75 * 1.2
    assert json.loads(row["K"]) == list(cfg.controller.K) and float(row["K_scale"]) == 0.5


def test_sigma_is_a_sweep_setting():
    """The leakage gain reaches the run (the row equals simulate(..., sigma=...) and differs
    from the configured sigma = 0), within the one bounds table and sigma * period <= 1."""
    from prm_sync.config.settings import BOUNDS
    from prm_sync.sweep.runs import simulate_task

    tasks = sweep.expand(sweep.parse_spec({"fixed": {"duration": 0.3},
                                           "grid": {"sigma": [0.0, 5.0]}}))
    assert [t["settings"]["sigma"] for t in tasks] == [0.0, 5.0]
    model = Model()
    runs = [simulate_task(t) for t in tasks]
    for t, r in zip(tasks, runs):
        ref = simulate_many([dict(model=model, duration=0.3, sigma=t["settings"]["sigma"])])[0]
        np.testing.assert_array_equal(r.theta_hat, ref.theta_hat)
    assert not np.array_equal(runs[0].theta_hat, runs[1].theta_hat)
    assert sweep.SETTINGS["sigma"].bound("sigma") == BOUNDS["sigma"]
    for data, words in (({"grid": {"sigma": [0.0, -0.1]}}, ["[grid] sigma", "negative"]),
                        ({"fixed": {"period": 0.01}, "grid": {"sigma": [1.0, 150.0]}},
                         ["sigma = 150.0 ([grid])", "period = 0.01 ([fixed])",
                          "sigma * period must not exceed 1"]),
                        ({"sweep": {"samples": 4}, "fixed": {"sigma": 2e4},
                          "random": {"period": {"uniform": [1e-5, 1e-4]}}},
                         ["sigma = 20000.0 ([fixed])", "([random])", "must not exceed 1"])):
        with pytest.raises(sweep.SpecError) as info:
            sweep.parse_spec(data, "spec.toml")
        for w in words:
            assert w in str(info.value), (w, str(info.value))
    # the largest product that is allowed (exactly 1) is a valid spec
    assert sweep.count_runs(sweep.parse_spec({"fixed": {"period": 0.01, "sigma": 100.0}})) == 1


def test_random_draws_are_stable_and_extend():
    def spec(samples, extra=None):
        random = {"rho": {"uniform": [5.0, 20.0]}} | (extra or {})
        return sweep.parse_spec({"sweep": {"samples": samples, "random_seed": 3},
                                 "fixed": {"duration": 0.5},
                                 "grid": {"variant": ["smc", "high_gain"]}, "random": random})

    small, big = sweep.expand(spec(5)), sweep.expand(spec(8))
    assert len(small) == 10 and len(big) == 16
    assert {t["run_id"] for t in small} < {t["run_id"] for t in big}
    rhos = [t["settings"]["rho"] for t in big if t["settings"]["variant"] == "smc"]
    assert all(5.0 <= r <= 20.0 for r in rhos) and len(set(rhos)) == 8
    # the same draws at every grid point, and unchanged by adding another random key
    assert rhos == [t["settings"]["rho"] for t in big if t["settings"]["variant"] == "high_gain"]
    more = sweep.expand(spec(8, {"mass_scale": {"normal": [1.0, 0.05]}}))
    assert [t["settings"]["rho"] for t in more if t["settings"]["variant"] == "smc"] == rhos


def test_run_id_is_a_hash_of_settings_seed_and_config():
    a = sweep.expand(sweep.parse_spec({"fixed": {"noise": 5}}))[0]
    b = sweep.expand(sweep.parse_spec({"fixed": {"noise": 5.0}}))[0]
    c = sweep.expand(sweep.parse_spec({"sweep": {"seeds": [2]}, "fixed": {"noise": 5.0}}))[0]
    d = sweep.expand(sweep.parse_spec({}))[0]  # noise from the config: 5
    assert a["run_id"] == b["run_id"] == d["run_id"] != c["run_id"]
    assert a["run_id"] == sweep.run_id(a["settings"], 1, sweep.config_digest(a["config"]))
    assert sweep.run_id(a["settings"], 1, "other config") != a["run_id"]


@pytest.mark.parametrize("data, words", [
    ({"grid": {"noise": [5, -1]}}, ["[grid] noise = [5, -1]", "element 1 (-1)", "negative"]),
    ({"grid": {"variant": ["smc", "pid"]}}, ["[grid] variant", "'pid'", "expected one of"]),
    ({"grid": {"nois": [1.0]}}, ["[grid] nois = [1.0]", "unknown setting"]),
    ({"grid": {"noise": 5.0}}, ["[grid] noise = 5.0", "non-empty list"]),
    ({"grid": {"noise": [5.0, 5]}}, ["[grid] noise", "duplicate value 5"]),
    ({"grid": {"seed": [1, 2]}}, ["[grid] seed", "[sweep]"]),
    ({"fixed": {"K": [1.0, 2.0]}}, ["[fixed] K = [1.0, 2.0]", "list of 3"]),
    ({"fixed": {"duration": True}}, ["[fixed] duration = True", "expected a number"]),
    ({"fixed": {"noise": 5.0}, "grid": {"noise": [1.0]}}, ["[grid] noise", "[fixed]"]),
    ({"sweep": {"seeds": 0}}, ["[sweep] seeds = 0", "at least 1"]),
    ({"sweep": {"seeds": [1, -2]}}, ["[sweep] seeds = [1, -2]", "element 1"]),
    ({"sweep": {"seed": 3}}, ["[sweep] seed = 3", "unknown key"]),
    ({"sweep": {"config": "no_such.toml"}}, ["[sweep] config = 'no_such.toml'", "no such file"]),
    ({"sweep": {"samples": 3}}, ["[sweep] samples = 3", "[random]"]),
    ({"random": {"rho": {"uniform": [1.0, 2.0]}}}, ["[random]", "samples"]),
    ({"sweep": {"samples": 2}, "random": {"rho": {"uniform": [5.0, 1.0]}}},
     ["[random] rho", "low <= high"]),
    ({"sweep": {"samples": 2}, "random": {"rho": {"gauss": [5.0, 1.0]}}},
     ["[random] rho", "uniform, loguniform, normal, choice"]),
    ({"sweep": {"samples": 2}, "random": {"K": {"uniform": [5.0, 10.0]}}},
     ["[random] K", "choice"]),
    ({"sweep": {"samples": 50}, "random": {"mass_scale": {"normal": [1.0, 2.0]}}},
     ["[random] mass_scale", "drew", "must be positive"]),
    ({"grids": {}}, ["unknown section", "grids"]),
])
def test_spec_errors_name_key_and_value(data, words):
    with pytest.raises(sweep.SpecError) as info:
        sweep.parse_spec(data, "spec.toml")
    message = str(info.value)
    assert message.startswith("spec.toml: ")
    for w in words:
        assert w in message, (w, message)


def test_cli_spec_errors_exit_2(tmp_path, capsys):
    bad = _write_spec(tmp_path / "bad.toml", "[grid]\nnoise = [5.0, -3.0]\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "x.csv"), "--workers", "0"]) == 2
    assert "[grid] noise = [5.0, -3.0]" in capsys.readouterr().err
    broken = _write_spec(tmp_path / "broken.toml", "[grid\n")
    assert main(["sweep", str(broken), "--workers", "0"]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_without_dask_says_how_to_install(tmp_path, monkeypatch, capsys):
    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.split(".")[0] in ("dask", "distributed"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    spec = _write_spec(tmp_path / "s.toml", "[fixed]\nduration = 0.5\n")
    out = tmp_path / "x.csv"
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "pip install .[sweep]" in err and "dask" in err
    assert not out.exists()


def test_sweep_figures(small_table, tmp_path, capsys):
    assert main(["sweep-figures", str(small_table), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "sweep_noise.png").stat().st_size > 10_000
    assert "sweep_noise.png" in capsys.readouterr().out
    # a random setting is drawn as a scatter; a failed run is marked, not plotted
    spec = sweep.parse_spec({"sweep": {"samples": 16}, "fixed": {"duration": 0.2},
                             "grid": {"variant": ["smc", "high_gain"]},
                             "random": {"rho": {"loguniform": [1.0, 100.0]}}})
    table = tmp_path / "random.csv"
    sweep.run_sweep(spec, table, workers=0, log=None)
    paths = sweep.draw_figures(table, tmp_path / "r", ["e_z_rms_all"])
    assert [p.name for p in paths] == ["sweep_rho.png"]
    with pytest.raises(sweep.SpecError, match="not a column"):
        sweep.draw_figures(table, tmp_path / "r", ["e_q_rms"])


def test_sweep_figures_are_figure_objects_saved_in_each_format(small_table, tmp_path, capsys):
    from matplotlib.figure import Figure

    figures = sweep.sweep_figures(small_table, ["e_z_rms_all"])
    assert list(figures) == ["sweep_noise"]
    assert all(isinstance(f, Figure) for f in figures.values())
    paths = sweep.save_figures(figures, tmp_path / "f", ["pdf", "svg"])
    assert [p.name for p in paths] == ["sweep_noise.pdf", "sweep_noise.svg"]
    assert paths[0].read_bytes().startswith(b"%PDF") and b"<svg" in paths[1].read_bytes()
    with pytest.raises(ValueError, match="figure format 'jpg'"):
        sweep.save_figures(figures, tmp_path / "f", ["jpg"])
    out = tmp_path / "cli"
    assert main(["sweep-figures", str(small_table), "--out", str(out),
                 "--format", "svg", "--format", "png"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["sweep_noise.png", "sweep_noise.svg"]
    assert "sweep_noise.svg" in capsys.readouterr().out


def _loaded_after(code):
    """The heavy modules in sys.modules after running `code` in a fresh interpreter."""
    heavy = ("dask", "distributed", "casadi", "sympy", "matplotlib", "matplotlib.pyplot")
    probe = f"import sys\n{code}\nprint(sorted(m for m in {heavy!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().replace("'", '"'))


def test_importing_the_package_loads_neither_dask_nor_casadi_nor_sympy():
    assert _loaded_after("import prm_sync.sweep") == []


def test_drawing_sweep_figures_does_not_load_pyplot(small_table):
    loaded = _loaded_after(f"from prm_sync import sweep\nsweep.sweep_figures({str(small_table)!r})")
    assert "matplotlib" in loaded and "matplotlib.pyplot" not in loaded


def test_time_series_are_saved_when_asked(tmp_path):
    from prm_sync.simulation import SimulationResult

    spec = sweep.parse_spec({"sweep": {"seeds": 2}, "fixed": {"duration": 0.05},
                             "grid": {"variant": ["smc"]}})
    out, series = tmp_path / "t.csv", tmp_path / "series"
    sweep.run_sweep(spec, out, workers=0, log=None, series_dir=series)
    _, rows = sweep.read_table(out)
    assert len(rows) == 2
    for row in rows:
        r = SimulationResult.load(series / f"{row['run_id']}.npz")
        assert r.ok and r.seed == int(row["seed"])
        assert float(row["e_z_max_all"]) == pytest.approx(np.abs(r.e[:, 0]).max() * 1e3)


def test_a_retried_run_counts_by_its_last_row():
    """latest_rows: a run id written twice (an error row, then its retry) counts once, by the
    row written last, in the order of the table."""
    rows = [{"run_id": "a", "status": "error"}, {"run_id": "b", "status": "completed"},
            {"run_id": "a", "status": "completed"}]
    latest = sweep.latest_rows(rows)
    assert [r["run_id"] for r in latest] == ["b", "a"]
    assert {r["run_id"]: r["status"] for r in latest} == {"a": "completed", "b": "completed"}


# -- the wall-clock limit of a run (--run-timeout) --------------------------------------------

#: Run in a worker process (client.run(exec, ...)): the run with noise 7 hangs (sleeps) before
#: it simulates, as a run stuck outside the C loop would; the grace after the limit is short.
_HANG = """
import time
from prm_sync.sweep import runs
real = getattr(runs.task_arguments, "real", runs.task_arguments)
def hanging(task):
    if task["settings"]["noise"] == 7.0:
        time.sleep(30)
    return real(task)
hanging.real = real
runs.task_arguments, runs.STOP_GRACE = hanging, 0.2
"""
_UNHANG = """
from prm_sync.sweep import runs
runs.task_arguments = getattr(runs.task_arguments, "real", runs.task_arguments)
runs.STOP_GRACE = 5.0
"""


def _hung_run_checks(rows, n):
    by_noise = {float(r["noise"]): r for r in rows}
    assert len(rows) == n
    hung = by_noise[7.0]
    assert hung["status"] == "timeout" and hung["status_code"] == "-1"
    assert "limit of 0.5 s" in hung["reason"] and "did not stop" in hung["reason"]
    assert hung["stop_time"] == hung["e_z_rms_all"] == ""
    assert 0.5 <= float(hung["elapsed_s"]) < 10
    assert all(r["status"] == "completed" for k, r in by_noise.items() if k != 7.0)


def test_a_hung_run_is_a_timeout_row_and_the_sweep_goes_on(client, tmp_path, monkeypatch):
    spec = sweep.parse_spec({"fixed": {"duration": 0.05}, "grid": {"noise": [5.0, 7.0, 9.0]}})
    # in this process (--workers 0)
    from prm_sync.sweep import runs

    exec(_HANG, {})
    try:
        out = tmp_path / "hung.csv"
        summary = sweep.run_sweep(spec, out, workers=0, log=None, run_timeout=0.5)
        assert summary["statuses"] == {"completed": 2, "timeout": 1}
        _hung_run_checks(sweep.read_table(out)[1], 3)
    finally:
        exec(_UNHANG, {})
    assert runs.STOP_GRACE == 5.0
    # on the Dask workers (processes of their own), into SQLite
    client.run(exec, _HANG, {})
    try:
        db = tmp_path / "hung.sqlite"
        summary = sweep.run_sweep(spec, db, client=client, log=None, run_timeout=0.5)
        assert summary["statuses"] == {"completed": 2, "timeout": 1}
        _hung_run_checks(sweep.read_table(db)[1], 3)
    finally:
        client.run(exec, _UNHANG, {})
    # a resume skips the timeout row; --retry-errors runs it again (now it completes) and
    # the new row supersedes it in both formats
    for table in (out, db):
        assert sweep.run_sweep(spec, table, workers=0, log=None)["submitted"] == 0
        again = sweep.run_sweep(spec, table, workers=0, log=None, retry_errors=True)
        assert again["submitted"] == 1 and again["statuses"] == {"completed": 1}
        rows = sweep.latest_rows(sweep.read_table(table)[1])
        assert len(rows) == 3 and {r["status"] for r in rows} == {"completed"}


def test_a_long_simulation_is_stopped_at_the_run_timeout(tmp_path, capsys):
    """A run still in its C loop at the limit stops within a period: a timeout row with the
    metrics of the samples until then (60 s of simulated time take over 2 s here)."""
    spec = sweep.parse_spec({"grid": {"duration": [0.05, 60.0]}})
    out = tmp_path / "long.sqlite"
    summary = sweep.run_sweep(spec, out, workers=0, run_timeout=0.5)
    assert summary["statuses"] == {"completed": 1, "timeout": 1}
    assert "wall-clock limit of 0.5 s per run" in capsys.readouterr().err  # progress says why
    rows = {float(r["duration"]): r for r in sweep.read_table(out)[1]}
    long = rows[60.0]
    assert long["status"] == "timeout" and long["status_code"] == "10"  # PRM_ERR_INTERRUPTED
    assert 0 < float(long["stop_time"]) < 30 and f"t = {float(long['stop_time']):g} s" in \
        long["reason"]
    assert float(long["e_z_rms_all"]) > 0 and float(long["m_platform_hat"]) > 0
    assert 0.5 <= float(long["elapsed_s"]) < 5
    assert rows[0.05]["status"] == "completed"
    # the CLI: the same limit as an option, exit status 1 for a timeout, 2 for a bad limit
    path = _write_spec(tmp_path / "s.toml", "[grid]\nduration = [0.05, 60.0]\n")
    csv = tmp_path / "long.csv"
    assert main(["sweep", str(path), "--out", str(csv), "--workers", "0",
                 "--run-timeout", "0.5"]) == 1
    assert "timeout: 1" in capsys.readouterr().err
    assert {r["status"] for r in sweep.read_table(csv)[1]} == {"completed", "timeout"}
    for bad, why in (("0", "must be positive"), ("nan", "must be finite or inf"),
                     ("-3", "must be positive")):
        assert main(["sweep", str(path), "--out", str(tmp_path / "x.csv"), "--workers", "0",
                     "--run-timeout", bad]) == 2
        assert f"--run-timeout {float(bad)!r}: {why}" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_the_run_timeout_is_bounded_in_the_one_table():
    from prm_sync.config.settings import BOUNDS
    from prm_sync.sweep.execute import DEFAULT_RUN_TIMEOUT

    b = BOUNDS["run_timeout"]
    assert b.problem(DEFAULT_RUN_TIMEOUT) is None and b.problem(float("inf")) is None
    assert b.problem(0.0) == "must be positive"
    with pytest.raises(sweep.SpecError, match="--run-timeout -1.0: must be positive"):
        sweep.run_tasks([], "unused.csv", run_timeout=-1.0)


def test_chunks_are_whole_lockstep_groups(tmp_path, monkeypatch):
    from prm_sync.simulation import lanes
    from prm_sync.sweep import execute

    # The sizing rule: about CHUNK_SECONDS of measured work, at most a share of what is left
    # per thread, rounded up to whole groups of `group` runs.
    c = execute._Chunker(None, None, group=4)
    assert c.size(2) == 1  # nothing measured yet: one run, to measure
    c.observe([{"elapsed_s": 0.3}])  # 8-s runs: 0.5 s of work is one run, so one group
    assert c.size(2) == 4
    c = execute._Chunker(None, 100, group=4)
    c.observe([{"elapsed_s": 0.05}])  # 10 runs of work -> 12, three groups
    assert c.size(2) == 12
    c.taken = 90  # 10 left over 2 threads: a share of 3 -> one group
    assert c.size(2) == 4
    assert execute._Chunker(7, 100, group=4).size(2) == 7  # --chunk is taken as given
    one = execute._Chunker(None, 100, group=1)
    one.observe([{"elapsed_s": 0.3}])
    assert one.size(2) == 1

    # A sweep in this process: after the first, measured, run every chunk but the last is a
    # whole number of groups, and every run is in the table once.
    sizes = []
    real = execute.run_chunk

    def recording(tasks):
        sizes.append(len(tasks))
        return real(tasks)

    monkeypatch.setattr(execute, "run_chunk", recording)
    spec = sweep.parse_spec({"sweep": {"seeds": 50}, "fixed": {"duration": 0.002}})
    out = tmp_path / "groups.csv"
    sweep.run_sweep(spec, out, workers=0, log=None)
    assert sizes[0] == 1 and sum(sizes) == 50 and len(sizes) > 3
    assert all(n % lanes() == 0 for n in sizes[1:-1]), sizes
    _, rows = sweep.read_table(out)
    assert sorted(r["run_id"] for r in rows) == sorted(t["run_id"] for t in sweep.expand(spec))
