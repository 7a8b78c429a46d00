"""Checking the array arguments of the model, the controller and the simulation.

Every function here turns a user's value into what the C functions take (float64,
C-contiguous, of a stated shape) or raises a `prm_sync.errors.ModelError` that names the
argument and shows its value: `Model`'s methods, `Controller.step` and `simulate` share them,
so an argument is checked the same way wherever it is given.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ModelError

#: A float64 array.
FloatArray = NDArray[np.float64]
_F64 = np.dtype(np.float64)

__all__ = ["FloatArray", "array", "checked_out", "nonfinite", "short", "single", "vector"]


def short(value: Any, limit: int = 120) -> str:
    """repr of a value, shortened for messages.

    Parameters
    ----------
    value : object
        Any value (an array is shown as its list).
    limit : int, optional
        The longest text returned.

    Returns
    -------
    str
        The repr, cut to `limit` characters with " ..." at the end.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.arrays import short
    >>> short(np.zeros(2)), short(list(range(100)), limit=20)
    ('[0.0, 0.0]', '[0, 1, 2, 3, 4, ...')
    """
    try:
        text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def array(value: Any, name: str, shape: tuple[int, ...]) -> tuple[FloatArray, int, bool]:
    """A batch of real arrays of one shape, as the C batch functions take it.

    Checks shape and dtype (real numbers: float, int, unsigned; not bool, complex, strings
    or objects); finiteness is checked in C (the model explains it).

    Parameters
    ----------
    value : array_like
        One array of `shape`, or a batch of shape (n, *shape).
    name : str
        The argument's name, for the message.
    shape : tuple of int
        The shape of one element.

    Returns
    -------
    tuple
        (C-contiguous float64 array of shape (n, *shape), n, whether it was one element).

    Raises
    ------
    ModelError
        For another shape or a value that is not real numbers.

    Examples
    --------
    >>> from prm_sync.arrays import array
    >>> a, n, one = array([1, 2, 3], "X", (3,))
    >>> a.shape, a.dtype.name, n, one
    ((1, 3), 'float64', 1, True)
    """
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged lists and the like
        raise ModelError(f"{name}: expected an array of real numbers, got {short(value)} "
                         f"({exc})") from None
    if a.dtype != np.float64:
        if a.dtype.kind not in "iuf":
            raise ModelError(f"{name}: expected real numbers, got dtype {a.dtype} "
                             f"({short(value)})")
        a = a.astype(np.float64)
    if a.shape == shape:
        return np.ascontiguousarray(a).reshape((1,) + shape), 1, True
    if a.ndim == len(shape) + 1 and a.shape[1:] == shape:
        return np.ascontiguousarray(a), a.shape[0], False
    want = ", ".join(str(s) for s in shape)
    raise ModelError(f"{name}: expected shape ({want}) or (n, {want}), got {a.shape} "
                     f"({short(value)})")


def single(value: Any, name: str, size: int) -> FloatArray:
    """One vector of `size` real numbers (not a batch), float64 and contiguous.

    Parameters
    ----------
    value : array_like
        The vector.
    name : str
        The argument's name, for the message.
    size : int
        Its length.

    Returns
    -------
    ndarray, shape (size,)

    Raises
    ------
    ModelError
        For another shape (a batch too) or a value that is not real numbers.

    Examples
    --------
    >>> from prm_sync.arrays import single
    >>> single([0.75, 0, 0], "X0", 3).tolist()
    [0.75, 0.0, 0.0]
    """
    a, _, one = array(value, name, (size,))
    if not one:
        raise ModelError(f"{name}: expected shape ({size},), got {np.shape(value)}")
    first: FloatArray = a[0]
    return first


def vector(name: str, value: Any, sizes: tuple[int, ...], *, positive: bool = False,
           nonnegative: bool = False) -> FloatArray:
    """A finite real vector of one of the given lengths.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : array_like
        The vector.
    sizes : tuple of int
        The accepted lengths.
    positive, nonnegative : bool, optional
        Require every element above 0 (at least 0).

    Returns
    -------
    ndarray
        The vector as float64.

    Raises
    ------
    ModelError
        For another length, a value that is not real numbers, a NaN or an infinity, or an
        element out of sign (the message names it and its index).

    Examples
    --------
    >>> from prm_sync.arrays import vector
    >>> vector("trajectory.omega", [1, 2, 3], (3,), positive=True).tolist()
    [1.0, 2.0, 3.0]
    """
    try:
        a = np.asarray(value)
    except (ValueError, TypeError):
        a = np.asarray(None, dtype=object)
    if a.dtype.kind not in "iuf" or a.ndim != 1 or a.shape[0] not in sizes:
        want = " or ".join(map(str, sizes))
        raise ModelError(f"{name}: expected {want} real numbers, got {short(value)}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ModelError(nonfinite({name: a}))
    for i, v in enumerate(a):
        if (positive and not v > 0) or (nonnegative and not v >= 0):
            what = "positive" if positive else "non-negative"
            raise ModelError(f"{name}: element {i} ({float(v)!r}) must be {what}, "
                             f"got {a.tolist()}")
    return a


def nonfinite(values: dict[str, Any]) -> str:
    """'name = value' for every entry with a NaN or an infinity, with the positions.

    Parameters
    ----------
    values : dict
        Name -> array.

    Returns
    -------
    str
        The entries that are not finite, joined by "; " ("" if all are finite).

    Examples
    --------
    >>> from prm_sync.arrays import nonfinite
    >>> nonfinite({"X": [0.75, float("nan"), 0.0], "Xdot": [0.0, 0.0, 0.0]})
    'X = [0.75, nan, 0.0] (not finite at [1] = nan)'
    """
    out = []
    for k, v in values.items():
        a = np.asarray(v, dtype=float)
        bad = np.argwhere(~np.isfinite(a))
        where = ", ".join(f"[{', '.join(map(str, i))}] = {float(a[tuple(i)])!r}"
                          for i in bad[:4])
        if bad.size:
            out.append(f"{k} = {short(a)} (not finite at {where})")
    return "; ".join(out)


def checked_out(label: str, o: Any, want: tuple[int, ...],
                others: Iterable[tuple[str, Any]]) -> FloatArray:
    """`o` as an array the C writes into (an ``out=`` argument).

    It must be float64 of shape `want`, C-contiguous, writeable, and share no memory with the
    arrays of `others` (the C functions' outputs must not alias their inputs or each other).
    Used by the general path of Model's methods and Controller.step.

    Parameters
    ----------
    label : str
        The argument, for the message (e.g. "step: out").
    o : object
        The array given.
    want : tuple of int
        Its shape.
    others : iterable of (str, object)
        (description, array) of the call's inputs and other outputs.

    Returns
    -------
    ndarray
        `o` itself.

    Raises
    ------
    ModelError
        Naming `label`, for another dtype or shape, a read-only or non-contiguous array, or
        one overlapping an input.

    Examples
    --------
    >>> import numpy as np
    >>> from prm_sync.arrays import checked_out
    >>> X = np.zeros(3)
    >>> checked_out("out", np.empty(4), (4,), [("the input X", X)]).shape
    (4,)
    >>> try:
    ...     checked_out("out", X, (3,), [("the input X", X)])
    ... except ValueError as exc:
    ...     print(str(exc)[:24])
    out overlaps the input X
    """
    if not (isinstance(o, np.ndarray) and (o.dtype is _F64 or o.dtype == _F64)
            and o.shape == want):
        got = (f"{o.dtype} array of shape {o.shape}" if isinstance(o, np.ndarray)
               else type(o).__name__)
        raise ModelError(f"{label}: expected a float64 array of shape {want}, got a {got}")
    flags = o.flags
    if not (flags.c_contiguous and flags.writeable):
        raise ModelError(f"{label}: must be C-contiguous and writeable")
    owner = o if o.base is None else o.base
    plain = type(owner) is np.ndarray and owner.base is None
    for what, a in others:
        if not isinstance(a, np.ndarray):
            continue
        wa = a if a.base is None else a.base
        if plain and wa is not owner and type(wa) is np.ndarray and wa.base is None:
            continue  # distinct owning arrays (numpy collapses a view's base) cannot overlap;
            # a base that is itself a view (np.frombuffer of a memoryview) is checked exactly
        if np.shares_memory(a, o):
            raise ModelError(f"{label} overlaps {what} (the C functions' outputs must not "
                             "alias their inputs or each other)")
    return o
