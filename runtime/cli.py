"""The command line: `prm-sync SUBCOMMAND` (also `python -m prm_sync SUBCOMMAND`).

Exit codes, for every subcommand: 0 done; 1 a run stopped early (the reason is printed);
2 bad input (configuration, arguments, files; the message names it), printed as
`error: ...` without a traceback; 130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the
command ends its child processes, removes its partial outputs and prints one line,
``interrupted: COMMAND (SIGNAL); what was kept`` (see `prm_sync.interrupts`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from prm_sync import __version__, config, fileio
from prm_sync.config import DISTURBANCE_SPACES, SMC_NORMS, VARIANTS

from . import interrupts
from .errors import LibraryError, Status

NOISE_LEVELS = [5.0, 10.0, 40.0]  # paper Fig. 15
#: The README section that explains the verdicts of the claims (printed by the demo).
CLAIMS_SECTION = ("README.md, section \"The paper's claims: what the control law decides and "
                  "what a choice decides\"")
#: Options of the run commands -> keywords of simulate() (None: not given).
RUN_OPTIONS = ("scenario", "disturbance_space", "disturbance_hold", "sensor_noise_X",
               "sensor_noise_Xdot", "smc_norm", "theta_hat_scale", "Gamma")
NOISE_CONTROLLER = "high_frequency"
FIGURE_FORMATS = ("png", "pdf", "svg")
FORCE_CHOICES = ("auto", "received", "commanded")


class CommandError(Exception):
    """A bad argument found by a subcommand: `main` prints it as ``error: ...`` and exits 2.

    Examples
    --------
    >>> import contextlib, io
    >>> from prm_sync.cli import main
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     code = main(["excitation", "--samples", "3"])
    >>> code, err.getvalue().startswith("error: --samples: must be at least 10")
    (2, True)
    """


def _model(args: argparse.Namespace):
    from .model import Model

    theta = None
    if getattr(args, "plant", None) is not None:
        from .identification import load_parameters

        theta = load_parameters(Model(args.config, library=getattr(args, "library", None)),
                                args.plant)
    return Model(args.config, library=getattr(args, "library", None), theta=theta)


def cmd_model(args: argparse.Namespace) -> int:
    """``prm-sync model``: print the model at the home pose and the kernels' operation counts.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    ValueError, prm_sync.config.ConfigError, LibraryError
        For a bad configuration or setting (`main` prints them as ``error: ...``, exit 2).

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["model"])
    >>> code, out.getvalue().splitlines()[1]
    (0, 'home pose X = [0.75, 0.0, 0.0] (z, alpha, beta)')
    """
    model = _model(args)
    home = getattr(model.library.meta, "HOME", None)
    X = (np.array([model.config.trajectory.offset[0]] + [0.0] * (model.n_x - 1))
         if model.has_alpha_max or home is None else np.array(home, dtype=float))
    np.set_printoptions(precision=6, suppress=True)
    q, _ = model.inverse_kinematics(X)
    print(repr(model))
    print(f"home pose X = {X.tolist()} ({', '.join(model.task_coordinates)})")
    print(f"limb lengths q = {q}")
    print(f"J0 =\n{model.jacobian(X) + 0.0}")
    print(f"M =\n{model.mass_matrix(X) + 0.0}")
    print(f"N = {model.gravity(X) + 0.0}")
    print("operation counts of the generated kernels:")
    for name, ops in model.library.meta.OPS.items():
        print(f"  {name:28s} {ops:6d}")
    return 0


def _run_all(args: argparse.Namespace, variants: list[str], noise_levels: list[float]):
    """Run the scenario for each controller and the noise study, with progress lines."""
    from .results import LABELS
    from .simulation import simulate

    model = _model(args)
    out: Path = args.out
    _writable_dir(out, "--out")
    interrupts.keep(f"nothing written to {out}/")
    jobs = [(v, None) for v in variants] + [(NOISE_CONTROLLER, n) for n in noise_levels]
    results, noise_runs = {}, {}
    saved: list[str] = []
    for k, (variant, noise) in enumerate(jobs, 1):
        what = LABELS[variant] + (f", noise {noise:g}" if noise is not None else "")
        print(f"[{k}/{len(jobs)}] simulating {what} ...", end=" ", flush=True)
        start = time.perf_counter()
        kwargs = {} if args.duration is None else {"duration": args.duration}
        for key in ("trajectory", "log_every", *RUN_OPTIONS):
            if getattr(args, key, None) is not None:
                kwargs[key] = getattr(args, key)
        if getattr(args, "theta_hat0", None) is not None:
            from .identification import load_parameters

            kwargs["theta_hat0"] = load_parameters(model, args.theta_hat0)
        r = simulate(model, variant=variant, noise=noise if noise is not None else args.noise,
                     seed=args.seed, **kwargs)
        interrupted = r.status == Status.ERR_INTERRUPTED
        print(f"{time.perf_counter() - start:.2f} s, "
              + (f"interrupted at t = {r.stop_time:g} s" if interrupted else r.reason))
        if interrupted:  # SIGINT/SIGTERM stopped the C loop
            # Not saved: `figures` would take a truncated run for a complete one, and
            # compressing a long run's samples takes longer than the second an interrupt has.
            interrupts.keep(f"{what} stopped at t = {r.stop_time:g} s, not saved; {k - 1} of "
                            f"{len(jobs)} runs saved in {out}/"
                            + (f" ({', '.join(saved)})" if saved else "")
                            + "; summary.csv not written")
            interrupts.check()
            raise interrupts.Interrupted(signal.SIGINT)  # a Ctrl-C outside main()
        name = f"{variant}.npz" if noise is None else f"noise_{noise:g}.npz"
        if noise is None:
            results[variant] = r
        else:
            noise_runs[noise] = r
        r.save(out / name)
        saved.append(name)
        interrupts.keep(f"{k} of {len(jobs)} runs saved in {out}/ ({', '.join(saved)}); "
                        "summary.csv not written")
    interrupts.keep(f"{len(jobs)} of {len(jobs)} runs saved in {out}/; summary.csv not "
                    "written")
    return results, noise_runs


def _summarize(results: dict, noise_runs: dict, out: Path) -> int:
    from .report import format_estimates, format_table, write_csv

    runs = list(results.values()) + list(noise_runs.values())
    for r in results.values():
        print()
        if r.t.size:
            print(format_table(r))
        else:  # stopped in its first period: nothing was logged to summarize
            print(f"{r.label}: {r.reason}\n  (no samples logged)")
    logged = {v: r for v, r in results.items() if r.t.size}
    # The paper's estimates (Figs. 16-18) are of its robot, the 2RPU-2SPR.
    paper = all(tuple(r.task_coordinates) == ("z", "alpha", "beta") and r.stop_tau_a.size == 4
                for r in logged.values())
    if logged and paper:
        print("\nFinal estimates against the paper's (Figs. 16-18; deviation from the paper's):")
        print(format_estimates(logged))
    write_csv([r for r in runs if r.t.size], out / "summary.csv")
    interrupts.keep(f"{len(runs)} runs and summary.csv saved in {out}/")
    print(f"\nwrote {out / 'summary.csv'}")
    failed = [r for r in runs if not r.ok]
    for r in failed:
        print(f"error: {r.label} (noise {r.noise:g}) stopped early ({r.status_name}): "
              f"{r.reason}", file=sys.stderr)
    return 1 if failed else 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """``prm-sync simulate``: run the scenario per controller; a .npz per run and summary.csv.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0 if every run completed, 1 if one stopped early.

    Raises
    ------
    ValueError, prm_sync.config.ConfigError, LibraryError
        For a bad configuration or setting (`main` prints them as ``error: ...``, exit 2).

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> out_dir = tempfile.mkdtemp()
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["simulate", "--controller", "smc", "--duration", "0.05", "--out", out_dir])
    >>> code, sorted(p.name for p in __import__("pathlib").Path(out_dir).iterdir())
    (0, ['smc.npz', 'summary.csv'])
    """
    variants = list(VARIANTS) if args.controller == "all" else [args.controller]
    results, _ = _run_all(args, variants, [])
    return _summarize(results, {}, args.out)


def _draw(results: dict, noise_runs: dict, out: Path, formats: list[str]) -> list[Path]:
    from .figures import save_all

    interrupts.keep(f"the runs are saved in {out}/; the figures were being drawn there (those "
                    "written are complete)")
    return save_all(results, noise_runs, out, formats=formats)


def cmd_figures(args: argparse.Namespace) -> int:
    """``prm-sync figures``: draw Figures 9-18 from the saved runs, simulating those missing.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0, or 1 if a run it simulated stopped early.

    Raises
    ------
    ValueError, prm_sync.config.ConfigError, LibraryError
        For a bad configuration or setting (`main` prints them as ``error: ...``, exit 2).

    Examples
    --------
    Drawing the ten figures takes a few seconds, so this example only parses the command
    (examples/tutorial_simulation.py draws them):

    >>> from prm_sync.cli import build_parser, cmd_figures
    >>> args = build_parser().parse_args(["figures", "--out", "results", "--format", "pdf"])
    >>> args.func is cmd_figures, args.format
    (True, ['pdf'])
    """
    from .results import SimulationResult

    results = {v: SimulationResult.load(args.out / f"{v}.npz") for v in VARIANTS
               if (args.out / f"{v}.npz").exists()}
    noise_runs = {n: SimulationResult.load(args.out / f"noise_{n:g}.npz") for n in NOISE_LEVELS
                  if (args.out / f"noise_{n:g}.npz").exists()}
    missing = [v for v in VARIANTS if v not in results]
    missing_noise = [n for n in NOISE_LEVELS if n not in noise_runs]
    failed = []
    if missing or missing_noise:
        more, more_noise = _run_all(args, missing, missing_noise)
        results.update(more)
        noise_runs.update(more_noise)
        failed = [r for r in [*more.values(), *more_noise.values()] if not r.ok]
    for p in _draw(results, noise_runs, args.out, args.format):
        print(f"wrote {p}")
    for r in failed:
        print(f"error: {r.label} (noise {r.noise:g}) stopped early ({r.status_name}): "
              f"{r.reason}", file=sys.stderr)
    return 1 if failed else 0


def cmd_demo(args: argparse.Namespace) -> int:
    """``prm-sync demo``: the model, the three controllers, the noise study, the summary, the
    paper's claims and the figures.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0 if every run completed, 1 if one stopped early.

    Raises
    ------
    ValueError, prm_sync.config.ConfigError, LibraryError
        For a bad configuration or setting (`main` prints them as ``error: ...``, exit 2).

    Examples
    --------
    The demo runs six 8-s simulations and draws ten figures, so this example only parses
    the command:

    >>> from prm_sync.cli import build_parser, cmd_demo
    >>> args = build_parser().parse_args(["demo", "--duration", "1.0"])
    >>> args.func is cmd_demo, args.duration, args.out.name
    (True, 1.0, 'results')
    """
    from .report import check_claims

    cmd_model(args)
    print()
    results, noise_runs = _run_all(args, list(VARIANTS), NOISE_LEVELS)
    status = _summarize(results, noise_runs, args.out)
    print("\nThe paper's claims in this simulation, judged per time window:")
    for line in check_claims(results, noise_runs):
        print(f"  {line}")
    print(f"Why these verdicts, and which of them depend on a choice the paper leaves open: "
          f"{CLAIMS_SECTION}; `prm-sync study` measures them.")
    paths = _draw(results, noise_runs, args.out, args.format)
    print(f"\nwrote {len(paths)} figures into {args.out}/")
    return status


def cmd_study(args: argparse.Namespace) -> int:
    """``prm-sync study``: how each open choice of the paper moves its four claims.

    Runs `prm_sync.study.run_study` and writes ``study.csv``, ``study.txt`` and the figure
    into ``--out``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0, or 1 if a run stopped early (each is named on stderr).

    Raises
    ------
    CommandError
        For ``--seeds`` outside 1..10000 or a negative ``--workers`` (the bounds table's
        study_seeds, study_workers), an unknown ``--point``, or an ``--out`` that cannot be
        written.

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> argv = ["study", "--out", tempfile.mkdtemp(), "--seeds", "1", "--duration", "0.6",
    ...         "--point", "default", "--workers", "1"]
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(argv)
    >>> code, out.getvalue().splitlines()[0]
    (0, 'study: 1 points x 1 seeds, 5 runs each (5 runs)')
    """
    from prm_sync.config.settings import BOUNDS, shown

    from . import study

    for option, name in (("seeds", "study_seeds"), ("workers", "study_workers")):
        value = getattr(args, option)
        why = BOUNDS[name].problem(value) if value is not None else None
        if why is not None:
            raise CommandError(f"--{option}: {why}, got {shown(value)}")
    points = study.POINTS
    if args.point:
        known = {p.name: p for p in study.POINTS}
        unknown = [n for n in args.point if n not in known]
        if unknown:
            raise CommandError(f"--point: unknown {unknown}; known: {list(known)}")
        points = tuple(known[n] for n in args.point)
    config.load(args.config)  # a bad configuration is named before any work
    _writable_dir(args.out, "--out")
    interrupts.keep(f"nothing written to {args.out}/")
    n = len(points) * args.seeds
    print(f"study: {len(points)} points x {args.seeds} seeds, 5 runs each ({5 * n} runs)")
    start = time.perf_counter()

    def progress(k: int, total: int) -> None:
        print(f"  [{k}/{total}] {time.perf_counter() - start:.0f} s", flush=True)

    rows = study.run_study(points, range(1, args.seeds + 1), args.config, args.duration,
                           args.workers, progress)
    text = study.format_study(rows)
    print(text)
    study.write_csv(rows, args.out / "study.csv")
    fileio.write_text(args.out / "study.txt", text)
    paths = []
    for fmt in args.format:
        path = args.out / f"study.{fmt}"
        with fileio.atomic_path(path) as tmp:
            study.figure(rows).savefig(tmp, format=fmt)
        paths.append(path)
    print(f"wrote {args.out / 'study.csv'}, {args.out / 'study.txt'}, "
          + ", ".join(map(str, paths)))
    print(f"How to read it: {CLAIMS_SECTION}.")
    stopped = {(r.point, r.seed): r.stopped for r in rows if r.stopped}
    for (point, seed), what in stopped.items():
        print(f"error: study point {point}, seed {seed}: {what}", file=sys.stderr)
    return 1 if stopped else 0


def cmd_identify(args: argparse.Namespace) -> int:
    """``prm-sync identify LOG``: least-squares base parameters from a .npz or .csv log.

    With ``--validate`` the estimate is checked on further logs, ``--figure`` draws the last
    validation, ``--save`` writes the estimate (``simulate --theta-hat0`` / ``--plant`` read
    it) and ``--json`` prints the result as JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    prm_sync.ModelError
        If the log cannot be read or lacks a column (see `prm_sync.identification.load_log`).

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> from prm_sync import simulate
    >>> log = tempfile.mkdtemp() + "/run.npz"
    >>> simulate(duration=0.5).save(log)
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["identify", log])
    >>> code, out.getvalue().splitlines()[0].split()[:2]
    (0, ['base', 'parameter'])
    """
    import json

    from . import identification as idn

    model = _model(args)
    weights = "auto" if args.weights is None else args.weights
    if args.unweighted:
        weights = None
    prep = dict(force=args.force, cutoff=args.cutoff, decimation=args.decimation,
                velocity_from=args.velocity_from, hold=args.hold)
    result = idn.identify_log(model, args.log, weights=weights, noise_std=args.noise_std,
                              **prep)
    for other in args.validate or []:
        idn.validate(model, result, other, **prep)
    figures = []
    if args.figure is not None and result.validation:
        figures.append(str(idn.validation_figure(result.validation[-1], args.figure)))
    if args.save is not None:
        idn.save_parameters(result, args.save)
    if args.json:
        d = result.to_dict()
        d["figures"] = figures
        print(json.dumps(d, indent=2))
    else:
        print(result.table(model.base_parameters()))
        for f in figures:
            print(f"wrote {f}")
        if args.save is not None:
            print(f"wrote {args.save} (theta: the consistent estimate; simulate --theta-hat0 / "
                  "--plant read it)")
    return 0


def cmd_adaptation(args: argparse.Namespace) -> int:
    """``prm-sync adaptation``: the standard-parameter law against the base-parameter law.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    ValueError, prm_sync.config.ConfigError, LibraryError
        For a bad configuration or setting (`main` prints them as ``error: ...``, exit 2).

    Examples
    --------
    The comparison runs six 8-s simulations (about 2 s), so this example only parses the
    command:

    >>> from prm_sync.cli import build_parser, cmd_adaptation
    >>> args = build_parser().parse_args(["adaptation", "--noise", "10"])
    >>> args.func is cmd_adaptation, args.noise
    (True, 10.0)
    """
    from .report import compare_adaptation

    print(compare_adaptation(_model(args), trajectory=args.trajectory, noise=args.noise))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """``prm-sync sweep SPEC``: run a sweep spec's missing runs into its CSV table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0 when every run of this sweep completed, 1 when one stopped early
        (saturated, diverged, timed out or raised: its row says why), 2 without dask.

    Raises
    ------
    prm_sync.sweep.SpecError
        For an invalid spec or table (`main` prints it as ``error: ...``, exit 2).

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> import pathlib
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> spec = '[fixed]\\nduration = 0.05\\n[grid]\\nnoise = [0.0, 5.0]\\n'
    >>> _ = (tmp / "spec.toml").write_text(spec)
    >>> with contextlib.redirect_stderr(io.StringIO()):
    ...     code = main(["sweep", str(tmp / "spec.toml"), "--workers", "0",
    ...                  "--out", str(tmp / "sweep.csv")])
    >>> code, len((tmp / "sweep.csv").read_text().splitlines())
    (0, 3)
    """
    from .sweep import cli_sweep

    return cli_sweep(args)


def cmd_sweep_figures(args: argparse.Namespace) -> int:
    """``prm-sync sweep-figures TABLE``: metric-versus-setting plots of a sweep table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    prm_sync.sweep.SpecError
        If the table cannot be read or a metric is not one of its columns.

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> import pathlib
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> spec = '[fixed]\\nduration = 0.05\\n[grid]\\nnoise = [0.0, 5.0]\\n'
    >>> _ = (tmp / "spec.toml").write_text(spec)
    >>> with contextlib.redirect_stderr(io.StringIO()):
    ...     _ = main(["sweep", str(tmp / "spec.toml"), "--workers", "0",
    ...               "--out", str(tmp / "sweep.csv")])
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["sweep-figures", str(tmp / "sweep.csv"), "--out", str(tmp / "figs")])
    >>> code, len(list((tmp / "figs").glob("*.png"))) > 0
    (0, True)
    """
    from .sweep import cli_figures

    interrupts.keep(f"{args.out}/ may hold some of the figures; run the command again for all")
    return cli_figures(args)


def cmd_sweep_export(args: argparse.Namespace) -> int:
    """``prm-sync sweep-export TABLE --out FILE``: a sweep table as CSV or Parquet.

    See `prm_sync.sweep.export.export_table`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    prm_sync.sweep.SpecError
        For a missing table, one of another version, or an unknown format.

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync.cli import main
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> spec = folder / "spec.toml"
    >>> _ = spec.write_text("[fixed]\\nduration = 0.05\\n[grid]\\nnoise = [0.0, 5.0]\\n")
    >>> with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    ...     _ = main(["sweep", str(spec), "--out", str(folder / "s.sqlite"), "--workers", "0"])
    ...     code = main(["sweep-export", str(folder / "s.sqlite"), "--out", str(folder / "s.csv")])
    >>> code, len((folder / "s.csv").read_text().splitlines())
    (0, 3)
    """
    from .sweep.cli import cli_export

    return cli_export(args)


def _codegen():
    """prm_sync.codegen, or a CommandError saying how to install what it needs."""
    # Looked up, not imported: the runtime never imports casadi (prm_sync.codegen does).
    if importlib.util.find_spec("casadi") is None:
        raise CommandError("code generation needs casadi: pip install 'prm-sync[codegen]'")
    from . import codegen

    return codegen


def cmd_generate(args: argparse.Namespace) -> int:
    """``prm-sync generate``: emit the C model of a configuration's geometry and compile it.

    Without ``--out`` it writes into the model cache (`prm_sync.library.model_dir`); with
    ``--out DIR`` it also registers DIR there, so that ``Model(config)`` finds it. Needs the
    ``codegen`` extra (casadi) and, to build, a C compiler.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    CommandError
        If casadi is missing, the output directory is not writable, or the emitter cannot
        write the model.

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> from prm_sync import config
    >>> out_dir = tempfile.mkdtemp()
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["generate", "--config", str(config.DEFAULT_CONFIG), "--out", out_dir,
    ...                  "--no-build"])
    >>> code, out.getvalue().splitlines()[-1].startswith("wrote")
    (0, True)
    """
    from . import library
    from .build_ffi import CompileError

    _codegen()
    from .codegen.generate import generate

    if args.description is not None and args.config is not None:
        raise CommandError("give --config or --description, not both")
    cfg = (config.load(args.config) if args.description is None
           else config.for_description(args.description))
    out = args.out if args.out is not None else library.model_dir(cfg.geometry_hash())
    existed = out.exists()
    _writable_dir(out, "--out")
    interrupts.keep(f"nothing written to {out}/")
    start = time.perf_counter()
    ext = None
    # Generated and compiled in a folder beside `out`, moved in when complete: an interrupt
    # or a failure leaves `out` as it was.
    with _staged(out, created=not existed) as stage:
        try:
            kernels = generate(cfg, stage)
        except RuntimeError as exc:  # CodegenError: something the emitter cannot write
            raise CommandError(f"{cfg.source}: {exc}") from None
        for k in kernels:
            print(f"  {k.name:32s} {k.op_total:6d} ops  {k.n_temps:4d} temporaries")
        if not args.no_build:
            print(f"compiling {out}/ ...", flush=True)
            try:
                ext = out / library.compile_model(stage).name
            except CompileError as exc:  # the compiler's output, without a traceback
                raise CommandError(str(exc)) from None
    print(f"wrote {out}/ in {time.perf_counter() - start:.2f} s "
          f"(geometry hash {cfg.geometry_hash()})")
    if ext is None:
        return 0
    print(f"built {ext}")
    if args.out is not None:
        pointer = library.register(out, cfg.geometry_hash())
        print(f"registered in {pointer}: Model({str(cfg.source)!r}) finds it")
    return 0


@contextlib.contextmanager
def _staged(out: Path, created: bool) -> Iterator[Path]:
    """A temporary folder beside `out` to write into; its files are moved into `out` when the
    block ends without error (an extension replaces its builds for other Pythons there), and
    it is removed otherwise, with `out` itself if the command `created` it."""
    from .fileio import temp_path

    stage = temp_path(out)
    stage.mkdir()
    try:
        yield stage
        with interrupts.deferred():  # the moves are not cut in two by a signal
            for path in sorted(stage.iterdir()):
                if path.suffix == ".so":
                    for twin in out.glob(path.name.split(".")[0] + ".*.so"):
                        twin.unlink()
                os.replace(path, out / path.name)
            stage.rmdir()
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):  # only if still empty
                out.rmdir()
        raise


def cmd_export(args: argparse.Namespace) -> int:
    """``prm-sync export DIR``: write the complete C for embedding into one folder.

    See `prm_sync.export.export`; ``--prefix NAME`` renames the C symbols ``prm_*`` to
    ``NAME_*``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    CommandError
        If ``--prefix`` is not a C identifier prefix, DIR cannot be written, or casadi is
        missing for ``--config``.

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> from prm_sync import config
    >>> out_dir = tempfile.mkdtemp()
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["export", out_dir, "--config", str(config.DEFAULT_CONFIG)])
    >>> code, "prm.h" in out.getvalue()
    (0, True)
    """
    from .export import ExportError, export, normalize_prefix

    try:
        normalize_prefix(args.prefix)
    except ExportError as exc:
        raise CommandError(str(exc)) from None
    _writable_dir(args.out, "DIR")
    interrupts.keep(f"{args.out}/ may hold part of the files; run the command again")
    with tempfile.TemporaryDirectory(prefix="prm-sync-export-") as tmp:
        generated = cfg = None
        if args.config is not None:
            _codegen()
            from .codegen.generate import generate

            cfg = config.load(args.config)
            generated = Path(tmp)
            generate(cfg, generated)
        try:
            written = export(args.out, generated, prefix=args.prefix, cfg=cfg)
        except ExportError as exc:
            raise CommandError(str(exc)) from None
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_excitation(args: argparse.Namespace) -> int:
    """``prm-sync excitation``: design an excitation trajectory with IPOPT (about 30 s) and write
    it as a trajectory file (needs casadi).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    CommandError
        If casadi is missing, a design setting is out of range, or the output is not
        writable.

    Examples
    --------
    >>> import contextlib, io, tempfile
    >>> from prm_sync.cli import main
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     code = main(["excitation", "--harmonics", "0"])      # a bad setting: exit 2
    >>> code, err.getvalue().split(":")[0]
    (2, 'error')
    """
    from prm_sync.config.settings import BOUNDS, shown

    for option in ("harmonics", "samples", "period"):  # checked before IPOPT's 30 s
        value = getattr(args, option)
        why = BOUNDS[f"excitation_{option}"].problem(value)
        if why is not None:
            raise CommandError(f"--{option}: {why}, got {shown(value)}")
    _codegen()
    from .codegen import excitation

    cfg = config.load(args.config)
    if args.out.is_dir():
        raise CommandError(f"--out {args.out}: is a directory (give the trajectory file)")
    _writable_dir(args.out.parent, "--out")
    traj = excitation.design(cfg, harmonics=args.harmonics, period=args.period,
                             samples=args.samples, verbose=args.verbose)
    fileio.write_text(args.out, traj.to_toml())
    print(f"IPOPT: {traj.info['ipopt_status']}; condition number of the stacked base regressor "
          f"{traj.info['condition_number']:.4g} (default trajectory: "
          f"{excitation.default_trajectory_condition(cfg):.4g}); wrote {args.out}")
    return 0


def _writable_dir(path: Path, what: str) -> None:
    """Create a directory for output and check that it takes files, before any work is done;
    a CommandError naming the option otherwise."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise CommandError(f"{what} {path}: cannot create the directory: "
                           f"{getattr(exc, 'strerror', None) or exc}") from None
    probe = path / f".prm-sync-write-test-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CommandError(f"{what} {path}: cannot write into the directory: "
                           f"{exc.strerror or exc}") from None


def _finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _periods(text: str) -> int:
    """A count of control periods: an integer >= 1 (the bounds table's log_every)."""
    from prm_sync.config.settings import BOUNDS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    why = BOUNDS["log_every"].problem(value)
    if why is not None:
        raise argparse.ArgumentTypeError(f"{why}, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``prm-sync`` command line: one subparser per subcommand (the reference's CLI page).

    Returns
    -------
    argparse.ArgumentParser
        The parser; each subcommand's namespace has ``func``, the ``cmd_*`` that runs it.

    Examples
    --------
    >>> from prm_sync.cli import build_parser
    >>> args = build_parser().parse_args(["simulate", "--controller", "smc"])
    >>> args.controller, args.func.__name__
    ('smc', 'cmd_simulate')
    """
    parser = argparse.ArgumentParser(
        prog="prm-sync", description="Symbolic dynamics, C code generation and adaptive robust "
        "synchronous control of the 2RPU-2SPR parallel manipulator.",
        epilog="Exit codes: 0 done, 1 a run stopped early, 2 bad input, 130 interrupted by "
        "SIGINT (Ctrl-C), 143 by SIGTERM (one line says what was kept).")
    parser.add_argument("--version", action="version", version=f"prm-sync {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(p: argparse.ArgumentParser, library: bool = True) -> None:
        p.add_argument("--config", type=Path, default=None,
                       help="robot configuration TOML (default: the paper's robot)")
        if library:
            p.add_argument("--library", type=Path, default=None,
                           help="directory of a model made by `prm-sync generate --out DIR` "
                                "(default: found by the configuration's geometry)")

    def runs(name: str, func, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        common(p)
        p.add_argument("--out", type=Path, default=Path("results"),
                       help="directory for results and figures (default: results)")
        p.add_argument("--duration", type=_finite, default=None,
                       help="seconds (default: config)")
        p.add_argument("--seed", type=int, default=None, help="disturbance seed (default: config)")
        p.add_argument("--noise", type=_finite, default=None,
                       help="disturbance amplitude (default: config)")
        open_choices(p)
        p.set_defaults(func=func)
        return p

    def open_choices(p: argparse.ArgumentParser) -> None:
        """The scenario and the choices the paper leaves open (docs/model.md section 8)."""
        from .scenarios import SCENARIOS

        p.add_argument("--scenario", choices=tuple(SCENARIOS), default=None,
                       help="a named set of settings (default: the configuration as it is); "
                            "the options below apply over it")
        p.add_argument("--disturbance-space", choices=DISTURBANCE_SPACES, default=None,
                       help="task: tau_d in the task space (eq. 30); joint: d added to the "
                            "four actuator forces (default: config)")
        p.add_argument("--disturbance-hold", type=_finite, default=None, metavar="SECONDS",
                       help="hold each disturbance draw this long (a whole number of "
                            "periods; 0: redrawn every period, the default)")
        p.add_argument("--sensor-noise-X", type=_finite, nargs="+", default=None,
                       metavar="STD", help="std of Gaussian noise on the X the controller "
                                           "sees (m, rad): one value or three")
        p.add_argument("--sensor-noise-Xdot", type=_finite, nargs="+", default=None,
                       metavar="STD", help="std of Gaussian noise on the Xdot it sees "
                                           "(m/s, rad/s): one value or three")
        p.add_argument("--smc-norm", choices=SMC_NORMS, default=None,
                       help="AS-SMC's robust term: rho S/|S| (euclidean) or rho sign(S_i) "
                            "(componentwise)")
        p.add_argument("--theta-hat-scale", type=_finite, default=None,
                       help="initial estimate theta_hat(0) = scale x the plant's theta")
        p.add_argument("--gamma", dest="Gamma", type=_finite, nargs="+", default=None,
                       help="adaptation gain: 4 values [m, Ixx, Iyy, Izz] or 36")

    gen = sub.add_parser("generate", help="emit the C model for a robot and compile it",
                         description="Emit the C model of a configuration's robot (its "
                         "[geometry], or the robot description it names) and compile it for "
                         "this Python; Model(config) then finds it.")
    common(gen, library=False)
    gen.add_argument("--description", type=Path, default=None,
                     help="a robot description (docs/robots.md) instead of --config: the "
                          "model that a configuration naming it uses (limits compiled in: "
                          "the defaults of robot.toml)")
    gen.add_argument("--out", type=Path, default=None,
                     help="output directory (default: the model cache, see prm_sync.library)")
    gen.add_argument("--no-build", action="store_true",
                     help="only write the sources (make generate uses this for generated/)")
    gen.set_defaults(func=cmd_generate)

    m = sub.add_parser("model", help="print the model at the home pose")
    common(m)
    m.set_defaults(func=cmd_model)
    sim = runs("simulate", cmd_simulate, "run the paper scenario, save .npz and summary.csv")
    sim.add_argument("--controller", choices=(*VARIANTS, "all"), default="all")
    sim.add_argument("--trajectory", type=Path, default=None,
                     help="a trajectory file, e.g. examples/excitation.toml")
    sim.add_argument("--log-every", type=_periods, default=None, metavar="N",
                     help="log one sample every N control periods (default: 1 ms); for long "
                          "runs, e.g. 1001")
    sim.add_argument("--theta-hat0", type=Path, default=None,
                     help="initial estimate of the adaptive law: theta of an .npz written by "
                          "identify --save")
    sim.add_argument("--plant", type=Path, default=None,
                     help="simulate the plant with theta of an .npz written by identify "
                          "--save (default: the configured parameters)")
    for name, func, help_ in (
            ("figures", cmd_figures, "draw the paper's Figures 9-18 (runs what is missing)"),
            ("demo", cmd_demo, "model, all three controllers, noise study, summary, figures")):
        p = runs(name, func, help_)
        p.add_argument("--format", action="append", choices=FIGURE_FORMATS, default=None,
                       help="figure file format (repeatable; default: png)")

    st = sub.add_parser(
        "study", help="how each choice the paper leaves open moves its four claims",
        description="Run the default scenario with one open choice changed at a time (the "
        "disturbance's place and hold, sensor noise, AS-SMC's norm, epsddot, theta_hat(0), "
        "Gamma, the initial error, the paper-estimates scenario), for several seeds, and "
        "judge the paper's four claims per time window.")
    common(st)
    st.add_argument("--out", type=Path, default=Path("results/study"),
                    help="directory for study.csv, study.txt and the figure "
                         "(default: results/study)")
    st.add_argument("--seeds", type=int, default=3, help="disturbance seeds 1..N (default 3)")
    st.add_argument("--duration", type=_finite, default=None, help="seconds (default: config)")
    st.add_argument("--workers", type=int, default=None,
                    help="processes (default: one per core; 1: in this process)")
    st.add_argument("--point", action="append", default=None,
                    help="only this study point, by name (repeatable)")
    st.add_argument("--format", action="append", choices=FIGURE_FORMATS, default=None,
                    help="figure file format (repeatable; default: png)")
    st.set_defaults(func=cmd_study)

    ident = sub.add_parser(
        "identify", help="base parameters (least squares) and physically consistent standard "
        "parameters from a logged run",
        description="Identify from a .npz or .csv log: t, X (or q), [Xdot or qdot], [Xddot], "
        "F_X or tau_a [and tau_d]. A simulator log (prm-sync simulate, SimulationResult.save) "
        "identifies exactly; a measured log (no Xddot) is low-pass filtered in parallel "
        "(pose/velocity and force), differentiated and decimated.")
    ident.add_argument("log", type=Path, help=".npz or .csv log")
    common(ident)
    ident.add_argument("--validate", type=Path, action="append", default=None, metavar="LOG2",
                       help="predict the forces of another log and report the RMS errors "
                            "(repeatable)")
    ident.add_argument("--figure", type=Path, default=None,
                       help="with --validate: write the predicted-vs-measured force figure")
    ident.add_argument("--json", action="store_true", help="print the whole result as JSON")
    ident.add_argument("--save", type=Path, default=None,
                       help="write the estimates (.npz: theta = consistent standard "
                            "parameters, beta, std_error) for simulate --theta-hat0/--plant")
    ident.add_argument("--force", choices=FORCE_CHOICES, default="auto",
                       help="received: the force the plant got (F_X, or J0^T tau_a - tau_d); "
                            "commanded: J0^T tau_a, the disturbance unknown (default: "
                            "received when logged)")
    ident.add_argument("--cutoff", type=_finite, default=None,
                       help="low-pass cut-off (Hz) for measured logs (default: 20 x the "
                            "motion's bandwidth, at most 5 %% of the sampling rate)")
    ident.add_argument("--decimation", type=int, default=None,
                       help="keep one filtered sample in N (default: from the filter's noise "
                            "bandwidth)")
    ident.add_argument("--velocity-from", choices=("auto", "position", "velocity"),
                       default="auto", help="derive velocity and acceleration from the "
                                            "filtered pose (default) or the logged velocity")
    ident.add_argument("--hold", action=argparse.BooleanOptionalAction, default=None,
                       help="tau_a is held over each sample interval (zero-order hold; "
                            "default when the force comes from tau_a)")
    ident.add_argument("--noise-std", type=_finite, nargs="+", default=None,
                       help="stated noise of the force per component (N, N m) for the "
                            "residual check (default: from the log's disturbance)")
    ident.add_argument("--weights", type=_finite, nargs=3, default=None,
                       help="weights of the z, alpha, beta rows (default: 1 / the residual "
                            "RMS of each, from a first pass)")
    ident.add_argument("--unweighted", action="store_true", help="weights 1 1 1")
    ident.set_defaults(func=cmd_identify)

    adapt = sub.add_parser("adaptation", help="standard vs base adapted parameters")
    common(adapt)
    adapt.add_argument("--trajectory", type=Path, default=None,
                       help="a trajectory file (default: the configured trajectory)")
    adapt.add_argument("--noise", type=_finite, default=None, help="disturbance amplitude")
    adapt.set_defaults(func=cmd_adaptation)

    from .sweep.cli import EXPORT_FORMATS, add_sweep_options

    sweep = sub.add_parser("sweep", help="robustness sweep / Monte-Carlo study on Dask")
    sweep.add_argument("spec", type=Path, help="sweep spec TOML (e.g. examples/sweep_noise.toml)")
    sweep.add_argument("--out", type=Path, default=Path("results/sweep.csv"),
                       help="results table, appended to: CSV, or SQLite for a name ending in "
                            ".sqlite, .sqlite3 or .db (default: results/sweep.csv)")
    sweep.add_argument("--scheduler", default=None,
                       help="tcp://HOST:PORT or tls://HOST:PORT of a running Dask scheduler "
                            "(default: local cluster)")
    sweep.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: one per core; 0: no Dask)")
    sweep.add_argument("--retry-errors", action="store_true",
                       help='run again the runs whose row has status "error" or "timeout"')
    sweep.add_argument("--series", type=Path, default=None,
                       help="also save every new run's time series as DIR/<run_id>.npz "
                            "(SimulationResult.load reads it)")
    add_sweep_options(sweep)
    sweep.set_defaults(func=cmd_sweep)
    sweep_fig = sub.add_parser("sweep-figures", help="metric-versus-setting plots of a sweep")
    sweep_fig.add_argument("table", type=Path, help="sweep table (CSV or SQLite)")
    sweep_fig.add_argument("--out", type=Path, default=Path("results/sweep"),
                           help="directory for the figures (default: results/sweep)")
    sweep_fig.add_argument("--metric", action="append", default=None,
                           help="table column to plot (repeatable; default: RMS e_z, e_alpha, "
                                "eps_2, force error 1 over the last 4 s)")
    sweep_fig.add_argument("--format", action="append", choices=FIGURE_FORMATS, default=None,
                           help="figure file format (repeatable; default: png)")
    sweep_fig.set_defaults(func=cmd_sweep_figures)
    sweep_exp = sub.add_parser("sweep-export", help="a sweep table as CSV or Parquet",
                               description="Write the rows of a sweep table (SQLite or CSV) "
                               "as CSV (a sweep table itself) or Parquet (needs pyarrow).")
    sweep_exp.add_argument("table", type=Path, help="sweep table (SQLite or CSV)")
    sweep_exp.add_argument("--out", type=Path, required=True,
                           help="file to write (.csv or .parquet)")
    sweep_exp.add_argument("--format", dest="export_format", choices=EXPORT_FORMATS,
                           default=None, help="csv or parquet (default: from --out's name)")
    sweep_exp.set_defaults(func=cmd_sweep_export)

    exc = sub.add_parser("excitation", help="design an excitation trajectory (IPOPT)")
    common(exc, library=False)
    exc.add_argument("--out", type=Path, default=Path("results/excitation.toml"))
    exc.add_argument("--harmonics", type=int, default=5)
    exc.add_argument("--period", type=_finite, default=8.0, help="seconds")
    exc.add_argument("--samples", type=int, default=120)
    exc.add_argument("--verbose", action="store_true")
    exc.set_defaults(func=cmd_excitation)

    export = sub.add_parser(
        "export", help="write the C for embedding, with build files and a guide, into a folder",
        description="Write the model's C (emitted kernels, checked API, controllers), "
        "prm_params.h (the configuration's controller parameters and scenario), "
        "CMakeLists.txt, prm.mk, EMBEDDING.md and main.c into DIR.")
    export.add_argument("out", type=Path, metavar="DIR", help="folder to write")
    export.add_argument("--config", type=Path, default=None,
                        help="generate for this configuration (needs casadi; default: the "
                             "built-in model's C and robot.toml)")
    export.add_argument("--prefix", default="prm_", metavar="NAME",
                        help="symbol prefix: NAME_controller_step, NAME_k_regressor, ... "
                             "(default prm_), so that two robots link into one program. "
                             "Accepted: letters, digits and single underscores, starting "
                             "with a letter, at most 32 characters; not prm_* (but prm), not "
                             "a C/C++ keyword or CMake target name, not the start of an "
                             "identifier of the library's C (e.g. check_)")
    export.set_defaults(func=cmd_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line (the ``prm-sync`` console script and ``python -m prm_sync``).

    Parameters
    ----------
    argv : list of str, optional
        The arguments without the program name; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 done, 1 a run stopped early, 2 bad input (the message is printed
        as ``error: ...`` on stderr, without a traceback), 128 + the signal number when
        interrupted (130 SIGINT, 143 SIGTERM; ``interrupted: ...`` on stderr).

    Raises
    ------
    SystemExit
        From argparse, for ``--help``, ``--version`` or arguments it rejects (status 2).

    Examples
    --------
    >>> import contextlib, io
    >>> from prm_sync.cli import main
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["model"])
    >>> code, out.getvalue().startswith("Model(")
    (0, True)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "format", "unset") is None:
        args.format = ["png"]
    with interrupts.handling(args.command) as note:
        try:
            return args.func(args)
        except KeyboardInterrupt as exc:  # Interrupted (SIGINT, SIGTERM), or a bare Ctrl-C
            signum = exc.signum if isinstance(exc, interrupts.Interrupted) else signal.SIGINT
            interrupts.end_children()  # those the command's own unwinding did not end
            print(note.message(signum), file=sys.stderr, flush=True)
            return 128 + signum
        except (config.ConfigError, ValueError, LibraryError, CommandError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:  # a file that cannot be read or written, named by the OS
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
