"""Sphinx configuration of the uav-dispatch site (furo theme, MyST Markdown).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (warnings are
errors: a broken reference, a missing image or an undocumented public name fails). The pages
under ``docs/generated/`` are written at the start of each build by ``_ext/uav_docs.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the checkout's package, not an installed copy
sys.path.insert(0, str(DOCS / "_ext"))

from uav_docs import nitpick_ignore_pattern  # noqa: E402

import uav_dispatch  # noqa: E402

project = "uav-dispatch"
author = "the uav-dispatch authors"
copyright = "2026, the uav-dispatch authors"
release = version = uav_dispatch.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "uav_docs",
]

source_suffix = {".md": "markdown"}
# The ids and policies tables are included by other pages, not pages of their own.
exclude_patterns = ["_build", "_ext", "results/runs", "**/README.md"]
exclude_patterns += ["generated/ids.md", "generated/policies.md", "generated/more_guides.md"]
# The timing study and training reports are written by `uav-dispatch bench all` / `report`; their
# headings start at level 2 where they are sections of a larger report.
suppress_warnings = ["myst.header"]
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"uav-dispatch {release}"
html_static_path = ["_static"]
html_theme_options = {"sidebar_hide_name": False, "navigation_with_keys": True}

# Autodoc: the signatures as written, members in source order, types in the signature.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
# numpy's aliases stay names in the signatures instead of their expansion (a dozen unions).
autodoc_type_aliases = {
    "ArrayLike": "numpy.typing.ArrayLike",
    "DTypeLike": "numpy.typing.DTypeLike",
}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # NamedTuple fields are members too: no duplicate descriptions
# Pages link to repository files with plain Markdown links; MyST would read them as documents.
myst_url_schemes = ["http", "https", "mailto"]

# Nitpicky for the public API: a reference to a public name (or a member of one, or any name
# directly in a public module) must resolve; references into private modules, numpy, typing and
# the like are not checked (uav_docs.nitpick_ignore_pattern says which).
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", nitpick_ignore_pattern())]
