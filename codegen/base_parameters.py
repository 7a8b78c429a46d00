"""Base inertial parameters: the identifiable combinations of the 36 standard parameters.

Y (3x36) has zero columns and linearly dependent ones, so only rank(Y_stack) = 18
combinations are identifiable. A QR factorisation with column pivoting of Y stacked over
random states splits the columns into independent ones (kept in Y_b) and dependent ones,
Y_dep = Y_ind K; then Y Theta = Y_b beta with

    beta = Theta_ind + K Theta_dep     (the regrouping map, beta = P Theta)

Y_b is the symbolic Y restricted to the independent columns, so Y_b is exact; K is numeric,
rounded to 12 significant digits so that the generated C does not depend on the BLAS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from prm_sync.config import THETA_NAMES

if TYPE_CHECKING:
    from .symbolic import SymbolicModel

RANK_TOL = 1e-9  # relative to the largest diagonal entry of R
ZERO_TOL = 1e-12  # a column whose largest entry is below this times Y's largest is zero
SIGNIFICANT_DIGITS = 12
NOISE_TOL = 1e-9  # a regrouping coefficient whose share of its column is below this is zero


@dataclass(frozen=True)
class BaseParameters:
    """The base (identifiable) parameters of a regressor: which columns, and beta = P theta.

    Parameters
    ----------
    independent : tuple of int
        The standard-parameter index (column of Y) that defines each base parameter.
    dependent : tuple of int
        Non-zero columns regrouped into the base parameters.
    zero : tuple of int
        Columns of Y that are identically zero.
    P : ndarray, shape (n_base, n_theta)
        The map beta = P theta (n_theta = 36 for the 2RPU-2SPR).
    theta_names : tuple of str or None, optional
        Names of the standard parameters; None: the 2RPU-2SPR's `THETA_NAMES`.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import base_parameters
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("regressor",))
    >>> base = base_parameters.compute(model["regressor"])
    >>> base.n_base, len(base.zero), base.names()[7]
    (18, 8, 'Iyy_upper_1 + Iyy_lower_1')
    """

    independent: tuple[int, ...]  # standard-parameter index of each base parameter
    dependent: tuple[int, ...]  # columns regrouped into the base parameters (non-zero ones)
    zero: tuple[int, ...]  # columns of Y that are identically zero
    P: np.ndarray  # (n_base, n_theta): beta = P theta
    theta_names: tuple[str, ...] | None = None  # None: the 2RPU-2SPR's THETA_NAMES

    @property
    def n_base(self) -> int:
        """Number of base parameters."""
        return len(self.independent)

    def names(self) -> list[str]:
        """Readable definitions, e.g. 'm_upper_1 + 0.0529*Ixx_lower_1'.

        Returns
        -------
        list of str
            One per base parameter, in the names of `theta_names` (the 2RPU-2SPR's
            `THETA_NAMES` when None).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen.base_parameters import BaseParameters
        >>> P = np.zeros((1, 36)); P[0, 0] = 1.0; P[0, 4] = 1.0
        >>> BaseParameters((0,), (4,), (), P).names()
        ['m_platform + m_lower_1']
        """
        names = self.theta_names or THETA_NAMES
        out = []
        for i, col in enumerate(self.independent):
            terms = [names[col]]
            for j in range(self.P.shape[1]):
                c = self.P[i, j]
                if j != col and c != 0.0:
                    coef = "" if abs(c) == 1.0 else f"{abs(c):.6g}*"
                    terms.append(f"{'-' if c < 0 else '+'} {coef}{names[j]}")
            out.append(" ".join(terms))
        return out


def _round(x: np.ndarray, digits: int = SIGNIFICANT_DIGITS) -> np.ndarray:
    out = np.zeros_like(x)
    nz = np.abs(x) > 1e-13 * max(1.0, np.max(np.abs(x)))
    mag = 10.0 ** (digits - 1 - np.floor(np.log10(np.abs(x[nz]))))
    out[nz] = np.round(x[nz] * mag) / mag
    return out


def pivoted_qr(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Householder QR with column pivoting (Businger-Golub): A[:, perm] = Q R.

    Parameters
    ----------
    A : ndarray, shape (m, n)
        The matrix.

    Returns
    -------
    tuple of (ndarray, ndarray, list of int)
        Q (m, m) orthogonal, R (m, n) upper triangular with non-increasing diagonal
        magnitudes, and the column permutation.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.codegen.base_parameters import pivoted_qr
    >>> A = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    >>> Q, R, perm = pivoted_qr(A)
    >>> bool(np.allclose(Q @ R, A[:, perm])), perm
    (True, [1, 0])
    """
    A = np.array(A, dtype=float)
    m, n = A.shape
    perm = list(range(n))
    R = A.copy()
    Q = np.eye(m)
    norms = np.sum(R**2, axis=0)
    for k in range(min(m, n)):
        j = k + int(np.argmax(norms[k:]))
        if j != k:
            R[:, [k, j]] = R[:, [j, k]]
            norms[[k, j]] = norms[[j, k]]
            perm[k], perm[j] = perm[j], perm[k]
        x = R[k:, k]
        alpha = -np.copysign(np.linalg.norm(x), x[0]) if x[0] != 0 else -np.linalg.norm(x)
        v = x.copy()
        v[0] -= alpha
        vn = np.linalg.norm(v)
        if vn > 0:
            v /= vn
            R[k:, :] -= 2.0 * np.outer(v, v @ R[k:, :])
            Q[:, k:] -= 2.0 * np.outer(Q[:, k:] @ v, v)
        norms[k + 1:] = np.sum(R[k + 1:, k + 1:] ** 2, axis=0)
    return Q, R, perm


def stacked_regressor(regressor: ca.Function, n_states: int, seed: int,
                      sample: Callable[[np.random.Generator, int], ArrayLike] | None = None
                      ) -> np.ndarray:
    """The regressor evaluated at random workspace states and velocities, stacked.

    Parameters
    ----------
    regressor : casadi.Function
        Y(X, Xdot, Xdot_r, Xddot_r), n_x x n_theta.
    n_states : int
        Random states.
    seed : int
        Seed of the states.
    sample : callable, optional
        ``sample(rng, n)`` returns n poses, shape (n, n_x); None: the 2RPU-2SPR's workspace
        (x in [0.65, 0.85] m, alpha and beta in [-0.25, 0.25] rad).

    Returns
    -------
    ndarray, shape (n_x n_states, n_theta)

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.base_parameters import stacked_regressor
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("regressor",))
    >>> stacked_regressor(model["regressor"], 10, 0).shape
    (30, 36)
    """
    rng = np.random.default_rng(seed)
    if sample is None:
        X = np.column_stack([rng.uniform(0.65, 0.85, n_states),
                             rng.uniform(-0.25, 0.25, n_states),
                             rng.uniform(-0.25, 0.25, n_states)])
    else:
        X = np.asarray(sample(rng, n_states), dtype=float)
    n_x = X.shape[1]
    args = [X.T] + [rng.normal(size=(n_x, n_states)) for _ in range(3)]
    Y = np.array(regressor.map(n_states)(*args))  # n_x x (n_cols n_states), block per state
    w = Y.shape[1] // n_states
    return np.vstack([Y[:, w * k: w * (k + 1)] for k in range(n_states)])


def compute(regressor: ca.Function, n_states: int = 60, seed: int = 20200, *,
            sample: Callable[[np.random.Generator, int], ArrayLike] | None = None,
            theta_names: tuple[str, ...] | None = None) -> BaseParameters:
    """The base parameters of a regressor, by QR with column pivoting on Y stacked at states.

    Parameters
    ----------
    regressor : casadi.Function
        Y(X, Xdot, Xdot_r, Xddot_r).
    n_states : int, optional
        Random states stacked.
    seed : int, optional
        Seed of the states (fixed, so a generation is reproducible).
    sample : callable, optional
        ``sample(rng, n)`` returns n workspace poses, shape (n, n_x), for a model other than
        the 2RPU-2SPR (`prm_sync.codegen.pipeline`); None: the 2RPU-2SPR's workspace.
    theta_names : tuple of str, optional
        Names of the standard parameters (columns of Y); None: the 2RPU-2SPR's.

    Returns
    -------
    BaseParameters

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import base_parameters
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("regressor",))
    >>> base_parameters.compute(model["regressor"]).P.shape
    (18, 36)
    """
    Y = stacked_regressor(regressor, n_states, seed, sample)
    n_theta = Y.shape[1]
    scale = np.max(np.abs(Y), axis=0)
    # A column is zero if it is exactly zero (the 2RPU-2SPR's, structurally) or rounding noise:
    # a body that turns about one axis only has Iyy, Izz columns of ~1e-17 when its frame has
    # no exact zeros (a revolute axis at 120 degrees).
    zero = [j for j in range(n_theta) if scale[j] <= ZERO_TOL * np.max(scale)]
    # Pivot on column-normalised Y so the units of the parameters do not decide the choice.
    nonzero = [j for j in range(n_theta) if j not in zero]
    _, R, perm = pivoted_qr(Y[:, nonzero] / scale[nonzero])
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > RANK_TOL * diag[0]))
    independent = sorted(nonzero[p] for p in perm[:rank])
    dependent = sorted(nonzero[p] for p in perm[rank:])
    # Y_dep = Y_ind K by least squares on the stacked data (exact up to rounding).
    K = np.linalg.lstsq(Y[:, independent], Y[:, dependent], rcond=None)[0]
    # A coefficient that is rounding noise in the normalised columns (their units differ by
    # 1e5 with a transmission's k^2) is zero: Y_dep's share of it is below NOISE_TOL.
    K[np.abs(K) * scale[independent][:, None] < NOISE_TOL * scale[dependent][None, :]] = 0.0
    P = np.zeros((rank, n_theta))
    P[np.arange(rank), independent] = 1.0
    if dependent:
        P[:, dependent] = _round(K)
    return BaseParameters(tuple(independent), tuple(dependent), tuple(zero), P,
                          tuple(theta_names) if theta_names is not None else None)


def add_functions(model: SymbolicModel, base: BaseParameters) -> None:
    """Add the Functions base_regressor (Y_b, 3 x n_base) and base_parameters to a model.

    Parameters
    ----------
    model : SymbolicModel
        The model (`prm_sync.codegen.pipeline.build`); changed in place.
    base : BaseParameters
        Its base parameters (`compute`).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import base_parameters
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()), only=("regressor",))
    >>> base_parameters.add_functions(model, base_parameters.compute(model["regressor"]))
    >>> model["base_regressor"].size_out(0)
    (3, 18)
    """
    Y_f = model["regressor"]
    ins = Y_f.sx_in()
    Y = Y_f(*ins)
    Y_b = Y[:, list(base.independent)]
    opts = {"cse": True}
    model.functions["base_regressor"] = ca.Function(
        "base_regressor", ins, [Y_b], Y_f.name_in(), ["Y_b"], opts)
    beta = ca.DM(base.P) @ model.theta
    model.functions["base_parameters"] = ca.Function(
        "base_parameters", [model.theta], [beta], ["theta"], ["beta"], opts)


def to_json(base: BaseParameters) -> dict[str, Any]:
    """What the runtime needs to know about the base parameters (it does not import casadi).

    Parameters
    ----------
    base : BaseParameters

    Returns
    -------
    dict
        n_base, independent, dependent, zero, names and P (as lists).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.codegen.base_parameters import BaseParameters, to_json
    >>> P = np.zeros((1, 36)); P[0, 0] = 1.0
    >>> to_json(BaseParameters((0,), (), (), P))["names"]
    ['m_platform']
    """
    return {"n_base": base.n_base, "independent": list(base.independent),
            "dependent": list(base.dependent), "zero": list(base.zero),
            "names": base.names(), "P": base.P.tolist()}
