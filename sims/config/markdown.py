"""Markdown tables in the one format every generated document of the project uses.

    | key | value |
    |---|---|
    | `seed` | 0 |
    | empty | |

A line is ``| a | b |``: one space either side of each cell, an empty cell as ``| |``; the delimiter row is
``|---|`` per column (``|:---|``, ``|---:|``, ``|:---:|`` where a column is aligned). Cells are Markdown written
as given, not escaped: a ``|`` inside a cell must come as ``\\|`` from the caller.
"""

from __future__ import annotations

from typing import Iterable, Sequence

__all__ = ["header", "row", "table"]

_DELIMITERS = {None: "---", "left": ":---", "center": ":---:", "right": "---:"}


def row(cells: Iterable[object]) -> str:
    """One table line of ``cells`` (each shown with ``str``): ``| a | b |``, an empty cell as ``| |``."""
    return "|" + "|".join(f" {text} " if text else " " for text in map(str, cells)) + "|"


def header(names: Sequence[object], align: Sequence[str | None] | None = None) -> list[str]:
    """The heading line and the delimiter row of a table with columns ``names``.

    Args:
      names: the column headings.
      align: per column ``left``, ``center``, ``right`` or None (the renderer's default, ``---``); None: all
        default.

    Raises:
      ValueError: ``align`` of another length than ``names``, or an alignment not among those above.
    """
    align = [None] * len(names) if align is None else list(align)
    if len(align) != len(names):
        raise ValueError(f"align has {len(align)} entries for {len(names)} columns")
    unknown = [a for a in align if a not in _DELIMITERS]
    if unknown:
        raise ValueError(f"unknown alignment {unknown[0]!r}; choose left, center, right or None")
    return [row(names), "|" + "".join(f"{_DELIMITERS[a]}|" for a in align)]


def table(names: Sequence[object], rows: Iterable[Sequence[object]],
          align: Sequence[str | None] | None = None) -> list[str]:
    """A whole table's lines: ``header(names, align)`` then one ``row`` per entry of ``rows``.

    Raises:
      ValueError: a row with another number of cells than ``names`` (Markdown would pad or drop them silently),
        or a bad ``align`` (``header``).
    """
    lines = header(names, align)
    for cells in rows:
        cells = list(cells)
        if len(cells) != len(names):
            raise ValueError(f"a row has {len(cells)} cells for {len(names)} columns: {cells!r}")
        lines.append(row(cells))
    return lines
