"""Kernels for the partial derivatives of the forward dynamics and of the actuator forces.

Opt-in per generation (``prm-sync generate --derivatives``, ``generate(cfg, out,
derivatives=True)``; docs/c_api.rst, "Derivatives"): without it neither kernel is emitted,
PRM_HAS_DERIVATIVES is 0 and the checked functions return PRM_ERR_UNSUPPORTED.

The forward dynamics Xddot = M(X)^-1 (F_X - h(X, Xdot)), h = C Xdot + N (+ friction, - J_p^T
wrench), are differentiated through the inverse dynamics ID(X, Xdot, a) = M(X) a + h(X, Xdot):
M Xddot = F_X - h, so at a = Xddot

    dXddot/dX    = -M^-1 dID/dX,     dXddot/dXdot = -M^-1 dID/dXdot,     dXddot/dF_X = M^-1

(d(M^-1 r) = M^-1 (dr - dM M^-1 r), with r = F_X - h). The kernel
``forward_dynamics_derivatives`` takes a as an input and gives the two Jacobians of ID, by
forward-mode AD over the Jet's rules (`prm_sync.codegen.pipeline.Jet`) of the Slotine-Li
force with v_r = Xdot; no inverse of M is expanded symbolically. The hand-written C
(prm_forward_dynamics_derivatives in prm.c) computes Xddot exactly as prm_forward_dynamics
(M, h, the checked, scaled Cholesky factorisation), takes M^-1 from the same factor (the
columns its condition estimate computes anyway), calls the kernel at a = Xddot and forms the
products with -M^-1. For the minimum-norm actuator forces tau_a = J0 w, w = (J0^T J0)^-1 F_X,

    dtau_a/dX_j = dJ0_j w - P (dJ0_j^T tau_a + J0^T dJ0_j w),    dtau_a/dF_X = P = J0 (J0^T J0)^-1

(dJ0_j = dJ0/dX_j, from d(J0^T J0) = dJ0^T J0 + J0^T dJ0): the kernel
``actuator_forces_derivatives`` gives A = d(J0 w)/dX and B = d(J0^T tau_a)/dX at given w and
tau_a, and prm_actuator_forces_derivatives forms dtau_a/dX = A - P (J0^T A + B) with P from
a Cholesky factorisation of J0^T J0 (tau_a and its check are prm_actuator_forces').
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:
    from .pipeline import RobotModel

#: The Functions this module adds (and the kernels generate.py emits from them).
NAMES = ("forward_dynamics_derivatives", "actuator_forces_derivatives")


def add_functions(m: RobotModel, only: tuple[str, ...] | None = None) -> None:
    """Add the derivative Functions (`NAMES`) to a model built by the pipeline.

    Parameters
    ----------
    m : RobotModel
        Changed in place: gets ``forward_dynamics_derivatives`` (X, Xdot, a, theta, wrench
        -> R_X = dID/dX, R_Xdot = dID/dXdot, ID = M a + h) and ``actuator_forces_derivatives``
        (X, w, tau_a -> A = d(J0 w)/dX, B = d(J0^T tau_a)/dX).
    only : tuple of str, optional
        Make just these of them (default: both).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import derivatives, description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("forward_dynamics", "mass_matrix"))
    >>> derivatives.add_functions(m)
    >>> X, Xdot, F, w = desc.home(), [0.1, -0.2, 0.3], [50.0, 1.0, -2.0], np.zeros(6)
    >>> Xddot = m["forward_dynamics"](X, Xdot, F, desc.theta(), w).full()
    >>> R_X, R_Xdot = (o.full() for o in m["forward_dynamics_derivatives"](
    ...     X, Xdot, Xddot, desc.theta(), w))
    >>> M = m["mass_matrix"](X, desc.theta()).full()
    >>> eps = 1e-6                                          # dXddot/dX = -M^-1 R_X
    >>> col = (m["forward_dynamics"](np.add(X, [eps, 0, 0]), Xdot, F, desc.theta(),
    ...        w).full() - Xddot) / eps
    >>> bool(np.allclose(col.ravel(), -np.linalg.solve(M, R_X)[:, 0], rtol=1e-4))
    True
    """
    want = [k for k in NAMES if only is None or k in only]
    if not want:
        return
    X, Xdot, theta, wrench = m.X, m.Xdot, m.theta, m.wrench
    n_x = X.shape[0]
    opts = {"cse": True}
    if "forward_dynamics_derivatives" in want:
        dyn, jet = m.dynamics, m.jet
        a = ca.SX.sym("a", n_x)
        friction = dyn.actuators is not None or bool(dyn.dampers)
        # ID = M a + C Xdot + N (+ friction) on the Jet's symbols; the wrench's -J_p^T w apart
        ide = dyn.force(Xdot, a) + (dyn.friction() if friction else 0)
        R_X = jet.close(jet.jacobian(ide)) - ca.jacobian(m.J_p.T @ wrench, X)
        R_Xdot = jet.close(ca.jacobian(ide, Xdot))
        m.functions["forward_dynamics_derivatives"] = ca.Function(
            "forward_dynamics_derivatives", [X, Xdot, a, theta, wrench], [R_X, R_Xdot],
            ["X", "Xdot", "a", "theta", "wrench"], ["R_X", "R_Xdot"], opts)
    if "actuator_forces_derivatives" in want:
        # tau_a = J0 w, w = (J0^T J0)^-1 F_X: with the J0 of the kernels and w, tau_a held,
        # A = d(J0 w)/dX and B = d(J0^T tau_a)/dX; the C forms dtau_a/dX = A - P (J0^T A + B),
        # P = J0 (J0^T J0)^-1 (module docstring): no inverse of J0^T J0 here.
        n_q = m.J0.shape[0]
        w, tau = ca.SX.sym("w", n_x), ca.SX.sym("tau_a", n_q)
        jet, J0 = m.jet, m.J0_jet  # on the Jet's symbols, as J0 = jet.close(J0_jet)
        m.functions["actuator_forces_derivatives"] = ca.Function(
            "actuator_forces_derivatives", [X, w, tau],
            [jet.close(jet.jacobian(J0 @ w)), jet.close(jet.jacobian(J0.T @ tau))],
            ["X", "w", "tau_a"], ["A", "B"], opts)


#: A forward-dynamics derivative kernel above this many operations is emitted in two parts,
#: R_X and R_Xdot (`parts`, `prm_sync.codegen.generate`): gcc's time on one straight-line
#: function grows faster than its length. The 6-UPS's fused kernel of 51,049 operations took
#: 51.6 s of CPU at -O1, its two parts (54,728 operations) 26.6 s; one part per column of R_X
#: (74,897 operations) 10.7 s, but ran 1.7 times as long as the fused kernel (measured
#: 2026-12-25 on a loaded machine, benchmarks/derivatives.py).
SPLIT_OPS = 20000


def parts(f: ca.Function) -> list[tuple[ca.Function, str]]:
    """The forward-dynamics derivative kernel as two Functions, one of R_X and one of R_Xdot,
    each with the inputs of ``f`` (what an emitted wrapper calls in turn).

    Parameters
    ----------
    f : casadi.Function
        ``forward_dynamics_derivatives`` of `add_functions`.

    Returns
    -------
    list of (casadi.Function, str)
        Each part and the output of ``f`` it fills (``R_X``, ``R_Xdot``).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import derivatives, description, pipeline
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("forward_dynamics_derivatives",))
    >>> f = m["forward_dynamics_derivatives"]
    >>> ps = derivatives.parts(f)
    >>> [(p.name(), out) for p, out in ps]
    [('forward_dynamics_derivatives_x', 'R_X'), ('forward_dynamics_derivatives_xdot', 'R_Xdot')]
    >>> args = [desc.home(), [0.1, 0.2, 0.0], [1.0, 0.0, 2.0], desc.theta(), np.zeros(6)]
    >>> bool(np.array_equal(ps[0][0](*args).full(), f(*args)[0].full()))
    True
    """
    ins = f.sx_in()
    R_X, R_Xdot = f.call(ins)
    names = f.name_in()
    return [(ca.Function(f"{f.name()}_{suffix}", ins, [R], names, [out], {"cse": True}), out)
            for suffix, R, out in (("x", R_X, "R_X"), ("xdot", R_Xdot, "R_Xdot"))]
