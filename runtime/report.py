"""Summary metrics of simulation runs, the summary tables and the check of the paper's claims."""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import fileio, reporting
from . import units as _units
from .errors import ModelError
from .results import LABELS, SimulationResult

if TYPE_CHECKING:
    from prm_sync.config import Trajectory

    from .model import Model

LAST_WINDOW = 4.0  # s: "over the last 4 s"

#: The paper's robot, the 2RPU-2SPR, as told by its structure (`is_paper_robot`): its task
#: coordinates and its number of actuators.
PAPER_ROBOT = ("2RPU-2SPR", ("z", "alpha", "beta"), 4)


def is_paper_robot(x: Any) -> bool:
    """Whether a model or a run is of the paper's robot, the 2RPU-2SPR: the paper's claims,
    its estimates (Figs. 16-18) and its study points are that robot's.

    The one test the package uses: the task coordinates are the 2RPU-2SPR's (z, alpha, beta)
    and there are four actuators (`PAPER_ROBOT`). The built-in model (a configuration without
    ``description``) and a configuration naming examples/robots/2rpu_2spr.toml are; the
    3-RPS (three actuators) and the 6-UPS (six coordinates) are not. It reads what a saved
    run carries too (a run has no robot name).

    Parameters
    ----------
    x : Model or SimulationResult
        A model (``task_coordinates``, ``n_q``) or a run (``task_coordinates``,
        ``stop_tau_a``).

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.report import is_paper_robot
    >>> is_paper_robot(Model()), is_paper_robot(simulate(duration=0.01))
    (True, True)
    """
    n_q = x.n_q if hasattr(x, "n_q") else np.asarray(x.stop_tau_a).size
    _, coordinates, actuators = PAPER_ROBOT
    return tuple(x.task_coordinates) == coordinates and int(n_q) == actuators


def milli_units(units: tuple[str, ...]) -> tuple[str, ...]:
    """The display units of task coordinates in these units, at a scale of 1e3: mm for m, mrad
    for rad, "1e-3 U" otherwise.

    Parameters
    ----------
    units : tuple of str
        The coordinates' units (``Model.coordinate_units``).

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from prm_sync.report import milli_units
    >>> milli_units(("m", "rad", "deg"))
    ('mm', 'mrad', '1e-3 deg')
    """
    return tuple(f"m{u}" if u in ("m", "rad") else (f"1e-3 {u}" if u else "1e-3")
                 for u in units)

#: (name, series getter, component labels, display scale, unit). e and eps are the true errors
#: (from X_d - X), which equal the controller's logged e and eps without sensor noise.
QUANTITIES: tuple[tuple[str, Callable[[SimulationResult], NDArray[np.float64]], tuple[str, ...],
                        tuple[float, ...], tuple[str, ...]], ...] = (
    ("e", lambda r: r.tracking_error, ("z", "alpha", "beta"), (1e3, 1e3, 1e3),
     ("mm", "mrad", "mrad")),
    ("eps", lambda r: r.sync_error, ("1", "2", "3"), (1e3,) * 3, ("mm|mrad",) * 3),
    ("e_star", lambda r: r.e_star, ("1", "2", "3"), (1e3,) * 3, ("mm|mrad",) * 3),
    ("joint_error", lambda r: r.joint_error, ("1", "2", "3", "4"), (1e3,) * 4, ("mm",) * 4),
    ("force_error", lambda r: r.force_error, ("1", "2", "3", "4"), (1.0,) * 4, ("N",) * 4),
)


def quantities(r: SimulationResult) -> tuple[Any, ...]:
    """The error quantities of a run's robot, as `QUANTITIES`.

    Its task coordinates (names, mm or mrad) and its actuators (joint errors in mm or mrad,
    efforts in N or N m: the run's actuator_units); for the 2RPU-2SPR, QUANTITIES.

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    tuple
        (name, label, components, scales, units) per quantity.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import QUANTITIES, quantities
    >>> quantities(simulate(duration=0.01)) == QUANTITIES
    True
    """
    n_x, n_q = len(r.task_coordinates), r.stop_tau_a.size
    if is_paper_robot(r):
        return QUANTITIES
    units = tuple(f"m{u}" if u in ("m", "rad") else "1e-3" for u in r.coordinate_units)
    mixed = "|".join(dict.fromkeys(units))
    idx = tuple(str(k) for k in range(1, n_x + 1))
    limbs = tuple(str(k) for k in range(1, n_q + 1))
    return (("e", QUANTITIES[0][1], tuple(r.task_coordinates), (1e3,) * n_x, units),
            ("eps", QUANTITIES[1][1], idx, (1e3,) * n_x, (mixed,) * n_x),
            ("e_star", QUANTITIES[2][1], idx, (1e3,) * n_x, (mixed,) * n_x),
            ("joint_error", QUANTITIES[3][1], limbs, (1e3,) * n_q,
             tuple(_units.small(u) for u in r.actuator_units)),
            ("force_error", QUANTITIES[4][1], limbs, (1.0,) * n_q, r.effort_units))


def metrics(r: SimulationResult) -> list[dict[str, Any]]:
    """The RMS and the maximum absolute value of every error component of a run.

    Over the run ("all") and over its last 4 s ("last4s"), for e, eps, e*, the joint errors
    and the force errors, in display units (mm, mrad, N).

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    list of dict
        One dict per (quantity, component, window): controller, quantity, component, window,
        unit, rms, max.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import metrics
    >>> rows = metrics(simulate(duration=0.1))
    >>> len(rows), sorted(rows[0])
    (34, ['component', 'controller', 'max', 'quantity', 'rms', 'unit', 'window'])
    """
    return [dict(controller=r.variant, quantity=name, component=comp, window=window,
                 unit=unit, rms=rms, max=mx)
            for name, comp, unit, window, rms, mx in metric_values(r)]


def _column_stats(x: NDArray[np.float64]) -> tuple[list[float], list[float]]:
    """sqrt(mean(c**2)) and max(abs(c)) of every column c of x (n, k), as Python floats; NaN
    for n = 0. Bit for bit what np.mean and np.max give on each column alone: a row of the
    transposed copy is contiguous, and numpy sums along the contiguous axis pairwise, as it
    sums a 1-d array (tests/test_report_metrics.py compares the two)."""
    n, k = x.shape
    if n == 0:
        return [math.nan] * k, [math.nan] * k
    cols = np.ascontiguousarray(x.T)
    return (np.sqrt(np.add.reduce(cols * cols, axis=1) / n).tolist(),
            np.max(np.abs(cols), axis=1).tolist())


def metric_values(r: SimulationResult) -> list[tuple[str, str, str, str, float, float]]:
    """The values of `metrics` as tuples, in its order (what a sweep's row holds).

    One pass over the components of all quantities at once (a run of 1 ms spent most of its
    summary in 34 x 2 numpy calls on arrays of one sample).

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    list of tuple
        (quantity, component, unit, window, rms, max) per row of `metrics`.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import metric_values
    >>> values = metric_values(simulate(duration=0.1))
    >>> len(values), values[0][:4]
    (34, ('e', 'z', 'mm', 'all'))
    """
    qs = quantities(r)
    parts = [get(r) for _, get, _, _, _ in qs]
    scales = np.array([s for q in qs for s in q[3]], float)
    x = np.concatenate(parts, axis=1) * scales if parts else np.zeros((r.t.size, 0))
    t_end = r.t[-1] if r.t.size else 0.0
    last = r.t >= t_end - LAST_WINDOW
    stats = {"all": _column_stats(x)}
    stats["last4s"] = stats["all"] if last.all() else _column_stats(x[last])
    out, j = [], 0
    for name, _, comps, _, units in qs:
        for comp, unit in zip(comps, units):
            for window in ("all", "last4s"):
                rms, mx = stats[window]
                out.append((name, comp, unit, window, rms[j], mx[j]))
            j += 1
    return out


def final_masses(r: SimulationResult) -> dict[str, tuple[float, float]]:
    """The final estimate and the true value of the three masses of the paper's Fig. 16.

    Parameters
    ----------
    r : SimulationResult
        A run.

    Returns
    -------
    dict of str to (float, float)
        m_platform, m_lower_1, m_upper_1 -> (final estimate, true value) (kg); those of
        them the run's model has.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import final_masses
    >>> final_masses(simulate(duration=0.01))["m_platform"][1]
    12.75
    """
    out: dict[str, tuple[float, float]] = {}
    for name in ("m_platform", "m_lower_1", "m_upper_1"):
        if name not in r.theta_names:  # a description's bodies of other names
            continue
        _, series, true = r.estimate(name)
        out[name] = (float(series[-1]) if series.size else float("nan"), true)
    return out


def format_table(r: SimulationResult) -> str:
    """The summary table of a run, as ``prm-sync simulate`` prints it.

    Parameters
    ----------
    r : SimulationResult
        A run with at least one sample.

    Returns
    -------
    str
        The run's reason, one line per metric and the final mass estimates.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import format_table
    >>> print(format_table(simulate(duration=0.1)).splitlines()[0])
    AS-SMC: completed (a run of 4 s or less: its last 4 s are the whole run)
    """
    short = r.t.size == 0 or r.t[-1] - r.t[0] <= LAST_WINDOW
    lines = [f"{r.label}: {r.reason}"
             + (f" (a run of {LAST_WINDOW:g} s or less: its last 4 s are the whole run)"
                if short else ""),
             f"  {'quantity':<14}{'unit':<9}{'RMS all':>11}{'max all':>11}"
             f"{'RMS last4s':>12}{'max last4s':>12}"]
    rows = metrics(r)
    for k in range(0, len(rows), 2):
        a, b = rows[k], rows[k + 1]
        lines.append(f"  {a['quantity'] + '_' + a['component']:<14}{a['unit']:<9}"
                     f"{a['rms']:>11.4g}{a['max']:>11.4g}{b['rms']:>12.4g}{b['max']:>12.4g}")
    masses = ", ".join(f"{k} = {v:.4g} kg (true {t:.4g})"
                       for k, (v, t) in final_masses(r).items())
    if masses:
        lines.append(f"  final mass estimates: {masses}")
    return "\n".join(lines)


def estimates_table(results: dict[str, SimulationResult]) -> list[dict[str, Any]]:
    """The final estimates of every parameter the paper reports (Figs. 16-18).

    Against the paper's numbers (`prm_sync.scenarios.PAPER_ESTIMATES`) and the plant's true
    values. Under the base-parameter law a parameter regrouped away has no estimate (NaN).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by controller variant.

    Returns
    -------
    list of dict
        One row per parameter: parameter, paper, true (kg or kg m^2), and each run's final
        estimate under its variant's key.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync import report
    >>> runs = {v: simulate(variant=v, duration=0.6) for v in ("smc", "high_gain",
    ...                                                      "high_frequency")}
    >>> row = report.estimates_table(runs)[0]
    >>> row["parameter"], row["paper"], sorted(row)[:3]
    ('m_platform', 12.71, ['high_frequency', 'high_gain', 'paper'])
    """
    from .scenarios import PAPER_ESTIMATES

    rows = []
    for name, paper in PAPER_ESTIMATES.items():
        row: dict[str, Any] = dict(parameter=name, paper=paper)
        for v, r in results.items():
            try:
                _, series, true = r.estimate(name)
            except KeyError:
                series, true = np.array([]), float(r.theta[r.theta_names.index(name)])
            row["true"] = true
            row[v] = float(series[-1]) if series.size else math.nan
        rows.append(row)
    return rows


def format_estimates(results: dict[str, SimulationResult]) -> str:
    """`estimates_table` as text.

    The true value (Table 1), the paper's, and each run's final estimate with its deviation
    from the paper's.

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by controller variant.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync import report
    >>> runs = {v: simulate(variant=v, duration=0.6) for v in ("smc", "high_gain",
    ...                                                      "high_frequency")}
    >>> report.format_estimates(runs).splitlines()[1].split()[0]
    'm_platform'
    """
    rows = estimates_table(results)
    runs = list(results)
    lines = [f"{'parameter':<14}{'Table 1':>10}{'paper':>10}"
             + "".join(f"{LABELS[v]:>26}" for v in runs)]
    for row in rows:
        cells = "".join(f"{row[v]:>16.4g} ({row[v] / row['paper'] - 1:+6.1%})" for v in runs)
        lines.append(f"{row['parameter']:<14}{row['true']:>10.4g}{row['paper']:>10.4g}{cells}")
    return "\n".join(lines)


def write_csv(results: list[SimulationResult], path: Path) -> None:
    """Write the metrics of runs as a CSV table (``summary.csv`` of ``prm-sync simulate``).

    Parameters
    ----------
    results : list of SimulationResult
        The runs.
    path : Path
        The file, written atomically (`prm_sync.fileio`): a failed write leaves an earlier
        file as it was.

    Raises
    ------
    OSError
        If the file cannot be written; it names `path`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import simulate
    >>> from prm_sync.report import write_csv
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "summary.csv"
    >>> write_csv([simulate(duration=0.1)], path)
    >>> path.read_text().splitlines()[0]
    'controller,noise,status,quantity,component,window,unit,rms,max'
    """
    fields = ["controller", "noise", "status", "quantity", "component", "window", "unit",
              "rms", "max"]
    with fileio.atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in results:
            for row in metrics(r):
                w.writerow(dict(row, noise=r.noise, status=r.status))
            for k, (v, _) in final_masses(r).items():
                w.writerow(dict(controller=r.variant, noise=r.noise, status=r.status,
                                quantity="final_estimate", component=k, window="end",
                                unit="kg", rms=v, max=v))


#: Convergence: the tracking error of a coordinate has converged from the last time its
#: magnitude was above this many times its peak in the steady window (`run_metrics`).
CONVERGENCE_FACTOR = 2.0


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run that mean the same for any robot (`run_metrics`).

    Parameters
    ----------
    variant : str
        The controller ("smc", "high_gain", "high_frequency").
    noise : float
        The disturbance amplitude.
    status : str
        The C name of how the run ended ("PRM_OK", "PRM_ERR_SATURATED", ...).
    stop_time : float
        The time the run reached (s).
    stop_reason : str
        Why it stopped, in words, or "completed" (`SimulationResult.reason`).
    window : tuple of (float, float)
        The steady window [start, end) in s: the last half of the run, at most its last
        `LAST_WINDOW` s.
    coordinates, units : tuple of str
        The task coordinates' names and the display units of rms and peak (mm, mrad).
    rms, peak : tuple of float
        Per coordinate, the RMS and the largest magnitude of the tracking error X_d - X over
        the steady window, in `units`; NaN for a run that stopped before the window's end.
    convergence_time : float
        The time (s) from which the tracking error of every coordinate stays within
        `CONVERGENCE_FACTOR` times its peak in the steady window; NaN for a stopped run.
    peak_force : float
        The largest actuator effort magnitude (`effort_unit`) of the logged periods and of the last
        period computed (for a saturated run, the force that saturated).
    peak_force_actuator : int
        Which actuator had it (1-based).
    drift : float
        The largest relative change of a parameter estimate over the run,
        abs(theta_hat_j(end) - theta_hat_j(0)) / Theta_j over the parameters with Theta_j > 0
        (as benchmarks/soak.py); base parameters under the base-parameter law.
    drift_parameter : str
        The parameter of `drift`.
    effort_unit : str, optional
        The unit of `peak_force`: "N", "N m" or "N or N m".

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import run_metrics
    >>> m = run_metrics(simulate(duration=0.2))
    >>> m.coordinates, m.units, m.window
    (('z', 'alpha', 'beta'), ('mm', 'mrad', 'mrad'), (0.1, 0.2))
    """

    variant: str
    noise: float
    status: str
    stop_time: float
    stop_reason: str
    window: tuple[float, float]
    coordinates: tuple[str, ...]
    units: tuple[str, ...]
    rms: tuple[float, ...]
    peak: tuple[float, ...]
    convergence_time: float
    peak_force: float
    peak_force_actuator: int
    drift: float
    drift_parameter: str
    #: The unit of peak_force: "N", "N m" (rotary actuators) or "N or N m" (both)
    effort_unit: str = "N"

    @property
    def ok(self) -> bool:
        """True if the run completed."""
        return self.status == "PRM_OK"

    @property
    def label(self) -> str:
        """The controller's name in the paper (AS-SMC, ...)."""
        return LABELS[self.variant]


def steady_window(duration: float) -> tuple[float, float]:
    """The steady window of a run of this length: its last half, at most its last
    `LAST_WINDOW` s.

    Parameters
    ----------
    duration : float
        The run's length (s).

    Returns
    -------
    tuple of (float, float)
        [start, end) in s.

    Examples
    --------
    >>> from prm_sync.report import steady_window
    >>> steady_window(8.0), steady_window(0.5), steady_window(20.0)
    ((4.0, 8.0), (0.25, 0.5), (16.0, 20.0))
    """
    return (duration - min(LAST_WINDOW, duration / 2.0), duration)


def run_metrics(r: SimulationResult, duration: float | None = None) -> RunMetrics:
    """The metrics of a run that mean the same for any robot (`RunMetrics`).

    Parameters
    ----------
    r : SimulationResult
        A run.
    duration : float, optional
        The length the run was asked for (s); default its settings' duration (or, for a
        result without settings, the time it reached).

    Returns
    -------
    RunMetrics

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import simulate
    >>> from prm_sync.report import run_metrics
    >>> r = simulate(duration=0.2)
    >>> m = run_metrics(r)
    >>> keep = r.t >= 0.1 - 1e-12
    >>> bool(np.isclose(m.rms[0], np.sqrt(np.mean((r.X_d - r.X)[keep, 0] ** 2)) * 1e3))
    True
    """
    from .errors import Status

    T = float(r.settings.get("duration", r.stop_time) if duration is None else duration)
    start, end = steady_window(T)
    n_x = len(r.task_coordinates)
    e = r.tracking_error * 1e3 if r.t.size else np.zeros((0, n_x))
    keep = r.t >= start - 1e-12
    completed = r.ok or (r.status != Status.ERR_INTERRUPTED and r.stop_time >= end - 1e-12)
    if completed and keep.any():
        rms, peak = _column_stats(e[keep])
        over = np.abs(e) > CONVERGENCE_FACTOR * np.asarray(peak)
        last = [int(np.flatnonzero(over[:, j])[-1]) if over[:, j].any() else -1
                for j in range(n_x)]
        k = max(last)
        conv = 0.0 if k < 0 else float(r.t[min(k + 1, r.t.size - 1)])
    else:
        rms = peak = [math.nan] * n_x
        conv = math.nan
    forces = np.abs(np.concatenate([r.series["tau_a"], np.atleast_2d(r.stop_tau_a)]))
    finite = np.where(np.isfinite(forces), forces, 0.0)
    j_force = int(np.unravel_index(int(np.argmax(finite)), finite.shape)[1]) if finite.size \
        else 0
    peak_force = float(finite.max()) if finite.size else math.nan
    if r.parameters == "base":
        est, true, names = r.beta_hat, r.base_parameters(r.theta), r.base_names
    else:
        est, true, names = r.series["theta_hat"], np.asarray(r.theta), r.theta_names
    drift, drift_name = math.nan, ""
    if est.shape[0] and np.any(true > 0):
        change = np.abs(est[-1] - est[0])
        rel = np.where(true > 0, change / np.where(true > 0, true, 1.0), -1.0)
        j = int(np.argmax(rel))
        drift, drift_name = float(rel[j]), str(names[j])
    return RunMetrics(
        variant=r.variant, noise=float(r.noise), status=r.status_name,
        stop_time=float(r.stop_time), stop_reason=r.reason, window=(start, end),
        coordinates=tuple(r.task_coordinates), units=milli_units(tuple(r.coordinate_units)),
        rms=tuple(rms), peak=tuple(peak), convergence_time=conv, peak_force=peak_force,
        peak_force_actuator=j_force + 1, drift=drift, drift_parameter=drift_name,
        effort_unit=_units.common(r.effort_units))


def format_run_metrics(ms: list[RunMetrics], names: list[str] | None = None) -> str:
    """Runs' `RunMetrics` as a table: a row per run, RMS and peak per coordinate, convergence
    time, peak force, drift; then the runs that stopped early, with their reasons.

    Parameters
    ----------
    ms : list of RunMetrics
        The runs' metrics (of one robot).
    names : list of str, optional
        A name per row (default: the controller and the noise).

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import format_run_metrics, run_metrics
    >>> text = format_run_metrics([run_metrics(simulate(duration=0.2))])
    >>> text.splitlines()[0][:40]
    'Tracking error over the steady window [0'
    """
    if not ms:
        return "(no runs)"
    names = names or [f"{m.label}, noise {m.noise:g}" for m in ms]
    width = max(24, *(len(n) + 2 for n in names))
    first = ms[0]
    lo, hi = first.window
    head = [f"Tracking error over the steady window [{lo:g}, {hi:g}) s (RMS / peak per "
            f"coordinate), convergence time (s: from when every coordinate's error stays "
            f"within {CONVERGENCE_FACTOR:g} x its steady peak), peak actuator force "
            f"({first.effort_unit}), "
            "parameter drift (largest relative change of an estimate over the run):"]
    cols = [f"{c} ({u})" for c, u in zip(first.coordinates, first.units)]
    head.append(f"   {'run':<{width}}" + "".join(f"{c:>20}" for c in cols)
                + f"{'converged':>11}{'peak force':>12}{'drift':>9}  parameter")
    rows = []
    for name, m in zip(names, ms):
        if not math.isnan(m.rms[0]):
            cells = "".join(f"{f'{a:.4g} / {b:.3g}':>20}" for a, b in zip(m.rms, m.peak))
            conv = f"{m.convergence_time:>11.3g}"
        else:
            what = f"stopped at {m.stop_time:.4g} s ({m.status})"
            cells = f"{what:>{20 * len(m.rms)}}"
            conv = f"{'-':>11}"
        rows.append(f"   {name:<{width}}{cells}{conv}{m.peak_force:>12.4g}{m.drift:>9.3g}"
                    f"  {m.drift_parameter}")
    stops = [f"   {name}: {m.stop_reason}" for name, m in zip(names, ms) if not m.ok]
    tail = (["Runs that stopped early (a result of the run, with its reason):", *stops]
            if stops else [])
    return "\n".join(head + rows + tail)


#: The windows in which each claim is judged: (label, start, end) in s, end excluded; the
#: last is the whole run. The first 0.5 s are the transient from the initial error.
CLAIM_WINDOWS = (("[0, 0.5) s", 0.0, 0.5), ("[0.5, 2) s", 0.5, 2.0), ("[2, 4) s", 2.0, 4.0),
                 ("[4, 8) s", 4.0, 8.0), ("whole run", 0.0, math.inf))
#: The paper's robust gain rho (Table 2), against which claim 4 sets the noise.
RHO_PAPER = 10.0
#: Claim 4: degraded means an RMS error above rho at least this many times the largest below.
DEGRADED_FACTOR = 2.0
SHORT = {"smc": "SMC", "high_gain": "HG", "high_frequency": "HF"}


@dataclass(frozen=True)
class Claim:
    number: int
    text: str        # the paper's claim
    measure: str     # the number compared, with its unit
    criterion: str   # when it holds
    needs_noise_runs: bool = False


CLAIMS = (
    Claim(1, "AS-SMC and AS-High-Frequency track better than AS-High-Gain, especially e_1",
          "RMS e_z = z_d - z (mm)", "SMC < HG and HF < HG"),
    Claim(2, "AS-High-Gain has the larger synchronization error eps_2",
          "RMS eps_2 (1e-3, m and rad mixed)", "HG > SMC and HG > HF"),
    Claim(3, "AS-High-Frequency has the smallest force errors",
          "RMS tau_a - tau_a,d over the actuators (N)", "HF < SMC and HF < HG"),
    Claim(4, "Robustness degrades when the noise exceeds rho = 10",
          "RMS e_z of AS-High-Frequency (mm) per noise amplitude",
          f"RMS at every noise > {RHO_PAPER:g} at least {DEGRADED_FACTOR:g} x the largest "
          f"RMS at noise <= {RHO_PAPER:g}", needs_noise_runs=True),
)


@dataclass(frozen=True)
class Verdict:
    """One claim in one window: the numbers compared and whether it holds.

    Parameters
    ----------
    claim : int
        The claim, 1-4 (`CLAIMS`).
    window : str
        The window's label (`CLAIM_WINDOWS`).
    values : dict of str to float
        The numbers compared ("SMC", "HG", "HF", or "noise N" for claim 4); inf for a run
        that stopped before the window's end.
    holds : bool or None
        The verdict; None: not decidable (no samples in the window, a run missing, or two
        runs of one comparison stopped early).

    Examples
    --------
    >>> from prm_sync.report import Verdict
    >>> Verdict(1, "whole run", {"SMC": 1.0, "HG": 2.0, "HF": 1.5}, True).word
    'holds'
    """

    claim: int
    window: str
    values: dict[str, float]
    holds: bool | None

    @property
    def word(self) -> str:
        """"holds", "fails" or "n/a".
        """
        return {True: "holds", False: "fails", None: "n/a"}[self.holds]


def _window(r: SimulationResult, start: float, end: float) -> np.ndarray:
    return (r.t >= start - 1e-12) & (r.t < end - 1e-12)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


#: Per claim 1-3: the number compared for one run in one window (mask of its samples).
_MEASURES: dict[int, Callable[[SimulationResult, np.ndarray], float]] = {
    1: lambda r, m: _rms(r.tracking_error[m, 0]) * 1e3,
    2: lambda r, m: _rms(r.sync_error[m, 1]) * 1e3,
    3: lambda r, m: _rms(r.force_error[m]),
}


def _measure(r: SimulationResult, start: float, end: float,
             f: Callable[[SimulationResult, np.ndarray], float]) -> float:
    """f of the run's samples in [start, end). A run that stopped early (saturated, left the
    workspace, diverged) before the window's end did not get through it: inf. A window after
    the end of a completed run, or a run interrupted before it: NaN (not decidable)."""
    from .errors import Status

    if not r.ok and r.stop_time < end - 1e-12:
        return math.nan if r.status == Status.ERR_INTERRUPTED else math.inf
    return f(r, _window(r, start, end))


def _decide(claim: int, v: dict[str, float]) -> bool | None:
    """The criterion on the numbers; None if one is missing (NaN) or if more than one run
    stopped early (inf), which leaves the comparison open."""
    if not v or any(math.isnan(x) for x in v.values()) or sum(
            math.isinf(x) for x in v.values()) > 1:
        return None
    if claim == 1:
        return v["SMC"] < v["HG"] and v["HF"] < v["HG"]
    if claim == 2:
        return v["HG"] > v["SMC"] and v["HG"] > v["HF"]
    if claim == 3:
        return v["HF"] < v["SMC"] and v["HF"] < v["HG"]
    big = [x for k, x in v.items() if float(k.split()[-1]) > RHO_PAPER]
    small = [x for k, x in v.items() if float(k.split()[-1]) <= RHO_PAPER]
    if not big or not small or math.isinf(max(small)):
        return None
    return min(big) >= DEGRADED_FACTOR * max(small)


def judge_claims(results: dict[str, SimulationResult],
                 noise_runs: dict[float, SimulationResult] | None = None,
                 windows: tuple[tuple[str, float, float], ...] = CLAIM_WINDOWS
                 ) -> list[Verdict]:
    """Each of the paper's four claims in each window: the numbers and the verdict.

    A run that stopped early counts as an infinite error in the windows it did not get
    through (a saturated AS-High-Gain run tracks worse than a completed AS-SMC run). A claim
    whose runs are missing, a window without samples, or two runs stopped early in one
    comparison, is not decidable (holds None).

    Parameters
    ----------
    results : dict of str to SimulationResult
        One run per controller: "smc", "high_gain", "high_frequency".
    noise_runs : dict of float to SimulationResult, optional
        AS-High-Frequency runs by noise amplitude (claim 4).
    windows : tuple of (str, float, float), optional
        (label, start, end) in s, end excluded (default `CLAIM_WINDOWS`).

    Returns
    -------
    list of Verdict
        Per claim, per window.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync import report
    >>> runs = {v: simulate(variant=v, duration=0.6) for v in ("smc", "high_gain",
    ...                                                      "high_frequency")}
    >>> verdicts = report.judge_claims(runs)
    >>> len(verdicts), verdicts[-1].claim, verdicts[-1].holds     # claim 4 needs noise runs
    (20, 4, None)
    """
    out = []
    for claim in CLAIMS:
        for label, start, end in windows:
            values: dict[str, float] = {}
            if claim.needs_noise_runs:
                for n, r in sorted((noise_runs or {}).items()):
                    values[f"noise {n:g}"] = _measure(r, start, end, _MEASURES[1])
            elif all(v in results for v in SHORT):
                for v, short in SHORT.items():
                    values[short] = _measure(results[v], start, end, _MEASURES[claim.number])
            out.append(Verdict(claim.number, label, values, _decide(claim.number, values)))
    return out


def format_claims(verdicts: list[Verdict]) -> str:
    """The verdicts as one table per claim: a row per window, with the claim's criterion.

    Parameters
    ----------
    verdicts : list of Verdict
        Of `judge_claims`.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync import report
    >>> runs = {v: simulate(variant=v, duration=0.6) for v in ("smc", "high_gain",
    ...                                                      "high_frequency")}
    >>> report.format_claims(report.judge_claims(runs)).splitlines()[1].strip()[:8]
    'measure:'
    """
    lines = []
    for claim in CLAIMS:
        rows = [v for v in verdicts if v.claim == claim.number]
        if not rows:
            continue
        lines.append(f"{claim.number}. {claim.text}")
        lines.append(f"   measure: {claim.measure}; holds if {claim.criterion}")
        keys = list(rows[0].values)
        if not keys:
            lines.append("   (not decidable: the runs it compares are missing)")
            continue
        lines.append(f"   {'window':<12}" + "".join(f"{k:>12}" for k in keys) + "   verdict")
        for v in rows:
            lines.append(f"   {v.window:<12}" + "".join(f"{v.values[k]:>12.4g}" for k in keys)
                         + f"   {v.word}")
    return "\n".join(lines)


def check_claims(results: dict[str, SimulationResult],
                 noise_runs: dict[float, SimulationResult] | None = None) -> list[str]:
    """The paper's claims, each judged per window (`format_claims` of `judge_claims`).

    Parameters
    ----------
    results : dict of str to SimulationResult
        One run per controller: "smc", "high_gain", "high_frequency".
    noise_runs : dict of float to SimulationResult, optional
        AS-High-Frequency runs by noise amplitude (claim 4).

    Returns
    -------
    list of str
        The lines of `format_claims`: per claim its text, measure and criterion, then one
        row per window (`CLAIM_WINDOWS`) with the numbers and the verdict.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.report import check_claims
    >>> runs = {v: simulate(variant=v, duration=0.2) for v in ("smc", "high_gain",
    ...                                                      "high_frequency")}
    >>> [line.split(" ")[0] for line in check_claims(runs) if line[0].isdigit()]
    ['1.', '2.', '3.', '4.']
    """
    return format_claims(judge_claims(results, noise_runs)).splitlines()


__all__ = ["metrics", "metric_values", "format_table", "write_csv", "check_claims",
           "judge_claims", "estimates_table", "format_estimates",
           "format_claims", "CLAIMS", "CLAIM_WINDOWS", "Verdict", "LABELS", "PAPER_ROBOT",
           "is_paper_robot", "milli_units", "RunMetrics", "run_metrics", "steady_window",
           "format_run_metrics", "CONVERGENCE_FACTOR"]


def _random_states(model: Model, rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """n random poses the model accepts: for the built-in robot the box z in [0.65, 0.85] m,
    abs(alpha), abs(beta) <= 0.25 rad; for a robot of a description its workspace box, poses
    outside a stroke (or otherwise refused) redrawn."""
    box = model.workspace
    if box is None:
        return np.column_stack([rng.uniform(0.65, 0.85, n), rng.uniform(-0.25, 0.25, (n, 2))])
    lo, hi = box
    kept: list[NDArray[np.float64]] = []
    for _ in range(100):
        for x in rng.uniform(lo, hi, (4 * n, model.n_x)):
            try:
                model.inverse_kinematics(x)
            except ModelError:
                continue
            kept.append(x)
            if len(kept) == n:
                return np.array(kept)
    raise ModelError(f"{model}: fewer than {n} of 400 x {n} random poses of the workspace box "
                     "are valid (strokes, conditioning)")


def compare_adaptation(model: Model, variants: tuple[str, ...] = ("smc", "high_gain",
                                                                 "high_frequency"),
                       trajectory: dict[str, Any] | Trajectory | str | Path | None = None,
                       noise: float | None = None, n_states: int = 60) -> str:
    """The standard-parameter law against the base-parameter law: tracking and convergence.

    Convergence is measured on what is identifiable: norm(Y_b (beta_hat - beta)) over
    norm(Y_b beta) with Y_b stacked at random workspace states, and the median relative error
    of beta_hat.

    Parameters
    ----------
    model : Model
        The model.
    variants : tuple of str, optional
        The controllers to compare.
    trajectory : dict, Trajectory, str or Path, optional
        The desired motion (as for `prm_sync.simulate`).
    noise : float, optional
        The disturbance amplitude.
    n_states : int, optional
        Random states at which Y_b is stacked.

    Returns
    -------
    str
        The table ``prm-sync adaptation`` prints: two header lines, one line per controller
        and law.

    Examples
    --------
    Each line is an 8-s run (about 0.3 s):

    >>> from prm_sync import Model
    >>> from prm_sync.report import compare_adaptation
    >>> table = compare_adaptation(Model(), variants=("smc",))
    >>> len(table.splitlines())
    4
    """
    import time

    from .simulation import simulate

    rng = np.random.default_rng(0)
    X = _random_states(model, rng, n_states)
    Yb = model.base_regressor(X, *(rng.normal(size=(n_states, model.n_x)) for _ in range(3)))
    Yb = Yb.reshape(-1, Yb.shape[-1])
    beta = model.base_parameters()
    (c0, c1), (u0, u1) = model.task_coordinates[:2], model.coordinate_units[:2]
    milli = {"m": "mm", "rad": "mrad"}  # the table's errors are in thousandths
    h0, h1 = f"RMS e_{c0} last 4 s", f"RMS e_{c1}"
    m0, m1 = (f"({milli.get(u, u + '/1000')})" for u in (u0, u1))
    lines = [f"{'controller':<20}{'law':<10}{h0:>18}{h1:>13}"
             f"{'ident. error':>16}{'median |beta err|':>19}{'run (s)':>9}",
             f"{'':<20}{'':<10}{m0:>18}{m1:>13}{'start -> end':>16}"
             f"{'(relative)':>19}"]
    # progress on stderr under the command line (`prm_sync.reporting`), silent in a library
    progress = reporting.Progress("adaptation", 2 * len(variants), interval=0.0,
                                  logger=logging.getLogger(__name__))
    for k, (v, law) in enumerate((v, law) for v in variants for law in ("standard", "base")):
        progress.update(k, f"[{k + 1}/{2 * len(variants)}] simulating {LABELS[v]}, {law} law "
                        "...", force=True)
        start = time.perf_counter()
        r = simulate(model, variant=v, parameters=law, trajectory=trajectory, noise=noise)
        elapsed = time.perf_counter() - start
        last = r.t >= r.t[-1] - LAST_WINDOW
        rms = np.sqrt(np.mean(r.e[last] ** 2, axis=0)) * 1e3
        err = [np.linalg.norm(Yb @ (b - beta)) / np.linalg.norm(Yb @ beta)
               for b in (r.beta_hat[0], r.beta_hat[-1])]
        rel = np.median(np.abs(r.beta_hat[-1] - beta) / np.abs(beta))
        lines.append(f"{r.label:<20}{law:<10}{rms[0]:>18.4g}{rms[1]:>13.4g}"
                     f"{err[0]:>8.3f} -> {err[1]:.4f}{rel:>15.3f}{elapsed:>9.3f}"
                     + ("" if r.ok else f"  {r.reason}"))
    progress.finish()
    return "\n".join(lines)
