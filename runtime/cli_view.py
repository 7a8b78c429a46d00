"""``prm-sync animate``: an animation of a saved run (`prm_sync.animate`); `prm_sync.cli`
registers its parser (`add_view`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .config import VARIANTS
from .errors import CommandError


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _at_least_one(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def add_view(sub: Any) -> None:
    """The parser of ``prm-sync animate``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of `prm_sync.cli.build_parser`.

    Examples
    --------
    >>> from prm_sync.cli import build_parser
    >>> args = build_parser().parse_args(["animate", "results", "--out", "run.gif"])
    >>> args.fps, args.stride, args.controller, args.func.__name__
    (25.0, None, None, 'cmd_animate')
    """
    from .animate import DPI, FORMATS, FPS

    p = sub.add_parser(
        "animate", help="an animation (GIF or MP4) of a saved run: the robot in 3-D",
        description="Draw a run saved by `prm-sync simulate` frame by frame: the robot at the "
        "measured pose, the desired pose as a transparent ghost, the time and the tracking "
        "errors X_d - X in a caption (docs/viewing.md). GIF needs nothing more; MP4 needs "
        "ffmpeg (the extra video: pip install 'prm-sync[video]', or ffmpeg on the PATH).")
    p.add_argument("result", type=Path, metavar="RESULT",
                   help="a run's .npz, or the directory `prm-sync simulate --out` wrote "
                        "(then --controller picks the run)")
    p.add_argument("--out", type=Path, required=True,
                   help=f"the animation to write: {' or '.join(FORMATS)} (written beside, "
                        "then renamed; required, no default)")
    p.add_argument("--controller", choices=VARIANTS, default=None,
                   help="which controller's run of a RESULT directory (default: smc, else the "
                        "only run there); for a file, checked against its run")
    p.add_argument("--fps", type=_positive, default=FPS,
                   help=f"frames per second (default: {FPS:g})")
    p.add_argument("--stride", type=_at_least_one, default=None,
                   help="draw every N-th logged sample (default: the stride that plays the "
                        "run in real time at --fps)")
    p.add_argument("--dpi", type=_at_least_one, default=DPI,
                   help=f"resolution of the 5.5 x 5 in frames (default: {DPI})")
    p.add_argument("--workspace", action="store_true",
                   help="also draw the platform origin's workspace box (a robot of a "
                        "description; default: off)")
    p.add_argument("--config", type=Path, default=None,
                   help="the robot configuration TOML the run was simulated with (default: "
                        "the paper's robot)")
    p.add_argument("--library", type=Path, default=None,
                   help="directory of a model made by `prm-sync generate --out DIR` "
                        "(default: found by the configuration's geometry)")
    p.set_defaults(func=cmd_animate)


def _result_file(result: Path, controller: str | None) -> Path:
    """The .npz of RESULT: the file, or the controller's run in the directory."""
    if not result.is_dir():
        if not result.exists():
            raise CommandError(f"RESULT {result}: no such file or directory")
        return result
    if controller is not None:
        path = result / f"{controller}.npz"
        if not path.exists():
            raise CommandError(f"RESULT {result}: no run of --controller {controller} "
                               f"({path.name})")
        return path
    found = [v for v in VARIANTS if (result / f"{v}.npz").exists()]
    if not found:
        raise CommandError(f"RESULT {result}: no controller's run (" +
                           ", ".join(f"{v}.npz" for v in VARIANTS) + ") in the directory")
    return result / f"{'smc' if 'smc' in found else found[0]}.npz"


def cmd_animate(args: argparse.Namespace) -> int:
    """``prm-sync animate``: write the animation of a saved run (`prm_sync.animate.animate`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (`add_view`).

    Returns
    -------
    int
        The exit code: 0.

    Raises
    ------
    CommandError, ModelError, ValueError, OSError
        For a bad argument or file (`prm_sync.cli.main` prints ``error: ...``, exit 2).

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync import simulate
    >>> from prm_sync.cli import main
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> simulate(duration=0.2).save(d / "smc.npz")
    >>> with contextlib.redirect_stdout(io.StringIO()) as out:
    ...     code = main(["animate", str(d), "--out", str(d / "run.gif"), "--fps", "10",
    ...                  "--dpi", "40"])
    >>> code, out.getvalue().split(" (")[0] == f"wrote {d / 'run.gif'}"
    (0, True)
    """
    from .animate import FORMATS, animate
    from .cli_common import load_model
    from .results import SimulationResult

    out: Path = args.out
    if out.suffix.lower() not in FORMATS:
        raise CommandError(f"--out {out}: unknown animation format {out.suffix or '(none)'!r} "
                           f"(expected {' or '.join(FORMATS)})")
    if not out.parent.is_dir():
        raise CommandError(f"--out {out}: no such directory {out.parent}")
    path = _result_file(args.result, args.controller)
    result = SimulationResult.load(path)
    if args.controller is not None and result.variant != args.controller:
        raise CommandError(f"RESULT {path}: a run of {result.variant}, not --controller "
                           f"{args.controller}")
    model = load_model(args)
    frames = animate(result, model, out, fps=args.fps, stride=args.stride, dpi=args.dpi,
                     workspace=args.workspace, where=str(path))
    print(f"wrote {out} ({frames} frames at {args.fps:g} fps, {result.label} of {path})")
    return 0
