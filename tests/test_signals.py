"""SIGINT and SIGTERM end a command cleanly: exit 130/143, one line on stderr naming what was
interrupted and what was kept, no traceback, no child process left, no partial output, all
within a second or so of the signal.

Each command runs in a session of its own (so that its process group can be searched for
leftovers); SIGINT goes to the whole group, as a terminal's Ctrl-C does, SIGTERM to the
process only, as `kill PID` does. The signal is sent when a known line appears (and, for
generate, once the compiler runs)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil", reason="psutil comes with the [sweep] extra")

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="platform: POSIX signals")

ROOT = Path(__file__).resolve().parents[1]
# The command as `prm-sync` runs it; SIGINT is made the default handler first, in case the
# tests run with it ignored (a background job: `nohup make test &`).
LAUNCH = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
          "from prm_sync.cli import main; sys.exit(main(sys.argv[1:]))")
BOUND = 5.0  # s: the goal is 1 s; this machine is shared and loaded
SPEC = """[sweep]
seeds = 20
[fixed]
duration = 8.0
[grid]
noise = [0.0, 5.0, 10.0, 20.0, 40.0, 60.0]
"""


class Run:
    """A command started in its own session, its output collected as it comes."""

    def __init__(self, argv: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", LAUNCH, *argv], cwd=cwd,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, start_new_session=True)
        self.out, self.err = bytearray(), bytearray()
        self.changed = threading.Condition()
        self.said: float | None = None  # when the line came
        self.readers = [threading.Thread(target=self._read, args=(s, b), daemon=True)
                        for s, b in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for t in self.readers:
            t.start()

    def _read(self, stream, buffer: bytearray) -> None:
        while chunk := stream.read1(65536):
            with self.changed:
                buffer += chunk
                if b"interrupted: " in buffer and self.said is None:
                    self.said = time.monotonic()
                self.changed.notify_all()

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        with self.changed:
            ok = self.changed.wait_for(lambda: text.encode() in self.out + self.err
                                       or self.proc.poll() is not None, timeout)
        assert ok and text.encode() in self.out + self.err, (text, self.output())

    def output(self) -> str:
        return (self.out + self.err).decode(errors="replace")

    def descendants(self) -> list[psutil.Process]:
        return psutil.Process(self.proc.pid).children(recursive=True)


def _alive(processes: list[psutil.Process]) -> list[str]:
    left = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                left.append(f"{p.pid} {p.name()}")
        except psutil.NoSuchProcess:
            pass
    return left


def _group(pgid: int) -> list[psutil.Process]:
    out = []
    for p in psutil.process_iter():
        try:
            if os.getpgid(p.pid) == pgid:
                out.append(p)
        except (OSError, psutil.Error):
            pass
    return out


def _simulate(tmp: Path) -> tuple[list[str], str]:
    # three 20-s runs, about a second each: interrupted in the second one
    return ["simulate", "--duration", "20", "--out", str(tmp / "results")], "[2/3] simulating"


def _check_simulate(tmp: Path, line: str) -> None:
    from prm_sync.results import SimulationResult

    out = tmp / "results"
    assert "1 of 3 runs saved in" in line and "summary.csv not written" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["smc.npz"]  # no partial run, no temp
    assert SimulationResult.load(out / "smc.npz").ok  # the run saved is complete


def _sweep(tmp: Path) -> tuple[list[str], str]:
    (tmp / "spec.toml").write_text(SPEC)
    return ["sweep", str(tmp / "spec.toml"), "--out", str(tmp / "sweep.csv"),
            "--workers", "2"], "ETA"


def _check_sweep(tmp: Path, line: str) -> None:
    with open(tmp / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    from prm_sync import Status

    assert f"{len(rows)} of 120 runs in {tmp / 'sweep.csv'} ({len(rows)} new)" in line, line
    assert rows and all(int(r["status_code"]) != int(Status.ERR_INTERRUPTED) for r in rows)
    # no temporary file (the lock file stays by design: an flock, released with the process)
    assert sorted(p.name for p in tmp.iterdir()) == ["spec.toml", "sweep.csv", "sweep.csv.lock"]


def _generate(tmp: Path) -> tuple[list[str], str]:
    config = ROOT / "examples" / "robots" / "3rps_config.toml"
    return ["generate", "--config", str(config), "--out", str(tmp / "model")], "compiling"


def _check_generate(tmp: Path, line: str) -> None:
    assert line.endswith(f"nothing written to {tmp / 'model'}/"), line
    assert list(tmp.iterdir()) == []  # neither the folder nor its temporary twin


def _study(tmp: Path) -> tuple[list[str], str]:
    return ["study", "--workers", "2", "--seeds", "2", "--duration", "8", "--point",
            "default", "--out", str(tmp / "study")], "study: 1 points"


def _check_study(tmp: Path, line: str) -> None:
    assert line.endswith(f"nothing written to {tmp / 'study'}/"), line
    assert list((tmp / "study").iterdir()) == []


COMMANDS = {"simulate": (_simulate, _check_simulate), "sweep": (_sweep, _check_sweep),
            "generate": (_generate, _check_generate), "study": (_study, _check_study)}


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_signal_ends_the_command_cleanly(command, signame, tmp_path):
    start, check = COMMANDS[command]
    signum = getattr(signal, signame)
    argv, trigger = start(tmp_path)
    run = Run(argv, tmp_path)
    try:
        run.wait_for(trigger)
        if command == "generate":  # until the compiler runs (the compile takes 10-40 s)
            deadline = time.monotonic() + 30
            while not any(p.name() in ("cc1", "gcc", "cc") for p in _alive_procs(run)):
                assert time.monotonic() < deadline, run.output()
                time.sleep(0.05)
        elif command in ("simulate", "study"):
            time.sleep(0.3)  # into the run (the C loop), the pool's workers busy
        before = run.descendants()
        sent = time.monotonic()
        if signum == signal.SIGINT:
            os.killpg(run.proc.pid, signum)  # as Ctrl-C: to the whole group
        else:
            os.kill(run.proc.pid, signum)
        code = run.proc.wait(timeout=30)
        elapsed = time.monotonic() - sent
    finally:
        if run.proc.poll() is None:
            os.killpg(run.proc.pid, signal.SIGKILL)
            run.proc.wait()
    for t in run.readers:
        t.join(10)
    said = run.said - sent if run.said is not None else float("nan")
    print(f"{command} {signame}: the line {said:.2f} s and exit {code} {elapsed:.2f} s after "
          f"the signal ({len(before)} child processes then)")
    text = run.output()
    assert code == 128 + signum, text
    assert "Traceback" not in text, text
    lines = [ln for ln in run.err.decode().splitlines() if "interrupt" in ln.lower()]
    assert len(lines) == 1 and lines[0].startswith(f"interrupted: {command} ({signame}); "), text
    assert elapsed < BOUND, f"{elapsed:.2f} s"
    time.sleep(0.3)
    assert _alive(before) == [], f"left running: {_alive(before)}"
    assert _alive(_group(run.proc.pid)) == []
    check(tmp_path, lines[0])


def _alive_procs(run: Run) -> list[psutil.Process]:
    out = []
    for p in run.descendants():
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.Error:
            pass
    return out


def test_exit_codes_are_documented():
    from prm_sync import cli

    for text in (cli.__doc__, cli.build_parser().epilog):
        assert "130" in text and "143" in text and "1 a run stopped early" in text
