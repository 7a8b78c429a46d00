"""Physically consistent standard parameters closest to a least-squares estimate
(`consistent_parameters`), under the constraints of theta's layout (`Model.theta_blocks`,
`prm_sync.theta_layout`):

- a body of four parameters (principal inertias at the centre of mass): linear constraints
  (`physical_constraints`: mass and inertias positive, triangle inequalities);
- a body of ten: its mass positive and its 4 x 4 pseudo-inertia
  (`prm_sync.theta_layout.pseudo_inertia`) positive semidefinite (Wensing, Kim and Slotine
  2017), a linear matrix inequality (`pseudo_inertia_constraints`);
- an actuator's rotor inertia Ia and viscous and Coulomb friction Fv, Fc, and the passive
  joints' damping Db, Dp non-negative; the actuators' constant forces Fo free.

With linear constraints only (every body principal: the paper's 2RPU-2SPR) the problem is a QP
solved by the dependency-free interior-point solver `prm_sync.qp.solve_qp`
(tests/test_qp.py checks it against clarabel). With a ten-parameter body it is a
semidefinite program, solved by clarabel (its PSD triangle cone), the optional dependency of
``pip install 'prm-sync[identify]'``.

Why clarabel, not a log-Cholesky parametrisation in numpy: the problem is convex (a quadratic
objective, a linear matrix inequality per body), and an interior-point conic solver finds its
global minimum with a certificate, including on the boundary (a friction coefficient at zero,
a pseudo-inertia of rank 3: what an inconsistent least-squares estimate pulls towards), which a
parametrisation (Ia = exp(s), J = L L^T) reaches only in the limit and solves as a non-convex
problem; clarabel is maintained, binary wheels exist for the platforms numpy has, and the
runtime's required dependencies stay numpy, cffi and matplotlib.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import theta_layout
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
        The largest violation of any constraint (<= 0 up to rounding; for a pseudo-inertia,
        its margin less its smallest eigenvalue, kg m^2).
    solver : str, optional
        "qp" (`prm_sync.qp.solve_qp`, linear constraints) or "clarabel" (with ten-parameter
        bodies).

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
    solver: str = "qp"

    def to_dict(self) -> dict[str, Any]:
        """As JSON-ready Python values (part of `Identification.to_dict`).

        Returns
        -------
        dict
            theta (name -> value), beta, distance_std_errors, active_constraints, qp_iterations,
            converged, largest_violation, solver.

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
                "converged": self.converged, "largest_violation": self.violation,
                "solver": self.solver}


#: The non-negative entries of the actuators' and the joints' blocks (the others are free).
_NON_NEGATIVE = tuple(kind for kind, sign in theta_layout.SIGN.items()
                      if sign == 1 and kind not in theta_layout.BODY_KINDS)


def physical_constraints(model: Model, min_mass: float = 1e-6,
                         min_inertia: float = 1e-9) -> tuple[np.ndarray, np.ndarray,
                                                             list[str]]:
    """The linear constraints G theta <= h of physical standard parameters.

    Per block of theta (`Model.theta_blocks`):

    - a principal body (m, Ixx, Iyy, Izz: principal inertias at the centre of mass): m >=
      `min_mass`, each inertia >= `min_inertia`, and the triangle inequalities Ixx <= Iyy +
      Izz, Iyy <= Ixx + Izz, Izz <= Ixx + Iyy (7 rows);
    - a ten-parameter body: m >= `min_mass` (1 row; its pseudo-inertia's linear matrix
      inequality is `pseudo_inertia_constraints`);
    - an actuator (Ia, Fv, Fc, Fo): Ia, Fv, Fc >= 0 (3 rows; the constant force Fo is free);
    - the passive joints' damping (Db, Dp): both >= 0 (2 rows).

    Parameters
    ----------
    model : Model
        The model (its theta layout).
    min_mass : float, optional
        Smallest mass (kg).
    min_inertia : float, optional
        Smallest principal inertia (kg m^2).

    Returns
    -------
    tuple of (ndarray, ndarray, list of str)
        G of shape (rows, n_theta), h of shape (rows,), and a label per row.

    Raises
    ------
    ModelError
        If a principal body's four parameters are not among the model's parameter names.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import physical_constraints
    >>> G, h, labels = physical_constraints(Model())
    >>> G.shape, labels[0]
    ((63, 36), 'm_platform >= 1e-06 kg')
    """
    names = list(model.library.meta.THETA_NAMES)
    kinds = model.theta_kinds
    n = model.n_theta
    rows: list[np.ndarray] = []
    h: list[float] = []
    labels: list[str] = []

    def add(coef: dict[int, float], bound: float, label: str) -> None:
        r = np.zeros(n)
        for k, v in coef.items():
            r[k] = v
        rows.append(r)
        h.append(bound)
        labels.append(label)

    for body, kind, start, size in model.theta_blocks:
        if kind == "principal":
            try:
                cols = [names.index(f"{p}_{body}") for p in ("m", "Ixx", "Iyy", "Izz")]
            except ValueError:
                raise ModelError(f"{model.library.origin}: the parameters of body {body!r} "
                                 "are not all among the model's THETA_NAMES (m_, Ixx_, Iyy_, "
                                 "Izz_)") from None
            add({cols[0]: -1.0}, -min_mass, f"m_{body} >= {min_mass:g} kg")
            for k, ax in ((1, "Ixx"), (2, "Iyy"), (3, "Izz")):
                add({cols[k]: -1.0}, -min_inertia, f"{ax}_{body} >= {min_inertia:g} kg m^2")
            for k, others, ax in ((1, (2, 3), "Ixx"), (2, (1, 3), "Iyy"), (3, (1, 2), "Izz")):
                add({cols[k]: 1.0, cols[others[0]]: -1.0, cols[others[1]]: -1.0}, 0.0,
                    f"{ax}_{body} <= the sum of the other two")
        elif kind == "full":
            add({start: -1.0}, -min_mass, f"{names[start]} >= {min_mass:g} kg")
        else:  # actuator, damping
            for i in range(start, start + size):
                if kinds[i] in _NON_NEGATIVE:
                    add({i: -1.0}, 0.0, f"{names[i]} >= 0")
    return np.array(rows).reshape(-1, n), np.array(h), labels


def pseudo_inertia_constraints(model: Model) -> tuple[tuple[str, int, np.ndarray], ...]:
    """The ten-parameter bodies' linear matrix inequalities: J(pi) = sum_j pi_j E_j positive
    semidefinite, pi = theta[start:start + 10] (`prm_sync.theta_layout.pseudo_inertia`).

    Parameters
    ----------
    model : Model
        The model (its theta layout).

    Returns
    -------
    tuple of (str, int, ndarray of shape (10, 4, 4))
        Per ten-parameter body: its name, the start of its block in theta, and E_j.

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.identification import pseudo_inertia_constraints
    >>> pseudo_inertia_constraints(Model())       # the paper's robot: principal bodies only
    ()
    """
    E = np.stack([theta_layout.pseudo_inertia(np.eye(10)[j]) for j in range(10)])
    return tuple((body, start, E) for body, kind, start, _ in model.theta_blocks if kind == "full")


#: Tolerances of clarabel's stopping criteria (its defaults are 1e-8: the consistent estimate
#: of an exact log is asked to reproduce base parameters to ~1e-9).
CLARABEL_TOLERANCE = 1e-11


def _pseudo_inertia_margin(pi: np.ndarray) -> float:
    """The smallest eigenvalue of a ten-parameter body's pseudo-inertia (kg m^2)."""
    return float(np.linalg.eigvalsh(theta_layout.pseudo_inertia(pi))[0])


def _svec_index(n: int) -> list[tuple[int, int]]:
    """clarabel's PSD triangle order: the upper triangle by columns, (i, j) with i <= j."""
    return [(i, j) for j in range(n) for i in range(j + 1)]


def _solve_conic(H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray,
                 lmis: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, int, bool,
                                                                      int, str]:
    """min 0.5 x^T H x + g^T x, G x <= h, sum_j x_j F_j - F_0 PSD for each (F (n, 4, 4) of
    the x's coefficients, F_0 (4, 4)) in lmis, by clarabel: (x, iterations, converged, active
    constraints, status)."""
    try:  # by name: neither has type information (Any)
        clarabel: Any = importlib.import_module("clarabel")
        sparse: Any = importlib.import_module("scipy.sparse")
    except ImportError:
        raise ModelError("consistent parameters: a model with ten-parameter bodies needs "
                         "clarabel (a conic solver, for the pseudo-inertias' semidefinite "
                         "constraints): pip install 'prm-sync[identify]' (or identify without "
                         "the consistent estimate: identify_log(..., consistent=False))"
                         ) from None
    idx = _svec_index(4)
    w = np.array([1.0 if i == j else np.sqrt(2.0) for i, j in idx])
    blocks_A, blocks_b = [G], [h]
    for F, F0 in lmis:
        # s = svec(sum_j x_j F_j - F_0) = b - A x in the cone: A = -svec(F_j), b = -svec(F_0)
        blocks_A.append(-np.stack([F[:, i, j] for i, j in idx]) * w[:, None])
        blocks_b.append(-np.array([F0[i, j] for i, j in idx]) * w)
    A = np.vstack(blocks_A)
    b = np.concatenate(blocks_b)
    cones = [clarabel.NonnegativeConeT(len(h))] + [clarabel.PSDTriangleConeT(4)] * len(lmis)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = 400
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        setattr(settings, name, CLARABEL_TOLERANCE)
    solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(0.5 * (H + H.T))),
                                    np.asarray(g, float), sparse.csc_matrix(A), b, cones,
                                    settings)
    sol = solver.solve()
    status = str(sol.status)
    x = np.array(sol.x, float)
    z = np.array(sol.z, float)
    # AlmostSolved: clarabel's reduced tolerances (1e-6 of the gap); accepted when its
    # residuals are small, as for a QP whose information matrix spans many decades.
    converged = status == "Solved" or (status == "AlmostSolved" and max(sol.r_prim,
                                                                         sol.r_dual) < 1e-8)
    m = len(h)
    top = max(1.0, float(np.max(np.abs(z), initial=0.0)))
    active = int(np.sum(z[:m] > 1e-9 * top))
    active += sum(int(np.linalg.norm(z[m + 10 * k: m + 10 * (k + 1)]) > 1e-9 * top)
                  for k in range(len(lmis)))
    return x, int(sol.iterations), converged, active, status


def consistent_parameters(model: Model, result: Identification, prior: Any = None, *,
                          prior_weight: float = 1e-9, min_mass: float = 1e-6,
                          min_inertia: float = 1e-9) -> Consistent:
    """The physically consistent standard parameters closest to the least-squares estimate.

    Minimises ``(P theta - beta_LS)^T I (P theta - beta_LS) + prior_weight * lambda_max(I) *
    norm(D (theta - prior))^2`` subject to `physical_constraints` (masses and principal
    inertias positive, triangle inequalities, friction and damping non-negative) and, for a
    ten-parameter body, its pseudo-inertia >= `min_inertia` times the identity
    (`pseudo_inertia_constraints`), I the information matrix of the estimate (inverse
    covariance), D = diag(1 / abs(prior)). The first term reproduces the base estimate as
    closely as the data allow (directions the data determine poorly cost little to move);
    the second, tiny, fixes what the data cannot see (the n_theta - n_base directions with
    P d = 0, and the unexcited ones) at the prior. A QP solved by `prm_sync.qp.solve_qp`, or
    with ten-parameter bodies a semidefinite program solved by clarabel (see the module).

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
        As for `physical_constraints` (kg, kg m^2); `min_inertia` is also the smallest
        eigenvalue of a pseudo-inertia.

    Returns
    -------
    Consistent

    Raises
    ------
    ModelError
        If the solver does not converge, or a model with ten-parameter bodies is identified
        without clarabel installed.

    Notes
    -----
    Works for any robot: the constraints follow the model's theta layout and the sizes come
    from its metadata.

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
    lmis = pseudo_inertia_constraints(model)
    Gs = G * scale[None, :]
    # First the QP of the linear constraints alone (numpy, exact on its active set): when its
    # solution's pseudo-inertias are positive definite too it is the optimum of the whole
    # problem (a relaxation's optimum that is feasible), and clarabel, whose interior point
    # stops some 1e-10 of the objective short (many standard errors of an exact log), is not
    # needed.
    qp = solve_qp(H, g, Gs, h, tol=1e-14)
    if not qp.converged:
        qp = solve_qp(H, g, Gs, h, tol=1e-10)
    x, iterations, converged = qp.x, qp.iterations, qp.converged
    active = int(np.sum(qp.z > 1e-9 * max(1.0, float(np.max(qp.z, initial=0.0)))))
    why = (f"{qp.iterations} iterations, stationarity {qp.stationarity:.3g}, feasibility "
           f"{qp.feasibility:.3g}")
    solver = "qp"
    outside = [k for k, (_, start, _) in enumerate(lmis) if not _pseudo_inertia_margin(
        (x * scale)[start:start + 10]) >= min_inertia]
    if lmis and (outside or not converged):
        n = len(scale)
        F = []
        for _, start, E in lmis:
            Fk = np.zeros((n, 4, 4))
            Fk[start:start + 10] = E * scale[start:start + 10, None, None]
            F.append((Fk, min_inertia * np.eye(4)))
        x, iterations, converged, active, status = _solve_conic(H, g, Gs, h, F)
        why = f"clarabel status {status}, {iterations} iterations"
        solver = "clarabel"
    if not converged:
        raise ModelError(f"consistent parameters: the {'QP' if solver == 'qp' else 'SDP'} "
                         f"did not converge ({why})")
    theta = x * scale
    beta = P @ theta
    d = beta - result.beta
    dist = float(np.sqrt(max(d @ info @ d, 0.0)))
    viol = float(np.max(G @ theta - h, initial=-np.inf))
    for _, start, _ in lmis:
        viol = max(viol, min_inertia - _pseudo_inertia_margin(theta[start:start + 10]))
    out = Consistent(theta=theta, beta=beta, distance=dist, active=active,
                     iterations=iterations, converged=converged,
                     names=tuple(model.library.meta.THETA_NAMES), violation=viol,
                     solver=solver)
    if dist > 3.0:
        result.warnings.append(
            f"the least-squares estimate is not physically consistent: the nearest physical "
            f"parameters are {dist:.3g} standard errors (Mahalanobis) away; prefer the "
            "consistent estimate")
    return out
