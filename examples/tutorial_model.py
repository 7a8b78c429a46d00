"""Tutorial 1: the model and its dynamics from Python.

    .venv/bin/python examples/tutorial_model.py

The pose of the 2RPU-2SPR manipulator is X = [z, alpha, beta] (m, rad, rad); the four limb
lengths are q (m); task forces are F_X = [f_z, n_alpha, n_beta] (N, N m, N m) and actuator
forces tau_a (N). The dynamics are F_X = M(X) Xddot + C(X, Xdot) Xdot + N(X), linear in the
36 inertial parameters theta: F_X = Y(X, Xdot, Xdot, Xddot) theta (docs/model.md).
"""

import numpy as np

from prm_sync import Model, ModelError

# The paper's robot (robotconfig/robot.toml); Model("my_robot.toml") for yours.
model = Model()
print(model)
print(f"{model.n_x} task coordinates, {model.n_q} actuators, {model.n_theta} inertial "
      f"parameters ({model.n_base} identifiable combinations)")

# -- kinematics: one pose ---------------------------------------------------------------------
X = np.array([0.75, 0.1, -0.05])       # z = 0.75 m, alpha = 0.1 rad, beta = -0.05 rad
Xdot = np.array([0.01, 0.2, -0.1])     # m/s, rad/s, rad/s

q, s = model.inverse_kinematics(X)     # limb lengths (m), unit limb vectors (4, 3)
print("limb lengths q (m):", q.round(5))
J0 = model.jacobian(X)                 # qdot = J0 Xdot, shape (4, 3)
print("limb velocities qdot (m/s):", (J0 @ Xdot).round(5))

# Forward kinematics: the pose with these limb lengths, from a starting guess.
fk = model.forward_kinematics(q, [0.7, 0.0, 0.0], return_info=True)
print(f"forward kinematics: X = {fk.X.round(9)} after {fk.iterations} iterations, "
      f"residual {fk.residual:.1e} m")
assert np.allclose(fk.X, X, atol=1e-12)

# -- dynamics -------------------------------------------------------------------------------
M = model.mass_matrix(X)               # (3, 3), symmetric positive definite
C = model.coriolis(X, Xdot)            # (3, 3)
N = model.gravity(X)                   # (3,), gravity (no external wrench)
print("M =\n", M.round(4))
print("eigenvalues of M:", np.linalg.eigvalsh(M).round(4))
assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)

# The regressor: Y theta = M Xddot + C Xdot + N for any Xddot.
Xddot = np.array([0.5, -1.0, 2.0])
Y = model.regressor(X, Xdot, Xdot, Xddot)                      # (3, 36)
F_X = M @ Xddot + C @ Xdot + N
assert np.allclose(Y @ model.theta, F_X)
# ... and the forward dynamics undo it.
assert np.allclose(model.forward_dynamics(X, Xdot, F_X), Xddot)

# Redundant actuation: 4 forces for 3 coordinates; the minimum-norm ones with J0^T tau = F_X.
tau, cond = model.actuator_forces(X, F_X, return_cond=True)
print(f"actuator forces (N): {tau.round(3)}, cond(J0^T J0) = {cond:.3g}")
assert np.allclose(J0.T @ tau, F_X)

# Only 18 combinations of the 36 parameters are identifiable: beta = P theta, Y_b beta = Y theta.
beta = model.base_parameters()
Yb = model.base_regressor(X, Xdot, Xdot, Xddot)
assert np.allclose(Yb @ beta, Y @ model.theta)
print("base parameter 7:", model.base_map.names[7], "=", round(float(beta[7]), 5))

# Another set of inertial parameters (e.g. an estimate) instead of the configured ones:
heavier = model.theta.copy()
heavier[0] += 5.0                                              # 5 kg of payload
print("M[0, 0] with 5 kg more on the platform:", model.mass_matrix(X, heavier)[0, 0].round(4))

# -- batches: a leading dimension n, looped in C ---------------------------------------------
rng = np.random.default_rng(0)
Xs = np.column_stack([rng.uniform(0.7, 0.8, 1000), rng.uniform(-0.2, 0.2, (1000, 2))])
Ms = model.mass_matrix(Xs)                                     # (1000, 3, 3)
qs = model.inverse_kinematics(Xs).q                            # (1000, 4)
print(f"batch: M of {Ms.shape[0]} poses, limb lengths from {qs.min():.3f} to {qs.max():.3f} m")

# -- errors: a ValueError that names the argument, the row and the value ----------------------
bad = Xs[:3].copy()
bad[2, 1] = 1.5                                                # |alpha| >= alpha_max = 1.4
try:
    model.inverse_kinematics(bad)
except ModelError as exc:
    print(f"ModelError ({exc.status_name}, row {exc.row}): {exc}")
