"""Compiled models: the built-in one and those a user generated, found and checked.

A compiled model is a cffi extension plus the metadata (prm_meta.json) that the same
generation step wrote: sizes, parameter names, the base-parameter map and the shapes of the
batch functions. The metadata is data, read and checked into a frozen `Meta` (`read_meta`),
never code that is run. Nothing else in the runtime states a size of the model. A library
whose generation id differs from its metadata's is refused.

Where models are found (Model(config) looks for the configuration's geometry hash):

1. the built-in model (prm_sync._prm, from the package's generated/);
2. the model cache, ``$PRM_SYNC_CACHE`` or ``$XDG_CACHE_HOME/prm-sync`` or
   ``~/.cache/prm-sync``: ``models/<hash>/`` (the default output of ``prm-sync generate``)
   or ``models/<hash>.path``, a pointer that ``prm-sync generate --out DIR`` leaves to DIR.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property
from importlib import resources
from pathlib import Path
from types import MappingProxyType, ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import theta_layout, units
from .errors import LibraryError

META_FILE = "prm_meta.json"


@dataclass(frozen=True)
class Meta:
    """The metadata of one generation (``prm_meta.json``), read and checked by `read_meta`.

    The attributes have the names of the file's keys; sequences are tuples, the operation
    counts and signatures read-only mappings. See `prm_sync.codegen.generate.meta_json`.

    Examples
    --------
    >>> from prm_sync.library import builtin_meta
    >>> meta = builtin_meta()
    >>> meta.ROBOT, meta.N_X, meta.TASK_COORDINATES, meta.SIGNATURES["jacobian"]["outputs"]
    ('2RPU-2SPR', 3, ('z', 'alpha', 'beta'), (('J0', (4, 3)),))
    """

    ABOUT: str
    GENERATION_ID: str
    GEOMETRY_HASH: str
    CASADI_VERSION: str
    ROBOT: str
    N_X: int
    N_Q: int
    N_THETA: int
    N_BASE: int
    TRAJ_MAX_TERMS: int
    TASK_COORDINATES: tuple[str, ...]
    COORDINATE_UNITS: tuple[str, ...]
    COORDINATE_RANGES: tuple[tuple[float, float], ...]
    HOME: tuple[float, ...]
    LIMB_NAMES: tuple[str, ...]
    ACTUATOR_UNITS: tuple[str, ...]  # per actuator, "m" or "rad" (prm_sync.units)
    EFFORT_UNITS: tuple[str, ...]  # per actuator, "N" or "N m"
    MARGINS: tuple[tuple[str, str, str, str], ...]  # the pose's margins: limb, kind, field, why
    BODY_NAMES: tuple[str, ...]
    THETA_NAMES: tuple[str, ...]
    THETA: tuple[float, ...]
    STROKES: tuple[tuple[float, float], ...]  # per actuator, as compiled (prm_config.h)
    THETA_KINDS: tuple[str, ...]  # what each entry of theta is (prm_sync.theta_layout)
    THETA_BLOCKS: tuple[tuple[str, str, int, int], ...]  # (name, kind, start, size)
    TRANSMISSIONS: tuple[tuple[str, float], ...]  # per actuator (kind, motor rad per unit q)
    COULOMB_WIDTH: float  # the controllers' smooth Coulomb friction's velocity width
    HAS_POSE_FROM_ROTATION: bool
    HAS_DERIVATIVES: bool  # the derivative kernels (generate --derivatives); False if absent
    HAS_ALPHA_MAX: bool
    WORKSPACE_BOX: bool
    BASE_NAMES: tuple[str, ...]
    BASE_INDEPENDENT: tuple[int, ...]
    BASE_DEPENDENT: tuple[int, ...]
    BASE_ZERO: tuple[int, ...]
    BASE_P: tuple[tuple[float, ...], ...]
    OPS: Mapping[str, int]
    SIGNATURES: Mapping[str, Mapping[str, Any]]
    #: The points of prm_joint_points, [name, limb, kind, joint] each, and the links between
    #: them, [from, to, kind] (prm_sync.codegen.joint_points); empty for a generation made
    #: before that kernel
    JOINT_POINTS: tuple[tuple[str, str, str, str], ...] = ()
    JOINT_LINKS: tuple[tuple[int, int, str], ...] = ()


class _MetaReader:
    """Checks the parsed JSON key by key; every error names the file and the key."""

    def __init__(self, data: Any, where: str):
        self.where = where
        if not isinstance(data, dict):
            raise self.fail("", "expected a JSON object")
        self.data = data

    def fail(self, key: str, why: str) -> LibraryError:
        return LibraryError(f"{self.where}: key {key!r}: {why}" if key else
                            f"{self.where}: {why}")

    def get(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "missing")
        return self.data[key]

    def text(self, key: str, pattern: str | None = None) -> str:
        value = self.get(key)
        if not isinstance(value, str) or (pattern and not re.fullmatch(pattern, value)):
            raise self.fail(key, f"expected a string{f' matching {pattern}' if pattern else ''}"
                            f", got {str(value)[:80]!r}")
        return value

    def count(self, key: str, value: Any = None, *, positive: bool = True) -> int:
        value = self.get(key) if value is None else value
        if isinstance(value, bool) or not isinstance(value, int) or value < int(positive):
            raise self.fail(key, f"expected a{' positive' if positive else 'n'} integer, "
                            f"got {str(value)[:80]!r}")
        return value

    def flag(self, key: str) -> bool:
        value = self.get(key)
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {str(value)[:80]!r}")
        return value

    def items(self, key: str, n: int | None, value: Any = None) -> list[Any]:
        value = self.get(key) if value is None else value
        if not isinstance(value, list) or (n is not None and len(value) != n):
            raise self.fail(key, f"expected a list{f' of {n} entries' if n is not None else ''}")
        return value

    def strings(self, key: str, n: int | None) -> tuple[str, ...]:
        values = self.items(key, n)
        if not all(isinstance(v, str) for v in values):
            raise self.fail(key, "expected a list of strings")
        return tuple(values)

    def numbers(self, key: str, n: int | None, value: Any = None) -> tuple[float, ...]:
        values = self.items(key, n, value)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in values):
            raise self.fail(key, "expected a list of finite numbers")
        return tuple(float(v) for v in values)

    def units(self, key: str, n: int, allowed: tuple[str, ...]) -> tuple[str, ...]:
        values = self.strings(key, n)
        bad = [v for v in values if v not in allowed]
        if bad:
            raise self.fail(key, f"unknown unit {bad[0]!r} (expected one of {allowed})")
        return values

    def margins(self, key: str, limbs: tuple[str, ...]) -> tuple[tuple[str, str, str, str], ...]:
        out = []
        for v in self.items(key, None):
            if not (isinstance(v, list) and len(v) == 4 and all(isinstance(x, str) for x in v)
                    and v[0] in limbs and v[1] in ("real", "limit")):
                raise self.fail(key, "expected [limb, kind, field, reason] per margin, with a "
                                "limb of LIMB_NAMES and the kind 'real' or 'limit'")
            out.append((v[0], v[1], v[2], v[3]))
        return tuple(out)

    def joint_points(self, key: str, limbs: tuple[str, ...]
                     ) -> tuple[tuple[str, str, str, str], ...]:
        if key not in self.data:  # a generation made before the kernel
            return ()
        out = []
        for v in self.items(key, None):
            if not (isinstance(v, list) and len(v) == 4 and all(isinstance(x, str) for x in v)
                    and v[1] in (*limbs, "") and v[3] in ("R", "U", "S", "")):
                raise self.fail(key, "expected [name, limb, kind, joint] per point, with a "
                                "limb of LIMB_NAMES (or '') and the joint R, U, S or ''")
            out.append((v[0], v[1], v[2], v[3]))
        return tuple(out)

    def joint_links(self, key: str, n_points: int) -> tuple[tuple[int, int, str], ...]:
        if key not in self.data:
            return ()
        out = []
        for v in self.items(key, None):
            if not (isinstance(v, list) and len(v) == 3 and isinstance(v[2], str)
                    and all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < n_points
                            for i in v[:2])):
                raise self.fail(key, f"expected [from, to, kind] per link, with indices in "
                                f"[0, {n_points}) of JOINT_POINTS")
            out.append((v[0], v[1], v[2]))
        return tuple(out)

    def kinds(self, key: str, n: int) -> tuple[str, ...]:
        values = self.strings(key, n)
        bad = [v for v in values if v not in theta_layout.KINDS]
        if bad:
            raise self.fail(key, f"unknown kind {bad[0][:40]!r} (known: "
                            f"{', '.join(theta_layout.KINDS)})")
        try:
            theta_layout.blocks(values)
        except ValueError as exc:
            raise self.fail(key, str(exc)) from None
        return values

    def blocks(self, key: str, kinds: tuple[str, ...]) -> tuple[tuple[str, str, int, int], ...]:
        expected = theta_layout.blocks(kinds)
        out = []
        for item in self.items(key, len(expected)):
            if not (isinstance(item, list) and len(item) == 4 and isinstance(item[0], str)
                    and isinstance(item[1], str)):
                raise self.fail(key, "expected [name, kind, start, size] entries")
            out.append((item[0], item[1], self.count(key, item[2], positive=False),
                        self.count(key, item[3])))
        if [b[1:] for b in out] != [tuple(e) for e in expected]:
            raise self.fail(key, "the blocks do not match THETA_KINDS")
        return tuple(out)

    def transmissions(self, key: str, n: int) -> tuple[tuple[str, float], ...]:
        out = []
        for item in self.items(key, n):
            if not (isinstance(item, list) and len(item) == 2
                    and item[0] in theta_layout.TRANSMISSIONS):
                raise self.fail(key, "expected [transmission, ratio] entries with "
                                f"transmission one of {', '.join(theta_layout.TRANSMISSIONS)}")
            ratio = self.numbers(key, 1, [item[1]])[0]
            if not ratio > 0:
                raise self.fail(key, "a transmission ratio must be positive")
            out.append((str(item[0]), ratio))
        return tuple(out)

    def positive(self, key: str) -> float:
        value = self.numbers(key, 1, [self.get(key)])[0]
        if not value > 0:
            raise self.fail(key, "expected a positive number")
        return value

    def indices(self, key: str, n: int | None, below: int) -> tuple[int, ...]:
        values = self.items(key, n)
        if not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < below
                   for v in values):
            raise self.fail(key, f"expected a list of indices in [0, {below})")
        return tuple(values)

    def shape(self, key: str, value: Any) -> tuple[int, ...]:
        dims = self.items(key, None, value)
        return tuple(self.count(key, d) for d in dims)

    def ports(self, key: str, value: Any) -> tuple[tuple[str, tuple[int, ...]], ...]:
        out = []
        for port in self.items(key, None, value):
            if not (isinstance(port, list) and len(port) == 2 and isinstance(port[0], str)
                    and re.fullmatch(r"[A-Za-z_]\w*", port[0])):
                raise self.fail(key, "expected [name, shape] pairs")
            out.append((port[0], self.shape(key, port[1])))
        return tuple(out)

    def signatures(self, key: str) -> Mapping[str, Mapping[str, Any]]:
        value = self.get(key)
        if not isinstance(value, dict):
            raise self.fail(key, "expected an object")
        out: dict[str, Mapping[str, Any]] = {}
        for name, sig in value.items():
            k = f"{key}.{name}"
            if not isinstance(sig, dict) or set(sig) != {"rows", "shared", "outputs",
                                                          "scalar_row"}:
                raise self.fail(k, "expected an object of rows, shared, outputs, scalar_row")
            row = sig["scalar_row"]
            if row is not None and not (isinstance(row, str) and row.isidentifier()):
                raise self.fail(f"{k}.scalar_row", "expected a name or null")
            out[name] = MappingProxyType({"rows": self.ports(f"{k}.rows", sig["rows"]),
                                          "shared": self.ports(f"{k}.shared", sig["shared"]),
                                          "outputs": self.ports(f"{k}.outputs", sig["outputs"]),
                                          "scalar_row": row})
        return MappingProxyType(out)

    def ops(self, key: str) -> Mapping[str, int]:
        value = self.get(key)
        if not isinstance(value, dict):
            raise self.fail(key, "expected an object")
        return MappingProxyType({name: self.count(f"{key}.{name}", v, positive=False)
                                 for name, v in value.items()})


def meta_from_dict(data: Any, where: str = "<metadata>") -> Meta:
    """Check parsed metadata (the JSON of ``prm_meta.json``) and make the `Meta`.

    Every key must be there with its type and size (the sizes N_X, N_Q, N_THETA, N_BASE fix
    the lengths of the lists), but JOINT_POINTS and JOINT_LINKS, which a generation made
    before the joint-points kernel does not have; no other key is accepted.

    Parameters
    ----------
    data : object
        The parsed JSON.
    where : str, optional
        Its file, for messages.

    Returns
    -------
    Meta

    Raises
    ------
    LibraryError
        For a missing, unknown, wrong-typed or wrong-sized key: the message names the file
        and the key.

    Examples
    --------
    >>> import json
    >>> from prm_sync import LibraryError
    >>> from prm_sync.library import builtin_meta, meta_from_dict
    >>> data = json.loads(json.dumps(builtin_meta().__dict__, default=dict))
    >>> meta_from_dict(data).N_BASE
    18
    >>> data["N_X"] = "3"
    >>> try:
    ...     meta_from_dict(data, "m/prm_meta.json")
    ... except LibraryError as exc:
    ...     print(exc)
    m/prm_meta.json: key 'N_X': expected a positive integer, got '3'
    """
    r = _MetaReader(data, where)
    known = [f.name for f in fields(Meta)]
    unknown = sorted(set(r.data) - set(known))
    if unknown:
        raise r.fail(unknown[0], f"unknown key (known: {', '.join(known)})")
    hex16 = r"[0-9a-f]{16}"  # GEOMETRY_HASH names the extension's file: nothing else
    n_x, n_q, n_theta, n_base = (r.count(k) for k in ("N_X", "N_Q", "N_THETA", "N_BASE"))
    ranges = tuple(r.numbers("COORDINATE_RANGES", 2, v)
                   for v in r.items("COORDINATE_RANGES", n_x))
    base_p = tuple(r.numbers("BASE_P", n_theta, row) for row in r.items("BASE_P", n_base))
    strokes = tuple(r.numbers("STROKES", 2, v) for v in r.items("STROKES", n_q))
    kinds = r.kinds("THETA_KINDS", n_theta)
    limbs = r.strings("LIMB_NAMES", n_q)
    q_units = r.units("ACTUATOR_UNITS", n_q, units.UNITS)
    if r.units("EFFORT_UNITS", n_q, ("N", "N m")) != tuple(units.effort(u) for u in q_units):
        raise r.fail("EFFORT_UNITS", "expected N for each actuator in m, N m for each in rad "
                     "(ACTUATOR_UNITS)")
    points = r.joint_points("JOINT_POINTS", limbs)
    return Meta(
        JOINT_POINTS=points, JOINT_LINKS=r.joint_links("JOINT_LINKS", len(points)),
        ABOUT=r.text("ABOUT"), GENERATION_ID=r.text("GENERATION_ID", hex16),
        GEOMETRY_HASH=r.text("GEOMETRY_HASH", hex16), CASADI_VERSION=r.text("CASADI_VERSION"),
        ROBOT=r.text("ROBOT"), N_X=n_x, N_Q=n_q, N_THETA=n_theta, N_BASE=n_base,
        TRAJ_MAX_TERMS=r.count("TRAJ_MAX_TERMS"),
        TASK_COORDINATES=r.strings("TASK_COORDINATES", n_x),
        COORDINATE_UNITS=r.strings("COORDINATE_UNITS", n_x),
        COORDINATE_RANGES=tuple((lo, hi) for lo, hi in ranges),
        HOME=r.numbers("HOME", n_x), LIMB_NAMES=limbs,
        ACTUATOR_UNITS=q_units, EFFORT_UNITS=tuple(units.effort(u) for u in q_units),
        MARGINS=r.margins("MARGINS", limbs),
        BODY_NAMES=r.strings("BODY_NAMES", None), THETA_NAMES=r.strings("THETA_NAMES", n_theta),
        THETA=r.numbers("THETA", n_theta),
        STROKES=tuple((lo, hi) for lo, hi in strokes),
        THETA_KINDS=kinds, THETA_BLOCKS=r.blocks("THETA_BLOCKS", kinds),
        TRANSMISSIONS=r.transmissions("TRANSMISSIONS", n_q),
        COULOMB_WIDTH=r.positive("COULOMB_WIDTH"),
        HAS_POSE_FROM_ROTATION=r.flag("HAS_POSE_FROM_ROTATION"),
        # absent in the metadata of generations before the option: none emitted
        HAS_DERIVATIVES="HAS_DERIVATIVES" in r.data and r.flag("HAS_DERIVATIVES"),
        HAS_ALPHA_MAX=r.flag("HAS_ALPHA_MAX"), WORKSPACE_BOX=r.flag("WORKSPACE_BOX"),
        BASE_NAMES=r.strings("BASE_NAMES", n_base),
        BASE_INDEPENDENT=r.indices("BASE_INDEPENDENT", n_base, n_theta),
        BASE_DEPENDENT=r.indices("BASE_DEPENDENT", None, n_theta),
        BASE_ZERO=r.indices("BASE_ZERO", None, n_theta),
        BASE_P=base_p, OPS=r.ops("OPS"), SIGNATURES=r.signatures("SIGNATURES"))


def read_meta(path: str | Path) -> Meta:
    """Read and check a generated model's metadata file (``prm_meta.json``).

    Parameters
    ----------
    path : str or Path
        The file, or the generated model's directory.

    Returns
    -------
    Meta

    Raises
    ------
    LibraryError
        If the file cannot be read, is not JSON, or a key is missing, unknown or of the
        wrong type or size (the message names the file and the key).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from prm_sync import LibraryError
    >>> from prm_sync.library import read_meta
    >>> bad = pathlib.Path(tempfile.mkdtemp()) / "prm_meta.json"
    >>> _ = bad.write_text('{"N_X": 3')
    >>> try:
    ...     read_meta(bad)
    ... except LibraryError as exc:
    ...     print("not valid JSON" in str(exc))
    True
    """
    path = Path(path)
    if path.is_dir():
        path = path / META_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LibraryError(f"{path}: cannot read the model's metadata: {exc}") from exc
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except ValueError as exc:
        raise LibraryError(f"{path}: not valid JSON: {exc}") from exc
    return meta_from_dict(data, str(path))


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def force_units(coordinate_units: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The unit of the generalised force of each task coordinate: N for a coordinate in m,
    N m for one in rad, J/UNIT otherwise (N for a coordinate without a unit).

    Parameters
    ----------
    coordinate_units : sequence of str
        The task coordinates' units (`Meta.COORDINATE_UNITS`).

    Returns
    -------
    tuple of str, one per task coordinate

    Examples
    --------
    >>> from prm_sync.library import force_units
    >>> force_units(("m", "rad", "deg"))
    ('N', 'N m', 'J/deg')
    """
    known = {"m": "N", "rad": "N m"}
    return tuple(known.get(u, f"J/{u}" if u else "N") for u in coordinate_units)


def builtin_meta() -> Meta:
    """The metadata of the model compiled into the package (``prm_sync/generated``).

    Read without loading the compiled library (saved results of the built-in model use it).

    Returns
    -------
    Meta

    Raises
    ------
    LibraryError
        If the package's metadata is missing or corrupt.

    Examples
    --------
    >>> from prm_sync.library import builtin_meta
    >>> builtin_meta().N_THETA
    36
    """
    if "builtin" not in _META:
        source = resources.files("prm_sync.generated").joinpath(META_FILE)
        with resources.as_file(source) as path:
            _META["builtin"] = read_meta(path)
    return _META["builtin"]


_META: dict[str, Meta] = {}


@dataclass(frozen=True)
class BaseParameterMap:
    """The base parameters of a generation: beta = P theta, and Y theta = Y_b beta.

    Parameters
    ----------
    names : tuple of str
        Each base parameter as the sum it stands for, e.g. ``'Iyy_upper_1 + Iyy_lower_1'``.
    independent : tuple of int
        For each base parameter, the index in theta of the standard parameter that defines it
        (the others of its sum are regrouped into it).
    P : ndarray, shape (n_base, n_theta)
        The map beta = P theta.

    Examples
    --------
    >>> from prm_sync import Model
    >>> base = Model().base_map
    >>> base.n_base, base.P.shape
    (18, (18, 36))
    """

    names: tuple[str, ...]
    independent: tuple[int, ...]  # the standard parameter that defines each base parameter
    P: NDArray[np.float64]  # (n_base, n_theta)

    @property
    def n_base(self) -> int:
        """Number of base parameters."""
        return len(self.names)

    @classmethod
    def from_meta(cls, meta: Any) -> BaseParameterMap:
        """The map of a generated model's metadata (``prm_meta.json``).

        Parameters
        ----------
        meta : Meta
            A generated model's metadata (`read_meta`; ``BASE_NAMES``, ``BASE_INDEPENDENT``,
            ``BASE_P``).

        Returns
        -------
        BaseParameterMap

        Examples
        --------
        >>> from prm_sync.library import BaseParameterMap, builtin_meta
        >>> BaseParameterMap.from_meta(builtin_meta()).n_base
        18
        """
        return cls(tuple(meta.BASE_NAMES), tuple(meta.BASE_INDEPENDENT),
                   np.array(meta.BASE_P, dtype=float))


class Library:
    """One compiled model: `ffi`, `lib`, its metadata `meta` and the single-state fast paths.

    Parameters
    ----------
    ffi : cffi.FFI
        The extension's FFI.
    lib : object
        The extension's compiled library (the ``prm_*`` functions).
    meta : Meta
        The generated metadata of the same generation (``prm_meta.json``, `read_meta`).
    origin : str
        Where it came from ("built-in model" or a directory), for messages.

    Raises
    ------
    LibraryError
        If the library's generation id or sizes differ from its metadata's.

    Examples
    --------
    >>> from prm_sync.library import builtin
    >>> lib = builtin()
    >>> lib.n_x, lib.n_q, lib.n_theta, lib.n_base, lib.origin
    (3, 4, 36, 18, 'built-in model')
    """

    def __init__(self, ffi: Any, lib: Any, meta: Meta, origin: str):
        self.ffi, self.lib, self.meta, self.origin = ffi, lib, meta, origin
        #: the Python template's single-state fast paths, compiled on first use
        #: (`_fastpath.caller`): {(function, fixed pointers before, after): make}
        self.python_fast: dict[tuple[str, int, int], Any] = {}
        compiled = ffi.string(lib.prm_generation_id()).decode()
        if compiled != meta.GENERATION_ID:
            raise LibraryError(
                f"{origin}: the compiled library is of generation {compiled}, its metadata "
                f"({META_FILE}) of generation {meta.GENERATION_ID}: rebuild it (`make build` "
                "in the repository, `prm-sync generate` for a generated model)")
        for name in ("N_X", "N_Q", "N_THETA", "N_BASE"):
            if getattr(lib, "PRM_" + name) != getattr(meta, name):
                raise LibraryError(f"{origin}: PRM_{name} = {getattr(lib, 'PRM_' + name)} in "
                                   f"the library, {getattr(meta, name)} in {META_FILE}")

    # Sizes of the model, from the generator.
    @property
    def n_x(self) -> int:
        """Number of task coordinates."""
        return int(self.meta.N_X)

    @property
    def n_q(self) -> int:
        """Number of actuators."""
        return int(self.meta.N_Q)

    @property
    def n_theta(self) -> int:
        """Number of standard inertial parameters."""
        return int(self.meta.N_THETA)

    @property
    def n_base(self) -> int:
        """Number of base parameters."""
        return int(self.meta.N_BASE)

    @property
    def geometry_hash(self) -> str:
        """Hash of the geometry this model was generated for (`RobotConfig.geometry_hash`)."""
        return str(self.meta.GEOMETRY_HASH)

    @cached_property
    def base_map(self) -> BaseParameterMap:
        """The base parameters of this generation (beta = P theta)."""
        return BaseParameterMap.from_meta(self.meta)

    def signature(self, name: str) -> Mapping[str, Any]:
        """The shapes of a batch function's arguments, from the generated metadata.

        Parameters
        ----------
        name : str
            A batch function, e.g. "mass_matrix" (``prm_batch_mass_matrix``).

        Returns
        -------
        Mapping
            "rows" and "shared" (input names and shapes), "outputs", "scalar_row"
            (read-only).

        Raises
        ------
        KeyError
            For a name that is not a batch function.

        Examples
        --------
        >>> from prm_sync.library import builtin
        >>> builtin().signature("mass_matrix")["outputs"]
        (('M', (3, 3)),)
        """
        return self.meta.SIGNATURES[name]

    def __repr__(self) -> str:
        return (f"<prm_sync Library {self.origin}: geometry {self.geometry_hash}, "
                f"generation {self.meta.GENERATION_ID}>")


_LOADED: dict[str, Library] = {}


def builtin() -> Library:
    """The model compiled into the package (generated/ of the repository), loaded once.

    Returns
    -------
    Library

    Raises
    ------
    LibraryError
        If the compiled extension is missing or was built for another Python (run
        ``make build``, or reinstall prm-sync).

    Examples
    --------
    >>> from prm_sync.library import builtin
    >>> len(builtin().geometry_hash)
    16
    """
    if "builtin" not in _LOADED:
        try:
            from . import _prm
        except ImportError as exc:
            raise LibraryError(
                "the compiled runtime (prm_sync._prm) is missing or was built for another "
                f"Python: run `make build` in the repository, or reinstall prm-sync ({exc})"
            ) from exc
        _LOADED["builtin"] = Library(_prm.ffi, _prm.lib, builtin_meta(), "built-in model")
    return _LOADED["builtin"]


def _load_extension(name: str, path: Path) -> ModuleType:
    loader: Any = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None or spec.loader is None:  # pragma: no cover - paths are checked before
        raise LibraryError(f"{path}: cannot be loaded")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def load(path: str | Path) -> Library:
    """Load a generated model's directory (prm_meta.json and its _prm_<hash> extension).

    Parameters
    ----------
    path : str or Path
        The directory written by ``prm-sync generate --out DIR`` (or a file in it).

    Returns
    -------
    Library
        The model, loaded once per directory.

    Raises
    ------
    LibraryError
        If the directory has no ``prm_meta.json`` (or a corrupt one: the message names the
        key), no compiled library for this Python, or one that cannot be loaded or does not
        match its metadata.

    Examples
    --------
    >>> import tempfile
    >>> from prm_sync import LibraryError
    >>> from prm_sync.library import load
    >>> try:
    ...     load(tempfile.mkdtemp())
    ... except LibraryError as exc:
    ...     print("not a generated model" in str(exc))
    True
    """
    directory = Path(path)
    if directory.is_file():
        directory = directory.parent
    key = str(directory.resolve())
    if key in _LOADED:
        return _LOADED[key]
    meta_path = directory / META_FILE
    if not meta_path.is_file():
        raise LibraryError(f"{directory}: not a generated model (no {META_FILE}); create one "
                           "with `prm-sync generate --config ROBOT.toml --out DIR`")
    meta = read_meta(meta_path)
    try:
        module = f"_prm_{meta.GEOMETRY_HASH}"
        suffixes = importlib.machinery.EXTENSION_SUFFIXES
        found = [directory / (module + s) for s in suffixes if (directory / (module + s)).is_file()]
        if not found:
            raise LibraryError(f"{directory}: no compiled library {module}{suffixes[0]} for "
                               f"this Python: run `prm-sync generate` for it again")
        ext = _load_extension(module, found[0])
    except LibraryError:
        raise
    except Exception as exc:  # noqa: BLE001 - a broken file is named, not a traceback
        raise LibraryError(f"{directory}: cannot load the generated model: {exc}") from exc
    lib = Library(ext.ffi, ext.lib, meta, str(directory))
    _LOADED[key] = lib
    return lib


def cache_dir() -> Path:
    """The model cache: where ``prm-sync generate`` puts models, and where Model() looks.

    Returns
    -------
    Path
        ``$PRM_SYNC_CACHE``, else ``$XDG_CACHE_HOME/prm-sync``, else
        ``~/.cache/prm-sync``.

    Examples
    --------
    >>> import os
    >>> from unittest import mock
    >>> from prm_sync.library import cache_dir
    >>> with mock.patch.dict(os.environ, {"PRM_SYNC_CACHE": "/tmp/prm-cache"}):
    ...     print(cache_dir())
    /tmp/prm-cache
    """
    if os.environ.get("PRM_SYNC_CACHE"):
        return Path(os.environ["PRM_SYNC_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "prm-sync"


def model_dir(geometry_hash: str) -> Path:
    """The default directory of a generated model in the cache.

    Parameters
    ----------
    geometry_hash : str
        The model's geometry hash.

    Returns
    -------
    Path
        ``cache_dir() / "models" / geometry_hash``.

    Examples
    --------
    >>> from prm_sync.library import model_dir
    >>> model_dir("0123456789abcdef").parts[-2:]
    ('models', '0123456789abcdef')
    """
    return cache_dir() / "models" / geometry_hash


def register(directory: Path, geometry_hash: str) -> Path:
    """Point the cache at a model generated elsewhere (``prm-sync generate --out DIR``).

    Parameters
    ----------
    directory : Path
        The generated model's directory.
    geometry_hash : str
        Its geometry hash.

    Returns
    -------
    Path
        The pointer file written (``models/<hash>.path`` in the cache), atomically.

    Examples
    --------
    >>> import os, pathlib, tempfile
    >>> from unittest import mock
    >>> from prm_sync.library import register
    >>> with mock.patch.dict(os.environ, {"PRM_SYNC_CACHE": tempfile.mkdtemp()}):
    ...     pointer = register(pathlib.Path("/models/mine"), "0123456789abcdef")
    >>> pointer.name, pointer.read_text().strip()
    ('0123456789abcdef.path', '/models/mine')
    """
    from . import fileio

    pointer = cache_dir() / "models" / f"{geometry_hash}.path"
    pointer.parent.mkdir(parents=True, exist_ok=True)
    # atomic: a concurrent reader sees the old or the new pointer; a failure leaves no temp
    fileio.write_text(pointer, str(Path(directory).resolve()) + "\n")
    return pointer


def find(geometry_hash: str) -> Library | None:
    """The compiled model for a geometry, or None (the module docstring gives the order).

    Parameters
    ----------
    geometry_hash : str
        A geometry hash (`prm_sync.config.RobotConfig.geometry_hash`).

    Returns
    -------
    Library or None
        The built-in model if it has that geometry, else one in the cache; None if there is
        none.

    Raises
    ------
    LibraryError
        If there is none and the built-in model cannot be loaded either (saying why).

    Examples
    --------
    >>> from prm_sync import config
    >>> from prm_sync.library import find
    >>> find(config.load().geometry_hash()).origin
    'built-in model'
    >>> find("0000000000000000") is None
    True
    """
    try:
        b = builtin()
    except LibraryError:
        b = None
    if b is not None and b.geometry_hash == geometry_hash:
        return b
    candidates = [model_dir(geometry_hash)]
    pointer = cache_dir() / "models" / f"{geometry_hash}.path"
    if pointer.is_file():
        candidates.append(Path(pointer.read_text().strip()))
    for directory in candidates:
        if (directory / META_FILE).is_file():
            return load(directory)
    if b is None:  # nothing to fall back on: say why the built-in one is missing
        builtin()
    return None


def compile_model(generated: Path, dispatch: bool | None = None,
                  optimization: str = "-O2") -> Path:
    """Compile a generated model's directory in place (needs a C compiler).

    Parameters
    ----------
    generated : Path
        A directory written by ``prm-sync generate --no-build``.
    dispatch : bool, optional
        Build the kernels for x86-64-v3 too (default: `prm_sync.build_ffi.dispatch_default`).
    optimization : {"-O1", "-O2", "-O3"}, optional
        The compiler's optimisation level (`prm_sync.build_ffi.OPTIMIZATIONS`).

    Returns
    -------
    Path
        The compiled extension, ``_prm_<geometry hash>`` with this Python's suffix.

    Examples
    --------
    Generation takes about a second, compiling 10-20 s, so the compile is not run here
    (examples/tutorial_own_geometry.py does it):

    >>> import pathlib, tempfile
    >>> from prm_sync import config
    >>> from prm_sync.codegen.generate import generate
    >>> from prm_sync.library import compile_model
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> _ = generate(config.load(), out)
    >>> compile_model(out).name.startswith("_prm_")         # doctest: +SKIP
    True
    """
    from . import build_ffi

    meta = read_meta(Path(generated) / META_FILE)
    return build_ffi.compile_extension(Path(generated), f"_prm_{meta.GEOMETRY_HASH}",
                                       Path(generated), dispatch=dispatch,
                                       optimization=optimization)


__all__ = ["Library", "BaseParameterMap", "Meta", "meta_from_dict", "read_meta", "builtin_meta",
           "builtin", "load", "find", "cache_dir", "model_dir",
           "register", "compile_model"]
