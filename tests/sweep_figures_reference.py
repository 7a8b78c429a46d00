"""The sweep figures computed in memory: every row of the table read into a list of dicts,
then grouped. This is runtime/sweep/figures.py as it was before it streamed the table
(commit 0134317), kept as the reference that the streaming figures must equal
(tests/test_sweep_figures_stream.py); only the reading of the table is a plain csv.DictReader
here, and a retried run is allowed over a "timeout" row as well as over an "error" row.
"""

from __future__ import annotations

import csv
import math

import numpy as np
from matplotlib.figure import Figure

from prm_sync.config import VARIANTS
from prm_sync.figures import COLORS
from prm_sync.results import LABELS
from prm_sync.sweep.figures import short_cell
from prm_sync.sweep.settings import SETTINGS
from prm_sync.sweep.table import METRICS


def _float(v: str) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def figures_in_memory(csv_path, metrics) -> dict[str, Figure]:
    """The figures of a CSV sweep table, all of its rows in memory."""
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    metrics = list(metrics)
    seen: dict[str, dict] = {}
    for r in rows:  # a run id twice: the same row (but elapsed_s), or over an error/timeout row
        before = seen.pop(r["run_id"], None)
        same = before is not None and all(before[k] == r[k] for k in r if k != "elapsed_s")
        if before is not None and not same and before["status"] not in ("error", "timeout"):
            raise ValueError(f"{csv_path}: run {r['run_id']} has two different rows")
        seen[r["run_id"]] = r
    rows = list(seen.values())
    swept = [k for k in SETTINGS if k != "variant" and len({r[k] for r in rows}) > 1]
    if not swept:
        raise ValueError(f"{csv_path}: no setting besides the controller and the seed varies "
                        "across the rows: nothing to plot against")
    return {f"sweep_{key}": _setting_figure(rows, key, swept, metrics) for key in swept}


def _setting_figure(rows: list[dict], key: str, swept: list[str], metrics: list[str]) -> Figure:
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
