"""The tool commands of the command line: ``prm-sync identify``, ``sweep``,
``sweep-figures``, ``sweep-export``, ``generate``, ``export``, ``excitation`` and
``examples`` (`prm_sync.cli` builds their parsers)."""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import importlib.util
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from types import ModuleType

from prm_sync import config, fileio, units

from . import interrupts, reporting
from .cli_common import CommandError, check_bounds, load_model, writable_dir

_log = logging.getLogger(__name__)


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

    model = load_model(args)
    coords = ", ".join(model.task_coordinates)
    if args.weights is not None and args.unweighted:
        raise CommandError("give --weights or --unweighted, not both")
    if args.weights is not None and len(args.weights) != model.n_x:
        raise CommandError(f"--weights: expected {model.n_x} values, one per task coordinate "
                           f"({coords}) of {model.config.source}, got {len(args.weights)}")
    if args.noise_std is not None and len(args.noise_std) not in (1, model.n_x):
        raise CommandError(f"--noise-std: expected 1 or {model.n_x} values (one per task "
                           f"coordinate: {coords}), got {len(args.noise_std)}")
    weights = "auto" if args.weights is None else args.weights
    if args.unweighted:
        weights = None
    prep = dict(force=args.force, cutoff=args.cutoff, decimation=args.decimation,
                velocity_from=args.velocity_from, hold=args.hold,
                reversal_window=getattr(args, "reversal_window", None))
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
    >>> with contextlib.redirect_stderr(io.StringIO()), \\
    ...         contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["sweep", str(tmp / "spec.toml"), "--workers", "0",
    ...                  "--out", str(tmp / "sweep.csv")])
    >>> summary = out.getvalue().split(" (")[0]              # the result, on stdout
    >>> code, len((tmp / "sweep.csv").read_text().splitlines()), summary.split(" to ")[0]
    (0, 3, 'sweep: wrote 2 rows')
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
    >>> with contextlib.redirect_stderr(io.StringIO()), \\
    ...         contextlib.redirect_stdout(io.StringIO()):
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


def _codegen() -> ModuleType:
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
    writable_dir(out, "--out")
    interrupts.keep(f"nothing written to {out}/")
    start = time.perf_counter()
    ext = None
    # Generated and compiled in a folder beside `out`, moved in when complete: an interrupt
    # or a failure leaves `out` as it was.
    with _staged(out, created=not existed) as stage:
        try:
            with reporting.working(f"generating the C of {cfg.source}", logger=_log):
                kernels = generate(cfg, stage, derivatives=args.derivatives)
        except RuntimeError as exc:  # CodegenError: something the emitter cannot write
            raise CommandError(f"{cfg.source}: {exc}") from None
        for k in kernels:
            print(f"  {k.name:32s} {k.op_total:6d} ops  {k.n_temps:4d} temporaries")
        if not args.no_build:
            try:
                with reporting.working(f"compiling {out}/", logger=_log):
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
        if args.description is None:
            print(f"registered in {pointer}: Model({str(cfg.source)!r}) finds it")
        else:  # Model() of the description's own path would read it as a configuration
            print(f"registered in {pointer}: Model(config.for_description("
                  f"{str(cfg.source)!r})) finds it, and so does Model() of a configuration "
                  f'naming it (description = "...") whose geometry hash is '
                  f"{cfg.geometry_hash()}")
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
    writable_dir(args.out, "DIR")
    interrupts.keep(f"{args.out}/ may hold part of the files; run the command again")
    with tempfile.TemporaryDirectory(prefix="prm-sync-export-") as tmp:
        generated = cfg = None
        if args.config is not None:
            _codegen()
            from .codegen.generate import generate

            cfg = config.load(args.config)
            generated = Path(tmp)
            with reporting.working(f"generating the C of {cfg.source}", logger=_log):
                generate(cfg, generated)
        try:
            written = export(args.out, generated, prefix=args.prefix, cfg=cfg)
        except ExportError as exc:
            raise CommandError(str(exc)) from None
        for path in written:
            print(f"wrote {path}")
    return 0


def cmd_excitation(args: argparse.Namespace) -> int:
    """``prm-sync excitation``: design an excitation trajectory with IPOPT and write it as a
    trajectory file (needs casadi). For the robot of ``--config`` (the built-in 2RPU-2SPR by
    default, or one of a description): its task coordinates, workspace box, strokes, force
    limits and cond_max (`prm_sync.codegen.excitation.design`); the file is one that
    ``prm-sync simulate --config C --trajectory FILE`` reads. The default design takes 15 to 30 s
    for the 2RPU-2SPR; ``--harmonics``, ``--samples`` and ``--max-iter`` make it smaller.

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
    check_bounds(args, {"harmonics": "excitation_harmonics",  # checked before IPOPT
                        "samples": "excitation_samples", "period": "excitation_period",
                        "max_iter": "excitation_max_iter", "seed": "seed"})
    _codegen()
    from .codegen import excitation

    cfg = config.load(args.config)
    if args.out.is_dir():
        raise CommandError(f"--out {args.out}: is a directory (give the trajectory file)")
    writable_dir(args.out.parent, "--out")
    interrupts.keep(f"nothing written to {args.out}")
    traj = excitation.design(cfg, harmonics=args.harmonics, period=args.period,
                             samples=args.samples, max_iter=args.max_iter, seed=args.seed,
                             verbose=getattr(args, "verbose", 0) > 0)
    fileio.write_text(args.out, traj.to_toml())
    scaled = traj.info.get("scaled_to_fit")
    print(f"IPOPT: {traj.info['ipopt_status']}; condition number of the stacked base regressor "
          f"{traj.info['condition_number']:.4g} (default trajectory: "
          f"{excitation.default_trajectory_condition(cfg):.4g}; with unit columns "
          f"{traj.info['condition_number_unit_columns']:.4g}, default "
          f"{excitation.default_trajectory_condition(cfg, unit_columns=True):.4g}); peak "
          "actuator force "
          f"{traj.info['actuator_force_peak_N']:.4g} "
          f"{units.common_of(cfg.limits.actuator_units, units.effort)}"
          + (f"; oscillation scaled by {scaled:.3g} to fit the bounds between the samples"
             if scaled is not None else "") + f"; wrote {args.out}")
    return 0


#: The files of examples/ that ship (package data of prm_sync.examples, pyproject.toml holds
#: the same patterns besides *.py): paths relative to examples/, one pattern per part.
EXAMPLE_PATTERNS = ("*.py", "*.toml", "*.c", "*.h", "Makefile", "robots/*.toml")
#: Files of examples/ that are not examples (the package marker importlib.resources needs).
_NOT_EXAMPLES = frozenset({"__init__.py"})


def _matches(relative: str) -> bool:
    parts = relative.split("/")
    return relative not in _NOT_EXAMPLES and any(
        len(p := pattern.split("/")) == len(parts)
        and all(fnmatch.fnmatchcase(a, b) for a, b in zip(parts, p))
        for pattern in EXAMPLE_PATTERNS)


def example_files() -> dict[str, Traversable]:
    """The shipped examples: path relative to the examples folder -> the file, sorted.

    From the installed package (``importlib.resources.files("prm_sync.examples")``): the
    robot descriptions and configurations (``robots/``), the sweep specs, the excitation
    trajectory, the tutorials and the C examples with their Makefile (`EXAMPLE_PATTERNS`).

    Returns
    -------
    dict of str to importlib.resources.abc.Traversable
        E.g. ``"robots/3rps.toml"`` -> that file (``read_bytes()``, ``read_text()``).

    Raises
    ------
    CommandError
        If the installed package has no examples (an editable install older than them).

    Examples
    --------
    >>> from prm_sync.cli_tools import example_files
    >>> files = example_files()
    >>> "robots/3rps.toml" in files, "tutorial_model.py" in files, "Makefile" in files
    (True, True, True)
    """
    try:
        root = resources.files("prm_sync.examples")
    except ModuleNotFoundError:  # an editable install made before examples/ was mapped
        raise CommandError("the examples are not installed with this prm_sync "
                           "(no prm_sync.examples): reinstall the package (in a checkout: "
                           "pip install -e .)") from None
    found: dict[str, Traversable] = {}
    stack: list[tuple[str, Traversable]] = [("", root)]
    while stack:
        prefix, folder = stack.pop()
        for entry in folder.iterdir():
            relative = prefix + entry.name
            if entry.is_dir():
                if entry.name != "__pycache__":
                    stack.append((relative + "/", entry))
            elif _matches(relative):
                found[relative] = entry
    return dict(sorted(found.items()))


def _copy_examples(files: dict[str, Traversable], into: Path) -> None:
    for name, source in files.items():
        (into / name).parent.mkdir(parents=True, exist_ok=True)
        fileio.write_bytes(into / name, source.read_bytes())


def cmd_examples(args: argparse.Namespace) -> int:
    """``prm-sync examples DIR``: copy the shipped examples into DIR (``--list``: name them).

    DIR must be new or empty: it is then written as a whole or not at all
    (`prm_sync.fileio.atomic_dir`). Into a non-empty DIR only with ``--force``, which
    overwrites the example files there (each atomically) and keeps every other file.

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
        If DIR is missing without ``--list``, is not a directory, or is not empty without
        ``--force``.

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync.cli import main
    >>> out_dir = pathlib.Path(tempfile.mkdtemp()) / "examples"
    >>> with contextlib.redirect_stdout(io.StringIO()):
    ...     code = main(["examples", str(out_dir)])
    >>> code, (out_dir / "robots" / "3rps.toml").is_file()
    (0, True)
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:   # not empty now: refused
    ...     code = main(["examples", str(out_dir)])
    >>> code, err.getvalue().startswith("error: DIR")
    (2, True)
    """
    files = example_files()
    if args.list:
        if args.dir is not None:
            raise CommandError("--list names the examples and copies nothing: give no DIR")
        for name in files:
            print(name)
        return 0
    if args.dir is None:
        raise CommandError("give the directory to copy the examples into (DIR), or --list")
    dest: Path = args.dir
    if dest.exists() and not dest.is_dir():
        raise CommandError(f"DIR {dest}: exists and is not a directory")
    if dest.is_dir() and any(dest.iterdir()) and not args.force:
        raise CommandError(
            f"DIR {dest}: is not empty; give a new or empty directory, or --force to "
            "overwrite the example files in it (its other files are kept)")
    if dest.is_dir():  # filled in place, one file at a time (it may be the working directory)
        interrupts.keep(f"{dest}/: the example files copied so far; run the command again")
        _copy_examples(files, dest)
    else:
        writable_dir(dest.parent, f"DIR {dest}: its folder")
        with fileio.atomic_dir(dest) as tmp:
            _copy_examples(files, tmp)
    tutorials = [n for n in files if n.startswith("tutorial_")]
    print(f"copied {len(files)} example files into {dest}/: robots/ (robot descriptions and "
          f"configurations), {len(tutorials)} tutorials (tutorial_*.py), sweep specs, "
          "excitation.toml, the C examples and their Makefile")
    if tutorials:  # the first tutorial, else the first of the others
        first = "tutorial_model.py" if "tutorial_model.py" in files else tutorials[0]
        print(f"run one:  python {dest / first}")
    return 0
