"""The rigid-body dynamics of a robot description in body-frame form (docs/robots.md section 4).

Each body k has a centre of mass r_k(X) with Jacobian Jv_k = dr_k/dX, mass m_k, principal
inertias I_k in its own frame, and a body-frame angular velocity Jacobian Omega_k (omega_b =
Omega_k Xdot) that the joints give with their exact zeros (codegen.joints.body_rates). Then

    M = sum_k m_k Jv_k^T Jv_k + sum_j I_kj Omega_kj^T Omega_kj

(rows Omega_kj of Omega_k): a rank-one term per mass and per inertia, and never R I R^T. With
a reference motion (v_r, a_r), u = Omega v_r, omega = Omega Xdot and

    a_v   = Jv a_r + d/dt(Jv v_r)                       (reference acceleration of the centre)
    alpha = Omega a_r + d/dt(Omega v_r) + omega x u     (R^T times that of the angular velocity)

the generalised force of the Slotine-Li form M a_r + C v_r + N is, per body,

    m Jv^T (a_v - g) + Omega^T (I alpha + omega x (I u)),

the same C as the world-frame form (Jw = R Omega, Jwdot = [w x] R Omega + R Omegadot), so
Mdot - 2C stays skew. The regressor's columns are the coefficients of m and of each I_j:
Jv^T (a_v - g) and Omega^T (e_j alpha_j + omega x e_j u_j).

That C is not the Christoffel one (C_ij = Gamma_ijk Xdot_k, a function of M alone): they differ
by a skew S: C - C_Christoffel = S, S(Xdot) v_r = Omega^T (I (omega x u) + omega x I u + I
omega x u)/2, S(v) v = 0. Summed over bodies it matters when M and N cannot tell two sets of
parameters apart but S can: a rod between spherical joints (RSS, RUS) is, in M and N, point
masses at its elbow and at its platform joint, and point masses on the platform are platform
inertia, whose S a point mass does not have; the combination is then seen by C v_r but not by
any real motion (v_r = Xdot), so it is not identifiable. `christoffel=True` takes the symmetric
part of the velocity terms (the Christoffel C: Omega_j x Omega_k = d_k Omega_j - d_j Omega_k
gives the swapped form), alpha = Omega a_r + d/dt(Omega v_r) + (omega x u)/2 and the torque I
alpha + (omega x I u + u x I omega)/2 (full bodies likewise, `Dynamics._full_force`); Mdot - 2C
stays skew and C Xdot is unchanged.

Velocities are directional derivatives and their time derivatives along Xdot forward-mode AD
(`dt`; the pipeline's Jet adds the derivative rules of its unit vectors), never derived by
hand. What the structure saves: M sums merged rows (mass_rows), a limb's forces fold into one
projection (project).

SPS bodies (no frame, no spin, inertia I_t (1 - s s^T) + I_zz s s^T, codegen.joints): with
w = s x sdot, Jw^T Jw = J_s^T J_s and Jw^T (Jw a_r + d/dt(Jw v_r)) = J_s^T (J_s a_r +
d/dt(J_s v_r)) exactly (s.sdot = 0), and every term with I_zz or omega x (.) is along s, which
Jw^T = -J_s^T [s x] removes: the body is `gyroscopic=False` with Omega = J_s and the one
inertia I_t = (Ixx + Iyy)/2 (half a column each to Ixx and Iyy, none to Izz).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca

from .symbolic import Body


@dataclass
class DynamicBody:
    """One body as the body-frame dynamics sees it (module docstring).

    Parameters
    ----------
    body : Body
        Its centre r (m, fixed frame), Jacobian Jv = dr/dX (3 x n), mass m and principal
        inertias I_body (symbols of theta: kg, kg m^2); the world-frame R and Jw are not used
        (but R, or the limb axis s of an SPS body, is for `Dynamics.project`).
    Om : casadi.SX, 3 x n
        The body-frame angular velocity Jacobian, omega_b = Om Xdot (SPS: J_s = ds/dX).
    gyroscopic : bool, optional
        False for an SPS body: no spin, the one inertia (Ixx + Iyy)/2 (module docstring).
    lin_dir, om_dir : callable, optional
        v -> Jv v and v -> Om v (v: n x 1) by directional derivatives, whose derivatives along
        Xdot cost far less than those of the matrices times v (None: the matrices).
    axial : tuple, optional
        (c, dc, J_q) when the centre is on the limb axis at c(q) (m) from a fixed joint,
        r = b + c s, with dc = dc/dq (0: constant) and J_q = dq/dX (1 x n)
        (`prm_sync.codegen.joints.LimbBody`); None: not so.
    spin_ratio : casadi.SX, optional
        k with Om's third row = k times its second (a universal joint at the base), else None.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("inverse_kinematics",))
    >>> dyn = m.dynamics
    >>> b = dyn.bodies[2]                                   # a limb's upper body
    >>> b.body.name, b.Om.shape, b.gyroscopic, b.axial is not None
    ('upper_1', (3, 3), True, True)
    """

    body: Body  # r, Jv, m, I_body (and the world-frame R, Jw, which the kernels do not use)
    Om: ca.SX  # 3 x n body-frame angular velocity Jacobian (SPS: J_s)
    gyroscopic: bool = True  # False: an SPS body (module docstring)
    #: v -> Jv v and v -> Om v by directional derivatives (forward mode), whose derivatives
    #: along Xdot cost far less than those of the matrices times v (None: the matrices)
    lin_dir: Callable[[ca.SX | ca.DM], ca.SX] | None = None
    om_dir: Callable[[ca.SX | ca.DM], ca.SX] | None = None
    #: (c, dc, J_q): the centre is on the limb axis at c(q) from a fixed joint, r = b + c s,
    #: dc = dc/dq (0: constant), J_q = dq/dX (codegen.joints.LimbBody.axial); None: not so
    axial: tuple[ca.SX | float, ca.SX | float, ca.SX] | None = None
    #: k with Om's third row = k times its second (a universal joint at the base), else None
    spin_ratio: ca.SX | None = None

    def om_project(self, ang: ca.SX) -> ca.SX:
        """Om^T ang, with a third row proportional to the second folded into it.

        Parameters
        ----------
        ang : casadi.SX, 3 x 1
            What multiplies Om^T: a body-frame torque (N m), or a regressor column's
            angular part.

        Returns
        -------
        casadi.SX, n x 1
            Om^T ang, the generalised force of X.

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> b = dyn.bodies[2]
        >>> ang = ca.DM([1.0, 2.0, 3.0])
        >>> bool(np.allclose(at_home(b.om_project(ang)), at_home(b.Om.T @ ang)))
        True
        """
        Om = self.Om
        if self.spin_ratio is None:
            return Om.T @ ang
        return Om[0, :].T * ang[0] + Om[1, :].T * (ang[1] + self.spin_ratio * ang[2])

    def mass_rows(self) -> list[tuple[tuple[int, int], ca.SX, ca.SX]]:
        """(key, coefficient, row a): this body's M = sum coefficient a^T a. Rows with one key
        are one row (the limb's two bodies share Om and J_q), so M sums fewer of them.

        On the limb axis, Jv = c J_s + dc s J_q and s^T J_s = 0, so Jv^T Jv = c^2 J_s^T J_s +
        dc^2 J_q^T J_q, and J_s^T J_s = Om_x^T Om_x + Om_y^T Om_y for a frame [x, y, s]
        (x.sdot = omega_y, y.sdot = -omega_x, s.sdot = 0), the rows of Om for SPS (Om = J_s).

        Returns
        -------
        list of (tuple of int, casadi.SX, casadi.SX 1 x n)
            (key, coefficient, row a): the key names the row (the same for the same row of
            the same matrix), the coefficient is a mass (kg) times a squared length, or an
            inertia (kg m^2).

        Examples
        --------
        The rows give m Jv^T Jv + Om^T diag(I) Om, the body's M:

        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> b = dyn.bodies[2]                                   # on the limb axis
        >>> M_b = sum((c * (a.T @ a) for _, c, a in b.mass_rows()), ca.SX.zeros(3, 3))
        >>> ref = b.body.m * (b.body.Jv.T @ b.body.Jv) + b.Om.T @ ca.diag(b.inertia) @ b.Om
        >>> bool(np.allclose(at_home(M_b), at_home(ref)))
        True
        """
        m, Om = self.body.m, self.Om
        rows = []
        if self.axial is None:
            Jv = self.body.Jv
            rows += [((id(Jv), k), m, Jv[k, :]) for k in range(Jv.shape[0])]
        else:
            c, dc, J_q = self.axial
            mc2 = m * (c * c)
            rows += [((id(Om), k), mc2, Om[k, :]) for k in ((0, 1) if self.gyroscopic
                                                            else (0, 1, 2))]
            if dc:
                rows.append(((id(J_q), 0), m * (dc * dc), J_q))
        inertia = self.inertia
        rows += [((id(Om), k), inertia[k], Om[k, :]) for k in range(2)]
        if self.spin_ratio is None:
            rows.append(((id(Om), 2), inertia[2], Om[2, :]))
        else:  # Om_z = k Om_y: I_z Om_z^T Om_z = k^2 I_z Om_y^T Om_y
            rows.append(((id(Om), 1), inertia[2] * (self.spin_ratio * self.spin_ratio),
                         Om[1, :]))
        return rows

    @property
    def inertia(self) -> ca.SX:
        """The principal inertias that multiply the rows of Om."""
        if self.gyroscopic:
            return self.body.I_body
        return ca.repmat(0.5 * (self.body.I_body[0] + self.body.I_body[1]), 3, 1)


def _dt(v: ca.SX, X: ca.SX, Xdot: ca.SX) -> ca.SX:
    """dv/dt along Xdot (forward-mode AD)."""
    return ca.jtimes(v, X, Xdot)


@dataclass
class Motion:
    """One body's reference quantities for a reference motion (v_r, a_r).

    Parameters
    ----------
    a_v : casadi.SX, 3 x 1
        Jv a_r + d/dt(Jv v_r), the reference acceleration of the centre (m/s^2).
    u : casadi.SX, 3 x 1
        Om v_r, the reference body-frame angular velocity (rad/s).
    omega : casadi.SX, 3 x 1
        Om Xdot, the body-frame angular velocity (rad/s).
    alpha : casadi.SX, 3 x 1
        Om a_r + d/dt(Om v_r) (+ omega x u for gyroscopic bodies) (rad/s^2).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("inverse_kinematics",))
    >>> dyn = m.dynamics
    >>> mo = dyn.motion(dyn.bodies[2], m.Xdot, None)
    >>> type(mo).__name__, mo.a_v.shape
    ('Motion', (3, 1))
    """

    a_v: ca.SX  # Jv a_r + d/dt(Jv v_r)
    u: ca.SX  # Om v_r
    omega: ca.SX  # Om Xdot
    alpha: ca.SX  # Om a_r + d/dt(Om v_r) + omega x u (gyroscopic bodies)


@dataclass
class FullBody:
    """A body with ten inertial parameters (docs/robots.md section 4, full bodies).

    Its parameters pi = (m, h, I_o) are the mass, the first moment h = m c and the inertia
    tensor about the body frame's origin o, in the body frame R (Pinocchio's order: m, hx,
    hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz). With the body twist nu = (v, omega) = (R^T odot,
    Om Xdot) = J Xdot and the spatial inertia I_s nu = (m v - h x omega, I_o omega + h x v),
    its Slotine-Li force is

        J^T (I_s (J a_r + Jdot v_r - (R^T g, 0)) + B nu_r),
        B = [[m W, -W [h x]], [[h x] W, I_o W + W I_o]],  W = [omega x],

    linear in pi. B is skew (so Mdot - 2 C is), B nu = nu x* I_s nu (so C Xdot is the true
    one), and for h = 0 the force is the principal bodies' (DynamicBody) term for term.

    Parameters
    ----------
    name : str
    pi : casadi.SX, 10 x 1
        The symbols of theta.
    o : casadi.SX, 3 x 1
        The frame's origin (m, fixed frame).
    R : casadi.SX, 3 x 3
        The body frame.
    Jo : casadi.SX, 3 x n
        do/dX.
    Om : casadi.SX, 3 x n
        The body-frame angular velocity Jacobian.
    lin_dir, om_dir : callable
        v -> Jo v and v -> Om v by directional derivatives.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.dynamics import FullBody
    >>> X = ca.SX.sym("X", 1)
    >>> pi = ca.SX.sym("pi", 10)
    >>> b = FullBody("b", pi, ca.vertcat(X, 0, 0), ca.SX.eye(3), ca.SX([[1], [0], [0]]),
    ...              ca.SX.zeros(3, 1), lambda v: ca.vertcat(v, 0, 0), lambda v: ca.SX.zeros(3))
    >>> b.inertia().shape
    (3, 3)
    """

    name: str
    pi: ca.SX
    o: ca.SX
    R: ca.SX
    Jo: ca.SX
    Om: ca.SX
    lin_dir: Callable[[ca.SX | ca.DM], ca.SX]
    om_dir: Callable[[ca.SX | ca.DM], ca.SX]

    def inertia(self) -> ca.SX:
        """I_o, the inertia tensor about the origin (body frame), from pi[4:].

        Returns
        -------
        casadi.SX, 3 x 3
            Symmetric (kg m^2).

        Examples
        --------
        >>> import casadi as ca
        >>> from prm_sync.codegen.dynamics import FullBody
        >>> pi = ca.SX.sym("pi", 10)
        >>> b = FullBody("b", pi, ca.SX.zeros(3), ca.SX.eye(3), ca.SX.zeros(3, 1),
        ...              ca.SX.zeros(3, 1), lambda v: ca.SX.zeros(3), lambda v: ca.SX.zeros(3))
        >>> str(b.inertia()[0, 1]), str(b.inertia()[1, 0])        # Ixy, both sides
        ('pi_5', 'pi_5')
        """
        return _inertia(self.pi)


@dataclass
class Actuators:
    """The actuators' transmissions and friction (docs/robots.md section 4).

    Per limb i: the reflected inertia Ia_i k_i^2 on the actuated coordinate q_i, so that M
    gains J0_i^T Ia_i k_i^2 J0_i and the force Ia_i k_i^2 J0_i^T (J0_i a_r + d/dt(J0_i v_r));
    the friction force f_i = Fv_i qdot_i + Fc_i sgn(qdot_i) + Fo_i adds J0_i^T f_i. The plant's
    sgn is sign (0 at qdot = 0: no stiction); the controllers' is tanh(qdot / width).

    Parameters
    ----------
    q : casadi.SX, n_q x 1
        The actuated coordinates (on the Jet's symbols).
    J0 : casadi.SX, n_q x n
        dq/dX.
    q_dir : callable
        v -> J0 v by directional derivatives.
    ratio2 : list of float
        k_i^2.
    params : casadi.SX, 4 n_q x 1
        (Ia, Fv, Fc, Fo) per limb: symbols of theta.
    width : float
        The smooth Coulomb friction's velocity width (units of q per s).

    Examples
    --------
    >>> from importlib import resources
    >>> from prm_sync.codegen import description, pipeline
    >>> path = resources.files("prm_sync.examples") / "robots" / "3rps_geared.toml"
    >>> m = pipeline.build(description.load(str(path)), only=("inverse_kinematics",))
    >>> act = m.dynamics.actuators
    >>> act.params.shape, round(act.ratio2[0]), act.width
    ((12, 1), 90000, 0.002)
    """

    q: ca.SX
    J0: ca.SX
    q_dir: Callable[[ca.SX | ca.DM], ca.SX]
    ratio2: list[float]
    params: ca.SX
    width: float


@dataclass
class Damper:
    """Viscous friction b omega_rel.omega_rel / 2 (dissipation) of one passive joint: the force
    b J_rel^T J_rel Xdot, with omega_rel = J_rel Xdot the joint's relative angular velocity.

    Parameters
    ----------
    b : casadi.SX
        The coefficient (N m s/rad), a symbol of theta.
    J_rel : casadi.SX, 3 x n

    Examples
    --------
    >>> from importlib import resources
    >>> from prm_sync.codegen import description, pipeline
    >>> path = resources.files("prm_sync.examples") / "robots" / "3rps_geared.toml"
    >>> m = pipeline.build(description.load(str(path)), only=("inverse_kinematics",))
    >>> [str(d.b) for d in m.dynamics.dampers[:2]], m.dynamics.dampers[0].J_rel.shape
    (['theta_82', 'theta_83'], (3, 3))
    """

    b: ca.SX
    J_rel: ca.SX


class Dynamics:
    """M, C, N, the Slotine-Li force and its regressor, for a list of DynamicBody.

    Parameters
    ----------
    X, Xdot : casadi.SX, n x 1
        The task coordinates (m, rad) and their velocities (m/s, rad/s).
    bodies : list of DynamicBody
    gravity : casadi.DM, 3 x 1
        The gravitational acceleration (m/s^2), fixed frame.
    dt : callable, optional
        e -> de/dt along Xdot (default: forward-mode AD in X; the pipeline passes its
        `prm_sync.codegen.pipeline.Jet`'s).
    christoffel : bool, optional
        The Christoffel C (symmetric in Xdot and v_r) instead of the Slotine-Li body form
        (module docstring); the same C Xdot.

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("inverse_kinematics",))
    >>> dyn = m.dynamics
    >>> dyn.n, len(dyn.bodies)                              # a platform, 4 limbs of 2
    (3, 9)
    """

    def __init__(self, X: ca.SX, Xdot: ca.SX, bodies: list[DynamicBody], gravity: ca.DM,
                 dt: Callable[[ca.SX], ca.SX] | None = None, *,
                 order: list[DynamicBody | FullBody] | None = None,
                 actuators: Actuators | None = None, dampers: list[Damper] | None = None,
                 christoffel: bool = False):
        self.X, self.Xdot, self.bodies, self.g = X, Xdot, bodies, gravity
        #: the Christoffel C instead of the Slotine-Li body form (module docstring)
        self.christoffel = christoffel
        self.n = X.shape[0]
        #: the time derivative along Xdot (default: forward-mode AD in X)
        self.dt = dt if dt is not None else (lambda e: _dt(e, X, Xdot))
        #: every body in the order of theta (the `bodies` and the full ones)
        self.order: list[DynamicBody | FullBody] = list(bodies) if order is None else order
        self.full = [b for b in self.order if isinstance(b, FullBody)]
        self.actuators = actuators
        self.dampers = dampers or []

    def motion(self, b: DynamicBody, v_r: ca.SX | ca.DM, a_r: ca.SX | ca.DM | None) -> Motion:
        """One body's reference quantities (module docstring).

        Parameters
        ----------
        b : DynamicBody
        v_r : casadi.SX or casadi.DM, n x 1
            The reference velocity (m/s, rad/s); ``self.Xdot`` itself skips omega x u = 0.
        a_r : casadi.SX or casadi.DM, n x 1, or None
            The reference acceleration (m/s^2, rad/s^2); None: zero (the velocity terms
            only).

        Returns
        -------
        Motion

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> b = dyn.bodies[2]
        >>> mo = dyn.motion(b, m.Xdot, None)
        >>> bool(np.allclose(at_home(mo.omega), at_home(b.Om @ m.Xdot)))
        True
        """
        Xdot = self.Xdot
        Jv, Om = b.body.Jv, b.Om
        same = v_r is Xdot  # v_r = Xdot: omega x u = 0
        Jv_vr = Jv @ v_r if b.lin_dir is None else b.lin_dir(v_r)
        a_v = self.dt(Jv_vr)
        u = Om @ v_r if b.om_dir is None else b.om_dir(v_r)
        omega = u if same else Om @ Xdot
        alpha = self.dt(u)
        if a_r is not None:
            a_v = a_v + Jv @ a_r
            alpha = alpha + Om @ a_r
        if b.gyroscopic and not same:
            alpha = alpha + (0.5 if self.christoffel else 1.0) * ca.cross(omega, u)
        return Motion(a_v, u, omega, alpha)

    def mass_matrix(self) -> ca.SX:
        """M from its upper triangle (the products of the lower one are the same, commuted,
        which CSE does not see), each entry one sum over the rows of every body.

        Returns
        -------
        casadi.SX, n x n
            M(X) in the task coordinates (kg, kg m, kg m^2), symmetric; a function of X,
            theta and the Jet's symbols (close them with ``Jet.close``).

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> M = at_home(dyn.mass_matrix())
        >>> bool(np.allclose(M, M.T)), bool(np.all(np.linalg.eigvalsh(M) > 0))
        (True, True)
        """
        # key -> [coefficient, row]: M = sum c a^T a
        merged: dict[tuple[int, int], list[ca.SX]] = {}
        for b in self.bodies:
            for key, c, a in b.mass_rows():
                if key in merged:
                    merged[key][0] = merged[key][0] + c
                else:
                    merged[key] = [c, a]
        act = self.actuators
        if act is not None:  # the reflected rotor inertias: Ia k^2 J0_i^T J0_i
            for i, k2 in enumerate(act.ratio2):
                merged[(id(act), i)] = [act.params[4 * i] * k2, act.J0[i, :]]
        rows = list(merged.values())
        extra = [self._full_mass(b) for b in self.full]
        M = ca.SX.zeros(self.n, self.n)
        for i in range(self.n):
            for j in range(i, self.n):
                M[i, j] = sum((c * (a[i] * a[j]) for c, a in rows), ca.SX(0))
                for E in extra:
                    M[i, j] = M[i, j] + E[i, j]
                M[j, i] = M[i, j]
        return M

    @staticmethod
    def _full_mass(b: FullBody) -> ca.SX:
        """J^T I_s J of a full body (FullBody), J = [R^T Jo; Om]."""
        Jb = b.R.T @ b.Jo
        m, h, Om = b.pi[0], b.pi[1:4], b.Om
        hx = _skew(h)
        return Jb.T @ (m * Jb - hx @ Om) + Om.T @ (b.inertia() @ Om + hx @ Jb)

    def coriolis_matrix(self) -> ca.SX:
        """C with C v the Slotine-Li form's velocity term for v_r = v (module docstring):
        column j is that term for v_r = e_j.

        Returns
        -------
        casadi.SX, n x n
            C(X, Xdot), with Mdot - 2 C skew-symmetric.

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> S = at_home(dyn.dt(dyn.mass_matrix()) - 2 * dyn.coriolis_matrix())
        >>> bool(np.allclose(S, -S.T))
        True
        """
        return ca.horzcat(*[self.force(ca.DM.eye(self.n)[:, j], None, gravity=False)
                            for j in range(self.n)])

    def gravity(self) -> ca.SX:
        """N without the external wrench: -sum m Jv^T g.

        Returns
        -------
        casadi.SX, n x 1
            The gravity force of X (N, N m), the gradient of `potential`.

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> N = at_home(dyn.gravity())
        >>> V_X = at_home(ca.gradient(m.jet.close(dyn.potential()), m.X))
        >>> bool(np.allclose(N, V_X)), round(float(N[0, 0]), 1)      # N along z
        (True, 168.2)
        """
        N = -sum((b.body.m * (b.body.Jv.T @ self.g) for b in self.bodies),
                 ca.SX.zeros(self.n))
        for b in self.full:  # V = -g.(m o + R h)
            gb = b.R.T @ self.g
            N = N - b.Jo.T @ (b.pi[0] * self.g) - b.Om.T @ ca.cross(b.pi[1:4], gb)
        return N

    def potential(self) -> ca.SX:
        """The potential energy of gravity, -sum m g.r.

        Returns
        -------
        casadi.SX, 1 x 1
            V(X) (J), zero with every centre at the origin.

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> round(float(at_home(dyn.potential())[0, 0]), 1)
        125.3
        """
        V = -sum((b.body.m * ca.dot(self.g, b.body.r) for b in self.bodies), ca.SX(0))
        for b in self.full:
            V = V - ca.dot(self.g, b.pi[0] * b.o + b.R @ b.pi[1:4])
        return V

    def force(self, v_r: ca.SX | ca.DM, a_r: ca.SX | ca.DM | None, *,
              gravity: bool = True) -> ca.SX:
        """M a_r + C(X, Xdot) v_r (+ N without wrench), for the bodies' own parameters.

        Parameters
        ----------
        v_r : casadi.SX or casadi.DM, n x 1
            The reference velocity (m/s, rad/s).
        a_r : casadi.SX or casadi.DM, n x 1, or None
            The reference acceleration (m/s^2, rad/s^2); None: zero.
        gravity : bool, optional
            Add N (without the wrench).

        Returns
        -------
        casadi.SX, n x 1
            The generalised force of X (N, N m).

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> v_r, a_r = ca.DM([0.2, 0.1, -0.1]), ca.DM([1.0, 0.5, 0.0])
        >>> ref = dyn.mass_matrix() @ a_r + dyn.coriolis_matrix() @ v_r + dyn.gravity()
        >>> bool(np.allclose(at_home(dyn.force(v_r, a_r)), at_home(ref)))
        True
        """
        terms = []
        for b in self.bodies:
            mo = self.motion(b, v_r, a_r)
            a_v = mo.a_v - self.g if gravity else mo.a_v
            inertia = b.inertia
            torque = inertia * mo.alpha
            if b.gyroscopic:
                torque = torque + self._gyro(mo.omega, mo.u, inertia * mo.u, inertia * mo.omega)
            terms.append((b, b.body.m * a_v, torque))
        out = self.project(terms)
        for fb in self.full:
            out = out + self._full_force(fb, v_r, a_r, gravity, fb.pi)
        act = self.actuators
        if act is not None:
            qa = self._actuator_acceleration(v_r, a_r)
            for i, k2 in enumerate(act.ratio2):
                out = out + act.J0[i, :].T * (act.params[4 * i] * k2 * qa[i])
        return out

    def _gyro(self, omega: ca.SX, u: ca.SX, Iu: ca.SX, Iw: ca.SX) -> ca.SX:
        """omega x I u (Slotine-Li), or its symmetric part (omega x I u + u x I omega)/2."""
        if not self.christoffel:
            return ca.cross(omega, Iu)
        if u is omega:
            return ca.cross(omega, Iw)
        return 0.5 * (ca.cross(omega, Iu) + ca.cross(u, Iw))

    def _actuator_acceleration(self, v_r: ca.SX | ca.DM, a_r: ca.SX | ca.DM | None
                               ) -> ca.SX:
        """J0 a_r + d/dt(J0 v_r): the actuated coordinates' reference acceleration."""
        act = self.actuators
        assert act is not None
        qa = self.dt(act.q_dir(v_r))
        return qa if a_r is None else qa + act.J0 @ a_r

    def _full_force(self, b: FullBody, v_r: ca.SX | ca.DM, a_r: ca.SX | ca.DM | None,
                    gravity: bool, pi: ca.SX) -> ca.SX:
        """A full body's Slotine-Li force for the parameters pi (FullBody)."""
        R = b.R
        vr = R.T @ b.lin_dir(v_r)  # the reference twist nu_r = (vr, u), body frame
        u = b.om_dir(v_r)
        w = u if v_r is self.Xdot else b.om_dir(self.Xdot)
        a_lin, a_ang = self.dt(vr), self.dt(u)
        if a_r is not None:
            a_lin = a_lin + R.T @ (b.Jo @ a_r)
            a_ang = a_ang + b.Om @ a_r
        if gravity:
            a_lin = a_lin - R.T @ self.g
        m, h, I_o = pi[0], pi[1:4], _inertia(pi)

        def sl(a_lin: ca.SX, a_ang: ca.SX, w: ca.SX, vw: ca.SX, u: ca.SX, vr: ca.SX
               ) -> tuple[ca.SX, ca.SX]:  # (w, vw): the twist of Xdot, (u, vr): nu_r
            # I_s (J a_r + Jdot v_r) + B nu_r, B = [[m W, -W [h]], [[h] W, I_o W + W I_o]]
            # with W = [omega x]: skew, linear in pi, B nu = nu x* I_s nu, and for h = 0 the
            # principal bodies' form (world-frame d/dt(Jv v_r), I alpha + omega x I u).
            f_lin = (m * (a_lin + ca.cross(w, vr)) - ca.cross(h, a_ang)
                     - ca.cross(w, ca.cross(h, u)))
            f_ang = (I_o @ (a_ang + ca.cross(w, u)) + ca.cross(w, I_o @ u) + ca.cross(h, a_lin)
                     + ca.cross(h, ca.cross(w, vr)))
            return f_lin, f_ang
        f_lin, f_ang = sl(a_lin, a_ang, w, vr, u, vr)
        if self.christoffel and v_r is not self.Xdot:
            # the symmetric part: Jdot along v_r times Xdot is Jdot v_r + nu x nu_r (the body
            # twist's structure equation), so the swapped form needs no new derivative
            vw = R.T @ b.lin_dir(self.Xdot)
            g_lin, g_ang = sl(a_lin + ca.cross(w, vr) - ca.cross(u, vw),
                              a_ang + ca.cross(w, u), u, vr, w, vw)
            f_lin, f_ang = 0.5 * (f_lin + g_lin), 0.5 * (f_ang + g_ang)
        return b.Jo.T @ (R @ f_lin) + b.Om.T @ f_ang

    def friction(self, smooth: bool = False) -> ca.SX:
        """The friction force of X: J0^T f(qdot) of the actuators and the passive joints'
        b J_rel^T J_rel Xdot (zero without them).

        Parameters
        ----------
        smooth : bool, optional
            Coulomb friction as Fc tanh(qdot / width) (the controllers') instead of
            Fc sign(qdot) (the plant's: 0 at qdot = 0).

        Returns
        -------
        casadi.SX, n x 1
            (N, N m), a function of X, Xdot and theta.

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> m = pipeline.build(description.from_config(config.load()),
        ...                    only=("inverse_kinematics",))
        >>> bool(m.dynamics.friction().is_zero())       # the paper's ideal actuators
        True
        """
        return self._friction_terms(smooth) @ self._friction_params()

    def _friction_params(self) -> ca.SX:
        act = self.actuators
        parts = []
        if act is not None:
            parts += [act.params[4 * i + k] for i in range(len(act.ratio2)) for k in (1, 2, 3)]
        parts += [d.b for d in self.dampers]
        return ca.vertcat(*parts) if parts else ca.SX.zeros(0, 1)

    def _friction_terms(self, smooth: bool) -> ca.SX:
        """The columns of the friction force, in the order of `_friction_params`."""
        cols = []
        act = self.actuators
        if act is not None:
            qd = act.q_dir(self.Xdot)
            for i in range(len(act.ratio2)):
                J = act.J0[i, :].T
                sgn = ca.tanh(qd[i] / act.width) if smooth else ca.sign(qd[i])
                cols += [J * qd[i], J * sgn, J]
        for d in self.dampers:
            cols.append(d.J_rel.T @ (d.J_rel @ self.Xdot))
        return ca.horzcat(*cols) if cols else ca.SX.zeros(self.n, 0)

    def project(self, terms: list[tuple[DynamicBody, ca.SX, ca.SX]]) -> ca.SX:
        """sum Jv^T F + Om^T torque over (body, F, torque), with one projection per limb: on
        the limb axis Jv^T F = c J_s^T F + dc J_q^T (s.F) (DynamicBody.mass_rows), and J_s^T F
        = Om^T (-c y.F, c x.F, 0) for a frame [x, y, s] (J_s = x Om_y - y Om_x), = Om^T F for
        SPS (Om = J_s); so the limb's two bodies and their torques add up before one Om^T.

        Parameters
        ----------
        terms : list of (DynamicBody, casadi.SX 3 x 1, casadi.SX 3 x 1)
            (body, F, torque): a force on its centre (N, fixed frame) and a torque (N m,
            body frame; the rows of Om for SPS).

        Returns
        -------
        casadi.SX, n x 1
            sum Jv^T F + Om^T torque, the generalised force of X (N, N m).

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> b = dyn.bodies[2]                                   # on the limb axis
        >>> F, torque = ca.DM([0.3, -0.2, 1.0]), ca.DM([0.1, 0.2, 0.3])
        >>> ref = b.body.Jv.T @ F + b.Om.T @ torque
        >>> bool(np.allclose(at_home(dyn.project([(b, F, torque)])), at_home(ref)))
        True
        """
        out = ca.SX.zeros(self.n)
        angular: dict[int, list[Any]] = {}  # id(Om) -> [body, sum of what multiplies Om^T]
        axial: dict[int, list[Any]] = {}  # id(J_q) -> [J_q, sum of what multiplies J_q^T]

        def add(table: dict[int, list[Any]], key: int, basis: Any, value: ca.SX) -> None:
            if key in table:
                table[key][1] = table[key][1] + value
            else:
                table[key] = [basis, value]

        for b, F, torque in terms:
            Om = b.Om
            if b.axial is None:
                out += b.body.Jv.T @ F
                ang = torque
            else:
                c, dc, J_q = b.axial
                if b.gyroscopic:
                    Rb = b.body.R
                    ang = torque + c * ca.vertcat(-ca.dot(Rb[:, 1], F), ca.dot(Rb[:, 0], F), 0)
                    s = Rb[:, 2]
                else:
                    ang = torque + c * F
                    s = b.body.R  # AxisymmetricBody keeps the limb axis as R
                if dc:
                    add(axial, id(J_q), J_q, dc * ca.dot(s, F))
            add(angular, id(Om), b, ang)
        for b, value in angular.values():
            out += b.om_project(value)
        for basis, value in axial.values():
            out += basis.T @ value
        return out

    def _coefficients(self, b: DynamicBody, mo: Motion
                      ) -> list[tuple[ca.SX | None, ca.SX | None]]:
        """(linear velocity part, body-frame angular part) of the four regressor columns of
        one body: column = Jv^T first + Om^T second."""
        zero3 = ca.SX.zeros(3)
        cols: list[tuple[ca.SX | None, ca.SX | None]] = [(mo.a_v - self.g, zero3)]
        if b.gyroscopic:
            for j in range(3):
                e = ca.DM.zeros(3)
                e[j] = 1
                ang = e * mo.alpha[j] + self._gyro(mo.omega, mo.u, e * mo.u[j], e * mo.omega[j])
                cols.append((None, ang))
        else:
            half = 0.5 * mo.alpha
            cols += [(None, half), (None, half), (None, None)]
        return cols

    def regressor(self, v_r: ca.SX, a_r: ca.SX, smooth: bool = False) -> ca.SX:
        """Y (n x n_theta): Y theta = M a_r + C v_r + N + the friction of Xdot (no wrench).

        Parameters
        ----------
        v_r : casadi.SX, n x 1
            The reference velocity (m/s, rad/s).
        a_r : casadi.SX, n x 1
            The reference acceleration (m/s^2, rad/s^2).
        smooth : bool, optional
            The controllers' smooth Coulomb friction (`friction`).

        Returns
        -------
        casadi.SX, n x n_theta
            Free of theta; the columns of each body's parameters in turn, then the
            actuators' and the passive joints' (`prm_sync.codegen.description`).

        Examples
        --------
        >>> import casadi as ca, numpy as np
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("inverse_kinematics",))
        >>> dyn = m.dynamics
        >>> def at_home(e):  # e at the home pose, Xdot = (0.1, -0.2, 0.3), the nominal theta
        ...     f = ca.Function("f", [m.X, m.Xdot, m.theta], [m.jet.close(e)])
        ...     return f(desc.home(), [0.1, -0.2, 0.3], desc.theta()).full()
        >>> v_r, a_r = ca.DM([0.2, 0.1, -0.1]), ca.DM([1.0, 0.5, 0.0])
        >>> Y = dyn.regressor(v_r, a_r)
        >>> Y.shape, bool(ca.depends_on(Y, m.theta))
        ((3, 36), False)
        >>> bool(np.allclose(at_home(Y @ m.theta), at_home(dyn.force(v_r, a_r))))
        True
        """
        cols = []
        for b in self.order:
            if isinstance(b, FullBody):  # linear in pi: its coefficients
                f = self._full_force(b, v_r, a_r, True, b.pi)
                cols += [ca.jacobian(f, b.pi)[:, k] for k in range(10)]
                continue
            mo = self.motion(b, v_r, a_r)
            for lin, ang in self._coefficients(b, mo):
                if lin is not None:
                    cols.append(b.body.Jv.T @ lin)
                elif ang is not None:
                    cols.append(b.om_project(ang))
                else:
                    cols.append(ca.SX.zeros(self.n))
        act = self.actuators
        F = self._friction_terms(smooth)  # the actuators' 3 columns each, then the dampers'
        n_act = 0
        if act is not None:
            qa = self._actuator_acceleration(v_r, a_r)
            n_act = 3 * len(act.ratio2)
            for i, k2 in enumerate(act.ratio2):
                cols += [act.J0[i, :].T * (k2 * qa[i])] + [F[:, 3 * i + k] for k in range(3)]
        cols += [F[:, n_act + k] for k in range(len(self.dampers))]
        return ca.horzcat(*cols)


def _skew(w: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]),
                      ca.horzcat(-w[1], w[0], 0))


def _inertia(pi: ca.SX) -> ca.SX:
    """The inertia tensor about the origin from pi[4:] (Ixx, Ixy, Iyy, Ixz, Iyz, Izz)."""
    xx, xy, yy, xz, yz, zz = (pi[4 + k] for k in range(6))
    return ca.vertcat(ca.horzcat(xx, xy, xz), ca.horzcat(xy, yy, yz), ca.horzcat(xz, yz, zz))


def body_rate(R: ca.SX, dR: ca.SX) -> ca.SX:
    """omega_b from [omega_b x] = R^T Rdot, for Rdot = dR (3 x 3).

    Parameters
    ----------
    R : casadi.SX, 3 x 3
        A rotation (columns: the body axes in the fixed frame).
    dR : casadi.SX, 3 x 3
        Its time derivative (1/s), or its derivative along a direction.

    Returns
    -------
    casadi.SX, 3 x 1
        The body-frame angular velocity (rad/s): the entries (3, 2), (1, 3), (2, 1) of
        R^T dR.

    Examples
    --------
    A turn about z at unit rate:

    >>> import casadi as ca
    >>> from prm_sync.codegen.dynamics import body_rate
    >>> from prm_sync.codegen.symbolic import rot
    >>> t = ca.SX.sym("t")
    >>> R = rot("z", t)
    >>> dR = ca.reshape(ca.jacobian(ca.vec(R), t), 3, 3)
    >>> ca.evalf(body_rate(R, dR)).full().ravel().tolist()
    [0.0, 0.0, 1.0]
    """
    return ca.vertcat(ca.dot(R[:, 2], dR[:, 1]), ca.dot(R[:, 0], dR[:, 2]),
                      ca.dot(R[:, 1], dR[:, 0]))


def body_rate_jacobian(R: ca.SX, X: ca.SX) -> ca.SX:
    """Omega with omega_b = Omega Xdot, from the exact relation [omega_b x] = R^T Rdot.

    Parameters
    ----------
    R : casadi.SX, 3 x 3
        A rotation, a function of X.
    X : casadi.SX, n x 1
        The coordinates.

    Returns
    -------
    casadi.SX, 3 x n
        Omega (rad per unit of each coordinate), column k by `body_rate` of dR/dX_k.

    Examples
    --------
    R = Rz(X_0) Rx(X_1) at X_1 = 0: X_0 turns about the body's z, X_1 about its x.

    >>> import casadi as ca, numpy as np
    >>> from prm_sync.codegen.dynamics import body_rate_jacobian
    >>> from prm_sync.codegen.symbolic import rot
    >>> X = ca.SX.sym("X", 2)
    >>> Om = body_rate_jacobian(rot("z", X[0]) @ rot("x", X[1]), X)
    >>> Om0 = ca.Function("Om", [X], [Om])([0.3, 0.0]).full()
    >>> Om.shape, bool(np.allclose(Om0, [[0, 1], [0, 0], [1, 0]]))
    ((3, 2), True)
    """
    return ca.horzcat(*[body_rate(R, ca.reshape(ca.jacobian(ca.vec(R), X[k]), 3, 3))
                        for k in range(X.shape[0])])
