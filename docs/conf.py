"""Sphinx configuration of the sasc documentation (``make docs``: warnings are errors).

The pages are Markdown (MyST); the API reference is autodoc over numpydoc docstrings of the
*installed* package (``make setup`` installs it into .venv), and the command-line reference is
generated here, at build time, from ``sasc --help`` (``_ext/sasc_cli.py``), so it cannot go stale.
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "_ext"))

import sasc  # noqa: E402  (the installed package, the one autodoc documents)

project = "sasc"
author = "the sasc authors"
release = version = sasc.__version__
copyright = "the sasc authors (MIT licence)"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sasc_cli",
]

source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "figures"]
# The run study's data files sit beside its two pages; only the pages are sources.
language = "en"

# MyST: anchors for headings (links such as method.md#step-rules), $...$ maths, ::: fences.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath", "colon_fence"]

# Output blocks are ```text; a block without a language is not highlighted (and cannot fail to lex).
highlight_language = "text"

# autodoc + numpydoc: members in source order, no generated member tables (methods are documented
# with :members: where wanted), no type-hint signatures duplicated into the descriptions.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_class_signature = "separated"
numpydoc_show_class_members = False
autosummary_generate = False  # numpydoc loads autosummary; nothing here uses its generation
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

html_theme = "alabaster"
html_title = f"sasc {release}"
html_static_path = []
html_theme_options = {"description": "SASC: estimation and optimal control by stochastic approximation",
                      "page_width": "1180px", "body_max_width": "none", "sidebar_width": "230px"}
