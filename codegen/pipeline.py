"""The symbolic pipeline for any robot description (docs/robots.md).

`build(description)` turns a Description (codegen.description) into the same SymbolicModel as
codegen.model.build_model gives for the 2RPU-2SPR: the platform pose p(X), R(X) parsed from the
description's expressions, each limb's kinematics from the joint library (codegen.joints), the
bodies' exact angular velocities from [w x] = Rdot R^T of the frames the joints impose, and then
M, C, N, Y, forward dynamics and minimum-norm actuator forces by the Functions of
codegen.model (the same code for every robot). Before anything is returned, `check` makes sure
that the joints close the loop for the platform pose, at the home pose and at random poses of
the workspace; a description that does not is refused with the limb, the field and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import base_parameters, expressions
from .description import Description, DescriptionError
from .joints import LimbKinematics, limb_kinematics
from .model import (
    Body,
    SymbolicModel,
    add_functions,
    angular_velocity_jacobian,
    skew,
    time_derivative,
)

CHECK_STATES = 40  # random workspace poses at which the loop closure is checked
CHECK_SEED = 20260
CLOSURE_TOL = 1e-9  # |condition| (a cosine) accepted as zero
REGULAR_MIN = 1e-3  # smallest |value| of a quantity that must stay away from zero
RANK_TOL = 1e-8  # relative singular value counted as zero in the mobility check


def rot(axis: str, angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == "x":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == "y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


class AxisymmetricBody(Body):
    """A body of an SPS limb: no frame; inertia symmetric about the limb axis s (= R here),
    I = (Ixx + Iyy)/2 (1 - s s^T) + Izz s s^T, and zero spin (joints module docstring)."""

    def inertia_world(self) -> ca.SX:
        s = self.R
        transverse = 0.5 * (self.I_body[0] + self.I_body[1])
        return transverse * (ca.SX.eye(3) - s @ s.T) + self.I_body[2] * (s @ s.T)


@dataclass
class RobotModel(SymbolicModel):
    """A SymbolicModel built from a description, with the limbs' kinematics kept."""

    limbs: list[LimbKinematics] = field(default_factory=list)
    T: ca.SX | None = None
    V: ca.SX | None = None

    @property
    def theta_names(self) -> tuple[str, ...]:
        return self.description.theta_names


def pose(desc: Description, X: ca.SX) -> tuple[ca.SX, ca.SX]:
    """p(X) and R(X) from the description's expressions."""
    symbols = {c.name: X[k] for k, c in enumerate(desc.coordinates)}
    for name, text in desc.defines:
        symbols[name] = expressions.parse(text, symbols)
    p = ca.vertcat(*[expressions.parse(t, symbols) for t in desc.position])
    if desc.rotation is not None:
        R = None
        for axis, text in desc.rotation:
            Rk = rot(axis, expressions.parse(text, symbols))
            R = Rk if R is None else R @ Rk
    else:
        R = ca.vertcat(*[ca.horzcat(*[expressions.parse(t, symbols) for t in row])
                         for row in desc.matrix])
    return p, R


def build(desc: Description, *, check: bool = True,
          only: tuple[str, ...] | None = None) -> RobotModel:
    """Every expression and Function of the model of one description (only: just these
    Functions of codegen.model.add_functions, and `pose`)."""
    n_x, n_b = desc.n_x, len(desc.bodies())
    X = ca.SX.sym("X", n_x)
    Xdot = ca.SX.sym("Xdot", n_x)
    theta = ca.SX.sym("theta", 4 * n_b)
    wrench = ca.SX.sym("wrench", 6)

    p, R = pose(desc, X)
    limbs = [limb_kinematics(limb, p, R) for limb in desc.limbs]
    q = ca.vertcat(*[lk.q for lk in limbs])

    J_vp = ca.jacobian(p, X)
    J_wp = angular_velocity_jacobian(R, X)
    J_p = ca.vertcat(J_vp, J_wp)
    J_q = ca.vertcat(*[lk.jq for lk in limbs])
    J0 = J_q @ J_p

    params = [theta[4 * k: 4 * k + 4] for k in range(n_b)]
    plat = desc.platform
    r_p = p if not any(plat.com) else p + R @ ca.DM(list(plat.com))
    bodies = [Body(plat.name, r_p, R, ca.jacobian(r_p, X), angular_velocity_jacobian(R, X),
                   params[0][0], params[0][1:4])]
    for lk in limbs:
        for body in lk.bodies:
            k = len(bodies)
            Jv = ca.jacobian(body.r, X)
            if body.R is None:  # SPS: w = s x sdot (zero spin)
                Jw = skew(body.s) @ ca.jacobian(body.s, X)
                bodies.append(AxisymmetricBody(body.spec.name, body.r, body.s, Jv, Jw,
                                               params[k][0], params[k][1:4]))
                continue
            Rb = body.R if isinstance(body.R, ca.SX) else ca.SX(body.R)
            Jw = angular_velocity_jacobian(Rb, X) if ca.depends_on(Rb, X) \
                else ca.SX.zeros(3, n_x)
            bodies.append(Body(body.spec.name, body.r, Rb, Jv, Jw, params[k][0],
                               params[k][1:4]))

    gravity = ca.DM(list(desc.gravity))
    M = ca.SX.zeros(n_x, n_x)
    C = ca.SX.zeros(n_x, n_x)
    N = -J_p.T @ wrench
    V = ca.SX(0)
    for body in bodies:
        inertia = body.inertia_world()
        w = body.Jw @ Xdot
        M += body.m * body.Jv.T @ body.Jv + body.Jw.T @ inertia @ body.Jw
        C += body.m * body.Jv.T @ time_derivative(body.Jv, X, Xdot)
        C += body.Jw.T @ (inertia @ time_derivative(body.Jw, X, Xdot)
                          + skew(w) @ inertia @ body.Jw)
        N -= body.m * body.Jv.T @ gravity
        V -= body.m * ca.dot(gravity, body.r)
    T = 0.5 * ca.dot(Xdot, M @ Xdot)

    model = RobotModel(None, X, Xdot, theta, wrench, p, R, q,
                       ca.horzcat(*[lk.s for lk in limbs]).T, J_p, J_q, J0, bodies, M, C, N,
                       description=desc, limbs=limbs, T=T, V=V)
    if check:
        check_description(model)
    add_functions(model, V=V, T=T, pose_from_rotation=desc.from_rotation, only=only)
    opts = {"cse": True}
    model.functions["pose"] = ca.Function("pose", [X], [p, R], ["X"], ["p", "R"], opts)
    return model


# --------------------------------------------------------------------------------------------
# Checks: the joints close the loop, nothing is singular, the actuators drive the pose.

def workspace_states(desc: Description, n: int, seed: int) -> np.ndarray:
    """n random poses (n x n_x), uniform in the description's coordinate ranges."""
    rng = np.random.default_rng(seed)
    lo = np.array([c.lower for c in desc.coordinates])
    hi = np.array([c.upper for c in desc.coordinates])
    return lo + (hi - lo) * rng.uniform(size=(n, desc.n_x))


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in x) + "]"


def check_description(m: RobotModel) -> None:
    """DescriptionError (limb, field, reason) unless the joints close the loop over the
    workspace (docs/robots.md, "Checks")."""
    desc = m.description
    states = np.vstack([np.array(desc.home())[None, :],
                        workspace_states(desc, CHECK_STATES, CHECK_SEED)])
    # The rotation of a `matrix` pose must be a rotation.
    if desc.matrix is not None:
        f = ca.Function("RtR", [m.X], [m.R.T @ m.R - ca.DM.eye(3), ca.det(m.R)])
        for x in states:
            E, det = (np.array(o, float) for o in f(x))
            if np.max(np.abs(E)) > 1e-9 or det.item() < 0:
                raise DescriptionError(desc.source, "pose.matrix", "R(X) is not a rotation "
                                       f"(|R^T R - I| = {np.max(np.abs(E)):.3g}, det = "
                                       f"{det.item():.3g} at X = {_fmt(x)})")
    for limb, lk in zip(desc.limbs, m.limbs):
        groups = [("conditions", lk.conditions), ("regular", lk.regular), ("real", lk.real)]
        exprs = [e for _, items in groups for _, e, _ in items]
        if not exprs:
            f = None
        else:
            f = ca.Function("c", [m.X], [ca.vertcat(*exprs)])
        if f is not None:
            for x in states:
                values = np.array(f(x), float).ravel()
                k = 0
                for kind, items in groups:
                    for fld, _, reason in items:
                        v = values[k]
                        k += 1
                        bad = (not np.isfinite(v)
                               or (kind == "conditions" and abs(v) > CLOSURE_TOL)
                               or (kind == "regular" and abs(v) < REGULAR_MIN)
                               or (kind == "real" and v < 0))
                        if bad:
                            raise DescriptionError(
                                desc.source, fld, f"the joints cannot close the loop: {reason} "
                                f"(value {v:.3g} at X = {_fmt(x)})" if kind != "regular"
                                else f"{reason} (value {v:.3g} at X = {_fmt(x)})",
                                limb=limb.name)
    # The actuated coordinates at the home pose are inside their strokes.
    qf = ca.Function("q", [m.X], [m.q])
    q_home = np.array(qf(states[0]), float).ravel()
    for limb, qv in zip(desc.limbs, q_home):
        if not limb.stroke[0] <= qv <= limb.stroke[1]:
            raise DescriptionError(desc.source, "stroke", f"at the home pose the actuated "
                                   f"coordinate is {qv:.6g}, outside the stroke "
                                   f"[{limb.stroke[0]:g}, {limb.stroke[1]:g}]", limb=limb.name)
    _check_mobility(m, states)


def constraint_gradients(m: RobotModel) -> ca.Function:
    """X -> G (c x 6): the gradient of every loop-closure condition with respect to a twist
    [dp; dphi] of the platform (fixed frame), at the pose of X. Its null space is the motion
    that the passive joints allow the platform."""
    desc = m.description
    delta = ca.SX.sym("delta", 6)
    p = m.p + delta[:3]
    R = (ca.SX.eye(3) + skew(delta[3:])) @ m.R
    rows = []
    for limb in desc.limbs:
        lk = limb_kinematics(limb, p, R)
        rows += [e for _, e, _ in lk.conditions]
    if not rows:
        return ca.Function("G", [m.X], [ca.DM.zeros(0, 6)])
    G = ca.jacobian(ca.vertcat(*rows), delta)
    G = ca.substitute(G, delta, ca.DM.zeros(6))
    return ca.Function("G", [m.X], [G])


def _rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    sv = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(sv > RANK_TOL * max(sv[0], 1e-300)))


def _check_mobility(m: RobotModel, states: np.ndarray) -> None:
    desc = m.description
    n = desc.n_x
    G_f = constraint_gradients(m)
    f = ca.Function("k", [m.X], [m.J_p, m.J_q, m.J0])
    for x in states:
        G = np.array(G_f(x), float)
        J_p, J_q, J0 = (np.array(o, float) for o in f(x))
        if _rank(J_p) != n:
            raise DescriptionError(desc.source, "pose", f"the platform pose does not depend on "
                                   f"the {n} task coordinates independently (rank of dp, "
                                   f"dR / dX is {_rank(J_p)} at X = {_fmt(x)})")
        free = 6 - _rank(G)
        if free != n:
            raise DescriptionError(desc.source, "pose", f"the limbs' passive joints leave the "
                                   f"platform {free} degrees of freedom, but the description "
                                   f"has {n} task coordinates (at X = {_fmt(x)}): the pose "
                                   "expressions fix motions that no joint constrains"
                                   if free > n else "the joints constrain motions that the "
                                   "pose expressions allow")
        if _rank(np.vstack([G, J_q])) != 6 or _rank(J0) != n:
            raise DescriptionError(desc.source, "limbs", "the actuators do not determine the "
                                   f"platform pose (rank of J0 is {_rank(J0)} of {n} at "
                                   f"X = {_fmt(x)})")


# --------------------------------------------------------------------------------------------

def sampler(desc: Description):
    """Random poses of the workspace, for base_parameters.compute."""
    # One coordinate after the other, as the 2RPU-2SPR's own sampler draws them.
    return lambda rng, n: np.column_stack([rng.uniform(c.lower, c.upper, n)
                                           for c in desc.coordinates])


def base(model: RobotModel, n_states: int = 60, seed: int = 20200):
    """The base parameters of a model built from a description (and add their Functions)."""
    desc = model.description
    bp = base_parameters.compute(model["regressor"], n_states, seed, sample=sampler(desc),
                                 theta_names=desc.theta_names)
    base_parameters.add_functions(model, bp)
    return bp
