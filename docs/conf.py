"""Sphinx configuration: the project's documentation and its API reference from docstrings.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build`` (CI: warnings are errors).
"""

import pkgutil
from pathlib import Path

import veloce_mj
import veloce_mj_controllers


def _write_api_reference() -> None:
    """docs/api/index.rst: every module of the two packages (generated at each build, so a
    new module is never missing; the CLI and the shipped data are left out)."""
    lines = [
        "API reference",
        "=============",
        "",
        "Generated from the docstrings: packages show their docstring, modules every "
        "public member.",
        "",
    ]
    for root in (veloce_mj, veloce_mj_controllers):
        entries = [(root.__name__, True)]
        for m in pkgutil.walk_packages(root.__path__, root.__name__ + "."):
            if ".cli" in m.name or m.name.endswith("__main__") or ".shipped" in m.name:
                continue
            entries.append((m.name, m.ispkg))
        for name, package in entries:
            lines += [name, "-" * len(name), "", f".. automodule:: {name}"]
            lines += [""] if package else ["   :members:", ""]
    out = Path(__file__).parent / "api" / "index.rst"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines))


_write_api_reference()

project = "veloce-mj"
author = "the veloce-mj contributors"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = True
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]
html_theme = "alabaster"


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write absolute values and norms as |x| (plain-text maths); in reST that is
    a substitution reference. Escape every bar outside literal blocks and grid tables."""
    literal_from = None  # indentation of the line that opened a literal block ("::")
    for i, line in enumerate(lines):
        if literal_from is not None and line.strip() and _indent(line) <= literal_from:
            literal_from = None
        if literal_from is None and "|" in line and not line.lstrip().startswith("+"):
            lines[i] = line.replace("|", "\\|")
        if literal_from is None and line.rstrip().endswith("::"):
            literal_from = _indent(line)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
