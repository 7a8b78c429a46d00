"""Tutorial 6: your own robot's geometry, with `prm-sync generate`.

    .venv/bin/python examples/tutorial_own_geometry.py [OUT_DIR]

The geometry (joint circle radii r_a, r_b, the centre-of-mass distances e1, e2 and gravity)
is compiled into the C code; masses, inertias, limits, gains and the scenario are read at
run time. So for your robot's dimensions: copy robotconfig/robot.toml (every key is
commented, SI units), edit it, and generate and compile its C once. Model(your_file) then
finds the compiled model by the geometry's hash. Needs the `codegen` extra (casadi) and a C
compiler; compiling the kernels takes 10-20 s.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import Model, config, simulate

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-robot-"))
out.mkdir(parents=True, exist_ok=True)

# 1. Your configuration: here the paper's robot with a 10 % larger platform and base, and a
#    heavier platform (inertial parameters need no generation; the geometry does).
text = Path(config.DEFAULT_CONFIG).read_text()
for old, new in (("r_a = 0.2 ", "r_a = 0.22 "), ("r_b = 0.339 ", "r_b = 0.373 "),
                 ("mass = 12.75", "mass = 15.0")):
    assert old in text, old
    text = text.replace(old, new)
my_robot = out / "my_robot.toml"
my_robot.write_text(text)
cfg = config.load(my_robot)          # validated: a bad value names the file, key and value
print(f"{my_robot}: r_a = {cfg.geometry.r_a} m, r_b = {cfg.geometry.r_b} m, platform "
      f"{cfg.platform.mass} kg, geometry hash {cfg.geometry_hash()}")

# 2. Generate its C and compile it (the same as the command line below). With --out, the
#    model goes into that folder and the model cache points at it; without, into the cache
#    ($PRM_SYNC_CACHE, else ~/.cache/prm-sync).
model_dir = out / "my_model"
cmd = [sys.executable, "-m", "prm_sync", "generate", "--config", str(my_robot),
       "--out", str(model_dir)]
print("$ prm-sync generate --config my_robot.toml --out my_model")
res = subprocess.run(cmd, capture_output=True, text=True, check=True)
print("\n".join(res.stdout.splitlines()[-3:]))

# 3. Use it: Model finds the compiled model of this geometry (or pass library=model_dir).
mine, paper = Model(my_robot), Model()
print(mine)
X = np.array([0.75, 0.0, 0.0])
q_mine, q_paper = mine.inverse_kinematics(X).q, paper.inverse_kinematics(X).q
print(f"limb lengths at the home pose: {q_mine.round(5)} m (the paper's robot: "
      f"{q_paper.round(5)} m)")
assert not np.allclose(q_mine, q_paper)
# The limb length with r_a and r_b at the home pose, by hand: sqrt(z^2 + (r_b - r_a)^2).
assert np.allclose(q_mine, np.hypot(0.75, cfg.geometry.r_b - cfg.geometry.r_a))

# Everything else works the same: dynamics, the controllers, simulate, identification, export.
r = simulate(mine, variant="high_frequency", duration=1.0)
print(f"simulate on your robot: {r.reason}; final e_z {r.e[-1, 0] * 1e3:.4f} mm")
assert r.ok
# The C for your firmware: prm-sync export DIR --config my_robot.toml
