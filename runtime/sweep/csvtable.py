"""The sweep table as a CSV file (the default ``--out``): the rows of `tableformat`, one line
each, appended as runs complete and streamed for resumes (the run ids kept as 8-byte
integers), never loaded whole.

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
import os
import re
from array import array
from collections.abc import Callable, Iterable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any, TextIO

from .errors import SpecError, TableError
from .ids import IdSet
from .tableformat import (
    BUILTIN,
    RETRIED,
    STATUSES,
    Layout,
    Selection,
    cell,
    has_result,
    known_status,
    layout_of,
    select_rows,
)

_RUN_ID = re.compile(r"[0-9a-f]{16}")
_RUN_ID_PREFIX = re.compile(r"[0-9a-f]{1,16}")
#: The longest reason a CSV table stores (the csv module reads fields up to 131,072 characters).
MAX_REASON = 4000
class _Form:
    """The checks of a row of one layout (its columns' places)."""

    def __init__(self, layout: Layout) -> None:
        cols = self.columns = layout.columns
        self.status, self.seed, self.status_code, self.stop_time = (
            cols.index(k) for k in ("status", "seed", "status_code", "stop_time"))
        self.float_index = tuple(cols.index(k) for k in ("stop_time", *layout.metrics,
                                                          "elapsed_s"))
        self.elapsed = cols.index("elapsed_s")
        assert self.elapsed == len(cols) - 1  # the digest of a CSV row is that of fields[:-1]
        self.header_line = ",".join(cols) + "\n"

    def problem(self, fields: list[str]) -> str | None:
        """Why a row read from a table was not written whole by a sweep, checked by its
        structure (every field there, a run id, a status a sweep writes, integer seed and
        status code), or None. The last line of a file is checked in full (last_problem)."""
        cols = self.columns
        if len(fields) != len(cols):
            return f"has {len(fields)} fields, not the {len(cols)} of a row"
        if _RUN_ID.fullmatch(fields[0]) is None:
            return f"has run_id {fields[0][:40]!r}, not 16 hexadecimal digits"
        if not known_status(fields[self.status]):
            return (f"has status {fields[self.status][:40]!r}, which a sweep does not write "
                    f"(expected {', '.join(STATUSES)} or a PRM_ status name)")
        for i in (self.seed, self.status_code):
            try:
                int(fields[i])
            except ValueError:
                return f"has {cols[i]} {fields[i][:40]!r}, not an integer"
        return None

    def last_problem(self, fields: list[str]) -> str | None:
        """problem, and every number of the row parses (a stopped run's metrics may be
        empty)."""
        why = self.problem(fields)
        if why is not None:
            return why
        finished = has_result(fields[self.status], fields[self.stop_time])
        for i in self.float_index:
            v = fields[i]
            if v != "" or (finished and i != self.elapsed):
                try:
                    float(v)
                except ValueError:
                    return f"has {self.columns[i]} {v[:40]!r}, not a number"
        return None


@lru_cache(maxsize=16)
def _form(layout: Layout) -> _Form:
    return _Form(layout)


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
    layout : Layout, optional
        Its columns (`prm_sync.sweep.tableformat.layout_for`: a sweep gives its robot's);
        default: those of its header, or the built-in robot's for a new table.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> from prm_sync.sweep.csvtable import CsvTable
    >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
    >>> table.write(rows)
    >>> table.kind, len(table.done_ids())
    ('csv', 2)
    """

    kind = "csv"

    def __init__(self, path: str | Path, layout: Layout | None = None) -> None:
        self.path = Path(path)
        self._layout = layout
        self._file: TextIO | None = None
        self._writer: Any = None
        #: (line, byte offset) of a last line cut short, found by the last full read
        self.torn: tuple[int, int] | None = None

    def __enter__(self) -> CsvTable:
        return self

    @property
    def layout(self) -> Layout:
        """The table's columns: the layout given, else its header's (the built-in robot's for
        a table not written yet, or one whose header is not a sweep's: `check` refuses it)."""
        if self._layout is not None:
            return self._layout
        header = self.header()
        if header is None:
            return BUILTIN
        found = layout_of(header)
        if found is None:
            return BUILTIN
        self._layout = found
        return found

    @property
    def _f(self) -> _Form:
        return _form(self.layout)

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
            Its header (`prm_sync.sweep.tableformat.COLUMNS` for the built-in robot's table,
            `Layout.columns` for another's); None for one that does not exist yet, is empty,
            or holds only the start of the header line (a sweep killed while creating it).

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
        >>> from prm_sync.sweep.csvtable import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> from prm_sync.sweep.tableformat import COLUMNS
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
        expected = _form(self._layout or BUILTIN).header_line
        if not first.endswith("\n") and expected.startswith(first):
            return None  # the header line cut short: nothing was written after it
        return next(csv.reader([first]), None) or None

    def check(self) -> None:
        """Check that this is (or can become) a sweep table of this version.

        Raises
        ------
        TableError
            If its columns differ from its layout's (another robot or other per-parameter
            scales: write to another ``--out``).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep import expand, parse_spec
        >>> from prm_sync.sweep.runs import run_chunk
        >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
        ...                                     "grid": {"noise": [0.0, 5.0]}})))
        >>> from prm_sync.sweep.csvtable import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> table.check()
        """
        header = self.header()
        if header is not None and header != list(self.layout.columns):
            raise TableError(f"{self.path}: not a sweep table of this version, robot and "
                             f"settings (its columns differ{_difference(header, self.layout)}); "
                             "write to another --out")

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
        >>> from prm_sync.sweep.csvtable import CsvTable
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
        form = self._f
        if header != list(form.columns):
            raise TableError(f"{self.path}: not a sweep table of this version (its columns "
                             "differ)")
        check = form.last_problem if full else form.problem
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
                why = form.last_problem(fields) if not full else None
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
        >>> from prm_sync.sweep.csvtable import CsvTable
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
        form = self._f
        if begin == 0 and not data.endswith(b"\n") and form.header_line.encode().startswith(data):
            return 0
        cut = data.rfind(b"\n", 0, len(data) - 1)
        if cut < 0:
            return None  # only the header, or a last line too long to be a row: records decides
        last = data[cut + 1:]
        fields = next(csv.reader([last.decode("utf-8", "replace")]), [])
        if last.endswith(b"\n") and form.last_problem(fields) is None:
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
        >>> from prm_sync.sweep.csvtable import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows + rows)                      # the same row twice: one row
        >>> table.selection().keep.tolist()
        [False, True]
        """
        ids, retried, digests = array("Q"), array("b"), array("q")
        form = self._f
        index = [(k, form.columns.index(k)) for k in columns]
        status = form.status
        for _, fields in self.records():
            ids.append(int(fields[0], 16))
            retried.append(fields[status] in RETRIED)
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
        >>> from prm_sync.sweep.csvtable import CsvTable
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

    def write(self, rows: list[dict[str, Any]]) -> None:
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
        >>> from prm_sync.sweep.csvtable import CsvTable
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
                self._writer.writerow(self.layout.columns)
        cols = self.layout.columns
        self._writer.writerows([_text_cell(row.get(k, "")) for k in cols] for row in rows)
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
        >>> from prm_sync.sweep.csvtable import CsvTable
        >>> table = CsvTable(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> table.write(rows)
        >>> [r["noise"] for r in table.iter_rows(["noise"])]
        ['0.0', '5.0']
        """
        all_columns = self.layout.columns
        keep = list(columns) if columns is not None else list(all_columns)
        unknown = [k for k in keep if k not in all_columns]
        if unknown:
            raise SpecError(f"{self.path}: no column {unknown[0]!r}")
        index = [all_columns.index(k) for k in keep]
        for _, fields in self.records(full=True):
            yield {k: fields[i] for k, i in zip(keep, index)}


def _difference(header: list[str], layout: Layout) -> str:
    """What differs between a table's columns and a layout's, for a message."""
    missing = [k for k in layout.columns if k not in header]
    more = [k for k in header if k not in layout.columns]
    parts = []
    if missing:
        parts.append(f"it lacks {', '.join(missing[:4])}" + (", ..." if len(missing) > 4 else ""))
    if more:
        parts.append(f"it has {', '.join(more[:4])}" + (", ..." if len(more) > 4 else ""))
    return ": " + "; ".join(parts) if parts else ""


def _text_cell(v: Any) -> Any:
    """cell(), with strings on one line and a reason of at most MAX_REASON characters."""
    v = cell(v)
    if isinstance(v, str):
        if "\n" in v or "\r" in v:
            v = " ".join(v.split())
        if len(v) > MAX_REASON:
            v = v[:MAX_REASON - 3] + "..."
    return v


@contextlib.contextmanager
def appender(path: str | Path, header: bool,
             layout: Layout | None = None) -> Iterator[Callable[[dict[str, Any]], None]]:
    """Open the table for appending (creating its folder): `CsvTable.write` one row at a time.

    Parameters
    ----------
    path : str or Path
        The table.
    header : bool
        Unused: the header is written when the table is new (kept for compatibility).
    layout : Layout, optional
        The table's columns (as `CsvTable`).

    Yields
    ------
    callable
        write(row): writes the row's `COLUMNS` (missing ones empty) and flushes.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.csvtable import appender
    >>> table = pathlib.Path(tempfile.mkdtemp()) / "sweep.csv"
    >>> with appender(table, header=True) as write:
    ...     write({"run_id": "0123456789abcdef", "status": "error"})
    >>> len(table.read_text().splitlines())
    2
    """
    with CsvTable(path, layout) as table:
        yield lambda row: table.write([row])
