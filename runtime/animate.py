"""An animation of a saved run: the robot at the measured pose, the desired pose as a ghost.

`animate(result, model, out)` draws every `stride`-th sample of a `SimulationResult` (a .npz
written by ``prm-sync simulate``) with `prm_sync.drawing.draw_robot`: the robot at the
measured pose X, the desired pose X_d transparent and dashed over it, and a caption with the
time and the tracking errors X_d - X (in mm and mrad). The points of every frame come from
the model's generated kinematics (`prm_sync.Model.joint_points`), once, before any frame is
drawn, and the axes' limits hold all of them, so the view does not move.

A GIF is written by matplotlib's Pillow writer (no other dependency); an MP4 by ffmpeg, that
of the optional extra ``video`` (imageio-ffmpeg) or one on the PATH. The file is written
beside its destination and renamed over it at the end (`prm_sync.fileio`): an interrupted
animation leaves no partial file.
"""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import fileio
from . import units as _units
from .drawing import draw_robot
from .errors import ModelError

if TYPE_CHECKING:
    from .model import Model
    from .results import SimulationResult

log = logging.getLogger(__name__)

#: The formats `animate` writes, by the suffix of its file.
FORMATS = (".gif", ".mp4")
#: Default frames per second of the animation.
FPS = 25.0
#: Default resolution (dots per inch of the 5.5 x 5 in figure).
DPI = 80


def frame_indices(t: np.ndarray, fps: float = FPS, stride: int | None = None) -> np.ndarray:
    """The samples drawn: every `stride`-th, by default the stride that plays the run in real
    time at `fps` frames per second.

    Parameters
    ----------
    t : ndarray, shape (n,)
        The samples' times (s), increasing.
    fps : float, optional
        Frames per second of the animation.
    stride : int, optional
        Draw every stride-th sample (default round(1 / (fps dt)), at least 1, dt the median
        sample interval).

    Returns
    -------
    ndarray of int
        0, stride, 2 stride, ... below n.

    Raises
    ------
    ValueError
        For fps not positive and finite, or stride below 1.

    Examples
    --------
    A 1-s run logged every 1 ms, at 25 frames per second: every 40th sample, 25 frames.

    >>> import numpy as np
    >>> from prm_sync.animate import frame_indices
    >>> idx = frame_indices(np.arange(1000) * 1e-3, fps=25)
    >>> len(idx), idx[:3].tolist()
    (25, [0, 40, 80])
    """
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number, got {fps!r}")
    n = len(t)
    if stride is None:
        dt = float(np.median(np.diff(t))) if n > 1 else 1.0
        stride = max(1, int(round(1.0 / (fps * dt)))) if dt > 0 else 1
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f"stride: expected an integer >= 1, got {stride!r}")
    return np.arange(0, n, int(stride))


def _writer(out: Path, fps: float) -> Any:
    """The matplotlib writer for the file's suffix; an error naming the extra for MP4
    without ffmpeg."""
    from matplotlib import animation

    suffix = out.suffix.lower()
    if suffix == ".gif":
        # matplotlib's stubs say int; any positive fps works (a frame lasts 1000/fps ms)
        return animation.PillowWriter(fps=fps)  # type: ignore[arg-type]
    if suffix != ".mp4":
        raise ValueError(f"{out}: unknown animation format {out.suffix!r} (expected "
                         f"{' or '.join(FORMATS)})")
    path = None
    try:
        import imageio_ffmpeg

        path = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        path = shutil.which("ffmpeg")
    if path is None:
        raise ModelError(f"{out}: an MP4 needs ffmpeg: install the extra `pip install "
                         "'prm-sync[video]'` (imageio-ffmpeg) or put ffmpeg on the PATH, or "
                         "write a .gif")
    import matplotlib

    matplotlib.rcParams["animation.ffmpeg_path"] = path
    return animation.FFMpegWriter(fps=fps, codec="h264",  # type: ignore[arg-type]
                                  extra_args=["-pix_fmt", "yuv420p"])


def _caption(model: Model, t: float, e: np.ndarray) -> str:
    """Time and tracking errors X_d - X, in mm and mrad."""
    parts = [f"{n} {1e3 * v:+.3f} {_units.small(u) if u in _units.UNITS else u}"
             for n, v, u in zip(model.task_coordinates, e, model.coordinate_units)]
    return f"t = {t:.3f} s    X_d - X: " + ", ".join(parts)


def check_result(result: SimulationResult, model: Model, where: str = "result") -> None:
    """That a run is one of this model's robot; ModelError otherwise.

    The run's task coordinates and their units, its number of actuators and (for a run saved
    with them) its parameter names must be the model's. Two geometries of one robot (the
    same names, other dimensions) cannot be told apart: give the configuration the run was
    simulated with.

    Parameters
    ----------
    result : SimulationResult
    model : Model
    where : str, optional
        The run's file, for the message.

    Raises
    ------
    ModelError
        If the run is not of the model's robot, or has no samples.

    Examples
    --------
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.animate import check_result
    >>> check_result(simulate(duration=0.01), Model())
    """
    robot = model.library.meta.ROBOT
    coords = tuple(result.task_coordinates)
    hint = "give the --config it was simulated with"
    if (coords != model.task_coordinates or result.X.ndim != 2
            or result.X.shape[1] != model.n_x or result.X_d.shape != result.X.shape):
        raise ModelError(f"{where}: a run of a robot with the task coordinates "
                         f"({', '.join(coords)}), the model ({robot}) has "
                         f"({', '.join(model.task_coordinates)}): {hint}")
    if tuple(result.coordinate_units) != model.coordinate_units:
        raise ModelError(f"{where}: the run's task coordinates are in "
                         f"({', '.join(result.coordinate_units)}), the model's ({robot}) in "
                         f"({', '.join(model.coordinate_units)}): {hint}")
    n_q = len(model.limb_names)
    theta = tuple(model.library.meta.THETA_NAMES)
    if (result.stop_tau_a.size != n_q
            or (result.theta_names and tuple(result.theta_names) != theta)):
        raise ModelError(f"{where}: a run of a robot with {result.stop_tau_a.size} actuators "
                         f"and {len(result.theta_names) or 'unknown'} parameters, the model "
                         f"({robot}) has {n_q} and {len(theta)}: {hint}")
    if len(result.t) == 0:
        raise ModelError(f"{where}: the run has no samples to animate")


@dataclass(frozen=True)
class Frames:
    """What `animate` draws, computed before any frame is (`frames`).

    Attributes
    ----------
    index : ndarray of int, shape (n_frames,)
        The samples drawn (`frame_indices`).
    t : ndarray, shape (n_frames,)
        Their times (s).
    measured, desired : ndarray, shape (n_frames, n_points, 3)
        The mechanism's points (`prm_sync.Model.joint_points`) at X and at X_d.
    captions : list of str
        Per frame, the time and the tracking errors X_d - X in mm and mrad.

    Examples
    --------
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.animate import frames
    >>> f = frames(simulate(duration=0.1), Model(), fps=20)
    >>> f.t.tolist(), f.desired.shape
    ([0.0, 0.05], (2, 9, 3))
    """

    index: np.ndarray
    t: np.ndarray
    measured: np.ndarray
    desired: np.ndarray
    captions: list[str]


def frames(result: SimulationResult, model: Model, *, fps: float = FPS,
           stride: int | None = None, where: str = "result") -> Frames:
    """The frames of a run's animation: its samples, the points at X and X_d, the captions.

    Parameters
    ----------
    result : SimulationResult
        The run (of this model's robot: `check_result`).
    model : Model
    fps : float, optional
        Frames per second (default 25).
    stride : int, optional
        Every stride-th sample (default: real time at fps, `frame_indices`).
    where : str, optional
        The run's file, for messages.

    Returns
    -------
    Frames

    Raises
    ------
    ModelError
        For a run of another robot, or a pose the model refuses (named by its sample, time
        and series).
    ValueError
        For fps or stride.

    Examples
    --------
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.animate import frames
    >>> f = frames(simulate(duration=0.2), Model(), fps=10)
    >>> f.index.tolist(), f.measured.shape, f.captions[0][:9]
    ([0, 100], (2, 9, 3), 't = 0.000')
    """
    check_result(result, model, where)
    idx = frame_indices(result.t, fps, stride)
    series = {}
    for what in ("X", "X_d"):
        poses = getattr(result, what)[idx]
        try:
            series[what] = model.joint_points(poses)
        except ModelError:  # name the first pose refused by its sample and time
            for k, x in enumerate(poses):
                try:
                    model.joint_points(x)
                except ModelError as exc:
                    i = int(idx[k])
                    raise ModelError(f"{where}: sample {i} (t = {result.t[i]:.6g} s): {what} "
                                     f"= {np.round(x, 6).tolist()}: {exc}") from None
            raise
    e = result.tracking_error[idx]
    t = np.asarray(result.t, dtype=float)[idx]
    return Frames(idx, t, series["X"], series["X_d"],
                  [_caption(model, float(tk), ek) for tk, ek in zip(t, e)])


def animate(result: SimulationResult, model: Model, out: str | Path, *, fps: float = FPS,
            stride: int | None = None, dpi: int = DPI, workspace: bool = False,
            where: str = "result") -> int:
    """Write an animation of a run: the measured pose, the desired one as a ghost, a caption.

    Parameters
    ----------
    result : SimulationResult
        The run (`prm_sync.SimulationResult.load` of a .npz of ``prm-sync simulate``).
    model : Model
        The model of its robot (its kinematics draw the frames).
    out : str or Path
        The file: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, the extra ``video``); written
        atomically.
    fps : float, optional
        Frames per second (default 25).
    stride : int, optional
        Draw every stride-th sample (default: real time at fps, `frame_indices`).
    dpi : int, optional
        Resolution of the 5.5 x 5 in frames (default 80).
    workspace : bool, optional
        Draw the platform origin's workspace box too (`prm_sync.drawing.workspace_box`).
    where : str, optional
        The run's file, for messages.

    Returns
    -------
    int
        The number of frames written.

    Raises
    ------
    ModelError
        For a run of another robot, a pose the model refuses (named by its time), or an MP4
        without ffmpeg (the message names the extra ``video``).
    ValueError
        For an unknown format, fps or stride.
    OSError
        If the file cannot be written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync.animate import animate
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run.gif"
    >>> animate(simulate(duration=0.2), Model(), out, fps=10, dpi=40)
    2
    """
    out = Path(out)
    writer = _writer(out, fps)
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or dpi < 1:
        raise ValueError(f"dpi: expected a positive integer, got {dpi!r}")
    plan = frames(result, model, fps=fps, stride=stride, where=where)
    every = np.vstack([plan.measured.reshape(-1, 3), plan.desired.reshape(-1, 3)])
    first = draw_robot(model, result.X[plan.index[0]], limits=every, label="measured",
                       title=f"{model.library.meta.ROBOT}, {result.label}",
                       workspace=workspace)
    ghost = draw_robot(model, result.X_d[plan.index[0]], ax=first.ax, ghost=True,
                       color="C3", label="desired")
    first.ax.legend(loc="upper right", fontsize=8)
    fig = first.figure
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):  # room for the caption below the axes
        engine.set(rect=(0.0, 0.07, 1.0, 0.93))
    caption = fig.text(0.02, 0.01, "", fontsize=8, family="monospace")
    if not result.ok:
        fig.text(0.02, 0.045, f"stopped at t = {result.stop_time:.4g} s: {result.reason}"[:110],
                 fontsize=7, color="C3")
    n = len(plan.index)
    log.info("animate: %d frames of %s to %s", n, where, out)
    with fileio.atomic_path(out) as tmp:
        with writer.saving(fig, str(tmp), int(dpi)):
            for k in range(n):
                if k == 1:  # the layout of the first frame holds for all (fixed limits)
                    fig.set_layout_engine("none")
                first.update(points=plan.measured[k])
                ghost.update(points=plan.desired[k])
                caption.set_text(plan.captions[k])
                writer.grab_frame()
                if (k + 1) % 100 == 0:
                    log.info("animate: frame %d of %d", k + 1, n)
    return n
