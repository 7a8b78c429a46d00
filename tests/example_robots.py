"""The example robots of examples/robots/, generated and compiled once and shared by the tests.

`robot(name)` returns (configuration, Model, symbolic model) for "2rpu_2spr" (the built-in
model), "3rps", "6ups", their variants with real actuators, "3rps_geared" and
"6ups_screw", or the rotary "6rss". Compiled models are kept between test sessions under
build/test-models/, one directory per digest of everything the extension is built from (the
6-UPS's kernels take minutes to compile), and built by one pytest worker at a time.
"""

from __future__ import annotations

import fcntl
import hashlib
import shutil
from pathlib import Path

from prm_sync import Model, build_ffi, config, library
from prm_sync.codegen import description, generate, pipeline

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "examples" / "robots"
#: robot -> its scenario (None: the built-in robot.toml)
CONFIGS = {"2rpu_2spr": None, "3rps": ROBOTS / "3rps_config.toml",
           "6ups": ROBOTS / "6ups_config.toml",
           # real actuators, friction and full inertias (docs/robots.md section 1.1)
           "3rps_geared": ROBOTS / "3rps_geared_config.toml",
           "6ups_screw": ROBOTS / "6ups_screw_config.toml",
           # rotary actuators: q in rad, efforts in N m (its kernels compile in ~25 s)
           "6rss": ROBOTS / "6rss_config.toml",
           # the other rotary examples (issue 29): a Delta, a 6-RUS, a planar five-bar and
           # the redundantly actuated 4-RRR
           "delta": ROBOTS / "delta_config.toml", "6rus": ROBOTS / "6rus_config.toml",
           "fivebar": ROBOTS / "fivebar_config.toml", "4rrr": ROBOTS / "4rrr_config.toml"}
#: The robots whose compiled model the loop tests run (tests/test_robot_loops.py): the 6-UPS
#: with ball screws takes 82 s to compile, beyond the suite's budget on CI's 2 cores; its
#: model is checked against Pinocchio symbolically (tests/test_real_model.py), and the geared
#: 3-RPS runs the same emitted C paths (ten-parameter bodies, friction, armature) compiled.
LOOP_ROBOTS = tuple(name for name in CONFIGS if name != "6ups_screw")
_BUILT: dict[str, tuple] = {}


def robot(name: str) -> tuple:
    """(config, Model, symbolic model) of an example robot, generated and compiled once."""
    if name not in _BUILT:
        cfg = config.load(CONFIGS[name])
        if CONFIGS[name] is None:
            sym = pipeline.build(description.from_config(cfg), only=FNS)
            model = Model(cfg)
        else:
            built = generate.build(cfg)
            model = Model(cfg, library=compiled(cfg, name, built))
            sym = built[1]
        _BUILT[name] = (cfg, model, sym)
    return _BUILT[name]


#: Compiled example models, kept between test sessions (the 6-UPS's kernels take minutes to
#: compile): one directory per digest of everything the extension is built from.
MODEL_STORE = ROOT / "build" / "test-models"


def compiled(cfg, name: str, built: tuple) -> Path:
    """The directory of the robot's generated and compiled model: reused when the generated
    files, the hand-written C and the compiler flags are those it was built from."""
    files, _ = generate.render(cfg, built)
    h = hashlib.sha256()
    for key in sorted(files):
        h.update(files[key].encode())
    for src in sorted(build_ffi.C_DIR.glob("*.[ch]")):
        h.update(src.read_bytes())
    h.update(repr(build_ffi.CFLAGS).encode())
    h.update(f"baseline kernels only, {OPTIMIZATION}".encode())
    out = MODEL_STORE / f"{name}-{h.hexdigest()[:16]}"
    MODEL_STORE.mkdir(parents=True, exist_ok=True)
    # One builder at a time (pytest -n: another worker's test file may want the same robot).
    with open(MODEL_STORE / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not list(out.glob("_prm_*.so")):
            for stale in MODEL_STORE.glob(f"{name}-*"):  # built from other sources
                shutil.rmtree(stale, ignore_errors=True)
            out.mkdir(parents=True, exist_ok=True)
            for key, text in files.items():
                (out / key).write_text(text)
            # The baseline kernels only: the x86-64-v3 build (run-time dispatch) doubles the
            # compile and is tested on the built-in robot (tests/test_dispatch.py).
            library.compile_model(out, dispatch=False, optimization=OPTIMIZATION)
    return out


#: The example robots' test models are built at -O1: half the compile of -O2 (the 6-RUS: 24 s
#: against 48 s), and the same closed loops (the 6-RUS's three 0.2-s loops at -O1 equal the
#: -O2 build's bit for bit, measured 2026-12-25); the -O2 build is the built-in model's, tested
#: everywhere else (tests/test_c_build.py compiles generated/ at -O2 and -O0).
OPTIMIZATION = "-O1"

FNS = ("regressor", "actuator_forces", "jacobian", "forward_dynamics", "inverse_kinematics",
       "mass_matrix")

