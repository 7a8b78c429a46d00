"""How each choice the paper leaves open moves its four claims (`prm-sync study`).

For every study point (the default scenario with one choice changed) and every disturbance
seed it runs the three controllers at noise 5 and AS-High-Frequency at noise 10 and 40, and
judges each claim in each window of `report.CLAIM_WINDOWS`. A claim's margin is the ratio its
criterion compares, so that it holds when the margin is above its threshold:

  1. RMS e_z of AS-High-Gain / the larger of AS-SMC's and AS-High-Frequency's   (> 1)
  2. RMS eps_2 of AS-High-Gain / the larger of the other two                      (> 1)
  3. the smaller RMS force error of AS-SMC and AS-High-Gain / AS-High-Frequency's  (> 1)
  4. the smallest RMS e_z above rho / the largest at or below rho (AS-High-Freq.)  (>= 2)
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync.config.settings import BOUNDS, SettingError

from . import fileio, interrupts
from .report import CLAIM_WINDOWS, CLAIMS, DEGRADED_FACTOR, RHO_PAPER, Verdict, judge_claims
from .run_settings import RunSettings

#: The noise levels of claim 4 (paper Fig. 15); the first is the scenario's own.
NOISE_LEVELS = (5.0, 10.0, 40.0)
THRESHOLDS = {1: 1.0, 2: 1.0, 3: 1.0, 4: DEGRADED_FACTOR}


@dataclass(frozen=True)
class Point:
    """One point of the study: a name and the `prm_sync.simulate` settings it changes.

    Parameters
    ----------
    name : str
        The point's name (``prm-sync study --point NAME``).
    choice : str
        Which open choice it varies ("" for the default scenario).
    settings : dict, optional
        Keyword arguments of `prm_sync.simulate`.

    Examples
    --------
    >>> from prm_sync.study import POINTS
    >>> POINTS[1]
    Point(name='disturbance on the actuators', choice='disturbance_space',
          settings={'disturbance_space': 'joint'})
    """

    name: str
    choice: str                       # which open choice it varies ("" for the default)
    settings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        RunSettings.build(**self.settings)  # a point's settings are checked when it is made

    def run_settings(self, base: RunSettings | None = None, **overrides: Any) -> RunSettings:
        """The point's settings over `base`, and `overrides` over them.

        Parameters
        ----------
        base : RunSettings, optional
            The settings every point of the study starts from; None: the configuration's.
        **overrides
            Fields of RunSettings given over the point's (the seed, the variant, ...).

        Returns
        -------
        RunSettings

        Examples
        --------
        >>> from prm_sync.study import POINTS
        >>> POINTS[2].run_settings(seed=3).given()
        {'seed': 3, 'disturbance_hold': 0.01}
        """
        return RunSettings.build(RunSettings.build(base, **self.settings), **overrides)


#: The default study: one choice at a time, away from the default scenario.
POINTS = (
    Point("default", ""),
    Point("disturbance on the actuators", "disturbance_space", {"disturbance_space": "joint"}),
    Point("disturbance held 0.01 s", "disturbance_hold", {"disturbance_hold": 0.01}),
    Point("disturbance held 0.1 s", "disturbance_hold", {"disturbance_hold": 0.1}),
    Point("sensor noise 1e-6, 1e-3", "sensor_noise",
          {"sensor_noise_X": 1e-6, "sensor_noise_Xdot": 1e-3}),
    Point("sensor noise 1e-5, 1e-2", "sensor_noise",
          {"sensor_noise_X": 1e-5, "sensor_noise_Xdot": 1e-2}),
    Point("AS-SMC sign per component", "smc_norm", {"smc_norm": "componentwise"}),
    Point("epsddot = 0", "epsddot", {"epsddot": "zero"}),
    Point("theta_hat(0) = Theta", "theta_hat0", {"theta_hat_scale": 1.0}),
    Point("Gamma x 10", "Gamma", {"Gamma": [20.0, 0.2, 0.2, 0.2]}),
    Point("no initial error", "initial_offset", {"initial_offset": [0.0, 0.0, 0.0]}),
    Point("scenario paper-estimates", "scenario", {"scenario": "paper-estimates"}),
)


def margin(v: Verdict) -> float:
    """The ratio a claim's criterion compares (see the module docstring).

    Parameters
    ----------
    v : Verdict
        One claim in one window (`prm_sync.report.judge_claims`).

    Returns
    -------
    float
        Above `THRESHOLDS` [claim] when the claim holds; NaN if it is not decidable.

    Examples
    --------
    >>> from prm_sync.report import Verdict
    >>> from prm_sync.study import margin
    >>> margin(Verdict(1, "whole run", {"SMC": 1.0, "HG": 3.0, "HF": 1.5}, True))
    2.0
    """
    x = v.values
    if v.holds is None:
        return math.nan
    if v.claim in (1, 2):
        return x["HG"] / max(x["SMC"], x["HF"])
    if v.claim == 3:
        return min(x["SMC"], x["HG"]) / x["HF"]
    big = [y for k, y in x.items() if float(k.split()[-1]) > RHO_PAPER]
    small = [y for k, y in x.items() if float(k.split()[-1]) <= RHO_PAPER]
    return min(big) / max(small)


_MODELS: dict[Any, Any] = {}


def _run(task: tuple[Any, Point, int, RunSettings | None]) -> tuple[list[Verdict], str]:
    """One point at one seed: the verdicts of its five runs, and which of them stopped early
    (in a worker process)."""
    from .model import Model
    from .simulation import simulate

    config_path, point, seed, base = task
    if config_path not in _MODELS:
        _MODELS[config_path] = Model(config_path)
    model = _MODELS[config_path]
    settings = point.run_settings(base, seed=seed)
    results = {v: simulate(model, settings, variant=v, noise=NOISE_LEVELS[0])
               for v in ("smc", "high_gain", "high_frequency")}
    noise_runs = {NOISE_LEVELS[0]: results["high_frequency"]}
    for n in NOISE_LEVELS[1:]:
        noise_runs[n] = simulate(model, settings, variant="high_frequency", noise=n)
    # A run that stopped early counts as an infinite error after its stop (report._measure).
    runs = [(r.label, 5.0, r) for r in results.values()] + [
        (r.label, n, r) for n, r in noise_runs.items() if n != NOISE_LEVELS[0]]
    stopped = "; ".join(f"{label} at noise {n:g} stopped at {r.stop_time:.3g} s "
                        f"({r.status_name})" for label, n, r in runs if not r.ok)
    return judge_claims(results, noise_runs), stopped


@dataclass(frozen=True)
class Row:
    """One claim in one window for one study point and seed (a row of ``study.csv``).

    Parameters
    ----------
    point, choice : str
        The study point (`Point`).
    seed : int
        The disturbance seed.
    claim : int
        The claim, 1-4 (`prm_sync.report.CLAIMS`).
    window : str
        The window's label (`prm_sync.report.CLAIM_WINDOWS`).
    holds : bool or None
        The verdict (None: not decidable).
    margin : float
        `margin` of the verdict.
    values : dict of str to float
        The numbers compared.
    stopped : str, optional
        The runs of this point and seed that stopped early.

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> rows[0].point, rows[0].claim, rows[0].window
    ('default', 1, '[0, 0.5) s')
    """
    point: str
    choice: str
    seed: int
    claim: int
    window: str
    holds: bool | None
    margin: float
    values: dict[str, float]
    stopped: str = ""  # the runs of this point and seed that stopped early


def run_study(points: Iterable[Point] = POINTS, seeds: Iterable[int] = (1, 2, 3),
              config_path: Any = None, duration: float | None = None,
              workers: int | None = None, progress: Any = None, *,
              settings: RunSettings | None = None) -> list[Row]:
    """Run every point at every seed and judge the claims.

    For each, the three controllers at noise ``NOISE_LEVELS[0]`` and AS-High-Frequency at the
    other noise levels (five runs).

    Parameters
    ----------
    points : iterable of Point, optional
        The study points (default: all of `POINTS`).
    seeds : iterable of int, optional
        Disturbance seeds.
    config_path : str or Path, optional
        The robot configuration (default: the paper's robot).
    duration : float, optional
        Length of each run (s); default: the configuration's.
    workers : int, optional
        Processes (default: one per core, at most one per task); 0 or 1: in this process.
    progress : callable, optional
        Called as ``progress(k, total)`` after each point and seed.
    settings : RunSettings, optional
        The settings every run starts from (``duration`` replaces its duration); a point's
        settings, the seed and each run's controller and noise apply over them. None: the
        configuration's.

    Returns
    -------
    list of Row
        Per point, seed, claim and window.

    Raises
    ------
    prm_sync.config.errors.SettingError
        Before any run: no seeds or more than ``BOUNDS["study_seeds"]``, a seed outside
        ``BOUNDS["seed"]``, a bad duration or a negative number of workers.

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> len(rows)                       # 4 claims x 5 windows
    20
    """
    points, seeds = list(points), list(seeds)
    # checked here, before any run (a bad value would fail in each worker process)
    if not seeds or BOUNDS["study_seeds"].problem(len(seeds)):
        raise SettingError(f"seeds: expected 1 to {BOUNDS['study_seeds'].upper:.0f} seeds, "
                           f"got {len(seeds)}")
    seeds = [BOUNDS["seed"].check(f"seeds[{i}]", s) for i, s in enumerate(seeds)]
    base = RunSettings.build(settings, duration=duration) if duration is not None else settings
    if workers is not None:
        workers = BOUNDS["study_workers"].check("workers", workers)
    tasks = [(config_path, p, s, base) for p in points for s in seeds]
    workers = min(len(tasks), os.cpu_count() or 1) if workers is None else workers
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            outs = pool.map(_run, tasks)
            verdicts = []
            try:
                for k, out in enumerate(outs, 1):
                    verdicts.append(out)
                    if progress:
                        progress(k, len(tasks))
            except KeyboardInterrupt:  # SIGINT, SIGTERM (prm_sync.interrupts): the pool's
                interrupts.end_children(timeout=0.2)  # exit would wait for every run
                raise
    else:
        verdicts = []
        for k, t in enumerate(tasks, 1):
            verdicts.append(_run(t))
            if progress:
                progress(k, len(tasks))
    rows = []
    for (_, p, s, _), (vs, stopped) in zip(tasks, verdicts):
        rows += [Row(p.name, p.choice, s, v.claim, v.window, v.holds, margin(v), v.values,
                     stopped) for v in vs]
    return rows


def summary(rows: list[Row]) -> dict[tuple[str, int, str], tuple[int, int, float]]:
    """The rows aggregated over the seeds.

    Parameters
    ----------
    rows : list of Row
        Rows of `run_study`.

    Returns
    -------
    dict
        (point, claim, window) -> (seeds where it holds, seeds decided, median margin).

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> k, n, m = study.summary(rows)[("default", 1, "whole run")]
    >>> n
    1
    """
    out: dict[tuple[str, int, str], list[Row]] = {}
    for r in rows:
        out.setdefault((r.point, r.claim, r.window), []).append(r)
    return {k: (sum(r.holds is True for r in rs), sum(r.holds is not None for r in rs),
                float(np.nanmedian([r.margin for r in rs])) if any(
                    not math.isnan(r.margin) for r in rs) else math.nan)
            for k, rs in out.items()}


def format_study(rows: list[Row]) -> str:
    """The study as text: one table per claim (``study.txt``).

    A row per study point, a column per window, each cell "k/n m" (k of n seeds where the
    claim holds, median margin m); then the runs that stopped early.

    Parameters
    ----------
    rows : list of Row
        Rows of `run_study`.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> study.format_study(rows).splitlines()[0][:40]
    '1. AS-SMC and AS-High-Frequency track be'
    """
    s = summary(rows)
    points = list(dict.fromkeys(r.point for r in rows))
    windows = [w for w, _, _ in CLAIM_WINDOWS]
    lines = []
    for c in CLAIMS:
        lines.append(f"{c.number}. {c.text}: holds if {c.criterion}; cell = seeds where it "
                     f"holds / seeds, median margin (holds above {THRESHOLDS[c.number]:g})")
        lines.append(f"   {'':<30}" + "".join(f"{w:>15}" for w in windows))
        for p in points:
            cells = []
            for w in windows:
                k, n, m = s.get((p, c.number, w), (0, 0, math.nan))
                cells.append(f"{k}/{n} {m:6.3f}" if n else "n/a")
            lines.append(f"   {p:<30}" + "".join(f"{x:>15}" for x in cells))
        lines.append("")
    stops = {(r.point, r.seed): r.stopped for r in rows if r.stopped}
    if stops:
        lines.append("Runs that stopped early (an infinite error from there on; n/a where two "
                     "runs of one comparison stopped):")
        lines += [f"   {p}, seed {s}: {text}" for (p, s), text in stops.items()]
    return "\n".join(lines)


def write_csv(rows: list[Row], path: Path) -> None:
    """Write the rows as CSV (``study.csv``): one line per row, a column per compared value.

    Parameters
    ----------
    rows : list of Row
        Rows of `run_study`.
    path : Path
        The file to write, atomically (`prm_sync.fileio`): a failed write leaves an earlier
        file as it was.

    Raises
    ------
    OSError
        If the file cannot be written; it names `path`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "study.csv"
    >>> study.write_csv(rows, path)
    >>> path.read_text().splitlines()[0].split(",")[:4]
    ['point', 'choice', 'seed', 'claim']
    """
    keys = sorted({k for r in rows for k in r.values})
    with fileio.atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["point", "choice", "seed", "claim", "window", "holds", "margin", *keys,
                    "stopped"])
        for r in rows:
            w.writerow([r.point, r.choice, r.seed, r.claim, r.window,
                        "" if r.holds is None else int(r.holds), f"{r.margin:.6g}",
                        *(f"{r.values[k]:.6g}" if k in r.values else "" for k in keys),
                        r.stopped])


def figure(rows: list[Row]) -> Any:
    """The study as a matplotlib Figure: per claim, the median margin of every point and window.

    Log scale, coloured (blue: holds), with the seeds where the claim holds in each cell.

    Parameters
    ----------
    rows : list of Row
        Rows of `run_study`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> len(study.figure(rows).axes)         # 4 panels and their colour bars
    8
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    s = summary(rows)
    points = list(dict.fromkeys(r.point for r in rows))
    windows = [w for w, _, _ in CLAIM_WINDOWS]
    fig = Figure(figsize=(13, 2.2 + 0.42 * len(points) * 2), constrained_layout=True)
    axes = fig.subplots(2, 2).ravel()
    for ax, c in zip(axes, CLAIMS):
        thr = THRESHOLDS[c.number]
        m = np.array([[s.get((p, c.number, w), (0, 0, math.nan))[2] for w in windows]
                      for p in points])
        with np.errstate(divide="ignore"):
            z = np.log10(m / thr)
        finite = np.isfinite(z)
        lim = max(0.05, float(np.max(np.abs(z[finite])))) if np.any(finite) else 1.0
        z = np.clip(z, -lim, lim)  # a stopped run: the end of the scale
        im = ax.imshow(z, cmap="RdBu", norm=TwoSlopeNorm(0.0, -lim, lim), aspect="auto")
        for i, p in enumerate(points):
            for j, w in enumerate(windows):
                k, n, mm = s.get((p, c.number, w), (0, 0, math.nan))
                ax.text(j, i, f"{k}/{n}\n{mm:.3g}" if n else "n/a", ha="center", va="center",
                        fontsize=7)
        ax.set_xticks(range(len(windows)), windows, fontsize=8)
        ax.set_yticks(range(len(points)), points, fontsize=8)
        ax.set_title(f"claim {c.number}: {c.criterion}", fontsize=9)
        fig.colorbar(im, ax=ax, label=f"log10(margin / {thr:g}): > 0 holds")
    fig.suptitle("How the paper's open choices move its claims (blue: holds; cell: seeds where "
                 "it holds / seeds, median margin)", fontsize=10)
    return fig


__all__ = ["POINTS", "Point", "Row", "run_study", "summary", "format_study", "write_csv",
           "figure", "margin", "NOISE_LEVELS", "THRESHOLDS"]
