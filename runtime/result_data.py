"""A `SimulationResult`'s time series as data: columns named with units, a pandas DataFrame, an
xarray Dataset, CSV and Parquet files.

Each logged series becomes one column per component, named ``SERIES_COMPONENT [UNIT]``: the
task coordinate for the task-space series (``X_z [m]``, ``X_alpha [rad]``, ``Xdot_z [m/s]``,
``u_alpha [N m]``), the actuator's number from 1 for the actuator series (``q_1 [m]``,
``tau_a_1 [N]``, or ``[rad]`` and ``[N m]`` for a crank), the parameter's name for the
estimates (``theta_hat_m_platform [kg]``; under the base law ``beta_hat_<base parameter>``).
The units are those the result stores (the model's: `prm_sync.units`,
``SimulationResult.coordinate_units``, ``actuator_units``, ``effort_units``, ``theta_units``);
the synchronisation errors eps and e* combine the coordinates, so their unit is the
coordinates' together (``m|rad``). The time, ``t [s]``, is the index.

pandas, xarray and pyarrow are optional (the ``data`` extra: ``pip install 'prm-sync[data]'``;
Parquet alone needs only pyarrow, the ``parquet`` extra); CSV needs neither. Missing, they
raise `MissingExtra` naming the extra.
"""

from __future__ import annotations

import csv
import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import fileio, units

if TYPE_CHECKING:
    from .results import SimulationResult

#: The files `write_series` writes, by suffix.
FORMATS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
TIME_COLUMN = "t [s]"

#: Series per task coordinate: the unit of each from the coordinate's (None: as it is).
_TASK = {"X": None, "Xdot": "/s", "Xddot": "/s^2", "X_d": None, "e": None, "S": "/s",
         "u": "force", "F_X": "force", "tau_d": "force"}
_MIXED = ("eps", "e_star")  # combinations of the coordinates: their units together
_ACTUATOR = {"q": "coordinate", "q_d": "coordinate", "tau_a": "effort", "tau_a_d": "effort"}


class MissingExtra(ImportError):
    """An optional dependency is not installed; the message names the extra to install.

    Examples
    --------
    >>> from prm_sync.result_data import MissingExtra
    >>> issubclass(MissingExtra, ImportError)
    True
    """


def require(module: str, what: str, extra: str = "data") -> Any:
    """Import an optional dependency, or raise `MissingExtra` naming the extra.

    Parameters
    ----------
    module : str
        E.g. "pandas".
    what : str
        What needs it, for the message (e.g. "SimulationResult.to_dataframe").
    extra : str, optional
        The extra of prm-sync that installs it.

    Returns
    -------
    module

    Raises
    ------
    MissingExtra
        If it cannot be imported.

    Examples
    --------
    >>> from prm_sync.result_data import MissingExtra, require
    >>> try:
    ...     require("no_such_module_here", "this example")
    ... except MissingExtra as exc:
    ...     print(exc)
    this example needs no_such_module_here, which is not installed: pip install 'prm-sync[data]'
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtra(f"{what} needs {module.split('.')[0]}, which is not installed: "
                           f"pip install 'prm-sync[{extra}]'") from None


@dataclass(frozen=True)
class Column:
    """One column of a result's table: a component of a series.

    Attributes
    ----------
    name : str
        ``SERIES_COMPONENT [UNIT]`` (or ``SERIES_COMPONENT`` where the unit is unknown).
    series : str
        The series' name in ``SimulationResult.series``.
    index : int
        The component (the column of the series' array).
    component : str
        The coordinate's name, the actuator's number, or the parameter's name.
    unit : str
        "" where unknown (a coordinate saved without a unit).

    Examples
    --------
    >>> from prm_sync.result_data import Column
    >>> Column("tau_a_1 [N]", "tau_a", 0, "1", "N").series
    'tau_a'
    """

    name: str
    series: str
    index: int
    component: str
    unit: str


def _rate(unit: str, suffix: str) -> str:
    return f"{unit}{suffix}" if unit else ""


def _force(unit: str) -> str:
    return units.effort(unit) if unit in units.UNITS else ""


def columns(result: SimulationResult) -> list[Column]:
    """The columns of a result's table, in the order of its series (the time excluded).

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    list of Column

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import columns
    >>> cols = columns(simulate(duration=0.01))
    >>> [c.name for c in cols[:4]]
    ['X_z [m]', 'X_alpha [rad]', 'X_beta [rad]', 'Xdot_z [m/s]']
    >>> [c.name for c in cols if c.series == "tau_a"]
    ['tau_a_1 [N]', 'tau_a_2 [N]', 'tau_a_3 [N]', 'tau_a_4 [N]']
    """
    coords, cu = result.task_coordinates, result.coordinate_units
    mixed = "|".join(dict.fromkeys(u for u in cu if u))
    n_q = len(result.actuator_units)
    out: list[Column] = []

    def add(series: str, parts: list[tuple[int, str, str]], prefix: str | None = None) -> None:
        for j, comp, unit in parts:
            name = f"{prefix or series}_{comp}" + (f" [{unit}]" if unit else "")
            out.append(Column(name, series, j, comp, unit))

    for series in result.series:
        if series == "t":
            continue
        if series in _TASK:
            kind = _TASK[series]
            add(series, [(j, c, u if kind is None else _force(u) if kind == "force"
                          else _rate(u, kind)) for j, (c, u) in enumerate(zip(coords, cu))])
        elif series in _MIXED:
            add(series, [(j, c, mixed) for j, c in enumerate(coords)])
        elif series in _ACTUATOR:
            us = (result.actuator_units if _ACTUATOR[series] == "coordinate"
                  else result.effort_units)
            add(series, [(j, str(j + 1), us[j]) for j in range(n_q)])
        elif series == "theta_hat":
            tu = result.theta_units
            if result.parameters == "base":
                add(series, [(j, name, tu[i] if i < len(tu) else "")
                             for j, (name, i) in enumerate(zip(result.base_names,
                                                                result.base_independent))],
                    prefix="beta_hat")
            else:
                add(series, [(j, name, tu[j] if j < len(tu) else "")
                             for j, name in enumerate(result.theta_names)])
        else:  # a series this version does not know: its components by number
            a = result.series[series]
            add(series, [(j, str(j + 1), "") for j in range(1 if a.ndim == 1 else a.shape[1])])
    return out


def _values(result: SimulationResult, c: Column) -> np.ndarray:
    a = result.series[c.series]
    v: np.ndarray = a if a.ndim == 1 else a[:, c.index]
    return v


def metadata(result: SimulationResult) -> dict[str, Any]:
    """What the table does not hold: how the run was made and how it ended, JSON-ready.

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    dict
        variant, controller (its label), noise, seed, period_s, parameters, status,
        status_name, reason, settings, task_coordinates, coordinate_units, actuator_units.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import metadata
    >>> m = metadata(simulate(duration=0.01))
    >>> m["controller"], m["status_name"], m["period_s"]
    ('AS-SMC', 'PRM_OK', 0.0001)
    """
    def plain(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    return {"variant": result.variant, "controller": result.label, "noise": result.noise,
            "seed": result.seed, "period_s": result.period, "parameters": result.parameters,
            "status": result.status, "status_name": result.status_name,
            "reason": result.reason, "settings": plain(result.settings),
            "task_coordinates": list(result.task_coordinates),
            "coordinate_units": list(result.coordinate_units),
            "actuator_units": list(result.actuator_units)}


def to_dataframe(result: SimulationResult) -> Any:
    """The result's series as a pandas DataFrame (see `SimulationResult.to_dataframe`).

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    pandas.DataFrame
        A column per `columns` entry, the index ``t [s]``, the `metadata` in ``attrs``.

    Raises
    ------
    MissingExtra
        Without pandas.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import to_dataframe
    >>> r = simulate(duration=0.01)
    >>> df = to_dataframe(r)                                 # doctest: +SKIP
    >>> bool((df["X_z [m]"].to_numpy() == r.X[:, 0]).all())  # doctest: +SKIP
    True
    """
    pd = require("pandas", "SimulationResult.to_dataframe")
    cols = columns(result)
    data = {c.name: _values(result, c) for c in cols}
    index = pd.Index(result.series["t"], name=TIME_COLUMN)
    df = pd.DataFrame(data, index=index, columns=[c.name for c in cols])
    df.attrs.update(metadata(result))
    return df


def _dims(result: SimulationResult) -> dict[str, tuple[str, list[Any], list[str]]]:
    """series -> (dimension, its labels, the unit of each component)."""
    out: dict[str, tuple[str, list[Any], list[str]]] = {}
    for c in columns(result):
        dim = ("coordinate" if c.series in _TASK or c.series in _MIXED else
               "actuator" if c.series in _ACTUATOR else
               ("base_parameter" if result.parameters == "base" else "parameter")
               if c.series == "theta_hat" else f"{c.series}_component")
        label: Any = int(c.component) if dim == "actuator" else c.component
        entry = out.setdefault(c.series, (dim, [], []))
        entry[1].append(label)
        entry[2].append(c.unit)
    return out


def to_xarray(result: SimulationResult) -> Any:
    """The result's series as an xarray Dataset (see `SimulationResult.to_xarray`).

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    xarray.Dataset
        A variable per series over ``t`` and its components' dimension, with units.

    Raises
    ------
    MissingExtra
        Without xarray.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import to_xarray
    >>> ds = to_xarray(simulate(duration=0.01))              # doctest: +SKIP
    >>> ds["q"].dims, ds["q"].attrs["units"]                  # doctest: +SKIP
    (('t', 'actuator'), 'm')
    """
    xr = require("xarray", "SimulationResult.to_xarray")
    t = result.series["t"]
    variables: dict[str, Any] = {}
    coords: dict[str, Any] = {"t": ("t", t, {"units": "s", "long_name": "time"})}
    for series, (dim, labels, us) in _dims(result).items():
        a = result.series[series]
        if series == "theta_hat" and result.parameters == "base":
            a = a[:, :len(labels)]
            name = "beta_hat"
        else:
            name = series
        coords.setdefault(dim, (dim, labels))
        unit = us[0] if len(set(us)) == 1 else ", ".join(us)
        variables[name] = (("t", dim), a if a.ndim == 2 else a[:, None],
                           {"units": unit, "component_units": ", ".join(us)})
    ds = xr.Dataset(variables, coords=coords)
    for key, value in metadata(result).items():  # attributes: numbers and strings only
        ds.attrs[key] = value if isinstance(value, (int, float, str)) else json.dumps(value)
    return ds


def series_format(path: Path, fmt: str | None = None) -> str:
    """The file format to write: `fmt`, else from the suffix of `path`.

    Parameters
    ----------
    path : Path
        The file (.csv, .parquet or .pq).
    fmt : {"csv", "parquet"}, optional

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For another format, or a name that does not tell it.

    Examples
    --------
    >>> from pathlib import Path
    >>> from prm_sync.result_data import series_format
    >>> series_format(Path("run.parquet")), series_format(Path("run.txt"), "csv")
    ('parquet', 'csv')
    """
    if fmt is not None:
        if fmt not in set(FORMATS.values()):
            raise ValueError(f"--format {fmt}: expected csv or parquet")
        return fmt
    try:
        return FORMATS[path.suffix.lower()]
    except KeyError:
        raise ValueError(f"--out {path}: cannot tell the format from the name; use a .csv or "
                         ".parquet name or --format csv|parquet") from None


def write_csv(result: SimulationResult, stream: Any) -> None:
    """The table as CSV into a text stream: a header row (``t [s]``, then `columns`), one row
    per sample, each number in the shortest form that reads back to the same double.

    Parameters
    ----------
    result : SimulationResult
    stream : text stream
        E.g. an open file, or ``sys.stdout`` (``prm-sync series --out -``).

    Examples
    --------
    >>> import io
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import write_csv
    >>> r = simulate(duration=0.01)
    >>> buffer = io.StringIO()
    >>> write_csv(r, buffer)
    >>> lines = buffer.getvalue().splitlines()
    >>> lines[0].split(",")[:2], len(lines) == 1 + len(r.t)
    (['t [s]', 'X_z [m]'], True)
    """
    cols = columns(result)
    w = csv.writer(stream, lineterminator="\n")
    w.writerow([TIME_COLUMN, *(c.name for c in cols)])
    table = np.column_stack([result.series["t"], *(_values(result, c) for c in cols)])
    for row in table.tolist():
        w.writerow(map(repr, row))


def write_series(result: SimulationResult, path: str | Path, fmt: str | None = None) -> Path:
    """Write the result's time series as CSV or Parquet (see `SimulationResult.write_series`).

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
        The file, written atomically.
    fmt : {"csv", "parquet"}, optional
        Default: from the suffix of `path` (`series_format`).

    Returns
    -------
    Path
        `path`.

    Raises
    ------
    ValueError
        For a format that is not known or not told by the name.
    MissingExtra
        For Parquet without pyarrow.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import simulate
    >>> from prm_sync.result_data import write_series
    >>> path = write_series(simulate(duration=0.01), pathlib.Path(tempfile.mkdtemp()) / "r.csv")
    >>> path.read_text().split(",")[0]
    't [s]'
    """
    path = Path(path)
    fmt = series_format(path, fmt)
    if fmt == "csv":
        with fileio.atomic_open(path, "w", newline="") as f:
            write_csv(result, f)
        return path
    pa = require("pyarrow", "Parquet output", extra="parquet")
    pq = require("pyarrow.parquet", "Parquet output", extra="parquet")
    cols = columns(result)
    arrays = [pa.array(result.series["t"])] + [pa.array(_values(result, c)) for c in cols]
    names = [TIME_COLUMN, *(c.name for c in cols)]
    meta = {b"prm_sync": json.dumps(metadata(result)).encode()}
    table = pa.Table.from_arrays(arrays, names=names).replace_schema_metadata(meta)
    with fileio.atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path
