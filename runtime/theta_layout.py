"""The layout of the parameter vector theta: its blocks and what each entry is.

theta holds, in order (docs/robots.md section 1):

- per body (the platform, then each limb's two) four entries ``m, Ixx, Iyy, Izz`` (the
  mass and the principal inertias at the centre of mass), or ten for a body with full
  inertial parameters, ``m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz`` (the mass, the first
  moment m c and the inertia tensor about the body frame's origin: Pinocchio's order of
  dynamic parameters);
- if some limb has an actuator model, per limb ``Ia, Fv, Fc, Fo``: the rotor inertia (kg
  m^2; a direct drive's moving mass, kg) and the viscous (N s/m), Coulomb (N) and constant
  (N) friction force at the actuated joint;
- if some limb has passive-joint damping, per limb ``Db, Dp`` (N m s/rad): the joints at the
  base (or slider) and at the platform.

The generator writes the kinds and blocks into prm_meta.json (THETA_KINDS, THETA_BLOCKS) and
the signs of the plant's check into prm_config.h (`SIGN`); this module is the one table both
come from, and what the identification's consistency constraints read. It imports nothing
beyond the standard library and numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

#: (parameter prefix, kind) of each block's entries, in order
PRINCIPAL = (("m", "mass"), ("Ixx", "inertia"), ("Iyy", "inertia"), ("Izz", "inertia"))
FULL = (("m", "mass"), ("mx", "first_moment"), ("my", "first_moment"),
        ("mz", "first_moment"), ("Ixx", "inertia_origin"), ("Ixy", "product"),
        ("Iyy", "inertia_origin"), ("Ixz", "product"), ("Iyz", "product"),
        ("Izz", "inertia_origin"))
ACTUATOR = (("Ia", "actuator_inertia"), ("Fv", "viscous"), ("Fc", "coulomb"),
            ("Fo", "offset"))
DAMPING = (("Db", "damping"), ("Dp", "damping"))
#: block kind -> its entries
BLOCKS = {"principal": PRINCIPAL, "full": FULL, "actuator": ACTUATOR, "damping": DAMPING}
#: what physical means for a kind: 1 non-negative (positive for the platform's mass and
#: principal inertias), 0 either sign (a full body's first moment and inertia about its origin
#: and the offsets; a full body's pseudo-inertia must be positive definite instead)
SIGN = {"mass": 1, "inertia": 1, "first_moment": 0, "inertia_origin": 0, "product": 0,
        "actuator_inertia": 1, "viscous": 1, "coulomb": 1, "offset": 0, "damping": 1}
KINDS = tuple(SIGN)
#: the actuators' transmissions (codegen.description.ActuatorSpec)
TRANSMISSIONS = ("direct", "screw", "gear")
#: the kinds of the rigid bodies' parameters (the rest are the actuators' and the joints')
BODY_KINDS = ("mass", "inertia", "first_moment", "inertia_origin", "product")


def pseudo_inertia(pi: Sequence[float] | Any) -> Any:
    """The 4 x 4 pseudo-inertia of a body's ten parameters (positive definite iff physical).

    J = [[tr(I_o)/2 1 - I_o, h], [h^T, m]] for pi = (m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz):
    the second moments of the mass distribution, positive semidefinite for any real body
    (Wensing, Kim and Slotine 2017).

    Parameters
    ----------
    pi : sequence of 10 float
        (m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) about the body frame's origin.

    Returns
    -------
    ndarray, shape (4, 4)

    Examples
    --------
    A point mass of 2 kg at (0, 0, 0.5): J = m [c c^T, c; c^T, 1].

    >>> from prm_sync.theta_layout import pseudo_inertia
    >>> pseudo_inertia([2.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0]).tolist()
    [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.5, 1.0], [0.0, 0.0, 1.0, 2.0]]
    """
    m, hx, hy, hz, xx, xy, yy, xz, yz, zz = (float(v) for v in pi)
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def blocks(kinds: Sequence[str]) -> tuple[tuple[str, int, int], ...]:
    """The blocks of a theta from its kinds: (block kind, start, size).

    Parameters
    ----------
    kinds : sequence of str
        THETA_KINDS (prm_meta.json).

    Returns
    -------
    tuple of (str, int, int)

    Raises
    ------
    ValueError
        If the kinds are not a sequence of whole blocks.

    Examples
    --------
    >>> from prm_sync.theta_layout import blocks
    >>> blocks(["mass", "inertia", "inertia", "inertia", "actuator_inertia", "viscous",
    ...         "coulomb", "offset"])
    (('principal', 0, 4), ('actuator', 4, 4))
    """
    out: list[tuple[str, int, int]] = []
    k = 0
    kinds = list(kinds)
    while k < len(kinds):
        for name, entries in BLOCKS.items():
            if kinds[k:k + len(entries)] == [kind for _, kind in entries]:
                out.append((name, k, len(entries)))
                k += len(entries)
                break
        else:
            raise ValueError(f"entry {k} ({kinds[k]!r}) does not start a block of theta "
                             f"(known: {', '.join(BLOCKS)})")
    return tuple(out)
