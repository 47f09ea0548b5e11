"""Sphinx configuration of the mlflc site: ``make docs`` builds it into ``docs/_build/html``.

The user guide and the generated reports are Markdown (myst-parser), the API reference comes
from the numpydoc docstrings (autosummary), and ``examples/`` is run into a gallery
(sphinx-gallery) at every build, so that its figures are those the code draws today.
"""

import re
import unicodedata
from pathlib import Path

import mlflc

ROOT = Path(__file__).resolve().parents[1]

project = "mlflc"
author = "mlflc developers"
copyright = "2026, mlflc developers"
release = version = mlflc.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = [
    "_build",
    # `mlflc reproduce` writes the same report twice: docs/reproduction.md is the one in the site.
    "reproduction/report.md",
    # sphinx-gallery's own bookkeeping page, rewritten at every build.
    "sg_execution_times.rst",
]

# The guide links to sections by their GitHub anchors (`reproduction.md#fig09-gait-stable`).
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

autosummary_generate = True
# Each object once, in the module that defines it: a package's __all__ re-exports would give
# two targets to one name (``mlflc.config.Experiment``).
autodoc_default_options = {"members": True, "ignore-module-all": True}
# Pydantic models list every field as a member; the numpydoc sections say what they mean.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
# The docstrings cite the paper and E-numbers in their own words, not Sphinx cross-references.
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
}

html_theme = "alabaster"
html_title = f"mlflc {release}"
html_static_path: list[str] = []


def _anchors_as_targets(app, docname, source):
    """Turn the report's ``<a id="…"></a>`` anchors into MyST targets, so that its links resolve.

    ``mlflc reproduce`` writes ``docs/reproduction.md`` for GitHub, where an HTML anchor is the
    target of ``[claim](#claim-id)``; Sphinx resolves a link only to a target it knows.
    """
    if docname == "reproduction":
        source[0] = re.sub(r'^<a id="([^"]+)"></a>$', r"(\1)=", source[0], flags=re.MULTILINE)


#: ``|x|`` where reStructuredText would read a substitution: text that starts and ends with a
#: non-space between two bars, outside inline literals.
_ABSOLUTE_VALUE = re.compile(r"(?<![\\|`])\|(?=[^\s|])([^|`\n]*?[^\s|\\])\|(?![|`_])")
_INLINE_LITERAL = re.compile(r"(``.+?``)")
#: What may follow an inline literal's closing ``: besides these, Unicode punctuation.
_AFTER_LITERAL = set(" \t-.,:;!?\\/'\")]}>")


def _plain_text_docstring(app, what, name, obj, options, lines):
    """Render the docstrings' plain-text notation as written.

    The docstrings are written to be read as plain text (``help()``, an editor) as well as
    rendered: ``|F_l|`` is an absolute value, never a substitution, and a literal may run into
    a symbol (````speed``× real time``), which reStructuredText would not end the literal at.
    Line blocks and doctest lines are left as they are.
    """
    for index, line in enumerate(lines):
        stripped = line.lstrip()
        if stripped.startswith(("| ", ">>>", "... ")) or stripped == "|":
            continue
        pieces = _INLINE_LITERAL.split(line)
        for piece_index in range(0, len(pieces), 2):  # the even pieces are outside ``literals``
            piece = _ABSOLUTE_VALUE.sub(r"\\|\1\\|", pieces[piece_index])
            runs_into_literal = piece_index > 0 and piece and piece[0] not in _AFTER_LITERAL
            if runs_into_literal and not unicodedata.category(piece[0]).startswith("P"):
                piece = "\\ " + piece  # an escaped space: it ends the literal and renders as nothing
            pieces[piece_index] = piece
        lines[index] = "".join(pieces)


def setup(app):
    app.connect("source-read", _anchors_as_targets)
    # Before numpydoc (priority 500) parses the sections.
    app.connect("autodoc-process-docstring", _plain_text_docstring, priority=400)
