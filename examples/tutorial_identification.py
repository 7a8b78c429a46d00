"""Tutorial 3: identifying the base parameters from a log, simulated and then as a CSV file.

    .venv/bin/python examples/tutorial_identification.py [OUT_DIR]

The dynamics are linear in the parameters, F_X = Y_b(X, Xdot, Xdot, Xddot) beta, where beta are
the 18 identifiable (base) combinations of the 36 inertial parameters. Least squares over the
samples of a log gives beta, its standard errors and the condition numbers of the stacked
regressor; a small QP then gives the physically consistent standard parameters closest to it
(`prm_sync.identification`, `prm-sync identify LOG`).

What a log needs (`prm_sync.identification.load_log`): at a constant rate, t, the pose X (or
the limb lengths q) and the actuator forces tau_a (or the task forces F_X); optionally the
velocities. The simulator's own log also has the plant's exact acceleration and force, so its
regression holds to rounding; a robot's log is filtered (a zero-phase low-pass on the pose and
the forces alike), differentiated and decimated (`prepare`).
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Model, simulate
from prm_sync import identification as idn

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-id-"))
out.mkdir(parents=True, exist_ok=True)
model = Model()
beta = model.base_parameters()          # the configured ("true") values, to compare with
EXCITATION = Path(__file__).resolve().parent / "excitation.toml"

# -- 1. a simulated log: exact ----------------------------------------------------------------
# A trajectory designed to excite every base parameter (prm-sync excitation); the paper's
# default trajectory excites the inertias weakly (see the warning `identify` gives for it).
r = simulate(model, variant="high_frequency", trajectory=EXCITATION, noise=5.0, duration=2.0,
             log_every=1)
sim_log = out / "simulated.npz"
r.save(sim_log)
est = idn.identify_log(model, sim_log)
print(f"simulated log: {est.method}, {est.n_samples} samples, condition number (unit columns) "
      f"{est.cond_scaled:.3g}, largest relative error {np.max(np.abs(est.beta / beta - 1)):.1e}")
assert est.method == "exact" and np.allclose(est.beta, beta, rtol=1e-6)

# -- 2. the log as a robot writes it: one CSV row per control period ---------------------------
# Columns t, X_0..X_2 (z, alpha, beta; encoders, 1e-6 of noise) and tau_a_0..tau_a_3 (the
# commanded forces, held over each 0.1 ms period, measured with 0.2 N of noise). No velocity,
# no acceleration: they are derived after the low-pass filter.
def robot_csv(result, path, seed):
    rng = np.random.default_rng(seed)
    X = result.X + rng.normal(0.0, 1e-6, result.X.shape)
    tau = result.tau_a + rng.normal(0.0, 0.2, result.tau_a.shape)
    columns = ["t"] + [f"X_{i}" for i in range(3)] + [f"tau_a_{i}" for i in range(4)]
    np.savetxt(path, np.column_stack([result.t, X, tau]), delimiter=",",
               header=",".join(columns), comments="", fmt="%.17g")
    return columns


quiet = simulate(model, variant="high_frequency", trajectory=EXCITATION, noise=0.0,
                 duration=2.0, log_every=1)
robot_log = out / "robot_log.csv"
columns = robot_csv(quiet, robot_log, seed=1)
print(f"wrote {robot_log} ({quiet.t.size} rows, columns {', '.join(columns)})")

est = idn.identify_log(model, robot_log)
print(est.table(beta))       # 2 s of a noisy log: several combinations are poorly determined
#                              (a longer log, or less force noise, narrows them)
z = (est.beta - beta) / est.std_error      # standardised errors: mostly within +-3
print(f"{np.mean(np.abs(z) < 3):.0%} of the estimates within 3 standard errors of the "
      f"configured values")
assert est.method == "filtered" and np.mean(np.abs(z) < 3) > 0.8
assert est.consistent is not None and est.consistent.converged

# Check the estimate on a second log (another run, other noise), and save it: simulate
# --theta-hat0 / --plant read the file.
other = out / "robot_log_2.csv"
robot_csv(simulate(model, variant="smc", trajectory=EXCITATION, noise=0.0, duration=2.0,
                   log_every=1), other, seed=2)
v = idn.validate(model, est, other)
print(v.text())
assert np.all(v.rms_ls < 0.2 * v.measured_rms)
idn.save_parameters(est, out / "theta.npz")
plant = Model(theta=idn.load_parameters(model, out / "theta.npz"))   # the identified plant

# -- 3. the same from the command line, as JSON -----------------------------------------------
res = subprocess.run([sys.executable, "-m", "prm_sync", "identify", str(robot_log),
                      "--validate", str(other), "--json"],
                     capture_output=True, text=True, check=True)
report = json.loads(res.stdout)
print(f"prm-sync identify --json: method {report['method']}, {report['n_samples']} samples, "
      f"validation RMS error {np.round(report['validation'][0]['rms_ls'], 3)} (N, N m, N m)")
assert report["method"] == "filtered"
# An unmeasured force acting on the robot (simulate(noise=...), friction) is different from
# measurement noise: it also moves the measured motion, which is a regressor here; model it
# (e.g. add friction terms) or keep it small during the experiment.
