"""Figures of a workspace map: slices (2-D) and a 3-D view, made without pyplot (as
`prm_sync.figures`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .measures import MEASURES
from .workspace_map import WorkspaceMap


def _label(wmap: WorkspaceMap, axis: str) -> str:
    return f"{axis} ({wmap.units[wmap.coordinates.index(axis)]})"


def slice_figure(wmap: WorkspaceMap, measure: str = "type2") -> Figure:
    """The inside poses of a map over its first two axes (the others' values all drawn
    over each other), coloured by a singularity measure (`MEASURES`).

    Parameters
    ----------
    wmap : WorkspaceMap
    measure : str, optional
        One of `MEASURES`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import workspace
    >>> from prm_sync.design.figures import slice_figure
    >>> fig = slice_figure(workspace(Model(), ["alpha", "beta"], grid=11, fixed={"z": 0.75}))
    >>> len(fig.axes)
    2
    """
    k = MEASURES.index(measure)
    fig = Figure(figsize=(5.5, 4.5))
    ax = fig.add_subplot()
    a0 = wmap.axes[0]
    a1 = wmap.axes[1] if len(wmap.axes) > 1 else None
    x = wmap.axis_values(a0)
    y = wmap.axis_values(a1) if a1 else wmap.measure[:, k]
    ins = wmap.inside
    ax.scatter(x[~ins], y[~ins], s=4, c="0.85", label="outside")
    sc = ax.scatter(x[ins], y[ins], s=6, c=wmap.measure[ins, k], cmap="viridis",
                    label="inside")
    fig.colorbar(sc, ax=ax, label=measure)
    ax.set_xlabel(_label(wmap, a0))
    ax.set_ylabel(_label(wmap, a1) if a1 else measure)
    fixed = ", ".join(f"{c} = {v:g}" for c, v in wmap.fixed.items())
    ax.set_title(f"workspace: {wmap.volume:.4g} +- {wmap.volume_error:.2g} {wmap.volume_unit}"
                 + (f"\n({fixed})" if fixed else ""), fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def view3d_figure(wmap: WorkspaceMap, measure: str = "type2") -> Figure:
    """A 3-D scatter of the inside poses over the first three axes (or two and the measure).

    Parameters
    ----------
    wmap : WorkspaceMap
    measure : str, optional
        The measure that colours the points (`MEASURES`).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.design import workspace
    >>> from prm_sync.design.figures import view3d_figure
    >>> fig = view3d_figure(workspace(Model(), samples=500))
    >>> fig.axes[0].name
    '3d'
    """
    k = MEASURES.index(measure)
    fig = Figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ins = wmap.inside
    cols = [wmap.axis_values(a)[ins] for a in wmap.axes[:3]]
    labels = [_label(wmap, a) for a in wmap.axes[:3]]
    while len(cols) < 3:
        cols.append(wmap.measure[ins, k])
        labels.append(measure)
    sc = ax.scatter(*cols, s=3, c=wmap.measure[ins, k], cmap="viridis")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_zlabel(labels[2])
    fig.colorbar(sc, ax=ax, label=measure, shrink=0.7)
    ax.set_title(f"{int(ins.sum())} poses inside", fontsize=9)
    return fig


def measure_figure(t: np.ndarray, values: dict[str, np.ndarray]) -> Figure:
    """The singularity measures along a trajectory (`singularity_along`'s arrays).

    Parameters
    ----------
    t : ndarray
        Times (s).
    values : dict
        Arrays by measure name, as `prm_sync.design.singularity_along` returns.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.design import singularity_along
    >>> from prm_sync.design.figures import measure_figure
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> out = singularity_along(Model(), t, np.column_stack([0.75 + 0 * t, 0.3 * t, 0 * t]))
    >>> len(measure_figure(t, out).axes[0].lines)
    3
    """
    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot()
    for name in MEASURES:
        ax.plot(t, values[name], label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("measure")
    ax.legend(fontsize=8)
    return fig
