"""The sweep table: `open_table` opens one of either format behind one interface
(`tableformat.Table`: check, done_ids, selection, write, iter_rows, close), which the sweep,
resume, figures and export use; `read_table` reads one whole, `locked` keeps a second sweep
from writing it at the same time.

Two formats, the same rows (`tableformat`): a CSV file (`csvtable`) and an SQLite database
(`db`, for ``--out`` names ending in .sqlite, .sqlite3 or .db, or any file that is one). A
resume streams the table (the run ids kept as 8-byte integers), it never loads it whole.

The names of the formats' modules are here too (``from prm_sync.sweep.table import COLUMNS,
CsvTable``), where they were before the table was split into them.
"""

from __future__ import annotations

import contextlib
import importlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

# re-exported (X as X): the names this module held before the formats were split out
from .csvtable import MAX_REASON as MAX_REASON
from .csvtable import CsvTable as CsvTable
from .csvtable import appender as appender
from .db import SqliteTable as SqliteTable
from .db import is_sqlite
from .errors import TableError as TableError
from .tableformat import COLUMNS as COLUMNS
from .tableformat import MASSES as MASSES
from .tableformat import METRICS as METRICS
from .tableformat import RETRIED as RETRIED
from .tableformat import STATUS_COLUMNS as STATUS_COLUMNS
from .tableformat import STATUSES as STATUSES
from .tableformat import TIMEOUT as TIMEOUT
from .tableformat import Layout as Layout
from .tableformat import Selection as Selection
from .tableformat import Table as Table
from .tableformat import cell as cell
from .tableformat import has_result as has_result
from .tableformat import known_status as known_status
from .tableformat import latest_rows as latest_rows
from .tableformat import resolve_duplicates as resolve_duplicates
from .tableformat import select_rows as select_rows
from .tableformat import short as short


def open_table(path: str | Path, write: bool = True, layout: Layout | None = None) -> Table:
    """The table at a path, of either format, behind one interface (`tableformat.Table`).

    An `prm_sync.sweep.db.SqliteTable` for an SQLite file or an .sqlite, .sqlite3 or .db
    name, else a `prm_sync.sweep.csvtable.CsvTable`.

    Parameters
    ----------
    path : str or Path
        The table.
    write : bool, optional
        False opens an SQLite table read-only.
    layout : Layout, optional
        The columns the table must have (a sweep's robot's, `tableformat.layout_for`);
        default: its own (the built-in robot's for a new table).

    Returns
    -------
    Table
        A CsvTable or an SqliteTable.

    Examples
    --------
    >>> from prm_sync.sweep.table import open_table
    >>> open_table("results/sweep.db").kind, open_table("results/sweep.csv").kind
    ('sqlite', 'csv')
    """
    if is_sqlite(path):
        return SqliteTable(path, create=write, layout=layout)
    return CsvTable(path, layout)


def read_table(path: str | Path, repair: bool = False
               ) -> tuple[list[str] | None, list[dict[str, str]]]:
    """The header and rows of a sweep table, every row as written (see `latest_rows`).

    A last line cut short by an interrupted write is left out (with repair=True also
    removed from the file); any other line that is not a whole row is an error.

    Parameters
    ----------
    path : str or Path
        The table (CSV or SQLite).
    repair : bool, optional
        Truncate a CSV file before a cut-off last line.

    Returns
    -------
    tuple of (list of str or None, list of dict)
        The header and the rows (as strings); (None, []) if the file does not exist or is
        empty.

    Raises
    ------
    TableError
        If the file is not UTF-8 text, repeats its header (two writers without the lock),
        or has a line that is not a whole row.

    Examples
    --------
    >>> from prm_sync.sweep import read_table
    >>> read_table("no-such-table.csv")
    (None, [])
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return None, []
    with open_table(path, write=False) as t:
        header = t.header()
        if header is None:
            return None, []
        rows = list(t.iter_rows())
        if repair and isinstance(t, CsvTable):
            t.drop_torn_tail()
    return header, rows


@contextlib.contextmanager
def locked(path: str | Path, log: TextIO | None = None) -> Iterator[None]:
    """Hold an exclusive lock on the table (a ``<table>.lock`` file beside it) for a sweep.

    A second sweep of the same table waits until the first is done, then reads what it
    wrote, so no run is written twice and the header once. fcntl.flock on POSIX, msvcrt's
    lock of the file's first byte on Windows.

    Parameters
    ----------
    path : str or Path
        The table (its folder is created).
    log : text stream, optional
        Where to say that the lock is waited for.

    Yields
    ------
    None
        While the lock is held.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.table import locked
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> with locked(table):
    ...     (table.parent / "sweep.csv.lock").exists()
    True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(path.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl: Any = importlib.import_module("fcntl")
        except ImportError:  # Windows
            msvcrt: Any = importlib.import_module("msvcrt")

            def lock(wait: bool) -> None:
                os.lseek(fd, 0, os.SEEK_SET)
                if not wait:
                    try:
                        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
                    except OSError:
                        raise BlockingIOError from None
                    return
                while True:  # LK_LOCK gives up after 10 s
                    try:
                        msvcrt.locking(fd, msvcrt.LK_LOCK, 1)
                        return
                    except OSError:
                        continue
        else:
            def lock(wait: bool) -> None:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        try:
            lock(wait=False)
        except BlockingIOError:
            if log is not None:
                print(f"sweep: another sweep is writing {path}; waiting for it to finish",
                      file=log, flush=True)
            lock(wait=True)
        yield
    finally:
        os.close(fd)  # releases the lock
