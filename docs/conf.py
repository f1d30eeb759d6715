"""Sphinx configuration: the API reference (autodoc, numpy-style docstrings), the gallery of
examples (sphinx-gallery, every example executed), and the Markdown documents (MyST).

Build: ``sphinx-build -W -b html docs docs/_build/html`` (warnings are errors).
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

import batchstill  # noqa: E402

# a gallery page left from an example that was moved or removed would be an orphan (a warning)
_GALLERY = Path(__file__).resolve().parent / "auto_examples"
for _page in (_GALLERY.rglob("*.rst") if _GALLERY.is_dir() else ()):
    if _page.name != "index.rst" and not (ROOT / "examples" / _page.relative_to(_GALLERY)).with_suffix(".py").exists():
        _page.unlink()

project = "batchstill"
author = "batchstill developers"
release = version = batchstill.__version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.viewcode", "sphinx_gallery.gen_gallery",
              "myst_parser", "sphinx-mathjax-offline", "batchstill_reference"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_generated", "make_performance.py", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip",
                    "auto_examples/*.json", "auto_examples/*.md5", "sg_execution_times.rst"]
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # dataclass fields are documented once
autodoc_inherit_docstrings = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath", "amsmath"]
suppress_warnings = ["myst.xref_missing", "autodoc.import_object"]
nitpicky = False
html_theme = "alabaster"
html_title = f"batchstill {release}"
from sphinx_gallery.sorting import ExplicitOrder  # noqa: E402

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    # the paper's figures first (the gallery's top level), then by topic
    "subsection_order": ExplicitOrder([f"../examples/{d}" for d in ("plant", "column", "control", "sweep")]),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r".*\.py",  # every example is executed
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "plot_gallery": "True",
    "write_computation_times": False,
}
