"""SimulationResult: the record of one closed-loop run, with saving and loading.

Loads and plots without the compiled library (nothing here imports it): a result carries the
parameter names and base-parameter map of the model that produced it.
"""

from __future__ import annotations

import math
import zipfile
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync.config import PARAMETER_SETS, VARIANTS
from prm_sync.config.settings import BOUNDS, MAX_NPZ_BYTES

from . import fileio, units
from ._series import SeriesAccess
from .errors import ModelError, status_name

LABELS = {"smc": "AS-SMC", "high_gain": "AS-High-Gain", "high_frequency": "AS-High-Frequency"}


def series_widths(n_x: int, n_q: int, n_theta: int) -> dict[str, int]:
    """The logged series and their widths per sample (the ``prm_log`` of prm_control.h).

    Units: t s; X, X_d, e, eps, e_star [m, rad, rad]; Xdot, S [m/s, rad/s, rad/s]; Xddot
    [m/s^2, rad/s^2, rad/s^2]; u, F_X, tau_d task-space forces [N, N m, N m]; q, q_d m;
    tau_a, tau_a_d N; theta_hat kg and kg m^2. A sample is the instant at the start of a
    control period, where M Xddot + C Xdot + N = F_X = J0^T tau_a - tau_d holds exactly
    (tau_a and tau_d are held over the period).

    Parameters
    ----------
    n_x, n_q, n_theta : int
        Sizes of the model: task coordinates, actuators, inertial parameters.

    Returns
    -------
    dict of str to int
        Series name -> values per sample (1 for the time t).

    Examples
    --------
    >>> from prm_sync.results import series_widths
    >>> widths = series_widths(3, 4, 36)
    >>> widths["t"], widths["e"], widths["tau_a"], widths["theta_hat"], widths["F_X"]
    (1, 3, 4, 36, 3)
    """
    return {"t": 1, "X": n_x, "Xdot": n_x, "X_d": n_x, "e": n_x, "eps": n_x, "e_star": n_x,
            "S": n_x, "u": n_x, "q": n_q, "q_d": n_q, "tau_a": n_q, "tau_a_d": n_q,
            "theta_hat": n_theta, "Xddot": n_x, "F_X": n_x, "tau_d": n_x}


#: Series that results saved before they were logged do not have (loaded without them).
OPTIONAL_SERIES = ("Xddot", "F_X", "tau_d")


def check_times(t: np.ndarray, where: str, column: str = "t",
                line_offset: int | None = None) -> None:
    """Check that sample times strictly increase (ModelError naming the first bad row).

    Parameters
    ----------
    t : ndarray, shape (n,)
        The times (s), finite.
    where : str
        The file, for messages.
    column : str, optional
        The name of the times, for messages.
    line_offset : int, optional
        For a text file: the line of row 0, named too.

    Raises
    ------
    ModelError
        For a time that does not exceed the one before it (reversed, repeated or zero
        times), with ``row`` set to it.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import ModelError
    >>> from prm_sync.results import check_times
    >>> check_times(np.array([0.0, 0.1, 0.2]), "log.csv")
    >>> try:
    ...     check_times(np.array([0.0, 0.1, 0.1]), "log.csv")
    ... except ModelError as exc:
    ...     print(exc)
    log.csv: column t, row 2: t = 0.1 does not exceed 0.1 of row 1: the sample times must increase
    """
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        i = int(bad[0]) + 1
        line = f" (line {i + line_offset})" if line_offset is not None else ""
        more = f" ({bad.size} such rows)" if bad.size > 1 else ""
        raise ModelError(f"{where}: column {column}, row {i}{line}: {column} = {float(t[i])!r} "
                         f"does not exceed {float(t[i - 1])!r} of row {i - 1}: the sample "
                         f"times must increase{more}", row=i)


def read_npz(path: str | Path, what: str, names: Iterable[str] | None = None, *,
             not_npz: str | None = None) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file, checked before anything is allocated.

    Each array's header (shape and dtype) is read first and must fit the bytes the archive
    holds for it, and the arrays together must not exceed
    ``prm_sync.config.settings.MAX_NPZ_BYTES``: a crafted header that declares terabytes is
    refused instead of allocated. Pickled objects are refused too.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it should be, for messages ("a simulation result", "the log", ...).
    names : iterable of str, optional
        Only these arrays (default: every one).
    not_npz : str, optional
        The message after the path for a file that is not an .npz archive of plain arrays
        (default: "cannot read WHAT (truncated, or not an .npz archive of plain arrays)").

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    ModelError
        Naming the file (and the array): missing, a directory, not an .npz archive,
        truncated, an array whose header does not fit its data, or too large.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from prm_sync.results import read_npz
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "a.npz"
    >>> np.savez(path, x=np.arange(3.0))
    >>> read_npz(path, "an example")["x"].tolist()
    [0.0, 1.0, 2.0]
    """
    path = Path(path)
    wanted = None if names is None else set(names)
    if path.is_dir():
        raise ModelError(f"{path}: cannot read {what}: it is a directory")
    out: dict[str, np.ndarray] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            members = [m for m in archive.infolist() if m.filename.endswith(".npy") and (
                wanted is None or m.filename[:-4] in wanted)]
            total = sum(m.file_size for m in members)
            if total > MAX_NPZ_BYTES:
                raise ModelError(f"{path}: cannot read {what}: its arrays hold {total} bytes, "
                                 f"more than the {MAX_NPZ_BYTES} allowed")
            for m in members:
                key = m.filename[:-4]
                # The header first, from the stream: its declared size is checked against the
                # member's size in the archive's directory before anything is decompressed.
                with archive.open(m) as f:
                    version = np.lib.format.read_magic(f)
                    # (3, 0) differs from (2, 0) only in allowing UTF-8 field names
                    read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                                   else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = read_header(f)
                    held = m.file_size - f.tell()
                declared = math.prod(shape) * dtype.itemsize
                if declared > held:
                    raise ModelError(f"{path}: cannot read {what}: array {key!r} declares "
                                     f"shape {shape} of {dtype} ({declared} bytes), the file "
                                     f"holds {held} bytes for it (crafted or truncated)")
                with archive.open(m) as f:  # read into the array itself: no second copy
                    out[key] = np.lib.format.read_array(f, allow_pickle=False)
    except ModelError:
        raise
    except FileNotFoundError:
        raise ModelError(f"{path}: cannot read {what}: no such file") from None
    except OSError as exc:
        raise ModelError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    except (ValueError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError,
            MemoryError, TypeError) as exc:
        why = not_npz or f"cannot read {what} (truncated, or not an .npz archive of plain arrays)"
        raise ModelError(f"{path}: {why}: {exc}") from None
    return out


#: The unit of a standard parameter by its name's prefix (`prm_sync.theta_layout`), for a
#: prismatic actuator; a rotary one's friction is per radian (`theta_units_of`).
_PREFIX_UNITS = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m", "Ixx": "kg m^2",
                 "Iyy": "kg m^2", "Izz": "kg m^2", "Ixy": "kg m^2", "Ixz": "kg m^2",
                 "Iyz": "kg m^2", "Db": "N m s/rad", "Dp": "N m s/rad"}


def theta_units_of(names: Iterable[str], actuator_units: tuple[str, ...]) -> tuple[str, ...]:
    """The units of standard parameters from their names alone (for results saved without
    their ``theta_units``): "" where the name does not tell (a linear actuator's Ia is a
    rotor's inertia, kg m^2, or a direct drive's moving mass, kg).

    Parameters
    ----------
    names : iterable of str
        Standard parameter names, ``PREFIX_BODY`` (e.g. "m_platform", "Fv_1").
    actuator_units : tuple of str
        "m" or "rad" per actuator (the friction's units).

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from prm_sync.results import theta_units_of
    >>> theta_units_of(["m_platform", "Ixx_platform", "Ia_1", "Fv_1", "Fc_1"], ("rad",))
    ('kg', 'kg m^2', 'kg m^2', 'N m s/rad', 'N m')
    """
    out = []
    actuators = 0  # the actuator block Ia, Fv, Fc, Fo of each limb in turn
    for name in names:
        prefix = name.split("_", 1)[0]
        if prefix == "Ia":
            actuators += 1
        u = actuator_units[actuators - 1] if 0 < actuators <= len(actuator_units) else ""
        if prefix in _PREFIX_UNITS:
            out.append(_PREFIX_UNITS[prefix])
        elif prefix == "Ia":
            out.append("kg m^2" if u == "rad" else "")
        elif prefix == "Fv" and u:
            out.append(units.viscous(u))
        elif prefix in ("Fc", "Fo") and u:
            out.append(units.effort(u))
        else:
            out.append("")
    return tuple(out)


@lru_cache(maxsize=1)
def _builtin_meta() -> Any:
    from .library import builtin_meta

    return builtin_meta()


@dataclass(repr=False)  # SeriesAccess.__repr__: a summary, not every array
class SimulationResult(SeriesAccess):
    """Time series of one closed-loop run, and how it ended (what `simulate` returns).

    The series are in ``series`` and are attributes too: ``r.t`` (s), ``r.X``, ``r.Xdot``,
    ``r.X_d``, ``r.e``, ``r.eps``, ``r.e_star``, ``r.S``, ``r.u``, ``r.q``, ``r.q_d``,
    ``r.tau_a``, ``r.tau_a_d``, ``r.theta_hat`` (see `SeriesAccess` for shapes and units).
    They hold every sample logged before the stop (all finite).

    status is the C status (0: completed); stop_step, stop_time, stop_X, stop_Xdot say when
    and where the run stopped, stop_tau_a the forces of the last period computed (those that
    saturated, for PRM_ERR_SATURATED) and detail the numbers behind the reason. A result
    saves to and loads from ``.npz`` (`save`, `load`) and reads and plots without any
    compiled library.

    Parameters
    ----------
    variant : str
        The controller: "smc", "high_gain" or "high_frequency".
    period : float
        Control period (s).
    noise : float
        Disturbance amplitude.
    seed : int
        Seed of the disturbance generator.
    theta : ndarray, shape (n_theta,)
        The plant's (true) inertial parameters.
    series : dict of str to ndarray
        The logged series, by name (`series_widths`).
    status : int
        The C status the run ended with (`prm_sync.Status`; 0: completed).
    stop_step : int
        Periods completed.
    stop_time : float
        Time reached (s).
    stop_X, stop_Xdot : ndarray, shape (n_x,)
        State where the run stopped.
    settings : dict, optional
        The settings of the run (duration, log_every, force_max, controller overrides).
    stop_tau_a : ndarray, shape (n_q,), optional
        Forces of the last period computed (N).
    detail : str, optional
        The numbers behind a stop (which limb, which force, against which limit).
    parameters : {"standard", "base"}, optional
        What the adaptive law estimated.
    status_text : str, optional
        The C library's description of the status.
    theta_names, base_names : tuple of str, optional
        Parameter names and base-parameter definitions of the model that ran.
    base_independent : tuple of int, optional
        The standard parameter defining each base parameter.
    base_P : ndarray, shape (n_base, n_theta), optional
        The base-parameter map beta = P theta.

    Examples
    --------
    >>> from prm_sync import simulate
    >>> r = simulate(duration=0.2)
    >>> r                                         # doctest: +ELLIPSIS
    SimulationResult(variant='smc', noise=5, seed=1, period=0.0001, status=PRM_OK,
                     samples=200, t=[0, 0.199] s, parameters='standard', series=[t, X, ...])
    >>> r.ok, r.label, r.e.shape
    (True, 'AS-SMC', (200, 3))
    """

    variant: str
    period: float
    noise: float
    seed: int
    theta: np.ndarray
    series: dict[str, np.ndarray]
    status: int
    stop_step: int
    stop_time: float
    stop_X: np.ndarray
    stop_Xdot: np.ndarray
    settings: dict[str, Any] = field(default_factory=dict)
    stop_tau_a: np.ndarray = field(default_factory=lambda: np.zeros(4))
    detail: str = ""
    parameters: str = "standard"  # what adapted: the standard or the base parameters
    status_text: str = ""  # the C library's description of the status
    #: Parameter names and base-parameter map of the model that ran (saved with the result,
    #: so that it reads and plots without the compiled library).
    theta_names: tuple[str, ...] = ()
    base_names: tuple[str, ...] = ()
    base_independent: tuple[int, ...] = ()
    base_P: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    #: Names and units of the task coordinates (from the model's metadata; empty: the
    #: 2RPU-2SPR's z, alpha, beta in m, rad, rad, as results saved before these fields).
    task_coordinates: tuple[str, ...] = ()
    coordinate_units: tuple[str, ...] = ()
    #: Unit of each actuated coordinate, "m" or "rad" (empty: all "m", as results saved
    #: before this field); the efforts' are "N" and "N m" (`effort_units`).
    actuator_units: tuple[str, ...] = ()
    #: Unit of each standard parameter, "kg", "kg m", "kg m^2", "N s/m", ...
    #: (`prm_sync.identification.parameter_units`; empty in results saved before this field:
    #: then inferred from the names, `theta_units_of`).
    theta_units: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.actuator_units:
            self.actuator_units = ("m",) * self.stop_tau_a.size
        if not self.task_coordinates and self.stop_X.size == 3:
            self.task_coordinates = ("z", "alpha", "beta")
            self.coordinate_units = ("m", "rad", "rad")
        elif not self.task_coordinates:
            self.task_coordinates = tuple(f"X_{k + 1}" for k in range(self.stop_X.size))
            self.coordinate_units = ("",) * self.stop_X.size
        if not self.theta_names:  # results of the built-in model saved before these fields
            self.theta_names = tuple(_builtin_meta().THETA_NAMES)
            self.base_names = tuple(_builtin_meta().BASE_NAMES)
            self.base_independent = tuple(_builtin_meta().BASE_INDEPENDENT)
            self.base_P = np.array(_builtin_meta().BASE_P)
        if len(self.theta_units) != len(self.theta_names):
            self.theta_units = theta_units_of(self.theta_names, self.actuator_units)

    def base_parameters(self, theta: Any) -> np.ndarray:
        """The base parameters beta = P theta, with the map of the model that ran.

        Parameters
        ----------
        theta : array_like, shape (n_theta,) or (n, n_theta)
            Inertial parameters (e.g. ``r.theta`` or ``r.theta_hat``).

        Returns
        -------
        ndarray, shape (n_base,) or (n, n_base)
            beta.

        Raises
        ------
        ModelError
            For another shape, values that are not real numbers, or NaN or an infinity.

        Examples
        --------
        >>> from prm_sync import simulate
        >>> r = simulate(duration=0.01)
        >>> r.base_parameters(r.theta).shape
        (18,)
        """
        th = np.asarray(theta) if not isinstance(theta, np.ndarray) else theta
        n = self.base_P.shape[1]
        if th.dtype.kind not in "iuf" or th.ndim not in (1, 2) or th.shape[-1] != n:
            raise ModelError(f"theta: expected {n} real numbers per row (shape ({n},) or "
                             f"(n, {n})), got dtype {th.dtype} of shape {th.shape}")
        if not np.all(np.isfinite(th)):
            raise ModelError(f"theta: not finite at {np.argwhere(~np.isfinite(th))[0].tolist()}")
        out: np.ndarray = th.astype(float) @ self.base_P.T
        return out

    @property
    def beta_hat(self) -> np.ndarray:
        """Estimates of the base parameters, shape (n, n_base); adapted, or P theta_hat."""
        th = self.series["theta_hat"]
        n_base = len(self.base_names)
        return th[:, :n_base] if self.parameters == "base" else self.base_parameters(th)

    def estimate(self, name: str) -> tuple[str, np.ndarray, float]:
        """The estimate of a parameter over the run, by its standard name.

        Standard law: theta_hat of that parameter. Base law: the base parameter that the name
        defines (e.g. 'Ixx_platform' -> 'Ixx_platform + Ixx_lower_1 + ...') against its true
        value.

        Parameters
        ----------
        name : str
            A standard parameter name (`prm_sync.config.THETA_NAMES`), e.g. "m_platform".

        Returns
        -------
        tuple of (str, ndarray, float)
            The label of what is estimated, the estimate at every sample, shape (n,), and
            its true value.

        Raises
        ------
        ValueError
            If name is not a parameter name.
        KeyError
            Under the base law, for a parameter that is regrouped into another one.

        Examples
        --------
        >>> from prm_sync import simulate
        >>> label, estimate, true = simulate(duration=0.1).estimate("m_platform")
        >>> label, estimate.shape, true
        ('m_platform', (100,), 12.75)
        """
        i = self.theta_names.index(name)
        th = self.series["theta_hat"]
        if self.parameters == "standard":
            return name, th[:, i], float(self.theta[i])
        if i not in self.base_independent:
            raise KeyError(f"{name} is regrouped into other base parameters (no estimate of "
                           "its own with parameters = 'base')")
        j = self.base_independent.index(i)
        return self.base_names[j], th[:, j], float(self.base_parameters(self.theta)[j])

    def __getattr__(self, name: str) -> np.ndarray:
        series: dict[str, np.ndarray] = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(self.series))

    @property
    def ok(self) -> bool:
        """True if the run completed (status 0)."""
        return self.status == 0

    @property
    def label(self) -> str:
        """The controller's name in the paper, AS-SMC, AS-High-Gain or AS-High-Frequency."""
        return LABELS[self.variant]

    @property
    def status_name(self) -> str:
        """The C name of the status, e.g. "PRM_OK" or "PRM_ERR_SATURATED"."""
        return status_name(self.status)

    @property
    def reason(self) -> str:
        """Why the run stopped, in words (what, when and where), or "completed"."""
        if self.ok:
            return "completed"
        text = self.status_text or "stopped"
        why = f"{text} ({self.status_name}) at t = {self.stop_time:.4f} s " \
              f"(period {self.stop_step}), X = {np.round(self.stop_X, 6).tolist()}, " \
              f"Xdot = {np.round(self.stop_Xdot, 6).tolist()}"
        return f"{why}: {self.detail}" if self.detail else why

    @property
    def tracking_error(self) -> np.ndarray:
        """The true tracking error X_d - X (n, n_x). The logged e is the controller's, from the X
        it saw: the two are equal (bit for bit) without sensor noise."""
        e: np.ndarray = self.series["X_d"] - self.series["X"]
        return e

    @property
    def sync_error(self) -> np.ndarray:
        """The true synchronisation error H (X_d - X): the tracking error minus its mean (the
        logged eps is the controller's, computed the same way from what it saw)."""
        e = self.tracking_error  # H = I - 1 1^T / n for n coordinates, summed as in C
        total = e[:, 0].copy()
        for j in range(1, e.shape[1]):
            total += e[:, j]
        sync: np.ndarray = e - (total / float(e.shape[1]))[:, None]
        return sync

    @property
    def effort_units(self) -> tuple[str, ...]:
        """Unit of each actuator effort: "N" (q in m) or "N m" (q in rad)."""
        return tuple(units.effort(u) for u in self.actuator_units)

    @property
    def joint_error(self) -> np.ndarray:
        """Joint position errors q_d - q (m or rad: `actuator_units`), shape (n, n_q) (the
        paper's Fig. 12)."""
        err: np.ndarray = self.series["q_d"] - self.series["q"]
        return err

    @property
    def force_error(self) -> np.ndarray:
        """Actuator effort errors tau_a - tau_a_d (N or N m: `effort_units`), shape (n, n_q)
        (Fig. 13)."""
        err: np.ndarray = self.series["tau_a"] - self.series["tau_a_d"]
        return err

    def to_dataframe(self) -> Any:
        """The time series as a pandas DataFrame: one column per component, the time as index.

        Columns are named ``SERIES_COMPONENT [UNIT]`` (`prm_sync.result_data.columns`):
        ``X_z [m]``, ``Xdot_alpha [rad/s]``, ``tau_a_1 [N]`` (``[N m]`` for a crank),
        ``theta_hat_m_platform [kg]``; the index is ``t [s]``. The values are the result's own
        arrays (``df["X_z [m]"]`` equals ``r.X[:, 0]``); ``df.attrs`` holds how the run was
        made and how it ended (`prm_sync.result_data.metadata`).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        prm_sync.result_data.MissingExtra
            Without pandas (``pip install 'prm-sync[data]'``).

        Examples
        --------
        >>> from prm_sync import simulate
        >>> df = simulate(duration=0.05).to_dataframe()          # doctest: +SKIP
        >>> df.index.name, list(df.columns[:3]), df.attrs["controller"]  # doctest: +SKIP
        ('t [s]', ['X_z [m]', 'X_alpha [rad]', 'X_beta [rad]'], 'AS-SMC')
        """
        from .result_data import to_dataframe

        return to_dataframe(self)

    def to_xarray(self) -> Any:
        """The time series as an xarray Dataset: one variable per series, with dimensions.

        Each series is a variable over ``t`` and its components' dimension: ``coordinate``
        (the task coordinates' names), ``actuator`` (1, 2, ...) or ``parameter`` (the
        standard parameters' names; ``base_parameter`` and the variable ``beta_hat`` under the
        base law); its ``units`` attribute is the unit, or the components' units joined by
        ", " where they differ (``X``: "m, rad, rad"). The Dataset's attributes say how the
        run was made and how it ended.

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        prm_sync.result_data.MissingExtra
            Without xarray (``pip install 'prm-sync[data]'``).

        Examples
        --------
        >>> from prm_sync import simulate
        >>> ds = simulate(duration=0.05).to_xarray()             # doctest: +SKIP
        >>> ds["X"].sel(coordinate="alpha").attrs["units"], ds["tau_a"].dims  # doctest: +SKIP
        ('m, rad, rad', ('t', 'actuator'))
        """
        from .result_data import to_xarray

        return to_xarray(self)

    def write_series(self, path: str | Path, fmt: str | None = None) -> Path:
        """Write the time series as CSV or Parquet (what ``prm-sync series`` writes).

        The columns of `to_dataframe`, with the time first as the column ``t [s]``. CSV needs
        nothing more (each number in the shortest form that reads back to the same double);
        Parquet needs pyarrow (the ``parquet`` extra) and keeps the run's metadata as JSON
        under the schema's key ``prm_sync``. Written atomically (`prm_sync.fileio`).

        Parameters
        ----------
        path : str or Path
            The file.
        fmt : {"csv", "parquet"}, optional
            Default: from the suffix of `path` (.csv, .parquet or .pq).

        Returns
        -------
        Path
            `path`.

        Raises
        ------
        ValueError
            For another format, or a name that does not tell it.
        prm_sync.result_data.MissingExtra
            For Parquet without pyarrow.

        Examples
        --------
        >>> import csv, pathlib, tempfile
        >>> from prm_sync import simulate
        >>> r = simulate(duration=0.05)
        >>> path = r.write_series(pathlib.Path(tempfile.mkdtemp()) / "run.csv")
        >>> rows = list(csv.reader(path.open()))
        >>> rows[0][:3], len(rows) - 1 == len(r.t), bool(float(rows[1][1]) == r.X[0, 0])
        (['t [s]', 'X_z [m]', 'X_alpha [rad]'], True, True)
        """
        from .result_data import write_series

        return write_series(self, path, fmt)

    def save(self, path: str | Path) -> None:
        """Write the result to a compressed ``.npz`` file (read it back with `load`).

        Parameters
        ----------
        path : str or Path
            The file; ``.npz`` is added to a name that does not end with it (as numpy does).
            It is written atomically (`prm_sync.fileio`): a failed or interrupted save leaves
            an earlier file there as it was.

        Raises
        ------
        OSError
            If the file cannot be written; it names `path`.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> from prm_sync import SimulationResult, simulate
        >>> r = simulate(duration=0.05)
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.npz"
        >>> r.save(path)
        >>> SimulationResult.load(path).e.shape == r.e.shape
        True
        """
        meta = {k: np.asarray(v) for k, v in dict(
            variant=self.variant, period=self.period, noise=self.noise, seed=self.seed,
            theta=self.theta, status=self.status, stop_step=self.stop_step,
            stop_time=self.stop_time, stop_X=self.stop_X, stop_Xdot=self.stop_Xdot,
            stop_tau_a=self.stop_tau_a, detail=self.detail,
            parameters=self.parameters, status_text=self.status_text,
            theta_names=np.array(self.theta_names), base_names=np.array(self.base_names),
            base_independent=np.array(self.base_independent, dtype=np.int64),
            base_P=self.base_P, task_coordinates=np.array(self.task_coordinates),
            coordinate_units=np.array(self.coordinate_units),
            actuator_units=np.array(self.actuator_units),
            theta_units=np.array(self.theta_units)).items()}
        with fileio.atomic_path(fileio.npz_path(path)) as tmp:
            # One mapping: numpy's stub would match a ** of arrays against allow_pickle.
            arrays: dict[str, Any] = {**meta, **self.series}
            np.savez_compressed(tmp, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by `save` (no compiled library needed).

        Parameters
        ----------
        path : str or Path
            An ``.npz`` file written by `save`.

        Returns
        -------
        SimulationResult

        Raises
        ------
        ModelError
            If the file cannot be read or is not a simulation result; the message names the
            file and the bad entry.

        Examples
        --------
        >>> from prm_sync import ModelError, SimulationResult
        >>> try:
        ...     SimulationResult.load("missing.npz")
        ... except ModelError as exc:
        ...     print(str(exc).split(":")[0])
        missing.npz
        """
        data = read_npz(path, "a simulation result", not_npz="not a simulation result (.npz "
                        "written by SimulationResult.save)")
        return cls._from_arrays(data, str(path))

    @classmethod
    def _from_arrays(cls, d: dict[str, np.ndarray], where: str) -> SimulationResult:
        def get(key: str, shape: tuple[int, ...] | None = None,
                kind: str = "iuf") -> np.ndarray:
            if key not in d:
                raise ModelError(f"{where}: missing entry {key!r}")
            a = d[key]
            if a.dtype.kind not in kind or (shape is not None and a.shape != shape):
                raise ModelError(f"{where}: entry {key!r}: expected "
                                 f"{'shape ' + str(shape) if shape is not None else 'numbers'}"
                                 f" of kind {kind!r}, got shape {a.shape} dtype {a.dtype}")
            return a

        def number(key: str, finite: bool = True) -> float:
            a = get(key, (), "iuf")
            if finite and not np.isfinite(a):
                raise ModelError(f"{where}: entry {key!r} = {float(a)!r} is not finite")
            return float(a)

        def integer(key: str) -> int:
            return int(get(key, (), "iu"))  # always finite

        variant = str(get("variant", (), "U"))
        if variant not in VARIANTS:
            raise ModelError(f"{where}: entry 'variant' = {variant!r}: expected one of "
                             f"{', '.join(VARIANTS)}")
        theta = get("theta")
        stop_X, stop_tau = get("stop_X"), get("stop_tau_a") if "stop_tau_a" in d else None
        if theta.ndim != 1 or stop_X.ndim != 1 or (stop_tau is not None and stop_tau.ndim != 1):
            raise ModelError(f"{where}: entries 'theta', 'stop_X', 'stop_tau_a' must be vectors")
        n_q = stop_tau.size if stop_tau is not None else 4
        series = {}
        for k, w in series_widths(stop_X.size, n_q, theta.size).items():
            if k in OPTIONAL_SERIES and k not in d:
                continue
            a = get(k)
            if a.ndim != (1 if w == 1 else 2) or (w > 1 and a.shape[1] != w):
                want = "(n,)" if w == 1 else f"(n, {w})"
                raise ModelError(f"{where}: entry {k!r}: expected shape {want}, got {a.shape}")
            series[k] = a.astype(float)
        n = {k: v.shape[0] for k, v in series.items()}
        if len(set(n.values())) > 1:
            raise ModelError(f"{where}: the series have different lengths: {n}")
        for k, a in series.items():  # simulate logs finite samples only
            a2 = a if a.ndim == 2 else a[:, None]
            bad = np.argwhere(~np.isfinite(a2))
            if bad.size:
                row, j = (int(v) for v in bad[0])
                col = k if a.ndim == 1 else f"{k}[{j}]"
                raise ModelError(f"{where}: entry {col!r}, row {row}: "
                                 f"{float(a2[row, j])!r} is not finite "
                                 f"({len(bad)} such values)", row=row)
        check_times(series["t"], where, "t")
        period, noise, seed = number("period"), number("noise"), integer("seed")
        for name, value in (("period", period), ("noise", noise), ("seed", seed)):
            # the domain simulate() has for them
            why = BOUNDS[name].problem(value)
            if why is not None:
                raise ModelError(f"{where}: entry {name!r} = {value!r}: {why}")
        if not np.all(np.isfinite(theta)):
            raise ModelError(f"{where}: entry 'theta' is not finite: {theta.tolist()}")
        detail = str(get("detail", (), "U")) if "detail" in d else ""
        parameters = str(get("parameters", (), "U")) if "parameters" in d else "standard"
        if parameters not in PARAMETER_SETS:
            raise ModelError(f"{where}: entry 'parameters' = {parameters!r}: expected one of "
                             f"{', '.join(PARAMETER_SETS)}")
        names: dict[str, Any] = {}
        if "theta_names" in d:  # written by this version: the model's own names and map
            names = dict(theta_names=tuple(str(s) for s in get("theta_names", None, "U")),
                         base_names=tuple(str(s) for s in get("base_names", None, "U")),
                         base_independent=tuple(int(i) for i in get("base_independent")),
                         base_P=get("base_P").astype(float))
            if len(names["theta_names"]) != theta.size or names["base_P"].shape != (
                    len(names["base_names"]), theta.size):
                raise ModelError(f"{where}: the parameter names and base map do not fit theta")
        elif theta.size != len(_builtin_meta().THETA_NAMES):
            raise ModelError(f"{where}: {theta.size} parameters and no parameter names")
        status_text = str(get("status_text", (), "U")) if "status_text" in d else ""
        if "task_coordinates" in d:
            names["task_coordinates"] = tuple(str(s) for s in get("task_coordinates", None, "U"))
            names["coordinate_units"] = tuple(str(s) for s in get("coordinate_units", None, "U"))
            if not len(names["task_coordinates"]) == len(names["coordinate_units"]) == \
                    stop_X.size:
                raise ModelError(f"{where}: the task coordinates' names and units do not fit "
                                 "stop_X")
        if "actuator_units" in d:
            au = tuple(str(s) for s in get("actuator_units", None, "U"))
            if len(au) != n_q or set(au) - set(units.UNITS):
                raise ModelError(f"{where}: entry 'actuator_units' = {list(au)}: expected "
                                 f"{n_q} of {', '.join(units.UNITS)}")
            names["actuator_units"] = au
        if "theta_units" in d:
            tu = tuple(str(s) for s in get("theta_units", None, "U"))
            if len(tu) != theta.size:
                raise ModelError(f"{where}: entry 'theta_units': {len(tu)} units for "
                                 f"{theta.size} parameters")
            names["theta_units"] = tu
        return cls(variant=variant, period=period, noise=noise, seed=seed,
                   theta=theta.astype(float),
                   series=series, status=integer("status"),
                   stop_step=integer("stop_step"),
                   stop_time=number("stop_time", finite=False),
                   stop_X=stop_X.astype(float),
                   stop_Xdot=get("stop_Xdot", stop_X.shape).astype(float),
                   stop_tau_a=(np.zeros(n_q) if stop_tau is None else stop_tau.astype(float)),
                   detail=detail, parameters=parameters, status_text=status_text, **names)
