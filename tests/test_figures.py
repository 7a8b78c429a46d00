"""prm_sync.figures: each figure function returns a Figure of its own, save_all writes PNG, PDF
and SVG files, also for runs that stopped early, and drawing leaves pyplot and the backend alone.

Uses small fake SimulationResult objects, so no long simulation is run; the test of saved
results draws a few short real runs.
"""

import json
import subprocess
import sys
import textwrap

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from prm_sync import cli, figures
from prm_sync.config import N_THETA
from prm_sync.results import SimulationResult, series_widths

SERIES = series_widths(3, 4, 36)

SIGNATURES = {"png": (b"\x89PNG\r\n\x1a\n",), "pdf": (b"%PDF",), "svg": (b"<?xml", b"<svg")}
FIGURES = (
    "fig09_tracking_errors", "fig10_synchronization_errors", "fig11_cross_coupling_errors",
    "fig12_joint_errors", "fig13_force_errors", "fig14_force_errors_zoom",
    "fig15_z_tracking_noise", "fig16_mass_estimates", "fig17_platform_inertia_estimates",
    "fig18_limb_inertia_estimates",
)
NO_NOISE = tuple(f for f in FIGURES if not f.startswith("fig15"))
# (function, stem, number of axes for the three runs of `runs`)
FUNCTIONS = (
    (figures.tracking_errors, "fig09_tracking_errors", 3 * 2),  # 3 components x 2 windows
    (figures.synchronization_errors, "fig10_synchronization_errors", 3 * 2),
    (figures.cross_coupling_errors, "fig11_cross_coupling_errors", 3 * 2),
    (figures.joint_errors, "fig12_joint_errors", 4 * 2),  # 4 joints x 2 windows
    (figures.force_errors, "fig13_force_errors", 4 * 2),
    (figures.force_errors_zoom, "fig14_force_errors_zoom", 4 * 3),  # 4 joints x 3 runs
    (figures.mass_estimates, "fig16_mass_estimates", 3),  # one panel per parameter
    (figures.platform_inertia_estimates, "fig17_platform_inertia_estimates", 3),
    (figures.limb_inertia_estimates, "fig18_limb_inertia_estimates", 2),
)


def fake_result(rng, variant, *, n=50, noise=5.0, status=0):
    """A run of n samples over 8 s of random series; status != 0 stops it at 60 % of that."""
    t = np.linspace(0.0, 8.0, n)
    if status:
        t = t[: int(0.6 * n)]
    series = {k: (t if k == "t" else rng.normal(size=(len(t), w)) * 1e-3)
              for k, w in SERIES.items()}
    theta = rng.uniform(0.01, 10.0, N_THETA)
    series["theta_hat"] = theta * (0.7 + 0.1 * rng.random((len(t), N_THETA)))
    return SimulationResult(
        variant=variant, period=1e-4, noise=noise, seed=1, theta=theta, series=series,
        status=status, stop_step=int(t[-1] / 1e-4), stop_time=float(t[-1]),
        stop_X=np.array([0.75, 0.1, -0.1]), stop_Xdot=np.zeros(3))


@pytest.fixture
def runs(rng):
    results = {"smc": fake_result(rng, "smc"),
               "high_gain": fake_result(rng, "high_gain", status=6),
               "high_frequency": fake_result(rng, "high_frequency")}
    noise = {a: fake_result(rng, "high_frequency", noise=a, status=6 if a == 40.0 else 0)
             for a in (5.0, 10.0, 40.0)}
    return results, noise


def texts(fig):
    """The figure-level texts: title and the note under it."""
    return "\n".join(t.get_text() for t in fig.texts)


def tiny_figure(*args):
    fig = Figure(figsize=(1, 1))
    fig.subplots().plot([0, 1])
    return fig


@pytest.fixture
def stubbed(monkeypatch):
    """Every figure drawn as a tiny one, for tests of what save_all writes (which is fast)."""
    for stem in figures.RESULT_FIGURES:
        monkeypatch.setitem(figures.RESULT_FIGURES, stem, tiny_figure)
    monkeypatch.setattr(figures, "_noise_figure", tiny_figure)


def test_fake_runs_cover_the_not_ok_path(runs):
    results, noise = runs
    assert results["smc"].ok and not results["high_gain"].ok and not noise[40.0].ok
    assert "PRM_ERR_STROKE" in results["high_gain"].reason


@pytest.mark.parametrize("function, stem, n_axes", FUNCTIONS, ids=[s for _, s, _ in FUNCTIONS])
def test_each_figure_function_returns_a_figure_of_its_own(runs, function, stem, n_axes):
    results, _ = runs
    fig = function(results)
    assert isinstance(fig, Figure) and len(fig.axes) == n_axes
    assert f"Fig. {int(stem[3:5])}:" in function.__doc__
    assert "Run did not complete - AS-High-Gain: stopped (PRM_ERR_STROKE)" in texts(fig)
    # The first panel: a line per run (the zoom: one run per column) and the zero line or
    # the true value; Figs. 16-18 also the paper's final estimate.
    estimates = stem[:5] in ("fig16", "fig17", "fig18")
    assert len(fig.axes[0].get_lines()) == (2 if stem.startswith("fig14") else
                                            5 if estimates else 4)
    if estimates:
        from prm_sync.scenarios import PAPER_ESTIMATES

        labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
        assert any(lb.startswith("paper's final estimate") for lb in labels)
        paper = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("paper")]
        assert paper[0].get_ydata()[0] in PAPER_ESTIMATES.values()
    # A single run draws too; without a stopped run there is no note.
    assert "Run did not complete" not in texts(function(results["smc"]))


def test_noise_tracking(runs):
    _, noise = runs
    fig = figures.noise_tracking(noise)
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    assert "Run did not complete - noise 40: stopped" in texts(fig)
    # z_d and one z per amplitude; the same from runs keyed by their noise, in any order.
    assert len(fig.axes[0].get_lines()) == 1 + 3
    again = figures.noise_tracking(list(noise.values())[::-1])
    assert [ln.get_label() for ln in again.axes[1].get_lines()] == \
        [ln.get_label() for ln in fig.axes[1].get_lines()] == \
        ["noise 5", "noise 10", f"noise 40 (stopped at t = {noise[40.0].stop_time:.3f} s)"]


@pytest.mark.parametrize("function", [figures.tracking_errors, figures.noise_tracking])
def test_no_runs_is_an_error(function):
    with pytest.raises(ValueError, match="no .*to draw"):
        function({})
    with pytest.raises(TypeError, match="expected SimulationResult runs, got str"):
        function(["not a result"])


def test_figures_are_keyed_by_file_stem_in_figure_order(runs, monkeypatch):
    results, noise = runs
    figs = figures.figures(list(results.values()), noise)  # a list of runs will do
    assert tuple(figs) == FIGURES
    assert all(isinstance(f, Figure) for f in figs.values())
    # Fig. 19 (actuator parameters) only for a robot whose model has them: not these runs
    assert tuple(figures.RESULT_FIGURES) == NO_NOISE + ("fig19_actuator_estimates",)
    assert set(figures.OPTIONAL_FIGURES) == {"fig19_actuator_estimates"}
    for function, stem, n_axes in FUNCTIONS:
        assert figures.RESULT_FIGURES[stem] is function
        assert len(figs[stem].axes) == n_axes
    assert len(figs["fig15_z_tracking_noise"].axes) == 3
    for stem in NO_NOISE:  # only which figures are drawn matters from here
        monkeypatch.setitem(figures.RESULT_FIGURES, stem, tiny_figure)
    for no_noise in (None, {}, []):  # Fig. 15 needs noise runs
        assert tuple(figures.figures(results, no_noise)) == NO_NOISE


def test_save_all_writes_every_figure_in_every_format(runs, tmp_path, stubbed):
    results, noise = runs
    out = tmp_path / "figs"  # does not exist yet: save_all creates it
    formats = ("png", "pdf", "svg")
    paths = figures.save_all(results, noise, out, formats=formats)
    assert paths == [out / f"{name}.{fmt}" for name in FIGURES for fmt in formats]
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)
    for p in paths:
        assert p.read_bytes().startswith(SIGNATURES[p.suffix[1:]]), p
    # The default is PNG; each format is written once; no noise runs, no Fig. 15.
    assert figures.save_all(results, None, tmp_path / "png") == \
        [tmp_path / "png" / f"{name}.png" for name in NO_NOISE]
    assert figures.save_all(results["smc"], [], tmp_path / "svg", formats=["svg", "svg"]) == \
        [tmp_path / "svg" / f"{name}.svg" for name in NO_NOISE]


@pytest.mark.parametrize("formats, bad", [(("png", "jpeg"), "'jpeg'"), ("PNG", "'PNG'"),
                                          ((), "no figure format")])
def test_save_all_rejects_a_bad_format_before_drawing(runs, tmp_path, formats, bad):
    results, noise = runs
    with pytest.raises(ValueError, match=bad):
        figures.save_all(results, noise, tmp_path / "out", formats=formats)
    assert not (tmp_path / "out").exists()


def test_the_command_line_offers_the_formats_save_all_writes():
    assert cli.FIGURE_FORMATS == figures.FORMATS


def test_drawing_and_saving_leave_pyplot_figures_and_the_backend_alone(runs, tmp_path,
                                                                       monkeypatch):
    import matplotlib.pyplot as plt  # a caller that uses pyplot for figures of its own

    results, noise = runs
    backend = matplotlib.get_backend()
    mine = plt.figure()
    try:
        before = plt.get_fignums()
        figs = figures.figures(results, noise)
        # Saving a real figure in each format (one figure: the others save the same way).
        monkeypatch.setattr(figures, "RESULT_FIGURES", {FIGURES[0]: figures.tracking_errors})
        paths = figures.save_all(results, None, tmp_path, formats=figures.FORMATS[::-1])
        # A notebook shows the figure as PNG also where no matplotlib display hook is set up.
        assert figs[FIGURES[0]]._repr_png_().startswith(SIGNATURES["png"][0])
        assert plt.get_fignums() == before and plt.gcf() is mine  # none added, none closed
        assert matplotlib.get_backend() == backend
    finally:
        plt.close(mine)
    assert all(f.canvas.manager is None for f in figs.values())  # not managed by pyplot
    assert [p.name for p in paths] == [f"{FIGURES[0]}.{fmt}" for fmt in figures.FORMATS[::-1]]
    for p in paths:
        data = p.read_bytes()
        assert len(data) > 10_000 and data.startswith(SIGNATURES[p.suffix[1:]]), p
    # Each file is drawn afresh: the PNG is the same when it is the only format asked for.
    [alone] = figures.save_all(results, None, tmp_path / "alone")
    assert alone.read_bytes() == paths[-1].read_bytes()  # the PNG, saved last above


IMPORT_CHECK = ("import sys, prm_sync.figures; "
                "bad = [m for m in ('matplotlib.pyplot', 'casadi', 'sympy', 'prm_sync._prm') "
                "if m in sys.modules]; assert not bad, bad")


def test_importing_figures_loads_neither_pyplot_nor_symbolic_packages_nor_the_library():
    subprocess.run([sys.executable, "-c", IMPORT_CHECK], check=True)


# Loads saved results with the compiled library unavailable and saves every figure while no
# backend is chosen yet; then draws every figure again, and saves one, under a backend chosen
# with matplotlib.use, and renders one as a notebook would. Reports what it wrote and what it
# saw of pyplot and the backend.
DRAW_SAVED = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    sys.modules["prm_sync._prm"] = None  # importing the compiled library fails
    import matplotlib
    from prm_sync import figures
    from prm_sync.results import SimulationResult

    def backend():  # without resolving it (which imports pyplot)
        return dict.__getitem__(matplotlib.rcParams, "backend")

    d = Path(sys.argv[1])
    results = {p.stem: SimulationResult.load(p) for p in sorted(d.glob("run_*.npz"))}
    noise = {r.noise: r for r in map(SimulationResult.load, sorted(d.glob("noise_*.npz")))}
    unset = backend()
    paths = figures.save_all(results, noise, d / "figs")
    seen = dict(paths=[p.name for p in paths], unset_kept=backend() is unset,
                pyplot_after_save_all="matplotlib.pyplot" in sys.modules)
    matplotlib.use("svg")  # a backend of the caller's
    figs = figures.figures(results, noise)
    figs["fig09_tracking_errors"].savefig(d / "again.pdf")
    png = figs["fig09_tracking_errors"]._repr_png_()  # as a notebook shows it
    seen.update(drawn=list(figs), png=png[:4].decode("latin-1"),
                backend=matplotlib.get_backend(),
                pyplot="matplotlib.pyplot" in sys.modules,
                library=sys.modules["prm_sync._prm"] is not None)
    print(json.dumps(seen))
    """)


@pytest.fixture(scope="module")
def saved_runs(tmp_path_factory):
    """Short real runs of the three controllers and two noise levels, saved as .npz."""
    from prm_sync import simulate

    d = tmp_path_factory.mktemp("saved")
    for v in ("smc", "high_gain", "high_frequency"):
        simulate(variant=v, duration=1.5).save(d / f"run_{v}.npz")
    for a in (5.0, 40.0):
        simulate(variant="high_frequency", duration=1.5, noise=a).save(d / f"noise_{a:g}.npz")
    return d


def test_saved_results_draw_without_the_compiled_library(saved_runs):
    """The result record carries what the figures need; the caller's backend (not chosen yet,
    or chosen with matplotlib.use) stays as it was, and pyplot is never imported."""
    out = subprocess.run([sys.executable, "-c", DRAW_SAVED, str(saved_runs)], check=True,
                         capture_output=True, text=True).stdout
    seen = json.loads(out.splitlines()[-1])
    assert seen == dict(paths=[f"{name}.png" for name in FIGURES], unset_kept=True,
                        pyplot_after_save_all=False, drawn=list(FIGURES), png="\x89PNG",
                        backend="svg",
                        pyplot=False, library=False)
    for name in seen["paths"]:
        data = (saved_runs / "figs" / name).read_bytes()
        assert len(data) > 10_000 and data.startswith(SIGNATURES["png"]), name
    assert (saved_runs / "again.pdf").read_bytes().startswith(SIGNATURES["pdf"])
