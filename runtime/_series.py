"""The logged series of a `SimulationResult` as typed attributes, and its short repr.

`SimulationResult` keeps its series in one dict (``result.series``), so that a new series needs
no new field; this base class gives each series of ``series_widths`` a typed, documented
property (``r.t``, ``r.e``, ...), which editors complete and type checkers see as a float64
array. A series without a property here is still reachable as an attribute (through
``SimulationResult.__getattr__``) and listed by ``dir()``; tests/test_typing.py checks that
every series of ``series_widths`` has one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import status_name

#: A float64 array (a series is one per result, n samples long).
Series = NDArray[np.float64]


class SeriesAccess:
    """Typed access to the logged series; the base class of `SimulationResult`.

    Every series has one row per logged sample (n = ``len(r.t)``), logged every
    ``settings["log_every"]`` control periods, all finite.
    """

    # Declared by SimulationResult (a dataclass); annotated here for the type checker.
    variant: str
    period: float
    noise: float
    seed: int
    status: int
    parameters: str
    series: dict[str, np.ndarray]

    def _get(self, name: str) -> Series:
        return self.series[name]

    @property
    def t(self) -> Series:
        """Time of each sample (s), shape (n,)."""
        return self._get("t")

    @property
    def X(self) -> Series:
        """Pose [z, alpha, beta] of the plant (m, rad, rad), shape (n, n_x)."""
        return self._get("X")

    @property
    def Xdot(self) -> Series:
        """Task velocity of the plant (m/s, rad/s, rad/s), shape (n, n_x)."""
        return self._get("Xdot")

    @property
    def X_d(self) -> Series:
        """Desired pose X_d(t) (m, rad, rad), shape (n, n_x)."""
        return self._get("X_d")

    @property
    def e(self) -> Series:
        """Tracking error e = X_d - X (m, rad, rad), shape (n, n_x)."""
        return self._get("e")

    @property
    def eps(self) -> Series:
        """Synchronization error eps = H e (m and rad mixed, see docs/model.md 6), (n, n_x)."""
        return self._get("eps")

    @property
    def e_star(self) -> Series:
        """Cross-coupling error e* = e + P eps + Q int(eps), shape (n, n_x)."""
        return self._get("e_star")

    @property
    def S(self) -> Series:
        """Sliding variable S = Xdot_r - Xdot (m/s, rad/s, rad/s), shape (n, n_x)."""
        return self._get("S")

    @property
    def u(self) -> Series:
        """Task-space control u (N, N m, N m), shape (n, n_x)."""
        return self._get("u")

    @property
    def q(self) -> Series:
        """Limb lengths q(X) of the plant (m), shape (n, n_q)."""
        return self._get("q")

    @property
    def q_d(self) -> Series:
        """Desired actuated coordinates q(X_d) (m; rad for a crank), shape (n, n_q)."""
        return self._get("q_d")

    @property
    def tau_a(self) -> Series:
        """Actuator forces applied (N; torques in N m for a rotary actuator), shape (n, n_q)."""
        return self._get("tau_a")

    @property
    def tau_a_d(self) -> Series:
        """Actuator forces the true model needs along X_d (N; N m for a rotary actuator), shape
        (n, n_q)."""
        return self._get("tau_a_d")

    @property
    def theta_hat(self) -> Series:
        """Parameter estimates, shape (n, n_theta), of the 36 standard parameters; with
        ``parameters == 'base'``, the base parameters in the first n_base columns."""
        return self._get("theta_hat")

    @property
    def Xddot(self) -> Series:
        """Task acceleration of the plant at each sample (m/s^2, rad/s^2, rad/s^2), shape
        (n, n_x); M Xddot + C Xdot + N = F_X holds exactly there. Results saved before it
        was logged do not have it."""
        return self._get("Xddot")

    @property
    def F_X(self) -> Series:
        """Task-space force the plant received, F_X = J0^T tau_a - tau_d (N, N m, N m), shape
        (n, n_x). Results saved before it was logged do not have it."""
        return self._get("F_X")

    @property
    def tau_d(self) -> Series:
        """Task-space disturbance (N, N m, N m), shape (n, n_x); with
        ``disturbance_space="joint"`` the task-space image of the actuator disturbance.
        Results saved before it was logged do not have it."""
        return self._get("tau_d")

    def __repr__(self) -> str:
        t = self.series.get("t", np.empty(0))
        span = f", t=[{t[0]:.6g}, {t[-1]:.6g}] s" if len(t) else ""
        return (f"{type(self).__name__}(variant={self.variant!r}, noise={self.noise:g}, "
                f"seed={self.seed}, period={self.period:g}, status={status_name(self.status)}, "
                f"samples={len(t)}{span}, parameters={self.parameters!r}, "
                f"series=[{', '.join(self.series)}])")
