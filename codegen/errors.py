"""The exceptions of the code generator (`prm_sync.codegen`), all defined here.

- `DescriptionError` (a `prm_sync.config.ConfigError`): a robot description is invalid; it
  names the file, the limb, the field and the reason; `DescriptionFileError` when the file
  itself cannot be read;
- `ExpressionError` (a `ValueError`): a pose expression is not of the expression language;
- `CodegenError` (a `RuntimeError`): a Function uses something the emitter cannot write;
- `ExcitationError` (a `prm_sync.config.ConfigError`): an excitation design cannot keep the
  robot's bounds, or an option of it is bad.

The modules that raise them re-export them (``prm_sync.codegen.description.DescriptionError``
and so on). The configuration's exceptions are in `prm_sync.config.errors`, the runtime's in
`prm_sync.errors`.
"""

from __future__ import annotations

from typing import Any

from prm_sync.config import ConfigError

__all__ = ["CodegenError", "DescriptionError", "DescriptionFileError", "ExcitationError",
           "ExpressionError"]


class DescriptionError(ConfigError):
    """A description is invalid. `limb`, `field` and `reason` say where and why.

    Parameters
    ----------
    source : str
        The description's file.
    field : str
        The field (key) at fault.
    reason : str
        Why.
    limb : str, optional
        The limb, if the field is one of a limb.
    value : object, optional
        The value at fault, shown when `has_value`.
    has_value : bool, optional
        Whether `value` was given.

    Examples
    --------
    >>> from prm_sync.codegen.description import DescriptionError
    >>> str(DescriptionError("r.toml", "stroke", "expected [min, max]", limb="2"))
    "r.toml: limb '2': field 'stroke': expected [min, max]"
    """

    def __init__(self, source: str, field: str, reason: str, *, limb: str | None = None,
                 value: Any = None, has_value: bool = False):
        self.source, self.limb, self.field, self.reason = source, limb, field, reason
        where = f"limb {limb!r}: " if limb is not None else ""
        shown = f" = {value!r}" if has_value else ""
        super().__init__(f"{source}: {where}field {field!r}{shown}: {reason}")


class DescriptionFileError(DescriptionError):
    """The description file itself cannot be read or is not TOML (no limb, no field).

    Parameters
    ----------
    message : str
        ``FILE: reason``.

    Examples
    --------
    >>> from prm_sync.codegen.errors import DescriptionFileError
    >>> DescriptionFileError("r.toml: not TOML").source
    'r.toml'
    """

    def __init__(self, message: str):
        self.source, self.limb, self.field, self.reason = str(message).split(":", 1)[0], \
            None, "", str(message)
        ConfigError.__init__(self, message)


class ExpressionError(ValueError):
    """The text is not an expression of the language; the message names the reason.

    Examples
    --------
    >>> from prm_sync.codegen.expressions import ExpressionError, names_in
    >>> try:
    ...     names_in("z ==")
    ... except ExpressionError as exc:
    ...     print(str(exc)[:17])
    not an expression
    """


class CodegenError(RuntimeError):
    """The Function uses something the emitter cannot translate.

    Examples
    --------
    >>> from prm_sync.codegen.emit_c import CodegenError, c_literal
    >>> try:
    ...     c_literal(float("inf"))
    ... except CodegenError as exc:
    ...     print(exc)
    non-finite constant inf in the expression graph
    """


class ExcitationError(ConfigError):
    """An excitation design that cannot satisfy the robot's bounds (e.g. an offset outside
    the stroke), or bad design options; the message names the bound or option.

    Examples
    --------
    >>> from prm_sync.codegen.excitation import ExcitationError
    >>> issubclass(ExcitationError, ValueError)
    True
    """
