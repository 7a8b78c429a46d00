"""The fast paths of a run's summary are the straightforward code, bit for bit.

`report.metrics` (and the sweep's `summarize`, its table columns) computes every statistic in
one pass over the components; here they are compared with numpy's mean and max of each
component alone, the definition (sqrt(mean(x^2)), max(abs(x)), NaN for an empty window), on
runs that complete, runs that stop early, windows without samples and series with NaN. The
quick accept of `Bound.problem` is compared with its general path on values inside, on and
outside every domain; the SQLite writer's `_values` with `_value` of every column.
"""

import dataclasses
import math

import numpy as np
import pytest

from prm_sync import simulate
from prm_sync.config.settings import BOUNDS
from prm_sync.report import LAST_WINDOW, metrics, quantities
from prm_sync.sweep import db, expand, parse_spec, summarize
from prm_sync.sweep.runs import run_chunk
from prm_sync.sweep.table import COLUMNS, MASSES


def _reference(r):
    """metrics() from its definition: per quantity, component and window, numpy's mean and
    max of that component's samples alone."""
    t_end = r.t[-1] if r.t.size else 0.0
    windows = {"all": np.ones(r.t.size, bool), "last4s": r.t >= t_end - LAST_WINDOW}
    rows = []
    for name, get, comps, scales, units in quantities(r):
        data = get(r)
        for j, comp in enumerate(comps):
            for window, mask in windows.items():
                x = data[mask, j] * scales[j]
                rows.append(dict(controller=r.variant, quantity=name, component=comp,
                                 window=window, unit=units[j],
                                 rms=float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan,
                                 max=float(np.max(np.abs(x))) if x.size else math.nan))
    return rows


def _same(a, b):
    """Equal, with NaN equal to NaN, and of the same type."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _same_rows(got, want):
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert list(g) == list(w)
        bad = {k: (g[k], w[k]) for k in w if not _same(g[k], w[k])}
        assert not bad, bad


def _with_series(r, n, rng, nan=False, status=None):
    """r with random series of n samples over n ms (and NaN in some), optionally stopped."""
    series = {k: rng.normal(size=(n,) + v.shape[1:]) * 10.0 ** rng.uniform(-4, 2)
              for k, v in r.series.items()}
    series["t"] = np.arange(n) * 1e-3
    if nan and n:
        series["X"][rng.integers(n), 1] = np.nan
        series["tau_a"][n - 1, 2] = np.nan  # in the last 4 s too
    changes = dict(series=series)
    if status is not None:
        changes.update(status=status, stop_time=n * 1e-3)
    return dataclasses.replace(r, **changes)


@pytest.fixture(scope="module")
def runs():
    rng = np.random.default_rng(7)
    done = simulate(duration=4.5, noise=10.0)  # longer than the last-4-s window
    saturated = simulate(duration=1.0, force_max=1200.0, noise=100.0)  # one sample
    empty = simulate(variant="high_gain", duration=0.5, force_max=50.0)  # none
    assert not saturated.ok and saturated.t.size == 1
    assert not empty.ok and empty.t.size == 0
    out = {"completed 4.5 s": done, "saturated, 1 sample": saturated,
           "saturated, no sample": empty,
           "stopped early after 3 s": dataclasses.replace(
               done, series={k: v[:3000] for k, v in done.series.items()}, status=7,
               stop_time=3.0),
           "base law": simulate(duration=0.2, parameters="base")}
    for n in (0, 1, 2, 7, 8, 9, 127, 128, 129, 1000, 4001, 8192, 8193, 20011):
        out[f"random {n}"] = _with_series(done, n, rng)
        out[f"random {n} with NaN, stopped"] = _with_series(done, n, rng, nan=True, status=7)
    return out


def test_metrics_equal_the_definition(runs):
    for what, r in runs.items():
        want = _reference(r)
        if r.t.size and r.t[-1] > LAST_WINDOW:
            assert any(w["rms"] != a["rms"] for w, a in zip(want[1::2], want[::2])), what
        _same_rows(metrics(r), want)


def test_summarize_columns_equal_the_definition(runs):
    for what, r in runs.items():
        want = dict(status="completed" if r.ok else r.status_name, status_code=int(r.status),
                    reason=r.reason, stop_time=float(r.stop_time))
        for m in _reference(r):
            for stat in ("rms", "max"):
                want[f"{m['quantity']}_{m['component']}_{stat}_{m['window']}"] = m[stat]
        for name in MASSES:
            _, series, true = r.estimate(name)
            want[f"{name}_hat"] = float(series[-1]) if series.size else math.nan
            want[f"{name}_true"] = true
        got = summarize(r)
        assert list(got) == list(want), what
        _same_rows([got], [want])


def test_sweep_rows_equal_the_definition():
    tasks = expand(parse_spec({"sweep": {"seeds": 2}, "fixed": {"duration": 0.001},
                               "grid": {"noise": [0.0, 50.0], "variant": ["smc", "high_gain"]}}))
    rows = run_chunk(tasks)
    for task, row in zip(tasks, rows):
        s = task["settings"]
        r = simulate(variant=s["variant"], noise=s["noise"], duration=0.001, seed=task["seed"])
        for m in _reference(r):
            for stat in ("rms", "max"):
                key = f"{m['quantity']}_{m['component']}_{stat}_{m['window']}"
                assert _same(row[key], m[stat]), key


def _values_to_try(b):
    scalars = [0.0, -0.0, 1e-300, 0.5, 1.0, 1.5, 2.0, 3.0, 1e30, 1.1e30, 2.0 ** 31, -1.0,
               math.inf, -math.inf, math.nan, 0, 1, 2, -1, 50, 2 ** 31 - 1, 2 ** 31, 2 ** 64,
               True, np.float64(1.0), np.int64(3), "1.0", None]
    if b.kind != "vector":
        return scalars
    vectors = []
    for n in sorted({0, 1, 2, 3, 4, 36, *b.sizes}):
        for x in (1.0, 0.0, -0.0, 2.5, -1.0, math.nan, math.inf, 1e308, 1e30, 1.1e30):
            vectors.append([0.5] * (n - 1) + [x] if n else [])
            vectors.append(tuple([x] + [2.0] * (n - 1)) if n else ())
            vectors.append(np.array([x] * n, dtype=float))
        vectors += [[1] * n, [1.0] * (n - 1) + [True] if n else [True],
                    np.ones(n, dtype=np.float32), np.ones(n, dtype=int), np.ones((n, 1))]
    return vectors + [1.0, "ab", None, [[1.0, 2.0]], [1e308, 1e308]]


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_quick_setting_check_is_the_general_check(name):
    b = BOUNDS[name]
    variants = [b, dataclasses.replace(b, sizes=(3,)), dataclasses.replace(b, sizes=(4, 36))]
    for bound in variants if b.kind == "vector" else [b]:
        for v in _values_to_try(bound):
            assert bound.problem(v) == bound._problem(v), (name, v)
            if bound.problem(v) is None:
                got = bound.check(name, v)
                if bound.kind == "vector":
                    want = tuple(float(x) for x in v)
                else:
                    want = int(v) if bound.kind == "integer" else float(v)
                assert type(got) is type(want) and (got == want or got != got), (name, v)
                if bound.kind == "vector":
                    assert [math.copysign(1, x) for x in got] == [
                        math.copysign(1, x) for x in want]


def test_sqlite_values_equal_value_of_every_column():
    tasks = expand(parse_spec({"sweep": {"seeds": 3}, "fixed": {"duration": 0.001}}))
    rows = run_chunk(tasks)
    rows[1] = dict(rows[1], reason="", e_z_rms_all=math.nan, e_z_max_all=np.float64(0.25),
                   K=tuple(rows[1]["K"]), Gamma=np.array(rows[1]["Gamma"]),
                   status_code=True, seed=np.int64(2), stop_time=1)
    rows[2] = dict(rows[2], P=[0.0, -0.0, 1.0], Q=[math.inf, 1.0, 2.0], variant="")
    rows.append({"run_id": "0123456789abcdef", "status": "error", "seed": 3,
                 "reason": "RuntimeError: lost", "K": [1.0, 2.0, 3.0]})
    rows.append(dict(rows[0], P=[0.0, 0.0, 0.0]))  # equal vectors, other objects
    rows.append(dict(rows[0], P=[-0.0, 0.0, 0.0]))
    memo = {}
    for r in rows:
        want = tuple(db._value(k, r.get(k, "")) for k in COLUMNS)
        got = db._values(r, memo)
        assert len(got) == len(want)
        bad = {k: (g, w) for k, g, w in zip(COLUMNS, got, want) if not _same(g, w)}
        assert not bad, bad
