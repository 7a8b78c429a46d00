"""Robot descriptions: the mechanism of a parallel robot in TOML, read into frozen dataclasses.

A description says what the mechanism is (task coordinates, platform pose, limbs, bodies,
gravity, limits); the configuration (robotconfig/robot.toml) keeps the gains and the scenario.
The format is documented in docs/robots.md; examples are in examples/robots/.

Every error is a DescriptionError whose message names the file, the limb (when there is one),
the field and the reason, e.g.

    examples/robots/x.toml: limb '2': field 'type' = 'RPX': unknown joint type (known: RPU, ...)

The reader checks what can be checked without the symbolic model (types, sizes, signs, names,
the expressions' symbols). That the joints close the loop for the platform pose is checked when
the model is built (codegen.pipeline), with the same kind of error.
"""

from __future__ import annotations

import difflib
import hashlib
import keyword
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

import casadi as ca

from prm_sync.config import Body, ConfigError, RobotConfig, read_toml
from prm_sync.names import problem as names_problem
from prm_sync.theta_layout import (
    ACTUATOR,
    DAMPING,
    FULL,
    PRINCIPAL,
    RATIO_MAX,
    THETA_MAX,
    TRANSMISSIONS,
    body_is_full,
    merge_limb,
)

from . import expressions
from .errors import DescriptionError as DescriptionError
from .errors import DescriptionFileError
from .joints import LIMB_TYPES, LimbType

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Coordinate:
    """A task coordinate of a description.

    Parameters
    ----------
    name, unit : str
        E.g. "z" and "m".
    lower, upper : float
        The workspace bounds used for checks and random states.
    home : float
        The home pose's value.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> desc.coordinates[0]
    Coordinate(name='z', unit='m', lower=0.65, upper=0.85, home=0.75)
    """
    name: str
    unit: str
    lower: float  # workspace bounds used for checks and random states
    upper: float
    home: float


@dataclass(frozen=True)
class BodySpec:
    """A rigid body of a description.

    Parameters
    ----------
    name : str
        E.g. "platform", "lower_1".
    mass : float
        kg.
    inertia : tuple of 3 float
        Principal Ixx, Iyy, Izz at the centre of mass (kg m^2).
    com : float or tuple of 3 float
        The centre of mass: along the limb (see `prm_sync.codegen.joints`), or a 3-vector in
        the platform frame (m).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> desc.platform.name, desc.platform.mass == config.load().platform.mass
    ('platform', True)
    """
    name: str  # e.g. "platform", "lower_1"
    mass: float
    inertia: tuple[float, float, float]  # Ixx, Iyy, Izz at the centre of mass (body frame)
    com: Any  # float along the limb (see joints), or a 3-vector (platform; full bodies)
    #: the products of inertia (Ixy, Ixz, Iyz) at the centre of mass, body frame (kg m^2)
    products: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: ten parameters (m, m c, the inertia about the body frame's origin) instead of four
    full: bool = False

    @property
    def n_parameters(self) -> int:
        """4 (m and the principal inertias), or 10 for a full body (`parameters`)."""
        return 10 if self.full else 4

    def parameters(self) -> tuple[float, ...]:
        """This body's entries of theta (`Description.theta_names`).

        Four: (m, Ixx, Iyy, Izz) at the centre of mass. Ten, for a full body: (m, m cx, m cy,
        m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz), the first moment and the inertia tensor about the
        body frame's origin (Pinocchio's order of dynamic parameters), I_o = I_c + m (c.c 1 -
        c c^T) with c the centre of mass in the body frame.

        Returns
        -------
        tuple of float

        Examples
        --------
        >>> from prm_sync.codegen.description import BodySpec
        >>> b = BodySpec("upper_1", 2.0, (0.1, 0.1, 0.01), (0.0, 0.0, -0.5), full=True)
        >>> b.parameters()                    # Ixx about the origin: 0.1 + 2 * 0.5^2
        (2.0, 0.0, 0.0, -1.0, 0.6, 0.0, 0.6, 0.0, 0.0, 0.01)
        """
        if not self.full:
            return (self.mass, *self.inertia)
        c = tuple(float(v) for v in self.com)
        m = self.mass
        Ixx, Iyy, Izz = self.inertia
        Ixy, Ixz, Iyz = self.products
        cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
        return (m, m * c[0], m * c[1], m * c[2],
                Ixx + m * (cc - c[0] * c[0]), Ixy - m * c[0] * c[1],
                Iyy + m * (cc - c[1] * c[1]), Ixz - m * c[0] * c[2],
                Iyz - m * c[1] * c[2], Izz + m * (cc - c[2] * c[2]))


@dataclass(frozen=True)
class ActuatorSpec:
    """A limb's actuator: its transmission, rotor inertia and friction (docs/robots.md).

    The joint force tau_a (N) drives the actuated coordinate q through a transmission of
    ratio k (motor rad per unit of q: 2 pi / lead for a ball screw, the given ratio for a
    gear, 1 for a direct drive); the motor torque is tau_a / k. The rotor inertia J adds
    J k^2 to the inertia the actuator sees (a direct drive's ``moving_mass`` adds itself).
    The friction force at the joint is f = Fv qdot + Fc sign(qdot) + Fo. For a rotary
    limb q is an angle: k is motor rad per joint rad, tau_a and f are torques (N m), Fv is in
    N m s/rad and J k^2 in kg m^2.

    Parameters
    ----------
    transmission : str
        "direct", "screw" or "gear".
    ratio : float
        k (rad/m for a screw; 1 for direct).
    inertia : float
        The rotor inertia (kg m^2), or a direct drive's moving mass (kg).
    viscous, coulomb, offset : float
        Fv (N s/m), Fc (N), Fo (N) at the joint.

    Examples
    --------
    >>> import math
    >>> from prm_sync.codegen.description import ActuatorSpec
    >>> a = ActuatorSpec("screw", 2 * math.pi / 0.005, 2e-5, 40.0, 8.0, 0.0)
    >>> round(a.inertia * a.ratio ** 2, 2)              # the reflected inertia, kg
    31.58
    """
    transmission: str = "direct"
    ratio: float = 1.0
    inertia: float = 0.0
    viscous: float = 0.0
    coulomb: float = 0.0
    offset: float = 0.0

    def parameters(self) -> tuple[float, float, float, float]:
        """This actuator's entries of theta.

        Returns
        -------
        tuple of 4 float
            (Ia, Fv, Fc, Fo): kg m^2 (kg for a direct drive), N s/m, N, N.

        Examples
        --------
        >>> from prm_sync.codegen.description import ActuatorSpec
        >>> ActuatorSpec("gear", 50.0, 1e-4, 20.0, 5.0, 0.5).parameters()
        (0.0001, 20.0, 5.0, 0.5)
        """
        return (self.inertia, self.viscous, self.coulomb, self.offset)


@dataclass(frozen=True)
class LimbSpec:
    """A limb of a description: its joint types, points, axes, stroke and two bodies.

    Parameters
    ----------
    name : str
    type : LimbType
        One of `prm_sync.codegen.joints.LIMB_TYPES`.
    base : tuple of 3 float
        The base joint centre (sliders: the slider origin), fixed frame (m).
    platform : tuple of 3 float
        The platform joint centre, platform frame (m).
    base_axis, platform_axis : tuple of 3 float or None
        Unit axes of an R or U joint at the base (or slider) and at the platform.
    slider_axis : tuple of 3 float or None
        Unit axis of the slider, fixed frame (PRS, PUS).
    length : float or None
        The link length (PRS, PUS), or the rod's or link's length (rotary limbs; m).
    branch : float
        +1 or -1: the root of the slider's quadratic (PRS, PUS), or the crank's working mode
        (rotary limbs, `prm_sync.codegen.joints`).
    stroke : tuple of 2 float
        The accepted range of the actuated coordinate (m; rad for rotary limbs).
    bodies : tuple of BodySpec
        The limb's bodies, base side first (`prm_sync.codegen.joints.LimbType.roles`).
    force_max : float, optional
        The actuator's force limit (N, N m for rotary limbs; inf: none): a simulation stops when
        abs(tau_a) of this limb exceeds it (default the description's ``[limits]
        force_max``, else 1e5).
    actuator : ActuatorSpec, optional
        Its transmission, rotor inertia and friction (None: an ideal force source).
    damping : tuple of 2 float, optional
        Viscous friction of its passive joints at the base (or slider) and at the platform
        (N m s/rad, on their relative angular velocity; None: none).
    arm : float, optional
        A rotary limb's crank length (m).
    arm_axis : tuple of 3 float, optional
        A rotary limb's crank direction at q = 0 (unit, fixed frame, perpendicular to
        base_axis).
    width : float, optional
        A Delta limb's parallelogram width (m): its rods' ends are +-width/2 along base_axis.
    elbow_axis : tuple of 3 float, optional
        A RUS limb's universal joint's first axis, fixed in the crank, at q = 0 (unit, fixed
        frame; default the crank axis).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> limb = desc.limbs[1]
    >>> limb.name, limb.type.name, limb.stroke == tuple(config.load().limits.stroke)
    ('2', 'RPU', True)
    """
    name: str
    type: LimbType
    base: tuple[float, float, float]  # base joint centre (sliders: slider origin), fixed frame
    platform: tuple[float, float, float]  # platform joint centre, platform frame
    base_axis: tuple[float, float, float] | None  # unit; R or U at the base / slider
    platform_axis: tuple[float, float, float] | None  # unit, platform frame; R or U there
    slider_axis: tuple[float, float, float] | None  # unit, fixed frame (PRS, PUS)
    length: float | None  # link length (PRS, PUS)
    branch: float  # +1 or -1: the root of the slider's quadratic (PRS, PUS)
    stroke: tuple[float, float]  # accepted actuated-coordinate range
    bodies: tuple[BodySpec, ...]  # base side first (LimbType.roles)
    force_max: float = 1e5  # the actuator's force limit (N); inf: none
    #: the actuator's transmission and friction (None: an ideal force source)
    actuator: ActuatorSpec | None = None
    #: viscous friction of the passive joints at the base (or slider) and at the platform,
    #: N m s/rad on their relative angular velocity (None: none)
    damping: tuple[float, float] | None = None
    #: a rotary limb's crank length (m) and its unit direction at q = 0 (fixed frame,
    #: perpendicular to base_axis); None for other limbs
    arm: float | None = None
    arm_axis: tuple[float, float, float] | None = None
    #: a Delta limb's parallelogram width (m); its platform_axis is the rods' offset
    #: direction at the platform (platform frame), R0^T base_axis from the constant rotation
    width: float | None = None
    #: a RUS limb's universal joint's first axis at the elbow, fixed in the crank: its
    #: direction at q = 0 (unit, fixed frame; None: the crank axis base_axis)
    elbow_axis: tuple[float, float, float] | None = None
    #: the passive joints' limits (docs/robots.md section 2.2), rad: a spherical or
    #: universal joint's cone half-angle about the limb's home direction at the base, the
    #: elbow (rotary limbs) and the platform; the angle range of a revolute at the base
    #: (prismatic and slider limbs) and of a planar limb's elbow; None: no limit
    base_cone: float | None = None
    elbow_cone: float | None = None
    platform_cone: float | None = None
    base_range: tuple[float, float] | None = None
    elbow_range: tuple[float, float] | None = None


@dataclass(frozen=True)
class Description:
    """A parallel robot's mechanism (docs/robots.md): coordinates, pose, limbs, bodies.

    Parameters
    ----------
    name, source : str
        The robot's name and the description's file.
    coordinates : tuple of Coordinate
        The task coordinates X.
    defines : tuple of (str, str)
        Intermediate names and their expressions, in order.
    position : tuple of 3 str
        The platform position p(X) (m).
    rotation : tuple of (str, str) or None
        R = R_a1(e1) R_a2(e2) ... (intrinsic; axis, angle expression); () for none (R = 1).
    matrix : tuple of 3 tuples of 3 str or None
        Or R given entry by entry.
    platform : BodySpec
    limbs : tuple of LimbSpec
    gravity : tuple of 3 float
        m/s^2, fixed frame.
    cond_max : float
        The largest condition number accepted.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> desc.name, desc.n_x, desc.n_q, desc.coordinate_names
    ('2RPU-2SPR', 3, 4, ('z', 'alpha', 'beta'))
    """
    name: str
    source: str
    coordinates: tuple[Coordinate, ...]
    defines: tuple[tuple[str, str], ...]  # intermediate names, in order
    position: tuple[str, str, str]  # p(X)
    rotation: tuple[tuple[str, str], ...] | None  # R = R_a1(e1) R_a2(e2) ... (intrinsic)
    matrix: tuple[tuple[str, str, str], ...] | None  # or R given entry by entry
    platform: BodySpec
    limbs: tuple[LimbSpec, ...]
    gravity: tuple[float, float, float]
    cond_max: float
    #: [pose] from_rotation = true: emit the sensor map X = f(R, z) of a pose X = [z, a, b]
    #: with R = Rx(a) Ry(b) and p_z = z (the 2RPU-2SPR's prm_pose_from_rotation).
    from_rotation: bool = False
    #: the width w of the controllers' smooth Coulomb friction, Fc tanh(qdot / w) (units of
    #: q per s; the plant has Fc sign(qdot))
    coulomb_width: float = 1e-3

    @property
    def has_actuators(self) -> bool:
        """Whether theta has actuator parameters (Ia, Fv, Fc, Fo per limb), as when some limb
        has an ``actuator``."""
        return any(limb.actuator is not None for limb in self.limbs)

    @property
    def has_damping(self) -> bool:
        """Whether theta has passive-joint damping (Db, Dp per limb), as when a limb has it."""
        return any(limb.damping is not None for limb in self.limbs)

    def actuators(self) -> tuple[ActuatorSpec, ...]:
        """Every limb's actuator (an ideal one where a limb has none).

        Returns
        -------
        tuple of ActuatorSpec
            In the limbs' order.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> desc.actuators()[0].transmission, desc.actuators()[0].parameters()
        ('direct', (0.0, 0.0, 0.0, 0.0))
        >>> desc.has_actuators
        False
        """
        return tuple(limb.actuator or ActuatorSpec() for limb in self.limbs)

    def parameter_blocks(self) -> tuple[tuple[str, str, int, int], ...]:
        """The blocks of theta: (name, kind, start, size), kind "principal" (4), "full" (10),
        "actuator" (4) or "damping" (2); names are bodies' or limbs'.

        Returns
        -------
        tuple of (str, str, int, int)

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> desc.parameter_blocks()[:2]
        (('platform', 'principal', 0, 4), ('lower_1', 'principal', 4, 4))
        """
        out: list[tuple[str, str, int, int]] = []
        k = 0
        for b in self.bodies():
            out.append((b.name, "full" if b.full else "principal", k, b.n_parameters))
            k += b.n_parameters
        if self.has_actuators:
            for limb in self.limbs:
                out.append((limb.name, "actuator", k, len(ACTUATOR)))
                k += len(ACTUATOR)
        if self.has_damping:
            for limb in self.limbs:
                out.append((limb.name, "damping", k, len(DAMPING)))
                k += len(DAMPING)
        return tuple(out)

    def _entries(self) -> list[tuple[str, str, float]]:
        """(name, kind, value) of every entry of theta, in order."""
        out: list[tuple[str, str, float]] = []
        for b in self.bodies():
            for (p, kind), v in zip(FULL if b.full else PRINCIPAL, b.parameters()):
                out.append((f"{p}_{b.name}", kind, v))
        if self.has_actuators:
            for limb, act in zip(self.limbs, self.actuators()):
                for (p, kind), v in zip(ACTUATOR, act.parameters()):
                    out.append((f"{p}_{limb.name}", kind, v))
        if self.has_damping:
            for limb in self.limbs:
                for (p, kind), v in zip(DAMPING, limb.damping or (0.0, 0.0)):
                    out.append((f"{p}_{limb.name}", kind, v))
        return out

    @property
    def theta_kinds(self) -> tuple[str, ...]:
        """What each entry of theta is, "mass", "inertia" (principal, at the centre of mass),
        "first_moment", "inertia_origin" (a diagonal entry about the body frame's origin),
        "product", "actuator_inertia", "viscous", "coulomb", "offset" or "damping".
        """
        return tuple(k for _, k, _ in self._entries())

    @property
    def n_x(self) -> int:
        """The number of task coordinates.
        """
        return len(self.coordinates)

    @property
    def n_q(self) -> int:
        """The number of limbs (actuated coordinates).
        """
        return len(self.limbs)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """The names of the task coordinates, in order.
        """
        return tuple(c.name for c in self.coordinates)

    def bodies(self) -> tuple[BodySpec, ...]:
        """Every body in the order that fixes theta: the platform, then each limb's bodies.

        Returns
        -------
        tuple of BodySpec

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> [b.name for b in desc.bodies()][:3]
        ['platform', 'lower_1', 'upper_1']
        """
        return (self.platform,) + tuple(b for limb in self.limbs for b in limb.bodies)

    @property
    def theta_names(self) -> tuple[str, ...]:
        """The names of the standard parameters: per body of `bodies` [m, Ixx, Iyy, Izz] (a
        full body: [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]), then per limb the
        actuator's [Ia, Fv, Fc, Fo] and the passive joints' [Db, Dp] if any limb has them.
        """
        return tuple(n for n, _, _ in self._entries())

    def theta(self) -> Any:
        """The standard parameters of the description's bodies.

        Returns
        -------
        ndarray, shape (n_theta,)
            kg, kg m and kg m^2 (and the actuators' units, `ActuatorSpec`), in the order of
            `theta_names`.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> desc.theta().shape, desc.theta_names[0]
        ((36,), 'm_platform')
        """
        import numpy as np

        return np.array([v for _, _, v in self._entries()], dtype=float)

    def home(self) -> tuple[float, ...]:
        """The home pose.

        Returns
        -------
        tuple of float
            One value per task coordinate.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> desc.home()
        (0.75, 0.0, 0.0)
        """
        return tuple(c.home for c in self.coordinates)

    def digest(self) -> str:
        """A short hash of the whole description (16 hex digits).

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> len(desc.digest())
        16
        """
        return hashlib.sha256(repr(self).encode()).hexdigest()[:16]


# --------------------------------------------------------------------------------------------

class _Reader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, reason: str, *, limb: str | None = None,
             value: Any = None, has_value: bool | None = None) -> DescriptionError:
        return DescriptionError(self.source, field, reason, limb=limb, value=value,
                                has_value=value is not None if has_value is None else has_value)

    def table(self, data: Any, field: str, known: tuple[str, ...], *,
              limb: str | None = None) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(field, "expected a table", limb=limb, value=data)
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                name = f"{field}.{key}" if field else key
                raise self.fail(name, f"unknown key{hint} (known: {', '.join(known)})",
                                limb=limb)
        return data

    def name(self, kind: str, value: Any, field: str) -> None:
        """A name of one of the documented character sets (prm_sync.names.RULES), else the
        error; the value is shown escaped, so a hostile one cannot garble the message."""
        why = names_problem(kind, value)
        if why is not None:
            shown = value if not isinstance(value, str) or len(value) <= 80 else (
                value[:80] + "...")
            raise self.fail(field, why, value=shown, has_value=True)

    def get(self, data: dict[str, Any], key: str, field: str, *, limb: str | None = None) -> Any:
        if key not in data:
            raise self.fail(field, "missing", limb=limb)
        return data[key]

    def number(self, value: Any, field: str, *, limb: str | None = None,
               positive: bool = False, nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise self.fail(field, "expected a finite number", limb=limb, value=value)
        if positive and not value > 0:
            raise self.fail(field, "must be positive", limb=limb, value=value)
        if nonnegative and not value >= 0:
            raise self.fail(field, "must be non-negative", limb=limb, value=value)
        return float(value)

    def vector(self, value: Any, field: str, *, limb: str | None = None, n: int = 3
               ) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(field, f"expected a list of {n} numbers", limb=limb, value=value)
        return tuple(self.number(v, field, limb=limb) for v in value)

    def point(self, value: Any, field: str, *, limb: str | None = None) -> Vec3:
        """[x, y, z], or {radius, angle_deg, z} on a circle about the z axis."""
        if isinstance(value, dict):
            self.table(value, field, ("radius", "angle_deg", "z"), limb=limb)
            r = self.number(self.get(value, "radius", f"{field}.radius", limb=limb),
                            f"{field}.radius", limb=limb, nonnegative=True)
            ang = self.number(self.get(value, "angle_deg", f"{field}.angle_deg", limb=limb),
                              f"{field}.angle_deg", limb=limb)
            z = self.number(value.get("z", 0.0), f"{field}.z", limb=limb)
            return (*_on_circle(r, ang), z)
        return _three(self.vector(value, field, limb=limb))

    def axis(self, value: Any, field: str, *, limb: str | None = None) -> Vec3:
        """A unit vector: [x, y, z] (normalised) or {angle_deg} (horizontal)."""
        if isinstance(value, dict):
            self.table(value, field, ("angle_deg",), limb=limb)
            ang = self.number(self.get(value, "angle_deg", f"{field}.angle_deg", limb=limb),
                              f"{field}.angle_deg", limb=limb)
            return (*_on_circle(1.0, ang), 0.0)
        v = _three(self.vector(value, field, limb=limb))
        n = math.sqrt(sum(c * c for c in v))
        if n < 1e-12:
            raise self.fail(field, "an axis must not be the zero vector", limb=limb, value=value)
        return v if abs(n - 1.0) < 1e-15 else (v[0] / n, v[1] / n, v[2] / n)

    def expression(self, text: Any, field: str, names: set[str], *,
                   limb: str | None = None) -> str:
        try:
            expressions.parse(text, {n: ca.SX.sym(n) for n in names})
        except expressions.ExpressionError as exc:
            raise self.fail(field, str(exc), limb=limb, value=text) from None
        return str(text)  # parse accepts only a str

    def body(self, data: Any, field: str, name: str, *, limb: str | None = None,
             com_kind: str = "limb", full: bool = False) -> BodySpec:
        """A body: mass, inertia (3 principal values, 6 [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] or a
        3 x 3 tensor at the centre of mass, body frame), com and ``parameters``; ``full``:
        the description's default of ten parameters."""
        if data is None:
            raise self.fail(field, "missing: a body needs mass, inertia and com", limb=limb)
        self.table(data, field, ("mass", "inertia", "com", "parameters"), limb=limb)
        mass = self.number(self.get(data, "mass", f"{field}.mass", limb=limb),
                           f"{field}.mass", limb=limb, positive=True)
        raw = self.get(data, "inertia", f"{field}.inertia", limb=limb)
        f_in = f"{field}.inertia"
        products = (0.0, 0.0, 0.0)
        if isinstance(raw, list) and raw and all(isinstance(row, list) for row in raw):
            rows = [self.vector(row, f_in, limb=limb) for row in raw]
            if len(rows) != 3:
                raise self.fail(f_in, "expected a 3 x 3 tensor", limb=limb, value=raw)
            if any(abs(rows[i][j] - rows[j][i]) > 1e-12 * max(abs(v) for r in rows for v in r)
                   for i in range(3) for j in range(i)):
                raise self.fail(f_in, "an inertia tensor must be symmetric", limb=limb,
                                value=raw)
            inertia = (rows[0][0], rows[1][1], rows[2][2])
            products = (rows[0][1], rows[0][2], rows[1][2])
        elif isinstance(raw, list) and len(raw) == 6:
            six = self.vector(raw, f_in, limb=limb, n=6)
            inertia, products = _three(six[:3]), _three(six[3:])
        else:
            if isinstance(raw, list) and len(raw) != 3:
                raise self.fail(f_in, "expected 3 principal inertias, 6 values [Ixx, Iyy, "
                                "Izz, Ixy, Ixz, Iyz] or a 3 x 3 tensor", limb=limb, value=raw)
            inertia = _three(self.vector(raw, f_in, limb=limb))
        tensor = [[inertia[0], products[0], products[1]],
                  [products[0], inertia[1], products[2]],
                  [products[1], products[2], inertia[2]]]
        import numpy as np

        eig = np.linalg.eigvalsh(np.array(tensor))
        if any(products) and not eig[0] > 0:
            raise self.fail(f_in, "the inertia tensor must be positive definite (its "
                            f"principal moments are {', '.join(f'{v:.6g}' for v in eig)})",
                            limb=limb, value=raw)
        if not any(products) and any(v <= 0 for v in inertia):
            raise self.fail(f_in, "principal inertias must be positive",
                            limb=limb, value=raw)
        a, b, c = (float(v) for v in eig) if any(products) else inertia
        slack = 1e-12 * max(a, b, c) if any(products) else 0.0  # rounding of eigvalsh
        if a + b < c - slack or b + c < a - slack or a + c < b - slack:
            raise self.fail(f_in, "principal inertias violate the triangle "
                            "inequality", limb=limb, value=raw)
        kind = data.get("parameters", "full" if full else None)
        if kind not in (None, "principal", "full"):
            raise self.fail(f"{field}.parameters", "expected \"principal\" (4: m and the "
                            "principal inertias) or \"full\" (10: m, m c and the inertia "
                            "tensor)", limb=limb, value=kind)
        com: float | tuple[float, ...]
        raw_com = data.get("com", 0.0 if com_kind == "limb" else [0.0, 0.0, 0.0])
        if com_kind == "limb" and "com" not in data:
            raise self.fail(f"{field}.com", "missing", limb=limb)
        vector_com = isinstance(raw_com, list)
        is_full = body_is_full(raw, raw_com, kind, limb=com_kind == "limb", default=full)
        if kind == "principal" and any(products):
            raise self.fail(f"{field}.parameters", "a body with products of inertia needs "
                            "\"full\" (ten) parameters", limb=limb, value=kind)
        if kind == "principal" and com_kind == "limb" and vector_com:
            raise self.fail(f"{field}.parameters", "a limb body whose centre of mass is off "
                            "the limb axis (com a vector) needs \"full\" (ten) parameters",
                            limb=limb, value=kind)
        if com_kind == "limb" and not vector_com:
            com = self.number(raw_com, f"{field}.com", limb=limb)
        else:
            com = self.vector(raw_com, f"{field}.com", limb=limb)
        body = BodySpec(name, mass, inertia, com, products, is_full)
        if is_full and not a + b > c:  # flat: the pseudo-inertia is singular
            raise self.fail(f_in, "a ten-parameter body's principal moments must satisfy the "
                            "triangle inequality strictly (a flat body's pseudo-inertia is "
                            "singular; the plant needs it positive definite)", limb=limb,
                            value=raw)
        # (a full limb body's com along the limb becomes a vector of its length later)
        pars = (replace(body, com=(0.0, 0.0, com)) if is_full and not isinstance(com, tuple)
                else body).parameters()
        if not all(math.isfinite(v) and abs(v) <= THETA_MAX for v in pars):
            shown = ", ".join(f"{v:.3g}" for v in pars)
            raise self.fail(field, f"its parameters (mass, inertia, and for ten parameters m c "
                            f"and the inertia about the frame's origin) must be within "
                            f"{THETA_MAX:g} in magnitude: got {shown}", limb=limb)
        return body


def _on_circle(r: float, angle_deg: float) -> tuple[float, float]:
    phi = math.radians(angle_deg)
    c, s = math.cos(phi), math.sin(phi)
    return (0.0 if abs(c) < 1e-15 else r * c,  # exact zeros stay sparse
            0.0 if abs(s) < 1e-15 else r * s)


_T = TypeVar("_T")
Vec3 = tuple[float, float, float]


def _three(v: tuple[_T, ...]) -> tuple[_T, _T, _T]:
    """A tuple checked to have 3 items (by the reader before) as the type says."""
    a, b, c = v
    return (a, b, c)


def _two(v: tuple[_T, ...]) -> tuple[_T, _T]:
    a, b = v
    return (a, b)


_TOP = ("name", "coordinates", "pose", "platform", "limb_defaults", "limbs", "gravity",
        "limits", "dynamics")
_LIMB = ("name", "type", "base", "platform", "base_axis", "platform_axis", "slider_axis",
         "length", "branch", "stroke", "force_max", "lower", "upper", "slider", "link",
         "actuator", "base_damping", "platform_damping", "arm", "arm_axis", "crank", "rod",
         "width", "elbow_axis", "rod_a", "rod_b", "base_cone", "elbow_cone", "platform_cone",
         "base_range", "elbow_range")
#: every body role of the joint library (a limb may give only its type's)
_ROLES = ("lower", "upper", "slider", "link", "crank", "rod", "rod_a", "rod_b")
_ACTUATOR = ("transmission", "lead", "ratio", "rotor_inertia", "moving_mass", "viscous",
             "coulomb", "offset")


def from_dict(data: dict[str, Any], source: str = "<description>") -> Description:
    """Check parsed description data and make the `Description`.

    The format is in docs/robots.md; examples/robots/ has three robots.

    Parameters
    ----------
    data : dict
        The description as parsed from TOML.
    source : str, optional
        Its name, for messages.

    Returns
    -------
    Description

    Raises
    ------
    DescriptionError
        For an unknown or missing key, or a bad value: the message names the limb, field,
        value and reason.

    Examples
    --------
    >>> from prm_sync.codegen.description import DescriptionError, from_dict
    >>> try:
    ...     from_dict({"name": ""}, "robot.toml")
    ... except DescriptionError as exc:
    ...     print(exc.field, "-", exc.reason)
    name - expected a non-empty string
    """
    r = _Reader(source)
    r.table(data, "", _TOP)
    name = r.get(data, "name", "name")
    if not isinstance(name, str) or not name:
        raise r.fail("name", "expected a non-empty string", value=name)
    r.name("robot", name, "name")

    # Task coordinates.
    raw = r.get(data, "coordinates", "coordinates")
    if not isinstance(raw, list) or not raw:
        raise r.fail("coordinates", "expected an array of tables [[coordinates]]", value=raw)
    coords: list[Coordinate] = []
    for k, c in enumerate(raw):
        f = f"coordinates[{k}]"
        r.table(c, f, ("name", "unit", "range", "home"))
        cname = r.get(c, "name", f"{f}.name")
        r.name("coordinate", cname, f"{f}.name")
        if not isinstance(cname, str) or not cname.isidentifier() or keyword.iskeyword(
                cname) or cname in (
                *expressions.FUNCTIONS, *expressions.CONSTANTS):
            raise r.fail(f"{f}.name", "expected an identifier that is not a function or "
                         "constant name", value=cname)
        if cname in [x.name for x in coords]:
            raise r.fail(f"{f}.name", "duplicate coordinate name", value=cname)
        unit = c.get("unit", "")
        r.name("unit", unit, f"{f}.unit")
        lo, hi = r.vector(r.get(c, "range", f"{f}.range"), f"{f}.range", n=2)
        if not lo < hi:
            raise r.fail(f"{f}.range", "expected [lower, upper] with lower < upper",
                         value=[lo, hi])
        home = r.number(c.get("home", 0.5 * (lo + hi)), f"{f}.home")
        if not lo <= home <= hi:
            raise r.fail(f"{f}.home", f"outside the range [{lo}, {hi}]", value=home)
        coords.append(Coordinate(cname, unit, lo, hi, home))
    names = {c.name for c in coords}

    # Platform pose.
    pose = r.table(r.get(data, "pose", "pose"), "pose",
                   ("define", "position", "rotation", "matrix", "from_rotation"))
    defines = []
    raw_def = pose.get("define", {})
    r.table(raw_def, "pose.define", tuple(raw_def) if isinstance(raw_def, dict) else ())
    for dname, text in raw_def.items():
        f = f"pose.define.{dname}"
        r.name("coordinate", dname, "pose.define")
        if not dname.isidentifier() or keyword.iskeyword(dname) or dname in names or dname in (
                *expressions.FUNCTIONS, *expressions.CONSTANTS):
            raise r.fail(f, "a definition needs a new identifier (not a coordinate, "
                         "function or constant)")
        defines.append((dname, r.expression(text, f, names)))
        names.add(dname)
    position = r.get(pose, "position", "pose.position")
    if not isinstance(position, list) or len(position) != 3:
        raise r.fail("pose.position", "expected 3 expressions [x, y, z]", value=position)
    position = tuple(r.expression(t, f"pose.position[{k}]", names)
                     for k, t in enumerate(position))
    rotation: tuple[tuple[str, str], ...] | None = None
    matrix: tuple[tuple[str, str, str], ...] | None = None
    if "rotation" in pose and "matrix" in pose:
        raise r.fail("pose.rotation", "give either rotation (a product of elementary "
                     "rotations) or matrix (3x3 expressions), not both (neither: R = 1)")
    if "matrix" not in pose and "rotation" not in pose:
        rotation = ()  # the platform does not turn: R = 1
    elif "rotation" in pose:
        raw_rot = pose["rotation"]
        if not isinstance(raw_rot, list) or not raw_rot:
            raise r.fail("pose.rotation", "expected a list of [axis, angle] pairs",
                         value=raw_rot)
        rot = []
        for k, item in enumerate(raw_rot):
            f = f"pose.rotation[{k}]"
            if not isinstance(item, list) or len(item) != 2 or item[0] not in AXES:
                raise r.fail(f, "expected [axis, angle] with axis one of x, y, z", value=item)
            rot.append((item[0], r.expression(item[1], f, names)))
        rotation = tuple(rot)
    else:
        raw_m = pose["matrix"]
        if not isinstance(raw_m, list) or len(raw_m) != 3 or any(
                not isinstance(row, list) or len(row) != 3 for row in raw_m):
            raise r.fail("pose.matrix", "expected 3 rows of 3 expressions", value=raw_m)
        matrix = tuple(_three(tuple(r.expression(t, f"pose.matrix[{i}][{j}]", names)
                                    for j, t in enumerate(row))) for i, row in enumerate(raw_m))

    from_rotation = pose.get("from_rotation", False)
    if not isinstance(from_rotation, bool):
        raise r.fail("pose.from_rotation", "expected true or false", value=from_rotation)
    if from_rotation:
        cn = [c.name for c in coords]
        if not (len(cn) == 3 and rotation is not None and len(rotation) == 2
                and [a for a, _ in rotation] == ["x", "y"]
                and [t.strip() for _, t in rotation] == cn[1:]
                and position[2].strip() == cn[0]):
            raise r.fail("pose.from_rotation", "only for coordinates [z, a, b] with rotation "
                         "[[\"x\", \"a\"], [\"y\", \"b\"]] and position[2] = \"z\" (R = Rx(a) "
                         "Ry(b): a = atan2(R32, R22), b = atan2(R13, R11))")

    dyn = r.table(data.get("dynamics", {}), "dynamics", ("inertial", "coulomb_width"))
    inertial = dyn.get("inertial", "principal")
    if inertial not in ("principal", "full"):
        raise r.fail("dynamics.inertial", "expected \"principal\" (4 parameters per body) or "
                     "\"full\" (10)", value=inertial)
    full = inertial == "full"
    coulomb_width = r.number(dyn.get("coulomb_width", 1e-3), "dynamics.coulomb_width",
                             positive=True)
    platform = r.body(data.get("platform"), "platform", "platform", com_kind="platform",
                      full=full)

    limits = r.table(data.get("limits", {}), "limits", ("stroke", "cond_max", "force_max"))
    stroke = None
    if "stroke" in limits:
        stroke = r.vector(limits["stroke"], "limits.stroke", n=2)
    force_max = _force_max(r, limits.get("force_max", 1e5), "limits.force_max")
    cond_max = r.number(limits.get("cond_max", 1e8), "limits.cond_max", positive=True)
    gravity = _three(r.vector(data.get("gravity", [0.0, 0.0, -9.81]), "gravity"))

    defaults = data.get("limb_defaults", {})
    r.table(defaults, "limb_defaults", _LIMB)
    raw_limbs = r.get(data, "limbs", "limbs")
    if not isinstance(raw_limbs, list) or not raw_limbs:
        raise r.fail("limbs", "expected an array of tables [[limbs]]", value=raw_limbs)
    limbs: list[LimbSpec] = []
    for k, raw_limb in enumerate(raw_limbs):
        if not isinstance(raw_limb, dict):
            raise r.fail(f"limbs[{k}]", "expected a table", value=raw_limb)
        limb_name = raw_limb.get("name", str(k + 1))
        if isinstance(limb_name, int) and not isinstance(limb_name, bool):
            limb_name = str(limb_name)  # name = 2
        r.name("limb", limb_name, f"limbs[{k}].name")
        if limb_name in [x.name for x in limbs]:
            raise r.fail("name", "duplicate limb name", limb=limb_name)
        limbs.append(_limb(r, merge_limb(defaults, raw_limb), limb_name, stroke, force_max,
                           full))
    if any(limb.type.chain == "parallelogram" for limb in limbs):
        limbs = _parallelograms(r, limbs, [c.name for c in coords], defines, rotation, matrix)
    if len(limbs) < len(coords):
        raise r.fail("limbs", f"{len(limbs)} actuated limbs cannot drive {len(coords)} task "
                     "coordinates")
    if "coulomb_width" in dyn and not any(limb.actuator is not None for limb in limbs):
        raise r.fail("dynamics.coulomb_width", "no limb has an actuator model (its Coulomb "
                     "friction is what the width smooths): remove it or give an actuator",
                     value=coulomb_width)
    return Description(name, source, tuple(coords), tuple(defines), position, rotation, matrix,
                       platform, tuple(limbs), gravity, cond_max, from_rotation, coulomb_width)


def _parallelograms(r: _Reader, limbs: list[LimbSpec], coordinates: list[str],
                    defines: list[tuple[str, str]], rotation: tuple[tuple[str, str], ...] | None,
                    matrix: tuple[tuple[str, str, str], ...] | None) -> list[LimbSpec]:
    """The Delta limbs with their rods' offset direction at the platform, R0^T u (platform
    frame), from the pose's constant rotation R0; a rotating platform is refused."""
    symbols = {n: ca.SX.sym(n) for n in coordinates}
    X = ca.vertcat(*symbols.values())
    for dname, text in defines:
        symbols[dname] = expressions.parse(text, symbols)
    R = ca.SX.eye(3)
    field = "pose.matrix" if matrix is not None else "pose.rotation"
    if matrix is not None:
        R = ca.vertcat(*[ca.horzcat(*[expressions.parse(t, symbols) for t in row])
                         for row in matrix])
    from .symbolic import rot

    for axis, text in rotation or ():
        R = R @ rot(axis, expressions.parse(text, symbols))
    first = next(limb for limb in limbs if limb.type.chain == "parallelogram")
    moving = [n for k, n in enumerate(coordinates) if ca.depends_on(R, X[k])]
    if moving:
        raise r.fail(field, "a Delta limb's parallelogram keeps the platform from turning: "
                     "the pose's rotation must be constant (give none, or a constant one), "
                     f"but it depends on {', '.join(moving)}", limb=first.name)
    R0 = ca.evalf(ca.substitute(R, X, ca.DM.zeros(X.shape[0]))).full()
    out = []
    for limb in limbs:
        if limb.type.chain == "parallelogram":
            assert limb.base_axis is not None  # the reader's
            e = tuple(float(v) for v in R0.T @ list(limb.base_axis))
            limb = replace(limb, platform_axis=_three(e))
        out.append(limb)
    return out


def _force_max(r: _Reader, value: Any, field: str, limb: str | None = None) -> float:
    """A force limit: positive, inf for none (TOML writes inf)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value == math.inf:
        return math.inf
    return r.number(value, field, limb=limb, positive=True)


def _axial_com(com: float, role: str, slider_axis: Vec3 | None) -> Vec3:
    """A centre of mass given along the limb (docs/robots.md section 2) in the body frame."""
    if role == "slider":
        e = slider_axis or (0.0, 0.0, 1.0)
        return (com * e[0], com * e[1], com * e[2])
    if role == "crank":  # its frame [u, r, u x r]: along r
        return (0.0, com, 0.0)
    return (0.0, 0.0, -com if role == "upper" else com)


def _actuator(r: _Reader, data: Any, name: str) -> ActuatorSpec:
    """A limb's ``actuator`` table (docs/robots.md section 1)."""
    f = "actuator"
    r.table(data, f, _ACTUATOR, limb=name)
    kind = data.get("transmission", "direct")
    if kind not in TRANSMISSIONS:
        close = difflib.get_close_matches(str(kind), list(TRANSMISSIONS), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise r.fail(f"{f}.transmission", f"unknown transmission{hint} (known: "
                     f"{', '.join(TRANSMISSIONS)})", limb=name, value=kind)
    needs = {"direct": (), "screw": ("lead",), "gear": ("ratio",)}[kind]
    for key in ("lead", "ratio"):
        if key in data and key not in needs:
            raise r.fail(f"{f}.{key}", f"not used by a {kind} transmission", limb=name,
                         value=data[key])
    for key in needs:
        if key not in data:
            raise r.fail(f"{f}.{key}", f"missing: a {kind} transmission needs it", limb=name)
    if kind == "direct" and "rotor_inertia" in data:
        raise r.fail(f"{f}.rotor_inertia", "a direct drive has no rotor: give its "
                     "moving_mass (kg) if it is not in the limb's bodies", limb=name)
    if kind != "direct" and "moving_mass" in data:
        raise r.fail(f"{f}.moving_mass", f"for a direct drive; a {kind} transmission's motor "
                     "has a rotor_inertia (kg m^2)", limb=name)
    if kind == "screw":
        ratio = 2 * math.pi / r.number(data["lead"], f"{f}.lead", limb=name, positive=True)
    elif kind == "gear":
        ratio = r.number(data["ratio"], f"{f}.ratio", limb=name, positive=True)
    else:
        ratio = 1.0
    if not ratio <= RATIO_MAX:
        key = "lead" if kind == "screw" else "ratio"
        raise r.fail(f"{f}.{key}", f"a transmission ratio of {ratio:.3g} motor rad per unit "
                     f"of q is beyond {RATIO_MAX:g} (a lead below 2 pi um)", limb=name,
                     value=data[key])
    key = "moving_mass" if kind == "direct" else "rotor_inertia"

    def value(k: str, nonnegative: bool = True) -> float:
        v = r.number(data.get(k, 0.0), f"{f}.{k}", limb=name, nonnegative=nonnegative)
        if not abs(v) <= THETA_MAX:
            raise r.fail(f"{f}.{k}", f"beyond {THETA_MAX:g} in magnitude", limb=name, value=v)
        return v
    return ActuatorSpec(kind, ratio, value(key), value("viscous"), value("coulomb"),
                        value("offset", nonnegative=False))


def _limb(r: _Reader, d: dict[str, Any], name: str,
          stroke: tuple[float, ...] | None, force_max: float, full: bool = False) -> LimbSpec:
    r.table(d, "", _LIMB, limb=name)
    tname = r.get(d, "type", "type", limb=name)
    if tname not in LIMB_TYPES:
        close = difflib.get_close_matches(str(tname), list(LIMB_TYPES), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise r.fail("type", f"unknown joint type{hint} (known: {', '.join(LIMB_TYPES)})",
                     limb=name, value=tname)
    t = LIMB_TYPES[tname]
    base = r.point(r.get(d, "base", "base", limb=name), "base", limb=name)
    platform = r.point(r.get(d, "platform", "platform", limb=name), "platform", limb=name)

    def needed(key: str, need: bool, why: str) -> Vec3 | None:
        if need and key not in d:
            raise r.fail(key, f"missing: {why}", limb=name)
        if not need and key in d:
            raise r.fail(key, f"not used by a {tname} limb", limb=name, value=d[key])
        return r.axis(d[key], key, limb=name) if need else None

    joint = {"R": "the revolute", "U": "the universal joint's first"}
    base_axis = needed("base_axis", t.needs_base_axis,
                       f"{joint.get(t.base, '')} axis at the {'slider' if t.slider else 'base'}"
                       " (fixed frame)")
    platform_axis = needed("platform_axis", t.needs_platform_axis,
                           f"{joint.get(t.platform, '').replace('first', 'platform-side')} "
                           "axis at the platform (platform frame)")
    slider_axis = needed("slider_axis", t.slider, "the direction of the base slider")
    length = branch = None
    arm: float | None = None
    arm_axis: Vec3 | None = None
    width: float | None = None
    elbow_axis: Vec3 | None = None
    if t.rotary:
        assert base_axis is not None  # needed above
        if t.chain == "planar":
            _planar(r, d, name, base, platform, base_axis)
        arm = r.number(r.get(d, "arm", "arm", limb=name), "arm", limb=name, positive=True)
        arm_axis = r.axis(r.get(d, "arm_axis", "arm_axis", limb=name), "arm_axis", limb=name)
        dot = sum(x * y for x, y in zip(base_axis, arm_axis))
        if abs(dot) > 1e-9:
            raise r.fail("arm_axis", "the crank's direction at q = 0 must be perpendicular to "
                         f"the base_axis it turns about (cosine {dot:.3g})", limb=name,
                         value=d["arm_axis"])
        length = r.number(r.get(d, "length", "length", limb=name), "length", limb=name,
                          positive=True)
        branch = r.get(d, "branch", "branch", limb=name)
        if branch not in (1, -1) or isinstance(branch, bool):
            raise r.fail("branch", "expected 1 or -1 (the crank's working mode: the sign of "
                         "its turn about base_axis from the platform point's direction)",
                         limb=name, value=branch)
        for key in ("base_damping", "platform_damping"):
            if key in d:
                raise r.fail(key, f"passive-joint damping of a {tname} limb is not modelled "
                             "yet", limb=name, value=d[key])
        if t.chain == "parallelogram":
            width = r.number(r.get(d, "width", "width", limb=name), "width", limb=name,
                             positive=True)
        if t.chain == "universal" and "elbow_axis" in d:
            elbow_axis = r.axis(d["elbow_axis"], "elbow_axis", limb=name)
    elif t.slider:
        length = r.number(r.get(d, "length", "length", limb=name), "length", limb=name,
                          positive=True)
        branch = d.get("branch", -1)
        if branch not in (1, -1):
            raise r.fail("branch", "expected 1 or -1 (the root of the slider position)",
                         limb=name, value=branch)
    else:
        for key in ("length", "branch"):
            if key in d:
                raise r.fail(key, f"not used by a {tname} limb", limb=name, value=d[key])
    for key, used in (("arm", t.rotary), ("arm_axis", t.rotary),
                      ("width", t.chain == "parallelogram"),
                      ("elbow_axis", t.chain == "universal")):
        if key in d and not used:
            raise r.fail(key, f"not used by a {tname} limb", limb=name, value=d[key])
    for role in _ROLES:
        if role in d and role not in t.roles:
            raise r.fail(role, f"a {tname} limb has the bodies {', '.join(t.roles)}",
                         limb=name)
    symmetric_roles = t.symmetric_roles
    bodies = tuple(r.body(d.get(role), role, f"{role}_{name}", limb=name,
                          full=full and role not in symmetric_roles)
                   for role in t.roles)
    symmetric = [(b, role) for b, role in zip(bodies, t.roles) if role in symmetric_roles]
    if symmetric:
        for b, role in symmetric:
            what = f"{tname} body" if t.axisymmetric else f"{tname} {role}"
            if b.full:
                raw_b = d.get(role)
                vector_com = isinstance(raw_b, dict) and isinstance(raw_b.get("com"), list)
                key = ("inertia" if any(b.products) else "com" if vector_com
                       else "parameters")
                raise r.fail(f"{role}.{key}", f"an {what} is symmetric about the limb "
                             "with its centre on it (docs/robots.md section 3): it has four "
                             "parameters (principal inertias, com along the limb), not ten",
                             limb=name)
            if abs(b.inertia[0] - b.inertia[1]) > 1e-12 * max(b.inertia):
                raise r.fail(f"{role}.inertia", f"an {what} must be symmetric about "
                             "the limb "
                             "(Ixx = Iyy): the model takes its spin about the limb as zero, "
                             "exact only for such a body", limb=name, value=list(b.inertia))
    raw_stroke = d.get("stroke", stroke)
    if raw_stroke is None:
        raise r.fail("stroke", "missing (here or in [limits])", limb=name)
    lim = _two(r.vector(list(raw_stroke), "stroke", limb=name, n=2))
    if not lim[0] < lim[1]:
        raise r.fail("stroke", f"expected [min, max] ({t.unit}) with min < max", limb=name,
                     value=list(lim))
    # A full body's centre given along the limb, as a vector in its frame (docs/robots.md
    # section 3): the lower body's and the link's frames start at the base (slider) joint,
    # the upper body's at the platform joint, and a slider's frame is the fixed frame.
    bodies = tuple(
        replace(b, com=_axial_com(b.com, role, slider_axis)) if b.full and not isinstance(
            b.com, tuple) else b for b, role in zip(bodies, t.roles))
    actuator = _actuator(r, d["actuator"], name) if "actuator" in d else None
    cones, ranges = _joint_limits(r, d, name, t)
    damping = None
    if "base_damping" in d or "platform_damping" in d:
        pair = []
        for key in ("base_damping", "platform_damping"):
            v = r.number(d.get(key, 0.0), key, limb=name, nonnegative=True)
            if not v <= THETA_MAX:
                raise r.fail(key, f"beyond {THETA_MAX:g}", limb=name, value=v)
            pair.append(v)
        damping = (pair[0], pair[1])
    return LimbSpec(name, t, base, platform, base_axis, platform_axis,
                    slider_axis, length, float(branch) if branch is not None else 1.0,
                    lim, bodies, _force_max(r, d.get("force_max", force_max), "force_max",
                                            limb=name), actuator, damping, arm, arm_axis,
                    width, elbow_axis, *cones, *ranges)


def _joint_limits(r: _Reader, d: dict[str, Any], name: str, t: LimbType
                  ) -> tuple[tuple[float | None, float | None, float | None],
                             tuple[tuple[float, float] | None, tuple[float, float] | None]]:
    """A limb's passive-joint limits (docs/robots.md section 2.2): (base, elbow, platform)
    cones and (base, elbow) ranges, rad; a key the limb's joints do not have is refused."""
    elbow = {"rod": "S", "parallelogram": "S", "universal": "U", "planar": "R"}.get(t.chain, "")
    base = "" if t.rotary else t.base  # a rotary limb's base joint is its actuator (stroke)
    joints = {"base_cone": (base in "SU" and bool(base), "a spherical or universal joint at "
                            "the base"),
              "elbow_cone": (elbow in ("S", "U"), "a spherical or universal joint at the "
                             "elbow"),
              "platform_cone": (t.platform in "SU" and t.chain != "planar", "a spherical or "
                                "universal joint at the platform"),
              "base_range": (base == "R", "a passive revolute joint at the base"),
              "elbow_range": (elbow == "R", "a revolute elbow")}
    for key, (has, what) in joints.items():
        if key in d and not has:
            raise r.fail(key, f"a {t.name} limb has no {what}", limb=name, value=d[key])
    cones: list[float | None] = []
    for key in ("base_cone", "elbow_cone", "platform_cone"):
        if key not in d:
            cones.append(None)
            continue
        v = r.number(d[key], key, limb=name, positive=True)
        if not v <= math.pi:
            raise r.fail(key, "a cone's half-angle (rad, about the limb's direction at the "
                         "home pose) must be in (0, pi]", limb=name, value=d[key])
        cones.append(v)
    ranges: list[tuple[float, float] | None] = []
    for key in ("base_range", "elbow_range"):
        if key not in d:
            ranges.append(None)
            continue
        lo, hi = r.vector(d[key], key, limb=name, n=2)
        if not -math.pi <= lo < hi <= math.pi:
            raise r.fail(key, "expected [min, max] (rad) with -pi <= min < max <= pi",
                         limb=name, value=d[key])
        ranges.append((lo, hi))
    return (cones[0], cones[1], cones[2]), (ranges[0], ranges[1])


def _planar(r: _Reader, d: dict[str, Any], name: str, base: Vec3, platform: Vec3,
            base_axis: Vec3) -> None:
    """A planar (RRR) limb's geometry: in the plane of motion, the fixed frame's xy-plane (and
    the platform frame's), every axis along its normal (docs/robots.md section 2)."""
    if abs(base_axis[0]) > 1e-12 or abs(base_axis[1]) > 1e-12:
        raise r.fail("base_axis", "a planar RRR limb's axes are normal to the plane of "
                     "motion (the xy-plane): expected [0, 0, 1] or [0, 0, -1]", limb=name,
                     value=d["base_axis"])
    for key, point, where in (("base", base, "the fixed frame's"),
                              ("platform", platform, "the platform frame's")):
        if abs(point[2]) > 1e-12:
            raise r.fail(key, f"a planar RRR limb's points are in the plane of motion, "
                         f"{where} xy-plane: expected z = 0", limb=name, value=d[key])


def from_config(cfg: RobotConfig) -> Description:
    """The 2RPU-2SPR of a configuration's [geometry] and [bodies] as a description.

    The same mechanism as examples/robots/2rpu_2spr.toml for robot.toml (docs/model.md).

    Parameters
    ----------
    cfg : RobotConfig
        A configuration (`prm_sync.config.load`).

    Returns
    -------
    Description

    Raises
    ------
    ConfigError
        If the configuration's mechanism is a description's (it has no [geometry]).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> [limb.type.name for limb in desc.limbs]
    ['SPR', 'RPU', 'SPR', 'RPU']
    """
    g, platform, lower, upper = cfg.geometry, cfg.platform, cfg.lower, cfg.upper
    if g is None or platform is None or lower is None or upper is None:
        raise ConfigError(f"{cfg.source}: its mechanism is a description's (no [geometry] "
                          "and [bodies]): use for_config")
    lim = cfg.limits

    def pt(r: float, k: int) -> Vec3:
        return (*_on_circle(r, 90.0 * k), 0.0)

    def body(b: Body, role: str, name: str, com: float) -> BodySpec:
        return BodySpec(f"{role}_{name}", b.mass, _three(tuple(b.inertia)), com)

    limbs: list[LimbSpec] = []
    for k in range(4):
        name = str(k + 1)
        spr = k % 2 == 0
        limbs.append(LimbSpec(name, LIMB_TYPES["SPR" if spr else "RPU"], pt(g.r_b, k),
                              pt(g.r_a, k), None if spr else (1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                              None, None, 1.0, _two(tuple(lim.strokes[k])),
                              (body(lower, "lower", name, g.e1),
                               body(upper, "upper", name, g.e2)), lim.force_limits[k]))
    return Description(
        "2RPU-2SPR", cfg.source,
        (Coordinate("z", "m", 0.65, 0.85, 0.75), Coordinate("alpha", "rad", -0.25, 0.25, 0.0),
         Coordinate("beta", "rad", -0.25, 0.25, 0.0)),
        (), ("0", "-z*tan(alpha)", "z"), (("x", "alpha"), ("y", "beta")), None,
        BodySpec("platform", platform.mass, _three(tuple(platform.inertia)),
                 (0.0, 0.0, 0.0)),
        tuple(limbs), _three(tuple(g.gravity)), lim.cond_max, from_rotation=True)


def for_config(cfg: RobotConfig) -> Description:
    """The description a configuration names (its key ``description``), else `from_config`.

    Parameters
    ----------
    cfg : RobotConfig

    Returns
    -------
    Description

    Raises
    ------
    DescriptionError
        For an invalid description file.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen.description import for_config
    >>> for_config(config.load()).name
    '2RPU-2SPR'
    """
    return load(cfg.description) if cfg.description is not None else from_config(cfg)


def load(path: str | Path) -> Description:
    """Read and check a description file.

    Parameters
    ----------
    path : str or Path
        A TOML file (docs/robots.md; examples/robots/).

    Returns
    -------
    Description

    Raises
    ------
    DescriptionError
        For an unreadable file or an invalid description (limb, field, value and reason).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.codegen.description import DescriptionError, load
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "robot.toml"
    >>> _ = path.write_text('name = "x"')
    >>> try:
    ...     load(path)
    ... except DescriptionError as exc:
    ...     print(exc.field)
    coordinates
    """
    path = Path(path)
    data = read_toml(path, "robot description", DescriptionFileError)
    return from_dict(data, str(path))


