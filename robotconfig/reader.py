"""Reading TOML: the file (`read_toml`) and its keys (`Reader`).

Every error names the file, the key and the value; a key that is missing is reported with the
closest key the file has, and a key that nothing read (a misspelt or unknown setting) is
refused, not ignored (`Reader.reject_unknown`).
"""

from __future__ import annotations

import dataclasses
import difflib
import os
import tomllib
from pathlib import Path
from typing import Any

from .settings import BOUNDS, Bound, ConfigError, shown


def read_toml(path: str | Path, what: str,
              error: type[ValueError] = ConfigError) -> dict[str, Any]:
    """Parse a TOML file, with errors that name the file and what it should be.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it is, for messages ("the configuration", "the sweep spec", ...).
    error : type of Exception, optional
        The exception to raise.

    Returns
    -------
    dict
        The parsed data.

    Raises
    ------
    ConfigError (or `error`)
        If the file cannot be read or is not valid TOML.

    Examples
    --------
    >>> from prm_sync import config
    >>> config.read_toml(config.DEFAULT_CONFIG, "the configuration")["geometry"]["r_a"]
    0.2
    """
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"{what}: expected the path of a TOML file, got {shown(path)}")
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{path}: cannot read {what}: not UTF-8 text (byte {exc.start}: "
                    f"{exc.object[exc.start:exc.start + 1]!r})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from exc


class Reader:
    """Reads typed values out of the parsed TOML, with errors naming file, key and value.

    It remembers every key it looked up, so that `reject_unknown` can refuse the others.

    Parameters
    ----------
    data : dict
        The parsed TOML.
    source : str
        Its name (the file), for messages.

    Examples
    --------
    >>> from prm_sync.config.reader import Reader
    >>> r = Reader({"limits": {"stroke": [0.5, 1.1], "strokes": 2}}, "my_robot.toml")
    >>> r.setting("stroke")
    (0.5, 1.1)
    >>> try:
    ...     r.reject_unknown()
    ... except ValueError as exc:
    ...     print(exc)
    my_robot.toml: [limits] unknown key 'strokes'; did you mean 'stroke'? (known: stroke)
    """

    def __init__(self, data: dict[str, Any], source: str):
        self.data = data
        self.source = source
        self.read: set[str] = set()  # every key looked up, for reject_unknown()

    def fail(self, key: str, value: Any, why: str) -> ConfigError:
        """The error for a bad value (to raise).

        Parameters
        ----------
        key : str
            The dotted key, e.g. "limits.stroke".
        value : object
            The value found there.
        why : str
            What is wrong with it.

        Returns
        -------
        ConfigError
            Its message names the source, the key and the value.

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> print(Reader({}, "my_robot.toml").fail("geometry.r_a", -1.0, "must be positive"))
        my_robot.toml: [geometry.r_a] = -1.0: must be positive
        """
        return ConfigError(f"{self.source}: [{key}] = {shown(value)}: {why}")

    def raw(self, key: str) -> Any:
        """The value at a dotted key, unchecked.

        Parameters
        ----------
        key : str
            E.g. "controller.Gamma".

        Returns
        -------
        object
            The parsed TOML value.

        Raises
        ------
        ConfigError
            If the key is missing (naming a close key of the file, if there is one).

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> r = Reader({"controller": {"rho": 3.0}}, "my_robot.toml")
        >>> r.raw("controller.rho")
        3.0
        >>> try:
        ...     r.raw("controller.rh")
        ... except ValueError as exc:
        ...     print(exc)
        my_robot.toml: missing key [controller.rh] (the file has 'rho': misspelt?)
        """
        node: Any = self.data
        parts = key.split(".")
        for i, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                close = difflib.get_close_matches(part, list(node), n=1, cutoff=0.6) \
                    if isinstance(node, dict) else []
                hint = f" (the file has {close[0]!r}: misspelt?)" if close else ""
                raise ConfigError(f"{self.source}: missing key [{key}]{hint}")
            self.read.add(".".join(parts[: i + 1]))
            node = node[part]
        return node

    def has(self, key: str) -> bool:
        """Whether an optional key is given (either way it is a known key).

        Parameters
        ----------
        key : str
            A dotted key.

        Returns
        -------
        bool

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> Reader({"controller": {"rho": 3.0}}, "my_robot.toml").has("controller.sigma")
        False
        """
        self.read.add(key)
        try:
            self.raw(key)
        except ConfigError:
            return False
        return True

    def reject_unknown(self, node: Any = None, prefix: str = "") -> None:
        """ConfigError for the first key that was never read.

        A misspelt or unknown setting must not be ignored silently. The message names the
        section, the key and the closest known key. The tables under [trajectory] are the
        trajectory's own (lists of terms) and are not walked into.

        Parameters
        ----------
        node : dict, optional
            The table to check (default: all the data).
        prefix : str, optional
            The dotted key of `node` with a trailing dot ("" for the top level).

        Raises
        ------
        ConfigError
            For a key that no lookup asked for.

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> r = Reader({"controller": {"rho": 3.0}}, "my_robot.toml")
        >>> r.raw("controller.rho")
        3.0
        >>> r.reject_unknown()              # every key was read: no error
        """
        node = self.data if node is None else node
        for key, value in node.items():
            path = f"{prefix}{key}"
            if path not in self.read:
                section = prefix.rstrip(".") or "the top level"
                known = sorted(k[len(prefix):] for k in self.read
                               if k.startswith(prefix) and "." not in k[len(prefix):])
                close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ConfigError(f"{self.source}: [{section}] unknown key {key!r}{hint} "
                                  f"(known: {', '.join(known)})")
            if isinstance(value, dict) and not path.startswith("trajectory."):
                self.reject_unknown(value, path + ".")

    def setting(self, name: str, key: str | None = None, **changes: Any) -> Any:
        """The value of a bounded setting, checked and converted.

        Parameters
        ----------
        name : str
            Its entry in `prm_sync.config.settings.BOUNDS`.
        key : str, optional
            Where to read it (default: the entry's configuration key).
        **changes
            Fields of the entry to change for this lookup (e.g. ``sizes=(4, 36)``).

        Returns
        -------
        float, int or tuple of float

        Raises
        ------
        ConfigError
            If the key is missing or the value is outside the setting's domain.

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> r = Reader({"bodies": {"platform": {"mass": 12}}}, "my_robot.toml")
        >>> r.setting("mass", "bodies.platform.mass")
        12.0
        """
        bound = BOUNDS[name] if not changes else dataclasses.replace(BOUNDS[name], **changes)
        return self.bounded(bound, key or bound.key)

    def bounded(self, bound: Bound, key: str) -> Any:
        """The value at key, checked against a bound and converted.

        Parameters
        ----------
        bound : Bound
            The domain.
        key : str
            A dotted key.

        Returns
        -------
        float, int or tuple of float

        Raises
        ------
        ConfigError
            If the key is missing or the value is outside the domain (a vector must be a
            TOML list).

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> from prm_sync.config.settings import Bound
        >>> Reader({"a": {"b": 2}}, "f.toml").bounded(Bound("a.b", "integer", lower=1.0), "a.b")
        2
        """
        value = self.raw(key)
        why = bound.problem(value)
        if why is not None or (bound.kind == "vector" and not isinstance(value, list)):
            raise self.fail(key, value,
                            why or f"expected a list of {bound.sizes_text()} numbers")
        return bound.convert(value)

    def vector(self, key: str, n: int, *, nonnegative: bool = False) -> tuple[float, ...]:
        """An unnamed vector setting (the trajectory's): n finite numbers.

        Parameters
        ----------
        key : str
            A dotted key.
        n : int
            The length it must have.
        nonnegative : bool, optional
            Refuse negative elements.

        Returns
        -------
        tuple of float

        Raises
        ------
        ConfigError
            If the key is missing or the value is not such a list.

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> Reader({"trajectory": {"omega": [1, 2, 3]}}, "f.toml").vector("trajectory.omega", 3)
        (1.0, 2.0, 3.0)
        """
        extra: dict[str, Any] = {"lower": 0.0} if nonnegative else {}
        value: tuple[float, ...] = self.bounded(Bound(key, "vector", sizes=(n,), **extra), key)
        return value

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        """A value that must be one of some words.

        Parameters
        ----------
        key : str
            A dotted key.
        options : tuple of str
            The accepted values.

        Returns
        -------
        str

        Raises
        ------
        ConfigError
            If the key is missing or the value is not one of `options`.

        Examples
        --------
        >>> from prm_sync.config.reader import Reader
        >>> r = Reader({"controller": {"variant": "smc"}}, "f.toml")
        >>> r.choice("controller.variant", ("smc", "high_gain"))
        'smc'
        """
        value = self.raw(key)
        if value not in options:
            raise self.fail(key, value, f"expected one of {', '.join(options)}")
        return str(value)
