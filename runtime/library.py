"""Compiled models: the built-in one and those a user generated, found and checked.

A compiled model is a cffi extension plus the metadata module (prm_meta.py) that the same
generation step wrote: sizes, parameter names, the base-parameter map and the shapes of the
batch functions. Nothing else in the runtime states a size of the model. A library whose
generation id differs from its metadata's is refused.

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
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import LibraryError

META_FILE = "prm_meta.py"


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
        """The map of a generated model's metadata module (``prm_meta.py``).

        Parameters
        ----------
        meta : module
            A generated ``prm_meta`` module (``BASE_NAMES``, ``BASE_INDEPENDENT``,
            ``BASE_P``).

        Returns
        -------
        BaseParameterMap

        Examples
        --------
        >>> from prm_sync.generated import prm_meta
        >>> from prm_sync.library import BaseParameterMap
        >>> BaseParameterMap.from_meta(prm_meta).n_base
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
    meta : module
        The generated metadata module of the same generation (``prm_meta.py``).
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

    def __init__(self, ffi: Any, lib: Any, meta: ModuleType, origin: str):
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

    def signature(self, name: str) -> dict[str, Any]:
        """The shapes of a batch function's arguments, from the generated metadata.

        Parameters
        ----------
        name : str
            A batch function, e.g. "mass_matrix" (``prm_batch_mass_matrix``).

        Returns
        -------
        dict
            "rows" and "shared" (input names and shapes), "outputs", "scalar_row".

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
        sig: dict[str, Any] = self.meta.SIGNATURES[name]
        return sig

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
        from .generated import prm_meta

        _LOADED["builtin"] = Library(_prm.ffi, _prm.lib, prm_meta, "built-in model")
    return _LOADED["builtin"]


def _load_module(name: str, path: Path, extension: bool) -> ModuleType:
    if extension:
        loader: Any = importlib.machinery.ExtensionFileLoader(name, str(path))
        spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    else:
        spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - paths are checked before
        raise LibraryError(f"{path}: cannot be loaded")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def load(path: str | Path) -> Library:
    """Load a generated model's directory (prm_meta.py and its _prm_<hash> extension).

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
        If the directory has no ``prm_meta.py``, no compiled library for this Python, or
        one that cannot be loaded or does not match its metadata.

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
    try:
        meta = _load_module(f"prm_sync_meta_{abs(hash(key))}", meta_path, extension=False)
        module = f"_prm_{meta.GEOMETRY_HASH}"
        suffixes = importlib.machinery.EXTENSION_SUFFIXES
        found = [directory / (module + s) for s in suffixes if (directory / (module + s)).is_file()]
        if not found:
            raise LibraryError(f"{directory}: no compiled library {module}{suffixes[0]} for "
                               f"this Python: run `prm-sync generate` for it again")
        ext = _load_module(module, found[0], extension=True)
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


def compile_model(generated: Path, dispatch: bool | None = None) -> Path:
    """Compile a generated model's directory in place (needs a C compiler).

    Parameters
    ----------
    generated : Path
        A directory written by ``prm-sync generate --no-build``.
    dispatch : bool, optional
        Build the kernels for x86-64-v3 too (default: `prm_sync.build_ffi.dispatch_default`).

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

    meta = _load_module("prm_sync_meta_build", Path(generated) / META_FILE, extension=False)
    return build_ffi.compile_extension(Path(generated), f"_prm_{meta.GEOMETRY_HASH}",
                                       Path(generated), dispatch=dispatch)


__all__ = ["Library", "BaseParameterMap", "builtin", "load", "find", "cache_dir", "model_dir",
           "register", "compile_model"]
