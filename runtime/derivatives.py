"""The results of the derivative methods of `prm_sync.Model` (docs/c_api.rst, Derivatives).

`Model.forward_dynamics_derivatives` and `Model.actuator_forces_derivatives` call the C API's
prm_forward_dynamics_derivatives and prm_actuator_forces_derivatives (through their batch
loops) and return these named tuples. They need a model generated with the derivative
kernels (``prm-sync generate --derivatives``); others raise ModelError (ERR_UNSUPPORTED).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["ActuatorForcesDerivatives", "ForwardDynamicsDerivatives"]


class ForwardDynamicsDerivatives(NamedTuple):
    """What ``Model.forward_dynamics_derivatives`` returns (a tuple).

    Attributes
    ----------
    dXddot_dX, dXddot_dXdot, dXddot_dF : ndarray
        The partial derivatives of Xddot = FD(X, Xdot, F_X), shape (n_x, n_x) or (n, n_x,
        n_x): entry [i, j] is dXddot_i / dX_j (1/s^2), dXddot_i / dXdot_j (1/s) and
        dXddot_i / dF_j (M^-1).
    Xddot : ndarray
        The acceleration itself, as `Model.forward_dynamics` gives it, shape (n_x,) or
        (n, n_x).

    Examples
    --------
    `prm_sync.Model.forward_dynamics_derivatives` shows one from a model; a tuple by hand:

    >>> import numpy as np
    >>> from prm_sync.derivatives import ForwardDynamicsDerivatives
    >>> d = ForwardDynamicsDerivatives(np.zeros((3, 3)), -np.eye(3), np.eye(3), np.zeros(3))
    >>> dX, dXdot, dF, Xddot = d                          # or by name: d.dXddot_dXdot
    >>> float(d.dXddot_dXdot[0, 0])
    -1.0
    """

    dXddot_dX: FloatArray
    dXddot_dXdot: FloatArray
    dXddot_dF: FloatArray
    Xddot: FloatArray


class ActuatorForcesDerivatives(NamedTuple):
    """What ``Model.actuator_forces_derivatives`` returns (a tuple).

    Attributes
    ----------
    dtau_dX, dtau_dF : ndarray
        The partial derivatives of the minimum-norm tau_a = J0 (J0^T J0)^-1 F_X, shape
        (n_q, n_x) or (n, n_q, n_x): dtau_i / dX_j at F_X, and dtau_i / dF_j =
        (J0 (J0^T J0)^-1)_ij.
    tau_a : ndarray
        The forces themselves (N; N m for a crank), as `Model.actuator_forces` gives them,
        shape (n_q,) or (n, n_q).

    Examples
    --------
    `prm_sync.Model.forward_dynamics_derivatives` shows one from a model; a tuple by hand:

    >>> import numpy as np
    >>> from prm_sync.derivatives import ActuatorForcesDerivatives
    >>> d = ActuatorForcesDerivatives(np.zeros((4, 3)), np.ones((4, 3)), np.zeros(4))
    >>> d.dtau_dF.shape
    (4, 3)
    """

    dtau_dX: FloatArray
    dtau_dF: FloatArray
    tau_a: FloatArray
