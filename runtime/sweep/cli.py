"""The `prm-sync sweep`, `sweep-figures` and `sweep-export` subcommands (parsers in
prm_sync.cli, `add_sweep_options`)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

from .. import reporting
from .clusters import (
    KINDS,
    TLSFiles,
    describe,
    load_cluster_file,
    resolve,
    scheduler_security,
    scheduler_warning,
    start_cluster,
)
from .execute import (
    DEFAULT_RUN_TIMEOUT,
    DaskMissing,
    checked_run_timeout,
    import_distributed,
    run_sweep,
)
from .export import FORMATS as EXPORT_FORMATS
from .export import export_table
from .figures import draw_figures
from .runs import count_runs, iter_tasks, task_layout
from .spec import SpecError, load_spec
from .table import open_table

_log = logging.getLogger(__name__)


def add_sweep_options(sweep: argparse.ArgumentParser) -> None:
    """Add the options of ``prm-sync sweep`` beyond spec, ``--out`` and ``--workers``.

    TLS (``--tls-ca``, ``--tls-cert``, ``--tls-key``), batch and SSH clusters (``--cluster``,
    ``--queue``, ``--jobs``, ``--hosts``, ...), ``--cluster-config``, ``--dry-run`` and
    ``--chunk``; see the command-line page.

    Parameters
    ----------
    sweep : argparse.ArgumentParser
        The subcommand's parser (changed in place).

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.sweep.cli import add_sweep_options
    >>> parser = argparse.ArgumentParser()
    >>> add_sweep_options(parser)
    >>> parser.parse_args(["--cluster", "slurm", "--jobs", "4"]).jobs
    4
    """
    remote = sweep.add_argument_group(
        "remote schedulers (TLS)", "a plain tcp:// scheduler on another machine lets anyone "
        "who reaches it run code on its workers: use an SSH tunnel or tls://")
    remote.add_argument("--tls-ca", type=Path, default=None,
                        help="CA certificate (PEM) of a tls:// scheduler or of --cluster")
    remote.add_argument("--tls-cert", type=Path, default=None,
                        help="this client's certificate (PEM), signed by the CA")
    remote.add_argument("--tls-key", type=Path, default=None, help="the certificate's key")
    batch = sweep.add_argument_group(
        "clusters started by the sweep", "slurm/pbs need dask-jobqueue and ssh needs asyncssh "
        "(pip install .[cluster]); the options override a [cluster] section of the spec or "
        "of --cluster-config")
    batch.add_argument("--cluster", choices=KINDS, default=None,
                       help="start workers as batch jobs (slurm, pbs) or over SSH (ssh) "
                            "(default: local)")
    batch.add_argument("--cluster-config", type=Path, default=None,
                       help="TOML file with a [cluster] section (keys: kind, queue, account, "
                            "walltime, cores, memory, processes, jobs, directives, prologue, "
                            "python, interface, shared_dir, log_dir, hosts, tls, ssh_config)")
    batch.add_argument("--queue", default=None, help="partition (SLURM) or queue (PBS)")
    batch.add_argument("--account", default=None, help="account/project to charge")
    batch.add_argument("--walltime", default=None, help="per job, HH:MM:SS (default 01:00:00)")
    batch.add_argument("--cores", type=int, default=None, help="cores per job (default 1)")
    batch.add_argument("--memory", default=None,
                       help="memory per job, e.g. 8GB (default 2GB per core)")
    batch.add_argument("--processes", type=int, default=None,
                       help="worker processes per job or per SSH host (default: one per "
                            "core; 1 per host)")
    batch.add_argument("--jobs", type=int, default=None, help="jobs to submit (default 1)")
    batch.add_argument("--job-directive", action="append", default=None,
                       help="extra #SBATCH/#PBS line content, e.g. --job-directive=--exclusive "
                            "(repeatable)")
    batch.add_argument("--job-prologue", action="append", default=None,
                       help="shell line run before the worker, e.g. 'source .venv/bin/activate'"
                            " (repeatable)")
    batch.add_argument("--interface", default=None,
                       help="network interface of the scheduler and workers (e.g. ib0)")
    batch.add_argument("--shared-dir", default=None,
                       help="directory seen by the jobs for temporary TLS certificates "
                            "(default: the folder of --out)")
    batch.add_argument("--log-dir", default=None, help="directory for the jobs' output")
    batch.add_argument("--hosts", default=None,
                       help="ssh: HOST1,HOST2,... (the first runs the scheduler)")
    batch.add_argument("--ssh-config", default=None,
                       help="ssh: an OpenSSH-style config file for the connections (Port, "
                            "User, IdentityFile, UserKnownHostsFile; default ~/.ssh/config)")
    batch.add_argument("--remote-python", default=None,
                       help="python of the workers (default: this one for batch jobs)")
    batch.add_argument("--no-tls", action="store_true",
                       help="batch cluster without TLS (only on a trusted network)")
    sweep.add_argument("--chunk", type=int, default=None,
                       help="runs per Dask task (default: sized from the run time, ~0.5 s "
                            "of work each)")
    sweep.add_argument("--run-timeout", type=float, default=DEFAULT_RUN_TIMEOUT,
                       help="wall-clock limit of one run in s (default "
                            f"{DEFAULT_RUN_TIMEOUT:g}; inf: none): a run still running then "
                            'is stopped and recorded with status "timeout"')
    sweep.add_argument("--dry-run", action="store_true",
                       help="print the plan (runs, table, cluster, job script) and run nothing")


def _plan(args: argparse.Namespace, spec: Any) -> dict[str, Any]:
    section = dict(spec.cluster)
    if getattr(args, "cluster_config", None) is not None:
        section |= load_cluster_file(args.cluster_config)
    options = dict(kind=args.cluster, queue=args.queue, account=args.account,
                   walltime=args.walltime, cores=args.cores, memory=args.memory,
                   processes=args.processes, jobs=args.jobs, directives=args.job_directive,
                   prologue=args.job_prologue, python=args.remote_python,
                   interface=args.interface, shared_dir=args.shared_dir, log_dir=args.log_dir,
                   hosts=args.hosts, tls=False if args.no_tls else None,
                   ssh_config=args.ssh_config)
    plan = resolve(section, options)
    if plan["kind"] != "local" and args.scheduler is not None:
        raise SpecError(f"--scheduler and --cluster {plan['kind']}: give one or the other")
    if plan["kind"] != "local" and args.workers is not None:
        raise SpecError(f"--workers: only for the local cluster (with --cluster "
                        f"{plan['kind']}: --jobs, --cores, --processes)")
    return plan


def _dry_run(args: argparse.Namespace, spec: Any, plan: dict[str, Any], tls: TLSFiles) -> int:
    total = count_runs(spec)
    layout = next((task_layout(t) for t in iter_tasks(spec)), None)
    with open_table(args.out, write=False, layout=layout) as table:
        table.check()
        present = len(table.done_ids(repair=False))
    print(f"sweep: {total} runs in {args.spec}; {args.out} ({table.kind}) has {present} "
          f"run(s) already; nothing is run (--dry-run)")
    if args.scheduler is not None:
        if (warning := scheduler_warning(args.scheduler)) is not None:
            _log.warning(warning)
        secure = scheduler_security(args.scheduler, tls) is not None
        print(f"scheduler: {args.scheduler} ({'TLS' if secure else 'no TLS'}), not contacted")
    elif args.workers == 0:
        print("in this process, without Dask (--workers 0)")
    else:
        print(describe(plan, tls, shared_dir=str(Path(args.out).parent)))
    return 0


def cli_sweep(args: argparse.Namespace) -> int:
    """``prm-sync sweep``: run the spec's missing runs into the table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments: spec, out, scheduler, workers, retry_errors, series.

    Returns
    -------
    int
        0 when every run made completed; 1 when one stopped early (a status other than
        "completed": saturated, diverged, "timeout", "error"; its row says why); 2 without
        dask. Interrupted (SIGINT, SIGTERM) it raises `prm_sync.interrupts.Interrupted` after
        writing the rows of the runs finished (`prm_sync.cli.main` exits 130 or 143).

    Raises
    ------
    SpecError
        For a bad spec, a bad --workers, or a table of another version.

    Examples
    --------
    >>> import argparse, contextlib, io, pathlib, tempfile
    >>> from prm_sync.sweep import cli_sweep
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (tmp / "spec.toml").write_text("[fixed]\\nduration = 0.05\\n")
    >>> args = argparse.Namespace(spec=tmp / "spec.toml", out=tmp / "t.csv", scheduler=None,
    ...                           workers=0, retry_errors=False, series=None)
    >>> with contextlib.redirect_stdout(io.StringIO()) as out, \\
    ...         contextlib.redirect_stderr(io.StringIO()):
    ...     code = cli_sweep(args)
    >>> code, out.getvalue().split(" (")[0] == f"sweep: wrote 1 rows to {tmp / 't.csv'}"
    (0, True)
    """
    if args.workers is not None and args.workers < 0:
        raise SpecError(f"--workers {args.workers}: must be 0 (in process) or more")
    opts = vars(args)
    checked_run_timeout(opts.get("run_timeout", DEFAULT_RUN_TIMEOUT))  # before reading files
    spec = load_spec(args.spec)
    tls = TLSFiles(opts.get("tls_ca"), opts.get("tls_cert"), opts.get("tls_key"))
    plan = _plan(args, spec) if "cluster" in opts else {"kind": "local"}
    if plan["kind"] == "local" and args.scheduler is None and tls.given():
        raise SpecError("--tls-ca/--tls-cert/--tls-key: only with --scheduler tls://... or "
                        "--cluster slurm|pbs|ssh")
    if opts.get("dry_run"):
        return _dry_run(args, spec, plan, tls)
    cluster = None
    log = reporting.LogStream(_log)  # progress and messages: on stderr, silenced by -q
    if plan["kind"] != "local":
        shared = str(Path(args.out).parent.resolve())

        def cluster() -> Any:
            return start_cluster(plan, tls, shared, log=log)
    try:
        if args.workers != 0 or args.scheduler is not None or cluster is not None:
            import_distributed()
        summary = run_sweep(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                            retry_errors=args.retry_errors,
                            series_dir=getattr(args, "series", None), tls=tls,
                            cluster=cluster, chunk=opts.get("chunk"),
                            run_timeout=opts.get("run_timeout", DEFAULT_RUN_TIMEOUT), log=log)
    except DaskMissing as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    counts = ", ".join(f"{k}: {v}" for k, v in sorted(summary["statuses"].items()))
    # the result, on stdout (the runs' progress above went to stderr)
    print(f"sweep: wrote {summary['submitted']} rows to {args.out}"
          + (f" ({counts})" if counts else "")
          + f"; {summary['skipped']} were already there", flush=True)
    early = {s: n for s, n in summary["statuses"].items() if n and s != "completed"}
    if early:  # exit 1, as for every command where a run stopped early
        print(f"error: {sum(early.values())} of the {summary['submitted']} runs stopped early ("
              + ", ".join(f"{k}: {v}" for k, v in sorted(early.items()))
              + f"); their rows in {args.out} say why", file=sys.stderr)
    return 1 if early else 0


def cli_figures(args: argparse.Namespace) -> int:
    """``prm-sync sweep-figures``: the figures of a table, in each of args.format (default png).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments: table, out, metric, format.

    Returns
    -------
    int
        0.

    Raises
    ------
    SpecError
        If the table has no rows, is of another version, varies nothing, or a metric is not
        one of its columns.

    Examples
    --------
    >>> import argparse, pathlib, tempfile
    >>> from prm_sync.sweep import SpecError, cli_figures
    >>> empty = pathlib.Path(tempfile.mkdtemp()) / "empty.csv"
    >>> args = argparse.Namespace(table=empty, out=empty.parent, metric=None, format=None)
    >>> try:
    ...     cli_figures(args)
    ... except SpecError as exc:
    ...     print(str(exc).endswith("no rows to plot"))
    True
    """
    formats = getattr(args, "format", None) or ["png"]
    for path in draw_figures(args.table, args.out, args.metric or None,
                             formats):
        print(f"wrote {path}")
    return 0


def cli_export(args: argparse.Namespace) -> int:
    """``prm-sync sweep-export TABLE --out FILE``: the table as CSV or Parquet.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments: table, out and optionally export_format.

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    SpecError
        As `prm_sync.sweep.export.export_table`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> import argparse, contextlib, io
    >>> from prm_sync.sweep.cli import cli_export
    >>> from prm_sync.sweep.table import CsvTable
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> CsvTable(folder / "sweep.csv").write(rows)
    >>> args = argparse.Namespace(table=folder / "sweep.csv", out=folder / "copy.csv")
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = cli_export(args)
    >>> code, out.getvalue().split()[:2]
    (0, ['wrote', '2'])
    """
    n = export_table(args.table, args.out, getattr(args, "export_format", None))
    print(f"wrote {n} rows to {args.out}")
    return 0


__all__ = ["EXPORT_FORMATS", "add_sweep_options", "cli_export", "cli_figures", "cli_sweep"]
