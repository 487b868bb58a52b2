"""Sphinx configuration of apf-mj's documentation (``make docs``).

The pages are Markdown (MyST); the API reference is generated from the docstrings
(autodoc + autosummary, ``api.md``). The tables of measured figures are written into
``_generated/`` by ``docs/figures.py`` (``make docs-figures``) and included by the pages.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
# No window system is needed to import apf_mj's modules; keep MuJoCo off any display.
os.environ.setdefault("MUJOCO_GL", "egl")

import apf_mj  # noqa: E402

project = "apf-mj"
author = "the apf-mj developers"
copyright = "the apf-mj developers, Apache-2.0"
release = apf_mj.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "data", "README.md", "**/.ipynb_checkpoints"]

# MyST: ::: fences for notes, $...$ is not math (the pages write formulas as text), and
# heading anchors so that [text](page.md#a-heading) links work.
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3

# The API reference: one page per public module, generated at build time (docs/_autosummary,
# ignored by git).
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "ignore-module-all": True,
}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
# The docstrings are Google style ("Attributes:", "Raises:", "Returns:").
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

html_theme = "furo"
html_title = f"apf-mj {release}"
html_static_path = ["_static"]

# The docstrings write norms and absolute values as plain text, |v| and |z_m| (they are read in
# a terminal first, by help() and the source), which reStructuredText takes for substitution
# references: its "docutils" messages are not shown. Every other warning is an error (-W).
suppress_warnings = ["docutils"]
