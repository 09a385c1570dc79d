"""Sphinx configuration: the project's documentation and its API reference from docstrings.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build`` (CI: warnings are errors).

Generated at each build, so that nothing can go missing or stale:

* ``docs/api/``: one page per package of ``veloce_mj`` (every module under it), one for the
  top-level modules and one for the shipped controllers (:func:`_write_api_reference`);
* the CLI reference (``docs/cli.md``): the ``veloce-cli`` directive of
  ``docs/_ext/cli_reference.py`` walks the program's argparse parsers.
"""

import pkgutil
import sys
from pathlib import Path

import veloce_mj
import veloce_mj_controllers

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE / "_ext"))

#: Modules left out of the API reference: the command line (its own reference, docs/cli.md),
#: the program's entry points (importing the launcher installs signal handlers) and the
#: shipped data packages.
LEFT_OUT = ("veloce_mj.cli", "veloce_mj.launcher", "veloce_mj.__main__", "veloce_mj.shipped")


def _left_out(name: str) -> bool:
    return any(name == x or name.startswith(x + ".") for x in LEFT_OUT)


def _module_lines(name: str, package: bool) -> list[str]:
    lines = [name, "-" * len(name), "", f".. automodule:: {name}"]
    return lines + ([""] if package else ["   :members:", ""])


def _page(title: str, intro: str, entries: list[tuple[str, bool]]) -> str:
    lines = [title, "=" * len(title), "", intro, ""]
    for name, package in entries:
        lines += _module_lines(name, package)
    return "\n".join(lines)


def _write_api_reference() -> None:
    """``docs/api/``: ``index.rst`` and one page per package (see the module docstring)."""
    out = HERE / "api"
    out.mkdir(exist_ok=True)
    for old in out.glob("*.rst"):
        old.unlink()
    pages: list[str] = []
    top: list[tuple[str, bool]] = [("veloce_mj", True)]
    for m in pkgutil.iter_modules(veloce_mj.__path__, "veloce_mj."):
        if _left_out(m.name):
            continue
        if not m.ispkg:
            top.append((m.name, False))
            continue
        entries = [(m.name, True)]
        package = __import__(m.name, fromlist=["__path__"])
        for sub in pkgutil.walk_packages(package.__path__, m.name + "."):
            if not _left_out(sub.name):
                entries.append((sub.name, sub.ispkg))
        short = m.name.split(".", 1)[1]
        intro = f"The package ``{m.name}`` and every module under it."
        (out / f"{short}.rst").write_text(_page(f"{m.name}", intro, entries))
        pages.append(short)
    intro = "The package root and the modules at its top level (layer 0 and the shared tools)."
    (out / "core.rst").write_text(_page("veloce_mj (top level)", intro, top))
    ctl = [(veloce_mj_controllers.__name__, True)]
    for m in pkgutil.walk_packages(veloce_mj_controllers.__path__, "veloce_mj_controllers."):
        ctl.append((m.name, m.ispkg))
    intro = "The shipped controllers (``controllers/``), a plug-in package of their own."
    (out / "controllers.rst").write_text(_page("veloce_mj_controllers", intro, ctl))
    index = [
        "API reference",
        "=============",
        "",
        "Generated from the docstrings, one page per package in the order of the layers "
        "(``docs/architecture.md``): packages show their docstring, modules every public "
        "member. The command line has its own reference (:doc:`../cli`).",
        "",
        ".. toctree::",
        "   :maxdepth: 1",
        "",
        "   core",
        *(f"   {name}" for name in _by_layer(pages)),
        "   controllers",
        "",
    ]
    (out / "index.rst").write_text("\n".join(index))


#: The packages in the order of their layers (lowest first); any other one goes last.
LAYER_ORDER = (
    "robot fractional dynamics cache control plant engine outputs design identification "
    "report bench"
).split()


def _by_layer(pages: list[str]) -> list[str]:
    rank = {name: i for i, name in enumerate(LAYER_ORDER)}
    return sorted(pages, key=lambda p: (rank.get(p, len(rank)), p))


_write_api_reference()

project = "veloce-mj"
release = veloce_mj.__version__
author = "the veloce-mj contributors"
extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "myst_parser",
    "cli_reference",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_ext"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = True
napoleon_preprocess_types = True
napoleon_use_ivar = True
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
