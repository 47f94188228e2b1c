"""Markdown as the reports write it: table rows whose cells never break the table (a `|` in a
cell, as in ||Y||^2, is escaped; a line break becomes a space)."""
from __future__ import annotations


def cell(v) -> str:
    return str(v).replace("\\|", "|").replace("|", "\\|").replace("\n", " ")


def row(*cells) -> str:
    """One table row: | a | b | c |, each cell escaped."""
    return "| " + " | ".join(cell(c) for c in cells) + " |"


def header(*names) -> list:
    """A table's header and its rule."""
    return [row(*names), "|" + "---|" * len(names)]


def num(v) -> str:
    """A number as the reports print it: n/a for none, 4 significant digits, or scientific
    notation beyond 1e5 and below 1e-3."""
    if v is None:
        return "n/a"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.3e}"
    return f"{v:.4g}"
