"""Symbolic building blocks shared by every model: rotations, skew matrices, time derivatives
along Xdot, SPD solves, the rigid bodies and the model's named Functions (docs/model.md 1-5).

Every time derivative of a Jacobian is a directional derivative along Xdot (automatic
differentiation), never derived by hand. `codegen.pipeline` builds a robot's model from a
description with these; `add_functions` makes the named `casadi.Function` of each output
group that `codegen.generate` emits as C.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

FK_ITERATIONS = 12  # unrolled Gauss-Newton steps of the symbolic forward kinematics


def rot(axis: str, angle: ca.SX) -> ca.SX:
    """The rotation about a coordinate axis by an angle.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    angle : casadi.SX
        rad.

    Returns
    -------
    casadi.SX, 3 x 3

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.symbolic import rot
    >>> ca.DM(rot("z", ca.SX(0.0))).full().diagonal().tolist()
    [1.0, 1.0, 1.0]
    """
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == "x":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == "y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def skew(w: ca.SX) -> ca.SX:
    """The skew-symmetric matrix [w x] with [w x] v = w x v.

    Parameters
    ----------
    w : casadi.SX, 3 x 1

    Returns
    -------
    casadi.SX, 3 x 3

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.symbolic import skew
    >>> ca.DM(skew(ca.SX([1, 2, 3]))).full()[0]
    array([ 0., -3.,  2.])
    """
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0)
    )


def time_derivative(A: ca.SX, X: ca.SX, Xdot: ca.SX) -> ca.SX:
    """The time derivative dA/dt = sum_k dA/dX_k Xdot_k, by forward-mode AD.

    Parameters
    ----------
    A : casadi.SX
        An expression of X.
    X, Xdot : casadi.SX
        The coordinates and their velocities.

    Returns
    -------
    casadi.SX
        Of A's shape.

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.symbolic import time_derivative
    >>> X, V = ca.SX.sym("X", 1), ca.SX.sym("V", 1)
    >>> str(time_derivative(X * X, X, V))
    '((2.*X)*V)'
    """
    return ca.reshape(ca.jtimes(ca.vec(A), X, Xdot), A.shape[0], A.shape[1])


def angular_velocity_jacobian(Rb: ca.SX, X: ca.SX) -> ca.SX:
    """The angular-velocity Jacobian J_w with w = J_w Xdot, from [w x] = Rdot R^T.

    Parameters
    ----------
    Rb : casadi.SX, 3 x 3
        A body's orientation as an expression of X.
    X : casadi.SX
        The coordinates.

    Returns
    -------
    casadi.SX, 3 x n

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.symbolic import angular_velocity_jacobian, rot
    >>> X = ca.SX.sym("X", 1)
    >>> ca.DM(ca.substitute(angular_velocity_jacobian(rot("x", X[0]), X), X, 0.3)).full().ravel()
    array([1., 0., 0.])
    """
    cols = []
    for k in range(X.shape[0]):
        W = ca.jacobian(ca.vec(Rb), X[k])
        W = ca.reshape(W, 3, 3) @ Rb.T
        cols.append(ca.vertcat(W[2, 1], W[0, 2], W[1, 0]))
    return ca.horzcat(*cols)


def spd_solve(A: ca.SX, B: ca.SX) -> ca.SX:
    """A^-1 B for a symmetric positive definite A, by an unrolled LDL^T factorisation.

    Branch-free, no pivoting: valid for SPD matrices; callers check conditioning.

    Parameters
    ----------
    A : casadi.SX, n x n
        Symmetric positive definite.
    B : casadi.SX, n x k

    Returns
    -------
    casadi.SX, n x k

    Examples
    --------
    >>> import casadi as ca
    >>> import numpy as np
    >>> from prm_sync.codegen.symbolic import spd_solve
    >>> A = np.array([[4.0, 1.0], [1.0, 3.0]])
    >>> x = ca.DM(spd_solve(ca.SX(A), ca.SX(ca.DM([1.0, 2.0])))).full().ravel()
    >>> bool(np.allclose(A @ x, [1.0, 2.0]))
    True
    """
    n = A.shape[0]
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    D: list[Any] = [None] * n
    for j in range(n):
        D[j] = A[j, j] - sum((L[j][k] * L[j][k] * D[k] for k in range(j)), ca.SX(0))
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] * D[k] for k in range(j)),
                                     ca.SX(0))) / D[j]
    cols = []
    for c in range(B.shape[1]):
        y: list[Any] = [None] * n
        for i in range(n):
            y[i] = B[i, c] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))
        x: list[Any] = [None] * n
        for i in reversed(range(n)):
            x[i] = y[i] / D[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))
        cols.append(ca.vertcat(*x))
    out: ca.SX = ca.horzcat(*cols)
    return out


def spd_inverse(A: ca.SX) -> ca.SX:
    """The inverse of a symmetric positive definite matrix.

    The adjugate for 3 x 3 (`inv3`; the kernels of today's 3-coordinate robots), an unrolled
    LDL^T (`spd_solve`) otherwise.

    Parameters
    ----------
    A : casadi.SX, n x n

    Returns
    -------
    casadi.SX, n x n

    Examples
    --------
    >>> import casadi as ca
    >>> import numpy as np
    >>> from prm_sync.codegen.symbolic import spd_inverse
    >>> A = np.diag([2.0, 4.0, 5.0, 8.0])
    >>> ca.DM(spd_inverse(ca.SX(A))).full().diagonal().tolist()
    [0.5, 0.25, 0.2, 0.125]
    """
    if A.shape == (3, 3):
        return inv3(A)
    return spd_solve(A, ca.SX.eye(A.shape[0]))


def inv3(A: ca.SX) -> ca.SX:
    """The inverse of a 3x3 matrix by its adjugate (branch-free; callers check conditioning).

    Parameters
    ----------
    A : casadi.SX, 3 x 3

    Returns
    -------
    casadi.SX, 3 x 3

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync.codegen.symbolic import inv3
    >>> ca.DM(inv3(ca.SX(ca.DM([[2, 0, 0], [0, 4, 0], [0, 0, 5]])))).full().diagonal()
    array([0.5 , 0.25, 0.2 ])
    """
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co = ca.vertcat(
        ca.horzcat(e * i - f * h, c * h - b * i, b * f - c * e),
        ca.horzcat(f * g - d * i, a * i - c * g, c * d - a * f),
        ca.horzcat(d * h - e * g, b * g - a * h, a * e - b * d),
    )
    det = a * co[0, 0] + b * co[1, 0] + c * co[2, 0]
    return co / det


@dataclass
class Body:
    """One rigid body's kinematics: centre of mass, orientation and their Jacobians.

    Parameters
    ----------
    name : str
        The body, e.g. "platform", "lower_1".
    r : casadi.SX
        Centre of mass in the fixed frame.
    R : casadi.SX
        Orientation (columns: the body axes).
    Jv : casadi.SX
        dr/dX.
    Jw : casadi.SX
        Angular-velocity Jacobian.
    m : casadi.SX
        Mass (a symbol of theta).
    I_body : casadi.SX
        Principal inertias (symbols of theta).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> m = pipeline.build(description.from_config(config.load()), only=("mass_matrix",))
    >>> [b.name for b in m.bodies][:3]
    ['platform', 'lower_1', 'upper_1']
    """

    name: str
    r: ca.SX  # centre of mass in the fixed frame
    R: ca.SX  # orientation (columns: body axes)
    Jv: ca.SX  # d r / d X
    Jw: ca.SX  # angular velocity Jacobian
    m: ca.SX  # mass (symbol, from theta)
    I_body: ca.SX  # principal inertias (symbols, from theta); a full body's I_o (6)
    #: a full body's ten parameters (m, m c, I_o; codegen.dynamics.FullBody), whose r is the
    #: frame's origin; None for a body of four
    pi: ca.SX | None = None

    def inertia_world(self) -> ca.SX:
        """The inertia tensor in the fixed frame, R diag(I_body) R^T.

        Returns
        -------
        casadi.SX, 3 x 3

        Examples
        --------
        >>> from prm_sync import config
        >>> from prm_sync.codegen import description, pipeline
        >>> m = pipeline.build(description.from_config(config.load()), only=("mass_matrix",))
        >>> m.bodies[0].inertia_world().shape
        (3, 3)
        """
        return self.R @ ca.diag(self.I_body) @ self.R.T


@dataclass
class SymbolicModel:
    """Symbols, intermediate expressions and the named Functions of the model.

    ``model["mass_matrix"]`` is the CasADi Function of that name (the Functions that
    prm_sync.codegen.generate emits as C kernels).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> m = pipeline.build(description.from_config(config.load()), only=("mass_matrix",))
    >>> m["mass_matrix"].name_in()
    ['X', 'theta']
    """

    cfg: Any  # the RobotConfig of a hand-written model; None for one built from a description
    X: ca.SX
    Xdot: ca.SX
    theta: ca.SX
    wrench: ca.SX
    p: ca.SX
    R: ca.SX
    q: ca.SX
    s: ca.SX  # 4x3, rows are the unit limb vectors s_i
    J_p: ca.SX
    J_q: ca.SX
    J0: ca.SX
    bodies: list[Body]
    M: ca.SX
    C: ca.SX
    N: ca.SX
    functions: dict[str, ca.Function] = field(default_factory=dict)
    description: object = None  # the robot description, for a model built from one

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def coriolis_times(m: SymbolicModel, v: ca.SX) -> ca.SX:
    """The product C(X, Xdot) v without forming C: with Jdot v = d(J v)/dt along Xdot.

    Directional derivatives of the vectors J v cost far fewer operations than the full
    matrices Jdot, which is what makes the bias, forward dynamics and regressor kernels cheap.

    Parameters
    ----------
    m : SymbolicModel
        The model.
    v : casadi.SX, 3 x 1
        The vector multiplied.

    Returns
    -------
    casadi.SX, 3 x 1

    Examples
    --------
    >>> import casadi as ca
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> m = pipeline.build(description.from_config(config.load()), only=("mass_matrix",))
    >>> import numpy as np
    >>> from prm_sync.codegen.symbolic import coriolis_times
    >>> f = ca.Function("f", [m.X, m.Xdot, m.theta], [coriolis_times(m, m.Xdot) - m.C @ m.Xdot])
    >>> bool(np.allclose(np.asarray(f([0.75, 0.1, 0], [0.1, 0.2, 0.3], m.description.theta())), 0))
    True
    """
    out = ca.SX.zeros(m.X.shape[0])
    for body in m.bodies:
        inertia = body.inertia_world()
        w = body.Jw @ m.Xdot
        out += body.m * body.Jv.T @ ca.jtimes(body.Jv @ v, m.X, m.Xdot)
        out += body.Jw.T @ (inertia @ ca.jtimes(body.Jw @ v, m.X, m.Xdot)
                            + ca.cross(w, inertia @ (body.Jw @ v)))
    return out


def add_functions(m: SymbolicModel, *, V: ca.SX, T: ca.SX, pose_from_rotation: bool = False,
                  only: tuple[str, ...] | None = None) -> None:
    """Add the named Functions of a model with any number of task coordinates and actuators.

    inverse_kinematics, jacobian, mass_matrix, coriolis, gravity, regressor, forward
    dynamics, actuator forces, ... (docs/model.md), made from the model's expressions.

    Parameters
    ----------
    m : SymbolicModel
        The model (changed in place: ``m.functions``).
    V : casadi.SX
        The potential energy (J).
    T : casadi.SX
        The kinetic energy (J).
    pose_from_rotation : bool, optional
        Also the sensor map of the 2RPU-2SPR (docs/model.md section 2).
    only : tuple of str, optional
        Make just these Functions (making the big ones with CSE takes seconds).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline
    >>> model = pipeline.build(description.from_config(config.load()),
    ...                        only=("inverse_kinematics", "jacobian"))   # calls add_functions
    >>> sorted(model.functions)
    ['inverse_kinematics', 'jacobian', 'pose']
    """
    X, Xdot, theta, wrench = m.X, m.Xdot, m.theta, m.wrench
    n_x, n_q = X.shape[0], m.q.shape[0]
    F_X = ca.SX.sym("F_X", n_x)
    Xdot_r = ca.SX.sym("Xdot_r", n_x)
    Xddot_r = ca.SX.sym("Xddot_r", n_x)
    Rm = ca.SX.sym("R", 3, 3)
    z = ca.SX.sym("z")
    q_in = ca.SX.sym("q", n_q)
    X0 = ca.SX.sym("X0", n_x)

    dynamic = ("bias", "forward_dynamics", "plant_acceleration", "regressor")
    if only is None or any(k in only for k in dynamic):  # the hand-written form's dynamics
        h = coriolis_times(m, Xdot) + m.N  # bias forces C Xdot + N
        Minv = spd_inverse(m.M)
        Xddot = Minv @ (F_X - h)
        # Y is exact: the expression is linear in theta, so its Jacobian is the regressor.
        tau_model = (m.M @ Xddot_r + coriolis_times(m, Xdot_r)
                     + ca.substitute(m.N, wrench, ca.DM.zeros(6)))
        Y = ca.jacobian(tau_model, theta)
        Y = ca.substitute(Y, theta, ca.DM.zeros(theta.shape[0]))  # theta-free; no dead refs
    else:
        h = Xddot = ca.SX.zeros(n_x)  # not made into Functions (placeholders)
        Minv, Y = ca.SX.zeros(n_x, n_x), ca.SX.zeros(n_x, theta.shape[0])

    gram = m.J0.T @ m.J0
    gram_inv = spd_inverse(gram)
    tau = m.J0 @ gram_inv @ F_X
    # Frobenius-norm condition estimate, an upper bound on the 2-norm condition number.
    cond = ca.norm_fro(gram) * ca.norm_fro(gram_inv)


    pose = ca.vertcat(z, ca.atan2(Rm[2, 1], Rm[1, 1]), ca.atan2(Rm[0, 2], Rm[0, 0]))

    # Forward kinematics: Gauss-Newton on q(X) = q, unrolled (branch-free, fixed steps).
    ik = ca.Function("ik_tmp", [X], [m.q, m.J0])
    Xk = X0
    for _ in range(FK_ITERATIONS):
        qk, Jk = ik(Xk)
        Xk = Xk + ca.solve(Jk.T @ Jk, Jk.T @ (q_in - qk))

    opts = {"cse": True}

    def fn(name: str, ins: list[ca.SX], in_names: list[str], outs: list[ca.SX],
           out_names: list[str]) -> None:
        if only is not None and name not in only:
            return
        m.functions[name] = ca.Function(name, ins, outs, in_names, out_names, opts)

    fn("inverse_kinematics", [X], ["X"], [m.q, m.s], ["q", "s"])
    fn("platform_jacobian", [X], ["X"], [m.J_p], ["J_p"])
    fn("joint_jacobian", [X], ["X"], [m.J_q], ["J_q"])
    fn("jacobian", [X], ["X"], [m.J0], ["J0"])
    fn("jacobian_dot_times_xdot", [X, Xdot], ["X", "Xdot"],
       [ca.jtimes(m.J0 @ Xdot, X, Xdot)], ["Jdot0_Xdot"])
    fn("mass_matrix", [X, theta], ["X", "theta"], [m.M], ["M"])
    fn("coriolis", [X, Xdot, theta], ["X", "Xdot", "theta"], [m.C], ["C"])
    fn("gravity", [X, theta, wrench], ["X", "theta", "wrench"], [m.N], ["N"])
    fn("bias", [X, Xdot, theta, wrench], ["X", "Xdot", "theta", "wrench"], [h], ["h"])
    fn("forward_dynamics", [X, Xdot, F_X, theta, wrench],
       ["X", "Xdot", "F_X", "theta", "wrench"], [Xddot], ["Xddot"])
    # The simulated plant in one kernel: actuator forces held, F_X = J0^T tau_a - tau_d, so
    # that CSE shares the kinematics of J0 with those of M and h.
    tau_a = ca.SX.sym("tau_a", n_q)
    tau_d = ca.SX.sym("tau_d", n_x)
    h0 = ca.substitute(h, wrench, ca.DM.zeros(6))
    fn("plant_acceleration", [X, Xdot, tau_a, tau_d, theta],
       ["X", "Xdot", "tau_a", "tau_d", "theta"], [Minv @ (m.J0.T @ tau_a - tau_d - h0)],
       ["Xddot"])
    fn("regressor", [X, Xdot, Xdot_r, Xddot_r], ["X", "Xdot", "Xdot_r", "Xddot_r"], [Y], ["Y"])
    fn("actuator_forces", [X, F_X], ["X", "F_X"], [tau, cond], ["tau_a", "cond"])
    if pose_from_rotation:
        fn("pose_from_rotation", [Rm, z], ["R", "z"], [pose], ["X"])
    fn("energy", [X, Xdot, theta], ["X", "Xdot", "theta"], [T, V], ["T", "V"])
    fn("forward_kinematics", [q_in, X0], ["q", "X0"], [Xk], ["X"])
