"""Units of the actuated coordinates and efforts: "m" and "N" (a prismatic actuator or a base
slider) or "rad" and "N m" (a rotary actuator: the RSS crank).

The generator writes each actuator's unit into prm_meta.json (ACTUATOR_UNITS, EFFORT_UNITS,
from the joint library's ``LimbType.unit``); the runtime labels q, qdot, strokes, efforts,
force limits, friction parameters and joint errors from there (`prm_sync.Model.actuator_units`).
`ROTARY_LIMB_TYPES` is the same fact for the configuration's reader, which sees the
description's TOML only (tests/test_rotunits.py checks it against the joint library).
Joint errors are shown in mm for m and in mrad for rad (both 1e3 of the SI unit).
It imports nothing beyond the standard library.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: Limb types whose actuated coordinate is an angle (codegen.joints.LimbType.unit == "rad")
ROTARY_LIMB_TYPES = frozenset({"RSS", "RUS", "Delta", "RRR"})
#: The units an actuated coordinate can have
UNITS = ("m", "rad")
_EFFORT = {"m": "N", "rad": "N m"}
_RATE = {"m": "m/s", "rad": "rad/s"}
_VISCOUS = {"m": "N s/m", "rad": "N m s/rad"}
_INERTIA = {"m": "kg", "rad": "kg m^2"}  # an actuator's reflected inertia (a mass for m)
_SMALL = {"m": "mm", "rad": "mrad"}  # joint errors, 1e3 of the unit


def _check(unit: str) -> str:
    if unit not in _EFFORT:
        raise ValueError(f"unknown actuator unit {unit!r} (expected one of {UNITS})")
    return unit


def limb_unit(limb_type: Any) -> str:
    """The unit of a limb type's actuated coordinate, from its name in a description.

    Parameters
    ----------
    limb_type : str
        E.g. "UPS" or "RSS" (anything else: a prismatic actuator).

    Returns
    -------
    str
        "rad" or "m".

    Examples
    --------
    >>> from prm_sync.units import limb_unit
    >>> limb_unit("RSS"), limb_unit("UPS")
    ('rad', 'm')
    """
    return "rad" if limb_type in ROTARY_LIMB_TYPES else "m"


def effort(unit: str) -> str:
    """The effort unit of an actuated coordinate in `unit`: "N" for "m", "N m" for "rad".

    Parameters
    ----------
    unit : str
        "m" or "rad".

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import effort
    >>> effort("m"), effort("rad")
    ('N', 'N m')
    """
    return _EFFORT[_check(unit)]


def rate(unit: str) -> str:
    """The unit of qdot: "m/s" or "rad/s".

    Parameters
    ----------
    unit : str
        "m" or "rad".

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import rate
    >>> rate("rad")
    'rad/s'
    """
    return _RATE[_check(unit)]


def viscous(unit: str) -> str:
    """The unit of a viscous friction coefficient: "N s/m" or "N m s/rad".

    Parameters
    ----------
    unit : str
        "m" or "rad".

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import viscous
    >>> viscous("m"), viscous("rad")
    ('N s/m', 'N m s/rad')
    """
    return _VISCOUS[_check(unit)]


def inertia(unit: str) -> str:
    """The unit of an actuator's reflected inertia: "kg" (a moving mass) or "kg m^2".

    Parameters
    ----------
    unit : str
        "m" or "rad".

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import inertia
    >>> inertia("rad")
    'kg m^2'
    """
    return _INERTIA[_check(unit)]


def small(unit: str) -> str:
    """The unit a joint error is shown in (1e3 of `unit`): "mm" or "mrad".

    Parameters
    ----------
    unit : str
        "m" or "rad".

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import small
    >>> small("m"), small("rad")
    ('mm', 'mrad')
    """
    return _SMALL[_check(unit)]


def common(units: Sequence[str]) -> str:
    """One label for several actuators: their unit if they share one, else "m or rad".

    Parameters
    ----------
    units : sequence of str
        "m" or "rad" (or any labels) per actuator.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import common
    >>> common(["rad", "rad"]), common(["m", "rad"])
    ('rad', 'm or rad')
    """
    kinds = sorted(set(units))
    return kinds[0] if len(kinds) == 1 else " or ".join(kinds)


def common_of(units: Sequence[str], of: Any) -> str:
    """`common` of `of(unit)` for each unit, e.g. the efforts' label.

    Parameters
    ----------
    units : sequence of str
        "m" or "rad" per actuator.
    of : callable
        unit -> label, e.g. `effort`.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.units import common_of, effort
    >>> common_of(["rad", "m"], effort)
    'N or N m'
    """
    return common([of(u) for u in units])
