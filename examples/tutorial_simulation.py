"""Tutorial 2: a closed-loop simulation with figures, and the controller in your own loop.

    .venv/bin/python examples/tutorial_simulation.py [OUT_DIR]

Part 1 runs the paper's scenario with `simulate` (one C call per run: the controller every
0.1 ms, an RK4 plant, a seeded disturbance) for the three controllers and draws figures.
Part 2 steps the same controller from Python, as you would on a robot: once per control
period, measure X and Xdot, call `Controller.step`, apply the returned actuator forces.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Controller, Model, SimulationResult, figures, simulate

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-sim-"))
out.mkdir(parents=True, exist_ok=True)
model = Model()

# -- part 1: simulate() ---------------------------------------------------------------------
# The paper's scenario is 8 s (robotconfig/robot.toml); 2 s is enough to see it converge.
runs = {v: simulate(model, variant=v, duration=2.0) for v in ("smc", "high_gain",
                                                              "high_frequency")}
for r in runs.values():
    last = r.t >= r.t[-1] - 1.0                     # the last second
    rms = np.sqrt(np.mean(r.e[last] ** 2, axis=0))  # r.e: tracking error X_d - X, (n, 3)
    force = np.sqrt(np.mean(r.force_error[last] ** 2))
    print(f"{r.label:18s} {r.reason}: RMS e_z {rms[0] * 1e3:.4f} mm, e_alpha "
          f"{rms[1] * 1e3:.4f} mrad, force error {force:.2f} N")
    assert r.ok and abs(r.e[-1, 0]) < abs(r.e[0, 0])
print(runs["high_frequency"])     # a one-line summary; r.series holds every logged series

# A run that leaves its limits stops early and says why (it is not an exception).
wild = simulate(model, variant="smc", noise=5000.0, duration=0.5)
print("with noise 5000:", wild.ok, wild.status_name, f"at t = {wild.stop_time:.4f} s")

# Under several disturbance amplitudes (the paper's Fig. 15).
noise_runs = {a: simulate(model, variant="high_frequency", noise=a, duration=2.0)
              for a in (5.0, 10.0, 40.0)}

# Figures are matplotlib Figures (no pyplot): show them in a notebook, or save them.
fig = figures.tracking_errors(runs)
fig.savefig(out / "tracking_errors.png", dpi=80)
figures.noise_tracking(noise_runs).savefig(out / "noise_tracking.png", dpi=80)
print(f"wrote {out / 'tracking_errors.png'} and {out / 'noise_tracking.png'}")
# figures.save_all(runs, noise_runs, out, formats=("png", "pdf")) writes all of Figs. 9-18.

# Results save to .npz and load without the compiled library.
runs["smc"].save(out / "smc.npz")
again = SimulationResult.load(out / "smc.npz")
assert np.array_equal(again.e, runs["smc"].e)

# -- part 2: the controller, one control period at a time -----------------------------------
# The plant here is the model itself, integrated by RK4 over each period with the forces held
# (what simulate() does in C); on a robot, X and Xdot come from the sensors instead.
dt = model.config.simulation.period                 # 1e-4 s: 10 kHz
trajectory = model.config.trajectory                # X_d(t) = offset + amplitude sin(omega t)
controller = Controller(model, "high_frequency")    # theta_hat(0) = 0.7 theta, as simulate()


def xddot(X, Xdot, tau):
    """The robot: F_X = J0(X)^T tau_a, Xddot = M^-1 (F_X - C Xdot - N)."""
    return model.forward_dynamics(X, Xdot, model.jacobian(X).T @ tau)


X_d0 = np.asarray(trajectory.offset)
X = X_d0 + np.asarray(model.config.simulation.initial_offset)   # start 5 mm, 20 mrad off
Xdot = np.zeros(3)
n = 2000                                            # 0.2 s
errors = np.empty((n, 3))
for k in range(n):
    X_d, Xdot_d, Xddot_d = (a[0] for a in trajectory.evaluate(k * dt))
    tau = controller.step(X, Xdot, X_d, Xdot_d, Xddot_d)         # <- every control tick
    errors[k] = list(controller.signals.e)                      # e = X_d - X of this step
    k1x, k1v = Xdot, xddot(X, Xdot, tau)                        # RK4 over the period
    k2x, k2v = Xdot + dt / 2 * k1v, xddot(X + dt / 2 * k1x, Xdot + dt / 2 * k1v, tau)
    k3x, k3v = Xdot + dt / 2 * k2v, xddot(X + dt / 2 * k2x, Xdot + dt / 2 * k2v, tau)
    k4x, k4v = Xdot + dt * k3v, xddot(X + dt * k3x, Xdot + dt * k3v, tau)
    X = X + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
    Xdot = Xdot + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)

# The same loop in C, without disturbance: the two agree to rounding.
reference = simulate(model, variant="high_frequency", noise=0.0, duration=n * dt, log_every=1)
print(f"Python loop vs simulate(): largest difference of e "
      f"{np.max(np.abs(errors - reference.e)):.1e}")
assert np.allclose(errors, reference.e, rtol=0, atol=1e-9)
print("estimated platform mass after 0.2 s:", round(float(controller.theta_hat[0]), 4), "kg")
