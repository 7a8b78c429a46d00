"""The validity limits a configuration gives (checked by the C code on every call)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from .errors import ConfigError

#: The default actuator force limit (N), of every actuator.
FORCE_MAX_DEFAULT = 1e5


@dataclass(frozen=True)
class Limits:
    """Validity limits, checked by the C code on every call (the C ``prm_limits``).

    The strokes and force limits are per actuator (one entry per limb, in the limbs' order);
    `stroke` and `force_max` give the shared value where every actuator has the same.

    Parameters
    ----------
    alpha_max : float or None
        abs(alpha) must stay below this (rad, < pi/2); None for a robot of a description
        (its coordinate ranges bound it).
    cond_max : float
        Largest accepted condition estimate of J0^T J0 and of M.
    strokes : tuple of (float, float) pairs
        Accepted length [min, max] of each limb (m): the C ``stroke_min[i]``,
        ``stroke_max[i]``.
    fk_tolerance : float
        Forward kinematics stops when its step norm is below this (m).
    fk_residual_max : float
        ... and succeeds only if norm(q(X) - q) is below this (m).
    fk_max_iterations : int
        Largest number of Gauss-Newton steps.
    force_limits : tuple of float
        A simulation stops when some abs(tau_a[i]) exceeds force_limits[i] (N); inf: no
        limit. One per actuator, as ``strokes``.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.limits.alpha_max, cfg.limits.force_max, cfg.limits.strokes[0]
    (1.4, 100000.0, (0.5, 1.1))
    """

    alpha_max: float | None  # None for a robot of a description (its coordinate ranges bound it)
    cond_max: float
    strokes: tuple[tuple[float, float], ...]  # per actuator: limb length range (m)
    fk_tolerance: float
    fk_residual_max: float
    fk_max_iterations: int
    force_limits: tuple[float, ...]  # per actuator: |tau_a[i]| above it stops a simulation

    def __post_init__(self) -> None:
        if len(self.force_limits) != len(self.strokes):  # a programming error, not input
            raise ConfigError(f"limits: {len(self.strokes)} strokes but "
                              f"{len(self.force_limits)} force limits (one per actuator)")

    @property
    def stroke(self) -> tuple[float, float]:
        """The stroke [min, max] (m) every actuator shares.

        Returns
        -------
        tuple of 2 floats

        Raises
        ------
        ConfigError
            If the actuators have different strokes (use `strokes`).

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().limits.stroke
        (0.5, 1.1)
        """
        if len(set(self.strokes)) != 1:
            raise ConfigError(f"limits.stroke: the actuators have different strokes "
                              f"{list(self.strokes)}: use limits.strokes (one per actuator)")
        return self.strokes[0]

    @property
    def force_max(self) -> float:
        """The force limit (N) every actuator shares.

        Returns
        -------
        float

        Raises
        ------
        ConfigError
            If the actuators have different force limits (use `force_limits`).

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().limits.force_max
        100000.0
        """
        if len(set(self.force_limits)) != 1:
            raise ConfigError(f"limits.force_max: the actuators have different force limits "
                              f"{list(self.force_limits)}: use limits.force_limits")
        return self.force_limits[0]

    def stroke_problem(self, q: Iterable[float], names: Sequence[str] | None = None,
                       digits: int = 10) -> str:
        """The limbs whose length lies outside their own stroke, in words (for messages).

        Parameters
        ----------
        q : iterable of float
            One length per actuator (m).
        names : sequence of str, optional
            The limbs' names (default 1, 2, ...), named where the strokes differ.
        digits : int, optional
            Significant digits of the lengths.

        Returns
        -------
        str
            Empty if every length is inside its stroke.

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().limits.stroke_problem([0.7, 1.2, 0.7, 0.7])
        'limb lengths outside the stroke [0.5, 1.1] m: d_2 = 1.2 m'
        """
        values = [float(v) for v in q]
        out = [i for i, (d, (lo, hi)) in enumerate(zip(values, self.strokes))
               if not lo <= d <= hi]
        if not out:
            return ""
        if len(set(self.strokes)) == 1:
            lo, hi = self.strokes[0]
            return (f"limb lengths outside the stroke [{lo}, {hi}] m: "
                    + ", ".join(f"d_{i + 1} = {values[i]:.{digits}g} m" for i in out))
        return "limb lengths outside their strokes: " + ", ".join(
            f"d_{i + 1} = {values[i]:.{digits}g} m (limb {_name(names, i)}: stroke "
            f"[{self.strokes[i][0]}, {self.strokes[i][1]}] m)" for i in out)

    def force_problem(self, tau_a: Iterable[float], names: Sequence[str] | None = None) -> str:
        """The actuators whose force exceeds their own limit, in words (for messages).

        Parameters
        ----------
        tau_a : iterable of float
            One force per actuator (N).
        names : sequence of str, optional
            The limbs' names (default 1, 2, ...), named where the limits differ.

        Returns
        -------
        str
            Empty if every force is within its limit.

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().limits.force_problem([-1.2e5, 0.0, 10.0, 0.0])
        'tau_1 = -120000 N beyond force_max = 100000 N'
        """
        values = [float(v) for v in tau_a]
        out = [i for i, (v, fmax) in enumerate(zip(values, self.force_limits))
               if not abs(v) <= fmax]
        if not out:
            return ""
        if len(set(self.force_limits)) == 1:
            return (", ".join(f"tau_{i + 1} = {values[i]:.6g} N" for i in out)
                    + f" beyond force_max = {self.force_limits[0]:g} N")
        return ", ".join(f"tau_{i + 1} = {values[i]:.6g} N beyond limb {_name(names, i)}'s "
                         f"force_max = {self.force_limits[i]:g} N" for i in out)


def _name(names: Sequence[str] | None, i: int) -> str:
    return names[i] if names is not None and i < len(names) else str(i + 1)
