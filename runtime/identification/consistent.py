"""Physically consistent standard parameters closest to a least-squares estimate: a QP under
the linear constraints of physical bodies (`consistent_parameters`, `physical_constraints`),
solved by the dependency-free interior-point solver `prm_sync.qp.solve_qp`
(tests/test_qp_reference.py checks it against clarabel).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model import Model, ModelError
from ..qp import solve_qp
from .regression import Identification


@dataclass
class Consistent:
    """Standard parameters that are physical, with beta = P theta (`consistent_parameters`).

    Parameters
    ----------
    theta : ndarray, shape (n_theta,)
        The standard parameters (kg, kg m^2).
    beta : ndarray, shape (n_base,)
        P theta.
    distance : float
        sqrt((beta - beta_LS)^T I (beta - beta_LS)), I the information matrix: in standard
        errors, 0 when the least-squares estimate is itself reproducible by physical parameters.
    active : int
        Constraints at their bound.
    iterations : int
        QP iterations.
    converged : bool
        Whether the QP converged.
    names : tuple of str
        Names of the standard parameters.
    violation : float
        The largest violation of any constraint (<= 0 up to rounding).

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> c = idn.identify_log(model, log).consistent
    >>> c.theta.shape, c.converged, c.violation <= 1e-9
    ((36,), True, True)
    """

    theta: np.ndarray
    beta: np.ndarray
    distance: float
    active: int
    iterations: int
    converged: bool
    names: tuple[str, ...]
    violation: float

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready Python values (part of `Identification.to_dict`).

        Returns
        -------
        dict
            theta (name -> value), beta, distance_std_errors, active_constraints, qp_iterations,
            converged, largest_violation.

        Examples
        --------
        >>> import tempfile
        >>> from prm_sync import Model, simulate
        >>> from prm_sync import identification as idn
        >>> model = Model()
        >>> log = tempfile.mkdtemp() + "/run.npz"
        >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
        >>> sorted(idn.identify_log(model, log).consistent.to_dict())[:3]
        ['active_constraints', 'beta', 'converged']
        """
        return {"theta": {n: float(v) for n, v in zip(self.names, self.theta)},
                "beta": self.beta.tolist(), "distance_std_errors": self.distance,
                "active_constraints": self.active, "qp_iterations": self.iterations,
                "converged": self.converged, "largest_violation": self.violation}


def physical_constraints(model: Model, min_mass: float = 1e-6,
                         min_inertia: float = 1e-9) -> tuple[np.ndarray, np.ndarray,
                                                             list[str]]:
    """The linear constraints G theta <= h of physical standard parameters.

    For every body of the model (`Model.body_names`; its parameters m_BODY, Ixx_BODY,
    Iyy_BODY, Izz_BODY: principal inertias at the centre of mass): m >=
    `min_mass`, each inertia >= `min_inertia`, and the triangle inequalities Ixx <= Iyy + Izz,
    Iyy <= Ixx + Izz, Izz <= Ixx + Iyy.

    Parameters
    ----------
    model : Model
        The model (its bodies).
    min_mass : float, optional
        Smallest mass (kg).
    min_inertia : float, optional
        Smallest principal inertia (kg m^2).

    Returns
    -------
    tuple of (ndarray, ndarray, list of str)
        G of shape (7 n_bodies, n_theta), h of shape (7 n_bodies,), and a label per row.

    Raises
    ------
    ModelError
        If a body's four parameters are not among the model's parameter names.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import physical_constraints
    >>> G, h, labels = physical_constraints(Model())
    >>> G.shape, labels[0]
    ((63, 36), 'm_platform >= 1e-06 kg')
    """
    names = list(model.library.meta.THETA_NAMES)
    n = model.n_theta
    rows, h, labels = [], [], []
    for body in model.body_names:
        try:
            cols = [names.index(f"{p}_{body}") for p in ("m", "Ixx", "Iyy", "Izz")]
        except ValueError:
            raise ModelError(f"{model.library.origin}: the parameters of body {body!r} are "
                             "not all among the model's THETA_NAMES (m_, Ixx_, Iyy_, Izz_)"
                             ) from None

        def row(coef: dict[int, float], cols: list[int] = cols) -> np.ndarray:
            r = np.zeros(n)
            for k, v in coef.items():
                r[cols[k]] = v
            return r

        rows.append(row({0: -1.0}))
        h.append(-min_mass)
        labels.append(f"m_{body} >= {min_mass:g} kg")
        for k, ax in ((1, "Ixx"), (2, "Iyy"), (3, "Izz")):
            rows.append(row({k: -1.0}))
            h.append(-min_inertia)
            labels.append(f"{ax}_{body} >= {min_inertia:g} kg m^2")
        for k, others, ax in ((1, (2, 3), "Ixx"), (2, (1, 3), "Iyy"), (3, (1, 2), "Izz")):
            rows.append(row({k: 1.0, others[0]: -1.0, others[1]: -1.0}))
            h.append(0.0)
            labels.append(f"{ax}_{body} <= the sum of the other two")
    return np.array(rows), np.array(h), labels


def consistent_parameters(model: Model, result: Identification, prior: Any = None, *,
                          prior_weight: float = 1e-9, min_mass: float = 1e-6,
                          min_inertia: float = 1e-9) -> Consistent:
    """The physically consistent standard parameters closest to the least-squares estimate.

    Minimises ``(P theta - beta_LS)^T I (P theta - beta_LS) + prior_weight * lambda_max(I) *
    norm(D (theta - prior))^2`` subject to `physical_constraints` (masses and principal
    inertias positive, triangle inequalities), I the information matrix of the estimate
    (inverse covariance), D = diag(1 / abs(prior)). The first term reproduces the base
    estimate as closely as the data allow (directions the data determine poorly cost little
    to move); the second, tiny, fixes what the data cannot see (the n_theta - n_base
    directions with P d = 0, and the unexcited ones) at the prior. A QP, solved by
    `prm_sync.qp.solve_qp`.

    Parameters
    ----------
    model : Model
        The model.
    result : Identification
        The least-squares estimate; a warning is added to it when the nearest physical
        parameters are far from it.
    prior : array_like, shape (n_theta,), optional
        The parameters the unseen directions are fixed at (default: the configured ones).
    prior_weight : float, optional
        Weight of the prior term, relative to the largest eigenvalue of I.
    min_mass, min_inertia : float, optional
        As for `physical_constraints` (kg, kg m^2).

    Returns
    -------
    Consistent

    Raises
    ------
    ModelError
        If the QP does not converge.

    Notes
    -----
    Works for any robot: the constraints are per body of the model (`physical_constraints`)
    and the sizes come from its metadata.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import Model, simulate
    >>> from prm_sync import identification as idn
    >>> model = Model()
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(model, duration=0.5).save(log)          # the simulator's exact log
    >>> result = idn.identify_log(model, log, consistent=False)
    >>> c = idn.consistent_parameters(model, result)
    >>> bool(c.distance < 1.0), bool((c.theta[0::4] > 0).all())      # masses positive
    (True, True)
    """
    P = model.base_map.P
    theta0 = model.theta if prior is None else np.asarray(prior, float)
    scale = np.where(np.abs(theta0) > 0, np.abs(theta0), 1.0)
    info = result.information
    # Scaled variables x = theta / scale; objective normalised by the largest eigenvalue.
    Ps = P * scale[None, :]
    Hd = Ps.T @ info @ Ps
    lam = float(np.linalg.eigvalsh(Hd)[-1]) or 1.0
    H = 2 * (Hd / lam + prior_weight * np.eye(len(scale)))
    g = -2 * (Ps.T @ info @ result.beta / lam + prior_weight * theta0 / scale)
    G, h, _ = physical_constraints(model, min_mass, min_inertia)
    # The objective is ill-conditioned (the information matrix spans many decades): ask for
    # a tight tolerance, and accept a looser one only if that is all the solver reaches.
    qp = solve_qp(H, g, G * scale[None, :], h, tol=1e-14)
    if not qp.converged:
        qp = solve_qp(H, g, G * scale[None, :], h, tol=1e-10)
    theta = qp.x * scale
    beta = P @ theta
    d = beta - result.beta
    dist = float(np.sqrt(max(d @ info @ d, 0.0)))
    viol = float(np.max(G @ theta - h))
    if not qp.converged:
        raise ModelError("consistent parameters: the QP did not converge "
                         f"({qp.iterations} iterations, stationarity {qp.stationarity:.3g}, "
                         f"feasibility {qp.feasibility:.3g})")
    active = int(np.sum(qp.z > 1e-9 * max(1.0, float(np.max(qp.z)))))
    out = Consistent(theta=theta, beta=beta, distance=dist, active=active,
                     iterations=qp.iterations, converged=qp.converged,
                     names=tuple(model.library.meta.THETA_NAMES), violation=viol)
    if dist > 3.0:
        result.warnings.append(
            f"the least-squares estimate is not physically consistent: the nearest physical "
            f"parameters are {dist:.3g} standard errors (Mahalanobis) away; prefer the "
            "consistent estimate")
    return out
