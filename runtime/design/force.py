"""Force capability and transmission at a pose, and maps of them over a workspace.

With the actuator efforts in the box abs(tau_i) <= force_max_i, the task forces F_X = J0^T tau
(J0 the inverse Jacobian, qdot = J0 Xdot) fill a zonotope, the J0^T-image of the box,
symmetric about 0. `force_capability` gives:

- the largest force along each task axis e_k, max t such that J0^T tau = t e_k with tau in
  the box (the other task components zero): a linear programme (scipy.optimize.linprog,
  HiGHS), per axis; by symmetry the largest along -e_k is the same;
- the zonotope's vertices: the sums sum_i sign_i force_max_i J0[i, :] over the sign
  patterns, reduced to those on the convex hull (scipy.spatial.ConvexHull);
- the transmission index: the force manipulability ellipsoid's ratio of its shortest to
  its longest axis, sigma_min / sigma_max of the scaled J0 (prm_singularity's
  ``inverse_condition``), in [0, 1]: 1 where unit efforts give the same task force in every
  direction, 0 at a Type II singularity.

Needs scipy (the ``design`` extra: ``pip install 'prm-sync[design]'``).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError
from ..model import Model
from .measures import Progress, singularity
from .workspace_map import WorkspaceMap

_log = logging.getLogger(__name__)
#: Largest number of actuators for the vertex enumeration (2^n sign patterns).
MAX_VERTEX_ACTUATORS = 14


def _scipy() -> Any:
    try:
        import scipy.optimize
        import scipy.spatial
    except ImportError:
        raise ModelError("force capability needs scipy: pip install 'prm-sync[design]'") \
            from None
    return scipy


@dataclass
class ForceCapability:
    """The task wrench set of the actuators' limits at one pose (`force_capability`).

    Attributes
    ----------
    X : ndarray
        The pose (n_x values).
    force_max : ndarray
        The actuators' limits (N, or N m for a rotary actuator), one per actuator.
    axis_max : ndarray
        The largest task force along each axis, alone (N for a length coordinate, N m for an
        angle), one per task coordinate.
    axis_efforts : ndarray
        The efforts that give it: one row of n_q per task coordinate.
    vertices : ndarray
        The zonotope's vertices, one row of n_x each (none when n_q >
        `MAX_VERTEX_ACTUATORS`).
    transmission : float
        sigma_min / sigma_max of the scaled J0 (module docstring).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import force_capability
    >>> fc = force_capability(Model(), [0.75, 0.0, 0.0], force_max=1000.0)
    >>> fc.axis_efforts.shape, round(fc.transmission, 4)
    ((3, 4), 0.59)
    """

    X: NDArray[np.float64]
    force_max: NDArray[np.float64]
    axis_max: NDArray[np.float64]
    axis_efforts: NDArray[np.float64]
    vertices: NDArray[np.float64]
    transmission: float


def _force_max(model: Model, force_max: ArrayLike | None) -> NDArray[np.float64]:
    fm = np.broadcast_to(np.asarray(model.config.limits.force_limits if force_max is None
                                    else force_max, dtype=float), (model.n_q,)).copy()
    if not np.all(np.isfinite(fm) & (fm > 0)):
        raise ModelError(f"force_max: expected {model.n_q} finite positive limits, got "
                         f"{fm.tolist()} (the configuration's [limits] force_max, or the "
                         "force_max argument)")
    return fm


def axis_forces(J0: NDArray[np.float64], force_max: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The largest force along each task axis and its efforts, by one LP per axis.

    Parameters
    ----------
    J0 : ndarray, shape (n_q, n_x)
    force_max : ndarray, shape (n_q,)

    Returns
    -------
    tuple of ndarray
        axis_max (n_x,) and the efforts (n_x, n_q).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.design.force import axis_forces
    >>> t, tau = axis_forces(np.eye(2), np.array([1.0, 2.0]))
    >>> t.round(6).tolist()
    [1.0, 2.0]
    """
    sp = _scipy()
    n_q, n_x = J0.shape
    out, efforts = np.zeros(n_x), np.zeros((n_x, n_q))
    c = np.zeros(n_q + 1)
    c[-1] = -1.0
    bounds = [(-f, f) for f in force_max] + [(0.0, None)]
    for k in range(n_x):
        e = np.zeros(n_x)
        e[k] = 1.0
        A = np.hstack([J0.T, -e[:, None]])
        res = sp.optimize.linprog(c, A_eq=A, b_eq=np.zeros(n_x), bounds=bounds,
                                  method="highs")
        if res.status != 0:
            raise ModelError(f"axis_forces: the LP of axis {k} failed: {res.message}")
        out[k], efforts[k] = res.x[-1], res.x[:-1]
    return out, efforts


def zonotope_vertices(J0: NDArray[np.float64], force_max: NDArray[np.float64]
                      ) -> NDArray[np.float64]:
    """The vertices of the J0^T-image of the box abs(tau_i) <= force_max_i.

    Parameters
    ----------
    J0 : ndarray, shape (n_q, n_x)
    force_max : ndarray, shape (n_q,)

    Returns
    -------
    ndarray, shape (k, n_x)
        The vertices on the convex hull (all the sign patterns' sums if the zonotope is flat;
        none above `MAX_VERTEX_ACTUATORS` actuators).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.design.force import zonotope_vertices
    >>> len(zonotope_vertices(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), np.ones(3)))
    6
    """
    sp = _scipy()
    n_q, n_x = J0.shape
    if n_q > MAX_VERTEX_ACTUATORS:
        return np.empty((0, n_x))
    G = force_max[:, None] * J0  # the generators
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n_q)))
    pts = np.unique((signs @ G).round(12), axis=0)
    if n_x == 1:
        return np.array([[pts.min()], [pts.max()]])
    try:
        hull = sp.spatial.ConvexHull(pts)
    except Exception as exc:  # a flat zonotope (J0 rank-deficient): no full-dimensional hull
        _log.debug("zonotope_vertices: no hull (%s)", exc)
        return pts
    return np.asarray(pts[hull.vertices])


def force_capability(model: Model, X: ArrayLike, force_max: ArrayLike | None = None
                     ) -> ForceCapability:
    """The task wrench set of the actuator limits at a pose (module docstring).

    Parameters
    ----------
    model : Model
    X : array_like, shape (n_x,)
        A pose in the workspace.
    force_max : float or array_like, shape (n_q,), optional
        The actuators' limits; default: the configuration's ``[limits] force_max``.

    Returns
    -------
    ForceCapability

    Raises
    ------
    ModelError
        If the pose is not valid (`Model.jacobian`), a limit is not finite and positive, or
        scipy is missing.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import force_capability
    >>> fc = force_capability(Model(), [0.75, 0.0, 0.0], force_max=1000.0)
    >>> bool(fc.axis_max[0] > 1000.0), len(fc.vertices) > 0
    (True, True)
    """
    x = np.asarray(X, dtype=float).reshape(-1)
    J0 = np.asarray(model.jacobian(x), dtype=float)
    fm = _force_max(model, force_max)
    ax, eff = axis_forces(J0, fm)
    verts = zonotope_vertices(J0, fm)
    tr = float(singularity(model, x)[1])
    return ForceCapability(x, fm, ax, eff, verts, tr)


def force_map(model: Model, wmap: WorkspaceMap, force_max: ArrayLike | None = None,
              max_points: int = 2000, seed: int = 0, progress: Progress | None = None
              ) -> dict[str, NDArray[np.float64]]:
    """The largest axis forces and the transmission index over a workspace map's inside.

    Parameters
    ----------
    model : Model
    wmap : WorkspaceMap
    force_max : float or array_like, optional
    max_points : int, optional
        At most this many of the inside poses (a random subset, with `seed`): one LP per
        axis and pose.
    seed : int, optional
    progress : callable, optional
        progress(done, total) every 100 poses.

    Returns
    -------
    dict
        X (k, n_x), axis_max (k, n_x), transmission (k,).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import force_map, workspace
    >>> m = Model()
    >>> fmap = force_map(m, workspace(m, ["alpha"], grid=5, fixed={"z": 0.75}), 1000.0)
    >>> fmap["axis_max"].shape[1]
    3
    """
    fm = _force_max(model, force_max)
    idx = np.flatnonzero(wmap.inside)
    if len(idx) > max_points:
        idx = np.sort(np.random.default_rng(seed).choice(idx, max_points, replace=False))
    X = wmap.X[idx]
    axis = np.zeros((len(X), model.n_x))
    J0s = np.asarray(model.jacobian(X), dtype=float).reshape(len(X), model.n_q, model.n_x)
    for i in range(len(X)):
        axis[i] = axis_forces(J0s[i], fm)[0]
        if progress is not None and ((i + 1) % 100 == 0 or i + 1 == len(X)):
            progress(i + 1, len(X))
    tr = singularity(model, X)[:, 1] if len(X) else np.empty(0)
    return {"X": X, "axis_max": axis, "transmission": np.asarray(tr)}
