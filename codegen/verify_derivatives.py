"""Pinocchio's constrained-dynamics derivatives in the task coordinates of a model.

The reference for `prm_sync.codegen.derivatives`: ``pinocchio.constraintDynamics`` and
``pinocchio.computeConstraintDynamicsDerivatives`` on the tree of
`prm_sync.codegen.verify.PinocchioReference`, mapped to the task coordinates.

Two things make Pinocchio's call usable on every robot of the examples:

- A revolute or universal platform joint ends the limb's chain in a massless stub welded to
  the platform (6D constraint); Pinocchio's factorisation of the constrained system needs
  every joint to move some mass (it gives NaN otherwise). `share_platform_inertia` gives the
  platform's spatial inertia in equal shares to the platform and to each stub: they are
  welded together, so the mechanism and its accelerations are the same (to rounding).
- Redundant closures (the 2RPU-2SPR's four welds: 24 rows of rank 21) leave the multipliers
  undetermined; the proximal iterations still converge to the unique qddot, and its
  derivatives are exact at convergence, but their conditioning grows as 1/mu: `MU` = 1
  (500 iterations) gives them to about 1e-12, mu = 1e-8 only to about 1e-4.

The mapping: the tree velocity is v = J_t(X) Xdot and the acceleration a = J_t Xddot +
Jdot_t Xdot (`PinocchioReference`'s map, differentiated by CasADi); Pinocchio's tangent
increment of q along dX is J_t dX. With the actuator forces tau_a held (tree torque S tau_a),
Xddot = P (a - Jdot_t Xdot), P = J_t^+, so

    dXddot/dX     = P (A_q J_t + A_v dv/dX - d(J_t Xddot + Jdot_t Xdot)/dX)
    dXddot/dXdot  = P (A_v J_t - d(Jdot_t Xdot)/dXdot)
    dXddot/dtau_a = P A_tau S

(A_q, A_v, A_tau: Pinocchio's ddq_dq, ddq_dv, ddq_dtau), the derivatives at fixed tau_a: the
model's, at fixed F_X = J0^T tau_a, relate by dXddot/dX|tau_a = dXddot/dX|F + M^-1
d(J0^T tau_a)/dX (`task_at_fixed_forces`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .pipeline import RobotModel
    from .verify import PinocchioReference

Array = NDArray[np.float64]

#: Pinocchio's proximal settings for the reference: accuracy, mu, iterations (module docstring).
ACCURACY, MU, ITERATIONS = 1e-14, 1.0, 500


def share_platform_inertia(ref: PinocchioReference) -> None:
    """Give the platform's spatial inertia in equal shares to the platform and its stubs.

    Without stubs (every platform joint spherical) nothing changes.

    Parameters
    ----------
    ref : PinocchioReference
        Changed in place (its model's inertias and its data).

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, pipeline, verify, verify_derivatives
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> ref = verify.PinocchioReference(pipeline.build(desc, only=()))  # needs pin
    >>> q, v, _ = ref.tree_state(desc.home(), [0.1, 0.0, 0.2])
    >>> before = ref.forward_dynamics(q, v, [40.0] * 4)
    >>> verify_derivatives.share_platform_inertia(ref)
    >>> bool(np.allclose(ref.forward_dynamics(q, v, [40.0] * 4), before, atol=1e-12))
    True
    """
    pin, pm = ref.pin, ref.model
    stubs = [(pm.frames[f1], pm.frames[f2]) for kind, f1, f2 in ref.constraints if kind == "6D"]
    if not stubs:
        return
    j_p = stubs[0][1].parentJoint
    share = 1.0 / (len(stubs) + 1)
    whole = pm.inertias[j_p]
    part = pin.Inertia(whole.mass * share, whole.lever, whole.inertia * share)
    pm.inertias[j_p] = part
    for F1, F2 in stubs:  # the stub's joint frame from the platform's, welded: F1 = F2
        stub_from_platform = F1.placement * F2.placement.inverse()
        pm.inertias[F1.parentJoint] = (pm.inertias[F1.parentJoint]
                                       + part.se3Action(stub_from_platform))
    ref.data = pm.createData()


class TaskDerivatives:
    """Pinocchio's constrained dynamics and derivatives of one model, in task coordinates.

    Parameters
    ----------
    model : RobotModel
        A model of `prm_sync.codegen.pipeline.build` (its kinematics: J0 and the tree map).
    ref : PinocchioReference
        Its Pinocchio tree; `share_platform_inertia` is applied to it.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.codegen import description, pipeline, verify, verify_derivatives
    >>> from prm_sync import config
    >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
    >>> m = pipeline.build(desc, only=("forward_dynamics",))
    >>> pd = verify_derivatives.TaskDerivatives(m, verify.PinocchioReference(m))  # needs pin
    >>> Xddot, dX, dXdot, dtau = pd(desc.home(), [0.1, 0.0, 0.0], [40.0] * 4)
    >>> dX.shape, dtau.shape
    ((3, 3), (3, 4))
    """

    def __init__(self, model: RobotModel, ref: PinocchioReference) -> None:
        pin = ref.pin
        share_platform_inertia(ref)
        self.ref, self.pin = ref, pin
        n = model.X.shape[0]
        X, V, A = ca.SX.sym("X", n), ca.SX.sym("V", n), ca.SX.sym("A", n)
        _, _, _, _, ffv, angv, sphv, ffa, anga, spha = ref._map(X, V, A)
        vs: list[ca.SX] = []
        acc: list[ca.SX] = []
        for slot in ref.slots:
            if slot.kind == "ff":
                vs.append(ffv)
                acc.append(ffa)
            elif slot.kind == "tr":
                vs.append(ffv[:3])
                acc.append(ffa[:3])
            elif slot.kind == "angle":
                vs.append(angv[slot.index])
                acc.append(anga[slot.index])
            else:
                k = slot.index
                vs.append(sphv[3 * k: 3 * k + 3])
                acc.append(spha[3 * k: 3 * k + 3])
        v, a = ca.vertcat(*vs), ca.vertcat(*acc)
        self._map = ca.Function("task_map", [X, V, A],
                                [a, ca.jacobian(v, V), ca.jacobian(v, X), ca.jacobian(a, X),
                                 ca.jacobian(a, V)])
        tau_a = ca.SX.sym("tau_a", model.q.shape[0])
        J0 = ca.substitute(model.J0, model.X, X)
        self._forces = ca.Function("forces", [X, tau_a],
                                   [J0.T @ tau_a, ca.jacobian(J0.T @ tau_a, X)])
        self.models, self.datas = ref.rigid_constraints()
        self.data = ref.model.createData()
        pin.initConstraintDynamics(ref.model, self.data, self.models, self.datas)
        self.settings = pin.ProximalSettings(ACCURACY, MU, ITERATIONS)

    def tree(self, X: ArrayLike, Xdot: ArrayLike, tau_a: ArrayLike) -> tuple[Array, Array, Array]:
        """The tree's q, v and generalised forces (actuators and friction) of a task state.

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        tau_a : array_like, shape (n_q,)

        Returns
        -------
        tuple of 3 ndarray
            q (nq), v (nv), tau (nv).

        Examples
        --------
        >>> from prm_sync.codegen import description, pipeline, verify, verify_derivatives
        >>> from prm_sync import config
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("forward_dynamics",))
        >>> pd = verify_derivatives.TaskDerivatives(m, verify.PinocchioReference(m))
        >>> q, v, tau = pd.tree(desc.home(), [0.0] * 3, [40.0] * 4)
        >>> float(tau.sum())
        160.0
        """
        q, v, _ = self.ref.tree_state(np.asarray(X, float), np.asarray(Xdot, float))
        return q, v, self.ref.tau(tau_a) + self.ref.friction(q, v)

    def __call__(self, X: ArrayLike, Xdot: ArrayLike, tau_a: ArrayLike
                 ) -> tuple[Array, Array, Array, Array]:
        """Xddot and its derivatives by X, Xdot and tau_a (held), from Pinocchio's.

        Parameters
        ----------
        X, Xdot : array_like, shape (n_x,)
        tau_a : array_like, shape (n_q,)

        Returns
        -------
        tuple of 4 ndarray
            Xddot (n_x), dXddot/dX, dXddot/dXdot (n_x x n_x) and dXddot/dtau_a (n_x x n_q).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen import description, pipeline, verify, verify_derivatives
        >>> from prm_sync import config
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("forward_dynamics", "jacobian"))
        >>> pd = verify_derivatives.TaskDerivatives(m, verify.PinocchioReference(m))
        >>> X, Xdot, tau_a = desc.home(), [0.1, 0.0, 0.0], [40.0] * 4
        >>> Xddot = pd(X, Xdot, tau_a)[0]
        >>> F = m["jacobian"](X).full().T @ np.array(tau_a)
        >>> mine = m["forward_dynamics"](X, Xdot, F, desc.theta(), np.zeros(6)).full().ravel()
        >>> bool(np.allclose(Xddot, mine, rtol=1e-10))
        True
        """
        pin, pm = self.pin, self.ref.model
        q, v, tau = self.tree(X, Xdot, tau_a)
        a = pin.constraintDynamics(pm, self.data, q, v, tau, self.models, self.datas,
                                   self.settings)
        A_q, A_v, A_tau = pin.computeConstraintDynamicsDerivatives(
            pm, self.data, self.models, self.datas, self.settings)[:3]
        x, xd = np.asarray(X, float), np.asarray(Xdot, float)
        n = len(x)
        b = np.asarray(self._map(x, xd, np.zeros(n))[0]).ravel()  # Jdot_t Xdot
        J_t = np.asarray(self._map(x, xd, np.zeros(n))[1])
        P = np.linalg.pinv(J_t)
        Xddot = P @ (a - b)
        _, _, V_X, A_X, A_V = (np.asarray(o) for o in self._map(x, xd, Xddot))
        dX = P @ (A_q @ J_t + A_v @ V_X - A_X)
        dXdot = P @ (A_v @ J_t - A_V)
        dtau = P @ A_tau[:, self.ref.actuated]
        return Xddot, dX, dXdot, dtau

    def task_at_fixed_forces(self, X: ArrayLike, tau_a: ArrayLike, dXddot_dX: ArrayLike,
                             dXddot_dF: ArrayLike) -> tuple[Array, Array]:
        """The model's derivatives at fixed F_X turned into those at fixed tau_a.

        Parameters
        ----------
        X : array_like, shape (n_x,)
        tau_a : array_like, shape (n_q,)
        dXddot_dX, dXddot_dF : array_like, shape (n_x, n_x)
            The model's (F_X = J0^T tau_a held).

        Returns
        -------
        tuple of 2 ndarray
            dXddot/dX at fixed tau_a (n_x x n_x) and dXddot/dtau_a = M^-1 J0^T (n_x x n_q).

        Examples
        --------
        >>> import numpy as np
        >>> from prm_sync.codegen import description, pipeline, verify, verify_derivatives
        >>> from prm_sync import config
        >>> desc = description.from_config(config.load())      # the paper's 2RPU-2SPR
        >>> m = pipeline.build(desc, only=("forward_dynamics",))
        >>> pd = verify_derivatives.TaskDerivatives(m, verify.PinocchioReference(m))
        >>> dX, dtau = pd.task_at_fixed_forces(desc.home(), [1.0] * 4, np.zeros((3, 3)),
        ...                                    np.eye(3))
        >>> dtau.shape
        (3, 4)
        """
        x, t = np.asarray(X, float), np.asarray(tau_a, float)
        _, dF_dX = (np.asarray(o) for o in self._forces(x, t))
        M_inv = np.asarray(dXddot_dF)
        J0 = self._jacobian(x, len(t))
        return np.asarray(dXddot_dX) + M_inv @ dF_dX, M_inv @ J0.T

    def _jacobian(self, X: ArrayLike, n_q: int) -> Array:
        """J0 (n_q x n_x) from the force map's linearity in tau_a."""
        x = np.asarray(X, float)
        cols = [np.asarray(self._forces(x, e)[0]).ravel() for e in np.eye(n_q)]
        return np.array(cols)  # row i: J0^T e_i = J0[i, :]


def states(desc: Any, n: int, seed: int) -> tuple[Array, Array, Array]:
    """Random task states and actuator forces of a description's workspace.

    Parameters
    ----------
    desc : Description
    n, seed : int

    Returns
    -------
    tuple of 3 ndarray
        X (n x n_x, `prm_sync.codegen.closure.workspace_states`), Xdot (n x n_x, sd 0.3)
        and tau_a (n x n_q, sd 30).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.codegen import description, verify_derivatives
    >>> X, Xdot, tau_a = verify_derivatives.states(description.from_config(config.load()), 2, 0)
    >>> X.shape, tau_a.shape
    ((2, 3), (2, 4))
    """
    from .closure import workspace_states

    rng = np.random.default_rng(seed)
    X = np.array(list(workspace_states(desc, n, seed)), float)
    return X, rng.normal(scale=0.3, size=X.shape), rng.normal(scale=30.0, size=(n, desc.n_q))
