"""What the configuration needs from the robot description it names (the key `description`).

The description itself (a mechanism of joints and bodies in TOML, docs/robots.md) is read and
checked by prm_sync.codegen.description; here only what the configuration depends on, read
from the TOML alone: the task coordinates, the number of limbs, each limb's stroke and
force limit, and cond_max.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prm_sync import theta_layout, units
from prm_sync.names import problem as names_problem

from .limits import FORCE_MAX_DEFAULT
from .reader import Reader, read_toml
from .settings import BOUNDS, ConfigError


@dataclass(frozen=True)
class DescriptionFacts:
    """What the configuration needs from the robot description it names (read from the TOML
    alone: the description itself is checked by prm_sync.codegen.description).

    Examples
    --------
    >>> from prm_sync import config
    >>> facts = config.DescriptionFacts("my_robot.toml", "0" * 16, ("z", "alpha", "beta"),
    ...                                 3, ((0.5, 0.9),) * 3, 1e8)
    >>> facts.n_theta                   # platform and two bodies per limb, 4 parameters each
    28
    """

    path: str
    digest: str  # of the file's bytes: the geometry hash of the generated model
    coordinates: tuple[str, ...]
    n_limbs: int
    strokes: tuple[tuple[float, float], ...]  # per limb, in the limbs' order
    cond_max: float  # the description's [limits] cond_max (default 1e8)
    #: Per limb (N), if the description gives a force_max anywhere; else None (the
    #: configuration's [limits] force_max, default 1e5, applies).
    force_limits: tuple[float, ...] | None = None
    #: What each entry of theta is (prm_sync.theta_layout); None: 4 per body
    theta_kinds: tuple[str, ...] | None = None
    #: The actuators' transmission ratios (motor rad per unit of q), per limb
    ratios: tuple[float, ...] | None = None
    #: Each actuated coordinate's unit ("m" or "rad", prm_sync.units.limb_unit); None: all m
    units: tuple[str, ...] | None = None

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """`units`, or "m" for every limb.

        Examples
        --------
        >>> from prm_sync import config
        >>> config.DescriptionFacts("r.toml", "0" * 16, ("z",), 2, ((0.5, 0.9),) * 2,
        ...                         1e8).actuator_units
        ('m', 'm')
        """
        return self.units if self.units is not None else ("m",) * self.n_limbs

    @property
    def kinds(self) -> tuple[str, ...]:
        """THETA_KINDS, `theta_kinds` or else four per body (the platform and two per limb)."""
        if self.theta_kinds is not None:
            return self.theta_kinds
        return tuple(k for _, k in theta_layout.PRINCIPAL) * (1 + 2 * self.n_limbs)

    @property
    def n_theta(self) -> int:
        """Number of parameters (4 or 10 per body, then the actuators' and the joints')."""
        return len(self.kinds)


#: Settings a configuration that names a description must not give: the description does.
_FROM_DESCRIPTION = ("geometry", "bodies", "limits.alpha_max", "limits.stroke",
                     "limits.cond_max")


def description_facts(r: Reader, source: str
                      ) -> tuple[str | None, DescriptionFacts | None]:
    """The robot description a configuration names (its key `description`), and the facts
    the configuration needs from it; (None, None) for the built-in 2RPU-2SPR.

    A relative path is resolved against the configuration's folder. The description must
    give the mechanism, so the configuration must not ([geometry], [bodies] and the
    workspace limits).

    Parameters
    ----------
    r : Reader
        Over the configuration's data.
    source : str
        The configuration file, for messages and to resolve a relative path.

    Returns
    -------
    path : str or None
        The description file.
    facts : DescriptionFacts or None
        What the configuration needs from it.

    Raises
    ------
    ConfigError
        If the path is not a file, the configuration gives what the description gives, or
        the description lacks what the configuration needs (a stroke for every limb), or
        both give force limits.

    Examples
    --------
    >>> from prm_sync.config.reader import Reader
    >>> from prm_sync.config.description import description_facts
    >>> description_facts(Reader({"geometry": {}}, "robot.toml"), "robot.toml")
    (None, None)
    """
    if not r.has("description"):
        return None, None
    raw = r.raw("description")
    if not isinstance(raw, str) or not raw:
        raise r.fail("description", raw, "expected the path of a robot description file")
    if any(ord(c) < 0x20 or ord(c) == 0x7F for c in raw):  # NUL, newline: not a file name
        raise r.fail("description", raw, "a path without control characters (NUL, newline)")
    path = Path(raw)
    if not path.is_absolute() and Path(source).is_file():
        path = Path(source).resolve().parent / path
    try:
        found = path.is_file()
    except OSError as exc:  # e.g. a name too long for the file system
        raise r.fail("description", raw[:200], f"not a usable path ({exc.strerror})") from None
    if not found:
        raise r.fail("description", raw[:200], f"no such file ({str(path)[:200]})")
    for key in _FROM_DESCRIPTION:
        if key in r.data if "." not in key else (
                isinstance(r.data.get("limits"), dict) and key.split(".")[1] in r.data["limits"]):
            raise ConfigError(f"{source}: [{key}] is given by the description {raw} (the "
                              "mechanism, its bodies, its workspace, its strokes and cond_max): "
                              "remove it")
    data = read_toml(path, "robot description")
    where = f"{source}: description {path}"
    coords = data.get("coordinates")
    if not isinstance(coords, list) or not coords or not all(
            isinstance(c, dict) and isinstance(c.get("name"), str) for c in coords):
        raise ConfigError(f"{where}: expected [[coordinates]] tables with names")
    for k, c in enumerate(coords):
        why = names_problem("coordinate", c["name"])
        if why is not None:  # before the names reach a message, a trajectory, C comments
            raise ConfigError(f"{where}: [coordinates[{k}].name] = {c['name'][:80]!r}: {why}")
    limbs = data.get("limbs")
    if not isinstance(limbs, list) or not limbs or not all(isinstance(x, dict) for x in limbs):
        raise ConfigError(f"{where}: expected [[limbs]] tables")
    raw_defaults, raw_top = data.get("limb_defaults", {}), data.get("limits")
    defaults: dict[str, Any] = raw_defaults if isinstance(raw_defaults, dict) else {}
    top: dict[str, Any] = raw_top if isinstance(raw_top, dict) else {}
    strokes: list[tuple[float, float]] = []
    units_: list[str] = []
    forces: list[float] = []
    given: list[bool] = []
    for k, limb in enumerate(limbs):
        name = limb.get("name", k + 1)
        unit = units.limb_unit(limb.get("type", defaults.get("type")))
        units_.append(unit)
        st = limb.get("stroke", defaults.get("stroke", top.get("stroke")))
        bound = BOUNDS["stroke" if unit == "m" else "stroke_angle"]
        why = bound.problem(st) if st is not None else "missing"
        if why is not None or not isinstance(st, list) or not st[0] < st[1]:
            what = "a limb length range, m" if unit == "m" else "a crank angle range, rad"
            raise ConfigError(f"{where}: limb {name!r}: stroke = {st!r} ({what}): "
                              f"{why or 'expected [min, max] with min < max'}")
        strokes.append((float(st[0]), float(st[1])))
        fm = limb.get("force_max", defaults.get("force_max", top.get("force_max")))
        given.append(fm is not None)
        why = BOUNDS["force_max"].problem(fm) if fm is not None else None
        if why is not None:
            raise ConfigError(f"{where}: limb {name!r}: force_max = {fm!r}: {why}")
        forces.append(float(fm) if fm is not None else FORCE_MAX_DEFAULT)
    # Given anywhere in the description: its limbs' limits (1e5 where a limb has none), and
    # the configuration must not give them too; else the configuration's.
    force_limits = tuple(forces) if any(given) else None
    if force_limits is not None and isinstance(r.data.get("limits"), dict) and \
            "force_max" in r.data["limits"]:
        raise ConfigError(f"{source}: [limits.force_max] is given by the description "
                          f"{raw} (its limbs' force limits): remove it")
    cond_max = (data.get("limits") or {}).get("cond_max", 1e8) if isinstance(
        data.get("limits"), dict) else 1e8
    why = BOUNDS["cond_max"].problem(cond_max)
    if why is not None:
        raise ConfigError(f"{where}: [limits] cond_max = {cond_max!r}: {why}")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    try:
        kinds, ratios = theta_layout.description_layout(data)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return str(path), DescriptionFacts(str(path), digest, tuple(c["name"] for c in coords),
                                       len(limbs), tuple(strokes), float(cond_max),
                                       force_limits, kinds, ratios, tuple(units_))
