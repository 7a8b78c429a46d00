"""The validity limits a configuration gives (checked by the C code on every call)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from prm_sync import units as _units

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
        Accepted [min, max] of each actuated coordinate (a limb length in m, or a crank
        angle in rad: `units`): the C ``stroke_min[i]``, ``stroke_max[i]``.
    fk_tolerance : float
        Forward kinematics stops when its step norm is below this (m).
    fk_residual_max : float
        ... and succeeds only if norm(q(X) - q) is below this (the unit of q).
    fk_max_iterations : int
        Largest number of Gauss-Newton steps.
    force_limits : tuple of float
        A simulation stops when some abs(tau_a[i]) exceeds force_limits[i] (N, or N m for a
        rotary actuator); inf: no limit. One per actuator, as ``strokes``.
    units : tuple of str, optional
        Each actuated coordinate's unit, "m" or "rad" (`prm_sync.units`); empty: all "m".
    singularity_min : float, optional
        The smallest accepted singularity measure (the C ``prm_singularity``'s Type II and
        modelled constraint measures, docs/design.md): below it prm_actuator_forces returns
        PRM_ERR_ILL_CONDITIONED; 0 (the default): no bound.

    Examples
    --------
    >>> from prm_sync import config
    >>> cfg = config.load()
    >>> cfg.limits.alpha_max, cfg.limits.force_max, cfg.limits.strokes[0]
    (1.4, 100000.0, (0.5, 1.1))
    """

    alpha_max: float | None  # None for a robot of a description (its coordinate ranges bound it)
    cond_max: float
    strokes: tuple[tuple[float, float], ...]  # per actuator: q's range (m or rad: units)
    fk_tolerance: float
    fk_residual_max: float
    fk_max_iterations: int
    force_limits: tuple[float, ...]  # per actuator: |tau_a[i]| above it stops a simulation
    units: tuple[str, ...] = ()  # per actuator: "m" or "rad"; empty: all "m"
    singularity_min: float = 0.0  # prm_singularity's measures below it: ERR_ILL_CONDITIONED

    def __post_init__(self) -> None:
        if len(self.force_limits) != len(self.strokes):  # a programming error, not input
            raise ConfigError(f"limits: {len(self.strokes)} strokes but "
                              f"{len(self.force_limits)} force limits (one per actuator)")
        if self.units and len(self.units) != len(self.strokes):
            raise ConfigError(f"limits: {len(self.strokes)} strokes but {len(self.units)} "
                              "units (one per actuator)")

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """Each actuated coordinate's unit ("m" or "rad").

        Examples
        --------
        >>> from prm_sync import config
        >>> config.load().limits.actuator_units
        ('m', 'm', 'm', 'm')
        """
        return self.units if self.units else ("m",) * len(self.strokes)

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
        """The actuators whose coordinate lies outside their own stroke, in words (for
        messages): limb lengths d_i (m) or crank angles q_i (rad).

        Parameters
        ----------
        q : iterable of float
            One coordinate per actuator (m or rad: `actuator_units`).
        names : sequence of str, optional
            The limbs' names (default 1, 2, ...), named where the strokes differ.
        digits : int, optional
            Significant digits of the values.

        Returns
        -------
        str
            Empty if every coordinate is inside its stroke.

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
        us = self.actuator_units
        what = {"m": "limb lengths", "rad": "crank angles"}
        sym = {"m": "d", "rad": "q"}
        label = " and ".join(what[u] for u in sorted(set(us[i] for i in out)))
        if len(set(self.strokes)) == 1 and len(set(us)) == 1:
            lo, hi = self.strokes[0]
            return (f"{label} outside the stroke [{lo}, {hi}] {us[0]}: "
                    + ", ".join(f"{sym[us[i]]}_{i + 1} = {values[i]:.{digits}g} {us[i]}"
                                for i in out))
        return f"{label} outside their strokes: " + ", ".join(
            f"{sym[us[i]]}_{i + 1} = {values[i]:.{digits}g} {us[i]} (limb {_name(names, i)}: "
            f"stroke [{self.strokes[i][0]}, {self.strokes[i][1]}] {us[i]})" for i in out)

    def force_problem(self, tau_a: Iterable[float], names: Sequence[str] | None = None) -> str:
        """The actuators whose effort exceeds their own limit, in words (for messages).

        Parameters
        ----------
        tau_a : iterable of float
            One effort per actuator (N, or N m for a rotary one: `actuator_units`).
        names : sequence of str, optional
            The limbs' names (default 1, 2, ...), named where the limits differ.

        Returns
        -------
        str
            Empty if every effort is within its limit.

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
        eff = [_units.effort(u) for u in self.actuator_units]
        if len(set(self.force_limits)) == 1 and len(set(eff)) == 1:
            return (", ".join(f"tau_{i + 1} = {values[i]:.6g} {eff[i]}" for i in out)
                    + f" beyond force_max = {self.force_limits[0]:g} {eff[0]}")
        return ", ".join(f"tau_{i + 1} = {values[i]:.6g} {eff[i]} beyond limb "
                         f"{_name(names, i)}'s force_max = {self.force_limits[i]:g} {eff[i]}"
                         for i in out)


def _name(names: Sequence[str] | None, i: int) -> str:
    return names[i] if names is not None and i < len(names) else str(i + 1)
