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
order; a run id written twice (a retried run) counts by its last row.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import json
import os
from array import array
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..report import LAST_WINDOW, QUANTITIES
from .ids import IdSet, id_int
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


class TableError(ValueError):
    """A sweep table that cannot be used as it is (the message names the file and line).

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


def _complete(row: dict) -> bool:
    """Whether a row was written whole: every column present and every number parses."""
    if None in row or any(v is None for v in row.values()):  # too many or too few fields
        return False
    if len(row["run_id"]) != 16 or not row["status"]:
        return False
    finished = has_result(row["status"], row["stop_time"])  # an error row has no metrics
    try:
        int(row["seed"]), int(row["status_code"])
        for k in ("stop_time", *METRICS, "elapsed_s"):
            if row[k] != "" or (finished and k != "elapsed_s"):
                float(row[k])
    except ValueError:
        return False
    return True


def read_table(path: str | Path, repair: bool = False) -> tuple[list[str] | None, list[dict]]:
    """The header and rows of a sweep table.

    Only complete rows count (every column present, every number parses): an interrupted write
    can leave a cut-off row, which is ignored, so that its run is run again; with repair=True
    such rows are also removed from the file (rewritten atomically).

    Parameters
    ----------
    path : str or Path
        The CSV table.
    repair : bool, optional
        Rewrite the file without its incomplete rows.

    Returns
    -------
    tuple of (list of str or None, list of dict)
        The header and the complete rows (as strings); (None, []) if the file does not
        exist or is empty.

    Raises
    ------
    TableError
        If the file is not UTF-8 text, or repeats its header (two writers without the lock).

    Examples
    --------
    >>> from prm_sync.sweep import read_table
    >>> read_table("no-such-table.csv")
    (None, [])
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return None, []
    from . import db

    if db.is_sqlite(path):
        with db.SqliteTable(path, create=False) as t:
            return t.header(), list(t.iter_rows())
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TableError(f"{path}: not a sweep table (not UTF-8 text at byte {exc.start})") \
            from None
    lines = text.splitlines(keepends=True)
    if not lines:
        return None, []
    reader = csv.DictReader(lines)
    header = list(reader.fieldnames or [])
    rows, bad = [], 0
    for row in reader:
        if list(row.values()) == header:
            raise TableError(f"{path}: line {reader.line_num} repeats the header (two sweeps "
                             "wrote this table at once?): it cannot be trusted")
        if header == list(COLUMNS) and not _complete(row):
            bad += 1
            continue
        rows.append(row)
    if repair and (bad or not text.endswith("\n")):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=header, lineterminator="\n")
            writer.writeheader()
            writer.writerows(rows)
        os.replace(tmp, path)
    return header, rows


@contextlib.contextmanager
def locked(path: str | Path, log: TextIO | None = None) -> Iterator[None]:
    """Hold an exclusive lock on the table (a ``<table>.lock`` file beside it) for a sweep.

    A second sweep of the same table waits until the first is done, then reads what it
    wrote, so no run is written twice and the header once.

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
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if log is not None:
                print(f"sweep: another sweep is writing {path}; waiting for it to finish",
                      file=log, flush=True)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def latest_rows(rows: Iterable[dict]) -> list[dict]:
    """One row per run id: the last one written (a retried run supersedes its error row).

    Parameters
    ----------
    rows : iterable of dict
        Rows with a "run_id".

    Returns
    -------
    list of dict
        The last row of each run id, in the order of those last rows.

    Examples
    --------
    >>> from prm_sync.sweep import latest_rows
    >>> rows = [{"run_id": "a", "status": "error"}, {"run_id": "b", "status": "completed"},
    ...         {"run_id": "a", "status": "completed"}]
    >>> [(r["run_id"], r["status"]) for r in latest_rows(rows)]
    [('b', 'completed'), ('a', 'completed')]
    """
    by_id: dict[str, dict] = {}
    for r in rows:
        by_id.pop(r["run_id"], None)
        by_id[r["run_id"]] = r
    return list(by_id.values())


@contextlib.contextmanager
def appender(path: str | Path, header: bool) -> Iterator[Callable[[dict], None]]:
    """Open the table for appending (creating its folder).

    Parameters
    ----------
    path : str or Path
        The table.
    header : bool
        First write the header line (for a new table).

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
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        if header:
            writer.writeheader()
            f.flush()

        def write(row: dict) -> None:
            writer.writerow({k: cell(row.get(k, "")) for k in COLUMNS})
            f.flush()

        yield write


_INT_COLUMNS = ("seed", "status_code")
_FLOAT_COLUMNS = ("stop_time", *METRICS, "elapsed_s")


def _complete_fields(fields: list[str]) -> bool:
    """_complete for a row as a list of fields in COLUMNS order (the fast path of a scan)."""
    if len(fields) != len(COLUMNS):
        return False
    if len(fields[0]) != 16 or not fields[_STATUS]:
        return False
    finished = has_result(fields[_STATUS], fields[_STOP_TIME])
    try:
        int(fields[_SEED]), int(fields[_STATUS_CODE])
        for i in _FLOAT_INDEX:
            v = fields[i]
            if v != "" or (finished and i != _ELAPSED):
                float(v)
    except ValueError:
        return False
    return True


def _whole(fields: list[str]) -> bool:
    """Whether a row read from a table was written whole, checked by its structure: every
    field there, a run id, a status, integer seed and status code. An interrupted write cuts
    only the last line of the file, which a scan checks in full (_complete_fields); a line
    that was cut and then appended to has the wrong number of fields."""
    if len(fields) != len(COLUMNS) or len(fields[0]) != 16 or not fields[_STATUS]:
        return False
    try:
        int(fields[0], 16), int(fields[_SEED]), int(fields[_STATUS_CODE])
    except ValueError:
        return False
    return True


_STATUS, _SEED, _STATUS_CODE, _STOP_TIME = (
    COLUMNS.index(k) for k in ("status", "seed", "status_code", "stop_time"))
_FLOAT_INDEX = tuple(COLUMNS.index(k) for k in _FLOAT_COLUMNS)
_ELAPSED = COLUMNS.index("elapsed_s")


def _lines(path: Path, f) -> Iterator[str]:
    """The decoded lines of a binary file, with a TableError naming the byte that is not
    UTF-8."""
    offset = 0
    for raw in f:
        try:
            yield raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise TableError(f"{path}: not a sweep table (not UTF-8 text at byte "
                             f"{offset + exc.start})") from None
        offset += len(raw)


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

    def header(self) -> list[str] | None:
        """The columns of the table.

        Returns
        -------
        list of str or None
            `prm_sync.sweep.table.COLUMNS` for a table of this version; None for one that does
            not exist yet (or is empty).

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
            first = next(iter(_lines(self.path, f)), "")
        return next(csv.reader([first]), None) or None

    def check(self) -> None:
        """Check that this is (or can become) a sweep table of this version.

        Raises
        ------
        SpecError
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
            raise SpecError(f"{self.path}: not a sweep table of this version (its columns "
                            "differ); write to another --out")

    def done_ids(self, retry_errors: bool = False, repair: bool = True) -> IdSet:
        """The run ids that have a row.

        Parameters
        ----------
        retry_errors : bool, optional
            Count only the runs whose (last) row is not an error or a timeout.
        repair : bool, optional
            Remove rows cut short (a CSV table, rewritten atomically). The table is read
            once, line by line (_whole; the last line in full).

        Returns
        -------
        IdSet
            The ids as integers (`prm_sync.sweep.ids.id_int`).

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
        header = self.header()
        if header is None:
            return IdSet()
        ids, errors = array("Q"), array("b")
        bad = 0
        with open(self.path, "rb") as f:
            reader = csv.reader(_lines(self.path, f))
            next(reader)
            previous: list[str] | None = None
            for fields in reader:
                if fields == header:
                    raise TableError(f"{self.path}: line {reader.line_num} repeats the header "
                                     "(two sweeps wrote this table at once?): it cannot be "
                                     "trusted")
                if previous is not None:
                    ids.append(id_int(previous[0]))
                    errors.append(previous[_STATUS] in RETRIED)
                previous = fields if _whole(fields) else None
                bad += previous is None
            if previous is not None and not _complete_fields(previous):
                previous, bad = None, bad + 1
            if previous is not None:
                ids.append(id_int(previous[0]))
                errors.append(previous[_STATUS] in RETRIED)
            f.seek(max(f.tell() - 1, 0))
            ends_with_newline = f.read(1) in (b"\n", b"")
        if repair and (bad or not ends_with_newline):
            self._repair(header)
        a = np.frombuffer(ids, dtype=np.uint64)
        err = np.frombuffer(errors, dtype=np.int8).astype(bool)
        last, where = np.unique(a[::-1], return_index=True)  # the last row of each run id
        if retry_errors:
            last = last[~err[::-1][where]]
        out = IdSet()
        out.add_array(last)
        return out

    def _repair(self, header: list[str]) -> None:
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with open(self.path, "rb") as src, open(tmp, "w", newline="") as dst:
            reader = csv.reader(_lines(self.path, src))
            writer = csv.writer(dst, lineterminator="\n")
            writer.writerow(next(reader))
            previous: list[str] | None = None
            for fields in reader:
                if previous is not None:
                    writer.writerow(previous)
                previous = fields if _whole(fields) else None
            if previous is not None and _complete_fields(previous):
                writer.writerow(previous)
        os.replace(tmp, self.path)

    def write(self, rows: list[dict]) -> None:
        """Write rows (the header first, for a new table) and flush.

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
            new = self.header() is None
            self._file = open(self.path, "a", newline="")
            self._writer = csv.DictWriter(self._file, fieldnames=COLUMNS, lineterminator="\n")
            if new:
                self._writer.writeheader()
        self._writer.writerows({k: cell(row.get(k, "")) for k in COLUMNS} for row in rows)
        self._file.flush()

    def iter_rows(self, columns: Iterable[str] | None = None) -> Iterator[dict[str, str]]:
        """The rows, as the CSV's text cells, one at a time, in the order they were written.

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
            For an unknown column, or a CSV table that repeats its header (two sweeps
            wrote it at once).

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
        header = self.header()
        if header is None:
            return
        keep = list(columns) if columns is not None else header
        with open(self.path, "rb") as f:
            reader = csv.reader(_lines(self.path, f))
            next(reader)
            known = header == list(COLUMNS)
            index = [header.index(k) for k in keep]
            for fields in reader:
                if fields == header:
                    raise TableError(f"{self.path}: line {reader.line_num} repeats the header "
                                     "(two sweeps wrote this table at once?): it cannot be "
                                     "trusted")
                if known and not _complete_fields(fields):
                    continue
                if not known and len(fields) != len(header):
                    continue
                yield {k: fields[i] for k, i in zip(keep, index)}


def open_table(path: str | Path, write: bool = True) -> Any:
    """The table at a path, of either format, behind one interface.

    An `prm_sync.sweep.db.SqliteTable` for an SQLite file or an .sqlite, .sqlite3 or .db
    name, else a `CsvTable`. Either has check, done_ids, write, iter_rows and close.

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
