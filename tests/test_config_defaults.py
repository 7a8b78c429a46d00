"""Every optional configuration key, as the reader itself lists them, has its documented
default (issue 31).

The reader asks `Reader.has` for each optional key; the test records those questions while
loading the shipped configurations, so a new optional key is covered without editing this file.
robotconfig/robot.toml writes each optional key at its documented default (its comments, the
README and docs/model.md section 8); deleting the key must give the same configuration, and a
value other than the default must give another (the key is read). Keys the paper's robot does
not have (actuator models) are checked on the geared 3-RPS, against docs/robots.md section 1.1.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from prm_sync import config
from prm_sync.config.reader import Reader

ROOT = Path(__file__).resolve().parent.parent
ROBOT = ROOT / "robotconfig" / "robot.toml"
GEARED = ROOT / "examples" / "robots" / "3rps_geared_config.toml"
#: A value other than the default, per optional key (a choice's other option, or a number)
OTHER = {
    "limits.force_max": 2.0e5, "controller.parameters": "base", "controller.sigma": 0.01,
    "controller.smc_norm": "componentwise", "simulation.disturbance_space": "joint",
    "simulation.disturbance_hold": 1.0e-3, "simulation.sensor_noise_X": [1e-5, 1e-5, 1e-5],
    "simulation.sensor_noise_Xdot": [1e-4, 1e-4, 1e-4],
    "controller.actuator_parameters": "fixed", "controller.distribution": "limits",
    "limits.singularity_min": 0.05,
}
#: Optional keys that are not settings with a written default: whether the file names a
#: description, and the actuator and damping gains, whose defaults are derived from Gamma and
#: the transmissions (docs/robots.md section 1.1; tests/test_theta_layout.py
#: test_gamma_follows_the_blocks checks them against that rule)
NOT_DEFAULTS = {"description", "controller.Gamma_actuator", "controller.Gamma_damping",
                # distribution = "limits" only (refused with the default pseudo-inverse);
                # their defaults, 0 and -force_max: tests/test_distribute.py
                "controller.preload", "controller.force_min"}


def _asked(path: Path, monkeypatch) -> set[str]:
    asked: set[str] = set()
    has = Reader.has

    def recording(self, key):
        asked.add(key)
        return has(self, key)
    monkeypatch.setattr(Reader, "has", recording)
    config.load(path)
    monkeypatch.undo()
    return asked


def _set(data: dict, key: str, value) -> None:
    *parents, last = key.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
    node[last] = value


def _delete(data: dict, key: str) -> None:
    *parents, last = key.split(".")
    node = data
    for p in parents:
        node = node[p]
    del node[last]


def _has(data: dict, key: str) -> bool:
    node = data
    for p in key.split("."):
        if not isinstance(node, dict) or p not in node:
            return False
        node = node[p]
    return True


def _equal(a, b) -> bool:
    """Configurations equal field by field (arrays by value)."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and all(
            _equal(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, (list, tuple, np.ndarray)) and isinstance(b, (list, tuple, np.ndarray)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


@pytest.fixture(scope="module")
def optional_keys():
    mp = pytest.MonkeyPatch()
    return {p: _asked(p, mp) for p in (ROBOT, GEARED)}


def test_the_reader_has_optional_keys_and_each_has_another_value_here(optional_keys):
    every = set().union(*optional_keys.values()) - NOT_DEFAULTS
    assert len(every) >= 9, every
    assert every <= set(OTHER), sorted(every - set(OTHER))


def _cases():
    """Each optional key, in the first shipped configuration that writes it (robot.toml,
    then the geared 3-RPS's; a key that neither writes is a case that fails)."""
    import tomllib

    mp = pytest.MonkeyPatch()
    files = (ROBOT, GEARED)
    keys = sorted(set().union(*(_asked(p, mp) for p in files)) - NOT_DEFAULTS)
    for key in keys:
        path = next((p for p in files if _has(tomllib.loads(p.read_text()), key)), ROBOT)
        yield pytest.param(path, key, id=f"{path.stem}-{key}")


@pytest.mark.parametrize("path, key", list(_cases()))
def test_deleting_an_optional_key_gives_its_documented_default(path, key):
    import tomllib

    data = tomllib.loads(path.read_text())
    assert _has(data, key), f"{path.name} must write {key} at its documented default"
    given = _read(data, path)
    deleted = copy.deepcopy(data)
    _delete(deleted, key)
    assert _equal(_read(deleted, path), given), key
    other = copy.deepcopy(data)
    _set(other, key, OTHER[key])
    assert not _equal(_read(other, path), given), f"{key} is not read"


def _read(data: dict, path: Path):
    """The configuration of data, read as if it were the file at path (a description it
    names is found beside it)."""
    if "description" in data:
        data = dict(data, description=str((path.parent / data["description"]).resolve()))
    return config.from_dict(data, str(path))
