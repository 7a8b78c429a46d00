"""What each figure draws is what it says it draws (issue 31).

For Figs. 9-18 every drawn line is matched to the run its legend names, the component its
panel's y-label names and the time window its column's title names, and its data must equal
that series of the run, computed here from the logged series (X_d - X, q_d - q, ...), in the
unit of the y-label; legends' RMS values must be those of the drawn window. The runs are fake,
with independent random series per run and per component, so a figure that drew another
coordinate, another run or another window would fail.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from test_figures import fake_result

from prm_sync import figures

#: y-label unit -> factor from the SI series
UNIT_SCALE = {"mm": 1e3, "mrad": 1e3, "m": 1.0, "rad": 1.0, "N": 1.0, "N m": 1.0,
              "deg": 180.0 / math.pi, "mdeg": 180e3 / math.pi}
TEX = {"alpha": r"\alpha", "beta": r"\beta", "gamma": r"\gamma", "roll": r"\phi",
       "pitch": r"\theta", "yaw": r"\psi"}


@pytest.fixture
def runs(rng):
    """Three runs of one robot (one true theta), each with series of its own."""
    out = {"smc": fake_result(rng, "smc"),
           "high_gain": fake_result(rng, "high_gain", status=6),
           "high_frequency": fake_result(rng, "high_frequency")}
    for r in out.values():
        r.theta = out["smc"].theta
    return out


def _unit(ylabel: str) -> float:
    m = re.search(r"\(([^()]*)\)\s*$", ylabel)
    assert m, ylabel
    assert m.group(1) in UNIT_SCALE, ylabel
    return UNIT_SCALE[m.group(1)]


def _window(title: str) -> tuple[float, float]:
    """(lo, hi) of a column from its title: "t <= a" or "t >= a"."""
    m = re.search(r"\\(leq|geq)\$? ([0-9.]+) s", title)
    assert m, title
    a = float(m.group(2))
    return (-np.inf, a) if m.group(1) == "leq" else (a, np.inf)


def _run_label(label: str) -> str:
    """The run's label at the start of a legend entry ("AS-SMC, rms ...")."""
    return label.split(",")[0].split(" (stopped")[0]


def _run_of(label: str, runs: dict) -> object:
    matches = [r for r in runs.values() if r.label == _run_label(label)]
    assert len(matches) == 1, (label, [r.label for r in runs.values()])
    return matches[0]


def _data_lines(ax, runs):
    labels = {r.label for r in runs.values()}
    return [ln for ln in ax.get_lines() if _run_label(ln.get_label()) in labels]


def _tex(r, k: int) -> str:
    return TEX.get(r.task_coordinates[k], r.task_coordinates[k])


# (function, expected series of a run, component name in the y-label of row k)
COMPONENTS = {
    "tracking_errors": (lambda r: r.series["X_d"] - r.series["X"],
                        lambda r, k: "e_{" + _tex(r, k) + "}"),
    "synchronization_errors": (
        lambda r: (r.series["X_d"] - r.series["X"])
        - (r.series["X_d"] - r.series["X"]).mean(axis=1, keepdims=True),
        lambda r, k: rf"\varepsilon_{k + 1}$ (${_tex(r, k)}$)"),
    "cross_coupling_errors": (
        lambda r: r.series["e_star"], lambda r, k: rf"e^*_{k + 1}$ (${_tex(r, k)}$)"),
    "joint_errors": (lambda r: r.series["q_d"] - r.series["q"],
                     lambda r, k: f"q_{{d,{k + 1}}} - q_{k + 1}"),
    "force_errors": (lambda r: r.series["tau_a"] - r.series["tau_a_d"],
                     lambda r, k: rf"\tau_{{a,{k + 1}}} - \tau_{{ad,{k + 1}}}"),
    "force_errors_zoom": (lambda r: r.series["tau_a"] - r.series["tau_a_d"],
                          lambda r, k: rf"\tau_{{a,{k + 1}}} - \tau_{{ad,{k + 1}}}"),
}


@pytest.mark.parametrize("name", list(COMPONENTS))
def test_component_lines_are_the_labelled_series_window_and_unit(runs, name):
    series, component = COMPONENTS[name]
    fig = getattr(figures, name)(runs)
    some = next(iter(runs.values()))
    n = series(some).shape[1]
    axes = np.array(fig.axes).reshape(n, -1)
    checked = set()
    for j in range(axes.shape[1]):
        window = _window(axes[0, j].get_title())
        for k in range(n):
            ax = axes[k, j]
            assert component(some, k) in ax.get_ylabel(), (k, ax.get_ylabel())
            scale = _unit(ax.get_ylabel())
            lines = _data_lines(ax, runs)
            assert lines, (name, k, j)
            for ln in lines:
                r = _run_of(ln.get_label(), runs)
                keep = (r.t >= window[0]) & (r.t <= window[1])
                if name != "force_errors_zoom" and window[0] != -np.inf:
                    assert keep.any() and not keep.all()  # the run after the transient
                np.testing.assert_array_equal(ln.get_xdata(), r.t[keep])
                want = series(r)[keep, k] * scale
                np.testing.assert_allclose(ln.get_ydata(), want, rtol=1e-12, atol=0)
                m = re.search(r"rms ([-+0-9.e]+)", ln.get_label())
                if m:  # the legend's RMS is that of the drawn window
                    rms = float(np.sqrt(np.mean(want ** 2)))
                    assert float(m.group(1)) == pytest.approx(rms, rel=5e-3), ln.get_label()
                checked.add((r.variant, k, j))
    # every run in every panel (the zoom: one run per column)
    per_column = 1 if name == "force_errors_zoom" else len(runs)
    assert len(checked) == n * axes.shape[1] * per_column


@pytest.mark.parametrize("name, params", [
    ("mass_estimates", ("m_platform", "m_lower_1", "m_upper_1")),
    ("platform_inertia_estimates", ("Ixx_platform", "Iyy_platform", "Izz_platform")),
    ("limb_inertia_estimates", ("Ixx_lower_1", "Ixx_upper_1")),
])
def test_estimate_lines_are_the_labelled_parameter(runs, name, params):
    fig = getattr(figures, name)(runs)
    assert len(fig.axes) == len(params)
    for ax, p in zip(fig.axes, params, strict=True):
        assert ax.get_ylabel().startswith(p + " ("), ax.get_ylabel()
        lines = _data_lines(ax, runs)
        assert len(lines) == len(runs)
        for ln in lines:
            r = _run_of(ln.get_label(), runs)
            i = list(r.theta_names).index(p)
            np.testing.assert_array_equal(ln.get_xdata(), r.t)
            np.testing.assert_array_equal(ln.get_ydata(), r.series["theta_hat"][:, i])
        trues = [ln for ln in ax.get_lines() if ln.get_label().startswith("true ")]
        (true,) = {float(r.theta[list(r.theta_names).index(p)]) for r in runs.values()}
        assert [float(ln.get_ydata()[0]) for ln in trues] == [true]
        for ln in trues:  # the legend's value is the line's
            assert ln.get_label() == f"true {p} = {float(ln.get_ydata()[0]):.4g}"


def test_noise_lines_are_the_height_of_each_amplitude(rng):
    noise = {a: fake_result(rng, "high_frequency", noise=a) for a in (5.0, 10.0, 40.0)}
    fig = figures.noise_tracking(noise)
    top, whole, settled = fig.axes
    r0 = noise[5.0]
    kz = list(r0.task_coordinates).index("z")
    scale = _unit(top.get_ylabel())
    (desired,) = [ln for ln in top.get_lines() if ln.get_label() == "$z_d$"]
    np.testing.assert_allclose(desired.get_ydata(), r0.series["X_d"][:, kz] * scale, rtol=1e-12)
    for a, r in noise.items():
        (z,) = [ln for ln in top.get_lines() if ln.get_label() == f"$z$, noise {a:g}"]
        np.testing.assert_allclose(z.get_ydata(), r.series["X"][:, kz] * scale, rtol=1e-12)
        err = (r.series["X_d"] - r.series["X"])[:, kz] * scale
        (e,) = [ln for ln in whole.get_lines() if ln.get_label() == f"noise {a:g}"]
        np.testing.assert_array_equal(e.get_xdata(), r.t)
        np.testing.assert_allclose(e.get_ydata(), err, rtol=1e-12)
        lo, _ = _window(settled.get_title())
        keep = r.t >= lo
        (s,) = [ln for ln in settled.get_lines() if ln.get_label().startswith(f"noise {a:g},")]
        np.testing.assert_array_equal(s.get_xdata(), r.t[keep])
        np.testing.assert_allclose(s.get_ydata(), err[keep], rtol=1e-12)
        rms = float(re.search(r"rms ([-+0-9.e]+)", s.get_label()).group(1))
        assert rms == pytest.approx(float(np.sqrt(np.mean(err[keep] ** 2))), rel=5e-3)


# -- the sweep figures ------------------------------------------------------------------------


def test_sweep_lines_are_the_median_and_range_of_their_runs(tmp_path):
    """A sweep of noise (3 values) x 3 controllers x 4 seeds with random metrics, some runs
    stopped: each panel's line of a controller is, at each noise value, the median of that
    controller's completed runs' metric of the panel's label, its band their min and max;
    stopped runs are marked at their x and counted in the legend."""
    from prm_sync import config, sweep
    from prm_sync.results import LABELS
    from prm_sync.sweep import layout_of
    from prm_sync.sweep.settings import defaults
    from prm_sync.sweep.table import METRICS, CsvTable

    rng = np.random.default_rng(7)
    base = defaults(config.load())
    metrics = ["e_z_rms_last4s", "force_error_1_rms_all"]
    rows = []
    for i, (variant, noise, seed) in enumerate(
            (v, a, s) for v in sweep.SETTINGS["variant"].options for a in (0.0, 5.0, 10.0)
            for s in range(1, 5)):
        stopped = rng.random() < 0.15
        status = "PRM_ERR_SATURATED" if stopped else "completed"
        row = dict(run_id=f"{i:016x}", **dict(base, variant=variant, noise=noise), seed=seed,
                   status=status, status_code=9 if stopped else 0, reason=status,
                   stop_time=8.0, elapsed_s=0.1)
        row.update(zip(METRICS, rng.lognormal(0.0, 1.0, len(METRICS)).tolist()))
        rows.append(row)
    path = tmp_path / "sweep.csv"
    with CsvTable(path) as t:
        t.write(rows)
    fig = sweep.sweep_figures(path, metrics)["sweep_noise"]
    with CsvTable(path) as t:
        layout = layout_of(t.header())
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == len(metrics)
    for ax, metric in zip(axes, metrics, strict=True):
        assert ax.get_ylabel() == layout.metrics[metric]
        bands = list(ax.collections)
        drawn = [ln for ln in ax.get_lines() if ln.get_transform() is ax.transData]
        assert len(drawn) == len(bands) == 3  # one line and one band per controller
        for ln, band in zip(drawn, bands, strict=True):
            (variant,) = [v for v in sweep.SETTINGS["variant"].options
                          if ln.get_label().startswith(LABELS[v])]
            mine = [r for r in rows if r["variant"] == variant]
            done = [r for r in mine if r["status"] == "completed"]
            xs = sorted({r["noise"] for r in done})
            med = [np.median([r[metric] for r in done if r["noise"] == x]) for x in xs]
            np.testing.assert_array_equal(ln.get_xdata(), xs)
            np.testing.assert_allclose(ln.get_ydata(), med, rtol=1e-12)
            lo = [min(r[metric] for r in done if r["noise"] == x) for x in xs]
            hi = [max(r[metric] for r in done if r["noise"] == x) for x in xs]
            verts = band.get_paths()[0].vertices
            for x, a, b in zip(xs, lo, hi, strict=True):
                at = verts[np.isclose(verts[:, 0], x)][:, 1]
                assert np.isclose(at.min(), a) and np.isclose(at.max(), b), (x, at, a, b)
            failed = len(mine) - len(done)
            assert (f"({failed} of {len(mine)} runs stopped early)" in ln.get_label()) == \
                bool(failed), ln.get_label()
