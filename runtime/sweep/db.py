"""The sweep table as an SQLite database (`--out study.sqlite`): the same rows as the CSV.

One table `runs` with the columns of the CSV (`tableformat.Layout`: `tableformat.COLUMNS` for
the built-in robot, another robot's metrics and a spec's per-parameter scales else), `run_id`
its primary key,
typed (numbers REAL or INTEGER, the vector settings as the JSON text of the CSV); a table
`sweep_meta` says which format version wrote it. The guarantees are the database's:

- WAL journal, `synchronous = NORMAL`: a row is in the table once its transaction committed,
  and a process killed at any moment (kill -9) leaves the committed rows and nothing else, so
  a resume runs exactly the runs that have no row;
- one transaction per batch of results (`write`), so a crash never leaves half a row;
- `run_id` is the primary key: a run has at most one row whatever the writers do. A second row
  of a run replaces the first only when the first is an error or timeout row (a rerun);
  otherwise the first row written stays (two writers that ran the same run: one row).

Only the standard library's sqlite3. Reading gives the rows as the CSV's text (`iter_rows`),
so figures and export treat both formats alike. A database that is not a sweep table, one of
another format version (`sweep_meta`), a corrupted one and a full disk are `TableError` exceptions
naming the file, never sqlite3's exceptions.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import operator
import sqlite3
from array import array
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from .errors import SpecError, TableError
from .ids import IdSet, id_int
from .tableformat import (
    BUILTIN,
    RETRIED,
    Layout,
    Selection,
    cell,
    has_result,
    layout_of,
    select_rows,
)

SUFFIXES = (".sqlite", ".sqlite3", ".db")
MAGIC = b"SQLite format 3\x00"
FORMAT = "prm-sync sweep table 1"
_INTEGER = ("seed", "status_code")


def is_sqlite(path: str | Path) -> bool:
    """Whether the table at a path is (or, not existing yet, will be) an SQLite database.

    By the file's first bytes when it exists, else by the suffix (.sqlite, .sqlite3, .db).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.sweep.db import is_sqlite
    >>> is_sqlite("/nonexistent/sweep.db"), is_sqlite("/nonexistent/sweep.csv")
    (True, False)
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        head = b""
    if head:
        return head == MAGIC
    return path.suffix.lower() in SUFFIXES


_TYPEOF = {"REAL": "('real', 'integer', 'null')", "INTEGER": "('integer', 'null')",
           "TEXT": "('text', 'null')"}


class _Codec:
    """How the rows of one layout are stored: the SQL type of each column, the conversions
    of a row's values, the upsert."""

    def __init__(self, layout: Layout) -> None:
        cols = self.columns = layout.columns
        self.real = frozenset(("stop_time", *layout.metrics, "elapsed_s",
                               *(k for k in layout.settings if layout.kind(k) == "number")))
        #: Columns whose NULL is a NaN in a finished row (SQLite stores a NaN as NULL).
        self.nan_if_null = frozenset(("stop_time", *layout.metrics))
        self.types = {k: self.sql_type(k) for k in cols}
        self.get = operator.itemgetter(*cols)
        #: Per column: the Python type that value() stores unchanged (a float in a REAL
        #: column, an int in an INTEGER one, a str in a TEXT one, but "" is NULL).
        self.as_is = tuple({"REAL": float, "INTEGER": int, "TEXT": str}[self.types[k]]
                           for k in cols)
        #: Per column: the Python types of what a sweep writes.
        self.stored: dict[str, tuple[type, ...]] = {
            k: {"REAL": (float, int), "INTEGER": (int,), "TEXT": (str,)}[self.types[k]]
            for k in cols}
        self.text = tuple(i for i, k in enumerate(cols) if self.types[k] == "TEXT")
        names = ", ".join(f'"{k}"' for k in cols)
        self.upsert = (f"INSERT INTO runs ({names}) VALUES ({', '.join('?' * len(cols))}) "
                       f"ON CONFLICT(run_id) DO UPDATE SET "
                       + ", ".join(f'"{k}" = excluded."{k}"' for k in cols if k != "run_id")
                       + " WHERE runs.status IN ('error', 'timeout')")
        self._convert: dict[tuple[type, ...], tuple[int, ...]] = {}

    def sql_type(self, key: str) -> str:
        if key in _INTEGER:
            return "INTEGER"
        return "REAL" if key in self.real else "TEXT"

    def schema(self) -> str:
        cols = [f'"{k}" {self.types[k]}' + (" PRIMARY KEY NOT NULL" if k == "run_id" else "")
                for k in self.columns]
        return f"CREATE TABLE IF NOT EXISTS runs ({', '.join(cols)})"

    def value(self, key: str, v: Any) -> Any:
        """A row's value as stored: the CSV cell, with "" as NULL and numbers as numbers."""
        v = cell(v)
        if v == "" or v is None:
            return None
        if key in _INTEGER:
            return int(v)
        if self.types.get(key) == "REAL":
            return float(v)
        return v

    def to_convert(self, types: tuple[type, ...]) -> tuple[int, ...]:
        """The columns that value() must convert, for a row whose values have these types."""
        out = self._convert.get(types)
        if out is None:
            out = tuple(i for i, (t, want) in enumerate(zip(types, self.as_is)) if t is not want)
            if len(self._convert) < 64:
                self._convert[types] = out
        return out

    def values(self, r: dict[str, Any], memo: dict[int, Any]) -> tuple[Any, ...]:
        """value() of every column of a row: a million-run sweep writes 10^8 cells, most of
        them floats that value() returns as they are; those are taken as they are. memo: the
        stored value of each vector setting by id(), for one batch (whose rows hold them:
        the rows of one grid point share their vectors, which would each be JSON-encoded
        again)."""
        cols = self.columns
        try:
            values = list(self.get(r))
        except KeyError:  # a row without some column (an error row)
            return tuple(self.value(k, r.get(k, "")) for k in cols)
        for i in self.to_convert(tuple(map(type, values))):
            v = values[i]
            if type(v) is list or type(v) is tuple:
                stored = memo.get(id(v))
                if stored is None:
                    stored = memo[id(v)] = self.value(cols[i], v)
                values[i] = stored
            else:
                values[i] = self.value(cols[i], v)
        for i in self.text:
            if values[i] == "":
                values[i] = None
        return tuple(values)

    def text_of(self, key: str, v: Any, finished: bool) -> str:
        """A stored value as the CSV cell it came from."""
        if v is None:
            return "nan" if finished and key in self.nan_if_null else ""
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return str(v)


@functools.lru_cache(maxsize=16)
def _codec(layout: Layout) -> _Codec:
    return _Codec(layout)


def _value(key: str, v: Any) -> Any:
    """A value of the built-in robot's table as stored (`_Codec.value`)."""
    return _codec(BUILTIN).value(key, v)


def _values(r: dict[str, Any], memo: dict[int, Any]) -> tuple[Any, ...]:
    """A row of the built-in robot's table as stored (`_Codec.values`)."""
    return _codec(BUILTIN).values(r, memo)


class SqliteTable:
    """An SQLite sweep table (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The database file (created by the first write, not before).
    create : bool, optional
        False only reads.
    layout : Layout, optional
        Its columns (`prm_sync.sweep.tableformat.layout_for`: a sweep gives its robot's);
        default: those of the database, or the built-in robot's for a new table.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> from prm_sync.sweep.db import SqliteTable
    >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
    >>> table.write(rows)
    >>> table.count(), table.kind
    (2, 'sqlite')
    """

    kind = "sqlite"

    def __init__(self, path: str | Path, create: bool = True,
                 layout: Layout | None = None) -> None:
        self.path = Path(path)
        self.create = create
        self._layout = layout
        self._found: Layout | None = None  # the layout of the database's columns
        self._db: sqlite3.Connection | None = None

    @property
    def layout(self) -> Layout:
        """The table's columns: the layout given, else the database's (the built-in robot's
        for a table not written yet)."""
        if self._layout is not None:
            return self._layout
        if self._exists():
            self._connect()
        return self._found or BUILTIN

    @property
    def _c(self) -> _Codec:
        return _codec(self.layout)

    def __enter__(self) -> SqliteTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file or connection (the table stays usable: it reopens on use).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> table = open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.close()
        >>> table.header() is None
        True
        """
        if self._db is not None:
            self._db.close()
            self._db = None

    def _fail(self, exc: Exception) -> TableError:
        return TableError(f"{self.path}: not a sweep table (SQLite: {exc})")

    @contextlib.contextmanager
    def _guard(self, doing: str) -> Iterator[None]:
        """sqlite3's errors while reading or writing (a corrupted file, a full disk) as a
        TableError naming the file."""
        try:
            yield
        except sqlite3.Error as exc:
            full = "full" in str(exc)
            raise TableError(f"{self.path}: cannot {doing} the sweep table (SQLite: {exc}"
                             + ("; free some space, the rows written so far are kept)"
                                if full else "; the file may be damaged: PRAGMA "
                                "integrity_check tells)")) from None

    def _exists(self) -> bool:
        return self._db is not None or (self.path.exists() and self.path.stat().st_size > 0)

    def _connect(self, write: bool = False) -> sqlite3.Connection:
        """The connection; the database is created by the first write, not before (a sweep
        that fails before its first row leaves no table)."""
        if self._db is not None:
            return self._db
        create = write and self.create
        if not create and not self._exists():
            raise SpecError(f"{self.path}: no such sweep table")
        if create:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        uri = self.path.absolute().as_uri() + ("" if self.create else "?mode=ro")
        try:
            db = sqlite3.connect(uri, uri=True, timeout=60.0, isolation_level=None)
            if self.create:  # WAL: readers never block the writer, a crash loses no commit
                db.execute("PRAGMA journal_mode = WAL")
                db.execute("PRAGMA synchronous = NORMAL")
            db.execute("PRAGMA busy_timeout = 60000")
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master "
                                               "WHERE type = 'table'")}
        except sqlite3.DatabaseError as exc:
            raise self._fail(exc) from None
        try:
            with self._guard("read"):
                self._check_tables(db, tables, create)
        except BaseException:
            db.close()
            raise
        self._db = db
        return db

    def _check_tables(self, db: sqlite3.Connection, tables: set[str], create: bool) -> None:
        if tables - {"runs", "sweep_meta"}:
            raise TableError(f"{self.path}: not a sweep table (an SQLite database with the "
                             f"tables {sorted(tables)}); write to another --out")
        if "runs" in tables:
            columns = [r[1] for r in db.execute("PRAGMA table_info(runs)")]
            own = layout_of(columns)
            want = self._layout or own
            if want is None or columns != list(want.columns):
                raise TableError(f"{self.path}: not a sweep table of this version, robot and "
                                 "settings (its columns differ); write to another --out")
            self._found = own
            meta = (dict(db.execute("SELECT key, value FROM sweep_meta").fetchall())
                    if "sweep_meta" in tables else {})
            if meta.get("format") != FORMAT:
                found = repr(meta["format"]) if "format" in meta else "none"
                raise TableError(f"{self.path}: a sweep table of format {found}, not "
                                 f"{FORMAT!r} (written by another version of prm-sync?): "
                                 "write to another --out, or read it with that version")
        elif create:
            layout = self._layout or BUILTIN
            db.execute("BEGIN IMMEDIATE")
            db.execute(_codec(layout).schema())
            db.execute("CREATE TABLE IF NOT EXISTS sweep_meta (key TEXT PRIMARY KEY, value TEXT)")
            db.execute("INSERT OR IGNORE INTO sweep_meta VALUES ('format', ?), ('columns', ?)",
                       (FORMAT, json.dumps(list(layout.columns))))
            db.execute("COMMIT")
            self._found = layout

    def header(self) -> list[str] | None:
        """The columns of the table.

        Returns
        -------
        list of str or None
            `prm_sync.sweep.tableformat.COLUMNS` for a table of this version; None for one that does
            not exist yet (or is empty).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> from prm_sync.sweep.tableformat import COLUMNS
        >>> table.header() == list(COLUMNS), table.header()[0]
        (True, 'run_id')
        """
        if not self._exists():
            return None
        db = self._connect()
        with self._guard("read"):
            has = db.execute("SELECT 1 FROM sqlite_master WHERE name = 'runs'").fetchone()
        return list(self.layout.columns) if has else None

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
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> table.check()
        """
        if self._exists():
            self._connect()

    def count(self) -> int:
        """The number of rows.

        Returns
        -------
        int

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> table.count()
        2
        """
        if self.header() is None:
            return 0
        with self._guard("read"):
            return int(self._connect().execute("SELECT count(*) FROM runs").fetchone()[0])

    def done_ids(self, retry_errors: bool = False, repair: bool = True) -> IdSet:
        """The run ids that have a row.

        Parameters
        ----------
        retry_errors : bool, optional
            Count only the runs whose (last) row is not an error row.
        repair : bool, optional
            Remove rows cut short (a CSV table, rewritten atomically).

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
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> from prm_sync.sweep.ids import id_int
        >>> ids = table.done_ids()
        >>> len(ids), id_int(rows[0]["run_id"]) in ids
        (2, True)
        """
        out = IdSet()
        out.add_array(self.selection().done(retry_errors))
        return out

    def selection(self, columns: Iterable[str] = (),
                  each: Callable[[dict[str, str]], None] | None = None) -> Selection:
        """The rows that count (`prm_sync.sweep.tableformat.resolve_duplicates`; `run_id` is the
        primary key, so each run has one row), in one pass.

        Parameters
        ----------
        columns : iterable of str, optional
            Columns to pass to `each`.
        each : callable, optional
            Called with every row's `columns` (as text), in table order.

        Returns
        -------
        prm_sync.sweep.tableformat.Selection

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05}})))
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows + rows)
        >>> table.selection().keep.tolist()
        [True]
        """
        ids, retried = array("Q"), array("b")
        columns = list(columns)
        for r in self.iter_rows(["run_id", "status", *columns]):
            try:
                ids.append(id_int(r["run_id"]))
            except ValueError:
                raise TableError(f"{self.path}: run id {r['run_id'][:40]!r} is not 16 "
                                 "hexadecimal digits: not a sweep table") from None
            retried.append(r["status"] in RETRIED)
            if each is not None:
                each({k: r[k] for k in columns})
        return select_rows(self.path, ids, retried, None)

    def write(self, rows: list[dict[str, Any]]) -> None:
        """Write rows in one transaction (see the module docstring for duplicates).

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
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> sum(1 for _ in table.iter_rows())
        2
        """
        if not rows:
            return
        db = self._connect(write=True)
        memo: dict[int, Any] = {}
        codec = self._c
        values = [codec.values(r, memo) for r in rows]
        with self._guard("write"):
            db.execute("BEGIN IMMEDIATE")
            try:
                db.executemany(codec.upsert, values)
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
            db.execute("COMMIT")

    def iter_rows(self, columns: Iterable[str] | None = None,
                  batch: int = 10_000) -> Iterator[dict[str, str]]:
        """The rows, as the CSV's text cells, one at a time, in the order they were written.

        Parameters
        ----------
        columns : iterable of str, optional
            Only these columns (default: all).
        batch : int, optional
            Rows fetched at a time.

        Yields
        ------
        dict of str to str

        Raises
        ------
        SpecError or TableError
            For an unknown column (SQLite).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.db import SqliteTable
        >>> table = SqliteTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.write(rows)
        >>> [r["noise"] for r in table.iter_rows(["noise"])]
        ['0.0', '5.0']
        """
        if self.header() is None:
            return
        codec = self._c
        keep = list(columns) if columns is not None else list(codec.columns)
        unknown = [k for k in keep if k not in codec.types]
        if unknown:
            raise SpecError(f"{self.path}: no column {unknown[0]!r}")
        fetch = keep + [k for k in ("status", "stop_time", "run_id") if k not in keep]
        cols = ", ".join(f'"{k}"' for k in fetch)
        db = self._connect()
        si, ti, ri = fetch.index("status"), fetch.index("stop_time"), fetch.index("run_id")
        # A cell of another type than its column's (SQLite keeps text in a REAL column):
        # edited by hand. One query finds the first such row before any row is given out.
        odd = " OR ".join(f'typeof("{k}") NOT IN {_TYPEOF[codec.types[k]]}' for k in fetch)
        with self._guard("read"):
            bad = db.execute(f"SELECT {cols} FROM runs WHERE {odd} ORDER BY rowid LIMIT 1"
                             ).fetchone()
        if bad is not None:
            k, v = next((k, v) for k, v in zip(fetch, bad)
                        if v is not None and not isinstance(v, codec.stored[k]))
            raise TableError(f"{self.path}: run {str(bad[ri])[:16]}: column {k} holds "
                             f"{str(v)[:40]!r} ({type(v).__name__}), not the {codec.types[k]} "
                             "a sweep writes (the table was changed by hand?)")
        with self._guard("read"):
            cursor = db.execute(f"SELECT {cols} FROM runs ORDER BY rowid")
        while True:
            with self._guard("read"):
                chunk = cursor.fetchmany(batch)
            if not chunk:
                break
            for r in chunk:
                finished = has_result(r[si], r[ti])
                yield {k: codec.text_of(k, v, finished) for k, v in zip(keep, r)}
