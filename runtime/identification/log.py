"""The log an identification reads: its columns, and the ``.npz`` or ``.csv`` file a simulator or
a robot writes (`load_log`, `Log`).

Every width is the loaded robot's: n_x task coordinates (`Model.task_coordinates`) and n_q
actuators. Units: t s; X, Xdot, Xddot in the task coordinates' units (the 2RPU-2SPR's
[m, rad, rad] and their rates); task-space forces F_X and disturbances tau_d N or N m per
coordinate; actuator efforts tau_a N (N m for a rotary actuator), actuated coordinates q in
m (limb lengths) or rad (crank angles: `Model.actuator_units`), qdot m/s or rad/s.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync.config.settings import BOUNDS

from ..model import Model, ModelError
from ..results import check_times, read_npz

#: Logged columns the identification reads, and their widths ("x" for n_x, "q" for n_q).
COLUMNS = {"t": "1", "X": "x", "Xdot": "x", "Xddot": "x", "F_X": "x", "tau_a": "q",
           "tau_d": "x", "q": "q", "qdot": "q", "X_d": "x"}
#: Scalars of a simulator log: the disturbance amplitude and the control period.
SCALARS = ("noise", "period")


@dataclass
class Log:
    """The validated columns of a log file (`load_log`).

    Parameters
    ----------
    path : str
        Where it was read from (for messages).
    columns : dict of str to ndarray
        Column name (`COLUMNS`) -> array: t of shape (n,), X (n, n_x), tau_a (n, n_q), ...
    noise : float, optional
        The disturbance amplitude of a simulator log (N, N m); None for a measured log.
    period : float, optional
        The control period of a simulator log (s); None otherwise.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> data = idn.load_log(model, log)
    >>> data.n, data.has("X", "tau_a"), data.noise
    (500, True, 5.0)
    """

    path: str
    columns: dict[str, np.ndarray]
    noise: float | None = None
    period: float | None = None

    @property
    def n(self) -> int:
        """Number of samples (rows).
        """
        n: int = next(iter(self.columns.values())).shape[0]
        return n

    def has(self, *names: str) -> bool:
        """Whether the log has every one of these columns.

        Parameters
        ----------
        *names : str
            Column names (`COLUMNS`).

        Returns
        -------
        bool

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.identification import Log
        >>> Log("x.csv", {"t": np.zeros(3), "X": np.zeros((3, 3))}).has("t", "X")
        True
        """
        return all(k in self.columns for k in names)

    @classmethod
    def from_result(cls, result: Any, where: str = "<simulation>") -> Log:
        """The log of a `SimulationResult`: its series, disturbance amplitude and period.

        Parameters
        ----------
        result : SimulationResult
            A run of `prm_sync.simulate`.
        where : str, optional
            The name used in messages.

        Returns
        -------
        Log

        Examples
        --------
        >>> from prm_sync import simulate
        >>> from prm_sync.identification import Log
        >>> Log.from_result(simulate(duration=0.2)).n
        200
        """
        cols = {k: np.asarray(v, float) for k, v in result.series.items() if k in COLUMNS}
        return cls(where, cols, noise=float(result.noise), period=float(result.period))

    def with_columns(self, **columns: np.ndarray | None) -> Log:
        """A copy with columns replaced, added (arrays) or removed (None).

        Parameters
        ----------
        **columns : ndarray or None
            Column name -> new array, or None to remove the column.

        Returns
        -------
        Log

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.identification import Log
        >>> log = Log("x.csv", {"t": np.zeros(3), "Xddot": np.zeros((3, 3))})
        >>> sorted(log.with_columns(Xddot=None, X=np.ones((3, 3))).columns)
        ['X', 't']
        """
        cols = dict(self.columns)
        for k, v in columns.items():
            if v is None:
                cols.pop(k, None)
            else:
                cols[k] = np.asarray(v, float)
        return Log(self.path, cols, self.noise, self.period)


def _width(model: Model, code: str) -> int:
    return {"1": 1, "x": model.n_x, "q": model.n_q}[code]


def _sizes(model: Model, code: str) -> str:
    """What a column's width is for the loaded robot, for messages."""
    if code == "x":
        return (f"the robot ({model.config.source}) has {model.n_x} task coordinates: "
                f"{', '.join(model.task_coordinates)}")
    return f"the robot ({model.config.source}) has {model.n_q} actuators"


def _check_finite(path: Path, name: str, a: np.ndarray, csv_names: list[str] | None) -> None:
    a2 = a if a.ndim == 2 else a[:, None]
    bad = np.argwhere(~np.isfinite(a2))
    if bad.size:
        row, j = (int(v) for v in bad[0])
        value = float(a2[row, j])
        col = (csv_names[j] if csv_names else (name if a.ndim == 1 else f"{name}[{j}]"))
        where = f"row {row}" + (f" (line {row + 2})" if csv_names else "")
        more = f"; {len(bad)} such entries" if len(bad) > 1 else ""
        raise ModelError(f"{path}: column {col}, {where}: {value!r} is not finite{more}",
                         row=row)


def load_log(model: Model, path: str | Path) -> Log:
    """Read and check a .npz or .csv log.

    A ``.npz`` log holds arrays named as `COLUMNS` (t of shape (n,), X (n, n_x), Xdot, Xddot,
    F_X, tau_d (n, n_x), tau_a, q, qdot (n, n_q)) and optionally the scalars noise and period;
    a saved `SimulationResult` has them all. The log a robot writes, as CSV: a header row,
    then one row per sample at a constant rate, with the columns

    - ``t`` (s);
    - ``X_0 .. X_{n_x-1}``: the pose in the robot's task coordinates (`Model.task_coordinates`;
      the 2RPU-2SPR's z, alpha, beta in m, rad, rad), or ``q_0 .. q_{n_q-1}``: the limb
      lengths (m) or crank angles (rad, `Model.actuator_units`), from which X is found by
      forward kinematics;
    - optionally ``Xdot_*`` (m/s, rad/s) or ``qdot_*`` (m/s, or rad/s for a crank),
      ``Xddot_*``;
    - ``tau_a_0 .. tau_a_{n_q-1}``: the actuator efforts (N, or N m for a crank), or
      ``F_X_*`` (N, N m).

    Other columns are ignored.

    Parameters
    ----------
    model : Model
        The model (the widths n_x and n_q).
    path : str or Path
        A ``.npz`` or ``.csv`` file.

    Returns
    -------
    Log

    Raises
    ------
    ModelError
        Naming the file, column and row of the first problem: another suffix, an unreadable
        or truncated file, widths other than the robot's (more columns of a kind than it has
        coordinates or actuators, too), columns of different lengths, NaN or Inf.

    Examples
    --------
    >>> import csv, pathlib, tempfile
    >>> from prm_sync import Model
    >>> from prm_sync.identification import load_log
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "log.csv"
    >>> cols = ["t"] + [f"X_{i}" for i in range(3)] + [f"tau_a_{i}" for i in range(4)]
    >>> with open(path, "w", newline="") as f:
    ...     w = csv.writer(f)
    ...     _ = w.writerow(cols)
    ...     for k in range(5):
    ...         _ = w.writerow([k * 1e-3, 0.75, 0, 0, 40, 40, 40, 40])
    >>> log = load_log(Model(), path)
    >>> log.n, log.columns["X"].shape, log.columns["tau_a"].shape
    (5, (5, 3), (5, 4))
    """
    path = Path(path)
    if path.suffix not in (".npz", ".csv"):
        raise ModelError(f"{path}: expected a .npz or .csv log")
    if path.is_dir():
        raise ModelError(f"{path}: cannot read the log: it is a directory")
    if not path.is_file():
        raise ModelError(f"{path}: cannot read the log: no such file")
    columns: dict[str, np.ndarray] = {}
    csv_names: dict[str, list[str]] = {}
    scalars: dict[str, float] = {}
    if path.suffix == ".npz":
        raw = read_npz(path, "the log", [*COLUMNS, *SCALARS],
                       not_npz="cannot read the log (truncated or not an .npz archive)")
        for k, a in raw.items():
            if a.dtype.kind not in "iuf":
                raise ModelError(f"{path}: column {k}: expected numbers, got dtype {a.dtype}")
            if k in SCALARS:
                if a.shape != ():
                    raise ModelError(f"{path}: entry {k}: expected a scalar, got {a.shape}")
                scalars[k] = float(a)
                continue
            w = _width(model, COLUMNS[k])
            want = (a.shape[0],) if w == 1 else (a.shape[0] if a.ndim else 0, w)
            if a.shape != want:
                shape = "(n,)" if w == 1 else f"(n, {w})"
                raise ModelError(f"{path}: column {k}: expected shape {shape}, got {a.shape}"
                                 + ("" if w == 1 else f" ({_sizes(model, COLUMNS[k])}; a log "
                                    "of another robot? give its --config)"))
            columns[k] = a.astype(float)
    else:
        try:
            # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column name
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise ModelError(f"{path}: cannot read the log: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise ModelError(f"{path}: cannot read the log: not UTF-8 text (byte {exc.start}: "
                             f"{exc.object[exc.start:exc.start + 1]!r})") from None
        try:
            rows = list(csv.reader(io.StringIO(text)))
        except csv.Error as exc:
            raise ModelError(f"{path}: not a CSV log: {exc}") from None
        rows = [r for r in rows if r]
        if not rows:
            raise ModelError(f"{path}: empty file (expected a header row and data rows)")
        if len(rows) == 1:
            raise ModelError(f"{path}: a header row and no data rows (the log is empty)")
        header = [h.strip() for h in rows[0]]
        for i, r in enumerate(rows[1:]):
            if len(r) != len(header):
                raise ModelError(f"{path}: row {i} (line {i + 2}) has {len(r)} fields, the "
                                 f"header has {len(header)} (a truncated file?)", row=i)
        for key, code in COLUMNS.items():
            w = _width(model, code)
            names = ["t"] if key == "t" else [f"{key}_{j}" for j in range(w)]
            extra = f"{key}_{w}"
            if key != "t" and extra in header:  # a log of a robot with more coordinates
                raise ModelError(f"{path}: column {extra}: the log has more {key} columns "
                                 f"than {key}_0 .. {key}_{w - 1}; {_sizes(model, code)} (a "
                                 "log of another robot? give its --config)")
            if not all(c in header for c in names):
                partial = [c for c in names if c in header]
                if partial:
                    missing = [c for c in names if c not in header]
                    raise ModelError(f"{path}: column {key}: has {partial} but not {missing}; "
                                     f"{_sizes(model, code)}")
                continue
            idx = [header.index(c) for c in names]
            arr = np.empty((len(rows) - 1, w))
            for i, r in enumerate(rows[1:]):
                for j, c in enumerate(idx):
                    try:
                        arr[i, j] = float(r[c])
                    except ValueError:
                        raise ModelError(f"{path}: column {names[j]}, row {i} (line {i + 2}): "
                                         f"{r[c]!r} is not a number", row=i) from None
            columns[key] = arr[:, 0] if key == "t" else arr
            csv_names[key] = names
    lengths = {k: v.shape[0] for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise ModelError(f"{path}: the columns have different lengths {lengths} (a truncated "
                         "file?)")
    if not columns:
        raise ModelError(f"{path}: no known columns (expected some of {', '.join(COLUMNS)})")
    if not next(iter(lengths.values())):
        raise ModelError(f"{path}: the log is empty (its columns have no rows)")
    for k, a in columns.items():
        _check_finite(path, k, a, csv_names.get(k))
    if "t" in columns:  # reversed, repeated or zero times
        check_times(columns["t"], str(path), "t", 2 if csv_names else None)
    for k, v in scalars.items():
        if not math.isfinite(v):
            raise ModelError(f"{path}: entry {k} = {v!r} is not finite")
        why = BOUNDS[k].problem(v)  # the domain simulate() has for them
        if why is not None:
            raise ModelError(f"{path}: entry {k} = {v!r}: {why}")
    return Log(str(path), columns, noise=scalars.get("noise"), period=scalars.get("period"))
