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
