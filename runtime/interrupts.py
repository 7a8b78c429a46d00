"""Interrupting a command: SIGINT (Ctrl-C) and SIGTERM end it with one line and exit 130/143.

`handling` (used by `prm_sync.cli.main`) installs handlers of both signals that raise
`Interrupted`, a `KeyboardInterrupt`, so that SIGTERM unwinds the same way as Ctrl-C: ``with``
blocks close their files and remove their temporary ones (`prm_sync.fileio`), the compiler's
process group is ended (`prm_sync.build_ffi.compile_extension`), a Dask cluster is closed. A
command says what it has kept as it goes (`keep`); `main` then ends any child process still
running (`end_children`), prints ``interrupted: COMMAND (SIGNAL); WHAT WAS KEPT`` on stderr
and returns 128 + the signal number. A second signal while the first unwinds ends the process
at once (the child processes too), with the same line.

Examples
--------
>>> import os, signal
>>> from prm_sync import interrupts
>>> with interrupts.handling("demo") as note:
...     try:
...         interrupts.keep("1 of 2 runs saved")
...         os.kill(os.getpid(), signal.SIGTERM)
...     except interrupts.Interrupted as exc:
...         print(note.message(exc.signum), exc.exit_code)
interrupted: demo (SIGTERM); 1 of 2 runs saved 143
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from types import FrameType
from typing import Any

from .errors import Interrupted, signal_name

#: The signals a command is interrupted by (SIGTERM where the platform has it).
SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None)
NOTHING = "nothing written"




class Note:
    """What an interrupted command kept: the line `prm_sync.cli.main` prints.

    Parameters
    ----------
    command : str
        The command's name (``simulate``, ``sweep``, ...).
    kept : str, optional
        What has been kept so far (default ``"nothing written"``); `keep` updates it.

    Examples
    --------
    >>> from prm_sync.interrupts import Note
    >>> Note("generate", "nothing written to out/").message(2)
    'interrupted: generate (SIGINT); nothing written to out/'
    """

    def __init__(self, command: str, kept: str = NOTHING) -> None:
        self.command, self.kept = command, kept

    def message(self, signum: int) -> str:
        """The one line: ``interrupted: COMMAND (SIGNAL); KEPT``.

        Parameters
        ----------
        signum : int
            The signal.

        Returns
        -------
        str

        Examples
        --------
        >>> from prm_sync.interrupts import Note
        >>> Note("model").message(15)
        'interrupted: model (SIGTERM); nothing written'
        """
        return f"interrupted: {self.command} ({signal_name(signum)}); {self.kept}"


class _State:
    def __init__(self) -> None:
        self.note: Note | None = None
        self.received: int | None = None
        self.deferring = 0
        self.pid = os.getpid()


_STATE = _State()


def keep(kept: str) -> None:
    """Say what the running command has kept, for the line printed if it is interrupted.

    Outside `handling` (the library used from Python) this does nothing.

    Parameters
    ----------
    kept : str
        E.g. ``"2 of 3 runs saved in results/"``; replaces what was said before.

    Examples
    --------
    >>> from prm_sync import interrupts
    >>> with interrupts.handling("simulate") as note:
    ...     interrupts.keep("1 of 3 runs saved in results/")
    >>> note.kept
    '1 of 3 runs saved in results/'
    """
    if _STATE.note is not None:
        _STATE.note.kept = kept


def received() -> int | None:
    """The signal received since `handling` began, or None.

    Code that stops cleanly on a KeyboardInterrupt and returns (a simulation returns its
    samples with status ERR_INTERRUPTED) calls `check` afterwards to go on unwinding.

    Returns
    -------
    int or None

    Examples
    --------
    >>> from prm_sync import interrupts
    >>> interrupts.received() is None
    True
    """
    return _STATE.received


def check() -> None:
    """Raise `Interrupted` if a signal was received (one that code caught and stopped on).

    Raises
    ------
    Interrupted
        With the signal received, if any.

    Examples
    --------
    >>> from prm_sync import interrupts
    >>> interrupts.check()              # no signal: nothing happens
    """
    if _STATE.received is not None:
        raise Interrupted(_STATE.received)


def _handler(signum: int, frame: FrameType | None) -> None:
    if os.getpid() != _STATE.pid:  # a forked child (a process pool's): its parent ends it
        return
    if _STATE.received is None:
        _STATE.received = signum
        if not _STATE.deferring:
            raise Interrupted(signum)
        return
    # A second signal: the first one's unwinding is too slow for the user. End now.
    end_children(timeout=0.2)
    note = _STATE.note or Note("prm-sync")
    try:
        print(note.message(_STATE.received) + " (ended by a second signal)", file=sys.stderr,
              flush=True)
    finally:
        os._exit(128 + _STATE.received)


@contextlib.contextmanager
def handling(command: str) -> Iterator[Note]:
    """SIGINT and SIGTERM raise `Interrupted` inside the block; the handlers before are
    restored at its end.

    In a thread other than the main one (where Python cannot set signal handlers), and for
    a signal the process was started with ignored (``nohup``, a background job), nothing is
    installed.

    Parameters
    ----------
    command : str
        The command's name, for the line (`Note.message`).

    Yields
    ------
    Note
        What the command keeps (updated by `keep`).

    Examples
    --------
    >>> import os, signal
    >>> from prm_sync import interrupts
    >>> with interrupts.handling("model") as note:
    ...     try:
    ...         os.kill(os.getpid(), signal.SIGINT)
    ...     except interrupts.Interrupted as exc:
    ...         print(exc.exit_code, note.kept)
    130 nothing written
    """
    outer = (_STATE.note, _STATE.received)
    _STATE.note, _STATE.received, _STATE.pid = Note(command), None, os.getpid()
    before: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                before[signum] = signal.signal(signum, _handler)
    try:
        yield _STATE.note
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)
        _STATE.note, _STATE.received = outer


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A step that must not be cut in two (renaming a finished folder into place): a signal
    received inside is raised at its end.

    Yields
    ------
    None
        The block runs with the signal held.

    Raises
    ------
    Interrupted
        At the end of the block, if a signal was received inside it.

    Examples
    --------
    >>> import os, signal
    >>> from prm_sync import interrupts
    >>> done = []
    >>> with interrupts.handling("x"):
    ...     try:
    ...         with interrupts.deferred():
    ...             os.kill(os.getpid(), signal.SIGTERM)
    ...             done.append("the step")
    ...     except interrupts.Interrupted as exc:
    ...         done.append(exc.signal_name)
    >>> done
    ['the step', 'SIGTERM']
    """
    _STATE.deferring += 1
    try:
        yield
    finally:
        _STATE.deferring -= 1
    if not _STATE.deferring:
        check()


@contextlib.contextmanager
def children_ignore_sigint() -> Iterator[None]:
    """Child processes started inside the block ignore SIGINT (their children too).

    A terminal's Ctrl-C goes to the whole process group: without this, Dask's worker
    processes would print their own KeyboardInterrupt tracebacks. SIGINT is ignored while
    the block runs (an ignored signal stays ignored across exec, and Python then installs no
    handler of its own), so a Ctrl-C inside the block is lost: keep it short (starting a
    cluster). The command ends those children itself on an interrupt (`end_children`).
    Outside the main thread (where Python cannot set handlers) it does nothing.

    Yields
    ------
    None
        The block runs with SIGINT ignored; the earlier handler is back when it ends.

    Examples
    --------
    >>> import subprocess, sys
    >>> from prm_sync.interrupts import children_ignore_sigint
    >>> with children_ignore_sigint():
    ...     child = subprocess.run([sys.executable, "-c", "import signal; "
    ...                             "print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)"],
    ...                            capture_output=True, text=True)
    >>> child.stdout.strip()
    'True'
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def children(pid: int | None = None) -> list[int]:
    """The process ids of a process's descendants (children, theirs, ...), on Linux from
    /proc, elsewhere with psutil if it is installed (else none).

    Parameters
    ----------
    pid : int, optional
        The process (default: this one).

    Returns
    -------
    list of int
        Parents before their children.

    Examples
    --------
    >>> import subprocess, sys
    >>> from prm_sync.interrupts import children
    >>> p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(5)"])
    >>> p.pid in children()
    True
    >>> p.kill(); p.wait() != 0
    True
    """
    root = os.getpid() if pid is None else pid
    parents: dict[int, list[int]] = {}
    if os.path.isdir("/proc/self"):
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                with open(f"/proc/{entry}/stat", "rb") as f:
                    stat = f.read()
            except OSError:  # gone meanwhile
                continue
            fields = stat[stat.rfind(b")") + 2:].split()
            if fields and fields[0] != b"Z":  # a zombie is ended already
                parents.setdefault(int(fields[1]), []).append(int(entry))
    else:
        try:
            import psutil  # type: ignore[import-untyped]
        except ImportError:
            return []
        try:
            return [c.pid for c in psutil.Process(root).children(recursive=True)]
        except psutil.Error:
            return []
    out, todo = [], [root]
    while todo:
        for child in parents.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def end_children(timeout: float = 0.5, pids: list[int] | None = None) -> int:
    """End this process's descendants: SIGTERM, and SIGKILL for those still there after
    `timeout` seconds (multiprocessing's resource tracker is left to end by itself).

    Parameters
    ----------
    timeout : float, optional
        Seconds they are given to exit after SIGTERM.
    pids : list of int, optional
        Only these of them (default: all, and those started meanwhile).

    Returns
    -------
    int
        How many there were.

    Examples
    --------
    >>> import subprocess, sys
    >>> from prm_sync.interrupts import end_children
    >>> p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    >>> end_children(pids=[p.pid]), p.wait() != 0
    (1, True)
    """
    chosen = pids
    pids = [p for p in children() if not _tracker(p) and (chosen is None or p in chosen)]
    kill = getattr(signal, "SIGKILL", signal.SIGTERM)
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(p in pids for p in children()):
        time.sleep(0.02)
    for pid in children():
        # those still there, and any started meanwhile (a Dask nanny restarting its worker)
        if (pid in pids or chosen is None) and not _tracker(pid):
            with contextlib.suppress(OSError):
                os.kill(pid, kill)
    return len(pids)


def _tracker(pid: int) -> bool:
    """multiprocessing's resource tracker: it ignores SIGTERM, ends by itself when this
    process exits and then removes what the others left (killed, it would leak them)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return b"multiprocessing.resource_tracker" in f.read()
    except OSError:
        return False


__all__ = ["Interrupted", "Note", "SIGNALS", "check", "children", "children_ignore_sigint",
           "deferred", "end_children", "handling", "keep", "received", "signal_name"]
