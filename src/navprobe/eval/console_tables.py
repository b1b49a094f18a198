"""Report tables on a terminal: every number whole, every table within the console's width.

- Long names in a table's first column (configurations, paper rows) are printed as short
  keys (A, B, ...), listed once in a legend before the tables; the same configuration
  has the same key in every table. A per-benchmark table's names are qualified by its
  benchmark, as the tables spanning benchmarks name them. A table whose rows name their
  configurations (`Table.row_names`: the ablation table) shows every row's key.
- A column is as wide as its widest cell and its longest header word: cells never wrap
  and are never cut; headers wrap between words.
- A table wider than the console is split into parts, each repeating its label columns
  (the first, and the text columns after it that rows need to be told apart: the cost
  table's role), so that no part holds rows that cannot be told apart.
- Titles and notes are printed above and below a table at the console's width, not
  wrapped to the width of a narrow part.

The files under DIR/report (Markdown, CSV, LaTeX) keep the full names.
"""

from __future__ import annotations

import string
from collections.abc import Sequence

from rich.console import Console
from rich.table import Table as RichTable

from navprobe.viz.table_model import Num, Stat, Table, cell_text

KEY_WIDTH = 12  # first-column names longer than this (characters) are printed as keys
BORDER = 3  # characters a column adds to its content in a boxed table: 2 padding + 1 rule
PER_BENCHMARK = ("results_", "ablation_", "differences_")  # tables titled "<benchmark>: ..."


def print_tables(tables: Sequence[Table], console: Console, full_tables: str) -> None:
    """The legend of short keys, then every table in parts that fit `console.width`;
    `full_tables` names the file holding the tables with their full names."""
    keys = short_keys(tables)
    if keys:
        console.print(f"configurations (named in full in {full_tables}):", markup=False)
        for name, key in keys.items():
            console.print(f"  {key:>2}  {name}", markup=False, highlight=False)
    for table in tables:
        for part in split(keyed(table, keys), console.width):
            console.print(part.title, markup=False, highlight=False)
            console.print(rich_table(part))
            if part.note:
                console.print(part.note, markup=False, highlight=False)


def short_keys(tables: Sequence[Table]) -> dict[str, str]:
    """Full first-column name -> key (A, B, ..., Z, A2, ...), in order of appearance."""
    keys: dict[str, str] = {}
    for table in tables:
        for k in range(len(table.rows)):
            name = full_name(table, k)
            if name is not None and name not in keys:
                keys[name] = _key(len(keys))
    return keys


def full_name(table: Table, k: int) -> str | None:
    """The name row `k` stands for: its configuration (`row_names`), else its first
    cell when that is too long to print as is."""
    cell = table.row_names[k] if table.row_names else table.rows[k][0]
    if not isinstance(cell, str) or (len(cell) <= KEY_WIDTH and not table.row_names):
        return None
    if table.slug.startswith(PER_BENCHMARK):
        benchmark = table.title.partition(": ")[0]
        return f"{benchmark} · {cell}"
    return cell


def keyed(table: Table, keys: dict[str, str]) -> Table:
    """`table` with its long first-column names replaced by their keys."""
    names = [full_name(table, k) for k in range(len(table.rows))]
    if not any(names):
        return table
    rows = [[keys[n] if n else row[0], *row[1:]] for n, row in zip(names, table.rows, strict=True)]
    return Table(table.slug, table.title, ["config", *table.header[1:]], rows, table.note)


def widths(table: Table) -> list[int]:
    """Each column's width: its widest cell and its longest header word (characters)."""
    out = []
    for k, head in enumerate(table.header):
        cells = [len(cell_text(row[k])) for row in table.rows]
        out.append(max([*cells, *(len(w) for w in head.split())]))
    return out


def label_columns(table: Table) -> int:
    """How many leading columns tell the rows apart: the first, and the text columns
    after it (a role) for as long as rows still share their labels."""
    n = 1
    while (n < len(table.header) - 1 and _repeats(table, n)
           and all(isinstance(row[n], str) or row[n] is None for row in table.rows)):  # fmt: skip
        n += 1
    return n


def _repeats(table: Table, n: int) -> bool:
    """True when two rows share the cells of the first `n` columns."""
    labels = [tuple(cell_text(c) for c in row[:n]) for row in table.rows]
    return len(set(labels)) < len(labels)


def split(table: Table, width: int) -> list[Table]:
    """`table` in parts no wider than `width` columns, each with the label columns; a
    column wider than a part on its own still gets a part of its own."""
    sizes, labels = widths(table), label_columns(table)
    start = sum(sizes[:labels]) + BORDER * labels + 1
    parts: list[list[int]] = [[]]
    used = start
    for k in range(labels, len(sizes)):
        if parts[-1] and used + sizes[k] + BORDER > width:
            parts.append([])
            used = start
        parts[-1].append(k)
        used += sizes[k] + BORDER
    if len(parts) == 1:
        return [table]
    return [_part(table, labels, columns, i, len(parts)) for i, columns in enumerate(parts)]


def _part(table: Table, labels: int, columns: list[int], index: int, count: int) -> Table:
    keep = [*range(labels), *columns]
    rows = [[row[k] for k in keep] for row in table.rows]
    note = table.note if index == count - 1 else ""
    title = f"{table.title}, part {index + 1} of {count}"
    return Table(table.slug, title, [table.header[k] for k in keep], rows, note)


def rich_table(table: Table) -> RichTable:
    """The rich table of `table` without its title and note: columns exactly at their
    `widths`, numbers right-aligned."""
    rich = RichTable()
    for k, (name, size) in enumerate(zip(table.header, widths(table), strict=True)):
        numeric = any(isinstance(row[k], int | Num | Stat) for row in table.rows)
        rich.add_column(name, justify="right" if numeric else "left", width=size)
    for row in table.rows:
        rich.add_row(*(cell_text(c) for c in row))
    return rich


def _key(index: int) -> str:
    letter, lap = string.ascii_uppercase[index % 26], index // 26
    return letter if lap == 0 else f"{letter}{lap + 1}"
