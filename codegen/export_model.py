"""Export a robot description to MuJoCo (MJCF) and to URDF with a loop-closure sidecar.

`spanning_tree(model)` builds, from a model of `prm_sync.codegen.pipeline.build`, the
mechanism as a kinematic tree (docs/export.md):

- every body frame is world-aligned at the home pose, its origin at the joint that carries it;
  the bodies' inertias are the description's, turned into that frame (a ten-parameter body's
  centre of mass and products of inertia too);
- the platform hangs from the world by a free joint (for a platform that does not turn, the
  closures remove its rotation, as they remove every other surplus freedom);
- each limb is a chain from the base: a revolute is one hinge, a universal joint two
  hinges (the second about the axis the first turns), a spherical joint a ball, the actuated
  prismatic joint (or slider) a slide, a rotary limb's crank a hinge;
- the loops close at the platform: a spherical joint there is a point closure (MJCF
  ``connect``, Pinocchio CONTACT_3D) between the limb's end and the platform point; a revolute
  or universal joint at the platform (and a damped spherical one, whose damping needs a
  joint) stays in the chain and ends in a stub welded to the platform (``weld``,
  CONTACT_6D); the stubs and the platform share the platform's inertia equally (welded, they
  are one rigid body with the platform's inertia; MuJoCo refuses a moving body without mass);
- actuators at the actuated joints: gear = the transmission ratio k (the control is the
  motor torque, tau_a / k), armature Ia k^2, joint damping Fv, frictionloss Fc and the
  offset Fo as a constant bias; passive-joint damping as joint damping.

`Tree.state(X, Xdot)` is its inverse kinematics: the joint coordinates and velocities of
every joint for a task state (from the limbs' kinematics of codegen.joints; the spin of a rod
between two spherical joints is zero, the model's convention), for MuJoCo's conventions and
for Pinocchio's (a URDF spherical joint is three revolutes).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import escape, quoteattr

import casadi as ca
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .description import BodySpec, Description
    from .pipeline import RobotModel

Array = NDArray[np.float64]

#: MJCF simulation options: a small step, the Newton solver to a tight tolerance, and stiff
#: equality constraints (solref's time constant is kept >= 2 timesteps by MuJoCo).
TIMESTEP = 5e-4
SOLREF = (2 * TIMESTEP, 1.0)
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Format tag and version of the URDF's closure sidecar (docs/export.md).
SIDECAR_FORMAT = "prm-sync loop closures"
SIDECAR_VERSION = 1
FORMATS = ("mjcf", "urdf")


class ExportError(ValueError):
    """A description the exporter cannot write (what, and why).

    Examples
    --------
    >>> from prm_sync.codegen.export_model import ExportError
    >>> issubclass(ExportError, ValueError)
    True
    """


@dataclass
class Joint:
    """One joint of the tree, in the frame of the body it moves (world-aligned at home).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
    >>> [(j.name, j.kind) for j in tree.links[1].joints]   # limb 1 is SPR: S at the base
    [('base_1', 'ball')]
    """
    name: str
    kind: str  # "hinge", "slide", "ball", "free"
    axis: Array | None = None
    damping: float = 0.0
    armature: float = 0.0
    frictionloss: float = 0.0
    limits: tuple[float, float] | None = None  # of the coordinate from home (hinge, slide)


@dataclass
class Link:
    """A body of the tree and how it moves with the task state.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
    >>> [link.name for link in tree.links][:3]
    ['platform', 'lower_1', 'upper_1']
    """
    name: str
    parent: int  # index into Tree.links, -1 for the world
    pos: Array  # origin relative to the parent's, at home (world-aligned frames)
    joints: list[Joint]
    mass: float
    com: Array  # in the link frame
    inertia: Array  # 3 x 3 about the centre of mass, link frame
    F: ca.SX  # world orientation relative to home, as a function of X
    w: ca.SX  # world angular velocity (function of X, Xdot)
    coord: list[ca.SX] = field(default_factory=list)  # per hinge/slide: its coordinate
    stub: bool = False
    length: Array | None = None  # a segment to draw, from the origin (link frame)


@dataclass
class Site:
    """A frame fixed in a link (orientation that of the link).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
    >>> tree.sites[0].name, tree.links[tree.sites[0].link].name
    ('end_1', 'stub_1')
    """
    name: str
    link: int
    pos: Array


@dataclass
class Closure:
    """A loop closure: "point" (the sites' origins coincide) or "weld" (their frames do).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
    >>> c = tree.closures[0]
    >>> c.kind, c.site1.name, c.site2.name
    ('weld', 'end_1', 'at_1')
    """
    name: str
    kind: str
    site1: Site
    site2: Site


@dataclass
class Actuator:
    """An actuator at an actuated joint (`prm_sync.codegen.description.ActuatorSpec`).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
    >>> a = tree.actuators[0]
    >>> a.joint, a.gear, a.unit
    ('actuated_1', 1.0, 'N')
    """
    name: str
    joint: str
    gear: float
    offset: float  # Fo at the joint (N or N m); the plant applies -Fo
    force_max: float
    unit: str


def _cross(u: Array) -> Array:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _signed_angle(axis: ca.SX | ca.DM, u: ca.SX | ca.DM, w: ca.SX | ca.DM) -> ca.SX:
    """The angle about `axis` that turns u into w (both perpendicular to axis)."""
    return ca.atan2(ca.dot(axis, ca.cross(u, w)), ca.dot(u, w))


def _perpendicular(a: Array) -> Array:
    t = np.eye(3)[int(np.argmin(np.abs(a)))]
    v = np.cross(a, t)
    return v / np.linalg.norm(v)


def _body_inertia(spec: BodySpec, Rl0: Array, com: Array) -> tuple[Array, Array]:
    """(com, inertia) of a description body in a frame world-aligned at home, given its body
    frame there (Rl0): a full body's com is its vector in the body frame; a four-parameter
    body's is `com` (along the limb)."""
    (Ixx, Iyy, Izz), (Ixy, Ixz, Iyz) = spec.inertia, spec.products
    I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]], float)
    c = Rl0 @ np.asarray(spec.com, float) if spec.full else np.asarray(com, float)
    return c, Rl0 @ I_c @ Rl0.T


class Tree:
    """The spanning tree of a model's mechanism, its closures and actuators (module docstring).

    Parameters
    ----------
    model : RobotModel
        A model of `prm_sync.codegen.pipeline.build` (only its kinematics are used).

    Raises
    ------
    ExportError
        For what the formats cannot carry (passive-joint damping of a rotary limb).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> tree = Tree(pipeline.build(desc, only=()))
    >>> [c.kind for c in tree.closures]                     # R and U at the platform: stubs
    ['weld', 'weld', 'weld', 'weld']
    """

    def __init__(self, model: RobotModel) -> None:
        desc = model.description
        self.desc = desc
        X, Xdot = model.X, model.Xdot
        self.X, self.Xdot = X, Xdot
        X0 = np.array(desc.home(), float)
        self.X0 = X0

        def num(e: ca.SX) -> Array:
            return np.array(ca.evalf(ca.substitute(e, X, ca.DM(X0))), float)

        self._num = num
        R = model.R
        R0 = num(R)
        p0 = num(model.p).ravel()
        F_p = R @ ca.DM(R0).T
        w_p = model.J_p[3:, :] @ Xdot
        self.links: list[Link] = []
        self.sites: list[Site] = []
        self.closures: list[Closure] = []
        self.actuators: list[Actuator] = []
        self.actuated: list[str] = []  # the actuated joint of each limb
        c_p, I_p = _body_inertia(desc.platform, R0, R0 @ np.asarray(desc.platform.com, float)
                                 if not desc.platform.full else np.zeros(3))
        self.links.append(Link("platform", -1, p0, [Joint("platform_free", "free")],
                               desc.platform.mass, c_p, I_p, F_p, w_p))
        self._p = model.p
        self._pdot = ca.jtimes(model.p, X, Xdot)
        bodies = {b.name: b for b in model.bodies}
        eye = ca.DM.eye(3)
        zero_w = ca.SX.zeros(3, 1)

        def add(link: Link) -> int:
            self.links.append(link)
            return len(self.links) - 1

        def site(name: str, link: int, pos: Array) -> Site:
            s = Site(name, link, np.asarray(pos, float))
            self.sites.append(s)
            return s

        def frame_of(lk: Any) -> ca.SX:
            if lk.frame is not None:
                frame: ca.SX = lk.frame
                return frame
            s = lk.s  # some frame with z along the rod: its spin is immaterial
            s0 = num(s).ravel()
            x = ca.cross(ca.DM(_perpendicular(s0)), s)
            x = x / ca.norm_2(x)
            out: ca.SX = ca.horzcat(x, ca.cross(s, x), s)
            return out

        def passive(kind: str, axis: Array | None, Rl0: Array, G: ca.SX, name: str,
                    b: float) -> tuple[list[Joint], list[ca.SX]]:
            """The joints (and hinge coordinates) of a passive R/U/S joint whose relative
            orientation (parent to child) is G, axis the first axis (parent frame)."""
            if kind == "R":
                assert axis is not None
                a = ca.DM(axis)
                w0 = ca.DM(_perpendicular(axis))
                return [Joint(name, "hinge", axis, b)], [_signed_angle(a, w0, G @ w0)]
            if kind == "U":
                assert axis is not None
                a1, a2 = ca.DM(axis), ca.DM(Rl0)
                return ([Joint(name + "_1", "hinge", axis, b),
                         Joint(name + "_2", "hinge", Rl0, b)],
                        [_signed_angle(a1, a2, G @ a2), _signed_angle(G @ a2, a1, G @ a1)])
            return [Joint(name, "ball", None, b)], []

        for limb, lk in zip(desc.limbs, model.limbs):
            t = limb.type
            act = limb.actuator
            k = act.ratio if act is not None else 1.0
            arm_ = act.inertia * k ** 2 if act is not None else 0.0
            fv = act.viscous if act is not None else 0.0
            fc = act.coulomb if act is not None else 0.0
            q0 = float(num(lk.q).ravel()[0])
            lim = (limb.stroke[0] - q0, limb.stroke[1] - q0)
            b_base, b_plat = limb.damping if limb.damping is not None else (0.0, 0.0)
            n = limb.name
            base = np.array(limb.base, float)
            a_A = np.array(limb.platform, float)
            act_name = f"actuated_{n}"
            self.actuated.append(act_name)
            self.actuators.append(Actuator(f"motor_{n}", act_name, k,
                                           act.offset if act is not None else 0.0,
                                           limb.force_max, "N m" if t.unit == "rad" else "N"))
            actuated = Joint(act_name, "slide" if t.unit == "m" else "hinge", None, fv, arm_,
                             fc, lim)
            if t.rotary:
                if limb.damping is not None and any(limb.damping):
                    raise ExportError(f"limb {n!r}: passive-joint damping of a rotary limb "
                                      "is not exported")
                assert limb.base_axis is not None and limb.arm_axis is not None
                assert limb.arm is not None and limb.length is not None
                u = np.array(limb.base_axis, float)
                r0 = np.array(limb.arm_axis, float)
                r_q0 = math.cos(q0) * r0 + math.sin(q0) * np.cross(u, r0)
                Fq0 = np.column_stack([u, r_q0, np.cross(u, r_q0)])
                Uc = ca.DM(_cross(u))
                dq = lk.q - q0
                F_c = eye + ca.sin(dq) * Uc + (1 - ca.cos(dq)) * (Uc @ Uc)
                crank = limb.bodies[0]
                c_c, I_c = _body_inertia(crank, Fq0, r_q0 * float(crank.com)
                                         if not crank.full else np.zeros(3))
                actuated.axis = u
                j_c = add(Link(crank.name, -1, base, [actuated], crank.mass, c_c, I_c, F_c,
                               bodies[crank.name].Jw @ Xdot, [dq],
                               length=r_q0 * limb.arm))
                Rl = frame_of(lk)
                Rl0 = num(Rl)
                F_rod = Rl @ ca.DM(Rl0).T
                elbow = r_q0 * limb.arm
                ends = [(np.zeros(3), a_A, limb.bodies[1], "")]
                if t.chain == "parallelogram":
                    assert limb.width is not None and limb.platform_axis is not None
                    half_c = 0.5 * limb.width * u
                    half_p = 0.5 * limb.width * np.array(limb.platform_axis, float)
                    ends = [(half_c, a_A + half_p, limb.bodies[1], "_a"),
                            (-half_c, a_A - half_p, limb.bodies[2], "_b")]
                G = F_c.T @ F_rod
                for off, point, spec, tag in ends:
                    if t.chain in ("rod", "parallelogram"):
                        joints, coords = passive("S", None, Rl0, G, f"elbow_{n}{tag}", 0.0)
                    elif t.chain == "planar":
                        joints, coords = passive("R", u, Rl0, G, f"elbow_{n}{tag}", 0.0)
                    else:  # RUS: the first axis fixed in the crank, the second the rod's x
                        e0 = np.array(limb.elbow_axis if limb.elbow_axis is not None else u,
                                      float)
                        Rc0 = _rot_about(u, q0)
                        joints, coords = passive("U", Rc0 @ e0, Rl0[:, 0], G,
                                                 f"elbow_{n}{tag}", 0.0)
                    c_r, I_r = _body_inertia(spec, Rl0, Rl0[:, 2] * float(spec.com)
                                             if not spec.full else np.zeros(3))
                    j_r = add(Link(spec.name, j_c, elbow + off, joints, spec.mass, c_r, I_r,
                                   F_rod, bodies[spec.name].Jw @ Xdot, coords,
                                   length=Rl0[:, 2] * limb.length))
                    self.closures.append(Closure(
                        f"closure_{n}{tag}", "point",
                        site(f"end_{n}{tag}", j_r, Rl0[:, 2] * limb.length),
                        site(f"at_{n}{tag}", 0, R0 @ point)))
                continue
            lo, hi = limb.bodies
            Rl = frame_of(lk)
            Rl0 = num(Rl)
            F_l = Rl @ ca.DM(Rl0).T
            w_l = bodies[hi.name].Jw @ Xdot
            axis = np.array(limb.base_axis, float) if limb.base_axis is not None else None
            if not t.slider:
                joints, coords = passive(t.base, axis, Rl0[:, 0], F_l, f"base_{n}", b_base)
                c_lo, I_lo = _body_inertia(lo, Rl0, Rl0[:, 2] * float(lo.com)
                                           if not lo.full else np.zeros(3))
                j_lo = add(Link(lo.name, -1, base, joints, lo.mass, c_lo, I_lo, F_l,
                                bodies[lo.name].Jw @ Xdot, coords))
                actuated.axis = Rl0[:, 2]
                c_hi, I_hi = _body_inertia(hi, Rl0, -Rl0[:, 2] * float(hi.com)
                                           if not hi.full else np.zeros(3))
                # the upper body's origin: the platform joint centre
                j_e = add(Link(hi.name, j_lo, Rl0[:, 2] * q0, [actuated], hi.mass, c_hi, I_hi,
                               F_l, w_l, [lk.q - q0], length=-Rl0[:, 2] * q0))
                end = np.zeros(3)
            else:
                assert limb.length is not None and limb.slider_axis is not None
                e = np.array(limb.slider_axis, float)
                actuated.axis = e
                c_s, I_s = _body_inertia(lo, np.eye(3), e * float(lo.com)
                                         if not lo.full else np.zeros(3))
                j_s = add(Link(lo.name, -1, base + e * q0, [actuated], lo.mass, c_s, I_s,
                               ca.SX(eye), zero_w, [lk.q - q0], length=-e * q0))
                joints, coords = passive(t.base, axis, Rl0[:, 0], F_l, f"link_{n}", b_base)
                c_hi, I_hi = _body_inertia(hi, Rl0, Rl0[:, 2] * float(hi.com)
                                           if not hi.full else np.zeros(3))
                j_e = add(Link(hi.name, j_s, np.zeros(3), joints, hi.mass, c_hi, I_hi, F_l,
                               w_l, coords, length=Rl0[:, 2] * limb.length))
                end = Rl0[:, 2] * limb.length
            at = R0 @ a_A
            if t.platform == "S" and b_plat == 0.0:
                self.closures.append(Closure(f"closure_{n}", "point",
                                             site(f"end_{n}", j_e, end),
                                             site(f"at_{n}", 0, at)))
                continue
            # in the chain, to a stub welded to the platform (orientation the platform's)
            G = F_l.T @ F_p
            if t.platform == "S":
                joints, coords = passive("S", None, Rl0[:, 0], G, f"platform_{n}", b_plat)
            elif t.platform == "R":
                joints, coords = passive("R", Rl0[:, 1], Rl0[:, 0], G, f"platform_{n}",
                                         b_plat)
            else:
                assert limb.platform_axis is not None
                joints, coords = passive("U", Rl0[:, 0], R0 @ np.array(limb.platform_axis,
                                                                        float), G,
                                         f"platform_{n}", b_plat)
            j_t = add(Link(f"stub_{n}", j_e, end, joints, 0.0, -at, np.zeros((3, 3)), F_p,
                           w_p, coords, stub=True))
            self.closures.append(Closure(f"closure_{n}", "weld", site(f"end_{n}", j_t,
                                                                      np.zeros(3)),
                                         site(f"at_{n}", 0, at)))
        self._share_platform()
        self._build_maps()

    def _share_platform(self) -> None:
        """Give the stubs equal shares of the platform's inertia: welded to it, they and the
        platform are one rigid body with the platform's inertia, and no body is nearly
        massless (MuJoCo's soft constraints scale with each row's effective inertia)."""
        stubs = [link for link in self.links if link.stub]
        if not stubs:
            return
        plat = self.links[0]
        share = 1.0 / (len(stubs) + 1)
        for stub in stubs:  # its origin is the platform point `at`: com -at + c_p
            stub.mass = share * plat.mass
            stub.com = stub.com + plat.com
            stub.inertia = share * plat.inertia
        plat.mass *= share
        plat.inertia = share * plat.inertia

    # ----------------------------------------------------------------------------------------
    def _build_maps(self) -> None:
        """casadi Functions of the joint coordinates and velocities, MuJoCo's and Pinocchio's
        conventions (qpos/qvel by joint, and their time derivatives)."""
        X, Xdot = self.X, self.Xdot
        Xddot = ca.SX.sym("Xddot", X.shape[0])
        mj_q: list[ca.SX] = []
        mj_v: list[ca.SX] = []
        pin_v: list[ca.SX] = []
        self.mj_layout: list[tuple[str, int, int]] = []  # (joint, nq, nv) in tree order
        self.pin_layout: list[tuple[str, int, int]] = []  # the URDF's joints
        self._balls: list[tuple[str, int]] = []  # (joint, offset of vec(G) in mj_q)
        for link in self.links:
            parent = self.links[link.parent] if link.parent >= 0 else None
            F_par = parent.F if parent is not None else ca.DM.eye(3)
            w_par = parent.w if parent is not None else ca.SX.zeros(3, 1)
            w_rel = link.w - w_par  # world
            hinge = 0
            for j in link.joints:
                if j.kind == "free":
                    F = link.F
                    v_world = self._pdot
                    w_loc = F.T @ link.w
                    mj_q += [self._p, ca.vec(F)]
                    mj_v += [v_world, w_loc]
                    pin_v += [F.T @ v_world, w_loc]
                    self.mj_layout.append((j.name, 7, 6))
                    self.pin_layout.append((j.name, 7, 6))
                elif j.kind == "ball":
                    G = F_par.T @ link.F
                    w_loc = link.F.T @ w_rel
                    self._balls.append((j.name, sum(int(e.numel()) for e in mj_q)))
                    mj_q.append(ca.vec(G))
                    mj_v.append(w_loc)
                    self.mj_layout.append((j.name, 4, 1 * 3))
                    # URDF: three revolutes x, y, z (intrinsic): G = Rx(a) Ry(b) Rz(c)
                    a = ca.atan2(-G[1, 2], G[2, 2])
                    b = ca.asin(G[0, 2])
                    E = ca.vertcat(ca.horzcat(1, 0, ca.sin(b)),
                                   ca.horzcat(0, ca.cos(a), -ca.sin(a) * ca.cos(b)),
                                   ca.horzcat(0, ca.sin(a), ca.cos(a) * ca.cos(b)))
                    pin_v.append(ca.solve(E, F_par.T @ w_rel))
                    for ax in "xyz":
                        self.pin_layout.append((f"{j.name}_{ax}", 1, 1))
                else:
                    c = link.coord[hinge]
                    hinge += 1
                    cdot = ca.jtimes(c, X, Xdot)
                    mj_q.append(c)
                    mj_v.append(cdot)
                    pin_v.append(cdot)
                    self.mj_layout.append((j.name, 1, 1))
                    self.pin_layout.append((j.name, 1, 1))
        q_all = ca.vertcat(*mj_q)
        v_all = ca.vertcat(*mj_v)
        pv_all = ca.vertcat(*pin_v)

        def deriv(v: ca.SX) -> ca.SX:
            return ca.jtimes(v, Xdot, Xddot) + ca.jtimes(v, X, Xdot)
        self._mj = ca.Function("mj", [X, Xdot, Xddot], [q_all, v_all, deriv(v_all)])
        self._pin = ca.Function("pin", [X, Xdot, Xddot], [pv_all, deriv(pv_all)])

    # ----------------------------------------------------------------------------------------
    def _raw(self, X: Any, Xdot: Any, Xddot: Any) -> tuple[Array, Array, Array]:
        out = self._mj(X, Xdot, Xddot)
        return tuple(np.array(o, float).ravel() for o in out)  # type: ignore[return-value]

    def mujoco_state(self, X: Any, Xdot: Any, Xddot: Any | None = None
                     ) -> tuple[dict[str, Array], dict[str, Array], dict[str, Array]]:
        """The joints' qpos, qvel and qacc (MuJoCo's conventions) at a task state.

        Quaternions are (w, x, y, z); a free joint's velocity is (the origin's world
        velocity, the local angular velocity), a ball's the local relative angular velocity.

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        Xddot : array_like, shape (n_x,), optional
            Mapped to qacc (zero if not given: the velocity-product terms alone).

        Returns
        -------
        tuple of 3 dict of str to ndarray
            By joint name.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> from prm_sync.codegen.export_model import Tree
        >>> desc = description.from_config(config.load())
        >>> tree = Tree(pipeline.build(desc, only=()))
        >>> qpos, qvel, _ = tree.mujoco_state(desc.home(), [0.0] * 3)
        >>> float(abs(qpos["actuated_1"][0]))                  # home: every coordinate zero
        0.0
        """
        n = self.desc.n_x
        q, v, a = self._raw(X, Xdot, np.zeros(n) if Xddot is None else Xddot)
        qpos: dict[str, Array] = {}
        qvel: dict[str, Array] = {}
        qacc: dict[str, Array] = {}
        iq = iv = 0
        for name, nq, nv in self.mj_layout:
            if nq == 7:
                F = q[iq + 3: iq + 12].reshape(3, 3, order="F")
                qpos[name] = np.concatenate([q[iq: iq + 3], _quat(F)])
                iq += 12
            elif nq == 4:
                qpos[name] = _quat(q[iq: iq + 9].reshape(3, 3, order="F"))
                iq += 9
            else:
                qpos[name] = q[iq: iq + 1]
                iq += 1
            qvel[name] = v[iv: iv + nv]
            qacc[name] = a[iv: iv + nv]
            iv += nv
        return qpos, qvel, qacc

    def pinocchio_state(self, X: Any, Xdot: Any, Xddot: Any | None = None
                        ) -> tuple[dict[str, Array], dict[str, Array], dict[str, Array]]:
        """The URDF joints' q, v and a (Pinocchio's conventions) at a task state.

        The free joint's q is (p, quaternion x, y, z, w), its v the local (linear, angular)
        velocity; a spherical joint is three revolutes about x, y, z (the URDF's).

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        Xddot : array_like, shape (n_x,), optional

        Returns
        -------
        tuple of 3 dict of str to ndarray
            By URDF joint name.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> from prm_sync.codegen.export_model import Tree
        >>> desc = description.from_config(config.load())
        >>> tree = Tree(pipeline.build(desc, only=()))
        >>> q, v, _ = tree.pinocchio_state(desc.home(), [0.0] * 3)
        >>> [round(float(x), 12) for x in q["platform_free"][3:]]  # no turn: (0, 0, 0, 1)
        [0.0, 0.0, 0.0, 1.0]
        """
        n = self.desc.n_x
        qpos, _, _ = self.mujoco_state(X, Xdot)
        out = self._pin(X, Xdot, np.zeros(n) if Xddot is None else Xddot)
        v_all, a_all = (np.array(o, float).ravel() for o in out)
        q: dict[str, Array] = {}
        v: dict[str, Array] = {}
        a: dict[str, Array] = {}
        iv = 0
        ball_angles: dict[str, Array] = {}
        for name, nq, _ in self.mj_layout:
            if nq == 4:
                ball_angles[name] = _xyz_angles(_rot(qpos[name]))
        for name, nq, nv in self.pin_layout:
            if nq == 7:
                w, x, y, z = qpos[name][3:]
                q[name] = np.concatenate([qpos[name][:3], [x, y, z, w]])
            elif name[-2:] in ("_x", "_y", "_z") and name[:-2] in ball_angles:
                q[name] = ball_angles[name[:-2]]["xyz".index(name[-1]):][:1]
            else:
                q[name] = qpos[name]
            v[name] = v_all[iv: iv + nv]
            a[name] = a_all[iv: iv + nv]
            iv += nv
        return q, v, a

    def velocity_map(self, X: Any, Xdot: Any, convention: str = "mujoco"
                     ) -> tuple[list[tuple[str, int]], Array, Array]:
        """qacc = J Xddot + bias at a task state, for mapping tree accelerations back.

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        convention : {"mujoco", "pinocchio"}, optional

        Returns
        -------
        (list of (str, int), ndarray, ndarray)
            The joints with their dof counts in order, J (n_v x n_x) and bias (n_v,).

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> from prm_sync.codegen.export_model import Tree
        >>> desc = description.from_config(config.load())
        >>> tree = Tree(pipeline.build(desc, only=()))
        >>> joints, J, bias = tree.velocity_map(desc.home(), [0.0] * 3)
        >>> J.shape == (sum(n for _, n in joints), 3)
        True
        """
        n = self.desc.n_x
        f = self._mj if convention == "mujoco" else self._pin
        layout = self.mj_layout if convention == "mujoco" else self.pin_layout

        def acc(xdd: Array) -> Array:
            return np.array(f(X, Xdot, xdd)[-1], float).ravel()
        bias = acc(np.zeros(n))
        J = np.column_stack([acc(e) - bias for e in np.eye(n)])
        return [(name, nv) for name, _, nv in layout], J, bias

    # ----------------------------------------------------------------------------------------
    def children(self, index: int) -> list[int]:
        """The links whose parent is `index` (-1: the world), in order.

        Parameters
        ----------
        index : int
            Into `links`, or -1.

        Returns
        -------
        list of int

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> from prm_sync.codegen.export_model import Tree
        >>> tree = Tree(pipeline.build(description.from_config(config.load()), only=()))
        >>> [tree.links[k].name for k in tree.children(-1)][:2]
        ['platform', 'lower_1']
        """
        return [k for k, link in enumerate(self.links) if link.parent == index]


def _rot_about(u: Array, q: float) -> Array:
    """Rot(u, q) (Rodrigues)."""
    U = _cross(u)
    return np.eye(3) + math.sin(q) * U + (1 - math.cos(q)) * (U @ U)


def _quat(F: Array) -> Array:
    """(w, x, y, z) of a rotation matrix (Shepperd's method)."""
    t = np.trace(F)
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [0.25 * s, (F[2, 1] - F[1, 2]) / s, (F[0, 2] - F[2, 0]) / s, (F[1, 0] - F[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(F)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + F[i, i] - F[j, j] - F[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (F[j, i] + F[i, j]) / s
        v[k] = (F[k, i] + F[i, k]) / s
        q = [(F[k, j] - F[j, k]) / s, *v]
    out = np.array(q, float)
    unit: Array = out / np.linalg.norm(out)
    return unit


def _rot(q: Array) -> Array:
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _xyz_angles(G: Array) -> Array:
    """(a, b, c) with G = Rx(a) Ry(b) Rz(c)."""
    return np.array([math.atan2(-G[1, 2], G[2, 2]), math.asin(max(-1.0, min(1.0, G[0, 2]))),
                     math.atan2(-G[0, 1], G[0, 0])])


# --------------------------------------------------------------------------------------------
# Writers

def _f(x: float) -> str:
    return repr(float(x))


def _v(a: Any) -> str:
    return " ".join(_f(x) for x in np.asarray(a, float).ravel())


def _attr(s: str) -> str:
    """An XML attribute value, quoted and escaped (names are data)."""
    return quoteattr(s)


def mjcf(tree: Tree) -> str:
    """The tree as MJCF text (module docstring; docs/export.md).

    Parameters
    ----------
    tree : Tree

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree, mjcf
    >>> desc = description.from_config(config.load())
    >>> text = mjcf(Tree(pipeline.build(desc, only=())))
    >>> text.count("<weld "), text.count("<motor ")
    (4, 4)
    """
    desc = tree.desc
    out = [f"<mujoco model={_attr(desc.name)}>",
           f"  <!-- {escape(_comment(desc.name))}: exported by prm-sync export-model; every "
           "body frame is world-aligned at the home pose (docs/export.md) -->",
           '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
           f'  <option timestep="{_f(TIMESTEP)}" gravity="{_v(desc.gravity)}" '
           'integrator="implicitfast" solver="Newton" iterations="200" tolerance="1e-12">',
           '    <flag contact="disable"/>',
           "  </option>",
           "  <default>",
           f'    <equality solref="{_v(SOLREF)}" solimp="{_v(SOLIMP)}"/>',
           f'    <joint solreffriction="{_v(SOLREF)}" solimpfriction="{_v(SOLIMP)}"/>',
           '    <geom contype="0" conaffinity="0" group="1" size="0.01" '
           'rgba="0.6 0.6 0.7 1"/>',
           '    <site size="0.008" rgba="0.9 0.4 0.2 1"/>',
           "  </default>",
           "  <worldbody>"]
    sites_of: dict[int, list[Site]] = {}
    for s in tree.sites:
        sites_of.setdefault(s.link, []).append(s)

    def body(k: int, depth: int) -> None:
        link = tree.links[k]
        ind = "  " * depth
        out.append(f"{ind}<body name={_attr(link.name)} pos=\"{_v(link.pos)}\">")
        I = link.inertia
        out.append(f"{ind}  <inertial pos=\"{_v(link.com)}\" mass=\"{_f(link.mass)}\" "
                   f"fullinertia=\"{_v([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"
                   "\"/>")
        for j in link.joints:
            if j.kind == "free":
                out.append(f"{ind}  <freejoint name={_attr(j.name)}/>")
                continue
            attrs = [f"name={_attr(j.name)}", f'type="{j.kind}"']
            if j.axis is not None:
                attrs.append(f'axis="{_v(j.axis)}"')
            if j.limits is not None:
                attrs.append(f'range="{_v(j.limits)}"')
                attrs.append('limited="false"')  # the range documents the stroke
            for key in ("damping", "armature", "frictionloss"):
                val = getattr(j, key)
                if val:
                    attrs.append(f'{key}="{_f(val)}"')
            out.append(f"{ind}  <joint {' '.join(attrs)}/>")
        if link.length is not None:
            out.append(f"{ind}  <geom type=\"capsule\" fromto=\"0 0 0 {_v(link.length)}\"/>")
        elif k == 0:
            out.append(f"{ind}  <geom type=\"sphere\" size=\"0.03\"/>")
        for s in sites_of.get(k, []):
            out.append(f"{ind}  <site name={_attr(s.name)} pos=\"{_v(s.pos)}\"/>")
        for c in tree.children(k):
            body(c, depth + 1)
        out.append(f"{ind}</body>")

    for s in sites_of.get(-1, []):
        out.append(f"    <site name={_attr(s.name)} pos=\"{_v(s.pos)}\"/>")
    for k in tree.children(-1):
        body(k, 2)
    out += ["  </worldbody>", "  <equality>"]
    for c in tree.closures:
        tag = "connect" if c.kind == "point" else "weld"
        out.append(f"    <{tag} name={_attr(c.name)} site1={_attr(c.site1.name)} "
                   f"site2={_attr(c.site2.name)}/>")
    out += ["  </equality>", "  <actuator>"]
    for a in tree.actuators:
        common = f"name={_attr(a.name)} joint={_attr(a.joint)} gear=\"{_f(a.gear)}\""
        if math.isfinite(a.force_max):
            common += f' ctrlrange="{_v([-a.force_max / a.gear, a.force_max / a.gear])}"'
        if a.offset:  # -Fo at the joint: a constant bias of the actuator, -Fo / gear
            out.append(f"    <general {common} gainprm=\"1\" biastype=\"affine\" "
                       f"biasprm=\"{_f(-a.offset / a.gear)} 0 0\"/>")
        else:
            out.append(f"    <motor {common}/>")
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)


def _comment(text: str) -> str:
    """Text for an XML comment: no "--"."""
    return text.replace("--", "- -")


def urdf(tree: Tree) -> tuple[str, dict[str, Any]]:
    """The spanning tree as URDF text, and its sidecar (the closures, armature, actuators).

    A spherical joint is three revolutes about x, y, z with two massless links between
    them (URDF has no spherical joint); the platform hangs from the base by a floating joint.

    Parameters
    ----------
    tree : Tree

    Returns
    -------
    (str, dict)
        The URDF and the sidecar (JSON-ready; docs/export.md).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> from prm_sync.codegen.export_model import Tree, urdf
    >>> desc = description.from_config(config.load())
    >>> text, sidecar = urdf(Tree(pipeline.build(desc, only=())))
    >>> [c["type"] for c in sidecar["closures"]]
    ['weld', 'weld', 'weld', 'weld']
    """
    desc = tree.desc
    out = ['<?xml version="1.0"?>',
           f"<!-- {escape(_comment(desc.name))}: exported by prm-sync export-model; the loop "
           "closures are in the sidecar JSON (docs/export.md) -->",
           f"<robot name={_attr(desc.name)}>", '  <link name="base"/>']
    armature: dict[str, float] = {}
    passive: dict[str, dict[str, float]] = {}

    def link_xml(name: str, link: Link | None) -> None:
        if link is None or link.mass == 0.0:
            out.append(f"  <link name={_attr(name)}/>")
            return
        I = link.inertia
        out.extend([f"  <link name={_attr(name)}>", "    <inertial>",
                f"      <origin xyz=\"{_v(link.com)}\" rpy=\"0 0 0\"/>",
                f"      <mass value=\"{_f(link.mass)}\"/>",
                f"      <inertia ixx=\"{_f(I[0, 0])}\" ixy=\"{_f(I[0, 1])}\" "
                f"ixz=\"{_f(I[0, 2])}\" iyy=\"{_f(I[1, 1])}\" iyz=\"{_f(I[1, 2])}\" "
                f"izz=\"{_f(I[2, 2])}\"/>", "    </inertial>", "  </link>"])

    def joint_xml(name: str, kind: str, parent: str, child: str, xyz: Any, axis: Any,
                  limits: tuple[float, float] | None, j: Joint | None) -> None:
        out.append(f"  <joint name={_attr(name)} type=\"{kind}\">")
        out.extend([f"    <parent link={_attr(parent)}/>", f"    <child link={_attr(child)}/>",
                    f"    <origin xyz=\"{_v(xyz)}\" rpy=\"0 0 0\"/>"])
        if axis is not None:
            out.append(f"    <axis xyz=\"{_v(axis)}\"/>")
        if kind in ("revolute", "prismatic"):
            lo, hi = limits if limits is not None else (-math.pi, math.pi)
            out.append(f"    <limit lower=\"{_f(lo)}\" upper=\"{_f(hi)}\" effort=\"1e5\" "
                       "velocity=\"100\"/>")
        if j is not None and (j.damping or j.frictionloss):
            out.append(f"    <dynamics damping=\"{_f(j.damping)}\" "
                       f"friction=\"{_f(j.frictionloss)}\"/>")
        out.append("  </joint>")
        if j is not None:
            if j.armature:
                armature[name] = j.armature
            if j.damping or j.frictionloss:
                passive[name] = {"damping": j.damping, "coulomb": j.frictionloss}

    ball_damping: list[dict[str, Any]] = []
    for link in tree.links:
        parent = tree.links[link.parent].name if link.parent >= 0 else "base"
        chain: list[tuple[str, str, Any, Joint]] = []  # (urdf joint, type, axis, joint)
        for j in link.joints:
            if j.kind == "free":
                chain.append((j.name, "floating", None, j))
            elif j.kind == "ball":
                # its damping -b omega is not per-axis on the angles' rates: in the sidecar
                for ax, e in zip("xyz", np.eye(3)):
                    jj = Joint(f"{j.name}_{ax}", "hinge", e)
                    chain.append((jj.name, "revolute", e, jj))
                if j.damping:
                    ball_damping.append({"joints": [f"{j.name}_{ax}" for ax in "xyz"],
                                         "damping": j.damping})
            else:
                chain.append((j.name, "revolute" if j.kind == "hinge" else "prismatic",
                              j.axis, j))
        prev = parent
        for k, (jname, kind, axis, j) in enumerate(chain):
            child = link.name if k == len(chain) - 1 else f"{link.name}__{jname}"
            if k < len(chain) - 1:
                link_xml(child, None)
            # (a floating joint's q is the absolute pose: its origin is the base's)
            at0 = link.pos if k == 0 and kind != "floating" else np.zeros(3)
            joint_xml(jname, kind, prev, child, at0, axis,
                      j.limits if j.kind != "free" else None, j)
            prev = child
        link_xml(link.name, link)
    out += ["</robot>", ""]
    def frame(s: Site) -> dict[str, Any]:
        return {"link": tree.links[s.link].name, "xyz": [float(x) for x in s.pos]}
    closures = [{"name": c.name, "type": c.kind, "frame1": frame(c.site1),
                 "frame2": frame(c.site2)} for c in tree.closures]
    sidecar: dict[str, Any] = {
        "format": SIDECAR_FORMAT, "version": SIDECAR_VERSION, "robot": desc.name,
        "closures": closures,
        "actuators": [{"name": a.name, "joint": a.joint, "gear": a.gear, "offset": a.offset,
                       "force_max": a.force_max if math.isfinite(a.force_max) else None,
                       "unit": a.unit} for a in tree.actuators],
        "armature": armature,
        "friction": passive,
        "ball_damping": ball_damping,
        "gravity": list(map(float, desc.gravity)),
    }
    return "\n".join(out), sidecar


def export(desc: Description, fmt: str, out: Path) -> list[Path]:
    """Write `desc` as MJCF, or as URDF with its sidecar (out with suffix .closures.json).

    Parameters
    ----------
    desc : Description
    fmt : {"mjcf", "urdf"}
    out : Path

    Returns
    -------
    list of Path
        The files written.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> from prm_sync.codegen.export_model import export
    >>> desc = description.from_config(config.load())
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.urdf"
    >>> [p.name for p in export(desc, "urdf", out)]
    ['robot.urdf', 'robot.closures.json']
    """
    from .pipeline import build

    if fmt not in FORMATS:
        raise ExportError(f"format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    from ..fileio import atomic_open

    tree = Tree(build(desc, only=()))
    if fmt == "mjcf":
        with atomic_open(out) as f:
            f.write(mjcf(tree))
        return [out]
    text, sidecar = urdf(tree)
    side = sidecar_path(out)
    sidecar["urdf"] = out.name
    with atomic_open(side) as f:
        f.write(json.dumps(sidecar, indent=2) + "\n")
    with atomic_open(out) as f:
        f.write(text)
    return [out, side]


def sidecar_path(urdf_path: Path) -> Path:
    """The sidecar beside a URDF: robot.urdf -> robot.closures.json.

    Parameters
    ----------
    urdf_path : Path

    Returns
    -------
    Path

    Examples
    --------
    >>> from pathlib import Path
    >>> from prm_sync.codegen.export_model import sidecar_path
    >>> sidecar_path(Path("out/robot.urdf")).as_posix()
    'out/robot.closures.json'
    """
    return urdf_path.with_suffix(".closures.json")
