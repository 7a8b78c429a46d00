"""Command line: `python -m runtime demo` (more subcommands are added as the project grows)."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

import robotconfig

GENERATED = Path(__file__).resolve().parent.parent / "generated"


def op_counts() -> dict[str, int]:
    """Operation counts of the generated kernels, read from their header."""
    text = (GENERATED / "prm_kernels.h").read_text()
    return {m[1].lower(): int(m[2]) for m in re.finditer(r"#define PRM_K_(\w+)_OPS (\d+)", text)}


def cmd_demo(args: argparse.Namespace) -> int:
    from .model import Model

    model = Model(args.config)
    X = np.array([model.config.trajectory.offset[0], 0.0, 0.0])
    np.set_printoptions(precision=6, suppress=True)
    q, _ = model.inverse_kinematics(X)
    print(f"home pose X = {X.tolist()} (z, alpha, beta)")
    print(f"limb lengths q = {q}")
    print(f"J0 =\n{model.jacobian(X)}")
    print(f"M =\n{model.mass_matrix(X)}")
    print(f"N = {model.gravity(X)}")
    print("operation counts of the generated kernels:")
    for name, ops in op_counts().items():
        print(f"  {name:28s} {ops:6d}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m runtime")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="print the model at the home pose")
    demo.add_argument("--config", type=Path, default=None, help="robot configuration TOML")
    demo.set_defaults(func=cmd_demo)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (robotconfig.ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
