"""Kernels for the partial derivatives of the forward dynamics and of the actuator forces.

The forward dynamics Xddot = M(X)^-1 (F_X - h(X, Xdot)), h = C Xdot + N (+ friction, - J_p^T
wrench), are differentiated through the inverse dynamics ID(X, Xdot, a) = M(X) a + h(X, Xdot):
M Xddot = F_X - h, so at a = Xddot

    dXddot/dX    = -M^-1 dID/dX,     dXddot/dXdot = -M^-1 dID/dXdot,     dXddot/dF_X = M^-1

(d(M^-1 r) = M^-1 (dr - dM M^-1 r), with r = F_X - h). The kernel
``forward_dynamics_derivatives`` gives M, Xddot (an unrolled LDL^T solve) and the two Jacobians
of ID at a = Xddot, by forward-mode AD over the Jet's rules (`prm_sync.codegen.pipeline.Jet`)
of the Slotine-Li force with v_r = Xdot; the products with M^-1 are the hand-written C's
(prm_forward_dynamics_derivatives in prm.c), from the checked, scaled Cholesky factor of M
whose columns of M^-1 the condition estimate computes anyway. ``actuator_forces_derivatives``
gives the minimum-norm tau_a = J0 (J0^T J0)^-1 F_X with dtau_a/dX (AD) and dtau_a/dF_X =
J0 (J0^T J0)^-1.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca

from .symbolic import spd_inverse, spd_solve

if TYPE_CHECKING:
    from .pipeline import RobotModel

#: The Functions this module adds (and the kernels generate.py emits from them).
NAMES = ("forward_dynamics_derivatives", "actuator_forces_derivatives")


def add_functions(m: RobotModel, only: tuple[str, ...] | None = None) -> None:
    """Add the derivative Functions (`NAMES`) to a model built by the pipeline.

    Parameters
    ----------
    m : RobotModel
        Changed in place: gets ``forward_dynamics_derivatives`` (X, Xdot, F_X, theta, wrench
        -> M, Xddot, R_X = dID/dX, R_Xdot = dID/dXdot at a = Xddot) and
        ``actuator_forces_derivatives`` (X, F_X -> tau_a, cond, dtau_dX, dtau_dF).
    only : tuple of str, optional
        Make just these of them (default: both).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import derivatives, description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("forward_dynamics",))
    >>> derivatives.add_functions(m)
    >>> X, Xdot, F = desc.home(), [0.1, -0.2, 0.3], [50.0, 1.0, -2.0]
    >>> M, Xddot, R_X, R_Xdot = (o.full() for o in m["forward_dynamics_derivatives"](
    ...     X, Xdot, F, desc.theta(), np.zeros(6)))
    >>> fd = m["forward_dynamics"](X, Xdot, F, desc.theta(), np.zeros(6)).full()
    >>> bool(np.allclose(Xddot, fd))
    True
    >>> eps = 1e-6                                          # dXddot/dX = -M^-1 R_X
    >>> col = (m["forward_dynamics"](np.add(X, [eps, 0, 0]), Xdot, F, desc.theta(),
    ...        np.zeros(6)).full() - fd) / eps
    >>> bool(np.allclose(col.ravel(), -np.linalg.solve(M, R_X)[:, 0], rtol=1e-4))
    True
    """
    want = [k for k in NAMES if only is None or k in only]
    if not want:
        return
    X, Xdot, theta, wrench = m.X, m.Xdot, m.theta, m.wrench
    n_x = X.shape[0]
    F_X = ca.SX.sym("F_X", n_x)
    opts = {"cse": True}
    if "forward_dynamics_derivatives" in want:
        dyn, jet = m.dynamics, m.jet
        a = ca.SX.sym("a", n_x)
        friction = dyn.actuators is not None or bool(dyn.dampers)
        # ID = M a + C Xdot + N (+ friction) on the Jet's symbols; the wrench's -J_p^T w apart
        ide = dyn.force(Xdot, a) + (dyn.friction() if friction else 0)
        h = jet.close(dyn.force(Xdot, None) + (dyn.friction() if friction else 0)) \
            - m.J_p.T @ wrench
        Xddot = spd_solve(m.M, F_X - h)
        R_X = jet.close(jet.jacobian(ide)) - ca.jacobian(m.J_p.T @ wrench, X)
        R_Xdot = jet.close(ca.jacobian(ide, Xdot))
        R_X, R_Xdot = (ca.substitute(R, a, Xddot) for R in (R_X, R_Xdot))
        m.functions["forward_dynamics_derivatives"] = ca.Function(
            "forward_dynamics_derivatives", [X, Xdot, F_X, theta, wrench],
            [m.M, Xddot, R_X, R_Xdot], ["X", "Xdot", "F_X", "theta", "wrench"],
            ["M", "Xddot", "R_X", "R_Xdot"], opts)
    if "actuator_forces_derivatives" in want:
        J0 = m.J0
        gram = J0.T @ J0
        gram_inv = spd_inverse(gram)
        pinv_t = J0 @ gram_inv  # dtau_a/dF_X
        tau = pinv_t @ F_X
        cond = ca.norm_fro(gram) * ca.norm_fro(gram_inv)  # as actuator_forces'
        m.functions["actuator_forces_derivatives"] = ca.Function(
            "actuator_forces_derivatives", [X, F_X],
            [tau, cond, ca.jacobian(tau, X), pinv_t], ["X", "F_X"],
            ["tau_a", "cond", "dtau_dX", "dtau_dF"], opts)
