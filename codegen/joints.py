"""The joint library: limb types of a parallel robot description and their kinematics.

A limb joins a base point b (fixed frame) to a platform point a_A (platform frame; a = R a_A in
the fixed frame, relative to the platform origin A at p). Two families:

- **Prismatic actuator between passive joints** (RPU, SPR, UPS, RPS, UPU, SPS): the actuated
  coordinate is the limb length d = norm(L), L = p + a - b, s = L/d. The limb has two bodies,
  `lower` (on the base side of the prismatic joint, centre of mass at b + com s) and `upper`
  (platform side, centre of mass at b + (d - com) s: `com` is measured from the platform joint).
  Both share one orientation.
- **Base slider with a fixed-length link** (PRS, PUS): the actuated coordinate is the slider
  displacement rho along the unit axis e from the base point b; the slider joint is at
  c = b + rho e and the link of length l joins c to a: norm(p + a - c) = l, solved in closed form
  rho = w.e + branch sqrt((w.e)^2 - norm(w)^2 + l^2), w = p + a - b. Bodies: `slider` (translates
  only; centre of mass at c + com e) and `link` (centre of mass at c + com s, s = (a + p - c)/l).
- **Actuated base revolute with a crank and a fixed-length rod** (RSS): the actuated coordinate
  is the crank angle q (rad) about the unit axis u at the base point b; the crank of length
  `arm` points along r(q) = cos q r0 + sin q (u x r0) (r0 = `arm_axis`, perpendicular to u), the
  elbow is c = b + arm r(q), and a rod of length l joins c to P = p + a by spherical joints.
  With w = P - b, the loop norm(P - c) = l reads w.r(q) = K = (w.w + arm^2 - l^2)/(2 arm); with
  A = w.r0, B = w.(u x r0): q = atan2(B, A) + branch acos(K/sqrt(A^2 + B^2)), taken in
  (-pi, pi] (the cut is the crank along -r0; computed as one atan2 of rho^2 (cos q, sin q)).
  branch = +1 turns the crank from the direction of w's projection on the crank plane
  positively about u, -1 negatively (the two working modes, the elbow on either side of the
  plane through u and P).
  Bodies: `crank` (turns about u; frame [u, r, u x r] at b, centre at b + com r) and `rod`
  (between two spherical joints: as an SPS body, symmetric about s = (P - c)/l with zero spin,
  centre at c + com s).
- **The Delta limb** (Delta): the crank of RSS and a parallelogram of two rods of `length` l
  with spherical joints at both ends, their ends offset by +-`width`/2 along the crank axis u
  at the elbow (c +- w/2 u) and at the platform (P +- w/2 e, e = R e_A, e_A = R0^T u with R0
  the constant platform rotation: the reader refuses a rotating platform). While e = u both
  rods are parallel to s = (P - c)/l, so c and q are those of RSS with the midpoints b, c, P;
  the two rods' lengths differ by w s.(e - u) (the condition that keeps the platform from
  turning: its gradient is the rotation about u x s). Bodies `crank`, `rod_a` (+w/2) and
  `rod_b` (-w/2), each rod symmetric about s with zero spin, centre at c +- w/2 u + com s.
- **Planar RRR** (RRR): the crank of RSS, a passive revolute at the elbow and a link of
  `length` l to a revolute at the platform point, every axis along the normal n = u of the
  plane of motion (the fixed frame's xy-plane; the platform frame's xy-plane holds the
  platform points). The angle is that of RSS (the loop is the same with P in the plane);
  branch = elbow up/down. Bodies `crank` and `link` (frame [n, s x n, s] at the elbow: it
  turns about n only, omega_b = (-y.sdot, 0, 0), so only its Ixx, about the normal, acts).
- **RUS**: the crank of RSS, a universal joint at the elbow whose first axis is parallel to
  the crank axis u (fixed in the crank) and whose second axis x = (u x s)/norm(u x s) is on
  the rod, a rod of `length` l and a spherical joint at the platform. The rod's frame is
  [x, y = s x x, s] at the elbow; omega = w1 u + w2 x (the crank's turn about u adds to w1), so
  its rates are those of a universal joint at the base, (-y.sdot, x.sdot, k x.sdot) with
  k = (u.s)/norm(u x s). The rod may have ten parameters.

Orientation of the limb bodies, a frame [x, y, s] fixed by the joints (docs/robots.md):

- R at the base (or slider), axis u (fixed frame): x = u, y = s x u.
- U at the base (or slider), first axis u (fixed frame), second axis perpendicular to u and to
  the limb (it is the frame's x): x = (u x s)/norm(u x s), y = s x x.
- S at the base with R at the platform (SPR), axis v = R v_A: y = v, x = v x s.
- S at both ends (SPS): no frame, see below.

SPS convention: an S-S limb can spin about its own axis, a motion that no task coordinate
determines. The model takes the spin rate as zero (w = s x sdot) and the inertia of each SPS
body as symmetric about the limb, I = I_t (1 - s s^T) + I_zz s s^T with I_t = (Ixx + Iyy)/2; the
reader requires Ixx = Iyy. For such a body the spin decouples exactly (no moment about the limb
axis acts on it and Euler's equation gives a constant spin rate), so zero spin stays zero.

Loop-closure conditions (must vanish at every pose of the workspace, checked by the pipeline):
R at the base: s.u = 0; R at the platform (SPR): s.v = 0; U at the platform (RPU, UPU): its
limb-side axis is the frame's x and its platform-side axis is v = R v_A, so x.v = 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

import casadi as ca

if TYPE_CHECKING:  # description imports this module
    from .description import BodySpec, LimbSpec

_V = TypeVar("_V")

#: (J_s, J_wp) -> Omega: a limb body's body-frame angular velocity Jacobian (`body_rates`).
Rates = Callable[[ca.SX, ca.SX], ca.SX]
#: (value, P, gain) -> symbols of (cos q, sin q) (`prm_sync.codegen.pipeline.Jet.angle`)
Angle = Callable[[ca.SX, ca.SX, Callable[[ca.SX], ca.SX]], ca.SX]


@dataclass(frozen=True)
class LimbType:
    """A limb type of the joint library (`LIMB_TYPES`): its joints and bodies.

    Parameters
    ----------
    name : str
        E.g. "RPU".
    base : str
        The passive joint at the base (R, U, S), or at the slider for PRS and PUS.
    platform : str
        The passive joint at the platform (R, U, S).
    slider : bool
        An actuated base slider with a fixed-length link (else a prismatic actuator).
    roles : tuple of str
        The limb's bodies, base side first (two, or three for the Delta limb).
    summary : str
    rotary : bool, optional
        An actuated base revolute with a crank (RSS, Delta, RRR, RUS; q in rad).
    chain : str, optional
        What follows a rotary limb's crank: "rod" (RSS), "parallelogram" (Delta), "planar"
        (RRR) or "universal" (RUS); "" for the other limbs.

    Examples
    --------
    >>> from prm_sync.codegen.joints import LIMB_TYPES
    >>> t = LIMB_TYPES["RPU"]
    >>> t.needs_base_axis, t.needs_platform_axis, t.roles
    (True, True, ('lower', 'upper'))
    """
    name: str
    base: str  # passive joint at the base (R, U, S), or at the slider for PRS/PUS
    platform: str  # passive joint at the platform (R, U, S)
    slider: bool  # actuated base slider with a fixed-length link (else: prismatic actuator)
    roles: tuple[str, ...]  # the limb's bodies, base side first
    summary: str
    rotary: bool = False  # actuated base revolute and a crank: q is an angle (rad)
    chain: str = ""  # after a rotary limb's crank: rod, parallelogram, planar, universal

    @property
    def needs_base_axis(self) -> bool:
        """Whether the base joint (R or U) needs an axis.
        """
        return self.base in "RU"

    @property
    def needs_platform_axis(self) -> bool:
        """Whether the platform joint (R or U) needs an axis (a planar limb's is the normal).
        """
        return self.platform in "RU" and self.chain != "planar"

    @property
    def axisymmetric(self) -> bool:
        """SPS: no frame; zero spin about the limb (module docstring). (RSS: its rod.)"""
        return self.base == "S" and self.platform == "S"

    @property
    def symmetric_roles(self) -> tuple[str, ...]:
        """The bodies symmetric about the limb with zero spin (four parameters, Ixx = Iyy):
        an SPS limb's two, an RSS limb's rod, a Delta limb's two rods.

        Examples
        --------
        >>> from prm_sync.codegen.joints import LIMB_TYPES
        >>> LIMB_TYPES["Delta"].symmetric_roles, LIMB_TYPES["RUS"].symmetric_roles
        (('rod_a', 'rod_b'), ())
        """
        if self.axisymmetric:
            return self.roles
        return tuple(r for r in self.roles if self.chain in ("rod", "parallelogram")
                     and r.startswith("rod"))

    @property
    def unit(self) -> str:
        """The unit of the actuated coordinate: "rad" (rotary) or "m".

        Examples
        --------
        >>> from prm_sync.codegen.joints import LIMB_TYPES
        >>> LIMB_TYPES["RSS"].unit, LIMB_TYPES["UPS"].unit
        ('rad', 'm')
        """
        return "rad" if self.rotary else "m"


_PRISMATIC = ("lower", "upper")
_SLIDER = ("slider", "link")
_ROTARY = ("crank", "rod")
_DELTA = ("crank", "rod_a", "rod_b")
_PLANAR = ("crank", "link")
LIMB_TYPES: dict[str, LimbType] = {t.name: t for t in (
    LimbType("RPU", "R", "U", False, _PRISMATIC, "revolute, actuated prismatic, universal"),
    LimbType("SPR", "S", "R", False, _PRISMATIC, "spherical, actuated prismatic, revolute"),
    LimbType("UPS", "U", "S", False, _PRISMATIC, "universal, actuated prismatic, spherical"),
    LimbType("RPS", "R", "S", False, _PRISMATIC, "revolute, actuated prismatic, spherical"),
    LimbType("UPU", "U", "U", False, _PRISMATIC, "universal, actuated prismatic, universal"),
    LimbType("SPS", "S", "S", False, _PRISMATIC,
             "spherical, actuated prismatic, spherical (zero spin about the limb)"),
    LimbType("PRS", "R", "S", True, _SLIDER,
             "actuated base slider, revolute, fixed-length link, spherical"),
    LimbType("PUS", "U", "S", True, _SLIDER,
             "actuated base slider, universal, fixed-length link, spherical"),
    LimbType("RSS", "R", "S", False, _ROTARY,
             "actuated base revolute (crank), spherical, fixed-length rod, spherical",
             rotary=True, chain="rod"),
    LimbType("Delta", "R", "S", False, _DELTA,
             "actuated base revolute (crank), a parallelogram of two rods with spherical "
             "joints at both ends (the platform translates)", rotary=True,
             chain="parallelogram"),
    LimbType("RRR", "R", "R", False, _PLANAR,
             "planar: actuated base revolute (crank), revolute elbow, link, revolute at the "
             "platform (axes normal to the plane)", rotary=True, chain="planar"),
    LimbType("RUS", "R", "S", False, _ROTARY,
             "actuated base revolute (crank), universal at the elbow, fixed-length rod, "
             "spherical", rotary=True, chain="universal"),
)}


@dataclass
class LimbBody:
    """One body of a limb: centre of mass and orientation (a frame, or the limb axis s).

    Parameters
    ----------
    spec : BodySpec
        The body.
    r : casadi.SX, 3 x 1
        Its centre of mass, fixed frame.
    R : casadi.SX, 3 x 3, or None
        Its frame; None for an axisymmetric (SPS) body.
    s : casadi.SX, 3 x 1
        The limb axis.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.joints import limb_kinematics
    >>> desc = description.from_config(config.load())
    >>> lk = limb_kinematics(desc.limbs[0], ca.SX([0, 0, 0.75]), ca.SX.eye(3))
    >>> [b.spec.name for b in lk.bodies]
    ['lower_1', 'upper_1']
    """

    spec: BodySpec
    r: ca.SX
    R: ca.SX | None  # 3x3 frame; None for an axisymmetric (SPS) body
    s: ca.SX  # limb axis
    #: (J_s, J_wp) -> Omega (3 x n): the body-frame angular velocity Jacobian, omega_b =
    #: Omega Xdot, from the joints (body_rates); J_s = ds/dX, J_wp the platform's world-frame
    #: angular velocity Jacobian. For an SPS body, J_s itself (see codegen.dynamics).
    rates: Rates
    #: (c, dc): the centre is on the limb axis at c(q) from a fixed joint, r = b + c s, with
    #: dc = dc/dq (0 for a constant c); None otherwise (codegen.dynamics.DynamicBody.mass_rows)
    axial: tuple[ca.SX | float, float] | None = None
    #: k with Omega's spin row = k times its y row (U at the base: (u.s)/norm(u x s)), else None
    spin_ratio: ca.SX | None = None
    #: the origin of the body frame (a full body's parameters are about it): the base or
    #: slider joint centre for the lower body, the slider and the link, the platform joint
    #: centre for the upper body
    origin: ca.SX | ca.DM | None = None
    #: a rotary limb's crank: it turns about the fixed axis u = its frame's x, omega_b =
    #: (qdot, 0, 0)
    #: (its rates are its limb's J_q row, built by codegen.pipeline)
    crank: bool = False
    #: c with Omega's spin row = (its rates' spin row) + c J_q (a RUS rod whose universal
    #: joint's first axis, fixed in the crank, is not the crank axis), else None
    q_rate: ca.SX | None = None


@dataclass
class LimbKinematics:
    """The kinematics of one limb for a platform pose (`limb_kinematics`).

    Parameters
    ----------
    q : casadi.SX
        The actuated coordinate (limb length, or slider displacement; m; or the crank angle
        of a rotary limb, rad).
    s : casadi.SX, 3 x 1
        The unit vector along the limb (the link, for sliders).
    a : casadi.SX, 3 x 1
        The platform point relative to the platform origin, fixed frame (R a_A).
    L : casadi.SX, 3 x 1
        The limb vector (base or slider joint -> platform joint).
    jq : casadi.SX, 1 x 6
        qdot = jq [v_p; w_p].
    bodies : list of LimbBody
    conditions, regular, real : list of (str, casadi.SX, str)
        (field, expression, reason) that must vanish, stay at least ``SINGULAR_MIN`` in
        magnitude, or stay non-negative over the workspace.
    frame : casadi.SX, 3 x 3, or None
        The limb frame [x, y, s] (None for SPS; a rotary limb's link or rod frame, None for
        RSS and Delta rods).
    limits : list of (str, casadi.SX, str)
        (field, expression, reason) of the passive joints' limits: non-negative within them
        (`joint_limits`; filled by `prm_sync.codegen.pipeline.build`).

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.joints import limb_kinematics
    >>> desc = description.from_config(config.load())
    >>> lk = limb_kinematics(desc.limbs[0], ca.SX([0, 0, 0.75]), ca.SX.eye(3))
    >>> g = config.load().geometry          # limb 1 joins (r_b, 0, 0) to (r_a, 0, 0.75)
    >>> bool(abs(float(ca.DM(lk.q)) - ((g.r_a - g.r_b) ** 2 + 0.75 ** 2) ** 0.5) < 1e-15)
    True
    """
    q: ca.SX  # actuated coordinate (limb length, slider displacement, or crank angle)
    s: ca.SX  # unit vector along the limb (the link, for sliders)
    a: ca.SX  # platform point relative to A, fixed frame (R a_A)
    L: ca.SX  # limb vector (base or slider joint -> platform joint)
    jq: ca.SX  # 1x6: qdot = jq [v_p; w_p]
    bodies: list[LimbBody]
    #: (field, expression, reason): must vanish at every pose of the workspace
    conditions: list[tuple[str, ca.SX, str]] = field(default_factory=list)
    #: (field, expression, reason): must stay at least SINGULAR_MIN in magnitude
    regular: list[tuple[str, ca.SX, str]] = field(default_factory=list)
    #: (field, expression, reason): must stay non-negative (a real solution exists)
    real: list[tuple[str, ca.SX, str]] = field(default_factory=list)
    frame: ca.SX | None = None  # the limb frame [x, y, s] (None for SPS)
    #: (field, expression, reason): a passive joint's limit from the description (e.g. a
    #: spherical joint's cone angle), non-negative within it; checked at run time
    limits: list[tuple[str, ca.SX, str]] = field(default_factory=list)


def rotate(R: ca.SX, v: Sequence[float]) -> ca.SX:
    """R v for a constant v; a unit coordinate vector picks a column (no arithmetic).

    Parameters
    ----------
    R : casadi.SX, 3 x 3
    v : sequence of 3 float

    Returns
    -------
    casadi.SX, 3 x 1

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.joints import rotate
    >>> ca.DM(rotate(ca.SX.eye(3), (0, -1, 0))).full().ravel().tolist()
    [0.0, -1.0, 0.0]
    """
    v = [float(c) for c in v]
    nz = [k for k, c in enumerate(v) if c != 0.0]
    if len(nz) == 1 and abs(v[nz[0]]) == 1.0:
        return R[:, nz[0]] if v[nz[0]] > 0 else -R[:, nz[0]]
    return R @ ca.DM(v)


def _normalize(c: ca.SX) -> tuple[ca.SX, ca.SX]:
    n = ca.norm_2(c)
    return c / n, n


def _given(value: _V | None, limb: LimbSpec, name: str) -> _V:
    """A field that the reader requires of this limb type (codegen.description)."""
    if value is None:
        raise AssertionError(f"limb {limb.name!r} ({limb.type.name}): no {name}")
    return value


def limb_kinematics(limb: LimbSpec, p: ca.SX, R: ca.SX,
                    normalize: Callable[[ca.SX], tuple[ca.SX, ca.SX]] | None = None,
                    angle: Angle | None = None) -> LimbKinematics:
    """The kinematics of one limb for the platform pose p, R.

    Parameters
    ----------
    limb : LimbSpec
        The limb (`prm_sync.codegen.description`).
    p : casadi.SX, 3 x 1
        The platform position (m), fixed frame.
    R : casadi.SX, 3 x 3
        The platform rotation.
    normalize : callable, optional
        normalize(c) -> (c/norm(c), norm(c)) for the limb vector and a universal joint's axis; the
        default computes them, `prm_sync.codegen.pipeline.Jet` gives symbols with
        derivative rules.
    angle : callable, optional
        angle(value, P, gain) -> symbols of a crank's (cos q, sin q) with derivative rules
        (`prm_sync.codegen.pipeline.Jet.angle`); by default their closed form.

    Returns
    -------
    LimbKinematics

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.joints import limb_kinematics
    >>> desc = description.from_config(config.load())
    >>> lk = limb_kinematics(desc.limbs[1], ca.SX([0, 0, 0.75]), ca.SX.eye(3))
    >>> lk.jq.shape
    (1, 6)
    """
    normalize = normalize or _normalize
    t = limb.type
    b = ca.DM(list(limb.base))
    a = R @ ca.DM(list(limb.platform))
    conditions: list[tuple[str, ca.SX, str]] = []
    regular: list[tuple[str, ca.SX, str]] = []
    real: list[tuple[str, ca.SX, str]] = []
    origin: ca.SX | ca.DM  # the base joint centre (a constant), or the slider joint's
    if t.rotary:
        return _rotary_kinematics(limb, p, R, a, b, angle, normalize)
    if not t.slider:
        L = p + a - b
        s, d = normalize(L)
        q = d
        jq = ca.horzcat(s.T, ca.cross(a, s).T)
        origin = b  # the base joint centre
    else:
        e = ca.DM(list(_given(limb.slider_axis, limb, "slider_axis")))
        length = _given(limb.length, limb, "length")
        w = p + a - b
        we = ca.dot(w, e)
        disc = we * we - ca.dot(w, w) + length ** 2
        real.append(("length", disc, "the link cannot reach the platform point from the "
                     "slider axis (no real slider position)"))
        q = we + limb.branch * ca.sqrt(disc)
        origin = b + q * e  # the slider joint centre
        L = p + a - origin
        s = L / length
        se = ca.dot(s, e)
        regular.append(("slider_axis", se, "the link is perpendicular to the slider axis "
                        "(the slider cannot move the platform point)"))
        jq = ca.horzcat(s.T, ca.cross(a, s).T) / se
    frame: ca.SX | None = None
    x: ca.SX | ca.DM  # the frame's first axis (the constant u of a revolute base joint)
    if t.base == "R":
        u = ca.DM(list(_given(limb.base_axis, limb, "base_axis")))
        x = u
        y = ca.cross(s, x)
        frame = ca.horzcat(x, y, s)
        conditions.append(("base_axis", ca.dot(s, u), "the limb must stay perpendicular to "
                           "the revolute axis at the base (s.u = 0)"))
    elif t.base == "U":
        u = ca.DM(list(_given(limb.base_axis, limb, "base_axis")))
        x, n = normalize(ca.cross(u, s))
        regular.append(("base_axis", n, "the limb is parallel to the first axis of the "
                        "universal joint (|u x s| = 0): the joint is singular"))
        y = ca.cross(s, x)
        frame = ca.horzcat(x, y, s)
    elif t.platform == "R":  # SPR
        v = rotate(R, _given(limb.platform_axis, limb, "platform_axis"))
        y = v
        x = ca.cross(y, s)
        frame = ca.horzcat(x, y, s)
        conditions.append(("platform_axis", ca.dot(s, v), "the limb must stay perpendicular "
                           "to the revolute axis at the platform (s.v = 0)"))
    if t.platform == "U":
        assert frame is not None  # a U at the platform has R or U at the base (the library)
        v = rotate(R, _given(limb.platform_axis, limb, "platform_axis"))
        conditions.append(("platform_axis", ca.dot(frame[:, 0], v), "the universal joint "
                           "at the platform needs its limb-side axis (the limb frame's x) "
                           "perpendicular to its platform-side axis (x.v = 0)"))
    if t.platform == "R" and t.base != "S":
        raise AssertionError(f"{t.name}: not in the library")

    ratio = None if t.base != "U" else ca.dot(ca.DM(list(_given(limb.base_axis, limb,
                                                                 "base_axis"))), s) / n
    rates = body_rates(t, frame, s, limb, ratio)
    lo, hi = limb.bodies

    def off_axis(o: ca.SX | ca.DM, F: ca.SX | ca.DM | None, c: Any) -> ca.SX:
        """A full body's centre, o + F c (c in the body frame; the reader refuses SPS)."""
        assert F is not None
        return ca.SX(o + F @ ca.DM(list(c)))
    if not t.slider:
        top = p + a  # the platform joint centre
        bodies = [LimbBody(lo, off_axis(origin, frame, lo.com) if lo.full else
                           origin + lo.com * s, frame, s, rates,
                           None if lo.full else (lo.com, 0.0), ratio, origin),
                  LimbBody(hi, off_axis(top, frame, hi.com) if hi.full else
                           origin + (q - hi.com) * s, frame, s, rates,
                           None if hi.full else (q - hi.com, 1.0), ratio, top)]
    else:
        e = ca.DM(list(_given(limb.slider_axis, limb, "slider_axis")))
        fixed = ca.SX.eye(3)
        bodies = [LimbBody(lo, off_axis(origin, fixed, lo.com) if lo.full else
                           origin + lo.com * e, fixed, s,
                           lambda J_s, J_wp: ca.SX.zeros(3, J_s.shape[1]),  # translates
                           origin=origin),
                  LimbBody(hi, off_axis(origin, frame, hi.com) if hi.full else
                           origin + hi.com * s, frame, s, rates, None, ratio, origin)]
    return LimbKinematics(q, s, a, L, jq, bodies, conditions, regular, real, frame)


def body_rates(t: LimbType, frame: ca.SX | None, s: ca.SX, limb: LimbSpec,
               ratio: ca.SX | None = None) -> Rates:
    """The body-frame angular velocity Jacobian of a limb frame [x, y, s], by its joints.

    For any frame, omega_b = (ydot.s, sdot.x, xdot.y) = (-y.sdot, x.sdot, xdot.y) (s.y = 0);
    what the joints add is the spin xdot.y about the limb, and exact zeros:
    - R at the base (x = u fixed, s.u = 0): omega is along u, omega_b = (-y.sdot, 0, 0);
    - U at the base (omega = w1 u + w2 x): spin = w1 u.s = (u.s)/norm(u x s) x.sdot;
    - SPR (y = v = R v_A, x = v x s): spin = -x.vdot = s.w_p, the platform's rate about s;
    - SPS: no frame; J_s (the body is symmetric about s and does not spin, module docstring).
    So a body that turns about one axis has one row, and no R I R^T is ever formed.

    Parameters
    ----------
    t : LimbType
        The limb's joints.
    frame : casadi.SX, 3 x 3, or None
        The limb frame [x, y, s] (`limb_kinematics`); None for SPS.
    s : casadi.SX, 3 x 1
        The unit vector along the limb.
    limb : LimbSpec
        The limb (`prm_sync.codegen.description`).
    ratio : casadi.SX, optional
        (u.s)/norm(u x s) for a universal joint at the base (its spin per x.sdot).

    Returns
    -------
    callable
        (J_s, J_wp) -> Omega (3 x n), from J_s = ds/dX (3 x n) and the platform's angular
        velocity Jacobian J_wp (3 x n, fixed frame); omega_b = Omega Xdot (rad/s).

    Examples
    --------
    An RPU limb turns about its revolute axis only: Omega's last two rows are exact zeros.

    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.joints import body_rates, limb_kinematics
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> limb = desc.limbs[1]
    >>> X = ca.SX.sym("X", 3)
    >>> p, R = pipeline.pose(desc, X)
    >>> lk = limb_kinematics(limb, p, R)
    >>> rates = body_rates(limb.type, lk.frame, lk.s, limb)
    >>> Om = rates(ca.jacobian(lk.s, X), ca.SX.zeros(3, 3))
    >>> limb.type.name, Om.shape, bool(Om[1:, :].is_zero()), bool(Om[0, :].is_zero())
    ('RPU', (3, 3), True, False)
    """
    if frame is None:
        return lambda J_s, J_wp: J_s
    x, y = frame[:, 0], frame[:, 1]
    if t.base == "R":
        return lambda J_s, J_wp: ca.vertcat(-y.T @ J_s, ca.SX.zeros(2, J_s.shape[1]))
    if t.base == "U":  # ratio = (u.s)/|u x s|, limb_kinematics
        if ratio is None:
            raise ValueError(f"limb {limb.name!r}: a universal joint at the base needs the "
                             "ratio (u.s)/|u x s| (limb_kinematics)")
        return lambda J_s, J_wp: ca.vertcat(-y.T @ J_s, x.T @ J_s, ratio * (x.T @ J_s))
    # SPR
    return lambda J_s, J_wp: ca.vertcat(-y.T @ J_s, x.T @ J_s, s.T @ J_wp)


def _rotary_kinematics(limb: LimbSpec, p: ca.SX, R: ca.SX, a: ca.SX, b: ca.DM,
                       angle: Angle | None = None,
                       normalize: Callable[[ca.SX], tuple[ca.SX, ca.SX]] = _normalize
                       ) -> LimbKinematics:
    """A rotary limb (module docstring): the crank angle in closed form, the crank, and the
    bodies after it (RSS's rod, the Delta's two rods, a planar RRR's link, RUS's rod)."""
    tp = limb.type
    u = ca.DM(list(_given(limb.base_axis, limb, "base_axis")))
    r0 = ca.DM(list(_given(limb.arm_axis, limb, "arm_axis")))
    arm = _given(limb.arm, limb, "arm")
    length = _given(limb.length, limb, "length")
    v0 = ca.cross(u, r0)
    P = p + a
    w = P - b
    A, B = ca.dot(w, r0), ca.dot(w, v0)
    rho2 = A * A + B * B
    K = (ca.dot(w, w) + arm * arm - length * length) / (2 * arm)
    what = {"parallelogram": "the crank and the rods", "planar": "the crank and the link"}.get(
        tp.chain, "the crank and the rod")
    real = [("length", rho2 - K * K, f"{what} cannot reach the platform point "
             "(|K| > sqrt(A^2 + B^2): no real crank angle)")]
    # q = atan2(B, A) + branch acos(K/rho) (mod 2 pi) with cos and sin of the sum in
    # closed form: one atan2 and one sqrt, no acos, and the elbow without trigonometry
    S = ca.sqrt(rho2 - K * K)
    br = limb.branch
    x, y = A * K - br * (B * S), B * K + br * (A * S)  # rho^2 (cos q, sin q)

    def elbow(cq: ca.SX, sq: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The crank's direction r, the elbow's direction of motion u x r and the rod's s."""
        r = cq * r0 + sq * v0
        return r, ca.cross(u, r), (P - b - arm * r) / length
    if angle is None:
        q = ca.atan2(y, x)
        r = (x * r0 + y * v0) / rho2
    else:  # symbols with the rule q_v = s.P_v / (arm s.(u x r))
        def gain(cs: ca.SX) -> ca.SX:
            _, t_, s_ = elbow(cs[0], cs[1])
            return s_ / (arm * ca.dot(s_, t_))
        cs = angle(ca.vertcat(x, y) / rho2, P, gain)
        q = ca.atan2(cs[1], cs[0])
        r = elbow(cs[0], cs[1])[0]
    t = ca.cross(u, r)  # the elbow's direction of motion
    c = b + arm * r  # the elbow
    L = P - c
    s = L / length
    st = ca.dot(s, t)
    distal = {"parallelogram": "rods are", "planar": "link is"}.get(tp.chain, "rod is")
    regular = [("arm", st, f"the {distal} perpendicular to the elbow's direction of motion "
                "(s.(u x r) = 0): a boundary singularity, the crank cannot move the platform "
                "point along it")]
    conditions: list[tuple[str, ca.SX, str]] = []
    jq = ca.horzcat(s.T, ca.cross(a, s).T) / (arm * st)
    crank_frame = ca.horzcat(u, r, t)  # the crank's body frame
    crank = limb.bodies[0]

    def crank_rates(J_s: ca.SX, J_wp: ca.SX) -> ca.SX:
        raise AssertionError("a crank's rates are its J_q row (codegen.pipeline)")

    def at(o: ca.SX, F: ca.SX, spec: BodySpec) -> ca.SX:
        """A body's centre: o + F com (a full body's vector) or o + com s (along the rod)."""
        return ca.SX(o + F @ ca.DM(list(spec.com))) if spec.full else o + spec.com * s
    crank_r = (ca.SX(b + crank_frame @ ca.DM(list(crank.com))) if crank.full
               else b + crank.com * r)
    bodies = [LimbBody(crank, crank_r, crank_frame, s, crank_rates, origin=b, crank=True)]
    frame: ca.SX | None = None

    def spinless(J_s: ca.SX, J_wp: ca.SX) -> ca.SX:  # zero spin: omega = s x sdot
        return J_s
    if tp.chain == "rod":  # RSS
        rod = limb.bodies[1]
        bodies.append(LimbBody(rod, c + rod.com * s, None, s, spinless, origin=c))
    elif tp.chain == "parallelogram":  # Delta: two rods parallel to s while e = u
        e = rotate(R, _given(limb.platform_axis, limb, "platform_axis"))
        width = _given(limb.width, limb, "width")
        conditions.append(("platform", ca.dot(s, e - u), "the parallelogram's two rods must "
                           "keep equal lengths (s.(R e_A - u) = 0): the platform must not "
                           "turn"))
        regular.append(("width", ca.norm_2(ca.cross(u, s)), "the rods are along the crank "
                        "axis (|u x s| = 0): the parallelogram is flat and does not keep the "
                        "platform from turning"))
        half = (0.5 * width) * u
        for spec, sign in zip(limb.bodies[1:], (1.0, -1.0)):
            end = c + sign * half
            bodies.append(LimbBody(spec, end + spec.com * s, None, s, spinless, origin=end))
    elif tp.chain == "planar":  # RRR: every axis is the normal u
        z_p = R[:, 2]  # the platform frame's normal
        conditions += [("platform", ca.dot(s, u), "the link must stay in the plane of motion "
                        "(s.n = 0): the platform point leaves the plane"),
                       ("platform", z_p[0], "the platform must stay in the plane: its "
                        "revolute axis (the platform frame's z) must stay along the normal"),
                       ("platform", z_p[1], "the platform must stay in the plane: its "
                        "revolute axis (the platform frame's z) must stay along the normal")]
        y_l = ca.cross(s, u)
        frame = ca.horzcat(u, y_l, s)
        link = limb.bodies[1]

        def link_rates(J_s: ca.SX, J_wp: ca.SX, y_l: ca.SX = y_l) -> ca.SX:
            return ca.vertcat(-y_l.T @ J_s, ca.SX.zeros(2, J_s.shape[1]))
        bodies.append(LimbBody(link, at(c, frame, link), frame, s, link_rates, origin=c))
    else:  # RUS: the universal joint's first axis v is fixed in the crank, the second x
        e0 = ca.DM(list(limb.elbow_axis)) if limb.elbow_axis is not None else u
        parallel = float(ca.norm_2(ca.cross(e0, u))) < 1e-12
        # v turns with the crank: its components on [u, r0, u x r0] at q = 0 stay on [u, r, t]
        v = u if parallel else (float(ca.dot(e0, u)) * u + float(ca.dot(e0, r0)) * r
                                + float(ca.dot(e0, v0)) * t)
        x_r, n_x = normalize(ca.cross(v, s))
        regular.append(("base_axis" if limb.elbow_axis is None else "elbow_axis", n_x,
                        "the rod is parallel to the universal joint's first axis at the "
                        "elbow (|v x s| = 0): the joint is singular"))
        y_r = ca.cross(s, x_r)
        frame = ca.horzcat(x_r, y_r, s)
        # omega = qdot u + w1 v + w2 x: omega.y = qdot u.y + w1 |v x s| gives w1, so the spin
        # omega.s = k x.sdot + (u.s - k u.y) qdot, k = (v.s)/|v x s| (the second term
        # vanishes for v = u, as for a universal joint at a fixed base)
        ratio = ca.dot(v, s) / n_x
        q_rate = None if parallel else ca.dot(u, s) - ratio * ca.dot(u, y_r)
        rod = limb.bodies[1]

        def rod_rates(J_s: ca.SX, J_wp: ca.SX) -> ca.SX:
            return ca.vertcat(-y_r.T @ J_s, x_r.T @ J_s, ratio * (x_r.T @ J_s))
        bodies.append(LimbBody(rod, at(c, frame, rod), frame, s, rod_rates, None,
                               ratio if parallel and not rod.full else None, origin=c,
                               q_rate=q_rate))
    return LimbKinematics(q, s, a, L, jq, bodies, conditions, regular, real, frame)


def joint_limits(limb: LimbSpec, lk: LimbKinematics, R: ca.SX, s0: Sequence[float],
                 R0: ca.DM, F0: ca.DM | None = None) -> list[tuple[str, ca.SX, str]]:
    """The margins of a limb's passive-joint limits (`LimbKinematics.limits`): >= 0 within.

    A cone (a spherical or universal joint; docs/robots.md section 2.2) is about the limb's
    direction at the home pose, s0, fixed in the body that holds the joint's socket: the base
    (fixed frame), the crank (its frame F) or the platform (R): the margin is
    cos(angle) - cos(cone) = s.n - cos(cone), n = s0, F F0^T s0 or R R0^T s0. A range [lo, hi]
    of a revolute angle theta gives theta - lo and hi - theta: at the base (prismatic and slider
    limbs) theta is the turn of s about u from s0; at a planar limb's elbow it is the angle
    from the crank's direction r to the link's s about the normal (0: stretched).

    Parameters
    ----------
    limb : LimbSpec
        Its ``base_cone``, ``elbow_cone``, ``platform_cone``, ``base_range``, ``elbow_range``.
    lk : LimbKinematics
        Its kinematics for the pose (`limb_kinematics`).
    R : casadi.SX, 3 x 3
        The platform rotation of that pose.
    s0 : sequence of 3 float
        The limb's s at the home pose.
    R0 : casadi.DM, 3 x 3
        The platform rotation at the home pose.
    F0 : casadi.DM, 3 x 3, optional
        A rotary limb's crank frame at the home pose.

    Returns
    -------
    list of (str, casadi.SX, str)
        (field, margin, reason).

    Examples
    --------
    A 6-RSS whose rods may lean 0.05 rad from their home directions at the platform: at home
    the margin is 1 - cos(0.05), beyond it negative.

    >>> import dataclasses, math
    >>> import casadi as ca
    >>> from importlib import resources
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.joints import joint_limits, limb_kinematics
    >>> path = resources.files("prm_sync.examples") / "robots" / "6rss.toml"
    >>> desc = description.load(str(path))
    >>> limb = dataclasses.replace(desc.limbs[0], platform_cone=0.05)
    >>> X = ca.SX.sym("X", 6)
    >>> p, R = pipeline.pose(desc, X)
    >>> lk = limb_kinematics(limb, p, R)
    >>> at = ca.Function("at", [X], [lk.s, R, lk.bodies[0].R])
    >>> s0, R0, F0 = at(desc.home())
    >>> (field, margin, reason), = joint_limits(limb, lk, R, list(s0.full().ravel()), R0, F0)
    >>> f = ca.Function("margin", [X], [margin])
    >>> field, abs(float(f(desc.home())) - (1 - math.cos(0.05))) < 1e-15
    ('platform_cone', True)
    >>> float(f([0.0, 0.0, 0.26, 0.12, 0.0, 0.0])) < 0      # the platform rolled 0.12 rad
    True
    """
    s = lk.s
    n0 = ca.DM(list(s0))
    out: list[tuple[str, ca.SX, str]] = []

    def cone(field: str, value: float | None, n: ca.SX | ca.DM, where: str) -> None:
        if value is not None:
            out.append((field, ca.dot(s, n) - math.cos(value), f"the limb leaves the cone of "
                        f"its joint at the {where} (more than {value:.4g} rad from its "
                        "direction at the home pose)"))

    def angle_range(field: str, value: tuple[float, float] | None, theta: ca.SX,
                    what: str) -> None:
        if value is not None:
            lo, hi = value
            out.append((field, theta - lo, f"{what} is below {lo:.4g} rad"))
            out.append((field, hi - theta, f"{what} is above {hi:.4g} rad"))
    cone("base_cone", limb.base_cone, n0, "base")
    if limb.elbow_cone is not None:
        assert F0 is not None and lk.bodies[0].R is not None  # a rotary limb's crank
        cone("elbow_cone", limb.elbow_cone, lk.bodies[0].R @ (F0.T @ n0), "elbow")
    cone("platform_cone", limb.platform_cone, R @ (R0.T @ n0), "platform")
    if limb.base_range is not None:
        u = ca.DM(list(_given(limb.base_axis, limb, "base_axis")))
        angle_range("base_range", limb.base_range,
                    ca.atan2(ca.dot(u, ca.cross(n0, s)), ca.dot(n0, s)),
                    "the base revolute's turn from its home pose")
    if limb.elbow_range is not None:
        u = ca.DM(list(_given(limb.base_axis, limb, "base_axis")))
        assert lk.bodies[0].R is not None
        r = lk.bodies[0].R[:, 1]
        angle_range("elbow_range", limb.elbow_range,
                    ca.atan2(ca.dot(u, ca.cross(r, s)), ca.dot(r, s)),
                    "the elbow's angle (from the crank to the link)")
    return out
