"""Sweep at scale: a study of a million short runs on the local cluster, and its resume.

    .venv/bin/python benchmarks/sweep_scale.py [--runs 1000000] [--duration 0.001]
        [--workers N] [--dir DIR] [--keep]

runs `prm-sync sweep` on a spec of `--runs` seeds of a `--duration`-s scenario into an SQLite
table (`--out study.sqlite`), then measures the resume with every row present, on that table
and on its CSV export (`prm-sync sweep-export`). Each step is its own process; the figures:

- runs/s of the sweep (end to end: cluster start to last row) and the time to its first row;
- the peak resident memory (VmHWM) of the sweep process, which holds the client, the
  scheduler of the local cluster and the table writer (the workers are other processes),
  and its resident memory when 10 %, 50 % and 100 % of the rows were written (flat: it does
  not grow with the runs);
- the resume: wall time and peak memory of `prm-sync sweep` with all rows present (it reads
  the table's run ids, expands the spec, finds nothing to run).

Prints a Markdown table (progress on stderr). Not a test: at the 494 runs/s measured on a
shared 2-core machine (commit 910e457), a million runs take 34 min, and the resume and export
steps 6 min more; `--synthetic` measures only the resume,
on a table of copies of one real row; `--figures` only `prm-sync sweep-figures`, on such a
table whose controller and noise vary. Not part of the installed package.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

PRM_SYNC = [sys.executable, "-m", "prm_sync"]


def _status(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (MiB) of a live process, from /proc."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key in ("VmRSS", "VmHWM"):
                    out[key] = int(value.split()[0]) // 1024
    except OSError:
        pass
    return out


def _rows(table: Path) -> int:
    if not table.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{table}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def watch(args: list[str], table: Path | None = None, total: int = 0,
          log: Any = sys.stderr) -> dict[str, Any]:
    """Run a command; its wall time, peak RSS (VmHWM), the RSS at 10/50/100 % of `total` rows
    of `table`, and the time to the first row."""
    start = time.perf_counter()
    # stderr to a file, not a pipe: an unread pipe fills with progress lines and stalls it
    errors = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=errors, text=True)
    peak, marks, first, last_print, counted, rss = 0, {}, None, start, 0.0, None
    steps = {10: total // 10, 50: total // 2, 100: total}
    while proc.poll() is None:
        time.sleep(0.25)
        st = _status(proc.pid)
        peak = max(peak, st.get("VmHWM", 0))
        rss = st.get("VmRSS", rss)
        now = time.perf_counter()
        if table is not None and total and (first is None or now - counted > 2.0):
            counted = now
            n = _rows(table)
            if n and first is None:
                first = time.perf_counter() - start
            for pct, at in steps.items():
                if pct not in marks and n >= at and st.get("VmRSS"):
                    marks[pct] = st["VmRSS"]
            if log is not None and time.perf_counter() - last_print > 30:
                last_print = time.perf_counter()
                print(f"  {n} rows, {last_print - start:.0f} s, RSS {st.get('VmRSS')} MiB",
                      file=log, flush=True)
    if rss is not None and total:
        marks.setdefault(100, rss)  # the last sample before the process ended
    proc.wait()
    errors.seek(0)
    err = errors.read()
    errors.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {proc.returncode}: {err[-2000:]}")
    return dict(seconds=time.perf_counter() - start, peak=peak, marks=marks, first=first,
                stderr=err)


def synthesize(spec: Path, table: Path, log: Any = sys.stderr, vary: bool = False) -> float:
    """Fill an SQLite table with a row for every run of the spec without running them: copies
    of one real row with each run's id and seed (for timing a resume on a full table when
    the machine has no time for the real sweep); with vary, the controller and the noise
    cycle over 3 x 4 values (so that sweep-figures has something to plot). Its wall time."""
    from prm_sync.sweep import SqliteTable, iter_tasks, load_spec, run_one

    start = time.perf_counter()
    loaded = load_spec(spec)
    template = None
    batch: list[dict] = []
    with SqliteTable(table) as t:
        for task in iter_tasks(loaded):
            if template is None:
                template = run_one(task)
            row = dict(template, run_id=task["run_id"], seed=task["seed"])
            if vary:
                i = len(batch)
                row.update(variant=("smc", "high_gain", "high_frequency")[i % 3],
                           noise=(5.0, 10.0, 20.0, 40.0)[(i // 3) % 4])
            batch.append(row)
            if len(batch) == 50_000:
                t.write(batch)
                batch = []
        t.write(batch)
    if log is not None:
        print(f"  synthesized {_rows(table)} rows in {time.perf_counter() - start:.0f} s",
              file=log, flush=True)
    return time.perf_counter() - start


def benchmark(runs: int, duration: float, workers: int | None, directory: Path,
              log: Any = sys.stderr, synthetic: bool = False) -> dict[str, Any]:
    spec = directory / "scale.toml"
    spec.write_text(f"[sweep]\nseeds = {runs}\n[fixed]\nduration = {duration!r}\n")
    db, csv = directory / "study.sqlite", directory / "study.csv"
    for p in (db, csv):
        for q in p.parent.glob(p.name + "*"):
            q.unlink()
    extra = ["--workers", str(workers)] if workers else []
    if log is not None:
        print(f"sweep: {runs} runs of {duration:g} s into {db}"
              + (" (synthesized)" if synthetic else ""), file=log, flush=True)
    if synthetic:
        run = dict(seconds=synthesize(spec, db, log), synthetic=True)
    else:
        run = watch([*PRM_SYNC, "sweep", str(spec), "--out", str(db), *extra], db, runs, log)
    assert _rows(db) == runs, (_rows(db), runs)
    if log is not None:
        print(f"  {run['seconds']:.0f} s; resume on SQLite", file=log, flush=True)
    resume_db = watch([*PRM_SYNC, "sweep", str(spec), "--out", str(db), *extra])
    export = watch([*PRM_SYNC, "sweep-export", str(db), "--out", str(csv)])
    if log is not None:
        print("  resume on CSV", file=log, flush=True)
    resume_csv = watch([*PRM_SYNC, "sweep", str(spec), "--out", str(csv), *extra])
    for r in (resume_db, resume_csv):
        assert f"{runs} already in" in r["stderr"] and "0 to run" in r["stderr"], r["stderr"]
    return dict(runs=runs, duration=duration, workers=workers or os.cpu_count(), run=run,
                resume_db=resume_db, resume_csv=resume_csv, export=export,
                db_bytes=db.stat().st_size, csv_bytes=csv.stat().st_size)


def figures_benchmark(rows: int, directory: Path, log: Any = sys.stderr) -> dict[str, Any]:
    """`prm-sync sweep-figures` on a synthesized SQLite table of `rows` rows (3 controllers x
    4 noise values, the rest seeds): its wall time and peak memory (VmHWM)."""
    spec = directory / "figures.toml"
    spec.write_text(f"[sweep]\nseeds = {rows}\n[fixed]\nduration = 0.001\n")
    db = directory / "figures.sqlite"
    for q in db.parent.glob(db.name + "*"):
        q.unlink()
    made = synthesize(spec, db, log, vary=True)
    figures = watch([*PRM_SYNC, "sweep-figures", str(db), "--out", str(directory / "fig")])
    return dict(rows=rows, synthesized=made, figures=figures, db_bytes=db.stat().st_size)


def format_figures(r: dict[str, Any]) -> str:
    return "\n".join([
        f"| sweep-figures, {r['rows']:,} rows (SQLite, {r['db_bytes'] / 2**20:.0f} MiB, "
        "synthesized) | |", "|---|---:|",
        f"| wall time | {r['figures']['seconds']:.1f} s |",
        f"| peak memory of the process | {r['figures']['peak']} MiB |"])


def format_benchmark(r: dict[str, Any]) -> str:
    run = r["run"]
    head = [f"| {r['runs']:,} runs of {r['duration']:g} s, local cluster of {r['workers']} "
            "workers | |", "|---|---:|"]
    tail = [f"| resume, all {r['runs']:,} rows present, SQLite ({r['db_bytes'] / 2**20:.0f} MiB)"
            f" | {r['resume_db']['seconds']:.1f} s, peak {r['resume_db']['peak']} MiB |",
            f"| resume, all rows present, CSV ({r['csv_bytes'] / 2**20:.0f} MiB) | "
            f"{r['resume_csv']['seconds']:.1f} s, peak {r['resume_csv']['peak']} MiB |",
            f"| sweep-export SQLite to CSV | {r['export']['seconds']:.1f} s |"]
    if run.get("synthetic"):
        return "\n".join(head + [f"| table synthesized (copies of one real row) | "
                                 f"{run['seconds']:.0f} s |"] + tail)
    marks = run["marks"]
    lines = head + [
             f"| sweep, end to end | {run['seconds']:.0f} s |",
             f"| runs/s | {r['runs'] / run['seconds']:.0f} |",
             f"| first row after | {run['first']:.1f} s |",
             f"| peak memory of the sweep process (client + scheduler + writer) | "
             f"{run['peak']} MiB |",
             f"| its memory at 10 % / 50 % / 100 % of the rows | {marks.get(10, '?')} / "
             f"{marks.get(50, '?')} / {marks.get(100, '?')} MiB |"] + tail
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python benchmarks/sweep_scale.py",
                                description="benchmark: a million runs, memory and resume")
    p.add_argument("--runs", type=int, default=1_000_000)
    p.add_argument("--duration", type=float, default=0.001)
    p.add_argument("--workers", type=int, default=None, help="default: one per core")
    p.add_argument("--dir", type=Path, default=None, help="where the tables go (default: tmp)")
    p.add_argument("--keep", action="store_true", help="keep the tables")
    p.add_argument("--synthetic", action="store_true",
                   help="only the resume: fill the table with copies of one real row instead "
                        "of running the sweep")
    p.add_argument("--figures", action="store_true",
                   help="only sweep-figures, on a synthesized table of --runs rows")
    args = p.parse_args(argv)
    directory = args.dir or Path(tempfile.mkdtemp(prefix="prm-sweep-scale-"))
    directory.mkdir(parents=True, exist_ok=True)
    try:
        if args.figures:
            text = format_figures(figures_benchmark(args.runs, directory))
        else:
            text = format_benchmark(benchmark(args.runs, args.duration, args.workers,
                                              directory, synthetic=args.synthetic))
    finally:
        if not args.keep and args.dir is None:
            shutil.rmtree(directory, ignore_errors=True)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
