"""Only here to build the extensions when the package is installed: the built-in model's cffi
module and the fast caller (runtime/build_ffi.py describes both)."""

import sys
from pathlib import Path

from setuptools import setup

sys.path.insert(0, str(Path(__file__).resolve().parent / "runtime"))
from build_ffi import fastcall_extension  # noqa: E402

setup(cffi_modules=["runtime/build_ffi.py:ffibuilder"],
      ext_modules=[fastcall_extension(relative_to=Path(__file__).resolve().parent)])
