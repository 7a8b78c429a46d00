"""Single-state fast paths, one per batch function of a compiled model, built from its signatures.

A generic wrapper loops over its arguments and costs about 1.5 us more per call than the
kernel itself; these specialised functions do the same checks unrolled (type, dtype, shape,
then from_buffer, which refuses non-contiguous arrays). They return None whenever anything is
unusual (a batch, a list, another dtype, a failing status), and the caller then takes the
general path, which converts, or explains the error.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

_TEMPLATE = '''
def fast(model, {args}):
    try:
        if not ({guards}):
            return None
        {allocs}
        if fn(model, 1, {ptrs}, new("long *")) == 0:
            return {outs}
    except ValueError:
        pass
    return None
'''


def _build(ffi: Any, lib: Any, name: str, sig: dict[str, Any]) -> Callable[..., Any]:
    if sig["scalar_row"]:  # pose_from_rotation: the general path handles the scalar z
        return lambda *args: None
    rows = [n for n, _ in sig["rows"]]
    shared = [n for n, _ in sig["shared"]]
    guards = [f"type({a}) is nd and {a}.dtype is F64 and {a}.shape == S_{a}" for a in rows]
    guards += [f"({s} is None or (type({s}) is nd and {s}.dtype is F64 and "
               f"{s}.shape == S_{s}))" for s in shared]
    outs = [f"o_{n}" for n, _ in sig["outputs"]]
    allocs = "; ".join(f"o_{n} = empty(S_{n})" for n, _ in sig["outputs"])
    ptrs = [f'fb("double[]", {a})' for a in rows]
    ptrs += [f'(NULL if {s} is None else fb("double[]", {s}))' for s in shared]
    ptrs += [f'fb("double[]", {o})' for o in outs]
    source = _TEMPLATE.format(args=", ".join(rows + shared), guards=" and ".join(guards),
                              allocs=allocs, ptrs=", ".join(ptrs),
                              outs=", ".join(outs) if len(outs) > 1 else outs[0])
    env = {"nd": np.ndarray, "F64": np.dtype(np.float64), "empty": np.empty,
           "fb": ffi.from_buffer, "new": ffi.new, "NULL": ffi.NULL,
           "fn": getattr(lib, f"prm_batch_{name}")}
    env |= {f"S_{n}": tuple(shape) for n, shape in
            list(sig["rows"]) + list(sig["shared"]) + list(sig["outputs"])}
    exec(compile(source, f"<fastpath {name}>", "exec"), env)  # noqa: S102
    fast: Callable[..., Any] = env["fast"]
    return fast


def build_fast_paths(library: Any) -> dict[str, Callable[..., Any]]:
    """{name: fast(c_model, *args) -> outputs or None} for every batch function."""
    return {name: _build(library.ffi, library.lib, name, sig)
            for name, sig in library.meta.SIGNATURES.items()}
