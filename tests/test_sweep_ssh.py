"""`--cluster ssh` for real: distributed.SSHCluster over SSH to 127.0.0.1, with a temporary
host key and client key, runs a sweep whose rows equal the in-process runs.

The SSH server is asyncssh's (the client library SSHCluster itself uses, a dependency of the
`cluster` extra), started by the test on a free loopback port in a thread of its own: it
authenticates the client's temporary key, checks the host key the client expects, and runs
each command it is sent with /bin/sh as this user, its output streamed back over the
channel, as sshd would. An OpenSSH sshd is not needed (not installed on this machine or on
CI), so the test needs nothing outside the Python dependencies, as root or not.
"""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import threading
import time

from test_sweep_scale import need

from prm_sync import sweep
from prm_sync.cli import main

SPEC = """[fixed]
duration = 0.05
[grid]
variant = ["smc", "high_gain"]
noise = [5.0, 20.0]
"""


class LoopbackSSH:
    """An SSH server on 127.0.0.1 (asyncssh) that runs the commands it is sent."""

    def __init__(self, asyncssh, directory) -> None:
        self.asyncssh, self.dir = asyncssh, directory
        self.commands: list[str] = []
        self.pids: list[int] = []
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)

    async def _handle(self, process) -> None:
        self.commands.append(process.command)
        local = await asyncio.create_subprocess_shell(
            process.command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, start_new_session=True)
        self.pids.append(local.pid)
        await process.redirect(stdin=local.stdin, stdout=local.stdout, stderr=local.stderr)
        finished = asyncio.ensure_future(local.wait())
        closed = asyncio.ensure_future(process.wait_closed())
        await asyncio.wait({finished, closed}, return_when=asyncio.FIRST_COMPLETED)
        if not finished.done():  # the client went away (SSHCluster closed): end the command
            with _no_such_process():
                os.killpg(local.pid, signal.SIGTERM)
            try:
                await asyncio.wait_for(asyncio.shield(finished), 10)
            except TimeoutError:
                with _no_such_process():
                    os.killpg(local.pid, signal.SIGKILL)
                await finished
        closed.cancel()
        try:
            process.exit(local.returncode if local.returncode >= 0 else 128 - local.returncode)
        except OSError:  # the channel is already gone
            pass

    def start(self) -> int:
        ssh = self.asyncssh
        host_key = ssh.generate_private_key("ssh-ed25519")
        client_key = ssh.generate_private_key("ssh-ed25519")
        key_file = self.dir / "id_ed25519"
        client_key.write_private_key(str(key_file))
        os.chmod(key_file, 0o600)
        self.thread.start()
        async def listen():
            return await ssh.create_server(
                ssh.SSHServer, "127.0.0.1", 0, server_host_keys=[host_key],
                authorized_client_keys=ssh.import_authorized_keys(
                    client_key.export_public_key().decode()),
                process_factory=self._handle, encoding=None)

        server = asyncio.run_coroutine_threadsafe(listen(), self.loop).result(30)
        self.server = server
        port = server.sockets[0].getsockname()[1]
        known = self.dir / "known_hosts"
        known.write_text(f"[127.0.0.1]:{port} "
                         f"{host_key.export_public_key().decode().strip()}\n")
        config = self.dir / "ssh_config"
        config.write_text(f"Host 127.0.0.1\n  Port {port}\n  IdentityFile {key_file}\n"
                          f"  UserKnownHostsFile {known}\n")
        return port

    def stop(self) -> None:
        async def close() -> None:
            self.server.close()
            await self.server.wait_closed()

        asyncio.run_coroutine_threadsafe(close(), self.loop).result(30)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(10)


class _no_such_process:
    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, value, tb) -> bool:
        return kind is ProcessLookupError


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped) is not alive
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_a_sweep_on_an_ssh_cluster_of_loopback_hosts(tmp_path, capsys):
    asyncssh = need("asyncssh", "--cluster ssh")
    need("distributed", "the sweep runs on Dask")
    server = LoopbackSSH(asyncssh, tmp_path)
    server.start()
    try:
        spec = tmp_path / "s.toml"
        spec.write_text(SPEC)
        out = tmp_path / "ssh.csv"
        code = main(["sweep", str(spec), "--out", str(out), "--cluster", "ssh",
                     "--hosts", "127.0.0.1,127.0.0.1", "--processes", "2",
                     "--ssh-config", str(tmp_path / "ssh_config")])
        err = capsys.readouterr().err
        assert code == 0, err
        assert "[4/4]" in err and "warning" not in err  # loopback hosts: no TLS warning
    finally:
        server.stop()
    # the scheduler and the workers were started over SSH, as dask_spec processes
    started = [c for c in server.commands if "distributed.cli.dask_spec" in c]
    assert len(started) == 2, server.commands
    scheduler, workers = started
    assert '"distributed.Scheduler"' in scheduler and '"host": "127.0.0.1"' in scheduler
    assert workers.count('"distributed.Nanny"') == 2  # --processes 2, on loopback only
    assert workers.count('"host": "127.0.0.1"') == 2
    # ... and are gone once the sweep is done (SSHCluster closed the connections)
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in server.pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(p) for p in server.pids)
    # the rows equal the in-process runs, cell for cell
    local = tmp_path / "local.csv"
    sweep.run_sweep(sweep.load_spec(spec), local, workers=0, log=None)
    rows = {r["run_id"]: r for r in sweep.read_table(out)[1]}
    ref = {r["run_id"]: r for r in sweep.read_table(local)[1]}
    assert rows.keys() == ref.keys() and len(rows) == 4
    for rid, row in rows.items():
        assert {k: v for k, v in row.items() if k != "elapsed_s"} == \
            {k: v for k, v in ref[rid].items() if k != "elapsed_s"}


def test_ssh_config_is_only_for_ssh_and_must_exist(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    base = ["sweep", str(spec), "--out", str(tmp_path / "t.csv"), "--dry-run"]
    assert main([*base, "--cluster", "ssh", "--hosts", "a,b", "--ssh-config",
                 str(tmp_path / "none")]) == 2
    assert f"--ssh-config {tmp_path / 'none'}: no such file" in capsys.readouterr().err
    assert main([*base, "--ssh-config", str(spec)]) == 2
    assert "--ssh-config: only with --cluster ssh" in capsys.readouterr().err
    assert main([*base, "--cluster", "ssh", "--hosts", "a,b", "--ssh-config", str(spec)]) == 0
    assert f"SSH settings: {spec}" in capsys.readouterr().out
