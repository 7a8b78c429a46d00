"""Running a sweep: on a Dask cluster (local or remote) or in this process, into the table.

By default the sweep starts a LocalCluster on loopback (one single-threaded worker process per
core); `--scheduler tcp://HOST:PORT` (or tls://, see `clusters`) uses a running cluster
instead, and `--cluster slurm|pbs|ssh` starts one (`clusters`). The workers must import this
project's `prm_sync` with its compiled library (same code, same compiled geometry): tasks
carry only settings and the robot configuration, never Model objects. Without dask installed
the command says to `pip install .[sweep]`; `--workers 0` runs the spec in this process.
dask is imported only here, when a sweep runs on it.

Streaming: the runs are taken from the lazy expansion (`iter_tasks`) in chunks (several runs
per Dask task, sized from the measured run time so that a chunk takes about half a second),
and only a bounded number of chunks is in flight at once (a few per worker thread): a new
chunk is submitted as one comes back. The client's memory does not grow with the number of
runs (it keeps 8 bytes per run already in the table, for the resume); rows are written as
each chunk returns (one transaction per chunk in SQLite), with progress and ETA.
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import logging
import math
import os
import pickle
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

from prm_sync.config.settings import BOUNDS

from .. import interrupts
from ..errors import DaskMissing as DaskMissing
from ..errors import Status
from .clusters import TLSFiles, scheduler_security, scheduler_warning
from .ids import IdSet, id_int
from .plant import plant_model
from .runs import count_runs, error_row, iter_tasks, run_chunk, task_layout
from .spec import Spec, SpecError
from .table import locked, open_table, short

INSTALL_HINT = "pip install .[sweep]"
DEFAULT_TABLE = Path("results/sweep.csv")
TASK_PREFIX = "prm-sweep-"
#: Wall-clock limit of one run in seconds unless --run-timeout says otherwise. An hour is
#: hours of simulated time (the 8-s scenario takes 0.3 s here), so only a hung run reaches it.
DEFAULT_RUN_TIMEOUT = 3600.0


def import_distributed() -> Any:
    """Import dask.distributed, or say how to install it.

    Returns
    -------
    module
        ``distributed``.

    Raises
    ------
    DaskMissing
        If dask or distributed is not installed (``pip install .[sweep]``).

    Examples
    --------
    >>> from prm_sync.sweep import import_distributed
    >>> hasattr(import_distributed(), "LocalCluster")
    True
    """
    try:
        import dask  # noqa: F401
        import distributed
    except ImportError as exc:
        raise DaskMissing(f"the sweep runs on dask.distributed, which is not installed ({exc}). "
                          f"Install it with `{INSTALL_HINT}` (from the project directory), or "
                          "run in this process without Dask with --workers 0") from exc
    return distributed


def cores() -> int:
    """The number of cores this process may run on (the default number of local workers).

    Returns
    -------
    int

    Examples
    --------
    >>> from prm_sync.sweep import cores
    >>> cores() >= 1
    True
    """
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def local_cluster(n_workers: int | None = None, **kwargs: Any) -> Any:
    """A Dask LocalCluster on loopback: one single-threaded worker process per core.

    The scheduler, the workers and the scheduler's HTTP endpoint listen on 127.0.0.1 only.

    Parameters
    ----------
    n_workers : int, optional
        Worker processes (default: `cores`).
    **kwargs
        Further options of ``distributed.LocalCluster``, overriding these.

    Returns
    -------
    distributed.LocalCluster
        The cluster (a context manager: close it when done); ``cluster.scheduler_address``
        is the address a `run_tasks` or ``prm-sync sweep --scheduler`` connects to.

    Raises
    ------
    DaskMissing
        Without dask.distributed.

    Examples
    --------
    >>> from prm_sync.sweep import local_cluster
    >>> with local_cluster(1) as cluster:
    ...     cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    True
    """
    distributed = import_distributed()
    options = dict(n_workers=n_workers or cores(), threads_per_worker=1, processes=True,
                   host="127.0.0.1", dashboard_address="127.0.0.1:0",
                   worker_dashboard_address=None, silence_logs=40)
    return distributed.LocalCluster(**(options | kwargs))


#: Seconds of work one chunk (one Dask task) aims at; its runs are bounded by MAX_CHUNK.
CHUNK_SECONDS = 0.5
MAX_CHUNK = 2000
#: Chunks in flight per worker thread (at least MIN_IN_FLIGHT in all).
IN_FLIGHT_PER_THREAD = 2
MIN_IN_FLIGHT = 4


class _Chunker:
    """Chunk sizes from the measured time per run: about CHUNK_SECONDS of work a chunk, in
    whole lockstep groups of `group` runs (run_chunk advances that many at once), fewer near
    the end so that the last chunks spread over the workers."""

    def __init__(self, fixed: int | None, total: int | None, group: int = 1) -> None:
        self.fixed, self.total, self.group = fixed, total, max(group, 1)
        self.per_run: float | None = None
        self.taken = 0

    def observe(self, rows: list[dict[str, Any]]) -> None:
        times = [r["elapsed_s"] for r in rows if isinstance(r.get("elapsed_s"), float)]
        if times:
            mean = sum(times) / len(times)
            self.per_run = mean if self.per_run is None else 0.5 * (self.per_run + mean)

    def size(self, threads: int) -> int:
        if self.fixed is not None:
            return self.fixed
        if self.per_run is None:
            return 1
        n = max(1, min(MAX_CHUNK, int(CHUNK_SECONDS / max(self.per_run, 1e-6))))
        if self.total is not None:  # near the end, a share of what is left per thread
            left = max(self.total - self.taken, 0)
            n = min(n, math.ceil(left / (2 * max(threads, 1))))
        return max(1, math.ceil(n / self.group) * self.group)  # part-filled groups waste lanes


class _Todo:
    """The tasks not yet in the table, taken in chunks from a (lazy) iterator; `extra` is
    added to each task taken (series_dir, run_timeout)."""

    def __init__(self, tasks: Iterator[dict[str, Any]], done: IdSet, extra: dict[str, Any]) -> None:
        self.tasks, self.done, self.extra = tasks, done, extra
        # checked, not yet taken
        self.ready: collections.deque[dict[str, Any]] = collections.deque()
        self.exhausted = False

    def _refill(self) -> None:
        block = list(itertools.islice(self.tasks, 512))
        if not block:
            self.exhausted = True
            return
        there = self.done.contains_many([id_int(t["run_id"]) for t in block])
        self.ready.extend(t for t, d in zip(block, there) if not d)

    def take(self, n: int) -> list[dict[str, Any]]:
        while len(self.ready) < n and not self.exhausted:
            self._refill()
        out = [self.ready.popleft() for _ in range(min(n, len(self.ready)))]
        if self.extra:
            out = [t | self.extra for t in out]
        return out

    def put_back(self, tasks: list[dict[str, Any]]) -> None:
        self.ready.extendleft(reversed(tasks))

    @property
    def empty(self) -> bool:
        return self.exhausted and not self.ready


def _count_todo(tasks: Iterable[dict[str, Any]], done: IdSet) -> int:
    """How many of the tasks have no row in the table (a pass over the run ids only)."""
    todo = 0
    it = iter(tasks)
    while block := [id_int(t["run_id"]) for t in itertools.islice(it, 65536)]:
        todo += int((~done.contains_many(block)).sum())
    return todo


def _threads(client: Any) -> int:
    try:
        return max(sum(client.nthreads().values()), 1)
    except Exception:  # a scheduler that does not answer now: keep going with the minimum
        return 1


_PROTOCOL = pickle.HIGHEST_PROTOCOL


def _run_pickled(chunk: bytes) -> bytes:
    """run_chunk of a pickled chunk, its rows pickled: one pickle each way, which Dask passes
    as bytes. Given the list itself, Dask walks and rebuilds every task on submit (so that
    their settings no longer share their vectors) and sizes and serializes the rows on
    return: a large part of the cost of a run of a millisecond."""
    return pickle.dumps(run_chunk(pickle.loads(chunk)), _PROTOCOL)


def _stream_dask(todo: _Todo, client: Any, distributed: Any, chunker: _Chunker,
                 emit: Callable[[list[dict[str, Any]]], None]) -> None:
    """Submit chunks as results come back, at most a few in flight per worker thread."""
    pending = distributed.as_completed()
    chunks: dict[str, list[dict[str, Any]]] = {}
    threads, checked = _threads(client), time.monotonic()

    def fill() -> None:
        nonlocal threads, checked
        if time.monotonic() - checked > 2.0:  # workers come and go (batch jobs, adaptive)
            threads, checked = _threads(client), time.monotonic()
        limit = max(MIN_IN_FLIGHT, IN_FLIGHT_PER_THREAD * threads)
        while len(chunks) < limit and not todo.empty:
            chunk = todo.take(chunker.size(threads))
            if not chunk:
                break
            chunker.taken += len(chunk)
            key = f"{TASK_PREFIX}{chunk[0]['run_id']}-{len(chunk)}"
            future = client.submit(_run_pickled, pickle.dumps(chunk, _PROTOCOL), key=key,
                                   pure=False)
            chunks[future.key] = chunk
            pending.add(future)

    fill()
    for future in pending:
        chunk = chunks.pop(future.key)
        try:
            rows = pickle.loads(future.result())
        except Exception as exc:  # the worker died, or the task could not be run
            rows = [error_row(t, exc) for t in chunk]
        future.release()
        chunker.observe(rows)
        fill()  # submit the next chunk before writing this one's rows
        emit(rows)


def _stream_local(todo: _Todo, chunker: _Chunker,
                  emit: Callable[[list[dict[str, Any]]], None]) -> None:
    while chunk := todo.take(chunker.size(1)):
        chunker.taken += len(chunk)
        rows = run_chunk(chunk)
        chunker.observe(rows)
        emit(rows)


class Progress:
    """Progress lines of a sweep: one per completed run (at most one a second for big sweeps).

    Parameters
    ----------
    total : int
        Runs to complete.
    keys : list of str
        The settings shown on each line (the swept ones).
    stream : text stream or None
        Where the lines go; None counts silently.

    Examples
    --------
    >>> import io
    >>> from prm_sync.sweep import Progress
    >>> out = io.StringIO()
    >>> p = Progress(2, ["noise"], out)
    >>> p.update({"run_id": "ab12", "noise": 5.0, "seed": 1, "status": "completed"})
    >>> out.getvalue().split(" (")[0]
    '[1/2] ab12 noise=5 seed=1: completed'
    """

    def __init__(self, total: int, keys: list[str], stream: TextIO | None) -> None:
        self.total, self.keys, self.stream = total, keys, stream
        self.done = 0
        self.start = self.last = time.perf_counter()
        self.counts: dict[str, int] = {}

    def update(self, row: dict[str, Any]) -> None:
        """Count a completed run's row and print its line.

        Parameters
        ----------
        row : dict
            The run's table row (run_id, seed, status, the keys' settings, reason).

        Examples
        --------
        >>> from prm_sync.sweep import Progress
        >>> p = Progress(1, [], None)
        >>> p.update({"run_id": "ab12", "seed": 1, "status": "completed"})
        >>> p.done, p.counts
        (1, {'completed': 1})
        """
        self.done += 1
        self.counts[row["status"]] = self.counts.get(row["status"], 0) + 1
        now = time.perf_counter()
        ok = row["status"] == "completed"
        if self.stream is None or (ok and self.total > 500 and now - self.last < 1.0
                                   and self.done < self.total):
            return
        self.last = now
        rate = self.done / max(now - self.start, 1e-9)
        eta = max(self.total - self.done, 0) / rate
        what = " ".join([row["run_id"]] + [f"{k}={short(row[k])}" for k in self.keys])
        status = ("completed" if ok else row.get("reason", "") if row["status"] != "error"
                  else f"error: {row.get('reason', '')}")
        width = len(str(self.total))
        line = (f"[{self.done:>{width}}/{self.total}] {what} seed={row['seed']}: "
                f"{status} ({rate:.2f} runs/s, ETA {_duration(eta)})")
        bar = getattr(self.stream, "progress", None)  # a prm_sync.reporting.LogStream
        if bar is not None:  # a bar on a terminal; a run that did not complete kept above it
            bar(self.done, self.total, line, keep=not ok)
        else:
            print(line, file=self.stream, flush=True)


def _duration(seconds: float) -> str:
    if seconds < 100:
        return f"{seconds:.0f} s"
    if seconds < 6000:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _connect(scheduler: str, timeout: float = 10.0, security: Any = None) -> Any:
    """A Client of a running scheduler, or SpecError naming it (no traceback, no table)."""
    distributed = import_distributed()
    try:
        return distributed.Client(scheduler, timeout=timeout, security=security)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SpecError(f"--scheduler {scheduler}: cannot connect within {timeout:g} s: "
                        f"{exc}") from None


def run_tasks(tasks: Sequence[dict[str, Any]] | Callable[[], Iterator[dict[str, Any]]],
              out: str | Path, *,
              client: Any = None, scheduler: str | None = None, workers: int | None = None,
              retry_errors: bool = False, keys: list[str] | None = None,
              log: TextIO | str | None = "stderr", series_dir: str | Path | None = None,
              total: int | None = None, tls: TLSFiles | None = None,
              cluster: Callable[[], Any] | None = None,
              chunk: int | None = None,
              run_timeout: float = DEFAULT_RUN_TIMEOUT) -> dict[str, Any]:
    """Run the tasks not yet in the table `out`, writing the rows as the runs complete.

    Parameters
    ----------
    tasks : sequence of dict, or callable
        Tasks of `expand`, or a function returning a fresh iterator over them (a lazy
        expansion such as `iter_tasks`, with `total` its length).
    out : str or Path
        The table: CSV, or SQLite for the suffixes .sqlite, .sqlite3, .db (see
        `prm_sync.sweep.db`); created, or appended to (runs already in it are skipped). Its
        columns are those of the tasks' robot and settings (`prm_sync.sweep.runs.task_layout`
        of the first task).
    client : distributed.Client, optional
        A client of a running cluster to use.
    scheduler : str, optional
        Else the address (``tcp://HOST:PORT`` or ``tls://HOST:PORT``) of a running scheduler
        to connect to; its workers must import this project's prm_sync with the same
        compiled model.
    workers : int, optional
        Else a local cluster of this many processes (default: one per core); 0 runs the
        tasks in this process, without Dask.
    retry_errors : bool, optional
        Run again the runs whose row has status "error".
    keys : list of str, optional
        Settings shown in the progress lines.
    log : "stderr", text stream or None, optional
        Where progress goes.
    series_dir : str or Path, optional
        Also save each new run's time series there as ``<run_id>.npz``.
    total : int, optional
        The number of tasks when `tasks` is a callable (else counted by iterating once).
    tls : TLSFiles, optional
        The ``--tls-*`` certificate files for a ``tls://`` scheduler.
    cluster : callable, optional
        Else a factory of a context manager yielding a cluster to start (SLURM, PBS, SSH;
        see `prm_sync.sweep.clusters`).
    chunk : int, optional
        Runs per Dask task (default: sized from the run time, about 0.5 s of work each).
    run_timeout : float, optional
        Wall-clock limit of one run (s; inf: none): a run still running then is stopped and
        its row has status "timeout" (`prm_sync.sweep.runs.run_chunk`), and the sweep goes on.

    Returns
    -------
    dict
        runs, skipped, submitted and statuses (status -> count of the new rows).

    Raises
    ------
    SpecError
        If `chunk` is below 1, or the scheduler cannot be reached.
    TableError
        If the table is of another version, robot or set of settings (its columns differ).
    prm_sync.config.ConfigError
        If the tasks' robot has no compiled model.
    DaskMissing
        If a cluster is asked for without dask installed.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec, run_tasks
    >>> tasks = expand(parse_spec({"fixed": {"duration": 0.05}, "grid": {"noise": [0, 5]}}))
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> run_tasks(tasks, table, workers=0, log=None)["statuses"]
    {'completed': 2}
    >>> run_tasks(tasks, table, workers=0, log=None)["skipped"]        # already there
    2
    """
    if isinstance(log, str):
        if log != "stderr":
            raise SpecError(f"log: expected a text file, 'stderr' or None, got {log!r}")
        log = sys.stderr
    if callable(tasks):
        make = tasks
    else:
        listed = list(tasks)
        make, total = (lambda: iter(listed)), len(listed)
    if total is None:
        total = sum(1 for _ in make())
    if chunk is not None and chunk < 1:
        raise SpecError(f"--chunk {chunk}: must be at least 1")
    run_timeout = checked_run_timeout(run_timeout)
    security = None
    if client is None and scheduler is not None:  # said before anything is read or written
        if (warning := scheduler_warning(scheduler)) is not None and log is not None:
            print(warning, file=log, flush=True)
        security = scheduler_security(scheduler, tls)
    out = Path(out)
    layout = None
    for task in make():  # the table's columns: the first task's robot's (every task's)
        layout = task_layout(task)
        break
    with locked(out, log), contextlib.ExitStack() as stack:
        table = stack.enter_context(open_table(out, layout=layout))
        table.check()
        done = table.done_ids(retry_errors=retry_errors, repair=True)
        todo_n = total if not len(done) else _count_todo(make(), done)
        summary: dict[str, Any] = dict(runs=total, skipped=total - todo_n, submitted=todo_n,
                                       statuses={})
        if log is not None:
            print(f"sweep: {total} runs, {summary['skipped']} already in {out}, "
                  f"{todo_n} to run", file=log, flush=True)
        if not todo_n:
            return summary
        if series_dir is not None:
            Path(series_dir).mkdir(parents=True, exist_ok=True)
        extra: dict[str, Any] = {} if math.isinf(run_timeout) else {"run_timeout": run_timeout}
        if series_dir is not None:
            extra["series_dir"] = str(Path(series_dir).resolve())
        todo = _Todo(make(), done, extra)
        first = todo.take(1)
        if not first:
            return summary
        plant_model(first[0]["config"])  # a configuration the runtime cannot load fails here
        todo.put_back(first)
        progress = Progress(todo_n, keys if keys is not None else [], log)

        def emit(rows: list[dict[str, Any]]) -> None:
            with interrupts.deferred():  # the rows, their lines and the count agree
                if interrupts.received() is not None:  # runs a Ctrl-C stopped: no results
                    rows = [r for r in rows
                            if r.get("status_code") != int(Status.ERR_INTERRUPTED)]
                table.write(rows)
                for row in rows:
                    progress.update(row)
                kept()

        def kept() -> None:
            interrupts.keep(f"{summary['skipped'] + progress.done} of {total} runs in {out} "
                            f"({progress.done} new); the same command runs the others")

        kept()

        from ..simulation import lanes

        chunker = _Chunker(chunk, todo_n, lanes())
        if client is None and scheduler is None and cluster is None and workers == 0:
            _stream_local(todo, chunker, emit)
        else:
            distributed = import_distributed()
            running = None
            if client is None:
                if scheduler is not None:
                    client = stack.enter_context(_connect(scheduler, security=security))
                else:
                    # Ctrl-C reaches the whole process group: the workers must leave it to
                    # this process, which ends them (else they print tracebacks).
                    with interrupts.children_ignore_sigint():
                        running = stack.enter_context(cluster() if cluster is not None
                                                      else local_cluster(workers))
                        client = stack.enter_context(distributed.Client(running))
            try:
                _stream_dask(todo, client, distributed, chunker, emit)
            except KeyboardInterrupt:
                if cluster is None and scheduler is None and running is not None:
                    # The killed workers' connections close under the scheduler and the
                    # client of this process, which log that with a traceback (at INFO,
                    # after LocalCluster's silence_logs is undone): nothing to tell here.
                    logging.getLogger("distributed").setLevel(logging.CRITICAL)
                    _end_local_workers(running)  # else closing waits for their runs
                raise
        summary["submitted"] = progress.done
        summary["skipped"] = total - progress.done
        summary["statuses"] = dict(progress.counts)
        return summary


def _end_local_workers(cluster: Any) -> None:
    """Kill a LocalCluster's worker processes (their nannies told not to restart them), so
    that the cluster closes at once on an interrupt instead of after the runs under way."""
    import signal

    for nanny in list(getattr(cluster, "workers", {}).values()):
        nanny.auto_restart = False
        pid = getattr(getattr(getattr(nanny, "process", None), "process", None), "pid", None)
        if pid is not None:
            with contextlib.suppress(OSError):
                os.kill(pid, getattr(signal, "SIGKILL", signal.SIGTERM))


def checked_run_timeout(run_timeout: Any) -> float:
    """The wall-clock limit per run, checked against the bounds table's run_timeout.

    Parameters
    ----------
    run_timeout : float
        Seconds (inf: none).

    Returns
    -------
    float

    Raises
    ------
    SpecError
        Naming --run-timeout and the value.

    Examples
    --------
    >>> from prm_sync.sweep.execute import checked_run_timeout
    >>> checked_run_timeout(30)
    30.0
    """
    if (why := BOUNDS["run_timeout"].problem(run_timeout)) is not None:
        raise SpecError(f"--run-timeout {run_timeout!r}: {why}")
    return float(run_timeout)


def run_sweep(spec: Spec, out: str | Path = DEFAULT_TABLE, **kwargs: Any) -> dict[str, Any]:
    """Run a spec's missing runs into a table (`run_tasks` with the spec's runs, expanded
    lazily as they are submitted).

    Parameters
    ----------
    spec : Spec
        The spec.
    out : str or Path, optional
        The table (default ``results/sweep.csv``; SQLite for .sqlite, .sqlite3, .db).
    **kwargs
        Options of `run_tasks` (client, scheduler, workers, retry_errors, log, series_dir,
        tls, cluster, chunk); the progress lines show the swept settings.

    Returns
    -------
    dict
        As `run_tasks`.

    Raises
    ------
    SpecError, DaskMissing
        As `run_tasks`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import parse_spec, run_sweep
    >>> spec = parse_spec({"fixed": {"duration": 0.05}, "grid": {"rho": [5.0, 10.0]}})
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> run_sweep(spec, table, workers=0, log=None)["submitted"]
    2
    """
    kwargs.setdefault("keys", [k for k in spec.swept])
    return run_tasks(lambda: iter_tasks(spec), out, total=count_runs(spec), **kwargs)
