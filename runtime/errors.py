"""The exceptions of the runtime and the C status codes.

Every C function of the model returns a `prm_status` (``runtime/c/prm.h``); in Python it is
`Status`, an `enum.IntEnum` with the same names (without the ``PRM_`` prefix) and values,
built from the enum of the installed header (`header_statuses`), so that statuses have names
also where no compiled library is loaded, e.g. when reading saved results; the tests check
that it agrees with the compiled library's constants, and that the declaration type checkers
see agrees with the header.

The exceptions of the runtime layer, all defined here (the configuration's are in
`prm_sync.config.errors`, the code generator's in `prm_sync.codegen.errors`); the modules that
raise them re-export them under the names scripts already use:

- `ModelError` (a `ValueError`): a call into the model failed, with the C status and the row
  of the batch that failed; also a run's settings that are out of bounds;
- `RunStopped` (a `ModelError`): a condition that ends a closed-loop run (the pose or the
  desired pose outside the workspace, ill-conditioning, a non-finite control), raised by
  `Controller.step`; a run reports it in its result instead;
- `LibraryError` (an `ImportError`): no compiled model could be loaded, or one does not match
  its generated metadata;
- `CommandError`: a bad argument of a subcommand (``error: ...``, exit 2);
- `ExportError` (a `ValueError`): a bad export request (``prm-sync export``);
- `SpecError` (a `ValueError`) and its `TableError`: a bad sweep spec, or a sweep table that
  cannot be used;
- `DaskMissing` (a `RuntimeError`): a sweep needs the ``sweep`` extra;
- `BadValue`: a sweep setting's value is invalid (the spec reader turns it into a `SpecError`
  naming the file and key);
- `Interrupted` (a `KeyboardInterrupt`): SIGINT or SIGTERM (exit 130 / 143).

`prm_sync.build_ffi.CompileError` stays in the build script: it runs stand-alone (in a child
interpreter, before the package is importable) and so imports nothing of the package.
"""

from __future__ import annotations

import re
import signal
from enum import IntEnum
from importlib import resources
from typing import TYPE_CHECKING

_STATUS_DOC = """The C API's ``prm_status`` (``runtime/c/prm.h``): what a model call returned.

``Status.OK`` (0) is success; every other member is the reason of a failure, in the order
in which the C functions check them (see the C API reference): ERR_NULL, ERR_NONFINITE,
ERR_SINGULAR_ALPHA, ERR_ILL_CONDITIONED, ERR_NO_CONVERGENCE, ERR_STROKE, ERR_DOMAIN,
ERR_NONFINITE_OUTPUT, and for simulations ERR_SATURATED and ERR_INTERRUPTED; ERR_WORKSPACE,
ERR_NO_SOLUTION and ERR_JOINT_LIMIT are checked with the pose (docs/c-api); ERR_INFEASIBLE
and ERR_ITERATION_LIMIT come from the force distribution with limits (prm_sync.distribute).
The members are read from the installed header. `ModelError.status` holds one, and
``SimulationResult.status`` is the one a run stopped with.

Examples
--------
>>> from prm_sync import Status
>>> Status.ERR_STROKE
<Status.ERR_STROKE: 6>
>>> Status(6).name
'ERR_STROKE'
"""


if TYPE_CHECKING:
    # For type checkers only (mypy sees the members); at run time Status is built from the
    # header below, the one source of the values. tests/test_docs.py checks the two agree.
    class Status(IntEnum):
        #: Success: every output is finite.
        OK = 0
        #: A required pointer is NULL (C only).
        ERR_NULL = 1
        #: An input is NaN or infinite.
        ERR_NONFINITE = 2
        #: abs(alpha) >= limits.alpha_max (tan and sec are singular at pi/2).
        ERR_SINGULAR_ALPHA = 3
        #: J0^T J0 or M is singular, not positive definite, or its condition estimate exceeds
        #: limits.cond_max; or a singularity measure is below limits.singularity_min.
        ERR_ILL_CONDITIONED = 4
        #: Forward kinematics did not reach limits.fk_residual_max.
        ERR_NO_CONVERGENCE = 5
        #: A limb length lies outside the actuator stroke [stroke_min, stroke_max].
        ERR_STROKE = 6
        #: An argument or a limit is outside its domain (R not a rotation, ...).
        ERR_DOMAIN = 7
        #: Finite inputs gave a non-finite result (overflow).
        ERR_NONFINITE_OUTPUT = 8
        #: An actuator force exceeded force_max (simulations only).
        ERR_SATURATED = 9
        #: The caller asked a running simulation to stop (Ctrl-C; simulations only).
        ERR_INTERRUPTED = 10
        #: A task coordinate outside [limits.X_min, limits.X_max] (a robot of a description).
        ERR_WORKSPACE = 11
        #: The model was generated without this function (pose_from_rotation).
        ERR_UNSUPPORTED = 12
        #: A limb's inverse kinematics has no real solution at the pose (it cannot reach).
        ERR_NO_SOLUTION = 13
        #: A passive joint is beyond its limit at the pose.
        ERR_JOINT_LIMIT = 14
        #: No actuator efforts within their limits produce the task force (prm_distribute.h).
        ERR_INFEASIBLE = 15
        #: The force distribution's active-set method reached its iteration limit.
        ERR_ITERATION_LIMIT = 16


def header_statuses() -> dict[str, int]:
    """The ``prm_status`` enum of the installed C header, name (without ``PRM_``) -> value.

    Returns
    -------
    dict of str to int
        For example ``{'OK': 0, 'ERR_NULL': 1, ...}``, in the header's order.

    Raises
    ------
    ImportError
        If the shipped header has no ``prm_status`` enum (a broken installation).

    Examples
    --------
    >>> from prm_sync.errors import Status, header_statuses
    >>> header_statuses() == {s.name: s.value for s in Status}
    True
    """
    text = resources.files("prm_sync").joinpath("c", "prm.h").read_text()
    body = re.search(r"typedef enum \{(.*?)\} prm_status;", text, re.S)
    if body is None:  # pragma: no cover - the shipped header always has it
        raise ImportError("prm_sync/c/prm.h: the prm_status enum is missing")
    members = re.findall(r"\b(PRM_\w+)\s*=\s*(\d+)", re.sub(r"/\*.*?\*/", "", body[1], flags=re.S))
    return {name.removeprefix("PRM_"): int(v) for name, v in members}


if not TYPE_CHECKING:
    Status = IntEnum("Status", list(header_statuses().items()), module=__name__,
                     qualname="Status")
    Status.__doc__ = _STATUS_DOC


def status_name(status: int) -> str:
    """The C name of a status.

    Parameters
    ----------
    status : int
        A status code (a `Status` or a plain integer).

    Returns
    -------
    str
        ``'PRM_<NAME>'`` for a known status, ``'PRM_STATUS_<n>'`` for a value `Status` does
        not know.

    Examples
    --------
    >>> from prm_sync.errors import status_name
    >>> status_name(6)
    'PRM_ERR_STROKE'
    >>> status_name(42)
    'PRM_STATUS_42'
    """
    try:
        return "PRM_" + Status(status).name
    except ValueError:
        return f"PRM_STATUS_{status}"


class ModelError(ValueError):
    """A call into the model failed; the message names the argument, the row and the value.

    Raised by every method of `~prm_sync.Model`, by `~prm_sync.Controller` and by
    `~prm_sync.simulate` for bad input. It is a `ValueError`, so ``except ValueError`` catches
    it too.

    Parameters
    ----------
    message : str
        What failed, with the values that caused it.
    status : int, optional
        The C status code (`Status`); 0 (the default) means the call was rejected in Python
        (shape, dtype, a setting) before any C call.
    row : int or None, optional
        The failing row of a batch call (0 for a single state), None where there is none.

    Attributes
    ----------
    status : int
        The C status code, 0 for a rejection in Python.
    status_name : str
        ``'PRM_ERR_...'`` (see `status_name`), or ``'ARGUMENT'`` for status 0.
    row : int or None
        The failing batch row.

    Examples
    --------
    >>> from prm_sync import Model, ModelError
    >>> try:
    ...     Model().inverse_kinematics([0.75, 1.5, 0.0])   # |alpha| >= alpha_max
    ... except ModelError as exc:
    ...     print(exc.status_name, exc.row)
    PRM_ERR_SINGULAR_ALPHA 0
    """

    def __init__(self, message: str, status: int = 0, row: int | None = None):
        super().__init__(message)
        self.status = status
        self.status_name = status_name(status) if status else "ARGUMENT"
        self.row = row


class RunStopped(ModelError):
    """A condition that ends a closed-loop run, raised by `~prm_sync.Controller.step`.

    The statuses are those with which `~prm_sync.simulate` stops a run (it returns them in
    ``SimulationResult.status`` instead of raising): the measured pose outside the workspace
    (``ERR_SINGULAR_ALPHA``, ``ERR_STROKE``, ``ERR_WORKSPACE``, ``ERR_NO_SOLUTION``: a limb
    cannot reach, ``ERR_JOINT_LIMIT``), the desired pose outside it
    (``ERR_DOMAIN``), an ill-conditioned J0^T J0 (``ERR_ILL_CONDITIONED``) or a control that
    is not finite (``ERR_NONFINITE_OUTPUT``); the closed-loop driver
    (`prm_sync.closed_loop`) turns it into the result's status. A bad argument (shape,
    non-finite input) is a plain `ModelError`. Being a `ModelError`, ``except ModelError``
    catches it too.

    Parameters
    ----------
    message : str
        What stopped, with the numbers.
    status : int
        The C status (`Status`).

    Attributes
    ----------
    status : int
        The C status.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync import Controller, Model
    >>> from prm_sync.errors import RunStopped, Status
    >>> ctrl = Controller(Model())
    >>> X, zero = np.array([0.75, 0.0, 0.0]), np.zeros(3)
    >>> try:
    ...     ctrl.step([0.75, 1.5, 0.0], zero, X, zero, zero)     # |alpha| >= alpha_max
    ... except RunStopped as exc:
    ...     print(Status(exc.status).name)
    ERR_SINGULAR_ALPHA
    """


#: The statuses that end a run (`RunStopped`), besides ERR_SATURATED and ERR_INTERRUPTED,
#: which only a run (not one controller step) has.
RUN_STOPS = frozenset({Status.ERR_SINGULAR_ALPHA, Status.ERR_STROKE, Status.ERR_WORKSPACE,
                       Status.ERR_DOMAIN, Status.ERR_ILL_CONDITIONED,
                       Status.ERR_NONFINITE_OUTPUT, Status.ERR_NO_SOLUTION,
                       Status.ERR_JOINT_LIMIT, Status.ERR_INFEASIBLE})


class LibraryError(ImportError):
    """No compiled model could be loaded, or one does not match its generated metadata.

    Raised by `~prm_sync.Model` and by `prm_sync.library` when the compiled extension is
    missing or was built for another Python (run ``make build``), when a generated model's
    directory is incomplete, or when a library's generation id differs from its metadata's.

    Examples
    --------
    >>> from prm_sync.library import load
    >>> from prm_sync import LibraryError
    >>> try:
    ...     load("/nonexistent")
    ... except LibraryError as exc:
    ...     print(str(exc).split(";")[0])
    /nonexistent: not a generated model (no prm_meta.json)
    """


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


class ExportError(ValueError):
    """A bad export request (prefix, configuration); the message says which.

    Examples
    --------
    >>> from prm_sync.export import ExportError, normalize_prefix
    >>> try:
    ...     normalize_prefix("2left")
    ... except ExportError as exc:
    ...     print(str(exc).split(":")[0])
    --prefix '2left'
    """


def signal_name(signum: int) -> str:
    """The name of a signal number, e.g. ``"SIGTERM"``.

    Parameters
    ----------
    signum : int
        The signal.

    Returns
    -------
    str

    Examples
    --------
    >>> import signal
    >>> from prm_sync.errors import signal_name
    >>> signal_name(signal.SIGINT)
    'SIGINT'
    """
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class Interrupted(KeyboardInterrupt):
    """The command was interrupted by a signal (SIGINT or SIGTERM).

    A `KeyboardInterrupt`, so that code that stops cleanly on Ctrl-C (a simulation's C loop,
    ``with`` blocks, `prm_sync.fileio`) does the same on SIGTERM.

    Parameters
    ----------
    signum : int
        The signal.

    Examples
    --------
    >>> import signal
    >>> from prm_sync.interrupts import Interrupted
    >>> exc = Interrupted(signal.SIGINT)
    >>> exc.exit_code, exc.signal_name, isinstance(exc, KeyboardInterrupt)
    (130, 'SIGINT', True)
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 for SIGINT, 143 for SIGTERM), as a shell reports it."""
        return 128 + self.signum

    @property
    def signal_name(self) -> str:
        """The signal's name, e.g. ``"SIGINT"``."""
        return signal_name(self.signum)


class SpecError(ValueError):
    """The sweep spec (or the table it writes to) is invalid; the message names key and value.

    Examples
    --------
    >>> from prm_sync.sweep import SpecError, parse_spec
    >>> try:
    ...     parse_spec({"grid": {"noise": []}}, "spec.toml")
    ... except SpecError as exc:
    ...     print(exc)
    spec.toml: [grid] noise = []: expected a non-empty list of values (use [fixed] for one)
    """


class TableError(SpecError):
    """A sweep table that cannot be used as it is (the message names the file, and the line or
    the run id where that says more). A `SpecError`, as the spec's errors are.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep.table import TableError, read_table
    >>> bad = pathlib.Path(tempfile.mkdtemp()) / "t.csv"
    >>> _ = bad.write_bytes(b"\\xff\\xfe")
    >>> try:
    ...     read_table(bad)
    ... except TableError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    not a sweep table (not UTF-8 text at byte 0)
    """


class DaskMissing(RuntimeError):
    """dask.distributed is not installed (the message says how to install it).

    Examples
    --------
    >>> from prm_sync.sweep import DaskMissing
    >>> issubclass(DaskMissing, RuntimeError)
    True
    """


class BadValue(Exception):
    """A sweep setting's value is invalid: the reason, without the key (the sweep spec's reader
    adds the file, section and key, and raises a `SpecError`).

    Examples
    --------
    >>> from prm_sync.sweep.settings import canonical
    >>> from prm_sync.errors import BadValue
    >>> try:
    ...     canonical("variant", "pid")
    ... except BadValue as exc:
    ...     print(exc)
    expected one of smc, high_gain, high_frequency
    """
