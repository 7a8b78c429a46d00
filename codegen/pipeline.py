"""The symbolic pipeline for any robot description (docs/robots.md).

`build(description)` turns a Description (codegen.description) into a SymbolicModel with the
named Functions of codegen.symbolic (those the tests' hand-written 2RPU-2SPR also has): the
platform pose p(X), R(X) parsed from the description's expressions, each limb's kinematics
from the joint library (codegen.joints), the bodies' exact angular velocities from [w x] =
Rdot R^T of the frames the joints impose; the kinematic Functions by codegen.symbolic's
add_functions, and M, C, N, Y, forward dynamics, the plant and the controller's products by
the body-frame form of codegen.dynamics (add_dynamics_functions), whose limbs stand on the
symbols of a Jet (s and d with the derivative rules of a unit vector). Before anything is
returned, `check` (codegen.closure) makes sure that the joints close the loop for the
platform pose, at the home pose and at random poses of the workspace; a description that does
not is refused with the limb, the field and the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field

import casadi as ca

from . import base_parameters, derivatives, expressions, joint_points
from .base_parameters import BaseParameters
from .closure import check_description as check_description
from .closure import constraint_gradients as constraint_gradients
from .closure import sampler as sampler
from .closure import workspace_states as workspace_states
from .description import Description
from .dynamics import (
    Actuators,
    Damper,
    DynamicBody,
    Dynamics,
    FullBody,
    body_rate,
    body_rate_jacobian,
)
from .joints import LimbKinematics, Rates, joint_limits, limb_kinematics
from .symbolic import (
    Body,
    SymbolicModel,
    add_functions,
    angular_velocity_jacobian,
    rot,
    skew,
    spd_solve,
)

#: The Functions of codegen.symbolic.add_functions that the pipeline keeps (kinematics); the
#: dynamics are add_dynamics_functions'.
KINEMATIC = ("inverse_kinematics", "platform_jacobian", "joint_jacobian", "jacobian",
             "actuator_forces", "forward_kinematics")



class AxisymmetricBody(Body):
    """A body of an SPS limb: no frame, inertia symmetric about the limb axis.

    s (= R here) is the limb axis; I = (Ixx + Iyy)/2 (1 - s s^T) + Izz s s^T, and zero spin
    (`prm_sync.codegen.joints`). Built by `build` for SPS limbs.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.pipeline import AxisymmetricBody
    >>> s = ca.SX([0, 0, 1])                              # the limb axis
    >>> b = AxisymmetricBody("limb", ca.SX.zeros(3), s, ca.SX.zeros(3, 3), ca.SX.zeros(3, 3),
    ...                      ca.SX(1.0), ca.SX([1.0, 2.0, 0.5]))
    >>> ca.DM(b.inertia_world()).full().diagonal().tolist()   # (1 + 2)/2 across, 0.5 along
    [1.5, 1.5, 0.5]
    """

    def inertia_world(self) -> ca.SX:
        s = self.R
        transverse = 0.5 * (self.I_body[0] + self.I_body[1])
        return transverse * (ca.SX.eye(3) - s @ s.T) + self.I_body[2] * (s @ s.T)


@dataclass
class RobotModel(SymbolicModel):
    """A `SymbolicModel` built from a description, with the limbs' kinematics kept.

    The fields below are keyword-only and required (`build` gives them all).

    Parameters
    ----------
    limbs : list of LimbKinematics
        Per limb (`prm_sync.codegen.joints.limb_kinematics`).
    T, V : casadi.SX
        The kinetic and potential energy.
    dynamics : Dynamics
        The body-frame form the dynamics kernels come from.
    jet : Jet
        Its symbols for the limbs' s and d (`Jet.close` removes them).
    q_jet, J0_jet : casadi.SX
        q and J0 on those symbols.
    description : Description
        What the model is built from.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> len(model.limbs), model.theta_names[:2]
    (4, ('m_platform', 'Ixx_platform'))
    """

    _: KW_ONLY
    limbs: list[LimbKinematics]
    T: ca.SX
    V: ca.SX
    dynamics: Dynamics  # the body-frame form the dynamics kernels come from
    jet: Jet  # its symbols for the limbs' s and d (Jet.close removes them)
    q_jet: ca.SX  # q on those symbols
    J0_jet: ca.SX  # J0 on those symbols (the rows the dynamics use)
    # SymbolicModel's, required here (field(): without it the inherited default None stays)
    description: Description = field()

    @property
    def theta_names(self) -> tuple[str, ...]:
        """The names of the standard parameters (those of the description).
        """
        return self.description.theta_names


def pose(desc: Description, X: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The platform position p(X) and rotation R(X) from the description's expressions.

    Parameters
    ----------
    desc : Description
    X : casadi.SX, n_x x 1

    Returns
    -------
    tuple of (casadi.SX 3 x 1, casadi.SX 3 x 3)

    Raises
    ------
    ExpressionError
        For an expression that is not valid.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen.pipeline import pose
    >>> p, R = pose(desc, ca.SX.sym("X", 3))
    >>> p.shape, R.shape
    ((3, 1), (3, 3))
    """
    symbols = {c.name: X[k] for k, c in enumerate(desc.coordinates)}
    for name, text in desc.defines:
        symbols[name] = expressions.parse(text, symbols)
    p = ca.vertcat(*[expressions.parse(t, symbols) for t in desc.position])
    R: ca.SX | None = None
    if desc.rotation is not None:
        for axis, text in desc.rotation:
            Rk = rot(axis, expressions.parse(text, symbols))
            R = Rk if R is None else R @ Rk
    else:
        assert desc.matrix is not None  # the reader gives one of rotation and matrix
        R = ca.vertcat(*[ca.horzcat(*[expressions.parse(t, symbols) for t in row])
                         for row in desc.matrix])
    if R is None:  # no rotation: the platform does not turn
        R = ca.SX.eye(3)
    return p, R


class Jet:
    """Symbols for the unit vectors e = c/norm(c) and lengths norm(c) of the model (each prismatic
    limb's s and d, a universal joint's x = (u x s)/norm(u x s)), with their derivatives by the
    rules of a unit vector,

        e_v = (c_v - e (e.c_v))/norm(c),   norm(c)_v = e.c_v   (c_v = dc/dt along v, by AD),

    so that the second derivatives of everything built on them (centres, frames, rates) are
    forward-mode AD of these short expressions, not of c/sqrt(c.c) twice over. c may depend
    on earlier units' symbols. D(f, v) is the total derivative of f(X, symbols) along v;
    close(f) puts the symbols' values in X back.

    Parameters
    ----------
    X : casadi.SX, n x 1
        The coordinates everything is a function of.

    Examples
    --------
    The Jacobian of e = X/norm(X) by the rules, against AD of the closed form:

    >>> import casadi as ca
    >>> from prm_sync.codegen.pipeline import Jet
    >>> X = ca.SX.sym("X", 3)
    >>> jet = Jet(X)
    >>> e, n = jet.unit(X)                  # X/norm(X), norm(X)
    >>> J = ca.Function("J", [X], [jet.close(jet.jacobian(e)),
    ...                            ca.jacobian(X / ca.norm_2(X), X)])
    >>> by_rules, by_ad = J([3.0, 0.0, 4.0])
    >>> bool(ca.norm_inf(by_rules - by_ad) < 1e-12)
    True
    """

    def __init__(self, X: ca.SX) -> None:
        self.X = X
        #: (symbols, rule): rule(Z so far, their derivatives so far) -> the symbols' derivatives
        self.units: list[tuple[ca.SX, Callable[[ca.SX, ca.SX], list[ca.SX]]]] = []
        self.values: list[ca.SX] = []  # the symbols' values as functions of X only

    def unit(self, c: ca.SX) -> tuple[ca.SX, ca.SX]:
        """New symbols for c/norm(c) and norm(c), with their derivative rules.

        Parameters
        ----------
        c : casadi.SX, 3 x 1
            A vector of X and of the symbols of earlier units (a length in m, or unitless).

        Returns
        -------
        e : casadi.SX, 3 x 1
            The symbol of c/norm(c).
        n : casadi.SX, 1 x 1
            The symbol of norm(c).

        Examples
        --------
        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> e.shape, n.shape, len(jet.units)
        ((3, 1), (1, 1), 1)
        """
        k = len(self.units)
        e, n = ca.SX.sym(f"e{k}", 3), ca.SX.sym(f"n{k}")
        closed = self.close(c)

        def rule(Z: ca.SX, parts: ca.SX) -> list[ca.SX]:
            c_v = ca.jtimes(c, Z, parts)
            n_v = ca.dot(e, c_v)
            return [(c_v - e * n_v) / n, n_v]
        self.units.append((ca.vertcat(e, n), rule))
        self.values.append(ca.vertcat(closed / ca.norm_2(closed), ca.norm_2(closed)))
        return e, n

    def angle(self, value: ca.SX, P: ca.SX, gain: Callable[[ca.SX], ca.SX]) -> ca.SX:
        """New symbols for (cos q, sin q) of an angle q driven by a point P: q_v = g.P_v.

        Their derivative rule is (cos q, sin q)_v = (-sin q, cos q) q_v (an RSS crank:
        g = s/(arm s.(u x r)), `prm_sync.codegen.joints`).

        Parameters
        ----------
        value : casadi.SX, 2 x 1
            (cos q, sin q) as a function of X and of earlier units' symbols.
        P : casadi.SX, 3 x 1
            The point whose motion turns q (a function of X and earlier symbols).
        gain : callable
            gain(cs) -> g (3 x 1), a function of the new symbols cs and of Z.

        Returns
        -------
        casadi.SX, 2 x 1
            The symbols of (cos q, sin q).

        Examples
        --------
        The angle of the point X[:2], q = atan2(X1, X0): q_v = (-sin q, cos q, 0).X_v / rho,
        rho = norm(X[:2]):

        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> rho = ca.norm_2(X[:2])
        >>> cs = jet.angle(X[:2] / rho, X, lambda cs: ca.vertcat(-cs[1], cs[0], 0) / rho)
        >>> q = ca.atan2(cs[1], cs[0])
        >>> J = ca.Function("J", [X], [jet.close(jet.jacobian(q)), ca.jacobian(ca.atan2(
        ...     X[1], X[0]), X)])
        >>> by_rules, by_ad = J([1.0, 2.0, 0.5])
        >>> bool(ca.norm_inf(by_rules - by_ad) < 1e-12)
        True
        """
        k = len(self.units)
        cs = ca.SX.sym(f"a{k}", 2)
        g = gain(cs)
        closed = self.close(value)

        def rule(Z: ca.SX, parts: ca.SX) -> list[ca.SX]:
            q_v = ca.dot(g, ca.jtimes(P, Z, parts))
            return [ca.vertcat(-cs[1] * q_v, cs[0] * q_v)]
        self.units.append((cs, rule))
        self.values.append(closed)
        return cs

    @property
    def Z(self) -> ca.SX:
        """X and every unit's symbols [e; n], in order: what expressions are functions of.

        Examples
        --------
        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> jet.Z.shape                                         # 3 + 3 + 1
        (7, 1)
        """
        return ca.vertcat(self.X, *[syms for syms, _ in self.units])

    def tangent(self, v: ca.SX | ca.DM) -> ca.SX:
        """The derivative of Z along v: v, then each unit's (e_v, n_v) by the rules.

        Parameters
        ----------
        v : casadi.SX or casadi.DM, n x 1
            A direction of X (Xdot for a time derivative).

        Returns
        -------
        casadi.SX, like Z
            dZ along v; its last entry for a unit is n_v = e.c_v.

        Examples
        --------
        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> t = jet.tangent(ca.DM([1.0, 0.0, 0.0]))
        >>> t.shape, float(ca.Function("n_v", [X], [jet.close(t[6])])([3.0, 0.0, 4.0]))
        ((7, 1), 0.6)
        """
        parts: list[ca.SX | ca.DM] = [v]
        Z = [self.X]
        for syms, rule in self.units:
            parts += rule(ca.vertcat(*Z), ca.vertcat(*parts))
            Z.append(syms)
        return ca.vertcat(*parts)

    def D(self, f: ca.SX, v: ca.SX | ca.DM) -> ca.SX:
        """The total derivative of f(X, symbols) along v (forward-mode AD over the rules).

        Parameters
        ----------
        f : casadi.SX
            A function of Z.
        v : casadi.SX or casadi.DM, n x 1
            A direction of X (Xdot for a time derivative).

        Returns
        -------
        casadi.SX, the shape of f
            Still a function of Z (close it with `close`).

        Examples
        --------
        d norm(X) along x is e_x = X_0/norm(X):

        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> dn = jet.close(jet.D(n, ca.DM([1.0, 0.0, 0.0])))
        >>> float(ca.Function("dn", [X], [dn])([3.0, 0.0, 4.0]))
        0.6
        """
        return ca.jtimes(f, self.Z, self.tangent(v))

    def jacobian(self, f: ca.SX) -> ca.SX:
        """df/dX by the rules: column j is `D` along e_j.

        Parameters
        ----------
        f : casadi.SX, m x 1
            A function of Z.

        Returns
        -------
        casadi.SX, m x n
            Still a function of Z (close it with `close`).

        Examples
        --------
        de/dX = (1 - e e^T)/norm(X):

        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> J = ca.Function("J", [X], [jet.close(jet.jacobian(e))])([3.0, 0.0, 4.0])
        >>> e0 = ca.DM([0.6, 0.0, 0.8])
        >>> J.shape, bool(ca.norm_inf(J - (ca.DM.eye(3) - e0 @ e0.T) / 5) < 1e-12)
        ((3, 3), True)
        """
        n = self.X.shape[0]
        return ca.horzcat(*[self.D(f, ca.DM.eye(n)[:, j]) for j in range(n)])

    def close(self, f: ca.SX) -> ca.SX:
        """f with the units' symbols replaced by their values: a function of X only.

        Parameters
        ----------
        f : casadi.SX
            A function of Z.

        Returns
        -------
        casadi.SX, the shape of f

        Examples
        --------
        >>> import casadi as ca
        >>> from prm_sync.codegen.pipeline import Jet
        >>> X = ca.SX.sym("X", 3)
        >>> jet = Jet(X)
        >>> e, n = jet.unit(X)                                  # X/norm(X), norm(X)
        >>> float(ca.Function("n", [X], [jet.close(n)])([3.0, 0.0, 4.0]))
        5.0
        """
        if not self.units:
            return f
        syms = ca.vertcat(*[syms for syms, _ in self.units])
        return ca.substitute(f, syms, ca.vertcat(*self.values))


def dynamic_bodies(desc: Description, jet: Jet, p: ca.SX, R: ca.SX, J_wp: ca.SX,
                   bodies: list[Body]
                   ) -> tuple[list[DynamicBody | FullBody], ca.SX, ca.SX,
                              list[tuple[ca.SX, ca.SX]]]:
    """The bodies as codegen.dynamics sees them: the limbs rebuilt on the Jet's symbols,
    each body with its directional velocities, body-frame rates (joints.body_rates) and
    the structure of its centre (on the limb axis or not); and q, J0 = dq/dX on the
    symbols.

    Parameters
    ----------
    desc : Description
    jet : Jet
        Of the coordinates X; gets the units of the limbs.
    p : casadi.SX, 3 x 1
        The platform position (m), fixed frame (`pose`).
    R : casadi.SX, 3 x 3
        The platform rotation (`pose`).
    J_wp : casadi.SX, 3 x n
        The platform's angular velocity Jacobian (fixed frame).
    bodies : list of Body
        The model's bodies: the platform, then the limbs' (names, masses and inertias).

    Returns
    -------
    bodies : list of DynamicBody or FullBody
        The platform's, then two per limb, in the order of theta (a ten-parameter body is a
        `prm_sync.codegen.dynamics.FullBody`); functions of the Jet's Z.
    q : casadi.SX, n_q x 1
        The joint coordinates (m), on the Jet's symbols.
    J0 : casadi.SX, n_q x n
        dq/dX, on the Jet's symbols.
    joint_rates : list of (casadi.SX, casadi.SX)
        Per limb the Jacobians (3 x n) of its passive joints' relative angular velocities, at
        the base (or slider) and at the platform (their damping, `Damper`).

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("inverse_kinematics",))
    >>> jet = pipeline.Jet(m.X)
    >>> bodies, q, J0, rates = pipeline.dynamic_bodies(desc, jet, m.p, m.R, m.J_p[3:, :],
    ...                                                m.bodies)
    >>> len(bodies), q.shape, J0.shape, len(rates)
    (9, (4, 1), (4, 3), 4)
    >>> J0_home, ref = ca.Function("J0", [m.X], [jet.close(J0), m.J0])(desc.home())
    >>> bool(ca.norm_inf(J0_home - ref) < 1e-12)                # J0 = J_q J_p
    True
    """
    X = jet.X

    def wp_dir(v: ca.SX | ca.DM) -> ca.SX:  # the platform's angular velocity for Xdot = v
        W = ca.jtimes(R, X, v) @ R.T
        return ca.vertcat(W[2, 1], W[0, 2], W[1, 0])

    plat = bodies[0]
    Om_p = body_rate_jacobian(R, X)
    out: list[DynamicBody | FullBody] = []
    if plat.pi is not None:
        out.append(FullBody(plat.name, plat.pi, p, R, plat.Jv, Om_p,
                            lambda v: ca.jtimes(p, X, v),
                            lambda v: body_rate(R, ca.jtimes(R, X, v))))
    else:
        out.append(DynamicBody(plat, Om_p, gyroscopic=True,
                               lin_dir=lambda v: ca.jtimes(plat.r, X, v),
                               om_dir=lambda v: body_rate(R, ca.jtimes(R, X, v))))
    k = 1
    J0: list[ca.SX] = []
    joint_rates: list[tuple[ca.SX, ca.SX]] = []
    q: list[ca.SX] = []
    for limb in desc.limbs:
        lk = limb_kinematics(limb, p, R, normalize=jet.unit, angle=jet.angle)
        q.append(lk.q)
        J_s = jet.jacobian(lk.s)
        J_qi = jet.jacobian(lk.q)
        J0.append(J_qi)
        rates: dict[int, ca.SX] = {}  # one Om per limb frame (mass_rows merges the same Om's)

        def s_dir(v: ca.SX | ca.DM, s: ca.SX = lk.s) -> ca.SX:
            return jet.D(s, v)
        for body in lk.bodies:
            base = bodies[k]
            k += 1
            if body.crank:  # turns about its frame's x: omega_b = (qdot, 0, 0)
                rates[id(body.rates)] = ca.vertcat(J_qi, ca.SX.zeros(2, J_qi.shape[1]))

                def crank_dir(v: ca.SX | ca.DM, q: ca.SX = lk.q) -> ca.SX:
                    return ca.vertcat(jet.D(q, v), ca.SX.zeros(2))
            if id(body.rates) not in rates:
                rates[id(body.rates)] = body.rates(J_s, J_wp) if body.q_rate is None else (
                    body.rates(J_s, J_wp) + ca.vertcat(ca.SX.zeros(2, J_qi.shape[1]),
                                                       body.q_rate * J_qi))
            if base.pi is not None:  # a full body: its frame's origin, frame and rates
                assert body.R is not None and body.origin is not None
                o = body.origin

                def o_dir(v: ca.SX | ca.DM, o: ca.SX | ca.DM = o) -> ca.SX:
                    return jet.D(o, v) if isinstance(o, ca.SX) else ca.SX.zeros(3)

                def f_om_dir(v: ca.SX | ca.DM, rates: Rates = body.rates,
                             s_dir: Callable[[ca.SX | ca.DM], ca.SX] = s_dir,
                             c_q: ca.SX | None = body.q_rate, q: ca.SX = lk.q) -> ca.SX:
                    w = rates(s_dir(v), wp_dir(v))
                    return w if c_q is None else w + ca.vertcat(0, 0, c_q * jet.D(q, v))
                Rf = body.R if isinstance(body.R, ca.SX) else ca.SX(body.R)
                Jo = jet.jacobian(o) if isinstance(o, ca.SX) else ca.SX.zeros(3, X.shape[0])
                out.append(FullBody(base.name, base.pi, ca.SX(o) if isinstance(o, ca.DM)
                                    else o, Rf, Jo, rates[id(body.rates)], o_dir,
                                    crank_dir if body.crank else f_om_dir))
                continue
            # (the kernels use neither R nor the world-frame Jw: it is the model's)
            jb = Body(base.name, body.r, body.s if body.R is None else body.R,
                      jet.jacobian(body.r), base.Jw, base.m, base.I_body)
            Om = rates[id(body.rates)]
            axial = None if body.axial is None else (*body.axial, J_qi)

            def lin_dir(v: ca.SX | ca.DM, r: ca.SX = body.r) -> ca.SX:
                return jet.D(r, v)
            if body.R is None:  # SPS
                out.append(DynamicBody(jb, Om, gyroscopic=False, lin_dir=lin_dir,
                                       om_dir=s_dir, axial=axial))
                continue

            def om_dir(v: ca.SX | ca.DM, rates: Rates = body.rates,
                       s_dir: Callable[[ca.SX | ca.DM], ca.SX] = s_dir,
                       c_q: ca.SX | None = body.q_rate, q: ca.SX = lk.q) -> ca.SX:
                w = rates(s_dir(v), wp_dir(v))
                return w if c_q is None else w + ca.vertcat(0, 0, c_q * jet.D(q, v))
            out.append(DynamicBody(jb, Om, gyroscopic=True, lin_dir=lin_dir,
                                   om_dir=crank_dir if body.crank else om_dir,
                                   axial=axial, spin_ratio=body.spin_ratio))
        # The passive joints' relative angular velocities (for their damping): the limb
        # frame's (the link's for sliders) against the base (or the translating slider)
        # and against the platform, in the limb frame; SPS: s x sdot, fixed frame.
        last = lk.bodies[-1]
        if last.R is None:
            w = skew(lk.s) @ J_s
            joint_rates.append((w, w - J_wp))
        else:
            Om_l = last.rates(J_s, J_wp)
            Rl = last.R if isinstance(last.R, ca.SX) else ca.SX(last.R)
            joint_rates.append((Om_l, Om_l - Rl.T @ J_wp))
    return out, ca.vertcat(*q), ca.vertcat(*J0), joint_rates


def needs_christoffel(desc: Description) -> bool:
    """Whether the model takes the Christoffel C rather than the Slotine-Li body form.

    Yes for rotary limbs and for ten-parameter bodies: a rod between spherical joints is, in
    M and N, point masses at its elbow and at its platform joint, and a ten-parameter limb
    body's mass at its frame's origin (a platform joint) is a point mass on the platform;
    point masses on the platform are platform parameters that the body form's C tells apart
    by a skew part no real motion shows: a base parameter identification cannot find
    (`prm_sync.codegen.dynamics`; the 6-RSS had 26 base parameters, 25 from real motion, the
    6-UPS with ball screws 107 and 106; tests/test_real_motion_rank.py). The prismatic robots
    of four-parameter bodies, the paper's among them, keep the body form and their generated
    code.

    Parameters
    ----------
    desc : Description

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> pipeline.needs_christoffel(description.from_config(config.load()))   # the paper's
    False
    """
    return any(limb.type.rotary for limb in desc.limbs) or any(b.full for b in desc.bodies())


def build(desc: Description, *, check: bool = True,
          only: tuple[str, ...] | None = None, christoffel: bool | None = None) -> RobotModel:
    """Every expression and Function of the model of one description.

    Parameters
    ----------
    desc : Description
    check : bool, optional
        Check the description (`check_description`).
    only : tuple of str, optional
        Make just these Functions of `prm_sync.codegen.symbolic.add_functions` (and ``pose``):
        making the big ones with CSE takes longer. The derivative Functions
        (`prm_sync.codegen.derivatives.NAMES`) are made only when named here.
    christoffel : bool, optional
        The Christoffel C (`prm_sync.codegen.dynamics`, module docstring) instead of the
        Slotine-Li body form; None: `needs_christoffel`.

    Returns
    -------
    RobotModel

    Raises
    ------
    DescriptionError
        If the check fails (limb, field and reason).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> sorted(pipeline.build(desc, only=("inverse_kinematics",)).functions)
    ['inverse_kinematics', 'pose']
    """
    n_x, n_b = desc.n_x, len(desc.bodies())
    X = ca.SX.sym("X", n_x)
    Xdot = ca.SX.sym("Xdot", n_x)
    theta = ca.SX.sym("theta", len(desc.theta_names))
    wrench = ca.SX.sym("wrench", 6)

    p, R = pose(desc, X)
    limbs = [limb_kinematics(limb, p, R) for limb in desc.limbs]
    # the passive joints' limits, about the limbs' directions at the home pose
    home = ca.Function("home", [X], [R] + [lk.s for lk in limbs]
                       + [ca.SX(lk.bodies[0].R) if limb.type.rotary and lk.bodies[0].R is not None
                          else ca.SX.eye(3) for limb, lk in zip(desc.limbs, limbs)])(desc.home())
    R0, s0s, F0s = home[0], home[1: 1 + len(limbs)], home[1 + len(limbs):]
    for limb, lk, s0, F0 in zip(desc.limbs, limbs, s0s, F0s):
        lk.limits = joint_limits(limb, lk, R, list(s0.full().ravel()), R0, F0)
    q = ca.vertcat(*[lk.q for lk in limbs])

    J_vp = ca.jacobian(p, X)
    J_wp = angular_velocity_jacobian(R, X)
    J_p = ca.vertcat(J_vp, J_wp)
    J_q = ca.vertcat(*[lk.jq for lk in limbs])
    J0 = J_q @ J_p

    params = [theta[start: start + size] for _, _, start, size in desc.parameter_blocks()
              [:n_b]]
    plat = desc.platform
    if plat.full:  # its parameters are about the platform frame's origin A
        bodies = [Body(plat.name, p, R, J_vp, J_wp, params[0][0], params[0][4:10], params[0])]
    else:
        r_p = p if not any(plat.com) else p + R @ ca.DM(list(plat.com))
        bodies = [Body(plat.name, r_p, R, ca.jacobian(r_p, X), J_wp, params[0][0],
                       params[0][1:4])]
    for lk in limbs:
        for body in lk.bodies:
            k = len(bodies)
            if body.spec.full:  # the frame's origin, the frame and its rates
                assert body.R is not None and body.origin is not None  # the reader's
                Rb = body.R if isinstance(body.R, ca.SX) else ca.SX(body.R)
                o = ca.SX(body.origin) if isinstance(body.origin, ca.DM) else body.origin
                Jw = angular_velocity_jacobian(Rb, X) if ca.depends_on(Rb, X) \
                    else ca.SX.zeros(3, n_x)
                bodies.append(Body(body.spec.name, o, Rb, ca.jacobian(o, X), Jw,
                                   params[k][0], params[k][4:10], params[k]))
                continue
            Jv = ca.jacobian(body.r, X)
            if body.R is None:  # SPS: w = s x sdot (zero spin)
                Jw = skew(body.s) @ ca.jacobian(body.s, X)
                bodies.append(AxisymmetricBody(body.spec.name, body.r, body.s, Jv, Jw,
                                               params[k][0], params[k][1:4]))
                continue
            Rb = body.R if isinstance(body.R, ca.SX) else ca.SX(body.R)
            # The world-frame Jw from [w x] = Rdot R^T, for the model's users (tests compare
            # it with the paper's limb formula); the kernels use codegen.dynamics' Om.
            Jw = angular_velocity_jacobian(Rb, X) if ca.depends_on(Rb, X) \
                else ca.SX.zeros(3, n_x)
            bodies.append(Body(body.spec.name, body.r, Rb, Jv, Jw, params[k][0],
                               params[k][1:4]))

    jet = Jet(X)
    order, q_jet, J0_jet, joint_rates = dynamic_bodies(desc, jet, p, R, J_wp, bodies)
    # J0 = dq/dX (= J_q J_p) from the Jet's rules too: fewer operations in every kernel.
    J0 = jet.close(J0_jet)
    blocks = desc.parameter_blocks()
    actuators = None
    if desc.has_actuators:
        start = next(b[2] for b in blocks if b[1] == "actuator")
        actuators = Actuators(q_jet, J0_jet, lambda v: jet.D(q_jet, v),
                              [a.ratio ** 2 for a in desc.actuators()],
                              theta[start: start + 4 * desc.n_q], desc.coulomb_width)
    dampers = []
    if desc.has_damping:
        start = next(b[2] for b in blocks if b[1] == "damping")
        dampers = [Damper(theta[start + 2 * i + j], joint_rates[i][j])
                   for i in range(desc.n_q) for j in range(2)]
    dyn = Dynamics(X, Xdot, [b for b in order if isinstance(b, DynamicBody)],
                   ca.DM(list(desc.gravity)), dt=lambda e: jet.D(e, Xdot), order=order,
                   actuators=actuators, dampers=dampers,
                   christoffel=needs_christoffel(desc) if christoffel is None else christoffel)
    M = jet.close(dyn.mass_matrix())
    C = jet.close(dyn.coriolis_matrix())
    N = jet.close(dyn.gravity()) - J_p.T @ wrench
    V = jet.close(dyn.potential())
    T = 0.5 * ca.dot(Xdot, M @ Xdot)

    model = RobotModel(None, X, Xdot, theta, wrench, p, R, q,
                       ca.horzcat(*[lk.s for lk in limbs]).T, J_p, J_q, J0, bodies, M, C, N,
                       description=desc, limbs=limbs, T=T, V=V, dynamics=dyn, jet=jet,
                       q_jet=q_jet, J0_jet=J0_jet)
    if check:
        check_description(model)
    kinematic = tuple(k for k in KINEMATIC + (("pose_from_rotation",) if desc.from_rotation
                                              else ()) if only is None or k in only)
    add_functions(model, V=V, T=T, pose_from_rotation=desc.from_rotation, only=kinematic)
    add_dynamics_functions(model, dyn, only=only)
    # The derivative kernels are opt-in (codegen.derivatives): only when `only` names them.
    derivatives.add_functions(model, only=() if only is None else only)
    opts = {"cse": True}
    model.functions["pose"] = ca.Function("pose", [X], [p, R], ["X"], ["p", "R"], opts)
    if only is None or "joint_points" in only:  # the drawing's points (codegen.joint_points)
        joint_points.add_function(model)
    return model


def add_dynamics_functions(m: RobotModel, dyn: Dynamics,
                           only: tuple[str, ...] | None = None) -> None:
    """The dynamics Functions (the names and ports of codegen.symbolic.add_functions), from the
    body-frame form of codegen.dynamics, Jdot0 Xdot, and the controller's fused products
    Y theta and Y^T S (regressor_products).

    Parameters
    ----------
    m : RobotModel
        Changed in place: gets the Functions in ``m.functions``.
    dyn : Dynamics
        The model's body-frame dynamics (``m.dynamics``).
    only : tuple of str, optional
        Make just these Functions (default: all).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("inverse_kinematics",))
    >>> pipeline.add_dynamics_functions(m, m.dynamics, only=("mass_matrix",))
    >>> sorted(m.functions)
    ['inverse_kinematics', 'mass_matrix', 'pose']
    >>> M = m["mass_matrix"](desc.home(), desc.theta()).full()
    >>> bool(np.allclose(M, M.T)), bool(np.all(np.linalg.eigvalsh(M) > 0))
    (True, True)
    """
    X, Xdot, theta, wrench = m.X, m.Xdot, m.theta, m.wrench
    n_x, n_q = X.shape[0], m.q.shape[0]
    F_X = ca.SX.sym("F_X", n_x)
    Xdot_r = ca.SX.sym("Xdot_r", n_x)
    Xddot_r = ca.SX.sym("Xddot_r", n_x)
    S = ca.SX.sym("S", n_x)
    tau_a = ca.SX.sym("tau_a", n_q)
    tau_d = ca.SX.sym("tau_d", n_x)

    h0 = dyn.force(Xdot, None)  # C Xdot + N without the wrench
    if dyn.actuators is not None or dyn.dampers:
        h0 = h0 + dyn.friction()  # the plant's: Coulomb friction by sign(qdot)
    h = h0 - m.J_p.T @ wrench
    # Y is the coefficient of each parameter; the expression is theta-free by construction.
    Y = dyn.regressor(Xdot_r, Xddot_r)
    # The controllers' Y: Coulomb friction smoothed (the same Y without friction).
    Y_c = Y if dyn.actuators is None else dyn.regressor(Xdot_r, Xddot_r, smooth=True)
    if Y_c is not Y:
        fn_c = ca.Function("regressor_smooth", [X, Xdot, Xdot_r, Xddot_r], [m.jet.close(Y_c)],
                           ["X", "Xdot", "Xdot_r", "Xddot_r"], ["Y"], {"cse": True})
        m.functions["regressor_smooth"] = fn_c
    opts = {"cse": True}

    def fn(name: str, ins: list[ca.SX], in_names: list[str], outs: list[ca.SX],
           out_names: list[str]) -> None:
        if only is not None and name not in only:
            return
        closed = [m.jet.close(o) for o in outs]
        m.functions[name] = ca.Function(name, ins, closed, in_names, out_names, opts)

    # Jdot0 Xdot = d^2 q/dt^2 at zero Xddot: forward over forward along Xdot (with the Jet's
    # rules), not the derivative of the matrix J0 Xdot.
    fn("jacobian_dot_times_xdot", [X, Xdot], ["X", "Xdot"],
       [m.jet.D(m.jet.D(m.q_jet, Xdot), Xdot)], ["Jdot0_Xdot"])
    fn("mass_matrix", [X, theta], ["X", "theta"], [m.M], ["M"])
    fn("coriolis", [X, Xdot, theta], ["X", "Xdot", "theta"], [m.C], ["C"])
    fn("gravity", [X, theta, wrench], ["X", "theta", "wrench"], [m.N], ["N"])
    fn("bias", [X, Xdot, theta, wrench], ["X", "Xdot", "theta", "wrench"], [h], ["h"])
    fn("forward_dynamics", [X, Xdot, F_X, theta, wrench],
       ["X", "Xdot", "F_X", "theta", "wrench"], [spd_solve(m.M, F_X - h)], ["Xddot"])
    # The simulated plant in one kernel: F_X = J0^T tau_a - tau_d, so that CSE shares the
    # kinematics of J0 with those of M and h. M^-1 b by an unrolled LDL^T solve (fewer
    # operations than the adjugate times b).
    fn("plant_acceleration", [X, Xdot, tau_a, tau_d, theta],
       ["X", "Xdot", "tau_a", "tau_d", "theta"], [spd_solve(m.M, m.J0_jet.T @ tau_a - tau_d - h0)],
       ["Xddot"])
    fn("regressor", [X, Xdot, Xdot_r, Xddot_r], ["X", "Xdot", "Xdot_r", "Xddot_r"], [Y], ["Y"])
    # What the controllers need of Y: Y theta_hat (the model force) and Y^T S (the adaptive
    # law), both in one kernel: Y stays in registers and CSE shares the columns' work.
    fn("regressor_products", [X, Xdot, Xdot_r, Xddot_r, theta, S],
       ["X", "Xdot", "Xdot_r", "Xddot_r", "theta", "S"], [Y_c @ theta, Y_c.T @ S],
       ["Y_theta", "Yt_S"])
    fn("energy", [X, Xdot, theta], ["X", "Xdot", "theta"], [m.T, m.V], ["T", "V"])


def base(model: RobotModel, n_states: int = 60, seed: int = 20200) -> BaseParameters:
    """The base parameters of a model built from a description (and add their Functions).

    Parameters
    ----------
    model : RobotModel
        Changed in place: gets ``base_regressor`` and ``base_parameters``.
    n_states, seed : int, optional
        As for `prm_sync.codegen.base_parameters.compute`.

    Returns
    -------
    BaseParameters

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> from prm_sync.codegen import pipeline
    >>> model = pipeline.build(desc)
    >>> pipeline.base(model).n_base
    18
    """
    desc = model.description
    bp = base_parameters.compute(model["regressor"], n_states, seed, sample=sampler(desc),
                                 theta_names=desc.theta_names)
    base_parameters.add_functions(model, bp)
    add_base_products(model, bp)
    return bp


def add_base_products(model: RobotModel, base: BaseParameters | None = None) -> None:
    """base_regressor_products: Y_b beta and Y_b^T S (regressor_products for the controller
    that adapts the base parameters beta).

    Parameters
    ----------
    model : RobotModel
        With ``base_regressor`` (`prm_sync.codegen.base_parameters.add_functions`); changed
        in place: gets ``base_regressor_products``.
    base : BaseParameters, optional
        Its base parameters: with actuator friction, the products use the controllers'
        smooth Coulomb friction (``regressor_smooth``) in the columns of ``base.independent``.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import base_parameters, description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> model = pipeline.build(desc, only=("regressor",))
    >>> bp = base_parameters.compute(model["regressor"], 60, 20200,
    ...                              sample=pipeline.sampler(desc), theta_names=desc.theta_names)
    >>> base_parameters.add_functions(model, bp)
    >>> pipeline.add_base_products(model)
    >>> rng = np.random.default_rng(0)
    >>> args = [desc.home(), *rng.normal(size=(3, 3))]     # X, Xdot, Xdot_r, Xddot_r
    >>> Y_b = model["base_regressor"](*args).full()
    >>> beta, S = rng.normal(size=Y_b.shape[1]), rng.normal(size=3)
    >>> Yb_beta, Ybt_S = model["base_regressor_products"](*args, beta, S)
    >>> bool(np.allclose(Yb_beta.full().ravel(), Y_b @ beta))
    True
    >>> bool(np.allclose(Ybt_S.full().ravel(), Y_b.T @ S))
    True
    """
    Y_f = model["base_regressor"]
    X, Xdot, Xdot_r, Xddot_r = Y_f.sx_in()
    Y_b = Y_f(X, Xdot, Xdot_r, Xddot_r)
    if "regressor_smooth" in model.functions and base is not None:  # smooth Coulomb
        Y_b = model["regressor_smooth"](X, Xdot, Xdot_r, Xddot_r)[:, list(base.independent)]
    beta = ca.SX.sym("beta", Y_b.shape[1])
    S = ca.SX.sym("S", X.shape[0])
    model.functions["base_regressor_products"] = ca.Function(
        "base_regressor_products", [X, Xdot, Xdot_r, Xddot_r, beta, S], [Y_b @ beta, Y_b.T @ S],
        ["X", "Xdot", "Xdot_r", "Xddot_r", "beta", "S"], ["Yb_beta", "Ybt_S"], {"cse": True})
