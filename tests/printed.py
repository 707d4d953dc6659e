"""What an executed notebook printed, for tests that read it.

A kernel sends a cell's stdout in chunks cut wherever its flush timer fires (between a line and
its newline, under load), so the chunks of one cell are joined as sent and only cells are
separated by a newline.
"""

from __future__ import annotations


def cell_printed(cell, plain: bool = False) -> str:
    """The stream text of one code cell, chunks joined as sent; with ``plain``, each output's
    text/plain too."""
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o.get("text", ""))
        elif plain and "text/plain" in o.get("data", {}):
            out.append("\n" + str(o["data"]["text/plain"]) + "\n")
    return "".join(out)


def printed(nb, plain: bool = False) -> str:
    """Every code cell's :func:`cell_printed` text, one cell after another."""
    return "\n".join(cell_printed(c, plain) for c in nb.cells if c.cell_type == "code")

