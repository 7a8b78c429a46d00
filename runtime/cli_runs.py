"""The run commands of the command line: ``prm-sync model``, ``simulate``, ``figures``,
``demo``, ``study`` and ``adaptation`` (`prm_sync.cli` builds their parsers)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from prm_sync import config, fileio, theta_layout, units
from prm_sync.config import VARIANTS

from . import interrupts, reporting
from .cli_common import (
    CLAIMS_SECTION,
    NOISE_CONTROLLER,
    NOISE_LEVELS,
    CommandError,
    check_bounds,
    load_model,
    writable_dir,
)
from .errors import Status
from .run_settings import RunSettings

if TYPE_CHECKING:
    from .model import Model
    from .results import SimulationResult

_log = logging.getLogger(__name__)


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
    model = load_model(args)
    home = getattr(model.library.meta, "HOME", None)
    X = (np.array([model.config.trajectory.offset[0]] + [0.0] * (model.n_x - 1))
         if model.has_alpha_max or home is None else np.array(home, dtype=float))
    np.set_printoptions(precision=6, suppress=True)
    q, _ = model.inverse_kinematics(X)
    print(repr(model))
    print(f"home pose X = {X.tolist()} ({', '.join(model.task_coordinates)})")
    qu = units.common(model.actuator_units)
    what = {"m": "limb lengths", "rad": "crank angles"}.get(qu, "actuated coordinates")
    print(f"{what} q = {q} ({qu})")
    print(f"J0 =\n{model.jacobian(X) + 0.0}")
    print(f"M =\n{model.mass_matrix(X) + 0.0}")
    print(f"N = {model.gravity(X) + 0.0}")
    kinds = dict(zip(model.library.meta.THETA_NAMES, model.theta_kinds))
    if any(k not in theta_layout.BODY_KINDS for k in kinds.values()):  # docs/robots.md 1.1
        eff = units.common(model.effort_units)
        print(f"actuators (effort at the joint, {eff}; motor torque = tau_a / k, N m):")
        th = dict(zip(model.library.meta.THETA_NAMES, model.theta))
        for limb, (kind, k) in zip(model.limb_names, model.library.meta.TRANSMISSIONS):
            values = "  ".join(f"{p} = {th[f'{p}_{limb}']:.6g}" for p in ("Ia", "Fv", "Fc", "Fo",
                                                                          "Db", "Dp")
                               if f"{p}_{limb}" in th)
            print(f"  limb {limb}: {kind}, k = {k:.6g}  {values}")
    full = [name for name, kind, _, _ in model.theta_blocks if kind == "full"]
    if full:
        print(f"bodies with ten inertial parameters: {', '.join(full)}")
    print("operation counts of the generated kernels:")
    for name, ops in model.library.meta.OPS.items():
        print(f"  {name:28s} {ops:6d}")
    return 0


def run_settings(args: argparse.Namespace, model: Model) -> RunSettings:
    """The settings of a run command's options (`RunSettings.from_args`), with the estimate
    of --theta-hat0 read from its file.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of ``simulate``, ``figures`` or ``demo``.
    model : Model
        The model (the file's parameters are checked against it).

    Returns
    -------
    RunSettings

    Examples
    --------
    >>> from prm_sync import Model
    >>> from prm_sync.cli import build_parser
    >>> from prm_sync.cli_runs import run_settings
    >>> args = build_parser().parse_args(["demo", "--seed", "4", "--smc-norm", "componentwise"])
    >>> run_settings(args, Model()).given()
    {'seed': 4, 'smc_norm': 'componentwise'}
    """
    theta_hat0 = {}
    if getattr(args, "theta_hat0", None) is not None:
        from .identification import load_parameters

        theta_hat0["theta_hat0"] = load_parameters(model, args.theta_hat0)
    return RunSettings.from_args(args, **theta_hat0)


def _run_all(args: argparse.Namespace, variants: list[str], noise_levels: list[float]
             ) -> tuple[dict[str, SimulationResult], dict[float, SimulationResult]]:
    """Run the scenario for each controller and the noise study, with progress lines."""
    from .results import LABELS
    from .run_plan import plan
    from .simulation import simulate

    model = load_model(args)
    settings = run_settings(args, model)
    jobs = [(v, None) for v in variants] + [(NOISE_CONTROLLER, n) for n in noise_levels]
    if jobs:  # the settings checked against the robot before anything is written
        variant, noise = jobs[0]
        plan(model, settings, variant=variant, **({} if noise is None else {"noise": noise}))
    out: Path = args.out
    writable_dir(out, "--out")
    interrupts.keep(f"nothing written to {out}/")
    results, noise_runs = {}, {}
    saved: list[str] = []
    # Progress on stderr: a bar on a terminal, a line per run start and end otherwise.
    progress = reporting.Progress("", len(jobs), interval=0.0, logger=_log)
    for k, (variant, noise) in enumerate(jobs, 1):
        what = LABELS[variant] + (f", noise {noise:g}" if noise is not None else "")
        progress.update(k - 1, f"[{k}/{len(jobs)}] simulating {what} ...", force=True)
        start = time.perf_counter()
        overrides: dict[str, Any] = {"variant": variant}
        if noise is not None:
            overrides["noise"] = noise
        r = simulate(model, settings, **overrides)
        interrupted = r.status == Status.ERR_INTERRUPTED
        if not interrupted:  # an interrupted run: the one line of `interrupts` tells it
            _log.info(f"[{k}/{len(jobs)}] {what}: {time.perf_counter() - start:.2f} s, "
                      f"{r.reason}")
        else:  # SIGINT/SIGTERM stopped the C loop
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
    progress.finish()
    interrupts.keep(f"{len(jobs)} of {len(jobs)} runs saved in {out}/; summary.csv not "
                    "written")
    return results, noise_runs


def _summarize(results: dict[str, SimulationResult], noise_runs: dict[float, SimulationResult],
               out: Path, after: bool = False) -> int:
    """The runs' tables, estimates and summary.csv (on stdout; a blank line first `after` an
    earlier output, the demo's model)."""
    from .report import format_estimates, format_table, is_paper_robot, write_csv

    runs = list(results.values()) + list(noise_runs.values())
    for k, r in enumerate(results.values()):
        if k or after:
            print()
        if r.t.size:
            print(format_table(r))
        else:  # stopped in its first period: nothing was logged to summarize
            print(f"{r.label}: {r.reason}\n  (no samples logged)")
    logged = {v: r for v, r in results.items() if r.t.size}
    # The paper's estimates (Figs. 16-18) are of its robot, the 2RPU-2SPR.
    if logged and all(is_paper_robot(r) for r in logged.values()):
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


def _draw(results: dict[str, SimulationResult], noise_runs: dict[float, SimulationResult],
          out: Path, formats: list[str]) -> list[Path]:
    from .figures import save_all

    interrupts.keep(f"the runs are saved in {out}/; the figures were being drawn there (those "
                    "written are complete)")
    with reporting.working(f"drawing the figures into {out}/", logger=_log):
        return save_all(results, noise_runs, out, formats=formats)


def noise_levels(args: argparse.Namespace) -> list[float]:
    """The disturbance amplitudes of the noise study (Fig. 15): the paper's 5, 10 and 40 scaled
    by the configuration's noise over the paper's 5 (a 0.5 of a small robot gives 0.5, 1 and
    4; a configuration without noise keeps the paper's).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of ``figures`` or ``demo`` (their --config).

    Returns
    -------
    list of float

    Examples
    --------
    >>> from prm_sync.cli import build_parser
    >>> from prm_sync.cli_runs import noise_levels
    >>> noise_levels(build_parser().parse_args(["demo"]))     # the paper's robot: noise 5
    [5.0, 10.0, 40.0]
    """
    noise = config.load(args.config).simulation.noise
    scale = noise / NOISE_LEVELS[0] if noise > 0 else 1.0
    return [float(f"{level * scale:.6g}") for level in NOISE_LEVELS]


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
    levels = noise_levels(args)
    noise_runs = {n: SimulationResult.load(args.out / f"noise_{n:g}.npz") for n in levels
                  if (args.out / f"noise_{n:g}.npz").exists()}
    missing = [v for v in VARIANTS if v not in results]
    missing_noise = [n for n in levels if n not in noise_runs]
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
    paper's claims (for another robot than the paper's: the metrics of its runs,
    `prm_sync.report.run_metrics`) and the figures.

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
    from .report import check_claims, format_run_metrics, is_paper_robot, run_metrics

    cmd_model(args)
    print()
    results, noise_runs = _run_all(args, list(VARIANTS), noise_levels(args))
    status = _summarize(results, noise_runs, args.out, after=True)
    runs = list({(r.variant, r.noise): r for r in [*results.values(), *noise_runs.values()]
                 }.values())  # the noise study's run at the scenario's noise once
    if all(is_paper_robot(r) for r in runs):
        print("\nThe paper's claims in this simulation, judged per time window:")
        for line in check_claims(results, noise_runs):
            print(f"  {line}")
        print(f"Why these verdicts, and which of them depend on a choice the paper leaves "
              f"open: {CLAIMS_SECTION}; `prm-sync study` measures them.")
    else:
        robot = getattr(load_model(args).library.meta, "ROBOT", "?")
        print(f"\nThe paper's claims are the 2RPU-2SPR's; this robot ({robot}): generic "
              "metrics of its runs (`prm-sync study` varies the open choices):")
        for line in format_run_metrics([run_metrics(r) for r in runs]).splitlines():
            print(f"  {line}")
    paths = _draw(results, noise_runs, args.out, args.format)
    print(f"\nwrote {len(paths)} figures into {args.out}/")
    return status


def cmd_study(args: argparse.Namespace) -> int:
    """``prm-sync study``: how each open choice of the paper moves its four claims, and the
    metrics of every run, for any robot.

    Runs `prm_sync.study.run` and writes into ``--out`` ``metrics.csv`` (every run's metrics),
    ``study.txt`` (what it prints) and the figure ``metrics.png``; for the paper's robot also
    ``study.csv`` and ``study.png`` (the claims). For another robot the claims are not judged
    (they are the 2RPU-2SPR's) and the points that mean something only for the paper's robot
    are skipped, as are the points of ``actuator_parameters`` for a robot without actuator
    models or joint damping, each with its reason. A run that stops early is a result of the
    study: its metrics say so with the reason, and the exit code is 1.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`build_parser`).

    Returns
    -------
    int
        The exit code: 0, or 1 if a run stopped early (each is listed with its reason).

    Raises
    ------
    CommandError
        For ``--seeds`` outside 1..10000 or a negative ``--workers`` (the bounds table's
        study_seeds, study_workers), an unknown ``--point`` or one that does not apply to the
        robot, or an ``--out`` that cannot be written.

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
    from . import study
    from .report import is_paper_robot

    check_bounds(args, {"seeds": "study_seeds", "workers": "study_workers",
                        "duration": "duration"})
    points: tuple[study.Point, ...] = study.POINTS
    if args.point:
        known = {p.name: p for p in study.POINTS}
        unknown = [n for n in args.point if n not in known]
        if unknown:
            raise CommandError(f"--point: unknown {unknown}; known: {list(known)}")
        points = tuple(known[n] for n in args.point)
    model = load_model(args)  # a bad configuration or model is named before any work
    paper = is_paper_robot(model)
    robot = getattr(model.library.meta, "ROBOT", "?")
    if args.point:
        for p in points:
            if p.paper_only and not paper:
                raise CommandError(f"--point {p.name!r}: only for the paper's robot, the "
                                   f"2RPU-2SPR (this is the {robot}): {p.paper_only}")
            if p.skip_reason(model):
                raise CommandError(f"--point {p.name!r}: not for the {robot}: "
                                   f"{p.skip_reason(model)}")
    skipped = [p for p in points if p.skip_reason(model)]
    writable_dir(args.out, "--out")
    interrupts.keep(f"nothing written to {args.out}/")
    n = (len(points) - len(skipped)) * args.seeds
    print(f"study: {len(points) - len(skipped)} points x {args.seeds} seeds, 5 runs each "
          f"({5 * n} runs)")
    if not paper:
        print(f"robot: {robot} ({', '.join(model.task_coordinates)}): the paper's claims are "
              "the 2RPU-2SPR's; this robot: generic metrics")
    for p in skipped:
        print(f"skipped: {p.name}: {p.skip_reason(model)}")
    bar = reporting.Progress("study", None, interval=2.0, logger=_log)

    def progress(k: int, total: int) -> None:
        bar.total = total
        bar.update(k, f"[{k}/{total}] points x seeds, {bar.elapsed:.0f} s", force=k == total)

    with bar:
        st = study.run(points, range(1, args.seeds + 1), args.config, args.duration,
                       args.workers, progress, library=args.library)
    text = study.format_run(st)
    print(text)
    written = []
    if st.paper:
        study.write_csv(st.rows, args.out / "study.csv")
        written.append(args.out / "study.csv")
    study.write_metrics_csv(st.metrics, args.out / "metrics.csv")
    fileio.write_text(args.out / "study.txt", text)
    written += [args.out / "metrics.csv", args.out / "study.txt"]
    for fmt in args.format:
        for stem in (["study"] if st.paper else []) + ["metrics"]:
            path = args.out / f"{stem}.{fmt}"
            fig = study.figure(st.rows) if stem == "study" else study.metrics_figure(st.metrics)
            with fileio.atomic_path(path) as tmp:
                fig.savefig(tmp, format=fmt)
            written.append(path)
    print("wrote " + ", ".join(map(str, written)))
    if st.paper:
        print(f"How to read it: {CLAIMS_SECTION}.")
    stopped = st.stopped
    if stopped:
        codes: dict[str, int] = {}
        for m in stopped:
            codes[m.run.status] = codes.get(m.run.status, 0) + 1
        print(f"study: {len(stopped)} of the {len(st.metrics)} runs stopped early ("
              + ", ".join(f"{k}: {v}" for k, v in codes.items())
              + "), a result of the study listed above with the reasons (exit code 1)",
              file=sys.stderr)
    return 1 if stopped else 0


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

    print(compare_adaptation(load_model(args), trajectory=args.trajectory, noise=args.noise))
    return 0
