"""Benchmark: compiled kernels and closed loop vs. the CasADi Functions.

Run from the repository: `make bench`, i.e. `python benchmarks/bench.py [--quick]`. Not part
of the installed package (it imports casadi and prm_sync.codegen).

Prints Markdown tables of MEDIAN timings measured on this machine:

1. per kernel: the raw C kernel loop (benchmarks/bench_kernels.c, compiled here with gcc,
   timed with clock_gettime), the checked C batch API (`lib.prm_batch_<name>` through cffi),
   one Python `Model` call, a Python batch call (per state) and the same `casadi.Function`
   called from Python (numpy in); 1b. `Model.forward_dynamics` beside Pinocchio's constrained
   forward dynamics of the same robot (the kinematic tree with loop closures of
   prm_sync.codegen.verify, q, v and tau given; skipped without pin);
2. closed loop: `simulate()` (80,000 periods, RK4 plant) per variant, `prm_simulate` in the
   standalone program, the same loop written in Python around the casadi.Functions (the numpy
   reference of the tests, tests/reference/numpy_loop.py; short horizon, scaled linearly),
   `Controller.step` and `prm_controller_step` in C;
3. where the time of one simulated period goes (kernel calls, measured steps, code size);
4. the standalone program rebuilt with other compiler flags (what if);
and the targets, each marked PASS or MISS, and the goals of round two (issue 16);
5. every example robot (examples/robots/*_config.toml) side by side with the 2RPU-2SPR: op
   counts, single-state and batch Python calls, Controller.step, the closed loop of its
   scenario. A robot whose model is not in the model cache (or is older than the generator)
   is compiled first with `prm-sync generate --config FILE`; with --quick it is skipped
   instead (unless --compile-robots), and cached models are not checked for staleness.

`--quick` cuts rounds and sizes for a smoke test (~10-15 s); `--no-robots` leaves out 5.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import math
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import cffi
import numpy as np

import prm_sync
from prm_sync import _fastpath, config, library
from prm_sync.build_ffi import C_DIR, CFLAGS, DISPATCH_FLAGS, c_sources, dispatch_default
from prm_sync.errors import LibraryError
from prm_sync.library import builtin
from prm_sync.model import Model
from prm_sync.simulation import Controller, c_trajectory, simulate

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
GENERATED = ROOT / "generated"  # the emitted C of the built-in model
C_BENCH = HERE / "bench_kernels.c"
ROBOTS = ROOT / "examples" / "robots"  # the example robots' configurations, *_config.toml

# The numpy closed loop and the hand-written model of the tests (one copy of each reference,
# imported by path).
sys.path.insert(0, str(ROOT / "tests" / "reference"))
from handwritten_model import build_model  # noqa: E402
from numpy_loop import closed_loop  # noqa: E402

KERNELS = ("inverse_kinematics", "jacobian", "jacobian_dot_times_xdot", "mass_matrix",
           "coriolis", "gravity", "bias", "forward_dynamics", "regressor", "actuator_forces")


@dataclass(frozen=True)
class Batch:
    """A kernel's checked batch function (prm_batch_<name>), from the generator's metadata."""

    rows: tuple[tuple[str, int], ...]     # per-row inputs: (name, values per row)
    shared: tuple[str, ...]               # inputs shared by all rows (theta, wrench)
    outputs: tuple[tuple[str, int], ...]  # (name, values per row)

    @classmethod
    def of(cls, model: Model, name: str) -> Batch:
        sig = model.library.signature(name)

        def sizes(items) -> tuple[tuple[str, int], ...]:
            return tuple((a, math.prod(shape)) for a, shape in items)

        return cls(sizes(sig["rows"]), tuple(a for a, _ in sig["shared"]),
                   sizes(sig["outputs"]))


# Targets (what the README promises); checked and marked PASS/MISS below.
T_REGRESSOR_C_NS = 1000.0      # regressor in C under 1 us
T_SINGLE_US = 3.0              # one Python Model call under 3 us
T_BATCH_US = 1.5               # Python batch under 1.5 us per state
T_CASADI_RATIO = 20.0          # Python call >= 20x faster than the casadi.Function
T_SIM_S = 0.3                  # 8-s closed-loop run under 0.3 s
T_SIM_RATIO = 100.0            # >= 100x faster than the Python/CasADi loop
T_STEP_US = 2.0                # one controller step under 2 us
# Round two (issue 16), for the 2RPU-2SPR.
G_Y_OPS = 2400                 # regressor kernel operations
G_Y_NS = 400.0                 # regressor kernel in C
G_PLANT_OPS = 2400             # plant kernel operations
G_SIM_S = 0.2                  # 8-s closed loop with the default build
G_FD_US = 1.7                  # Model.forward_dynamics, one state from Python
G_STEP_US = 1.5                # Controller.step from Python
G_PIN_RATIO = 3.0              # Model.forward_dynamics vs Pinocchio, one state

# Compiler flags of the "what if" build of the standalone C program (Table 4).
ALT_FLAGS = ("-march=native", "-ffp-contract=fast")
# The extension's own flags (with its x86-64-v3 kernel builds where it has them).
EXT_FLAGS = (*CFLAGS, *(DISPATCH_FLAGS if dispatch_default() else ()))


@dataclass(frozen=True)
class Settings:
    rounds: int         # rounds per measurement (median taken)
    round_ns: int       # minimum duration of one round
    n_batch: int        # states per batch call
    sim_runs: int       # full 8-s runs per variant
    py_periods: int     # periods of the Python/CasADi loop
    py_rounds: int
    ctrl_rows: int      # distinct controller inputs cycled through


FULL = Settings(rounds=11, round_ns=20_000_000, n_batch=10_000, sim_runs=5, py_periods=500,
                py_rounds=3, ctrl_rows=1000)
QUICK = Settings(rounds=3, round_ns=2_000_000, n_batch=1_000, sim_runs=1, py_periods=100,
                 py_rounds=1, ctrl_rows=200)


# -- timing helpers -----------------------------------------------------------------------


def median_ns_many(tasks: dict[str, tuple[Callable[[], object], int]],
                   s: Settings) -> dict[str, float]:
    """{key: median over s.rounds of the ns per item} for tasks {key: (run, items per run)}.

    Each task is warmed up and calibrated (repetitions so that a round lasts at least
    s.round_ns); the rounds then go round-robin over the tasks, so a burst of other load
    spreads over all of them. Garbage collection is off while timing (as in timeit).
    """
    reps = {}
    for key, (run, _) in tasks.items():
        run()
        t0 = time.perf_counter_ns()
        run()
        reps[key] = max(1, -(-s.round_ns // max(time.perf_counter_ns() - t0, 1)))
    samples: dict[str, list[float]] = {key: [] for key in tasks}
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(s.rounds):
            for key, (run, per_run) in tasks.items():
                k = reps[key]
                t0 = time.perf_counter_ns()
                for _ in itertools.repeat(None, k):
                    run()
                samples[key].append((time.perf_counter_ns() - t0) / (k * per_run))
    finally:
        if enabled:
            gc.enable()
    return {key: statistics.median(v) for key, v in samples.items()}


def median_ns(run: Callable[[], object], per_run: int, s: Settings) -> float:
    """Median ns per item of one task (see median_ns_many)."""
    return median_ns_many({"task": (run, per_run)}, s)["task"]


def repeat_call(fn: Callable, args: tuple, k: int) -> Callable[[], None]:
    def run() -> None:
        for _ in itertools.repeat(None, k):
            fn(*args)
    return run


def median_wall(fn: Callable[[], object], runs: int) -> tuple[float, object]:
    """Median wall time (s) of runs calls of fn, and the last result."""
    times, out = [], None
    for _ in range(runs):
        t0 = time.perf_counter_ns()
        out = fn()
        times.append((time.perf_counter_ns() - t0) * 1e-9)
    return statistics.median(times), out


# -- machine ------------------------------------------------------------------------------


def machine_line() -> str:
    cpu, logical, cores = platform.processor() or platform.machine(), 0, set()
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = ""
    phys = "0"
    for line in text.splitlines():
        key, _, value = (part.strip() for part in line.partition(":"))
        if key == "model name":
            cpu = value
        elif key == "processor":
            logical += 1
        elif key == "physical id":
            phys = value
        elif key == "core id":
            cores.add((phys, value))
    logical = logical or os.cpu_count() or 0
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else logical
    try:
        gcc = subprocess.run(["gcc", "-dumpfullversion"], capture_output=True, text=True,
                             check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        gcc = "not found"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"Machine: {cpu}, {len(cores) or '?'} cores / {logical} logical CPUs "
            f"({usable} usable, load average {load:.2f} at start), "
            f"{platform.system()} {platform.release()} "
            f"{platform.machine()}; Python {platform.python_version()}, numpy "
            f"{np.__version__}, casadi {ca.__version__}, cffi {cffi.__version__}; gcc {gcc}")


def source_state() -> str:
    """'commit abc1234' plus the tracked files with uncommitted changes ('' without git)."""
    try:
        sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return ""
    changed = [line[3:] for line in dirty if line.strip()]
    return f"commit {sha}" + (f" + uncommitted changes to {', '.join(changed)}" if changed
                              else "")


def generated_dir(model: Model) -> Path:
    """The emitted C of the model's library: generated/ for the built-in model, else the
    directory `prm-sync generate` wrote."""
    return GENERATED if model.library is builtin() else Path(model.library.origin)


def extension_stale(model: Model) -> str:
    """Why the loaded extension may not match its C sources ('' if it looks current)."""
    ext_dir = (Path(prm_sync.__file__).resolve().parent if model.library is builtin()
               else generated_dir(model))
    so = sorted(ext_dir.glob("_prm*.so"))
    files = [f for d in (generated_dir(model), C_DIR) for pattern in ("*.c", "*.h")
             for f in d.glob(pattern)]
    if not so or not files:
        return ""
    newest = max(files, key=lambda f: f.stat().st_mtime)
    if newest.stat().st_mtime > so[0].stat().st_mtime:
        return (f"{newest.name} is newer than {so[0].name}: the Python columns use an older "
                "build than the C columns (run `make build`)")
    return ""


def op_counts(model: Model) -> dict[str, int]:
    text = (generated_dir(model) / "prm_kernels.h").read_text()
    return {m[1].lower(): int(m[2]) for m in re.finditer(r"#define PRM_K_(\w+)_OPS (\d+)", text)}


# -- inputs -------------------------------------------------------------------------------


def make_inputs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """n valid states around the paper's workspace (|alpha|, |beta| <= 0.12 rad)."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(0.71, 0.79, n), rng.uniform(-0.12, 0.12, n),
                         rng.uniform(-0.12, 0.12, n)])
    Xdot = rng.uniform(-0.2, 0.2, (n, 3))
    return {"X": X, "Xdot": Xdot,
            "F_X": rng.uniform(-50.0, 50.0, (n, 3)) + np.array([200.0, 0.0, 0.0]),
            "Xdot_r": Xdot + rng.uniform(-0.01, 0.01, (n, 3)),
            "Xddot_r": rng.uniform(-1.0, 1.0, (n, 3))}


def trajectory_inputs(cfg: config.RobotConfig, m: int) -> np.ndarray:
    """(m, 5 n_x) controller inputs [X, Xdot, X_d, Xdot_d, Xddot_d] along the desired motion."""
    t = np.linspace(0.0, cfg.simulation.duration, m, endpoint=False)
    X_d, Xdot_d, Xddot_d = cfg.trajectory.evaluate(t)
    rng = np.random.default_rng(1)
    n_x = X_d.shape[1]
    X = X_d + rng.uniform(-1e-3, 1e-3, (m, n_x))
    Xdot = Xdot_d + rng.uniform(-1e-2, 1e-2, (m, n_x))
    return np.ascontiguousarray(np.hstack([X, Xdot, X_d, Xdot_d, Xddot_d]))


# -- the standalone C program (bench_kernels.c) --------------------------------------------


def c_initializer(ffi: Any, value: Any) -> str:
    """A C initializer of a cffi struct, array or number (designated for structs)."""
    kind = ffi.typeof(value).kind if isinstance(value, ffi.CData) else "primitive"
    if kind == "struct":
        fields = ffi.typeof(value).fields
        return "{" + ", ".join(f".{name} = {c_initializer(ffi, getattr(value, name))}"
                               for name, _ in fields) + "}"
    if kind == "array":
        return "{" + ", ".join(c_initializer(ffi, v) for v in value) + "}"
    if kind == "pointer":  # only NULL can be written as a constant (the interrupt flag)
        if value != ffi.NULL:
            raise ValueError("bench_config.h: a pointer in the configuration")
        return "NULL"
    if isinstance(value, float):
        if math.isnan(value):
            raise ValueError("bench_config.h: NaN in the configuration")
        return repr(value) if math.isfinite(value) else ("HUGE_VAL" if value > 0
                                                         else "(-HUGE_VAL)")
    return f"{int(value)}" if value < 2**63 else f"{int(value)}ULL"


def config_header(model: Model) -> str:
    """bench_config.h: the configuration's values for bench_kernels.c, read from the cffi
    structs that simulate() hands to prm_simulate (model, controller, trajectory, settings,
    start state, initial estimate), so the C program runs exactly simulate()'s scenario."""
    ffi, cfg = model.ffi, model.config
    sim = cfg.simulation
    controller = Controller(model)  # parameters checked, initial estimate (also base mode)
    traj = c_trajectory(model, cfg.trajectory)
    X_d0, V, A = (np.empty(model.n_x) for _ in range(3))
    model.lib.prm_trajectory_eval(traj, 0.0, *(ffi.from_buffer("double[]", a)
                                              for a in (X_d0, V, A)))
    settings = ffi.new("prm_sim_settings *")
    settings.n_steps = int(round(sim.duration / sim.period))
    settings.noise, settings.seed = sim.noise, sim.seed
    settings.force_max = list(cfg.limits.force_limits)
    settings.log_every = max(1, round(1e-3 / sim.period))  # simulate()'s default
    values = {"MODEL": model.c_model[0], "PARAMS": controller.params[0],
              "TRAJECTORY": traj[0], "SETTINGS": settings[0],
              "X0": [float(x) for x in X_d0 + np.asarray(sim.initial_offset, float)],
              "THETA_HAT0": [float(x) for x in controller.theta_hat]}

    def init(v: Any) -> str:
        if isinstance(v, list):
            return "{" + ", ".join(c_initializer(ffi, x) for x in v) + "}"
        return c_initializer(ffi, v)

    lines = [f"/* bench_config.h - written by benchmarks/bench.py for {cfg.source}. */",
             "#ifndef BENCH_CONFIG_H", "#define BENCH_CONFIG_H"]
    lines += [f"#define BENCH_{key} {init(v)}" for key, v in values.items()]
    return "\n".join([*lines, "#endif", ""])


def code_sizes(exe: Path) -> dict[str, float]:
    """{'size_<kernel>': bytes of machine code} from nm (empty without nm)."""
    try:
        text = subprocess.run(["nm", "-S", str(exe)], capture_output=True, text=True,
                              check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    sizes = {}
    for line in text.splitlines():
        parts = line.split()
        # a multiversioned kernel: the x86-64-v3 build's size (the one this CPU runs, if it
        # has AVX2); its baseline build is prm_k_<name>.default
        name, _, clone = parts[3].partition(".") if len(parts) == 4 else ("", "", "")
        if name.startswith("prm_k_") and clone in ("", "arch_x86_64_v3"):
            sizes["size_" + name[len("prm_k_"):]] = float(int(parts[1], 16))
    return sizes


def run_c_bench(model: Model, inputs: dict[str, np.ndarray],
                ctrl: np.ndarray, s: Settings,
                flag_sets: tuple[tuple[str, ...], ...]) -> list[dict[str, float] | None]:
    """For each flag set: ns per call of every prm_k_<name> over the batch, of
    prm_controller_step, an RK4 step, one period, and a whole prm_simulate run (ns).

    None for a flag set that gcc rejects; [] without gcc.
    """
    gcc = shutil.which("gcc")
    if gcc is None:
        return []
    results: list[dict[str, float] | None] = []
    with tempfile.TemporaryDirectory(prefix="prm-bench-") as tmp:
        d = Path(tmp)
        (d / "bench_config.h").write_text(config_header(model))
        with open(d / "inputs.bin", "wb") as f:
            np.array([len(inputs["X"]), len(ctrl)], dtype=np.int64).tofile(f)
            for key in ("X", "Xdot", "F_X", "Xdot_r", "Xddot_r"):
                np.ascontiguousarray(inputs[key], dtype=np.float64).tofile(f)
            ctrl.astype(np.float64).tofile(f)
        generated = generated_dir(model)
        sources = [str(p) for p in c_sources(generated)]
        for k, flags in enumerate(flag_sets):
            exe = d / f"bench{k}"
            cmd = [gcc, *flags, "-I", str(d), "-I", str(generated), "-I", str(C_DIR),
                   "-o", str(exe), str(C_BENCH), *sources, "-lm"]
            built = subprocess.run(cmd, capture_output=True, text=True)
            if built.returncode != 0:
                if k == 0:  # the extension's own flags must work: a bug here
                    raise RuntimeError(f"compiling the C bench failed:\n{built.stderr}")
                results.append(None)
                continue
            out = subprocess.run([str(exe), str(d / "inputs.bin"), str(s.rounds),
                                  str(s.round_ns), str(s.sim_runs)], capture_output=True,
                                 text=True)
            result = {}
            for line in out.stdout.splitlines():
                key, _, value = line.partition(" ")
                result[key] = float(value)
            missing = [key for key in (*KERNELS, "controller_step", "rk4_step", "period",
                                       "simulate", "simulate_nolog") if key not in result]
            if out.returncode != 0 or result.get("failures", 0) or missing:
                raise RuntimeError(f"C bench ({' '.join(flags)}) failed ({out.returncode}"
                                   f"{', missing ' + ', '.join(missing) if missing else ''}): "
                                   f"{out.stdout}{out.stderr}")
            result.update(code_sizes(exe))
            results.append(result)
    # Same scenario as simulate()? (guards against timing another run than the Python one)
    X_end = simulate(model).stop_X
    dx = max(abs(results[0][f"final_X{i}"] - X_end[i]) for i in range(3))
    if not dx <= 1e-9:
        raise RuntimeError(f"the C bench's prm_simulate ends {dx:.1e} away from simulate()")
    return results


# -- Table 1: kernels -----------------------------------------------------------------------


def bench_kernels(model: Model, fns: dict[str, ca.Function], inputs: dict[str, np.ndarray],
                  s: Settings) -> dict[str, dict[str, float]]:
    n = len(inputs["X"])
    one = {k: np.ascontiguousarray(v[0]) for k, v in inputs.items()}
    shared_values = {"theta": model.theta, "wrench": np.zeros(6)}
    ffi, lib = model.ffi, model.lib
    failed = ffi.new("long *")
    tasks: dict[str, tuple[Callable[[], object], int]] = {}
    keep = []  # output buffers of the cffi calls
    for name in KERNELS:
        b = Batch.of(model, name)
        # Checked C batch API through cffi: shared theta/wrench NULL (model defaults), as Model.
        outs = [np.empty((n, size)) for _, size in b.outputs]
        keep.append(outs)
        ptrs = [ffi.from_buffer("double[]", inputs[a]) for a, _ in b.rows]
        ptrs += [ffi.NULL for _ in b.shared]
        ptrs += [ffi.from_buffer("double[]", o) for o in outs]
        fn_c = getattr(lib, f"prm_batch_{name}")
        status = fn_c(model.c_model, n, *ptrs, failed)
        if status != 0:
            raise RuntimeError(f"prm_batch_{name}: status {status} at row {failed[0]}")
        method = getattr(model, name)
        single = tuple(one[a] for a, _ in b.rows)
        batch = tuple(inputs[a] for a, _ in b.rows)
        f = fns[name]
        ca_args = tuple(one[a] if a in one else shared_values[a] for a in f.name_in())
        # Same values? (guards against benchmarking something else)
        ref = f(*ca_args)
        ref = ref[0] if isinstance(ref, tuple) else ref
        got = method(*single)
        got = got[0] if isinstance(got, tuple) else got
        if not np.allclose(np.asarray(ref).ravel(), np.asarray(got).ravel(), rtol=1e-9,
                           atol=1e-9):
            raise RuntimeError(f"{name}: runtime and casadi.Function disagree")
        tasks[f"{name}/c_batch"] = (repeat_call(fn_c, (model.c_model, n, *ptrs, failed), 1), n)
        # The binding's floor for one state: the same call with n = 1, pointers prebuilt.
        tasks[f"{name}/cffi_1"] = (repeat_call(fn_c, (model.c_model, 1, *ptrs, failed), 100),
                                   100)
        tasks[f"{name}/py_single"] = (repeat_call(method, single, 100), 100)
        tasks[f"{name}/py_batch"] = (repeat_call(method, batch, 1), n)
        # The casadi.Function, numpy in (DM out, not converted).
        tasks[f"{name}/casadi"] = (repeat_call(f, ca_args, 20), 20)
    times = median_ns_many(tasks, s)
    rows: dict[str, dict[str, float]] = {name: {} for name in KERNELS}
    for key, value in times.items():
        name, what = key.split("/")
        rows[name][what] = value
    return rows


PIN_STATES = 200        # distinct states cycled through (new arrays each call)
PIN_AGREEMENT = 1e-6    # largest relative difference of qddot accepted from Pinocchio
# Pinocchio's solvers, tried in this order: (name, proximal settings (accuracy, mu, max_iter)).
# constraintDynamics with the settings of verify.pin_dynamics; lcaba (loop-constrained ABA)
# with mu = 1e-6, the value its documentation suggests (smaller mu: larger errors here).
PIN_SOLVERS = (("constraintDynamics", (1e-14, 1e-12, 50)), ("lcaba", (1e-12, 1e-6, 50)))


def bench_pinocchio(model: Model, inputs: dict[str, np.ndarray],
                    s: Settings) -> dict[str, Any]:
    """Model.forward_dynamics beside Pinocchio's constrained forward dynamics of the same robot,
    one state from Python: the tree with loop closures of prm_sync.codegen.verify
    (PinocchioReference), q, v and tau given, the same states for both (new arrays each call),
    timed round-robin. The first solver of PIN_SOLVERS whose qddot agrees with ours (mapped to
    the tree) is timed; {"skipped": why} without pin or without an agreeing solver."""
    try:
        import pinocchio as pin
    except ImportError:
        return {"skipped": "pin (Pinocchio) is not installed"}
    from prm_sync.codegen import description, pipeline, verify

    ref = verify.PinocchioReference(pipeline.build(description.for_config(model.config),
                                                   only=()))
    pm = ref.model
    n = min(PIN_STATES, len(inputs["X"]))
    ours_args, tree_args, expected = [], [], []
    for k in range(n):
        X, Xdot, F_X = (np.array(inputs[a][k]) for a in ("X", "Xdot", "F_X"))
        J0 = model.jacobian(X)
        tau_a = np.linalg.lstsq(J0.T, F_X, rcond=None)[0]  # F_X = J0^T tau_a
        F_X = J0.T @ tau_a
        q, v, a = ref.tree_state(X, Xdot, model.forward_dynamics(X, Xdot, F_X))
        ours_args.append((X, Xdot, F_X))
        tree_args.append((q, v, ref.tau(tau_a) + ref.friction(q, v)))
        expected.append(a)
    closures = ", ".join(f"{sum(c[0] == kd for c in ref.constraints)} x {kd}"
                         for kd in ("3D", "6D") if any(c[0] == kd for c in ref.constraints))
    stubs = ", R and U platform joints as massless stubs welded on" if ref.stubs else ""
    result: dict[str, Any] = {"tree": f"nq = {pm.nq}, nv = {pm.nv}, loop closures {closures}"
                                      f"{stubs}", "rejected": []}
    chosen = None
    for name, (accuracy, mu, max_iter) in PIN_SOLVERS:
        solver = getattr(pin, name, None)
        if solver is None:
            result["rejected"].append(f"{name}: not in this pin")
            continue
        models, datas = ref.rigid_constraints()
        data = pm.createData()
        if name == "lcaba":
            pin.computeJointMinimalOrdering(pm, data, models)
        else:
            pin.initConstraintDynamics(pm, data, models, datas)
        prox = pin.ProximalSettings(accuracy, mu, max_iter)
        errs, iters = [], 0
        with np.errstate(all="ignore"):
            for (q, v, tau), a in zip(tree_args, expected):
                got = solver(pm, data, q, v, tau, models, datas, prox)
                errs.append(np.max(np.abs(got - a)) / np.max(np.abs(a)))
                iters = max(iters, prox.iter)
        err = float(np.max(errs))  # NaN if any is
        settings = f"accuracy {accuracy:g}, mu {mu:g}, at most {max_iter} iterations"
        if err <= PIN_AGREEMENT:
            chosen = (solver, [(pm, data, q, v, tau, models, datas, prox)
                               for q, v, tau in tree_args])
            result.update(solver=name, settings=settings, err=err, iters=iters, n=n)
            break
        why = (" (NaN; the tree's joint-space inertia is singular at its massless stubs)"
               if ref.stubs and err != err else "")
        result["rejected"].append(f"{name} ({settings}): relative difference {err:.1e} to our "
                                  f"qddot{why}")
    if chosen is None:
        result["skipped"] = ("no Pinocchio solver agrees with our forward dynamics: "
                             + "; ".join(result["rejected"]))
        return result
    solve, pin_args = chosen
    ours = model.forward_dynamics
    # the same call with the fast path in Python through cffi's from_buffer (no _fastcall)
    ours_cffi = cffi_only(model).forward_dynamics

    def run_ours() -> None:
        for args in ours_args:
            ours(*args)

    def run_ours_cffi() -> None:
        for args in ours_args:
            ours_cffi(*args)

    def run_pin() -> None:
        for args in pin_args:
            solve(*args)

    result.update(median_ns_many({"ours": (run_ours, n), "ours_cffi": (run_ours_cffi, n),
                                  "pin": (run_pin, n)}, s))
    return result


def cffi_only(model: Model) -> Model:
    """The same model with its single-state calls through cffi only (PRM_SYNC_FASTCALL=0)."""
    saved = os.environ.get(_fastpath.ENV_SWITCH)
    os.environ[_fastpath.ENV_SWITCH] = "0"
    try:
        return Model(model.config, library=model.library, theta=model.theta)
    finally:
        if saved is None:
            del os.environ[_fastpath.ENV_SWITCH]
        else:
            os.environ[_fastpath.ENV_SWITCH] = saved


# -- Table 2: closed loop -------------------------------------------------------------------


def bench_closed_loop(model: Model, sym: Any, ctrl: np.ndarray,
                      s: Settings) -> dict[str, object]:
    """simulate() per variant and its fixed cost, the Python/CasADi loop (sym: the
    SymbolicModel of prm_sync.codegen), Controller.step from Python."""
    cfg = model.config
    sim = cfg.simulation
    n_full = int(round(sim.duration / sim.period))
    res: dict[str, object] = {"n_full": n_full, "period": sim.period, "sim": {}}
    walls: dict[str, list[float]] = {v: [] for v in config.VARIANTS}
    for _ in range(s.sim_runs):  # round-robin over the variants
        for v in config.VARIANTS:
            t0 = time.perf_counter_ns()
            out = simulate(model, variant=v)
            walls[v].append((time.perf_counter_ns() - t0) * 1e-9)
            if not out.ok:
                raise RuntimeError(f"simulate({v}): {out.reason}")
    res["sim"] = {v: statistics.median(w) for v, w in walls.items()}
    res["sim_fixed"], _ = median_wall(
        lambda: simulate(model, duration=10 * sim.period), max(3, s.sim_runs))
    # The Python/CasADi loop (the tests' numpy reference) over a short horizon, checked
    # against the C run.
    n_py = s.py_periods
    res["py_periods"] = n_py
    base = None
    if cfg.controller.parameters == "base":  # the base-parameter law needs Y_b
        from prm_sync.codegen import base_parameters as bp

        base = bp.compute(sym["regressor"])
        bp.add_functions(sym, base)

    def python_loop():
        r = closed_loop(sym, cfg, n_py, theta=model.theta, base=base, log=False)
        return r.X, r.Xdot

    res["py_wall"], (X_py, Xdot_py) = median_wall(python_loop, s.py_rounds)
    short = simulate(model, duration=n_py * sim.period)
    res["py_dev"] = float(max(np.max(np.abs(X_py - short.stop_X)),
                              np.max(np.abs(Xdot_py - short.stop_Xdot))))
    res["py_step"], res["py_step_inputs"], res["py_step_cffi"] = bench_controller(model, ctrl,
                                                                                  s)
    return res


#: Runs per second per core of the paper's 8-s scenario when issue 16 was filed (one simulate
#: call per run); the baseline of part 4's figure.
BASELINE_RUNS_PER_S = 3.3


def bench_lockstep(model: Model, s: Settings, quick: bool) -> dict[str, Any]:
    """Runs per second on one core of the configured scenario (the paper's 8 s unless
    --quick: 1 s), 2 x lanes() runs of the three variants: one simulate call per run, one
    simulate_many call for all, and the sweep's own path (run_chunk: lockstep groups, the
    table rows' metrics included)."""
    from prm_sync.simulation import lanes, simulate_many
    from prm_sync.sweep import expand, parse_spec
    from prm_sync.sweep.runs import run_chunk

    cfg = model.config
    duration = 1.0 if quick else cfg.simulation.duration
    n = 2 * lanes()
    runs = [dict(model=model, variant=config.VARIANTS[i % 3], seed=i + 1, duration=duration)
            for i in range(n)]
    spec = parse_spec({"sweep": {"seeds": n // 3 + 1},
                       "fixed": {"duration": duration},
                       "grid": {"variant": list(config.VARIANTS)}})
    tasks = expand(spec)[:n]
    walls: dict[str, list[float]] = {"simulate": [], "simulate_many": [], "sweep": []}
    for _ in range(max(1, s.sim_runs // 2)):  # round-robin over the three ways
        t0 = time.perf_counter()
        one = [simulate(**r) for r in runs]
        t1 = time.perf_counter()
        many = simulate_many(runs)
        t2 = time.perf_counter()
        rows = run_chunk(tasks)
        t3 = time.perf_counter()
        walls["simulate"].append(t1 - t0)
        walls["simulate_many"].append(t2 - t1)
        walls["sweep"].append(t3 - t2)
        if not all(r.ok for r in one + many) or any(r["status"] != "completed" for r in rows):
            raise RuntimeError("a lockstep benchmark run did not complete")
    return {"duration": duration, "runs": n, "lanes": lanes(),
            "runs_per_s": {k: n / statistics.median(w) for k, w in walls.items()}}


def lockstep_table(lock: dict[str, Any]) -> list[str]:
    """Part 4 of issue 16: runs per second per core, against the baseline."""
    r = lock["runs_per_s"]
    base = r["simulate"]
    rows = [["one simulate call per run", f"{base:.2f}", "1.00"],
            [f"simulate_many ({lock['lanes']} runs in lockstep)", f"{r['simulate_many']:.2f}",
             f"{r['simulate_many'] / base:.2f}"],
            ["the sweep's path (run_chunk: lockstep groups and the rows' metrics)",
             f"{r['sweep']:.2f}", f"{r['sweep'] / base:.2f}"]]
    return ["", f"Throughput for studies (issue 16, part 4): {lock['duration']:g}-s runs of the "
                f"scenario, {lock['runs']} runs (the three variants), one core; when the issue "
                f"was filed: {BASELINE_RUNS_PER_S:g} runs/s", "",
            table(["path", "runs/s per core", "vs one call per run"], rows, "lrr")]


def bench_controller(model: Model, ctrl: np.ndarray, s: Settings
                     ) -> tuple[float, float, float]:
    """ns per call of Controller.step, of Controller.step_inputs, and of Controller.step
    through cffi only (PRM_SYNC_FASTCALL=0) from Python, along the controller inputs ctrl
    (trajectory_inputs); the C step is timed by the standalone program."""
    n = model.n_x
    args = [tuple(np.ascontiguousarray(row[n * j: n * j + n]) for j in range(5))
            for row in ctrl]
    step, step_cffi = Controller(model).step, Controller(cffi_only(model)).step

    def run() -> None:
        for a in args:
            step(*a)

    def run_cffi() -> None:
        for a in args:
            step_cffi(*a)

    both = median_ns_many({"fast": (run, len(args)), "cffi": (run_cffi, len(args))}, s)
    py_step = both["fast"]
    # The lean path: the controller's own input buffers (Controller.step_inputs).
    lean = Controller(model)
    rows = [np.vstack(a) for a in args]
    buf, step_inputs = lean.inputs, lean.step_inputs

    def run_lean() -> None:
        for r in rows:
            buf[:] = r
            step_inputs()

    return py_step, median_ns(run_lean, len(rows), s), both["cffi"]


# -- every example robot ----------------------------------------------------------------------


def _cached_generation(geometry_hash: str) -> str | None:
    """GENERATION_ID of the cached model of a geometry (read as text, so that a stale model is
    not loaded: its extension could not be reloaded after a recompile), None if none."""
    pointer = library.cache_dir() / "models" / f"{geometry_hash}.path"
    dirs = [library.model_dir(geometry_hash)]
    if pointer.is_file():
        dirs.append(Path(pointer.read_text().strip()))
    for d in dirs:
        meta = d / library.META_FILE
        if meta.is_file():
            try:
                return library.read_meta(meta).GENERATION_ID
            except LibraryError:
                return ""
    return None


def _current_generation(cfg: config.RobotConfig) -> str:
    """GENERATION_ID that the current generator gives the geometry (emitted, not compiled)."""
    from prm_sync.codegen.generate import generate

    with tempfile.TemporaryDirectory(prefix="prm-bench-gen-") as tmp:
        generate(cfg, Path(tmp))
        return library.read_meta(Path(tmp)).GENERATION_ID


def example_models(paths: list[Path], compile_missing: bool,
                   check_current: bool) -> tuple[list[Model], list[str]]:
    """The compiled models of the example robots' configurations, and notes for the report.

    A model missing from the model cache (or, with check_current, older than what the current
    generator emits: the generation id is a hash of the emitted C) is compiled with `prm-sync
    generate --config FILE` if compile_missing, else the robot is skipped.
    """
    models, notes = [], []
    for path in paths:
        cfg = config.load(path)
        h = cfg.geometry_hash()
        cached = _cached_generation(h)
        why = ("not in the model cache" if cached is None else
               "older than the current generator"
               if check_current and cached != _current_generation(cfg) else "")
        rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        if why and not compile_missing:
            notes.append(f"{rel}: skipped, its model is {why} (--compile-robots compiles it)")
            continue
        if why:
            print(f"compiling the model of {rel} ({why}): prm-sync generate --config {rel} ...",
                  file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, "-m", "prm_sync", "generate", "--config",
                                   str(path)], capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"prm-sync generate --config {rel} failed:\n{done.stderr}")
            notes.append(f"{rel}: compiled by this run ({why}; "
                         f"{time.perf_counter() - t0:.0f} s)")
        elif not check_current:
            notes.append(f"{rel}: the cached model was not checked against the current "
                         "generator (--quick)")
        else:
            notes.append(f"{rel}: the cached model is what the current generator emits "
                         f"(generation {cached})")
        model = Model(cfg)
        stale = extension_stale(model)
        if stale:
            notes.append(f"{rel}: WARNING: {stale}")
        models.append(model)
    return models, notes


def robot_inputs(model: Model, n: int) -> dict[str, np.ndarray]:
    """n states near the configuration's desired motion (inside its workspace), and forces and
    reference motions around them, for the single-state and batch calls."""
    nx = model.n_x
    rows = trajectory_inputs(model.config, n)
    rng = np.random.default_rng(2)
    X, Xdot = (np.ascontiguousarray(rows[:, k * nx:(k + 1) * nx]) for k in range(2))
    return {"X": X, "Xdot": Xdot,
            "F_X": model.gravity(X) + rng.uniform(-5.0, 5.0, (n, nx)),
            "Xdot_r": Xdot + rng.uniform(-0.01, 0.01, (n, nx)),
            "Xddot_r": np.ascontiguousarray(rows[:, 4 * nx:])}


def bench_robots(models: list[Model], s: Settings) -> list[dict[str, Any]]:
    """Per model: op counts (its metadata), the single-state and batch Python calls of
    forward_dynamics and regressor (all models' calls timed round-robin), Controller.step and
    step_inputs, and simulate(model) per variant (round-robin over the variants)."""
    tasks: dict[str, tuple[Callable[[], object], int]] = {}
    for k, model in enumerate(models):
        inp = robot_inputs(model, s.n_batch)
        one = {key: np.ascontiguousarray(v[0]) for key, v in inp.items()}
        for name, args in (("forward_dynamics", ("X", "Xdot", "F_X")),
                           ("regressor", ("X", "Xdot", "Xdot_r", "Xddot_r"))):
            method = getattr(model, name)
            if not np.all(np.isfinite(method(*(inp[a] for a in args)))):
                raise RuntimeError(f"{model.library.meta.ROBOT}: {name} is not finite")
            tasks[f"{k}/{name}/single"] = (repeat_call(method, tuple(one[a] for a in args),
                                                       100), 100)
            tasks[f"{k}/{name}/batch"] = (repeat_call(method, tuple(inp[a] for a in args), 1),
                                          s.n_batch)
    times = median_ns_many(tasks, s)
    out = []
    for k, model in enumerate(models):
        sim = model.config.simulation
        r: dict[str, Any] = {"model": model, "ops": dict(model.library.meta.OPS),
                             "n_periods": int(round(sim.duration / sim.period))}
        for key, value in times.items():
            i, name, what = key.split("/")
            if int(i) == k:
                r[f"{name}/{what}"] = value
        ctrl = trajectory_inputs(model.config, s.ctrl_rows)
        r["step"], r["step_inputs"], _ = bench_controller(model, ctrl, s)
        walls: dict[str, list[float]] = {v: [] for v in config.VARIANTS}
        for _ in range(s.sim_runs):
            for v in config.VARIANTS:
                t0 = time.perf_counter_ns()
                res = simulate(model, variant=v)
                walls[v].append((time.perf_counter_ns() - t0) * 1e-9)
                if not res.ok:
                    raise RuntimeError(f"{model.config.source}: simulate({v}): {res.reason}")
        r["sim"] = {v: statistics.median(w) for v, w in walls.items()}
        # part 4: the configured variant's run, 2 x lanes() seeds, one call per run against
        # one simulate_many call (round-robin)
        from prm_sync.simulation import lanes, simulate_many

        runs = [dict(model=model, seed=i + 1) for i in range(2 * lanes())]
        one_w, many_w = [], []
        for _ in range(max(1, s.sim_runs // 2)):
            t0 = time.perf_counter()
            ones = [simulate(**run) for run in runs]
            t1 = time.perf_counter()
            many = simulate_many(runs)
            t2 = time.perf_counter()
            one_w.append(t1 - t0)
            many_w.append(t2 - t1)
            if [x.status for x in ones] != [x.status for x in many]:
                raise RuntimeError(f"{model.config.source}: simulate_many's statuses differ")
        r["runs_per_s"] = (len(runs) / statistics.median(one_w),
                           len(runs) / statistics.median(many_w))
        out.append(r)
    return out


def robots_table(results: list[dict[str, Any]], s: Settings, notes: list[str]) -> list[str]:
    """Every robot side by side; the goals of round two and their verdicts for the
    2RPU-2SPR (the built-in model) only."""
    names = [r["model"].library.meta.ROBOT for r in results]
    ref = next((r for r in results if r["model"].library is builtin()), None)

    def row(label: str, cell: Callable[[dict[str, Any]], str], goal: str = "",
            ok: Callable[[dict[str, Any]], bool | None] | None = None) -> list[str]:
        met = ok(ref) if ok is not None and ref is not None else None
        verdict_ = "" if ok is None or ref is None else "n/a" if met is None else verdict(met)
        return [label, *(cell(r) for r in results), goal, verdict_]

    def variant(r: dict[str, Any]) -> str:
        return r["model"].config.controller.variant

    def slowest(r: dict[str, Any]) -> str:
        return max(r["sim"], key=r["sim"].get)

    def loop_goal(r: dict[str, Any]) -> bool | None:  # the goal is for the 8-s scenario
        if r["model"].config.simulation.duration != 8.0:
            return None
        return r["sim"][slowest(r)] <= G_SIM_S

    rows = [row("n_x / n_q / n_theta", lambda r: f"{r['model'].n_x} / {r['model'].n_q} / "
                                                 f"{r['model'].n_theta}")]
    for name, goal in (("regressor", G_Y_OPS), ("plant_acceleration", G_PLANT_OPS),
                       ("forward_dynamics", None), ("mass_matrix", None)):
        rows.append(row(f"{name} operations", lambda r, n=name: f"{r['ops'][n]}",
                        f"<= {goal}" if goal else "",
                        (lambda r, n=name, g=goal: r["ops"][n] <= g) if goal else None))
    rows += [
        row("Model.forward_dynamics, one state",
            lambda r: f"{fmt_us(r['forward_dynamics/single'])} us",
            f"<= {G_FD_US:g} us", lambda r: r["forward_dynamics/single"] <= G_FD_US * 1e3),
        row("Model.regressor, one state", lambda r: f"{fmt_us(r['regressor/single'])} us"),
        row(f"Model.forward_dynamics, batch of {s.n_batch}",
            lambda r: f"{fmt_us(r['forward_dynamics/batch'])} us/state"),
        row(f"Model.regressor, batch of {s.n_batch}",
            lambda r: f"{fmt_us(r['regressor/batch'])} us/state"),
        row("Controller.step from Python", lambda r: f"{fmt_us(r['step'])} us",
            f"<= {G_STEP_US:g} us", lambda r: r["step"] <= G_STEP_US * 1e3),
        row("Controller.step_inputs (own buffers) from Python",
            lambda r: f"{fmt_us(r['step_inputs'])} us", f"<= {G_STEP_US:g} us",
            lambda r: r["step_inputs"] <= G_STEP_US * 1e3),
        row("closed loop: scenario", lambda r: f"{r['model'].config.simulation.duration:g} s "
            f"at {1 / r['model'].config.simulation.period:g} Hz, {r['n_periods']} periods"),
        row("simulate(model), configured variant",
            lambda r: f"{r['sim'][variant(r)]:.3f} s ({variant(r)})"),
        row("  per period", lambda r: f"{r['sim'][variant(r)] / r['n_periods'] * 1e6:.2f} us"),
        row("simulate(model), slowest variant",
            lambda r: f"{r['sim'][slowest(r)]:.3f} s ({slowest(r)})",
            f"<= {G_SIM_S:g} s (8-s run)",
            loop_goal),
        row("  per period", lambda r: f"{r['sim'][slowest(r)] / r['n_periods'] * 1e6:.2f} us"),
        row("runs/s per core: one simulate call per run",
            lambda r: f"{r['runs_per_s'][0]:.2f}"),
        row("runs/s per core: simulate_many (lockstep)",
            lambda r: f"{r['runs_per_s'][1]:.2f} ({r['runs_per_s'][1] / r['runs_per_s'][0]:.2f}x)"),
    ]
    head = ["measurement", *names, "goal (2RPU-2SPR)", "verdict (2RPU-2SPR)"]
    return (["", "Every example robot (issue 16): median time per call, side by side", "",
             table(head, rows, "l" + "r" * len(names) + "ll"), "",
             "Goals of round two are stated for the 2RPU-2SPR (issue 16), so the verdict is "
             "given for its column only; the other robots' figures are measured values, not "
             "compared with any goal (none is scaled to their size). Operation counts: the "
             "compiled model's metadata (prm_meta.OPS). States: near each configuration's "
             "desired motion (trajectory_inputs), so the 2RPU-2SPR's figures can differ "
             "slightly from Table 1's. Closed loop: simulate(model) of each configuration's "
             f"scenario, median of {s.sim_runs} runs per variant ({', '.join(config.VARIANTS)}"
             ", round-robin)."] + [f"- {n}" for n in notes])


# -- output ---------------------------------------------------------------------------------


def table(header: list[str], rows: list[list[str]], align: str) -> str:
    """Markdown table padded for plain-text reading; align: one 'l'/'r' per column."""
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    widths = [max(w, 3) for w in widths]

    def line(cells) -> str:
        out = [str(c).ljust(w) if a == "l" else str(c).rjust(w)
               for c, w, a in zip(cells, widths, align)]
        return "| " + " | ".join(out) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":") if a == "r" else ("-" * (w + 2))
                          for w, a in zip(widths, align)) + "|"
    return "\n".join([line(header), rule, *(line(r) for r in rows)])


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def fmt_us(ns: float) -> str:
    us = ns * 1e-3
    return f"{us:.3f}" if us < 1 else f"{us:.2f}" if us < 100 else f"{us:.0f}"


def l1i_size() -> str:
    """L1 instruction cache of cpu0 from sysfs ('?' if unknown)."""
    base = Path("/sys/devices/system/cpu/cpu0/cache")
    for idx in sorted(base.glob("index*")):
        try:
            if (idx / "type").read_text().strip() == "Instruction":
                return (idx / "size").read_text().strip()
        except OSError:
            pass
    return "?"


def report(header: str, s: Settings, quick: bool, c_all: list, kern: dict, loop: dict,
           ops: dict[str, int], pin_res: dict[str, Any]) -> str:
    c_res = c_all[0] if c_all and c_all[0] else {}
    c_alt = c_all[1] if len(c_all) > 1 and c_all[1] else {}
    c_note = (f"gcc {' '.join(EXT_FLAGS)} (the extension's flags), kernels in their own "
              "translation unit (not inlined)" if c_res else "gcc not found: C columns n/a")
    out = [header,
           f"Settings: {'--quick, ' if quick else ''}median of {s.rounds} rounds (each >= "
           f"{s.round_ns / 1e6:g} ms), batches of {s.n_batch} states, time.perf_counter_ns / "
           f"clock_gettime(CLOCK_MONOTONIC); C: {c_note}.", ""]
    out += table1(s, c_res, kern, ops)
    out += table_pinocchio(kern, pin_res)
    out += table2(s, c_res, loop)
    if c_res:
        out += table3(c_res, loop)
    if c_res and c_alt:
        out += table4(c_res, c_alt, loop)
    out += targets(c_res, kern, loop)
    out += goals_round_two(c_res, kern, loop, ops, pin_res)
    return "\n".join(out)


def table1(s: Settings, c_res: dict, kern: dict, ops: dict[str, int]) -> list[str]:
    head = ["kernel", "ops", "C kernel loop (ns)", "C checked API batch (ns)",
            "cffi n=1 (us)", "Python single (us)", "Python batch (us/state)",
            "casadi.Function (us)", "casadi / single", "casadi / batch",
            f"single < {T_SINGLE_US:g} us", f"batch < {T_BATCH_US:g} us",
            f"casadi/single >= {T_CASADI_RATIO:g}x"]
    rows = []
    for name in KERNELS:
        r = kern[name]
        ck = c_res.get(name)
        rows.append([name, str(ops.get(name, "")), f"{ck:.0f}" if ck else "n/a",
                     f"{r['c_batch']:.0f}", fmt_us(r["cffi_1"]), fmt_us(r["py_single"]),
                     fmt_us(r["py_batch"]), fmt_us(r["casadi"]),
                     f"{r['casadi'] / r['py_single']:.1f}x",
                     f"{r['casadi'] / r['py_batch']:.0f}x",
                     verdict(r["py_single"] < T_SINGLE_US * 1e3),
                     verdict(r["py_batch"] < T_BATCH_US * 1e3),
                     verdict(r["casadi"] / r["py_single"] >= T_CASADI_RATIO)])
    return [f"Table 1. Kernels: median time per evaluation (batch columns: n = {s.n_batch} "
            "states, per state)", "",
            table(head, rows, "lrrrrrrrrrlll"), "",
            "C kernel loop: standalone C program calling prm_k_<name> over the batch (no "
            "checks, no Python). C checked API batch: lib.prm_batch_<name> through cffi "
            "(input and output validation; theta/wrench NULL = the model's, as Model does). "
            "cffi n=1: that call for one state with prebuilt pointers, i.e. the binding's "
            "floor without Model's argument handling. Python single/batch: Model.<name>(...) "
            "with numpy arrays. casadi.Function: numpy in, DM out (not converted). ops: "
            "operation count of the kernel (prm_kernels.h).", ""]


def table_pinocchio(kern: dict, pin_res: dict[str, Any]) -> list[str]:
    title = ("Table 1b. Forward dynamics beside Pinocchio: one state from Python, median per "
             "call")
    if "ours" not in pin_res:
        return [title, "", f"Pinocchio: skipped ({pin_res['skipped']}).", ""]
    ours, theirs = pin_res["ours"], pin_res["pin"]
    rows = [["Model.forward_dynamics(X, Xdot, F_X), new arrays each call", f"{fmt_us(ours)} us",
             "1.0x"],
            ["Model.forward_dynamics, the same arrays each call (Table 1)",
             f"{fmt_us(kern['forward_dynamics']['py_single'])} us", ""],
            ["the same, checked in Python and through cffi (PRM_SYNC_FASTCALL=0)",
             f"{fmt_us(pin_res['ours_cffi'])} us", f"{pin_res['ours_cffi'] / ours:.1f}x"],
            [f"pinocchio.{pin_res['solver']}(model, data, q, v, tau, constraints, datas, prox)",
             f"{fmt_us(theirs)} us", f"{theirs / ours:.1f}x"]]
    rejected = "".join(f" Not timed: {r}." for r in pin_res["rejected"])
    return [title, "", table(["call", "median", "time / ours"], rows, "lrr"), "",
            f"The same {pin_res['n']} states for both, timed round-robin. Pinocchio: the robot "
            "as a kinematic tree with loop closures, as prm_sync.codegen.verify builds it "
            f"({pin_res['tree']}); q, v and tau given; proximal settings {pin_res['settings']}, "
            f"up to {pin_res['iters']} taken; its qddot agrees with ours mapped to the tree "
            f"within {pin_res['err']:.1e} (relative).{rejected}", ""]


def table2(s: Settings, c_res: dict, loop: dict) -> list[str]:
    n_full, n_py, dt = loop["n_full"], loop["py_periods"], loop["period"]
    py_scaled = loop["py_wall"] * n_full / n_py
    c_smc = loop["sim"][config.VARIANTS[0]]
    rows = []
    for v, wall in loop["sim"].items():
        rows.append([f"simulate(model, variant={v!r}), {s.sim_runs} runs", f"{wall:.3f} s",
                     f"{wall / n_full * 1e6:.2f} us", f"< {T_SIM_S:g} s",
                     verdict(wall < T_SIM_S)])
    for key, what in (("simulate", "with the log"), ("simulate_nolog", "log = NULL")):
        if c_res.get(key):
            ns = c_res[key]
            rows.append([f"prm_simulate('{config.VARIANTS[0]}') in standalone C, {what}, "
                         f"{s.sim_runs} runs", f"{ns * 1e-9:.3f} s",
                         f"{ns / n_full * 1e-3:.2f} us", f"< {T_SIM_S:g} s",
                         verdict(ns * 1e-9 < T_SIM_S)])
    rows.append([f"simulate() fixed cost (10-period run, {max(3, s.sim_runs)} runs)",
                 f"{loop['sim_fixed'] * 1e3:.2f} ms", "", "", ""])
    rows.append([f"Python loop + casadi.Functions, scaled from {n_py * dt:g} s ({n_py} "
                 f"periods, {s.py_rounds} runs) to {n_full * dt:g} s", f"{py_scaled:.1f} s",
                 f"{loop['py_wall'] / n_py * 1e6:.0f} us", "", ""])
    rows.append(["ratio: Python/CasADi loop / simulate('smc')", f"{py_scaled / c_smc:.0f}x",
                 "", f">= {T_SIM_RATIO:g}x", verdict(py_scaled / c_smc >= T_SIM_RATIO)])
    py_step, c_step = loop["py_step"], c_res.get("controller_step")
    rows.append(["Controller.step (Python -> C), one call", f"{fmt_us(py_step)} us", "",
                 f"< {T_STEP_US:g} us", verdict(py_step < T_STEP_US * 1e3)])
    rows.append(["Controller.step checked in Python, through cffi (PRM_SYNC_FASTCALL=0)",
                 f"{fmt_us(loop['py_step_cffi'])} us", "", "", ""])
    rows.append(["prm_controller_step in C, one call",
                 f"{fmt_us(c_step)} us" if c_step else "n/a", "", f"< {T_STEP_US:g} us",
                 verdict(bool(c_step) and c_step < T_STEP_US * 1e3)])
    return [f"Table 2. Closed loop: {n_full * dt:g} s at {1 / dt:g} Hz ({n_full} periods, "
            "RK4 plant), median wall time", "",
            table(["measurement", "median", "per period", "target", "verdict"], rows, "lrrll"),
            "",
            "The Python loop is the tests' numpy reference (tests/reference/numpy_loop.py), "
            "prm_simulate's loop (same law, gains, seed and noise draws; "
            f"max |X, Xdot - C| after {n_py} periods = {loop['py_dev']:.1e}) but omits the "
            "per-period stroke check and the 1-kHz logging of the C run: the ratio is a lower "
            "bound. Controller steps: along the desired trajectory, default parameters, "
            "theta_hat(0) = theta_hat_scale * theta.", ""]


def table3(c: dict, loop: dict) -> list[str]:
    n_full = loop["n_full"]
    log_every = max(1, round(1e-3 / loop["period"]))
    # The plant's RK4 stages call prm_k_plant_acceleration (J0^T tau_a and the forward
    # dynamics in one kernel); its cost is the measured RK4 step below, not in this sum.
    calls = [("regressor", 1.0, "controller"),
             ("actuator_forces", 1.0, "controller"),
             ("inverse_kinematics", 2.0, "stroke checks of X and X_d"),
             ("mass_matrix", 1.0 / log_every, "log: ideal forces"),
             ("bias", 1.0 / log_every, "log: ideal forces"),
             ("actuator_forces", 1.0 / log_every, "log: ideal forces")]
    rows, total = [], 0.0
    for name, count, why in calls:
        ns = c[name] * count
        total += ns
        size = c.get(f"size_{name}")
        rows.append([name, f"{count:g}", why, f"{size / 1024:.1f}" if size else "",
                     f"{c[name]:.0f}", f"{ns:.0f}"])
    rk4, step, period = c["rk4_step"], c["controller_step"], c["period"]
    rows.append(["RK4 step alone, measured (4 stages of plant_acceleration)", "1", "plant",
                 f"{c['size_plant_acceleration'] / 1024:.1f}"
                 if c.get("size_plant_acceleration") else "", f"{rk4:.0f}", f"{rk4:.0f}"])
    total += rk4
    rows.append(["sum of the above (isolated loops)", "", "", "", "", f"{total:.0f}"])
    rows.append(["prm_controller_step alone, measured", "1", "", "", f"{step:.0f}",
                 f"{step:.0f}"])
    rows.append(["controller step then RK4 step, interleaved, measured", "1", "", "",
                 f"{period:.0f}", f"{period:.0f}"])
    for key, what in (("simulate_nolog", "prm_simulate, log = NULL"),
                      ("simulate", "prm_simulate, with the log")):
        rows.append([what, "", "", "", "", f"{c[key] / n_full:.0f}"])
    rows.append(["simulate() from Python", "", "", "", "",
                 f"{loop['sim'][config.VARIANTS[0]] / n_full * 1e9:.0f}"])
    return [f"Table 3. One simulated period in C, ns (kernel calls x {n_full} periods = "
            f"{total * n_full * 1e-9:.3f} s; L1 instruction cache {l1i_size()})", "",
            table(["component", "calls/period", "why", "code (KiB)", "ns/call", "ns/period"],
                  rows, "lrlrrr"), "",
            "code: size of the kernel's machine code (nm -S). The kernels are straight-line "
            "code, so every call streams its whole body through the instruction cache.", ""]


def table4(c: dict, alt: dict, loop: dict) -> list[str]:
    n_full = loop["n_full"]
    dx = max(abs(alt[f"final_X{i}"] - c[f"final_X{i}"]) for i in range(3))

    def code(r: dict) -> str:
        return f"{(r['size_forward_dynamics'] + r['size_regressor']) / 1024:.1f} KiB"

    rows = [["regressor kernel", f"{c['regressor']:.0f} ns", f"{alt['regressor']:.0f} ns"],
            ["forward_dynamics kernel", f"{c['forward_dynamics']:.0f} ns",
             f"{alt['forward_dynamics']:.0f} ns"],
            ["code of forward_dynamics + regressor", code(c), code(alt)],
            ["prm_controller_step", f"{c['controller_step']:.0f} ns",
             f"{alt['controller_step']:.0f} ns"],
            ["RK4 step", f"{c['rk4_step']:.0f} ns", f"{alt['rk4_step']:.0f} ns"],
            ["controller step + RK4 step, interleaved", f"{c['period']:.0f} ns",
             f"{alt['period']:.0f} ns"],
            [f"prm_simulate, {n_full} periods, with the log", f"{c['simulate'] * 1e-9:.3f} s",
             f"{alt['simulate'] * 1e-9:.3f} s"],
            ["max |X(8 s)| difference to the extension's flags", "0", f"{dx:.1e}"]]
    return ["Table 4. What if: the same standalone C program with other compiler flags "
            "(not what the extension uses)", "",
            table(["measurement", " ".join(EXT_FLAGS), "+ " + " ".join(ALT_FLAGS)], rows, "lrr"),
            "",
            "-march=native ties the build to this CPU (x86-64-v3, i.e. -mavx2 -mfma, is the "
            "portable subset); -ffp-contract=fast fuses a*b+c into FMAs, which changes "
            "rounding at the 1e-16 level, so the 1e-12 agreement tests must be re-run.", ""]


def targets(c_res: dict, kern: dict, loop: dict) -> list[str]:
    n_full, n_py = loop["n_full"], loop["py_periods"]
    py_scaled = loop["py_wall"] * n_full / n_py
    c_smc = loop["sim"][config.VARIANTS[0]]
    rows = []
    reg_c, reg_b = c_res.get("regressor"), kern["regressor"]["c_batch"]
    rows.append(["regressor in C < 1 us (C kernel loop)",
                 f"{fmt_us(reg_c)} us" if reg_c else "n/a",
                 verdict(bool(reg_c) and reg_c < T_REGRESSOR_C_NS)])
    rows.append(["regressor in C < 1 us (C checked API batch)", f"{fmt_us(reg_b)} us",
                 verdict(reg_b < T_REGRESSOR_C_NS)])
    for key, label, limit, unit in (("py_single", "single Python call", T_SINGLE_US, "us"),
                                    ("py_batch", "Python batch", T_BATCH_US, "us/state")):
        vals = {k: kern[k][key] for k in KERNELS}
        ok = [k for k, v in vals.items() if v < limit * 1e3]
        lo, hi = min(vals, key=vals.get), max(vals, key=vals.get)
        rows.append([f"{label} < {limit:g} {unit}",
                     f"{len(ok)}/{len(KERNELS)} kernels pass; {fmt_us(vals[lo])} ({lo}) .. "
                     f"{fmt_us(vals[hi])} ({hi})", verdict(len(ok) == len(KERNELS))])
    ratios = {k: kern[k]["casadi"] / kern[k]["py_single"] for k in KERNELS}
    ok = [k for k, v in ratios.items() if v >= T_CASADI_RATIO]
    lo, hi = min(ratios, key=ratios.get), max(ratios, key=ratios.get)
    rows.append([f"Python call >= {T_CASADI_RATIO:g}x faster than the casadi.Function",
                 f"{len(ok)}/{len(KERNELS)} kernels pass; {ratios[lo]:.1f}x ({lo}) .. "
                 f"{ratios[hi]:.1f}x ({hi})", verdict(len(ok) == len(KERNELS))])
    worst = max(loop["sim"], key=loop["sim"].get)
    rows.append([f"{n_full * loop['period']:g}-s closed loop < {T_SIM_S:g} s (simulate)",
                 f"{loop['sim'][worst]:.3f} s (slowest variant: {worst})",
                 verdict(loop["sim"][worst] < T_SIM_S)])
    rows.append([f">= {T_SIM_RATIO:g}x faster than the Python/CasADi loop",
                 f"{py_scaled / c_smc:.0f}x", verdict(py_scaled / c_smc >= T_SIM_RATIO)])
    c_step, py_step = c_res.get("controller_step"), loop["py_step"]
    rows.append([f"controller step < {T_STEP_US:g} us (prm_controller_step in C)",
                 f"{fmt_us(c_step)} us" if c_step else "n/a",
                 verdict(bool(c_step) and c_step < T_STEP_US * 1e3)])
    rows.append([f"controller step < {T_STEP_US:g} us (Controller.step from Python)",
                 f"{fmt_us(py_step)} us", verdict(py_step < T_STEP_US * 1e3)])
    return ["Targets", "", table(["target", "measured", "verdict"], rows, "lll")]


def goals_round_two(c_res: dict, kern: dict, loop: dict, ops: dict[str, int],
                    pin_res: dict[str, Any]) -> list[str]:
    """Issue 16's goals: measured / goal / verdict."""
    worst = max(loop["sim"], key=loop["sim"].get)
    y_ns = c_res.get("regressor")
    fd = kern["forward_dynamics"]["py_single"]
    rows = [["regressor operations", f"{ops['regressor']}", f"<= {G_Y_OPS}",
             verdict(ops["regressor"] <= G_Y_OPS)],
            ["regressor kernel in C", f"{fmt_us(y_ns)} us" if y_ns else "n/a",
             f"<= {G_Y_NS / 1e3:g} us", verdict(bool(y_ns) and y_ns <= G_Y_NS)],
            ["plant kernel operations", f"{ops['plant_acceleration']}", f"<= {G_PLANT_OPS}",
             verdict(ops["plant_acceleration"] <= G_PLANT_OPS)],
            [f"8-s closed loop (slowest variant: {worst})", f"{loop['sim'][worst]:.3f} s",
             f"<= {G_SIM_S:g} s", verdict(loop["sim"][worst] <= G_SIM_S)],
            ["Model.forward_dynamics, one state", f"{fmt_us(fd)} us", f"<= {G_FD_US:g} us",
             verdict(fd <= G_FD_US * 1e3)],
            pin_goal(pin_res),
            ["Controller.step from Python", f"{fmt_us(loop['py_step'])} us",
             f"<= {G_STEP_US:g} us", verdict(loop["py_step"] <= G_STEP_US * 1e3)],
            ["Controller.step_inputs (own buffers) from Python",
             f"{fmt_us(loop['py_step_inputs'])} us", f"<= {G_STEP_US:g} us",
             verdict(loop["py_step_inputs"] <= G_STEP_US * 1e3)]]
    return ["", "Goals of round two (issue 16)", "",
            table(["goal", "measured", "goal", "verdict"], rows, "lrrl")]


def pin_goal(pin_res: dict[str, Any]) -> list[str]:
    """The goals row of forward_dynamics against Pinocchio (Table 1b)."""
    if "ours" not in pin_res:
        return ["forward_dynamics vs Pinocchio", f"skipped: {pin_res['skipped']}",
                f">= {G_PIN_RATIO:g}x", "skipped"]
    ratio = pin_res["pin"] / pin_res["ours"]
    return [f"forward_dynamics vs Pinocchio ({pin_res['solver']}, Table 1b)", f"{ratio:.1f}x",
            f">= {G_PIN_RATIO:g}x", verdict(ratio >= G_PIN_RATIO)]


def run(model: Model, s: Settings, quick: bool = False,
        flag_sets: tuple[tuple[str, ...], ...] = (EXT_FLAGS, (*CFLAGS, *ALT_FLAGS))) -> str:
    """Every measurement on model with settings s; the report (tables and targets)."""
    cfg = model.config
    header = machine_line()
    ops = op_counts(model)
    state = source_state()
    if state:
        header += f"\nSources: {state}."
    stale = extension_stale(model)
    if stale:
        header += f"\nWARNING: {stale}"
    sym = build_model(cfg)
    inputs = make_inputs(s.n_batch)
    ctrl = trajectory_inputs(cfg, s.ctrl_rows)
    print("timing the standalone C program ...", file=sys.stderr, flush=True)
    c_all = run_c_bench(model, inputs, ctrl, s, flag_sets)
    print("timing the Python and casadi calls ...", file=sys.stderr, flush=True)
    kern = bench_kernels(model, sym.functions, inputs, s)
    print("timing Pinocchio's constrained dynamics ...", file=sys.stderr, flush=True)
    pin_res = bench_pinocchio(model, inputs, s)
    print("timing the closed loop ...", file=sys.stderr, flush=True)
    loop = bench_closed_loop(model, sym, ctrl, s)
    print("timing runs in lockstep ...", file=sys.stderr, flush=True)
    lock = bench_lockstep(model, s, quick)
    text = report(header, s, quick, c_all, kern, loop, ops, pin_res) + "\n" + "\n".join(
        lockstep_table(lock))
    if extension_stale(model) != stale or op_counts(model) != ops:
        text += ("\n\nWARNING: generated/ or the extension changed during the run: numbers mix "
                 "versions, run again")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python benchmarks/bench.py",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="few rounds, small batches, short runs (smoke test, ~15 s)")
    ap.add_argument("--config", help="robot TOML (default: robotconfig/robot.toml)")
    ap.add_argument("--no-robots", action="store_true",
                    help="leave out the table of every example robot")
    ap.add_argument("--compile-robots", action="store_true",
                    help="with --quick: compile the example robots' models that are not in the "
                         "model cache (without --quick they are always compiled, and "
                         "recompiled if older than the generator)")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    s = QUICK if args.quick else FULL
    text = run(Model(args.config), s, args.quick)
    if not args.no_robots:
        models, notes = example_models(sorted(ROBOTS.glob("*_config.toml")),
                                       compile_missing=args.compile_robots or not args.quick,
                                       check_current=not args.quick)
        print("timing every example robot ...", file=sys.stderr, flush=True)
        text += "\n" + "\n".join(robots_table(bench_robots([Model(), *models], s), s, notes))
    print(text)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"\n(benchmark took {time.perf_counter() - t_start:.0f} s; load average at the "
          f"end {load:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
