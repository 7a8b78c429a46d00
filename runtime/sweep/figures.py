"""Figures of a sweep table: per swept setting, the metrics against it, per controller.

Built as matplotlib.figure.Figure objects (no pyplot, no backend chosen): `sweep_figures`
draws them, `save_figures` writes them as png, pdf or svg, `draw_figures` does both.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from prm_sync.config import VARIANTS

from .settings import SETTINGS
from .spec import SpecError
from .table import COLUMNS, METRICS, RETRIED, latest_rows, open_table, short

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DEFAULT_FIGURE_METRICS = ("e_z_rms_last4s", "e_alpha_rms_last4s", "eps_2_rms_last4s",
                          "force_error_1_rms_last4s")
FORMATS = ("png", "pdf", "svg")


def _float(v: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def short_cell(v: str) -> str:
    """A table cell, shortened for tick labels and legends."""
    if v.startswith("["):
        return short(json.loads(v))
    f = _float(v)
    return f"{f:.4g}" if math.isfinite(f) else v


def sweep_figures(table: str | Path,
                  metrics: Iterable[str] = DEFAULT_FIGURE_METRICS) -> dict[str, Figure]:
    """One figure per swept setting, by name ("sweep_<setting>"): the metrics against it, per
    controller, with the spread.

    The line is the median over the seeds (and over the other settings when they are pooled)
    of the completed runs, the band their minimum to maximum; runs that stopped early are
    left out and counted in the legend. A setting with many distinct values (a random draw)
    is drawn as a scatter of the runs.
    """
    metrics = list(metrics)
    for m in metrics:
        if m not in METRICS:
            raise SpecError(f"--metric {m!r}: not a column of the sweep table; expected one of "
                            f"{', '.join(METRICS)}")
    rows = _read_rows(table, metrics)
    seen: dict[str, dict] = {}
    for r in rows:  # a run id twice: only a retried error row may be superseded
        if r["run_id"] in seen and seen[r["run_id"]]["status"] not in RETRIED:
            raise SpecError(f"{table}: run {r['run_id']} has two result rows (two sweeps wrote "
                            "this table at once?): it cannot be trusted")
        seen[r["run_id"]] = r
    rows = latest_rows(rows)
    swept = [k for k in SETTINGS if k != "variant" and len({r[k] for r in rows}) > 1]
    if not swept:
        raise SpecError(f"{table}: no setting besides the controller and the seed varies "
                        "across the rows: nothing to plot against")
    return {f"sweep_{key}": _setting_figure(rows, key, swept, metrics) for key in swept}


def _read_rows(table: str | Path, metrics: list[str]) -> list[dict]:
    """The table's rows (CSV or SQLite), only the columns the figures use, streamed: repeated
    cells (the settings) are shared, so a big table costs a fraction of its size."""
    path = Path(table)
    if not path.exists() or path.stat().st_size == 0:
        raise SpecError(f"{table}: no rows to plot")
    columns = ["run_id", *SETTINGS, "seed", "status", *dict.fromkeys(metrics)]
    shared = set(SETTINGS) | {"seed", "status"}
    with open_table(path, write=False) as t:
        header = t.header()
        if header is None:
            raise SpecError(f"{table}: no rows to plot")
        if header != list(COLUMNS):
            raise SpecError(f"{table}: not a sweep table of this version (its columns differ)")
        rows = [{k: sys.intern(v) if k in shared else v for k, v in r.items()}
                for r in t.iter_rows(columns)]
    if not rows:
        raise SpecError(f"{table}: no rows to plot")
    return rows


def save_figures(figures: Mapping[str, Figure], out_dir: str | Path,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write each figure as out_dir/<name>.<format> for every format; the paths written."""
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
            fig.savefig(path, format=fmt, dpi=DPI)
            paths.append(path)
    return paths


def draw_figures(table: str | Path, out_dir: str | Path,
                 metrics: Iterable[str] = DEFAULT_FIGURE_METRICS,
                 formats: Sequence[str] = ("png",)) -> list[Path]:
    """Draw the figures of the table (see sweep_figures) and save them into out_dir."""
    return save_figures(sweep_figures(table, metrics), out_dir, formats)


def _setting_figure(rows: list[dict], key: str, swept: list[str], metrics: list[str]) -> Figure:
    from matplotlib.figure import Figure

    from ..figures import COLORS
    from ..results import LABELS

    setting = SETTINGS[key]
    numeric = setting.kind == "number"
    values = sorted({r[key] for r in rows}, key=(_float if numeric else str))
    scatter = numeric and len(values) > 15
    xpos = {v: (_float(v) if numeric else i) for i, v in enumerate(values)}
    others = [k for k in swept if k != key]
    n_seeds = len({r["seed"] for r in rows})
    ncols = 2 if len(metrics) > 1 else 1
    nrows = math.ceil(len(metrics) / ncols)
    fig = Figure(figsize=(6.2 * ncols, 3.8 * nrows))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    pooled = False
    styles = ("-", "--", ":", "-.")
    for variant in [v for v in VARIANTS if any(r["variant"] == v for r in rows)]:
        vrows = [r for r in rows if r["variant"] == variant]
        combos = sorted({tuple(r[k] for k in others) for r in vrows})
        if len(combos) > len(styles) or scatter:
            groups = {(): vrows}
            pooled = pooled or len(combos) > 1
        else:
            groups = {c: [r for r in vrows if tuple(r[k] for k in others) == c] for c in combos}
        for g, (combo, grows) in enumerate(groups.items()):
            failed = sum(r["status"] != "completed" for r in grows)
            label = LABELS[variant] + "".join(f", {k}={short_cell(v)}"
                                              for k, v in zip(others, combo))
            if failed:
                label += f" ({failed} of {len(grows)} runs stopped early)"
            good = [r for r in grows if r["status"] == "completed"]
            stopped = sorted({xpos[r[key]] for r in grows if r["status"] != "completed"})
            for ax, metric in zip(axes.flat, metrics):
                color = COLORS.get(variant, "k")
                if stopped:  # along the top edge: where runs stopped early
                    y = 0.97 - 0.04 * VARIANTS.index(variant) - 0.01 * g
                    ax.plot(stopped, [y] * len(stopped), "x", color=color, ms=7,
                            transform=ax.get_xaxis_transform(), clip_on=False)
                if scatter:
                    ax.plot([xpos[r[key]] for r in good], [_float(r[metric]) for r in good], "o",
                            color=color, ms=3, alpha=0.6, label=label)
                    continue
                xs, med, lo, hi = [], [], [], []
                for v in values:
                    y = [_float(r[metric]) for r in good if r[key] == v]
                    y = [a for a in y if math.isfinite(a)]
                    if y:
                        xs.append(xpos[v])
                        med.append(float(np.median(y)))
                        lo.append(min(y))
                        hi.append(max(y))
                ax.plot(xs, med, styles[g % len(styles)], marker="o", color=color, ms=4,
                        label=label)
                ax.fill_between(xs, lo, hi, color=color, alpha=0.15, lw=0)
    for ax, metric in zip(axes.flat, metrics):
        ax.set_xlabel(setting.label)
        ax.set_ylabel(METRICS[metric])
        ys = [y for line in ax.get_lines() if line.get_transform() is ax.transData
              for y in line.get_ydata() if np.isfinite(y)]
        if ys and min(ys) > 0 and max(ys) / min(ys) > 30:
            ax.set_yscale("log")
        if not numeric:
            ax.set_xticks(range(len(values)), [short_cell(v) for v in values])
        elif all(_float(v) > 0 for v in values) and max(map(_float, values)) > 30 * min(
                map(_float, values)):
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
