"""Load the compiled cffi extension, with a clear message when it has not been built."""

from __future__ import annotations

try:
    from runtime._prm import ffi, lib  # type: ignore[import-not-found]
except ImportError as exc:  # pragma: no cover - depends on the build state
    raise ImportError(
        "the compiled runtime (runtime._prm) is missing or stale: run `make generate` "
        "(or `python -m runtime.build_ffi`) first"
    ) from exc

__all__ = ["ffi", "lib"]
