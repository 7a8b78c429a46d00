"""The workspace: the poses reachable within the strokes, the passive joints' limits and the
conditioning bounds, over a grid or random samples of some task coordinates.

A pose is in the workspace where prm_inverse_kinematics succeeds (the workspace box, the
margins of a real solution and of the passive joints' limits, the strokes: statuses
ERR_WORKSPACE, ERR_NO_SOLUTION, ERR_JOINT_LIMIT, ERR_STROKE) and prm_actuator_forces at
zero force too (cond(J0^T J0) <= limits.cond_max, and limits.singularity_min): one batch call
into C per `CHUNK` poses (prm_batch_workspace), every pose's status kept. Bounds tighter than
the model's (`cond_max`, `singularity_min` arguments) apply on top.

The workspace box of a description (its coordinate ranges, limits.X_min and X_max) is a
declared operating range, not a mechanical limit: ``box=False`` lifts it for the map, so that
ranges wider than it show where the strokes and joint limits cut (the built-in robot's
alpha_max, where tan(alpha) is singular, stays).

The coordinates not mapped keep fixed values. The volume is the fraction of the sampled
ranges that is inside times their volume V (in the product of the mapped coordinates'
units), with its sampling error: for N random samples of which k are inside, the standard
deviation of the fraction under a uniform prior, V sqrt(p' (1 - p') / (N + 3)) with
p' = (k + 1) / (N + 2) (the binomial standard error V sqrt(p (1 - p) / N) for 0 < k < N, and
not zero when every sample, or none, is inside); for a grid, half the volume of the cells on
the boundary (cells inside with a face neighbour outside, and the reverse), a bound of the
midpoint rule's error for a region whose boundary the grid resolves (a feature smaller than
a cell can be missed).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .. import fileio
from ..errors import ModelError
from ..model import Model
from .measures import MEASURES, Progress, evaluate

_log = logging.getLogger(__name__)
#: Most poses of one map (a 6-D grid of 20 points per axis has 64 million): X alone takes
#: 8 n_x bytes per pose.
MAX_POSES = 10_000_000


@dataclass
class WorkspaceMap:
    """A map of the workspace (`workspace`).

    Attributes
    ----------
    coordinates, units : tuple of str
        The model's task coordinates and their units.
    axes : tuple of str
        The mapped coordinates.
    ranges : ndarray
        Their ranges, one row [lower, upper] per axis.
    fixed : dict
        The values of the coordinates not mapped.
    X : ndarray
        The poses evaluated, one row per pose (N rows of n_x).
    status : ndarray
        Each pose's status, int (0: in the C model's workspace; `prm_sync.Status`).
    cond : ndarray
        cond(J0^T J0) per pose (NaN where not reached).
    measure : ndarray
        The singularity measures per pose, N rows of 3 (`MEASURES`).
    inside : ndarray
        Per pose, bool: in the workspace (status 0 and the extra bounds).
    shape : tuple or None
        The grid's points per axis, None for random samples.
    volume, volume_error : float
        The volume (product of the axes' units) and its sampling error.
    bounds : dict
        The bounds applied on top of the model's (cond_max, singularity_min).
    box : bool
        Whether the model's workspace box applied (`workspace`'s ``box``).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import workspace
    >>> w = workspace(Model(), ["z"], grid=11, fixed={"alpha": 0.0, "beta": 0.0})
    >>> w.volume_unit, w.shape, int(w.inside.sum())
    ('m', (11,), 6)
    """

    coordinates: tuple[str, ...]
    units: tuple[str, ...]
    axes: tuple[str, ...]
    ranges: NDArray[np.float64]
    fixed: dict[str, float]
    X: NDArray[np.float64]
    status: NDArray[np.int32]
    cond: NDArray[np.float64]
    measure: NDArray[np.float64]
    inside: NDArray[np.bool_]
    shape: tuple[int, ...] | None
    volume: float
    volume_error: float
    bounds: dict[str, float] = field(default_factory=dict)
    box: bool = True

    @property
    def volume_unit(self) -> str:
        """The unit of the volume, e.g. "m^3" or "m rad^2"."""
        units = [self.units[self.coordinates.index(a)] for a in self.axes]
        parts = []
        for u in dict.fromkeys(units):
            k = units.count(u)
            parts.append(u if k == 1 else f"{u}^{k}")
        return " ".join(parts)

    @property
    def fraction(self) -> float:
        """The fraction of the poses evaluated that are inside."""
        return float(np.mean(self.inside)) if self.inside.size else 0.0

    def axis_values(self, axis: str) -> NDArray[np.float64]:
        """The values of one coordinate, per pose.

        Parameters
        ----------
        axis : str
            A task coordinate.

        Returns
        -------
        ndarray
            One value per pose.

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> workspace(Model(), ["z"], grid=4).axis_values("z").round(4).tolist()
        [0.1375, 0.4125, 0.6875, 0.9625]
        """
        return self.X[:, self.coordinates.index(axis)]

    def status_counts(self) -> dict[int, int]:
        """How many poses have each status (0: inside the C model's workspace).

        Returns
        -------
        dict
            status code -> count.

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> workspace(Model(), ["z"], grid=4).status_counts()  # ERR_STROKE: 6
        {0: 2, 6: 2}
        """
        vals, counts = np.unique(self.status, return_counts=True)
        return {int(v): int(c) for v, c in zip(vals, counts)}

    def table(self) -> list[tuple[str, str]]:
        """The summary as (quantity, value) rows (what ``prm-sync workspace`` writes).

        Returns
        -------
        list of (str, str)

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> dict(workspace(Model(), ["z"], grid=4).table())["poses inside"]
        '2 of 4'
        """
        from ..errors import status_name

        rows = [("mapped coordinates", ", ".join(self.axes)),
                ("ranges", "; ".join(f"{a} in [{lo:g}, {hi:g}]" for a, (lo, hi)
                                     in zip(self.axes, self.ranges))),
                ("fixed", ", ".join(f"{k} = {v:g}" for k, v in self.fixed.items()) or "none"),
                ("sampling", f"grid {'x'.join(map(str, self.shape))}" if self.shape
                 else f"{len(self.X)} random samples"),
                ("poses inside", f"{int(self.inside.sum())} of {len(self.X)}"),
                ("volume", f"{self.volume:.6g} +- {self.volume_error:.2g} {self.volume_unit}")]
        rows += [(f"bound {k}", f"{v:g}") for k, v in self.bounds.items()]
        rows.append(("workspace box", "applied" if self.box else "lifted"))
        for code, count in self.status_counts().items():
            rows.append((f"status {status_name(code)}", str(count)))
        ins = self.measure[self.inside]
        for k, name in enumerate(MEASURES):
            v = ins[:, k][np.isfinite(ins[:, k])] if ins.size else np.empty(0)
            if v.size:
                rows.append((f"{name} inside (min, median)",
                             f"{v.min():.4g}, {float(np.median(v)):.4g}"))
        return rows

    def to_csv(self, path: str | Path) -> None:
        """Every pose as a CSV row: the coordinates, status, inside, cond and the measures
        (written atomically).

        Parameters
        ----------
        path : str or Path

        Examples
        --------
        >>> import pathlib, tempfile
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "w.csv"
        >>> workspace(Model(), ["z"], grid=4).to_csv(path)
        >>> path.read_text().splitlines()[0]
        'z,alpha,beta,status,inside,cond,type2,inverse_condition,constraint'
        """
        cols = list(self.coordinates) + ["status", "inside", "cond"] + list(MEASURES)
        lines = [",".join(cols)]
        for i in range(len(self.X)):
            vals = [repr(float(v)) for v in self.X[i]] + [str(int(self.status[i])),
                                                            str(int(self.inside[i])),
                                                            repr(float(self.cond[i]))]
            vals += [repr(float(v)) for v in self.measure[i]]
            lines.append(",".join(vals))
        fileio.write_text(path, "\n".join(lines) + "\n")

    def to_markdown(self) -> str:
        """The summary `table` as a markdown table.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> workspace(Model(), ["z"], grid=4).to_markdown().splitlines()[0]
        '| quantity | value |'
        """
        rows = self.table()
        return "| quantity | value |\n|---|---|\n" + "".join(
            f"| {k} | {v} |\n" for k, v in rows)

    def save(self, path: str | Path) -> None:
        """The map's arrays as a .npz file (written atomically).

        Parameters
        ----------
        path : str or Path
            The file (".npz" is appended if missing).

        Examples
        --------
        >>> import pathlib, tempfile
        >>> import numpy as np
        >>> from prm_sync import Model
        >>> from prm_sync.design import workspace
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "w.npz"
        >>> workspace(Model(), ["z"], grid=4).save(path)
        >>> np.load(path)["inside"].tolist()
        [False, False, True, True]
        """
        with fileio.atomic_path(fileio.npz_path(path)) as tmp:
            np.savez(tmp, X=self.X, status=self.status, cond=self.cond, measure=self.measure,
                     inside=self.inside, ranges=self.ranges, axes=np.array(self.axes),
                     coordinates=np.array(self.coordinates), volume=self.volume,
                     volume_error=self.volume_error)


def default_ranges(model: Model) -> dict[str, tuple[float, float]]:
    """The range of every task coordinate: the workspace box of a description; for the
    built-in robot (no box) a length in [0, the largest stroke] and an angle in
    [-alpha_max, alpha_max].

    Parameters
    ----------
    model : Model

    Returns
    -------
    dict
        coordinate -> (lower, upper).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design.workspace_map import default_ranges
    >>> default_ranges(Model())["z"]
    (0.0, 1.1)
    """
    box = model.workspace
    if box is not None:
        return {c: (float(lo), float(hi)) for c, lo, hi in zip(model.task_coordinates, *box)}
    lim = model.config.limits
    top = max(hi for _, hi in lim.strokes)
    am = float(lim.alpha_max if lim.alpha_max is not None else math.pi / 2)
    return {c: ((0.0, float(top)) if u == "m" else (-am, am))
            for c, u in zip(model.task_coordinates, model.coordinate_units)}


def _checked_axes(model: Model, axes: Sequence[str] | None,
                  ranges: Mapping[str, tuple[float, float]] | None,
                  fixed: Mapping[str, float] | None
                  ) -> tuple[tuple[str, ...], NDArray[np.float64], dict[str, float]]:
    names = model.task_coordinates
    axes_t = tuple(names if axes is None else axes)
    for a in axes_t:
        if a not in names:
            raise ModelError(f"axes: {a!r} is not a task coordinate of the model "
                             f"({', '.join(names)})")
    if len(set(axes_t)) != len(axes_t) or not axes_t:
        raise ModelError(f"axes: expected distinct task coordinates, got {list(axes_t)}")
    rng = default_ranges(model)
    for k, v in (ranges or {}).items():
        if k not in names:
            raise ModelError(f"ranges: {k!r} is not a task coordinate ({', '.join(names)})")
        low, high = (float(x) for x in v)
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ModelError(f"ranges: {k} = {list(v)}: expected finite lower < upper")
        rng[k] = (low, high)
    for a in axes_t:
        low, high = rng[a]
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ModelError(f"ranges: {a} has the infinite range [{low}, {high}]: give one")
    fix = {c: 0.5 * (rng[c][0] + rng[c][1]) for c in names if c not in axes_t}
    for k, value in (fixed or {}).items():
        if k not in names:
            raise ModelError(f"fixed: {k!r} is not a task coordinate ({', '.join(names)})")
        if k in axes_t:
            raise ModelError(f"fixed: {k!r} is mapped (in axes); fix only the others")
        if not math.isfinite(float(value)):
            raise ModelError(f"fixed: {k} = {value!r}: expected a finite number")
        fix[k] = float(value)
    bad = [c for c, f in fix.items() if not math.isfinite(f)]
    if bad:
        raise ModelError(f"fixed: give a value for {', '.join(bad)} (no finite range)")
    return axes_t, np.array([rng[a] for a in axes_t], dtype=float), fix


def _boundary_cells(inside: NDArray[np.bool_]) -> int:
    """Cells of a grid with a face neighbour of the other kind (inside vs outside)."""
    edge = np.zeros(inside.shape, dtype=bool)
    for ax in range(inside.ndim):
        diff = np.diff(inside, axis=ax)
        lo = [slice(None)] * inside.ndim
        hi = [slice(None)] * inside.ndim
        lo[ax], hi[ax] = slice(0, -1), slice(1, None)
        edge[tuple(lo)] |= diff
        edge[tuple(hi)] |= diff
    return int(edge.sum())


def workspace(model: Model, axes: Sequence[str] | None = None, *,
              grid: int | Sequence[int] | None = None, samples: int = 20000,
              ranges: Mapping[str, tuple[float, float]] | None = None,
              fixed: Mapping[str, float] | None = None, seed: int = 0,
              cond_max: float | None = None, singularity_min: float | None = None,
              box: bool = True, progress: Progress | None = None) -> WorkspaceMap:
    """Map the workspace over some task coordinates (module docstring).

    Parameters
    ----------
    model : Model
    axes : sequence of str, optional
        The mapped coordinates (default: all of them).
    grid : int or sequence of int, optional
        Points per axis of a cell-centred grid; None: `samples` uniform random poses.
    samples : int, optional
        Random poses (with `seed`), when there is no grid.
    ranges : mapping, optional
        coordinate -> (lower, upper) instead of `default_ranges`.
    fixed : mapping, optional
        coordinate -> value of those not mapped (default: the middle of their ranges).
    seed : int, optional
    cond_max : float, optional
        A bound on cond(J0^T J0) tighter than the model's limits.cond_max.
    singularity_min : float, optional
        A lower bound on the Type II and (modelled) constraint measures.
    box : bool, optional
        False: lift the model's workspace box (limits.X_min, X_max) during the map (module
        docstring); it is restored afterwards. No effect on the built-in robot (no box).
    progress : callable, optional
        progress(done, total) after each batch call.

    Returns
    -------
    WorkspaceMap

    Raises
    ------
    ModelError
        For an unknown coordinate, a bad range or fixed value, or a bad grid or sample count.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import workspace
    >>> w = workspace(Model(), ["alpha", "beta"], grid=21, fixed={"z": 0.75})
    >>> w.shape, w.volume_unit, 0.0 < w.fraction <= 1.0
    ((21, 21), 'rad^2', True)
    """
    axes_t, rng, fix = _checked_axes(model, axes, ranges, fixed)
    names = model.task_coordinates
    d = len(axes_t)
    if grid is not None:
        counts = [int(grid)] * d if isinstance(grid, (int, np.integer)) else [int(g) for g in grid]
        if len(counts) != d or min(counts) < 2:
            raise ModelError(f"grid: expected {d} counts >= 2 (one per axis), got {grid!r}")
        if math.prod(counts) > MAX_POSES:
            raise ModelError(f"grid: {'x'.join(map(str, counts))} = {math.prod(counts)} poses, "
                             f"more than MAX_POSES = {MAX_POSES}: use fewer points per axis, "
                             "fewer axes or random samples")
        lines = [lo + (np.arange(k) + 0.5) * (hi - lo) / k for (lo, hi), k in zip(rng, counts)]
        mesh = np.meshgrid(*lines, indexing="ij")
        pts = np.column_stack([m.reshape(-1) for m in mesh])
        shape: tuple[int, ...] | None = tuple(counts)
    else:
        if not 1 <= int(samples) <= MAX_POSES:
            raise ModelError(f"samples: expected an integer in [1, MAX_POSES = {MAX_POSES}], "
                             f"got {samples!r}")
        gen = np.random.default_rng(seed)
        pts = rng[:, 0] + gen.random((int(samples), d)) * (rng[:, 1] - rng[:, 0])
        shape = None
    X = np.empty((pts.shape[0], len(names)))
    for j, c in enumerate(names):
        X[:, j] = pts[:, axes_t.index(c)] if c in axes_t else fix[c]
    _log.info("workspace: %d poses over %s", len(X), ", ".join(axes_t))
    if box or model.workspace is None:
        status, cond, measure = evaluate(model, X, progress)
    else:
        lim = model.c_model.limits
        saved = list(lim.X_min), list(lim.X_max)
        lim.X_min, lim.X_max = [-math.inf] * len(names), [math.inf] * len(names)
        try:
            status, cond, measure = evaluate(model, X, progress)
        finally:
            lim.X_min, lim.X_max = saved
    inside = status == 0
    bounds: dict[str, float] = {}
    if cond_max is not None:
        inside &= cond <= float(cond_max)
        bounds["cond_max"] = float(cond_max)
    if singularity_min is not None:
        m2 = np.where(np.isnan(measure[:, 2]), np.inf, measure[:, 2])
        inside &= (measure[:, 0] >= float(singularity_min)) & (m2 >= float(singularity_min))
        bounds["singularity_min"] = float(singularity_min)
    volume_box = float(np.prod(rng[:, 1] - rng[:, 0]))
    n = len(X)
    volume = volume_box * float(inside.mean())
    if shape is None:
        pp = (float(inside.sum()) + 1.0) / (n + 2.0)
        error = volume_box * math.sqrt(pp * (1.0 - pp) / (n + 3.0))
    else:
        error = 0.5 * _boundary_cells(inside.reshape(shape)) * volume_box / n
    _log.info("workspace: %d of %d inside, volume %.6g +- %.2g", int(inside.sum()), n,
              volume, error)
    return WorkspaceMap(tuple(names), model.coordinate_units, axes_t, rng, fix, X, status,
                        cond, measure, inside, shape, volume, error, bounds,
                        box or model.workspace is None)

