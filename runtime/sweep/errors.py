"""The sweep's exceptions, below every other module of the package (each of them raises one).

- `SpecError` (a `ValueError`): a sweep spec, an option or a ``[cluster]`` section is invalid,
  the message names the file, section, key or option and the value;
- `TableError` (a `SpecError`): a sweep table cannot be used as it is, the message names the
  file and the line or run id.
"""

from __future__ import annotations


class SpecError(ValueError):
    """The sweep spec (or the table it writes to) is invalid; the message names key and value.

    Examples
    --------
    >>> from prm_sync.sweep import SpecError, parse_spec
    >>> try:
    ...     parse_spec({"grid": {"noise": []}}, "spec.toml")
    ... except SpecError as exc:
    ...     print(exc)
    spec.toml: [grid] noise = []: expected a non-empty list of values (use [fixed] for one)
    """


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
