"""``prm-sync workspace CONFIG``: the workspace map, its volume, figures and a table
(`prm_sync.design`, docs/design.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from . import fileio, reporting
from .cli_common import CommandError, check_bounds, finite, load_model, writable_dir


def _pair(text: str) -> tuple[str, float, float]:
    try:
        name, rest = text.split("=", 1)
        lo, hi = (float(v) for v in rest.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=LOWER:UPPER, got {text!r}") from None
    return name, lo, hi


def _fix(text: str) -> tuple[str, float]:
    try:
        name, value = text.split("=", 1)
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}") from None


def add_workspace(sub: Any) -> None:
    """Register ``workspace`` on the subparsers of `prm_sync.cli.build_parser`.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers.

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.cli_design import add_workspace
    >>> parser = argparse.ArgumentParser()
    >>> add_workspace(parser.add_subparsers())
    >>> parser.parse_args(["workspace", "--grid", "5", "--out", "ws"]).grid
    [5]
    """
    p = sub.add_parser(
        "workspace", help="map the workspace: volume, slices, 3-D view, singularity measures",
        description="Map the poses reachable within the strokes, the passive joints' limits "
        "and the conditioning bounds over a grid or random samples of task coordinates, and "
        "write figures (slice.png, view3d.png), a table (workspace.md, workspace.csv of "
        "every pose) and the arrays (workspace.npz) to --out (docs/design.md).")
    p.add_argument("config", type=Path, nargs="?", default=None, metavar="CONFIG",
                   help="a configuration TOML (default: the paper's robot)")
    p.add_argument("--library", type=Path, default=None,
                   help="directory of a model made by `prm-sync generate --out DIR` "
                   "(default: found by the configuration's geometry)")
    p.add_argument("--axes", nargs="+", default=None, metavar="NAME",
                   help="the mapped task coordinates (default: all of them)")
    p.add_argument("--grid", type=int, nargs="+", default=None, metavar="N",
                   help="points per axis of a cell-centred grid, one count or one per axis "
                   "(default: random samples)")
    p.add_argument("--samples", type=int, default=20000,
                   help="random poses, without --grid (default 20000)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the random samples (default 0)")
    p.add_argument("--range", dest="ranges", type=_pair, action="append", default=[],
                   metavar="NAME=LO:HI",
                   help="a coordinate's range (repeatable; default: the workspace box of a "
                   "description, for the built-in robot z in [0, the largest stroke] and "
                   "angles within alpha_max)")
    p.add_argument("--fix", dest="fixed", type=_fix, action="append", default=[],
                   metavar="NAME=VALUE",
                   help="a value of a coordinate not mapped (repeatable; default: the middle "
                   "of its range)")
    p.add_argument("--cond-max", type=finite, default=None,
                   help="a bound on cond(J0^T J0) tighter than the configuration's "
                   "(default: none beyond limits.cond_max)")
    p.add_argument("--singularity-min", type=finite, default=None,
                   help="a lower bound on the Type II and constraint measures (docs/design.md; "
                   "default: none beyond limits.singularity_min)")
    p.add_argument("--no-box", dest="box", action="store_false",
                   help="lift the description's workspace box (its coordinate ranges) so that "
                   "wider --range values show where the strokes and joint limits cut "
                   "(default: the box applies)")
    p.add_argument("--out", type=Path, required=True, help="the output directory")
    p.set_defaults(func=cmd_workspace)


def cmd_workspace(args: argparse.Namespace) -> int:
    """``prm-sync workspace``: map, figures and table (module docstring).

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
        For a bad option value (named).

    Examples
    --------
    >>> import contextlib, io, pathlib, tempfile
    >>> from prm_sync.cli import main
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> with contextlib.redirect_stdout(io.StringIO()):
    ...     code = main(["workspace", "--samples", "300", "--out", str(out)])
    >>> code
    0
    >>> sorted(p.name for p in out.iterdir())
    ['slice.png', 'view3d.png', 'workspace.csv', 'workspace.md', 'workspace.npz']
    """
    from .design import workspace
    from .design.figures import slice_figure, view3d_figure
    from .design.workspace_map import MAX_POSES
    from .errors import ModelError

    if not 1 <= args.samples <= MAX_POSES:
        raise CommandError(f"--samples: expected an integer in [1, {MAX_POSES}], got "
                           f"{args.samples}")
    check_bounds(args, {"seed": "seed", "cond_max": "cond_max",
                        "singularity_min": "singularity_min"})
    writable_dir(args.out, "--out")
    model = load_model(args)
    grid = None if args.grid is None else (args.grid[0] if len(args.grid) == 1 else args.grid)
    # the poses mapped so far, on stderr (the reporting of every command: -q silences it)
    bar = reporting.Progress("workspace")
    try:
        wmap = workspace(model, args.axes, grid=grid, samples=args.samples, seed=args.seed,
                         ranges={n: (lo, hi) for n, lo, hi in args.ranges},
                         fixed=dict(args.fixed), cond_max=args.cond_max,
                         singularity_min=args.singularity_min, box=args.box,
                         progress=lambda done, total: bar.update(done, f"{done} of {total} poses"))
    except ModelError as exc:
        raise CommandError(str(exc)) from None
    md = wmap.to_markdown()
    fileio.write_text(args.out / "workspace.md", md)
    wmap.to_csv(args.out / "workspace.csv")
    wmap.save(args.out / "workspace.npz")
    for name, fig in (("slice", slice_figure(wmap)), ("view3d", view3d_figure(wmap))):
        with fileio.atomic_path(args.out / f"{name}.png") as tmp:
            fig.savefig(tmp, format="png", dpi=110)
    print(md, end="")
    return 0
