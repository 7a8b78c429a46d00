"""Bad input on the command line: `error: ...` naming the file, key or argument, exit 2, no
traceback and no partial output; concurrent sweeps that neither lose nor double rows.

Every case runs `python -m prm_sync` in a process of its own, where a crash would show: a
child forked from one warm interpreter (tests/forkrun.py, which shows crashes, tracebacks and
exit codes as a fresh interpreter would), but for the concurrent writers and the reader that
leaves, which start fresh interpreters.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT
from forkrun import ForkRunner

CONFIG = ROOT / "robotconfig" / "robot.toml"
SPEC = "[sweep]\nseeds = 2\n[fixed]\nduration = 0.05\n[grid]\nnoise = [0.0, 5.0]\n"


_RUNNER: list[ForkRunner] = []  # the module's runner (`fork_runner`)


@pytest.fixture(scope="module", autouse=True)
def fork_runner():
    with ForkRunner() as r:
        _RUNNER.append(r)
        yield r
        _RUNNER.remove(r)


def cli(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return _RUNNER[-1].run([str(a) for a in args], cwd=Path.cwd() if cwd is None else cwd,
                           timeout=timeout)


def assert_bad_input(res: subprocess.CompletedProcess, *needles: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr, res.stderr
    assert "error: " in res.stderr, res.stderr
    for needle in needles:
        assert needle in res.stderr, (needle, res.stderr)


def edited_config(tmp_path: Path, old: str, new: str, name: str = "robot.toml") -> Path:
    text = CONFIG.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


# -- silent misconfiguration -------------------------------------------------------------------

@pytest.mark.parametrize("old,new,needles", [
    ("force_max = 1.0e5", "forcemax = 1.0e5",
     ("[limits] unknown key 'forcemax'", "did you mean 'force_max'")),
    ('parameters = "standard"', 'parameter = "base"',
     ("[controller] unknown key 'parameter'", "did you mean 'parameters'")),
    ("[bodies.upper]", "[bodies.upper]\ndensity = 7800.0",
     ("[bodies.upper] unknown key 'density'",)),
    ("rho = 10.0", "rhoo = 10.0",
     ("missing key [controller.rho] (the file has 'rhoo': misspelt?)",)),
    ("mass = 12.75", "mass = 1e300", ("[bodies.platform.mass] = 1e+300", "at most 1e+30")),
    ("fk_max_iterations = 50", "fk_max_iterations = 4294967296",
     ("[limits.fk_max_iterations] = 4294967296", "at most 2147483647")),
    ("duration = 8.0", "duration = 8.00005", ("[simulation.duration]", "whole number of periods")),
])
def test_misconfiguration_is_named(tmp_path, old, new, needles):
    path = edited_config(tmp_path, old, new)
    assert_bad_input(cli("model", "--config", path), str(path), *needles)


def test_unknown_trajectory_key_in_a_trajectory_file(tmp_path):
    traj = tmp_path / "traj.toml"
    traj.write_text("[trajectory]\noffset = [0.75, 0.0, 0.0]\namplitude = [0.01, 0.0, 0.0]\n"
                    "omega = [1.0, 1.0, 1.0]\nomgea = [2.0, 2.0, 2.0]\n")
    assert_bad_input(cli("adaptation", "--trajectory", traj), str(traj),
                     "[trajectory] unknown key 'omgea'", "did you mean 'omega'")


def test_generate_refuses_a_literal_the_float_build_would_truncate(tmp_path):
    path = edited_config(tmp_path, "e1 = 0.23 ", "e1 = 1e-39 ")
    res = cli("generate", "--config", path, "--out", tmp_path / "model")
    assert_bad_input(res, str(path), "outside the range of single precision")


# -- every subcommand, each class of bad input --------------------------------------------------

COMMANDS = {  # subcommand -> its arguments besides the one under test
    "model": [], "simulate": ["--duration", "0.01"], "figures": ["--duration", "0.01"],
    "demo": ["--duration", "0.01"], "identify": ["LOG"], "adaptation": [],
    "generate": ["--no-build"], "excitation": ["--samples", "10"], "export": ["OUT"],
    "study": ["--point", "default", "--seeds", "1", "--duration", "0.01", "--workers", "1"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("problem", ["missing", "not-utf8", "unknown-key"])
def test_every_command_names_a_bad_configuration(tmp_path, command, problem):
    if problem == "missing":
        path, needle = tmp_path / "nope.toml", "cannot read configuration"
    elif problem == "not-utf8":
        path, needle = tmp_path / "latin1.toml", "not UTF-8"
        path.write_bytes(CONFIG.read_bytes().replace(b"# Robot", "# Robôt".encode("latin-1")))
    else:
        path = edited_config(tmp_path, "rho = 10.0", "rho = 10.0\nrhoo = 10.0")
        needle = "unknown key 'rhoo'"
    args = [str(tmp_path / "log.npz") if a == "LOG" else str(tmp_path / "x") if a == "OUT"
            else a for a in COMMANDS[command]]
    out = ["--out", str(tmp_path / "results")] if command in ("simulate", "figures", "demo",
                                                               "generate", "excitation",
                                                               "study") else []
    res = cli(command, *args, *out, "--config", path, cwd=tmp_path)
    assert_bad_input(res, str(path), needle)
    assert not (tmp_path / "results").exists() or not any((tmp_path / "results").iterdir())


@pytest.fixture
def read_only_dir(tmp_path):
    """A read-only file system (tmpfs mounted ro): root ignores file permissions."""
    target = tmp_path / "ro"
    target.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(target)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"privilege: cannot mount a read-only file system here: "
                    f"{res.stderr.strip()}")
    yield target
    subprocess.run(["umount", str(target)], check=True)


@pytest.mark.parametrize("where", ["file", "under-file", "read-only"])
@pytest.mark.parametrize("command", ["simulate", "demo", "figures", "generate", "export",
                                     "excitation", "sweep", "sweep-figures", "examples"])
def test_unwritable_outputs_are_named(tmp_path, request, where, command):
    if where == "read-only":
        out = request.getfixturevalue("read_only_dir") / "results"
    else:
        (tmp_path / "afile").write_text("x")
        out = tmp_path / "afile" if where == "file" else tmp_path / "afile" / "results"
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "table.csv"
    if command == "sweep-figures":
        assert cli("sweep", spec, "--workers", "0", "--out", table).returncode == 0
    target = (out / "t.csv") if command == "sweep" else out
    if command == "excitation":
        target = out / "traj.toml"
    args = {"simulate": ["--duration", "0.01", "--out", target],
            "demo": ["--duration", "0.01", "--out", target],
            "figures": ["--duration", "0.01", "--out", target],
            "generate": ["--no-build", "--out", target], "export": [target],
            "excitation": ["--samples", "10", "--out", target],
            "sweep": [spec, "--workers", "0", "--out", target],
            "sweep-figures": [table, "--out", target], "examples": [target]}[command]
    res = cli(command, *args, cwd=tmp_path)
    assert_bad_input(res, str(out))
    if where != "read-only":
        assert (tmp_path / "afile").read_text() == "x"


def test_non_finite_number_options_are_refused():
    res = cli("excitation", "--period", "nan")
    assert res.returncode == 2 and "--period: expected a finite number" in res.stderr


# -- sweeps: specs, tables, schedulers ----------------------------------------------------------

def test_a_huge_spec_is_refused_before_it_allocates(tmp_path):
    spec = tmp_path / "huge.toml"
    spec.write_text("[sweep]\nseeds = 1000000000000\n[fixed]\nduration = 0.05\n")
    res = cli("sweep", spec, "--workers", "0", "--out", tmp_path / "t.csv", timeout=30)
    assert_bad_input(res, str(spec), "seeds", "more seeds than the 10,000,000 runs")
    spec.write_text("[sweep]\nseeds = 10000\n[grid]\nnoise = [1.0, 2.0, 3.0, 4.0]\n"
                    "rho = [1.0, 2.0, 3.0, 4.0]\ndelta = [0.1, 0.2, 0.3, 0.4]\n"
                    "period = [1e-4, 2e-4, 5e-4, 1e-3]\nK_scale = [1.0, 2.0, 3.0, 4.0]\n"
                    "Lambda_scale = [1.0, 2.0, 3.0, 4.0]\n")
    res = cli("sweep", spec, "--workers", "0", "--out", tmp_path / "t.csv", timeout=30)
    assert_bad_input(res, str(spec), "expands to 40,960,000 runs (4 noise x 4 rho")
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_an_unreachable_scheduler_is_named_and_leaves_no_table(tmp_path):
    pytest.importorskip("distributed")
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "t.csv"
    res = cli("sweep", spec, "--scheduler", "tcp://127.0.0.1:9", "--out", table, timeout=60)
    assert_bad_input(res, "--scheduler tcp://127.0.0.1:9: cannot connect")
    assert not table.exists()


def table_rows(path: Path) -> tuple[list[str], list[dict]]:
    text = path.read_text()
    lines = text.splitlines()
    rows = list(csv.DictReader(lines))
    return lines, rows


@pytest.mark.parametrize("writers", [2, 3])
def test_concurrent_writers_of_one_table(tmp_path, writers):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "t.csv"
    procs = [subprocess.Popen([sys.executable, "-m", "prm_sync", "sweep", str(spec), "--workers",
                               "0", "--out", str(table)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(writers)]
    results = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), results
    lines, rows = table_rows(table)
    assert sum(line.startswith("run_id,") for line in lines) == 1
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)) == 4  # 2 noise levels x 2 seeds, each exactly once


@pytest.mark.skipif(sys.platform == "win32", reason="platform: fcntl.flock (POSIX)")
def test_a_sweep_waits_while_another_holds_its_table(tmp_path):
    """The lock itself, without a race: with <table>.lock held here, a sweep says it waits
    and writes nothing until the lock is released (the concurrent writers above overlap only
    when their runs happen to)."""
    import fcntl

    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "t.csv"
    fd = os.open(tmp_path / "t.csv.lock", os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX)
    proc = subprocess.Popen([sys.executable, "-m", "prm_sync", "sweep", str(spec), "--workers",
                             "0", "--out", str(table)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        seen = []
        for line in proc.stderr:  # until it says that it waits (or it ends: a failure)
            seen.append(line)
            if "another sweep is writing" in line:
                break
        assert "another sweep is writing" in "".join(seen), seen
        assert proc.poll() is None and not table.exists()  # waiting, nothing written
    finally:
        os.close(fd)  # releases the lock
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert len(table_rows(table)[1]) == 4


def test_a_row_cut_short_is_run_again(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "t.csv"
    assert cli("sweep", spec, "--workers", "0", "--out", table).returncode == 0
    lines, rows = table_rows(table)
    cut = lines[-1][: len(lines[-1]) // 2]  # the last row cut in the middle, then a newline
    table.write_text("\n".join(lines[:-1] + [cut]) + "\n")
    res = cli("sweep", spec, "--workers", "0", "--out", table)
    assert res.returncode == 0, res.stderr
    assert "1 to run" in res.stderr
    lines2, rows2 = table_rows(table)
    assert sorted(r["run_id"] for r in rows2) == sorted(r["run_id"] for r in rows)
    assert cut not in lines2


def test_sweep_figures_refuse_doubled_tables(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    table = tmp_path / "t.csv"
    assert cli("sweep", spec, "--workers", "0", "--out", table).returncode == 0
    lines = table.read_text().splitlines()
    doubled = tmp_path / "doubled.csv"
    doubled.write_text("\n".join(lines + lines[1:]) + "\n")  # every run twice, the same: one row
    assert cli("sweep-figures", doubled, "--out", tmp_path / "ok").returncode == 0
    other = lines[1].split(",")
    other[-2] = "12.5"  # the final mass of the plant differs: two different rows of one run
    differing = tmp_path / "differing.csv"
    differing.write_text("\n".join(lines + [",".join(other)]) + "\n")
    assert_bad_input(cli("sweep-figures", differing, "--out", tmp_path / "f"), str(differing),
                     f"run {other[0]} has two different rows (line 2 and line {len(lines) + 1})")
    two_headers = tmp_path / "headers.csv"
    two_headers.write_text("\n".join(lines + lines) + "\n")
    assert_bad_input(cli("sweep-figures", two_headers, "--out", tmp_path / "f"),
                     str(two_headers), "repeats the header")
    latin = tmp_path / "latin.csv"
    latin.write_bytes(table.read_bytes() + "é".encode("latin-1"))
    assert_bad_input(cli("sweep-figures", latin, "--out", tmp_path / "f"), str(latin),
                     "not UTF-8")
    assert not (tmp_path / "f").exists()


def test_environment_is_clean():
    """The subprocesses above see this checkout's package (not another install)."""
    res = subprocess.run([sys.executable, "-c", "import prm_sync; print(prm_sync.__file__)"],
                         capture_output=True, text=True, env=dict(os.environ))
    assert res.stdout.strip().startswith(str(ROOT))


def test_a_reader_that_leaves_ends_the_command_quietly_with_141(tmp_path):
    """`prm-sync simulate ... | head -1`: the reader closes the pipe after one line; the
    command ends as a SIGPIPE would end it (141), without `error: Broken pipe` or a
    traceback. The first line of stdout is a result (the summary's first line: progress goes
    to stderr), and -q leaves stderr empty."""
    p = subprocess.Popen([sys.executable, "-m", "prm_sync", "simulate", "--controller", "all",
                          "--duration", "0.3", "--out", str(tmp_path / "out"), "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().startswith("AS-SMC: completed")  # its table's title
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait(timeout=120) == 141 and err == "", err
