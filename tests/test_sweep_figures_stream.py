"""`sweep-figures` streams the table: on many synthesized rows (CSV and SQLite) its figures
equal, artist for artist, those of the in-memory computation (tests/sweep_figures_reference.py,
the implementation that read every row into memory), and its memory does not grow like rows."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from matplotlib.ticker import FixedFormatter
from sweep_figures_reference import figures_in_memory  # noqa: E402

from prm_sync import config, sweep
from prm_sync.sweep.db import SqliteTable
from prm_sync.sweep.settings import defaults
from prm_sync.sweep.table import METRICS, CsvTable

FIGURE_METRICS = ["e_z_rms_last4s", "force_error_1_rms_all"]


def _rows(n: int, rng: np.random.Generator, *, rho_values: int, mass_values: int,
          retried: int = 50) -> list[dict]:
    """n runs: three controllers x noise (4) x Gamma (2 vectors) x mass_scale (mass_values) x
    rho (rho_values distinct draws), the rest seeds; some stopped early, some with NaN
    metrics; `retried` runs first written as an error (or timeout) row, then again."""
    base = defaults(config.load())
    rhos = rng.uniform(1.0, 100.0, rho_values)
    values = rng.lognormal(np.arange(len(METRICS)) % 5, 1.0, (n, len(METRICS))).tolist()
    rows = []
    for i in range(n):
        s = dict(base, variant=sweep.SETTINGS["variant"].options[i % 3],
                 noise=[0.0, 5.0, 10.0, 40.0][(i // 3) % 4],
                 Gamma=[[1.0, 0.01, 0.01, 0.01], [2.0, 0.01, 0.01, 0.01]][(i // 12) % 2],
                 mass_scale=float(1.0 + 0.05 * ((i // 24) % mass_values)),
                 rho=float(rhos[int(rng.integers(rho_values))]))
        status = "completed" if rng.random() > 0.1 else "PRM_ERR_SATURATED"
        row = dict(run_id=f"{i:016x}", **s, seed=int(i // 24 + 1), status=status,
                   status_code=0 if status == "completed" else 9, reason=status,
                   stop_time=8.0)
        row.update(zip(METRICS, values[i]))
        if rng.random() < 0.02:
            row[FIGURE_METRICS[0]] = float("nan")
        row["elapsed_s"] = 0.3
        rows.append(row)
    for i in rng.choice(n, retried, replace=False):  # an error row, superseded later
        first = dict(rows[i], status=["error", "timeout"][i % 2], status_code=-1,
                     reason="x", stop_time="", elapsed_s=0.1,
                     **dict.fromkeys(METRICS, ""))
        rows.insert(int(rng.integers(i + 1)), first)
    return rows


def _write(rows: list[dict], tmp_path, name: str):
    csv_path, db_path = tmp_path / f"{name}.csv", tmp_path / f"{name}.sqlite"
    with CsvTable(csv_path) as t:
        for k in range(0, len(rows), 5000):
            t.write(rows[k:k + 5000])
    with SqliteTable(db_path) as t:
        for k in range(0, len(rows), 5000):
            t.write(rows[k:k + 5000])
    return csv_path, db_path


def _artists(fig) -> dict:
    """Everything the figure shows: per visible axes its lines, bands, scales, ticks, labels."""
    out = {"title": fig._suptitle.get_text(), "axes": []}
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        out["axes"].append(dict(
            lines=[(np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float),
                    line.get_label(), line.get_linestyle(), line.get_marker(),
                    line.get_color(), line.get_transform() is ax.transData)
                   for line in ax.get_lines()],
            bands=[[p.vertices.copy() for p in c.get_paths()] for c in ax.collections],
            scales=(ax.get_xscale(), ax.get_yscale()),
            ticks=[t.get_text() for t in ax.get_xticklabels()]
            if isinstance(ax.xaxis.get_major_formatter(), FixedFormatter) else None,
            labels=(ax.get_xlabel(), ax.get_ylabel()),
            legend=[t.get_text() for t in ax.get_legend().get_texts()]
            if ax.get_legend() else None))
    return out


def _assert_same(a: dict, b: dict, scatter_in_any_order: bool = False) -> None:
    """Equal figures; with scatter_in_any_order, a scatter's points may come in another order
    (SQLite keeps a retried run at the place of its first row, the CSV at its last)."""
    assert a["title"] == b["title"]
    assert len(a["axes"]) == len(b["axes"])
    for x, y in zip(a["axes"], b["axes"]):
        assert (x["scales"], x["ticks"], x["labels"], x["legend"]) == (
            y["scales"], y["ticks"], y["labels"], y["legend"])
        assert len(x["lines"]) == len(y["lines"])
        for la, lb in zip(x["lines"], y["lines"]):
            assert la[2:] == lb[2:]
            xa, ya, xb, yb = la[0], la[1], lb[0], lb[1]
            if scatter_in_any_order and la[3] == "None":
                i, j = np.lexsort((ya, xa)), np.lexsort((yb, xb))
                xa, ya, xb, yb = xa[i], ya[i], xb[j], yb[j]
            np.testing.assert_array_equal(xa, xb)
            np.testing.assert_array_equal(ya, yb)
        assert len(x["bands"]) == len(y["bands"])
        for ba, bb in zip(x["bands"], y["bands"]):
            assert len(ba) == len(bb)
            for va, vb in zip(ba, bb):
                np.testing.assert_array_equal(va, vb)


@pytest.mark.parametrize("case, rho_values, mass_values", [
    ("lines", 2, 1),      # four combinations of the other settings: one line each
    ("pooled", 3, 5),     # more combinations than line styles: pooled into one line
    ("scatter", 500, 3),  # a random rho: a scatter of the runs; the rest pooled
])
def test_streamed_figures_equal_the_in_memory_ones(tmp_path, case, rho_values, mass_values):
    rng = np.random.default_rng(7)
    rows = _rows(4_000, rng, rho_values=rho_values, mass_values=mass_values)
    csv_path, db_path = _write(rows, tmp_path, case)
    reference = figures_in_memory(csv_path, FIGURE_METRICS)
    expected = {"sweep_noise", "sweep_rho", "sweep_Gamma"} | (
        {"sweep_mass_scale"} if mass_values > 1 else set())
    assert set(reference) == expected
    for table in (csv_path, db_path):
        streamed = sweep.sweep_figures(table, FIGURE_METRICS)
        assert list(streamed) == list(reference)
        for name in reference:
            _assert_same(_artists(streamed[name]), _artists(reference[name]),
                         scatter_in_any_order=table == db_path)
    # the case is what it says: scatter, pooled or one line per combination
    title = reference["sweep_rho"]._suptitle.get_text()
    lines = [ln for ln in reference["sweep_noise"].axes[0].get_lines() if ln.get_marker() == "o"]
    if case == "scatter":
        assert "each point a run" in title
    elif case == "pooled":
        assert "pooled over" in title and len(lines) == 3
    else:
        assert "pooled" not in reference["sweep_noise"]._suptitle.get_text()
        assert len(lines) == 3 * 2 * 2  # per controller: Gamma x rho


def test_a_second_row_of_a_run_counts_once_or_is_refused(tmp_path):
    """One policy (prm_sync.sweep.table.resolve_duplicates): the same row twice is one row;
    a second, different result row of a run is refused, naming the run and both lines."""
    rows = _rows(300, np.random.default_rng(1), rho_values=2, mass_values=2, retried=0)
    once, _ = _write(rows, tmp_path, "once")
    twice = [*rows[:200], dict(rows[10], elapsed_s=9.9), *rows[200:]]  # the same run again
    csv_path, db_path = _write(twice, tmp_path, "twice")
    reference = figures_in_memory(once, FIGURE_METRICS)
    streamed = sweep.sweep_figures(csv_path, FIGURE_METRICS)
    assert list(streamed) == list(reference)
    for name in reference:
        _assert_same(_artists(streamed[name]), _artists(reference[name]))
    differing = [*rows[:200], dict(rows[10], e_z_rms_last4s=rows[10]["e_z_rms_last4s"] + 1),
                 *rows[200:]]
    csv_path, db_path = _write(differing, tmp_path, "differing")
    with pytest.raises(ValueError, match=f"run {rows[10]['run_id']} has two different rows"):
        figures_in_memory(csv_path, FIGURE_METRICS)
    with pytest.raises(sweep.TableError, match=f"run {rows[10]['run_id']} has two different "
                       "rows \\(line 12 and line 202\\)"):
        sweep.sweep_figures(csv_path, FIGURE_METRICS)
    # (SQLite keeps one row per run by its primary key: nothing to refuse there)
    assert sweep.sweep_figures(db_path, FIGURE_METRICS).keys() == {
        "sweep_noise", "sweep_rho", "sweep_Gamma", "sweep_mass_scale"}


def _peak(table) -> int:
    tracemalloc.start()
    try:
        sweep.sweep_figures(table, FIGURE_METRICS[:1])
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_does_not_grow_like_the_rows(tmp_path):
    """Peak Python memory of the figures of 500 and 2,500 rows of a CSV table (two swept
    settings, no scatter): the 2,000 rows more cost under 200 bytes each (measured here: 19
    bytes per row; the in-memory reference, which holds every row: 10 kB per row). SQLite
    reads in batches of 10,000 rows: a fixed cost on top."""
    rng = np.random.default_rng(3)
    peaks = []
    for n in (500, 2_500):
        rows = _rows(n, rng, rho_values=1, mass_values=1, retried=0)
        path = tmp_path / f"m{n}.csv"
        with CsvTable(path) as t:
            t.write(rows)
        del rows
        if n == 500:  # imports and caches of the first figures are not the rows' cost
            sweep.sweep_figures(path, FIGURE_METRICS[:1])
        peaks.append(_peak(path))
    per_row = (peaks[1] - peaks[0]) / 2_000
    assert per_row < 200, f"{per_row:.0f} bytes per row (peaks {peaks})"
