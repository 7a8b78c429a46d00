"""Sweeps beyond one machine and at scale: TLS schedulers and the warning for plain remote ones,
batch-system job scripts, the lazy streaming expansion (a million runs in bounded memory), the
SQLite table (concurrent writers, kill -9, resume) and sweep-export.

Only loopback is ever a network target: the non-loopback address of the warning test is
classified, and the connection to it is mocked before any traffic.
"""

from __future__ import annotations

import datetime
import importlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from prm_sync import sweep
from prm_sync.cli import main
from prm_sync.sweep import clusters

IN_CI = os.environ.get("CI", "").lower() == "true"
SPEC = "[sweep]\nseeds = 2\n[fixed]\nduration = 0.01\n[grid]\nnoise = [0.0, 5.0]\n"


def need(module: str, why: str):
    """The module, or a skip saying why; in CI a missing module is a failure (it is in the
    dev extra)."""
    try:
        return importlib.import_module(module)
    except ImportError:
        if IN_CI:
            pytest.fail(f"{module} is missing in CI ({why}): it is in the dev extra, "
                        "pip install -e '.[dev]'")
        pytest.skip(f"{module} is not installed ({why}; pip install -e '.[dev]')")


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def db_rows(path: Path) -> list[tuple]:
    with sqlite3.connect(path) as db:
        return db.execute("SELECT run_id, status FROM runs ORDER BY rowid").fetchall()


# -- lazy expansion --------------------------------------------------------------------------

def test_lazy_expansion_is_the_expansion_and_its_ids_are_run_id():
    spec = sweep.parse_spec({"sweep": {"seeds": 3, "samples": 6, "random_seed": 2},
                             "fixed": {"duration": 0.01}, "grid": {"noise": [1.0, 2.0]},
                             "random": {"rho": {"uniform": [1.0, 9.0]},
                                        "variant": {"choice": ["smc", "high_gain"]}}})
    tasks = list(sweep.iter_tasks(spec))
    assert tasks == sweep.expand(spec) and len(tasks) == sweep.count_runs(spec) == 36
    for t in tasks:
        assert t["run_id"] == sweep.run_id(t["settings"], t["seed"],
                                           sweep.config_digest(t["config"]))
    # a choice that draws the same values twice gives one run, not two
    choice = sweep.parse_spec({"sweep": {"samples": 40},
                               "random": {"variant": {"choice": ["smc", "high_gain"]}}})
    assert sweep.count_runs(choice) == len(sweep.expand(choice)) == 2
    # a million runs: counted without expanding, the first ones yielded at once
    big = sweep.parse_spec({"sweep": {"seeds": 1_000_000}, "fixed": {"duration": 0.001}})
    start = time.perf_counter()
    assert sweep.count_runs(big) == 1_000_000
    first = [t for _, t in zip(range(1000), sweep.iter_tasks(big))]
    assert len({t["run_id"] for t in first}) == 1000 and time.perf_counter() - start < 2


def test_id_set():
    ids = sweep.IdSet(buffer=4)
    values = [int(v) for v in np.random.default_rng(1).integers(0, 2**63, 50)]
    for v in values[:30]:
        ids.add(v)
    ids.add(values[0])
    assert len(ids) == 30 and values[3] in ids and values[40] not in ids
    got = ids.contains_many(values)
    assert got[:30].all() and not got[30:].any()


# -- TLS and the warning for plain tcp:// ----------------------------------------------------

@pytest.mark.parametrize("address, warn", [
    ("tcp://192.0.2.10:8786", True), ("192.0.2.10:8786", True), ("tcp://10.1.2.3:8786", True),
    ("tcp://cluster.example.org:8786", True), ("ws://198.51.100.7:8786", True),
    ("tcp://[2001:db8::1]:8786", True),
    ("tcp://127.0.0.1:8786", False), ("tcp://127.4.5.6:1", False),
    ("tcp://localhost:8786", False), ("tcp://[::1]:8786", False), ("localhost:8786", False),
    ("tls://192.0.2.10:8786", False), ("tls://cluster.example.org:8786", False),
    ("inproc://192.0.2.10/1/2", False),
])
def test_which_scheduler_addresses_get_the_warning(address, warn):
    message = clusters.scheduler_warning(address)
    assert (message is not None) == warn, (address, message)
    if warn:
        assert "run code on its workers" in message and "SSH tunnel" in message
        assert "tls://" in message


def test_the_warning_comes_before_any_connection(tmp_path, monkeypatch, capsys):
    distributed = need("distributed", "the sweep runs on Dask")
    seen = []

    def no_connection(address, **kwargs):  # stands in for the connection: no traffic at all
        seen.append((address, capsys.readouterr().err))
        raise OSError("connection refused (mocked: nothing was sent)")

    monkeypatch.setattr(distributed, "Client", no_connection)
    spec = write(tmp_path / "s.toml", SPEC)
    out = tmp_path / "t.csv"
    assert main(["sweep", str(spec), "--out", str(out),
                 "--scheduler", "tcp://192.0.2.10:8786"]) == 2
    (address, before), = seen
    assert address == "tcp://192.0.2.10:8786"
    assert "warning: --scheduler tcp://192.0.2.10:8786 is not on this machine" in before
    assert "--scheduler tcp://192.0.2.10:8786: cannot connect" in capsys.readouterr().err
    assert not out.exists()


def _certificates(directory: Path) -> dict[str, Path]:
    """A CA and one certificate it signed, for 127.0.0.1 and localhost (PEM files)."""
    need("cryptography", "temporary TLS certificates")
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "prm-sync test CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
          .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
          .not_valid_before(now - datetime.timedelta(minutes=5))
          .not_valid_after(now + datetime.timedelta(days=1))
          .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
          .sign(ca_key, hashes.SHA256()))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
            .issuer_name(ca_name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=1))
            .add_extension(x509.SubjectAlternativeName(
                [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                critical=False)
            .sign(ca_key, hashes.SHA256()))
    paths = {"ca": directory / "ca.pem", "cert": directory / "cert.pem",
             "key": directory / "key.pem"}
    paths["ca"].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths["cert"].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths["key"].write_bytes(key.private_bytes(serialization.Encoding.PEM,
                                               serialization.PrivateFormat.PKCS8,
                                               serialization.NoEncryption()))
    paths["key"].chmod(0o600)
    return paths


def test_a_sweep_on_a_tls_scheduler(tmp_path, capsys):
    distributed = need("distributed", "the sweep runs on Dask")
    pem = _certificates(tmp_path)
    from distributed.security import Security

    ca, cert, key = (str(pem[k]) for k in ("ca", "cert", "key"))
    security = Security(tls_ca_file=ca, tls_scheduler_cert=cert, tls_scheduler_key=key,
                        tls_worker_cert=cert, tls_worker_key=key, tls_client_cert=cert,
                        tls_client_key=key, require_encryption=True)
    spec = write(tmp_path / "s.toml", SPEC)
    out = tmp_path / "tls.sqlite"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  protocol="tls://", host="127.0.0.1", security=security,
                                  dashboard_address="127.0.0.1:0", silence_logs=40) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        # without the certificates: refused before any connection, naming the options
        assert main(["sweep", str(spec), "--out", str(out), "--scheduler", address]) == 2
        assert "TLS needs --tls-ca, --tls-cert and --tls-key" in capsys.readouterr().err
        assert main(["sweep", str(spec), "--out", str(out), "--scheduler", address,
                     "--tls-ca", ca, "--tls-cert", cert]) == 2
        assert "--tls-key: missing" in capsys.readouterr().err
        assert not out.exists()
        assert main(["sweep", str(spec), "--out", str(out), "--scheduler", address,
                     "--tls-ca", ca, "--tls-cert", cert, "--tls-key", key]) == 0
    err = capsys.readouterr().err
    assert "warning" not in err and "4 to run" in err and "[4/4]" in err
    rows = sweep.read_table(out)[1]
    expected = tmp_path / "local.csv"
    sweep.run_sweep(sweep.load_spec(spec), expected, workers=0, log=None)
    local = {r["run_id"]: r["e_z_rms_all"] for r in sweep.read_table(expected)[1]}
    assert {r["run_id"]: r["e_z_rms_all"] for r in rows} == local and len(local) == 4


def test_tls_options_without_a_tls_scheduler_are_refused(tmp_path, capsys):
    spec = write(tmp_path / "s.toml", SPEC)
    assert main(["sweep", str(spec), "--workers", "0", "--out", str(tmp_path / "t.csv"),
                 "--tls-ca", str(spec)]) == 2
    assert "only with --scheduler tls://" in capsys.readouterr().err


# -- batch systems ---------------------------------------------------------------------------

def test_slurm_dry_run_prints_the_job_script(tmp_path, capsys):
    need("dask_jobqueue", "--cluster slurm/pbs")
    spec = write(tmp_path / "s.toml", SPEC)
    out = tmp_path / "study.sqlite"
    assert main(["sweep", str(spec), "--out", str(out), "--cluster", "slurm", "--queue",
                 "short", "--account", "lab", "--walltime", "00:30:00", "--cores", "4",
                 "--memory", "8GB", "--jobs", "3", "--job-directive=--exclusive",
                 "--job-prologue", "source /opt/venv/bin/activate", "--dry-run"]) == 0
    text = capsys.readouterr().out
    for line in ["#SBATCH -p short", "#SBATCH -A lab", "#SBATCH --cpus-per-task=4",
                 "#SBATCH --mem=8G", "#SBATCH -t 00:30:00", "#SBATCH --exclusive",
                 "source /opt/venv/bin/activate"]:
        assert line in text.splitlines(), (line, text)
    assert "3 job(s) submitted with `sbatch`" in text and "4 runs in" in text
    assert "--nworkers 4 " in text and "--nthreads 1 " in text  # one process per core
    assert "--protocol tls://" in text and "--tls-ca-file" in text  # TLS by default
    assert sys.executable in text and not out.exists()


def test_pbs_from_a_cluster_section_with_an_option_overriding_it(tmp_path, capsys):
    need("dask_jobqueue", "--cluster slurm/pbs")
    spec = write(tmp_path / "s.toml", SPEC + '[cluster]\nkind = "pbs"\nqueue = "long"\n'
                 'walltime = "02:00:00"\ncores = 2\nmemory = "4GB"\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "t.csv"), "--queue", "short",
                 "--no-tls", "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "#PBS -q short" in text and "#PBS -l walltime=02:00:00" in text
    assert "ncpus=2" in text and "qsub" in text and "--tls-ca-file" not in text
    cfg = write(tmp_path / "cluster.toml", '[cluster]\nkind = "slurm"\ncores = 8\n')
    assert main(["sweep", str(write(tmp_path / "plain.toml", SPEC)), "--cluster-config",
                 str(cfg), "--dry-run", "--out", str(tmp_path / "t.csv")]) == 0
    assert "#SBATCH --cpus-per-task=8" in capsys.readouterr().out


@pytest.mark.parametrize("args, section, needle", [
    (["--cluster", "slurm", "--walltime", "3h"], "", "--walltime 3h: expected HH:MM:SS"),
    (["--cluster", "slurm", "--memory", "lots"], "", "--memory lots: expected an amount"),
    (["--cluster", "slurm", "--cores", "0"], "", "--cores 0: expected a positive integer"),
    (["--cluster", "slurm", "--workers", "2"], "", "--workers: only for the local cluster"),
    (["--queue", "short"], "", "--queue: only with --cluster slurm or pbs"),
    (["--cluster", "ssh"], "", "--cluster ssh: needs --hosts"),
    (["--cluster", "slurm", "--scheduler", "tcp://127.0.0.1:1"], "",
     "--scheduler and --cluster slurm"),
    ([], "[cluster]\ncores = 0\n", "[cluster] cores = 0: expected a positive integer"),
    ([], "[cluster]\nqueu = 'x'\n", "[cluster] queu = 'x': unknown key"),
    ([], "[cluster]\nkind = 'sge'\n", "[cluster] kind = 'sge': expected one of"),
])
def test_cluster_errors_name_the_option(tmp_path, capsys, args, section, needle):
    spec = write(tmp_path / "s.toml", SPEC + section)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "t.csv"), "--dry-run",
                 *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and needle in err, err


def test_ssh_dry_run_and_its_warning(tmp_path, capsys):
    spec = write(tmp_path / "s.toml", SPEC)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "t.csv"), "--cluster", "ssh",
                 "--hosts", "head.lab,node1.lab,node2.lab", "--processes", "2",
                 "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "scheduler on head.lab" in text and "node1.lab, node2.lab" in text
    assert "2 single-threaded worker process(es)" in text and "tcp://" in text
    assert clusters.hosts_warning(["head.lab", "127.0.0.1"]) is not None
    assert clusters.hosts_warning(["localhost", "127.0.0.1"]) is None


# -- streaming: a million runs ---------------------------------------------------------------

def _rss_mib(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) // 1024 for line in f if line.startswith("VmRSS"))


def _count(path: Path) -> int:
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5) as db:
            return db.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc for the RSS")
def test_a_million_runs_start_at_once_in_bounded_memory(tmp_path):
    need("distributed", "the sweep runs on Dask")
    spec = write(tmp_path / "big.toml", "[sweep]\nseeds = 1000000\n[fixed]\nduration = 0.001\n")
    out, log = tmp_path / "big.sqlite", tmp_path / "err.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "prm_sync", "sweep", str(spec), "--out",
                                 str(out), "--workers", "2"], stderr=err,
                                stdout=subprocess.DEVNULL, start_new_session=True)
    try:
        start = time.monotonic()
        samples = []  # (rows, RSS) of the sweep process
        first = None
        while time.monotonic() - start < 120:
            time.sleep(0.2)
            assert proc.poll() is None, log.read_text()[-2000:]
            n = _count(out)
            if n and first is None:
                first = time.monotonic() - start
            if n >= 500:
                samples.append((n, _rss_mib(proc.pid)))
            if n >= 2500:
                break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its local cluster
        proc.wait()
    assert first is not None and first < 30, first  # cluster start and the first chunk
    assert samples and samples[-1][0] >= 2500, samples
    peak = max(r for _, r in samples)
    grew = samples[-1][1] - samples[0][1]
    assert peak < 400, samples  # all million tasks at once would take gigabytes
    assert grew < 40, samples   # and it does not grow with the rows written
    text = log.read_text()
    assert "sweep: 1000000 runs, 0 already in" in text and "/1000000] " in text
    assert "ETA" in text


# -- SQLite: concurrent writers, kill -9, resume ---------------------------------------------

def test_sqlite_table_equals_the_csv_and_feeds_figures_and_export(tmp_path):
    spec = sweep.parse_spec({"sweep": {"seeds": 2}, "fixed": {"duration": 0.05},
                             "grid": {"noise": [5.0, 1e5]}})  # 1e5: runs that stop early
    csv_out, db_out = tmp_path / "t.csv", tmp_path / "t.sqlite"
    sweep.run_sweep(spec, csv_out, workers=0, log=None)
    sweep.run_sweep(spec, db_out, workers=0, log=None)
    assert sweep.is_sqlite(db_out) and not sweep.is_sqlite(csv_out)

    def cells(path):
        header, rows = sweep.read_table(path)
        assert header == list(sweep.COLUMNS)
        return {r["run_id"]: {k: v for k, v in r.items() if k != "elapsed_s"} for r in rows}

    assert cells(db_out) == cells(csv_out) and len(cells(db_out)) == 4
    assert {r["status"] for r in cells(db_out).values()} == {"completed", "PRM_ERR_SATURATED"}
    assert list(sweep.sweep_figures(db_out, ["e_z_rms_all"])) == ["sweep_noise"]
    exported = tmp_path / "export.csv"
    assert main(["sweep-export", str(db_out), "--out", str(exported)]) == 0
    assert cells(exported) == cells(csv_out)
    assert sweep.run_sweep(spec, exported, workers=0, log=None)["submitted"] == 0
    pa = pytest.importorskip("pyarrow.parquet", reason="Parquet export needs pyarrow")
    parquet = tmp_path / "t.parquet"
    assert main(["sweep-export", str(db_out), "--out", str(parquet)]) == 0
    table = pa.read_table(parquet)
    assert table.num_rows == 4 and table.column_names == list(sweep.COLUMNS)
    assert table.column("K").to_pylist()[0] == json.loads(cells(csv_out)[
        table.column("run_id")[0].as_py()]["K"])


def test_sqlite_resume_retry_and_foreign_files(tmp_path, capsys):
    from test_sweep import far_config

    fails = sweep.parse_spec({"sweep": {"config": str(far_config(tmp_path))},  # the task raises
                              "fixed": {"duration": 0.05}})
    out = tmp_path / "t.sqlite"
    assert sweep.run_sweep(fails, out, workers=0, log=None)["statuses"] == {"error": 1}
    assert sweep.run_sweep(fails, out, workers=0, log=None)["submitted"] == 0
    again = sweep.run_sweep(fails, out, workers=0, log=None, retry_errors=True)
    assert again["submitted"] == 1 and len(db_rows(out)) == 1  # the error row was replaced
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as db:
        db.execute("CREATE TABLE people (name TEXT)")
    spec = write(tmp_path / "s.toml", SPEC)
    for bad, needle in [(other, "not a sweep table"), (tmp_path / "x.db", "not a sweep table")]:
        if bad.suffix == ".db":
            bad.write_bytes(b"SQLite format 3\x00" + b"\xff" * 200)
        assert main(["sweep", str(spec), "--out", str(bad), "--workers", "0"]) == 2
        assert needle in capsys.readouterr().err
        assert main(["sweep-figures", str(bad), "--out", str(tmp_path / "f")]) == 2
        assert needle in capsys.readouterr().err
    assert main(["sweep-export", str(out), "--out", str(tmp_path / "t.xlsx")]) == 2
    assert "--out" in capsys.readouterr().err and not (tmp_path / "t.xlsx").exists()


def test_sqlite_keeps_one_row_per_run_by_construction(tmp_path):
    """Without the lock: two writers of the same runs leave one row each; a second row
    replaces only an error row."""
    spec = sweep.parse_spec({"sweep": {"seeds": 3}, "fixed": {"duration": 0.01}})
    rows = [sweep.run_one(t) for t in sweep.expand(spec)]
    out = tmp_path / "t.sqlite"
    with sweep.SqliteTable(out) as a, sweep.SqliteTable(out) as b:
        a.write(rows[:2])
        b.write(rows)
        a.write([dict(rows[0], status="error", reason="late duplicate")])
    assert [r for r, _ in db_rows(out)] == [r["run_id"] for r in rows]
    assert {s for _, s in db_rows(out)} == {"completed"}


def _sweep_proc(spec: Path, out: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "prm_sync", "sweep", str(spec), "--out",
                             str(out), "--workers", "0", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_three_concurrent_sqlite_writers(tmp_path):
    spec = write(tmp_path / "s.toml", "[sweep]\nseeds = 20\n[fixed]\nduration = 0.005\n"
                 "[grid]\nnoise = [0.0, 5.0]\n")
    out = tmp_path / "t.sqlite"
    procs = [_sweep_proc(spec, out) for _ in range(3)]
    results = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), results
    ids = [r for r, _ in db_rows(out)]
    assert len(ids) == len(set(ids)) == 40
    assert set(ids) == {t["run_id"] for t in sweep.expand(sweep.load_spec(spec))}
    # the summary line is the result, on stdout
    assert sum(int(out.split("sweep: wrote ")[1].split()[0]) for out, _ in results) == 40


def test_kill_9_mid_sweep_then_resume_runs_only_the_missing(tmp_path):
    spec = write(tmp_path / "s.toml", "[sweep]\nseeds = 1000\n[fixed]\nduration = 0.001\n")
    out = tmp_path / "t.sqlite"
    proc = _sweep_proc(spec, out, "--chunk", "7")
    start = time.monotonic()
    while _count(out) < 150:
        assert proc.poll() is None and time.monotonic() - start < 120, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    with sqlite3.connect(out) as db:
        assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    before = [r for r, _ in db_rows(out)]
    assert 150 <= len(before) < 1000 and len(set(before)) == len(before)
    res = subprocess.run([sys.executable, "-m", "prm_sync", "sweep", str(spec), "--out",
                          str(out), "--workers", "0"], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    missing = 1000 - len(before)
    assert f"{len(before)} already in {out}, {missing} to run" in res.stderr
    assert f"wrote {missing} rows" in res.stdout  # the result, on stdout
    after = [r for r, _ in db_rows(out)]
    assert after[:len(before)] == before  # the rows already there are untouched
    assert len(after) == len(set(after)) == 1000
    assert set(after) == {t["run_id"] for t in sweep.iter_tasks(sweep.load_spec(spec))}


def test_a_slurm_sweep_with_a_stand_in_sbatch(tmp_path, monkeypatch, capsys):
    """The whole --cluster slurm path on loopback: a stand-in `sbatch` runs the job script at
    once on this machine (as SLURM would on a node); its worker joins the scheduler of the
    sweep over TLS with the temporary certificates, and `scancel` ends it."""
    need("dask_jobqueue", "--cluster slurm/pbs")
    need("cryptography", "temporary TLS certificates")
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    jobs = tmp_path / "jobs.txt"
    # the script is copied before sbatch returns: dask-jobqueue deletes it right after
    write(bin_ / "sbatch", f"#!/bin/sh\ncp \"$1\" {tmp_path}/job.sh\n"
          f"setsid sh {tmp_path}/job.sh > {tmp_path}/job.log 2>&1 &\n"
          f"echo $! >> {jobs}\necho \"Submitted batch job $!\"\n").chmod(0o755)
    write(bin_ / "scancel", "#!/bin/sh\nkill -TERM -- -\"$1\" 2>/dev/null; exit 0\n").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_}{os.pathsep}{os.environ['PATH']}")
    spec = write(tmp_path / "s.toml", SPEC)
    out = tmp_path / "slurm.sqlite"
    def too_long(*_):  # a worker that never joins would leave the sweep waiting for it
        log = tmp_path / "job.log"
        raise TimeoutError(f"no result in 180 s; job log: "
                           f"{log.read_text()[-2000:] if log.exists() else 'none'}")

    previous = signal.signal(signal.SIGALRM, too_long)
    signal.alarm(180)
    try:
        assert main(["sweep", str(spec), "--out", str(out), "--cluster", "slurm",
                     "--interface", "lo", "--cores", "1", "--memory", "1GB",
                     "--walltime", "00:10:00", "--shared-dir", str(tmp_path)]) == 0, \
            (tmp_path / "job.log").read_text() if (tmp_path / "job.log").exists() else ""
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        for pid in jobs.read_text().split() if jobs.exists() else []:
            try:
                os.killpg(int(pid), signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
    err = capsys.readouterr().err
    assert "temporary TLS certificates for the jobs go to" in err and "[4/4]" in err
    assert len(db_rows(out)) == 4 and {s for _, s in db_rows(out)} == {"completed"}
    assert len(jobs.read_text().split()) == 1  # one job, submitted through sbatch
