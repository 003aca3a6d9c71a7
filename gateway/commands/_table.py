"""Plain-text tables for people (the ``--json`` output is for scripts)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any, TextIO


def cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, list | tuple):
        return ",".join(cell(x) for x in v) or "-"
    return str(v)


def print_table(
    rows: Sequence[dict[str, Any]],
    columns: Sequence[str],
    *,
    headers: Sequence[str] | None = None,
    out: TextIO | None = None,
    max_width: int = 40,
) -> None:
    """Rows as an aligned table, one line per row; cells over ``max_width`` are cut with '~'."""
    out = out or sys.stdout
    heads = list(headers or [c.upper() for c in columns])
    body = []
    for r in rows:
        cells = []
        for c in columns:
            text = cell(r.get(c))
            if len(text) > max_width:
                text = text[: max_width - 1] + "~"
            cells.append(text)
        body.append(cells)
    widths = [max([len(h)] + [len(b[i]) for b in body]) for i, h in enumerate(heads)]
    out.write("  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True)).rstrip() + "\n")
    for b in body:
        out.write("  ".join(x.ljust(w) for x, w in zip(b, widths, strict=True)).rstrip() + "\n")
    if not rows:
        out.write("(none)\n")
