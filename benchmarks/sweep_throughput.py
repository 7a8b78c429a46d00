"""Sweep throughput: one process (lockstep groups) against local Dask clusters of 1 and 2 workers.

    .venv/bin/python benchmarks/sweep_throughput.py [--runs 200] [--duration 8] [--workers 1 2]

prints a Markdown table (progress on stderr). Not part of the installed package: it runs from
the repository, with the project installed in the environment (`make setup`) and dask
(`pip install .[sweep]`). The tasks are chunks for prm_sync.sweep.run_chunk, which the worker
processes import from the installed package.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from prm_sync.simulation import lanes
from prm_sync.sweep import (
    METRICS,
    DaskMissing,
    expand,
    import_distributed,
    local_cluster,
    parse_spec,
    plant_model,
    read_table,
    run_chunk,
    run_tasks,
)


def _busy_cpu_seconds() -> float:
    """CPU-seconds the whole machine has been busy (Linux /proc/stat; nan elsewhere)."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()[1:]
    except OSError:
        return math.nan
    user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def benchmark(n_runs: int = 200, duration: float = 8.0, worker_counts: Iterable[int] = (1, 2),
              log: TextIO | str | None = "stderr") -> list[dict[str, Any]]:
    """Throughput of an n_runs sweep: in one process (lockstep groups) vs local clusters.

    The runs: AS-SMC and AS-High-Frequency x noise 5, 10, 20, 40 x seeds, `duration` s each.
    Each cluster row gives the sweep alone (cluster running, workers up) and end to end
    (cluster start, sweep, shutdown); `task` is the mean time inside a task (one simulation
    and its metrics) and `other_load` the CPU used meanwhile by processes other than the
    benchmark's, in cores (the machine may be shared). Checks that every mode gives the same
    metrics.
    """
    log = sys.stderr if log == "stderr" else log
    distributed = import_distributed()
    spec = parse_spec({"sweep": {"seeds": math.ceil(n_runs / 8)},
                       "fixed": {"duration": float(duration)},
                       "grid": {"variant": ["smc", "high_frequency"],
                                "noise": [5.0, 10.0, 20.0, 40.0]}}, "<benchmark>")
    tasks = expand(spec)[:n_runs]
    plant_model(tasks[0]["config"])
    busy, cpu, start = _busy_cpu_seconds(), time.process_time(), time.perf_counter()
    reference, elapsed = {}, []
    for row in run_chunk(tasks):  # what --workers 0 does: lockstep groups of lanes() runs
        reference[row["run_id"]] = {k: row[k] for k in METRICS}
        elapsed.append(row["elapsed_s"])
    seq = time.perf_counter() - start
    others = _busy_cpu_seconds() - busy - (time.process_time() - cpu)
    out = [dict(mode=f"in one process, lockstep groups of {lanes()} (--workers 0)",
                runs=n_runs, seconds=seq,
                per_second=n_runs / seq, end_to_end=seq, task=float(np.mean(elapsed)),
                other_load=others / seq)]
    if log is not None:
        print(f"one process: {n_runs} runs in {seq:.2f} s", file=log, flush=True)
    for n in worker_counts:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            cluster = local_cluster(n)
            client = distributed.Client(cluster)
            client.wait_for_workers(n)
            t1 = time.perf_counter()
            worker_cpu = sum(client.run(time.process_time).values())
            busy, cpu = _busy_cpu_seconds(), time.process_time()
            run_tasks(tasks, Path(tmp) / "bench.csv", client=client, log=None)
            t2 = time.perf_counter()
            own = (time.process_time() - cpu
                   + sum(client.run(time.process_time).values()) - worker_cpu)
            others = _busy_cpu_seconds() - busy - own
            client.close()
            cluster.close()
            t3 = time.perf_counter()
            _, rows = read_table(Path(tmp) / "bench.csv")
        same = all({k: float(r[k]) for k in METRICS} == reference[r["run_id"]] for r in rows)
        if len(rows) != n_runs or not same:
            raise RuntimeError(f"benchmark: {n} worker(s) gave different rows")
        out.append(dict(mode=f"local cluster, {n} worker{'s' if n > 1 else ''}", runs=n_runs,
                        seconds=t2 - t1, per_second=n_runs / (t2 - t1), end_to_end=t3 - t0,
                        startup=t1 - t0,
                        task=float(np.mean([float(r["elapsed_s"]) for r in rows])),
                        other_load=others / (t2 - t1)))
        if log is not None:
            print(f"{n} worker(s): sweep {t2 - t1:.2f} s, start {t1 - t0:.2f} s, "
                  f"end to end {t3 - t0:.2f} s", file=log, flush=True)
    return out


def format_benchmark(rows: list[dict[str, Any]], duration: float) -> str:
    """The benchmark rows as a Markdown table."""
    lines = [f"| mode ({rows[0]['runs']} runs of {duration:g} s) | sweep (s) | sim/s "
             "| end to end (s) | sim/s end to end | s per task | other load (cores) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['seconds']:.1f} | {r['per_second']:.2f} "
                     f"| {r['end_to_end']:.1f} | {r['runs'] / r['end_to_end']:.2f} "
                     f"| {r['task']:.3f} | {r['other_load']:.2f} |")
    return "\n".join(lines)


def _bench_main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python benchmarks/sweep_throughput.py",
                                description="benchmark: sweep throughput, 1 and 2 workers")
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--duration", type=float, default=8.0)
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = p.parse_args(argv)
    try:
        rows = benchmark(args.runs, args.duration, args.workers)
    except DaskMissing as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_benchmark(rows, args.duration))
    return 0


if __name__ == "__main__":
    sys.exit(_bench_main())
