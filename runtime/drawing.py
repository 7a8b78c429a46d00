"""The mechanism in 3-D: base, platform, limbs and joints at a pose, as a matplotlib figure.

`draw_robot(model, X)` (or `robot_figure`, which returns the Figure as the functions of
`prm_sync.figures` do) draws any described robot from its own generated kinematics: the
points come from the model's ``prm_joint_points`` kernel (`prm_sync.Model.joint_points`),
named and joined by its metadata (`Model.joint_point_names`, `Model.joint_links`), so that
nothing of a limb's geometry is derived again here. Drawn are the base (the polygon of the
limbs' base points), the platform (the polygon of its joints) and its origin, one line per
link (an actuated prismatic limb, a slider's travel, a crank, a rod or link, a Delta's bar
between two rod ends) and a marker per joint (spherical o, universal s, revolute D). A second
drawing in the same axes with ``ghost=True`` (transparent, dashed) shows another pose, e.g. the
desired one (`prm_sync.animate`).

As the figures of `prm_sync.figures`, the figure is made without pyplot (no window, any
backend) and is a NotebookFigure (shown in IPython as a PNG). `RobotDrawing.update` moves
a drawing to another pose (the animation's frames).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ModelError
from .figures import NotebookFigure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .model import Model

#: Each link kind's line width (points): the actuated ones heavier.
LINK_WIDTHS = {"limb": 3.0, "slider": 3.0, "crank": 3.0, "link": 1.8, "rod": 1.8, "axle": 1.2}
#: Each joint's marker: spherical, universal, revolute; none (the platform origin: a dot).
JOINT_MARKERS = {"S": "o", "U": "s", "R": "D", "": "."}
#: The platform's joints (its polygon) and the base's points.
PLATFORM_KINDS = ("platform", "platform_a", "platform_b")
BASE_KINDS = ("base",)


@dataclass
class RobotDrawing:
    """A robot drawn in 3-D axes (`draw_robot`): its artists, and `update` to move it.

    Attributes
    ----------
    ax : Axes3D
        The axes drawn in.
    points : ndarray, shape (n_points, 3)
        The points drawn (m, fixed frame), one row per `Model.joint_point_names`.
    links : list of Line3D
        One line per link of `Model.joint_links`, in that order (its two points' data).
    joints : dict of str to Line3D
        Per joint type ("S", "U", "R", ""), the markers of the points with that joint.
    platform, base : Poly3DCollection or None
        The polygons of the platform's joints and of the base points (None with fewer than
        three points not on one line).

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.drawing import draw_robot
    >>> d = draw_robot(Model(), [0.75, 0.0, 0.0])
    >>> len(d.links), d.links[0].get_data_3d()[2].round(2).tolist()   # limb 1: base to platform
    (4, [0.0, 0.75])
    """

    ax: Any
    points: np.ndarray
    links: list[Any]
    joints: dict[str, Any]
    platform: Any = None
    base: Any = None
    _model: Any = field(default=None, repr=False)
    _link_index: list[tuple[int, int]] = field(default_factory=list, repr=False)
    _joint_index: dict[str, list[int]] = field(default_factory=dict, repr=False)
    _platform_order: list[int] | None = field(default=None, repr=False)
    _base_order: list[int] | None = field(default=None, repr=False)

    @property
    def platform_vertices(self) -> np.ndarray | None:
        """The platform polygon's vertices (m), in order around it; None without one."""
        if self._platform_order is None:
            return None
        return self.points[self._platform_order]

    @property
    def figure(self) -> Figure:
        """The figure of the axes."""
        fig: Figure = self.ax.figure
        return fig

    def _repr_png_(self) -> bytes:  # a drawing shows as its figure in IPython
        fig = self.figure
        return bytes(fig._repr_png_()) if hasattr(fig, "_repr_png_") else b""

    def update(self, X: ArrayLike | None = None, *, points: ArrayLike | None = None) -> None:
        """Move the drawing to the pose X (or to given points, e.g. of a batch computed once).

        Parameters
        ----------
        X : array_like, shape (n_x,), optional
            The pose (`Model.joint_points` gives the points).
        points : array_like, shape (n_points, 3), optional
            The points themselves, instead of X.

        Raises
        ------
        ModelError
            For a pose that is not valid, or points of another shape.

        Examples
        --------
        >>> from prm_sync import Model
        >>> from prm_sync.drawing import draw_robot
        >>> d = draw_robot(Model(), [0.75, 0.0, 0.0])
        >>> d.update([0.70, 0.1, 0.0])
        >>> round(float(d.points[0, 2]), 3)                          # the platform origin's z
        0.7
        """
        if points is None:
            if X is None:
                raise ModelError("update: give X or points")
            P = self._model.joint_points(X)
        else:
            P = np.asarray(points, dtype=float)
        if P.shape != self.points.shape:
            raise ModelError(f"update: points: expected shape {self.points.shape}, got {P.shape}")
        self.points = P
        for line, (i, j) in zip(self.links, self._link_index):
            line.set_data_3d(P[[i, j], 0], P[[i, j], 1], P[[i, j], 2])
        for joint, line in self.joints.items():
            idx = self._joint_index[joint]
            line.set_data_3d(P[idx, 0], P[idx, 1], P[idx, 2])
        if self.platform is not None and self._platform_order is not None:
            self.platform.set_verts([P[self._platform_order]])


def polygon_order(P: np.ndarray, idx: Sequence[int]) -> list[int] | None:
    """The points idx in order around their centroid in their best-fit plane (a polygon's
    vertices: the platform's joints, the base points).

    Parameters
    ----------
    P : ndarray, shape (n, 3)
        Points.
    idx : sequence of int
        The rows of P to order.

    Returns
    -------
    list of int or None
        idx in order around their centroid; None for fewer than three distinct indices or
        points on one line.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.drawing import polygon_order
    >>> square = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=float)
    >>> order = polygon_order(square, [0, 1, 2, 3])
    >>> sides = np.linalg.norm(square[order] - square[np.roll(order, 1)], axis=1)
    >>> bool(np.allclose(sides, 2 ** 0.5))                   # around the square, not across
    True
    >>> polygon_order(square, [0, 1]) is None
    True
    """
    idx = list(dict.fromkeys(idx))
    if len(idx) < 3:
        return None
    Q = P[idx] - P[idx].mean(axis=0)
    _, sv, Vt = np.linalg.svd(Q)
    scale = max(float(sv[0]), 1e-300)
    if sv[1] < 1e-9 * scale:  # on one line
        return None
    angles = np.arctan2(Q @ Vt[1], Q @ Vt[0])
    return [idx[k] for k in np.argsort(angles, kind="stable")]


def workspace_box(model: Model, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of the platform origin over the model's workspace box (m).

    The origin's positions at a grid of n values per task coordinate across the box
    (`Model.workspace`), skipping the poses the model refuses (a limb that cannot reach, a
    joint beyond its limit).

    Parameters
    ----------
    model : Model
        A robot of a description (it has a workspace box).
    n : int, optional
        Grid values per coordinate (n ** n_x poses).

    Returns
    -------
    lo, hi : ndarray, shape (3,)

    Raises
    ------
    ModelError
        For a model without a workspace box (the built-in 2RPU-2SPR), or none of the grid's
        poses valid.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.drawing import workspace_box
    >>> try:
    ...     workspace_box(Model())
    ... except Exception as exc:
    ...     print(str(exc)[:42])
    workspace: this model has no workspace box
    """
    box = model.workspace
    if box is None:
        raise ModelError("workspace: this model has no workspace box (the built-in 2RPU-2SPR "
                         "is bounded by alpha_max and the strokes); give the box in m instead")
    lo, hi = box
    grids = [np.linspace(a, b, n) if np.isfinite(a) and np.isfinite(b) else [0.5 * (a + b)]
             for a, b in zip(lo, hi)]
    origins = []
    for X in itertools.product(*grids):
        try:
            origins.append(model.joint_points(np.array(X))[0])
        except ModelError:
            continue
    if not origins:
        raise ModelError("workspace: no pose of the workspace box's grid is valid")
    O = np.array(origins)
    return O.min(axis=0), O.max(axis=0)


def _box_edges(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The 12 edges of an axis-aligned box, as 2 x 3 arrays."""
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    return [corners[[a, b]] for a, b in itertools.combinations(range(8), 2)
            if np.count_nonzero(corners[a] != corners[b]) == 1]


def _set_equal(ax: Any, pts: np.ndarray) -> None:
    """Equal scale on the three axes, around the points (with a margin)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.55 * float(max(np.max(hi - lo), 1e-3))
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def draw_robot(model: Model, X: ArrayLike, ax: Any = None, *, ghost: bool = False,
               color: str | None = None, workspace: bool | tuple[ArrayLike, ArrayLike] = False,
               title: str | None = None, label: str | None = None,
               limits: ArrayLike | None = None) -> RobotDrawing:
    """Draw the robot at the pose X in 3-D axes (base, platform, limbs and joints).

    Parameters
    ----------
    model : Model
        The compiled model (its ``prm_joint_points``; `Model.joint_points`).
    X : array_like, shape (n_x,)
        The pose, in the task coordinates (`Model.task_coordinates`).
    ax : Axes3D, optional
        3-D axes to draw into (``projection="3d"``); default a new figure's.
    ghost : bool, optional
        Draw transparent and dashed, for a second pose (the desired one) over a first.
    color : str, optional
        The limbs' colour (default "C0", a ghost's "0.45").
    workspace : bool or (lo, hi), optional
        Also draw a box: True, the platform origin's bounding box over the model's
        workspace box (`workspace_box`); or a box (lo, hi) in m.
    title : str, optional
        The axes' title (default: the robot and the pose with its units).
    label : str, optional
        The legend label of the limbs (e.g. "measured", "desired").
    limits : array_like, shape (k, 3), optional
        Points (m) the axes' equal-scale limits must include besides this pose's (e.g. all
        the poses of an animation).

    Returns
    -------
    RobotDrawing
        Its artists (``links``, ``joints``, ``platform``, ``base``), ``figure`` and `update`.

    Raises
    ------
    ModelError
        For a pose the model refuses (named as `Model.joint_points` does), or a model
        generated before the joint-points kernel.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.drawing import draw_robot
    >>> model = Model()                                       # the paper's 2RPU-2SPR
    >>> d = draw_robot(model, [0.75, 0.05, 0.0])
    >>> d.ax.get_xlabel(), len(d.ax.lines) >= 4
    ('x (m)', True)
    >>> _ = draw_robot(model, [0.76, 0.0, 0.0], ax=d.ax, ghost=True)   # a second pose over it
    >>> d.figure.savefig(__import__("io").BytesIO(), format="png")
    """
    P = model.joint_points(X)
    names = model.joint_point_names
    if ax is not None and not hasattr(ax, "get_zlim"):
        raise ValueError("draw_robot: ax: expected 3-D axes (add_subplot(projection='3d')), "
                         f"got {type(ax).__name__}")
    if ax is None:
        fig = NotebookFigure(figsize=(5.5, 5.0), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    fresh = not ax.lines and not ax.collections
    alpha = 0.35 if ghost else 1.0
    style = "--" if ghost else "-"
    color = color or ("0.45" if ghost else "C0")
    link_index = [(i, j) for i, j, _ in model.joint_links]
    links = []
    for n, (i, j, kind) in enumerate(model.joint_links):
        (line,) = ax.plot(P[[i, j], 0], P[[i, j], 1], P[[i, j], 2], style, color=color,
                          lw=LINK_WIDTHS.get(kind, 1.5), alpha=alpha,
                          label=label if n == 0 else None, solid_capstyle="round")
        links.append(line)
    joint_index: dict[str, list[int]] = {}
    for k, (_, _, _, joint) in enumerate(names):
        joint_index.setdefault(joint, []).append(k)
    joints = {}
    for joint, idx in joint_index.items():
        (line,) = ax.plot(P[idx, 0], P[idx, 1], P[idx, 2], linestyle="none",
                          marker=JOINT_MARKERS.get(joint, "o"), ms=4 if joint else 6,
                          color="k" if not ghost else "0.45", mfc="w" if joint else "k",
                          alpha=alpha)
        joints[joint] = line
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    polygons: dict[str, tuple[Any, list[int] | None]] = {}
    for what, kinds, face in (("platform", PLATFORM_KINDS, "C1"), ("base", BASE_KINDS, "0.6")):
        order = polygon_order(P, [k for k, n in enumerate(names) if n[2] in kinds])
        poly = None
        if order is not None:
            poly = Poly3DCollection([P[order]], facecolor=face, edgecolor="0.3",
                                    alpha=0.25 * alpha if ghost else 0.35, linewidths=0.8)
            ax.add_collection3d(poly)
        polygons[what] = (poly, order)
    extent = [P]
    if workspace is not False:
        lo, hi = (workspace_box(model) if workspace is True else
                  (np.asarray(workspace[0], dtype=float), np.asarray(workspace[1], dtype=float)))
        for edge in _box_edges(lo, hi):
            ax.plot(edge[:, 0], edge[:, 1], edge[:, 2], ":", color="0.5", lw=0.8)
        extent.append(np.array([lo, hi]))
    if limits is not None:
        extent.append(np.asarray(limits, dtype=float).reshape(-1, 3))
    if fresh:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        _set_equal(ax, np.vstack(extent))
        if title is None:
            x = np.asarray(X, dtype=float).reshape(-1)
            pose = ", ".join(f"{n} = {v:.4g} {u}" for n, v, u in
                             zip(model.task_coordinates, x, model.coordinate_units))
            title = f"{model.library.meta.ROBOT}: {pose}"
        ax.set_title(title, fontsize=9)
    return RobotDrawing(ax, P, links, joints, polygons["platform"][0], polygons["base"][0],
                        model, link_index, joint_index, polygons["platform"][1],
                        polygons["base"][1])


def robot_figure(model: Model, X: ArrayLike, X_d: ArrayLike | None = None, *,
                 workspace: bool | tuple[ArrayLike, ArrayLike] = False,
                 title: str | None = None) -> Figure:
    """A figure of the robot at the pose X (and X_d as a ghost), as the functions of
    `prm_sync.figures` return theirs.

    Parameters
    ----------
    model : Model
        The compiled model (`Model.joint_points`).
    X : array_like, shape (n_x,)
        The pose.
    X_d : array_like, shape (n_x,), optional
        A second pose (e.g. the desired one), drawn transparent and dashed in red.
    workspace : bool or (lo, hi), optional
        Also draw a box (`draw_robot`).
    title : str, optional
        The title (default: the robot and the pose X).

    Returns
    -------
    NotebookFigure
        A matplotlib Figure made without pyplot (shown in IPython as a PNG).

    Raises
    ------
    ModelError
        For a pose the model refuses.

    Examples
    --------
    >>> import io
    >>> from prm_sync import Model
    >>> from prm_sync.drawing import robot_figure
    >>> fig = robot_figure(Model(), [0.75, 0.05, 0.0], X_d=[0.75, 0.0, 0.0])
    >>> fig.savefig(io.BytesIO(), format="png", dpi=40)
    >>> [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    ['X', 'X_d']
    """
    d = draw_robot(model, X, workspace=workspace, title=title,
                   label="X" if X_d is not None else None)
    if X_d is not None:
        draw_robot(model, X_d, ax=d.ax, ghost=True, color="C3", label="X_d")
        d.ax.legend(loc="upper right", fontsize=8)
    return d.figure
