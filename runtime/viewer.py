"""An interactive 3-D view of the robot in the browser, with meshcat (the optional extra
``viewer``: ``pip install 'prm-sync[viewer]'``).

`show(model, X)` puts the robot at the pose X into a meshcat scene: a cylinder per link
(`prm_sync.Model.joint_links`), a sphere per joint, the platform's and the base's outlines,
all placed from the model's generated kinematics (`prm_sync.Model.joint_points`); `play(result,
model)` sends a saved run as a meshcat animation (the measured pose, and the desired one
transparent), played in the browser. Both return the `meshcat.Visualizer`; without one given,
a new one starts meshcat's local server (a subprocess on 127.0.0.1) and prints its URL to open.

Each link is a cylinder of unit height along its y axis (three.js' convention), placed by a
transform that maps its ends (0, -1/2, 0) and (0, 1/2, 0) to the link's two points: a rotation
taking y to the link's direction, the scale (1, length, 1) and the translation to its
midpoint (`link_frame`), so that an animation moves, turns and stretches it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .drawing import BASE_KINDS, PLATFORM_KINDS, polygon_order
from .errors import ModelError

if TYPE_CHECKING:
    from .model import Model
    from .results import SimulationResult

#: The extra to install for the viewer, named in the error without meshcat.
EXTRA = "viewer"
#: Colours (0xRRGGBB) by link kind; the platform's and the base's outlines; the joints.
COLORS = {"limb": 0x1F77B4, "slider": 0x1F77B4, "crank": 0x1F77B4, "link": 0x4C9BD6,
          "rod": 0x4C9BD6, "axle": 0x4C9BD6, "platform": 0xFF7F0E, "base": 0x7F7F7F,
          "joint": 0x222222}
#: The desired pose's opacity in `play`.
GHOST_OPACITY = 0.3


def _meshcat() -> Any:
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError:
        raise ModelError("the viewer needs meshcat: install the extra `pip install "
                         f"'prm-sync[{EXTRA}]'`") from None
    return meshcat


@dataclass(frozen=True)
class Part:
    """One object of the scene: a link's cylinder or a joint's sphere.

    Attributes
    ----------
    path : str
        Its path in the scene, e.g. "links/3", "platform/0" or "joints/1.base".
    kind : str
        "cylinder" (between points a and b) or "sphere" (at point a).
    a, b : int
        Indices of its points in `Model.joint_point_names` (b = a for a sphere; an
        outline's edge joins two of the platform's or the base's points).
    radius : float
        m.
    color : int
        0xRRGGBB.

    Examples
    --------
    >>> from prm_sync.viewer import Part
    >>> Part("links/0", "cylinder", 1, 2, 0.01, 0x1F77B4).kind
    'cylinder'
    """

    path: str
    kind: str
    a: int
    b: int
    radius: float
    color: int


def link_frame(a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, np.ndarray, float]:
    """The rotation, midpoint and length that place a unit cylinder (along y) from a to b.

    Parameters
    ----------
    a, b : array_like, shape (3,)
        The ends (m).

    Returns
    -------
    R : ndarray, shape (3, 3)
        A rotation whose second column is (b - a)/norm(b - a).
    mid : ndarray, shape (3,)
    length : float

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.viewer import link_frame
    >>> R, mid, L = link_frame([0, 0, 0], [0, 0, 2])
    >>> R[:, 1].tolist(), mid.tolist(), L
    ([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], 2.0)
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    length = float(np.linalg.norm(d))
    y = d / length if length > 0 else np.array([0.0, 1.0, 0.0])
    # x: perpendicular to y, from the coordinate axis least along it
    helper = np.eye(3)[int(np.argmin(np.abs(y)))]
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return np.column_stack([x, y, z]), 0.5 * (a + b), length


def transform(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The 4 x 4 transform of a unit cylinder from a to b: rotation, scale (1, norm(b - a), 1),
    translation (`link_frame`).

    Parameters
    ----------
    a, b : array_like, shape (3,)

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.viewer import transform
    >>> T = transform([1, 0, 0], [1, 0, 3])
    >>> (T @ [0, -0.5, 0, 1])[:3].tolist(), (T @ [0, 0.5, 0, 1])[:3].tolist()
    ([1.0, 0.0, 0.0], [1.0, 0.0, 3.0])
    """
    R, mid, length = link_frame(a, b)
    T = np.eye(4)
    T[:3, :3] = R @ np.diag([1.0, length, 1.0])
    T[:3, 3] = mid
    return T


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def parts(model: Model, points: np.ndarray) -> list[Part]:
    """The scene's objects of a robot: a cylinder per link and per outline edge of the
    platform and the base, a sphere per joint.

    Parameters
    ----------
    model : Model
    points : ndarray, shape (n_points, 3)
        Its points at some pose (`Model.joint_points`): the outlines' order and the sizes
        come from them.

    Returns
    -------
    list of Part

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.viewer import parts
    >>> model = Model()
    >>> ps = parts(model, model.joint_points([0.75, 0.0, 0.0]))
    >>> [p.path for p in ps][:2], sum(p.kind == "sphere" for p in ps)
    (['links/0', 'links/1'], 9)
    """
    names = model.joint_point_names
    size = float(np.max(np.ptp(points, axis=0))) or 1.0
    out = [Part(f"links/{n}", "cylinder", i, j, (0.012 if kind in ("limb", "slider", "crank")
                                                  else 0.007) * size, COLORS.get(kind, 0x1F77B4))
           for n, (i, j, kind) in enumerate(model.joint_links)]
    for what, kinds in (("platform", PLATFORM_KINDS), ("base", BASE_KINDS)):
        order = polygon_order(points, [k for k, n in enumerate(names) if n[2] in kinds])
        if order is not None:
            out += [Part(f"{what}/{n}", "cylinder", i, j, 0.006 * size, COLORS[what])
                    for n, (i, j) in enumerate(zip(order, order[1:] + order[:1]))]
    out += [Part(f"joints/{name}", "sphere", k, k, (0.02 if joint else 0.012) * size,
                 COLORS["joint"]) for k, (name, _, _, joint) in enumerate(names)]
    return out


def _material(meshcat: Any, color: int, opacity: float) -> Any:
    return meshcat.geometry.MeshLambertMaterial(color=color, opacity=opacity)


def _objects(meshcat: Any, vis: Any, items: list[Part], opacity: float) -> None:
    g = meshcat.geometry
    for part in items:
        geometry = (g.Cylinder(1.0, part.radius) if part.kind == "cylinder"
                    else g.Sphere(part.radius))
        vis[part.path].set_object(geometry, _material(meshcat, part.color, opacity))


def _placements(items: list[Part], P: np.ndarray) -> Iterator[tuple[Part, np.ndarray]]:
    for part in items:
        yield part, (transform(P[part.a], P[part.b]) if part.kind == "cylinder"
                     else _translation(P[part.a]))


def show(model: Model, X: ArrayLike, *, X_d: ArrayLike | None = None, vis: Any = None,
         prefix: str = "prm_sync") -> Any:
    """Put the robot at the pose X into a meshcat scene (and X_d, transparent).

    Parameters
    ----------
    model : Model
    X : array_like, shape (n_x,)
        The pose.
    X_d : array_like, shape (n_x,), optional
        A second pose (the desired one), drawn transparent.
    vis : meshcat.Visualizer, optional
        The viewer (default: a new one, which starts meshcat's local server and prints the
        URL to open in a browser).
    prefix : str, optional
        The scene path the robot goes under (replaced if there).

    Returns
    -------
    meshcat.Visualizer

    Raises
    ------
    ModelError
        Without meshcat (the message names the extra ``viewer``), or for a pose the model
        refuses.

    Examples
    --------
    A viewer's window that records the commands instead of sending them to a server:

    >>> import meshcat                                      # the extra viewer
    >>> from prm_sync import Model
    >>> from prm_sync.viewer import show
    >>> class Recorder:
    ...     def __init__(self):
    ...         self.sent = []
    ...     def send(self, command):
    ...         self.sent.append(command.lower())
    >>> window = Recorder()
    >>> vis = show(Model(), [0.75, 0.0, 0.0], vis=meshcat.Visualizer(window=window))
    >>> sorted({c["type"] for c in window.sent})
    ['delete', 'set_object', 'set_transform']
    """
    meshcat = _meshcat()
    P = model.joint_points(X)
    if vis is None:
        vis = meshcat.Visualizer()
    root = vis[prefix]
    root.delete()
    poses = [("robot", P, 1.0)]
    if X_d is not None:
        poses.append(("desired", model.joint_points(X_d), GHOST_OPACITY))
    for name, points, opacity in poses:
        items = parts(model, points)
        _objects(meshcat, root[name], items, opacity)
        for part, T in _placements(items, points):
            root[name][part.path].set_transform(T)
    return vis


def play(result: SimulationResult, model: Model, *, vis: Any = None, fps: float = 25.0,
         stride: int | None = None, repetitions: int = 1, prefix: str = "prm_sync") -> Any:
    """Send a saved run to meshcat as an animation: the measured pose, the desired one
    transparent (played in the browser, `repetitions` times).

    Parameters
    ----------
    result : SimulationResult
        The run (of this model's robot: `prm_sync.animate.check_result`).
    model : Model
    vis : meshcat.Visualizer, optional
        The viewer (default: a new one with its local server).
    fps : float, optional
        Frames per second of the animation (real time by default, `stride`).
    stride : int, optional
        Every stride-th sample (`prm_sync.animate.frame_indices`).
    repetitions : int, optional
        How many times the browser plays it.
    prefix : str, optional
        The scene path.

    Returns
    -------
    meshcat.Visualizer

    Raises
    ------
    ModelError
        Without meshcat (naming the extra ``viewer``), for a run of another robot, or a pose
        the model refuses.

    Examples
    --------
    >>> import meshcat                                      # the extra viewer
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.viewer import play
    >>> class Recorder:
    ...     def __init__(self):
    ...         self.sent = []
    ...     def send(self, command):
    ...         self.sent.append(command.lower())
    >>> window = Recorder()
    >>> _ = play(simulate(duration=0.2), Model(), vis=meshcat.Visualizer(window=window),
    ...          fps=10)
    >>> window.sent[-1]["type"]
    'set_animation'
    """
    from .animate import frames

    meshcat = _meshcat()
    plan = frames(result, model, fps=fps, stride=stride)  # checked, every pose valid
    first = int(plan.index[0])
    vis = show(model, result.X[first], X_d=result.X_d[first], vis=vis, prefix=prefix)
    anim = meshcat.animation.Animation(default_framerate=fps)
    for name, points in (("robot", plan.measured), ("desired", plan.desired)):
        items = parts(model, points[0])
        for k in range(len(plan.index)):
            with anim.at_frame(vis, k) as frame:
                for part, T in _placements(items, points[k]):
                    node = frame[prefix][name][part.path]
                    rigid = T.copy()
                    if part.kind == "cylinder":  # position and turn; the length by scale
                        R, _, length = link_frame(points[k][part.a], points[k][part.b])
                        rigid[:3, :3] = R
                        node.set_property("scale", "vector3", [1.0, length, 1.0])
                    node.set_transform(rigid)
    vis.set_animation(anim, play=True, repetitions=repetitions)
    return vis
