"""Sphinx configuration of the vvsteer documentation (``python -m sphinx -W -b html docs docs/_build/html``)."""
from __future__ import annotations

import os
import sys
import re
import tempfile
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

sys.path.insert(0, os.path.abspath(".."))  # document the source tree, not an installed copy
os.environ.setdefault("MPLBACKEND", "Agg")

project = "vvsteer"
author = "the vvsteer authors"
copyright = "2026, the vvsteer authors"
try:
    release = _version("vvsteer")
except PackageNotFoundError:
    release = "0+unknown"
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

# The gallery (sphinx-gallery): ../examples/plot_*.py become docs/auto_examples/, run during the build
# so that each page shows its figure (about 2 minutes in all; ``-D plot_gallery=0`` skips running them).
# The scripts' own PNG files go to a temporary folder, not into examples/.
os.environ.setdefault("VVSTEER_EXAMPLES_OUT", tempfile.mkdtemp(prefix="vvsteer-examples-"))
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "plot_gallery": "True",
    "download_all_examples": False,
    "abort_on_example_error": True,
    "show_memory": False,
    "write_computation_times": False,  # no sg_execution_times page
}

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# figures/*.md are generated tables shown through the pages that cite them
exclude_patterns = ["_build", "figures/onset_comparison.md", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]

# autodoc: members in source order, the module's __all__ decides what is public
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # types are in the numpydoc Parameters sections
autodoc_preserve_defaults = True  # signatures show defaults as written (MARGIN_GRID_RAD_S, not its 1000 values)
autosummary_generate = False

# numpydoc: sections from the docstrings; no per-class member tables (autodoc lists the members)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# myst: the docs/*.md pages; headings get anchors so that "#section" links resolve
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# The docstrings write absolute values as |x| (plain prose, never reST substitutions): escape the bars
# outside ``literal`` spans so that docutils does not read them as substitution references.
_LITERAL = re.compile(r"(``.*?``)")


def _escape_bars(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        if "|" in line:
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars, priority=400)


html_theme = "furo"
html_title = f"vvsteer {release}"
