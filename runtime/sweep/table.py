"""The sweep table: its columns, reading it (with repair of a cut-off last line), appending rows.

Two formats, the same rows: a CSV file (here) and an SQLite database (`db`, for ``--out``
names ending in .sqlite, .sqlite3 or .db, or any file that is one). `open_table` gives either
behind one interface (done_ids, write, iter_rows), which the sweep, resume, figures and export
use; a resume streams the table (the run ids kept as 8-byte integers), it never loads it whole.

One row per run: `run_id` (a hash of every setting, the seed and the robot configuration),
every setting, the seed, how the run ended (`status` is "completed", the C status name such as
PRM_ERR_SATURATED for a run that stopped early, or "error" with the exception in `reason` when
the task raised), and the summary metrics of `prm_sync.report.metrics`: columns
`{quantity}_{component}_{rms|max}_{all|last4s}` in the units of the report (mm, mrad, N; eps and
e* are 1e3 times a mix of m and rad; axis labels in `METRICS`), then the final mass estimates
and the plant's true masses (kg). Rows are written and flushed as runs complete, in completion
order.

A run id present more than once (one policy for the sweep's resume, sweep-export and
sweep-figures, `resolve_duplicates`): rows that are the same in every column but elapsed_s
count as one row; an error or timeout row followed by a later row of its run (a retry,
--retry-errors) is superseded by it; any other two rows of one run id are an error (TableError
naming the table, the run id and both rows), since the table cannot say which one is right.

A CSV table is appended to, one line per row. A write cut short (a killed sweep, a full disk)
can leave only its last line incomplete: a last line that is not a whole row is dropped (the
next sweep truncates the file to the rows before it and runs that run again). Any other line
that is not a whole row (garbage, NUL bytes, an unknown status, a field beyond the csv
module's limit) is refused with a TableError naming the file and line: the table was changed
by something other than a sweep, and no row of it is silently counted or dropped.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import json
import os
import re
from array import array
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..report import LAST_WINDOW, QUANTITIES
from .ids import IdSet
from .settings import SETTINGS
from .spec import SpecError

#: eps = H e and e* mix the z error (m) with the angle errors (rad): both scaled by 1e3.
_UNIT_TEX = {"mm|mrad": r"$10^{-3}$, m and rad mixed"}
_QUANTITY_TEX = {"e": "e", "eps": r"\varepsilon", "e_star": "e^*", "joint_error": "q_d - q",
                 "force_error": r"\tau_a - \tau_{a,d}"}
MASSES = ("m_platform", "m_lower_1", "m_upper_1")
#: The status of a run that reached the sweep's wall-clock limit per run (run_timeout).
TIMEOUT = "timeout"
#: Statuses of rows that --retry-errors runs again and that a later row of the run supersedes.
RETRIED = ("error", TIMEOUT)


def has_result(status: str, stop_time: Any) -> bool:
    """Whether a row has a stop time and metrics: not an error row, nor a timeout row of a
    run that did not return (a timeout row of a stopped simulation has them).

    Parameters
    ----------
    status : str
        The row's status column.
    stop_time : float, str or None
        The row's stop_time column ("" or None when the run left none).

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.sweep.table import has_result
    >>> has_result("completed", 8.0), has_result("error", ""), has_result("timeout", "")
    (True, False, False)
    >>> has_result("timeout", 12.5)
    True
    """
    return status != "error" and not (status == TIMEOUT and stop_time in ("", None))


def _metric_columns() -> dict[str, str]:
    """Metric column -> axis label with unit."""
    out = {}
    for name, _, comps, _, units in QUANTITIES:
        for comp, unit in zip(comps, units):
            unit = _UNIT_TEX.get(unit, unit)
            sub = rf"\{comp}" if comp in ("alpha", "beta") else comp
            for window in ("all", "last4s"):
                when = "over the run" if window == "all" else f"last {LAST_WINDOW:g} s"
                for stat in ("rms", "max"):
                    what = "RMS" if stat == "rms" else "max |.|"
                    tex = rf"$({_QUANTITY_TEX[name]})_{{{sub}}}$"
                    out[f"{name}_{comp}_{stat}_{window}"] = f"{what} {tex}, {when} ({unit})"
    for m in MASSES:
        out[f"{m}_hat"] = f"final estimate {m} (kg)"
    for m in MASSES:
        out[f"{m}_true"] = f"plant {m} (kg)"
    return out


#: Metric column -> axis label with unit.
METRICS = _metric_columns()
STATUS_COLUMNS = ("status", "status_code", "reason", "stop_time")
COLUMNS = ("run_id", *SETTINGS, "seed", *STATUS_COLUMNS, *METRICS, "elapsed_s")


def cell(v: Any) -> Any:
    """A value as written to the table: vectors as JSON lists, numpy scalars as Python ones.

    Parameters
    ----------
    v : object
        A setting or metric value.

    Returns
    -------
    object
        What the CSV writer gets.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.sweep.table import cell
    >>> cell([1, 2.5]), cell(np.float64(0.5)), cell("smc")
    ('[1.0, 2.5]', 0.5, 'smc')
    """
    if isinstance(v, (list, tuple, np.ndarray)):
        return json.dumps([float(x) for x in v])
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def short(v: Any) -> str:
    """A setting value, shortened for progress lines and legends.

    Parameters
    ----------
    v : object
        A setting value (float, list of floats or str).

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.sweep.table import short
    >>> short(0.123456789), short([1.0, 2.0])
    ('0.123457', '[1,2]')
    """
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ",".join(f"{x:.4g}" for x in v) + "]"
    return str(v)


class TableError(SpecError):
    """A sweep table that cannot be used as it is (the message names the file, and the line or
    the run id where that says more). A `SpecError`, as the spec's errors are.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.table import TableError, read_table
    >>> bad = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = bad.write_bytes(b"\\xff\\xfe")
    >>> try:
    ...     read_table(bad)
    ... except TableError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    not a sweep table (not UTF-8 text at byte 0)
    """


#: The statuses a sweep writes besides the C status names (``PRM_...``, `prm_sync.status_name`).
STATUSES = ("completed", "error", TIMEOUT)
_C_STATUS = re.compile(r"PRM_[A-Z][A-Z0-9_]*")
_RUN_ID = re.compile(r"[0-9a-f]{16}")
_RUN_ID_PREFIX = re.compile(r"[0-9a-f]{1,16}")
#: The longest reason a CSV table stores (the csv module reads fields up to 131,072 characters).
MAX_REASON = 4000


def known_status(status: str) -> bool:
    """Whether a sweep writes this status: completed, error, timeout or a C status name.

    Parameters
    ----------
    status : str
        A row's status column.

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.sweep.table import known_status
    >>> known_status("completed"), known_status("PRM_ERR_SATURATED"), known_status("done")
    (True, True, False)
    """
    return status in STATUSES or _C_STATUS.fullmatch(status) is not None


def resolve_duplicates(ids: np.ndarray, retried: np.ndarray, digests: np.ndarray | None,
                       source: str | Path = "rows",
                       where: Callable[[list[int]], list[str]] | None = None) -> np.ndarray:
    """Which rows count, by the one policy of the sweep, sweep-export and sweep-figures.

    A run id present more than once: rows that are the same (equal `digests`: every column
    but elapsed_s) count as one, the last; a row that is an error or timeout row (`retried`)
    is superseded by a later row of its run (a retry); any other two rows of one run id are
    refused, since the table cannot say which is right.

    Parameters
    ----------
    ids : ndarray of uint64
        The run id of every row, in table order.
    retried : ndarray of bool
        Whether each row is an error or timeout row.
    digests : ndarray of int64 or None
        A digest of each row's content but elapsed_s (None: every row differs).
    source : str or Path, optional
        The table, for the message.
    where : callable, optional
        Row indices -> their places ("line 12"), for the message (default "row i+1").

    Returns
    -------
    ndarray of bool
        Per row, whether it counts; each run id has exactly one row that counts.

    Raises
    ------
    TableError
        For two different rows of one run id: it names the table, the run id and the rows.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.sweep.table import resolve_duplicates
    >>> ids = np.array([1, 2, 1, 2], dtype=np.uint64)
    >>> retried = np.array([True, False, False, False])
    >>> digests = np.array([10, 20, 30, 20])           # run 2 twice, the same
    >>> resolve_duplicates(ids, retried, digests).tolist()
    [False, False, True, True]
    >>> try:
    ...     resolve_duplicates(ids, retried, np.array([10, 20, 30, 21]), "t.csv")
    ... except ValueError as exc:
    ...     print(str(exc)[:52])
    t.csv: run 0000000000000002 has two different rows (
    """
    ids = np.asarray(ids, dtype=np.uint64)
    keep = np.ones(ids.size, dtype=bool)
    if ids.size < 2:
        return keep
    order = np.argsort(ids, kind="stable")
    pairs = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    earlier, later = order[pairs], order[pairs + 1]  # two rows of a run, in table order
    fine = np.asarray(retried, dtype=bool)[earlier]
    if digests is not None:
        d = np.asarray(digests)
        fine |= d[earlier] == d[later]
    if not fine.all():  # named at the row where it shows, as a reader of the table sees it
        bad = np.flatnonzero(~fine)
        k = bad[np.argmin(later[bad])]
        rows = [int(earlier[k]), int(later[k])]
        places = where(rows) if where is not None else [f"row {i + 1}" for i in rows]
        raise TableError(
            f"{source}: run {int(ids[rows[1]]):016x} has two different rows ({places[0]} and "
            f"{places[1]}): a run id may appear twice only with the same content (but for "
            "elapsed_s), or after an error or timeout row that a retry superseded; keep the "
            "right one of them (or write to another --out)")
    keep[earlier] = False
    return keep


class Selection:
    """The rows of a table that count (`resolve_duplicates`), from one pass over it.

    Parameters
    ----------
    keep : ndarray of bool
        Per row, in the order of ``iter_rows``, whether it counts.
    ids : ndarray of uint64
        The run ids of the rows that count.
    retried : ndarray of bool
        Whether each of those is an error or timeout row.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.sweep.table import Selection
    >>> s = Selection(np.array([False, True]), np.array([7], np.uint64), np.array([False]))
    >>> len(s), s.done(retry_errors=True).tolist()
    (1, [7])
    """

    def __init__(self, keep: np.ndarray, ids: np.ndarray, retried: np.ndarray) -> None:
        self.keep, self.ids, self.retried = keep, ids, retried

    def __len__(self) -> int:
        return int(self.ids.size)

    def done(self, retry_errors: bool = False) -> np.ndarray:
        """The run ids that need no run: all, or (retry_errors) those not an error or timeout.

        Parameters
        ----------
        retry_errors : bool, optional
            Leave out the runs whose row is an error or timeout row.

        Returns
        -------
        ndarray of uint64

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.sweep.table import Selection
        >>> s = Selection(np.ones(2, bool), np.array([1, 2], np.uint64), np.array([True, False]))
        >>> s.done().tolist(), s.done(retry_errors=True).tolist()
        ([1, 2], [2])
        """
        return self.ids[~self.retried] if retry_errors else self.ids


def select_rows(source: str | Path, ids: array, retried: array, digests: array | None,
                where: Callable[[list[int]], list[str]] | None = None) -> Selection:
    """The `Selection` of a table read into arrays (`resolve_duplicates` on them).

    Parameters
    ----------
    source : str or Path
        The table, for messages.
    ids : array.array of "Q"
        The run ids, in table order.
    retried : array.array of "b"
        Whether each row is an error or timeout row.
    digests : array.array of "q" or None
        Each row's content digest (None: rows of one run id always differ).
    where : callable, optional
        As in `resolve_duplicates`.

    Returns
    -------
    Selection

    Examples
    --------
    >>> from array import array
    >>> from prm_sync.sweep.table import select_rows
    >>> s = select_rows("t.csv", array("Q", [5, 5]), array("b", [1, 0]), None)
    >>> s.keep.tolist(), s.ids.tolist()
    ([False, True], [5])
    """
    a = np.frombuffer(ids, dtype=np.uint64) if len(ids) else np.zeros(0, np.uint64)
    r = np.frombuffer(retried, dtype=np.int8).astype(bool) if len(retried) else np.zeros(0, bool)
    d = None if digests is None else (np.frombuffer(digests, dtype=np.int64) if len(digests)
                                      else np.zeros(0, np.int64))
    keep = resolve_duplicates(a, r, d, source, where)
    return Selection(keep, a[keep], r[keep])


def read_table(path: str | Path, repair: bool = False) -> tuple[list[str] | None, list[dict]]:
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
        if repair and t.kind == "csv":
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


def _row_digest(row: dict) -> int:
    """A digest of a row as a dict (all but elapsed_s), for resolve_duplicates."""
    return hash(json.dumps({k: cell(v) for k, v in row.items() if k != "elapsed_s"},
                           sort_keys=True, default=str))


def latest_rows(rows: Iterable[dict]) -> list[dict]:
    """One row per run id, by the policy of `resolve_duplicates` (a retried run supersedes its
    error row; the same row twice counts once).

    Parameters
    ----------
    rows : iterable of dict
        Rows with a "run_id" (and a "status").

    Returns
    -------
    list of dict
        The row that counts of each run id, in table order.

    Raises
    ------
    TableError
        For two different rows of one run id.

    Examples
    --------
    >>> from prm_sync.sweep import latest_rows
    >>> rows = [{"run_id": "a", "status": "error"}, {"run_id": "b", "status": "completed"},
    ...         {"run_id": "a", "status": "completed"}]
    >>> [(r["run_id"], r["status"]) for r in latest_rows(rows)]
    [('b', 'completed'), ('a', 'completed')]
    """
    rows = list(rows)
    number: dict[str, int] = {}
    ids = np.array([number.setdefault(r["run_id"], len(number)) for r in rows], dtype=np.uint64)
    retried = np.array([r.get("status") in RETRIED for r in rows], dtype=bool)
    digests = np.array([_row_digest(r) for r in rows], dtype=np.int64)
    keep = resolve_duplicates(ids, retried, digests)
    return [r for r, k in zip(rows, keep) if k]


@contextlib.contextmanager
def appender(path: str | Path, header: bool) -> Iterator[Callable[[dict], None]]:
    """Open the table for appending (creating its folder): `CsvTable.write` one row at a time.

    Parameters
    ----------
    path : str or Path
        The table.
    header : bool
        Unused: the header is written when the table is new (kept for compatibility).

    Yields
    ------
    callable
        write(row): writes the row's `COLUMNS` (missing ones empty) and flushes.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.table import appender
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> with appender(table, header=True) as write:
    ...     write({"run_id": "0123456789abcdef", "status": "error"})
    >>> len(table.read_text().splitlines())
    2
    """
    with CsvTable(path) as table:
        yield lambda row: table.write([row])


_INT_COLUMNS = ("seed", "status_code")
_FLOAT_COLUMNS = ("stop_time", *METRICS, "elapsed_s")
_STATUS, _SEED, _STATUS_CODE, _STOP_TIME = (
    COLUMNS.index(k) for k in ("status", "seed", "status_code", "stop_time"))
_FLOAT_INDEX = tuple(COLUMNS.index(k) for k in _FLOAT_COLUMNS)
_ELAPSED = COLUMNS.index("elapsed_s")
assert _ELAPSED == len(COLUMNS) - 1  # the digest of a CSV row is that of fields[:-1]
_HEADER_LINE = ",".join(COLUMNS) + "\n"


def _problem(fields: list[str]) -> str | None:
    """Why a row read from a table was not written whole by a sweep, checked by its
    structure (every field there, a run id, a status a sweep writes, integer seed and
    status code), or None. The last line of a file is checked in full (_last_problem)."""
    if len(fields) != len(COLUMNS):
        return f"has {len(fields)} fields, not the {len(COLUMNS)} of a row"
    if _RUN_ID.fullmatch(fields[0]) is None:
        return f"has run_id {fields[0][:40]!r}, not 16 hexadecimal digits"
    if not known_status(fields[_STATUS]):
        return (f"has status {fields[_STATUS][:40]!r}, which a sweep does not write "
                f"(expected {', '.join(STATUSES)} or a PRM_ status name)")
    for i in (_SEED, _STATUS_CODE):
        try:
            int(fields[i])
        except ValueError:
            return f"has {COLUMNS[i]} {fields[i][:40]!r}, not an integer"
    return None


def _last_problem(fields: list[str]) -> str | None:
    """_problem, and every number of the row parses (a stopped run's metrics may be empty)."""
    why = _problem(fields)
    if why is not None:
        return why
    finished = has_result(fields[_STATUS], fields[_STOP_TIME])
    for i in _FLOAT_INDEX:
        v = fields[i]
        if v != "" or (finished and i != _ELAPSED):
            try:
                float(v)
            except ValueError:
                return f"has {COLUMNS[i]} {v[:40]!r}, not a number"
    return None


class _Source:
    """The decoded lines of a binary file, for csv.reader, noting per record (reset) what is
    wrong with its bytes: NUL bytes, bytes that are not UTF-8, a line over MAX_LINE."""

    MAX_LINE = 1 << 20

    def __init__(self, f: Any) -> None:
        self.f = f
        self.offset = 0            # of the next line
        self.problem: str | None = None
        self.cut_char = False      # the bytes end in the middle of a UTF-8 character
        self.newline = True        # the last line read ended with a newline

    def reset(self) -> None:
        self.problem, self.cut_char = None, False

    def __iter__(self) -> _Source:
        return self

    def __next__(self) -> str:
        raw = self.f.readline(self.MAX_LINE)
        if not raw:
            raise StopIteration
        start, self.offset = self.offset, self.offset + len(raw)
        self.newline = raw.endswith(b"\n")
        if len(raw) == self.MAX_LINE and not self.newline:
            self.problem = self.problem or f"is longer than {self.MAX_LINE} bytes"
        if b"\x00" in raw:
            self.problem = self.problem or "holds NUL bytes"
        try:
            return str(raw.decode("utf-8"))
        except UnicodeDecodeError as exc:
            if exc.reason == "unexpected end of data" and not self.newline:
                self.cut_char = True
            self.problem = self.problem or (f"is not UTF-8 text (at byte {start + exc.start} "
                                            "of the file)")
            return str(raw.decode("utf-8", "replace"))


class CsvTable:
    """A CSV sweep table (see the module docstring): appended to, streamed for resumes.

    Parameters
    ----------
    path : str or Path
        The CSV file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> from prm_sync.sweep.table import CsvTable
    >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
    >>> table.write(rows)
    >>> table.kind, len(table.done_ids())
    ('csv', 2)
    """

    kind = "csv"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: TextIO | None = None
        self._writer: Any = None
        #: (line, byte offset) of a last line cut short, found by the last full read
        self.torn: tuple[int, int] | None = None

    def __enter__(self) -> CsvTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file or connection (the table stays usable: it reopens on use).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> table = open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.close()
        >>> table.header() is None
        True
        """
        if self._file is not None:
            self._file.close()
            self._file = None

    def _fail(self, line: int, why: str) -> TableError:
        return TableError(f"{self.path}: line {line} {why}: it is not a row a sweep writes "
                          "(the table was changed by something else); fix or remove that "
                          "line, or write to another --out")

    def header(self) -> list[str] | None:
        """The columns of the table.

        Returns
        -------
        list of str or None
            `prm_sync.sweep.table.COLUMNS` for a table of this version; None for one that does
            not exist yet, is empty, or holds only the start of the header line (a sweep
            killed while creating it).

        Raises
        ------
        TableError
            If the first line is not UTF-8 text.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> from prm_sync.sweep.table import COLUMNS
        >>> table.header() == list(COLUMNS), table.header()[0]
        (True, 'run_id')
        """
        if not self.path.exists() or self.path.stat().st_size == 0:
            return None
        with open(self.path, "rb") as f:
            raw = f.readline(1 << 20)
        try:
            first = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise TableError(f"{self.path}: not a sweep table (not UTF-8 text at byte "
                             f"{exc.start})") from None
        if not first.endswith("\n") and _HEADER_LINE.startswith(first):
            return None  # the header line cut short: nothing was written after it
        return next(csv.reader([first]), None) or None

    def check(self) -> None:
        """Check that this is (or can become) a sweep table of this version.

        Raises
        ------
        TableError
            If its columns differ (write to another ``--out``).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> table.check()
        """
        header = self.header()
        if header is not None and header != list(COLUMNS):
            raise TableError(f"{self.path}: not a sweep table of this version (its columns "
                             "differ); write to another --out")

    def records(self, full: bool = False) -> Iterator[tuple[int, list[str]]]:
        """The rows as (line number, fields), in file order, each checked.

        Every line but the last must be a whole row (its structure: `_problem`; with `full`
        every number too); the last, checked in full, is left out when it is the start of a
        row cut short (`torn` then holds its line and offset), else refused. Blank lines
        are skipped.

        Parameters
        ----------
        full : bool, optional
            Check that every number of every row parses (figures and export read them).

        Yields
        ------
        tuple of (int, list of str)

        Raises
        ------
        TableError
            For a line that is not a whole row, a repeated header, a field beyond the csv
            module's limit, or a table of another version.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> with open(table.path, "a") as f:
        ...     _ = f.write(rows[0]["run_id"][:5])           # a write cut short
        >>> [line for line, _ in table.records()], table.torn[0]
        ([2], 3)
        """
        self.torn = None
        header = self.header()
        if header is None:
            return
        if header != list(COLUMNS):
            raise TableError(f"{self.path}: not a sweep table of this version (its columns "
                             "differ)")
        check = _last_problem if full else _problem
        with open(self.path, "rb") as f:
            src = _Source(f)
            reader = csv.reader(src)
            pending: tuple[int, list[str], str | None, int, bool] | None = None
            first = True
            while True:
                src.reset()
                start = src.offset
                try:
                    fields = next(reader)
                except StopIteration:
                    break
                except csv.Error as exc:
                    raise TableError(f"{self.path}: line {reader.line_num}: {exc} (not a "
                                     "row a sweep writes)") from None
                if first:
                    first = False
                    continue
                if not fields and src.problem is None:
                    continue
                if fields == header:
                    raise TableError(f"{self.path}: line {reader.line_num} repeats the header "
                                     "(two sweeps wrote this table at once?): it cannot be "
                                     "trusted")
                if pending is not None:
                    line, previous, why, _, _ = pending
                    if why is not None:
                        raise self._fail(line, why)
                    yield line, previous
                pending = (reader.line_num, fields, src.problem or check(fields), start,
                           src.cut_char)
            if pending is None:
                return
            line, fields, why, start, cut_char = pending
            if why is None:
                why = _last_problem(fields) if not full else None
            if why is None and not src.newline:
                why = "has no newline at its end"
            if why is None:
                yield line, fields
                return
            # a write cut short leaves the start of a row: a run id, or a part of one
            bytes_ok = src.problem is None or (cut_char and "UTF-8" in src.problem)
            if bytes_ok and fields and _RUN_ID_PREFIX.fullmatch(fields[0]) is not None:
                self.torn = (line, start)
                return
            raise self._fail(line, why)

    def drop_torn_tail(self) -> bool:
        """Remove a last line cut short (found by the last full read, `records`), by
        truncating the file before it: the rows before it stay as they are.

        Returns
        -------
        bool
            Whether a line was removed.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.drop_torn_tail()
        False
        """
        if self.torn is None:
            return False
        self.close()
        os.truncate(self.path, self.torn[1])
        self.torn = None
        return True

    def _tail_problem(self) -> int | None:
        """Where the last line starts if it is a row cut short (or the header cut short:
        0), else None; reads the end of the file only."""
        size = self.path.stat().st_size
        with open(self.path, "rb") as f:
            begin = max(0, size - (1 << 20))
            f.seek(begin)
            data = f.read()
        if begin == 0 and not data.endswith(b"\n") and _HEADER_LINE.encode().startswith(data):
            return 0
        cut = data.rfind(b"\n", 0, len(data) - 1)
        if cut < 0:
            return None  # only the header, or a last line too long to be a row: records decides
        last = data[cut + 1:]
        fields = next(csv.reader([last.decode("utf-8", "replace")]), [])
        if last.endswith(b"\n") and _last_problem(fields) is None:
            return None
        if fields and _RUN_ID_PREFIX.fullmatch(fields[0]) is not None and b"\x00" not in last:
            return begin + cut + 1
        return None

    def selection(self, columns: Iterable[str] = (),
                  each: Callable[[dict[str, str]], None] | None = None) -> Selection:
        """The rows that count (`resolve_duplicates`), in one pass; a last line cut short is
        left out (`torn`).

        Parameters
        ----------
        columns : iterable of str, optional
            Columns to pass to `each`.
        each : callable, optional
            Called with every row's `columns` (as text), in table order.

        Returns
        -------
        Selection

        Raises
        ------
        TableError
            As `records`, and for two different rows of one run id.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows + rows)                      # the same row twice: one row
        >>> table.selection().keep.tolist()
        [False, True]
        """
        ids, retried, digests = array("Q"), array("b"), array("q")
        index = [(k, COLUMNS.index(k)) for k in columns]
        for _, fields in self.records():
            ids.append(int(fields[0], 16))
            retried.append(fields[_STATUS] in RETRIED)
            digests.append(hash(tuple(fields[:-1])))
            if each is not None:
                each({k: fields[i] for k, i in index})
        return select_rows(self.path, ids, retried, digests, self._lines_of)

    def _lines_of(self, rows: list[int]) -> list[str]:
        """The lines of some rows (indices in table order), for messages."""
        want, found = set(rows), {}
        for i, (line, _) in enumerate(self.records()):
            if i in want:
                found[i] = f"line {line}"
        return [found.get(i, f"row {i + 1}") for i in rows]

    def done_ids(self, retry_errors: bool = False, repair: bool = True) -> IdSet:
        """The run ids that have a row (that counts: `resolve_duplicates`).

        Parameters
        ----------
        retry_errors : bool, optional
            Count only the runs whose row is not an error or a timeout.
        repair : bool, optional
            Truncate the file before a last line cut short (`drop_torn_tail`). The table is
            read once, line by line (its structure; the last line in full).

        Returns
        -------
        IdSet
            The ids as integers (`prm_sync.sweep.ids.id_int`).

        Raises
        ------
        TableError
            As `selection`.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> from prm_sync.sweep.ids import id_int
        >>> ids = table.done_ids()
        >>> len(ids), id_int(rows[0]["run_id"]) in ids
        (2, True)
        """
        selected = self.selection()
        if repair:
            self.drop_torn_tail()
        out = IdSet()
        out.add_array(selected.done(retry_errors))
        return out

    def write(self, rows: list[dict]) -> None:
        """Write rows (the header first, for a new table) and flush.

        Before the first write to an existing file, a last line cut short (a sweep killed
        while writing it) is removed, so that no row is glued to it. A reason longer than
        `MAX_REASON` characters is cut there, newlines in a cell become spaces (one line
        per row).

        Parameters
        ----------
        rows : list of dict
            Rows of `prm_sync.sweep.runs.run_one` (column -> value).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> sum(1 for _ in table.iter_rows())
        2
        """
        if self._file is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.path.exists() and self.path.stat().st_size:
                start = self._tail_problem()
                if start is not None:
                    os.truncate(self.path, start)
            new = self.header() is None
            if new and self.path.exists():
                os.truncate(self.path, 0)
            self._file = open(self.path, "a", newline="", encoding="utf-8")
            self._writer = csv.writer(self._file, lineterminator="\n")
            if new:
                self._writer.writerow(COLUMNS)
        self._writer.writerows([_text_cell(row.get(k, "")) for k in COLUMNS] for row in rows)
        self._file.flush()

    def iter_rows(self, columns: Iterable[str] | None = None) -> Iterator[dict[str, str]]:
        """The rows, as the CSV's text cells, one at a time, in the order they were written
        (all of them: `selection` says which count).

        Parameters
        ----------
        columns : iterable of str, optional
            Only these columns (default: all).

        Yields
        ------
        dict of str to str

        Raises
        ------
        SpecError or TableError
            For an unknown column, or a line that is not a whole row (`records` with
            full=True).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.table import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> [r["noise"] for r in table.iter_rows(["noise"])]
        ['0.0', '5.0']
        """
        keep = list(columns) if columns is not None else list(COLUMNS)
        unknown = [k for k in keep if k not in COLUMNS]
        if unknown:
            raise SpecError(f"{self.path}: no column {unknown[0]!r}")
        index = [COLUMNS.index(k) for k in keep]
        for _, fields in self.records(full=True):
            yield {k: fields[i] for k, i in zip(keep, index)}


def _text_cell(v: Any) -> Any:
    """cell(), with strings on one line and a reason of at most MAX_REASON characters."""
    v = cell(v)
    if isinstance(v, str):
        if "\n" in v or "\r" in v:
            v = " ".join(v.split())
        if len(v) > MAX_REASON:
            v = v[:MAX_REASON - 3] + "..."
    return v


def open_table(path: str | Path, write: bool = True) -> Any:
    """The table at a path, of either format, behind one interface.

    An `prm_sync.sweep.db.SqliteTable` for an SQLite file or an .sqlite, .sqlite3 or .db
    name, else a `CsvTable`. Either has check, done_ids, selection, write, iter_rows and
    close.

    Parameters
    ----------
    path : str or Path
        The table.
    write : bool, optional
        False opens an SQLite table read-only.

    Returns
    -------
    CsvTable or SqliteTable

    Examples
    --------
    >>> from prm_sync.sweep.table import open_table
    >>> open_table("results/sweep.db").kind, open_table("results/sweep.csv").kind
    ('sqlite', 'csv')
    """
    from . import db

    if db.is_sqlite(path):
        return db.SqliteTable(path, create=write)
    return CsvTable(path)
