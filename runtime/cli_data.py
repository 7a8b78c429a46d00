"""``prm-sync series RESULT --out FILE``: a saved result's time series as CSV or Parquet
(`prm_sync.cli` registers it)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .cli_common import CommandError
from .result_data import FORMATS, MissingExtra, columns, series_format, write_csv


def add_series(sub: Any) -> None:
    """Add the ``series`` subcommand to the command line's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        ``parser.add_subparsers()`` of `prm_sync.cli.build_parser`.

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.cli_data import add_series
    >>> parser = argparse.ArgumentParser(prog="prm-sync")
    >>> add_series(parser.add_subparsers(dest="command"))
    >>> parser.parse_args(["series", "run.npz", "--out", "run.csv"]).out
    'run.csv'
    """
    p = sub.add_parser(
        "series", help="a saved result's time series as CSV or Parquet (one column per "
        "component, with units)",
        description="Write the time series of a result saved by `prm-sync simulate` (or "
        "SimulationResult.save, or `sweep --series`) as a table: the time t [s] first, then "
        "one column per component named SERIES_COMPONENT [UNIT] (X_z [m], tau_a_1 [N], "
        "theta_hat_m_platform [kg], ...), the columns of SimulationResult.to_dataframe. CSV "
        "needs nothing more; Parquet needs pyarrow (pip install 'prm-sync[parquet]').")
    p.add_argument("result", type=Path, metavar="RESULT",
                   help="a result .npz (e.g. results/smc.npz)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="the file to write: .csv, .parquet or .pq; - writes CSV to stdout")
    p.add_argument("--format", dest="series_format", choices=sorted(set(FORMATS.values())),
                   default=None, help="csv or parquet (default: from --out's name)")
    p.set_defaults(func=cmd_series)


def cmd_series(args: argparse.Namespace) -> int:
    """``prm-sync series RESULT --out FILE``: a result's time series as CSV or Parquet.

    See `prm_sync.SimulationResult.write_series`; ``--out -`` writes the CSV to stdout.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`prm_sync.cli.build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    CommandError
        For a format the name does not tell, Parquet to stdout or without pyarrow.
    prm_sync.ModelError
        If RESULT is not a readable result.

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync import simulate
    >>> from prm_sync.cli import main
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> simulate(duration=0.05).save(folder / "run.npz")
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["series", str(folder / "run.npz"), "--out", str(folder / "run.csv")])
    >>> code, out.getvalue().split(" (")[0] == f"wrote {folder / 'run.csv'}"
    (0, True)
    """
    from .results import SimulationResult

    to_stdout = args.out == "-"
    out = Path(args.out)
    try:
        fmt = "csv" if to_stdout and args.series_format is None else series_format(
            out, args.series_format)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    if to_stdout and fmt != "csv":
        raise CommandError("--out -: only CSV goes to stdout; give a file for Parquet")
    if not to_stdout and out.is_dir():
        raise CommandError(f"--out {out}: is a directory (give the file to write)")
    if not to_stdout and not out.parent.is_dir():
        raise CommandError(f"--out {out}: no directory {out.parent}")
    result = SimulationResult.load(args.result)
    if to_stdout:
        write_csv(result, sys.stdout)
        return 0
    try:
        result.write_series(out, fmt)
    except MissingExtra as exc:
        raise CommandError(f"--out {out}: {exc}") from None
    print(f"wrote {out} ({len(result.t)} samples, {len(columns(result)) + 1} columns, {fmt})")
    return 0
