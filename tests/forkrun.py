"""`python -m prm_sync ARGV` in a process of its own, without paying the interpreter's start.

A fresh interpreter that imports the package and its command line costs 0.3-0.5 s of CPU
before the command runs; the corpus of hostile inputs and the command-line error tests start
hundreds. `ForkRunner` starts one server interpreter that imports `prm_sync.cli` (and what it
imports) once; each command then runs in a child forked from it: its own process, its own
working directory, environment, standard streams and exit code, so that a crash, a hang, a
traceback or a leaked setting shows exactly as it would from a fresh `python -m prm_sync`.
What a fork cannot show is what happens while the package is imported: cases that set
environment variables run with them set after the import (every variable the package reads
is read at call time: PRM_SYNC_CACHE, PRM_SYNC_DISPATCH, PRM_SYNC_FASTCALL); tests of import
time itself (tests/test_imports.py) start fresh interpreters.

POSIX only (os.fork); elsewhere `run` starts a fresh interpreter each time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

#: The server: reads one JSON request a line, forks, answers with the child's exit code.
_SERVER = r"""
import json, os, signal, sys, time
import prm_sync.cli  # the import every command pays, paid once here

def child(req):
    os.setpgid(0, 0)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGPIPE):
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.chdir(req["cwd"])
    os.environ.clear()
    os.environ.update(req["env"])
    fd_in = os.open(os.devnull, os.O_RDONLY)
    fd_out = os.open(req["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    fd_err = os.open(req["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    for fd, target in ((fd_in, 0), (fd_out, 1), (fd_err, 2)):
        os.dup2(fd, target)
        os.close(fd)
    sys.stdin = open(0, closefd=False)
    sys.stdout = open(1, "w", closefd=False)
    sys.stderr = open(2, "w", closefd=False)
    sys.argv = ["prm_sync", *req["argv"]]
    code = 0
    try:
        if "python" in req:  # a script, run as `python -c SCRIPT ARGV...` would
            exec(compile(req["python"], "<string>", "exec"), {"__name__": "__main__"})
        else:
            code = prm_sync.cli.main(req["argv"])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if not isinstance(exc.code, int) and exc.code is not None:
            print(exc.code, file=sys.stderr)
    except BaseException:
        import traceback
        traceback.print_exc()
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BaseException:
            pass
    os._exit(code if isinstance(code, int) else 1)

for line in sys.stdin:
    req = json.loads(line)
    pid = os.fork()
    if pid == 0:
        try:
            child(req)
        finally:
            os._exit(1)
    deadline = time.monotonic() + req["timeout"]
    pause = 0.001
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            rc = os.waitstatus_to_exitcode(status)
            break
        if time.monotonic() > deadline:
            os.killpg(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            rc = None
            break
        time.sleep(pause)
        pause = min(2 * pause, 0.05)
    sys.stdout.write(json.dumps({"rc": rc}) + "\n")
    sys.stdout.flush()
"""


class ForkRunner:
    """Runs ``python -m prm_sync ARGV`` commands in children of one warm interpreter.

    Use as a context manager (or call `close`); one runner serves one test module.
    """

    def __init__(self) -> None:
        self._proc: subprocess.Popen[str] | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="forkrun-")
        if hasattr(os, "fork"):
            env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}  # no threads across a fork
            self._proc = subprocess.Popen([sys.executable, "-c", _SERVER], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True, env=env)

    def __enter__(self) -> ForkRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._proc is not None:
            assert self._proc.stdin is not None
            self._proc.stdin.close()
            self._proc.wait(timeout=30)
            self._proc = None
        self._tmp.cleanup()

    def run(self, argv: list[str], *, cwd: Path, env: dict[str, str] | None = None,
            timeout: float = 120) -> subprocess.CompletedProcess[str]:
        """``python -m prm_sync ARGV``: its exit code and output, as `subprocess.run` gives
        them (a timeout raises `subprocess.TimeoutExpired`)."""
        return self._run({"argv": argv}, [sys.executable, "-m", "prm_sync", *argv], cwd, env,
                         timeout)

    def run_python(self, script: str, argv: list[str], *, cwd: Path,
                   env: dict[str, str] | None = None,
                   timeout: float = 120) -> subprocess.CompletedProcess[str]:
        """``python -c SCRIPT ARGV`` (standard input empty), as `run`."""
        return self._run({"argv": argv, "python": script}, [sys.executable, "-c", script, *argv],
                         cwd, env, timeout)

    def _run(self, what: dict[str, Any], fresh: list[str], cwd: Path,
             env: dict[str, str] | None, timeout: float) -> subprocess.CompletedProcess[str]:
        env = dict(os.environ if env is None else env)
        if self._proc is None or self._proc.poll() is not None:
            return subprocess.run(fresh, cwd=cwd, env=env, capture_output=True, text=True,
                                  timeout=timeout, stdin=subprocess.DEVNULL)
        out, err = (Path(self._tmp.name) / name for name in ("stdout", "stderr"))
        req: dict[str, Any] = {**what, "cwd": str(cwd), "env": env, "timeout": timeout,
                               "stdout": str(out), "stderr": str(err)}
        assert self._proc.stdin is not None and self._proc.stdout is not None
        self._proc.stdin.write(json.dumps(req) + "\n")
        self._proc.stdin.flush()
        answer = self._proc.stdout.readline()
        if not answer:
            raise RuntimeError("the fork server stopped")
        rc = json.loads(answer)["rc"]
        if rc is None:
            raise subprocess.TimeoutExpired(fresh, timeout)
        return subprocess.CompletedProcess(fresh, rc, out.read_text(errors="replace"),
                                           err.read_text(errors="replace"))
