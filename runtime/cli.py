"""The command line: `prm-sync SUBCOMMAND` (also `python -m prm_sync SUBCOMMAND`).

Exit codes, for every subcommand: 0 done; 1 a run stopped early (the reason is printed);
2 bad input (configuration, arguments, files; the message names it), printed as
`error: ...` without a traceback; 130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the
command ends its child processes, removes its partial outputs and prints one line,
``interrupted: COMMAND (SIGNAL); what was kept`` (see `prm_sync.interrupts`).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import prm_sync
from prm_sync import config
from prm_sync.config import VARIANTS

from . import cli_design, interrupts, reporting
from .cli_common import (
    CLAIMS_SECTION,
    FIGURE_FORMATS,
    FORCE_CHOICES,
    NOISE_CONTROLLER,
    NOISE_LEVELS,
    CommandError,
    finite,
    periods,
)
from .cli_data import add_series, cmd_series
from .cli_runs import (
    cmd_adaptation,
    cmd_demo,
    cmd_figures,
    cmd_model,
    cmd_simulate,
    cmd_study,
)
from .cli_tools import (
    cmd_examples,
    cmd_excitation,
    cmd_export,
    cmd_generate,
    cmd_identify,
    cmd_sweep,
    cmd_sweep_export,
    cmd_sweep_figures,
)
from .cli_view import add_view
from .errors import LibraryError
from .run_settings import CLI_FIELDS

#: SIGPIPE's number (13 on POSIX; Windows has no such signal): exit 141 on a broken pipe.
SIGPIPE = int(getattr(signal, "SIGPIPE", 13))

__all__ = ["CLAIMS_SECTION", "FIGURE_FORMATS", "FORCE_CHOICES", "NOISE_CONTROLLER",
           "NOISE_LEVELS", "CommandError", "build_parser", "cmd_adaptation", "cmd_demo",
           "cmd_examples", "cmd_excitation", "cmd_export", "cmd_export_model", "cmd_figures",
           "cmd_generate",
           "cmd_identify", "cmd_model", "cmd_series", "cmd_simulate", "cmd_study", "cmd_sweep",
           "cmd_sweep_export", "cmd_sweep_figures", "main"]

#: What a field's kind of option takes on the command line (RunSettings' metadata).
KINDS: dict[str, dict[str, Any]] = {
    "number": {"type": finite}, "integer": {"type": int}, "periods": {"type": periods},
    "numbers": {"type": finite, "nargs": "+"}, "path": {"type": Path}, "choice": {}}


def common_options(p: argparse.ArgumentParser, library: bool = True) -> None:
    """--config and (unless `library` is False) --library, of most subcommands."""
    p.add_argument("--config", type=Path, default=None,
                   help="robot configuration TOML (default: the paper's robot)")
    if library:
        p.add_argument("--library", type=Path, default=None,
                       help="directory of a model made by `prm-sync generate --out DIR` "
                            "(default: found by the configuration's geometry)")


def run_options(p: argparse.ArgumentParser, command: str) -> None:
    """The options of a run command, one per field of `prm_sync.run_settings.RunSettings`
    that has one (its metadata: option, kind, help, choices), for `command` ("simulate", or
    "runs" for figures and demo)."""
    for f in CLI_FIELDS:
        m = f.metadata
        if m["commands"] == "simulate" and command != "simulate":
            continue
        extra: dict[str, Any] = dict(KINDS[m["kind"]])
        if m["kind"] == "choice":
            extra["choices"] = m["choices"]
        if m["metavar"]:
            extra["metavar"] = m["metavar"]
        p.add_argument(m["option"], dest=f.name, default=None, help=m["help"], **extra)


def _run_command(sub: Any, name: str, func: Callable[[argparse.Namespace], int],
                 help_: str) -> argparse.ArgumentParser:
    p: argparse.ArgumentParser = sub.add_parser(name, help=help_, description=help_)
    common_options(p)
    p.add_argument("--out", type=Path, default=Path("results"),
                   help="directory for results and figures (default: results)")
    run_options(p, "simulate" if name == "simulate" else "runs")
    p.set_defaults(func=func)
    return p


def _add_runs(sub: Any) -> None:
    """simulate, figures and demo."""
    sim = _run_command(sub, "simulate", cmd_simulate,
                       "run the paper scenario, save .npz and summary.csv")
    sim.add_argument("--controller", choices=(*VARIANTS, "all"), default="all",
                     help="the controller to run: smc (AS-SMC), high_gain, high_frequency, or "
                          "all three one after the other")
    sim.add_argument("--plant", type=Path, default=None,
                     help="simulate the plant with theta of an .npz written by identify "
                          "--save (default: the configured parameters)")
    for name, func, help_ in (
            ("figures", cmd_figures, "draw the paper's Figures 9-18 (runs what is missing)"),
            ("demo", cmd_demo, "model, all three controllers, noise study, summary, figures")):
        p = _run_command(sub, name, func, help_)
        p.add_argument("--format", action="append", choices=FIGURE_FORMATS, default=None,
                       help="figure file format (repeatable; default: png)")


def _add_model(sub: Any) -> None:
    """model."""
    m = sub.add_parser("model", help="print the model at the home pose")
    common_options(m)
    m.set_defaults(func=cmd_model)


def _add_generate(sub: Any) -> None:
    """generate."""
    gen = sub.add_parser("generate", help="emit the C model for a robot and compile it",
                         description="Emit the C model of a configuration's robot (its "
                         "[geometry], or the robot description it names) and compile it for "
                         "this Python; Model(config) then finds it.")
    common_options(gen, library=False)
    gen.add_argument("--description", type=Path, default=None,
                     help="a robot description (docs/robots.md) instead of --config: the "
                          "model that a configuration naming it uses (limits compiled in: "
                          "the defaults of robot.toml)")
    gen.add_argument("--out", type=Path, default=None,
                     help="output directory (default: the model cache, see prm_sync.library)")
    gen.add_argument("--no-build", action="store_true",
                     help="only write the sources (make generate uses this for generated/)")
    gen.add_argument("--derivatives", action="store_true",
                     help="also emit the derivative kernels (prm_forward_dynamics_derivatives, "
                          "prm_actuator_forces_derivatives; docs/c_api.rst); default: off, "
                          "and those functions return PRM_ERR_UNSUPPORTED")
    gen.set_defaults(func=cmd_generate)


def _add_export_model(sub: Any) -> None:
    """export-model."""
    em = sub.add_parser(
        "export-model", help="write a robot as MJCF (MuJoCo) or URDF with its loop closures",
        description="Write the mechanism of a robot description (or of the description a "
        "configuration names) as MJCF, with the loop closures as equality constraints, the "
        "actuators, bodies, transmissions and friction, or as URDF of the spanning tree and "
        "a sidecar NAME.closures.json of the closures (docs/export.md). Needs casadi.")
    em.add_argument("source", type=Path, nargs="?", default=None, metavar="CONFIG_OR_DESCRIPTION",
                    help="a robot description (docs/robots.md) or a configuration TOML "
                         "(default: the paper's robot)")
    em.add_argument("--format", choices=("mjcf", "urdf"), required=True,
                    help="mjcf: one MuJoCo XML file; urdf: the URDF and its closure sidecar")
    em.add_argument("--out", type=Path, required=True,
                    help="the file to write (urdf: the sidecar goes beside it, "
                         "NAME.closures.json)")
    em.set_defaults(func=cmd_export_model)


def cmd_export_model(args: argparse.Namespace) -> int:
    """``prm-sync export-model``: a description as MJCF or URDF (`codegen.export_model`).

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
        0.

    Raises
    ------
    CommandError
        If casadi is missing, or the source is not a readable description or configuration.

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync.cli import main
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "robot.xml"
    >>> with contextlib.redirect_stdout(io.StringIO()) as text:
    ...     code = main(["export-model", "--format", "mjcf", "--out", str(out)])
    >>> code, out.read_text().startswith("<mujoco")
    (0, True)
    """
    import importlib.util
    import tomllib

    if importlib.util.find_spec("casadi") is None:
        raise CommandError("export-model needs casadi: pip install 'prm-sync[codegen]'")
    from .codegen import description
    from .codegen.export_model import ExportError, export

    try:
        if args.source is None:
            desc = description.from_config(config.load())
        else:
            try:
                data = tomllib.loads(args.source.read_text())
            except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
                raise CommandError(f"{args.source}: {exc}") from None
            desc = (description.load(args.source) if "coordinates" in data
                    else description.for_config(config.load(args.source)))
        if args.out.parent and not args.out.parent.is_dir():
            raise CommandError(f"--out: no directory {args.out.parent}")
        written = export(desc, args.format, args.out)
    except (ValueError, ExportError) as exc:
        raise CommandError(str(exc)) from None
    for path in written:
        print(f"wrote {path}")
    return 0


def _add_study(sub: Any) -> None:
    """study."""
    st = sub.add_parser(
        "study", help="how each choice the paper leaves open moves its four claims",
        description="Run the default scenario with one open choice changed at a time (the "
        "disturbance's place and hold, sensor noise, AS-SMC's norm, epsddot, theta_hat(0), "
        "Gamma, the initial error, the paper-estimates scenario; for a robot with actuator "
        "models also their parameters held or left out), for several seeds, and judge the "
        "paper's four claims per time window.")
    common_options(st)
    st.add_argument("--out", type=Path, default=Path("results/study"),
                    help="directory for study.csv, study.txt and the figure "
                         "(default: results/study)")
    st.add_argument("--seeds", type=int, default=3, help="disturbance seeds 1..N (default 3)")
    st.add_argument("--duration", type=finite, default=None, help="seconds (default: config)")
    st.add_argument("--workers", type=int, default=None,
                    help="processes (default: one per core; 1: in this process)")
    st.add_argument("--point", action="append", default=None,
                    help="only this study point, by name (repeatable)")
    st.add_argument("--format", action="append", choices=FIGURE_FORMATS, default=None,
                    help="figure file format (repeatable; default: png)")
    st.set_defaults(func=cmd_study)


def _add_identify(sub: Any) -> None:
    """identify."""
    ident = sub.add_parser(
        "identify", help="base parameters (least squares) and physically consistent standard "
        "parameters from a logged run",
        description="Identify from a .npz or .csv log: t, X (or q), [Xdot or qdot], [Xddot], "
        "F_X or tau_a [and tau_d]. A simulator log (prm-sync simulate, SimulationResult.save) "
        "identifies exactly; a measured log (no Xddot) is low-pass filtered in parallel "
        "(pose/velocity and force), differentiated and decimated.")
    ident.add_argument("log", type=Path, help=".npz or .csv log")
    common_options(ident)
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
    ident.add_argument("--cutoff", type=finite, default=None,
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
                            "default when the force comes from tau_a and the log is at the "
                            "configuration's control rate)")
    ident.add_argument("--noise-std", type=finite, nargs="+", default=None,
                       help="stated noise of the force per component (N, N m) for the "
                            "residual check (default: from the log's disturbance)")
    ident.add_argument("--weights", type=finite, nargs="+", default=None, metavar="W",
                       help="weights of the rows, one per task coordinate (e.g. z, alpha, "
                            "beta; default: 1 / the residual RMS of each, from a first pass)")
    ident.add_argument("--unweighted", action="store_true", help="weight 1 for every row")
    ident.add_argument("--reversal-window", type=finite, default=None, metavar="SECONDS",
                       help="a robot with Coulomb friction, measured log: drop the samples "
                            "this close to a reversal of an actuator's filtered velocity "
                            "(default 3 / the cut-off; 0 keeps them)")
    ident.set_defaults(func=cmd_identify)


def _add_adaptation(sub: Any) -> None:
    """adaptation."""
    adapt = sub.add_parser("adaptation", help="standard vs base adapted parameters")
    common_options(adapt)
    adapt.add_argument("--trajectory", type=Path, default=None,
                       help="a trajectory file (default: the configured trajectory)")
    adapt.add_argument("--noise", type=finite, default=None, help="disturbance amplitude")
    adapt.set_defaults(func=cmd_adaptation)


def _add_sweep(sub: Any) -> None:
    """sweep, sweep-figures and sweep-export."""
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


def _add_excitation(sub: Any) -> None:
    """excitation."""
    exc = sub.add_parser("excitation", help="design an excitation trajectory (IPOPT)")
    common_options(exc, library=False)
    exc.add_argument("--out", type=Path, default=Path("results/excitation.toml"),
                     help="the trajectory file to write (simulate --trajectory reads it)")
    exc.add_argument("--harmonics", type=int, default=5,
                     help="harmonics of the Fourier series per task coordinate")
    exc.add_argument("--period", type=finite, default=8.0,
                     help="period of the trajectory (s)")
    exc.add_argument("--samples", type=int, default=120,
                     help="instants where the bounds and the information matrix are evaluated")
    exc.add_argument("--max-iter", type=int, default=200, help="IPOPT iterations per solve")
    exc.add_argument("--seed", type=int, default=1, help="seed of the starting coefficients")
    exc.set_defaults(func=cmd_excitation)


def _add_export(sub: Any) -> None:
    """export."""
    export = sub.add_parser(
        "export", help="write the C for embedding, with build files and a guide, into a folder",
        description="Write the model's C (emitted kernels, checked API, controllers), "
        "prm_params.h (the configuration's controller parameters and scenario), "
        "CMakeLists.txt (also installs a CMake package: find_package(prm)), prm.mk, "
        "EMBEDDING.md, main.c, the C++17 wrapper prm.hpp and controller_example.cpp (the "
        "controller in a ros2_control controller's shape) into DIR.")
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


def _add_examples(sub: Any) -> None:
    """examples."""
    ex = sub.add_parser(
        "examples", help="copy the examples (robots, sweep specs, tutorials, C) into a folder",
        description="Copy the shipped examples into DIR: the robot descriptions and "
        "configurations (robots/), the sweep specs, the excitation trajectory, the tutorials "
        "(tutorial_*.py) and the C examples with their Makefile. DIR must be new or empty "
        "(then it is written whole or not at all), unless --force.")
    ex.add_argument("dir", type=Path, nargs="?", default=None, metavar="DIR",
                    help="folder to copy into (e.g. examples)")
    ex.add_argument("--force", action="store_true",
                    help="into a non-empty DIR: overwrite the example files, keep the others")
    ex.add_argument("--list", action="store_true",
                    help="print the example files (relative paths) and copy nothing")
    ex.set_defaults(func=cmd_examples)


class _Version(argparse.Action):
    """--version, the package's version read only when asked for."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        print(f"prm-sync {prm_sync.__version__}")
        parser.exit()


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
        epilog="Results (tables, numbers, the files written) go to stdout; progress, messages "
        "and errors to stderr (-q: warnings and errors only, -qq: errors only, -v: debug "
        "messages too; every command takes -q/-v). Exit codes: 0 done, 1 a run stopped "
        "early, 2 bad input, 130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM (one line "
        "says what was kept), 141 when the reader of its output left (SIGPIPE, e.g. | head).")
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="show the program's version number and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for add in (_add_generate, _add_model, _add_runs, _add_study, _add_identify,
                _add_adaptation, _add_sweep, _add_excitation, _add_export, _add_export_model,
                _add_examples, add_series, add_view, cli_design.add_workspace):
        add(sub)
    reporting.add_options(parser)  # last: -q/-v and the defaults' help for every command
    return parser


def _named_by_option(message: str, parser: argparse.ArgumentParser,
                     args: argparse.Namespace) -> str:
    """A message that names a setting by its field ("sigma: ...") names the option it came
    from instead ("--sigma: ..."), when that option was given."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for action in sub.choices[args.command]._actions:
        given = getattr(args, action.dest, None)
        if (action.option_strings and given is not None and given != action.default
                and message.startswith(f"{action.dest}: ")):
            return str(action.option_strings[-1]) + message[len(action.dest):]
    return message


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
        interrupted (130 SIGINT, 143 SIGTERM; ``interrupted: ...`` on stderr), 141 when the
        reader of its standard output left (a broken pipe: nothing is printed).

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
    with interrupts.handling(args.command) as note, \
            reporting.configured(args.quiet, args.verbose):
        try:
            return int(args.func(args))
        except KeyboardInterrupt as exc:  # Interrupted (SIGINT, SIGTERM), or a bare Ctrl-C
            signum = exc.signum if isinstance(exc, interrupts.Interrupted) else signal.SIGINT
            interrupts.end_children()  # those the command's own unwinding did not end
            print(note.message(signum), file=sys.stderr, flush=True)
            return 128 + signum
        except (config.ConfigError, ValueError, LibraryError, CommandError) as exc:
            print(f"error: {_named_by_option(str(exc), parser, args)}", file=sys.stderr)
            return 2
        except BrokenPipeError:  # stdout's reader left (`prm-sync ... | head`): as SIGPIPE
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # so that the exit's flush cannot fail
            return 128 + SIGPIPE
        except OSError as exc:  # a file that cannot be read or written, named by the OS
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
