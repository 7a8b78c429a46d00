"""The layout of the parameter vector theta: its blocks and what each entry is.

theta holds, in order (docs/robots.md section 1):

- per body (the platform, then each limb's, base side first) four entries ``m, Ixx, Iyy, Izz`` (the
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
#: the largest magnitude of an entry of theta (the plant's check in C: PRM_THETA_MAX)
THETA_MAX = 1e30
#: the largest transmission ratio k (motor rad per unit of q: a lead of 2 pi um), so that
#: k^2 and k^4 (`expand_gamma`) stay far inside double precision
RATIO_MAX = 1e6


#: A limb type's bodies, base side first, where they are not ("lower", "upper") (any number:
#: the Delta limb has three), and the bodies that keep four parameters (axisymmetric, zero
#: spin: docs/robots.md section 3); the joint library (codegen.joints.LIMB_TYPES) is tested
#: against these
LIMB_ROLES: dict[str, tuple[str, ...]] = {
    "PRS": ("slider", "link"), "PUS": ("slider", "link"), "RSS": ("crank", "rod"),
    "Delta": ("crank", "rod_a", "rod_b"), "RRR": ("crank", "link"), "RUS": ("crank", "rod")}
FOUR_PARAMETERS = {"SPS": ("lower", "upper"), "RSS": ("rod",), "Delta": ("rod_a", "rod_b")}


def limb_roles(limb_type: Any) -> tuple[str, ...]:
    """The bodies of a limb type (`LIMB_ROLES`; ("lower", "upper") otherwise).

    Parameters
    ----------
    limb_type : str
        E.g. "UPS".

    Returns
    -------
    tuple of str
        Base side first.

    Examples
    --------
    >>> from prm_sync.theta_layout import limb_roles
    >>> limb_roles("UPS"), limb_roles("RSS"), limb_roles("Delta")
    (('lower', 'upper'), ('crank', 'rod'), ('crank', 'rod_a', 'rod_b'))
    """
    return LIMB_ROLES.get(limb_type, ("lower", "upper")) if isinstance(limb_type, str) else (
        "lower", "upper")


def merge_limb(defaults: dict[str, Any], limb: dict[str, Any]) -> dict[str, Any]:
    """A limb's table over [limb_defaults]: the limb's keys win; its ``actuator`` table is
    merged key by key over the default one unless it names its own ``transmission`` (then
    it replaces it: a screw's lead means nothing to a gear).

    Parameters
    ----------
    defaults, limb : dict
        The raw tables.

    Returns
    -------
    dict

    Examples
    --------
    >>> from prm_sync.theta_layout import merge_limb
    >>> gear = {"actuator": {"transmission": "gear", "ratio": 50.0, "viscous": 2.0}}
    >>> merge_limb(gear, {"actuator": {"viscous": 9.0}})["actuator"]
    {'transmission': 'gear', 'ratio': 50.0, 'viscous': 9.0}
    >>> merge_limb(gear, {"actuator": {"transmission": "direct"}})["actuator"]
    {'transmission': 'direct'}
    """
    out = {**defaults, **limb}
    base, own = defaults.get("actuator"), limb.get("actuator")
    if isinstance(base, dict) and isinstance(own, dict) and "transmission" not in own:
        out["actuator"] = {**base, **own}
    return out


def signs(kinds: Sequence[str]) -> tuple[int, ...]:
    """Per entry of theta what physical requires: 2 positive, 1 non-negative, 0 either sign
    (`SIGN`, with the platform's mass and principal inertias positive); prm_config.h's
    PRM_THETA_SIGNS_INIT, the rule of the C plant's check.

    Parameters
    ----------
    kinds : sequence of str
        THETA_KINDS.

    Returns
    -------
    tuple of int

    Examples
    --------
    >>> from prm_sync.theta_layout import signs
    >>> signs(["mass", "inertia", "inertia", "inertia"] * 2)
    (2, 2, 2, 2, 1, 1, 1, 1)
    """
    platform = blocks(kinds)[0][2]  # the first block is the platform's
    return tuple(2 if i < platform and SIGN[k] else SIGN[k] for i, k in enumerate(kinds))


def physical_problem(theta: Any, kinds: Sequence[str],
                     names: Sequence[str] | None = None) -> str | None:
    """Why a plant's theta is not physical (the rule of the C plant's check), or None.

    Each entry's sign as `SIGN` says (the platform's mass and principal inertias positive),
    every entry within `THETA_MAX`, and a ten-parameter body's pseudo-inertia positive
    definite.

    Parameters
    ----------
    theta : array_like
        The parameters.
    kinds : sequence of str
        THETA_KINDS.
    names : sequence of str, optional
        THETA_NAMES, for the message (else entry numbers).

    Returns
    -------
    str or None
        E.g. "Fv_1 (viscous) = -1: must be non-negative".

    Examples
    --------
    >>> from prm_sync.theta_layout import physical_problem
    >>> kinds = ["mass", "inertia", "inertia", "inertia"]
    >>> physical_problem([1.0, 0.1, 0.1, 0.1], kinds) is None
    True
    >>> physical_problem([0.0, 0.1, 0.1, 0.1], kinds)
    'entry 0 (mass) = 0: must be positive'
    """
    th = np.asarray(theta, dtype=float)

    def entry(i: int) -> str:
        return names[i] if names is not None else f"entry {i}"
    for i, (v, kind, sign) in enumerate(zip(th, kinds, signs(kinds))):
        if not np.isfinite(v):
            continue
        if not abs(v) <= THETA_MAX:
            return f"{entry(i)} ({kind}) = {v:g}: beyond {THETA_MAX:g} in magnitude"
        if sign == 2 and not v > 0:
            return f"{entry(i)} ({kind}) = {v:g}: must be positive"
        if sign == 1 and not v >= 0:
            return f"{entry(i)} ({kind}) = {v:g}: must be non-negative"
    for kind, start, size in blocks(kinds):
        block = th[start:start + size]
        if kind == "full" and np.all(np.isfinite(block)):
            lowest = float(np.linalg.eigvalsh(pseudo_inertia(block))[0])
            if not lowest > 0:
                which = (f"{names[start]} .. {names[start + size - 1]}" if names is not None
                         else f"entries {start}-{start + size - 1}")
                return (f"{which} (a ten-parameter body): its pseudo-inertia is not positive "
                        f"definite (smallest eigenvalue {lowest:.3g})")
    return None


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


#: [controller] actuator_parameters: the actuators' and the passive joints' parameters in the
#: adaptive law ("adapt"), compensated at their initial estimate without adapting ("fixed"),
#: or left out of the controller's model (no friction or rotor model: "none")
ACTUATOR_MODES = ("adapt", "fixed", "none")


def body_is_full(inertia: Any, com: Any, parameters: Any, *, limb: bool,
                 default: bool) -> bool:
    """Whether a description's body has ten parameters (docs/robots.md section 1): its
    ``parameters`` key, else the description's default, else whether it needs them (non-zero
    products of inertia, or a limb body's centre of mass given as a vector).

    Parameters
    ----------
    inertia, com, parameters : object
        The body's raw ``inertia``, ``com`` and ``parameters`` (None where missing).
    limb : bool
        A limb's body (whose ``com`` is otherwise a distance along the limb).
    default : bool
        ``[dynamics] inertial = "full"``.

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.theta_layout import body_is_full
    >>> body_is_full([0.1, 0.1, 0.2], 0.2, None, limb=True, default=False)
    False
    >>> body_is_full([0.1, 0.1, 0.2, 0.01, 0.0, 0.0], 0.2, None, limb=True, default=False)
    True
    """
    if parameters in ("full", "principal"):
        return bool(parameters == "full")
    if default:
        return True
    products: list[Any] = []
    if isinstance(inertia, list) and len(inertia) == 6:
        products = inertia[3:]
    elif isinstance(inertia, list) and len(inertia) == 3 and all(
            isinstance(row, list) and len(row) == 3 for row in inertia):
        products = [inertia[0][1], inertia[0][2], inertia[1][2]]
    return bool(any(p != 0 for p in products) or (limb and isinstance(com, list)))


def expand_gamma(gamma: Sequence[float] | Any, kinds: Sequence[str],
                 ratios: Sequence[float] | Any, *,
                 actuator: Sequence[float] | None = None,
                 damping: Sequence[float] | None = None,
                 mode: str = "adapt") -> tuple[float, ...]:
    """The adaptation gain of every entry of theta from the per-body four of [controller]
    Gamma (or n_theta values, kept), and the actuators' modes.

    Per block: a principal body gets ``gamma`` = (m, Ixx, Iyy, Izz); a full body m's gain,
    sqrt(g_m g_I) for its first moments and g_I = the mean of the three inertias' gains for
    its inertia entries; an actuator ``actuator`` = (Ia, Fv, Fc, Fo), by default (g_m / k^4,
    g_m, g_m, g_m) with k its transmission ratio (Y's column of Ia is k^2 that of a mass on
    q, so the reflected inertia Ia k^2 adapts as a mass with gain g_m);
    the passive joints ``damping``, by default (g_I, g_I). Mode "fixed" or "none" sets the
    actuators' and the joints' gains to zero.

    Parameters
    ----------
    gamma : sequence of float
        4 values (per body) or one per entry of theta.
    kinds : sequence of str
        THETA_KINDS.
    ratios : sequence of float
        The actuators' transmission ratios (TRANSMISSIONS), one per limb.
    actuator : sequence of 4 float, optional
    damping : sequence of 2 float, optional
    mode : {"adapt", "fixed", "none"}, optional

    Returns
    -------
    tuple of float
        One gain per entry of theta.

    Raises
    ------
    ValueError
        For a size that fits neither (the caller names its setting).

    Examples
    --------
    >>> from prm_sync.theta_layout import expand_gamma
    >>> kinds = ["mass", "inertia", "inertia", "inertia",
    ...          "actuator_inertia", "viscous", "coulomb", "offset"]
    >>> expand_gamma([2.0, 0.02, 0.02, 0.02], kinds, [10.0])
    (2.0, 0.02, 0.02, 0.02, 0.0002, 2.0, 2.0, 2.0)
    >>> expand_gamma([2.0, 0.02, 0.02, 0.02], kinds, [10.0], mode="fixed")[4:]
    (0.0, 0.0, 0.0, 0.0)
    """
    if mode not in ACTUATOR_MODES:
        raise ValueError(f"expected one of {', '.join(ACTUATOR_MODES)}, got {mode!r}")
    gamma = [float(g) for g in gamma]
    n = len(kinds)
    out: list[float]
    if len(gamma) == n:
        out = list(gamma)
    elif len(gamma) == len(PRINCIPAL):
        g_m, g_i = gamma[0], sum(gamma[1:]) / 3.0
        out = []
        limb = 0
        for kind, _, _ in blocks(kinds):
            if kind == "principal":
                out += gamma
            elif kind == "full":
                out += [g_m] + [float(np.sqrt(g_m * g_i))] * 3 + [g_i] * 6
            elif kind == "actuator":
                k = float(ratios[limb % len(ratios)]) if len(ratios) else 1.0
                limb += 1
                out += [float(v) for v in actuator] if actuator is not None else [
                    g_m / k ** 4, g_m, g_m, g_m]
            else:
                out += [float(v) for v in damping] if damping is not None else [g_i, g_i]
    else:
        raise ValueError(f"expected {len(PRINCIPAL)} values (per body) or {n}, got {len(gamma)}")
    if mode != "adapt":
        out = [0.0 if kinds[i] not in BODY_KINDS else g for i, g in enumerate(out)]
    return tuple(out)


def initial_estimate(theta: Any, scale: float, kinds: Sequence[str], mode: str = "adapt"
                     ) -> Any:
    """The controller's initial estimate: scale times theta, with the actuators' and the
    joints' entries zero for mode "none" (no friction or rotor model).

    Parameters
    ----------
    theta : array_like
        The nominal parameters.
    scale : float
        ``theta_hat_scale``.
    kinds : sequence of str
        THETA_KINDS.
    mode : {"adapt", "fixed", "none"}, optional

    Returns
    -------
    ndarray

    Examples
    --------
    >>> from prm_sync.theta_layout import initial_estimate
    >>> initial_estimate([1.0, 0.1, 0.1, 0.1, 5.0, 2.0, 1.0, 0.0],  0.5,
    ...                  ["mass", "inertia", "inertia", "inertia", "actuator_inertia",
    ...                   "viscous", "coulomb", "offset"], "none").tolist()
    [0.5, 0.05, 0.05, 0.05, 0.0, 0.0, 0.0, 0.0]
    """
    th = scale * np.asarray(theta, dtype=float)
    if mode == "none":
        th = np.where([k in BODY_KINDS for k in kinds], th, 0.0)
    return th


def description_layout(data: Any) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """THETA_KINDS and the transmission ratios of a description from its TOML data alone
    (the configuration's reader: codegen.description checks the description itself).

    Parameters
    ----------
    data : dict
        The parsed description.

    Returns
    -------
    kinds : tuple of str
    ratios : tuple of float
        Per limb (1 for an ideal or direct actuator).

    Raises
    ------
    ValueError
        For a transmission ratio beyond `RATIO_MAX` (its k^4 would overflow).

    Examples
    --------
    >>> from prm_sync.theta_layout import description_layout
    >>> body = {"mass": 1.0, "inertia": [0.1, 0.1, 0.01], "com": 0.1}
    >>> data = {"platform": {"mass": 5.0, "inertia": [0.2, 0.2, 0.3]},
    ...         "limbs": [{"type": "UPS", "lower": body, "upper": body,
    ...                    "actuator": {"transmission": "gear", "ratio": 50.0}}]}
    >>> kinds, ratios = description_layout(data)
    >>> len(kinds), kinds[-4:], ratios
    (16, ('actuator_inertia', 'viscous', 'coulomb', 'offset'), (50.0,))
    """
    def get(d: Any, key: str) -> Any:
        return d.get(key) if isinstance(d, dict) else None
    dyn = get(data, "dynamics")
    default = get(dyn, "inertial") == "full"
    limbs = get(data, "limbs")
    limbs = limbs if isinstance(limbs, list) else []
    defaults = get(data, "limb_defaults")
    defaults = defaults if isinstance(defaults, dict) else {}
    merged = [merge_limb(defaults, limb) if isinstance(limb, dict) else dict(defaults)
              for limb in limbs]
    plat = get(data, "platform")
    kinds: list[str] = []

    def body(b: Any, limb: bool, sps: bool) -> None:
        full = not sps and body_is_full(get(b, "inertia"), get(b, "com"), get(b, "parameters"),
                                        limb=limb, default=default)
        kinds.extend(kind for _, kind in (FULL if full else PRINCIPAL))
    body(plat, False, False)
    for limb in merged:
        kind = limb.get("type")
        for role in limb_roles(kind):
            body(limb.get(role), True, isinstance(kind, str) and role in FOUR_PARAMETERS.get(
                kind, ()))
    ratios: list[float] = []
    for limb in merged:
        act = limb.get("actuator")
        ratio = 1.0
        if isinstance(act, dict):
            lead, gear = act.get("lead"), act.get("ratio")
            if act.get("transmission") == "screw" and isinstance(lead, (int, float)) and lead > 0:
                ratio = 2 * np.pi / float(lead)
            elif act.get("transmission") == "gear" and isinstance(gear, (int, float)) and gear > 0:
                ratio = float(gear)
            if not ratio <= RATIO_MAX:
                raise ValueError(f"limb {limb.get('name', len(ratios) + 1)!r}: field "
                                 f"'actuator': a transmission ratio of {ratio:.3g} (motor rad "
                                 f"per unit of q) is beyond {RATIO_MAX:g}")
        ratios.append(ratio)
    if any("actuator" in limb for limb in merged):
        kinds += [kind for _ in merged for _, kind in ACTUATOR]
    if any("base_damping" in limb or "platform_damping" in limb for limb in merged):
        kinds += [kind for _ in merged for _, kind in DAMPING]
    return tuple(kinds), tuple(ratios)
