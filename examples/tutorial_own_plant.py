"""Tutorial: the controller around a plant of your own (a numpy model, a simulator, hardware).

    .venv/bin/python examples/tutorial_own_plant.py [OUT_DIR]

`prm_sync.Scenario` gives everything `simulate` uses to build a run: the start X0, the initial
estimate theta_hat0, the desired motion at any time, the disturbance of every period and the
sensor noise (drawn by the C simulator's own generator). `prm_sync.drive` steps a plant of
yours at the control period with the controller, and returns the same `SimulationResult` as
`simulate`: the same series, stop reasons and status. A plant is a callable
``plant(X, Xdot, tau, tau_d, dt) -> (X_next, Xdot_next)``, or an object with that ``step``
method (and optionally ``reset(X0, Xdot0)``): it receives the actuator forces tau to hold over
the period (the joint disturbance included) and the task disturbance tau_d, acting as
F_X = J0(X)^T tau - tau_d.
"""

import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Controller, Model, ModelPlant, Scenario, Status, drive, simulate
from prm_sync.errors import RunStopped

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-plant-"))
out.mkdir(parents=True, exist_ok=True)
model = Model()

# -- 1. the scenario: what a run is made of -------------------------------------------------
sc = Scenario(model, variant="high_frequency", duration=0.3, noise=10.0, seed=2)
print(sc)
print("X0 =", sc.X0, " theta_hat0[:4] =", sc.theta_hat0[:4])
X_d, Xdot_d, Xddot_d = sc.desired(0.1)            # one time: arrays of shape (3,)
print("X_d(0.1 s) =", X_d.round(5), "; at every period:", sc.desired(sc.t).X_d.shape)
tau_d = sc.disturbance()                            # (n_steps, 3): tau_d of every period
print("disturbance of the first period:", tau_d[0].round(3), "N, N m, N m")

# -- 2. the model's own plant: the driver is simulate, bit for bit --------------------------
mine = sc.drive(ModelPlant(model))
ref = simulate(model, variant="high_frequency", duration=0.3, noise=10.0, seed=2)
assert all(np.array_equal(mine.series[k], ref.series[k]) for k in ref.series)
print("drive(ModelPlant) == simulate:", mine.reason)


# -- 3. a plant written in numpy, independent of the compiled model -------------------------
class PointMassPlatform:
    """The platform as three decoupled point masses/inertias, 25 % heavier than the model
    believes, with viscous friction, integrated with 4 semi-implicit Euler sub-steps."""

    def __init__(self) -> None:
        self.M = np.array([21.4, 11.3, 0.243])       # kg, kg m^2, kg m^2
        self.g = np.array([9.81, 0.0, 0.0])          # gravity on z
        self.c = np.array([5.0, 1.0, 0.05])          # viscous friction
        self.resets = 0

    def reset(self, X0, Xdot0) -> None:              # called once, before the first period
        self.resets += 1

    def step(self, X, Xdot, tau, tau_d, dt):
        h = dt / 4
        for _ in range(4):
            F_X = model.jacobian(X).T @ tau - tau_d  # the actuators' geometry: the robot's
            Xddot = (F_X - self.c * Xdot) / self.M - self.g
            Xdot = Xdot + h * Xddot
            X = X + h * Xdot
        return X, Xdot


plant = PointMassPlatform()
other = sc.drive(plant)
late = other.t >= 0.2
rms = np.sqrt(np.mean(other.e[late] ** 2, axis=0))
print(f"numpy plant: {other.reason}; RMS e over the last 0.1 s: z {rms[0] * 1e3:.3f} mm, "
      f"alpha {rms[1] * 1e3:.3f} mrad, beta {rms[2] * 1e3:.3f} mrad")
assert other.ok and plant.resets == 1
assert np.all(rms < np.abs(other.e[0]))            # it tracks: the start's error shrank
print("estimated platform mass:", round(float(other.theta_hat[-1, 0]), 3), "kg")
other.save(out / "numpy_plant.npz")                 # a SimulationResult, as any other

# A plain function works too (here the model's own plant, through its public step).
fn = drive(lambda X, Xdot, tau, tau_d, dt: ModelPlant(model).step(X, Xdot, tau, tau_d, dt),
           model, duration=0.02)
assert fn.ok and len(fn.t) == 20

# -- 4. replaying a disturbance -------------------------------------------------------------
# The draws of the scenario replayed give the same run; a sequence of your own (here a
# 20 N push on z from t = 0.1 s) runs through simulate, simulate_many and drive alike.
again = simulate(model, variant="high_frequency", duration=0.3, noise=10.0, seed=2,
                 disturbance=tau_d)
assert np.array_equal(again.e, ref.e)
push = np.zeros_like(tau_d)
push[sc.t >= 0.1, 0] = -20.0                        # F_X = J0^T tau_a - tau_d: +20 N on z
pushed = simulate(model, variant="high_frequency", duration=0.3, disturbance=push)
pushed_numpy = drive(PointMassPlatform(), model, variant="high_frequency", duration=0.3,
                     disturbance=push)
quiet = simulate(model, variant="high_frequency", duration=0.3, noise=0.0)
after = pushed.t >= 0.1
change = np.abs(pushed.e[after, 0] - quiet.e[after, 0]).max()
print(f"a 20 N push from t = 0.1 s changes e_z by at most {change * 1e6:.3f} um (the model); "
      f"the numpy plant tracks it to {np.abs(pushed_numpy.e[after, 0]).max() * 1e3:.3f} mm")
assert not np.array_equal(pushed.e[after], quiet.e[after])

# -- 5. stops: results, not exceptions ------------------------------------------------------
# The driver stops a run as simulate does (here the forces exceed a low force_max) ...
low = drive(PointMassPlatform(), model, duration=0.05, force_max=1000.0)
print("force_max 1000 N:", low.status_name, f"at period {low.stop_step}:", low.detail)
assert low.status == Status.ERR_SATURATED
# ... and Controller.step, in a loop of your own, raises RunStopped with the same status.
ctrl = Controller(model)
zero = np.zeros(3)
try:
    ctrl.step([0.75, 1.5, 0.0], zero, sc.X0, zero, zero)   # |alpha| beyond alpha_max
except RunStopped as exc:
    print("Controller.step:", Status(exc.status).name)
    assert exc.status == Status.ERR_SINGULAR_ALPHA

# MuJoCo (or hardware) fits the same protocol: reset() sets the state (qpos, qvel from X0,
# Xdot0), step() applies tau for dt (data.ctrl = tau; mujoco.mj_step n times) and returns the
# state read back in the task coordinates.
