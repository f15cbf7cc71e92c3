"""Sphinx configuration: MyST Markdown pages, the API from docstrings, and the scenario schema
reference generated from the dataclasses at build time (``_ext/scenario_schema.py``)."""

import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))  # the project's packages, also without an install
sys.path.insert(0, str(DOCS / "_ext"))

project = "orbital-contact-observers"
author = "orbital-contact-observers contributors"
copyright = "2026, " + author

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "scenario_schema",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = "orbital-contact-observers"
html_static_path = []

autosummary_generate = True
# ignore-module-all: a package's page documents what the package itself defines; what it
# re-exports from its modules (observers/__init__.py) is documented once, on the module's page.
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_mock_imports = []

# Nitpicky: every cross-reference must resolve, except to third-party types that have no
# inventory here (no network at build time, so no intersphinx).
nitpicky = True
THIRD_PARTY = r"(pydrake|numpy|np|matplotlib|numba|trimesh|dask|sqlite3|concurrent|pathlib|typing|collections|dataclasses|enum|abc|argparse|os|io|tqdm)"
# Drake's and the standard library's classes named without their module in our annotations.
BARE_NAMES = r"(Path|MultibodyPlant|Body|RigidBody|Frame|Meshcat|DiagramBuilder|Diagram|Context|LeafSystem|ModelInstanceIndex|RevoluteJoint|SceneGraph|SimulatorConfig|RigidTransform|RotationMatrix|SpatialInertia|ArrayLike|NDArray)"
nitpick_ignore_regex = [
    (r"py:.*", THIRD_PARTY + r"(\..*)?"),
    (r"py:.*", BARE_NAMES),
    (r"py:.*", r".*\._[A-Za-z]\w*"),  # private bases shown by show-inheritance
]


def docstrings_as_rst(app, what, name, obj, options, lines):
    """Docstrings are written to be read as text; two of their habits need help as
    reStructuredText. Plurals of literals (``Fault``s): a literal must end before a letter, so
    the suffix is joined with an escaped space."""
    parts = "\n".join(lines).split("``")
    for i in range(2, len(parts), 2):  # parts[i] follows the literal parts[i - 1]
        if parts[i][:1].isalpha():
            parts[i] = "\\ " + parts[i]
    # autosummary's one-line summary ends at the first period and a space, even inside a literal
    # (``f . n <= 0``): a zero-width space after such a period keeps the literal whole.
    for i in range(1, len(parts), 2):
        parts[i] = re.sub(r"\.(?=\s)", ".\u200b", parts[i])
    lines[:] = "``".join(parts).split("\n")


def setup(app):
    app.connect("autodoc-process-docstring", docstrings_as_rst)
