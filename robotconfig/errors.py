"""The exceptions of the configuration layer (`prm_sync.config`), all defined here.

- `SettingError` (a `ValueError`): a value outside its setting's domain (`BOUNDS`);
- `ConfigError` (a `SettingError`): a configuration file's value, named by file and key.

The code generator's exceptions are in `prm_sync.codegen.errors` (its `DescriptionError` is a
`ConfigError`), the runtime's in `prm_sync.errors`.
"""

from __future__ import annotations

__all__ = ["ConfigError", "SettingError"]


class SettingError(ValueError):
    """A value outside its setting's domain: the message names the setting and the value.

    Examples
    --------
    >>> from prm_sync.config.settings import SettingError, check
    >>> try:
    ...     check("noise", -1.0)
    ... except SettingError as exc:
    ...     print(exc)
    noise: must not be negative, got -1.0
    """


class ConfigError(SettingError):
    """A configuration value is missing or invalid; the message names file, key and value.

    Examples
    --------
    >>> from prm_sync import config
    >>> data = config.load_dict()
    >>> data["geometry"]["r_a"] = -1.0
    >>> try:
    ...     config.from_dict(data, "my_robot.toml")
    ... except config.ConfigError as exc:
    ...     print(exc)
    my_robot.toml: [geometry.r_a] = -1.0: must be positive
    """
