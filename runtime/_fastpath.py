"""Single-state fast paths, one per batch function of a compiled model, built from its signatures.

A generic wrapper loops over its arguments and costs about 1.5 us more per call than the
kernel itself; these specialised functions do the same checks unrolled (type, dtype, shape,
then from_buffer, which refuses non-contiguous and, for outputs, read-only arrays) and call the
single-state C function (prm_<name>, no failed-row pointer). They return None whenever anything
is unusual (a batch, a list, another dtype, an `out` that does not fit, a failing status), and
the caller then takes the general path, which converts, or explains the error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

_TEMPLATE = '''
def fast(model, {args}, out=None):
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
        if fn(model, {ptrs}) == 0:
            return {outs}
    except (ValueError, TypeError):
        pass
    return None
'''


def _build(ffi: Any, lib: Any, name: str, sig: dict[str, Any]) -> Callable[..., Any]:
    if sig["scalar_row"]:  # pose_from_rotation: the general path handles the scalar z
        return lambda *args, out=None: None
    rows = [n for n, _ in sig["rows"]]
    shared = [n for n, _ in sig["shared"]]
    guards = [f"type({a}) is nd and {a}.dtype is F64 and {a}.shape == S_{a}" for a in rows]
    guards += [f"({s} is None or (type({s}) is nd and {s}.dtype is F64 and "
               f"{s}.shape == S_{s}))" for s in shared]
    outs = [f"o_{n}" for n, _ in sig["outputs"]]
    allocs = "; ".join(f"o_{n} = empty(S_{n})" for n, _ in sig["outputs"])
    # out: the array (one output) or the tuple of arrays (several), as the method returns
    unpack = f"{outs[0]} = out" if len(outs) == 1 else f"{', '.join(outs)} = out"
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
    # D: the resolved ctype of "double[]" (from_buffer parses a string each call)
    ptrs = [f'fb(D, {a})' for a in rows]
    ptrs += [f'(NULL if {s} is None else fb(D, {s}))' for s in shared]
    ptrs += [f'fb(D, {o})' for o in outs]
    source = _TEMPLATE.format(args=", ".join(rows + shared), guards=" and ".join(guards),
                              allocs=allocs, unpack=unpack, fill=fill, owners=owners,
                              alias_guards=" and ".join(alias),
                              out_guards=" and ".join(out_guards), ptrs=", ".join(ptrs),
                              outs=", ".join(outs) if len(outs) > 1 else outs[0])
    env = {"nd": np.ndarray, "F64": np.dtype(np.float64), "empty": np.empty,
           "fb": ffi.from_buffer, "D": ffi.typeof("double[]"), "NULL": ffi.NULL,
           "fn": getattr(lib, f"prm_{name}")}
    env |= {f"S_{n}": tuple(shape) for n, shape in
            list(sig["rows"]) + list(sig["shared"]) + list(sig["outputs"])}
    exec(compile(source, f"<fastpath {name}>", "exec"), env)  # noqa: S102
    fast: Callable[..., Any] = env["fast"]
    return fast


def build_fast_paths(library: Any) -> dict[str, Callable[..., Any]]:
    """{name: fast(c_model, *args, out=None) -> outputs or None} for every batch function."""
    return {name: _build(library.ffi, library.lib, name, sig)
            for name, sig in library.meta.SIGNATURES.items()}
