"""The desired motion: a sum of sines and cosines per task coordinate, read from [trajectory]."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import N_TASK, TASK_COORDINATES
from .reader import Reader, read_toml
from .settings import MAX_TRAJECTORY_TERMS, ConfigError, finite_number, shown


class TrajectorySample(NamedTuple):
    """What `Trajectory.evaluate` returns (a tuple: ``X_d, Xdot_d, Xddot_d = ...``).

    Attributes
    ----------
    X_d : ndarray
        Desired pose [z, alpha, beta] (m, rad, rad), shape (n, 3).
    Xdot_d : ndarray
        Its velocity (m/s, rad/s), shape (n, 3).
    Xddot_d : ndarray
        Its acceleration (m/s^2, rad/s^2), shape (n, 3).

    Examples
    --------
    >>> from prm_sync import config
    >>> config.load().trajectory.evaluate(0.0).X_d
    array([[0.75, 0.  , 0.  ]])
    """

    X_d: NDArray[np.float64]
    Xdot_d: NDArray[np.float64]
    Xddot_d: NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """X_d,j(t) = offset_j + sum_k s_jk sin(w_jk t) + c_jk cos(w_jk t), j = z, alpha, beta.

    In TOML either ``amplitude`` and ``omega`` (one sine per coordinate, the paper's form) or
    ``terms``: per coordinate a list of [s, c, w] (e.g. a designed excitation trajectory).

    Parameters
    ----------
    offset : tuple of 3 floats
        The constant part (m, rad, rad).
    terms : tuple of 3 tuples of (s, c, w)
        Per coordinate, the sine amplitude, cosine amplitude and angular frequency (rad/s)
        of each term.

    Examples
    --------
    >>> from prm_sync import config
    >>> tr = config.trajectory_from_dict({"offset": [0.75, 0, 0], "amplitude": [0.01, 0, 0],
    ...                                   "omega": [1.0, 1.0, 1.0]})
    >>> tr.amplitude, tr.terms[0]
    ((0.01, 0.0, 0.0), ((0.01, 0.0, 1.0),))
    """

    offset: tuple[float, float, float]
    terms: tuple[tuple[tuple[float, float, float], ...], ...]  # 3 lists of (s, c, w)

    @property
    def amplitude(self) -> tuple[float, ...]:
        """The sine amplitude per coordinate (AttributeError unless one sine term each)."""
        return tuple(self._single_sine()[0])

    @property
    def omega(self) -> tuple[float, ...]:
        """The angular frequency per coordinate, rad/s (one sine term each, as amplitude)."""
        return tuple(self._single_sine()[1])

    def _single_sine(self) -> tuple[list[float], list[float]]:
        if any(len(t) != 1 or t[0][1] != 0.0 for t in self.terms):
            raise AttributeError("amplitude/omega exist only for one sine term per coordinate; "
                                 "use terms or evaluate()")
        return [t[0][0] for t in self.terms], [t[0][2] for t in self.terms]

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """The desired pose, velocity and acceleration at some times.

        Parameters
        ----------
        t : float or array_like, shape (n,)
            Times (s).

        Returns
        -------
        TrajectorySample
            ``(X_d, Xdot_d, Xddot_d)``, each of shape (n, 3) (m, rad; per s; per s^2).

        Examples
        --------
        >>> from prm_sync import config
        >>> X_d, Xdot_d, Xddot_d = config.load().trajectory.evaluate([0.0, 1.0])
        >>> X_d.round(4)
        array([[0.75  , 0.    , 0.    ],
               [0.79  , 0.12  , 0.0849]])
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.tile(np.asarray(self.offset, float), (t.size, 1))
        V, A = np.zeros_like(X), np.zeros_like(X)
        for j, terms in enumerate(self.terms):
            for s, c, w in terms:
                sn, cs = np.sin(w * t), np.cos(w * t)
                X[:, j] += s * sn + c * cs
                V[:, j] += w * (s * cs - c * sn)
                A[:, j] -= w * w * (s * sn + c * cs)
        return TrajectorySample(X, V, A)


def read_trajectory(r: Reader, n: int = N_TASK,
                    names: tuple[str, ...] = TASK_COORDINATES) -> Trajectory:
    """The [trajectory] table of parsed data, read through a Reader (so that its keys count
    as read for `Reader.reject_unknown`).

    Parameters
    ----------
    r : Reader
        Over data with a [trajectory] table.
    n : int, optional
        The robot's number of task coordinates.
    names : tuple of str, optional
        Their names, for messages.

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        For a missing or invalid key (another number of coordinates than `n`, too many
        terms, non-finite values, ...).

    Examples
    --------
    >>> from prm_sync.config.reader import Reader
    >>> from prm_sync.config.trajectory import read_trajectory
    >>> r = Reader({"trajectory": {"offset": [0.75, 0, 0], "amplitude": [0.01, 0, 0],
    ...                            "omega": [1, 1, 1]}}, "my_robot.toml")
    >>> read_trajectory(r).offset
    (0.75, 0.0, 0.0)
    """
    given = r.raw("trajectory.offset")
    if isinstance(given, list) and len(given) != n:  # another robot's trajectory
        raise r.fail("trajectory.offset", given, f"{len(given)} coordinates, the robot has "
                     f"{n} ({', '.join(names)})")
    offset = r.vector("trajectory.offset", n)
    section = r.raw("trajectory")
    if "terms" in section:
        for key in ("amplitude", "omega"):
            if key in section:
                raise r.fail(f"trajectory.{key}", section[key], "give either terms or "
                             "amplitude and omega, not both")
        terms = r.raw("trajectory.terms")
        if not isinstance(terms, list) or len(terms) != n:
            raise r.fail("trajectory.terms", terms, f"expected {n} lists ({', '.join(names)}) "
                         "of [s, c, w] terms")
        out = []
        for j, row in enumerate(terms):
            key = f"trajectory.terms[{j}]"
            if not isinstance(row, list) or len(row) > MAX_TRAJECTORY_TERMS:
                raise r.fail(key, row, f"expected a list of at most {MAX_TRAJECTORY_TERMS} "
                             "[s, c, w] terms")
            parsed = []
            for k, term in enumerate(row):
                ok = (isinstance(term, list) and len(term) == 3
                      and all(finite_number(v) for v in term))
                if not ok or term[2] < 0:
                    raise r.fail(f"{key}[{k}]", term, "expected [s, c, w]: finite numbers, w >= 0")
                parsed.append(tuple(float(v) for v in term))
            out.append(tuple(parsed))
        return Trajectory(offset, tuple(out))  # type: ignore[arg-type]
    amplitude = r.vector("trajectory.amplitude", n)
    omega = r.vector("trajectory.omega", n, nonnegative=True)
    return Trajectory(offset, tuple(((a, 0.0, w),) for a, w in zip(amplitude, omega)))  # type: ignore[arg-type]


def trajectory_from_dict(data: dict[str, Any], source: str = "<trajectory>",
                         n: int | None = None,
                         names: tuple[str, ...] | None = None) -> Trajectory:
    """A Trajectory from a [trajectory] table (offset with amplitude/omega, or with terms).

    Parameters
    ----------
    data : dict
        ``{"offset": [3], "amplitude": [3], "omega": [3]}`` or ``{"offset": [3], "terms":
        [[[s, c, w], ...] per coordinate]}``.
    source : str, optional
        Its name, for messages.
    n : int, optional
        The number of task coordinates (default: as many as the offset has).
    names : tuple of str, optional
        Their names, for messages (default: z, alpha, beta for 3, else X_0, X_1, ...).

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        For a missing, unknown or invalid key (too many terms, non-finite values, ...).

    Examples
    --------
    >>> from prm_sync import config
    >>> tr = config.trajectory_from_dict({"offset": [0.75, 0, 0],
    ...                                   "terms": [[[0.01, 0, 2.0]], [], []]})
    >>> tr.terms
    (((0.01, 0.0, 2.0),), (), ())
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: [trajectory]: expected a table, got {shown(data)}")
    r = Reader({"trajectory": data}, source)
    if n is None:
        offset = data.get("offset")
        n = len(offset) if isinstance(offset, list) and offset else N_TASK
    if names is None or len(names) != n:
        names = tuple(f"X_{k}" for k in range(n)) if n != N_TASK else TASK_COORDINATES
    trajectory = read_trajectory(r, n, names)
    r.reject_unknown()
    return trajectory


def load_trajectory(path: str | Path, n: int | None = None,
                    names: tuple[str, ...] | None = None) -> Trajectory:
    """The [trajectory] table of a TOML file (a configuration or a designed trajectory).

    Parameters
    ----------
    path : str or Path
        E.g. ``examples/excitation.toml`` or a configuration.
    n : int, optional
        The robot's number of task coordinates: a trajectory of another number is refused
        (default: as many as its offset has).
    names : tuple of str, optional
        The robot's task coordinates, for messages.

    Returns
    -------
    Trajectory

    Raises
    ------
    ConfigError
        If the file cannot be read, has no [trajectory] table, it is invalid, or it has
        another number of coordinates than `n`.

    Examples
    --------
    >>> from prm_sync import config
    >>> config.load_trajectory(config.DEFAULT_CONFIG, 3).offset
    (0.75, 0.0, 0.0)
    """
    data = read_toml(path, "trajectory")
    path = Path(path)
    if not isinstance(data.get("trajectory"), dict):
        raise ConfigError(f"{path}: missing table [trajectory]" + (
            " (the file is empty)" if not data else ""))
    return trajectory_from_dict(data["trajectory"], str(path), n, names)
