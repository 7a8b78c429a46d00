"""`prm-sync sweep-export TABLE --out FILE`: a sweep table (SQLite or CSV) as CSV or Parquet.

Streamed in batches, so a table of millions of rows is exported in bounded memory. The CSV is a
sweep table itself (the same header and cells: `sweep-figures` and a resume read it); the
Parquet file (needs pyarrow) has typed columns: numbers as float64 (NaN where a finished run
has none, null in error rows), seed and status_code as int64, the vector settings as lists of
float64, the rest as strings.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .. import fileio
from .errors import SpecError
from .table import open_table
from .tableformat import Layout, layout_of

FORMATS = ("csv", "parquet")
_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
BATCH = 50_000


def export_format(out: Path, fmt: str | None) -> str:
    """The format to write: ``--format``, else from the suffix of ``--out``.

    Parameters
    ----------
    out : Path
        The file to write (.csv, .parquet or .pq).
    fmt : {"csv", "parquet"} or None
        The ``--format`` given.

    Returns
    -------
    str
        "csv" or "parquet".

    Raises
    ------
    SpecError
        For another format, or a name that does not tell it.

    Examples
    --------
    >>> from pathlib import Path
    >>> from prm_sync.sweep.export import export_format
    >>> export_format(Path("runs.pq"), None), export_format(Path("runs.txt"), "csv")
    ('parquet', 'csv')
    """
    if fmt is not None:
        if fmt not in FORMATS:
            raise SpecError(f"--format {fmt}: expected one of {', '.join(FORMATS)}")
        return fmt
    try:
        return _SUFFIXES[out.suffix.lower()]
    except KeyError:
        raise SpecError(f"--out {out}: cannot tell the format from the name; use a .csv or "
                        ".parquet name or --format csv|parquet") from None


def _kind(layout: Layout, key: str) -> str:
    if key in ("seed", "status_code"):
        return "int"
    if key in ("stop_time", "elapsed_s", *layout.metrics):
        return "float"
    return {"number": "float", "vector": "vector"}.get(layout.kind(key), "str")


def _typed(key: str, kind: str, v: str) -> Any:
    if v == "" and kind != "str":
        return None
    if kind == "int":
        return int(v)
    if kind == "float":
        return float(v)
    if kind == "vector":
        return [float(x) for x in json.loads(v)]
    return v


def _batches(rows: Iterator[dict[str, str]]) -> Iterator[list[dict[str, str]]]:
    batch: list[dict[str, str]] = []
    for r in rows:
        batch.append(r)
        if len(batch) >= BATCH:
            yield batch
            batch = []
    if batch:
        yield batch


def _write_parquet(rows: Iterator[dict[str, str]], tmp: Path, layout: Layout) -> int:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise SpecError("--format parquet needs pyarrow, which is not installed: "
                        "pip install pyarrow (or write --out FILE.csv)") from None
    columns = layout.columns
    kinds = {k: _kind(layout, k) for k in columns}
    types = {"int": pa.int64(), "float": pa.float64(), "str": pa.string(),
             "vector": pa.list_(pa.float64())}
    schema = pa.schema([(k, types[kinds[k]]) for k in columns])
    n = 0
    with pq.ParquetWriter(tmp, schema) as writer:
        for batch in _batches(rows):
            data = {k: [_typed(k, kinds[k], r[k]) for r in batch] for k in columns}
            writer.write_table(pa.Table.from_pydict(data, schema=schema))
            n += len(batch)
    return n


def _write_csv(rows: Iterator[dict[str, str]], tmp: Path, layout: Layout) -> int:
    n = 0
    columns = layout.columns
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for batch in _batches(rows):
            writer.writerows([r[k] for k in columns] for r in batch)
            n += len(batch)
    return n


def export_table(table: str | Path, out: str | Path, fmt: str | None = None) -> int:
    """Write the rows of a sweep table (SQLite or CSV) as CSV or Parquet.

    The file appears whole or not at all (`prm_sync.fileio.atomic_path`). One row per run:
    a run id present twice counts once, by the policy of
    `prm_sync.sweep.table.resolve_duplicates` (two different rows of a run are an error).
    Parquet needs pyarrow (the ``parquet`` extra); its columns are typed.

    Parameters
    ----------
    table : str or Path
        The sweep table.
    out : str or Path
        The file to write.
    fmt : {"csv", "parquet"}, optional
        Default: from the suffix of `out`.

    Returns
    -------
    int
        The number of rows written.

    Raises
    ------
    SpecError
        For a missing table, one of another version, `out` being the table, or an unknown
        format; a `prm_sync.sweep.table.TableError` for a damaged table or two different
        rows of one run.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import expand, parse_spec
    >>> from prm_sync.sweep.runs import run_chunk
    >>> rows = run_chunk(expand(parse_spec({"fixed": {"duration": 0.05},
    ...                                     "grid": {"noise": [0.0, 5.0]}})))
    >>> from prm_sync.sweep.db import SqliteTable
    >>> from prm_sync.sweep.export import export_table
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> SqliteTable(folder / "sweep.sqlite").write(rows)
    >>> export_table(folder / "sweep.sqlite", folder / "sweep.csv")
    2
    """
    table, out = Path(table), Path(out)
    fmt = export_format(out, fmt)
    if not table.exists():
        raise SpecError(f"{table}: no such sweep table")
    if out.exists() and out.resolve() == table.resolve():
        raise SpecError(f"--out {out}: is the table being exported")
    out.parent.mkdir(parents=True, exist_ok=True)
    with open_table(table, write=False) as source:
        header = source.header()
        layout = layout_of(header) if header is not None else None
        if layout is None:
            raise SpecError(f"{table}: not a sweep table of this version (its columns differ)")
        keep = source.selection().keep  # one row per run (resolve_duplicates)

        def rows() -> Iterator[dict[str, str]]:
            for i, r in enumerate(source.iter_rows()):
                if i >= keep.size:
                    break  # rows appended since the selection are not part of this export
                if keep[i]:
                    yield r

        with fileio.atomic_path(out) as tmp:  # the file appears whole or not at all
            n = (_write_parquet if fmt == "parquet" else _write_csv)(rows(), tmp, layout)
    return n
