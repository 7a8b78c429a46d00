"""One way of reporting on the command line: messages through `logging` on stderr, results on
stdout.

Every module logs to ``logging.getLogger(__name__)`` (a child of the ``prm_sync`` logger).
`configured` (what `prm_sync.cli.main` runs each command in) sends those records to stderr
at the level of ``-q``/``-v`` (`level`): by default progress and messages (INFO), with
``-q`` warnings and errors only, with ``-qq`` errors only, with ``-v`` debug messages too
(``excitation``: IPOPT's own log). Results (tables, numbers, the ``wrote FILE`` lines) are
printed on stdout and are never silenced.

`Progress` reports a step of known length (a bar on a terminal, a line every few seconds
otherwise), `working` a step of unknown length (a compile), `LogStream` hands the logger to
code that writes lines to a text stream (the sweep's progress), and `wrap_table` lays out a
table whose long cells wrap onto further lines instead of being cut.

Used as a library (without `configured`) nothing is set up here: the records go where the
application's logging sends them (Python's default: warnings and errors to stderr, progress
nowhere), and no bar is drawn.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import shutil
import sys
import textwrap
import threading
import time
from collections.abc import Iterator, Sequence
from typing import Any

#: The package's logger; every module's logger is a child of it.
LOGGER = "prm_sync"
#: The options every subcommand takes (`add_options`): dest -> (flags, help).
OPTIONS = {
    "quiet": (("-q", "--quiet"), "less on stderr: -q only warnings and errors (no progress), "
              "-qq only errors; results on stdout are kept (default: progress and messages)"),
    "verbose": (("-v", "--verbose"), "more on stderr: debug messages (excitation: IPOPT's own "
                "log) (default: progress and messages)"),
}

_LOCK = threading.RLock()  # one writer of stderr at a time: the records and the bar
_drawn = False  # a bar line is on the terminal (cleared before the next record)
_SPIN = "|/-\\"


def level(quiet: int = 0, verbose: int = 0) -> int:
    """The logging level of ``-q``/``-v`` counts.

    Parameters
    ----------
    quiet, verbose : int, optional
        How often ``-q`` and ``-v`` were given.

    Returns
    -------
    int
        ``logging.DEBUG`` for -v, ``INFO`` by default, ``WARNING`` for -q, ``ERROR`` for -qq.

    Examples
    --------
    >>> import logging
    >>> from prm_sync.reporting import level
    >>> [logging.getLevelName(level(q, v)) for q, v in ((0, 0), (1, 0), (2, 0), (0, 1))]
    ['INFO', 'WARNING', 'ERROR', 'DEBUG']
    """
    v = verbose - quiet
    return (logging.DEBUG if v > 0 else logging.INFO if v == 0 else
            logging.WARNING if v == -1 else logging.ERROR)


class _Formatter(logging.Formatter):
    """The message alone; ``warning: ``/``error: `` before those (as the CLI's errors)."""

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        prefix = ("error: " if record.levelno >= logging.ERROR else
                  "warning: " if record.levelno >= logging.WARNING else "")
        if prefix and not text.startswith(prefix):
            text = prefix + text
        if record.exc_info:
            text += "\n" + self.formatException(record.exc_info)
        return text


class StderrHandler(logging.Handler):
    """Writes each record as one line to the `sys.stderr` of the moment (so that a test's
    capture or a redirect sees it), clearing a progress bar first.

    Examples
    --------
    >>> import contextlib, io, logging
    >>> from prm_sync.reporting import StderrHandler
    >>> log = logging.getLogger("prm_sync.example")
    >>> handler = StderrHandler()
    >>> log.addHandler(handler)
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     log.warning("the disk is almost full")
    >>> log.removeHandler(handler)
    >>> err.getvalue()
    'warning: the disk is almost full\\n'
    """

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(_Formatter())

    def emit(self, record: logging.LogRecord) -> None:
        """Write the record's line (a bar on the terminal cleared first).

        Parameters
        ----------
        record : logging.LogRecord

        Examples
        --------
        >>> import contextlib, io, logging
        >>> from prm_sync.reporting import StderrHandler
        >>> record = logging.LogRecord("prm_sync", logging.ERROR, "", 0, "no disk", None, None)
        >>> with contextlib.redirect_stderr(io.StringIO()) as err:
        ...     StderrHandler().emit(record)
        >>> err.getvalue()
        'error: no disk\\n'
        """
        try:
            text = self.format(record)
            with _LOCK:
                _clear(sys.stderr)
                sys.stderr.write(text + "\n")
                sys.stderr.flush()
        except (BrokenPipeError, ValueError):  # stderr closed: nothing to tell
            pass
        except Exception:  # pragma: no cover - logging's own policy for other failures
            self.handleError(record)


def _handler() -> StderrHandler | None:
    return next((h for h in logging.getLogger(LOGGER).handlers
                 if isinstance(h, StderrHandler)), None)


def _clear(stream: Any) -> None:
    global _drawn
    if _drawn:
        stream.write("\r\x1b[K")
        _drawn = False


def _terminal() -> bool:
    """Whether progress is drawn as a bar: inside `configured`, on a terminal's stderr."""
    try:
        tty = sys.stderr.isatty()
    except (AttributeError, ValueError):
        tty = False
    return tty and _handler() is not None and os.environ.get("TERM") != "dumb"


def _draw(text: str) -> None:
    global _drawn
    width = shutil.get_terminal_size((80, 24)).columns
    with _LOCK:
        try:
            sys.stderr.write("\r" + text[: max(width - 1, 10)] + "\x1b[K")
            sys.stderr.flush()
            _drawn = True
        except (BrokenPipeError, ValueError):
            pass


@contextlib.contextmanager
def configured(quiet: int = 0, verbose: int = 0) -> Iterator[logging.Logger]:
    """Send the package's records to stderr at the level of ``-q``/``-v`` within a block.

    Parameters
    ----------
    quiet, verbose : int, optional
        How often ``-q`` and ``-v`` were given (`level`).

    Yields
    ------
    logging.Logger
        The ``prm_sync`` logger; its handler and level are restored when the block ends.

    Examples
    --------
    >>> import contextlib, io, logging
    >>> from prm_sync import reporting
    >>> log = logging.getLogger("prm_sync.example")
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     with reporting.configured(quiet=1):
    ...         log.info("progress: not shown with -q")
    ...         log.warning("shown")
    >>> err.getvalue()
    'warning: shown\\n'
    """
    logger = logging.getLogger(LOGGER)
    handler = StderrHandler()
    old_level, old_propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(level(quiet, verbose))
    logger.propagate = False  # the application's root handlers would print them twice
    try:
        yield logger
    finally:
        with _LOCK:
            _clear(sys.stderr)
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        logger.propagate = old_propagate


def _seconds(s: float) -> str:
    if s < 100:
        return f"{s:.0f} s"
    if s < 6000:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


class Progress:
    """Progress of a step of several parts, for a person watching stderr.

    On a terminal (inside `configured`) a bar is redrawn in place, at most ten times a second:
    ``WHAT [#####.....] DONE/TOTAL ELAPSED  NOTE``. Otherwise (a file, a pipe, CI) a line
    ``WHAT: NOTE`` is logged at INFO when `interval` seconds have passed since the last one
    (0: at every update), and by `finish`. Nothing is shown below INFO (``-q``).

    Parameters
    ----------
    what : str
        What is in progress, e.g. "excitation"; "" for none (the note says it all).
    total : int, optional
        The parts; None: unknown (a spinner instead of the bar).
    interval : float, optional
        Seconds between two lines off a terminal.
    logger : logging.Logger, optional
        Where the lines go (default: the ``prm_sync`` logger).

    Examples
    --------
    >>> import contextlib, io, logging
    >>> from prm_sync import reporting
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     with reporting.configured():
    ...         p = reporting.Progress("design", total=3, interval=0)
    ...         for k in range(1, 4):
    ...             p.update(k, f"iteration {k} of at most 3")
    ...         p.finish("converged")
    >>> err.getvalue().splitlines()
    ['design: iteration 1 of at most 3', 'design: iteration 2 of at most 3', \
'design: iteration 3 of at most 3', 'design: converged']
    """

    def __init__(self, what: str, total: int | None = None, *, interval: float = 5.0,
                 logger: logging.Logger | None = None) -> None:
        self.what, self.total, self.interval = what, total, interval
        self.logger = logger if logger is not None else logging.getLogger(LOGGER)
        self.done, self.note = 0, ""
        self.start = time.monotonic()
        self._line = self._drawn = -float("inf")
        self._spin = 0
        self.bar = _terminal()

    @property
    def elapsed(self) -> float:
        """Seconds since the step started."""
        return time.monotonic() - self.start

    def _text(self, note: str) -> str:
        return f"{self.what}: {note}" if self.what and note else self.what or note

    def _bar(self) -> str:
        if self.total:
            frac = min(max(self.done / self.total, 0.0), 1.0)
            k = round(20 * frac)
            head = f"[{'#' * k}{'.' * (20 - k)}] {self.done}/{self.total}"
        else:
            self._spin += 1
            head = _SPIN[self._spin % len(_SPIN)]
        return " ".join(p for p in (self.what, head, _seconds(self.elapsed), self.note) if p)

    def update(self, done: int | None = None, note: str | None = None, *,
               force: bool = False) -> None:
        """Report progress: `done` parts (None: as before) and what is being done.

        Parameters
        ----------
        done : int, optional
            Parts done so far.
        note : str, optional
            What is being done now (kept until the next note).
        force : bool, optional
            Off a terminal: log the line whatever the interval.

        Examples
        --------
        >>> import contextlib, io
        >>> from prm_sync import reporting
        >>> with contextlib.redirect_stderr(io.StringIO()) as err, reporting.configured():
        ...     p = reporting.Progress("sweep", 4, interval=60)
        ...     p.update(1, "run 1")                # the first line
        ...     p.update(2, "run 2")                # within the interval: not shown
        ...     p.update(3, "run 3", force=True)    # shown whatever the interval
        >>> err.getvalue().splitlines()
        ['sweep: run 1', 'sweep: run 3']
        """
        if done is not None:
            self.done = done
        if note is not None:
            self.note = note
        if not self.logger.isEnabledFor(logging.INFO):
            return
        now = time.monotonic()
        if self.bar:
            if force or now - self._drawn >= 0.1:
                self._drawn = now
                _draw(self._bar())
        elif force or now - self._line >= self.interval:
            self._line = now
            self.logger.info(self._text(self.note))

    def finish(self, note: str = "") -> None:
        """End the step: the bar is cleared, and `note` (if any) logged.

        Parameters
        ----------
        note : str, optional
            How it ended, e.g. "converged in 12 iterations".

        Examples
        --------
        >>> import contextlib, io
        >>> from prm_sync import reporting
        >>> with contextlib.redirect_stderr(io.StringIO()) as err, reporting.configured():
        ...     reporting.Progress("compile", None).finish("done in 3 s")
        >>> err.getvalue()
        'compile: done in 3 s\\n'
        """
        if self.bar:
            with _LOCK:
                _clear(sys.stderr)  # the bar goes; the line below says how it ended
        if note and self.logger.isEnabledFor(logging.INFO):
            self.logger.info(self._text(note))

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar:
            with _LOCK:
                _clear(sys.stderr)


@contextlib.contextmanager
def working(what: str, *, interval: float = 10.0,
            logger: logging.Logger | None = None) -> Iterator[Progress]:
    """Report a step of unknown length while the block runs (a compile, a solve).

    ``WHAT ...`` is logged when it starts; then, from a background thread, a spinner with the
    elapsed time is redrawn on a terminal, or a line ``WHAT: still running, N s`` is logged
    every `interval` seconds otherwise.

    Parameters
    ----------
    what : str
        E.g. "compiling results/model/".
    interval : float, optional
        Seconds between two lines off a terminal.
    logger : logging.Logger, optional
        Where the lines go (default: the ``prm_sync`` logger).

    Yields
    ------
    Progress

    Examples
    --------
    >>> import contextlib, io, time
    >>> from prm_sync import reporting
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     with reporting.configured():
    ...         with reporting.working("compiling", interval=0.05):
    ...             time.sleep(0.12)
    >>> lines = err.getvalue().splitlines()
    >>> lines[0], lines[1].startswith("compiling: still running")
    ('compiling ...', True)
    """
    log = logger if logger is not None else logging.getLogger(LOGGER)
    log.info(f"{what} ...")
    progress = Progress(what, None, interval=interval, logger=log)
    stop = threading.Event()

    def beat() -> None:
        pause = 0.25 if progress.bar else interval
        while not stop.wait(pause):
            if progress.bar:
                progress.update(force=True)
            elif log.isEnabledFor(logging.INFO):
                log.info(f"{what}: still running, {_seconds(progress.elapsed)}")

    thread = threading.Thread(target=beat, name="prm-sync-progress", daemon=True)
    thread.start()
    try:
        yield progress
    finally:
        stop.set()
        thread.join()
        progress.__exit__()


class LogStream:
    """A text stream whose lines become log records: for code that writes its progress to a
    stream (`prm_sync.sweep.run_sweep`'s ``log``).

    A line starting with ``warning:`` is logged as a warning (shown with ``-q``), the others at
    INFO. `progress` draws a bar on a terminal instead of a line.

    Parameters
    ----------
    logger : logging.Logger, optional
        Default: the ``prm_sync`` logger.

    Examples
    --------
    >>> import contextlib, io
    >>> from prm_sync import reporting
    >>> with contextlib.redirect_stderr(io.StringIO()) as err:
    ...     with reporting.configured(quiet=1):
    ...         print("sweep: 4 runs", file=reporting.LogStream())
    ...         print("warning: no TLS", file=reporting.LogStream())
    >>> err.getvalue()
    'warning: no TLS\\n'
    """

    def __init__(self, logger: logging.Logger | None = None) -> None:
        self.logger = logger if logger is not None else logging.getLogger(LOGGER)
        self._partial = ""
        self._bar: Progress | None = None

    def write(self, text: str) -> int:
        """Log each complete line of `text` (the rest waits for its newline).

        Parameters
        ----------
        text : str

        Returns
        -------
        int
            ``len(text)``, as a text stream's write.

        Examples
        --------
        >>> import contextlib, io
        >>> from prm_sync import reporting
        >>> stream = reporting.LogStream()
        >>> with contextlib.redirect_stderr(io.StringIO()) as err, reporting.configured():
        ...     n = stream.write("half a ")
        ...     n = stream.write("line\\nerror: a failed run\\n")
        >>> err.getvalue().splitlines()
        ['half a line', 'error: a failed run']
        """
        *lines, self._partial = (self._partial + text).split("\n")
        for line in lines:
            if line.startswith("warning:"):
                self.logger.warning(line)
            elif line.startswith("error:"):
                self.logger.error(line)
            elif line:
                self.logger.info(line)
        return len(text)

    def flush(self) -> None:
        """Nothing to flush (each complete line is logged as it comes).

        Examples
        --------
        >>> from prm_sync.reporting import LogStream
        >>> LogStream().flush()
        """

    def isatty(self) -> bool:
        """False: the lines go through the logger (`progress` draws the bar).

        Returns
        -------
        bool

        Examples
        --------
        >>> from prm_sync.reporting import LogStream
        >>> LogStream().isatty()
        False
        """
        return False

    def progress(self, done: int, total: int, line: str, *, keep: bool = False) -> None:
        """One step of a known number: a bar on a terminal, else `line` as a record.

        Parameters
        ----------
        done, total : int
            Steps done and to do.
        line : str
            The line off a terminal (also the bar's note).
        keep : bool, optional
            Log `line` on a terminal too (a run that failed).

        Examples
        --------
        >>> import contextlib, io
        >>> from prm_sync import reporting
        >>> with contextlib.redirect_stderr(io.StringIO()) as err, reporting.configured():
        ...     stream = reporting.LogStream()
        ...     stream.progress(1, 2, "[1/2] run a: completed")
        ...     stream.progress(2, 2, "[2/2] run b: completed")
        >>> err.getvalue().splitlines()      # off a terminal: the lines
        ['[1/2] run a: completed', '[2/2] run b: completed']
        """
        if self._bar is None:
            self._bar = Progress("", total, interval=0.0, logger=self.logger)
        if not self._bar.bar:
            self.write(line + "\n")
            return
        if keep:
            self.write(line + "\n")
        self._bar.update(done, line, force=done >= total)
        if done >= total:
            self._bar.__exit__()


def add_options(parser: argparse.ArgumentParser) -> None:
    """Give a parser and each of its subcommands ``-q``/``--quiet`` and ``-v``/``--verbose``
    (counts) and help that shows each option's default (`DefaultsHelpFormatter`).

    Walks the subparsers, so that every command, those added later too, takes them; given
    after the command (``prm-sync simulate -q``) or before it (``prm-sync -q simulate``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The program's parser, with its subcommands added.

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.reporting import add_options
    >>> parser = argparse.ArgumentParser(prog="demo")
    >>> sub = parser.add_subparsers(dest="command")
    >>> _ = sub.add_parser("run")
    >>> add_options(parser)
    >>> args = parser.parse_args(["run", "-qq"])
    >>> args.quiet, args.verbose
    (2, 0)
    """
    parser.formatter_class = DefaultsHelpFormatter
    for dest, (flags, help_) in OPTIONS.items():
        parser.add_argument(*flags, dest=dest, action="count", default=0, help=help_)
    seen: set[int] = set()
    for action in parser._actions:
        if not isinstance(action, argparse._SubParsersAction):
            continue
        for sub in action.choices.values():
            if id(sub) in seen:  # an alias of a command already done
                continue
            seen.add(id(sub))
            sub.formatter_class = DefaultsHelpFormatter
            for dest, (flags, help_) in OPTIONS.items():
                # SUPPRESS: not given after the command, the count given before it is kept
                sub.add_argument(*flags, dest=dest, action="count", default=argparse.SUPPRESS,
                                 help=help_)


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Help that ends each option's text with ``(default: VALUE)`` where the text does not
    say its default already and the option has one (not None or False).

    Examples
    --------
    >>> import argparse
    >>> from prm_sync.reporting import DefaultsHelpFormatter
    >>> p = argparse.ArgumentParser(prog="demo", formatter_class=DefaultsHelpFormatter)
    >>> _ = p.add_argument("--harmonics", type=int, default=5, help="harmonics per coordinate")
    >>> "harmonics per coordinate (default: 5)" in p.format_help()
    True
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        help_ = action.help
        if (help_ and "default" not in help_ and action.option_strings and action.nargs != 0
                and action.default not in (None, False, argparse.SUPPRESS)
                and not action.required):
            help_ += " (default: %(default)s)"
        return help_


def wrap_table(header: Sequence[str], rows: Sequence[Sequence[str]],
               widths: Sequence[int], align: str | None = None) -> str:
    """A text table whose cells wrap onto further lines instead of being cut.

    A cell longer than its column's width is broken at spaces (a single word longer than the
    width at the width), its further lines indented by two spaces under it; the row's other
    cells stay on its first line.

    Parameters
    ----------
    header : sequence of str
        The column titles (cut to nothing: they are the caller's, and fit).
    rows : sequence of sequences of str
        The cells, already formatted.
    widths : sequence of int
        Each column's width (a cell's text fills at most width - 1 characters: one space
        separates the columns).
    align : str, optional
        "<" (left) or ">" (right) per column; default: the first column left, others right.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.reporting import wrap_table
    >>> print(wrap_table(["name", "value"], [["m_platform + m_lower_1 + m_upper_1", "3.5"]],
    ...                  [20, 8]))
    name                   value
    m_platform +             3.5
      m_lower_1 +
      m_upper_1
    """
    align = align or "<" + ">" * (len(widths) - 1)

    def cell(text: str, j: int) -> str:
        w = widths[j] - (1 if align[j] == "<" else 0)
        return f"{text:{align[j]}{w}}" + (" " if align[j] == "<" else "")

    lines = ["".join(cell(h, j) for j, h in enumerate(header)).rstrip()]
    for row in rows:
        parts = [_wrap(c, widths[j] - 1) for j, c in enumerate(row)]
        depth = max(len(p) for p in parts)
        for k in range(depth):
            lines.append("".join(cell(p[k] if k < len(p) else "", j)
                                 for j, p in enumerate(parts)).rstrip())
    return "\n".join(lines)


def _wrap(text: str, width: int) -> list[str]:
    if len(text) <= width:
        return [text]
    return textwrap.wrap(text, width=width, subsequent_indent="  ", break_on_hyphens=False,
                         break_long_words=True) or [""]
