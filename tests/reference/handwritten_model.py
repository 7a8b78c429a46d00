"""The hand-written symbolic model of the 2RPU-2SPR in CasADi SX (docs/model.md sections 1-5):
a test reference, beside the SymPy Lagrange derivation (tests/lagrange_reference.py) and the
numpy loop (tests/reference/numpy_loop.py).

It was the product until the description pipeline (codegen.pipeline) replaced it; it is kept,
written from the paper's geometry independently of the descriptions, to check the pipeline's
kernels against (tests/test_model.py, test_workspace.py, test_robots.py) and as the
benchmarks' "hand-written" row. `build_model(cfg)` returns a `SymbolicModel` with the same
named Functions (`prm_sync.codegen.symbolic.add_functions`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from prm_sync.codegen.symbolic import (
    Body,
    SymbolicModel,
    add_functions,
    angular_velocity_jacobian,
    rot,
    skew,
    time_derivative,
)
from prm_sync.config import BODY_NAMES, N_TASK, N_THETA, RobotConfig

N_X = N_TASK  # task coordinates [z, alpha, beta]
N_Q = 4  # actuated limb lengths
LIMB_ANGLES = (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)
RPU_LIMBS = (1, 3)  # 0-based: limbs 2 and 4 (phi = 90, 270 deg)


def _kinematics(cfg: RobotConfig, X: ca.SX) -> Any:
    g = cfg.geometry
    if g is None:  # a configuration naming a description: codegen.pipeline builds it
        raise ValueError(f"{cfg.source}: the hand-written 2RPU-2SPR model needs [geometry]")
    z, alpha, beta = X[0], X[1], X[2]
    R = rot("x", alpha) @ rot("y", beta)
    p = ca.vertcat(0, -z * ca.tan(alpha), z)
    b, a, L, d, s = [], [], [], [], []
    for phi in LIMB_ANGLES:
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        u[np.abs(u) < 1e-15] = 0.0  # exact zeros keep the expressions sparse
        b_i = ca.DM(g.r_b * u)
        a_i = R @ ca.DM(g.r_a * u)
        L_i = p + a_i - b_i
        d_i = ca.norm_2(L_i)
        b.append(b_i)
        a.append(a_i)
        L.append(L_i)
        d.append(d_i)
        s.append(L_i / d_i)
    return R, p, b, a, d, s


def build_model(cfg: RobotConfig) -> SymbolicModel:
    """Build every expression and Function of the model for one robot configuration.

    Parameters
    ----------
    cfg : RobotConfig
        The robot (its geometry and gravity are baked into the expressions; theta stays a
        symbol).

    Returns
    -------
    SymbolicModel

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from reference.handwritten_model import build_model
    >>> cfg = config.load()
    >>> M = build_model(cfg)["mass_matrix"]([0.75, 0, 0], cfg.theta())
    >>> np.asarray(M).diagonal().round(3)
    array([17.102,  9.05 ,  0.194])
    """
    g = cfg.geometry
    if g is None:  # a configuration naming a description: codegen.pipeline builds it
        raise ValueError(f"{cfg.source}: the hand-written 2RPU-2SPR model needs [geometry]")
    X = ca.SX.sym("X", N_X)
    Xdot = ca.SX.sym("Xdot", N_X)
    theta = ca.SX.sym("theta", N_THETA)
    wrench = ca.SX.sym("wrench", 6)  # external [f_e; n_e] on the platform

    R, p, b, a, d, s = _kinematics(cfg, X)
    q = ca.vertcat(*d)

    J_vp = ca.jacobian(p, X)
    J_wp = angular_velocity_jacobian(R, X)
    J_p = ca.vertcat(J_vp, J_wp)
    J_q = ca.vertcat(*[ca.horzcat(s_i.T, ca.cross(a_i, s_i).T) for a_i, s_i in zip(a, s)])
    J0 = J_q @ J_p

    # Nine bodies: platform, then lower/upper sublimb of each limb.
    params = [theta[4 * k: 4 * k + 4] for k in range(len(BODY_NAMES))]
    v_axis = R[:, 1]
    x_axis = ca.DM([1.0, 0.0, 0.0])
    frames = [(BODY_NAMES[0], p, R)]
    for i in range(N_Q):
        if i in RPU_LIMBS:
            x_i = x_axis
            y_i = ca.cross(s[i], x_i)
        else:
            y_i = v_axis
            x_i = ca.cross(y_i, s[i])
        R_i = ca.horzcat(x_i, y_i, s[i])
        frames.append((BODY_NAMES[1 + 2 * i], b[i] + g.e1 * s[i], R_i))
        frames.append((BODY_NAMES[2 + 2 * i], b[i] + (d[i] - g.e2) * s[i], R_i))
    bodies = [
        Body(name, r, Rb, ca.jacobian(r, X), angular_velocity_jacobian(Rb, X),
             params[k][0], params[k][1:4])
        for k, (name, r, Rb) in enumerate(frames)
    ]

    gravity = ca.DM(g.gravity)
    M = ca.SX.zeros(N_X, N_X)
    C = ca.SX.zeros(N_X, N_X)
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

    model = SymbolicModel(cfg, X, Xdot, theta, wrench, p, R, q, ca.horzcat(*s).T,
                          J_p, J_q, J0, bodies, M, C, N)
    add_functions(model, V=V, T=T, pose_from_rotation=True)
    return model
