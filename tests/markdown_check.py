"""Markdown tables as a Markdown parser (markdown-it-py, GFM tables) reads them: every line that
looks like a table row belongs to a table the parser found, and every row of a table has its
header's number of cells (GFM drops the excess and pads the rest: a `|` left unescaped in a
cell shifts the row without any error)."""
import re

from markdown_it import MarkdownIt

_SPLIT = re.compile(r"(?<!\\)\|")


def _cells(line: str) -> int:
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    return len(_SPLIT.split(s))


def table_problems(text: str) -> list:
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(text)
    lines = text.splitlines()
    in_table, problems, n_tables = set(), [], 0
    for tok in tokens:
        if tok.type == "table_open" and tok.map:
            n_tables += 1
            a, b = tok.map
            in_table.update(range(a, b))
            want = _cells(lines[a])
            for i in range(a, b):
                if i == a + 1:
                    continue                        # the delimiter row
                if _cells(lines[i]) != want:
                    problems.append(f"line {i + 1}: {_cells(lines[i])} cells, the header has {want}: {lines[i][:120]}")
    for i, line in enumerate(lines):
        if line.startswith("| ") and i not in in_table:
            problems.append(f"line {i + 1}: a table row outside any table: {line[:120]}")
    if not n_tables:
        problems.append("no table")
    return problems
