"""A failed or interrupted write never destroys an earlier file (issue 25, item 2).

Every writer of the package goes through prm_sync.fileio (temporary file beside the
destination, then rename). Shown three ways:

- fault injection on every writer (listed in WRITERS; `test_no_raw_writer_outside_fileio`
  checks the list against the package's source): a good file first, then the same write
  failing with ENOSPC after a few bytes reach the disk; the earlier file must be byte for
  byte as it was and still load, no temporary file may be left, and the error must name the
  destination;
- SIGINT at seeded random moments of ``prm-sync simulate --controller all`` over a folder of
  earlier results, early in the run and while it writes its .npz files and summary.csv:
  every file is afterwards the earlier one or a complete new one;
- a real full file system (a 2 MiB tmpfs), where the machine lets the test mount one.
"""

from __future__ import annotations

import ast
import builtins
import contextlib
import csv
import errno
import io
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import types
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from prm_sync import SimulationResult, build_ffi, fileio, report, simulate, study
from prm_sync import identification as idn
from prm_sync import library as prm_library
from prm_sync.cli import build_parser, cmd_excitation, cmd_study, main
from prm_sync.config import VARIANTS

ROOT = Path(__file__).resolve().parent.parent
ENOSPC_TEXT = os.strerror(errno.ENOSPC)  # "No space left on device"
#: Bytes (or characters) a failing file takes before the disk is "full": a few, so that a
#: writer writing in place would already have destroyed the earlier file.
BUDGET = 10


# -- fault injection ----------------------------------------------------------------------------

class _Failing:
    """A file object whose writes fail with ENOSPC (no file name, as from the kernel) once
    BUDGET bytes have been written; those bytes do reach the file."""

    def __init__(self, f, budget: int):
        self._f, self._left = f, budget

    def write(self, data):
        if len(data) > self._left:
            if self._left:
                self._f.write(data[:self._left])
                self._f.flush()
            self._left = 0
            raise OSError(errno.ENOSPC, ENOSPC_TEXT)
        self._left -= len(data)
        return self._f.write(data)

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __iter__(self):
        return iter(self._f)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._f.__exit__(*exc)


@contextlib.contextmanager
def disk_full_under(folder: Path, budget: int = BUDGET):
    """Every file opened for writing under `folder` (by open, io.open, Path.open, zipfile,
    PIL, matplotlib) fails with ENOSPC after `budget` bytes; counts the files so opened."""
    real_open = builtins.open
    folder = Path(os.path.realpath(folder))
    opened: list[Path] = []

    def fake_open(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        if isinstance(file, (str, bytes, os.PathLike)) and any(c in mode for c in "wax+"):
            path = Path(os.path.realpath(os.fsdecode(file)))
            if path.is_relative_to(folder):
                opened.append(path)
                return _Failing(f, budget)
        return f

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(builtins, "open", fake_open)
        mp.setattr(io, "open", fake_open)
        yield opened


def _listing(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# -- what the writers write ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def result() -> SimulationResult:
    return simulate(duration=0.2)


def _rows() -> list[study.Row]:
    return [study.Row("default", "as published", 1, c, w, c % 2 == 0, 0.5 + c,
                      {"rms_smc": 0.01 * c, "rms_hg": 0.02 * c}, "")
            for c in (1, 2, 3, 4) for w in ("[0, 0.5) s", "whole run")]


def _identification() -> types.SimpleNamespace:
    names = tuple(f"theta_{i}" for i in range(6))
    return types.SimpleNamespace(
        consistent=types.SimpleNamespace(theta=np.arange(6.0), names=names),
        beta=np.arange(4.0), std_error=np.full(4, 0.1), names=tuple(f"b{i}" for i in range(4)))


def _validation() -> types.SimpleNamespace:
    t = np.linspace(0.0, 1.0, 50)
    f = np.column_stack([np.sin(t), np.cos(t), t])
    return types.SimpleNamespace(t=t, measured=f, predicted_ls=f * 1.01, predicted_consistent=None,
                                 predicted_configured=f * 0.9, rms_ls=np.ones(3),
                                 rms_consistent=None, rms_configured=np.ones(3), path="log.npz",
                                 coordinates=("z", "alpha", "beta"),
                                 force_units=("N", "N m", "N m"))


def _load_npz_result(p: Path) -> None:
    assert SimulationResult.load(p).t.size > 0


def _load_csv(p: Path) -> None:
    with open(p, newline="") as f:
        rows = list(csv.reader(f))
    assert len(rows) > 1 and all(len(r) == len(rows[0]) for r in rows)


def _load_png(p: Path) -> None:
    from PIL import Image

    with Image.open(p) as im:
        im.load()


def _load_svg(p: Path) -> None:
    assert ET.parse(p).getroot().tag.endswith("svg")


def _load_text(p: Path) -> None:
    assert p.read_text(encoding="utf-8")


def _metric_rows() -> list[study.MetricRow]:
    run = report.RunMetrics("smc", 5.0, "PRM_OK", 0.2, "completed", (0.1, 0.2),
                            ("z", "alpha"), ("mm", "mrad"), (0.1, 0.2), (0.3, 0.4), 0.05,
                            100.0, 1, 0.01, "m_platform")
    return [study.MetricRow("default", "as published", 1, run)]


def _cli_study(folder: Path, monkeypatch) -> None:
    monkeypatch.setattr(study, "run", lambda *a, **k: study.Study(
        "2RPU-2SPR", True, _rows(), _metric_rows()))
    args = build_parser().parse_args(["study", "--out", str(folder), "--seeds", "1",
                                      "--point", "default", "--format", "svg"])
    with contextlib.redirect_stdout(io.StringIO()):
        cmd_study(args)


def _cli_excitation(folder: Path, monkeypatch) -> None:
    pytest.importorskip("casadi")
    from prm_sync.codegen import excitation

    traj = types.SimpleNamespace(to_toml=lambda: "[trajectory]\nperiod = 8.0\n" * 20,
                                 info={"ipopt_status": "Solve_Succeeded", "condition_number": 1.0,
                                       "condition_number_unit_columns": 1.0,
                                       "actuator_force_peak_N": 100.0})
    monkeypatch.setattr(excitation, "design", lambda cfg, **k: traj)
    monkeypatch.setattr(excitation, "default_trajectory_condition", lambda cfg, **k: 2.0)
    args = build_parser().parse_args(["excitation", "--out", str(folder / "excitation.toml")])
    with contextlib.redirect_stdout(io.StringIO()):
        cmd_excitation(args)


def _register(folder: Path, monkeypatch) -> None:
    monkeypatch.setenv("PRM_SYNC_CACHE", str(folder))
    prm_library.register(Path("/models/mine"), "0123456789abcdef")


def _install(folder: Path, monkeypatch) -> None:
    built = folder.parent / "build" / "_m.cpython-311-x86_64-linux-gnu.so"
    built.parent.mkdir(exist_ok=True)
    built.write_bytes(bytes(range(256)) * 64)
    build_ffi.install_extension(built, folder, "pkg._m")


def _copy(folder: Path, monkeypatch) -> None:
    source = folder.parent / "source.c"
    source.write_text("int prm_answer(void) { return 42; }\n" * 10)
    fileio.copy_file(source, folder / "copy.c")


def _figures(folder: Path, monkeypatch, result=None) -> None:
    from prm_sync import figures

    figures.save_all(result, None, folder, "svg")


#: Every writer of the package: name -> (write(folder, monkeypatch), {file: load(path)}).
#: `test_no_raw_writer_outside_fileio` checks that no other raw write is left in the package.
WRITERS: dict[str, tuple[Callable[..., None], dict[str, Callable[[Path], None]]]] = {
    "SimulationResult.save": (lambda d, mp, r: r.save(d / "smc.npz"),
                              {"smc.npz": _load_npz_result}),
    "SimulationResult.save (no suffix)": (lambda d, mp, r: r.save(d / "run"),
                                          {"run.npz": _load_npz_result}),
    "report.write_csv (summary.csv)": (lambda d, mp, r: report.write_csv([r], d / "summary.csv"),
                                       {"summary.csv": _load_csv}),
    "study.write_csv": (lambda d, mp, r: study.write_csv(_rows(), d / "study.csv"),
                        {"study.csv": _load_csv}),
    "prm-sync study (csv, txt, figure)": (lambda d, mp, r: _cli_study(d, mp),
                                          {"study.csv": _load_csv, "study.txt": _load_text,
                                           "study.svg": _load_svg, "metrics.csv": _load_csv,
                                           "metrics.svg": _load_svg}),
    "identification.save_parameters (identify --save)": (
        lambda d, mp, r: idn.save_parameters(_identification(), d / "theta.npz"),
        {"theta.npz": lambda p: np.load(p)["theta"]}),
    "identification.validation_figure (identify --figure)": (
        lambda d, mp, r: idn.validation_figure(_validation(), d / "validation.png"),
        {"validation.png": _load_png}),
    "figures.save_all (prm-sync figures)": (lambda d, mp, r: _figures(d, mp, r),
                                            {"fig09_tracking_errors.svg": _load_svg}),
    "prm-sync excitation": (lambda d, mp, r: _cli_excitation(d, mp),
                            {"excitation.toml": _load_text}),
    "library.register (cache pointer)": (lambda d, mp, r: _register(d, mp),
                                         {"models/0123456789abcdef.path": _load_text}),
    "build_ffi.install_extension": (lambda d, mp, r: _install(d, mp),
                                    {"_m.cpython-311-x86_64-linux-gnu.so": lambda p: None}),
    "fileio.copy_file": (lambda d, mp, r: _copy(d, mp), {"copy.c": _load_text}),
    "fileio.write_text": (lambda d, mp, r: fileio.write_text(d / "a.txt", "text " * 10),
                          {"a.txt": _load_text}),
    "fileio.write_bytes": (lambda d, mp, r: fileio.write_bytes(d / "a.bin", b"\x00\x01" * 10),
                           {"a.bin": lambda p: None}),
}


@pytest.mark.parametrize("name", list(WRITERS))
def test_a_failed_write_leaves_the_earlier_file(name, result, tmp_path, monkeypatch):
    write, files = WRITERS[name]
    folder = tmp_path / "out"
    folder.mkdir()
    if name.startswith("figures.save_all"):
        # the earlier file: any good figure (drawing all nine twice would take seconds)
        from matplotlib.figure import Figure

        Figure(figsize=(2, 1)).savefig(folder / "fig09_tracking_errors.svg")
    else:
        write(folder, monkeypatch, result)
    earlier = _listing(folder)
    assert set(files) <= set(earlier), (name, sorted(earlier))
    for f, load in files.items():
        load(folder / f)

    with disk_full_under(folder) as opened, pytest.raises(OSError) as info:
        write(folder, monkeypatch, result)
    assert opened, f"{name}: nothing was opened for writing under the folder"
    assert info.value.errno == errno.ENOSPC, info.value
    now = _listing(folder)
    assert sorted(now) == sorted(earlier), f"{name}: files appeared or went: {sorted(now)}"
    changed = [f for f in now if now[f] != earlier[f]]
    assert not changed, f"{name}: the failed write destroyed the earlier {changed}"
    for f, load in files.items():
        load(folder / f)
    # the error names the file the writer was asked for, not its temporary file
    assert info.value.filename is not None, f"{name}: the error names no file: {info.value}"
    named = Path(os.path.realpath(info.value.filename))
    assert str(named.relative_to(os.path.realpath(folder))) in files, info.value
    assert any(o.parent == named.parent and o.name.startswith(fileio.TEMP_PREFIX)
               and o.name.endswith(named.name) for o in opened), (info.value, opened)


def test_the_cli_names_the_destination_of_a_full_disk(tmp_path):
    out = tmp_path / "out"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "--controller", "smc", "--duration", "0.05",
                     "--out", str(out)]) == 0
    earlier = _listing(out)
    err = io.StringIO()
    with disk_full_under(out), contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(err):
        code = main(["simulate", "--controller", "smc", "--duration", "0.05", "--out", str(out),
                     "-q"])  # -q: the error alone on stderr (no progress lines)
    assert code == 2, err.getvalue()
    assert err.getvalue().strip() == f"error: {out / 'smc.npz'}: {ENOSPC_TEXT}"
    assert _listing(out) == earlier


def test_a_full_disk_during_a_copy_names_the_destination(tmp_path, monkeypatch):
    """shutil.copyfile names the source first on ENOSPC (issue 25, item 9)."""
    source, dest = tmp_path / "prm.c", tmp_path / "kit" / "prm.c"
    dest.parent.mkdir()
    source.write_text("int x;\n" * 1000)
    dest.write_text("earlier\n")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, ENOSPC_TEXT)

    monkeypatch.setattr(os, "sendfile", full)
    with pytest.raises(OSError) as raw:
        shutil.copyfile(source, tmp_path / "plain.c")
    assert raw.value.filename == str(source)  # what the user was told before
    with pytest.raises(OSError) as info, fileio.atomic_path(dest) as tmp:
        shutil.copyfile(source, tmp)
    assert info.value.filename == str(dest) and info.value.errno == errno.ENOSPC
    # copy_file: a source that cannot be read is named as such
    with pytest.raises(FileNotFoundError) as missing:
        fileio.copy_file(tmp_path / "missing.c", dest)
    assert missing.value.filename == str(tmp_path / "missing.c")
    assert sorted(p.name for p in dest.parent.iterdir()) == ["prm.c"]
    assert dest.read_text() == "earlier\n"


def test_fileio_keeps_the_mode_and_writes_through_a_link(tmp_path):
    target = tmp_path / "run42.csv"
    fileio.write_text(target, "a\n")
    target.chmod(0o640)
    link = tmp_path / "latest.csv"
    link.symlink_to(target.name)
    fileio.write_text(link, "b\n")
    assert link.is_symlink() and target.read_text() == "b\n"
    assert target.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest.csv", "run42.csv"]


def test_atomic_dir_restores_the_earlier_folder_on_an_interrupt_between_renames(tmp_path,
                                                                               monkeypatch):
    out = tmp_path / "kit"
    out.mkdir()
    (out / "main.c").write_text("earlier")
    real = os.replace
    calls = []

    def replace(a, b):
        real(a, b)
        calls.append((a, b))
        if len(calls) == 1:  # the earlier folder is aside, the new one not yet in place
            raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(KeyboardInterrupt), fileio.atomic_dir(out) as tmp:
        (tmp / "main.c").write_text("new")
    assert (out / "main.c").read_text() == "earlier"
    assert [p.name for p in tmp_path.iterdir()] == ["kit"]


# -- every raw write of the package is listed ---------------------------------------------------

#: Calls that write a file: method names, and (module, function) pairs.
WRITE_METHODS = {"write_text", "write_bytes", "savez", "savez_compressed", "savefig", "to_csv",
                 "to_parquet", "tofile", "touch", "copyfile"}
WRITE_FUNCTIONS = {("np", "save"), ("numpy", "save"), ("json", "dump"), ("pickle", "dump"),
                   ("tomli_w", "dump"), ("shutil", "copy"), ("shutil", "copy2"),
                   ("shutil", "copytree"), ("shutil", "move"), ("os", "rename")}
ATOMIC = {"atomic_path", "atomic_open", "atomic_dir"}
#: (file, function) that write raw on purpose.
ALLOWED = {
    ("runtime/figures.py", "_repr_png_"): "savefig into a BytesIO (a notebook's image)",
    ("runtime/build_ffi.py", "install_extension"): "stand-alone (imports nothing of the "
    "package): its own temporary file and rename, fault-tested above",
    ("runtime/cli_common.py", "writable_dir"): "an empty probe of the folder (a fileio "
    "temporary name), removed at once",
    ("runtime/sweep/export.py", "_write_csv"): "writes the temporary path export_table's "
    "fileio.atomic_path gives it",
    ("runtime/cli_design.py", "cmd_workspace"): "WorkspaceMap.to_csv, a method of that name "
    "that writes through fileio.write_text itself",
    ("runtime/sweep/csvtable.py", "write"): "the CSV table is append-only: a cut-off last line is "
    "found and truncated away (tests/test_sweep_reliability.py), earlier rows never rewritten",
}
#: Files of other engineers' areas, converted on their branches (issue 25): remove an entry
#: once its file goes through fileio (the test fails on an entry that has no raw write left).
PENDING: set[str] = set()


def _raw_writes(path: Path) -> list[tuple[int, str]]:
    """(line, function) of each raw write in a source file, outside `with fileio.atomic_*`."""
    found: list[tuple[int, str]] = []

    def is_atomic(item: ast.withitem) -> bool:
        call = item.context_expr
        if not isinstance(call, ast.Call):
            return False
        f = call.func
        return (isinstance(f, ast.Name) and f.id in ATOMIC) or \
            (isinstance(f, ast.Attribute) and f.attr in ATOMIC)

    def writes(call: ast.Call) -> bool:
        f = call.func
        if isinstance(f, ast.Attribute):
            if isinstance(f.value, ast.Name) and f.value.id == "fileio":
                return False  # fileio.write_text, fileio.copy_file: atomic
            if f.attr in WRITE_METHODS:
                return True
            if isinstance(f.value, ast.Name) and (f.value.id, f.attr) in WRITE_FUNCTIONS:
                return True
        opens = (isinstance(f, ast.Name) and f.id == "open") or \
            (isinstance(f, ast.Attribute) and f.attr == "open")
        if opens:
            mode = call.args[1] if isinstance(f, ast.Name) and len(call.args) > 1 else \
                call.args[0] if isinstance(f, ast.Attribute) and call.args else None
            for kw in call.keywords:
                if kw.arg == "mode":
                    mode = kw.value
            return isinstance(mode, ast.Constant) and isinstance(mode.value, str) and \
                any(c in mode.value for c in "wax+")
        return False

    def visit(node: ast.AST, function: str, atomic: bool) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            function = node.name
        if isinstance(node, (ast.With, ast.AsyncWith)):
            for item in node.items:
                visit(item.context_expr, function, atomic)
            atomic = atomic or any(is_atomic(item) for item in node.items)
            for child in node.body:
                visit(child, function, atomic)
            return
        if isinstance(node, ast.Call) and writes(node) and not atomic:
            found.append((node.lineno, function))
        for child in ast.iter_child_nodes(node):
            visit(child, function, atomic)

    visit(ast.parse(path.read_text(), str(path)), "<module>", False)
    return found


def test_no_raw_writer_outside_fileio():
    sources = [p for folder in ("runtime", "codegen", "robotconfig")
               for p in sorted((ROOT / folder).rglob("*.py"))]
    assert len(sources) > 20
    raw, pending_seen = [], set()
    for path in sources:
        rel = path.relative_to(ROOT).as_posix()
        if rel == "runtime/fileio.py":
            continue
        for line, function in _raw_writes(path):
            if (rel, function) in ALLOWED:
                continue
            if rel in PENDING:
                pending_seen.add(rel)
                continue
            raw.append(f"{rel}:{line} in {function}")
    assert not raw, "raw writes (use prm_sync.fileio, or list them in WRITERS/ALLOWED): " \
        + ", ".join(raw)
    assert pending_seen == PENDING, f"converted, remove from PENDING: {PENDING - pending_seen}"


def test_the_raw_write_finder_finds_raw_writes(tmp_path):
    src = tmp_path / "m.py"
    src.write_text(
        "import json, numpy as np\n"
        "from prm_sync import fileio\n"
        "def bad(p, r):\n"
        "    np.savez(p, x=1)\n"
        "    with open(p, 'w') as f:\n"
        "        json.dump(r, f)\n"
        "    p.write_text('x')\n"
        "def good(p, r):\n"
        "    with fileio.atomic_path(p) as tmp:\n"
        "        np.savez(tmp, x=1)\n"
        "    with fileio.atomic_open(p) as f:\n"
        "        json.dump(r, f)\n"
        "    fileio.write_text(p, 'x')\n"
        "    with open(p) as f:\n"
        "        f.read()\n")
    assert _raw_writes(src) == [(4, "bad"), (5, "bad"), (6, "bad"), (7, "bad")]


# -- SIGINT while simulate runs and writes -----------------------------------------------------

def _sigint_default() -> None:
    # a background job of a non-interactive shell inherits SIGINT ignored; Python then installs
    # no KeyboardInterrupt handler (tests/test_interrupts.py)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _simulate(out: Path, duration: float) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "prm_sync", "simulate", "--controller", "all",
         "--duration", f"{duration:g}", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"), preexec_fn=_sigint_default)


SUMMARY_HEADER = ["controller", "noise", "status", "quantity", "component", "window", "unit",
                  "rms", "max"]


def _check_folder(out: Path, earlier: dict[str, bytes]) -> dict[str, str]:
    """Every file is the earlier one or a complete new one; {file: "earlier" or "new"}."""
    now = _listing(out)
    assert set(now) == set(earlier), f"files appeared or went: {sorted(now)}"
    state = {}
    for name, data in now.items():
        if data == earlier[name]:
            state[name] = "earlier"
            continue
        state[name] = "new"
        if name.endswith(".npz"):
            SimulationResult.load(out / name)  # reads (and CRC-checks) every array
        else:
            text = data.decode()
            assert text.endswith("\n"), name
            rows = list(csv.reader(io.StringIO(text)))
            assert rows[0] == SUMMARY_HEADER, name
            assert all(len(r) == len(SUMMARY_HEADER) for r in rows), name
    return state


@pytest.mark.skipif(sys.platform == "win32", reason="platform: POSIX signals")
@pytest.mark.slow  # make test only (tests/conftest.py CHECK_FILES)
def test_sigint_during_simulate_leaves_earlier_or_complete_files(tmp_path):
    out = tmp_path / "results"
    first = _simulate(out, 0.5)  # the earlier results
    _, err = first.communicate(timeout=60)
    assert first.returncode == 0, err
    earlier = _listing(out)
    assert sorted(earlier) == ["high_frequency.npz", "high_gain.npz", "smc.npz", "summary.csv"]

    rng = random.Random(25)
    # early: within the first seconds of a 60-s scenario (start-up or the first simulation);
    # save: just after run k finished, inside the writing of its .npz (about 0.25 s for 10 s
    # of data, longer on a loaded machine); summary: after the tables, while summary.csv is
    # computed and written
    plan = [("early", 60.0), ("save", 10.0), ("save", 10.0), ("summary", 10.0)]
    for kind, duration in plan:
        shutil.rmtree(out)
        out.mkdir()
        for name, data in earlier.items():
            (out / name).write_bytes(data)
        proc = _simulate(out, duration)
        k = 0
        try:
            if kind == "early":
                time.sleep(rng.uniform(0.3, 2.0))
            elif kind == "save":
                k = rng.randint(1, 3)
                ended = 0  # progress is on stderr: "[k/3] simulating ...", then "[k/3] X: ..."
                while ended < k:
                    line = proc.stderr.readline()
                    assert line.startswith("["), line
                    ended += "simulating" not in line
                time.sleep(rng.uniform(0.0, 0.08))
            else:  # summary.csv is written (about 40 ms) right after the estimates are printed
                for line in proc.stdout:
                    if line.startswith("Final estimates"):
                        break
                proc.stdout.readline()
                time.sleep(rng.uniform(0.0, 0.02))
            proc.send_signal(signal.SIGINT)
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        state = _check_folder(out, earlier)
        if kind == "save":
            # stopped in the writing of run k: no later run started, no summary written
            assert "simulating" not in stderr and "wrote" not in stdout, (k, stdout, stderr)
            later = [f"{v}.npz" for v in VARIANTS[k:]]
            assert all(state[f] == "earlier" for f in later + ["summary.csv"]), (k, state)
            assert all(state[f"{v}.npz"] == "new" for v in VARIANTS[:k - 1]), (k, state)


# -- a real full file system -------------------------------------------------------------------

@pytest.fixture
def tiny_fs(tmp_path):
    """A 2 MiB tmpfs (root with CAP_SYS_ADMIN only)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if sys.platform != "linux" or os.geteuid() != 0:
        pytest.skip("privilege: cannot mount a tmpfs (not root on Linux)")
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"privilege: cannot mount a tmpfs ({res.stderr.strip()})")
    try:
        yield mnt
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _fill(folder: Path) -> None:
    with open(folder / "filler", "wb", buffering=0) as f:
        with pytest.raises(OSError) as info:
            while True:
                f.write(b"\xff" * 4096)
    assert info.value.errno == errno.ENOSPC


def test_a_full_file_system_keeps_the_earlier_result(tiny_fs, result):
    out = tiny_fs / "results"
    out.mkdir()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "--controller", "smc", "--duration", "0.1",
                     "--out", str(out)]) == 0
    earlier = _listing(out)
    _fill(tiny_fs)
    with pytest.raises(OSError) as info:
        result.save(out / "smc.npz")
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(out / "smc.npz")
    assert _listing(out) == earlier
    SimulationResult.load(out / "smc.npz")

    proc = subprocess.run([sys.executable, "-m", "prm_sync", "simulate", "--controller", "smc",
                           "--duration", "0.2", "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == f"error: {out / 'smc.npz'}: {ENOSPC_TEXT}"
    assert "Traceback" not in proc.stderr
    assert _listing(out) == earlier
    SimulationResult.load(out / "smc.npz")


def test_a_writer_that_adds_a_suffix_leaves_no_temp_and_says_so(tmp_path):
    dest = tmp_path / "theta.dat"
    dest.write_bytes(b"earlier")
    with pytest.raises(FileNotFoundError) as info, fileio.atomic_path(dest) as tmp:
        np.savez(tmp, x=np.arange(3))  # numpy writes tmp + ".npz"
    assert info.value.filename == str(dest) and "'.npz'" in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["theta.dat"]
    assert dest.read_bytes() == b"earlier"
