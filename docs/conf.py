"""Sphinx configuration: the API reference (autodoc + numpydoc) and the markdown pages (MyST).

Build, warnings as errors::

    sphinx-build -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))
# Importing sims runs numpy/scipy; one BLAS thread is enough to import (shared 2-core machines).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import formctl

project = "formctl"
author = "formctl developers"
release = formctl.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "apipages",
]
apipages_packages = ["formctl", "solvers", "sims"]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
templates_path: list[str] = []
html_theme = "alabaster"
html_static_path: list[str] = []

# --- autodoc / autosummary ---------------------------------------------------------------
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types, in words
autodoc_member_order = "bysource"
autodoc_preserve_defaults = True  # `dt=paper.SAMPLE_TIME`, not its value
autosummary_generate = False  # the pages are written by _ext/apipages.py
# Anchors for the markdown pages' headings, so that `page.md#section` links resolve.
myst_heading_anchors = 3

# --- numpydoc ----------------------------------------------------------------------------
numpydoc_show_class_members = False  # autodoc's :members: lists them, once
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The checks that matter to a reader of the reference: every exported object has a
# docstring (GL08), every parameter is documented (PR01) and nothing else is (PR02), a
# function that returns something says what (RT01), and each parameter has a type (PR04).
# A missing Parameters section therefore fails the build (-W).
numpydoc_validation_checks = {"GL08", "PR01", "PR02", "PR04", "RT01"}
numpydoc_validation_exclude = {
    # An Enum's signature is Enum's own functional API (value, names, module, ...),
    # not parameters of ours; its members are documented in its docstring.
    r"^solvers\.solution\.Status$",
}
