"""The ``veloce-cli`` directive: the CLI reference, generated from the argparse parsers.

``veloce_mj.cli.build_parser()`` builds the parser every command line goes through; this
directive walks it (every sub-command, and the sub-commands of those) and writes, per
command, a section with its one-line help, its description and its ``--help`` text, so the
reference can never disagree with the program. The help is formatted at a fixed width
(``COLUMNS``), whatever the terminal that builds the documentation.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator

from docutils import nodes
from docutils.parsers.rst import Directive
from sphinx.util.nodes import make_id

#: Width of the ``--help`` text in the reference.
WIDTH = "92"


def _children(
    parser: argparse.ArgumentParser,
) -> Iterator[tuple[str, str, argparse.ArgumentParser]]:
    """(name, one-line help, parser) of each sub-command of ``parser``, in help order."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, child in action.choices.items():
                yield name, helps.get(name, ""), child


def _help_text(parser: argparse.ArgumentParser) -> str:
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        return parser.format_help()
    finally:
        if previous is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = previous


def _section(
    document: nodes.document, prog: str, summary: str, parser: argparse.ArgumentParser
) -> nodes.section:
    section = nodes.section(ids=[make_id(document.settings.env, document, "cli", prog)])
    section += nodes.title(text=prog)
    if summary:
        section += nodes.paragraph(text=summary[0].upper() + summary[1:] + ".")
    text = _help_text(parser)
    section += nodes.literal_block(text, text)
    for name, helptext, child in _children(parser):
        section += _section(document, f"{prog} {name}", helptext, child)
    return section


class VeloceCli(Directive):
    """``.. veloce-cli::``: one section per command of ``veloce`` (see the module docstring)."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from veloce_mj.cli import build_parser

        document = self.state.document
        parser = build_parser()
        text = _help_text(parser)
        out: list[nodes.Node] = [nodes.literal_block(text, text)]
        out += [_section(document, f"veloce {n}", h, c) for n, h, c in _children(parser)]
        return out


def setup(app: object) -> dict[str, object]:
    app.add_directive("veloce-cli", VeloceCli)  # type: ignore[attr-defined]
    return {"parallel_read_safe": True, "parallel_write_safe": True}
