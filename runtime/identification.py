"""Offline identification: base parameters by least squares, physically consistent standard
parameters, validation on a second log.

The model is linear in the parameters: F_X = M Xddot + C Xdot + N = Y_b(X, Xdot, Xdot, Xddot)
beta, beta = P theta (n_base base parameters, combinations of the n_theta standard ones).
Stacking the samples of a log gives an over-determined linear system solved by (weighted)
least squares (Gautier and Khalil's inverse dynamic identification model).

Two kinds of log (`prepare`):

- exact: the simulator's own log holds, per sample, the plant's acceleration Xddot and the
  force F_X = J0^T tau_a - tau_d that produced it at that instant (see prm_control.h), so
  the regression holds to rounding;
- measured (a real robot: X or q, optionally Xdot or qdot, and tau_a, at a constant rate):
  velocities and accelerations are derived after a zero-phase low-pass filter, and the
  forces go through the same filter (parallel filtering), then both are decimated. See
  `prepare` for the choices and why.

The columns of a log, and the CSV a robot writes: `load_log`.

Then `identify` gives the least-squares estimate with standard errors, condition numbers and
warnings; `consistent_parameters` the standard parameters closest to it that are physical (a
QP, solved by prm_sync.qp); `validate` the force prediction on another log.

Units: X [m, rad, rad], Xdot [m/s, rad/s, rad/s], Xddot [m/s^2, rad/s^2, rad/s^2], task-space
forces F_X [N, N m, N m], actuator forces tau_a N, limb lengths q m, qdot m/s, t s; masses kg,
inertias kg m^2 (each base parameter has the unit of the standard parameter that defines it).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync.config.settings import BOUNDS, finite_number, shown

from . import fileio
from .model import Model, ModelError
from .qp import solve_qp
from .results import check_times, read_npz

#: Logged columns the identification reads, and their widths ("x" for n_x, "q" for n_q).
COLUMNS = {"t": "1", "X": "x", "Xdot": "x", "Xddot": "x", "F_X": "x", "tau_a": "q",
           "tau_d": "x", "q": "q", "qdot": "q", "X_d": "x"}
#: Scalars of a simulator log: the disturbance amplitude and the control period.
SCALARS = ("noise", "period")
FORCE_MODES = ("auto", "received", "commanded")
VELOCITY_SOURCES = ("auto", "position", "velocity")
#: Warn when the condition number of the column-scaled regressor exceeds this.
COND_WARNING = 1e4
#: A base parameter whose standard error exceeds this fraction of its value is reported as
#: poorly determined.
POOR_RELATIVE_SE = 0.3
#: Relative precision of data and arithmetic: the residual's standard deviation is taken as
#: at least this fraction of the RMS force (an exact fit has rounding-level residuals).
NUMERICAL_FLOOR = 1e-9
#: Kaiser-window FIR: stop-band attenuation (dB) and transition width (fraction of f_c).
FILTER_ATTENUATION_DB = 100.0
FILTER_TRANSITION = 1.0
#: Default cut-off: this many times the trajectory's bandwidth, at most this fraction of
#: the sampling rate.
CUTOFF_FACTOR = 20.0
CUTOFF_MAX_FRACTION = 0.05


def base_regressor(model: Model, X: Any, Xdot: Any, Xdot_r: Any, Xddot_r: Any) -> np.ndarray:
    """The base regressor Y_b with Y_b beta = Y theta (`Model.base_regressor`).

    Parameters
    ----------
    model : Model
        The model.
    X : array_like, shape (n_x,) or (n, n_x)
        Pose [z, alpha, beta] (m, rad, rad).
    Xdot, Xdot_r : array_like, shape (n_x,) or (n, n_x)
        Velocity and reference velocity (m/s, rad/s, rad/s).
    Xddot_r : array_like, shape (n_x,) or (n, n_x)
        Reference acceleration (m/s^2, rad/s^2, rad/s^2).

    Returns
    -------
    ndarray, shape (n_x, n_base) or (n, n_x, n_base)

    Raises
    ------
    ModelError
        For a bad input or a pose outside the workspace.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import base_regressor
    >>> base_regressor(Model(), [0.75, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]).shape
    (3, 18)
    """
    return model.base_regressor(X, Xdot, Xdot_r, Xddot_r)


def parameter_units(model: Model) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The units of the standard and of the base parameters.

    Parameters
    ----------
    model : Model
        The model (its parameter names and base map).

    Returns
    -------
    tuple of (tuple of str, tuple of str)
        'kg' for a mass, 'kg m^2' for an inertia: per standard parameter (n_theta), then per
        base parameter (n_base; the unit of the standard parameter that defines it).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import parameter_units
    >>> std, base = parameter_units(Model())
    >>> std[:2], len(base)
    (('kg', 'kg m^2'), 18)
    """
    names = model.library.meta.THETA_NAMES
    std = tuple("kg" if n.startswith("m_") else "kg m^2" for n in names)
    return std, tuple(std[i] for i in model.base_map.independent)


# -- logs ---------------------------------------------------------------------------------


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
    - ``X_0 .. X_{n_x-1}``: the pose z, alpha, beta (m, rad, rad), or ``q_0 .. q_{n_q-1}``:
      the limb lengths (m), from which X is found by forward kinematics;
    - optionally ``Xdot_*`` (m/s, rad/s) or ``qdot_*`` (m/s), ``Xddot_*``;
    - ``tau_a_0 .. tau_a_{n_q-1}``: the actuator forces (N), or ``F_X_*`` (N, N m).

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
        or truncated file, wrong widths, columns of different lengths, NaN or Inf.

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
                raise ModelError(f"{path}: column {k}: expected shape {shape}, got {a.shape}")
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
            if not all(c in header for c in names):
                partial = [c for c in names if c in header]
                if partial:
                    missing = [c for c in names if c not in header]
                    raise ModelError(f"{path}: column {key}: has {partial} but not {missing}")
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


# -- the zero-phase filter ------------------------------------------------------------------


def lowpass_kernel(cutoff: float, rate: float, offset: float = 0.0) -> np.ndarray:
    """A symmetric (zero-phase) FIR low-pass: a Kaiser-windowed sinc.

    Cut-off `cutoff` Hz at the sampling rate `rate` Hz, a transition band
    ``FILTER_TRANSITION * cutoff`` wide around it and ``FILTER_ATTENUATION_DB`` of stop-band
    attenuation (pass-band ripple 1e-5), unit DC gain.

    Parameters
    ----------
    cutoff : float
        Cut-off frequency (Hz), in (0, rate / 2).
    rate : float
        Sampling rate (Hz).
    offset : float, optional
        Evaluates the interpolating kernel off the sample grid (in samples): filtering with
        offset o gives the filtered signal at fractional index k - o (used to centre a force
        held over each sample interval).

    Returns
    -------
    ndarray, shape (m,)
        The kernel, m odd.

    Raises
    ------
    ModelError
        If `cutoff` is not in (0, rate / 2).

    Examples
    --------
    >>> from prm_sync.identification import lowpass_kernel
    >>> h = lowpass_kernel(10.0, 1000.0)
    >>> h.size % 2, round(float(h.sum()), 12)
    (1, 1.0)
    """
    if not (0 < cutoff < rate / 2):
        raise ModelError(f"cutoff: must be in (0, {rate / 2:g}) Hz (half the sampling rate "
                         f"{rate:g} Hz), got {cutoff!r}")
    a = FILTER_ATTENUATION_DB
    width = 2 * math.pi * FILTER_TRANSITION * cutoff / rate
    n = int(math.ceil((a - 8) / (2.285 * width))) | 1
    x = np.arange(n) - (n - 1) / 2 - offset
    h = 2 * cutoff / rate * np.sinc(2 * cutoff / rate * x) * np.kaiser(n, 0.1102 * (a - 8.7))
    kernel: np.ndarray = h / h.sum()
    return kernel


def filtfilt_valid(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Convolve with a symmetric kernel along axis 0 (by FFT), only where it fits.

    Parameters
    ----------
    x : ndarray, shape (n, ...)
        The signal.
    h : ndarray, shape (m,)
        A symmetric kernel (`lowpass_kernel`), m <= n.

    Returns
    -------
    ndarray, shape (n - m + 1, ...)
        Sample j is aligned with ``x[j + (m - 1) // 2]``.

    Raises
    ------
    ModelError
        If the signal is shorter than the kernel.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.identification import filtfilt_valid
    >>> filtfilt_valid(np.ones((10, 2)), np.full(3, 1 / 3)).round(12)[:2]
    array([[1., 1.],
           [1., 1.]])
    """
    n, m = x.shape[0], h.size
    if n < m:
        raise ModelError(f"the filter needs {m} samples, the log has {n}")
    flat = x.reshape(n, -1)
    size = 1 << int(math.ceil(math.log2(n + m - 1)))
    y = np.fft.irfft(np.fft.rfft(flat, size, axis=0) * np.fft.rfft(h, size)[:, None], size,
                     axis=0)
    return y[m - 1:n].reshape((n - m + 1,) + x.shape[1:])


def trajectory_bandwidth(t: np.ndarray, X: np.ndarray) -> float:
    """The motion's bandwidth (Hz), for the default cut-off.

    The highest frequency at which the power spectrum of a coordinate of X (detrended, Hann
    window) exceeds both 1e-6 of its peak and 1000 times its noise floor (the median over the
    upper half of the frequencies); the largest over the coordinates.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s), at a constant rate.
    X : ndarray, shape (n, n_x)
        Poses (m, rad, rad).

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.identification import trajectory_bandwidth
    >>> t = np.arange(2000) * 1e-3
    >>> X = np.column_stack([np.sin(2 * np.pi * 2 * t)] * 3)
    >>> 2.0 <= trajectory_bandwidth(t, X) < 3.0
    True
    """
    dt = float(np.median(np.diff(t)))
    n = len(t)
    x = X - X.mean(axis=0)
    x = x - np.outer(np.linspace(-0.5, 0.5, n), x[-1] - x[0])
    spec = np.abs(np.fft.rfft(x * np.hanning(n)[:, None], axis=0)) ** 2
    f = np.fft.rfftfreq(n, dt)
    band = float(f[min(1, len(f) - 1)])
    for j in range(spec.shape[1]):
        p = spec[:, j]
        if not np.any(p > 0):
            continue
        floor = float(np.median(p[len(p) // 2:]))
        above = np.flatnonzero(p > max(1e-6 * float(p.max()), 1e3 * floor))
        if above.size:
            band = max(band, float(f[above[-1]]))
    return band


# -- the regression -----------------------------------------------------------------------


@dataclass
class Regression:
    """Stacked samples of F = W beta (`prepare`), and how they were made.

    Parameters
    ----------
    W : ndarray, shape (n, n_x, n_base)
        The base regressor per sample.
    F : ndarray, shape (n, n_x)
        The task-space forces (N, N m, N m).
    t : ndarray, shape (n,)
        Their times (s).
    method : str
        "exact" or "filtered".
    notes : list of str
        What was derived and how.
    path : str, optional
        The log's file.
    cutoff : float, optional
        The filter's cut-off (Hz), for a filtered log.
    decimation : int, optional
        Every how many samples one was kept.
    noise_std : ndarray, shape (n_x,), optional
        The stated noise of F per component after the preparation (N, N m), when the log
        states it (a simulator log's disturbance amplitude).
    force : str, optional
        The force used: "received" or "commanded".

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log))
    >>> reg.method, reg.W.shape, reg.F.shape
    ('exact', (500, 3, 18), (500, 3))
    """

    W: np.ndarray
    F: np.ndarray
    t: np.ndarray
    method: str
    notes: list[str]
    path: str = ""
    cutoff: float | None = None
    decimation: int = 1
    noise_std: np.ndarray | None = None
    force: str = "received"


def _forces(model: Model, log: Log, force: str, X_force: np.ndarray) -> tuple[np.ndarray, str,
                                                                              list[str]]:
    """The task-space force of each sample, and which one (received or commanded)."""
    c, notes = log.columns, list[str]()
    if force not in FORCE_MODES:
        raise ModelError(f"force: expected one of {', '.join(FORCE_MODES)}, got {force!r}")
    if force == "auto":
        force = "received" if "F_X" in c or log.has("tau_a", "tau_d") else "commanded"
    if force == "received":
        if "F_X" in c:
            return c["F_X"], force, notes
        if not log.has("tau_a", "tau_d"):
            raise ModelError(f"{log.path}: force = 'received' needs the column F_X, or tau_a "
                             "and tau_d")
        J0 = model.jacobian(X_force)
        return np.einsum("nij,ni->nj", J0, c["tau_a"]) - c["tau_d"], force, notes
    if "tau_a" in c:
        J0 = model.jacobian(X_force)
        F = np.einsum("nij,ni->nj", J0, c["tau_a"])
        notes.append("F_X = J0(X)^T tau_a: an unknown disturbance acts as noise")
        return F, force, notes
    if "F_X" in c:
        return c["F_X"], force, notes
    raise ModelError(f"{log.path}: the log has neither F_X nor tau_a (no force to identify "
                     "from)")


def _pose(model: Model, log: Log) -> tuple[np.ndarray, list[str]]:
    c = log.columns
    if "X" in c:
        return c["X"], []
    if "q" not in c:
        raise ModelError(f"{log.path}: the log has neither X nor q (the pose)")
    X0 = np.broadcast_to(np.asarray(model.config.trajectory.offset, float), (log.n, model.n_x))
    try:
        X = model.forward_kinematics(c["q"], X0)
    except ModelError as exc:
        raise ModelError(f"{log.path}: column q: forward kinematics failed at row {exc.row}: "
                         f"{exc}", row=exc.row) from None
    return X, ["X from q by the forward kinematics"]


def _sample_rate(log: Log) -> float:
    if "t" not in log.columns:
        raise ModelError(f"{log.path}: the log has no t (the sample times are needed to "
                         "differentiate)")
    t = log.columns["t"]
    dt = np.diff(t)
    if dt.size == 0:
        raise ModelError(f"{log.path}: too few samples: {log.n}")
    step = float(np.median(dt))
    bad = np.flatnonzero(~(np.abs(dt - step) <= 1e-6 * abs(step)))
    if not step > 0 or bad.size:
        i = int(bad[0]) + 1 if bad.size else 1
        raise ModelError(f"{log.path}: column t, row {i}: the samples must be equally spaced "
                         f"and increasing (step {step:g} s; t[{i - 1}] = {t[i - 1]!r}, "
                         f"t[{i}] = {t[i]!r})", row=i)
    return 1.0 / step


def prepare(model: Model, log: Log, *, force: str = "auto", cutoff: float | None = None,
            decimation: int | None = None, velocity_from: str = "auto",
            hold: bool | None = None, filtered: bool | None = None) -> Regression:
    """The samples of the regression F = W beta from a log.

    Exact (the log has Xddot, and the force is the one received, or no disturbance acted):
    W = Y_b(X, Xdot, Xdot, Xddot) per sample, F the logged force.

    Filtered (no Xddot; or forced with ``filtered=True``, e.g. the commanded force of a log
    with a disturbance, whose own acceleration is then in Xddot): a measured log.

    - A zero-phase FIR low-pass (`lowpass_kernel`; cut-off `cutoff` Hz, default
      ``CUTOFF_FACTOR`` x the motion's bandwidth, at most ``CUTOFF_MAX_FRACTION`` of the
      sampling rate) is applied to the pose and to the forces (parallel filtering), and to
      the velocities when they are used.
    - Velocity and acceleration are central differences of the filtered signal: from the
      pose (``velocity_from="position"``, the default when a pose is logged: encoders are
      precise, and the derivative of a filtered position with 1e-6 noise is far less noisy
      than a logged velocity) or from the logged velocity (Xdot, or qdot mapped by J0).
    - `hold` (default: when the force comes from tau_a): tau_a is held over each sample
      interval (a digital controller's zero-order hold), so the force of sample k acts from
      t_k to t_k+1. It is evaluated with J0 at the middle of the interval and filtered with a
      half-sample offset, which aligns it with the central differences.
    - The first and last (len(kernel) - 1) / 2 samples are dropped (the filter does not fit
      there), then the samples are decimated by `decimation` (default: the sampling rate
      over the filter's noise bandwidth 1 / sum(h^2) samples, i.e. about half the cut-off's
      Nyquist rate, so that filtered noise and the slow errors of the derived signals are
      nearly uncorrelated between the kept samples and the standard errors hold: over 40
      disturbance seeds they cover the true values as a calibrated, slightly conservative
      estimator does).

    Parameters
    ----------
    model : Model
        The model.
    log : Log
        The log (`load_log`, `Log.from_result`).
    force : {"auto", "received", "commanded"}, optional
        The force regressed on: the one the plant received (F_X, or J0^T tau_a - tau_d), or
        the commanded J0^T tau_a; "auto": received when the log has it.
    cutoff : float, optional
        The low-pass cut-off (Hz) of a filtered log.
    decimation : int, optional
        Keep one sample in this many (filtered log).
    velocity_from : {"auto", "position", "velocity"}, optional
        Where the velocity of a filtered log comes from.
    hold : bool, optional
        Whether the force is held over each sample interval.
    filtered : bool, optional
        Force the filtered (True) or exact (False) treatment; None: by the log's columns.

    Returns
    -------
    Regression

    Raises
    ------
    ModelError
        For a bad option value (named), a log without a pose or without forces, too few
        samples for the filter, or an uneven sampling rate.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log), filtered=True, cutoff=40.0)
    >>> reg.method, reg.cutoff, reg.W.shape[1:]
    ('filtered', 40.0, (3, 18))
    """
    c, notes = log.columns, list[str]()
    n_x = model.n_x
    if cutoff is not None and not (finite_number(cutoff) and cutoff > 0):
        raise ModelError(f"cutoff: expected a positive number of Hz, got {cutoff!r}")
    if decimation is not None and not (isinstance(decimation, (int, np.integer))
                                       and not isinstance(decimation, bool) and decimation >= 1):
        raise ModelError(f"decimation: expected a positive integer, got {decimation!r}")
    if velocity_from not in VELOCITY_SOURCES:
        raise ModelError(f"velocity_from: expected one of {', '.join(VELOCITY_SOURCES)}, got "
                         f"{velocity_from!r}")
    X, pose_notes = _pose(model, log)
    notes += pose_notes
    if force == "auto" and "F_X" not in c and log.has("tau_a", "tau_d"):
        force = "received"
    commanded_with_disturbance = (force == "commanded" and "Xddot" in c
                                  and (log.noise is None or log.noise > 0)
                                  and not ("tau_d" in c and not np.any(c["tau_d"])))
    if filtered is None:
        filtered = "Xddot" not in c or commanded_with_disturbance
    if not filtered:
        if "Xddot" not in c:
            raise ModelError(f"{log.path}: filtered = False needs the column Xddot")
        given = [k for k, v in (("cutoff", cutoff), ("decimation", decimation)) if v is not None]
        if given:  # they would be ignored silently
            verb, them = ("apply", "them") if len(given) > 1 else ("applies", "it")
            raise ModelError(f"{log.path}: {' and '.join(given)} {verb} to a measured log "
                             "(low-pass filtered); this one is identified exactly from its "
                             f"logged Xddot: leave {them} out (or pass filtered=True to "
                             "filter it)")
        if "Xdot" not in c:
            raise ModelError(f"{log.path}: the log has Xddot but no Xdot")
        F, force, fnotes = _forces(model, log, force, X)
        W = model.base_regressor(X, c["Xdot"], c["Xdot"], c["Xddot"])
        noise_std = None
        if force == "received":
            noise_std = np.zeros(n_x)
        elif log.noise is not None:
            noise_std = np.full(n_x, log.noise / math.sqrt(3))
        t = c["t"] if "t" in c else np.arange(log.n, dtype=float)
        return Regression(W, F, t, "exact", notes + fnotes + [
            "exact: the logged acceleration and force of each sample"], log.path,
            noise_std=noise_std, force=force)

    if commanded_with_disturbance:
        notes.append("the commanded force with a disturbance: the logged Xddot contains the "
                     "disturbance's own acceleration (it would bias least squares), so the "
                     "measured-log path is used")
    rate = _sample_rate(log)
    t = c["t"]
    if log.n < 3:
        raise ModelError(f"{log.path}: too few samples for a measured log: {log.n}")
    if velocity_from == "auto":
        velocity_from = "position"
    if velocity_from == "velocity" and not ("Xdot" in c or "qdot" in c):
        raise ModelError(f"{log.path}: velocity_from = 'velocity' needs Xdot or qdot")
    band = trajectory_bandwidth(t, c["X_d"] if "X_d" in c else X)
    if cutoff is None:
        cutoff = min(max(CUTOFF_FACTOR * band, 4 * rate / log.n), CUTOFF_MAX_FRACTION * rate)
        notes.append(f"cut-off {cutoff:.4g} Hz = min({CUTOFF_FACTOR:g} x the motion's "
                     f"bandwidth {band:.3g} Hz, {CUTOFF_MAX_FRACTION:g} x the sampling rate "
                     f"{rate:.6g} Hz)")
    else:
        if not (isinstance(cutoff, (int, float)) and math.isfinite(cutoff) and cutoff > 0):
            raise ModelError(f"cutoff: expected a positive number of Hz, got {cutoff!r}")
        if cutoff < 2 * band:
            notes.append(f"cut-off {cutoff:g} Hz is below twice the motion's bandwidth "
                         f"({band:.3g} Hz): the filter distorts the motion")
    h = lowpass_kernel(cutoff, rate)
    half = (h.size - 1) // 2
    if log.n < h.size + 2 * model.n_base:
        raise ModelError(f"{log.path}: too few samples for the filter: {log.n} samples of "
                         f"{1 / rate:g} s, the low-pass at {cutoff:g} Hz needs {h.size} plus "
                         f"{2 * model.n_base}; log longer or raise --cutoff")
    if hold is None:
        hold = "tau_a" in c and "F_X" not in c
    X_force = np.vstack([0.5 * (X[1:] + X[:-1]), X[-1:]]) if hold else X
    F, force, fnotes = _forces(model, log, force, X_force)
    notes += fnotes
    LF = filtfilt_valid(F, lowpass_kernel(cutoff, rate, 0.5) if hold else h)
    LX = filtfilt_valid(X, h)
    dt = 1.0 / rate
    if velocity_from == "position":
        LV = np.gradient(LX, dt, axis=0)
        notes.append("velocity and acceleration: central differences of the filtered pose")
    else:
        V = c["Xdot"] if "Xdot" in c else _xdot_from_qdot(model, X, c["qdot"])
        LV = filtfilt_valid(V, h)
        notes.append("acceleration: central differences of the filtered velocity")
    LA = np.gradient(LV, dt, axis=0)
    if decimation is None:
        decimation = max(1, int(1.0 / float(np.sum(h * h))))
    elif not (isinstance(decimation, int) and decimation >= 1):
        raise ModelError(f"decimation: expected a positive integer, got {decimation!r}")
    keep = slice(2, LX.shape[0] - 2, decimation)  # where both differences are central
    W = model.base_regressor(LX[keep], LV[keep], LV[keep], LA[keep])
    tt = t[half:half + LX.shape[0]][keep]
    noise_std = None
    if log.noise is not None and force == "commanded":
        noise_std = np.full(n_x, log.noise / math.sqrt(3) * float(np.linalg.norm(h)))
    elif force == "received":
        noise_std = np.zeros(n_x)
    notes.append(f"filtered: zero-phase low-pass {cutoff:.4g} Hz ({h.size} taps), "
                 f"{half} samples dropped at each end, decimated by {decimation}"
                 + (", force held over each sample (zero-order hold)" if hold else ""))
    return Regression(W, LF[keep], tt, "filtered", notes, log.path, cutoff=cutoff,
                      decimation=decimation, noise_std=noise_std, force=force)


def _xdot_from_qdot(model: Model, X: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Xdot with J0 Xdot = qdot in the least-squares sense (n_q > n_x: redundant limbs)."""
    J0 = model.jacobian(X)
    return np.stack([np.linalg.lstsq(J, v, rcond=None)[0] for J, v in zip(J0, qdot)])


# -- least squares ------------------------------------------------------------------------


@dataclass
class Identification:
    """Least-squares base parameters and what goes with them.

    Parameters
    ----------
    beta : ndarray, shape (n_base,)
        The estimates, in the units of `units`.
    std_error : ndarray, shape (n_base,)
        Their standard errors.
    cond : float
        Condition number of the stacked weighted regressor.
    cond_scaled : float
        The same with unit-norm columns (insensitive to the parameters' units).
    residual_rms : ndarray, shape (n_x,)
        RMS residual per task component (N, N m, N m).
    n_samples : int
        Samples used.
    notes : list of str
        What was derived from the log, and how.
    names, units : tuple of str
        The base parameters' definitions (e.g. "Iyy_upper_1 + Iyy_lower_1") and units.
    cov : ndarray, shape (n_base, n_base)
        Covariance of beta.
    weights : ndarray, shape (n_x,)
        The row weights used (1/N, 1/(N m)).
    warnings, poorly_determined : list of str
        Warnings, and the combinations of the smallest singular values of the scaled
        regressor, as text.
    information : ndarray, shape (n_base, n_base)
        The information matrix (inverse covariance).
    method, path : str
        "exact" or "filtered", and the log's file.
    consistent : Consistent, optional
        The physically consistent standard parameters (`consistent_parameters`), if computed.
    validation : list of Validation
        The predictions on other logs (`validate`).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log)
    >>> result.method, result.n_samples, result.beta.shape
    ('exact', 500, (18,))
    >>> bool(abs(result.beta - model.base_parameters()).max() < 1e-6)   # exact data
    True
    """

    beta: np.ndarray
    std_error: np.ndarray
    cond: float
    cond_scaled: float
    residual_rms: np.ndarray
    n_samples: int
    notes: list[str]
    names: tuple[str, ...] = field(default=())
    units: tuple[str, ...] = field(default=())
    cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    weights: np.ndarray = field(default_factory=lambda: np.ones(0))
    warnings: list[str] = field(default_factory=list)
    poorly_determined: list[str] = field(default_factory=list)
    information: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    method: str = ""
    path: str = ""
    consistent: Consistent | None = None
    validation: list[Validation] = field(default_factory=list)

    def table(self, reference: np.ndarray | None = None) -> str:
        """The estimates as a text table (what ``prm-sync identify`` prints).

        Parameters
        ----------
        reference : array_like, shape (n_base,), optional
            Values to compare with (e.g. ``model.base_parameters()``): adds the columns
            "configured" and "(LS-cfg)/se".

        Returns
        -------
        str
            A line per base parameter (name, unit, estimate, standard error, and the consistent
            estimate if computed), then the samples, condition numbers, residual RMS, the
            validations, notes and warnings.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> idn.identify_log(model, log).table().splitlines()[1].split()
        ['m_platform', 'kg', '12.75', '...', '12.75']
        """
        names = self.names or tuple(f"beta[{i}]" for i in range(self.beta.size))
        units = self.units or ("",) * self.beta.size
        head = f"{'base parameter':<56}{'unit':<8}{'LS estimate':>12}{'std err':>10}"
        cons = self.consistent.beta if self.consistent is not None else None
        if cons is not None:
            head += f"{'consistent':>12}"
        if reference is not None:
            head += f"{'configured':>12}{'(LS-cfg)/se':>12}"
        lines = [head]
        for i, name in enumerate(names):
            row = (f"{name[:55]:<56}{units[i]:<8}{self.beta[i]:>12.5g}"
                   f"{self.std_error[i]:>10.3g}")
            if cons is not None:
                row += f"{cons[i]:>12.5g}"
            if reference is not None:
                z = ((self.beta[i] - reference[i]) / self.std_error[i] if self.std_error[i]
                     else 0.0)
                row += f"{reference[i]:>12.5g}{z:>12.2f}"
            lines.append(row)
        lines.append(f"{self.method} log, {self.n_samples} samples; condition number "
                     f"{self.cond:.4g} (unit columns {self.cond_scaled:.4g}); residual RMS "
                     f"{np.array2string(self.residual_rms, precision=3)} [N, N m, N m]")
        if self.consistent is not None:
            c = self.consistent
            lines.append(f"consistent estimate: {c.active} constraints active, base-parameter "
                         f"distance {c.distance:.3g} standard errors (Mahalanobis), QP "
                         f"{c.iterations} iterations")
        for v in self.validation:
            lines.append(v.text())
        lines += [f"note: {n}" for n in self.notes]
        lines += [f"poorly determined: {p}" for p in self.poorly_determined]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """Everything, as JSON-ready Python values (``prm-sync identify --json``).

        Returns
        -------
        dict
            log, method, n_samples, base_parameters (name, unit, estimate, std_error each),
            covariance, cond, cond_scaled, residual_rms, weights, notes, warnings,
            poorly_determined, consistent (if computed) and validation.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> d = idn.identify_log(model, log, consistent=False).to_dict()
        >>> d["method"], d["base_parameters"][0]["name"], "consistent" in d
        ('exact', 'm_platform', False)
        """
        d: dict[str, Any] = {
            "log": self.path, "method": self.method, "n_samples": self.n_samples,
            "base_parameters": [
                {"name": n, "unit": u, "estimate": float(b), "std_error": float(s)}
                for n, u, b, s in zip(self.names, self.units, self.beta, self.std_error)],
            "covariance": self.cov.tolist(), "cond": self.cond,
            "cond_scaled": self.cond_scaled, "residual_rms": self.residual_rms.tolist(),
            "weights": self.weights.tolist(), "notes": self.notes, "warnings": self.warnings,
            "poorly_determined": self.poorly_determined,
        }
        if self.consistent is not None:
            d["consistent"] = self.consistent.to_dict()
        d["validation"] = [v.to_dict() for v in self.validation]
        return d

    def to_json(self) -> str:
        """`to_dict` as JSON text (NaN allowed).

        Returns
        -------
        str

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> import json
        >>> json.loads(idn.identify_log(model, log, consistent=False).to_json())["n_samples"]
        500
        """
        return json.dumps(self.to_dict(), indent=2, allow_nan=True)


def _combination(v: np.ndarray, names: tuple[str, ...], limit: int = 4) -> str:
    """'0.71 beta[3] (m_lower_1) - 0.70 beta[6] (m_upper_1)' for a unit vector v."""
    order = np.argsort(-np.abs(v))[:limit]
    parts = []
    for k, i in enumerate(order):
        if abs(v[i]) < 0.05 * abs(v[order[0]]):
            break
        sign = "-" if v[i] < 0 else ("+" if k else "")
        parts.append(f"{sign} {abs(v[i]):.2f} [{names[i]}]".strip())
    return " ".join(parts)


def identify(model: Model, X: Any, Xdot: Any, Xddot: Any, F_X: Any,
             weights: Any = None) -> Identification:
    """Least-squares base parameters from samples of the motion and the applied forces.

    Solves F_X = Y_b(X, Xdot, Xdot, Xddot) beta in the least-squares sense, stacked over the
    samples (`least_squares`).

    Parameters
    ----------
    model : Model
        The model (its base regressor).
    X : array_like, shape (n, n_x)
        Poses [z, alpha, beta] (m, rad, rad).
    Xdot : array_like, shape (n, n_x)
        Task velocities (m/s, rad/s, rad/s).
    Xddot : array_like, shape (n, n_x)
        Task accelerations (m/s^2, rad/s^2, rad/s^2).
    F_X : array_like, shape (n, n_x)
        Task forces (N, N m, N m); from actuator forces, F_X = J0(X)^T tau_a.
    weights : None, "auto" or array_like, shape (n_x,), optional
        Row weights, as for `least_squares`.

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        If the arrays' shapes differ from (n, n_x), a row is not finite, there are too few
        samples, the weights are bad, a sample is outside the model's domain, or the data
        leave a base parameter unidentified (rank deficient).

    Examples
    --------
    Exact forces at random states recover the configured base parameters:

    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.identification import identify
    >>> model = Model()
    >>> rng = np.random.default_rng(0)
    >>> X = np.column_stack([rng.uniform(0.7, 0.8, 50), rng.uniform(-0.2, 0.2, (50, 2))])
    >>> V, A = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    >>> F_X = model.regressor(X, V, V, A) @ model.theta             # exact dynamics
    >>> est = identify(model, X, V, A, F_X)
    >>> bool(np.allclose(est.beta, model.base_parameters(), rtol=1e-8))
    True
    """
    X, Xdot, Xddot, F_X = (np.ascontiguousarray(a, dtype=float) for a in (X, Xdot, Xddot, F_X))
    n, n_x = X.shape[0], model.n_x
    for name, a in (("X", X), ("Xdot", Xdot), ("Xddot", Xddot), ("F_X", F_X)):
        if a.ndim != 2 or a.shape != (n, n_x):
            raise ModelError(f"{name}: expected shape ({n}, {n_x}) like X, got {a.shape}")
        if not np.all(np.isfinite(a)):
            row = int(np.argwhere(~np.isfinite(a))[0][0])
            raise ModelError(f"{name}: row {row} is not finite: {a[row].tolist()}", row=row)
    _enough(model, n, "")
    W = model.base_regressor(X, Xdot, Xdot, Xddot)
    return least_squares(model, W, F_X, weights=weights)


def _enough(model: Model, n: int, where: str) -> None:
    need = model.n_base // model.n_x + 1
    if n * model.n_x < model.n_base + 1 or n < need:
        raise ModelError(f"{where}too few samples: {n}, at least {need} are needed for "
                         f"{model.n_base} base parameters from {model.n_x} equations each")


def least_squares(model: Model, W: np.ndarray, F: np.ndarray, *, weights: Any = None,
                  noise_std: np.ndarray | None = None, where: str = "") -> Identification:
    """Weighted least squares on W beta = F.

    Parameters
    ----------
    model : Model
        The model (the base parameters' names and units).
    W : ndarray, shape (n, n_x, n_base)
        The base regressor per sample.
    F : ndarray, shape (n, n_x)
        The forces (N, N m, N m).
    weights : None, "auto" or array_like, shape (n_x,), optional
        None: 1 per component; "auto": 1 / the residual RMS of each component from an
        unweighted first pass (Gautier's weighting by the noise of each equation); or n_x
        positive numbers.
    noise_std : ndarray, shape (n_x,), optional
        The stated noise of F per component (N, N m): turns on the check of the residual
        against it (a warning when the model does not explain the data).
    where : str, optional
        Prefix of the messages (the log's name).

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        For too few samples, bad weights, or a rank-deficient regressor (naming the
        unidentifiable combinations of base parameters).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> reg = idn.prepare(model, idn.load_log(model, log))
    >>> idn.least_squares(model, reg.W, reg.F).n_samples
    500
    """
    n, n_x, n_base = W.shape
    names = model.base_map.names
    _enough(model, n, where)
    if weights is None:
        w = np.ones(n_x)
    elif isinstance(weights, str) and weights == "auto":
        first = least_squares(model, W, F, where=where)
        floor = NUMERICAL_FLOOR * max(float(np.sqrt(np.mean(F**2))), 1e-300)
        w = 1.0 / np.maximum(first.residual_rms, floor)
        w = w / w.max()
    else:
        try:
            w = np.asarray(weights, float)
        except (TypeError, ValueError):
            w = np.zeros(0)
        if w.shape != (n_x,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ModelError(f"weights: expected {n_x} positive numbers, got {weights!r}")
    A = (W * w[None, :, None]).reshape(-1, n_base)
    b = (F * w).reshape(-1)
    cols = np.linalg.norm(A, axis=0)
    zero = np.flatnonzero(cols == 0)
    if zero.size:
        raise ModelError(f"{where}rank-deficient log: the data do not excite "
                         + ", ".join(f"[{names[i]}]" for i in zero)
                         + " (their regressor columns are zero)")
    As = A / cols
    U, s, Vt = np.linalg.svd(As, full_matrices=False)
    tol = max(As.shape) * np.finfo(float).eps * s[0] * 10
    if s[-1] <= tol:
        null = [Vt[k] / cols for k in range(len(s)) if s[k] <= tol]
        combos = "; ".join(_combination(v / np.linalg.norm(v), names) for v in null)
        raise ModelError(f"{where}rank-deficient log: rank {int(np.sum(s > tol))} of {n_base}; "
                         f"the data do not determine these combinations of base parameters "
                         f"(unit coefficients): {combos}. Use a trajectory that excites "
                         "them (prm-sync excitation)")
    # beta = diag(1/cols) V diag(1/s) U^T b
    beta = (Vt.T @ ((U.T @ b) / s)) / cols
    r = b - A @ beta
    dof = A.shape[0] - n_base
    # The residual variance, at least (NUMERICAL_FLOOR x the RMS force)^2: data and
    # arithmetic are not more precise than that, even when the fit is exact.
    sigma2 = max(float(r @ r) / dof, (NUMERICAL_FLOOR * float(np.sqrt(np.mean(b**2)))) ** 2)
    Ainv = Vt.T / s  # (A/cols)^+ covariance factor
    cov = sigma2 * (Ainv @ Ainv.T) / np.outer(cols, cols)
    se = np.sqrt(np.diag(cov))
    resid = F - np.einsum("nij,j->ni", W, beta)
    rms = np.sqrt(np.mean(resid**2, axis=0))
    std_units, units = parameter_units(model)
    # Inverse covariance (an exact fit, sigma2 = 0, keeps A^T A: only its shape is used then).
    info = (A.T @ A) / sigma2 if sigma2 > 0 else A.T @ A  # sigma2 = 0 only for F = 0
    result = Identification(
        beta=beta, std_error=se, cond=float(np.linalg.cond(A)), cond_scaled=float(s[0] / s[-1]),
        residual_rms=rms, n_samples=n, notes=[], names=names, units=units, cov=cov,
        weights=w, information=info)
    # Poorly determined: relative standard error above POOR_RELATIVE_SE, and the directions
    # of the smallest singular values.
    rel = se / np.maximum(np.abs(beta), 1e-300)
    for i in np.flatnonzero(rel > POOR_RELATIVE_SE):
        result.poorly_determined.append(
            f"[{names[i]}] = {beta[i]:.4g} +- {se[i]:.2g} {units[i]} (relative standard error "
            f"{rel[i]:.2g})")
    for k in range(min(2, len(s))):
        v = Vt[-1 - k] / cols
        result.poorly_determined.append(
            f"singular value {s[-1 - k] / s[0]:.2g} of the largest (unit columns): "
            + _combination(v / np.linalg.norm(v), names))
    if result.cond_scaled > COND_WARNING:
        result.warnings.append(
            f"condition number {result.cond_scaled:.3g} (unit columns) above {COND_WARNING:g}: "
            "the trajectory excites some combinations weakly; the estimates of those are "
            "sensitive to noise and model errors (see 'poorly determined')")
    if noise_std is not None:
        stated = np.asarray(noise_std, float)
        scale = float(np.sqrt(np.mean(F**2)))
        far = rms > 3 * stated + 1e-9 * scale
        if np.any(far):
            comp = ", ".join(f"component {j}: {rms[j]:.3g} against {stated[j]:.3g}"
                             for j in np.flatnonzero(far))
            result.warnings.append(
                f"the residual is far above the stated noise ({comp}, in N or N m): the model "
                "does not explain the data (unmodelled friction or disturbance, wrong "
                "geometry, misaligned time stamps)")
    _check_physical(model, result)
    return result


def _check_physical(model: Model, result: Identification) -> None:
    """Warn for base parameters that must be positive for any physical robot (those whose
    definition adds masses or inertias with positive coefficients) and are not."""
    P = model.base_map.P
    for i, row in enumerate(P):
        if np.all(row >= 0) and not result.beta[i] > 0:
            kind = "mass" if result.units[i] == "kg" else "inertia"
            result.warnings.append(
                f"the {kind} estimate [{result.names[i]}] = {result.beta[i]:.4g} "
                f"{result.units[i]} is not physical (it must be positive)")


def identify_log(model: Model, path: str | Path, weights: Any = "auto", *, force: str = "auto",
                 cutoff: float | None = None, decimation: int | None = None,
                 velocity_from: str = "auto", filtered: bool | None = None,
                 hold: bool | None = None, noise_std: Any = None,
                 consistent: bool = True) -> Identification:
    """Identify the base parameters from a log file.

    `load_log`, `prepare`, `least_squares` and (by default) `consistent_parameters`.

    Parameters
    ----------
    model : Model
        The model.
    path : str or Path
        A ``.npz`` or ``.csv`` log (see `load_log` for the columns).
    weights : None, "auto" or array_like, shape (n_x,), optional
        Row weights, as for `least_squares` (default "auto").
    force, cutoff, decimation, velocity_from, filtered, hold
        The preparation, as for `prepare`.
    noise_std : float or array_like, shape (n_x,), optional
        The noise of the forces (N, N m; one value or n_x), overriding the one the log states.
    consistent : bool, optional
        Also compute the physically consistent estimate (``result.consistent``).

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        As `load_log`, `prepare`, `least_squares` and `consistent_parameters`.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log)
    >>> result.method, result.consistent.converged
    ('exact', True)
    """
    if noise_std is not None:  # checked before the log is read
        given = np.asarray(noise_std) if not isinstance(noise_std, np.ndarray) else noise_std
        if (given.dtype.kind not in "iuf" or given.ndim > 1
                or given.size not in (1, model.n_x)) or not np.all(np.isfinite(given)) \
                or np.any(given < 0):
            raise ModelError(f"noise_std: expected one or {model.n_x} finite non-negative "
                             f"numbers (N, N m), got {shown(noise_std)}")
    log = load_log(model, path)
    reg = prepare(model, log, force=force, cutoff=cutoff, decimation=decimation,
                  velocity_from=velocity_from, filtered=filtered, hold=hold)
    stated = reg.noise_std
    if noise_std is not None:
        stated = np.broadcast_to(given.astype(float).reshape(-1), (model.n_x,)).copy()
    result = least_squares(model, reg.W, reg.F, weights=weights, noise_std=stated,
                           where=f"{log.path}: ")
    result.notes = reg.notes
    result.method = reg.method
    result.path = log.path
    if consistent:
        result.consistent = consistent_parameters(model, result)
    return result


# -- physically consistent parameters -----------------------------------------------------


@dataclass
class Consistent:
    """Standard parameters that are physical, with beta = P theta (`consistent_parameters`).

    Parameters
    ----------
    theta : ndarray, shape (n_theta,)
        The standard parameters (kg, kg m^2).
    beta : ndarray, shape (n_base,)
        P theta.
    distance : float
        sqrt((beta - beta_LS)^T I (beta - beta_LS)), I the information matrix: in standard
        errors, 0 when the least-squares estimate is itself reproducible by physical parameters.
    active : int
        Constraints at their bound.
    iterations : int
        QP iterations.
    converged : bool
        Whether the QP converged.
    names : tuple of str
        Names of the standard parameters.
    violation : float
        The largest violation of any constraint (<= 0 up to rounding).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> c = idn.identify_log(model, log).consistent
    >>> c.theta.shape, c.converged, c.violation <= 1e-9
    ((36,), True, True)
    """

    theta: np.ndarray
    beta: np.ndarray
    distance: float
    active: int
    iterations: int
    converged: bool
    names: tuple[str, ...]
    violation: float

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready Python values (part of `Identification.to_dict`).

        Returns
        -------
        dict
            theta (name -> value), beta, distance_std_errors, active_constraints, qp_iterations,
            converged, largest_violation.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> sorted(idn.identify_log(model, log).consistent.to_dict())[:3]
        ['active_constraints', 'beta', 'converged']
        """
        return {"theta": {n: float(v) for n, v in zip(self.names, self.theta)},
                "beta": self.beta.tolist(), "distance_std_errors": self.distance,
                "active_constraints": self.active, "qp_iterations": self.iterations,
                "converged": self.converged, "largest_violation": self.violation}


def physical_constraints(model: Model, min_mass: float = 1e-6,
                         min_inertia: float = 1e-9) -> tuple[np.ndarray, np.ndarray,
                                                             list[str]]:
    """The linear constraints G theta <= h of physical standard parameters.

    For every body [m, Ixx, Iyy, Izz] (principal inertias at the centre of mass): m >=
    `min_mass`, each inertia >= `min_inertia`, and the triangle inequalities Ixx <= Iyy + Izz,
    Iyy <= Ixx + Izz, Izz <= Ixx + Iyy.

    Parameters
    ----------
    model : Model
        The model (its bodies).
    min_mass : float, optional
        Smallest mass (kg).
    min_inertia : float, optional
        Smallest principal inertia (kg m^2).

    Returns
    -------
    tuple of (ndarray, ndarray, list of str)
        G of shape (7 n_bodies, n_theta), h of shape (7 n_bodies,), and a label per row.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import physical_constraints
    >>> G, h, labels = physical_constraints(Model())
    >>> G.shape, labels[0]
    ((63, 36), 'm_platform >= 1e-06 kg')
    """
    names = model.library.meta.THETA_NAMES
    n = model.n_theta
    rows, h, labels = [], [], []
    for b in range(n // 4):
        i = 4 * b
        body = names[i].removeprefix("m_")

        def row(coef: dict[int, float], i: int = i) -> np.ndarray:
            r = np.zeros(n)
            for k, v in coef.items():
                r[i + k] = v
            return r

        rows.append(row({0: -1.0}))
        h.append(-min_mass)
        labels.append(f"m_{body} >= {min_mass:g} kg")
        for k, ax in ((1, "Ixx"), (2, "Iyy"), (3, "Izz")):
            rows.append(row({k: -1.0}))
            h.append(-min_inertia)
            labels.append(f"{ax}_{body} >= {min_inertia:g} kg m^2")
        for k, others, ax in ((1, (2, 3), "Ixx"), (2, (1, 3), "Iyy"), (3, (1, 2), "Izz")):
            rows.append(row({k: 1.0, others[0]: -1.0, others[1]: -1.0}))
            h.append(0.0)
            labels.append(f"{ax}_{body} <= the sum of the other two")
    return np.array(rows), np.array(h), labels


def consistent_parameters(model: Model, result: Identification, prior: Any = None, *,
                          prior_weight: float = 1e-9, min_mass: float = 1e-6,
                          min_inertia: float = 1e-9) -> Consistent:
    """The physically consistent standard parameters closest to the least-squares estimate.

    Minimises ``(P theta - beta_LS)^T I (P theta - beta_LS) + prior_weight * lambda_max(I) *
    norm(D (theta - prior))^2`` subject to `physical_constraints` (masses and principal
    inertias positive, triangle inequalities), I the information matrix of the estimate
    (inverse covariance), D = diag(1 / abs(prior)). The first term reproduces the base
    estimate as closely as the data allow (directions the data determine poorly cost little
    to move); the second, tiny, fixes what the data cannot see (the n_theta - n_base
    directions with P d = 0, and the unexcited ones) at the prior. A QP, solved by
    `prm_sync.qp.solve_qp`.

    Parameters
    ----------
    model : Model
        The model.
    result : Identification
        The least-squares estimate; a warning is added to it when the nearest physical
        parameters are far from it.
    prior : array_like, shape (n_theta,), optional
        The parameters the unseen directions are fixed at (default: the configured ones).
    prior_weight : float, optional
        Weight of the prior term, relative to the largest eigenvalue of I.
    min_mass, min_inertia : float, optional
        As for `physical_constraints` (kg, kg m^2).

    Returns
    -------
    Consistent

    Raises
    ------
    ModelError
        If the QP does not converge.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log, consistent=False)
    >>> c = idn.consistent_parameters(model, result)
    >>> bool(c.distance < 1.0), bool((c.theta[0::4] > 0).all())      # masses positive
    (True, True)
    """
    P = model.base_map.P
    theta0 = model.theta if prior is None else np.asarray(prior, float)
    scale = np.where(np.abs(theta0) > 0, np.abs(theta0), 1.0)
    info = result.information
    # Scaled variables x = theta / scale; objective normalised by the largest eigenvalue.
    Ps = P * scale[None, :]
    Hd = Ps.T @ info @ Ps
    lam = float(np.linalg.eigvalsh(Hd)[-1]) or 1.0
    H = 2 * (Hd / lam + prior_weight * np.eye(len(scale)))
    g = -2 * (Ps.T @ info @ result.beta / lam + prior_weight * theta0 / scale)
    G, h, _ = physical_constraints(model, min_mass, min_inertia)
    # The objective is ill-conditioned (the information matrix spans many decades): ask for
    # a tight tolerance, and accept a looser one only if that is all the solver reaches.
    qp = solve_qp(H, g, G * scale[None, :], h, tol=1e-14)
    if not qp.converged:
        qp = solve_qp(H, g, G * scale[None, :], h, tol=1e-10)
    theta = qp.x * scale
    beta = P @ theta
    d = beta - result.beta
    dist = float(np.sqrt(max(d @ info @ d, 0.0)))
    viol = float(np.max(G @ theta - h))
    if not qp.converged:
        raise ModelError("consistent parameters: the QP did not converge "
                         f"({qp.iterations} iterations, stationarity {qp.stationarity:.3g}, "
                         f"feasibility {qp.feasibility:.3g})")
    active = int(np.sum(qp.z > 1e-9 * max(1.0, float(np.max(qp.z)))))
    out = Consistent(theta=theta, beta=beta, distance=dist, active=active,
                     iterations=qp.iterations, converged=qp.converged,
                     names=tuple(model.library.meta.THETA_NAMES), violation=viol)
    if dist > 3.0:
        result.warnings.append(
            f"the least-squares estimate is not physically consistent: the nearest physical "
            f"parameters are {dist:.3g} standard errors (Mahalanobis) away; prefer the "
            "consistent estimate")
    return out


def save_parameters(result: Identification, path: str | Path) -> None:
    """Write the estimates as ``.npz``.

    theta (the consistent standard parameters, kg and kg m^2), beta and std_error (base,
    least squares), theta_names and base_names; `load_parameters`, ``simulate
    --theta-hat0`` and ``--plant`` read it.

    Parameters
    ----------
    result : Identification
        An estimate with its consistent parameters (``result.consistent``).
    path : str or Path
        The file to write (``.npz`` added if the name does not end with it, as numpy does),
        atomically (`prm_sync.fileio`): a failed write leaves an earlier file as it was.

    Raises
    ------
    ModelError
        If the result has no consistent estimate.
    OSError
        If the file cannot be written; it names `path`.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> out = tempfile.mkdtemp() + "/theta.npz"
    >>> idn.save_parameters(idn.identify_log(model, log), out)
    >>> idn.load_parameters(model, out).shape
    (36,)
    """
    if result.consistent is None:
        raise ModelError("save_parameters: the result has no consistent estimate")
    with fileio.atomic_path(fileio.npz_path(path)) as tmp:
        np.savez(tmp, theta=result.consistent.theta, beta=result.beta,
                 std_error=result.std_error, theta_names=np.array(result.consistent.names),
                 base_names=np.array(result.names))


def load_parameters(model: Model, path: str | Path) -> np.ndarray:
    """The standard parameters theta from a file of `save_parameters` (or any .npz with theta).

    Parameters
    ----------
    model : Model
        The model (n_theta).
    path : str or Path
        The ``.npz`` file.

    Returns
    -------
    ndarray, shape (n_theta,)
        kg and kg m^2.

    Raises
    ------
    ModelError
        Naming the file, for an unreadable file or a missing, misshapen or non-finite theta.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.identification import load_parameters
    >>> model = Model()
    >>> path = tempfile.mkdtemp() + "/theta.npz"
    >>> np.savez(path, theta=model.theta)
    >>> bool((load_parameters(model, path) == model.theta).all())
    True
    """
    theta = read_npz(path, "the parameters", ["theta"]).get("theta")
    if theta is None or theta.shape != (model.n_theta,):
        raise ModelError(f"{path}: expected an entry theta of {model.n_theta} parameters")
    if theta.dtype.kind not in "iuf":  # complex (its imaginary part would be dropped), text
        raise ModelError(f"{path}: theta: expected real numbers, got dtype {theta.dtype}")
    theta = theta.astype(float)
    if not np.all(np.isfinite(theta)):
        raise ModelError(f"{path}: theta is not finite: {theta.tolist()}")
    return theta


# -- validation ---------------------------------------------------------------------------


@dataclass
class Validation:
    """The force prediction on a log (`validate`).

    Parameters
    ----------
    path : str
        The log.
    n_samples : int
        Samples compared.
    rms_ls, rms_consistent, rms_configured : ndarray, shape (n_x,)
        RMS prediction error per component (N, N m, N m) of the least-squares base estimate,
        of the consistent estimate (None if not computed) and of the configured parameters.
    measured_rms : ndarray, shape (n_x,)
        RMS of the measured (prepared) force.
    t : ndarray, shape (n,)
        Times (s).
    measured, predicted_ls, predicted_consistent, predicted_configured : ndarray, shape (n, n_x)
        The forces (N, N m, N m).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> v = idn.validate(model, idn.identify_log(model, log), log)
    >>> v.n_samples, bool(v.rms_ls.max() < 1e-6)
    (500, True)
    """

    path: str
    n_samples: int
    rms_ls: np.ndarray
    rms_consistent: np.ndarray | None
    rms_configured: np.ndarray
    measured_rms: np.ndarray
    t: np.ndarray
    measured: np.ndarray
    predicted_ls: np.ndarray
    predicted_consistent: np.ndarray | None
    predicted_configured: np.ndarray

    def text(self) -> str:
        """One line: the RMS prediction errors and the RMS of the force.

        Returns
        -------
        str

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> idn.validate(model, idn.identify_log(model, log), log).text()[:30]
        'validation on /...'
        """
        f: Callable[[Any], str] = lambda a: np.array2string(np.asarray(a), precision=4)  # noqa: E731
        out = (f"validation on {self.path} ({self.n_samples} samples): RMS prediction error "
               f"[N, N m, N m]: least squares {f(self.rms_ls)}")
        if self.rms_consistent is not None:
            out += f", consistent {f(self.rms_consistent)}"
        return (out + f", configured {f(self.rms_configured)}; RMS of the force "
                f"{f(self.measured_rms)}")

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready Python values (without the series).

        Returns
        -------
        dict
            log, n_samples, rms_ls, rms_consistent, rms_configured, measured_rms.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> sorted(idn.validate(model, idn.identify_log(model, log), log).to_dict())[:2]
        ['log', 'measured_rms']
        """
        return {"log": self.path, "n_samples": self.n_samples, "rms_ls": self.rms_ls.tolist(),
                "rms_consistent": (None if self.rms_consistent is None
                                   else self.rms_consistent.tolist()),
                "rms_configured": self.rms_configured.tolist(),
                "measured_rms": self.measured_rms.tolist()}


def validate(model: Model, result: Identification, path: str | Path, **prepare_kw: Any
             ) -> Validation:
    """Predict the forces of another log from the estimates and compare with its own.

    The log is prepared as `prepare` does, with the same keyword settings; the validation is
    also appended to ``result.validation``.

    Parameters
    ----------
    model : Model
        The model.
    result : Identification
        The estimate.
    path : str or Path
        Another log.
    **prepare_kw
        Options of `prepare` (force, cutoff, decimation, velocity_from, hold, filtered).

    Returns
    -------
    Validation

    Raises
    ------
    ModelError
        As `load_log` and `prepare`, or for too few samples.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> other = tempfile.mkdtemp() + "/other.npz"
    >>> simulate(model, duration=0.5, seed=7, noise=5.0).save(other)
    >>> v = idn.validate(model, idn.identify_log(model, log), other)
    >>> bool(v.rms_ls.max() < 1e-6 * v.measured_rms.max())
    True
    """
    log = load_log(model, path)
    reg = prepare(model, log, **prepare_kw)
    _enough(model, reg.W.shape[0], f"{log.path}: ")
    pred = np.einsum("nij,j->ni", reg.W, result.beta)
    cfg = np.einsum("nij,j->ni", reg.W, model.base_parameters())
    cons = (np.einsum("nij,j->ni", reg.W, result.consistent.beta)
            if result.consistent is not None else None)
    rms: Callable[[np.ndarray], np.ndarray] = lambda p: np.sqrt(  # noqa: E731
        np.mean((p - reg.F) ** 2, axis=0))
    v = Validation(path=log.path, n_samples=reg.W.shape[0], rms_ls=rms(pred),
                   rms_consistent=None if cons is None else rms(cons),
                   rms_configured=rms(cfg), measured_rms=np.sqrt(np.mean(reg.F**2, axis=0)),
                   t=reg.t, measured=reg.F, predicted_ls=pred, predicted_consistent=cons,
                   predicted_configured=cfg)
    result.validation.append(v)
    return v


def validation_figure(v: Validation, out: str | Path) -> Path:
    """Predicted against measured task-space forces, one panel per component.

    Parameters
    ----------
    v : Validation
        A validation (`validate`).
    out : str or Path
        The image to write (PNG, PDF or SVG, by its suffix; ``.png`` is added to a name
        without one), atomically (`prm_sync.fileio`): a failed write leaves an earlier file
        as it was.

    Returns
    -------
    Path
        The file written: `out`, with ``.png`` added if it had no suffix.

    Raises
    ------
    OSError
        If the file cannot be written; it names the file.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> v = idn.validate(model, idn.identify_log(model, log), log)
    >>> idn.validation_figure(v, tempfile.mkdtemp() + "/validation.png").suffix
    '.png'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = ("F_z (N)", "F_alpha (N m)", "F_beta (N m)")
    n_x = v.measured.shape[1]
    fig, axes = plt.subplots(n_x, 1, figsize=(9, 2.4 * n_x), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(v.t, v.measured[:, j], "k", lw=1.6, label="measured")
        ax.plot(v.t, v.predicted_ls[:, j], "C0--", lw=1.0,
                label=f"least squares (RMS err {v.rms_ls[j]:.3g})")
        if v.predicted_consistent is not None:
            ax.plot(v.t, v.predicted_consistent[:, j], "C2:", lw=1.2,
                    label=f"consistent (RMS err {v.rms_consistent[j]:.3g})")  # type: ignore[index]
        ax.plot(v.t, v.predicted_configured[:, j], "C3", lw=0.8, alpha=0.6,
                label=f"configured (RMS err {v.rms_configured[j]:.3g})")
        ax.set_ylabel(labels[j] if j < len(labels) else f"F_{j}")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"Force prediction on {Path(v.path).name}")
    fig.tight_layout()
    out = Path(out)
    if not out.suffix:  # what matplotlib would write (it adds the default format's suffix)
        out = out.with_name(out.name + ".png")
    try:
        with fileio.atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=120)
    finally:
        plt.close(fig)
    return out
