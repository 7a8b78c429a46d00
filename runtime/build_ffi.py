"""Compile generated/ into the cffi extension `runtime._prm` (API mode).

Run by `make generate` (`python -m runtime.build_ffi`) and by installing the package
(setup.py's cffi_modules); never at import. Batch loops are written here in C from the
signature table below, so a batch of states costs one call from Python.
"""

import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
SOURCES = ("prm_kernels.c", "prm.c", "prm_control.c", "prm_base.c")
# No -ffast-math: the runtime must reproduce the symbolic model to 1e-12. The strict warning
# flags are checked on generated/ by the tests; cffi's own wrapper is not pedantic-clean.
CFLAGS = ["-O2", "-std=c99", "-fno-fast-math"]

@dataclass(frozen=True)
class Batch:
    """One API function: per-row inputs, shared inputs (may be NULL), per-row outputs."""

    name: str
    rows: tuple[tuple[str, int], ...]
    shared: tuple[str, ...]
    outputs: tuple[tuple[str, int], ...]
    scalar_row: str | None = None  # a per-row scalar passed by value (pose z)

BATCHES = (
    Batch("inverse_kinematics", (("X", 3),), (), (("q", 4), ("s", 12))),
    Batch("jacobian", (("X", 3),), (), (("J0", 12),)),
    Batch("jacobian_dot_times_xdot", (("X", 3), ("Xdot", 3)), (), (("Jdot0_Xdot", 4),)),
    Batch("pose_from_rotation", (("R", 9),), (), (("X", 3),), scalar_row="z"),
    Batch("mass_matrix", (("X", 3),), ("theta",), (("M", 9),)),
    Batch("coriolis", (("X", 3), ("Xdot", 3)), ("theta",), (("C", 9),)),
    Batch("gravity", (("X", 3),), ("theta", "wrench"), (("N", 3),)),
    Batch("bias", (("X", 3), ("Xdot", 3)), ("theta", "wrench"), (("h", 3),)),
    Batch("forward_dynamics", (("X", 3), ("Xdot", 3), ("F_X", 3)), ("theta", "wrench"),
          (("Xddot", 3),)),
    Batch("regressor", (("X", 3), ("Xdot", 3), ("Xdot_r", 3), ("Xddot_r", 3)), (),
          (("Y", 108),)),
    Batch("actuator_forces", (("X", 3), ("F_X", 3)), (), (("tau_a", 4), ("cond", 1))),
    Batch("base_regressor", (("X", 3), ("Xdot", 3), ("Xdot_r", 3), ("Xddot_r", 3)), (),
          (("Y_b", 54),)),
)

def _batch_c(b: Batch) -> tuple[str, str]:
    params = ["const prm_model *model", "long n"]
    params += [f"const prm_real *{name}" for name, _ in b.rows]
    if b.scalar_row:
        params.append(f"const prm_real *{b.scalar_row}")
    params += [f"const prm_real *{name}" for name in b.shared]
    params += [f"prm_real *{name}" for name, _ in b.outputs]
    params.append("long *failed_row")
    decl = f"int prm_batch_{b.name}({', '.join(params)})"
    args = ["model"] + [f"{name} + {size} * i" for name, size in b.rows]
    if b.scalar_row:
        args.append(f"{b.scalar_row}[i]")
    args += list(b.shared)
    args += [f"{name} + {size} * i" for name, size in b.outputs]
    body = (f"{decl}\n{{\n    long i;\n    for (i = 0; i < n; ++i) {{\n"
            f"        int status = prm_{b.name}({', '.join(args)});\n"
            "        if (status != PRM_OK) { *failed_row = i; return status; }\n"
            "    }\n    *failed_row = -1;\n    return PRM_OK;\n}\n")
    return decl + ";", body

CDEF_TYPES = """
typedef double prm_real;
typedef struct {
    prm_real alpha_max, cond_max, stroke_min, stroke_max, fk_tolerance, fk_residual_max;
    int fk_max_iterations;
} prm_limits;
typedef struct { prm_real theta[36]; prm_limits limits; } prm_model;
typedef struct { int iterations; prm_real residual; } prm_fk_info;
prm_model prm_model_default(void);
const char *prm_status_string(int status);
const char *prm_binding_geometry_hash(void);
int prm_base_parameters(const prm_model *model, const prm_real *theta, prm_real *beta);
int prm_forward_kinematics(const prm_model *model, const prm_real q[4], const prm_real X0[3],
                           prm_real X[3], prm_fk_info *info);
int prm_batch_forward_kinematics(const prm_model *model, long n, const prm_real *q,
                                 const prm_real *X0, prm_real *X, int *iterations,
                                 prm_real *residual, int *statuses);

typedef struct {
    prm_real P[3], Q[3], K[3], Lambda[3];
    prm_real rho, delta, s_min;
    prm_real Gamma[36];
    prm_real dt;
    int variant;
    int epsddot;
} prm_controller_params;
typedef struct {
    prm_real int_eps[3];
    prm_real theta_hat[36];
    prm_real Xdot_prev[3];
    int has_prev;
} prm_controller_state;
typedef struct { prm_real e[3], eps[3], e_star[3], S[3], u[3]; } prm_controller_signals;
typedef struct { prm_real offset[3], amplitude[3], omega[3]; } prm_trajectory;
typedef struct {
    long n_steps;
    prm_real noise;
    unsigned long long seed;
    prm_real force_max;
    long log_every;
} prm_sim_settings;
typedef struct {
    long capacity, count;
    prm_real *t, *X, *Xdot, *X_d, *e, *eps, *e_star, *S, *u, *q, *q_d, *tau_a, *tau_a_d;
    prm_real *theta_hat;
} prm_log;
typedef struct { int status; long step; prm_real t; prm_real X[3], Xdot[3]; } prm_sim_result;
int prm_controller_init(const prm_controller_params *params, const prm_real theta_hat0[36],
                        prm_controller_state *state);
int prm_controller_step(const prm_model *model, const prm_controller_params *params,
                        prm_controller_state *state, const prm_real X[3], const prm_real Xdot[3],
                        const prm_real X_d[3], const prm_real Xdot_d[3], const prm_real Xddot_d[3],
                        prm_real tau_a[4], prm_controller_signals *signals);
void prm_trajectory_eval(const prm_trajectory *traj, prm_real t, prm_real X_d[3],
                         prm_real Xdot_d[3], prm_real Xddot_d[3]);
double prm_random_uniform(unsigned long long *state);
int prm_simulate(const prm_model *model, const prm_controller_params *params,
                 prm_controller_state *state, const prm_trajectory *traj,
                 const prm_sim_settings *settings, const prm_real X0[3], const prm_real Xdot0[3],
                 prm_log *log, prm_sim_result *result);
"""

FK_BATCH = """
const char *prm_binding_geometry_hash(void) { return PRM_GEOMETRY_HASH; }

/* Forward kinematics reports every row's status: one failed row does not stop the batch. */
int prm_batch_forward_kinematics(const prm_model *model, long n, const prm_real *q,
                                 const prm_real *X0, prm_real *X, int *iterations,
                                 prm_real *residual, int *statuses)
{
    long i;
    int worst = PRM_OK;
    for (i = 0; i < n; ++i) {
        prm_fk_info info;
        statuses[i] = prm_forward_kinematics(model, q + 4 * i, X0 + 3 * i, X + 3 * i, &info);
        iterations[i] = info.iterations;
        residual[i] = info.residual;
        if (statuses[i] != PRM_OK && worst == PRM_OK) worst = statuses[i];
    }
    return worst;
}
"""

def make_ffi(root: Path | None = None) -> FFI:
    """The FFI builder; source paths relative to the repository (setuptools) or under root."""
    decls, bodies = zip(*(_batch_c(b) for b in BATCHES))
    ffi = FFI()
    ffi.cdef(CDEF_TYPES + "\n".join(decls))
    # setuptools refuses absolute source paths; cffi's compile() runs in its tmpdir.
    prefix = f"{root}/" if root is not None else ""
    sources = [f"{prefix}generated/{s}" for s in SOURCES if (GENERATED / s).exists()]
    ffi.set_source(
        "runtime._prm",
        '#include "prm_control.h"\n#include "prm_base.h"\n' + "\n".join(bodies) + FK_BATCH,
        sources=sources,
        include_dirs=[f"{prefix}generated"],
        extra_compile_args=CFLAGS,
        libraries=["m"],
    )
    return ffi

def ffibuilder() -> FFI:
    """For setup.py's cffi_modules (a function, so importing this module stays cheap)."""
    return make_ffi()

def main() -> int:
    for stale in (ROOT / "runtime").glob("_prm*.so"):  # one extension, never a stale twin
        stale.unlink()
    tmp = ROOT / "build" / "cffi"  # intermediate C and object files stay out of the tree
    built = Path(make_ffi(ROOT).compile(tmpdir=str(tmp), verbose=False))
    target = ROOT / "runtime" / built.name
    shutil.copyfile(built, target)
    print(f"built {target.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
