"""A small dense convex QP solver in numpy (primal-dual interior point, Mehrotra).

    minimise   0.5 x^T H x + g^T x   subject to   G x <= h

H symmetric positive semi-definite, (H, G) such that the problem is bounded. Meant for the
physically consistent identification (36 variables, 63 inequalities), where it converges in
15-30 iterations to a KKT residual near rounding. No dependency beyond numpy, so that the
runtime keeps numpy, cffi and matplotlib as its only requirements.

Method: Mehrotra's predictor-corrector on the perturbed KKT conditions ::

    H x + g + G^T z = 0,   G x + s = h,   s, z >= 0,   s_i z_i = mu,

eliminating s and z to a dense (n x n) system H + G^T diag(z/s) G, solved by Cholesky
(with a tiny diagonal shift if H is only semi-definite).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class QPResult:
    """The solution of `solve_qp`.

    Parameters
    ----------
    x : ndarray, shape (n,)
        The minimiser.
    z : ndarray, shape (m,)
        The multipliers of G x <= h, >= 0 (z_i > 0: constraint i is active).
    iterations : int
        Interior-point iterations.
    converged : bool
        Whether the tolerance was reached.
    stationarity, feasibility, gap : float
        The final residuals of stationarity, primal feasibility and complementarity (scaled
        by the problem's size).
    objective : float
        0.5 x^T H x + g^T x.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.qp import solve_qp
    >>> # minimise (x0 - 1)^2 + (x1 - 2)^2 subject to x0 + x1 <= 1
    >>> r = solve_qp(2 * np.eye(2), [-2.0, -4.0], [[1.0, 1.0]], [1.0])
    >>> r.converged, r.x.round(6) + 0.0, r.z.round(6)
    (True, array([0., 1.]), array([2.]))
    """

    x: np.ndarray
    z: np.ndarray
    iterations: int
    converged: bool
    stationarity: float
    feasibility: float
    gap: float
    objective: float


def _solve_spd(K: np.ndarray, r: np.ndarray) -> np.ndarray:
    """K^-1 r for symmetric positive (semi-)definite K: Cholesky, shifted if it fails."""
    shift = 0.0
    scale = max(float(np.max(np.abs(np.diag(K)))), 1e-300)
    for _ in range(12):
        try:
            L = np.linalg.cholesky(K + shift * np.eye(K.shape[0]))
            return np.linalg.solve(L.T, np.linalg.solve(L, r))
        except np.linalg.LinAlgError:
            shift = scale * 1e-14 if shift == 0.0 else shift * 100
    x: np.ndarray = np.linalg.lstsq(K, r, rcond=None)[0]
    return x


def _direction(G: np.ndarray, K: np.ndarray, r_d: np.ndarray, r_p: np.ndarray, s: np.ndarray,
               z: np.ndarray, r_c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newton step of H dx + G^T dz = -r_d, G dx + ds = -r_p, Z ds + S dz = -r_c, with
    K = H + G^T diag(z / s) G."""
    rhs = -r_d - G.T @ ((z * r_p - r_c) / s)
    dx = _solve_spd(K, rhs)
    ds = -r_p - G @ dx
    dz = -(r_c + z * ds) / s
    return dx, ds, dz


def _step_length(v: np.ndarray, dv: np.ndarray) -> float:
    """The largest a in (0, 1] with v + a dv >= 0."""
    neg = dv < 0
    return float(min(1.0, np.min(-v[neg] / dv[neg]))) if np.any(neg) else 1.0


def _polish(H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray, x: np.ndarray,
            s: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact solution on the active set that the interior point found (z_i > s_i):
    the equality-constrained KKT system, kept only if it is feasible, its multipliers are
    non-negative and it does not raise the objective; else the interior-point solution."""
    active = np.flatnonzero(z > s)
    n, k = x.size, active.size
    Ga = G[active]
    K = np.block([[H, Ga.T], [Ga, np.zeros((k, k))]])
    try:
        sol = np.linalg.lstsq(K, np.concatenate([-g, h[active]]), rcond=1e-14)[0]
    except np.linalg.LinAlgError:  # pragma: no cover - lstsq on finite data does not fail
        return x, z
    xp, za = sol[:n], sol[n:]
    scale = 1.0 + np.abs(h).max()
    obj: Callable[[np.ndarray], float] = lambda v: 0.5 * v @ H @ v + g @ v  # noqa: E731
    za_floor = -1e-12 * (1 + np.abs(za).max(initial=0.0))
    if (np.all(G @ xp - h <= 1e-12 * scale) and np.all(za >= za_floor)
            and obj(xp) <= obj(x) + 1e-12 * (1 + abs(obj(x)))):
        zp = np.zeros_like(z)
        zp[active] = np.maximum(za, 0.0)
        return xp, zp
    return x, z


def solve_qp(H: np.ndarray, g: np.ndarray, G: np.ndarray, h: np.ndarray, *,
             tol: float = 1e-10, max_iter: int = 200) -> QPResult:
    """Minimise 0.5 x^T H x + g^T x subject to G x <= h (see the module docstring).

    Parameters
    ----------
    H : array_like, shape (n, n)
        Symmetric positive semi-definite.
    g : array_like, shape (n,)
    G : array_like, shape (m, n)
    h : array_like, shape (m,)
    tol : float, optional
        Tolerance of the scaled residuals.
    max_iter : int, optional
        Most iterations.

    Returns
    -------
    QPResult
        A problem whose constraints cannot be met (or that is unbounded) ends with
        ``converged = False``.

    Raises
    ------
    ValueError
        For inconsistent shapes or non-finite data.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.qp import solve_qp
    >>> # minimise (x0 - 1)^2 + (x1 - 2)^2 subject to x0 + x1 <= 1
    >>> r = solve_qp(2 * np.eye(2), [-2.0, -4.0], [[1.0, 1.0]], [1.0])
    >>> r.x.round(6) + 0.0, r.iterations < 50
    (array([0., 1.]), True)
    """
    H = np.asarray(H, float)
    g = np.asarray(g, float).ravel()
    G = np.asarray(G, float)
    h = np.asarray(h, float).ravel()
    n, m = g.size, h.size
    if H.shape != (n, n) or G.shape != (m, n):
        raise ValueError(f"solve_qp: H {H.shape}, g {g.shape}, G {G.shape}, h {h.shape} do "
                         "not fit together")
    for name, arr in (("H", H), ("g", g), ("G", G), ("h", h)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"solve_qp: {name} is not finite")
    H = 0.5 * (H + H.T)
    # Start: x from the unconstrained problem (regularised), s and z positive.
    x = _solve_spd(H + 1e-8 * max(1.0, np.abs(H).max()) * np.eye(n), -g)
    s = np.maximum(h - G @ x, 1.0)
    z = np.ones(m)
    norm_g = 1.0 + np.linalg.norm(g, np.inf)
    norm_h = 1.0 + np.linalg.norm(h, np.inf)
    converged = False
    it = 0
    r_d = r_p = np.zeros(1)
    mu = float(s @ z) / max(m, 1)
    while it < max_iter:
        it += 1
        r_d = H @ x + g + G.T @ z  # stationarity
        r_p = G @ x + s - h  # primal feasibility
        mu = float(s @ z) / max(m, 1)
        if (np.linalg.norm(r_d, np.inf) <= tol * norm_g
                and np.linalg.norm(r_p, np.inf) <= tol * norm_h and mu <= tol * 1e-2):
            converged = True
            break
        w = z / s
        K = H + G.T @ (w[:, None] * G)

        # Predictor (affine scaling), then Mehrotra's centring and corrector.
        dx, ds, dz = _direction(G, K, r_d, r_p, s, z, s * z)
        a = min(_step_length(s, ds), _step_length(z, dz))
        mu_aff = float((s + a * ds) @ (z + a * dz)) / max(m, 1)
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        dx, ds, dz = _direction(G, K, r_d, r_p, s, z, s * z + ds * dz - sigma * mu)
        a = 0.99 * min(_step_length(s, ds), _step_length(z, dz))
        x, s, z = x + a * dx, s + a * ds, z + a * dz
        s = np.maximum(s, 1e-300)
        z = np.maximum(z, 1e-300)
    if converged:
        x, z = _polish(H, g, G, h, x, s, z)
        r_d = H @ x + g + G.T @ z
        r_p = np.maximum(G @ x - h, 0.0)
        mu = float(np.abs(z * (h - G @ x)).max(initial=0.0))
    return QPResult(x=x, z=z, iterations=it, converged=converged,
                    stationarity=float(np.linalg.norm(r_d, np.inf) / norm_g),
                    feasibility=float(np.linalg.norm(r_p, np.inf) / norm_h), gap=mu,
                    objective=float(0.5 * x @ H @ x + g @ x))
