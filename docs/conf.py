"""Sphinx configuration of the prm-sync reference (``make docs``; tests/test_docs.py).

Sphinx, because the docstrings follow numpydoc (the numpy/scipy convention) and autodoc with
napoleon renders them; MyST reads docs/model.md as it is; and two small local extensions
(docs/_ext) render the C headers' comments and the argparse command line, so that neither
page can drift from its source. The build needs no network (no intersphinx) and runs with
warnings as errors (-W).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import prm_sync  # noqa: E402 - after the path setup

project = "prm-sync"
author = "the prm-sync developers"
copyright = "2026, the prm-sync developers"  # noqa: A001 - Sphinx's name
release = prm_sync.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
    "c_headers",
    "cli_reference",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext"]
default_role = "py:obj"  # `Model` in a docstring links where it can, and is code otherwise
primary_domain = "py"
highlight_language = "python"

# numpydoc sections, rendered by napoleon.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # "Attributes" as fields: no duplicates of autodoc's members
napoleon_use_rtype = False
napoleon_use_param = False  # types as text: "shape (n_x,)" is not a cross-reference
napoleon_include_init_with_doc = False

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the types are in the docstrings, in numpydoc's words
autodoc_class_signature = "mixed"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_inherit_docstrings = True
# The codegen pages import casadi; without it (pip install '.[docs]' only) it is mocked.
autodoc_mock_imports = [] if importlib.util.find_spec("casadi") else ["casadi"]

myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

html_theme = "alabaster"
html_title = f"prm-sync {release}"
html_theme_options = {
    "description": "Symbolic dynamics, generated C and adaptive robust synchronous control "
                   "of a 2RPU-2SPR parallel manipulator",
    "fixed_sidebar": True,
    "page_width": "1100px",
    "sidebar_width": "260px",
}
html_sidebars = {"**": ["about.html", "navigation.html", "searchbox.html"]}
html_static_path: list[str] = []
html_show_sourcelink = False
