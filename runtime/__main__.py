"""Command line: `python -m runtime {model,simulate,figures,demo}`."""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

import robotconfig
from robotconfig import VARIANTS

NOISE_LEVELS = [5.0, 10.0, 40.0]  # paper Fig. 15
NOISE_CONTROLLER = "high_frequency"
GENERATED = Path(__file__).resolve().parent.parent / "generated"


def op_counts() -> dict[str, int]:
    """Operation counts of the generated kernels, read from their header."""
    text = (GENERATED / "prm_kernels.h").read_text()
    return {m[1].lower(): int(m[2]) for m in re.finditer(r"#define PRM_K_(\w+)_OPS (\d+)", text)}


def cmd_model(args: argparse.Namespace) -> int:
    from .model import Model

    model = Model(args.config)
    X = np.array([model.config.trajectory.offset[0], 0.0, 0.0])
    np.set_printoptions(precision=6, suppress=True)
    q, _ = model.inverse_kinematics(X)
    print(f"home pose X = {X.tolist()} (z, alpha, beta)")
    print(f"limb lengths q = {q}")
    print(f"J0 =\n{model.jacobian(X) + 0.0}")
    print(f"M =\n{model.mass_matrix(X) + 0.0}")
    print(f"N = {model.gravity(X) + 0.0}")
    print("operation counts of the generated kernels:")
    for name, ops in op_counts().items():
        print(f"  {name:28s} {ops:6d}")
    return 0


def _run_all(args: argparse.Namespace, variants: list[str], noise_levels: list[float]):
    """Run the scenario for each controller and the noise study, with progress lines."""
    from .model import Model
    from .simulation import LABELS, simulate

    model = Model(args.config)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(v, None) for v in variants] + [(NOISE_CONTROLLER, n) for n in noise_levels]
    results, noise_runs = {}, {}
    for k, (variant, noise) in enumerate(jobs, 1):
        what = LABELS[variant] + (f", noise {noise:g}" if noise is not None else "")
        print(f"[{k}/{len(jobs)}] simulating {what} ...", end=" ", flush=True)
        start = time.perf_counter()
        kwargs = {} if args.duration is None else {"duration": args.duration}
        r = simulate(model, variant=variant, noise=noise if noise is not None else args.noise,
                     seed=args.seed, **kwargs)
        print(f"{time.perf_counter() - start:.2f} s, {r.reason}")
        if noise is None:
            results[variant] = r
            r.save(out / f"{variant}.npz")
        else:
            noise_runs[noise] = r
            r.save(out / f"noise_{noise:g}.npz")
    return results, noise_runs


def _summarize(results: dict, noise_runs: dict, out: Path) -> int:
    from .report import format_table, write_csv

    runs = list(results.values()) + list(noise_runs.values())
    for r in results.values():
        print()
        if r.t.size:
            print(format_table(r))
        else:  # stopped in its first period: nothing was logged to summarize
            print(f"{r.label}: {r.reason}\n  (no samples logged)")
    write_csv([r for r in runs if r.t.size], out / "summary.csv")
    print(f"\nwrote {out / 'summary.csv'}")
    failed = [r for r in runs if not r.ok]
    for r in failed:
        print(f"error: {r.label} (noise {r.noise:g}) stopped early ({r.status_name}): "
              f"{r.reason}", file=sys.stderr)
    return 1 if failed else 0


def cmd_simulate(args: argparse.Namespace) -> int:
    variants = list(VARIANTS) if args.controller == "all" else [args.controller]
    results, _ = _run_all(args, variants, [])
    return _summarize(results, {}, args.out)


def cmd_figures(args: argparse.Namespace) -> int:
    from .figures import draw_all
    from .simulation import SimulationResult

    results = {v: SimulationResult.load(args.out / f"{v}.npz") for v in VARIANTS
               if (args.out / f"{v}.npz").exists()}
    noise_runs = {n: SimulationResult.load(args.out / f"noise_{n:g}.npz") for n in NOISE_LEVELS
                  if (args.out / f"noise_{n:g}.npz").exists()}
    missing = [v for v in VARIANTS if v not in results]
    missing_noise = [n for n in NOISE_LEVELS if n not in noise_runs]
    if missing or missing_noise:
        more, more_noise = _run_all(args, missing, missing_noise)
        results.update(more)
        noise_runs.update(more_noise)
    paths = draw_all(results, noise_runs, args.out)
    for p in paths:
        print(f"wrote {p}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .figures import draw_all
    from .report import check_claims

    cmd_model(args)
    print()
    results, noise_runs = _run_all(args, list(VARIANTS), NOISE_LEVELS)
    status = _summarize(results, noise_runs, args.out)
    print("\nThe paper's claims in this simulation:")
    for line in check_claims(results, noise_runs):
        print(f"  {line}")
    paths = draw_all(results, noise_runs, args.out)
    print(f"\nwrote {len(paths)} figures into {args.out}/")
    return status


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import cli_sweep

    return cli_sweep(args)


def cmd_sweep_figures(args: argparse.Namespace) -> int:
    from .sweep import cli_figures

    return cli_figures(args)


def cmd_identify(args: argparse.Namespace) -> int:
    from . import identification
    from .model import Model

    model = Model(args.config)
    result = identification.identify_log(model, args.log, weights=args.weights)
    print(result.table(identification.base_parameters(model.theta)))
    return 0


def cmd_adaptation(args: argparse.Namespace) -> int:
    from .model import Model
    from .report import compare_adaptation

    print(compare_adaptation(Model(args.config), trajectory=args.trajectory, noise=args.noise))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m runtime")
    sub = parser.add_subparsers(dest="command", required=True)

    def add(name: str, func, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_)
        p.add_argument("--config", type=Path, default=None, help="robot configuration TOML")
        p.add_argument("--out", type=Path, default=Path("results"),
                       help="directory for results and figures (default: results)")
        p.add_argument("--duration", type=float, default=None, help="seconds (default: config)")
        p.add_argument("--seed", type=int, default=None, help="disturbance seed (default: config)")
        p.add_argument("--noise", type=float, default=None,
                       help="disturbance amplitude (default: config)")
        p.set_defaults(func=func)
        return p

    add("model", cmd_model, "print the model at the home pose")
    sim = add("simulate", cmd_simulate, "run the paper scenario, save .npz and summary.csv")
    sim.add_argument("--controller", choices=(*VARIANTS, "all"), default="all")
    add("figures", cmd_figures, "draw the paper's Figures 9-18 (runs what is missing)")
    add("demo", cmd_demo, "model, all three controllers, noise study, summary and figures")
    adapt = sub.add_parser("adaptation", help="36 standard vs 18 base adapted parameters")
    adapt.add_argument("--config", type=Path, default=None, help="robot configuration TOML")
    adapt.add_argument("--trajectory", type=Path, default=None,
                       help="a trajectory file (default: the configured trajectory)")
    adapt.add_argument("--noise", type=float, default=None, help="disturbance amplitude")
    adapt.set_defaults(func=cmd_adaptation)
    ident = sub.add_parser("identify", help="least-squares base parameters from a logged run")
    ident.add_argument("log", type=Path, help=".npz or .csv with X, Xdot, [Xddot,] F_X or tau_a")
    ident.add_argument("--config", type=Path, default=None, help="robot configuration TOML")
    ident.add_argument("--weights", type=float, nargs=3, default=None,
                       help="weights of the z, alpha, beta rows (default 1 1 1)")
    ident.set_defaults(func=cmd_identify)
    sweep = sub.add_parser("sweep", help="robustness sweep / Monte-Carlo study on Dask")
    sweep.add_argument("spec", type=Path, help="sweep spec TOML (e.g. examples/sweep_noise.toml)")
    sweep.add_argument("--out", type=Path, default=Path("results/sweep.csv"),
                       help="results table, appended to (default: results/sweep.csv)")
    sweep.add_argument("--scheduler", default=None,
                       help="tcp://HOST:PORT of a running Dask scheduler (default: local cluster)")
    sweep.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: one per core; 0: no Dask)")
    sweep.add_argument("--retry-errors", action="store_true",
                       help='run again the runs whose row has status "error"')
    sweep.add_argument("--series", type=Path, default=None,
                       help="also save every new run's time series as DIR/<run_id>.npz "
                            "(SimulationResult.load reads it)")
    sweep.set_defaults(func=cmd_sweep)
    sweep_fig = sub.add_parser("sweep-figures", help="metric-versus-setting plots of a sweep")
    sweep_fig.add_argument("table", type=Path, help="sweep table (CSV)")
    sweep_fig.add_argument("--out", type=Path, default=Path("results/sweep"),
                           help="directory for the PNGs (default: results/sweep)")
    sweep_fig.add_argument("--metric", action="append", default=None,
                           help="table column to plot (repeatable; default: RMS e_z, e_alpha, "
                                "eps_2, force error 1 over the last 4 s)")
    sweep_fig.set_defaults(func=cmd_sweep_figures)
    args = parser.parse_args(argv)
    # Exit codes: 0 all runs completed, 1 a run stopped early (the reason is printed),
    # 2 bad input (configuration, arguments, result files; the message names it).
    try:
        return args.func(args)
    except (robotconfig.ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
