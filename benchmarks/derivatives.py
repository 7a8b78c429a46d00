"""Benchmark: the derivative kernels beside Pinocchio's constrained-dynamics derivatives.

Run from the repository: ``python benchmarks/derivatives.py [--quick]``. Not part of the
installed package (it imports casadi and prm_sync.codegen, and needs pin).

For the built-in 2RPU-2SPR and the 6-UPS of examples/robots/, each generated with the
derivative kernels (``generate(cfg, DIR, derivatives=True)``, as ``prm-sync generate
--derivatives``) and compiled at -O2 with the baseline (x86-64) kernels only, no run-time
dispatch to the x86-64-v3 build (kept under build/bench-models/, one directory per digest
of what the extension is built from), prints
side by side, at the same random states (`prm_sync.codegen.verify_derivatives.states`):

- ours, C: ``prm_batch_forward_dynamics_derivatives`` over the states in one cffi call (the
  checked C function per state: checks, M, h, the Cholesky factor and M^-1, the kernel of the
  Jacobians of the inverse dynamics, the two products with -M^-1), per state;
- ours, Python: ``Model.forward_dynamics_derivatives`` of one state;
- Pinocchio's derivative call, ``pinocchio.computeConstraintDynamicsDerivatives`` (called
  from Python, C++ inside), at data prepared by ``constraintDynamics`` for the state, per
  state; and the pair ``constraintDynamics`` + ``computeConstraintDynamicsDerivatives`` (what
  a state costs: the derivatives need the forward pass). Both on the kinematic tree with loop
  closures of prm_sync.codegen.verify with the proximal settings of verify_derivatives (the
  ones with which its derivatives, mapped to the task coordinates, agree with ours to 1e-8;
  the agreement is checked here and printed). Pinocchio gives d qddot / d(q, v, tau) of the
  tree (nv coordinates); the mapping to the task coordinates is not timed.

Times are medians over rounds of CPU time (time.process_time_ns: the machine may be shared
and loaded), rounds round-robin over the tasks; each round at least --round-ms.
"""

from __future__ import annotations

import argparse
import gc
import hashlib
import itertools
import shutil
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from prm_sync import Model, build_ffi, config, library
from prm_sync.codegen import generate, verify, verify_derivatives

ROOT = Path(__file__).resolve().parent.parent
STORE = ROOT / "build" / "bench-models"
ROBOTS = {"2RPU-2SPR": None, "6-UPS": ROOT / "examples" / "robots" / "6ups_config.toml"}


def derivative_model(cfg: config.RobotConfig, label: str) -> tuple[Model, Any]:
    """(Model, symbolic model) generated with the derivative kernels, compiled once."""
    built = generate.build(cfg, derivatives=True)
    files, _ = generate.render(cfg, built)
    h = hashlib.sha256()
    for key in sorted(files):
        h.update(files[key].encode())
    for src in sorted(build_ffi.C_DIR.glob("*.[ch]")):
        h.update(src.read_bytes())
    h.update(repr(build_ffi.CFLAGS).encode())
    slug = label.lower().replace("-", "")
    out = STORE / f"{slug}-{h.hexdigest()[:16]}"
    if not list(out.glob("_prm_*.so")):
        for stale in STORE.glob(f"{slug}-*"):
            shutil.rmtree(stale, ignore_errors=True)
        out.mkdir(parents=True, exist_ok=True)
        for key, text in files.items():
            (out / key).write_text(text)
        print(f"compiling {label} with the derivative kernels into {out} ...", flush=True)
        library.compile_model(out, dispatch=False)  # -O2, the baseline kernels only
    return Model(cfg, library=out), built[1]


def cpu_medians(tasks: dict[str, tuple[Callable[[], object], int]], rounds: int,
                round_ns: int) -> dict[str, float]:
    """{key: median over rounds of CPU ns per item} for tasks {key: (run, items per run)}."""
    reps = {}
    for key, (run, _) in tasks.items():
        run()
        t0 = time.process_time_ns()
        run()
        reps[key] = max(1, -(-round_ns // max(time.process_time_ns() - t0, 1)))
    samples: dict[str, list[float]] = {key: [] for key in tasks}
    gc.disable()
    try:
        for _ in range(rounds):
            for key, (run, per_run) in tasks.items():
                k = reps[key]
                t0 = time.process_time_ns()
                for _ in itertools.repeat(None, k):
                    run()
                samples[key].append((time.process_time_ns() - t0) / (k * per_run))
    finally:
        gc.enable()
    return {key: statistics.median(v) for key, v in samples.items()}


def bench_robot(label: str, cfg: config.RobotConfig, n: int, rounds: int,
                round_ns: int) -> dict[str, Any]:
    model, sym = derivative_model(cfg, label)
    import pinocchio as pin

    X, Xdot, tau_a = verify_derivatives.states(sym.description, n, seed=3)
    F = np.einsum("nqx,nq->nx", model.jacobian(X), tau_a)
    ref = verify_derivatives.TaskDerivatives(sym, verify.PinocchioReference(sym))
    # agreement at every state (the reference's mapping to task coordinates, untimed)
    worst = 0.0
    for x, xd, f, t in zip(X, Xdot, F, tau_a):
        dX, dXdot, dF, Xddot = model.forward_dynamics_derivatives(x, xd, f)
        p_Xddot, p_dX, p_dXdot, p_dtau = ref(x, xd, t)
        dX_tau, dtau = ref.task_at_fixed_forces(x, t, dX, dF)
        for a, b in ((Xddot, p_Xddot), (dX_tau, p_dX), (dXdot, p_dXdot), (dtau, p_dtau)):
            worst = max(worst, float(np.abs(a - b).max() / np.abs(b).max()))
    pm, data, models, datas, prox = ref.ref.model, ref.data, ref.models, ref.datas, ref.settings
    trees = [ref.tree(x, xd, t) for x, xd, t in zip(X, Xdot, tau_a)]
    iters = []
    for q, v, tau in trees:
        pin.constraintDynamics(pm, data, q, v, tau, models, datas, prox)
        iters.append(prox.iter)

    ffi, lib = model.ffi, model.lib
    nx = model.n_x
    Xc, Xdotc, Fc = (np.ascontiguousarray(a, float) for a in (X, Xdot, F))
    outs = [np.empty((n, nx, nx)) for _ in range(3)] + [np.empty((n, nx))]
    failed = ffi.new("long *")
    ptrs = [ffi.from_buffer("double[]", a) for a in (Xc, Xdotc, Fc)]
    out_ptrs = [ffi.from_buffer("double[]", a) for a in outs]
    batch = lib.prm_batch_forward_dynamics_derivatives

    def ours_c() -> None:
        if batch(model.c_model, n, *ptrs, ffi.NULL, ffi.NULL, *out_ptrs, failed) != 0:
            raise RuntimeError("prm_batch_forward_dynamics_derivatives failed")

    one = model.forward_dynamics_derivatives
    args = list(zip(X, Xdot, F))

    def ours_py() -> None:
        for a in args:
            one(*a)

    forward, derivs = pin.constraintDynamics, pin.computeConstraintDynamicsDerivatives
    q0, v0, tau0 = trees[0]

    def pin_derivs() -> None:  # the derivative call alone, at the data of one state
        derivs(pm, data, models, datas, prox)

    def pin_both() -> None:
        for q, v, tau in trees:
            forward(pm, data, q, v, tau, models, datas, prox)
            derivs(pm, data, models, datas, prox)

    forward(pm, data, q0, v0, tau0, models, datas, prox)
    t = cpu_medians({"ours_c": (ours_c, n), "ours_py": (ours_py, n),
                     "pin_derivs": (pin_derivs, 1), "pin_both": (pin_both, n)},
                    rounds, round_ns)
    return {"label": label, "n_x": nx, "nv": pm.nv, "worst": worst,
            "iters": (min(iters), max(iters)), "ops": model.library.meta.OPS[
                "forward_dynamics_derivatives"], **t}


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="8 states, 5 rounds of 20 ms "
                   "(default: 32 states, 15 rounds of 100 ms)")
    a = p.parse_args(argv)
    n, rounds, round_ns = (8, 5, 20_000_000) if a.quick else (32, 15, 100_000_000)
    try:
        import pinocchio
    except ImportError:
        print("error: needs pin (Pinocchio): pip install 'prm-sync[dev]'", file=sys.stderr)
        return 2
    results = [bench_robot(label, config.load(path), n, rounds, round_ns)
               for label, path in ROBOTS.items()]
    s = verify_derivatives
    print(f"\nForward-dynamics derivatives (dXddot/dX, dXddot/dXdot, dXddot/dF): median CPU "
          f"time per state, {n} states, {rounds} rounds; pin {pinocchio.__version__}, proximal "
          f"accuracy {s.ACCURACY:g}, mu {s.MU:g}, at most {s.ITERATIONS} iterations. The "
          "machine may be loaded (CPU time, not wall).\n")
    rows = [["robot", "n_x / tree nv", "kernel ops", "ours C (batch)", "ours Python (1 state)",
             "pin derivative call", "pin forward + derivatives", "pin derivs / ours C",
             "max rel. diff (task coords)", "pin iterations"]]
    for r in results:
        rows.append([r["label"], f"{r['n_x']} / {r['nv']}", str(r["ops"]),
                     f"{r['ours_c'] / 1e3:.2f} us", f"{r['ours_py'] / 1e3:.2f} us",
                     f"{r['pin_derivs'] / 1e3:.2f} us", f"{r['pin_both'] / 1e3:.2f} us",
                     f"{r['pin_derivs'] / r['ours_c']:.1f}x", f"{r['worst']:.1e}",
                     f"{r['iters'][0]}-{r['iters'][1]}"])
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for k, row in enumerate(rows):
        print("| " + " | ".join(c.ljust(w) for c, w in zip(row, widths)) + " |")
        if k == 0:
            print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
