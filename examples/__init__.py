"""The examples, shipped as package data: robot descriptions and configurations (robots/),
sweep specs, the excitation trajectory, the tutorials (tutorial_*.py) and the C examples with
their Makefile.

Not modules to import (a tutorial runs when imported): ``prm-sync examples DIR`` copies them
into DIR, where they run as they do in the repository, and
``importlib.resources.files("prm_sync.examples")`` locates them in an installed package.
"""
