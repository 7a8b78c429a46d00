"""`python -m codegen [--config robot.toml] [--out generated]`: emit the C model."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import robotconfig

from .generate import generate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codegen", description=__doc__)
    parser.add_argument("--config", type=Path, default=None,
                        help="robot configuration TOML (default: robotconfig/robot.toml)")
    parser.add_argument("--out", type=Path, default=Path("generated"),
                        help="output directory (default: generated)")
    args = parser.parse_args(argv)
    try:
        cfg = robotconfig.load(args.config)
    except robotconfig.ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    kernels = generate(cfg, args.out)
    elapsed = time.perf_counter() - start
    for k in kernels:
        print(f"  {k.name:32s} {k.op_total:6d} ops  {k.n_temps:4d} temporaries")
    print(f"wrote {args.out}/ in {elapsed:.2f} s (geometry hash {cfg.geometry_hash()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
