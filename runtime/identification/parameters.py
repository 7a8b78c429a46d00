"""The identified parameters as a file: `save_parameters` writes them, `load_parameters` (and
``simulate --theta-hat0`` / ``--plant``) read them back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import fileio
from ..model import Model, ModelError
from ..results import read_npz
from .regression import Identification


def save_parameters(result: Identification, path: str | Path) -> None:
    """Write the estimates as ``.npz``.

    theta (the consistent standard parameters, kg and kg m^2), beta and std_error (base,
    least squares), theta_names and base_names; `load_parameters`, ``simulate
    --theta-hat0`` and ``--plant`` read it.

    Parameters
    ----------
    result : Identification
        An estimate with its consistent parameters (``result.consistent``).
    path : str or Path
        The file to write (``.npz`` added if the name does not end with it, as numpy does),
        atomically (`prm_sync.fileio`): a failed write leaves an earlier file as it was.

    Raises
    ------
    ModelError
        If the result has no consistent estimate.
    OSError
        If the file cannot be written; it names `path`.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> out = tempfile.mkdtemp() + "/theta.npz"
    >>> idn.save_parameters(idn.identify_log(model, log), out)
    >>> idn.load_parameters(model, out).shape
    (36,)
    """
    if result.consistent is None:
        raise ModelError("save_parameters: the result has no consistent estimate")
    with fileio.atomic_path(fileio.npz_path(path)) as tmp:
        np.savez(tmp, theta=result.consistent.theta, beta=result.beta,
                 std_error=result.std_error, theta_names=np.array(result.consistent.names),
                 base_names=np.array(result.names))


def load_parameters(model: Model, path: str | Path) -> np.ndarray:
    """The standard parameters theta from a file of `save_parameters` (or any .npz with theta).

    Parameters
    ----------
    model : Model
        The model (n_theta).
    path : str or Path
        The ``.npz`` file.

    Returns
    -------
    ndarray, shape (n_theta,)
        kg and kg m^2.

    Raises
    ------
    ModelError
        Naming the file, for an unreadable file or a missing, misshapen or non-finite theta.

    Examples
    --------
    >>> import tempfile
    >>> import numpy as np
    >>> from prm_sync import Model
    >>> from prm_sync.identification import load_parameters
    >>> model = Model()
    >>> path = tempfile.mkdtemp() + "/theta.npz"
    >>> np.savez(path, theta=model.theta)
    >>> bool((load_parameters(model, path) == model.theta).all())
    True
    """
    theta = read_npz(path, "the parameters", ["theta"]).get("theta")
    if theta is None or theta.shape != (model.n_theta,):
        raise ModelError(f"{path}: expected an entry theta of {model.n_theta} parameters")
    if theta.dtype.kind not in "iuf":  # complex (its imaginary part would be dropped), text
        raise ModelError(f"{path}: theta: expected real numbers, got dtype {theta.dtype}")
    theta = theta.astype(float)
    if not np.all(np.isfinite(theta)):
        raise ModelError(f"{path}: theta is not finite: {theta.tolist()}")
    return theta
