"""Validation: the force prediction of an estimate on another log (`validate`, `Validation`),
and its figure (`validation_figure`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import fileio
from ..model import Model
from .log import load_log
from .regression import Identification, enough_samples, force_units
from .samples import prepare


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
    coordinates, force_units : tuple of str, optional
        The task coordinates and the unit of each one's force (`force_units`), for the text
        and the figure.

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
    coordinates: tuple[str, ...] = ()
    force_units: tuple[str, ...] = ()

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
               f"[{', '.join(self.force_units or ('',) * self.rms_ls.size)}]: least squares "
               f"{f(self.rms_ls)}")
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
    enough_samples(model, reg.W.shape[0], f"{log.path}: ")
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
                   predicted_configured=cfg, coordinates=tuple(model.task_coordinates),
                   force_units=force_units(model))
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

    n_x = v.measured.shape[1]
    names = v.coordinates or tuple(str(j) for j in range(n_x))
    units = v.force_units or ("",) * n_x
    labels = tuple(f"F_{c} ({u})" if u else f"F_{c}" for c, u in zip(names, units))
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
        ax.set_ylabel(labels[j])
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
