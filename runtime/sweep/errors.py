"""The sweep's exceptions, under the names the sweep modules import (below every one of them).

They are defined with the runtime's other exceptions in `prm_sync.errors` (one module of
exceptions per layer):

- `SpecError` (a `ValueError`): a sweep spec, an option or a ``[cluster]`` section is invalid,
  the message names the file, section, key or option and the value;
- `TableError` (a `SpecError`): a sweep table cannot be used as it is, the message names the
  file and the line or run id;
- `DaskMissing` (a `RuntimeError`): a sweep needs the ``sweep`` extra (dask.distributed).
"""

from __future__ import annotations

from prm_sync.errors import DaskMissing, SpecError, TableError

__all__ = ["DaskMissing", "SpecError", "TableError"]
