"""Tutorial 5: the exported C in a firmware loop.

    .venv/bin/python examples/tutorial_firmware.py [OUT_DIR]

`prm-sync export DIR` writes the model's complete C into one folder: the emitted kernels and
batch loops, prm_config.h, and the hand-written checked API, controllers and simulator. It
needs a C99 compiler and libm only: no allocation, no global state, every function returns a
status. A firmware loop uses it like this (examples/control_loop.c is the whole program):

    prm_model model = prm_model_default();              /* once: parameters and limits */
    prm_controller_params params = {...};               /* gains, rho, Gamma, dt, variant */
    prm_controller_init(&params, theta_hat0, &state);   /* once: the controller's state */
    every period (10 kHz):
        read X, Xdot from the sensors
        prm_trajectory_eval(&traj, t, X_d, Xdot_d, Xddot_d);
        status = prm_controller_step(&model, &params, &state, X, Xdot,
                                     X_d, Xdot_d, Xddot_d, tau, NULL);
        if (status != PRM_OK) stop the actuators          /* the state is unchanged */
        write tau to the actuators

The folder also holds prm_params.h (the configuration's gains and scenario as initializers),
CMakeLists.txt and prm.mk (a static library), EMBEDDING.md (the guide) and main.c (a minimal
program); `--prefix NAME` renames every symbol prm_* to NAME_* so two robots link into one
program.

This script exports the C, compiles examples/control_loop.c against the exported folder
alone (in double and in single precision, with strict warnings), runs it, and checks it
against prm_sync.simulate. Needs gcc (or CC=...).
"""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import prm_sync.generated
from prm_sync import Model, simulate
from prm_sync.export import LIBRARY_SOURCES, export

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="prm-fw-"))
out.mkdir(parents=True, exist_ok=True)
cc = os.environ.get("CC", "gcc")
if shutil.which(cc) is None:
    sys.exit(f"this tutorial compiles C: {cc} is not installed (set CC=...)")

# 1. Export: the same as `prm-sync export DIR` (the built-in model's C; `--config my.toml`
#    generates your robot's).
c_dir = out / "prm_c"
files = export(c_dir, Path(prm_sync.generated.__file__).parent)
print(f"exported {len(files)} files into {c_dir}: {', '.join(f.name for f in files)}")

# 2. Compile the firmware loop against that folder only: the library's sources (LIBRARY_SOURCES;
#    the kit's own main.c is a minimal program of its own, left out here), plus your program.
#    The kit's CMakeLists.txt and prm.mk build the same library.
loop = Path(__file__).resolve().parent / "control_loop.c"
sources = [str(c_dir / name) for name in LIBRARY_SOURCES]
flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O0"]  # -O2 in production
programs = {}
for name, extra in (("double", []), ("float", ["-DPRM_SINGLE"])):
    programs[name] = out / f"control_loop_{name}"
    cmd = [cc, *flags, *extra, f"-I{c_dir}", "-o", str(programs[name]), str(loop), *sources,
           "-lm"]
    subprocess.run(cmd, check=True)
    print("compiled:", " ".join([cc, *flags, *extra, "-I prm_c", "control_loop.c",
                                 *(f"prm_c/{name}" for name in LIBRARY_SOURCES), "-lm"]))


# 3. Run it: 1 s at 10 kHz; it prints t, e (3) and tau (4) every 1000 periods.
def run(program: Path) -> np.ndarray:
    text = subprocess.run([str(program)], check=True, capture_output=True, text=True).stdout
    rows = [[float(v) for v in line.split()[1:2] + line.split()[3:6] + line.split()[7:11]]
            for line in text.splitlines()]
    return np.array(rows)


double, single = run(programs["double"]), run(programs["float"])
print(f"firmware loop: e_z from {double[0, 1] * 1e3:.3f} mm to {double[-1, 1] * 1e3:.4f} mm "
      f"in {double[-1, 0]:.4f} s; forces at the end {double[-1, 4:].round(2)} N")

# 4. The same controller and plant in prm_sync.simulate (no disturbance): the same numbers.
r = simulate(Model(), variant="high_frequency", noise=0.0, duration=1.0, log_every=1000)
n = r.t.size
print(f"double build vs simulate(): largest difference of e "
      f"{np.max(np.abs(double[:n, 1:4] - r.e)):.1e} (m, rad)")
assert np.allclose(double[:n, 1:4], r.e, rtol=0, atol=1e-12)
print(f"float build vs double build: largest difference of e "
      f"{np.max(np.abs(single[:, 1:4] - double[:, 1:4])):.1e}")
assert np.allclose(single[:, 1:4], double[:, 1:4], rtol=0, atol=2e-6)
