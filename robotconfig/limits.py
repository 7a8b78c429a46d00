"""The validity limits a configuration gives (checked by the C code on every call)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """Validity limits, checked by the C code on every call (the C ``prm_limits``).

    Parameters
    ----------
    alpha_max : float or None
        abs(alpha) must stay below this (rad, < pi/2); None for a robot of a description
        (its coordinate ranges bound it).
    cond_max : float
        Largest accepted condition estimate of J0^T J0 and of M.
    stroke : tuple of 2 floats
        Accepted limb lengths [min, max] (m).
    fk_tolerance : float
        Forward kinematics stops when its step norm is below this (m).
    fk_residual_max : float
        ... and succeeds only if norm(q(X) - q) is below this (m).
    fk_max_iterations : int
        Largest number of Gauss-Newton steps.
    force_max : float, optional
        A simulation stops when some abs(tau_a) exceeds this (N); inf: no limit.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.limits.alpha_max, cfg.limits.force_max
    (1.4, 100000.0)
    """

    alpha_max: float | None  # None for a robot of a description (its coordinate ranges bound it)
    cond_max: float
    stroke: tuple[float, float]  # actuator stroke: limb length range (m)
    fk_tolerance: float
    fk_residual_max: float
    fk_max_iterations: int
    force_max: float = 1e5  # |tau_a| above this stops a simulation (N); inf: no limit
