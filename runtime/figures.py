"""The paper's Figures 9-18 (docs/model.md section 8) drawn from SimulationResult runs.

Every figure is a function that returns a `matplotlib.figure.Figure`, made directly rather than
through pyplot: drawing registers nothing with pyplot, opens no window and leaves the caller's
backend alone, so it works the same headless, in a script that uses pyplot for its own figures
and in a notebook (where a returned figure shows as the cell's value). `figures` gives them
all, keyed by file stem; `save_all` writes them as PNG, PDF or SVG files. Importing this module
imports neither matplotlib.pyplot nor the compiled library: saved results (.npz) draw anywhere.
The figures are NotebookFigure, a Figure that also shows itself in IPython without pyplot.

Every error figure (9-13) has two columns: the initial transient (t <= 1 s) and the rest of
the run, each with its own y-range, because the transient (set by the initial offset of 5 mm
and 20 mrad) is two to three orders of magnitude above the steady state; the second column's
legends give each controller's RMS error over t >= 1 s. Fig. 14 puts the controllers in
separate columns with a shared y-range, as their force errors overlap when overlaid. A run
that did not complete is drawn as far as it went, with its reason as a note under the figure.

The functions take `results`: variant name -> one run of the default scenario (a list of runs,
or one run, will do too), drawn as one line per run labelled with result.label; and
`noise_results`: noise amplitude -> run (or a list of runs, keyed by their noise).
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
from matplotlib.figure import Figure

from . import fileio
from . import units as _units
from .report import is_paper_robot
from .results import SimulationResult
from .scenarios import PAPER_ESTIMATES

#: Resolution of saved PNG files (dots per inch).
DPI = 110
#: File formats that save_all writes.
FORMATS = ("png", "pdf", "svg")
#: Start of the "after the transient" column of Figs. 9-13 (s).
SETTLED_FROM = 1.0
#: Length of the final window of Fig. 14 (s).
ZOOM_LAST = 4.0
COLORS = {"smc": "C0", "high_gain": "C1", "high_frequency": "C2"}
NOISE_COLORS = ("C0", "C1", "C3", "C4", "C5")

_WINDOWS = ((-np.inf, SETTLED_FROM, rf"transient, $t \leq$ {SETTLED_FROM:g} s"),
            (SETTLED_FROM, np.inf, rf"after the transient, $t \geq$ {SETTLED_FROM:g} s"))

#: What the figure functions take: variant -> run, runs, or one run; amplitude -> noise run.
Runs: TypeAlias = Mapping[str, SimulationResult] | Iterable[SimulationResult] | SimulationResult
NoiseRuns: TypeAlias = (Mapping[float, SimulationResult] | Iterable[SimulationResult]
                        | SimulationResult)


# -- inputs ----------------------------------------------------------------------------------


def _runs(results: Runs) -> list[SimulationResult]:
    """The runs of a mapping, an iterable or a single result; ValueError when there are none."""
    if isinstance(results, SimulationResult):
        runs = [results]
    elif isinstance(results, Mapping):
        runs = list(results.values())
    else:
        runs = list(results)
    if not runs:
        raise ValueError("no simulation results to draw")
    bad = [type(r).__name__ for r in runs if not isinstance(r, SimulationResult)]
    if bad:
        raise TypeError(f"expected SimulationResult runs, got {', '.join(sorted(set(bad)))}")
    return runs


def _noise_runs(noise_results: NoiseRuns | None, *,
                required: bool = True) -> list[tuple[float, SimulationResult]]:
    """(amplitude, run) pairs by increasing amplitude, from a mapping amplitude -> run, or from
    runs keyed by their noise; none (None or empty) is a ValueError unless not required."""
    pairs: list[tuple[float, SimulationResult]]
    if noise_results is None or (isinstance(noise_results, Mapping) and not noise_results):
        pairs = []
    elif isinstance(noise_results, Mapping):
        pairs = list(zip(map(float, noise_results), _runs(list(noise_results.values()))))
    else:
        runs = [noise_results] if isinstance(noise_results, SimulationResult) else \
            list(noise_results)
        pairs = [(float(r.noise), r) for r in _runs(runs)] if runs else []
    if required and not pairs:
        raise ValueError("no noise runs to draw")
    return sorted(pairs, key=lambda p: p[0])


# -- drawing helpers -------------------------------------------------------------------------


class NotebookFigure(Figure):
    """A Figure that IPython and Jupyter show as a PNG image also where no matplotlib display
    hook is set up (a figure made without pyplot is otherwise shown as text until pyplot or
    %matplotlib inline registers one; where one is registered, that one is used).

    Examples
    --------
    >>> from prm_sync.figures import NotebookFigure
    >>> NotebookFigure(figsize=(2, 1))._repr_png_()[:4]
    b'\\x89PNG'
    """

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png")
        return buf.getvalue()


def _new_figure(nrows: int, ncols: int, figsize: tuple[float, float],
                **subplots: Any) -> tuple[Figure, np.ndarray]:
    """A Figure of its own (not known to pyplot) with a constrained layout, and its axes."""
    fig = NotebookFigure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False, **subplots)


def _label(r: SimulationResult) -> str:
    return r.label if r.ok else f"{r.label} (stopped at t = {r.stop_time:.3f} s)"


def _color(r: SimulationResult, i: int) -> str:
    return COLORS.get(r.variant, f"C{i}")


def _notes(runs: Sequence[tuple[str, SimulationResult]]) -> list[str]:
    return [f"{name}: {r.reason}" for name, r in runs if not r.ok]


def _finish(fig: Figure, title: str, notes: list[str]) -> Figure:
    """Title, and a footnote for runs that did not complete."""
    fig.suptitle(title)
    if notes:  # the constrained layout makes room for it
        width = int(14 * fig.get_figwidth())
        fig.supxlabel("\n".join(textwrap.fill("Run did not complete - " + n, width)
                                for n in notes), fontsize=7, color="firebrick")
    return fig


def _t_end(runs: Sequence[SimulationResult]) -> float:
    ends = [float(r.t[-1]) for r in runs if len(r.t)]
    return max(ends) if ends else 0.0


def _rms(y: np.ndarray) -> float:
    return float(np.sqrt(np.mean(y ** 2))) if len(y) else float("nan")


def _component_figure(runs: Sequence[SimulationResult], title: str,
                      get: Callable[[SimulationResult], np.ndarray], names: Sequence[str],
                      units: Sequence[str], scale: float,
                      windows: Sequence[tuple[float, float, str]], *,
                      split: bool = False) -> Figure:
    """One row per component, one line per controller; columns are the time windows, or with
    split=True the controllers (one window, rows share the y-range). Every column but the
    first of an unsplit figure gives each controller's RMS over its window in the legend."""
    n = len(names)
    cols = [(windows[0], [(i, r)]) for i, r in enumerate(runs)] if split else \
        [(w, list(enumerate(runs))) for w in windows]
    m = max(1, len(cols))
    fig, axes = _new_figure(n, m, (max(6.0 * m, 9.0) if m > 1 else 9.0, 2.1 * n + 0.8),
                            sharex="col", sharey="row" if split else False)
    for j, ((lo, hi, what), members) in enumerate(cols):
        rms = split or j > 0
        for i, r in members:
            y = np.asarray(get(r), dtype=float) * scale
            keep = (r.t >= lo) & (r.t <= hi)
            for k in range(n):
                label = _label(r)
                if rms:
                    label += f", rms {_rms(y[keep, k]):.3g} {units[k]}"
                axes[k, j].plot(r.t[keep], y[keep, k], color=_color(r, i), lw=0.8,
                                label=label)
        axes[0, j].set_title(f"{members[0][1].label}: {what}" if split else what, fontsize=10)
        axes[-1, j].set_xlabel("time t (s)")
        for k in range(n):
            axes[k, j].set_ylabel(f"{names[k]} ({units[k]})")
            axes[k, j].grid(True, alpha=0.3)
            axes[k, j].axhline(0.0, color="k", lw=0.5)
            if rms or k == 0:
                axes[k, j].legend(fontsize=7, loc="best")
    return _finish(fig, title, _notes([(r.label, r) for r in runs]))


def _estimate_figure(runs: Sequence[SimulationResult], title: str, params: Sequence[str],
                     unit: str | Sequence[str]) -> Figure:
    """One panel per parameter: the estimates of each controller, the true value dashed; the
    paper's final estimate dotted, for the paper's robot."""
    # The parameters the runs' model has (a description may name its bodies otherwise).
    units = dict(zip(params, [unit] * len(params) if isinstance(unit, str) else unit))
    params = [p for p in params if any(p in r.theta_names for r in runs)] or list(params)[:1]
    paper = all(is_paper_robot(r) for r in runs)
    fig, axes = _new_figure(len(params), 1, (9.0, 2.4 * len(params) + 0.8), sharex=True)
    axes = axes[:, 0]
    for k, p in enumerate(params):
        drawn = {}  # label -> true value: the standard parameter, or a base combination
        for i, r in enumerate(runs):
            if p not in r.theta_names:
                continue
            try:
                label, series, true = r.estimate(p)
            except KeyError:  # regrouped away under the base-parameter law
                continue
            axes[k].plot(r.t, series, color=_color(r, i), lw=1.0, label=_label(r))
            drawn[label] = true
        for label, true in drawn.items():
            short = label if len(label) <= 40 else label[:38].rstrip(" +-") + " + …"
            axes[k].axhline(true, color="k", ls="--", lw=1.0, label=f"true {short} = {true:.4g}")
        if paper and p in PAPER_ESTIMATES and p in drawn:  # the paper's (Figs. 16-18)
            axes[k].axhline(PAPER_ESTIMATES[p], color="tab:red", ls=":", lw=1.2,
                            label=f"paper's final estimate {PAPER_ESTIMATES[p]:.4g}")
        combined = any(label != p for label in drawn)  # a base combination was drawn
        axes[k].set_ylabel(f"{p}{' + …' if combined else ''} ({units[p]})")
        axes[k].grid(True, alpha=0.3)
        if drawn:
            axes[k].legend(fontsize=8, loc="best")
        elif not any(p in r.theta_names for r in runs):
            axes[k].text(0.5, 0.5, f"this robot's model has no parameter {p}", ha="center",
                         va="center", transform=axes[k].transAxes, fontsize=9)
        else:
            axes[k].text(0.5, 0.5, f"{p} has no estimate of its own: with parameters = 'base' it "
                         "is regrouped\ninto base parameters (generated/prm_config.h)",
                         ha="center", va="center", transform=axes[k].transAxes, fontsize=9)
    axes[-1].set_xlabel("time t (s)")
    return _finish(fig, title, _notes([(r.label, r) for r in runs]))


# -- the figures -----------------------------------------------------------------------------


def _coordinates(runs: Sequence[SimulationResult]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """TeX names and milli-units (mm, mrad) of the runs' task coordinates (those of the first
    run: the runs of one figure are of one robot)."""
    r = runs[0]
    names = tuple(_TEX.get(c, c) for c in r.task_coordinates)
    units = tuple(f"m{u}" if u in ("m", "rad") else (f"1e-3 {u}" if u else "1e-3")
                  for u in r.coordinate_units)
    return names, units


_TEX = {"alpha": r"\alpha", "beta": r"\beta", "gamma": r"\gamma", "roll": r"\phi",
        "pitch": r"\theta", "yaw": r"\psi"}


def _limbs(runs: Sequence[SimulationResult]) -> range:
    return range(1, runs[0].stop_tau_a.size + 1)


def tracking_errors(results: Runs) -> Figure:
    """Fig. 9: task-space tracking errors e = X_d - X (lengths in mm, angles in mrad).

    Rows: the components; columns: the transient (t <= 1 s) and the rest of the run, whose
    legends give each run's RMS error.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.tracking_errors(simulate(duration=0.05))
    >>> len(fig.axes)
    6
    """
    runs = _runs(results)
    xyz, units = _coordinates(runs)
    return _component_figure(runs, r"Task-space tracking errors $e = X_d - X$",
                             lambda r: r.tracking_error, tuple(rf"$e_{{{c}}}$" for c in xyz),
                             units, 1e3, _WINDOWS)


def synchronization_errors(results: Runs) -> Figure:
    """Fig. 10: synchronization errors epsilon, laid out as Fig. 9.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.synchronization_errors(simulate(duration=0.05))
    >>> len(fig.axes)
    6
    """
    runs = _runs(results)
    xyz, units = _coordinates(runs)
    return _component_figure(
        runs, r"Synchronization errors $\varepsilon$", lambda r: r.sync_error,
        tuple(rf"$\varepsilon_{i}$ (${c}$)" for i, c in enumerate(xyz, 1)), units, 1e3,
        _WINDOWS)


def cross_coupling_errors(results: Runs) -> Figure:
    """Fig. 11: cross-coupling errors e*, laid out as Fig. 9.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.cross_coupling_errors(simulate(duration=0.05))
    >>> len(fig.axes)
    6
    """
    runs = _runs(results)
    xyz, units = _coordinates(runs)
    return _component_figure(
        runs, r"Cross-coupling errors $e^*$", lambda r: r.e_star,
        tuple(rf"$e^*_{i}$ (${c}$)" for i, c in enumerate(xyz, 1)), units, 1e3, _WINDOWS)


def joint_errors(results: Runs) -> Figure:
    """Fig. 12: joint position errors q(X_d) - q(X) of the actuators (mm, or mrad for a crank
    angle).

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.joint_errors(simulate(duration=0.05))
    >>> len(fig.axes)
    8
    """
    runs = _runs(results)
    limbs = _limbs(runs)
    return _component_figure(
        runs, r"Joint position errors $q(X_d) - q(X)$", lambda r: r.joint_error,
        tuple(rf"$q_{{d,{i}}} - q_{i}$" for i in limbs),
        tuple(_units.small(u) for u in runs[0].actuator_units), 1e3, _WINDOWS)


_FORCE_TITLE = r"Actuator force errors $\tau_a - \tau_{a,d}$"


def _force_names(runs: Sequence[SimulationResult]) -> tuple[str, ...]:
    return tuple(rf"$\tau_{{a,{i}}} - \tau_{{ad,{i}}}$" for i in _limbs(runs))


def force_errors(results: Runs) -> Figure:
    """Fig. 13: actuator force errors tau_a - tau_a,d (N, or N m for a rotary actuator), laid
    out as Fig. 9.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.force_errors(simulate(duration=0.05))
    >>> len(fig.axes)
    8
    """
    runs = _runs(results)
    names = _force_names(runs)
    return _component_figure(runs, _FORCE_TITLE, lambda r: r.force_error,
                             names, runs[0].effort_units, 1.0, _WINDOWS)


def force_errors_zoom(results: Runs) -> Figure:
    """Fig. 14: the force errors of Fig. 13 over the last ZOOM_LAST seconds of the runs, one
    column per controller with a shared y-range, and each run's RMS in its legend.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.force_errors_zoom(simulate(duration=0.05))
    >>> len(fig.axes)
    4
    """
    runs = _runs(results)
    lo = max(0.0, _t_end(runs) - ZOOM_LAST)
    names = _force_names(runs)
    return _component_figure(runs, rf"{_FORCE_TITLE}, last {ZOOM_LAST:g} s",
                             lambda r: r.force_error, names, runs[0].effort_units, 1.0,
                             ((lo, np.inf, rf"$t \geq$ {lo:.1f} s"),), split=True)


def noise_tracking(noise_results: NoiseRuns) -> Figure:
    """Fig. 15: z tracking under disturbances tau_d ~ U[-a, a] of several amplitudes a.

    z and z_d (top), the z error over the run (middle) and after the transient, with its RMS
    (bottom); one line per noise amplitude.

    Parameters
    ----------
    noise_results : mapping of float to SimulationResult, iterable of them, or one
        Noise amplitude -> run (or runs, keyed by their ``noise``).

    Returns
    -------
    NotebookFigure

    Raises
    ------
    ValueError
        If there are no noise runs.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> runs = {a: simulate(variant="high_frequency", noise=a, duration=0.05) for a in (5, 40)}
    >>> len(figures.noise_tracking(runs).axes)
    3
    """
    return _noise_figure(_noise_runs(noise_results))


def _noise_figure(pairs: Sequence[tuple[float, SimulationResult]]) -> Figure:
    fig, axes = _new_figure(3, 1, (9.0, 8.5), sharex=True)
    axes = axes[:, 0]
    labels = sorted({r.label for _, r in pairs})
    names = pairs[0][1].task_coordinates if pairs else ()
    kz = names.index("z") if "z" in names else 0  # the height (column 0 otherwise)
    zn = _TEX.get(names[kz], names[kz]) if names else "z"
    zu = _coordinates([pairs[0][1]])[1][kz] if pairs else "mm"
    drawn_d = False
    for i, (amp, r) in enumerate(pairs):
        c = NOISE_COLORS[i % len(NOISE_COLORS)]
        name = f"noise {amp:g}" + ("" if r.ok else f" (stopped at t = {r.stop_time:.3f} s)")
        if not drawn_d and len(r.t):
            axes[0].plot(r.t, r.X_d[:, kz] * 1e3, "k--", lw=1.2, label=f"${zn}_d$")
            drawn_d = True
        axes[0].plot(r.t, r.X[:, kz] * 1e3, color=c, lw=0.9, label=f"${zn}$, {name}")
        axes[1].plot(r.t, r.tracking_error[:, kz] * 1e3, color=c, lw=0.9, label=name)
        keep = r.t >= SETTLED_FROM
        axes[2].plot(r.t[keep], r.tracking_error[keep, kz] * 1e3, color=c, lw=0.9,
                     label=f"{name}, rms {_rms(r.tracking_error[keep, kz] * 1e3):.3g} {zu}")
    axes[0].set_ylabel(f"${zn}$ ({zu})")
    axes[0].set_title(("platform height " if zn == "z" else "")
                      + f"${zn}$ and desired ${zn}_d$", fontsize=10)
    axes[1].set_ylabel(f"$e_{{{zn}}} = {zn}_d - {zn}$ ({zu})")
    axes[1].set_title(f"${zn}$ tracking error, whole run", fontsize=10)
    axes[2].set_ylabel(f"$e_{{{zn}}} = {zn}_d - {zn}$ ({zu})")
    axes[2].set_title(f"${zn}$ tracking error, $t \\geq$ {SETTLED_FROM:g} s", fontsize=10)
    axes[2].set_xlabel("time t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    title = (rf"${zn}$ tracking under noise $\tau_d \sim U[-a, a]$, a = noise "
             f"({', '.join(labels)})")
    return _finish(fig, title, _notes([(f"noise {a:g}", r) for a, r in pairs]))


def mass_estimates(results: Runs) -> Figure:
    """Fig. 16: estimates of the platform, lower-limb and upper-limb masses (kg) against their
    true values; under the base-parameter law, of the base combinations they define.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.mass_estimates(simulate(duration=0.05))
    >>> len(fig.axes)
    3
    """
    return _estimate_figure(_runs(results), "Mass estimates",
                            ("m_platform", "m_lower_1", "m_upper_1"), "kg")


def platform_inertia_estimates(results: Runs) -> Figure:
    """Fig. 17: estimates of the platform's principal inertias (kg m^2), as Fig. 16.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.platform_inertia_estimates(simulate(duration=0.05))
    >>> len(fig.axes)
    3
    """
    return _estimate_figure(_runs(results), "Platform inertia estimates",
                            ("Ixx_platform", "Iyy_platform", "Izz_platform"), "kg m$^2$")


def limb_inertia_estimates(results: Runs) -> Figure:
    """Fig. 18: estimates of the limb inertias Ixx (kg m^2), as Fig. 16.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario (one line per run,
        labelled with its ``label``).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.limb_inertia_estimates(simulate(duration=0.05))
    >>> len(fig.axes)
    2
    """
    return _estimate_figure(_runs(results), "Limb inertia estimates",
                            ("Ixx_lower_1", "Ixx_upper_1"), "kg m$^2$")


def actuator_estimates(results: Runs) -> Figure:
    """Fig. 19: estimates of limb 1's actuator parameters (docs/robots.md section 1.1): the
    rotor inertia Ia (kg m^2), viscous Fv (N s/m; N m s/rad for a crank), Coulomb Fc and
    constant Fo (N; N m) friction,
    as Fig. 16; drawn only for a robot whose description has actuator models.

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The runs to draw: variant name -> run of the default scenario.

    Returns
    -------
    NotebookFigure
        A matplotlib Figure (not registered with pyplot).

    Raises
    ------
    ValueError
        If there are no runs.
    TypeError
        If an element is not a SimulationResult.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> fig = figures.actuator_estimates(simulate(duration=0.05))   # the paper's: none
    >>> len(fig.axes)
    1
    """
    runs = _runs(results)
    limb = next((n.split("_", 1)[1] for r in runs for n in r.theta_names
                 if n.startswith("Fv_")), "1")
    # the first actuator's unit (its k-th limb, as named in theta, is not known here)
    u = runs[0].actuator_units[0] if runs[0].actuator_units else "m"
    eff = _units.effort(u)
    return _estimate_figure(runs, f"Actuator parameter estimates (limb {limb})",
                            tuple(f"{p}_{limb}" for p in ("Ia", "Fv", "Fc", "Fo")),
                            ("kg m$^2$ or kg" if u == "m" else "kg m$^2$",
                             _units.viscous(u), eff, eff))


#: File stem -> the function drawing it from the default-scenario runs, in figure order
#: (Fig. 15, drawn from the noise runs, is fig15_z_tracking_noise: noise_tracking).
RESULT_FIGURES: dict[str, Callable[[Runs], Figure]] = {
    "fig09_tracking_errors": tracking_errors,
    "fig10_synchronization_errors": synchronization_errors,
    "fig11_cross_coupling_errors": cross_coupling_errors,
    "fig12_joint_errors": joint_errors,
    "fig13_force_errors": force_errors,
    "fig14_force_errors_zoom": force_errors_zoom,
    "fig16_mass_estimates": mass_estimates,
    "fig17_platform_inertia_estimates": platform_inertia_estimates,
    "fig18_limb_inertia_estimates": limb_inertia_estimates,
    "fig19_actuator_estimates": actuator_estimates,
}
#: Figures drawn only when the runs' model has their first parameter (a robot with actuator
#: models: docs/robots.md section 1.1)
OPTIONAL_FIGURES = {"fig19_actuator_estimates": "Fv_"}
NOISE_FIGURE = "fig15_z_tracking_noise"


def _plan(results: Runs, noise_results: NoiseRuns | None
          ) -> list[tuple[str, Callable[[], Figure]]]:
    """(stem, draw) of every figure, in figure order; Fig. 15 only with noise runs. Checks
    the inputs before anything is drawn."""
    runs = _runs(results)
    pairs = _noise_runs(noise_results, required=False)
    plan: list[tuple[str, Callable[[], Figure]]] = [
        (stem, lambda f=f: f(runs)) for stem, f in RESULT_FIGURES.items()  # type: ignore[misc]
        if stem not in OPTIONAL_FIGURES or any(
            n.startswith(OPTIONAL_FIGURES[stem]) for r in runs for n in r.theta_names)]
    if pairs:
        plan.append((NOISE_FIGURE, lambda: _noise_figure(pairs)))
    return sorted(plan, key=lambda p: p[0])  # figNN_...: in figure order


def figures(results: Runs, noise_results: NoiseRuns | None = None) -> dict[str, Figure]:
    """Every figure, keyed by its file stem (``fig09_tracking_errors`` ... ``fig18_...``).

    Fig. 15 (fig15_z_tracking_noise) is drawn from noise_results and left out when there are
    none (None or empty).

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The default-scenario runs (Figs. 9-14, 16-18).
    noise_results : mapping of float to SimulationResult, iterable, or one, optional
        The noise runs (Fig. 15).

    Returns
    -------
    dict of str to Figure
        File stem -> figure, in figure order.

    Raises
    ------
    ValueError, TypeError
        As the figure functions.

    Examples
    --------
    >>> from prm_sync import figures, simulate
    >>> figs = figures.figures(simulate(duration=0.05))
    >>> list(figs)[:2], len(figs)
    (['fig09_tracking_errors', 'fig10_synchronization_errors'], 9)
    """
    return {stem: draw() for stem, draw in _plan(results, noise_results)}


def _formats(formats: str | Iterable[str]) -> list[str]:
    """The formats asked for, each once, in order; ValueError naming one that is not known."""
    asked = [formats] if isinstance(formats, str) else list(formats)
    bad = [f for f in asked if f not in FORMATS]
    if bad:
        raise ValueError(f"unsupported figure format {', '.join(map(repr, bad))}: expected one of "
                         f"{', '.join(FORMATS)}")
    if not asked:
        raise ValueError(f"no figure format given: expected some of {', '.join(FORMATS)}")
    return list(dict.fromkeys(asked))


def save_all(results: Runs, noise_results: NoiseRuns | None, out_dir: str | Path,
             formats: str | Iterable[str] = ("png",)) -> list[Path]:
    """Draw every figure of `figures` and save it into out_dir (made if missing) as
    out_dir/<stem>.<format> for each format (png, pdf, svg; PNG at DPI dots per inch).

    Returns the paths written, figure by figure and within a figure in the order of formats
    (duplicates dropped). A format that is not known is a ValueError, raised before anything
    is drawn. Each file is drawn afresh, saved and let go: nothing is kept open, no pyplot or
    backend state is touched, and a file does not depend on the other formats asked for (the
    constrained layout moves slightly when a figure is rendered a second time).

    Parameters
    ----------
    results : mapping of str to SimulationResult, iterable of them, or one
        The default-scenario runs.
    noise_results : mapping of float to SimulationResult, iterable, one, or None
        The noise runs (Fig. 15), or None.
    out_dir : str or Path
        The folder for the files.
    formats : str or iterable of str, optional
        Some of png, pdf, svg.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ValueError
        For an unknown or no format, or no runs.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import figures, simulate
    >>> paths = figures.save_all(simulate(duration=0.05), None, tempfile.mkdtemp(), "svg")
    >>> paths[0].name, len(paths)
    ('fig09_tracking_errors.svg', 9)
    """
    formats = _formats(formats)
    plan = _plan(results, noise_results)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, draw in plan:
        for fmt in formats:
            path = out_dir / f"{stem}.{fmt}"
            with fileio.atomic_path(path) as tmp:  # an interrupted save keeps the earlier file
                draw().savefig(tmp, format=fmt, dpi=DPI)
            paths.append(path)
    return paths
