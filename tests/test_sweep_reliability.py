"""The sweep table under damage and interruption, and specs whose runs would all fail (issue 25).

A CSV table: only a cut-off last line is dropped (and truncated away before the next append),
any other line that is not a whole row is refused naming file and line; a SIGKILL never loses
or doubles rows. SQLite: corruption, a full disk and an unknown format version are TableErrors
naming the file. One policy for a run id present twice (resolve_duplicates) in the resume,
sweep-export and sweep-figures. Specs: values that fail every run are refused before any work.
"""

from __future__ import annotations

import csv
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from prm_sync import sweep
from prm_sync.sweep import clusters
from prm_sync.sweep.export import export_table
from prm_sync.sweep.table import MAX_REASON, CsvTable, TableError

SPEC = {"fixed": {"duration": 0.01}, "grid": {"noise": [0.0, 5.0, 10.0]}}


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    return sweep.run_chunk(sweep.expand(sweep.parse_spec(SPEC)))


def _table(path: Path, rows: list[dict]) -> Path:
    with CsvTable(path) as t:
        t.write(rows)
    return path


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def test_a_cut_off_last_line_is_dropped_and_never_glued_to(tmp_path, rows):
    path = _table(tmp_path / "t.csv", rows)
    whole = path.read_bytes()
    last = whole.splitlines()[-1]
    for cut in (last[:7], last[:len(last) // 2], last[:-1], last[:-3] + "é".encode()[:1]):
        path.write_bytes(whole + cut)  # a sweep killed while writing a 4th row
        table = CsvTable(path)
        assert len(table.done_ids(repair=False)) == 3 and table.torn is not None
        assert path.read_bytes() == whole + cut  # nothing changed without repair
        assert len(table.done_ids()) == 3
        assert path.read_bytes() == whole  # truncated before the cut-off line, rows kept
        path.write_bytes(whole + cut)
        table.write(rows[:1])  # an append first drops the cut-off line
        assert path.read_bytes() == whole + whole.splitlines(keepends=True)[1]
        assert len(list(table.iter_rows())) == 4
        table.close()


def test_a_killed_sweep_neither_loses_nor_doubles_rows(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text("[sweep]\nseeds = 60\n[fixed]\nduration = 0.05\n")
    out = tmp_path / "t.csv"
    cmd = [sys.executable, "-m", "prm_sync", "sweep", str(spec), "--out", str(out),
           "--workers", "0", "--chunk", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and out.read_bytes().count(b"\n") > 5:
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    written = out.read_bytes().count(b"\n") - 1
    assert 0 < written < 60, "the sweep was not killed while writing"
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    ids = [r["run_id"] for r in csv.DictReader(_lines(out))]
    expected = {t["run_id"] for t in sweep.expand(sweep.load_spec(spec))}
    assert len(ids) == len(set(ids)) == 60 and set(ids) == expected


@pytest.mark.parametrize("damage, words", [
    (lambda line: "hello,world", ["has 2 fields"]),
    (lambda line: line.replace(",completed,", ",compl\x00ted,"), ["NUL"]),
    (lambda line: line.replace(",completed,", ",finished,"), ["status 'finished'"]),
    (lambda line: "zz" + line[2:], ["run_id 'zz"]),
    (lambda line: line + ",1", ["fields"]),
])
def test_a_damaged_line_inside_the_table_is_refused_everywhere(tmp_path, rows, damage, words):
    path = _table(tmp_path / "t.csv", rows)
    lines = _lines(path)
    lines[2] = damage(lines[2])
    path.write_text("\n".join(lines) + "\n")
    for use in (lambda: CsvTable(path).done_ids(),
                lambda: export_table(path, tmp_path / "e.csv"),
                lambda: sweep.sweep_figures(path),
                lambda: sweep.run_sweep(sweep.parse_spec(SPEC), path, workers=0, log=None)):
        with pytest.raises(TableError) as info:
            use()
        for word in [str(path), "line 3", *words]:
            assert word in str(info.value)
    assert not (tmp_path / "e.csv").exists()


def test_a_field_beyond_the_csv_limit_is_a_table_error_and_never_written(tmp_path, rows):
    path = _table(tmp_path / "t.csv", rows)
    lines = _lines(path)
    big = tmp_path / "big.csv"
    big.write_text("\n".join([lines[0], lines[1][:17] + "x" * 140_000, lines[2]]) + "\n")
    with pytest.raises(TableError, match="line 2: field larger than field limit"):
        export_table(big, tmp_path / "e.csv")
    long_reason = dict(rows[0], status="error", reason="boom\n" * 50_000)
    path.unlink()
    with CsvTable(path) as t:
        t.write([long_reason])
        (row,) = t.iter_rows(["reason"])
    assert len(row["reason"]) == MAX_REASON and "\n" not in row["reason"]


def test_one_policy_for_a_run_id_present_twice(tmp_path, rows):
    """The same row again (but elapsed_s): one row in the resume, export and figures; an
    error row then its retry: the retry; two different result rows: refused by all three,
    naming the table, the run id and both lines."""
    path = tmp_path / "t.csv"
    again = [dict(rows[1], elapsed_s=rows[1]["elapsed_s"] + 1.0)]
    retried = [dict(rows[2], status="error", reason="worker lost")]
    _table(path, retried + rows + again)
    assert len(CsvTable(path).done_ids()) == 3
    assert export_table(path, tmp_path / "e.csv") == 3
    exported = list(csv.DictReader(_lines(tmp_path / "e.csv")))
    # the row that counts is the last of its run, in table order
    assert [r["run_id"] for r in exported] == [rows[0]["run_id"], rows[2]["run_id"],
                                               rows[1]["run_id"]]
    assert [r["status"] for r in exported] == ["completed"] * 3
    assert float(exported[2]["elapsed_s"]) == pytest.approx(rows[1]["elapsed_s"] + 1.0)
    assert list(sweep.sweep_figures(path)) == ["sweep_noise"]
    differing = tmp_path / "d.csv"
    _table(differing, rows + [dict(rows[1], m_platform_true=99.0)])
    expected = f"{differing}: run {rows[1]['run_id']} has two different rows (line 3 and line 5)"
    for use in (lambda: CsvTable(differing).done_ids(),
                lambda: export_table(differing, tmp_path / "e2.csv"),
                lambda: sweep.sweep_figures(differing),
                lambda: sweep.run_sweep(sweep.parse_spec(SPEC), differing, workers=0,
                                        log=None)):
        with pytest.raises(TableError) as info:
            use()
        assert str(info.value).startswith(expected)
    with pytest.raises(TableError, match="two different rows"):
        sweep.latest_rows([rows[0], dict(rows[0], noise=1.0)])


def _sqlite(path: Path, rows: list[dict]) -> Path:
    with sweep.SqliteTable(path) as t:
        t.write(rows)
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA journal_mode = DELETE")  # one file, for the byte surgery below
    return path


def test_a_corrupted_sqlite_table_is_a_table_error_naming_it(tmp_path, rows):
    path = _sqlite(tmp_path / "t.sqlite", rows)
    data = bytearray(path.read_bytes())
    size = int.from_bytes(data[16:18], "big")
    for page in range(1, len(data) // size):  # the b-tree pages after the schema's
        data[page * size] ^= 0xFF
    path.write_bytes(bytes(data))
    for use in (lambda: sweep.SqliteTable(path).done_ids(),
                lambda: export_table(path, tmp_path / "e.csv"),
                lambda: sweep.sweep_figures(path),
                lambda: sweep.run_sweep(sweep.parse_spec(SPEC), path, workers=0, log=None)):
        with pytest.raises(TableError, match=f"{path}: .*SQLite: .*malformed"):
            use()


def test_an_sqlite_table_of_another_format_is_refused(tmp_path, rows):
    path = _sqlite(tmp_path / "t.sqlite", rows)
    with sqlite3.connect(path) as db:
        db.execute("UPDATE sweep_meta SET value = 'prm-sync sweep table 2' WHERE key = 'format'")
    with pytest.raises(TableError, match="format 'prm-sync sweep table 2'"):
        sweep.SqliteTable(path).done_ids()
    with sqlite3.connect(path) as db:
        db.execute("DROP TABLE sweep_meta")
    with pytest.raises(TableError, match="format none"):
        export_table(path, tmp_path / "e.csv")


@pytest.mark.parametrize("column, value", [("noise", "abc"), ("seed", "x"),
                                           ("e_z_rms_all", b"\x00\xff")])
def test_a_number_cell_changed_by_hand_is_refused(tmp_path, rows, column, value):
    # SQLite keeps text in a REAL column (type affinity); the export wrote it as it was (found
    # by a review).
    path = _sqlite(tmp_path / "t.sqlite", rows)
    with sqlite3.connect(path) as db:
        db.execute(f'UPDATE runs SET "{column}" = ? WHERE rowid = 1', (value,))
    for use in (lambda: export_table(path, tmp_path / "e.csv"),
                lambda: list(sweep.SqliteTable(path).iter_rows())):
        with pytest.raises(TableError, match=f"{path}: run [0-9a-f]{{16}}: column {column}"):
            use()
    assert not (tmp_path / "e.csv").exists()


def test_a_full_disk_under_sqlite_is_a_table_error_and_keeps_the_rows(tmp_path, rows):
    path = tmp_path / "t.sqlite"
    table = sweep.SqliteTable(path)
    table.write(rows)
    db = table._connect(write=True)
    pages = db.execute("PRAGMA page_count").fetchone()[0]
    db.execute(f"PRAGMA max_page_count = {pages}")  # as a full disk: no page more
    many = [dict(rows[0], run_id=f"{i:016x}", reason="x" * 500) for i in range(200)]
    with pytest.raises(TableError, match=f"{path}: cannot write .*full"):
        table.write(many)
    table.close()
    assert len(sweep.SqliteTable(path, create=False).done_ids()) == 3


@pytest.mark.parametrize("data, words", [
    ({"sweep": {"seeds": [2**64]}}, ["[sweep] seeds", "64-bit"]),
    ({"sweep": {"first_seed": 2**64 - 2, "seeds": 3}}, ["[sweep] seeds", "64-bit"]),
    ({"sweep": {"first_seed": 10**400}}, ["[sweep] first_seed", "characters", "64-bit"]),
    ({"sweep": {"random_seed": 2**64}}, ["[sweep] random_seed"]),
    ({"fixed": {"duration": 1e9}}, ["duration = 1000000000.0 ([fixed])", "1e+13 periods"]),
    ({"fixed": {"period": 1e-300}}, ["period = 1e-300 ([fixed])", "periods"]),
    ({"grid": {"duration": [1.0, 1.00005]}}, ["duration = 1.00005 ([grid])", "whole number"]),
    ({"fixed": {"duration": 1e-5}}, ["at least one period"]),
    ({"sweep": {"samples": 3}, "random": {"period": {"uniform": [1e-4, 2e-4]}}},
     ["([random])", "whole number"]),
    ({"fixed": {"disturbance_hold": 1.5e-4}}, ["disturbance_hold = 0.00015", "whole number"]),
    ({"fixed": {"noise": 10**400}}, ["[fixed] noise", "beyond the largest float"]),
    ({"grid": {"K": [[1, 2, 10**400]]}}, ["[grid] K", "beyond the largest float"]),
    ({"sweep": {"samples": 2}, "random": {"rho": {"uniform": [0, 10**400]}}},
     ["[random] rho", "finite"]),
])
def test_specs_whose_runs_would_all_fail_are_refused(data, words):
    with pytest.raises(sweep.SpecError) as info:
        sweep.parse_spec(data, "spec.toml")
    message = str(info.value)
    assert message.startswith("spec.toml: ") and len(message) < 600
    for word in words:
        assert word in message


def test_the_largest_valid_values_still_pass():
    spec = sweep.parse_spec({"sweep": {"first_seed": 2**64 - 2, "seeds": 2},
                             "fixed": {"duration": 100.0}, "grid": {"period": [1e-4, 2e-4]}})
    assert spec.seeds == (2**64 - 2, 2**64 - 1)


def test_a_relative_config_is_named_in_full(tmp_path):
    spec = tmp_path / "a" / "spec.toml"
    spec.parent.mkdir()
    spec.write_text('[sweep]\nconfig = "../../nothere.toml"\n')
    with pytest.raises(sweep.SpecError) as info:
        sweep.load_spec(spec)
    full = os.path.normpath(tmp_path / "a" / "../../nothere.toml")
    assert f"no such file: {full} (relative to {spec.parent})" in str(info.value)


def test_this_hosts_own_address_is_not_called_another_machine(monkeypatch):
    monkeypatch.setattr(clusters, "own_addresses", lambda: frozenset({"192.0.2.99", "myhost"}))
    for address in ("tcp://192.0.2.99:8786", "tcp://MyHost:8786"):
        message = clusters.scheduler_warning(address)
        assert message is not None and "this machine's address" in message
        assert "not on this machine" not in message and "127.0.0.1" in message
    assert "not on this machine" in clusters.scheduler_warning("tcp://192.0.2.98:8786")


def test_the_real_host_addresses_are_found():
    import socket

    clusters.own_addresses.cache_clear()
    own = clusters.own_addresses()
    assert socket.gethostname().lower() in own
    assert clusters.is_this_host(socket.gethostname())
    try:
        import psutil
    except ImportError:
        return
    for entries in psutil.net_if_addrs().values():
        for e in entries:
            if e.family == socket.AF_INET:
                assert clusters.is_this_host(e.address), e.address


def test_garbage_tls_files_are_named(tmp_path):
    distributed = pytest.importorskip("distributed", reason="platform: the sweep extra")
    sec = distributed.Security.temporary()  # PEM texts of a valid CA-less pair
    good_cert = tmp_path / "cert.pem"
    good_cert.write_text(sec.tls_client_cert)
    good_key = tmp_path / "key.pem"
    good_key.write_text(sec.tls_client_key)
    garbage = tmp_path / "garbage.pem"
    garbage.write_text("-----BEGIN CERTIFICATE-----\nnot base64 !\n-----END CERTIFICATE-----\n")
    TLS = clusters.TLSFiles
    TLS(good_cert, good_cert, good_key).check()  # the real files pass
    for files, words in [((garbage, good_cert, good_key), ["--tls-ca", str(garbage)]),
                         ((good_cert, garbage, good_key), ["--tls-cert", str(garbage)]),
                         ((good_cert, good_cert, garbage), ["--tls-key", str(garbage)]),
                         ((good_cert, good_cert, good_cert), ["--tls-key", str(good_cert)])]:
        with pytest.raises(sweep.SpecError) as info:
            TLS(*files).check()
        for word in words:
            assert word in str(info.value)
    with pytest.raises(sweep.SpecError, match="--tls-ca .*not a PEM certificate"):
        clusters.scheduler_security("tls://192.0.2.10:8786", TLS(garbage, good_cert, good_key))


def test_the_sweep_imports_and_locks_without_fcntl(tmp_path):
    """Windows has no fcntl: the package imports, and the lock uses msvcrt.locking."""
    probe = f"""
import sys, types
sys.modules["fcntl"] = None  # import fcntl raises ImportError, as on Windows
calls = []
msvcrt = types.ModuleType("msvcrt")
msvcrt.LK_NBLCK, msvcrt.LK_LOCK = 2, 1
msvcrt.locking = lambda fd, mode, n: calls.append((mode, n))
sys.modules["msvcrt"] = msvcrt
import prm_sync.sweep
from prm_sync.sweep.table import locked
with locked({str(tmp_path / "t.csv")!r}):
    pass
print(calls)
"""
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[(2, 1)]"


def test_a_failed_export_or_figure_leaves_the_earlier_file(tmp_path, rows, monkeypatch):
    from prm_sync.sweep import export, figures

    path = _table(tmp_path / "t.csv", rows)
    out = tmp_path / "e.csv"
    assert export_table(path, out) == 3
    before = out.read_bytes()

    def broken(rows_, tmp, layout):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export, "_write_csv", broken)
    with pytest.raises(OSError, match=str(out)):
        export_table(path, out)
    assert out.read_bytes() == before
    figs = tmp_path / "figs"
    (png,) = figures.draw_figures(path, figs, ["e_z_rms_all"])
    first = png.read_bytes()
    from matplotlib.figure import Figure

    def savefig(self, fname, **kwargs):
        Path(fname).write_bytes(b"half a png")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", savefig)
    with pytest.raises(KeyboardInterrupt):
        figures.draw_figures(path, figs, ["e_z_rms_all"])
    assert png.read_bytes() == first
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".prm-tmp-")) == []
    assert sorted(p.name for p in figs.iterdir()) == [png.name]
