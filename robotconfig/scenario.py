"""The simulated scenario: duration, period, the disturbance and the sensors' noise."""

from __future__ import annotations

from dataclasses import dataclass

#: Where the disturbance acts: the task space (tau_d, eq. 30) or the four actuators (tau_a + d).
DISTURBANCE_SPACES = ("task", "joint")


@dataclass(frozen=True)
class Simulation:
    """The simulated scenario (docs/model.md section 8); `prm_sync.simulate`'s defaults.

    Parameters
    ----------
    duration : float
        Length of a run (s).
    period : float
        Control period (s); the plant is integrated by RK4 over each period.
    noise : float
        Disturbance amplitude: tau_d ~ U[-noise, noise] per component (N, N m).
    seed : int
        Seed of the disturbance generator.
    initial_offset : tuple of 3 floats
        X(0) - X_d(0) (m, rad, rad).
    theta_hat_scale : float
        The initial estimate is this times the true parameters.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.simulation.duration, cfg.simulation.period
    (8.0, 0.0001)
    """

    duration: float
    period: float
    noise: float
    seed: int
    initial_offset: tuple[float, float, float]
    theta_hat_scale: float
    # The choices the paper leaves open (optional keys; these defaults are the paper's eq. 30
    # as read in docs/model.md: a task-space disturbance redrawn every period, exact sensors).
    disturbance_space: str = "task"       # "task" (tau_d) or "joint" (tau_a + d)
    disturbance_hold: float = 0.0         # s a draw is held; 0: one period
    sensor_noise_X: tuple[float, ...] = (0.0, 0.0, 0.0)     # std (m, rad), per coordinate
    sensor_noise_Xdot: tuple[float, ...] = (0.0, 0.0, 0.0)  # std (m/s, rad/s)


def hold_periods(hold: float, period: float) -> int:
    """The control periods a disturbance draw is held.

    Parameters
    ----------
    hold : float
        ``simulation.disturbance_hold`` (s); 0: one period.
    period : float
        The control period (s).

    Returns
    -------
    int
        At least 1.

    Examples
    --------
    >>> from prm_sync.config import hold_periods
    >>> hold_periods(0.0, 1e-4), hold_periods(0.01, 1e-4)
    (1, 100)
    """
    return max(1, round(hold / period))


def hold_problem(hold: float, period: float) -> str | None:
    """Why a disturbance hold is not 0 or a whole number of control periods, or None.

    Parameters
    ----------
    hold : float
        ``simulation.disturbance_hold`` (s).
    period : float
        The control period (s).

    Returns
    -------
    str or None
        The problem, for a message; None if the hold is valid.

    Examples
    --------
    >>> from prm_sync.config import hold_problem
    >>> hold_problem(0.01, 1e-4) is None, hold_problem(1.5e-4, 1e-4)[:7]
    (True, 'must be')
    """
    n = hold / period
    if hold != 0 and (n < 1 - 1e-6 or abs(n - round(n)) > 1e-6 * max(1.0, n)):
        return (f"must be 0 (redrawn every period) or a whole number of periods of "
                f"{period} s ({n:.6g} periods)")
    return None
