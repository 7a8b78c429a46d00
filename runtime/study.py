"""How each choice the paper leaves open moves its four claims (`prm-sync study`), and the
metrics of any robot's runs.

For every study point (the default scenario with one choice changed) and every disturbance
seed it runs the three controllers at noise 5 and AS-High-Frequency at noise 10 and 40, and
judges each claim in each window of `report.CLAIM_WINDOWS`. A claim's margin is the ratio its
criterion compares, so that it holds when the margin is above its threshold:

  1. RMS e_z of AS-High-Gain / the larger of AS-SMC's and AS-High-Frequency's   (> 1)
  2. RMS eps_2 of AS-High-Gain / the larger of the other two                      (> 1)
  3. the smaller RMS force error of AS-SMC and AS-High-Gain / AS-High-Frequency's  (> 1)
  4. the smallest RMS e_z above rho / the largest at or below rho (AS-High-Freq.)  (>= 2)

The claims are the paper's robot's (`prm_sync.report.is_paper_robot`). For any robot, the
paper's too, each run also gives metrics that mean the same for every robot
(`prm_sync.report.RunMetrics`: the tracking error per coordinate over the steady window, the
convergence time, the peak actuator force, the parameter drift, how the run ended). A run that
stops early is a result of the study: its metrics say so, with the reason (`Study`).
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

from prm_sync import theta_layout
from prm_sync.config.settings import BOUNDS, SettingError

from . import fileio, interrupts
from .errors import ModelError
from .report import (
    CLAIM_WINDOWS,
    CLAIMS,
    DEGRADED_FACTOR,
    LABELS,
    RHO_PAPER,
    RunMetrics,
    Verdict,
    is_paper_robot,
    judge_claims,
    run_metrics,
)
from .run_settings import RunSettings
from .scenarios import SCENARIOS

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
    scale : dict of str to float, optional
        Settings given as a factor of the run's own (`base`'s, else the configuration's):
        {"Gamma": 10.0} is ten times the robot's Gamma, {"initial_offset": 0.0} no initial
        error, whatever the robot's size.
    paper_only : str, optional
        Why the point means something only for the paper's robot (empty: for any robot);
        `run` skips it for another robot and says why.
    actuators_only : bool, optional
        The point changes how the controller models the actuators and the passive joints
        (``actuator_parameters``): `run` skips it for a robot without actuator models or
        joint damping (`NO_ACTUATORS`).

    Examples
    --------
    >>> from prm_sync.study import POINTS
    >>> POINTS[1]
    Point(name='disturbance on the actuators', choice='disturbance_space',
          settings={'disturbance_space': 'joint'}, scale={}, paper_only='', actuators_only=False)
    """

    name: str
    choice: str                       # which open choice it varies ("" for the default)
    settings: dict[str, Any] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=dict)
    paper_only: str = ""
    actuators_only: bool = False

    def skip_reason(self, model: Any) -> str:
        """Why the point is not run for a robot ("" if it is).

        Parameters
        ----------
        model : Model
            The robot's model.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.study import POINTS
        >>> [p.name for p in POINTS if p.skip_reason(Model())]
        ['actuator parameters fixed', 'actuator parameters none']
        """
        if self.paper_only and not is_paper_robot(model):
            return self.paper_only
        if self.actuators_only and all(k in theta_layout.BODY_KINDS
                                       for k in model.theta_kinds):
            return NO_ACTUATORS
        return ""

    def __post_init__(self) -> None:
        RunSettings.build(**self.settings)  # a point's settings are checked when it is made
        for key, factor in self.scale.items():
            if key not in SCALABLE:
                raise SettingError(f"point {self.name!r}: scale {key!r}: expected one of "
                                   f"{', '.join(SCALABLE)}")
            if not isinstance(factor, (int, float)) or not math.isfinite(factor):
                raise SettingError(f"point {self.name!r}: scale {key!r}: expected a finite "
                                   f"number, got {factor!r}")

    def run_settings(self, base: RunSettings | None = None, config: Any = None,
                     **overrides: Any) -> RunSettings:
        """The point's settings over `base`, and `overrides` over them.

        Parameters
        ----------
        base : RunSettings, optional
            The settings every point of the study starts from; None: the configuration's.
        config : RobotConfig, optional
            The robot's configuration, for a point with `scale` (its values are scaled where
            `base` does not give them).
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
        >>> from prm_sync import config
        >>> POINTS[9].run_settings(config=config.load()).Gamma[:4]
        [20.0, 0.2, 0.2, 0.2]
        """
        settings = dict(self.settings)
        if self.scale:
            if config is None:
                raise SettingError(f"point {self.name!r} scales {', '.join(self.scale)}: "
                                   "its settings need the robot's configuration")
            own = RunSettings.from_config(config, **(base.given() if base else {}))
            for key, factor in self.scale.items():
                value = getattr(own, key)
                if value is None:
                    raise SettingError(f"point {self.name!r} scales {key}, which the study's "
                                       "settings replace (X0 given: no initial_offset)")
                # + 0.0: a factor 0 gives 0.0, not -0.0, for a negative value
                settings[key] = [factor * float(v) + 0.0 for v in np.ravel(value)]
        return RunSettings.build(RunSettings.build(base, **settings), **overrides)


#: Why a point of `actuator_parameters` is not run for a robot without actuator models.
NO_ACTUATORS = ("the robot has no actuator models or joint damping (its description gives "
                "none): actuator_parameters changes nothing")
#: Settings a point may give as a factor of the robot's own (`Point.scale`).
SCALABLE = ("Gamma", "initial_offset")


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
    Point("Gamma x 10", "Gamma", scale={"Gamma": 10.0}),
    Point("no initial error", "initial_offset", scale={"initial_offset": 0.0}),
    # a robot with actuator models: friction and rotor inertia compensated but not adapted,
    # or not modelled at all
    Point("actuator parameters fixed", "actuator_parameters",
          {"actuator_parameters": "fixed"}, actuators_only=True),
    Point("actuator parameters none", "actuator_parameters",
          {"actuator_parameters": "none"}, actuators_only=True),
    Point("scenario paper-estimates", "scenario", {"scenario": "paper-estimates"},
          paper_only=SCENARIOS["paper-estimates"].paper_only),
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


def _model(config_path: Any, library: Any) -> Any:
    """The model of a configuration and a library, loaded once per process."""
    from .model import Model

    key = (str(config_path), str(library))
    if key not in _MODELS:
        _MODELS[key] = Model(config_path, library=library)
    return _MODELS[key]


#: The five runs of a point and seed: (variant, noise).
RUNS = (("smc", NOISE_LEVELS[0]), ("high_gain", NOISE_LEVELS[0]),
        ("high_frequency", NOISE_LEVELS[0]),
        *(("high_frequency", n) for n in NOISE_LEVELS[1:]))


def run_name(variant: str, noise: float) -> str:
    """The name of one of the five runs of a point, e.g. "AS-SMC, noise 5".

    Parameters
    ----------
    variant : str
        The controller.
    noise : float
        The disturbance amplitude.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.study import RUNS, run_name
    >>> [run_name(v, n) for v, n in RUNS][-1]
    'AS-High-Frequency, noise 40'
    """
    return f"{LABELS[variant]}, noise {noise:g}"


def _run(task: tuple[Any, Any, Point, int, RunSettings | None, bool]
         ) -> tuple[list[Verdict], str, list[RunMetrics]]:
    """One point at one seed: the verdicts of its five runs (the paper's robot), which of them
    stopped early, and the metrics of each (in a worker process)."""
    from .simulation import simulate

    config_path, library, point, seed, base, paper = task
    model = _model(config_path, library)
    settings = point.run_settings(base, model.config, seed=seed)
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
    duration = settings.duration if settings.duration is not None else \
        model.config.simulation.duration
    metrics = [run_metrics(r, duration) for _, _, r in runs]
    return (judge_claims(results, noise_runs) if paper else []), stopped, metrics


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


@dataclass(frozen=True)
class MetricRow:
    """The metrics of one run of one study point and seed (a row of ``metrics.csv``).

    Parameters
    ----------
    point, choice : str
        The study point (`Point`).
    seed : int
        The disturbance seed.
    run : RunMetrics
        The run's metrics (its controller and noise among them).

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> [study.run_name(m.run.variant, m.run.noise) for m in st.metrics][:2]
    ['AS-SMC, noise 5', 'AS-High-Gain, noise 5']
    """
    point: str
    choice: str
    seed: int
    run: RunMetrics


@dataclass(frozen=True)
class Study:
    """What `run` measured: the claims (the paper's robot), every run's metrics, the points
    skipped and why.

    Parameters
    ----------
    robot : str
        The robot's name (its model's metadata).
    paper : bool
        Whether it is the paper's robot (`prm_sync.report.is_paper_robot`): only then are the
        paper's claims judged.
    rows : list of Row
        The claims per point, seed and window; empty for another robot.
    metrics : list of MetricRow
        Per point, seed and run (`RUNS`).
    skipped : dict of str to str
        Points not run for this robot -> why (`Point.skip_reason`).

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> st.robot, st.paper, len(st.rows), len(st.metrics), st.stopped
    ('2RPU-2SPR', True, 20, 5, [])
    """
    robot: str
    paper: bool
    rows: list[Row]
    metrics: list[MetricRow]
    skipped: dict[str, str] = field(default_factory=dict)

    @property
    def stopped(self) -> list[MetricRow]:
        """The runs that stopped early."""
        return [m for m in self.metrics if not m.run.ok]


def run(points: Iterable[Point] = POINTS, seeds: Iterable[int] = (1, 2, 3),
        config_path: Any = None, duration: float | None = None,
        workers: int | None = None, progress: Any = None, *,
        settings: RunSettings | None = None, library: Any = None) -> Study:
    """Run every point at every seed: the metrics of every run, and for the paper's robot the
    verdicts of its claims.

    For each, the three controllers at noise ``NOISE_LEVELS[0]`` and AS-High-Frequency at the
    other noise levels (five runs, `RUNS`). A point that means something only for the paper's
    robot (`Point.paper_only`), or only for one with actuator models (`Point.actuators_only`),
    is skipped for another, with its reason in `Study.skipped`. A
    run that stops early is a result: its metrics hold how and why (`Study.stopped`).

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
    library : str or Path, optional
        The directory of the robot's compiled model (``prm-sync generate --out DIR``);
        default: found by the configuration's geometry (`prm_sync.Model`).

    Returns
    -------
    Study

    Raises
    ------
    prm_sync.config.errors.SettingError
        Before any run: no seeds or more than ``BOUNDS["study_seeds"]``, a seed outside
        ``BOUNDS["seed"]``, a bad duration or a negative number of workers.
    prm_sync.config.ConfigError, prm_sync.errors.LibraryError
        Before any run, for a configuration or a model that does not load.

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> m = st.metrics[0].run
    >>> m.variant, m.coordinates, m.units
    ('smc', ('z', 'alpha', 'beta'), ('mm', 'mrad', 'mrad'))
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
    model = _model(config_path, library)  # a bad configuration or model: before any run
    paper = is_paper_robot(model)
    skipped = {p.name: why for p in points if (why := p.skip_reason(model))}
    tasks = [(config_path, library, p, s, base, paper) for p in points if p.name not in skipped
             for s in seeds]
    workers = min(len(tasks), os.cpu_count() or 1) if workers is None else workers
    outs: list[tuple[list[Verdict], str, list[RunMetrics]]] = []
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            try:
                for k, out in enumerate(pool.map(_run, tasks), 1):
                    outs.append(out)
                    if progress:
                        progress(k, len(tasks))
            except KeyboardInterrupt:  # SIGINT, SIGTERM (prm_sync.interrupts): the pool's
                interrupts.end_children(timeout=0.2)  # exit would wait for every run
                raise
    else:
        for k, t in enumerate(tasks, 1):
            outs.append(_run(t))
            if progress:
                progress(k, len(tasks))
    rows, metric_rows = [], []
    for (_, _, p, s, _, _), (vs, stopped, ms) in zip(tasks, outs):
        rows += [Row(p.name, p.choice, s, v.claim, v.window, v.holds, margin(v), v.values,
                     stopped) for v in vs]
        metric_rows += [MetricRow(p.name, p.choice, s, m) for m in ms]
    return Study(str(getattr(model.library.meta, "ROBOT", "?")), paper, rows, metric_rows,
                 skipped)


def run_study(points: Iterable[Point] = POINTS, seeds: Iterable[int] = (1, 2, 3),
              config_path: Any = None, duration: float | None = None,
              workers: int | None = None, progress: Any = None, *,
              settings: RunSettings | None = None, library: Any = None) -> list[Row]:
    """Run every point at every seed and judge the paper's claims (the rows of `run`).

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
    library : str or Path, optional
        The directory of the robot's compiled model (as `run`).

    Returns
    -------
    list of Row
        Per point, seed, claim and window.

    Raises
    ------
    prm_sync.config.errors.SettingError
        Before any run: no seeds or more than ``BOUNDS["study_seeds"]``, a seed outside
        ``BOUNDS["seed"]``, a bad duration or a negative number of workers.
    prm_sync.errors.ModelError
        Before any run, for a robot other than the paper's: the claims are the 2RPU-2SPR's
        (`run` gives any robot's metrics).

    Examples
    --------
    >>> from prm_sync import study
    >>> rows = study.run_study([study.POINTS[0]], seeds=[1], duration=0.6, workers=1)
    >>> len(rows)                       # 4 claims x 5 windows
    20
    """
    if not is_paper_robot(_model(config_path, library)):
        raise ModelError(f"config {config_path}: the paper's claims are the 2RPU-2SPR's; this "
                         "robot is another: prm_sync.study.run gives its metrics")
    return run(points, seeds, config_path, duration, workers, progress, settings=settings,
               library=library).rows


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


def metric_summary(metrics: list[MetricRow]
                   ) -> dict[tuple[str, str], dict[str, Any]]:
    """The metrics aggregated over the seeds, per point and run.

    Parameters
    ----------
    metrics : list of MetricRow
        `Study.metrics`.

    Returns
    -------
    dict
        (point, run name) -> {"rms", "peak": per coordinate, "convergence_time": medians
        over the seeds whose run completed (NaN if none did); "peak_force", "drift": medians
        over every seed (a stopped run's peak force is the one that stopped it);
        "completed": how many seeds' runs completed, "seeds": of how many}.

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> s = study.metric_summary(st.metrics)[("default", "AS-SMC, noise 5")]
    >>> s["completed"], s["seeds"], len(s["rms"])
    (1, 1, 3)
    """
    groups: dict[tuple[str, str], list[RunMetrics]] = {}
    for m in metrics:
        groups.setdefault((m.point, run_name(m.run.variant, m.run.noise)), []).append(m.run)

    def med(xs: list[float]) -> float:
        xs = [x for x in xs if not math.isnan(x)]
        return float(np.median(xs)) if xs else math.nan

    out = {}
    for key, ms in groups.items():
        done = [m for m in ms if m.ok]
        n_x = len(ms[0].coordinates)
        out[key] = {
            "rms": tuple(med([m.rms[j] for m in done]) for j in range(n_x)),
            "peak": tuple(med([m.peak[j] for m in done]) for j in range(n_x)),
            "convergence_time": med([m.convergence_time for m in done]),
            "peak_force": med([m.peak_force for m in ms]),
            "drift": med([m.drift for m in ms]),
            "completed": len(done), "seeds": len(ms)}
    return out


def format_metrics(metrics: list[MetricRow]) -> str:
    """The metrics as text: a row per point and run, medians over the seeds.

    RMS and peak tracking error per coordinate over the steady window (`RunMetrics`), the
    convergence time, the peak actuator force and the parameter drift; "k/n" the seeds whose
    run completed; then the runs that stopped early, each with its reason.

    Parameters
    ----------
    metrics : list of MetricRow
        `Study.metrics`.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> study.format_metrics(st.metrics).splitlines()[0][:30]
    'Metrics of every run (done = r'
    """
    if not metrics:
        return "(no runs)"
    from .report import CONVERGENCE_FACTOR

    first = metrics[0].run
    lo, hi = first.window
    cols = [f"{c} ({u})" for c, u in zip(first.coordinates, first.units)]
    s = metric_summary(metrics)
    lines = ["Metrics of every run (done = runs completed / seeds; the tracking errors and "
             "the convergence time are medians over the completed runs, the peak force and "
             "the drift over every seed's):"]
    width = max(len(p) for p, _ in s) + 2
    tables = (("RMS tracking error over the steady window", "rms"),
              ("peak |tracking error| over the steady window", "peak"))
    for title, key in tables:
        lines.append(f"  {title} [{lo:g}, {hi:g}) s:")
        lines.append(f"   {'point':<{width}}{'run':<30}{'done':>6}"
                     + "".join(f"{c:>16}" for c in cols))
        for (point, name), v in s.items():
            cells = "".join(f"{x:>16.4g}" if v["completed"] else f"{'stopped':>16}"
                            for x in v[key])
            lines.append(f"   {point:<{width}}{name:<30}{v['completed']:>3}/{v['seeds']:<2}"
                         + cells)
    lines.append(f"  convergence time (s: from when every coordinate's error stays within "
                 f"{CONVERGENCE_FACTOR:g} x its steady peak), peak actuator force "
                 f"({first.effort_unit}), "
                 "parameter drift (largest relative change of an estimate over the run):")
    lines.append(f"   {'point':<{width}}{'run':<30}{'done':>6}{'converged':>12}"
                 f"{'peak force':>12}{'drift':>10}")
    for (point, name), v in s.items():
        conv = f"{v['convergence_time']:>12.4g}" if v["completed"] else f"{'stopped':>12}"
        lines.append(f"   {point:<{width}}{name:<30}{v['completed']:>3}/{v['seeds']:<2}"
                     f"{conv}{v['peak_force']:>12.4g}{v['drift']:>10.4g}")
    stops = [m for m in metrics if not m.run.ok]
    if stops:
        lines.append("Runs that stopped early (a result of the study: no steady-window metrics "
                     "for them):")
        lines += [f"   {m.point}, seed {m.seed}, {run_name(m.run.variant, m.run.noise)}: "
                  f"{m.run.stop_reason}" for m in stops]
    return "\n".join(lines)


def format_run(st: Study) -> str:
    """The whole study as text (``study.txt``): the claims for the paper's robot (or why
    they are not judged), the metrics of every run, the points skipped and why.

    Parameters
    ----------
    st : Study
        Of `run`.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> "1. AS-SMC and AS-High-Frequency" in study.format_run(st)
    True
    """
    parts = []
    if st.paper:
        parts.append(format_study(st.rows))
    else:
        parts.append(f"The paper's claims are the 2RPU-2SPR's; this robot ({st.robot}): "
                     "generic metrics.")
    parts.append(format_metrics(st.metrics))
    if st.skipped:
        parts.append("Points skipped for this robot:\n" + "\n".join(
            f"   {name}: {why}" for name, why in st.skipped.items()))
    return "\n\n".join(parts)


def write_metrics_csv(metrics: list[MetricRow], path: Path) -> None:
    """Write the metrics as CSV (``metrics.csv``): one line per point, seed and run.

    Columns: point, choice, seed, controller, noise, status, stop_time, window_start,
    window_end, rms_<coordinate>_<unit> and peak_<coordinate>_<unit> per coordinate,
    convergence_time, peak_force, peak_force_actuator, drift, drift_parameter, reason. A
    run that stopped early has empty steady-window cells.

    Parameters
    ----------
    metrics : list of MetricRow
        `Study.metrics`.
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
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "metrics.csv"
    >>> study.write_metrics_csv(st.metrics, path)
    >>> path.read_text().splitlines()[0].split(",")[9:11]
    ['rms_z_mm', 'rms_alpha_mrad']
    """
    first = metrics[0].run if metrics else None
    names = [f"{c}_{u.replace(' ', '')}" for c, u in zip(first.coordinates, first.units)] \
        if first else []

    def num(x: float) -> str:
        return "" if math.isnan(x) else f"{x:.9g}"

    with fileio.atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["point", "choice", "seed", "controller", "noise", "status", "stop_time",
                    "window_start", "window_end", *(f"rms_{n}" for n in names),
                    *(f"peak_{n}" for n in names), "convergence_time", "peak_force",
                    "peak_force_actuator", "drift", "drift_parameter", "reason"])
        for m in metrics:
            r = m.run
            w.writerow([m.point, m.choice, m.seed, r.variant, f"{r.noise:g}", r.status,
                        f"{r.stop_time:.9g}", f"{r.window[0]:.9g}", f"{r.window[1]:.9g}",
                        *map(num, r.rms), *map(num, r.peak), num(r.convergence_time),
                        num(r.peak_force), r.peak_force_actuator, num(r.drift),
                        r.drift_parameter, r.stop_reason])


def metrics_figure(metrics: list[MetricRow]) -> Any:
    """The metrics as a matplotlib Figure: per run (`RUNS`), a panel of the median RMS
    tracking error of every point (rows) and coordinate (columns).

    The colour is log10 of the ratio to the default point's (red: larger), or to the
    column's median without a default point; a cell gives the value, "stopped" where every
    seed's run stopped early.

    Parameters
    ----------
    metrics : list of MetricRow
        `Study.metrics`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from prm_sync import study
    >>> st = study.run([study.POINTS[0]], seeds=[1], duration=0.2, workers=1)
    >>> fig = study.metrics_figure(st.metrics)
    >>> len([ax for ax in fig.axes if ax.get_title()])    # a panel per run
    5
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    s = metric_summary(metrics)
    points = list(dict.fromkeys(m.point for m in metrics))
    runs = list(dict.fromkeys(run_name(m.run.variant, m.run.noise) for m in metrics))
    first = metrics[0].run if metrics else None
    cols = [f"{c}\n({u})" for c, u in zip(first.coordinates, first.units)] if first else []
    n_x = len(cols)
    fig = Figure(figsize=(max(8.0, 1.1 * n_x * 2 + 4), 1.6 + 0.42 * len(points) * 3),
                 constrained_layout=True)
    axes = np.atleast_1d(fig.subplots(int(math.ceil(len(runs) / 2)) or 1, 2)).ravel()
    for ax in axes[len(runs):]:
        ax.set_visible(False)
    for ax, name in zip(axes, runs):
        m = np.array([s[(p, name)]["rms"] if (p, name) in s else (math.nan,) * n_x
                      for p in points], dtype=float).reshape(len(points), n_x)
        ref = m[points.index("default")] if "default" in points else np.nanmedian(m, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.log10(m / ref)
        finite = np.isfinite(z)
        lim = max(0.05, float(np.max(np.abs(z[finite])))) if np.any(finite) else 1.0
        im = ax.imshow(np.where(finite, z, np.nan), cmap="RdBu_r",
                       norm=TwoSlopeNorm(0.0, -lim, lim), aspect="auto")
        for i, p in enumerate(points):
            for j in range(n_x):
                v = s.get((p, name))
                text = "n/a" if v is None else ("stopped" if not v["completed"]
                                                else f"{m[i, j]:.3g}")
                ax.text(j, i, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(n_x), cols, fontsize=8)
        ax.set_yticks(range(len(points)), points, fontsize=8)
        ax.set_title(name, fontsize=9)
        fig.colorbar(im, ax=ax, label="log10(RMS / default's)" if "default" in points
                     else "log10(RMS / median)")
    lo, hi = first.window if first else (0.0, 0.0)
    fig.suptitle(f"RMS tracking error over the steady window [{lo:g}, {hi:g}) s, median over "
                 "the seeds (red: larger than the default point's)", fontsize=10)
    return fig


__all__ = ["POINTS", "Point", "Row", "MetricRow", "Study", "RUNS", "SCALABLE", "run",
           "run_name", "run_study", "summary", "format_study", "format_metrics", "format_run",
           "metric_summary", "write_csv", "write_metrics_csv", "figure", "metrics_figure",
           "margin", "NOISE_LEVELS", "THRESHOLDS"]
