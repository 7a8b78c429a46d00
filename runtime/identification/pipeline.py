"""The whole chain from a log file: `identify_log` reads it (`load_log`), prepares its samples
(`prepare`), solves the least squares (`least_squares`) and the consistent QP
(`consistent_parameters`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from prm_sync.config.settings import shown

from ..model import Model, ModelError
from .consistent import consistent_parameters
from .log import load_log
from .regression import Identification, least_squares
from .samples import prepare


def identify_log(model: Model, path: str | Path, weights: Any = "auto", *, force: str = "auto",
                 cutoff: float | None = None, decimation: int | None = None,
                 velocity_from: str = "auto", filtered: bool | None = None,
                 hold: bool | None = None, noise_std: Any = None,
                 consistent: bool = True,
                 reversal_window: float | None = None) -> Identification:
    """Identify the base parameters from a log file.

    `load_log`, `prepare`, `least_squares` and (by default) `consistent_parameters`.

    Parameters
    ----------
    model : Model
        The model.
    path : str or Path
        A ``.npz`` or ``.csv`` log (see `load_log` for the columns).
    weights : None, "auto" or array_like, shape (n_x,), optional
        Row weights, as for `least_squares` (default "auto").
    force, cutoff, decimation, velocity_from, filtered, hold, reversal_window
        The preparation, as for `prepare`.
    noise_std : float or array_like, shape (n_x,), optional
        The noise of the forces (N, N m; one value or n_x), overriding the one the log states.
    consistent : bool, optional
        Also compute the physically consistent estimate (``result.consistent``).

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        As `load_log`, `prepare`, `least_squares` and `consistent_parameters`.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log)
    >>> result.method, result.consistent.converged
    ('exact', True)
    """
    if noise_std is not None:  # checked before the log is read
        given = np.asarray(noise_std) if not isinstance(noise_std, np.ndarray) else noise_std
        if (given.dtype.kind not in "iuf" or given.ndim > 1
                or given.size not in (1, model.n_x)) or not np.all(np.isfinite(given)) \
                or np.any(given < 0):
            raise ModelError(f"noise_std: expected one or {model.n_x} finite non-negative "
                             f"numbers (N, N m), got {shown(noise_std)}")
    log = load_log(model, path)
    reg = prepare(model, log, force=force, cutoff=cutoff, decimation=decimation,
                  velocity_from=velocity_from, filtered=filtered, hold=hold,
                  reversal_window=reversal_window)
    stated = reg.noise_std
    if noise_std is not None:
        stated = np.broadcast_to(given.astype(float).reshape(-1), (model.n_x,)).copy()
    result = least_squares(model, reg.W, reg.F, weights=weights, noise_std=stated,
                           where=f"{log.path}: ")
    result.notes = reg.notes
    result.method = reg.method
    result.path = log.path
    if consistent:
        result.consistent = consistent_parameters(model, result)
    return result
