"""Sphinx configuration of granulab's documentation (Markdown pages read by MyST, the API reference
from the docstrings by autodoc, the spec reference generated from the spec models).

    sphinx-build -W --keep-going -b html docs docs/_build/html     # then open docs/_build/html/index.html
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

from granulab import __version__  # noqa: E402

project = "granulab"
author = "granulab developers"
release = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax", "spec_reference"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "_ext", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["dollarmath", "attrs_inline", "colon_fence"]
myst_heading_anchors = 3
autodoc_typehints = "description"
autodoc_member_order = "bysource"
html_theme = "furo"
html_title = f"granulab {release}"
html_static_path = []
