"""Sphinx configuration of the pbdqp documentation (build: python -m sphinx -W -b html docs docs/_build/html)."""

import importlib.metadata

project = "pbdqp"
author = "the pbdqp authors"
copyright = "2026, the pbdqp authors"
try:
    release = importlib.metadata.version("pbdqp")
except importlib.metadata.PackageNotFoundError:  # a checkout that is not installed
    release = "unknown"
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
exclude_patterns = ["_build"]

autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc's Parameters sections say the types, shapes and units
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False
suppress_warnings = ["myst.header"]

html_theme = "pydata_sphinx_theme"
html_title = "pbdqp"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}
