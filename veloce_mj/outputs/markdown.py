"""GitHub-flavoured Markdown tables: the one helper behind every table the project writes.

``veloce report`` (its comparison, per-period, physics-step and Fig 6.15 tables) and
``veloce bench`` (its per-scenario table) build their tables with :func:`table`, so they all
share one look: ``| a | b |`` rows under a ``|---|---|`` rule (the look of the README's
tables). Cells are strings formatted by the caller (the precision of a number is the
caller's decision); a ``|`` inside a cell is escaped so that a cell never splits a row.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Literal

#: Column alignment: the rule cell written under the header.
Align = Literal["none", "left", "right", "center"]

_RULE: dict[Align, str] = {"none": "---", "left": ":---", "right": "---:", "center": ":---:"}


def cell(text: str) -> str:
    """One cell's text made safe for a table row (``|`` escaped, line breaks joined).

    Parameters
    ----------
    text : str
        The cell's content.

    Returns
    -------
    str
        The content with ``|`` written ``\\|`` and newlines replaced by spaces.
    """
    return text.replace("|", "\\|").replace("\r\n", " ").replace("\n", " ")


def row(cells: Sequence[str]) -> str:
    """One table line: ``| c1 | c2 | ... |`` (cells escaped by :func:`cell`; an empty cell
    is written ``| |``)."""
    return "|" + "|".join(f" {cell(c)} " if c else " " for c in cells) + "|"


def table(
    headers: Sequence[str],
    rows: Iterable[Sequence[str]],
    align: Sequence[Align] | None = None,
) -> list[str]:
    """A Markdown table as a list of lines (header, rule, one line per row).

    Parameters
    ----------
    headers : sequence of str, length n
        Column titles.
    rows : iterable of sequences of str, each of length n
        The body, already formatted; an empty string is an empty cell.
    align : sequence of Align, length n, optional
        Per-column alignment; default: ``"none"`` everywhere (a plain ``---`` rule).

    Returns
    -------
    list of str
        ``2 + len(rows)`` lines without trailing newlines.

    Raises
    ------
    ValueError
        If a row or ``align`` does not have one entry per header (the table would not render).
    """
    n = len(headers)
    if n == 0:
        raise ValueError("a Markdown table needs at least one column")
    aligns: Sequence[Align] = ["none"] * n if align is None else align
    if len(aligns) != n:
        raise ValueError(f"align has {len(aligns)} entries for {n} columns")
    lines = [row(headers), "|" + "".join(_RULE[a] + "|" for a in aligns)]
    for i, cells in enumerate(rows):
        if len(cells) != n:
            raise ValueError(f"row {i} has {len(cells)} cells for {n} columns: {list(cells)!r}")
        lines.append(row(cells))
    return lines
