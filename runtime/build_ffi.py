"""Compile generated/ into the cffi extension `runtime._prm` (API mode).

Run by `make generate` (`python -m runtime.build_ffi`) and by installing the package
(setup.py's cffi_modules); never at import. Batch loops are written here in C from the
signature table below, so a batch of states costs one call from Python.
"""

import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
SOURCES = ("prm_kernels.c", "prm.c", "prm_control.c")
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

HEADERS = ("prm.h", "prm_control.h", "prm_base.h")

# Declarations the binding adds on top of the headers.
CDEF_EXTRA = """
const char *prm_binding_geometry_hash(void);
int prm_batch_forward_kinematics(const prm_model *model, long n, const prm_real *q,
                                 const prm_real *X0, prm_real *X, int *iterations,
                                 prm_real *residual, int *statuses);
"""


def header_cdef(real: str = "double") -> str:
    """The cdef, read from generated/'s headers, so the C API is declared in one place.

    cffi parses plain declarations and integer #defines; comments, include guards, the
    C++ guards and the other preprocessor lines are dropped, and the integer constants of
    the headers (PRM_N_THETA, PRM_TRAJ_MAX_TERMS, ...) stay #defines.
    """
    parts = [f"typedef {real} prm_real;"]  # "float" for a -DPRM_SINGLE build
    for name in ("prm_config.h",) + HEADERS:
        path = GENERATED / name
        if not path.exists():
            continue
        text = path.read_text()
        # Integer constants (sizes) survive as #defines, which cffi understands.
        parts += [f"#define {k} {v}" for k, v in
                  re.findall(r"^#define (PRM_\w+) (\d+)\s*(?:/\*.*)?$", text, flags=re.M)]
        if name == "prm_config.h":
            continue
        text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        text = re.sub(r"#ifdef __cplusplus.*?#endif", "", text, flags=re.S)
        lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
        parts.append("\n".join(lines))
    return "\n".join(parts)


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
    ffi.cdef(header_cdef() + CDEF_EXTRA + "\n".join(decls))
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
