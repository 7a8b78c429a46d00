"""Tutorial 7: modelling your own robot from a description.

    .venv/bin/python examples/tutorial_own_robot.py [OUT_DIR]

Tutorial 6 changed the dimensions of the paper's 2RPU-2SPR. For another mechanism, write a
robot description: a TOML file with the task coordinates, the platform pose p(X), R(X) as
expressions, and the limbs from the joint library (docs/robots.md explains every key). Here
we copy the 3-RPS of examples/robots/3rps.toml, give it other dimensions and masses, generate
and compile its C, check its forward dynamics against Pinocchio (when `pin` is installed) and
run it in closed loop. Needs the `codegen` extra (casadi) and a C compiler; generating and
compiling the 3-RPS takes a few seconds (6 s here).
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Model, config, figures, simulate

ROBOTS = Path(__file__).resolve().parent / "robots"
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-robot-"))
out.mkdir(parents=True, exist_ok=True)

# 1. The description: the 3-RPS with a wider base (radius 0.3 -> 0.35 m), a smaller platform
#    (0.15 -> 0.12 m) and a heavier platform (6 -> 8 kg). The platform radius appears twice:
#    in the limbs' platform points and in the pose's closed-form parasitic motion (r_a); the
#    generator checks that the limbs close for the pose, so a mismatch is refused.
text = (ROBOTS / "3rps.toml").read_text()
for old, new in (('name = "3-RPS"', 'name = "my 3-RPS"'), ('r_a = "0.15"', 'r_a = "0.12"'),
                 ("radius = 0.15,", "radius = 0.12,"), ("radius = 0.3,", "radius = 0.35,"),
                 ("mass = 6.0", "mass = 8.0"), ("inertia = [0.04, 0.04, 0.07]",
                                                "inertia = [0.05, 0.05, 0.09]")):
    assert old in text, old
    text = text.replace(old, new)
my_robot = out / "my_3rps.toml"
my_robot.write_text(text)

# Forgetting one of the two places is caught before any C is written: the command says which
# limb and field, and at which pose the loop does not close (exit status 2, no traceback).
half_done = out / "half_done.toml"
half_done.write_text(text.replace('r_a = "0.12"', 'r_a = "0.15"'))
res = subprocess.run([sys.executable, "-m", "prm_sync", "generate", "--description",
                      str(half_done), "--out", str(out / "half_done"), "--no-build"],
                     capture_output=True, text=True)
print(f"$ prm-sync generate --description half_done.toml\n{res.stderr.strip()}")
assert res.returncode == 2 and "cannot close the loop" in res.stderr

#    The scenario (gains, trajectory, simulation) is a robot.toml naming the description; the
#    3-RPS's is a good start. Its gains, offsets and trajectory have one entry per coordinate.
scenario = (ROBOTS / "3rps_config.toml").read_text()
assert 'description = "3rps.toml"' in scenario
my_config = out / "my_3rps_config.toml"
my_config.write_text(scenario.replace('description = "3rps.toml"',
                                      'description = "my_3rps.toml"'))
cfg = config.load(my_config)     # validated: a bad value names the file, key and value
print(f"{my_config.name}: robot {my_robot.name}, {cfg.n_task} coordinates "
      f"{cfg.task_coordinates}, geometry hash {cfg.geometry_hash()}")

# 2. Generate and compile (the same as the command line below; without --out the model goes
#    into the model cache, $PRM_SYNC_CACHE or ~/.cache/prm-sync). `prm-sync generate
#    --description my_3rps.toml` makes the same model without a scenario.
model_dir = out / "my_model"
print("$ prm-sync generate --config my_3rps_config.toml --out my_model")
res = subprocess.run([sys.executable, "-m", "prm_sync", "generate", "--config", str(my_config),
                      "--out", str(model_dir)], capture_output=True, text=True)
assert res.returncode == 0, res.stderr
print("\n".join(res.stdout.splitlines()[-3:]))

# 3. Load it: Model finds the compiled model of this description (or pass library=model_dir).
#    Every size and name comes from the description, through the generated metadata.
model = Model(my_config)
print(model)
print(f"{model.n_x} coordinates {model.task_coordinates} in {model.coordinate_units}, "
      f"{model.n_q} actuators, {model.n_theta} inertial parameters of {len(model.body_names)} "
      f"bodies {model.body_names} ({model.n_base} identifiable combinations)")
lo, hi = model.workspace
print(f"workspace box: {lo} to {hi}")
assert (model.n_x, model.n_q, model.n_theta) == (3, 3, 4 * 7)
assert model.theta[0] == 8.0                      # the platform's mass, from the description

# A few kernel values at the home pose X = [z, alpha, beta] = [0.6, 0, 0].
home = np.array([0.6, 0.0, 0.0])
q, _ = model.inverse_kinematics(home)
M, N = model.mass_matrix(home), model.gravity(home)
print(f"home pose {home}: limb lengths {q.round(6)} m")
print("M =\n", M.round(5))
print(f"N = {N.round(4)} (N, N m, N m)")
# At home the platform is level above the centre: each limb spans z up and 0.35 - 0.12 m in.
assert np.allclose(q, np.hypot(0.6, 0.35 - 0.12), rtol=0, atol=1e-12)
assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
# The robot is symmetric at home: gravity lifts straight up, with no tilting torque, and the
# vertical force holds at least the platform's weight (the limbs add theirs in part).
assert abs(N[1]) < 1e-9 and abs(N[2]) < 1e-9 and N[0] > 8.0 * 9.81

# 4. Verify the compiled forward dynamics against Pinocchio's constrained dynamics: the same
#    description as a kinematic tree with loop-closure constraints (codegen/verify.py). The
#    task state maps to the tree's joints; our Xddot maps to joint accelerations, which must
#    equal Pinocchio's for the same actuator forces.
try:
    import pinocchio  # noqa: F401
except ImportError:
    print("pin (Pinocchio) is not installed: skipping the check against it")
else:
    from prm_sync.codegen import description, pipeline, verify

    ref = verify.PinocchioReference(pipeline.build(description.for_config(cfg), only=()))
    rng = np.random.default_rng(1)
    worst = 0.0
    for X in pipeline.workspace_states(ref.desc, 10, 2):          # poses inside the ranges
        Xdot, tau_a = rng.normal(scale=0.3, size=3), rng.normal(scale=30.0, size=3)
        Xddot = model.forward_dynamics(X, Xdot, model.jacobian(X).T @ tau_a)    # compiled C
        qc, v, a_ours = ref.tree_state(X, Xdot, Xddot)
        a_pin = ref.pin_dynamics(qc, v, tau_a)          # pinocchio.constraintDynamics
        worst = max(worst, np.max(np.abs(a_pin - a_ours)) / np.max(np.abs(a_pin)))
    print(f"forward dynamics against Pinocchio, 10 states: worst relative error {worst:.1e}")
    assert worst < 1e-10

# 5. A closed loop: AS-SMC on the scenario's trajectory for 2 s, then a figure.
r = simulate(model, variant="smc", duration=2.0)
last = r.t >= r.t[-1] - 0.5
rms = np.sqrt(np.mean(r.e[last] ** 2, axis=0))
print(f"{r.label}: {r.reason}; RMS error over the last 0.5 s: z {rms[0] * 1e3:.4f} mm, "
      f"alpha {rms[1] * 1e3:.4f} mrad, beta {rms[2] * 1e3:.4f} mrad")
assert r.ok and r.stop_step == round(2.0 / r.period)      # every period ran
assert np.all(rms < np.abs(cfg.simulation.initial_offset))   # it converged from the offset
figures.tracking_errors({"smc": r}).savefig(out / "my_3rps_tracking.png", dpi=80)
print(f"wrote {out / 'my_3rps_tracking.png'}")
# Everything else works the same: prm-sync demo / simulate / export --config my_3rps_config.toml
