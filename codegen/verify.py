"""Verification of a model built from a description: Pinocchio and property checks.

`PinocchioReference(model)` builds, from the same description, a Pinocchio model of the
mechanism as a kinematic tree with loop-closure constraints, independently of the task-space
formulation of codegen.pipeline:

- the platform is a free-flyer body; every limb is a chain from the base: its base joint
  (revolute, or two revolutes for a universal joint, or a spherical joint), the actuated
  prismatic joint along the limb with the lower body before it and the upper body after it
  (sliders: the actuated prismatic joint along the slider axis carrying the slider, then the
  revolute or universal joint carrying the link; rotary limbs: the actuated revolute about
  the base axis carrying the crank, then at the elbow a spherical joint carrying the rod (RSS;
  two at +-width/2 along the axis, each with its rod, for a Delta limb), its quaternion and
  velocity relative to the turning crank, or a revolute carrying the link (planar RRR), or a
  universal joint as two revolutes carrying the rod (RUS), their angles relative to the crank);
- a spherical joint at the platform is a 3D point constraint between the limb's end and the
  platform point (so is a planar limb's revolute there: the point contact leaves the turn about
  the normal free); a revolute or universal joint at the platform is put in the chain, ending in
  a massless stub that a 6D weld constraint ties to the platform.

Its constrained forward dynamics, M_t qddot + h_t = tau + J_c^T lambda with J_c qddot = -gamma
(M_t, h_t from Pinocchio's CRBA and RNEA, J_c and gamma from Pinocchio's frame Jacobians and
classical frame accelerations), are solved by the null-space method, which copes with the
redundant constraints of over-constrained mechanisms (the 2RPU-2SPR) and with massless stubs.
For trees without stubs, pinocchio.constraintDynamics (proximal) is also available (`pin_dynamics`).

The bodies are the description's, with four or ten parameters (a full body's centre of mass
and products of inertia, in its body frame, placed by the home-pose limb frame); an actuator's
reflected rotor inertia Ia k^2 is its prismatic joint's armature; friction enters as
generalised forces of the tree (`friction`): the actuators' Fv qdot + Fc sign(qdot) + Fo at
their joints, and each damped passive joint's torques -b omega_rel and +b omega_rel on the two
bodies it joins, through their angular-velocity Jacobians.

Mapping of coordinates: the task state (X, Xdot) gives the tree state (q, v) in closed form (the
joint angles are read off the limb frames of codegen.joints, the platform from p, R); that the
mapped state satisfies Pinocchio's constraints (positions and velocities) is itself checked. The
generated Xddot is mapped forward to tree accelerations, qddot = J_t(X) Xddot + Jdot_t Xdot (by
AD; for the free-flyer and spherical joints, the derivatives of the local velocities), and
compared with Pinocchio's qddot; the task accelerations recovered from Pinocchio's qddot by least
squares are compared with the generated Xddot as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypeAlias, overload

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import pinocchio as pin  # untyped: its names are Any, they say what a value is

    from .description import ActuatorSpec, BodySpec, Description
    from .joints import LimbKinematics
    from .pipeline import RobotModel

#: A numeric vector as the methods take it (and as a casadi.Function takes it).
Vector: TypeAlias = "NDArray[np.float64] | Sequence[float]"
Array: TypeAlias = "NDArray[np.float64]"


def _signed_angle(axis: ca.SX | ca.DM, u: ca.SX | ca.DM, w: ca.SX | ca.DM) -> ca.SX:
    """The angle about `axis` that turns u into w (both perpendicular to axis)."""
    return ca.atan2(ca.dot(axis, ca.cross(u, w)), ca.dot(u, w))


def _num(f: ca.Function, *args: Vector) -> list[Array]:
    # (casadi's stubs type a call as one DM: with several outputs it is a tuple of them)
    out: ca.DM | tuple[ca.DM, ...] = f(*args)
    outs = out if isinstance(out, (list, tuple)) else [out]
    return [np.array(o, dtype=float) for o in outs]


@dataclass
class _Slot:
    kind: str  # "ff", "tr" (translation), "angle", "sph"
    index: int  # into the angle list or the spherical list


class PinocchioReference:
    """The robot of a model as a Pinocchio tree with loop-closure constraints.

    An independent model of the same mechanism (module docstring): `forward_dynamics` by the
    null-space method, and `pin_dynamics` by Pinocchio's own constrained dynamics.

    Parameters
    ----------
    model : RobotModel
        A model of `prm_sync.codegen.pipeline.build`.
    platform : {"free", "translation"}, optional
        The platform's joint: a free flyer, or (for a platform that does not turn, a Delta's,
        a five-bar's) a 3-D translation joint, which makes a Delta's parallelogram constraints
        redundant (18 rows of rank 15).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> from prm_sync.codegen import verify
    >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
    >>> q, v, _ = ref.tree_state(desc.home(), [0.0, 0.0, 0.0])
    >>> q.shape == (ref.model.nq,)
    True
    """

    def __init__(self, model: RobotModel, platform: str = "free") -> None:
        import pinocchio as pin

        self.pin = pin
        self.sym = model
        desc = model.description
        self.desc = desc
        X, Xdot = model.X, model.Xdot
        Xddot = ca.SX.sym("Xddot", desc.n_x)
        X0 = np.array(desc.home())
        self.X0 = X0
        ev = ca.Function("ev", [X], [model.R] + [lk.frame if lk.frame is not None
                                                 else self._sps_frame(lk) for lk in model.limbs])
        R0, *Rl0 = _num(ev, X0)
        C_a = R0.T  # platform-attached frame of a stub weld: the stub's orientation at X0

        def inertia(spec: BodySpec, Rl0_: Array, com: ArrayLike) -> pin.Inertia:
            """A body's spatial inertia in its joint frame, whose orientation is the body
            frame's at the home pose (Rl0_). A full body's com is the vector in its body frame
            (from the frame's origin, the joint frame's origin); a four-parameter body's is
            `com` (its centre along the limb, in the joint frame)."""
            (Ixx, Iyy, Izz), (Ixy, Ixz, Iyz) = spec.inertia, spec.products
            I_c = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]], float)
            c = Rl0_ @ np.asarray(spec.com, float) if spec.full else np.asarray(com, float)
            return pin.Inertia(spec.mass, c, Rl0_ @ I_c @ Rl0_.T)

        pm = pin.Model()
        pm.gravity = pin.Motion(np.array(desc.gravity), np.zeros(3))
        self.stubs = False
        slots: list[_Slot] = []
        angles: list[ca.SX] = []
        # (F, J_w of the child body, J_w of the parent or None for a fixed one; F_p the
        # parent's world orientation, or None)
        spheres: list[tuple[ca.SX, ca.SX, ca.SX | None, ca.SX | None]] = []
        self.actuated: list[int] = []  # v index of each actuator
        self.constraints: list[tuple[str, int, int]] = []  # (kind, frame 1, frame 2)

        # Platform: free flyer, or a translation joint whose frame is the constant R.
        plat = desc.platform
        if platform == "free":
            j_p = pm.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
            slots.append(_Slot("ff", 0))
        elif platform == "translation":
            if ca.depends_on(model.R, X):
                raise ValueError("a translation joint for a platform that turns")
            j_p = pm.addJoint(0, pin.JointModelTranslation(), pin.SE3(R0, np.zeros(3)),
                              "platform")
            slots.append(_Slot("tr", 0))
        else:
            raise ValueError(f"platform: expected 'free' or 'translation', got {platform!r}")
        pm.appendBodyToJoint(j_p, inertia(plat, np.eye(3), plat.com), pin.SE3.Identity())
        bodies = {b.name: b for b in model.bodies}

        def add_angle(parent: int, axis: ArrayLike, placement: pin.SE3, name: str,
                      expr: ca.SX) -> int:
            j: int = pm.addJoint(parent, pin.JointModelRevoluteUnaligned(np.asarray(axis, float)),
                                 placement, name)
            slots.append(_Slot("angle", len(angles)))
            angles.append(expr)
            return j

        def add_prismatic(parent: int, axis: ArrayLike, placement: pin.SE3, name: str,
                          expr: ca.SX) -> int:
            j: int = pm.addJoint(parent, pin.JointModelPrismaticUnaligned(np.asarray(axis, float)),
                                 placement, name)
            self.actuated.append(pm.joints[j].idx_v)
            slots.append(_Slot("angle", len(angles)))
            angles.append(expr)
            return j

        def add_passive(parent: int, kind: str, axis: Sequence[float] | None, Rl: ca.SX,
                        Rl0_: Array, placement: pin.SE3, name: str, body_name: str) -> int:
            """The joint(s) of kind R/U/S at the base (or slider); returns the child joint and
            the child frame F (world orientation of the child joint frame)."""
            F = Rl @ ca.DM(Rl0_).T
            if kind == "R":
                assert axis is not None  # the reader requires the axis of an R or U joint
                u = ca.DM(axis)
                w0 = ca.DM(Rl0_[:, 1])
                return add_angle(parent, axis, placement, name, _signed_angle(u, w0, F @ w0))
            if kind == "U":
                assert axis is not None
                u = ca.DM(axis)
                a2 = ca.DM(Rl0_[:, 0])
                j1 = add_angle(parent, axis, placement, name + "_u1",
                               _signed_angle(u, a2, F @ a2))
                return add_angle(j1, Rl0_[:, 0], pin.SE3.Identity(), name + "_u2",
                                 _signed_angle(F @ a2, u, F @ u))
            j: int = pm.addJoint(parent, pin.JointModelSpherical(), placement, name)
            slots.append(_Slot("sph", len(spheres)))
            spheres.append((F, bodies[body_name].Jw, None, None))
            return j

        def add_frame(joint: int, placement: pin.SE3, name: str) -> int:
            f: int = pm.addFrame(pin.Frame(name, joint, placement, pin.FrameType.OP_FRAME))
            return f

        # Friction (generalised forces, `friction`): per limb its actuated v index and actuator;
        # per damped passive joint (b, the limb-side joint, the platform's joint or None, the
        # limb axis in the joint frame for SPS's zero-spin convention or None).
        self._actuators: list[tuple[int, ActuatorSpec]] = []
        self._dampers: list[tuple[float, int, int | None, Array | None]] = []
        armature: dict[int, float] = {}
        for limb, lk, Rl0_ in zip(desc.limbs, model.limbs, Rl0):
            t = limb.type
            Rl = lk.frame if lk.frame is not None else self._sps_frame(lk)
            at = pin.SE3(np.eye(3), np.array(limb.base, float))
            if t.rotary:
                # The crank: a revolute about u at b whose angle is q (the joint frame is the
                # fixed frame at q = 0); then what the chain has at the elbow (its frames
                # world-aligned at the home pose, Rl0_ the distal body's frame there), whose
                # end(s) a 3D point constraint ties to the platform.
                assert limb.base_axis is not None and limb.arm_axis is not None
                assert limb.arm is not None and limb.length is not None
                crank = limb.bodies[0]
                u = np.array(limb.base_axis, float)
                r0 = np.array(limb.arm_axis, float)
                F0 = np.column_stack([u, r0, np.cross(u, r0)])  # the crank frame at q = 0
                j_c = pm.addJoint(0, pin.JointModelRevoluteUnaligned(u), at, f"R_{limb.name}")
                self.actuated.append(pm.joints[j_c].idx_v)
                slots.append(_Slot("angle", len(angles)))
                angles.append(lk.q)
                pm.appendBodyToJoint(j_c, inertia(crank, F0, r0 * crank.com if not crank.full
                                                  else np.zeros(3)), pin.SE3.Identity())
                qc = lk.q
                Uc = ca.DM(np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]]))
                R_c = ca.DM.eye(3) + ca.sin(qc) * Uc + (1 - ca.cos(qc)) * (Uc @ Uc)
                F_rod = Rl @ ca.DM(Rl0_).T
                a_A = np.array(limb.platform, float)
                elbow = r0 * limb.arm
                # (elbow offset in the crank frame, platform point, distal body)
                ends = [(np.zeros(3), a_A, limb.bodies[1])]
                if t.chain == "parallelogram":
                    assert limb.width is not None and limb.platform_axis is not None
                    half_c = 0.5 * limb.width * u
                    half_p = 0.5 * limb.width * np.array(limb.platform_axis, float)
                    ends = [(half_c, a_A + half_p, limb.bodies[1]),
                            (-half_c, a_A - half_p, limb.bodies[2])]
                for k_end, (off, point, spec) in enumerate(ends):
                    tag = f"{limb.name}_{k_end}"
                    place = pin.SE3(np.eye(3), elbow + off)
                    if t.chain in ("rod", "parallelogram"):  # a spherical joint at the elbow
                        j_e = pm.addJoint(j_c, pin.JointModelSpherical(), place, f"S_{tag}")
                        slots.append(_Slot("sph", len(spheres)))
                        spheres.append((F_rod, bodies[spec.name].Jw,
                                        ca.DM(u) @ ca.jacobian(qc, X), R_c))
                    elif t.chain == "planar":  # a revolute about u, relative to the crank
                        w0 = ca.DM(Rl0_[:, 1])
                        j_e = add_angle(j_c, u, place, f"R_{tag}",
                                        _signed_angle(ca.DM(u), w0, F_rod @ w0) - qc)
                    else:  # RUS: a universal joint, first about v (fixed in the crank), then
                        # about the rod's x. Its first joint frame is R_c(q) R_c(q0)^T, so that
                        # the rod's is F (world-aligned at home): G = R_c(q0) R_c(q)^T F =
                        # Rot(v(q0), t1) Rot(x0, t2) with v(q0) = R_c(q0) v, x0 the home x
                        Rc0 = np.array(ca.evalf(ca.substitute(R_c, X, ca.DM(X0))), float)
                        e0 = np.array(limb.elbow_axis if limb.elbow_axis is not None else u,
                                      float)
                        ax1 = Rc0 @ e0
                        G = ca.DM(Rc0) @ R_c.T @ F_rod
                        a2 = ca.DM(Rl0_[:, 0])
                        j_1 = add_angle(j_c, ax1, pin.SE3(Rc0.T, elbow + off), f"U_{tag}_1",
                                        _signed_angle(ca.DM(ax1), a2, G @ a2))
                        j_e = add_angle(j_1, Rl0_[:, 0], pin.SE3.Identity(), f"U_{tag}_2",
                                        _signed_angle(G @ a2, ca.DM(ax1), G @ ca.DM(ax1)))
                    pm.appendBodyToJoint(j_e, inertia(spec, Rl0_, Rl0_[:, 2] * spec.com),
                                         pin.SE3.Identity())
                    f1 = add_frame(j_e, pin.SE3(np.eye(3), Rl0_[:, 2] * limb.length),
                                   f"end_{tag}")
                    f2 = add_frame(j_p, pin.SE3(np.eye(3), point), f"at_{tag}")
                    self.constraints.append(("3D", f1, f2))
                if limb.actuator is not None:
                    act = limb.actuator
                    self._actuators.append((self.actuated[-1], act))
                    armature[self.actuated[-1]] = act.inertia * act.ratio ** 2
                continue
            lo, hi = limb.bodies
            if not t.slider:
                j_b = add_passive(0, t.base, limb.base_axis, Rl, Rl0_, at, f"base_{limb.name}",
                                  lo.name)
                pm.appendBodyToJoint(j_b, inertia(lo, Rl0_, Rl0_[:, 2] * lo.com),
                                     pin.SE3.Identity())
                j_e = add_prismatic(j_b, Rl0_[:, 2], pin.SE3.Identity(), f"P_{limb.name}",
                                    lk.q)
                pm.appendBodyToJoint(j_e, inertia(hi, Rl0_, -Rl0_[:, 2] * hi.com),
                                     pin.SE3.Identity())
                end = pin.SE3.Identity()  # the platform joint centre
            else:
                assert limb.length is not None  # the reader requires it of a slider limb
                e = np.array(limb.slider_axis, float)
                j_s = add_prismatic(0, e, at, f"P_{limb.name}", lk.q)
                pm.appendBodyToJoint(j_s, inertia(lo, np.eye(3), e * lo.com), pin.SE3.Identity())
                j_e = add_passive(j_s, t.base, limb.base_axis, Rl, Rl0_, pin.SE3.Identity(),
                                  f"link_{limb.name}", hi.name)
                pm.appendBodyToJoint(j_e, inertia(hi, Rl0_, Rl0_[:, 2] * hi.com),
                                     pin.SE3.Identity())
                end = pin.SE3(np.eye(3), Rl0_[:, 2] * limb.length)
            idx = self.actuated[-1]
            if limb.actuator is not None:
                act = limb.actuator
                self._actuators.append((idx, act))
                armature[idx] = act.inertia * act.ratio ** 2  # the reflected rotor inertia
            if limb.damping is not None:
                # the limb frame's joint (the upper body's or the link's: the limb frame's
                # angular velocity) against the base (or the translating slider), and
                # against the platform
                spin = None if lk.frame is not None else Rl0_[:, 2]
                self._dampers += [(limb.damping[0], j_e, None, spin),
                                  (limb.damping[1], j_e, j_p, spin)]
            a_A = np.array(limb.platform, float)
            if t.platform == "S":
                f1 = add_frame(j_e, end, f"end_{limb.name}")
                f2 = add_frame(j_p, pin.SE3(np.eye(3), a_A), f"at_{limb.name}")
                self.constraints.append(("3D", f1, f2))
                continue
            # R or U at the platform: in the chain, ending in a massless stub welded on.
            self.stubs = True
            F = Rl @ ca.DM(Rl0_).T
            Rel = F.T @ model.R @ ca.DM(C_a)  # = Rot(a1, t1) [Rot(a2, t2)]
            if t.platform == "R":
                a1 = ca.DM(Rl0_[:, 1])
                w = ca.DM(Rl0_[:, 0])
                j_t = add_angle(j_e, Rl0_[:, 1], pin.SE3.Identity(), f"R_{limb.name}",
                                _signed_angle(a1, w, Rel @ w))
            else:
                a1 = ca.DM(Rl0_[:, 0])
                a2_np = R0 @ np.array(limb.platform_axis, float)
                a2 = ca.DM(a2_np)
                j_1 = add_angle(j_e, Rl0_[:, 0], pin.SE3.Identity(), f"U_{limb.name}_1",
                                _signed_angle(a1, a2, Rel @ a2))
                j_t = add_angle(j_1, a2_np, pin.SE3.Identity(), f"U_{limb.name}_2",
                                _signed_angle(Rel @ a2, a1, Rel @ a1))
            f1 = add_frame(j_t, pin.SE3.Identity(), f"stub_{limb.name}")
            f2 = add_frame(j_p, pin.SE3(C_a, a_A), f"at_{limb.name}")
            self.constraints.append(("6D", f1, f2))

        arm = np.zeros(pm.nv)
        arm[list(armature)] = list(armature.values())
        pm.armature = arm
        self.model = pm
        self.data = pm.createData()
        self.slots = slots
        # Closed-form map task state -> tree state, and the forward map of accelerations.
        ang = ca.vertcat(*angles)
        J_ang = ca.jacobian(ang, X)
        R = model.R
        v_lin = R.T @ (model.J_p[:3, :] @ Xdot)
        w_loc = R.T @ (model.J_p[3:, :] @ Xdot)
        acc_p = model.J_p @ Xddot + ca.jtimes(model.J_p @ Xdot, X, Xdot)
        ff_a = ca.vertcat(R.T @ acc_p[:3] - ca.cross(w_loc, v_lin), R.T @ acc_p[3:])
        ang_a = J_ang @ Xddot + ca.jtimes(J_ang @ Xdot, X, Xdot)
        sph_v: list[ca.SX] = []
        sph_a: list[ca.SX] = []
        sph_F: list[ca.SX] = []
        for F, Jw, Jw_par, F_par in spheres:
            w_c = Jw @ Xdot
            a_c = Jw @ Xddot + ca.jtimes(w_c, X, Xdot)
            if Jw_par is None or F_par is None:
                sph_F.append(ca.vec(F))
                sph_v.append(F.T @ w_c)
                sph_a.append(F.T @ a_c)
                continue
            # relative to a turning parent: Q = F_par^T F, v = F^T (w_c - w_par), and
            # dv/dt = F^T (a_c - a_par + w_c x w_par)
            w_par = Jw_par @ Xdot
            a_par = Jw_par @ Xddot + ca.jtimes(w_par, X, Xdot)
            sph_F.append(ca.vec(F_par.T @ F))
            sph_v.append(F.T @ (w_c - w_par))
            sph_a.append(F.T @ (a_c - a_par + ca.cross(w_c, w_par)))

        def cat(xs: list[ca.SX]) -> ca.SX:
            return ca.vertcat(*xs) if xs else ca.SX.zeros(0, 1)
        self._map = ca.Function(
            "tree", [X, Xdot, Xddot],
            [model.p, ca.vec(R), ang, cat(sph_F), ca.vertcat(v_lin, w_loc), J_ang @ Xdot,
             cat(sph_v), ff_a, ang_a, cat(sph_a)])

    @staticmethod
    def _sps_frame(lk: LimbKinematics) -> ca.SX:
        """Some frame with z along an SPS limb (its spin is immaterial for its symmetric
        bodies); the velocities use the zero-spin w = s x sdot, not this frame's."""
        s = lk.s
        x = ca.cross(ca.DM([1.0, 0.0, 0.0]), s)  # an SPS limb along x would need another
        x = x / ca.norm_2(x)
        return ca.horzcat(x, ca.cross(s, x), s)

    # ----------------------------------------------------------------------------------------
    @overload
    def tree_state(self, X: Vector, Xdot: Vector, Xddot: None = None
                   ) -> tuple[Array, Array, None]: ...

    @overload
    def tree_state(self, X: Vector, Xdot: Vector, Xddot: Vector) -> tuple[Array, Array, Array]:
        ...

    def tree_state(self, X: Vector, Xdot: Vector, Xddot: Vector | None = None
                   ) -> tuple[Array, Array, Array | None]:
        """The tree's state for a task state.

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        Xddot : array_like, shape (n_x,), optional
            The generated Xddot, mapped forward.

        Returns
        -------
        tuple of (ndarray, ndarray, ndarray or None)
            q, v and qddot of the tree (None if Xddot is None).

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> from prm_sync.codegen import pipeline
        >>> model = pipeline.build(desc)
        >>> from prm_sync.codegen import verify
        >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
        >>> q, v, a = ref.tree_state(desc.home(), [0.1, 0.0, 0.0], [0.0, 0.0, 0.0])
        >>> v.shape == a.shape == (ref.model.nv,)
        True
        """
        pin = self.pin
        n = self.desc.n_x
        out = _num(self._map, X, Xdot, np.zeros(n) if Xddot is None else Xddot)
        p, Rv, ang, sphF, ffv, angv, sphv, ffa, anga, spha = (o.ravel() for o in out)
        R = Rv.reshape(3, 3, order="F")
        q: list[float] = []
        v: list[float] = []
        a: list[float] = []
        for slot in self.slots:
            if slot.kind == "ff":
                q += [*p, *pin.Quaternion(R).coeffs()]
                v += list(ffv)
                a += list(ffa)
            elif slot.kind == "tr":  # R is constant: R^T p, R^T pdot, R^T pddot
                q += list(R.T @ p)
                v += list(ffv[:3])
                a += list(ffa[:3])
            elif slot.kind == "angle":
                q.append(ang[slot.index])
                v.append(angv[slot.index])
                a.append(anga[slot.index])
            else:
                k = slot.index
                F = sphF[9 * k: 9 * k + 9].reshape(3, 3, order="F")
                q += list(pin.Quaternion(F).coeffs())
                v += list(sphv[3 * k: 3 * k + 3])
                a += list(spha[3 * k: 3 * k + 3])
        return np.array(q), np.array(v), (None if Xddot is None else np.array(a))

    def constraint_terms(self, q: Array, v: Array) -> tuple[Array, Array, Array]:
        """The loop closures at a tree state.

        Parameters
        ----------
        q, v : ndarray
            The tree's configuration and velocity.

        Returns
        -------
        tuple of (ndarray, ndarray, ndarray)
            The position residual of the closures, their Jacobian J_c and drift gamma (J_c qddot
            + gamma = 0).

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> from prm_sync.codegen import pipeline
        >>> model = pipeline.build(desc)
        >>> from prm_sync.codegen import verify
        >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
        >>> res, J, gamma = ref.constraint_terms(*ref.tree_state(desc.home(), [0.0] * 3)[:2])
        >>> bool(abs(res).max() < 1e-9), J.shape[1] == ref.model.nv
        (True, True)
        """
        pin, pm, data = self.pin, self.model, self.data
        pin.forwardKinematics(pm, data, q, v, np.zeros(pm.nv))
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        res: list[Array] = []
        rows: list[Array] = []
        drift: list[Array] = []
        for kind, f1, f2 in self.constraints:
            J1 = pin.getFrameJacobian(pm, data, f1, LWA)
            J2 = pin.getFrameJacobian(pm, data, f2, LWA)
            a1 = pin.getFrameClassicalAcceleration(pm, data, f1, LWA)
            a2 = pin.getFrameClassicalAcceleration(pm, data, f2, LWA)
            M1, M2 = data.oMf[f1], data.oMf[f2]
            if kind == "3D":
                res.append(M1.translation - M2.translation)
                rows.append(J1[:3] - J2[:3])
                drift.append(a1.linear - a2.linear)
            else:
                res.append(pin.log6(M2.inverse() * M1).vector)
                rows.append(J1 - J2)
                drift.append(np.concatenate([a1.linear - a2.linear, a1.angular - a2.angular]))
        return np.concatenate(res), np.vstack(rows), np.concatenate(drift)

    def tau(self, tau_a: ArrayLike) -> Array:
        """The tree's generalized forces of actuator forces.

        Parameters
        ----------
        tau_a : array_like, shape (n_q,)
            N.

        Returns
        -------
        ndarray, shape (nv,)
            tau_a at the actuated joints, zero elsewhere.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> from prm_sync.codegen import pipeline
        >>> model = pipeline.build(desc)
        >>> from prm_sync.codegen import verify
        >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
        >>> float(ref.tau([1.0, 2.0, 3.0, 4.0]).sum())
        10.0
        """
        t = np.zeros(self.model.nv)
        t[self.actuated] = tau_a
        return t

    def friction(self, q: Array, v: Array) -> Array:
        """The tree's generalised friction forces: the actuators' and the passive joints'.

        At each actuated prismatic joint -(Fv qdot + Fc sign(qdot) + Fo) (sign(0) = 0); for
        each damped passive joint the torque -b omega_rel on the limb frame's body and
        +b omega_rel on the other (the base: none; the platform), omega_rel = (J_1 - J_2) v
        from the bodies' angular-velocity Jacobians, so -b (J_1 - J_2)^T (J_1 - J_2) v. An
        SPS limb's angular velocity is taken without its spin about the limb (the model's
        zero-spin convention, docs/robots.md section 3).

        Parameters
        ----------
        q, v : ndarray
            The tree's configuration and velocity.

        Returns
        -------
        ndarray, shape (nv,)
            (N, N m); zero for ideal actuators and undamped joints.

        Examples
        --------
        >>> import dataclasses
        >>> import numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline, verify
        >>> from prm_sync.codegen.description import ActuatorSpec
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> viscous = ActuatorSpec(viscous=50.0)               # with viscous actuators
        >>> desc = dataclasses.replace(desc, limbs=tuple(
        ...     dataclasses.replace(limb, actuator=viscous) for limb in desc.limbs))
        >>> ref = verify.PinocchioReference(pipeline.build(desc, only=()))  # needs pin
        >>> q, v, _ = ref.tree_state(desc.home(), [0.1, 0.0, 0.0])
        >>> f = ref.friction(q, v)
        >>> bool(np.allclose(f[ref.actuated], -50.0 * v[ref.actuated]))
        True
        """
        pin, pm, data = self.pin, self.model, self.data
        out = np.zeros(pm.nv)
        for idx, act in self._actuators:
            qd = v[idx]
            out[idx] -= act.viscous * qd + act.coulomb * np.sign(qd) + act.offset
        if self._dampers:
            pin.computeJointJacobians(pm, data, q)
            LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            for b, j1, j2, spin in self._dampers:
                J: Array = pin.getJointJacobian(pm, data, j1, LWA)[3:]
                if spin is not None:  # SPS: without the spin about the limb
                    s = data.oMi[j1].rotation @ spin
                    J = J - np.outer(s, s @ J)
                if j2 is not None:
                    J = J - pin.getJointJacobian(pm, data, j2, LWA)[3:]
                out -= b * (J.T @ (J @ v))
        return out

    def forward_dynamics(self, q: Array, v: Array, tau_a: ArrayLike) -> Array:
        """Constrained qddot by the null-space method (module docstring).

        Parameters
        ----------
        q, v : ndarray
            The tree's configuration and velocity.
        tau_a : array_like, shape (n_q,)
            Actuator forces (N).

        Returns
        -------
        ndarray, shape (nv,)

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> from prm_sync.codegen import pipeline
        >>> model = pipeline.build(desc)
        >>> from prm_sync.codegen import verify
        >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
        >>> q, v, _ = ref.tree_state(desc.home(), [0.0] * 3)
        >>> ref.forward_dynamics(q, v, [40.0] * 4).shape == (ref.model.nv,)
        True
        """
        pin, pm, data = self.pin, self.model, self.data
        M: Array = pin.crba(pm, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h: Array = pin.nle(pm, data, q, v)
        _, J, gamma = self.constraint_terms(q, v)
        U, S, Vt = np.linalg.svd(J)
        rank = int(np.sum(S > 1e-10 * S[0]))
        Z: Array = Vt[rank:].T
        a_p: Array = -np.linalg.pinv(J, rcond=1e-10) @ gamma
        tau = self.tau(tau_a) + self.friction(q, v)
        y = np.linalg.solve(Z.T @ M @ Z, Z.T @ (tau - h - M @ a_p))
        return a_p + Z @ y

    def rigid_constraints(self) -> tuple[pin.StdVec_RigidConstraintModel,
                                         pin.StdVec_RigidConstraintData]:
        """The loop closures as Pinocchio's constraint models and their data: a 3D contact
        at a spherical platform joint, a 6D weld at a stub's end (frames in LOCAL).

        Returns
        -------
        (pinocchio.StdVec_RigidConstraintModel, pinocchio.StdVec_RigidConstraintData)

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline, verify
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> ref = verify.PinocchioReference(pipeline.build(desc, only=()))  # needs pin
        >>> models, datas = ref.rigid_constraints()
        >>> [m.type.name for m in models], len(datas)       # every limb ends in a welded stub
        (['CONTACT_6D', 'CONTACT_6D', 'CONTACT_6D', 'CONTACT_6D'], 4)
        """
        pin, pm = self.pin, self.model
        kinds = {"3D": pin.ContactType.CONTACT_3D, "6D": pin.ContactType.CONTACT_6D}
        models = pin.StdVec_RigidConstraintModel()
        for kind, f1, f2 in self.constraints:
            F1, F2 = pm.frames[f1], pm.frames[f2]
            models.append(pin.RigidConstraintModel(kinds[kind], pm, F1.parentJoint,
                                                   F1.placement, F2.parentJoint,
                                                   F2.placement, pin.ReferenceFrame.LOCAL))
        datas = pin.StdVec_RigidConstraintData()
        for cm in models:
            datas.append(cm.createData())
        return models, datas

    def pin_dynamics(self, q: Array, v: Array, tau_a: ArrayLike) -> Array:
        """``pinocchio.constraintDynamics`` (proximal), for trees without stubs.

        Only when all platform joints are spherical: 3D contact constraints between limb ends and
        platform points.

        Parameters
        ----------
        q, v : ndarray
            The tree's configuration and velocity.
        tau_a : array_like, shape (n_q,)
            Actuator forces (N).

        Returns
        -------
        ndarray, shape (nv,)

        Raises
        ------
        ValueError
            If the tree has massless stubs (use `forward_dynamics`).

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> from prm_sync.codegen import pipeline
        >>> model = pipeline.build(desc)
        >>> from prm_sync.codegen import verify
        >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
        >>> q, v, _ = ref.tree_state(desc.home(), [0.0] * 3)
        >>> try:
        ...     ref.pin_dynamics(q, v, [40.0] * 4)       # the 2RPU-2SPR has R and U joints
        ... except ValueError as exc:
        ...     print(exc)
        the tree has massless stubs; use forward_dynamics
        """
        pin, pm = self.pin, self.model
        if self.stubs:
            raise ValueError("the tree has massless stubs; use forward_dynamics")
        models, datas = self.rigid_constraints()
        data = pm.createData()
        pin.initConstraintDynamics(pm, data, models, datas)
        prox = pin.ProximalSettings(1e-14, 1e-12, 50)
        tau = self.tau(tau_a) + self.friction(q, v)
        qddot: Array = pin.constraintDynamics(pm, data, q, v, tau, models, datas, prox)
        return qddot


# --------------------------------------------------------------------------------------------
# Property checks of the generated model (any description); each returns the measured error.

def compare_with_pinocchio(model: RobotModel, ref: PinocchioReference, n_states: int = 25,
                           seed: int = 1, use_pin_dynamics: bool = False) -> dict[str, float]:
    """Generated forward dynamics against Pinocchio's constrained dynamics at random states.

    Parameters
    ----------
    model : RobotModel
    ref : PinocchioReference
    n_states, seed : int, optional
        Random states.

    Returns
    -------
    dict of str to float
        The worst relative errors ("qddot" in joint space, "Xddot" in task space) and the
        worst closure residuals of the mapped states ("position residual", "velocity
        residual").

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> from prm_sync.codegen import verify
    >>> ref = verify.PinocchioReference(model)             # needs pin (Pinocchio)
    >>> worst = verify.compare_with_pinocchio(model, ref, n_states=3)
    >>> bool(worst["Xddot"] < 1e-9)
    True
    """
    from .closure import workspace_states

    desc = model.description
    rng = np.random.default_rng(seed)
    th = desc.theta()
    fd = model["forward_dynamics"]
    J0f = model["jacobian"]
    worst = {"qddot": 0.0, "Xddot": 0.0, "position residual": 0.0, "velocity residual": 0.0}
    for x in workspace_states(desc, n_states, seed):
        xd = rng.normal(scale=0.3, size=desc.n_x)
        tau_a = rng.normal(scale=30.0, size=desc.n_q)
        J0 = np.array(J0f(x), float)
        xdd = np.array(fd(x, xd, J0.T @ tau_a, th, np.zeros(6)), float).ravel()
        q, v, a_gen = ref.tree_state(x, xd, xdd)
        res, Jc, _ = ref.constraint_terms(q, v)
        worst["position residual"] = max(worst["position residual"], np.max(np.abs(res)))
        worst["velocity residual"] = max(worst["velocity residual"], np.max(np.abs(Jc @ v)))
        a_pin = ref.pin_dynamics(q, v, tau_a) if use_pin_dynamics else \
            ref.forward_dynamics(q, v, tau_a)
        worst["qddot"] = max(worst["qddot"], np.max(np.abs(a_pin - a_gen))
                             / np.max(np.abs(a_pin)))
        # Task accelerations from Pinocchio's qddot: a = J_t Xddot + Jdot_t Xdot.
        _, _, a_bias = ref.tree_state(x, xd, np.zeros(desc.n_x))
        J_t = np.column_stack([ref.tree_state(x, xd, e)[2] - a_bias for e in np.eye(desc.n_x)])
        x_pin = np.linalg.lstsq(J_t, a_pin - a_bias, rcond=None)[0]
        worst["Xddot"] = max(worst["Xddot"], np.max(np.abs(x_pin - xdd)) / np.max(np.abs(xdd)))
    return worst


def random_states(desc: Description, n: int, seed: int) -> tuple[Array, Array, Array, Array]:
    """Random task states of the workspace, for the property checks.

    Parameters
    ----------
    desc : Description
    n, seed : int

    Returns
    -------
    tuple of 4 ndarray, shape (n, n_x)
        X (`prm_sync.codegen.closure.workspace_states`), Xdot, Xdot_r and Xddot_r
        (standard normal).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen.verify import random_states
    >>> [a.shape for a in random_states(desc, 2, 0)]
    [(2, 3), (2, 3), (2, 3), (2, 3)]
    """
    from .closure import workspace_states

    rng = np.random.default_rng(seed)
    X = workspace_states(desc, n, seed)
    return X, rng.normal(size=(n, desc.n_x)), rng.normal(size=(n, desc.n_x)), \
        rng.normal(size=(n, desc.n_x))


def property_errors(model: RobotModel, n_states: int = 20, seed: int = 2) -> dict[str, float]:
    """The structural properties of the dynamics at random states (any theta).

    M symmetric positive definite (smallest eigenvalue / largest), Mdot - 2C skew, and
    Y theta = M Xddot_r + C Xdot_r + N + the friction of Xdot (the bias h minus C Xdot + N).

    Parameters
    ----------
    model : RobotModel
    n_states, seed : int, optional

    Returns
    -------
    dict of str to float
        "M asymmetry", "M min eig / max eig", "Mdot - 2C skew", "Y theta".

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> from prm_sync.codegen import verify
    >>> errors = verify.property_errors(model, n_states=3)
    >>> bool(errors["Mdot - 2C skew"] < 1e-12), bool(errors["M min eig / max eig"] > 0)
    (True, True)
    """
    desc = model.description
    n = desc.n_x
    Mdot = ca.reshape(ca.jtimes(ca.vec(model.M), model.X, model.Xdot), n, n)
    skew_f = ca.Function("skew", [model.X, model.Xdot, model.theta],
                         [Mdot - 2 * model.C, Mdot])
    th0 = desc.theta()
    rng = np.random.default_rng(seed)
    out = {"M asymmetry": 0.0, "M min eig / max eig": np.inf, "Mdot - 2C skew": 0.0,
           "Y theta": 0.0}
    for x, v, vr, ar in zip(*random_states(desc, n_states, seed)):
        th = th0 * rng.uniform(0.5, 1.5, th0.size)
        M = np.array(model["mass_matrix"](x, th), float)
        out["M asymmetry"] = max(out["M asymmetry"], np.max(np.abs(M - M.T)) / np.max(np.abs(M)))
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        out["M min eig / max eig"] = min(out["M min eig / max eig"], ev[0] / ev[-1])
        A, Md = (np.array(o, float) for o in skew_f(x, v, th))
        out["Mdot - 2C skew"] = max(out["Mdot - 2C skew"],
                                    np.max(np.abs(A + A.T)) / max(1.0, np.max(np.abs(Md))))
        Y = np.array(model["regressor"](x, v, vr, ar), float)
        C = np.array(model["coriolis"](x, v, th), float)
        N = np.array(model["gravity"](x, th, np.zeros(6)), float).ravel()
        # the friction force of v: what the bias h = C v + N + friction adds
        friction = np.array(model["bias"](x, v, th, np.zeros(6)), float).ravel() - C @ v - N
        rhs = M @ ar + C @ vr + N + friction
        out["Y theta"] = max(out["Y theta"], np.max(np.abs(Y @ th - rhs))
                             / max(1.0, np.max(np.abs(rhs))))
    return out


def energy_drift(model: RobotModel, duration: float = 0.2, dt: float = 1e-3, speed: float = 0.3,
                 seed: int = 3) -> tuple[float, float]:
    """The energy drift of the unforced plant (F_X = 0, gravity only), integrated by RK4.

    From the home pose with a random velocity.

    Parameters
    ----------
    model : RobotModel
    duration : float, optional
        s.
    dt : float, optional
        RK4 step (s).
    speed : float, optional
        Scale of the random initial velocity.
    seed : int, optional

    Returns
    -------
    tuple of (float, float)
        max abs(E(t) - E(0)) / max kinetic energy, and the distance travelled in X.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> from prm_sync.codegen import verify
    >>> drift, travelled = verify.energy_drift(model, duration=0.02)
    >>> bool(drift < 1e-8), bool(travelled > 0)
    (True, True)
    """
    desc = model.description
    th = desc.theta()
    rng = np.random.default_rng(seed)
    n = desc.n_x
    s = ca.SX.sym("s", 2 * n)
    zero = ca.DM.zeros(n)

    def f(state: ca.SX) -> ca.SX:
        return ca.vertcat(state[n:], model["forward_dynamics"](state[:n], state[n:], zero, th,
                                                               ca.DM.zeros(6)))

    k1 = f(s)
    k2 = f(s + 0.5 * dt * k1)
    k3 = f(s + 0.5 * dt * k2)
    k4 = f(s + dt * k3)
    steps = int(round(duration / dt))
    step = ca.Function("rk4", [s], [s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    s0 = np.concatenate([desc.home(), rng.normal(scale=speed, size=n)])
    traj = np.column_stack([s0, np.array(step.mapaccum(steps)(s0))])
    energy = model["energy"]
    T, V = (np.array(o, float).ravel() for o in energy.map(traj.shape[1])(traj[:n], traj[n:],
                                                                         th))
    E = T + V
    travelled = float(np.max(np.abs(traj[:n, -1] - traj[:n, 0])))
    return float(np.max(np.abs(E - E[0])) / np.max(T)), travelled
