"""Named scenarios: a scenario is a named set of settings of `simulate()`, applied over the
configuration (the keywords given to `simulate()` apply over the scenario).

`default` is the configuration as it is (robotconfig/robot.toml). The others fill the gaps of
the paper (docs/model.md sections 8 and 9.1) in a stated way; each says which reading it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .errors import ModelError

#: The paper's final estimates of AS-High-Frequency (Figs. 16-18 and the text of Section 6),
#: by standard parameter name (kg, kg m^2). I_1xx and I_2xx are read as limb 1's.
PAPER_ESTIMATES: dict[str, float] = {
    "m_platform": 12.71, "m_lower_1": 0.9562, "m_upper_1": 1.048,
    "Ixx_platform": 0.07791, "Iyy_platform": 0.0901, "Izz_platform": 0.1843,
    "Ixx_lower_1": 0.02712, "Ixx_upper_1": 0.02491,
}


@dataclass(frozen=True)
class Scenario:
    """A named set of `prm_sync.simulate` settings.

    Parameters
    ----------
    name : str
        The name (``simulate(scenario=...)``, ``prm-sync simulate --scenario``).
    description : str
        Which reading of the paper it is, and why.
    settings : dict, optional
        Keyword arguments of `prm_sync.simulate`.
    paper_only : str, optional
        Why the scenario means something only for the paper's robot, the 2RPU-2SPR (empty:
        for any robot). Its settings apply to any robot; `prm-sync study` skips it for
        another robot with this reason.

    Examples
    --------
    >>> from prm_sync.scenarios import SCENARIOS
    >>> SCENARIOS["paper-estimates"].settings
    {'theta_hat_scale': 1.0, 'Gamma': [0.1, 0.001, 0.001, 0.001]}
    >>> SCENARIOS["paper-estimates"].paper_only[:30]
    'it is the reading of the paper'
    """
    name: str
    description: str
    settings: dict[str, Any] = field(default_factory=dict)
    paper_only: str = ""


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("default", "the configuration as it is (robotconfig/robot.toml)"),
    # Found by benchmarks/paper_estimates.py (README: "Reproducing the paper's estimates").
    Scenario(
        "paper-estimates",
        "the reading of the paper's gaps under which the final estimates of the three "
        "controllers come closest to the paper's (Figs. 16-18): the adaptation starts at the "
        "nominal parameters of Table 1, theta_hat(0) = Theta, and adapts 20 times slower than "
        "the default, Gamma = [0.1, 0.001, 0.001, 0.001] for [m, Ixx, Iyy, Izz] of every body; "
        "everything else as the default scenario (noise 5 in the task space, redrawn every "
        "period, the initial error [0.005, 0.02, -0.02]). Why: the platform's Ixx and Izz and "
        "the limbs' Ixx are not identifiable one by one, so their estimates can end within a "
        "few per cent of Table 1, as the paper's do, only if they start there; and from a "
        "start away from Table 1 no Gamma tried brings the masses within 10 % in 8 s",
        {"theta_hat_scale": 1.0, "Gamma": [0.1, 0.001, 0.001, 0.001]},
        paper_only="it is the reading of the paper's gaps that brings the 2RPU-2SPR's final "
        "estimates closest to the paper's (Figs. 16-18); another robot has no published "
        "estimates to come close to"),
)}


def scenario_settings(name: str | None) -> dict[str, Any]:
    """The settings of a named scenario.

    Parameters
    ----------
    name : str or None
        A key of `SCENARIOS`; None: the default one (no settings).

    Returns
    -------
    dict
        A copy of its settings.

    Raises
    ------
    ModelError
        For an unknown name (the message lists the known ones); a ValueError.

    Examples
    --------
    >>> from prm_sync.scenarios import scenario_settings
    >>> scenario_settings("default"), scenario_settings(None)
    ({}, {})
    """
    if name is None:
        return {}
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ModelError(f"scenario: expected one of {', '.join(SCENARIOS)}, got {name!r}")
    return dict(SCENARIOS[name].settings)


__all__ = ["PAPER_ESTIMATES", "SCENARIOS", "Scenario", "scenario_settings"]
