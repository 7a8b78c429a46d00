"""Time the dynamics kernels of the 2RPU-2SPR: the hand-written model (tests/reference) against
the description-built body-frame form (codegen.pipeline, codegen.dynamics), compiled standalone.

Both sets are emitted by codegen.emit_c into one temporary directory (prefixes prm_old_ and
prm_new_), compiled with the extension's flags (prm_sync.build_ffi.CFLAGS) into a small C
program that calls every kernel over the same batch of workspace states, ROUNDS times, and
prints the median ns per call of each. The kernels are in their own translation unit, so none
is inlined into the loop. Usage: python benchmarks/kernel_timing.py [rounds]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from prm_sync import build_ffi, config
from prm_sync.codegen import base_parameters, description, pipeline
from prm_sync.codegen.emit_c import emit_kernel

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "reference"))  # the tests' hand-written model
from handwritten_model import build_model  # noqa: E402

KERNELS = ("jacobian", "jacobian_dot_times_xdot", "actuator_forces", "mass_matrix", "coriolis",
           "bias", "forward_dynamics",
           "regressor", "base_regressor", "plant_acceleration")
NEW_ONLY = ("regressor_products",)
N_STATES = 256

MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "kernels.h"
#define N %(n)d
static prm_real in_data[%(n_in)d][N * %(width)d], out_data[N * %(out_width)d];
static double sink;
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t);
                          return t.tv_sec * 1e9 + t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a,
    y = *(const double *)b; return (x > y) - (x < y); }
int main(int argc, char **argv)
{
    int rounds = argc > 1 ? atoi(argv[1]) : 200, r, k;
    long i;
    double *t = malloc(sizeof(double) * rounds);
    FILE *f = fopen(argv[2], "rb");
    for (k = 0; k < %(n_in)d; ++k)
        if (fread(in_data[k], sizeof(prm_real), N * %(width)d, f) != N * %(width)d) return 2;
    fclose(f);
%(calls)s
    printf("checksum %%g\n", sink);
    return 0;
}
"""

CALL = r"""    for (r = 0; r < rounds; ++r) {
        double t0 = now();
        for (i = 0; i < N; ++i) %(call)s;
        t[r] = (now() - t0) / N;
        sink += out_data[0];
    }
    qsort(t, rounds, sizeof(double), cmp);
    printf("%(label)s %%.1f\n", t[rounds / 2]);
"""


def main(argv: list[str]) -> None:
    rounds = int(argv[0]) if argv else 200
    cfg = config.load()
    old = build_model(cfg)
    base_parameters.add_functions(old, base_parameters.compute(old["regressor"]))
    desc = description.load(ROOT / "examples" / "robots" / "2rpu_2spr.toml")
    new = pipeline.build(desc)
    pipeline.base(new)

    # Inputs: X in the workspace, theta the robot's, everything else standard normal; slot k
    # of in_data is the k-th input of a kernel (all kernels start with X).
    rng = np.random.default_rng(1)
    width = 36
    X = pipeline.workspace_states(desc, N_STATES, 2)
    data = np.zeros((6, N_STATES, width))
    data[0, :, :3] = X
    for k in range(1, 6):
        data[k] = rng.normal(size=(N_STATES, width))
    theta = np.asarray(desc.theta())

    kernels, calls = [], []
    out_width = 0
    for tag, model, names in (("old", old, KERNELS), ("new", new, KERNELS + NEW_ONLY)):
        for name in names:
            f = model[name]
            kernel = emit_kernel(f, prefix=f"prm_{tag}_")
            kernels.append(kernel)
            args = []
            for j in range(f.n_in()):
                if f.name_in(j) in ("theta", "beta"):
                    args.append("theta_c")
                else:
                    args.append(f"in_data[{j}] + {width} * i")
            offset = 0
            for j in range(f.n_out()):
                size = f.size_out(j)[0] * f.size_out(j)[1]
                args.append(f"out_data + {offset}")
                offset += size
            out_width = max(out_width, offset)
            calls.append(CALL % {"call": f"{kernel.name}({', '.join(args)})",
                                 "label": f"{tag} {name} {kernel.op_total}"})
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        header = ['#include "prm_real.h"'] + [k.declaration for k in kernels]
        (tmp / "kernels.h").write_text("\n".join(header) + "\n")
        (tmp / "kernels.c").write_text('#include "kernels.h"\n'
                                       + "\n".join(k.definition for k in kernels))
        theta_c = ("static const prm_real theta_c[] = {"
                   + ", ".join(repr(float(v)) for v in theta) + "};\n")
        main_c = MAIN % {"n": N_STATES, "n_in": 6, "width": width,
                         "out_width": max(out_width, 1), "calls": "\n".join(calls)}
        main_c = main_c.replace('#include "kernels.h"\n', '#include "kernels.h"\n' + theta_c)
        (tmp / "main.c").write_text(main_c)
        (tmp / "in.bin").write_bytes(data.astype(np.float64).tobytes())
        exe = tmp / "bench"
        subprocess.run(["gcc", *build_ffi.CFLAGS, f"-I{build_ffi.C_DIR}", "-o", str(exe),
                        str(tmp / "main.c"), str(tmp / "kernels.c"), "-lm"], check=True)
        out = subprocess.run([str(exe), str(rounds), str(tmp / "in.bin")], check=True,
                             capture_output=True, text=True).stdout
    rows = {}
    for line in out.splitlines():
        parts = line.split()
        if parts[0] in ("old", "new"):
            rows.setdefault(parts[1], {})[parts[0]] = (int(parts[2]), float(parts[3]))
    print(f"2RPU-2SPR kernels, median ns per call over {rounds} rounds of {N_STATES} states "
          f"(gcc {' '.join(build_ffi.CFLAGS)})")
    print("| kernel | ops before | ns before | ops after | ns after |")
    print("|---|---|---|---|---|")
    for name, r in rows.items():
        o = r.get("old", ("-", float("nan")))
        n = r["new"]
        print(f"| {name} | {o[0]} | {o[1]:.0f} | {n[0]} | {n[1]:.0f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
