"""The ``[cluster]`` section (of a spec, or of ``--cluster-config FILE``) and the cluster
options: their keys, the validation of their values, and the plan they resolve to (an option
wins over the section). `prm_sync.sweep.clusters` starts the cluster of a plan.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from prm_sync import config

from .errors import SpecError

KINDS = ("local", "slurm", "pbs", "ssh")
#: [cluster] keys and their kinds: str, int (>= 1), list (of str), bool.
KEYS: dict[str, str] = {
    "kind": "str", "queue": "str", "account": "str", "walltime": "str", "memory": "str",
    "cores": "int", "processes": "int", "jobs": "int", "directives": "list",
    "prologue": "list", "python": "str", "interface": "str", "shared_dir": "str",
    "log_dir": "str", "hosts": "list", "tls": "bool", "ssh_config": "str",
}
#: The command-line option of each key (the error messages name it).
OPTIONS = {"kind": "--cluster", "queue": "--queue", "account": "--account",
           "walltime": "--walltime", "memory": "--memory", "cores": "--cores",
           "processes": "--processes", "jobs": "--jobs", "directives": "--job-directive",
           "prologue": "--job-prologue", "python": "--remote-python",
           "interface": "--interface", "shared_dir": "--shared-dir", "log_dir": "--log-dir",
           "hosts": "--hosts", "tls": "--no-tls", "ssh_config": "--ssh-config"}
_WALLTIME = re.compile(r"^(\d+-)?\d+(:\d{1,2}){0,2}$")
_MEMORY = re.compile(r"^\d+(\.\d+)?\s*([kKmMgGtT]i?[bB]?|[bB])?$")


def _check(key: str, value: Any, where: str) -> Any:
    kind = KEYS[key]
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise SpecError(f"{where}: expected a positive integer")
    elif kind == "bool":
        if not isinstance(value, bool):
            raise SpecError(f"{where}: expected true or false")
    elif kind == "list":
        if isinstance(value, str):
            value = [v.strip() for v in value.split(",") if v.strip()] if key == "hosts" \
                else [value]
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise SpecError(f"{where}: expected a list of strings")
        if key == "hosts" and not value:
            raise SpecError(f"{where}: expected at least one host")
    elif not isinstance(value, str) or not value:
        raise SpecError(f"{where}: expected a non-empty string")
    if key == "kind" and value not in KINDS:
        raise SpecError(f"{where}: expected one of {', '.join(KINDS)}")
    if key == "walltime" and not _WALLTIME.match(value):
        raise SpecError(f"{where}: expected HH:MM:SS (or D-HH:MM:SS, or minutes)")
    if key == "memory" and not _MEMORY.match(value):
        raise SpecError(f"{where}: expected an amount such as 4GB or 4GiB (per job)")
    return value


def parse_cluster_section(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The validated ``[cluster]`` section of a spec or cluster file.

    Parameters
    ----------
    data : mapping
        The section as parsed (keys of `KEYS`).
    source : str
        The file's name, for messages.

    Returns
    -------
    dict

    Raises
    ------
    SpecError
        For an unknown key or a bad value (the message names the key and value).

    Examples
    --------
    >>> from prm_sync.sweep import cluster_settings
    >>> cluster_settings.parse_cluster_section({"kind": "slurm", "jobs": 4}, "spec.toml")
    {'kind': 'slurm', 'jobs': 4}
    """
    out = {}
    for key, value in data.items():
        if key not in KEYS:
            raise SpecError(f"{source}: [cluster] {key} = {value!r}: unknown key; expected "
                            f"{', '.join(KEYS)}")
        out[key] = _check(key, value, f"{source}: [cluster] {key} = {value!r}")
    return out


def load_cluster_file(path: str | Path) -> dict[str, Any]:
    """The ``[cluster]`` section of a TOML file (``--cluster-config FILE``).

    Parameters
    ----------
    path : str or Path
        The file; it may hold only a ``[cluster]`` section.

    Returns
    -------
    dict
        As `parse_cluster_section`.

    Raises
    ------
    SpecError
        For an unreadable file, another section, or a bad key or value.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync.sweep import cluster_settings
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "cluster.toml"
    >>> lines = ["[cluster]", 'kind = "pbs"', 'queue = "short"']
    >>> _ = path.write_text("\\n".join(lines))
    >>> cluster_settings.load_cluster_file(path)
    {'kind': 'pbs', 'queue': 'short'}
    """
    data = config.read_toml(Path(path), "the cluster configuration", SpecError)
    extra = set(data) - {"cluster"}
    if extra:
        raise SpecError(f"{path}: unknown section(s) {sorted(extra)}: expected [cluster]")
    return parse_cluster_section(data.get("cluster", {}), str(path))


def resolve(section: Mapping[str, Any], options: Mapping[str, Any]) -> dict[str, Any]:
    """The cluster settings: the section's, overridden by the options that were given.

    Parameters
    ----------
    section : mapping
        The ``[cluster]`` section (`parse_cluster_section`).
    options : mapping
        Key -> option value (None or [] when the option was not given).

    Returns
    -------
    dict
        The plan, with ``kind`` (default "local").

    Raises
    ------
    SpecError
        For a bad value, or options that do not fit the kind (a batch option for an SSH
        cluster, ``--hosts`` without ``--cluster ssh``, ...).

    Examples
    --------
    >>> from prm_sync.sweep import cluster_settings
    >>> cluster_settings.resolve({"kind": "slurm", "jobs": 2}, {"jobs": 8, "queue": None})
    {'kind': 'slurm', 'jobs': 8}
    """
    out = dict(section)
    for key, value in options.items():
        if value is None or (isinstance(value, list) and not value):
            continue
        shown = ",".join(value) if isinstance(value, list) else value
        out[key] = _check(key, value, f"{OPTIONS[key]} {shown}")
    out.setdefault("kind", "local")
    kind = out["kind"]
    batch_only = [k for k in ("queue", "account", "walltime", "memory", "cores", "jobs",
                              "directives", "prologue", "interface", "shared_dir", "log_dir")
                  if k in out]
    if kind in ("local", "ssh") and batch_only:
        raise SpecError(f"{OPTIONS[batch_only[0]]}: only with --cluster slurm or pbs "
                        f"(the cluster is {kind})")
    if kind == "ssh" and "hosts" not in out:
        raise SpecError("--cluster ssh: needs --hosts HOST1,HOST2,... (the first runs the "
                        "scheduler, the others the workers)")
    for key in ("hosts", "ssh_config"):
        if kind != "ssh" and key in out:
            raise SpecError(f"{OPTIONS[key]}: only with --cluster ssh (the cluster is {kind})")
    if "ssh_config" in out and not Path(out["ssh_config"]).is_file():
        raise SpecError(f"--ssh-config {out['ssh_config']}: no such file")
    if kind == "local" and ("python" in out or "processes" in out):
        raise SpecError(f"{OPTIONS['python' if 'python' in out else 'processes']}: only with "
                        "--cluster slurm, pbs or ssh (use --workers for the local cluster)")
    return out
