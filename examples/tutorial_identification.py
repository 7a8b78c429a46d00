"""Tutorial 3: identifying the base parameters from a log, simulated and then as a CSV file.

    .venv/bin/python examples/tutorial_identification.py [OUT_DIR]

The dynamics are linear in the parameters, F_X = Y_b(X, Xdot, Xdot, Xddot) beta, where beta are
the 18 identifiable (base) combinations of the 36 inertial parameters. Least squares over the
samples of a log gives beta, its standard errors and the condition number of the stacked
regressor (`prm_sync.identification`, `prm-sync identify LOG`). What a log needs: X and Xdot,
the forces (F_X, or the actuator forces tau_a, then F_X = J0(X)^T tau_a) and Xddot (if it is
missing, central differences of Xdot over t are used).
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Model, simulate
from prm_sync.identification import identify, identify_log

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-id-"))
out.mkdir(parents=True, exist_ok=True)
model = Model()
beta = model.base_parameters()          # the configured ("true") values, to compare with
EXCITATION = Path(__file__).resolve().parent / "excitation.toml"

# -- 1. a simulated log, with the exact accelerations ----------------------------------------
# A trajectory designed to excite every base parameter (prm-sync excitation); the paper's
# default trajectory does not excite the inertias (condition number 2e6 against 1e4).
r = simulate(model, variant="high_frequency", trajectory=EXCITATION, noise=0.0, duration=2.0,
             log_every=1)
F_X = np.einsum("nij,ni->nj", model.jacobian(r.X), r.tau_a)   # J0(X)^T tau_a, sample by sample
Xddot = model.forward_dynamics(r.X, r.Xdot, F_X)              # what an ideal sensor measures
est = identify(model, r.X, r.Xdot, Xddot, F_X)
print(f"exact data: {est.n_samples} samples, condition number {est.cond:.3g}, largest "
      f"relative error {np.max(np.abs(est.beta / beta - 1)):.1e}")
assert np.allclose(est.beta, beta, rtol=1e-8)

# -- 2. the log as a robot writes it: one CSV row per control period --------------------------
# Columns: t, X_0..X_2 (z, alpha, beta), Xdot_0..Xdot_2, tau_a_0..tau_a_3. X and Xdot are
# measured at the start of each 0.1-ms period and tau_a is the force held during it, measured
# with 0.2 N of noise (a force sensor, or motor currents).
rng = np.random.default_rng(1)
tau_measured = r.tau_a + rng.normal(0.0, 0.2, r.tau_a.shape)
columns = (["t"] + [f"X_{i}" for i in range(3)] + [f"Xdot_{i}" for i in range(3)]
           + [f"tau_a_{i}" for i in range(4)])
rows = np.column_stack([r.t, r.X, r.Xdot, tau_measured])
robot_log = out / "robot_log.csv"
np.savetxt(robot_log, rows, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
print(f"wrote {robot_log} ({rows.shape[0]} rows, columns {', '.join(columns)})")

# prm-sync identify reads it as it is (Xddot by central differences, F_X = J0^T tau_a):
res = subprocess.run([sys.executable, "-m", "prm_sync", "identify", str(robot_log)],
                     capture_output=True, text=True, check=True)
print("prm-sync identify robot_log.csv:")
print("\n".join(line for line in res.stdout.splitlines()
                if line.startswith(("base parameter", "m_platform", "samples", "note"))))

# The forces are held over each period (zero-order hold), so the acceleration that goes with
# tau_a[k] is the mean over its period, (Xdot[k+1] - Xdot[k]) / dt, at the period's midpoint
# state. Central differences mix two periods' forces and bias the inertias: add the better
# Xddot and F_X to the log yourself, and identify reads them instead.
log = np.genfromtxt(robot_log, delimiter=",", names=True)
t = log["t"]
X = np.column_stack([log[f"X_{i}"] for i in range(3)])
Xdot = np.column_stack([log[f"Xdot_{i}"] for i in range(3)])
tau = np.column_stack([log[f"tau_a_{i}"] for i in range(4)])
X_mid, V_mid = (X[1:] + X[:-1]) / 2, (Xdot[1:] + Xdot[:-1]) / 2
A_mid = np.diff(Xdot, axis=0) / np.diff(t)[:, None]
F_mid = np.einsum("nij,ni->nj", model.jacobian(X_mid), tau[:-1])
prepared = out / "robot_log_prepared.csv"
names = ([f"X_{i}" for i in range(3)] + [f"Xdot_{i}" for i in range(3)]
         + [f"Xddot_{i}" for i in range(3)] + [f"F_X_{i}" for i in range(3)])
np.savetxt(prepared, np.column_stack([X_mid, V_mid, A_mid, F_mid]), delimiter=",",
           header=",".join(names), comments="", fmt="%.17g")

est = identify_log(model, prepared)
print(est.table(beta))
z = (est.beta - beta) / est.std_error      # standardised errors: mostly within +-3
print(f"{np.mean(np.abs(z) < 3):.0%} of the estimates within 3 standard errors of the "
      f"configured values; residual RMS {est.residual_rms.round(2)} (N, N m, N m)")
assert np.mean(np.abs(z) < 3) > 0.8
# An unmeasured force acting on the robot (simulate(noise=...), friction) is different: it
# also moves the measured accelerations, which are regressors here, and so biases the
# estimates; model it (e.g. add friction terms) or keep it small during the experiment.
