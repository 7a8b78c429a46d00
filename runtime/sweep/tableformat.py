"""What a sweep table is, whatever its format: its rows, the policy for a run id present
twice, and the interface of a table (`Table`), which the CSV table (`csvtable`) and the
SQLite table (`db`) give and `prm_sync.sweep.table.open_table` opens.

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
"""

from __future__ import annotations

import json
import re
from array import array
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from ..report import LAST_WINDOW, QUANTITIES
from .errors import TableError
from .ids import IdSet
from .settings import ACTUATOR, ACTUATOR_SETTING, PARAMETER_PREFIXES, SCALE_SUFFIX, SETTINGS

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
    >>> from prm_sync.sweep.tableformat import has_result
    >>> has_result("completed", 8.0), has_result("error", ""), has_result("timeout", "")
    (True, False, False)
    >>> has_result("timeout", 12.5)
    True
    """
    return status != "error" and not (status == TIMEOUT and stop_time in ("", None))


def _metric_columns(quantities: Sequence[Any] = QUANTITIES) -> dict[str, str]:
    """Metric column -> axis label with unit, for the quantities of a robot
    (`prm_sync.report.quantities`)."""
    out = {}
    for name, _, comps, _, units in quantities:
        for comp, unit in zip(comps, units):
            unit = _UNIT_TEX.get(unit, unit)
            sub = rf"\{comp}" if comp in ("alpha", "beta", "gamma") else comp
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


#: Metric column -> axis label with unit (of the built-in 2RPU-2SPR: `Layout.metrics` has
#: another robot's).
METRICS = _metric_columns()
STATUS_COLUMNS = ("status", "status_code", "reason", "stop_time")
COLUMNS = ("run_id", *SETTINGS, "seed", *STATUS_COLUMNS, *METRICS, "elapsed_s")
_QUANTITY = re.compile(r"(e_star|eps|e|joint_error|force_error)_(\w+)_(rms|max)_(all|last4s)")
_MASS = re.compile(r"(m_\w+)_(hat|true)")
#: The units of the quantities whose unit does not depend on the coordinate (a table does not
#: say whether a coordinate is a length or an angle).
# (a table does not hold its actuators' units: a crank's joint error is in mrad, its effort
# in N m, prm_sync.units)
_UNITS_OF = {"eps": _UNIT_TEX["mm|mrad"], "e_star": _UNIT_TEX["mm|mrad"],
             "joint_error": "mm or mrad", "force_error": "N or N m"}
_PARAMETER_SCALE = re.compile(f"(?:{'|'.join(PARAMETER_PREFIXES)})_\\w+{SCALE_SUFFIX}")


@dataclass(frozen=True)
class Layout:
    """The columns of a sweep table of one robot: run_id, the settings (`SETTINGS`, then the
    per-parameter scales a spec gives), seed, `STATUS_COLUMNS`, the robot's metrics, elapsed_s.

    The built-in 2RPU-2SPR's without per-parameter scales is `BUILTIN` (its columns are
    `COLUMNS`); `layout_for` gives a robot's, `layout_of` reads one from a table's header.

    Parameters
    ----------
    extra : tuple of str
        ``actuator_parameters`` (a spec of a robot with actuator models that sets it) and the
        per-parameter scale settings (``m_platform_scale``, ...), after `SETTINGS`.
    metric_labels : tuple of (str, str)
        The metric columns, each with its axis label.

    Examples
    --------
    >>> from prm_sync.sweep.tableformat import BUILTIN, COLUMNS
    >>> BUILTIN.columns == COLUMNS
    True
    """

    extra: tuple[str, ...] = ()
    metric_labels: tuple[tuple[str, str], ...] = tuple(METRICS.items())

    @cached_property
    def settings(self) -> tuple[str, ...]:
        """The setting columns."""
        return (*SETTINGS, *self.extra)

    @cached_property
    def metrics(self) -> dict[str, str]:
        """Metric column -> axis label with unit."""
        return dict(self.metric_labels)

    @cached_property
    def columns(self) -> tuple[str, ...]:
        """Every column, in order."""
        return ("run_id", *self.settings, "seed", *STATUS_COLUMNS, *self.metrics, "elapsed_s")

    def kind(self, key: str) -> str:
        """"number", "vector" or "choice" for a setting column, else "".

        Parameters
        ----------
        key : str
            A column.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync.sweep.tableformat import BUILTIN
        >>> BUILTIN.kind("noise"), BUILTIN.kind("K"), BUILTIN.kind("seed")
        ('number', 'vector', '')
        """
        if key in SETTINGS:
            return SETTINGS[key].kind
        if key == ACTUATOR_SETTING and key in self.extra:
            return ACTUATOR.kind
        return "number" if key in self.extra else ""


BUILTIN = Layout()


def layout_for(task_coordinates: Sequence[str], coordinate_units: Sequence[str], n_q: int,
               extra: Sequence[str] = (), actuator_units: Sequence[str] | None = None
               ) -> Layout:
    """The layout of a robot's table: its metrics are those of `prm_sync.report.quantities`
    for its coordinates and actuators.

    Parameters
    ----------
    task_coordinates, coordinate_units : sequence of str
        The model's (``model.task_coordinates``, ``model.coordinate_units``).
    n_q : int
        Its actuators (``model.n_q``).
    extra : sequence of str, optional
        The per-parameter scale settings of the spec (`Spec.extra`).
    actuator_units : sequence of str, optional
        Each actuator's unit, "m" or "rad" (``model.actuator_units``); default all "m".

    Returns
    -------
    Layout

    Examples
    --------
    >>> from prm_sync.sweep.tableformat import BUILTIN, layout_for
    >>> layout_for(("z", "alpha", "beta"), ("m", "rad", "rad"), 4) == BUILTIN
    True
    >>> "e_yaw_rms_all" in layout_for(("x", "yaw"), ("m", "rad"), 6).metrics
    True
    """
    au = tuple(actuator_units) if actuator_units is not None else ("m",) * int(n_q)
    return _layout_for(tuple(task_coordinates), tuple(coordinate_units), int(n_q), tuple(extra),
                       au)


@lru_cache(maxsize=64)
def _layout_for(coords: tuple[str, ...], units: tuple[str, ...], n_q: int,
                extra: tuple[str, ...], actuator_units: tuple[str, ...]) -> Layout:
    from .. import units as _units
    from ..report import quantities

    # quantities() reads only these of a result
    probe = SimpleNamespace(task_coordinates=coords, coordinate_units=units,
                            stop_tau_a=np.zeros(n_q), actuator_units=actuator_units,
                            effort_units=tuple(_units.effort(u) for u in actuator_units))
    return Layout(extra, tuple(_metric_columns(quantities(cast(Any, probe))).items()))


def layout_of(header: Sequence[str]) -> Layout | None:
    """The layout of a table with this header, or None if it is not one a sweep writes.

    Metric labels of another robot than the built-in one say the quantity and component,
    without a unit (the table does not hold the units).

    Parameters
    ----------
    header : sequence of str
        A table's columns.

    Returns
    -------
    Layout or None

    Examples
    --------
    >>> from prm_sync.sweep.tableformat import BUILTIN, COLUMNS, layout_of
    >>> layout_of(COLUMNS) == BUILTIN, layout_of(["run_id", "x"])
    (True, None)
    """
    header = tuple(header)
    if header == COLUMNS:
        return BUILTIN
    n = len(SETTINGS)
    if header[:1 + n] != ("run_id", *SETTINGS) or "seed" not in header or \
            header[-1:] != ("elapsed_s",):
        return None
    i = header.index("seed")
    extra = header[1 + n:i]
    scales = extra[1:] if extra[:1] == (ACTUATOR_SETTING,) else extra
    if any(_PARAMETER_SCALE.fullmatch(k) is None for k in scales) or \
            len(set(extra)) != len(extra):
        return None
    if header[i + 1:i + 1 + len(STATUS_COLUMNS)] != STATUS_COLUMNS:
        return None
    metrics = header[i + 1 + len(STATUS_COLUMNS):-1]
    labels = []
    for k in metrics:
        if k in METRICS and not k.startswith(("joint_error_", "force_error_")):
            labels.append((k, METRICS[k]))
        elif (m := _QUANTITY.fullmatch(k)) is not None:
            name, comp, stat, window = m.groups()
            what = "RMS" if stat == "rms" else "max |.|"
            when = "over the run" if window == "all" else f"last {LAST_WINDOW:g} s"
            sub = rf"\{comp}" if comp in ("alpha", "beta", "gamma") else comp
            unit = _UNITS_OF.get(name, "mm or mrad")
            labels.append((k, rf"{what} $({_QUANTITY_TEX[name]})_{{{sub}}}$, {when} ({unit})"))
        elif (m := _MASS.fullmatch(k)) is not None:
            labels.append((k, f"{'final estimate' if m[2] == 'hat' else 'plant'} {m[1]} (kg)"))
        else:
            return None
    if len(set(metrics)) != len(metrics):
        return None
    return Layout(extra, tuple(labels))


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
    >>> from prm_sync.sweep.tableformat import cell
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
    >>> from prm_sync.sweep.tableformat import short
    >>> short(0.123456789), short([1.0, 2.0])
    ('0.123457', '[1,2]')
    """
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ",".join(f"{x:.4g}" for x in v) + "]"
    return str(v)


#: The statuses a sweep writes besides the C status names (``PRM_...``, `prm_sync.status_name`).
STATUSES = ("completed", "error", TIMEOUT)
_C_STATUS = re.compile(r"PRM_[A-Z][A-Z0-9_]*")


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
    >>> from prm_sync.sweep.tableformat import known_status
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
    >>> from prm_sync.sweep.tableformat import resolve_duplicates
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
    >>> from prm_sync.sweep.tableformat import Selection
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
        >>> from prm_sync.sweep.tableformat import Selection
        >>> s = Selection(np.ones(2, bool), np.array([1, 2], np.uint64), np.array([True, False]))
        >>> s.done().tolist(), s.done(retry_errors=True).tolist()
        ([1, 2], [2])
        """
        return self.ids[~self.retried] if retry_errors else self.ids


def select_rows(source: str | Path, ids: array[int], retried: array[int],
                digests: array[int] | None,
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
    >>> from prm_sync.sweep.tableformat import select_rows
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


def _row_digest(row: dict[str, Any]) -> int:
    """A digest of a row as a dict (all but elapsed_s), for resolve_duplicates."""
    return hash(json.dumps({k: cell(v) for k, v in row.items() if k != "elapsed_s"},
                           sort_keys=True, default=str))


def latest_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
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



@runtime_checkable
class Table(Protocol):
    """A sweep table of either format (`prm_sync.sweep.table.open_table` opens one): what the
    sweep, its resume, sweep-figures and sweep-export use of it. A context manager that
    closes it.

    Attributes
    ----------
    kind : str
        "csv" or "sqlite".
    path : Path
        The file.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.table import open_table
    >>> from prm_sync.sweep.tableformat import Table
    >>> with open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv") as table:
    ...     isinstance(table, Table), table.kind
    (True, 'csv')
    """

    kind: str
    path: Path

    @property
    def layout(self) -> Layout:
        """The table's columns (`Layout`).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> from prm_sync.sweep.tableformat import BUILTIN
        >>> open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv").layout == BUILTIN
        True
        """

    def __enter__(self) -> Table: ...

    def __exit__(self, *exc: object) -> None: ...

    def close(self) -> None:
        """Close the file or connection (the table stays usable: it reopens on use).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> table = open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.sqlite")
        >>> table.close()
        """

    def header(self) -> list[str] | None:
        """The columns of the table: `COLUMNS`, or None for a table not written yet.

        Returns
        -------
        list of str or None

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv").header() is None
        True
        """

    def check(self) -> None:
        """Check that this is (or can become) a sweep table of this version.

        Raises
        ------
        TableError
            If it is not (write to another ``--out``).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.db").check()
        """

    def done_ids(self, retry_errors: bool = False, repair: bool = True) -> IdSet:
        """The run ids that have a row (that counts: `resolve_duplicates`).

        Parameters
        ----------
        retry_errors : bool, optional
            Count only the runs whose row is not an error or a timeout.
        repair : bool, optional
            Remove a last row cut short (a CSV table).

        Returns
        -------
        IdSet

        Raises
        ------
        TableError
            For a row that is not one a sweep writes, or two different rows of one run id.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> len(open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv").done_ids())
        0
        """
        ...

    def selection(self, columns: Iterable[str] = (),
                  each: Callable[[dict[str, str]], None] | None = None) -> Selection:
        """The rows that count (`resolve_duplicates`), in one pass.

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
            As `done_ids`.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> len(open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.db").selection())
        0
        """
        ...

    def write(self, rows: list[dict[str, Any]]) -> None:
        """Write rows (column -> value, as `prm_sync.sweep.runs.run_one` makes them).

        Parameters
        ----------
        rows : list of dict

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> table = open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.db")
        >>> row = {"run_id": "0123456789abcdef", "seed": 1, "status": "error", "status_code": -1}
        >>> table.write([row])
        >>> len(table.done_ids())
        1
        """

    def iter_rows(self, columns: Iterable[str] | None = None) -> Iterator[dict[str, str]]:
        """The rows as the CSV's text cells, one at a time, in the order they were written.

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
            For an unknown column, or a row that is not one a sweep writes.

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync.sweep.table import open_table
        >>> table = open_table(pathlib.Path(tempfile.mkdtemp()) / "sweep.csv")
        >>> row = {"run_id": "0123456789abcdef", "seed": 1, "status": "error", "status_code": -1}
        >>> table.write([row])
        >>> [r["status"] for r in table.iter_rows(["status"])]
        ['error']
        """
        ...
