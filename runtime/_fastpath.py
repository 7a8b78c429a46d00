"""Single-state fast paths, one per batch kernel, generated from build_ffi.BATCHES at import.

A generic wrapper loops over its arguments and costs about 1.5 us more per call than the
kernel itself; these specialised functions do the same checks unrolled (type, dtype, shape,
then from_buffer, which refuses non-contiguous arrays). They return None whenever anything is
unusual (a batch, a list, another dtype, a failing status), and the caller then takes the
general path, which converts, or explains the error.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._lib import ffi, lib
from .build_ffi import BATCHES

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


def _shape_of(name: str, size: int) -> tuple[int, ...]:
    return {"R": (3, 3), "s": (4, 3), "J0": (4, 3), "M": (3, 3), "C": (3, 3),
            "Y": (3, 36), "Y_b": (3, size // 3)}.get(name, (size,))


def _build(batch) -> Callable:
    if batch.scalar_row:  # pose_from_rotation: the general path handles the scalar z
        return lambda *args: None
    rows = [name for name, _ in batch.rows]
    args = rows + list(batch.shared)
    guards = [f"type({a}) is nd and {a}.dtype is F64 and {a}.shape == S_{a}" for a in rows]
    guards += [f"({s} is None or (type({s}) is nd and {s}.dtype is F64 and "
               f"{s}.shape == S_{s}))" for s in batch.shared]
    outs = [f"o_{name}" for name, _ in batch.outputs]
    allocs = "; ".join(f"o_{name} = empty(S_{name})" for name, _ in batch.outputs)
    ptrs = [f'fb("double[]", {a})' for a in rows]
    ptrs += [f'(NULL if {s} is None else fb("double[]", {s}))' for s in batch.shared]
    ptrs += [f'fb("double[]", {o})' for o in outs]
    source = _TEMPLATE.format(args=", ".join(args), guards=" and ".join(guards),
                              allocs=allocs, ptrs=", ".join(ptrs),
                              outs=", ".join(outs) if len(outs) > 1 else outs[0])
    env = {"nd": np.ndarray, "F64": np.dtype(np.float64), "empty": np.empty,
           "fb": ffi.from_buffer, "new": ffi.new, "NULL": ffi.NULL,
           "fn": getattr(lib, f"prm_batch_{batch.name}")}
    env |= {f"S_{name}": _shape_of(name, size) for name, size in batch.rows + batch.outputs}
    env |= {"S_theta": (36,), "S_wrench": (6,)}
    exec(compile(source, f"<fastpath {batch.name}>", "exec"), env)  # noqa: S102
    return env["fast"]


FAST: dict[str, Callable] = {b.name: _build(b) for b in BATCHES}
