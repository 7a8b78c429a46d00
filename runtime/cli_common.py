"""What the subcommands of the command line share: `CommandError`, the model of the
arguments, the checks of output folders and of numbers (`prm_sync.cli` builds the parser)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import fileio
from .errors import CommandError, ModelError

if TYPE_CHECKING:
    from .model import Model

NOISE_LEVELS = [5.0, 10.0, 40.0]  # paper Fig. 15
#: The README section that explains the verdicts of the claims (printed by the demo).
CLAIMS_SECTION = ("README.md, section \"The paper's claims: what the control law decides and "
                  "what a choice decides\"")
NOISE_CONTROLLER = "high_frequency"
FIGURE_FORMATS = ("png", "pdf", "svg")
FORCE_CHOICES = ("auto", "received", "commanded")


__all__ = ["CLAIMS_SECTION", "FIGURE_FORMATS", "FORCE_CHOICES", "NOISE_CONTROLLER",
           "NOISE_LEVELS", "CommandError"]


def load_model(args: argparse.Namespace) -> Model:
    """The model of the arguments: --config, --library, and the plant of --plant."""
    from .model import Model

    theta = None
    if getattr(args, "plant", None) is not None:
        from .identification import load_parameters

        theta = load_parameters(Model(args.config, library=getattr(args, "library", None)),
                                args.plant)
        try:
            return Model(args.config, library=getattr(args, "library", None), theta=theta)
        except ModelError as exc:  # a non-physical plant: name the file it came from
            raise CommandError(f"--plant {args.plant}: {exc}") from None
    return Model(args.config, library=getattr(args, "library", None), theta=theta)

def writable_dir(path: Path, what: str) -> None:
    """Create a directory for output and check that it takes files, before any work is done;
    a CommandError naming the option otherwise."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise CommandError(f"{what} {path}: cannot create the directory: "
                           f"{getattr(exc, 'strerror', None) or exc}") from None
    probe = fileio.temp_path(path / "write-test")  # a leftover is a known temporary name
    try:
        try:
            probe.write_bytes(b"")
        finally:
            probe.unlink(missing_ok=True)
    except OSError as exc:
        raise CommandError(f"{what} {path}: cannot write into the directory: "
                           f"{exc.strerror or exc}") from None


def finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def check_bounds(args: argparse.Namespace, options: dict[str, str]) -> None:
    """Refuse an option's value outside its setting's bounds (the one table,
    `prm_sync.config.settings.BOUNDS`), naming the option; None (not given) passes.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    options : dict
        Option dest -> its key in BOUNDS.

    Raises
    ------
    CommandError
        ``--OPTION: WHY, got VALUE`` for the first value out of bounds.

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.cli_common import CommandError, check_bounds
    >>> try:
    ...     check_bounds(argparse.Namespace(seed=-1), {"seed": "seed"})
    ... except CommandError as exc:
    ...     print(exc)
    --seed: must be at least 0, got -1
    """
    from prm_sync.config.settings import BOUNDS, shown

    for option, key in options.items():
        value = getattr(args, option)
        why = BOUNDS[key].problem(value) if value is not None else None
        if why is not None:
            raise CommandError(f"--{option.replace('_', '-')}: {why}, got {shown(value)}")


def periods(text: str) -> int:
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
