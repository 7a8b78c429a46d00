"""Only here to build the cffi extension when the package is installed."""

from setuptools import setup

setup(cffi_modules=["runtime/build_ffi.py:ffibuilder"])
