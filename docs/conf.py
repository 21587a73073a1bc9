"""Sphinx configuration of the documentation site (`make docs` builds it into site/).

Sphinx + MyST-NB: the tutorials are Jupytext notebooks in MyST Markdown, executed by every
build (a failing cell fails the build); the reference pages are generated from the code
by the local extension ``sbr_docs`` (docs/_ext) before anything is read; ``-W -n`` makes
every warning, a broken link or cross-reference included, an error.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
# The tutorials' shell cells call `sbr-codegen`: the one of this interpreter's venv.
os.environ["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"

project = "sbr-codegen"
author = "the sbr-codegen authors"
copyright = "the sbr-codegen authors (MIT licence)"

extensions = ["myst_nb", "sphinx.ext.autodoc", "numpydoc", "sbr_docs"]
exclude_patterns = ["_generated", "_ext", "data", "figures", "**.ipynb_checkpoints"]
root_doc = "index"
nitpicky = True
# Types of other packages and of the rooms the API reference does not cover: named, not
# linked (no inventory is fetched: the build is offline).
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|matplotlib|scipy|control|ctypes|pandas|pathlib|collections|typing|"
               r"importlib|argparse|dask|distributed)(\..*)?"),
    (r"py:.*", r"sbr_codegen\.(cli|codegen|studies|report|bench|baselines|derivation|atomic|"
               r"timing)(\..*)?"),
    (r"py:.*", r"(int|float|str|bool|dict|list|tuple|None|object|callable|path-like|"
               r"array_like|Path|ndarray|Figure|optional)"),
]

# MyST and the notebooks
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "force"          # every build runs every notebook: no stale output
nb_execution_raise_on_error = True   # a failing cell fails the build
nb_execution_show_tb = True
nb_execution_timeout = 300
nb_merge_streams = True

# API reference from the numpydoc docstrings
autodoc_typehints = "none"           # the types are in the docstrings' Parameters / Returns
autodoc_member_order = "bysource"
# a module's own members only: a name it re-exports is documented where it is defined
autodoc_default_options = {"members": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_class_members_toctree = False

html_theme = "furo"
html_title = "sbr-codegen"
html_static_path = ["_static"]
html_favicon = "_static/favicon.svg"
html_css_files = ["sbr.css"]
html_last_updated_fmt = None
html_show_sourcelink = False
html_copy_source = False
