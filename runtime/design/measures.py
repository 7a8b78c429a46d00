"""The singularity measures of the robot's own kernel (prm_singularity), at poses and along a
trajectory.

Three measures per pose (`MEASURES`; docs/design.md): ``type2``, the smallest singular value
of the inverse Jacobian J0 made dimensionless with the characteristic length L (a
coordinate or an actuator in rad counts as L times its rate), zero at a parallel (Type II)
singularity; ``inverse_condition``, that value over the largest (in [0, 1], also the
transmission index of `prm_sync.design.force`); ``constraint``, the r-th singular value of
the limbs' unit constraint wrenches (r their rank at the home pose), zero at a constraint
singularity of a lower-mobility robot, 1 for a robot without constraint wrenches and NaN
where the limb types' wrenches are not modelled.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import fileio
from ..errors import ModelError
from ..model import Model

_log = logging.getLogger(__name__)

#: The names of prm_singularity's measures, in their order.
MEASURES = ("type2", "inverse_condition", "constraint")
#: Rows per batch call (a progress callback is called after each).
CHUNK = 4096

#: progress(done, total): called after each batch of poses.
Progress = Callable[[int, int], None]


def _poses(model: Model, X: ArrayLike, name: str = "X") -> NDArray[np.float64]:
    a = np.ascontiguousarray(X, dtype=float)
    if a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[1] != model.n_x:
        raise ModelError(f"{name}: expected shape (n, {model.n_x}) or ({model.n_x},), got "
                         f"{np.shape(X)}")
    if not np.all(np.isfinite(a)):
        bad = int(np.argwhere(~np.isfinite(a))[0][0])
        raise ModelError(f"{name}: row {bad} is not finite: {a[bad].tolist()}")
    return a


def has_kernel(model: Model) -> bool:
    """Whether the model was generated with the singularity kernel (PRM_HAS_SINGULARITY).

    Parameters
    ----------
    model : Model

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design.measures import has_kernel
    >>> has_kernel(Model())
    True
    """
    return bool(getattr(model.lib, "PRM_HAS_SINGULARITY", 0))


def evaluate(model: Model, X: ArrayLike, progress: Progress | None = None
             ) -> tuple[NDArray[np.int32], NDArray[np.float64], NDArray[np.float64]]:
    """Statuses, condition estimates and measures of prm_batch_workspace for n poses.

    Parameters
    ----------
    model : Model
    X : array_like, shape (n, n_x)
        Finite poses.
    progress : callable, optional
        progress(done, total) after each batch of `CHUNK` poses.

    Returns
    -------
    tuple of ndarray
        status (n,) (0: in the workspace), cond (n,) of J0^T J0 (NaN where not reached),
        measure (n, 3) (`MEASURES`; NaN where not evaluated).

    Raises
    ------
    ModelError
        If X is not finite poses of the model's size.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import measures
    >>> status, cond, measure = measures.evaluate(Model(), [[0.75, 0.0, 0.0], [0.3, 0.0, 0.0]])
    >>> status.tolist()          # the second pose is outside the strokes (ERR_STROKE)
    [0, 6]
    """
    a = _poses(model, X)
    n = a.shape[0]
    status = np.zeros(n, dtype=np.int32)
    cond = np.full(n, np.nan)
    measure = np.full((n, 3), np.nan)
    ffi, lib = model.ffi, model.lib
    for start in range(0, n, CHUNK):
        stop = min(n, start + CHUNK)
        st = np.zeros(stop - start, dtype=np.int32)
        c = np.empty(stop - start)
        m = np.empty((stop - start, 3))
        lib.prm_batch_workspace(model.c_model, stop - start,
                                ffi.from_buffer("double[]", a[start:stop]),
                                ffi.from_buffer("double[]", c), ffi.from_buffer("double[]", m),
                                ffi.from_buffer("int[]", st))
        status[start:stop], cond[start:stop], measure[start:stop] = st, c, m
        if progress is not None:
            progress(stop, n)
        _log.debug("evaluated %d of %d poses", stop, n)
    if not has_kernel(model):
        measure[:] = np.nan
    else:
        measure[measure[:, 2] < 0, 2] = np.nan  # -1: the constraints are not modelled
    return status, cond, measure


def singularity(model: Model, X: ArrayLike) -> NDArray[np.float64]:
    """The singularity measures (`MEASURES`) at poses, for any finite pose (no workspace
    check, as `Model.margins`).

    Parameters
    ----------
    model : Model
    X : array_like, shape (n_x,) or (n, n_x)

    Returns
    -------
    ndarray, shape (3,) or (n, 3)
        type2, inverse_condition, constraint.

    Raises
    ------
    ModelError
        If X is not finite poses, or the model was generated without the kernel
        (regenerate it with ``prm-sync generate``).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import singularity
    >>> float(singularity(Model(), [0.0, 0.0, 0.0])[0])  # the platform in the base plane
    0.0
    """
    if not has_kernel(model):
        raise ModelError("singularity: the model was generated without the singularity "
                         "kernel: regenerate it (`prm-sync generate --config FILE`)")
    single = np.ndim(X) == 1
    a = _poses(model, X)
    out = np.empty((a.shape[0], 3))
    ffi, lib = model.ffi, model.lib
    for i in range(a.shape[0]):
        status = lib.prm_singularity(model.c_model, ffi.from_buffer("double[]", a[i]),
                                     ffi.from_buffer("double[]", out[i]))
        if status != 0:
            raise ModelError(f"singularity: row {i}: {model.status_text(status)}", status, i)
    out[out[:, 2] < 0, 2] = np.nan
    return out[0] if single else out


def singularity_along(model: Model, t: ArrayLike, X: ArrayLike,
                      path: str | Path | None = None) -> dict[str, Any]:
    """The measures along a trajectory, optionally saved as a result .npz.

    Parameters
    ----------
    model : Model
    t : array_like, shape (n,)
        Times (s).
    X : array_like, shape (n, n_x)
        Poses at those times (e.g. a `prm_sync.SimulationResult`'s ``X``).
    path : str or Path, optional
        Where to write the arrays (t, X, status, cond and one array per measure), atomically.

    Returns
    -------
    dict
        t, X, status (0 where the pose is in the workspace), cond, and the measures by name.

    Raises
    ------
    ModelError
        If t and X differ in length, or X is not finite poses.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.design import singularity_along
    >>> t = np.linspace(0.0, 1.0, 5)
    >>> X = np.column_stack([0.75 - 0.1 * t, 0.2 * t, 0 * t])
    >>> out = singularity_along(Model(), t, X)
    >>> bool(np.all(out["type2"] > 0)), out["status"].tolist()
    (True, [0, 0, 0, 0, 0])
    """
    tt = np.asarray(t, dtype=float).reshape(-1)
    a = _poses(model, X)
    if tt.shape[0] != a.shape[0]:
        raise ModelError(f"t: {tt.shape[0]} times for {a.shape[0]} poses")
    status, cond, measure = evaluate(model, a)
    out: dict[str, Any] = {"t": tt, "X": a, "status": status, "cond": cond}
    out.update({name: measure[:, k] for k, name in enumerate(MEASURES)})
    if path is not None:
        with fileio.atomic_path(fileio.npz_path(path)) as tmp:
            np.savez(tmp, **out)
    return out
