"""Single-state fast paths, one per batch function of a compiled model, built from its signatures.

A generic wrapper loops over its arguments and costs about 1.5 us more per call than the
kernel itself; these specialised functions do the same checks unrolled (type, dtype, shape,
contiguity, for outputs writeability and the memory owners) and call the single-state C
function (prm_<name>, no failed-row pointer). They return None whenever anything is unusual (a
batch, a list, another dtype, an `out` that does not fit, a failing status), and the caller
then takes the general path, which converts, or explains the error.

Two implementations with one contract, bound to one model's ``prm_model *``:

- prm_sync._fastcall (runtime/ext/_fastcall.c), the default: the checks in C through the
  NumPy C API, calling the model's ``prm_fc_<name>`` trampoline. Each array through cffi's
  from_buffer costs about 0.2 us, which puts a call with four arrays above 1.7 us whatever
  the C does; this path costs about 0.1 us for all of them.
- the Python template below, with cffi's from_buffer: where the extension is not built, or
  with ``PRM_SYNC_FASTCALL=0`` (tests/test_fastcall.py compares the two).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from typing import Any

import numpy as np


def _load_fastcall() -> Any:
    """prm_sync._fastcall, or None where it is not built (a source tree before `make build`):
    then the Python template serves."""
    try:
        return importlib.import_module("prm_sync._fastcall")
    except ImportError:
        return None


_fastcall: Any = _load_fastcall()

#: ``PRM_SYNC_FASTCALL=0``: the Python template even where prm_sync._fastcall is built.
ENV_SWITCH = "PRM_SYNC_FASTCALL"

_TEMPLATE = '''
def make({fixed}):
  def fast({args}, out=None):
      try:
          if not ({guards}):
              return None
          if out is None:
              {allocs}
          else:
              {unpack}
              {fill}
              if not ({out_guards}):
                  return None
              {owners}
              if not ({alias_guards}):
                  return None
          if fn({call}) == 0:
              return {outs}
      except (ValueError, TypeError):
          pass
      return None

  return fast
'''


def _python_factory(ffi: Any, fn: Any, name: str, sig: dict[str, Any], n_before: int,
                    n_after: int) -> Callable[..., Callable[..., Any]]:
    """make(*before, *after) -> fast(*args, out=None): the Python template for the C
    function fn, whose arrays `sig` names, between n_before and n_after fixed pointers."""
    rows = [n for n, _ in sig["rows"]]
    shared = [n for n, _ in sig["shared"]]
    guards = [f"type({a}) is nd and {a}.dtype is F64 and {a}.shape == S_{a}" for a in rows]
    guards += [f"({s} is None or (type({s}) is nd and {s}.dtype is F64 and "
               f"{s}.shape == S_{s}))" for s in shared]
    outs = [f"o_{n}" for n, _ in sig["outputs"]]
    allocs = "; ".join(f"o_{n} = empty(S_{n})" for n, _ in sig["outputs"])
    # out: the array (one output) or the tuple of arrays (several), as the method returns
    # (a tuple as the general path requires: a list or another iterable goes there, which
    # refuses it)
    unpack = (f"{outs[0]} = out" if len(outs) == 1 else
              f"if not (isinstance(out, tuple) and len(out) == {len(outs)}):\n"
              f"                  return None\n"
              f"              {', '.join(outs)} = out")
    fill = "; ".join(f"{o} = empty(S_{o[2:]}) if {o} is None else {o}" for o in outs)
    out_guards = [f"type({o}) is nd and {o}.dtype is F64 and {o}.shape == S_{o[2:]} and "
                  f"{o}.flags.writeable" for o in outs]
    # Outputs must not alias inputs (restrict in C): each array's memory owner (numpy
    # collapses a view's base to the owning array), distinct between every output and every
    # input and between outputs. Only an owner that is an ndarray without a base of its own
    # counts: a base that is not an ndarray (bytes, a memoryview), or an ndarray that is
    # itself a view of such an object (np.frombuffer of a memoryview), sends the call to the
    # general path, which checks with np.shares_memory.
    arrays = rows + shared + outs
    owners = "; ".join(f"w_{a} = {a} if {a} is None or {a}.base is None else {a}.base"
                       for a in arrays)
    alias = [f"(w_{a} is None or (type(w_{a}) is nd and w_{a}.base is None))" for a in arrays]
    alias += [f"w_{o} is not w_{a}" for k, o in enumerate(outs)
              for a in rows + shared + outs[:k]]
    # the single-state C function: no batch loop, no failed-row pointer to allocate
    # D: the resolved ctype of "double[]" (from_buffer parses a string each call);
    # from_buffer refuses non-contiguous arrays (ValueError: the general path)
    before = [f"b{i}" for i in range(n_before)]
    after = [f"a{i}" for i in range(n_after)]
    ptrs = [f'fb(D, {a})' for a in rows]
    ptrs += [f'(NULL if {s} is None else fb(D, {s}))' for s in shared]
    ptrs += [f'fb(D, {o})' for o in outs]
    source = _TEMPLATE.format(fixed=", ".join(before + after), args=", ".join(rows + shared),
                              guards=" and ".join(guards), allocs=allocs, unpack=unpack,
                              fill=fill, owners=owners, alias_guards=" and ".join(alias),
                              out_guards=" and ".join(out_guards),
                              call=", ".join(before + ptrs + after),
                              outs=", ".join(outs) if len(outs) > 1 else outs[0])
    env = {"nd": np.ndarray, "F64": np.dtype(np.float64), "empty": np.empty,
           "fb": ffi.from_buffer, "D": ffi.typeof("double[]"), "NULL": ffi.NULL, "fn": fn}
    env |= {f"S_{n}": tuple(shape) for n, shape in
            list(sig["rows"]) + list(sig["shared"]) + list(sig["outputs"])}
    exec(compile(source, f"<fastpath {name}>", "exec"), env)  # noqa: S102
    make: Callable[..., Callable[..., Any]] = env["make"]
    return make


def fastcall_active() -> bool:
    """Whether new bindings use prm_sync._fastcall: it is built and PRM_SYNC_FASTCALL is not 0.

    Returns
    -------
    bool

    Examples
    --------
    >>> import os
    >>> from unittest import mock
    >>> from prm_sync._fastpath import fastcall_active
    >>> with mock.patch.dict(os.environ, {"PRM_SYNC_FASTCALL": "0"}):
    ...     fastcall_active()
    False
    """
    return _fastcall is not None and os.environ.get(ENV_SWITCH, "1").strip() != "0"


def has_entry_points(library: Any) -> bool:
    """Whether a compiled model has the prm_fc_ trampolines of every function the callers use
    (an extension compiled before they existed has none: its calls take the Python template).

    Parameters
    ----------
    library : Library

    Returns
    -------
    bool

    Examples
    --------
    >>> from prm_sync.library import builtin
    >>> from prm_sync._fastpath import has_entry_points
    >>> has_entry_points(builtin())
    True
    """
    names = [n for n, sig in library.meta.SIGNATURES.items() if not sig["scalar_row"]]
    return all(hasattr(library.lib, f"prm_fc_{n}") for n in names + ["controller_step"])


def address(ffi: Any, cdata: Any) -> int:
    """The address held by a cffi pointer (a struct pointer or a function)."""
    return int(ffi.cast("uintptr_t", cdata))


def caller(library: Any, function: str, sig: dict[str, Any], before: tuple[Any, ...],
           after: tuple[Any, ...] = (), use_c: bool = True) -> Callable[..., Any]:
    """fast(*rows, *shared, out=None) -> outputs or None: ``prm_<function>`` of a compiled
    model called with the cffi pointers `before` and `after` around the arrays `sig` names
    (rows, shared, outputs: name and shape each; as in the metadata's SIGNATURES).

    A prm_sync._fastcall.Caller of its prm_fc_ trampoline with use_c (see `fastcall_active`
    and `has_entry_points`), else the Python template (compiled once per library and
    arity). Either keeps the pointers alive.
    """
    if sig["scalar_row"]:  # pose_from_rotation: the general path handles the scalar z
        return lambda *args, out=None: None
    ffi = library.ffi
    if not use_c:
        key = (function, len(before), len(after))
        cache = library.python_fast
        if key not in cache:
            cache[key] = _python_factory(ffi, getattr(library.lib, f"prm_{function}"),
                                         function, sig, len(before), len(after))
        fast: Callable[..., Any] = cache[key](*before, *after)
        return fast
    fn = ffi.addressof(library.lib, f"prm_fc_{function}")
    in_c: Callable[..., Any] = _fastcall.Caller(
        address(ffi, fn), tuple(address(ffi, p) for p in before),
        tuple(tuple(shape) for _, shape in sig["rows"]),
        tuple(tuple(shape) for _, shape in sig["shared"]),
        tuple(tuple(shape) for _, shape in sig["outputs"]),
        tuple(address(ffi, p) for p in after), (before, after, library), function)
    return in_c


def bind(library: Any, model_c: Any, use_c: bool) -> dict[str, Callable[..., Any]]:
    """{name: fast(*args, out=None) -> outputs or None} for every batch function, bound to
    one ``prm_model *`` (Model keeps the dict).

    Parameters
    ----------
    library : Library
        The compiled model.
    model_c : cffi object
        The ``prm_model *`` the calls use.
    use_c : bool
        prm_sync._fastcall callers (see `fastcall_active`), else the Python template's.

    Returns
    -------
    dict
    """
    return {name: caller(library, name, sig, (model_c,), (), use_c)
            for name, sig in library.meta.SIGNATURES.items()}
