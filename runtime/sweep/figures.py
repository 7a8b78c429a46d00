"""Figures of a sweep table: per swept setting, the metrics against it, per controller.

Built as matplotlib.figure.Figure objects (no pyplot, no backend chosen): `sweep_figures`
draws them, `save_figures` writes them as png, pdf or svg, `draw_figures` does both.
"""

from __future__ import annotations

import json
import math
from array import array
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from prm_sync.config import VARIANTS

from .errors import SpecError
from .settings import ACTUATOR, ACTUATOR_SETTING, SETTINGS, Setting
from .table import open_table
from .tableformat import Layout, layout_of, short

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DEFAULT_FIGURE_METRICS = ("e_z_rms_last4s", "e_alpha_rms_last4s", "eps_2_rms_last4s",
                          "force_error_1_rms_last4s")
FORMATS = ("png", "pdf", "svg")


def default_metrics(layout: Layout) -> tuple[str, ...]:
    """The metrics drawn by default for a table's robot: the RMS tracking error of its first
    two coordinates, eps_2 and the first actuator's force error, over the last 4 s
    (`DEFAULT_FIGURE_METRICS` for the built-in 2RPU-2SPR).

    Parameters
    ----------
    layout : prm_sync.sweep.tableformat.Layout
        The table's columns (``table.layout``).

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from prm_sync.sweep.figures import DEFAULT_FIGURE_METRICS, default_metrics
    >>> from prm_sync.sweep.tableformat import BUILTIN, layout_for
    >>> default_metrics(BUILTIN) == DEFAULT_FIGURE_METRICS
    True
    >>> default_metrics(layout_for(("x", "y", "yaw"), ("m", "m", "rad"), 6))[:2]
    ('e_x_rms_last4s', 'e_y_rms_last4s')
    """
    errors = [k for k in layout.metrics if k.startswith("e_") and not k.startswith("e_star_")
              and k.endswith("_rms_last4s")]
    return tuple(k for k in (*errors[:2], "eps_2_rms_last4s", "force_error_1_rms_last4s")
                 if k in layout.metrics)


def _setting(layout: Layout, key: str) -> Setting:
    """A setting column's kind and axis label (a per-parameter scale's too)."""
    if key in SETTINGS:
        return SETTINGS[key]
    if key == ACTUATOR_SETTING:
        return ACTUATOR
    return Setting("number", f"plant {key.removesuffix('_scale')} / nominal")


def _float(v: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def short_cell(v: str) -> str:
    """A table cell, shortened for tick labels and legends.

    Parameters
    ----------
    v : str
        A cell as read from the CSV.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.sweep.figures import short_cell
    >>> short_cell("0.123456"), short_cell("[1.0, 2.0]"), short_cell("smc")
    ('0.1235', '[1,2]', 'smc')
    """
    if v.startswith("["):
        return short(json.loads(v))
    f = _float(v)
    return f"{f:.4g}" if math.isfinite(f) else v


#: A numeric setting with more distinct values than this (a random draw) is drawn as a
#: scatter of the runs.
SCATTER_FROM = 15
#: Lines per controller before the other settings' combinations are pooled into one.
_STYLES = ("-", "--", ":", "-.")


def sweep_figures(table: str | Path,
                  metrics: Iterable[str] | None = None) -> dict[str, Figure]:
    """One figure per swept setting, by name ("sweep_<setting>"): the metrics against it, per
    controller, with the spread.

    The line is the median over the seeds (and over the other settings when they are pooled)
    of the completed runs, the band their minimum to maximum; runs that stopped early are
    left out and counted in the legend. A setting with many distinct values (a random draw)
    is drawn as a scatter of the runs.

    The table (CSV or SQLite) is streamed, twice: once for the run ids and the settings that
    vary (_scan), once to aggregate the metrics per line and x value (_aggregate). No row is
    kept: the memory is that of 8-byte numbers, a few per row (its run id, seed and for each
    swept setting its plotted metrics), whatever the number of rows.

    Parameters
    ----------
    table : str or Path
        A sweep table.
    metrics : iterable of str, optional
        Metric columns to plot (of the table's robot: `METRICS` for the 2RPU-2SPR), one row
        of panels each; default `default_metrics` of the table.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        "sweep_<setting>" -> its figure.

    Raises
    ------
    SpecError
        If a metric is not a column, the table has no rows, is of another version, has two
        different rows for a run (`prm_sync.sweep.table.resolve_duplicates`), or varies no
        setting besides the controller; a `prm_sync.sweep.table.TableError` for a damaged
        table.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import parse_spec, run_sweep, sweep_figures
    >>> spec = parse_spec({"fixed": {"duration": 0.05}, "grid": {"noise": [0.0, 5.0]}})
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> _ = run_sweep(spec, table, workers=0, log=None)
    >>> list(sweep_figures(table, ["e_z_rms_all"]))
    ['sweep_noise']
    """
    path = Path(table)
    if not path.exists() or path.stat().st_size == 0:
        raise SpecError(f"{table}: no rows to plot")
    with open_table(path, write=False) as t:
        header = t.header()
        if header is None:
            raise SpecError(f"{table}: no rows to plot")
        layout = layout_of(header)
        if layout is None:
            raise SpecError(f"{table}: not a sweep table of this version (its columns differ)")
        metrics = list(metrics) if metrics is not None else list(default_metrics(layout))
        for m in metrics:
            if m not in layout.metrics:
                raise SpecError(f"--metric {m!r}: not a column of the sweep table {table}; "
                                f"expected one of {', '.join(layout.metrics)}")
        keep, seen = _scan(t, table, layout)
        decisions = _decide(seen)
        while True:  # once, unless superseded rows had settings their last rows do not have
            agg = _aggregate(t, keep, decisions, metrics, layout)
            if _decide(agg.distinct) == decisions:
                break
            decisions = _decide(agg.distinct)
    swept = list(decisions)
    if not swept:
        raise SpecError(f"{table}: no setting besides the controller and the seed varies "
                        "across the rows: nothing to plot against")
    return {f"sweep_{key}": _setting_figure(agg, key, swept, metrics, layout)
            for key in swept}


class _Distinct:
    """The distinct cells of one setting: all of a choice or vector; of a number at most
    SCATTER_FROM + 1, then (`many`) only the smallest and largest value."""

    def __init__(self, numeric: bool) -> None:
        self.numeric, self.many = numeric, False
        self.cells: set[str] = set()
        self.low = self.high = math.nan

    def add(self, v: str) -> None:
        if not self.many:
            self.cells.add(v)
            if self.numeric and len(self.cells) > SCATTER_FROM:
                self.many = True
                floats = [_float(c) for c in self.cells]
                self.low, self.high = min(floats), max(floats)
                self.cells = set()
        else:
            f = _float(v)
            self.low, self.high = min(self.low, f), max(self.high, f)

    @property
    def varies(self) -> bool:
        return self.many or len(self.cells) > 1


def _distinct(layout: Layout) -> dict[str, _Distinct]:
    return {k: _Distinct(layout.kind(k) == "number") for k in layout.settings}


def _decide(distinct: dict[str, _Distinct]) -> dict[str, bool]:
    """The swept settings (all but the controller that vary), each with whether it is drawn
    as a scatter."""
    return {k: d.many for k, d in distinct.items() if k != "variant" and d.varies}


def _scan(t: Any, table: str | Path, layout: Layout) -> tuple[np.ndarray, dict[str, _Distinct]]:
    """First pass: which rows count (the table's `selection`: the one policy for a run id
    present twice, `prm_sync.sweep.table.resolve_duplicates`) and the settings' values."""
    distinct = _distinct(layout)
    trackers = list(distinct.items())

    def track(r: dict[str, str]) -> None:
        for k, d in trackers:
            d.add(r[k])

    selected = t.selection(layout.settings, track)
    if not len(selected):
        raise SpecError(f"{table}: no rows to plot")
    return selected.keep, distinct


class _Line:
    """What one line (or scatter) of a figure needs: its runs counted, the x values where
    runs stopped early, and the finite metrics of the completed runs per x value (a scatter:
    every completed run's x and metrics, in table order)."""

    def __init__(self, n_metrics: int) -> None:
        self.n = self.failed = 0
        self.n_metrics = n_metrics
        self.stopped: set[Any] = set()
        self.cells: dict[str, list[array[float]]] = {}   # x cell -> finite values per metric
        self.x = array("d")                        # scatter
        self.ys = [array("d") for _ in range(n_metrics)]

    def merge(self, other: _Line) -> None:
        self.n += other.n
        self.failed += other.failed
        self.stopped |= other.stopped
        for v, arrays in other.cells.items():
            mine = self.cells.setdefault(v, [array("d") for _ in range(self.n_metrics)])
            for a, b in zip(mine, arrays):
                a.extend(b)


class _Lines:
    """The lines of one controller in the figure of one setting: one per combination of the
    other swept settings, or one (pooled) when they have more than the line styles."""

    def __init__(self, n_metrics: int) -> None:
        self.n_metrics = n_metrics
        self.by_combo: dict[tuple[Any, ...], _Line] = {}
        self.pooled: _Line | None = None

    def line(self, combo: tuple[Any, ...]) -> _Line:
        if self.pooled is not None:
            return self.pooled
        line = self.by_combo.get(combo)
        if line is None:
            if len(self.by_combo) == len(_STYLES):  # one combination more: pool them all
                self.pooled = _Line(self.n_metrics)
                for other in self.by_combo.values():
                    self.pooled.merge(other)
                self.by_combo = {}
                return self.pooled
            line = self.by_combo[combo] = _Line(self.n_metrics)
        return line

    def groups(self) -> list[tuple[tuple[Any, ...], _Line]]:
        if self.pooled is not None:
            return [((), self.pooled)]
        return sorted(self.by_combo.items())


class _Aggregate:
    def __init__(self, layout: Layout) -> None:
        self.distinct = _distinct(layout)
        self.lines: dict[str, dict[str, _Lines]] = {}  # setting -> variant -> lines
        self.seeds = array("Q")
        self.other_seeds: set[str] = set()  # seeds that are not 64-bit unsigned integers

    def n_seeds(self) -> int:
        return np.unique(np.frombuffer(self.seeds, dtype=np.uint64)).size + len(
            self.other_seeds)


def _aggregate(t: Any, keep: np.ndarray, decisions: dict[str, bool],
               metrics: list[str], layout: Layout) -> _Aggregate:
    """Second pass: the rows that count, into the lines of every figure."""
    agg = _Aggregate(layout)
    swept = list(decisions)
    plan = [(key, decisions[key], [k for k in swept if k != key], agg.lines.setdefault(key, {}))
            for key in swept]
    trackers = list(agg.distinct.items())
    n_metrics = len(metrics)
    columns = ["status", "seed", *layout.settings, *dict.fromkeys(metrics)]
    for i, r in enumerate(t.iter_rows(columns)):
        if i >= keep.size:
            break  # rows appended since the first pass are not part of this drawing
        if not keep[i]:
            continue
        for k, d in trackers:
            d.add(r[k])
        try:
            agg.seeds.append(int(r["seed"]))
        except (ValueError, OverflowError):
            agg.other_seeds.add(r["seed"])
        good = r["status"] == "completed"
        ys = [_float(r[m]) for m in metrics] if good else []
        variant = r["variant"]
        for key, scatter, others, by_variant in plan:
            lines = by_variant.get(variant)
            if lines is None:
                lines = by_variant[variant] = _Lines(n_metrics)
            v = r[key]
            line = lines.line(()) if scatter else lines.line(tuple(r[k] for k in others))
            line.n += 1
            if not good:
                line.failed += 1
                line.stopped.add(_float(v) if scatter else v)
            elif scatter:
                line.x.append(_float(v))
                for a, y in zip(line.ys, ys):
                    a.append(y)
            else:
                cell = line.cells.get(v)
                if cell is None:
                    cell = line.cells[v] = [array("d") for _ in range(n_metrics)]
                for a, y in zip(cell, ys):
                    if math.isfinite(y):
                        a.append(y)
    return agg


def save_figures(figures: Mapping[str, Figure], out_dir: str | Path,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write each figure as ``out_dir/<name>.<format>`` for every format.

    Parameters
    ----------
    figures : mapping of str to Figure
        Name -> figure (e.g. from `sweep_figures`).
    out_dir : str or Path
        The folder (created if missing).
    formats : sequence of str, optional
        Some of png, pdf, svg.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ValueError
        For an unknown format (before anything is written).

    Examples
    --------
    >>> import tempfile
    >>> from matplotlib.figure import Figure
    >>> from prm_sync.sweep import save_figures
    >>> [p.name for p in save_figures({"empty": Figure()}, tempfile.mkdtemp(), ["svg"])]
    ['empty.svg']
    """
    from .. import fileio
    from ..figures import DPI

    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"figure format {fmt!r}: expected one of {', '.join(FORMATS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures.items():
        for fmt in formats:
            path = out_dir / f"{name}.{fmt}"
            with fileio.atomic_path(path) as tmp:  # a failed save leaves the earlier file
                fig.savefig(tmp, format=fmt, dpi=DPI)
            paths.append(path)
    return paths


def draw_figures(table: str | Path, out_dir: str | Path,
                 metrics: Iterable[str] | None = None,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """Draw the figures of a table (`sweep_figures`) and save them (`save_figures`).

    Parameters
    ----------
    table : str or Path
        A sweep table.
    out_dir : str or Path
        The folder for the files.
    metrics : iterable of str, optional
        Metric columns to plot (default: `default_metrics` of the table).
    formats : sequence of str, optional
        Some of png, pdf, svg.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    SpecError, ValueError
        As `sweep_figures` and `save_figures`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import draw_figures, parse_spec, run_sweep
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> spec = parse_spec({"fixed": {"duration": 0.05}, "grid": {"rho": [5.0, 10.0]}})
    >>> _ = run_sweep(spec, tmp / "sweep.csv", workers=0, log=None)
    >>> [p.name for p in draw_figures(tmp / "sweep.csv", tmp, formats=["svg"])]
    ['sweep_rho.svg']
    """
    return save_figures(sweep_figures(table, metrics), out_dir, formats)


def _setting_figure(agg: _Aggregate, key: str, swept: list[str], metrics: list[str],
                    layout: Layout) -> Figure:
    from matplotlib.figure import Figure

    from ..figures import COLORS
    from ..results import LABELS

    setting = _setting(layout, key)
    numeric = setting.kind == "number"
    distinct = agg.distinct[key]
    scatter = distinct.many
    values = sorted(distinct.cells, key=(_float if numeric else str))
    xpos = {v: (_float(v) if numeric else i) for i, v in enumerate(values)}
    others = [k for k in swept if k != key]
    n_seeds = agg.n_seeds()
    ncols = 2 if len(metrics) > 1 else 1
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(6.2 * ncols, 3.8 * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    pooled = False
    by_variant = agg.lines[key]
    for variant in [v for v in VARIANTS if v in by_variant]:
        lines = by_variant[variant]
        pooled = pooled or (lines.pooled is not None and not scatter)
        for g, (combo, line) in enumerate(lines.groups()):
            label = LABELS[variant] + "".join(f", {k}={short_cell(v)}"
                                              for k, v in zip(others, combo))
            if line.failed:
                label += f" ({line.failed} of {line.n} runs stopped early)"
            stopped = sorted(line.stopped if scatter else {xpos[v] for v in line.stopped})
            for j, ax in zip(range(len(metrics)), axes.flat):
                color = COLORS.get(variant, "k")
                if stopped:  # along the top edge: where runs stopped early
                    y = 0.97 - 0.04 * VARIANTS.index(variant) - 0.01 * g
                    ax.plot(stopped, [y] * len(stopped), "x", color=color, ms=7,
                            transform=ax.get_xaxis_transform(), clip_on=False)
                if scatter:
                    ax.plot(np.frombuffer(line.x), np.frombuffer(line.ys[j]), "o",
                            color=color, ms=3, alpha=0.6, label=label)
                    continue
                xs, med, lo, hi = [], [], [], []
                for v in values:
                    cell = line.cells.get(v)
                    found = np.frombuffer(cell[j]) if cell is not None else np.zeros(0)
                    if len(found):
                        xs.append(xpos[v])
                        med.append(float(np.median(found)))
                        lo.append(float(found.min()))
                        hi.append(float(found.max()))
                ax.plot(xs, med, _STYLES[g % len(_STYLES)], marker="o", color=color, ms=4,
                        label=label)
                ax.fill_between(xs, lo, hi, color=color, alpha=0.15, lw=0)
    for ax, metric in zip(axes.flat, metrics):
        ax.set_xlabel(setting.label)
        ax.set_ylabel(layout.metrics[metric])
        ys = [y for line in ax.get_lines() if line.get_transform() is ax.transData
              for y in line.get_ydata() if np.isfinite(y)]
        if ys and min(ys) > 0 and max(ys) / min(ys) > 30:
            ax.set_yscale("log")
        low, high = ((distinct.low, distinct.high) if scatter else
                     (min(map(_float, values)), max(map(_float, values))) if numeric
                     else (math.nan, math.nan))
        if not numeric:
            ax.set_xticks(range(len(values)), [short_cell(v) for v in values])
        elif low > 0 and high > 30 * low:
            ax.set_xscale("log")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    spread = ("each point a run" if scatter else
              f"median and min-max over {n_seeds} seed(s)"
              + (f", pooled over {', '.join(others)}" if pooled else ""))
    fig.suptitle(f"Sweep over {key}: {spread}, of the completed runs; x at the top: runs "
                 "that stopped early (out of workspace, saturated, diverged)", fontsize=10)
    fig.tight_layout()
    return fig
