"""The README's published numbers, and the command line's success paths that produce them.

REGRESSION PINS, not independent references: tests/published.toml records what the code
produced once (date, commit); these tests recompute each number through the command line
(tests/published.py) and compare it to 1 %. A failure says the published tables no longer
describe the code: either a regression, or a deliberate change after which the pins are
re-recorded (`python tools/published.py --record`) and the README updated from its output.
Whether the numbers are right is for the independent checks (Lagrange, finite differences,
the numpy closed loop, ...) of the other tests.

Each subcommand's success path is asserted on its outputs: `simulate` (its .npz files and
summary.csv against the saved results), `adaptation` (its table), `model` (the home pose
against the runtime, the operation counts against the kernels), `figures` (ten image files)
and `identify` (its table against the configured parameters, and the saved estimate read
back by `simulate --theta-hat0`).
"""

from __future__ import annotations

import re

import numpy as np
import published
import pytest
from conftest import GENERATED, ROOT

from prm_sync import Model, SimulationResult, simulate
from prm_sync.report import metrics

PINS = published.load()
TOL = PINS["meta"]["tolerance"]  # 1 %
LABELS = {"smc": "AS-SMC", "high_gain": "AS-High-Gain", "high_frequency": "AS-High-Frequency"}


def pinned(got, want, what: str) -> None:
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, what
    assert np.all(np.abs(got - want) <= TOL * np.abs(want)), (
        f"{what}: {got.tolist()} differs from the published {want.tolist()} by more than "
        f"{TOL:.0%} (tests/published.toml, recorded {PINS['meta']['date']} at "
        f"{PINS['meta']['commit']})")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return published.demo(tmp_path_factory.mktemp("demo"))


# -- prm-sync simulate: the demo's runs -------------------------------------------------------

def test_simulate_writes_each_run_and_its_summary(demo):
    assert demo["status"] == 0, demo["stdout"][-2000:]
    stdout = demo["stdout"]
    for v, label in LABELS.items():
        assert f"{label}: completed" in stdout, v
        r = demo["results"][v]
        assert r.ok and r.variant == v and r.t.size == 8000 and r.t[-1] == pytest.approx(7.999)
    assert "wrote " in stdout and "summary.csv" in stdout
    # summary.csv holds, for each saved run, exactly what report.metrics says of it
    for v, r in demo["results"].items():
        rows = [s for s in demo["summary"] if s["controller"] == v
                and s["quantity"] != "final_estimate"]
        want = metrics(r)
        assert len(rows) == len(want) == 34
        for s, w in zip(rows, want):
            assert (s["quantity"], s["component"], s["window"]) == (
                w["quantity"], w["component"], w["window"])
            assert float(s["rms"]) == w["rms"] and float(s["max"]) == w["max"]
        estimates = {s["component"]: float(s["rms"]) for s in demo["summary"]
                     if s["controller"] == v and s["quantity"] == "final_estimate"}
        for name, value in estimates.items():
            assert value == r.estimate(name)[1][-1], (v, name)


def test_the_demo_numbers_are_the_published_ones(demo):
    got = demo["figures"]["demo"]
    for v in LABELS:
        for key, want in PINS["demo"][v].items():
            pinned(got[v][key], want, f"{v} {key}")
    pinned(got["noise"]["rms_e_z_last4s_mm"], PINS["demo"]["noise"]["rms_e_z_last4s_mm"],
           "noise study")
    # the README's "m_platform ends at 9.8 kg against 12.75 kg"
    assert all(9.7 < got[v]["final_estimates_kg"][0] < 9.9 for v in LABELS)


def test_the_claims_verdicts_are_the_published_ones(demo):
    claims = demo["figures"]["claims"]
    assert claims["verdicts"] == PINS["claims"]["verdicts"]
    # every window's verdicts, and the numbers each was decided on (the README's claim 4 is
    # the last 4 s)
    assert claims["windows"] == PINS["claims"]["windows"]
    assert list(claims["values"]) == list(PINS["claims"]["values"])
    for key, values in claims["values"].items():
        pinned(values, PINS["claims"]["values"][key], f"claim {key}")
    # each claim is judged per window, and its whole-run line states the numbers it was
    # decided on: for claims 1 and 2 those of the demo's runs (RMS e_z, RMS eps_2)
    d = demo["figures"]["demo"]
    whole = [line.split() for line in demo["claims"] if line.strip().startswith("whole run")]
    assert len(whole) == 4
    for k, key in ((0, "rms_e_z_mm"), (1, "rms_eps_2")):
        stated = [float(x) for x in whole[k][2:5]]
        np.testing.assert_allclose(stated, [d[v][key] for v in LABELS], rtol=5e-3)


# -- prm-sync adaptation -----------------------------------------------------------------------

def test_adaptation_prints_the_published_table():
    a = published.adaptation()
    assert a["status"] == 0, a["stdout"][-2000:]
    assert list(a["rows"]) == list(PINS["adaptation"]), a["stdout"]
    for key, values in a["rows"].items():
        pinned(values, PINS["adaptation"][key], f"adaptation {key}")
        assert values[2] / values[3] > 20  # the README's "both shrink the identifiable error 23x"
    assert "stopped" not in a["stdout"] and "PRM_ERR" not in a["stdout"]


# -- prm-sync model ------------------------------------------------------------------------------

def test_model_prints_the_home_pose_and_the_published_operation_counts():
    m = published.operation_counts()
    assert m["status"] == 0
    assert m["ops"] == PINS["ops"]
    header = (GENERATED / "prm_kernels.h").read_text()
    defined = {k.lower(): int(v) for k, v in re.findall(r"#define PRM_K_(\w+)_OPS (\d+)", header)}
    assert m["ops"] == defined
    stdout = m["stdout"]
    model = Model()
    X = np.array([0.75, 0.0, 0.0])
    assert "home pose X = [0.75, 0.0, 0.0]" in stdout
    q = [float(v) for v in re.search(r"limb lengths q = \[([^\]]*)\]", stdout)[1].split()]
    np.testing.assert_allclose(q, model.inverse_kinematics(X)[0], rtol=0, atol=5e-7)
    blocks = {name: np.array([[float(v) for v in row.strip(" []").split()]
                              for row in re.search(rf"{name} =\n((?:[ \[].*\n)+)", stdout)[1]
                              .strip().splitlines()])
              for name in ("J0", "M")}
    np.testing.assert_allclose(blocks["J0"], model.jacobian(X), rtol=0, atol=5e-7)
    np.testing.assert_allclose(blocks["M"], model.mass_matrix(X), rtol=0, atol=5e-7)
    N = [float(v) for v in re.search(r"N = \[([^\]]*)\]", stdout)[1].split()]
    np.testing.assert_allclose(N, model.gravity(X), rtol=0, atol=5e-7)


# -- prm-sync figures ----------------------------------------------------------------------------

FIGURES = ("fig09_tracking_errors", "fig10_synchronization_errors",
           "fig11_cross_coupling_errors", "fig12_joint_errors", "fig13_force_errors",
           "fig14_force_errors_zoom", "fig15_z_tracking_noise", "fig16_mass_estimates",
           "fig17_platform_inertia_estimates", "fig18_limb_inertia_estimates")


def test_figures_runs_what_is_missing_and_draws_figures_9_to_18(tmp_path):
    status, stdout = published.cli("figures", "--duration", "0.2", "--out", tmp_path)
    assert status == 0, stdout[-2000:]
    runs = sorted(p.name for p in tmp_path.glob("*.npz"))
    assert runs == sorted([f"{v}.npz" for v in LABELS] + ["noise_5.npz", "noise_10.npz",
                                                           "noise_40.npz"])
    for name in runs:
        r = SimulationResult.load(tmp_path / name)
        assert r.ok and r.t.size == 200
    pngs = sorted(tmp_path.glob("*.png"))
    assert [p.stem for p in pngs] == list(FIGURES)
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, p.name
        assert f"wrote {p}" in stdout
    assert len({p.read_bytes() for p in pngs}) == 10  # ten different figures


# -- prm-sync identify, and its estimate back into simulate ----------------------------------

def test_identify_prints_the_estimates_and_saves_them_for_simulate(tmp_path):
    model = Model()
    r = simulate(model, trajectory=ROOT / "examples" / "excitation.toml", noise=0.0)
    assert r.ok
    r.save(tmp_path / "run.npz")
    status, stdout = published.cli("identify", tmp_path / "run.npz", "--save",
                                   tmp_path / "p.npz")
    assert status == 0, stdout[-2000:]
    lines = stdout.splitlines()
    assert lines[0].startswith("base parameter") and "configured" in lines[0]
    end = next(k for k, line in enumerate(lines) if line.startswith("exact log"))
    # a base parameter's row; a long definition goes on over further lines, indented
    rows = [line for line in lines[1:end] if not line.startswith(" ")]
    assert len(rows) == model.n_base, lines[:end]
    names: list[str] = []  # each definition whole (the longest, 68 characters, wraps)
    for line in lines[1:end]:
        if line.startswith(" "):
            names[-1] += " " + line[:56].strip()
        else:
            names.append(line[:56].strip())
    assert [n.replace(" ", "") for n in names] == [
        n.replace(" ", "") for n in model.library.meta.BASE_NAMES]
    beta = model.base_parameters()
    for i, row in enumerate(rows):  # columns: LS estimate, std err, consistent, configured
        ls, _, consistent, configured = (float(row[a:b]) for a, b in
                                         ((67, 79), (79, 89), (89, 101), (101, 113)))
        assert configured == pytest.approx(beta[i], rel=5e-5, abs=0)  # printed to 5 digits
        assert ls == pytest.approx(beta[i], rel=1e-4, abs=0), row  # exact: equal to 5 digits
        assert consistent == pytest.approx(beta[i], rel=1e-4, abs=0), row
    summary = lines[end]
    m = re.fullmatch(r"exact log, 8000 samples; condition number (\S+) \(unit columns (\S+)\);"
                     r" residual RMS .*", summary)
    assert m, summary
    # the README's "condition number 1.3e4; 4488 with unit columns"
    assert float(m[1]) == pytest.approx(1.3e4, rel=0.05) and float(m[2]) == pytest.approx(
        4488, rel=0.01)
    assert "wrote " in stdout and str(tmp_path / "p.npz") in stdout
    with np.load(tmp_path / "p.npz") as saved:
        theta = saved["theta"]
    np.testing.assert_allclose(model.base_parameters(theta), beta, rtol=1e-8)
    # the saved estimate starts the adaptive law of a run on the command line
    status, stdout = published.cli("simulate", "--controller", "smc", "--duration", "0.01",
                                   "--theta-hat0", tmp_path / "p.npz", "--out", tmp_path / "s")
    assert status == 0, stdout
    np.testing.assert_array_equal(SimulationResult.load(tmp_path / "s" / "smc.npz").theta_hat[0],
                                  theta)


# -- the achieved figures of the independent checks ------------------------------------------

def test_each_achieved_figure_is_stated_beside_its_test():
    """published.toml's [verification] (what the README quotes) is what the tests state next
    to their tolerances: one text, in both places."""
    for key, v in PINS["verification"].items():
        text = (ROOT / v["test"]).read_text()
        assert v["text"] in text, f"{key}: {v['text']} is not stated in {v['test']}"
