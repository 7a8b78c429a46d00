"""Where a sweep runs beyond the local cluster: remote schedulers (TLS), batch systems, SSH.

- `--scheduler tls://HOST:PORT` with `--tls-ca`, `--tls-cert`, `--tls-key` (or Dask's own
  configuration, distributed.comm.tls.*): `scheduler_security`. A plain `tcp://` scheduler
  that is not on this machine gets a warning (`scheduler_warning`): Dask runs whatever tasks
  it is sent, so anyone who can reach such a scheduler can run code on its workers.
- `--cluster slurm|pbs` (dask-jobqueue, the `cluster` extra): the scheduler runs in this
  process, the workers are batch jobs. Their traffic is TLS by default, with temporary
  certificates written for the jobs into a shared directory (or the --tls-* files);
  `--dry-run` prints the job script (`job_script`) and submits nothing.
- `--cluster ssh --hosts A,B,C` (distributed.SSHCluster, asyncssh): the scheduler on the first
  host, workers on the others.

Settings come from the options or a `[cluster]` section (the spec's, or --cluster-config
FILE's); an option wins over the section: `prm_sync.sweep.cluster_settings` validates them
(its names are here too, where they were before).
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import ipaddress
import socket
import ssl
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .cluster_settings import KEYS as KEYS
from .cluster_settings import KINDS as KINDS
from .cluster_settings import OPTIONS as OPTIONS
from .cluster_settings import load_cluster_file as load_cluster_file
from .cluster_settings import parse_cluster_section as parse_cluster_section
from .cluster_settings import resolve as resolve
from .errors import SpecError

CLUSTER_INSTALL_HINT = "pip install .[cluster]"

# -- the risk of a plain tcp:// scheduler ---------------------------------------------------

def address_host(address: str) -> tuple[str, str]:
    """The scheme and host of a Dask address.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT``, ``tls://[::1]:8786``, ``HOST:PORT`` (scheme tcp), ...

    Returns
    -------
    tuple of (str, str)
        (scheme in lower case, host).

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.address_host("tls://[::1]:8786"), clusters.address_host("node7:8786")
    (('tls', '::1'), ('tcp', 'node7'))
    """
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    hostport = rest.split("/", 1)[0]
    if hostport.startswith("["):
        host = hostport[1:hostport.find("]")] if "]" in hostport else hostport[1:]
    elif hostport.count(":") > 1:  # a bare IPv6 address, no port
        host = hostport
    else:
        host = hostport.rsplit(":", 1)[0] if ":" in hostport else hostport
    return scheme.lower(), host


def is_loopback(host: str) -> bool:
    """Whether a host is this machine's loopback: localhost, 127.0.0.0/8 or ::1.

    A name other than localhost counts as remote: it is not resolved (that would be network
    traffic).

    Parameters
    ----------
    host : str
        A host name or IP address.

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.is_loopback("127.0.0.2"), clusters.is_loopback("10.0.0.5")
    (True, False)
    """
    if host.lower() in ("localhost", "localhost.localdomain"):
        return True
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return False
    mapped = getattr(ip, "ipv4_mapped", None)
    return bool(ip.is_loopback or (mapped is not None and mapped.is_loopback))


def _ip(text: str) -> str | None:
    """An IP address in its normal form (IPv4-mapped IPv6 as IPv4, no zone), or None."""
    try:
        ip = ipaddress.ip_address(text.split("%", 1)[0])
    except ValueError:
        return None
    mapped = getattr(ip, "ipv4_mapped", None)
    return str(mapped if mapped is not None else ip)


@functools.lru_cache(maxsize=1)
def own_addresses() -> frozenset[str]:
    """This machine's names and IP addresses (besides loopback's).

    Its host name and fully qualified name, the addresses they resolve to
    (``socket.gethostbyname_ex``, ``socket.getaddrinfo``: the local resolver, usually
    /etc/hosts) and those of its network interfaces (``psutil``, which Dask's distributed
    installs, when it is there). Names in lower case, addresses in their normal form; found
    once per process.

    Returns
    -------
    frozenset of str

    Examples
    --------
    >>> import socket
    >>> from prm_sync.sweep.clusters import own_addresses
    >>> socket.gethostname().lower() in own_addresses()
    True
    """
    names = {socket.gethostname().lower()}
    with contextlib.suppress(OSError):
        names.add(socket.getfqdn().lower())
    found: set[str] = set()
    for name in list(names):
        with contextlib.suppress(OSError, UnicodeError):
            _, aliases, addresses = socket.gethostbyname_ex(name)
            names.update(a.lower() for a in aliases)
            found.update(addresses)
        with contextlib.suppress(OSError, UnicodeError):
            found.update(str(info[4][0]) for info in socket.getaddrinfo(name, None))
    try:
        psutil: Any = importlib.import_module("psutil")  # (no type stubs)
    except ImportError:
        pass
    else:
        with contextlib.suppress(Exception):  # interfaces: cheap, but psutil may be partial
            for entries in psutil.net_if_addrs().values():
                found.update(e.address for e in entries
                             if e.family in (socket.AF_INET, socket.AF_INET6))
    return frozenset(names | {ip for a in found if (ip := _ip(a)) is not None})


def is_this_host(host: str) -> bool:
    """Whether a host is this machine: loopback, one of its names or one of its addresses
    (`own_addresses`); another name is not resolved (that would be network traffic).

    Parameters
    ----------
    host : str
        A host name or IP address.

    Returns
    -------
    bool

    Examples
    --------
    >>> import socket
    >>> from prm_sync.sweep.clusters import is_this_host
    >>> is_this_host("127.0.0.1"), is_this_host(socket.gethostname()), is_this_host("192.0.2.77")
    (True, True, False)
    """
    if is_loopback(host):
        return True
    own = own_addresses()
    ip = _ip(host)
    return (ip if ip is not None else host.lower()) in own


def scheduler_warning(address: str) -> str | None:
    """The warning for connecting to a scheduler that is not on this machine without TLS.

    tcp://, ws://, ucx:// or no scheme: anyone who can reach it can run code on its workers.

    Parameters
    ----------
    address : str
        The ``--scheduler`` address.

    Returns
    -------
    str or None
        The warning (it says how to use an SSH tunnel or TLS), or None.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.scheduler_warning("tcp://127.0.0.1:8786") is None
    True
    >>> clusters.scheduler_warning("tcp://10.0.0.5:8786")[:30]
    'warning: --scheduler tcp://10.'
    """
    scheme, host = address_host(address)
    if scheme in ("tls", "wss", "inproc") or is_loopback(host):
        return None
    if is_this_host(host):  # this machine, but on an address its networks reach
        where = (f"is this machine's address {host}, which other machines on its networks "
                 "can reach, and the connection is")
        fix = ("Let the scheduler listen on loopback only (--scheduler tcp://127.0.0.1:PORT), "
               "use an SSH tunnel from other machines, or TLS")
    else:
        where = "is not on this machine and the connection is"
        fix = ("Use an SSH tunnel (ssh -N -L 8786:localhost:8786 HOST, then --scheduler "
               "tcp://127.0.0.1:8786) or TLS")
    return (f"warning: --scheduler {address} {where} neither encrypted nor authenticated: "
            "anyone who can reach that address can run code on its workers (Dask executes the "
            "tasks it is sent), and tasks and results cross the network in clear. "
            f"{fix} (--scheduler tls://HOST:PORT --tls-ca CA.pem --tls-cert CERT.pem "
            "--tls-key KEY.pem)")


def hosts_warning(hosts: list[str]) -> str | None:
    """The warning for an SSH cluster on other machines without TLS, or None.

    Parameters
    ----------
    hosts : list of str
        The ``--hosts`` (``[user@]host``).

    Returns
    -------
    str or None

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.hosts_warning(["localhost", "127.0.0.1"]) is None
    True
    """
    remote = [h for h in hosts if not is_loopback(h.split("@")[-1])]
    if not remote:
        return None
    return (f"warning: --cluster ssh on {', '.join(remote)} without TLS: the scheduler and "
            "workers talk plain TCP across the network, and anyone who can reach the "
            "scheduler can run code on the workers. Give --tls-ca/--tls-cert/--tls-key "
            "(files at the same paths on every host) to encrypt and authenticate it")


# -- TLS ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class TLSFiles:
    """The CA, certificate and key given as ``--tls-ca``, ``--tls-cert``, ``--tls-key``.

    Parameters
    ----------
    ca, cert, key : Path, optional
        The PEM files (each may be None).

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.TLSFiles().given()
    False
    """

    ca: Path | None = None
    cert: Path | None = None
    key: Path | None = None

    def given(self) -> bool:
        """Whether any of the three was given.

        Returns
        -------
        bool

        Examples
        --------
        >>> from pathlib import Path
        >>> from prm_sync.sweep import clusters
        >>> clusters.TLSFiles(ca=Path("ca.pem")).given()
        True
        """
        return any(v is not None for v in (self.ca, self.cert, self.key))

    def check(self) -> None:
        """Check that all three are given, are readable files, and load as TLS files do: the
        CA and the certificate as PEM certificates, the key as the certificate's key (`ssl`),
        so that a bad file is named here, not seen as a connection that times out.

        Raises
        ------
        SpecError
            Naming the option and file that is missing, unreadable or not what it should be.

        Examples
        --------
        >>> from pathlib import Path
        >>> from prm_sync.sweep import clusters
        >>> try:
        ...     clusters.TLSFiles(ca=Path("ca.pem")).check()
        ... except clusters.SpecError as exc:
        ...     print(exc)
        --tls-ca ca.pem: no such file
        """
        for option, value in (("--tls-ca", self.ca), ("--tls-cert", self.cert),
                              ("--tls-key", self.key)):
            if value is None:
                raise SpecError(f"{option}: missing; TLS needs --tls-ca, --tls-cert and "
                                "--tls-key together")
            if not Path(value).is_file():
                raise SpecError(f"{option} {value}: no such file")
            try:
                Path(value).read_bytes()
            except OSError as exc:
                raise SpecError(f"{option} {value}: cannot read: {exc.strerror}") from None
        for option, value in (("--tls-ca", self.ca), ("--tls-cert", self.cert)):
            try:
                ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_verify_locations(cafile=str(value))
            except (ssl.SSLError, ValueError) as exc:
                raise SpecError(f"{option} {value}: not a PEM certificate "
                                f"({_ssl_reason(exc)})") from None
        try:
            ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_cert_chain(str(self.cert),
                                                                     str(self.key))
        except (ssl.SSLError, ValueError) as exc:
            raise SpecError(f"--tls-key {self.key}: not a PEM private key of the certificate "
                            f"--tls-cert {self.cert} ({_ssl_reason(exc)})") from None


def _ssl_reason(exc: Exception) -> str:
    return str(getattr(exc, "reason", None) or exc)


def scheduler_security(scheduler: str, tls: TLSFiles | None) -> Any:
    """The ``distributed.Security`` for connecting to a scheduler, or None (not TLS).

    A ``tls://`` scheduler takes the ``--tls-*`` files, or else Dask's configuration
    (distributed.comm.tls.ca-file, .client.cert, .client.key).

    Parameters
    ----------
    scheduler : str
        The ``--scheduler`` address.
    tls : TLSFiles or None
        The ``--tls-*`` files.

    Returns
    -------
    distributed.Security or None

    Raises
    ------
    SpecError
        If TLS lacks a file, or ``--tls-*`` is given for a scheduler that is not tls:// (they
        would be ignored).

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.scheduler_security("tcp://127.0.0.1:8786", None) is None
    True
    """
    tls = tls or TLSFiles()
    scheme, _ = address_host(scheduler)
    if scheme != "tls":
        if tls.given():
            raise SpecError(f"--tls-ca/--tls-cert/--tls-key: only with a tls:// scheduler, "
                            f"not --scheduler {scheduler}")
        return None
    from distributed.security import Security

    if tls.given():
        tls.check()
        return Security(tls_ca_file=str(tls.ca), tls_client_cert=str(tls.cert),
                        tls_client_key=str(tls.key), require_encryption=True)
    security = Security(require_encryption=True)
    if not (security.tls_ca_file and security.tls_client_cert):
        raise SpecError(f"--scheduler {scheduler}: TLS needs --tls-ca, --tls-cert and "
                        "--tls-key (or distributed.comm.tls.ca-file, .client.cert and "
                        ".client.key in Dask's configuration)")
    return security


def cluster_security(tls: TLSFiles | None, enabled: bool = True) -> Any:
    """The Security of a cluster whose scheduler runs here (batch or SSH).

    The ``--tls-*`` files for every role, else temporary self-signed credentials (needs
    ``cryptography``), or None when TLS is turned off.

    Parameters
    ----------
    tls : TLSFiles or None
        The ``--tls-*`` files.
    enabled : bool, optional
        False for ``--no-tls``.

    Returns
    -------
    distributed.Security or None

    Raises
    ------
    SpecError
        If temporary certificates are needed and ``cryptography`` is missing, or a file is
        missing.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.cluster_security(None, enabled=False) is None
    True
    >>> clusters.cluster_security(None).require_encryption      # temporary certificates
    True
    """
    if not enabled:
        return None
    from distributed.security import Security

    if tls is not None and tls.given():
        tls.check()
        ca, cert, key = str(tls.ca), str(tls.cert), str(tls.key)
        return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key,
                        tls_scheduler_cert=cert, tls_scheduler_key=key,
                        tls_worker_cert=cert, tls_worker_key=key, require_encryption=True)
    try:
        return Security.temporary()
    except ImportError:
        raise SpecError("--cluster: TLS with temporary certificates needs the `cryptography` "
                        f"package ({CLUSTER_INSTALL_HINT}); or give --tls-ca, --tls-cert and "
                        "--tls-key, or --no-tls") from None


# -- batch systems (dask-jobqueue) ----------------------------------------------------------

def import_jobqueue() -> Any:
    """The ``dask_jobqueue`` module.

    Returns
    -------
    module

    Raises
    ------
    SpecError
        If it is not installed, saying how to install it.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.import_jobqueue().__name__
    'dask_jobqueue'
    """
    try:
        import dask_jobqueue
    except ImportError as exc:
        raise SpecError(f"--cluster slurm/pbs needs dask-jobqueue, which is not installed "
                        f"({exc}): {CLUSTER_INSTALL_HINT}") from None
    return dask_jobqueue


def job_kwargs(plan: Mapping[str, Any]) -> dict[str, Any]:
    """The job options of dask-jobqueue from the cluster settings.

    With this project's defaults: 1 core and 2 GB per core, one single-threaded worker
    process per core, 1 h.

    Parameters
    ----------
    plan : mapping
        The cluster settings (`resolve`).

    Returns
    -------
    dict

    Raises
    ------
    SpecError
        If there are more processes than cores.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> kw = clusters.job_kwargs({"kind": "slurm", "cores": 4})
    >>> kw["cores"], kw["processes"], kw["memory"], kw["walltime"]
    (4, 4, '8GB', '01:00:00')
    """
    cores = plan.get("cores", 1)
    kwargs: dict[str, Any] = dict(
        cores=cores, processes=plan.get("processes", cores),
        memory=plan.get("memory", f"{2 * cores}GB"), walltime=plan.get("walltime", "01:00:00"),
        python=plan.get("python", sys.executable), job_name="prm-sync-sweep",
        job_extra_directives=list(plan.get("directives", [])),
        job_script_prologue=list(plan.get("prologue", [])))
    if kwargs["processes"] > cores:
        raise SpecError(f"--processes {kwargs['processes']}: more worker processes than the "
                        f"{cores} cores of a job")
    for key in ("queue", "account", "interface"):
        if key in plan:
            kwargs[key] = plan[key]
    if "log_dir" in plan:
        kwargs["log_directory"] = plan["log_dir"]
    return kwargs


def _placeholder_security(shared_dir: str) -> Any:
    from distributed.security import Security

    where = f"{shared_dir.rstrip('/')}/<temporary"
    return Security(tls_ca_file=f"{where}-ca>.pem", tls_worker_cert=f"{where}-cert>.pem",
                    tls_worker_key=f"{where}-key>.pem", require_encryption=True)


def job_script(plan: Mapping[str, Any], tls: TLSFiles | None = None,
               shared_dir: str = ".") -> str:
    """The job script that ``--cluster slurm|pbs`` submits for each job.

    Without starting a scheduler or submitting anything (the scheduler's address is a
    placeholder); ``--dry-run`` prints it.

    Parameters
    ----------
    plan : mapping
        The cluster settings (`resolve`), kind "slurm" or "pbs".
    tls : TLSFiles, optional
        The ``--tls-*`` files.
    shared_dir : str, optional
        Where temporary certificates would go.

    Returns
    -------
    str

    Raises
    ------
    SpecError
        If dask-jobqueue is missing or rejects a setting.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> script = clusters.job_script({"kind": "slurm", "queue": "short"})
    >>> script.splitlines()[0], "#SBATCH -p short" in script
    ('#!/usr/bin/env bash', True)
    """
    jq = import_jobqueue()
    job_cls = {"slurm": jq.slurm.SLURMJob, "pbs": jq.pbs.PBSJob}[plan["kind"]]
    secure = plan.get("tls", True)
    if not secure:
        security, protocol = None, "tcp://"
    elif tls is not None and tls.given():
        tls.check()
        from distributed.security import Security

        security = Security(tls_ca_file=str(tls.ca), tls_worker_cert=str(tls.cert),
                            tls_worker_key=str(tls.key), require_encryption=True)
        protocol = "tls://"
    else:
        security, protocol = _placeholder_security(plan.get("shared_dir", shared_dir)), "tls://"
    try:
        job = job_cls(f"{protocol}<this-host>:<port>", name="prm-sync-worker",
                      protocol=protocol if security is not None else None, security=security,
                      **job_kwargs(plan))
        return str(job.job_script())
    except ValueError as exc:
        raise SpecError(f"--cluster {plan['kind']}: {exc}") from None


@contextlib.contextmanager
def start_cluster(plan: Mapping[str, Any], tls: TLSFiles | None, shared_dir: str,
                  log: Any = None) -> Iterator[Any]:
    """Start the cluster of a plan (slurm, pbs or ssh), as a context manager.

    Closed on exit: jobs cancelled, remote processes stopped.

    Parameters
    ----------
    plan : mapping
        The cluster settings (`resolve`).
    tls : TLSFiles or None
        The ``--tls-*`` files.
    shared_dir : str
        Where temporary certificates go (a file system the compute nodes see).
    log : text stream, optional
        Where notes and warnings go.

    Yields
    ------
    dask_jobqueue.JobQueueCluster or distributed.SSHCluster

    Raises
    ------
    SpecError
        For a setting the cluster rejects, or a missing package.
    ValueError
        For a kind that is not a remote cluster.

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> with clusters.start_cluster({"kind": "local"}, None, "."):
    ...     pass
    Traceback (most recent call last):
    ValueError: start_cluster: not a remote cluster kind: local
    """
    import dask
    import distributed

    kind = plan["kind"]
    secure = plan.get("tls", True)
    if kind in ("slurm", "pbs"):
        jq = import_jobqueue()
        cls = {"slurm": jq.SLURMCluster, "pbs": jq.PBSCluster}[kind]
        security = cluster_security(tls, secure)
        kwargs = job_kwargs(plan)
        shared = plan.get("shared_dir", shared_dir)
        if security is not None and not (tls is not None and tls.given()) and log is not None:
            print(f"sweep: temporary TLS certificates for the jobs go to {shared} (it must be "
                  "on a file system the compute nodes see; --shared-dir to change)", file=log,
                  flush=True)
        try:
            cluster = cls(**kwargs, security=security, shared_temp_directory=shared,
                          scheduler_options={"dashboard_address": "127.0.0.1:0"},
                          silence_logs="error")
        except ValueError as exc:
            raise SpecError(f"--cluster {kind}: {exc}") from None
        with cluster:
            cluster.scale(jobs=plan.get("jobs", 1))
            yield cluster
        return
    if kind == "ssh":
        hosts = list(plan["hosts"])
        if len(hosts) < 2:
            hosts = hosts * 2  # the scheduler and the workers on the one host
        worker_options: dict[str, Any] = {"nthreads": 1, "n_workers": plan.get("processes", 1)}
        scheduler_options: dict[str, Any] = {"port": 0, "dashboard_address": "127.0.0.1:0"}
        if all(is_loopback(h.split("@")[-1]) for h in hosts):  # loopback only, as locally
            scheduler_options["host"] = worker_options["host"] = "127.0.0.1"
        security = None
        settings: dict[str, Any] = {}
        if tls is not None and tls.given():
            security = cluster_security(tls)
            settings = {"distributed.comm.require-encryption": True,
                        "distributed.comm.tls.ca-file": str(tls.ca)}
            for role in ("scheduler", "worker", "client"):
                settings[f"distributed.comm.tls.{role}.cert"] = str(tls.cert)
                settings[f"distributed.comm.tls.{role}.key"] = str(tls.key)
            scheduler_options["protocol"] = "tls"
            worker_options["protocol"] = "tls"
        elif (warning := hosts_warning(hosts)) is not None and log is not None:
            print(warning, file=log, flush=True)
        with dask.config.set(settings):  # inherited by the remote processes
            # (asyncssh reads ~/.ssh/config; --ssh-config FILE instead: ports, keys, users)
            connect = {"config": [plan["ssh_config"]]} if "ssh_config" in plan else {}
            cluster = distributed.SSHCluster(
                hosts, connect_options=connect, worker_options=worker_options,
                scheduler_options=scheduler_options, remote_python=plan.get("python"),
                security=security)
        with cluster:
            yield cluster
        return
    raise ValueError(f"start_cluster: not a remote cluster kind: {kind}")


def describe(plan: Mapping[str, Any], tls: TLSFiles | None = None,
             shared_dir: str = ".") -> str:
    """What ``--dry-run`` prints about the cluster.

    The job script of a batch cluster; the hosts and commands of an SSH cluster.

    Parameters
    ----------
    plan : mapping
        The cluster settings (`resolve`).
    tls : TLSFiles, optional
        The ``--tls-*`` files.
    shared_dir : str, optional
        Where temporary certificates would go.

    Returns
    -------
    str

    Examples
    --------
    >>> from prm_sync.sweep import clusters
    >>> clusters.describe({"kind": "ssh", "hosts": ["a", "b"]}).split(";")[0]
    'cluster: ssh'
    """
    kind = plan["kind"]
    if kind in ("slurm", "pbs"):
        secure = plan.get("tls", True)
        how = ("plain TCP (--no-tls)" if not secure else
               "TLS with the --tls-* files" if tls is not None and tls.given() else
               f"TLS with temporary certificates written into "
               f"{plan.get('shared_dir', shared_dir)}")
        return (f"cluster: {kind}, {plan.get('jobs', 1)} job(s) submitted with `"
                f"{'sbatch' if kind == 'slurm' else 'qsub'}`, scheduler in this process; "
                f"worker traffic: {how}\njob script:\n{job_script(plan, tls, shared_dir)}")
    if kind == "ssh":
        hosts = list(plan["hosts"])
        workers = hosts[1:] or hosts
        python = plan.get("python", "python3 (on each host)")
        protocol = "tls" if tls is not None and tls.given() else "tcp"
        return (f"cluster: ssh; scheduler on {hosts[0]} (started over SSH), "
                f"{plan.get('processes', 1)} single-threaded worker process(es) on each of "
                f"{', '.join(workers)}; remote python: {python}; protocol: {protocol}://; "
                f"SSH settings: {plan.get('ssh_config', '~/.ssh/config')}\n"
                f"each host runs: {python} -m distributed.cli.dask_spec ...")
    return "cluster: local (one single-threaded worker process per core, loopback only)"
