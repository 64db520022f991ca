"""GitHub-flavoured Markdown tables: the one place where nnsmc writes a table.

GitHub splits a table row on every unescaped ``|``, even inside a code span, so
a cell holding ``|y - yd|`` or a failure reason ``|theta| = 0.6 rad`` breaks its
row unless the pipe is written ``\\|``.  :func:`table` escapes every cell (and
turns line breaks into spaces: a row is one line); :func:`split_row` is the
matching GFM-aware reader (``\\|`` is not a separator), for scripts that read
the reports back (tests/test_report_tables.py checks both against its own
reader).
"""

from __future__ import annotations

import re
from typing import Any, Iterable, Sequence

_UNESCAPED_PIPE = re.compile(r"(?<!\\)((?:\\\\)*)\|")


def cell(value: Any) -> str:
    """``value`` as the text of one table cell: ``|`` escaped, line breaks as spaces.

    Already escaped pipes (``\\|``) are left as they are, so a header written
    with ``\\|`` by hand and one written with ``|`` give the same cell.
    """
    text = " ".join(str(value).splitlines())
    return _UNESCAPED_PIPE.sub(lambda m: m.group(1) + "\\|", text)


def row(cells: Iterable[Any]) -> str:
    """One table row: ``| a | b |`` with every cell escaped by :func:`cell`."""
    return "| " + " | ".join(cell(c) for c in cells) + " |"


def table(header: Sequence[Any], rows: Iterable[Sequence[Any]]) -> list[str]:
    """The lines of a GFM table: header, delimiter row, one line per row.

    Raises
    ------
    ValueError
        If a row has another number of cells than the header (a bug in the
        caller: GitHub would silently drop or pad cells).
    """
    lines = [row(header), "|" + "---|" * len(header)]
    for r in rows:
        r = list(r)
        if len(r) != len(header):
            raise ValueError(f"table row has {len(r)} cells for {len(header)} columns: {r!r}")
        lines.append(row(r))
    return lines


def split_row(line: str) -> list[str]:
    """The cells of one GFM table row (unescaped ``|`` separates; ``\\|`` is a literal pipe).

    The leading and trailing pipes are optional, as in GFM; cells are stripped
    and their ``\\|`` unescaped.
    """
    text = line.strip()
    cells, cur, i = [], [], 0
    while i < len(text):
        ch = text[i]
        if ch == "\\" and i + 1 < len(text):
            cur.append(text[i:i + 2])
            i += 2
            continue
        if ch == "|":
            cells.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
        i += 1
    cells.append("".join(cur))
    if text.startswith("|"):
        cells = cells[1:]
    if text.endswith("|") and not text.endswith("\\|"):
        cells = cells[:-1]
    return [c.strip().replace("\\|", "|") for c in cells]
