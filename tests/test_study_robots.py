"""`prm-sync study` and `prm-sync demo` for robots other than the paper's (the 3-RPS and the
6-UPS of examples/robots/): generic metrics checked against numpy on the same runs simulated
here, the paper's claims not judged for them, a stopped run reported with its reason (exit 1),
the paper's robot told apart by `prm_sync.report.is_paper_robot`."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from example_robots import CONFIGS, robot

from prm_sync import Model, simulate, study
from prm_sync.report import is_paper_robot

DURATION = 0.3  # s of robot time per run
GENERIC = "the paper's claims are the 2RPU-2SPR's; this robot: generic metrics"
CLAIM_LINES = ("1. AS-SMC and AS-High-Frequency track better", "holds if SMC < HG",
               "The paper's claims in this simulation", "Final estimates against the paper's")


def _cli(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "prm_sync", *argv], capture_output=True,
                          text=True, timeout=600, stdin=subprocess.DEVNULL,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _expected(r, duration: float) -> dict[str, object]:
    """The generic metrics of a run from its arrays, written from their definitions."""
    e = (r.X_d - r.X) * 1e3  # mm, mrad
    start = duration - min(4.0, duration / 2)
    keep = r.t >= start - 1e-12
    rms = np.sqrt(np.mean(e[keep] ** 2, axis=0))
    peak = np.max(np.abs(e[keep]), axis=0)
    last = -1
    for k in range(len(r.t)):
        if np.any(np.abs(e[k]) > 2.0 * peak):
            last = k
    conv = 0.0 if last < 0 else r.t[last + 1]
    force = max(np.max(np.abs(r.tau_a)), np.max(np.abs(r.stop_tau_a)))
    theta = np.asarray(r.theta)
    rel = [abs(r.theta_hat[-1, j] - r.theta_hat[0, j]) / theta[j]
           for j in range(theta.size) if theta[j] > 0]
    return dict(rms=rms, peak=peak, conv=conv, force=force, drift=max(rel))


@pytest.fixture(scope="module", params=["3rps", "6ups"])
def other(request):
    """(name, configuration path, library dir, Model) of another robot than the paper's."""
    _, model, _ = robot(request.param)
    return request.param, CONFIGS[request.param], Path(model.library.origin), model


def test_the_paper_robot_is_told_by_its_structure(other):
    name, _, _, model = other
    assert is_paper_robot(Model()) and is_paper_robot(simulate(duration=0.01))
    assert not is_paper_robot(model)
    assert not is_paper_robot(simulate(model, duration=0.01))


def test_study_of_another_robot_gives_its_metrics_not_the_papers_claims(other, tmp_path):
    name, cfg, lib, model = other
    out = tmp_path / "study"
    res = _cli("study", "--config", str(cfg), "--library", str(lib), "--seeds", "1",
               "--duration", str(DURATION), "--workers", "1", "--point", "default",
               "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    assert GENERIC in res.stdout
    for line in CLAIM_LINES:
        assert line not in res.stdout, line
    assert not (out / "study.csv").exists()  # the claims' table: the paper's robot only
    assert (out / "metrics.png").stat().st_size > 10_000
    assert (out / "study.txt").read_text().strip() in res.stdout
    rows = _rows(out / "metrics.csv")
    coords, units = model.task_coordinates, model.coordinate_units
    milli = ["mm" if u == "m" else "mrad" for u in units]
    assert [(r["controller"], float(r["noise"])) for r in rows] == [
        ("smc", 5.0), ("high_gain", 5.0), ("high_frequency", 5.0), ("high_frequency", 10.0),
        ("high_frequency", 40.0)]
    for row in rows:
        r = simulate(model, duration=DURATION, seed=1, variant=row["controller"],
                     noise=float(row["noise"]))
        assert r.ok and row["status"] == "PRM_OK" and row["reason"] == "completed"
        want = _expected(r, DURATION)
        got_rms = [float(row[f"rms_{c}_{u}"]) for c, u in zip(coords, milli)]
        got_peak = [float(row[f"peak_{c}_{u}"]) for c, u in zip(coords, milli)]
        np.testing.assert_allclose(got_rms, want["rms"], rtol=1e-7)
        np.testing.assert_allclose(got_peak, want["peak"], rtol=1e-7)
        assert float(row["convergence_time"]) == pytest.approx(want["conv"], abs=1e-12)
        assert float(row["peak_force"]) == pytest.approx(want["force"], rel=1e-7)
        assert float(row["drift"]) == pytest.approx(want["drift"], rel=1e-7)
    # the text names every coordinate in its unit
    for c, u in zip(coords, milli):
        assert f"{c} ({u})" in res.stdout


def test_a_run_that_stops_is_a_result_with_its_reason_and_exit_1(tmp_path):
    _, model, _ = robot("3rps")
    out = tmp_path / "study"
    res = _cli("study", "--config", str(CONFIGS["3rps"]), "--library",
               str(model.library.origin), "--seeds", "1", "--duration", str(DURATION),
               "--workers", "1", "--point", "Gamma x 10", "--out", str(out))
    assert res.returncode == 1, (res.stdout[-2000:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr
    # the same run here: ten times the configuration's Gamma, at noise 40
    with CONFIGS["3rps"].open("rb") as f:
        gamma = [10.0 * g for g in tomllib.load(f)["controller"]["Gamma"]]
    rows = {(r["controller"], float(r["noise"])): r for r in _rows(out / "metrics.csv")}
    stopped = {k: r for k, r in rows.items() if r["status"] != "PRM_OK"}
    assert stopped, rows
    for (variant, noise), row in stopped.items():
        r = simulate(model, duration=DURATION, seed=1, variant=variant, noise=noise,
                     Gamma=gamma)
        assert not r.ok and row["status"] == r.status_name
        assert float(row["stop_time"]) == pytest.approx(r.stop_time)
        assert row["reason"] == r.reason and "force_max" in row["reason"]
        assert row[f"rms_{model.task_coordinates[0]}_mm"] == ""  # no steady-window metric
        assert r.reason in res.stdout  # listed with its reason
    assert "Runs that stopped early" in res.stdout
    assert f"{len(stopped)} of the 5 runs stopped early" in res.stderr
    assert "PRM_ERR_SATURATED" in res.stderr


def test_a_point_only_for_the_papers_robot_is_skipped_with_its_reason(tmp_path):
    _, model, _ = robot("3rps")
    lib = str(model.library.origin)
    res = _cli("study", "--config", str(CONFIGS["3rps"]), "--library", lib, "--seeds", "1",
               "--point", "scenario paper-estimates", "--out", str(tmp_path / "a"))
    assert res.returncode == 2 and "error: --point 'scenario paper-estimates'" in res.stderr
    assert "only for the paper's robot" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "a").exists() or not list((tmp_path / "a").iterdir())
    # in the whole study it is skipped, and said so (the API: the same)
    st = study.run([study.POINTS[0], study.POINTS[-1]], seeds=[1], duration=0.05,
                   config_path=CONFIGS["3rps"], library=lib, workers=1)
    assert not st.paper and st.rows == [] and list(st.skipped) == ["scenario paper-estimates"]
    assert {m.point for m in st.metrics} == {"default"}
    assert "Points skipped for this robot" in study.format_run(st)
    with pytest.raises(ValueError, match="the paper's claims are the 2RPU-2SPR's"):
        study.run_study([study.POINTS[0]], seeds=[1], duration=0.05,
                        config_path=CONFIGS["3rps"], library=lib, workers=1)


def test_points_scale_the_robots_own_settings():
    for name in ("3rps", "6ups"):
        cfg, model, _ = robot(name)
        gamma = study.POINTS[9].run_settings(config=cfg).Gamma
        np.testing.assert_array_equal(gamma, 10.0 * np.asarray(cfg.controller.Gamma))
        offset = study.POINTS[10].run_settings(config=cfg).initial_offset
        assert list(offset) == [0.0] * model.n_x
    # the paper's robot: the values the study always ran
    from prm_sync import config

    s = study.POINTS[9].run_settings(config=config.load())
    assert s.Gamma == [20.0, 0.2, 0.2, 0.2] * 9
    assert study.POINTS[10].run_settings(config=config.load()).initial_offset == [0.0] * 3
    with pytest.raises(ValueError, match="scale 'K'"):
        study.Point("bad", "K", scale={"K": 2.0})
    with pytest.raises(ValueError, match="finite"):
        study.Point("bad", "Gamma", scale={"Gamma": math.nan})


def test_the_metrics_figure_has_a_column_per_coordinate():
    _, model, _ = robot("6ups")
    st = study.run([study.POINTS[0]], seeds=[1], duration=0.05, config_path=CONFIGS["6ups"],
                   library=str(model.library.origin), workers=1)
    fig = study.metrics_figure(st.metrics)
    panels = [a for a in fig.axes if a.get_title()]
    assert len(panels) == len(study.RUNS)
    for ax in panels:
        labels = [t.get_text().split("\n")[0] for t in ax.get_xticklabels()]
        assert labels == list(model.task_coordinates)


def test_demo_of_another_robot_prints_its_metrics_not_the_papers_claims(tmp_path):
    from prm_sync import figures

    _, model, _ = robot("3rps")
    out = tmp_path / "demo"
    res = _cli("demo", "--config", str(CONFIGS["3rps"]), "--library",
               str(model.library.origin), "--duration", "0.1", "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    for line in CLAIM_LINES:
        assert line not in res.stdout, line
    assert "The paper's claims are the 2RPU-2SPR's; this robot (3-RPS): generic metrics" \
        in res.stdout
    assert "converged" in res.stdout and "peak force" in res.stdout
    # no paper's estimate is drawn on another robot's estimates
    runs = {v: simulate(model, variant=v, duration=0.05) for v in ("smc", "high_frequency")}
    for draw in (figures.mass_estimates, figures.platform_inertia_estimates):
        labels = [line.get_label() for ax in draw(runs).axes for line in ax.get_lines()]
        assert labels and not any(lab.startswith("paper's") for lab in labels), labels
    paper = figures.mass_estimates(simulate(duration=0.05))
    assert any(line.get_label().startswith("paper's") for ax in paper.axes
               for line in ax.get_lines())


def test_metrics_over_the_seeds_are_the_medians_of_each_seeds():
    _, model, _ = robot("3rps")
    st = study.run([study.POINTS[0]], seeds=[1, 2, 3], duration=0.05,
                   config_path=CONFIGS["3rps"], library=str(model.library.origin), workers=1)
    summary = study.metric_summary(st.metrics)
    for variant, noise in study.RUNS:
        name = study.run_name(variant, noise)
        per_seed = [m.run for m in st.metrics if (m.run.variant, m.run.noise) == (variant, noise)]
        assert [m.seed for m in st.metrics
                if (m.run.variant, m.run.noise) == (variant, noise)] == [1, 2, 3]
        v = summary[("default", name)]
        assert v["completed"] == v["seeds"] == 3
        for j in range(model.n_x):
            assert v["rms"][j] == np.median([m.rms[j] for m in per_seed])
        assert v["peak_force"] == np.median([m.peak_force for m in per_seed])
    # the seeds differ (the disturbance draws): the medians are not one seed's copy
    rms = [m.run.rms[0] for m in st.metrics if m.run.variant == "smc"]
    assert len(set(rms)) == 3


def test_adaptation_of_another_robot_compares_the_laws_on_its_own_workspace():
    """`prm-sync adaptation` for the 3-RPS: the identifiable error is stacked at poses of its
    own workspace box (it used to draw the 2RPU-2SPR's and fail), the table names its first
    two coordinates, and each row's RMS error equals that of the same run made here."""
    cfg, model, _ = robot("3rps")
    res = _cli("adaptation", "--config", str(CONFIGS["3rps"]), "--library",
               str(model.library.origin))
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert "RMS e_z last 4 s" in lines[0] and "RMS e_alpha" in lines[0]
    assert lines[1].split()[:2] == ["(mm)", "(mrad)"]
    rows = [line.split() for line in lines[2:]]
    # label, law, RMS e_z, RMS e_alpha, ident. error start, "->", end, median, run time
    assert len(rows) == 6 and {r[1] for r in rows} == {"standard", "base"}
    for row in rows[:2]:  # AS-SMC, standard and base: independent runs
        assert row[0] == "AS-SMC"
        r = simulate(model, variant="smc", parameters=row[1])
        last = r.t >= r.t[-1] - 4.0
        rms = np.sqrt(np.mean(r.e[last] ** 2, axis=0)) * 1e3
        np.testing.assert_allclose([float(row[2]), float(row[3])], rms[:2], rtol=1e-3)
        # the identifiable error falls from the initial estimate's
        assert float(row[6]) < float(row[4])
