"""Operation counts of every emitted kernel of the example robots (examples/robots/*.toml),
as the emitter writes them into the generated headers (codegen.emit_c.emit_kernel).

Usage: python benchmarks/op_counts.py [robot ...]   (default: every example robot)
Prints one row per kernel and one column per robot, then the divisions of each kernel in
CasADi's algorithm and as emitted (divisions by one denominator share its reciprocal);
building the models takes seconds each.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from prm_sync.codegen import description, emit_c, pipeline
from prm_sync.codegen.emit_c import emit_kernel

ROBOTS = Path(__file__).resolve().parent.parent / "examples" / "robots"
KERNELS = ("inverse_kinematics", "jacobian", "jacobian_dot_times_xdot", "mass_matrix",
           "coriolis", "gravity", "bias", "forward_dynamics", "regressor", "actuator_forces",
           "plant_acceleration", "base_regressor", "regressor_products",
           "base_regressor_products")


def op_counts(path: Path) -> tuple[dict[str, int], dict[str, str]]:
    """{kernel: operations as emitted}, {kernel: "divisions in CasADi's algorithm -> emitted"}."""
    model = pipeline.build(description.load(path))
    pipeline.base(model)
    ops, divs = {}, {}
    for name in KERNELS:
        if name not in model.functions:
            continue
        emitted = emit_kernel(model[name])
        emit_c.SHARE_RECIPROCALS = False
        try:
            plain = emit_kernel(model[name])
        finally:
            emit_c.SHARE_RECIPROCALS = True
        ops[name] = emitted.op_total
        divs[name] = f"{plain.ops['div']} -> {emitted.ops['div']}"
    return ops, divs


def main(argv: list[str]) -> None:
    names = argv or sorted(p.stem for p in ROBOTS.glob("*.toml")
                           if not p.stem.endswith("_config"))  # descriptions only
    table, divisions = {}, {}
    for name in names:
        t0 = time.perf_counter()
        table[name], divisions[name] = op_counts(ROBOTS / f"{name}.toml")
        print(f"# {name}: built in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    for title, cells in (("operations", table), ("divisions", divisions)):
        print(f"\n{title}\n\n| kernel | " + " | ".join(names) + " |")
        print("|---|" + "---|" * len(names))
        for k in KERNELS:
            if any(k in cells[n] for n in names):
                print(f"| {k} | " + " | ".join(str(cells[n].get(k, "-")) for n in names) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
